//! One progressive pass: every pixel of every band gets one more camera sample, bands in
//! parallel on the session's thread pool, each band locked by the one thread rendering it.
//! A cancel flag is looked at before each band, so a stop waits at most one band's work.

use crate::accel::{Hit, NO_TRIANGLE};
use crate::film::Film;
use crate::integrators::Integrator;
use crate::sampler::{Sampler, SamplerKind};
use crate::scene::Scene;
use crate::Color;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Ray and sample counts, kept per thread and summed after each band.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    pub closest: u64,
    pub shadow: u64,
}

impl RayCounts {
    pub fn total(&self) -> u64 {
        self.closest + self.shadow
    }
}

/// One traced query, as recorded for the benchmark's replay of an integrator's own rays.
#[derive(Clone, Copy, Debug)]
pub struct LoggedRay {
    pub origin: Vec3,
    pub dir: Vec3,
    pub t_max: f32,
    pub skip: [u32; 2],
    pub shadow: bool,
}

/// The scene's ray queries, counted (and optionally recorded).
pub struct Tracer<'a> {
    pub scene: &'a Scene,
    pub counts: RayCounts,
    /// When set, every query is appended here (benchmarks only).
    pub log: Option<Vec<LoggedRay>>,
}

impl<'a> Tracer<'a> {
    pub fn new(scene: &'a Scene) -> Self {
        Tracer {
            scene,
            counts: RayCounts::default(),
            log: None,
        }
    }

    #[inline]
    pub fn intersect(&mut self, origin: Vec3, dir: Vec3, skip: u32) -> Option<Hit> {
        self.counts.closest += 1;
        if let Some(log) = &mut self.log {
            log.push(LoggedRay {
                origin,
                dir,
                t_max: f32::INFINITY,
                skip: [skip, skip],
                shadow: false,
            });
        }
        self.scene.accel.intersect(origin, dir, f32::INFINITY, skip)
    }

    /// True if the segment from `from` to `to` is blocked; the two triangles are skipped.
    #[inline]
    pub fn occluded(&mut self, from: Vec3, to: Vec3, skip_from: u32, skip_to: u32) -> bool {
        self.counts.shadow += 1;
        // Parametric on the unnormalised direction: t = 1 is the end point (pbrt-v4's SpawnRayTo),
        // stopping short of it by the same few ulps that `offset_origin` keeps off a surface,
        // so an occluder a millimetre from a distant light still casts its shadow.
        let dir = to - from;
        let margin = crate::accel::surface_offset(to) / dir.length().max(1e-30);
        let t_max = 1.0 - margin.min(0.5);
        if let Some(log) = &mut self.log {
            log.push(LoggedRay {
                origin: from,
                dir,
                t_max,
                skip: [skip_from, skip_to],
                shadow: true,
            });
        }
        self.scene
            .accel
            .occluded(from, dir, t_max, skip_from, skip_to)
    }
}

/// What a render pass needs besides the film.
pub struct PassContext<'a> {
    pub scene: &'a Scene,
    pub integrator: &'a dyn Integrator,
    pub camera: crate::camera::Camera,
    pub sampler: SamplerKind,
    pub seed: u64,
}

/// Running totals shared by the pass workers.
#[derive(Default)]
pub struct PassTotals {
    pub samples: AtomicU64,
    pub closest_rays: AtomicU64,
    pub shadow_rays: AtomicU64,
}

/// Renders pass number `pass` into `film`. Returns false if `stop` said so before every band was done
/// (the bands that finished keep their extra pass; the film stays consistent).
pub fn render_pass(
    ctx: &PassContext,
    film: &Film,
    pass: u64,
    stop: &(dyn Fn() -> bool + Sync),
    totals: &PassTotals,
) -> bool {
    let layer_count = film.layer_names().len();
    let rays = ctx
        .camera
        .raster_to_rays(Vec2::new(film.width as f32, film.height as f32));
    let completed = AtomicBool::new(true);
    (0..film.band_count()).into_par_iter().for_each(|b| {
        if stop() {
            completed.store(false, Ordering::Relaxed);
            return;
        }
        let mut band = film.lock_band(b);
        if band.passes > pass {
            return; // already rendered (a pass resumed after a cancel)
        }
        let mut tracer = Tracer::new(ctx.scene);
        let mut values = [Color::ZERO; crate::film::MAX_LAYERS];
        let values = &mut values[..layer_count];
        let mut dropped = 0u64;
        let width = film.width;
        for row in 0..band.rows {
            let y = band.y0 + row;
            for x in 0..width {
                let pixel_id = (y as u64) * width as u64 + x as u64;
                let mut sampler = Sampler::new(ctx.sampler, ctx.seed, pixel_id, pass);
                let jitter = sampler.next_2d();
                let raster = Vec2::new(x as f32, y as f32) + jitter;
                let dir = rays.direction(raster);
                values.fill(Color::ZERO);
                ctx.integrator.radiance(
                    &mut tracer,
                    rays.origin,
                    dir,
                    NO_TRIANGLE,
                    &mut sampler,
                    values,
                );
                if !band.add_sample((row * width + x) as usize, values) {
                    dropped += 1;
                }
            }
        }
        // Counted before the band's pass is, and while its lock is held, so statistics never
        // show a pass whose samples and rays are not in the totals yet.
        let samples = (band.rows * width) as u64;
        totals.samples.fetch_add(samples, Ordering::Relaxed);
        totals
            .closest_rays
            .fetch_add(tracer.counts.closest, Ordering::Relaxed);
        totals
            .shadow_rays
            .fetch_add(tracer.counts.shadow, Ordering::Relaxed);
        film.count_dropped(dropped);
        band.passes += 1;
        drop(band);
    });
    completed.load(Ordering::Relaxed)
}
