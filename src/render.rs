//! The pass driver, above the integrators: one progressive pass is the integrator's light
//! phase (light sub-paths traced in parallel, [`crate::pass::LightPhase`]), then its camera
//! phase: every pixel of every band gets one more camera sample, bands in parallel on the
//! session's thread pool, each band locked by the one thread rendering it. A stop is looked at
//! between light-path chunks and before each band, so it waits at most one chunk's or band's
//! work.

use crate::camera::Camera;
use crate::film::Film;
use crate::integrators::{CameraPhase, Integrator};
use crate::pass::{CameraSample, LightPhase, PassTotals};
use crate::path_vertex::CameraView;
use crate::sampler::{Sampler, SamplerKind};
use crate::scene::Scene;
use crate::tracer::{LoggedRay, Tracer};
use crate::Color;
use glam::Vec2;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// What a render pass needs besides the film.
pub struct PassContext<'a> {
    pub scene: &'a Scene,
    pub integrator: &'a dyn Integrator,
    pub camera: Camera,
    pub sampler: SamplerKind,
    pub seed: u64,
}

impl<'a> PassContext<'a> {
    fn light_phase(
        &'a self,
        film: &'a Film,
        pass: u64,
        stop: &'a (dyn Fn() -> bool + Sync),
        totals: &'a PassTotals,
        log: Option<&'a std::sync::Mutex<Vec<LoggedRay>>>,
    ) -> LightPhase<'a> {
        LightPhase {
            scene: self.scene,
            view: CameraView::new(
                self.camera,
                Vec2::new(film.width as f32, film.height as f32),
            ),
            width: film.width,
            height: film.height,
            pass,
            seed: self.seed,
            sampler: self.sampler,
            film,
            stop,
            totals,
            log,
        }
    }
}

/// The camera sample of pixel (x, y) in pass `pass`: its own sample stream, the box-filter
/// jitter it draws first, and the ray through that raster position.
#[inline(always)]
fn camera_sample(
    ctx: &PassContext,
    rays: &crate::camera::RasterRays,
    width: u32,
    x: u32,
    y: u32,
    pass: u64,
) -> (CameraSample, Sampler) {
    let pixel = (y as u64) * width as u64 + x as u64;
    let mut sampler = Sampler::new(ctx.sampler, ctx.seed, pixel, pass);
    let raster = Vec2::new(x as f32, y as f32) + sampler.next_2d();
    let sample = CameraSample {
        pixel,
        raster,
        origin: rays.origin,
        dir: rays.direction(raster),
    };
    (sample, sampler)
}

/// What every band of a pass's camera phase shares.
struct CameraPass<'a> {
    ctx: &'a PassContext<'a>,
    phase: &'a dyn CameraPhase,
    rays: crate::camera::RasterRays,
    layer_count: usize,
    width: u32,
    pass: u64,
}

impl CameraPass<'_> {
    /// One camera sample for every pixel of `band`: returns how many were dropped (NaN or
    /// infinite). On processors with AVX2 this loop is compiled for it, as the integrators'
    /// walks are (`crate::simd`): the camera sample's Sobol hashing and the film's sums over
    /// every layer are per-sample costs that show on scenes with short paths (veach-mis: 15%
    /// of `mis`).
    fn band(&self, tracer: &mut Tracer, band: &mut crate::film::Band) -> u64 {
        crate::simd::with_avx2(
            #[inline(always)]
            || self.each_pixel(tracer, band),
        )
    }

    #[inline(always)]
    fn each_pixel(&self, tracer: &mut Tracer, band: &mut crate::film::Band) -> u64 {
        let mut values = vec![Color::ZERO; self.layer_count];
        let mut dropped = 0u64;
        let width = self.width;
        for row in 0..band.rows {
            let y = band.y0 + row;
            for x in 0..width {
                if !self.phase.may_contribute(x, y) {
                    band.add_zero_sample((row * width + x) as usize);
                    continue;
                }
                let (sample, mut sampler) =
                    camera_sample(self.ctx, &self.rays, width, x, y, self.pass);
                values.fill(Color::ZERO);
                self.phase
                    .radiance(tracer, &sample, &mut sampler, &mut values);
                if !band.add_sample((row * width + x) as usize, &values) {
                    dropped += 1;
                }
            }
        }
        dropped
    }
}

/// Renders pass number `pass` into `film`. Returns false if `stop` said so before every band
/// was done (the bands that finished keep their extra pass; the film stays consistent).
pub fn render_pass(
    ctx: &PassContext,
    film: &Film,
    pass: u64,
    stop: &(dyn Fn() -> bool + Sync),
    totals: &PassTotals,
) -> bool {
    let phase = ctx.light_phase(film, pass, stop, totals, None);
    let Some(camera_phase) = ctx.integrator.begin_pass(&phase) else {
        return false;
    };
    let camera = CameraPass {
        ctx,
        phase: camera_phase.as_ref(),
        rays: ctx
            .camera
            .raster_to_rays(Vec2::new(film.width as f32, film.height as f32)),
        layer_count: film.layer_names().len(),
        width: film.width,
        pass,
    };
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
        let dropped = camera.band(&mut tracer, &mut band);
        // Counted before the band's pass is, and while its lock is held, so statistics never
        // show a pass whose samples and rays are not in the totals yet.
        let samples = (band.rows * film.width) as u64;
        totals.samples.fetch_add(samples, Ordering::Relaxed);
        totals.add_rays(&tracer);
        film.count_dropped(dropped);
        band.passes += 1;
        drop(band);
    });
    completed.load(Ordering::Relaxed)
}

/// Renders passes `0..passes` of a `width`×`height` image with every ray query recorded (the
/// camera phase on the calling thread): the benchmark's replay of an integrator's own rays,
/// light phase included. Returns the rays and the camera samples taken.
pub fn record_rays(
    ctx: &PassContext,
    width: u32,
    height: u32,
    passes: u64,
) -> (Vec<LoggedRay>, u64) {
    let film = Film::new(width, height, ctx.integrator.layers());
    let totals = PassTotals::default();
    let never = || false;
    let rays = ctx
        .camera
        .raster_to_rays(Vec2::new(width as f32, height as f32));
    let light_log = std::sync::Mutex::new(Vec::new());
    let mut log = Vec::new();
    let mut values = vec![Color::ZERO; film.layer_names().len()];
    for pass in 0..passes {
        let phase = ctx.light_phase(&film, pass, &never, &totals, Some(&light_log));
        let Some(camera_phase) = ctx.integrator.begin_pass(&phase) else {
            continue;
        };
        log.append(&mut light_log.lock().unwrap_or_else(|e| e.into_inner()));
        let mut tracer = Tracer::new(ctx.scene);
        tracer.log = Some(Vec::new());
        for y in 0..height {
            for x in 0..width {
                let (sample, mut sampler) = camera_sample(ctx, &rays, width, x, y, pass);
                values.fill(Color::ZERO);
                camera_phase.radiance(&mut tracer, &sample, &mut sampler, &mut values);
            }
        }
        log.extend(tracer.log.take().unwrap_or_default());
    }
    (log, passes * (width * height) as u64)
}
