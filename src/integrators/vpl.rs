//! `vpl`: instant radiosity (Keller, "Instant Radiosity", SIGGRAPH 1997). Each pass traces
//! `vpls` light sub-paths and turns every non-specular vertex up to `vpl_depth` segments from
//! the light into a virtual point light carrying the power that reached it. Camera paths
//! follow mirrors and glass to their first non-specular vertex x; there, direct light comes
//! from the lights themselves (a light sample and a BSDF sample under MIS, as `mis`), and
//! indirect light from every VPL y, each joined to x with a shadow ray:
//!
//!   L(x → camera) += β · f(x) |cos θx| · f(y) |cos θy| / |x − y|² · Φ(y) / N,
//!
//! Φ(y) the VPL's throughput from the light and N the light sub-paths of the pass. A fresh
//! set every pass, averaged: the image converges.
//!
//! The geometry term G = |cos θx||cos θy| / |x − y|² is unbounded where x and y come close
//! (the splotches of a few bright VPLs in corners). `clamp` b bounds it, G ← min(G, b), which
//! darkens exactly those short-range exchanges; `compensate` adds them back, as Kollig and
//! Keller ("Illumination in the Presence of Weak Singularities", 2004) do: a BSDF-sampled ray
//! from x to the surface y it meets carries the clamped-away fraction max(0, 1 − b/G(x, y)) of
//! the light y reflects towards x, itself estimated by the same method at y (direct light,
//! clamped VPLs, and compensation again), so the sum is the unclamped estimate's expectation.
//! `occlusion` off skips the VPLs' shadow rays, to show why they matter (light through walls).
//!
//! Layers: direct, VPL indirect (clamped), compensation.

use super::params::{common_params, ParamKind, ParamSpec, ParamValues};
use super::path::direct_lighting;
use super::{CameraPhase, Integrator, IntegratorInfo};
use crate::bsdf::TransportMode;
use crate::interaction::SurfaceInteraction;
use crate::pass::{CameraSample, LightPhase};
use crate::path_vertex::{
    first_diffuse_vertex, trace_light_subpath, LightVertex, MisConstants, Roulette, WalkSettings,
};
use crate::sampler::Sampler;
use crate::tracer::Tracer;
use crate::Color;
use glam::{Vec2, Vec3};

pub struct Vpl {
    pub vpls: usize,
    pub vpl_depth: u32,
    /// Bound on the geometry term, in 1/m² (0: none).
    pub clamp: f32,
    pub compensate: bool,
    pub occlusion: bool,
    pub max_depth: u32,
    pub rr_depth: u32,
}

pub static INFO: IntegratorInfo = IntegratorInfo {
    name: "vpl",
    summary: "instant radiosity: light sub-paths leave virtual point lights that light every pixel",
    params: || {
        let mut p = common_params();
        p.push(ParamSpec {
            name: "vpls",
            kind: ParamKind::Int {
                min: 1,
                max: 1_000_000,
            },
            default: "1024",
            help: "light sub-paths traced per pass; each non-specular vertex becomes a VPL",
        });
        p.push(ParamSpec {
            name: "vpl_depth",
            kind: ParamKind::Int {
                min: 1,
                max: 100_000,
            },
            default: "64",
            help: "VPLs at most this many segments from the light (1: one-bounce indirect light only; default: as deep as max_depth allows)",
        });
        p.push(ParamSpec {
            name: "clamp",
            kind: ParamKind::Float { min: 0.0, max: 1e9 },
            default: "0",
            help: "bound on the geometry term cos·cos/d² in 1/m² (0: none): no splotches, dark corners",
        });
        p.push(ParamSpec {
            name: "compensate",
            kind: ParamKind::Choice(&["off", "on"]),
            default: "off",
            help: "add back what clamping removed (Kollig and Keller 2004), by BSDF-sampled paths",
        });
        p.push(ParamSpec {
            name: "occlusion",
            kind: ParamKind::Choice(&["on", "off"]),
            default: "on",
            help: "shadow rays to the VPLs (off: light leaks through walls)",
        });
        p
    },
    build: |p: &ParamValues| {
        Box::new(Vpl {
            vpls: p.int("vpls").max(1) as usize,
            vpl_depth: p.int("vpl_depth").max(1) as u32,
            clamp: p.float("clamp") as f32,
            compensate: p.get("compensate") == "on",
            occlusion: p.get("occlusion") != "off",
            max_depth: p.int("max_depth").max(1) as u32,
            rr_depth: p.int("rr_depth").max(1) as u32,
        })
    },
};

const IMAGE: usize = 0;
const DIRECT: usize = 1;
const INDIRECT: usize = 2;
const COMPENSATION: usize = 3;

/// A virtual point light: the light vertex and its surface, rebuilt once per pass.
struct VirtualLight {
    v: LightVertex,
    si: SurfaceInteraction,
}

struct VplPass<'a> {
    vpl: &'a Vpl,
    lights: Vec<VirtualLight>,
    /// 1/N: the light sub-paths of this pass share their power.
    inv_paths: f32,
}

impl Integrator for Vpl {
    fn layers(&self) -> Vec<String> {
        ["image", "vpl/direct", "vpl/indirect", "vpl/compensation"]
            .map(String::from)
            .to_vec()
    }

    fn begin_pass<'a>(&'a self, phase: &LightPhase<'a>) -> Option<Box<dyn CameraPhase + 'a>> {
        let walk = WalkSettings {
            view: phase.view,
            max_depth: self.max_depth,
            rr_depth: self.rr_depth,
            roulette: Roulette::Throughput,
            mis: MisConstants::new(1, self.vpls, false, false, 0.0),
        };
        // A VPL y lights x over one more segment, and x is at least one from the camera.
        let longest = self.vpl_depth.min(self.max_depth.saturating_sub(2));
        let mut paths = phase.trace(self.vpls, |ctx, store| {
            trace_light_subpath(ctx.tracer, ctx.sampler, &walk, |_, v, si| {
                if v.length <= longest {
                    store.push(VirtualLight { v: *v, si: *si });
                }
            });
        })?;
        Some(Box::new(VplPass {
            vpl: self,
            lights: std::mem::take(&mut paths.items),
            inv_paths: 1.0 / self.vpls as f32,
        }))
    }
}

impl VplPass<'_> {
    /// Light from every VPL reflected at x (reached from `wo` with throughput `beta`, `length`
    /// segments from the camera) towards the camera, with the geometry term clamped. Inlined
    /// always, into [`VplPass::shade`]'s AVX2 build.
    #[inline(always)]
    fn gather(
        &self,
        tracer: &mut Tracer,
        si: &SurfaceInteraction,
        wo: Vec3,
        beta: Color,
        length: u32,
    ) -> Color {
        let vpl = self.vpl;
        let mut sum = Color::ZERO;
        for light in &self.lights {
            let v = &light.v;
            if length + 1 + v.length > vpl.max_depth {
                continue;
            }
            let d = v.p - si.p;
            let dist2 = d.length_squared();
            if !(dist2 > 0.0) {
                continue;
            }
            let dir = d / dist2.sqrt();
            let f_x = si.eval_cos(wo, dir, TransportMode::Radiance);
            if !(f_x.max_element() > 0.0) {
                continue;
            }
            let f_y = light.si.eval_cos(v.wo, -dir, TransportMode::Importance);
            if !(f_y.max_element() > 0.0) {
                continue;
            }
            let mut c = beta * f_x * f_y * v.beta * (self.inv_paths / dist2);
            if vpl.clamp > 0.0 {
                let g = si.shading.z.dot(dir).abs() * light.si.shading.z.dot(dir).abs() / dist2;
                if g > vpl.clamp {
                    c *= vpl.clamp / g;
                }
            }
            if vpl.occlusion
                && tracer.occluded(
                    si.spawn_origin(dir),
                    light.si.spawn_origin(-dir),
                    si.triangle,
                    v.triangle,
                )
            {
                continue;
            }
            sum += c;
        }
        sum
    }

    /// Kollig and Keller's compensation at x: BSDF-sampled bounces, each carrying the fraction
    /// max(0, 1 − b/G) that clamping took from the light the surface it meets reflects back.
    #[inline(always)]
    fn compensation(
        &self,
        tracer: &mut Tracer,
        sampler: &mut Sampler,
        mut si: SurfaceInteraction,
        mut wo: Vec3,
        mut beta: Color,
        mut length: u32,
    ) -> Color {
        let (scene, vpl) = (tracer.scene, self.vpl);
        let mut sum = Color::ZERO;
        while length + 2 <= vpl.max_depth {
            let [u_choices, u_dir, u_select, u_light]: [Vec2; 4] = sampler.next_2d_array();
            let Some(s) = si.sample(wo, u_choices.x, u_dir, TransportMode::Radiance) else {
                break;
            };
            let Some(hit) = tracer.intersect(si.spawn_origin(s.wi), s.wi, si.triangle) else {
                break;
            };
            let y = SurfaceInteraction::from_hit(scene, &hit);
            if y.bsdf.is_delta() {
                break; // no VPL lights a specular surface: nothing was clamped there
            }
            let g = si.shading.z.dot(s.wi).abs() * y.shading.z.dot(s.wi).abs() / (hit.t * hit.t);
            let residual = (1.0 - vpl.clamp / g).max(0.0);
            if !(residual > 0.0) {
                break;
            }
            beta *= s.weight * residual;
            length += 1;
            let [u_bsdf, u_lobe]: [Vec2; 2] = sampler.next_2d_array();
            sum += direct_lighting(tracer, &y, -s.wi, beta, u_select, u_light, u_lobe.x, u_bsdf);
            sum += self.gather(tracer, &y, -s.wi, beta, length);
            // Russian roulette on what the residual left (it is below one per bounce).
            let survive = (s.weight * residual).max_element().min(1.0);
            if !(u_choices.y < survive) {
                break;
            }
            beta /= survive;
            si = y;
            wo = -s.wi;
        }
        sum
    }
}

impl CameraPhase for VplPass<'_> {
    fn radiance(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        sampler: &mut Sampler,
        out: &mut [Color],
    ) {
        crate::simd::with_avx2(
            #[inline(always)]
            || self.shade(tracer, sample, sampler, out),
        )
    }
}

impl VplPass<'_> {
    /// The camera sample's estimate: the specular chain to the first diffuse vertex, then
    /// direct light, the VPLs' light and the clamping's compensation there. Run in the AVX2
    /// build ([`crate::simd::with_avx2`]): in the baseline build the loop over the VPLs (a BSDF
    /// evaluation at both ends of every connection) was 47% of `vpl`'s time.
    #[inline(always)]
    fn shade(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        sampler: &mut Sampler,
        out: &mut [Color],
    ) {
        let vpl = self.vpl;
        let mut seen = Color::ZERO;
        let gather = first_diffuse_vertex(
            tracer,
            sampler,
            sample.origin,
            sample.dir,
            vpl.max_depth,
            &mut seen,
        );
        out[IMAGE] += seen;
        out[DIRECT] += seen;
        let Some(g) = gather else { return };
        if g.length >= vpl.max_depth {
            return;
        }
        let [u_select, u_light, u_bsdf, u_choices]: [Vec2; 4] = sampler.next_2d_array();
        let direct = direct_lighting(
            tracer,
            &g.si,
            g.wo,
            g.beta,
            u_select,
            u_light,
            u_choices.x,
            u_bsdf,
        );
        out[IMAGE] += direct;
        out[DIRECT] += direct;
        let indirect = self.gather(tracer, &g.si, g.wo, g.beta, g.length);
        out[IMAGE] += indirect;
        out[INDIRECT] += indirect;
        if vpl.compensate && vpl.clamp > 0.0 {
            let c = self.compensation(tracer, sampler, g.si, g.wo, g.beta, g.length);
            out[IMAGE] += c;
            out[COMPENSATION] += c;
        }
    }
}
