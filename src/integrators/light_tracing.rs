//! `light`: light tracing, or particle tracing (Veach 1997 §10.2's t = 1 strategy alone; Arvo
//! and Kirk 1990): every pass traces one light sub-path per pixel from the lights (chosen by
//! power) and joins each of its non-specular vertices to the camera, splatting the
//! contribution with the camera's importance where it lands. Lights seen straight from the
//! camera are the one camera-side term it adds (a camera ray that lands on an emitter), so it
//! converges to the same image as `mis` wherever no camera path passes a specular surface;
//! and it alone of the unidirectional methods renders caustics from point lights.
//!
//! What it cannot render: anything seen through a mirror or glass (a specular vertex cannot
//! be joined to the camera), and lights seen by reflection.

use super::params::{common_params, ParamValues};
use super::{CameraPhase, Integrator, IntegratorInfo};
use crate::accel::NO_TRIANGLE;
use crate::interaction::SurfaceInteraction;
use crate::light::EmitterFootprint;
use crate::pass::{CameraSample, LightPhase};
use crate::path_vertex::{
    connect_to_camera, trace_light_subpath, MisConstants, Roulette, WalkSettings,
};
use crate::sampler::Sampler;
use crate::tracer::Tracer;
use crate::Color;

pub struct LightTracer {
    pub max_depth: u32,
    pub rr_depth: u32,
}

pub static INFO: IntegratorInfo = IntegratorInfo {
    name: "light",
    summary: "light tracing: paths from the lights, each vertex joined to the camera and splatted",
    params: common_params,
    build: |p: &ParamValues| {
        Box::new(LightTracer {
            max_depth: p.int("max_depth").max(1) as u32,
            rr_depth: p.int("rr_depth").max(1) as u32,
        })
    },
};

impl Integrator for LightTracer {
    fn layers(&self) -> Vec<String> {
        vec!["image".into()]
    }

    fn begin_pass<'a>(&'a self, phase: &LightPhase<'a>) -> Option<Box<dyn CameraPhase + 'a>> {
        let count = phase.pixel_count();
        // No other strategy: every connection counts whole (its MIS weight is not used).
        let walk = WalkSettings {
            view: phase.view,
            max_depth: self.max_depth,
            rr_depth: self.rr_depth,
            roulette: Roulette::Throughput,
            mis: MisConstants::new(1, count, false, false, 0.0),
        };
        phase.trace::<()>(count, |ctx, _| {
            trace_light_subpath(
                ctx.tracer,
                ctx.sampler,
                &walk,
                // Inlined into the walk's AVX2 build: left out of line by LLVM, this closure
                // ran the baseline build (19% of `light`'s time).
                #[inline(always)]
                |tracer, v, si| {
                    if let Some((raster, c)) = connect_to_camera(tracer, &walk, v, si, |raster| {
                        ctx.splats.prefetch(0, raster)
                    }) {
                        ctx.splats.splat(0, raster, c.value);
                    }
                },
            );
        })?;
        Some(Box::new(LightsSeenDirectly {
            footprint: EmitterFootprint::new(phase.scene, &phase.view),
        }))
    }
}

/// The camera phase: lights seen directly, paths of one segment, which no light sub-path
/// joined to the camera makes. Its camera ray is traced only where an emitter's projection
/// may lie ([`EmitterFootprint`]): elsewhere it could find nothing to add.
struct LightsSeenDirectly {
    footprint: EmitterFootprint,
}

impl CameraPhase for LightsSeenDirectly {
    /// Away from every emitter's footprint the pass does not even draw the camera sample (its
    /// Sobol hashing and ray set-up were 4.8% of `light`'s time on `cornell-box` in `perf`,
    /// spent on the 97% of pixels that trace nothing).
    #[inline(always)]
    fn may_contribute(&self, x: u32, y: u32) -> bool {
        self.footprint.pixel_may_see_emitter(x, y)
    }

    fn radiance(
        &self,
        tracer: &mut Tracer,
        sample: &CameraSample,
        _: &mut Sampler,
        out: &mut [Color],
    ) {
        if !self.footprint.may_see_emitter(sample.raster) {
            return;
        }
        let scene = tracer.scene;
        if let Some(hit) = tracer.intersect(sample.origin, sample.dir, NO_TRIANGLE) {
            if scene.triangle_light[hit.triangle as usize] != u32::MAX
                && scene.geometric_normals[hit.triangle as usize].dot(sample.dir) < 0.0
            {
                let si = SurfaceInteraction::from_hit(scene, &hit);
                out[0] += scene.emission(hit.triangle, si.uv);
            }
        }
    }
}
