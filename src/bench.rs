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
    pub light_paths_per_second: f64,
    pub rays_per_second: f64,
    pub rays_per_sample: f64,
    /// Fraction of the render time spent in BVH queries (from the replay).
    pub trace_share: f64,
    /// Fractions of the render time in the light phases' tracing, in merge-grid / photon-map
    /// builds, and in adding splats to the film (medians over the runs).
    pub light_share: f64,
    pub build_share: f64,
    pub splat_share: f64,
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
    threads: usize,
) -> Result<IntegratorFigures, String> {
    let (mut sps, mut lps, mut rps) = (Vec::new(), Vec::new(), Vec::new());
    let mut shares = [Vec::new(), Vec::new(), Vec::new()];
    for r in 0..repeats.max(1) {
        let mut s = RenderSettings::new(integrator, size.0, size.1);
        s.params = params.to_vec();
        s.time_limit = Some(seconds);
        s.seed = r as u64;
        s.threads = threads;
        let (_, st) = render_blocking(scene.clone(), s)?;
        sps.push(st.samples_per_second());
        lps.push(st.light_paths_per_second());
        rps.push(st.rays_per_second());
        let t = st.elapsed.max(1e-9);
        for (v, x) in shares
            .iter_mut()
            .zip([st.light_seconds, st.build_seconds, st.splat_seconds])
        {
            v.push(x / t);
        }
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
        samples_per_second: median(sps),
        light_paths_per_second: median(lps),
        rays_per_second: median(rps),
        rays_per_sample: log.len() as f64 / samples as f64,
        trace_share: (trace_time / render_time).min(1.0),
        light_share: median(shares[0].clone()),
        build_share: median(shares[1].clone()),
        splat_share: median(shares[2].clone()),
    })
}

/// What a process run by the benchmark printed, how long it took and the most memory it held.
pub struct ProcessRun {
    pub stdout: String,
    pub wall_seconds: f64,
    /// Peak resident set size in MiB: the largest `VmHWM` the process reported while it ran,
    /// read from /proc every 10 ms. (`wait4`'s `ru_maxrss` would include the benchmark's own
    /// memory, which a child holds a copy of until it execs.)
    pub peak_mib: f64,
}

/// Runs `command` to completion, measuring its wall time and peak memory: a peer renderer and
/// our own renders are measured the same way, each in a process of its own.
pub fn run_measured(command: &mut std::process::Command) -> Result<ProcessRun, String> {
    use std::io::Read;
    let t = Instant::now();
    let mut child = command
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .map_err(|e| format!("cannot start {command:?}: {e}"))?;
    let mut out = child.stdout.take();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(o) = out.as_mut() {
            let _ = o.read_to_string(&mut s);
        }
        s
    });
    let status_file = format!("/proc/{}/status", child.id());
    let mut peak_kib = 0.0f64;
    let status = loop {
        if let Ok(text) = std::fs::read_to_string(&status_file) {
            if let Some(kib) = text
                .lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<f64>().ok())
            {
                peak_kib = peak_kib.max(kib);
            }
        }
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(10)),
            Err(e) => return Err(format!("waiting for {command:?}: {e}")),
        }
    };
    let wall_seconds = t.elapsed().as_secs_f64();
    let stdout = reader.join().unwrap_or_default();
    if !status.success() {
        return Err(format!("{command:?} failed ({status}): {stdout}"));
    }
    Ok(ProcessRun {
        stdout,
        wall_seconds,
        peak_mib: peak_kib / 1024.0,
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
        let f = measure_integrator(&scene, "mis", &[], (16, 16), 0.05, 1, 0).unwrap();
        assert!(
            f.rays_per_sample >= 1.0 && f.trace_share > 0.0 && f.trace_share <= 1.0,
            "{f:?}"
        );
    }
}
