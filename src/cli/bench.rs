//! `bidirlab bench`: prints the speed tables of the README (see `bidirlab::bench`): BVH
//! queries on a million triangles; every integrator on each scene with where its time goes;
//! and, side by side in the same run, Mitsuba 3 (`path` and `ptracer`) and SmallVCM.

use super::script::Script;
use bidirlab::bench::{
    height_field, measure_integrator, median, photon_lookup, random_rays, run_measured,
    timed_render, trace_rate, RoundRatio,
};
use bidirlab::scene::{builtin, Scene};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::time::Instant;

pub struct BenchOptions {
    pub seconds: f64,
    pub repeats: usize,
    pub grid: u32,
    pub mitsuba: bool,
    /// Only the traversal comparison with Embree (`super::embree`).
    pub embree: bool,
    pub sampler: Option<String>,
    pub scenes: Vec<String>,
    pub integrators: Vec<String>,
    pub smallvcm: Option<PathBuf>,
    pub threads: usize,
}

/// The bench's image size and path length (SCENES.md's segments).
const SIZE: u32 = 256;
const MAX_DEPTH: u32 = 8;

pub fn bench(o: &BenchOptions) -> Result<(), String> {
    if o.embree {
        return super::embree::embree(o);
    }
    let threads = if o.threads > 0 {
        o.threads
    } else {
        rayon::current_num_threads()
    };
    println!(
        "bidirlab bench: {threads} threads, medians of {} runs, {}",
        o.repeats,
        if bidirlab::simd::has_avx2_fma() {
            "the AVX2 + FMA build of the hot loops"
        } else {
            "the baseline build of the hot loops (no AVX2 + FMA, or BIDIRLAB_NO_AVX2 set)"
        }
    );
    acceleration(o, threads)?;
    photon_lookups();
    let scenes = if o.scenes.is_empty() {
        vec!["cornell-box".to_string()]
    } else {
        o.scenes.clone()
    };
    for scene in &scenes {
        let loaded = Arc::new(builtin::open(scene).map_err(|e| e.to_string())?);
        integrators(o, scene, &loaded, threads)?;
        if o.mitsuba {
            mitsuba(o, scene, &loaded, threads)?;
        }
    }
    if let Some(binary) = &o.smallvcm {
        smallvcm(o, binary, threads)?;
    }
    Ok(())
}

/// The photon lookups side by side: the hash grid (fixed radius; `vcm` and `photon`'s
/// default) against the k-d tree (which also answers `photon`'s k-nearest queries).
fn photon_lookups() {
    println!(
        "\nphoton lookup (1 thread, 10^6 gather points on a cube's faces, radius finding 16 \
         photons on average):"
    );
    println!(
        "  {:>10} {:>9} {:>12} {:>12} {:>11} {:>11} {:>11} {:>9} {:>9}",
        "photons",
        "radius",
        "grid build",
        "kd build",
        "grid q/s",
        "kd q/s",
        "kd 16-NN/s",
        "grid MiB",
        "kd MiB"
    );
    for n in [100_000, 1_000_000, 10_000_000] {
        let f = photon_lookup(n, 1_000_000);
        let mib = |b: usize| b as f64 / (1 << 20) as f64;
        println!(
            "  {:>10} {:>9.2e} {:>10.3} s {:>10.3} s {:>10.2}M {:>10.2}M {:>10.2}M {:>9.1} {:>9.1}   ({:.1} found a query)",
            f.points,
            f.radius,
            f.grid_build_s,
            f.kd_build_s,
            f.grid_queries_per_s / 1e6,
            f.kd_queries_per_s / 1e6,
            f.kd_knn_per_s / 1e6,
            mib(f.grid_bytes),
            mib(f.kd_bytes),
            f.found_per_query
        );
    }
}

fn acceleration(o: &BenchOptions, threads: usize) -> Result<(), String> {
    let t = Instant::now();
    let field = height_field(o.grid);
    let (used, lanes) = field.accel.block_lanes();
    println!(
        "\nacceleration: height field of {} triangles, scene + CWBVH built in {:.2} s, {:.0} MiB \
         ({:.0} bytes a triangle; triangle blocks {:.0}% full)",
        field.triangles.len(),
        t.elapsed().as_secs_f64(),
        field.accel.memory_bytes() as f64 / (1 << 20) as f64,
        field.accel.memory_bytes() as f64 / field.triangles.len() as f64,
        100.0 * used as f64 / lanes.max(1) as f64
    );
    let rays = random_rays(&field, 1_000_000, 3);
    let (closest, shadow): (Vec<_>, Vec<_>) = rays.into_iter().partition(|r| !r.shadow);
    println!(
        "  {:<12} {:>16} {:>16}",
        "query",
        "1 thread",
        format!("{threads} threads")
    );
    for (name, set) in [("closest-hit", &closest), ("shadow", &shadow)] {
        let rate = |t: usize| -> Result<f64, String> {
            let runs = (0..o.repeats)
                .map(|_| trace_rate(&field, set, t).map(|(r, _)| r))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(median(runs))
        };
        let (one, all) = (rate(1)?, rate(threads)?);
        println!(
            "  {:<12} {:>11.2} M/s {:>11.2} M/s",
            name,
            one * 1e-6,
            all * 1e-6
        );
    }
    Ok(())
}

/// Every integrator (or those asked for) on `scene`; returns the samples/s of each, by label.
fn integrators(
    o: &BenchOptions,
    scene: &str,
    loaded: &Arc<Scene>,
    threads: usize,
) -> Result<(), String> {
    println!(
        "\nintegrators on {scene}, {SIZE}×{SIZE}, max depth {MAX_DEPTH} ({:.0} s per run): where the \
         time goes — BVH queries (replayed alone), the light phase's sub-path tracing, merge-grid and \
         photon-map builds, splats added to the film; the rest is the camera phase's shading",
        o.seconds
    );
    println!(
        "  {:<28} {:>11} {:>11} {:>9} {:>9} {:>8} {:>7} {:>7} {:>6}",
        "integrator",
        "M samples/s",
        "M lpaths/s",
        "M rays/s",
        "rays/spp",
        "tracing",
        "light",
        "builds",
        "film"
    );
    // Each integrator with its default sampler; then `mis` again with the independent
    // sampler, which is what the Mitsuba scene uses, for a like-for-like ratio.
    let names = integrator_names(o);
    let mut runs: Vec<(String, Option<String>)> = names
        .iter()
        .map(|n| (n.clone(), o.sampler.clone()))
        .collect();
    if o.sampler.is_none() && names.iter().any(|n| n == "mis") {
        runs.push(("mis".into(), Some("independent".into())));
    }
    for (name, sampler) in runs {
        let mut params = vec![("max_depth".to_string(), MAX_DEPTH.to_string())];
        if let Some(s) = &sampler {
            params.push(("sampler".into(), s.clone()));
        }
        let f = measure_integrator(
            loaded,
            &name,
            &params,
            (SIZE, SIZE),
            o.seconds,
            o.repeats,
            threads,
        )?;
        let label = match &sampler {
            Some(s) if o.sampler.is_none() => format!("{name} ({s})"),
            _ => name.clone(),
        };
        let pct = |x: f64| format!("{:.0}%", 100.0 * x);
        println!(
            "  {:<28} {:>11.3} {:>11.3} {:>9.2} {:>9.1} {:>8} {:>7} {:>7} {:>6}",
            label,
            f.samples_per_second * 1e-6,
            f.light_paths_per_second * 1e-6,
            f.rays_per_second * 1e-6,
            f.rays_per_sample,
            pct(f.trace_share),
            pct(f.light_share),
            pct(f.build_share),
            pct(f.splat_share),
        );
    }
    Ok(())
}

/// The integrators the bench runs: those named on its command line, else every registered one.
fn integrator_names(o: &BenchOptions) -> Vec<String> {
    if o.integrators.is_empty() {
        bidirlab::integrators::names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    } else {
        o.integrators.clone()
    }
}

/// The glTF file of a scene name (Mitsuba reads the file itself).
fn scene_file(scene: &str) -> PathBuf {
    if builtin::names().contains(&scene) {
        PathBuf::from(format!("assets/{scene}.gltf"))
    } else {
        PathBuf::from(scene)
    }
}

/// The Mitsuba variants timed, in the order they are printed.
const MITSUBA_VARIANTS: [&str; 2] = ["scalar_rgb", "llvm_ad_rgb"];

/// Refuses to time Mitsuba unless its ready line reports every variant's Dr.Jit thread count
/// and each is `threads`: a variant missing from the line, or a line without counts, would
/// otherwise let a run on another number of threads pass unnoticed.
fn check_threads(ready: &serde_json::Value, threads: usize) -> Result<(), String> {
    for variant in MITSUBA_VARIANTS {
        let taken = ready["threads"][variant].as_u64();
        if taken != Some(threads as u64) {
            let taken = taken.map_or("no thread count".to_string(), |t| format!("{t} threads"));
            return Err(format!(
                "Dr.Jit's {variant} did not take {threads} threads (its ready line gives {taken}): {ready}"
            ));
        }
    }
    Ok(())
}

/// Mitsuba 3's `path` (against `mis`) and `ptracer` (against `light`) on the same scene,
/// resolution, depth and threads, alternated: each round is one run of ours (`mis` also with
/// the independent sampler, which the Mitsuba scene uses), then one render of each Mitsuba
/// variant (`mitsuba_bench.py --serve`, whose scenes are loaded and kernels compiled once).
/// A ratio is the median of the rounds' ratios, so that the host's drift over minutes, which
/// moves whole runs by 15-25% on a shared machine, cancels rather than landing on one side.
fn mitsuba(
    o: &BenchOptions,
    scene: &str,
    loaded: &Arc<Scene>,
    threads: usize,
) -> Result<(), String> {
    println!(
        "\nMitsuba 3 on {scene}, same resolution, depth and threads (bench/mitsuba/mitsuba_bench.py), \
         {} rounds, each one run of ours ({:.0} s) then one of each Mitsuba variant; ratio = median \
         of the rounds' ratios (their range in brackets):",
        o.repeats.max(1),
        o.seconds
    );
    let names = integrator_names(o);
    let base = vec![("max_depth".to_string(), MAX_DEPTH.to_string())];
    for (integrator, ours) in [("path", "mis"), ("ptracer", "light")] {
        if !names.iter().any(|n| n == ours) {
            continue;
        }
        let mut mine = vec![(ours.to_string(), base.clone())];
        match &o.sampler {
            Some(s) => mine[0].1.push(("sampler".into(), s.clone())),
            None if ours == "mis" => {
                let mut p = base.clone();
                p.push(("sampler".into(), "independent".into()));
                mine.push(("mis (independent)".into(), p));
            }
            None => {}
        }
        let (mut script, ready) = Script::start(
            "mitsuba_bench.py",
            Command::new("python3")
                .arg("bench/mitsuba/mitsuba_bench.py")
                .arg(scene_file(scene))
                .args([
                    "--integrator",
                    integrator,
                    "--variants",
                    &MITSUBA_VARIANTS.join(","),
                    "--spp",
                    "scalar_rgb=64,llvm_ad_rgb=256",
                    "--max-depth",
                    &MAX_DEPTH.to_string(),
                    "--threads",
                    &threads.to_string(),
                    "--serve",
                ]),
        )?;
        check_threads(&ready, threads)?;
        let mut our_rates = vec![Vec::new(); mine.len()];
        let mut their_rates = vec![Vec::new(); MITSUBA_VARIANTS.len()];
        for round in 0..o.repeats.max(1) {
            for ((_, params), rates) in mine.iter().zip(&mut our_rates) {
                let st = timed_render(
                    loaded,
                    ours,
                    params,
                    (SIZE, SIZE),
                    o.seconds,
                    round as u64,
                    threads,
                )?;
                rates.push(st.samples_per_second());
            }
            let run = script.run()?;
            for (variant, rates) in MITSUBA_VARIANTS.iter().zip(&mut their_rates) {
                let rate = run[variant]["samples_per_second"].as_f64();
                rates.push(rate.ok_or(format!("mitsuba_bench.py gave no {variant} rate: {run}"))?);
            }
        }
        script.finish(false)?;
        let ours_line: Vec<String> = mine
            .iter()
            .zip(&our_rates)
            .map(|((label, _), r)| format!("{label} {:.3}", median(r.clone()) * 1e-6))
            .collect();
        println!(
            "  ours, the same rounds       M samples/s   {}",
            ours_line.join(", ")
        );
        for (variant, theirs) in MITSUBA_VARIANTS.iter().zip(&their_rates) {
            let ratios: Vec<String> = mine
                .iter()
                .zip(&our_rates)
                .map(|((label, _), rates)| {
                    format!("{label} / this = {}", RoundRatio::of_rounds(rates, theirs))
                })
                .collect();
            println!(
                "  {:<22} {:>13.3} M samples/s   {}",
                format!("{integrator} {variant}"),
                median(theirs.clone()) * 1e-6,
                ratios.join(", ")
            );
        }
    }
    Ok(())
}

/// SmallVCM's algorithms and ours on SmallVCM's Cornell box (bench/smallvcm/smallvcm-box.gltf
/// is our copy of its scene), 256×256, 8 segments, the same threads, each in its own process,
/// timed by wall clock and measured by peak memory the same way. SmallVCM must be the build
/// bench/smallvcm/README.md describes (with `-s 4 -l -r -n` and a wall-time line).
fn smallvcm(o: &BenchOptions, binary: &Path, threads: usize) -> Result<(), String> {
    let help = Command::new(binary)
        .arg("-h")
        .output()
        .map_err(|e| format!("cannot run SmallVCM at {}: {e}", binary.display()))?;
    let help =
        String::from_utf8_lossy(&help.stdout).to_string() + &String::from_utf8_lossy(&help.stderr);
    if !help.contains("-l") || !help.contains("-r") {
        return Err(format!(
            "{} is an unmodified SmallVCM: it has no -l/-r options and would render the wrong scene (see bench/smallvcm/README.md)",
            binary.display()
        ));
    }
    let me = std::env::current_exe().map_err(|e| e.to_string())?;
    let scene = "bench/smallvcm/smallvcm-box.gltf";
    let out = std::env::temp_dir().join(format!("bidirlab-svcm-{}", std::process::id()));
    println!(
        "\nSmallVCM ({}) against bidirlab on its Cornell box ({scene}), {SIZE}×{SIZE}, {MAX_DEPTH} segments, \
         {threads} threads, each run its own process, the two alternated (median of {} runs; ratio = median of the rounds' ratios, their range in brackets; peak = the process's maximum resident memory):",
        binary.display(),
        o.repeats
    );
    // Russian roulette from the first bounce, as SmallVCM's (which survives with the surface's
    // reflectance: ours with β's, the same on these Lambertian walls); bdpt without its
    // per-strategy layers, which SmallVCM does not make. `photon` is SmallVCM's ppm as its own
    // integrator (one photon per pixel, radius 0.003 of the scene's, Russian roulette on the
    // reflectance from the first bounce, as SmallVCM; its radius schedule is Hachisuka's).
    let pairs: [(&str, &str, &[&str]); 8] = [
        ("pt", "mis", &["rr_depth=1"]),
        ("lt", "light", &["rr_depth=1"]),
        ("bpt", "bdpt", &["rr_depth=1", "strategy_depth=0"]),
        ("bpt", "vcm", &["rr_depth=1", "mode=bpt"]),
        ("vcm", "vcm", &["rr_depth=1", "mode=vcm"]),
        ("bpm", "vcm", &["rr_depth=1", "mode=bpm"]),
        ("ppm", "vcm", &["rr_depth=1", "mode=ppm"]),
        ("ppm", "photon", &["alpha=0.75"]),
    ];
    // The bidirlab column is as wide as its longest label.
    let label = |ours: &str, params: &[&str]| {
        std::iter::once(ours)
            .chain(params.iter().copied())
            .collect::<Vec<_>>()
            .join(" ")
    };
    let width = pairs
        .iter()
        .map(|(_, ours, params)| label(ours, params).len())
        .max()
        .unwrap_or(0);
    println!(
        "  {:<5} {:>11} {:>9}   {:<width$} {:>11} {:>9}   ratio (range)",
        "alg", "M samples/s", "peak MiB", "bidirlab", "M samples/s", "peak MiB"
    );
    let pixels = (SIZE * SIZE) as f64;
    for (alg, ours, params) in pairs {
        // SmallVCM: a one-iteration probe sizes the timed runs to about `seconds` each.
        let svcm = |iterations: u64| -> Result<(f64, f64), String> {
            let run = run_measured(
                Command::new(binary)
                    .env("OMP_NUM_THREADS", threads.to_string())
                    .args([
                        "-s",
                        "4",
                        "-a",
                        alg,
                        "-r",
                        &SIZE.to_string(),
                        "-l",
                        &MAX_DEPTH.to_string(),
                    ])
                    .args([
                        "-n",
                        &threads.to_string(),
                        "-i",
                        &iterations.to_string(),
                        "-o",
                    ])
                    .arg(out.with_extension("pfm")),
            )?;
            let wall = run
                .stdout
                .split("[wall ")
                .nth(1)
                .and_then(|t| t.split(' ').next())
                .and_then(|t| t.parse::<f64>().ok())
                .ok_or_else(|| format!("SmallVCM printed no wall time: {}", run.stdout))?;
            Ok((iterations as f64 * pixels / wall, run.peak_mib))
        };
        let (probe, _) = svcm(1)?;
        let iterations = ((o.seconds * probe / pixels).round() as u64).max(1);
        // Alternated: SmallVCM's run, then ours, each round, so the host's drift lands on both.
        let (mut theirs, mut their_peak) = (Vec::new(), Vec::new());
        let (mut mine, mut my_peak) = (Vec::new(), Vec::new());
        for seed in 0..o.repeats.max(1) {
            let (r, m) = svcm(iterations)?;
            theirs.push(r);
            their_peak.push(m);
            let mut c = Command::new(&me);
            c.args([
                "render",
                scene,
                "-i",
                ours,
                "--width",
                &SIZE.to_string(),
                "--height",
                &SIZE.to_string(),
            ])
            .args([
                "--max-depth",
                &MAX_DEPTH.to_string(),
                "--threads",
                &threads.to_string(),
            ])
            .args([
                "--seed",
                &seed.to_string(),
                "--time",
                &o.seconds.to_string(),
                "--quiet",
                "-o",
            ])
            .arg(out.with_extension("exr"));
            for p in params {
                c.args(["-p", p]);
            }
            let run = run_measured(&mut c)?;
            let rate = run
                .stdout
                .split(" M samples/s")
                .next()
                .and_then(|t| t.rsplit(' ').next())
                .and_then(|t| t.parse::<f64>().ok())
                .ok_or_else(|| format!("no samples/s in: {}", run.stdout))?;
            mine.push(rate * 1e6);
            my_peak.push(run.peak_mib);
        }
        let ratio = RoundRatio::of_rounds(&mine, &theirs);
        let (theirs, mine) = (median(theirs), median(mine));
        println!(
            "  {:<5} {:>11.3} {:>9.0}   {:<width$} {:>11.3} {:>9.0}   {ratio}",
            alg,
            theirs * 1e-6,
            median(their_peak),
            label(ours, params),
            mine * 1e-6,
            median(my_peak),
        );
    }
    let _ = std::fs::remove_file(out.with_extension("pfm"));
    let _ = std::fs::remove_file(out.with_extension("exr"));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mitsuba_must_report_the_thread_count_of_every_variant() {
        let ready = |json: &str| serde_json::from_str::<serde_json::Value>(json).unwrap();
        let both = ready(r#"{"ready": true, "threads": {"scalar_rgb": 2, "llvm_ad_rgb": 2}}"#);
        assert_eq!(check_threads(&both, 2), Ok(()));
        let err = check_threads(&both, 1).unwrap_err();
        assert!(
            err.contains("scalar_rgb did not take 1 threads (its ready line gives 2 threads)"),
            "{err}"
        );
        let one = ready(r#"{"ready": true, "threads": {"scalar_rgb": 2}}"#);
        let err = check_threads(&one, 2).unwrap_err();
        assert!(
            err.contains("llvm_ad_rgb") && err.contains("no thread count"),
            "{err}"
        );
        assert!(check_threads(&ready(r#"{"ready": true}"#), 2).is_err());
        assert!(check_threads(&ready(r#"{"ready": true, "threads": 2}"#), 2).is_err());
    }
}
