//! The command line end to end: render, compare, info, and its errors.

mod common;
use common::{temporaries, unwritable_folder};
use std::path::PathBuf;
use std::process::{Command, Output};

fn bidirlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bidirlab"))
        .args(args)
        .output()
        .expect("run bidirlab")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bidirlab-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn render_writes_exr_and_png_and_reports_one_line() {
    let exr = scratch("c.exr");
    let o = bidirlab(&[
        "render",
        "cornell-box",
        "--integrator",
        "nee",
        "--spp",
        "4",
        "--width",
        "40",
        "--height",
        "30",
        "--max-depth",
        "3",
        "--param",
        "sampler=independent",
        "--quiet",
        "--output",
        exr.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(
        line.starts_with("nee: 4 spp in ")
            && line.contains("samples/s")
            && line.contains("0 dropped"),
        "{line}"
    );
    let img = bidirlab::image_io::read_image(&exr).unwrap();
    assert_eq!((img.width, img.height), (40, 30));
    assert!(img.mean().x > 0.0);
    let png = scratch("c.png");
    let o = bidirlab(&[
        "render",
        "cornell-box",
        "--spp",
        "2",
        "--width",
        "16",
        "--height",
        "16",
        "--quiet",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(image::open(&png).unwrap().width(), 16);
    // An image against itself: all errors zero.
    let o = bidirlab(&["compare", exr.to_str().unwrap(), exr.to_str().unwrap()]);
    let t = text(&o);
    assert!(
        o.status.success() && t.contains("RMSE   0.000000") && t.contains("relMSE 0.000000"),
        "{t}"
    );
}

#[test]
fn time_limited_render() {
    let exr = scratch("t.exr");
    let o = bidirlab(&[
        "render",
        "cornell-box",
        "--time",
        "0.3",
        "--width",
        "32",
        "--height",
        "32",
        "--quiet",
        "-o",
        exr.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let line = String::from_utf8_lossy(&o.stdout).to_string();
    let secs: f64 = line
        .split(" spp in ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    // At least the time asked for; the render stops within a band of it (not timed further:
    // the machine is shared).
    assert!(secs >= 0.3, "{line}");
}

#[test]
fn bad_arguments_say_what_is_valid() {
    let out = scratch("x.exr");
    let o = bidirlab(&[
        "render",
        "cornell-box",
        "--param",
        "heuristic=balance",
        "-i",
        "nee",
        "-o",
        out.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(
        !o.status.success()
            && t.contains("unknown parameter 'heuristic'")
            && t.contains("max_depth, rr_depth, sampler"),
        "{t}"
    );
    let o = bidirlab(&[
        "render",
        "cornell-box",
        "-i",
        "sppm",
        "-o",
        out.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(
        !o.status.success() && t.contains("valid integrators: naive, nee, mis, light, bdpt, vcm"),
        "{t}"
    );
    let o = bidirlab(&[
        "render",
        "cornell-box",
        "-i",
        "mis",
        "-p",
        "heuristic=fixed:2",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        text(&o).contains("fixed:W with W in [0, 1]"),
        "{}",
        text(&o)
    );
    let o = bidirlab(&[
        "render",
        "cornell-box",
        "-o",
        scratch("x.jpg").to_str().unwrap(),
    ]);
    assert!(
        text(&o).contains("use .exr (linear) or .png (display)"),
        "{}",
        text(&o)
    );
    let o = bidirlab(&["render", "no-such-scene.gltf", "-o", out.to_str().unwrap()]);
    let t = text(&o);
    assert!(
        t.contains("no-such-scene.gltf") && t.contains("not a built-in scene"),
        "{t}"
    );
    let o = bidirlab(&[
        "compare",
        out.to_str().unwrap(),
        "tests/data/cornell-box.exr",
    ]);
    assert!(
        !o.status.success() && text(&o).contains("x.exr"),
        "{}",
        text(&o)
    );
}

#[test]
fn info_describes_the_scene() {
    let o = bidirlab(&["info", "caustic-glass"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    for want in [
        "triangles: ",
        "lambertian",
        "mirror",
        "smooth dielectric",
        "emissive triangles: 2",
        "punctual lights: 0",
        "camera: at",
        "ignored: nothing",
    ] {
        assert!(t.contains(want), "missing '{want}' in:\n{t}");
    }
    let o = bidirlab(&["info", "--integrators"]);
    let t = text(&o);
    assert!(t.contains("heuristic") && t.contains("cornell-box"), "{t}");
}

/// A write that fails part way (the file-size limit stands in for a full disk: both fail the
/// write with an error from the kernel) or cannot start (a read-only folder) names the file
/// and the reason, exits non-zero, keeps the file that was there and leaves no partial file.
#[test]
fn failed_writes_keep_the_old_file_and_leave_nothing_behind() {
    let out = scratch("full-disk.exr");
    std::fs::write(&out, b"the user's earlier render").unwrap();
    // SIGXFSZ ignored (inherited through exec), so the write returns EFBIG instead of the
    // signal killing the process; a 32 x 32 EXR is over 8 KiB.
    let script = format!(
        "trap '' XFSZ; ulimit -f 8; exec '{}' render cornell-box -i nee --spp 1 --width 32 --height 32 --quiet -o '{}'",
        env!("CARGO_BIN_EXE_bidirlab"),
        out.display()
    );
    let o = Command::new("bash")
        .arg("-c")
        .arg(&script)
        .output()
        .unwrap();
    let t = text(&o);
    assert!(!o.status.success(), "{t}");
    assert!(
        t.contains(&out.display().to_string()) && t.contains("cannot write"),
        "{t}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"the user's earlier render");
    assert!(temporaries(out.parent().unwrap()).is_empty(), "{t}");

    let Some(dir) = unwritable_folder(&scratch("read-only")) else {
        eprintln!("NOTICE: no unwritable folder here: the read-only case is not checked");
        return;
    };
    let target = dir.join("render.png");
    let o = bidirlab(&[
        "render",
        "cornell-box",
        "-i",
        "nee",
        "--spp",
        "1",
        "--width",
        "16",
        "--height",
        "16",
        "--quiet",
        "-o",
        target.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(!o.status.success(), "{t}");
    assert!(
        t.contains(&target.display().to_string()) && t.contains("cannot write"),
        "{t}"
    );
    assert!(!target.exists() && temporaries(&dir).is_empty(), "{t}");
}

/// Hostile files that ask for more than a limit allows (a PNG header claiming 65 535² pixels,
/// a petabyte buffer, an accessor of 10^10 elements, a hierarchy 1025 deep) are refused with
/// their limit named, and the process's peak resident memory stays within 32 MiB: the limits
/// are checked before anything is allocated. Measured by `/usr/bin/time -v` (CI installs it;
/// elsewhere the test says it is missing and checks the errors alone).
#[test]
fn hostile_files_fail_within_a_memory_bound() {
    let seeds = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/gltf_bytes");
    let timer = std::path::Path::new("/usr/bin/time");
    if !timer.exists() {
        eprintln!("NOTICE: no /usr/bin/time: peak memory of hostile files not measured");
    }
    for (file, limit) in [
        ("png-bomb.gltf", "--max-image-size"),
        ("petabyte.gltf", "--max-buffer-bytes"),
        ("huge.gltf", "--max-accessor-count"),
        ("deep.gltf", "--max-node-depth"),
    ] {
        let path = seeds.join(file);
        let o = if timer.exists() {
            Command::new(timer)
                .arg("-v")
                .arg(env!("CARGO_BIN_EXE_bidirlab"))
                .args(["info", path.to_str().unwrap()])
                .output()
                .unwrap()
        } else {
            bidirlab(&["info", path.to_str().unwrap()])
        };
        let t = text(&o);
        assert!(!o.status.success(), "{file}: {t}");
        assert!(t.contains(file) && t.contains(limit), "{file}: {t}");
        if let Some(kb) = t.lines().find_map(|l| {
            l.trim()
                .strip_prefix("Maximum resident set size (kbytes): ")
        }) {
            let mib = kb.trim().parse::<f64>().unwrap() / 1024.0;
            eprintln!("{file}: peak resident {mib:.1} MiB");
            assert!(mib < 32.0, "{file}: peak resident {mib:.1} MiB");
        }
    }
}
