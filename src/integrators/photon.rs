//! `photon`: photon mapping (Jensen, "Global Illumination using Photon Maps", 1996), made
//! progressive and consistent (Hachisuka, Ogaki and Jensen, "Progressive Photon Mapping",
//! 2008; Knaus and Zwicker, "Progressive Photon Mapping: A Probabilistic Approach", 2011).
//!
//! Each pass shoots `photons` photons from the lights in proportion to their power (the light
//! tracer of `path_vertex`), each absorbed or scattered at every bounce by Russian roulette
//! on the surface's reflectance, so its power stays what it left the light with; every
//! non-specular hit stores a photon: position, power Φ (divided by the photons shot),
//! incident direction, how many segments it has come, and whether only specular bounces came
//! before (a caustic photon, L S+ D).
//!
//! Camera paths follow mirrors and glass to their first non-specular vertex x, where the
//! photons within radius r estimate the reflected radiance (Jensen's eq. 7.6):
//!
//!   L(x → ω) ≈ Σ_p f(x, ω_p → ω) Φ_p K(|x − x_p|, r),
//!
//! with a kernel K normalised so that it integrates to one over the disc of radius r:
//! otherwise photon mapping would converge to a different image than path tracing
//! (`Kernel`). The radius shrinks between passes as r²_{i+1} = r²_i (i + α)/(i + 1) (Knaus and
//! Zwicker's eq. 15): each pass is an independent estimate whose bias falls with r², so their
//! average converges (α = 1 keeps r fixed: a consistent estimate of a biased image).
//!
//! Options: `knn` > 0 takes, at each x, the radius of its k nearest photons instead; `direct`
//! `nee` computes direct light by light and BSDF samples under MIS (as `mis`) and uses only
//! photons that bounced at least once; `caustic_map` > 0 keeps caustic photons in a map of their
//! own with that radius; `final_gather` N > 0 is Jensen's two-pass method: at x, direct light by
//! light samples, caustics from the caustic photons, and N BSDF-sampled gather rays whose
//! first non-specular hits read the global map.
//!
//! Layers: direct, caustic, indirect (the photons' share by kind, or the final gather).

use super::params::{common_params, ParamKind, ParamSpec, ParamValues};
use super::path::direct_lighting;
use super::{CameraPhase, Integrator, IntegratorInfo};
use crate::bsdf::TransportMode;
use crate::hash_grid::HashGrid;
use crate::interaction::SurfaceInteraction;
use crate::kd_tree::KdTree;
use crate::memory::reuse;
use crate::pass::{CameraSample, LightPhase};
use crate::path_vertex::{
    first_diffuse_vertex, trace_light_subpath, MisConstants, Roulette, WalkSettings,
};
use crate::sampler::Sampler;
use crate::tracer::Tracer;
use crate::Color;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// A stored photon.
#[derive(Clone, Copy, Debug)]
pub struct Photon {
    pub p: Vec3,
    /// Unit direction back towards where the photon came from.
    pub wo: Vec3,
    /// Throughput from the light (before dividing by the photons shot).
    pub power: Color,
    /// Segments from the light (1: direct light).
    pub length: u16,
    /// Only specular bounces before this hit, at least one.
    pub caustic: bool,
}

/// Density-estimation kernels, each normalised to integrate to one over the disc of radius r
/// (the photons lie on the surface, so the estimate is per unit area). With u = d/r:
///
/// - `disc`: constant, K = 1/(πr²).
/// - `cone` (Jensen 2001, eq. 7.7, with k = 1): w = 1 − u. ∫₀ʳ (1 − d/r) 2πd dd =
///   2π(r²/2 − r²/3) = πr²/3, so K = 3(1 − u)/(πr²).
/// - `gaussian` (Jensen 2001, eq. 7.8, after Pavicic): w = α[1 − (1 − e^(−βu²/2))/(1 − e^(−β))]
///   with α = 0.918, β = 1.953. Substituting s = u² (d dd = r² ds/2), ∫ w dA =
///   απr² [1 − (1 − (2/β)(1 − e^(−β/2)))/(1 − e^(−β))] = 0.531·πr²: the published α does not
///   make it integrate to one. Divided by that integral instead (α cancels):
///   K = [1 − (1 − e^(−βu²/2))/(1 − e^(−β))] / (c πr²), c = 1 − (1 − (2/β)(1 − e^(−β/2)))/(1 − e^(−β))
///   = 0.5786.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kernel {
    Disc,
    Cone,
    Gaussian,
}

/// Jensen's Gaussian filter constant β.
const GAUSSIAN_BETA: f32 = 1.953;

impl Kernel {
    pub const NAMES: [&'static str; 3] = ["disc", "cone", "gaussian"];

    fn parse(s: &str) -> Self {
        match s {
            "cone" => Kernel::Cone,
            "gaussian" => Kernel::Gaussian,
            _ => Kernel::Disc,
        }
    }

    /// The normalised kernel at squared distance `d2` for radius² `r2` (0 beyond r).
    #[inline]
    pub fn weight(self, d2: f32, r2: f32) -> f32 {
        if !(d2 <= r2) || !(r2 > 0.0) {
            return 0.0;
        }
        let area = PI * r2;
        match self {
            Kernel::Disc => 1.0 / area,
            Kernel::Cone => 3.0 * (1.0 - (d2 / r2).sqrt()) / area,
            Kernel::Gaussian => {
                let b = GAUSSIAN_BETA;
                let tail = 1.0 - (-b).exp();
                let c = 1.0 - (1.0 - (2.0 / b) * (1.0 - (-0.5 * b).exp())) / tail;
                (1.0 - (1.0 - (-0.5 * b * d2 / r2).exp()) / tail) / (c * area)
            }
        }
    }
}

pub struct PhotonMapper {
    /// Photons per pass; 0: one per pixel.
    pub photons: usize,
    /// Initial radius; 0: 0.003 × the scene's bounding-sphere radius.
    pub radius: f32,
    pub alpha: f32,
    pub kernel: Kernel,
    pub knn: usize,
    pub direct_by_light_samples: bool,
    /// Initial radius of the caustic map (0: no separate map).
    pub caustic_radius: f32,
    pub final_gather: u32,
    pub max_depth: u32,
    pub rr_depth: u32,
}

/// The scene-relative default radius is `vcm`'s, so the two merge at the same scale.
use super::vcm::DEFAULT_RADIUS_FACTOR;

pub static INFO: IntegratorInfo = IntegratorInfo {
    name: "photon",
    summary: "progressive photon mapping: density estimates of light-path hits at the first diffuse camera vertex",
    params: || {
        let mut p = common_params();
        // Photons are absorbed or scattered by roulette on the reflectance from the first bounce.
        if let Some(rr) = p.iter_mut().find(|s| s.name == "rr_depth") {
            rr.default = "1";
            rr.help = "photon bounce from which Russian roulette on the reflectance absorbs photons";
        }
        p.push(ParamSpec {
            name: "photons",
            kind: ParamKind::Int { min: 0, max: 10_000_000 },
            default: "0",
            help: "photons shot per pass (0: one per pixel)",
        });
        p.push(ParamSpec {
            name: "radius",
            kind: ParamKind::Float { min: 0.0, max: 1e6 },
            default: "0",
            help: "initial gather radius in world units (0: 0.003 × the scene's bounding-sphere radius)",
        });
        p.push(ParamSpec {
            name: "alpha",
            kind: ParamKind::Float { min: 0.01, max: 1.0 },
            default: "0.6667",
            help: "radius shrinking: r²_(i+1) = r²_i (i + alpha)/(i + 1) (1 keeps it fixed)",
        });
        p.push(ParamSpec {
            name: "kernel",
            kind: ParamKind::Choice(&Kernel::NAMES),
            default: "disc",
            help: "density-estimation kernel, each normalised over the disc: disc, cone or gaussian",
        });
        p.push(ParamSpec {
            name: "knn",
            kind: ParamKind::Int { min: 0, max: 100_000 },
            default: "0",
            help: "radius of the k nearest photons instead of a fixed one (0: fixed radius)",
        });
        p.push(ParamSpec {
            name: "direct",
            kind: ParamKind::Choice(&["photons", "nee"]),
            default: "photons",
            help: "direct light from the photon map, or from light and BSDF samples (nee)",
        });
        p.push(ParamSpec {
            name: "caustic_map",
            kind: ParamKind::Float { min: 0.0, max: 1e6 },
            default: "0",
            help: "initial radius of a separate map of caustic photons (0: one map)",
        });
        p.push(ParamSpec {
            name: "final_gather",
            kind: ParamKind::Int { min: 0, max: 4096 },
            default: "0",
            help: "Jensen's final gather: rays per gather point whose hits read the global map (0: off)",
        });
        p
    },
    build: |p: &ParamValues| {
        Box::new(PhotonMapper {
            photons: p.int("photons").max(0) as usize,
            radius: p.float("radius") as f32,
            alpha: p.float("alpha") as f32,
            kernel: Kernel::parse(p.get("kernel")),
            knn: p.int("knn").max(0) as usize,
            direct_by_light_samples: p.get("direct") == "nee",
            caustic_radius: p.float("caustic_map") as f32,
            final_gather: p.int("final_gather").max(0) as u32,
            max_depth: p.int("max_depth").max(1) as u32,
            rr_depth: p.int("rr_depth").max(1) as u32,
        })
    },
};

const IMAGE: usize = 0;
/// The direct, caustic and indirect layers follow the image, in that order.
const KINDS: usize = 1;

/// The radius at pass `pass` (0-based) from r₁: r²_i = r²_1 Π_{j<i} (j + α)/(j + 1).
pub fn radius_at(r1: f32, alpha: f32, pass: u64) -> f32 {
    let mut r2 = (r1 as f64).powi(2);
    for j in 1..=pass {
        r2 *= (j as f64 + alpha as f64) / (j as f64 + 1.0);
    }
    (r2.sqrt() as f32).max(f32::MIN_POSITIVE)
}

/// Photons and their lookup structure at one radius.
struct PhotonMap {
    photons: Vec<Photon>,
    /// Fixed-radius lookups.
    grid: Option<HashGrid>,
    /// k-nearest lookups.
    tree: Option<KdTree>,
    radius: f32,
}

impl PhotonMap {
    fn build(phase: &LightPhase, photons: Vec<Photon>, radius: f32, knn: bool) -> Self {
        phase.build(|| {
            let mut positions: Vec<Vec3> = reuse();
            positions.extend(photons.iter().map(|p| p.p));
            let (grid, tree) = if knn {
                (None, Some(KdTree::build(positions)))
            } else {
                (Some(HashGrid::build(positions, radius)), None)
            };
            PhotonMap {
                photons,
                grid,
                tree,
                radius,
            }
        })
    }
}

/// A map's photons are kept for the next pass (`memory::keep`).
impl Drop for PhotonMap {
    fn drop(&mut self) {
        crate::memory::keep(std::mem::take(&mut self.photons));
    }
}

struct PhotonPass<'a> {
    mapper: &'a PhotonMapper,
    global: PhotonMap,
    caustic: Option<PhotonMap>,
    /// 1/N: the photons shot this pass share the lights' power.
    inv_photons: f32,
}

impl Integrator for PhotonMapper {
    fn layers(&self) -> Vec<String> {
        [
            "image",
            "photon/direct",
            "photon/caustic",
            "photon/indirect",
        ]
        .map(String::from)
        .to_vec()
    }

    fn begin_pass<'a>(&'a self, phase: &LightPhase<'a>) -> Option<Box<dyn CameraPhase + 'a>> {
        let count = if self.photons > 0 {
            self.photons
        } else {
            phase.pixel_count()
        };
        let walk = WalkSettings {
            view: phase.view,
            max_depth: self.max_depth,
            rr_depth: self.rr_depth,
            roulette: Roulette::Reflectance,
            mis: MisConstants::new(1, count, false, false, 0.0),
        };
        let longest = self.max_depth.saturating_sub(1).max(1);
        let mut shot = phase.trace(count, |ctx, store| {
            trace_light_subpath(ctx.tracer, ctx.sampler, &walk, |_, v, _| {
                if v.length <= longest {
                    store.push(Photon {
                        p: v.p,
                        wo: v.wo,
                        power: v.beta,
                        length: v.length.min(u16::MAX as u32) as u16,
                        caustic: v.caustic,
                    });
                }
            });
        })?;
        let r1 = if self.radius > 0.0 {
            self.radius
        } else {
            DEFAULT_RADIUS_FACTOR * phase.scene.bounding_sphere().1
        };
        let radius = radius_at(r1, self.alpha, phase.pass);
        let caustic_radius = radius_at(
            if self.caustic_radius > 0.0 {
                self.caustic_radius
            } else {
                r1
            },
            self.alpha,
            phase.pass,
        );
        let knn = self.knn > 0;
        // Which photons each map holds (see the module comment).
        let gather = self.final_gather > 0;
        let separate_caustics = gather || self.caustic_radius > 0.0;
        // The maps' vectors are the last pass's where there were some (`memory::reuse`).
        let mut caustic: Vec<Photon> = if separate_caustics {
            reuse()
        } else {
            Vec::new()
        };
        let global = if gather {
            caustic.extend(shot.items.iter().copied().filter(|p| p.caustic));
            std::mem::take(&mut shot.items)
        } else {
            let mut global: Vec<Photon> = reuse();
            let skip_direct = self.direct_by_light_samples;
            let kept = shot
                .items
                .iter()
                .copied()
                .filter(|p| !(skip_direct && p.length == 1));
            for p in kept {
                if separate_caustics && p.caustic {
                    caustic.push(p);
                } else {
                    global.push(p);
                }
            }
            global
        };
        let global = PhotonMap::build(phase, global, radius, knn);
        let caustic =
            separate_caustics.then(|| PhotonMap::build(phase, caustic, caustic_radius, knn));
        if phase.stopped() {
            return None;
        }
        Some(Box::new(PhotonPass {
            mapper: self,
            global,
            caustic,
            inv_photons: 1.0 / count as f32,
        }))
    }
}

impl PhotonPass<'_> {
    /// The density estimate of `map` at x (reached from `wo` with throughput `beta`, `length`
    /// segments from the camera), split by the photons' kind into direct, caustic and indirect.
    /// Inlined always, into [`PhotonPass::gather`]'s AVX2 build.
    #[inline(always)]
    fn estimate(
        &self,
        map: &PhotonMap,
        si: &SurfaceInteraction,
        wo: Vec3,
        beta: Color,
        length: u32,
    ) -> [Color; 3] {
        let m = self.mapper;
        let mut sum = [Color::ZERO; 3];
        let mut add = |photon: &Photon, d2: f32, r2: f32| {
            if length + photon.length as u32 > m.max_depth {
                return;
            }
            let (f, _) = si.eval_and_pdf(wo, photon.wo);
            let k = m.kernel.weight(d2, r2);
            let kind = if photon.length == 1 {
                0
            } else if photon.caustic {
                1
            } else {
                2
            };
            sum[kind] += beta * f * photon.power * (k * self.inv_photons);
        };
        if let Some(tree) = &map.tree {
            let mut nearest = Vec::with_capacity(m.knn);
            tree.nearest(si.p, m.knn, f32::INFINITY, &mut nearest);
            // The radius is the k-th nearest photon's distance (the first of the list).
            if let Some(&(r2, _)) = nearest.first() {
                for &(d2, i) in &nearest {
                    add(&map.photons[i as usize], d2, r2);
                }
            }
        } else if let Some(grid) = &map.grid {
            let r2 = map.radius * map.radius;
            grid.query(si.p, |i| {
                let photon = &map.photons[i];
                add(photon, (photon.p - si.p).length_squared(), r2);
            });
        }
        sum
    }
}

impl CameraPhase for PhotonPass<'_> {
    fn radiance(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        sampler: &mut Sampler,
        out: &mut [Color],
    ) {
        crate::simd::with_avx2(
            #[inline(always)]
            || self.gather(tracer, sample, sampler, out),
        )
    }
}

impl PhotonPass<'_> {
    /// The camera sample's estimate: the specular chain to the first diffuse vertex, then
    /// the direct, caustic and indirect light there. Run in the AVX2 build
    /// ([`crate::simd::with_avx2`]): in the baseline build the density estimates' grid lookups
    /// called libm's `floorf`, and were a fifth of `photon`'s time outside any AVX2 code.
    #[inline(always)]
    fn gather(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        sampler: &mut Sampler,
        out: &mut [Color],
    ) {
        let m = self.mapper;
        let mut seen = Color::ZERO;
        let gather = first_diffuse_vertex(
            tracer,
            sampler,
            sample.origin,
            sample.dir,
            m.max_depth,
            &mut seen,
        );
        out[IMAGE] += seen;
        out[KINDS] += seen;
        let Some(g) = gather else { return };
        // Direct, caustic and indirect light at x.
        let mut layers = [Color::ZERO; 3];
        if (m.direct_by_light_samples || m.final_gather > 0) && g.length < m.max_depth {
            let [u_select, u_light, u_bsdf, u_choices]: [Vec2; 4] = sampler.next_2d_array();
            layers[0] += direct_lighting(
                tracer,
                &g.si,
                g.wo,
                g.beta,
                u_select,
                u_light,
                u_choices.x,
                u_bsdf,
            );
        }
        if let Some(caustic) = &self.caustic {
            let e = self.estimate(caustic, &g.si, g.wo, g.beta, g.length);
            layers[1] += e[0] + e[1] + e[2];
        }
        if m.final_gather > 0 {
            // Jensen's final gather: the global map read where gather rays land, one bounce on.
            let n = m.final_gather;
            for _ in 0..n {
                let [u_choices, u_dir]: [Vec2; 2] = sampler.next_2d_array();
                let Some(s) =
                    g.si.sample(g.wo, u_choices.x, u_dir, TransportMode::Radiance)
                else {
                    continue;
                };
                let beta = g.beta * s.weight / n as f32;
                let mut ignored = Color::ZERO; // light seen by a gather ray is direct light at x
                let Some(y) = first_diffuse_vertex(
                    tracer,
                    sampler,
                    g.si.spawn_origin(s.wi),
                    s.wi,
                    m.max_depth.saturating_sub(g.length),
                    &mut ignored,
                ) else {
                    continue;
                };
                let e = self.estimate(
                    &self.global,
                    &y.si,
                    y.wo,
                    beta * y.beta,
                    g.length + y.length,
                );
                layers[2] += e[0] + e[1] + e[2];
            }
        } else {
            let e = self.estimate(&self.global, &g.si, g.wo, g.beta, g.length);
            for (l, e) in layers.iter_mut().zip(e) {
                *l += e;
            }
        }
        for (k, l) in layers.iter().enumerate() {
            out[IMAGE] += *l;
            out[KINDS + k] += *l;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each kernel integrates to one over the disc (midpoint rule in rings), and vanishes
    /// beyond it: the normalisation derived in `Kernel`'s comment.
    #[test]
    fn kernels_integrate_to_one_over_the_disc() {
        for kernel in [Kernel::Disc, Kernel::Cone, Kernel::Gaussian] {
            for r in [1e-3f32, 0.5, 20.0] {
                let n = 20_000;
                let mut sum = 0.0f64;
                for k in 0..n {
                    let d = (k as f32 + 0.5) / n as f32 * r;
                    let ring = 2.0 * PI * d * (r / n as f32);
                    sum += (kernel.weight(d * d, r * r) * ring) as f64;
                }
                assert!((sum - 1.0).abs() < 1e-3, "{kernel:?} r {r}: {sum}");
                assert_eq!(kernel.weight(1.01 * r * r, r * r), 0.0);
            }
        }
    }

    /// r²_{i+1} = r²_i (i + α)/(i + 1): α = 1 keeps the radius, and r² ∝ i^(α−1) in the long run.
    #[test]
    fn radius_schedule() {
        assert_eq!(radius_at(0.5, 1.0, 1000), 0.5);
        let (a, b) = (
            radius_at(1.0, 2.0 / 3.0, 10_000),
            radius_at(1.0, 2.0 / 3.0, 20_000),
        );
        let exponent = ((b * b) / (a * a)).ln() / 2f32.ln();
        assert!((exponent - (2.0 / 3.0 - 1.0)).abs() < 1e-3, "{exponent}");
    }
}
