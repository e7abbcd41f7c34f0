//! Measurements behind `bidirlab bench`: ray throughput of the acceleration structure on a
//! large procedural scene, and each integrator's samples/s with the share of its time spent
//! tracing, found by replaying the integrator's own rays through the BVH alone.
//!
//! Timings are medians of repeated runs; everything runs in one process so ratios compare
//! like with like.

use crate::accel::{Hit, NO_TRIANGLE};
use crate::camera::Camera;
use crate::math::square_to_uniform_sphere;
use crate::render::{record_rays, PassContext};
use crate::sampler::{Pcg32, SamplerKind};
use crate::scene::{Material, Scene, SceneBuilder};
use crate::session::{render_blocking, RenderSettings, Stats};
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

/// Answers every query in `rays` on the calling thread; returns how many hit (so the work
/// cannot be optimised away).
pub fn trace_all(scene: &Scene, rays: &[LoggedRay]) -> usize {
    rays.iter().filter(|r| answer(scene, r).is_some()).count()
}

/// One logged query through the BVH alone: the closest hit, or for a shadow ray any blocker
/// (reported at t = 0, triangle [`NO_TRIANGLE`]).
fn answer(scene: &Scene, r: &LoggedRay) -> Option<Hit> {
    if r.shadow {
        let blocked = scene
            .accel
            .occluded(r.origin, r.dir, r.t_max, r.skip[0], r.skip[1]);
        blocked.then_some(Hit {
            t: 0.0,
            triangle: NO_TRIANGLE,
            b1: 0.0,
            b2: 0.0,
        })
    } else {
        scene.accel.intersect(r.origin, r.dir, r.t_max, r.skip[0])
    }
}

/// Traces `rays` on `threads` threads (1 = the calling thread): returns rays per second and
/// a count of hits (so the work cannot be optimised away). The thread pool is built before the
/// clock starts.
pub fn trace_rate(
    scene: &Scene,
    rays: &[LoggedRay],
    threads: usize,
) -> Result<(f64, usize), String> {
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
        None => trace_all(scene, rays),
        Some(pool) => pool.install(|| rays.par_chunks(4096).map(|c| trace_all(scene, c)).sum()),
    };
    Ok((rays.len() as f64 / t.elapsed().as_secs_f64(), hits))
}

/// CPU time the calling thread has run, in seconds (POSIX `CLOCK_THREAD_CPUTIME_ID`); None
/// where there is no such clock. On a shared machine this is what a single-threaded timing
/// should divide by: wall time also counts the time other processes held the core.
///
/// Not /proc/thread-self/schedstat, which this used before: the kernel brings that sum up to
/// date only at a scheduler tick or switch, so a running thread reads a value up to a tick old
/// (4 ms here: a 7 ms loop read 4 or 8 ms), and the bench's ray sets take 12–100 ms. The
/// clock adds the time since the last update when it is read.
pub fn thread_cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid timespec for the call to write.
        let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0;
        ok.then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// Runs `queries`, `count` ray queries on this thread that return how many hit: their rate
/// per wall second and per CPU second of this thread (None without a thread clock), and the hits.
pub fn queries_timed(count: usize, queries: impl FnOnce() -> usize) -> (f64, Option<f64>, usize) {
    let c0 = thread_cpu_seconds();
    let t = Instant::now();
    let hits = std::hint::black_box(queries());
    let wall = t.elapsed().as_secs_f64();
    let cpu = c0.zip(thread_cpu_seconds()).map(|(a, b)| b - a);
    let n = count as f64;
    (n / wall, cpu.map(|c| n / c.max(1e-9)), hits)
}

/// Writes a little-endian .npy file (format 1.0) of `shape` with numpy dtype `descr`
/// (`<f4`, `<u4`) from `data`'s raw bytes, for the Python side of a benchmark.
pub fn write_npy(
    path: &std::path::Path,
    descr: &str,
    shape: &[usize],
    data: &[u8],
) -> std::io::Result<()> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let dims = if dims.len() == 1 {
        format!("{},", dims[0])
    } else {
        dims.join(", ")
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({dims}), }}");
    // magic (6) + version (2) + header length (2) + header, padded to 64 bytes, ending in '\n'
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    std::fs::write(path, out)
}

/// Little-endian bytes of f32s, for [`write_npy`].
pub fn f32_bytes(v: impl IntoIterator<Item = f32>) -> Vec<u8> {
    v.into_iter().flat_map(f32::to_le_bytes).collect()
}

/// Little-endian bytes of u32s, for [`write_npy`].
pub fn u32_bytes(v: impl IntoIterator<Item = u32>) -> Vec<u8> {
    v.into_iter().flat_map(u32::to_le_bytes).collect()
}

/// Writes the scene's triangles, `rays` and our answers to them into `dir` as the .npy files
/// that bench/mitsuba/traversal_bench.py reads (its docstring lists them): the same
/// triangles and rays for Embree, and what to compare its hits with.
pub fn export_traversal(
    dir: &std::path::Path,
    scene: &Scene,
    rays: &[LoggedRay],
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let n = rays.len();
    let tris = scene
        .triangles
        .iter()
        .flat_map(|t| t.p)
        .flat_map(|p| p.to_array());
    write_npy(
        &dir.join("triangles.npy"),
        "<f4",
        &[scene.triangles.len(), 3, 3],
        &f32_bytes(tris),
    )?;
    let columns = rays.iter().flat_map(|r| {
        let kind = if r.shadow { 1.0 } else { 0.0 };
        [r.origin.to_array(), r.dir.to_array()]
            .concat()
            .into_iter()
            .chain([r.t_max, kind])
    });
    write_npy(&dir.join("rays.npy"), "<f4", &[n, 8], &f32_bytes(columns))?;
    write_npy(
        &dir.join("skip.npy"),
        "<u4",
        &[n, 2],
        &u32_bytes(rays.iter().flat_map(|r| r.skip)),
    )?;
    let answers: Vec<Option<Hit>> = rays.iter().map(|r| answer(scene, r)).collect();
    let t = answers.iter().map(|h| h.map_or(f32::INFINITY, |h| h.t));
    write_npy(&dir.join("ours_t.npy"), "<f4", &[n], &f32_bytes(t))?;
    let tri = answers
        .iter()
        .map(|h| h.map_or(NO_TRIANGLE, |h| h.triangle));
    write_npy(&dir.join("ours_tri.npy"), "<u4", &[n], &u32_bytes(tri))
}

pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        0.0
    } else {
        v[v.len() / 2]
    }
}

/// Ours against a peer over alternated rounds: the median of the rounds' ratios (ours / theirs,
/// round by round) and their range. A ratio of medians would let the host's drift over minutes
/// fall on one side; a ratio within a round compares runs seconds apart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundRatio {
    pub median: f64,
    pub lowest: f64,
    pub highest: f64,
}

impl RoundRatio {
    /// `ours[i]` and `theirs[i]` are round i's rates (higher is faster). A rate of zero on their
    /// side counts as 1e-9, so that a failed peer run reads as a huge ratio, not as infinity.
    pub fn of_rounds(ours: &[f64], theirs: &[f64]) -> RoundRatio {
        let mut per_round: Vec<f64> = ours
            .iter()
            .zip(theirs)
            .map(|(a, b)| a / b.max(1e-9))
            .collect();
        per_round.sort_by(f64::total_cmp);
        RoundRatio {
            lowest: per_round.first().copied().unwrap_or(0.0),
            highest: per_round.last().copied().unwrap_or(0.0),
            median: median(per_round),
        }
    }
}

impl std::fmt::Display for RoundRatio {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:.2} ({:.2}-{:.2})",
            self.median, self.lowest, self.highest
        )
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

/// One render of `integrator` for `seconds`, with seed `seed`: its statistics.
pub fn timed_render(
    scene: &Arc<Scene>,
    integrator: &str,
    params: &[(String, String)],
    size: (u32, u32),
    seconds: f64,
    seed: u64,
    threads: usize,
) -> Result<Stats, String> {
    let mut s = RenderSettings::new(integrator, size.0, size.1);
    s.params = params.to_vec();
    s.time_limit = Some(seconds);
    s.seed = seed;
    s.threads = threads;
    Ok(render_blocking(scene.clone(), s)?.1)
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
        let st = timed_render(scene, integrator, params, size, seconds, r as u64, threads)?;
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
    let t = Instant::now();
    let (log, samples) = integrator_rays(scene, integrator, params, 64, 4)?;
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

/// The rays `integrator` traces in `passes` passes of a `size`² image (the camera phase on this
/// thread, the light phase's rays included), and the camera samples taken.
pub fn integrator_rays(
    scene: &Arc<Scene>,
    integrator: &str,
    params: &[(String, String)],
    size: u32,
    passes: u64,
) -> Result<(Vec<LoggedRay>, u64), String> {
    let (integ, values) = crate::integrators::create(integrator, params)?;
    let kind = SamplerKind::parse(values.get("sampler")).unwrap_or(SamplerKind::Sobol);
    let ctx = PassContext {
        scene,
        integrator: integ.as_ref(),
        camera: scene.camera,
        sampler: kind,
        seed: 99,
    };
    Ok(record_rays(&ctx, size, size, passes))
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

    /// The ratio is the median of the per-round ratios, not the ratio of the medians: here the
    /// host ran at half speed in round 2 (both sides), and round 3 was even, so the rounds'
    /// ratios are 2, 2 and 1 (median 2), where the medians' ratio would be 6 / 5 = 1.2. The
    /// range shows the odd round.
    #[test]
    fn round_ratio_is_the_median_of_the_rounds_ratios_with_their_range() {
        let ours = [10.0, 5.0, 6.0];
        let theirs = [5.0, 2.5, 6.0];
        let r = RoundRatio::of_rounds(&ours, &theirs);
        assert_eq!(
            r,
            RoundRatio {
                median: 2.0,
                lowest: 1.0,
                highest: 2.0
            }
        );
        assert_eq!(r.to_string(), "2.00 (1.00-2.00)");
        assert_eq!(median(ours.to_vec()) / median(theirs.to_vec()), 1.2);
        // A peer run that reported zero samples/s is a huge ratio, never infinity or NaN.
        let failed = RoundRatio::of_rounds(&[1.0], &[0.0]);
        assert!(failed.median.is_finite() && failed.median > 1e8);
        // No rounds: zeros, not the fold's infinities.
        assert_eq!(
            RoundRatio::of_rounds(&[], &[]).to_string(),
            "0.00 (0.00-0.00)"
        );
    }

    /// The thread clock is CPU time, in small steps: a busy loop watching it sees it change
    /// in steps whose median is under 0.1 ms of CPU time, and a 20 ms sleep moves it by less
    /// than 2 ms. /proc's schedstat, used before, moved only at scheduler ticks (steps of
    /// 4 ms here), which made the bench's 12–100 ms ray sets read up to 4 ms wrong. The median
    /// (not the largest step) because a host that charges a paused virtual CPU or an interrupt
    /// to the running thread can make one step long; a deadline, so that a clock that never
    /// moves fails instead of hanging.
    #[test]
    #[cfg(unix)]
    fn thread_clock_is_cpu_time_in_steps_under_a_tenth_of_a_millisecond() {
        let deadline = Instant::now() + std::time::Duration::from_secs(5);
        let mut x = 0u64;
        let mut last = thread_cpu_seconds().expect("a thread CPU clock");
        let mut steps = Vec::new();
        while steps.len() < 21 {
            let now = thread_cpu_seconds().unwrap();
            if now != last {
                assert!(now > last, "the clock went back");
                steps.push(now - last);
                last = now;
            }
            assert!(
                Instant::now() < deadline,
                "the clock moved {} times in 5 s",
                steps.len()
            );
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let step = median(steps);
        assert!(step < 1e-4, "the clock steps by {step} s (median)");
        let before = thread_cpu_seconds().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(20));
        let slept = thread_cpu_seconds().unwrap() - before;
        assert!(slept < 2e-3, "a 20 ms sleep took {slept} s of CPU time");
    }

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

    #[test]
    fn npy_header_is_padded_to_64_bytes_and_names_the_shape() {
        let dir = std::env::temp_dir().join(format!("bidirlab-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (shape, tail) in [(vec![3usize], "(3,)"), (vec![2, 8], "(2, 8)")] {
            let n: usize = shape.iter().product();
            let path = dir.join("a.npy");
            write_npy(&path, "<f4", &shape, &f32_bytes((0..n).map(|i| i as f32))).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
            let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
            assert_eq!((10 + header_len) % 64, 0, "{header:?}");
            assert!(
                header.ends_with('\n') && header.contains(tail),
                "{header:?}"
            );
            assert_eq!(bytes.len(), 10 + header_len + 4 * n);
            let last = &bytes[bytes.len() - 4..];
            assert_eq!(f32::from_le_bytes(last.try_into().unwrap()), (n - 1) as f32);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Build and query figures of the two photon lookups on the same points (single thread).
#[derive(Clone, Debug)]
pub struct LookupFigures {
    pub points: usize,
    pub radius: f32,
    pub grid_build_s: f64,
    pub kd_build_s: f64,
    /// Fixed-radius queries per second, and the points each found on average.
    pub grid_queries_per_s: f64,
    pub kd_queries_per_s: f64,
    pub found_per_query: f64,
    /// k-nearest queries (k = 16) per second; the grid cannot answer them.
    pub kd_knn_per_s: f64,
    pub grid_bytes: usize,
    pub kd_bytes: usize,
}

/// `points` photons spread uniformly over the six faces of a unit cube (photons lie on
/// surfaces), and `queries` gather points on the same faces, queried at the radius that finds
/// 16 photons on average (the density a progressive render settles at, whatever the count):
/// times both lookups' builds and queries, checking that they find the same photons.
pub fn photon_lookup(points: usize, queries: usize) -> LookupFigures {
    use crate::hash_grid::HashGrid;
    use crate::kd_tree::KdTree;
    let mut rng = Pcg32::new(7, 0);
    let mut on_cube = || {
        let (face, u, v) = (
            (rng.next_f32() * 6.0) as u32 % 6,
            rng.next_f32(),
            rng.next_f32(),
        );
        let w = (face % 2) as f32;
        match face / 2 {
            0 => Vec3::new(w, u, v),
            1 => Vec3::new(u, w, v),
            _ => Vec3::new(u, v, w),
        }
    };
    let positions: Vec<Vec3> = (0..points).map(|_| on_cube()).collect();
    let at: Vec<Vec3> = (0..queries).map(|_| on_cube()).collect();
    // 16 photons within πr² of surface out of `points` over 6 m².
    let radius = (16.0 * 6.0 / (std::f32::consts::PI * points as f32)).sqrt();
    let t = Instant::now();
    let grid = HashGrid::build(positions.clone(), radius);
    let grid_build_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let kd = KdTree::build(positions.clone());
    let kd_build_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut found_grid = 0usize;
    for p in &at {
        grid.query(*p, |_| found_grid += 1);
    }
    let grid_queries_per_s = queries as f64 / t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut found_kd = 0usize;
    for p in &at {
        kd.query(*p, radius, |_| found_kd += 1);
    }
    let kd_queries_per_s = queries as f64 / t.elapsed().as_secs_f64();
    assert_eq!(found_grid, found_kd, "the two lookups disagree");
    let t = Instant::now();
    let mut out = Vec::new();
    for p in &at {
        kd.nearest(*p, 16, f32::INFINITY, &mut out);
        std::hint::black_box(&out);
    }
    let kd_knn_per_s = queries as f64 / t.elapsed().as_secs_f64();
    LookupFigures {
        points,
        radius,
        grid_build_s,
        kd_build_s,
        grid_queries_per_s,
        kd_queries_per_s,
        found_per_query: found_kd as f64 / queries as f64,
        kd_knn_per_s,
        grid_bytes: grid.memory_bytes(),
        kd_bytes: kd.memory_bytes(),
    }
}
