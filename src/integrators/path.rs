//! The forward path-tracing family, one random walk from the camera with three ways of
//! finding light (Veach 1997, ch. 9; pbrt-v4 §13.1–13.4):
//!
//! - `naive`: emission counts only when a BSDF-sampled ray hits a light (delta lights are
//!   therefore invisible to it).
//! - `nee`: next event estimation. Direct light comes only from light samples; a BSDF-sampled
//!   ray that hits a light after a non-specular bounce is discarded, while one seen directly or
//!   through specular bounces (which light sampling cannot reach) still counts.
//! - `mis`: both strategies at every non-specular vertex, combined by multiple importance
//!   sampling with the balance or power heuristic (Veach eqs. 9.12, 9.13), or by fixed weights:
//!   `fixed:W` gives the BSDF strategy W and light sampling 1 − W wherever both can produce a
//!   path (W = 0.5 is the plain average; W = 0 and 1 keep one strategy only).
//!
//! `mis` also writes its strategies as layers: weighted (they sum to the image) and unweighted
//! (the BSDF one alone is what `naive` computes, the light one alone what `nee` computes; each
//! converges to the image on its own). Paths that only one strategy can make (lights seen
//! directly or through specular chains, delta lights) have weight 1 in their strategy's layers.

use super::params::{common_params, Heuristic, ParamKind, ParamSpec, ParamValues};
use super::{CameraPhase, Integrator, IntegratorInfo};
use crate::accel::NO_TRIANGLE;
use crate::bsdf::TransportMode;
use crate::interaction::SurfaceInteraction;
use crate::light::{pdf_li, sample_li};
use crate::math::luminance;
use crate::pass::{CameraSample, LightPhase};
use crate::sampler::{Sampler, SamplerKind};
use crate::tracer::Tracer;
use crate::Color;
use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Strategy {
    Naive,
    Nee,
    Mis(Heuristic),
}

pub struct PathTracer {
    pub strategy: Strategy,
    pub max_depth: u32,
    pub rr_depth: u32,
}

/// Layer indices of `mis`.
const IMAGE: usize = 0;
const BSDF_WEIGHTED: usize = 1;
const LIGHT_WEIGHTED: usize = 2;
const BSDF_UNWEIGHTED: usize = 3;
const LIGHT_UNWEIGHTED: usize = 4;

fn heuristic_param() -> ParamSpec {
    ParamSpec {
        name: "heuristic",
        kind: ParamKind::Heuristic,
        default: "balance",
        help: "how BSDF and light samples share a path: balance, power, or fixed:W (W to the BSDF strategy)",
    }
}

pub static INTEGRATORS: [IntegratorInfo; 3] = [
    IntegratorInfo {
        name: "naive",
        summary: "forward path tracing: light found only by BSDF-sampled rays hitting emitters",
        params: common_params,
        build: |p| Box::new(PathTracer::from_params(Strategy::Naive, p)),
    },
    IntegratorInfo {
        name: "nee",
        summary: "path tracing with next event estimation: direct light only from light samples",
        params: common_params,
        build: |p| Box::new(PathTracer::from_params(Strategy::Nee, p)),
    },
    IntegratorInfo {
        name: "mis",
        summary: "path tracing combining BSDF and light sampling by multiple importance sampling",
        params: || {
            let mut p = common_params();
            p.push(heuristic_param());
            p
        },
        build: |p| {
            Box::new(PathTracer::from_params(
                Strategy::Mis(p.heuristic("heuristic")),
                p,
            ))
        },
    },
];

impl PathTracer {
    pub fn from_params(strategy: Strategy, p: &ParamValues) -> Self {
        PathTracer {
            strategy,
            max_depth: p.int("max_depth").max(1) as u32,
            rr_depth: p.int("rr_depth").max(1) as u32,
        }
    }

    /// The weight of the strategy with density `pdf_this` against the other's `pdf_other`;
    /// `this_is_bsdf` says which side of a fixed weight it takes.
    #[inline]
    pub fn mis_weight(h: Heuristic, pdf_this: f32, pdf_other: f32, this_is_bsdf: bool) -> f32 {
        if pdf_other <= 0.0 {
            return 1.0; // only this strategy can make the path
        }
        match h {
            Heuristic::Balance => ratio_weight(pdf_other / pdf_this, 1),
            Heuristic::Power => ratio_weight(pdf_other / pdf_this, 2),
            Heuristic::Fixed(w) => {
                if this_is_bsdf {
                    w
                } else {
                    1.0 - w
                }
            }
        }
    }
}

impl Integrator for PathTracer {
    fn layers(&self) -> Vec<String> {
        match self.strategy {
            Strategy::Mis(_) => [
                "image",
                "weighted/bsdf",
                "weighted/light",
                "unweighted/bsdf",
                "unweighted/light",
            ]
            .map(String::from)
            .to_vec(),
            _ => vec!["image".to_string()],
        }
    }

    fn begin_pass<'a>(&'a self, _: &LightPhase<'a>) -> Option<Box<dyn CameraPhase + 'a>> {
        Some(Box::new(self))
    }
}

impl CameraPhase for PathTracer {
    fn radiance(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        sampler: &mut Sampler,
        out: &mut [Color],
    ) {
        let (origin, dir, skip) = (sample.origin, sample.dir, NO_TRIANGLE);
        crate::simd::with_avx2(
            #[inline(always)]
            || self.walk(tracer, origin, dir, skip, sampler, out),
        )
    }
}

impl PathTracer {
    /// The random walk itself (see the module comment).
    #[inline(always)]
    fn walk(
        &self,
        tracer: &mut Tracer,
        origin: Vec3,
        dir: Vec3,
        skip: u32,
        sampler: &mut Sampler,
        out: &mut [Color],
    ) {
        let scene = tracer.scene;
        let layers = out.len() > 1;
        let mut beta = Color::ONE;
        // Product of η² over the refractions so far: β·eta_scale is the throughput Russian
        // roulette should judge, without radiance's 1/η² compression inside glass.
        let mut eta_scale = 1.0f32;
        let (mut origin, mut dir, mut skip) = (origin, dir, skip);
        // The previous vertex, for the MIS weight of emission found by BSDF sampling.
        let mut prev_specular = true;
        let mut prev_pdf = 0.0f32;
        let mut prev_p = origin;
        let mut depth = 1u32; // segments of the path so far, counting the ray about to be traced

        // Same dimension layout at every vertex, whichever branches run: the two 2D warps get
        // their own Sobol pairs; the discrete choices share one. Each vertex's numbers are
        // drawn one vertex ahead: they do not depend on the path, and a Sobol draw is a long
        // chain of dependent multiplies that then runs while the ray is traced instead of
        // stalling the vertex that needs it.
        let mut u_vertex: [_; 4] = sampler.next_2d_array();
        while let Some(hit) = tracer.intersect(origin, dir, skip) {
            let si = SurfaceInteraction::from_hit(scene, &hit);
            let wo = -dir;
            let [u_light, u_dir, u_light_select, u_choices] = u_vertex;
            u_vertex = sampler.next_2d_array();
            let (u_lobe, u_rr) = (u_choices.x, u_choices.y);

            // Emission found by the BSDF-sampled ray that reached this point.
            let light_index = scene.triangle_light[hit.triangle as usize];
            if light_index != u32::MAX && wo.dot(si.ng) > 0.0 {
                let le = beta * scene.emission(hit.triangle, si.uv);
                match self.strategy {
                    Strategy::Naive => out[IMAGE] += le,
                    Strategy::Nee => {
                        if prev_specular {
                            out[IMAGE] += le;
                        }
                    }
                    Strategy::Mis(h) => {
                        let w = if prev_specular {
                            1.0
                        } else {
                            let pdf_light = pdf_li(scene, prev_p, hit.triangle, si.p);
                            Self::mis_weight(h, prev_pdf, pdf_light, true)
                        };
                        out[IMAGE] += w * le;
                        if layers {
                            out[BSDF_WEIGHTED] += w * le;
                            out[BSDF_UNWEIGHTED] += le;
                            if prev_specular {
                                out[LIGHT_UNWEIGHTED] += le;
                            }
                        }
                    }
                }
            }
            if depth >= self.max_depth {
                break;
            }

            // Next event estimation: one light sample, a path one segment longer.
            let connectable = !si.bsdf.is_delta();
            if connectable && self.strategy != Strategy::Naive {
                if let Some(ls) = sample_li(scene, si.p, u_light_select, u_light) {
                    let (f, pdf_bsdf) = si.eval_cos_and_pdf(wo, ls.wi, TransportMode::Radiance);
                    if f.max_element() > 0.0 && ls.li.max_element() > 0.0 && ls.pdf > 0.0 {
                        let from = si.spawn_origin(ls.wi);
                        if !tracer.light_occluded(from, hit.triangle, &ls) {
                            let contribution = beta * f * ls.li / ls.pdf;
                            match self.strategy {
                                Strategy::Mis(h) => {
                                    let w = if ls.delta {
                                        1.0
                                    } else {
                                        Self::mis_weight(h, ls.pdf, pdf_bsdf, false)
                                    };
                                    out[IMAGE] += w * contribution;
                                    if layers {
                                        out[LIGHT_WEIGHTED] += w * contribution;
                                        out[LIGHT_UNWEIGHTED] += contribution;
                                    }
                                }
                                _ => out[IMAGE] += contribution,
                            }
                        }
                    }
                }
            }

            // Continue the walk by sampling the BSDF.
            let Some(s) = si.sample(wo, u_lobe, u_dir, TransportMode::Radiance) else {
                break;
            };
            beta *= s.weight;
            eta_scale *= s.eta * s.eta;
            prev_specular = s.delta;
            prev_pdf = s.pdf;
            prev_p = si.p;
            origin = si.spawn_origin(s.wi);
            dir = s.wi;
            skip = hit.triangle;
            depth += 1;

            // Russian roulette (pbrt-v4 §13.1.5): survive with probability min(max β·η², 0.95).
            if depth > self.rr_depth {
                let survive = (beta.max_element() * eta_scale).min(0.95);
                if u_rr >= survive {
                    break;
                }
                beta /= survive;
            }
            if !(luminance(beta) > 0.0) {
                break;
            }
        }
    }
}

/// Direct light at the non-specular vertex `si` (reached from `wo` with throughput `beta`)
/// by `mis`'s two strategies under the balance heuristic: one light sample (`u_select`,
/// `u_light`) and one BSDF sample (`u_lobe`, `u_dir`) whose ray may land on an emitter. The
/// gather-point methods (`vpl`, `photon`) take their direct light this way.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn direct_lighting(
    tracer: &mut Tracer,
    si: &SurfaceInteraction,
    wo: Vec3,
    beta: Color,
    u_select: glam::Vec2,
    u_light: glam::Vec2,
    u_lobe: f32,
    u_dir: glam::Vec2,
) -> Color {
    let scene = tracer.scene;
    let mut l = Color::ZERO;
    if let Some(ls) = sample_li(scene, si.p, u_select, u_light) {
        let (f, pdf_bsdf) = si.eval_cos_and_pdf(wo, ls.wi, TransportMode::Radiance);
        if f.max_element() > 0.0 && ls.li.max_element() > 0.0 && ls.pdf > 0.0 {
            let from = si.spawn_origin(ls.wi);
            if !tracer.light_occluded(from, si.triangle, &ls) {
                let w = if ls.delta {
                    1.0
                } else {
                    PathTracer::mis_weight(Heuristic::Balance, ls.pdf, pdf_bsdf, false)
                };
                l += w * beta * f * ls.li / ls.pdf;
            }
        }
    }
    if let Some(s) = si.sample(wo, u_lobe, u_dir, TransportMode::Radiance) {
        if let Some(hit) = tracer.intersect(si.spawn_origin(s.wi), s.wi, si.triangle) {
            let ng = scene.geometric_normals[hit.triangle as usize];
            if scene.triangle_light[hit.triangle as usize] != u32::MAX && ng.dot(s.wi) < 0.0 {
                let q = SurfaceInteraction::from_hit(scene, &hit);
                let w = if s.delta {
                    1.0 // a light sample cannot make this path
                } else {
                    let pdf_light = pdf_li(scene, si.p, hit.triangle, q.p);
                    PathTracer::mis_weight(Heuristic::Balance, s.pdf, pdf_light, true)
                };
                l += w * beta * s.weight * scene.emission(hit.triangle, q.uv);
            }
        }
    }
    l
}

/// The balance (β = 1) or power (β = 2) heuristic weight p^β / (p^β + q^β) written as
/// 1 / (1 + r^β) with r = q / p, so that huge or tiny densities neither overflow nor
/// underflow: p = ∞ against a finite q gives 1 (not ∞/∞), p = q = 10³⁸ gives ½ each (their
/// sum would overflow and leave both weights 0), p = 0 gives 0. When both densities are
/// infinite (or both zero) the ratio is undefined and both strategies get ½, so the two
/// weights of a path still sum to one.
#[inline]
pub fn ratio_weight(r: f32, beta: i32) -> f32 {
    if r.is_nan() {
        return 0.5;
    }
    let rb = if beta == 1 { r } else { r * r };
    if rb.is_finite() {
        1.0 / (1.0 + rb)
    } else {
        0.0
    }
}

/// The sampler a parameter set asks for.
pub fn sampler_kind(p: &ParamValues) -> SamplerKind {
    SamplerKind::parse(p.get("sampler")).unwrap_or(SamplerKind::Sobol)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both heuristics at the ends of f32: the two weights of a path are finite, in [0, 1] and
    /// sum to one, and an infinite or overwhelming density takes all the weight.
    #[test]
    fn heuristics_hold_at_overflow_and_zero() {
        let values = [
            0.0,
            1e-38,
            1e-30,
            1.0,
            3.0,
            1e30,
            1e38,
            f32::MAX,
            f32::INFINITY,
        ];
        for h in [Heuristic::Balance, Heuristic::Power] {
            for &p in &values {
                for &q in &values {
                    let a = PathTracer::mis_weight(h, p, q, true);
                    let b = PathTracer::mis_weight(h, q, p, false);
                    let label = format!("{h:?} p {p:e} q {q:e}: {a} + {b}");
                    assert!(
                        (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b),
                        "{label}"
                    );
                    if p > 0.0 && q > 0.0 {
                        assert!((a + b - 1.0).abs() < 1e-6, "{label}");
                    }
                }
            }
            let w = |p, q| PathTracer::mis_weight(h, p, q, true);
            assert_eq!(w(f32::INFINITY, 1.0), 1.0);
            assert_eq!(w(1.0, f32::INFINITY), 0.0);
            assert_eq!(w(1e38, 1e38), 0.5);
            assert_eq!(w(f32::MAX, f32::MAX), 0.5);
            assert_eq!(w(f32::INFINITY, f32::INFINITY), 0.5);
            assert_eq!(w(0.0, 1.0), 0.0);
            assert_eq!(w(1.0, 0.0), 1.0);
            assert_eq!(w(0.0, 0.0), 1.0); // only this strategy can make the path
        }
        // The balance heuristic is p / (p + q) where that does not overflow.
        let w = PathTracer::mis_weight(Heuristic::Balance, 3.0, 1.0, true);
        assert!((w - 0.75).abs() < 1e-7);
        let w = PathTracer::mis_weight(Heuristic::Power, 3.0, 1.0, true);
        assert!((w - 0.9).abs() < 1e-7);
    }
}
