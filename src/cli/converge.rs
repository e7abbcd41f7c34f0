//! `bidirlab converge` and `bidirlab report`: the command-line faces of
//! [`bidirlab::converge`].

use super::commands::parse_params;
use bidirlab::converge::output::{file_stem, summary_table, write_outputs, OutputOptions, RunInfo};
use bidirlab::converge::report::{generate, ReportOptions};
use bidirlab::converge::{
    check_shared_params, floor_notes, obtain_reference, parse_integrator_list, run_all,
    settings_for, ConvergeOptions, ReferenceChoice, DEFAULT_CHECKPOINTS, MIN_CHECKPOINTS,
    SLICE_SECONDS,
};
use bidirlab::integrators;
use bidirlab::scene::builtin;
use bidirlab::session::RenderSettings;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(clap::Args, Debug)]
pub struct ConvergeArgs {
    /// A built-in scene name or a .gltf/.glb file
    pub scene: String,
    /// Integrators to compare, comma-separated, each with its own parameters after colons:
    /// e.g. `naive,nee,mis:heuristic=power` (default: every registered integrator)
    #[arg(long, value_name = "LIST")]
    pub integrators: Option<String>,
    /// Linear reference image (EXR) of the render's size [default: the scene's shipped
    /// reference where it applies, else one rendered with --reference-integrator]
    #[arg(long, value_name = "FILE.exr", conflicts_with_all = ["reference_integrator"])]
    pub reference: Option<PathBuf>,
    /// Render the reference with this integrator (KEY=VALUE parameters after colons, as in
    /// --integrators) instead of using the shipped one
    #[arg(long, value_name = "NAME")]
    pub reference_integrator: Option<String>,
    /// Render seconds for a rendered reference [default: 10 × --time]
    #[arg(long, value_name = "S")]
    pub reference_time: Option<f64>,
    /// Render seconds per integrator (paused time excluded)
    #[arg(long, default_value_t = 5.0, value_name = "SECONDS")]
    pub time: f64,
    /// Checkpoints per run, log-spaced in time
    #[arg(long, default_value_t = DEFAULT_CHECKPOINTS)]
    pub checkpoints: usize,
    /// Size, depth (for every integrator), seed and threads
    #[command(flatten)]
    pub image: super::ImageArgs,
    /// Parameter KEY=VALUE for every listed integrator that has it (repeatable); an
    /// integrator's own parameters in --integrators win
    #[arg(long = "param", short = 'p', value_name = "KEY=VALUE")]
    pub params: Vec<String>,
    /// Exposure in stops of the equal-time strip
    #[arg(long, default_value_t = 0.0)]
    pub exposure: f32,
    /// Output folder (created if missing)
    #[arg(long, short = 'o', value_name = "DIR")]
    pub output: PathBuf,
    #[command(flatten)]
    pub limits: super::LimitArgs,
}

#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Folder that receives tradeoffs.md and tradeoffs/<scene>/
    #[arg(long, short = 'o', default_value = "docs", value_name = "DIR")]
    pub output: PathBuf,
    /// Render seconds per integrator and scene
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS")]
    pub time: f64,
    /// Image width (a divisor of 256, so that the shipped references apply)
    #[arg(long, default_value_t = 128)]
    pub width: u32,
    /// Image height
    #[arg(long, default_value_t = 128)]
    pub height: u32,
    /// Integrators [default: every registered integrator with its defaults]
    #[arg(long, value_name = "LIST")]
    pub integrators: Option<String>,
    /// Scenes, comma-separated [default: every built-in scene]
    #[arg(long, value_name = "LIST")]
    pub scenes: Option<String>,
    /// Checkpoints per run
    #[arg(long, default_value_t = DEFAULT_CHECKPOINTS)]
    pub checkpoints: usize,
    /// Render threads (default: one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

fn check_time(flag: &str, t: f64) -> Result<(), String> {
    if t > 0.0 && t.is_finite() {
        Ok(())
    } else {
        Err(format!("{flag} {t}: must be a positive number of seconds"))
    }
}

fn check_checkpoints(n: usize) -> Result<(), String> {
    if (MIN_CHECKPOINTS..=10_000).contains(&n) {
        Ok(())
    } else {
        Err(format!(
            "--checkpoints {n}: must be within {MIN_CHECKPOINTS}..10000"
        ))
    }
}

fn all_integrators() -> String {
    integrators::names().join(",")
}

pub fn converge(a: &ConvergeArgs) -> Result<(), String> {
    check_time("--time", a.time)?;
    if let Some(t) = a.reference_time {
        check_time("--reference-time", t)?;
    }
    check_checkpoints(a.checkpoints)?;
    let specs = parse_integrator_list(a.integrators.as_deref().unwrap_or(&all_integrators()))?;
    let mut shared = parse_params(&a.params)?;
    if let Some(d) = a.image.max_depth {
        shared.retain(|(k, _)| k != "max_depth");
        shared.push(("max_depth".into(), d.to_string()));
    }
    check_shared_params(&specs, &shared)?;
    let scene =
        Arc::new(builtin::open_with(&a.scene, &a.limits.options(None)).map_err(|e| e.to_string())?);
    let base = a.image.settings("mis", &scene);
    let settings = specs
        .iter()
        .map(|s| settings_for(s, &base, &shared))
        .collect::<Result<Vec<_>, _>>()?;
    std::fs::create_dir_all(&a.output)
        .map_err(|e| format!("--output {}: {e}", a.output.display()))?;

    let reference_time = a.reference_time.unwrap_or(10.0 * a.time);
    let choice = match (&a.reference, &a.reference_integrator) {
        (Some(f), _) => ReferenceChoice::File(f.clone()),
        (None, Some(r)) => {
            let spec = parse_integrator_list(r)
                .map_err(|e| e.replace("--integrators", "--reference-integrator"))?;
            let spec = spec
                .into_iter()
                .next()
                .ok_or("--reference-integrator: empty")?;
            let s = settings_for(&spec, &base, &shared)?;
            ReferenceChoice::Render {
                integrator: spec.name,
                params: s.params,
                seconds: reference_time,
            }
        }
        (None, None) => {
            let s = settings_for(&parse_integrator_list("mis")?.remove(0), &base, &shared)?;
            ReferenceChoice::Auto {
                integrator: "mis".into(),
                params: s.params,
                seconds: reference_time,
            }
        }
    };
    let (reference, notes) = obtain_reference(&scene, &a.scene, &choice, &settings, &mut |l| {
        println!("{l}")
    })?;
    println!("reference: {}", reference.description);
    if let Some(f) = reference.noise_floor {
        println!("reference noise: about {f:.2e} of every relMSE below is the reference's own");
    }
    println!(
        "{} at {}×{}: {} integrator{} × {} s each, {} checkpoints per run",
        a.scene,
        base.width,
        base.height,
        specs.len(),
        if specs.len() == 1 { "" } else { "s" },
        a.time,
        a.checkpoints
    );
    let opts = ConvergeOptions {
        time: a.time,
        checkpoints: a.checkpoints,
    };
    let labelled: Vec<(String, RenderSettings)> = specs
        .iter()
        .map(|s| s.label.clone())
        .zip(settings.iter().cloned())
        .collect();
    println!(
        "rendering them in turns (a quarter of the render time so far, at most {} ms), so that other work on the machine falls on all alike …",
        (SLICE_SECONDS * 1e3).round()
    );
    let mut n = 0usize;
    let runs = run_all(scene.clone(), &labelled, &reference, &opts, &mut |_, _| {
        n += 1;
        if n.is_multiple_of(4) {
            print!(".");
            let _ = std::io::stdout().flush();
        }
    })?;
    println!();
    for r in &runs {
        let last = r.curve.last().copied().unwrap_or_default();
        println!(
            "  {:<24} {} spp in {:.2} s, relMSE {:.3e}, {} dropped; {} checkpoints took {:.1} ms (wall {:.2} s)",
            r.label,
            last.spp,
            last.elapsed,
            last.rel_mse,
            last.dropped,
            r.curve.checkpoints.len(),
            r.curve.overhead() * 1e3,
            r.wall
        );
    }
    let mut notes = notes;
    for n in floor_notes(&runs, reference.noise_floor) {
        println!("note: {n}");
        notes.push(n);
    }
    let info = RunInfo {
        scene: a.scene.clone(),
        width: base.width,
        height: base.height,
        time: a.time,
        checkpoints: a.checkpoints,
        threads: a.image.threads,
        reference: reference.description.clone(),
        reference_floor: reference.noise_floor,
        notes,
    };
    let oopts = OutputOptions {
        exposure: a.exposure,
        ..Default::default()
    };
    let (summary, _) = write_outputs(&a.output, &info, &runs, &reference, &oopts)?;
    let overhead: f64 = runs.iter().map(|r| r.curve.overhead()).sum();
    let count: usize = runs.iter().map(|r| r.curve.checkpoints.len()).sum();
    println!(
        "checkpoints: {count} in all, {:.1} ms of snapshot and scoring ({:.0} µs each) while paused, not counted as render time",
        overhead * 1e3,
        overhead * 1e6 / count.max(1) as f64
    );
    println!();
    print!("{}", summary_table(&summary));
    println!();
    let exrs: Vec<String> = runs
        .iter()
        .map(|r| format!("{}.exr", file_stem(&r.label)))
        .collect();
    println!(
        "wrote {}: convergence.csv, convergence.png, equal-time.png, summary.md, {}, reference.exr",
        a.output.display(),
        exrs.join(", ")
    );
    Ok(())
}

pub fn report(a: &ReportArgs) -> Result<(), String> {
    check_time("--time", a.time)?;
    check_checkpoints(a.checkpoints)?;
    let integrators = a
        .integrators
        .as_deref()
        .map(parse_integrator_list)
        .transpose()?;
    let scenes = a.scenes.as_deref().map(|s| {
        s.split(',')
            .map(|x| x.trim().to_string())
            .collect::<Vec<_>>()
    });
    if let Some(sc) = &scenes {
        for s in sc {
            if !builtin::names().contains(&s.as_str()) {
                return Err(format!(
                    "--scenes: '{s}' is not a built-in scene ({})",
                    builtin::names().join(", ")
                ));
            }
        }
    }
    let opts = ReportOptions {
        time: a.time,
        width: a.width,
        height: a.height,
        checkpoints: a.checkpoints,
        threads: a.threads,
        seed: 0,
        integrators,
        scenes,
    };
    let path = generate(&a.output, &opts, &mut |line| println!("{line}"))?;
    println!("wrote {}", path.display());
    Ok(())
}
