//! `bidirlab bench`: prints the speed table of the README (see `bidirlab::bench`).

use bidirlab::bench::{height_field, measure_integrator, median, random_rays, trace_rate};
use bidirlab::scene::builtin;
use std::process::Command;
use std::sync::Arc;
use std::time::Instant;

pub struct BenchOptions {
    pub seconds: f64,
    pub repeats: usize,
    pub grid: u32,
    pub mitsuba: bool,
    pub sampler: Option<String>,
}

pub fn bench(o: &BenchOptions) -> Result<(), String> {
    let threads = rayon::current_num_threads();
    println!(
        "bidirlab bench: {threads} threads, medians of {} runs",
        o.repeats
    );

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

    let scene = Arc::new(builtin::open("cornell-box").map_err(|e| e.to_string())?);
    println!(
        "\nintegrators on cornell-box, 256×256, max depth 8 ({:.0} s per run): samples/s, rays/s, and the share of time in BVH queries (replayed alone)",
        o.seconds
    );
    println!(
        "  {:<22} {:>13} {:>11} {:>11} {:>9}",
        "integrator", "M samples/s", "M rays/s", "rays/spp", "tracing"
    );
    // Each integrator with its default sampler; then `mis` again with the independent
    // sampler, which is what the Mitsuba scene uses, for a like-for-like ratio.
    let mut runs: Vec<(&str, Option<String>)> = bidirlab::integrators::registry()
        .iter()
        .map(|info| (info.name, o.sampler.clone()))
        .collect();
    if o.sampler.is_none() {
        runs.push(("mis", Some("independent".into())));
    }
    let mut mis_rates: Vec<(String, f64)> = Vec::new();
    for (name, sampler) in runs {
        let mut params = vec![("max_depth".to_string(), "8".to_string())];
        if let Some(s) = &sampler {
            params.push(("sampler".into(), s.clone()));
        }
        let f = measure_integrator(&scene, name, &params, (256, 256), o.seconds, o.repeats)?;
        let label = match &sampler {
            Some(s) if o.sampler.is_none() => format!("{name} ({s})"),
            _ => name.to_string(),
        };
        if name == "mis" {
            mis_rates.push((label.clone(), f.samples_per_second));
        }
        println!(
            "  {:<22} {:>13.3} {:>11.2} {:>11.2} {:>8.0}%",
            label,
            f.samples_per_second * 1e-6,
            f.rays_per_second * 1e-6,
            f.rays_per_sample,
            100.0 * f.trace_share
        );
    }

    if o.mitsuba {
        println!("\nMitsuba 3 `path` on the same scene, resolution and depth (bench/mitsuba/mitsuba_bench.py):");
        let json =
            std::env::temp_dir().join(format!("bidirlab-mitsuba-{}.json", std::process::id()));
        let status = Command::new("python3")
            .args([
                "bench/mitsuba/mitsuba_bench.py",
                "assets/cornell-box.gltf",
                "--variants",
                "scalar_rgb,llvm_ad_rgb",
                "--spp",
                "scalar_rgb=64,llvm_ad_rgb=256",
                "--max-depth",
                "8",
                "--repeats",
                &o.repeats.to_string(),
                "--json",
            ])
            .arg(&json)
            .status()
            .map_err(|e| format!("cannot run python3 for the Mitsuba comparison: {e}"))?;
        if !status.success() {
            return Err("the Mitsuba benchmark failed (is `pip install mitsuba numpy` done? see bench/mitsuba/README.md)".into());
        }
        let text =
            std::fs::read_to_string(&json).map_err(|e| format!("{}: {e}", json.display()))?;
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", json.display()))?;
        for r in v["results"].as_array().into_iter().flatten() {
            let variant = r["variant"].as_str().unwrap_or("?");
            let rate = r["samples_per_second"].as_f64().unwrap_or(0.0);
            let ratios: Vec<String> = mis_rates
                .iter()
                .map(|(label, mis)| {
                    let ratio = if rate > 0.0 { mis / rate } else { 0.0 };
                    format!("{label} / this = {ratio:.2}")
                })
                .collect();
            println!(
                "  {:<22} {:>13.3} M samples/s   {}",
                variant,
                rate * 1e-6,
                ratios.join(", ")
            );
        }
        let _ = std::fs::remove_file(&json);
    }
    Ok(())
}
