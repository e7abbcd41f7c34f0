//! `bidirlab converge` end to end, and the library pieces it stands on, at low resolution and
//! short times (each render here is a second or less).

use bidirlab::converge::output::{read_csv, write_outputs, OutputOptions, RunInfo};
use bidirlab::converge::{
    fit_log_log, run_one, ConvergeOptions, Curve, Reference, Summary, MIN_CHECKPOINTS,
};
use bidirlab::film::LayerImage;
use bidirlab::scene::{builtin, Material, SceneBuilder};
use bidirlab::session::{RenderSession, RenderSettings};
use glam::Vec3;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::time::Duration;

/// The tests that measure time take turns: run side by side on two cores, they would measure
/// each other.
fn timing_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bidirlab-converge-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn bidirlab(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bidirlab"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The table rows of summary.md, as cells, keyed by integrator.
fn summary_rows(md: &str) -> Vec<Vec<String>> {
    md.lines()
        .filter(|l| {
            l.starts_with("| ") && !l.starts_with("| integrator") && !l.starts_with("| ---")
        })
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

/// The whole command on a built-in scene: files, ≥ 20 checkpoints, the summary's numbers
/// recomputed from the CSV, and the slopes.
///
/// Slope tolerance, and why: the sampler is `independent` here, so an unbiased integrator's
/// expected relMSE is exactly C/samples and its slope against samples is −1; the fit over 24
/// checkpoints of a 64×64 image scatters by about ±0.05 from run to run (measured over repeated
/// runs), so that slope must be within 0.15 of −1. The slope against seconds (the summary's)
/// also carries throughput changes: this machine is shared, and a run's samples per second were
/// seen to change by 2× within one second when other work started. It must be within 0.4 of
/// −1: a catch for a broken clock or schedule (a paused-time leak flattens it towards 0), not a
/// statistical claim.
#[test]
fn converge_end_to_end_on_a_builtin_scene() {
    let _turn = timing_lock();
    let dir = temp_dir("e2e");
    let d = dir.to_str().unwrap();
    let (ok, out, err) = bidirlab(&[
        "converge",
        "cornell-box",
        "--integrators",
        "nee,mis:heuristic=power",
        "--time",
        "1",
        "--width",
        "64",
        "--height",
        "64",
        "--param",
        "sampler=independent",
        "--output",
        d,
    ]);
    assert!(ok, "{out}\n{err}");
    // It says which reference it used, and what checkpoints cost.
    assert!(
        out.contains("reference: tests/data/cornell-box.exr"),
        "{out}"
    );
    assert!(out.contains("box-downsampled 256×256 → 64×64"), "{out}");
    assert!(out.contains("not counted as render time"), "{out}");
    for f in [
        "convergence.csv",
        "convergence.png",
        "equal-time.png",
        "summary.md",
        "nee.exr",
        "mis_heuristic-power.exr",
        "reference.exr",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let plot = image::open(dir.join("convergence.png")).unwrap();
    assert!(plot.width() >= 600 && plot.height() >= 400);
    let strip = image::open(dir.join("equal-time.png")).unwrap();
    assert!(
        strip.width() > 3 * 160,
        "three tiles, scaled up to be labelled"
    );

    let csv = std::fs::read_to_string(dir.join("convergence.csv")).unwrap();
    assert!(!csv.contains("NaN") && !csv.contains("inf"));
    let curves = read_csv(&csv).unwrap();
    assert_eq!(curves.len(), 2);
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(!md.contains("NaN"), "{md}");
    let rows = summary_rows(&md);
    assert_eq!(rows.len(), 2, "{md}");
    let summary = Summary::from_curves(&curves);
    let target = summary.target_rel_mse.unwrap();
    assert!(
        md.contains(&format!("time to relMSE {target:.4e} (s)")),
        "{md}"
    );

    for (curve, row) in curves.iter().zip(&rows) {
        assert!(
            curve.checkpoints.len() >= MIN_CHECKPOINTS,
            "{} checkpoints",
            curve.checkpoints.len()
        );
        let n = curve.checkpoints.len();
        assert!(
            curve.checkpoints.iter().all(|c| c.spp >= 1),
            "every checkpoint has a whole pass"
        );
        assert!(curve
            .checkpoints
            .windows(2)
            .all(|w| w[1].samples > w[0].samples && w[1].elapsed > w[0].elapsed));
        let last = curve.checkpoints[n - 1];
        assert!(
            (last.elapsed - 1.0).abs() < 0.1,
            "ends on time: {}",
            last.elapsed
        );
        // Columns: integrator, spp, samples, seconds, relMSE, slope, r², slope vs samples,
        // time to target, × fastest, dropped.
        assert_eq!(row[0], curve.label);
        assert_eq!(row[1].parse::<u64>().unwrap(), last.spp);
        assert_eq!(row[2].parse::<u64>().unwrap(), last.samples);
        assert!(close(row[3].parse().unwrap(), last.elapsed, 1e-3));
        assert!(close(row[4].parse().unwrap(), last.rel_mse, 1e-4));
        // The slope, recomputed here from the CSV's own columns.
        let slope = fit_log_log(curve.checkpoints.iter().map(|c| (c.elapsed, c.rel_mse)))
            .unwrap()
            .slope;
        assert!(
            (row[5].parse::<f64>().unwrap() - slope).abs() < 1e-3,
            "{} vs {slope}",
            row[5]
        );
        let slope_samples = fit_log_log(
            curve
                .checkpoints
                .iter()
                .map(|c| (c.samples as f64, c.rel_mse)),
        )
        .unwrap()
        .slope;
        assert!((row[7].parse::<f64>().unwrap() - slope_samples).abs() < 1e-3);
        assert!(
            (slope_samples + 1.0).abs() < 0.15,
            "{}: slope vs samples {slope_samples}",
            curve.label
        );
        assert!(
            (slope + 1.0).abs() < 0.4,
            "{}: slope vs seconds {slope}",
            curve.label
        );
        let t = curve.time_to(target).unwrap();
        assert!(close(
            row[8].trim_end_matches('*').parse().unwrap(),
            t.seconds,
            1e-3
        ));
        assert_eq!(row[10].parse::<u64>().unwrap(), last.dropped);
    }
    // The worst run's time to the common error is its whole run; the ratio column is
    // consistent with the times.
    let times: Vec<f64> = rows
        .iter()
        .map(|r| r[8].trim_end_matches('*').parse().unwrap())
        .collect();
    let best = times.iter().cloned().fold(f64::INFINITY, f64::min);
    for (r, t) in rows.iter().zip(&times) {
        assert!(close(r[9].parse().unwrap(), t / best, 1e-2), "{r:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Without a reference that applies (a size 256 does not divide, a shallow max depth), it
/// renders one, says so, and scores against it.
#[test]
fn renders_its_own_reference_when_none_applies() {
    let _turn = timing_lock();
    let dir = temp_dir("ownref");
    let d = dir.to_str().unwrap();
    let (ok, out, err) = bidirlab(&[
        "converge",
        "cornell-box",
        "--integrators",
        "naive,nee",
        "--time",
        "0.3",
        "--width",
        "24",
        "--height",
        "16",
        "--max-depth",
        "3",
        "--reference-time",
        "0.6",
        "--output",
        d,
    ]);
    assert!(ok, "{out}\n{err}");
    assert!(out.contains("rendering one with mis for 0.6 s"), "{out}");
    assert!(out.contains("rendered a reference instead"), "{out}");
    assert!(
        out.contains("the reference's own noise"),
        "nee gets close to it: {out}"
    );
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(
        md.contains("reference: rendered here with mis (max_depth=3"),
        "{md}"
    );
    assert!(
        md.contains("the reference's own noise contributes about"),
        "{md}"
    );
    let reference = bidirlab::image_io::read_image(&dir.join("reference.exr")).unwrap();
    assert_eq!((reference.width, reference.height), (24, 16));
    // The rendered reference serves as --reference too.
    let dir2 = temp_dir("givenref");
    let r = dir.join("reference.exr");
    let (ok, out, err) = bidirlab(&[
        "converge",
        "cornell-box",
        "--integrators",
        "nee",
        "--time",
        "0.2",
        "--width",
        "24",
        "--height",
        "16",
        "--max-depth",
        "3",
        "--reference",
        r.to_str().unwrap(),
        "-o",
        dir2.to_str().unwrap(),
    ]);
    assert!(ok, "{out}\n{err}");
    assert!(out.contains("(given)"), "{out}");
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_dir_all(&dir2).ok();
}

#[test]
fn user_errors_are_messages_not_panics() {
    let _turn = timing_lock();
    let dir = temp_dir("errors");
    let d = dir.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--integrators", "bogus"], "unknown integrator 'bogus'"),
        (&["--integrators", "mis:heuristic=fancy"], "heuristic=fancy"),
        (&["--integrators", "nee,nee"], "listed twice"),
        (
            &["--integrators", "naive", "--param", "heuristic=power"],
            "none of the integrators",
        ),
        (&["--integrators", "nee", "--time=-1"], "--time -1"),
        (&["--integrators", "nee", "--time", "NaN"], "--time NaN"),
        (
            &["--integrators", "nee", "--checkpoints", "5"],
            "--checkpoints 5",
        ),
        (
            &[
                "--integrators",
                "nee",
                "--width",
                "0",
                "--height",
                "8",
                "--reference-time",
                "0.1",
            ],
            "image size",
        ),
        (
            &["--integrators", "nee", "--reference", "/no/such/file.exr"],
            "cannot read",
        ),
        (
            &["--integrators", "nee", "--reference-time", "0"],
            "--reference-time 0",
        ),
        (
            &["--integrators", "nee", "--reference-integrator", "bogus"],
            "unknown integrator 'bogus'",
        ),
    ];
    for (extra, expect) in cases {
        let mut args = vec!["converge", "cornell-box", "-o", d];
        args.extend_from_slice(extra);
        if !extra.iter().any(|a| a.starts_with("--time")) {
            args.extend_from_slice(&["--time", "0.2"]);
        }
        let (ok, out, err) = bidirlab(&args);
        assert!(!ok, "{args:?} should fail:\n{out}");
        assert!(
            err.contains(expect),
            "{args:?}: expected '{expect}' in:\n{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    // A reference of the wrong size names the size to use.
    let (ok, _, err) = bidirlab(&[
        "converge",
        "cornell-box",
        "--integrators",
        "nee",
        "--width",
        "32",
        "--height",
        "32",
        "--reference",
        "tests/data/cornell-box.exr",
        "-o",
        d,
    ]);
    assert!(!ok && err.contains("--width 256 --height 256"), "{err}");
    let (ok, _, err) = bidirlab(&["converge", "no-such-scene", "-o", d]);
    assert!(!ok && err.contains("built-in"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A checkpoint costs the render no time: while it is taken the session is paused, and the
/// figures it records are the settled film's.
#[test]
fn checkpoints_pause_the_render() {
    let _turn = timing_lock();
    let scene = Arc::new(builtin::open("cornell-box").unwrap());
    let reference = Reference::new(LayerImage::new(16, 16), "black");
    let session = RenderSession::new(scene, RenderSettings::new("nee", 16, 16)).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    session.pause_and_wait();
    let a = session.stats();
    std::thread::sleep(Duration::from_millis(30));
    let b = session.stats();
    assert_eq!(
        (a.elapsed, a.samples, a.spp),
        (b.elapsed, b.samples, b.spp),
        "paused means still"
    );
    assert!(a.spp >= 1);
    session.resume();
    let mut curve = Curve::new("nee");
    let mut last = 0.0;
    for _ in 0..5 {
        std::thread::sleep(Duration::from_millis(20));
        let (c, img) = curve.checkpoint(&session, &reference).unwrap();
        assert!(c.elapsed > last && c.overhead >= 0.0 && c.overhead < 0.5);
        assert_eq!((img.width, img.height), (16, 16));
        last = c.elapsed;
    }
    assert!(!session.is_paused(), "a checkpoint resumes what it paused");
    // A session the user paused stays paused.
    session.pause_and_wait();
    let before = session.stats().elapsed;
    curve.checkpoint(&session, &reference).unwrap();
    assert!(session.is_paused());
    assert_eq!(session.stats().elapsed, before);
    assert_eq!(curve.checkpoints.len(), 6);
}

/// A black scene against a black reference: every error is zero, so nothing can be fitted or
/// compared; the outputs must say so without a NaN anywhere.
#[test]
fn zero_error_runs_write_no_nan() {
    let _turn = timing_lock();
    let mut b = SceneBuilder::new("dark");
    let m = b.add_material(Material::lambertian(Vec3::splat(0.5)));
    b.add_flat_triangle(
        [
            Vec3::new(-1.0, -1.0, -3.0),
            Vec3::new(1.0, -1.0, -3.0),
            Vec3::new(0.0, 1.0, -3.0),
        ],
        m,
    );
    let scene = Arc::new(b.build());
    let reference = Reference::new(LayerImage::new(8, 8), "black");
    let opts = ConvergeOptions {
        time: 0.2,
        checkpoints: MIN_CHECKPOINTS,
    };
    let runs: Vec<_> = ["naive", "mis"]
        .iter()
        .map(|name| {
            let s = RenderSettings::new(name, 8, 8);
            run_one(scene.clone(), name, &s, &reference, &opts, &mut |_| {}).unwrap()
        })
        .collect();
    for r in &runs {
        assert!(r.curve.checkpoints.len() >= MIN_CHECKPOINTS);
        assert!(r
            .curve
            .checkpoints
            .iter()
            .all(|c| c.rel_mse == 0.0 && c.mape == 0.0));
        assert!(r.curve.fit().is_none());
    }
    let dir = temp_dir("dark");
    let info = RunInfo {
        scene: "dark".into(),
        width: 8,
        height: 8,
        time: 0.2,
        checkpoints: MIN_CHECKPOINTS,
        threads: 0,
        reference: "black".into(),
        reference_floor: None,
        notes: vec![],
    };
    let (summary, written) =
        write_outputs(&dir, &info, &runs, &reference, &OutputOptions::default()).unwrap();
    assert!(summary.target_rel_mse.is_none());
    for f in &written.files {
        if f.extension().is_some_and(|e| e == "md" || e == "csv") {
            let text = std::fs::read_to_string(f).unwrap();
            assert!(
                !text.contains("NaN") && !text.contains("inf"),
                "{}:\n{text}",
                f.display()
            );
        }
    }
    assert!(Path::new(&dir.join("convergence.png")).is_file());
    std::fs::remove_dir_all(&dir).ok();
}

/// A pass longer than a turn: `vcm` tracing 120 000 light sub-paths a pass at 16×16 takes
/// about 0.19 s on the two cores of the Zen 1 machine (`bidirlab render cornell-box -i vcm
/// --width 16 --height 16 --param light_paths=120000 --spp 10`), nearly four of the 50 ms turns
/// `run_all` takes, and a pause ends a pass unfinished (its light phase comes before any pixel
/// gets a sample). Each turn that renders nothing goes on until a pass is done, so the runs
/// finish with their checkpoints instead of being cut short for ever (the report once hung on
/// `door` this way under load). Not longer: the first pass must end within half of `time`, and
/// 300 000 light sub-paths (0.49 s a pass alone) took longer than that while the file's other
/// tests shared the two cores, failing with "one pass ... takes more than 0.799 s".
#[test]
fn passes_longer_than_a_turn_still_progress() {
    let _timing = timing_lock();
    let scene = Arc::new(builtin::open("cornell-box").unwrap());
    let reference = Reference::new(LayerImage::new(16, 16), "black");
    let opts = ConvergeOptions {
        time: 1.5,
        checkpoints: MIN_CHECKPOINTS,
    };
    let runs: Vec<(String, RenderSettings)> = [("mis", None), ("vcm", Some("120000"))]
        .into_iter()
        .map(|(name, paths)| {
            let mut s = RenderSettings::new(name, 16, 16);
            if let Some(p) = paths {
                // Two threads, so that the pass is as long on a many-core host as measured.
                s = s.with_param("light_paths", p);
                s.threads = 2;
            }
            (name.to_string(), s)
        })
        .collect();
    let t0 = std::time::Instant::now();
    let results =
        bidirlab::converge::run_all(scene, &runs, &reference, &opts, &mut |_, _| {}).unwrap();
    println!("both runs in {:.1} s", t0.elapsed().as_secs_f64());
    for r in &results {
        println!(
            "{}: {} checkpoints, {} spp",
            r.label,
            r.curve.checkpoints.len(),
            r.stats.spp
        );
        assert!(r.curve.checkpoints.len() >= 2, "{}", r.label);
    }
}
