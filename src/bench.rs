//! Measurements behind `bidirlab bench`: ray throughput of the acceleration structure on a
//! large procedural scene, and each integrator's samples/s with the share of its time spent
//! tracing, found by replaying the integrator's own rays through the BVH alone.
//!
//! Timings are medians of repeated runs; everything runs in one process so ratios compare
//! like with like.

use crate::camera::Camera;
use crate::math::square_to_uniform_sphere;
use crate::render::{record_rays, PassContext};
use crate::sampler::{Pcg32, SamplerKind};
use crate::scene::{Material, Scene, SceneBuilder};
use crate::session::{render_blocking, RenderSettings};
use crate::tracer::LoggedRay;
use crate::Color;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;

/// A bumpy height field of `2·n·n` triangles over [−1, 1]², lit from above: a scene of a
/// million triangles for n = 708, with triangles of every orientation.
pub fn height_field(n: u32) -> Scene {
    let mut b = SceneBuilder::new("height field");
    let m = b.add_material(Material::lambertian(Color::splat(0.5)));
    let light = b.add_material(Material::emissive(Color::ZERO, Color::splat(10.0)));
    let h = |x: f32, z: f32| 0.15 * (9.0 * x).sin() * (7.0 * z).cos() + 0.05 * (31.0 * x * z).sin();
    let p = |i: u32, j: u32| {
        let (x, z) = (
            -1.0 + 2.0 * i as f32 / n as f32,
            -1.0 + 2.0 * j as f32 / n as f32,
        );
        Vec3::new(x, h(x, z), z)
    };
    for j in 0..n {
        for i in 0..n {
            let (a, b2, c, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            b.add_flat_triangle([a, c, b2], m);
            b.add_flat_triangle([a, d, c], m);
        }
    }
    b.add_flat_triangle(
        [
            Vec3::new(-0.3, 1.0, -0.3),
            Vec3::new(0.3, 1.0, 0.3),
            Vec3::new(-0.3, 1.0, 0.3),
        ],
        light,
    );
    b.camera = Some(Camera::look_at(
        Vec3::new(0.0, 1.2, 2.2),
        Vec3::ZERO,
        Vec3::Y,
        0.8,
    ));
    b.build()
}

/// Incoherent rays: random origins in the scene's bounding box, random directions; shadow
/// rays get a random length up to the box's diagonal.
pub fn random_rays(scene: &Scene, count: usize, seed: u64) -> Vec<LoggedRay> {
    let mut rng = Pcg32::new(seed, 7);
    let (lo, hi) = (scene.bounds_min, scene.bounds_max);
    let diag = (hi - lo).length();
    (0..count)
        .map(|i| {
            let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let origin = lo + (hi - lo) * u + Vec3::Y * 0.2;
            let dir = square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()));
            let shadow = i % 2 == 1;
            LoggedRay {
                origin,
                dir: if shadow {
                    dir * diag * rng.next_f32()
                } else {
                    dir
                },
                t_max: if shadow { 1.0 } else { f32::INFINITY },
                skip: [u32::MAX; 2],
                shadow,
            }
        })
        .collect()
}

/// Traces `rays` on `threads` threads (1 = the calling thread): returns rays per second and
/// a count of hits (so the work cannot be optimised away). The thread pool is built before the
/// clock starts.
pub fn trace_rate(
    scene: &Scene,
    rays: &[LoggedRay],
    threads: usize,
) -> Result<(f64, usize), String> {
    let run = |chunk: &[LoggedRay]| -> usize {
        chunk
            .iter()
            .filter(|r| {
                if r.shadow {
                    scene
                        .accel
                        .occluded(r.origin, r.dir, r.t_max, r.skip[0], r.skip[1])
                } else {
                    scene
                        .accel
                        .intersect(r.origin, r.dir, r.t_max, r.skip[0])
                        .is_some()
                }
            })
            .count()
    };
    let pool = if threads > 1 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| format!("cannot start {threads} benchmark threads: {e}"))?;
        Some(pool)
    } else {
        None
    };
    let t = Instant::now();
    let hits = match &pool {
        None => run(rays),
        Some(pool) => pool.install(|| rays.par_chunks(4096).map(run).sum()),
    };
    Ok((rays.len() as f64 / t.elapsed().as_secs_f64(), hits))
}

pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        0.0
    } else {
        v[v.len() / 2]
    }
}

/// One integrator's figures on a scene.
#[derive(Clone, Debug)]
pub struct IntegratorFigures {
    pub label: String,
    pub samples_per_second: f64,
    pub rays_per_second: f64,
    pub rays_per_sample: f64,
    /// Fraction of the render time spent in BVH queries (from the replay).
    pub trace_share: f64,
}

/// Renders `seconds` of `integrator` (median of `repeats`), then replays its rays of one
/// single-threaded pass at `replay_width`² to split its time into tracing and the rest.
pub fn measure_integrator(
    scene: &Arc<Scene>,
    integrator: &str,
    params: &[(String, String)],
    size: (u32, u32),
    seconds: f64,
    repeats: usize,
) -> Result<IntegratorFigures, String> {
    let mut sps = Vec::new();
    let mut rps = Vec::new();
    for r in 0..repeats.max(1) {
        let mut s = RenderSettings::new(integrator, size.0, size.1);
        s.params = params.to_vec();
        s.time_limit = Some(seconds);
        s.seed = r as u64;
        let (_, st) = render_blocking(scene.clone(), s)?;
        sps.push(st.samples_per_second());
        rps.push(st.rays_per_second());
    }
    // Replay: four passes of 64×64 (the camera phase on this thread), with the rays recorded.
    let (integ, values) = crate::integrators::create(integrator, params)?;
    let kind = SamplerKind::parse(values.get("sampler")).unwrap_or(SamplerKind::Sobol);
    let (w, h) = (64u32, 64u32);
    let ctx = PassContext {
        scene,
        integrator: integ.as_ref(),
        camera: scene.camera,
        sampler: kind,
        seed: 99,
    };
    let t = Instant::now();
    let (log, samples) = record_rays(&ctx, w, h, 4);
    let render_time = t.elapsed().as_secs_f64();
    let (rate, _) = trace_rate(scene, &log, 1)?;
    let trace_time = log.len() as f64 / rate;
    Ok(IntegratorFigures {
        label: if params.is_empty() {
            integrator.to_string()
        } else {
            format!(
                "{integrator} ({})",
                params
                    .iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        },
        samples_per_second: median(sps.clone()),
        rays_per_second: median(rps),
        rays_per_sample: log.len() as f64 / samples as f64,
        trace_share: (trace_time / render_time).min(1.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn height_field_has_the_promised_size_and_the_replay_counts_rays() {
        let s = height_field(10);
        assert_eq!(s.triangles.len(), 201);
        let rays = random_rays(&s, 1000, 1);
        let (rate, hits) = trace_rate(&s, &rays, 1).unwrap();
        assert!(rate > 0.0 && hits > 0 && hits < 1000);
        let scene = Arc::new(s);
        let f = measure_integrator(&scene, "mis", &[], (16, 16), 0.05, 1).unwrap();
        assert!(
            f.rays_per_sample >= 1.0 && f.trace_share > 0.0 && f.trace_share <= 1.0,
            "{f:?}"
        );
    }
}
