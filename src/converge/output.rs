//! The files of a convergence run: `convergence.csv` (every checkpoint), `summary.md` (the
//! table that answers "which should I use here"), `convergence.png`, `equal-time.png`, and
//! each run's final EXR.

use super::plot::{convergence_png, strip_png, Tile};
use super::{Checkpoint, Curve, Reference, RunResult, Summary};
use crate::image_io::{write_atomically, write_image};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The CSV's header; one row per checkpoint follows, runs one after the other.
pub const CSV_HEADER: &str =
    "integrator,checkpoint,elapsed_s,spp,samples,rmse,relmse,mape_percent,dropped,overhead_s";

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Every checkpoint of every curve, with full precision (Rust's shortest round-trip form).
pub fn csv_text(curves: &[&Curve]) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for c in curves {
        for (i, p) in c.checkpoints.iter().enumerate() {
            let _ = writeln!(
                s,
                "{},{i},{},{},{},{},{},{},{},{}",
                csv_field(&c.label),
                p.elapsed,
                p.spp,
                p.samples,
                p.rmse,
                p.rel_mse,
                p.mape,
                p.dropped,
                p.overhead
            );
        }
    }
    s
}

/// Reads back what [`csv_text`] wrote (labels with commas or quotes excepted).
pub fn read_csv(text: &str) -> Result<Vec<Curve>, String> {
    let mut lines = text.lines();
    if lines.next().map(str::trim) != Some(CSV_HEADER) {
        return Err(format!(
            "not a convergence CSV: the first line must be {CSV_HEADER}"
        ));
    }
    let mut curves: Vec<Curve> = Vec::new();
    for (n, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = |what: &str| format!("line {}: {what}: {line}", n + 2);
        if f.len() != 10 {
            return Err(bad("expected 10 fields"));
        }
        let num = |i: usize| f[i].parse::<f64>().map_err(|_| bad("not a number"));
        let int = |i: usize| f[i].parse::<u64>().map_err(|_| bad("not an integer"));
        let c = Checkpoint {
            elapsed: num(2)?,
            spp: int(3)?,
            samples: int(4)?,
            rmse: num(5)?,
            rel_mse: num(6)?,
            mape: num(7)?,
            dropped: int(8)?,
            overhead: num(9)?,
        };
        match curves.last_mut() {
            Some(curve) if curve.label == f[0] => curve.checkpoints.push(c),
            _ => {
                let mut curve = Curve::new(f[0]);
                curve.checkpoints.push(c);
                curves.push(curve);
            }
        }
    }
    Ok(curves)
}

/// A file name for a label: `mis:heuristic=power` becomes `mis_heuristic-power`.
pub fn file_stem(label: &str) -> String {
    label
        .chars()
        .map(|c| match c {
            'a'..='z' | 'A'..='Z' | '0'..='9' | '.' | '-' | '_' => c,
            '=' => '-',
            _ => '_',
        })
        .collect()
}

/// What the summary states about the run besides its table.
#[derive(Clone, Debug)]
pub struct RunInfo {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    /// Render seconds per integrator.
    pub time: f64,
    pub checkpoints: usize,
    /// Render threads (0: one per core), and how many that was.
    pub threads: usize,
    pub reference: String,
    pub reference_floor: Option<f64>,
    /// Lines worth saying (e.g. why the shipped reference was not used).
    pub notes: Vec<String>,
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.filter(|x| x.is_finite())
        .map(f)
        .unwrap_or_else(|| "—".into())
}

/// The Markdown table of a summary (also used by the report).
pub fn summary_table(summary: &Summary) -> String {
    let mut s = String::new();
    let target = opt(summary.target_rel_mse, |t| format!("{t:.4e}"));
    let _ = writeln!(
        s,
        "| integrator | spp | samples | seconds | relMSE | slope | r² | slope vs samples | time to relMSE {target} (s) | × fastest | dropped |"
    );
    let _ = writeln!(
        s,
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    );
    let mut extrapolated = false;
    for r in &summary.rows {
        let time = match r.time_to_target {
            Some(t) if t.extrapolated => {
                extrapolated = true;
                format!("{:.4}*", t.seconds)
            }
            Some(t) => format!("{:.4}", t.seconds),
            None => "—".into(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.3} | {:.4e} | {} | {} | {} | {time} | {} | {} |",
            r.label.replace('|', "\\|"),
            r.spp,
            r.samples,
            r.elapsed,
            r.rel_mse,
            opt(r.fit.map(|f| f.slope), |v| format!("{v:.3}")),
            opt(r.fit.map(|f| f.r2), |v| format!("{v:.3}")),
            opt(r.fit_samples.map(|f| f.slope), |v| format!("{v:.3}")),
            opt(r.ratio, |v| format!("{v:.2}")),
            r.dropped
        );
    }
    if extrapolated {
        let _ = writeln!(
            s,
            "\n\\* below the common relMSE from its first checkpoint on: the time is extrapolated back along its fitted line."
        );
    }
    s
}

/// `summary.md`: what was run, against what, and the table.
pub fn summary_markdown(info: &RunInfo, summary: &Summary) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Convergence on {}\n", info.scene);
    let _ = writeln!(s, "- image: {}×{}", info.width, info.height);
    let _ = writeln!(
        s,
        "- render time per integrator: {} s (paused time excluded), {} checkpoints per run, log-spaced from the first complete pass",
        info.time, info.checkpoints
    );
    let threads = if info.threads == 0 {
        format!(
            "one per core ({})",
            std::thread::available_parallelism().map_or(1, |n| n.get())
        )
    } else {
        info.threads.to_string()
    };
    let _ = writeln!(s, "- render threads: {threads}");
    let _ = writeln!(s, "- reference: {}", info.reference);
    if let Some(f) = info.reference_floor {
        let _ = writeln!(
            s,
            "- the reference's own noise contributes about {f:.2e} to every relMSE below"
        );
    }
    let overhead: f64 = summary.rows.iter().map(|r| r.overhead).sum();
    let n: usize = summary.rows.iter().map(|r| r.checkpoints).sum();
    let _ = writeln!(
        s,
        "- checkpoint cost: {:.1} ms in all, {:.0} µs per checkpoint (snapshot and scoring while the render is paused: not in the seconds below)",
        overhead * 1e3,
        if n > 0 { overhead * 1e6 / n as f64 } else { 0.0 }
    );
    if let Some(t) = summary.target_rel_mse {
        let _ = writeln!(
            s,
            "- common relMSE: {t:.4e}, the largest final relMSE, so every run reached it"
        );
    }
    for note in &info.notes {
        let _ = writeln!(s, "- {note}");
    }
    let _ = writeln!(s);
    s.push_str(&summary_table(summary));
    let _ = writeln!(
        s,
        "\nrelMSE = mean((x − ref)² / (ref² + 0.01)) over pixels and channels (RMSE and MAPE of every checkpoint are in \
         convergence.csv); slope: least-squares fit of ln relMSE against ln seconds over the checkpoints (−1 for an \
         unbiased estimator whose error is all variance), with r² its goodness of fit; slope vs samples: the same fit \
         against camera samples, which changes in throughput (other work on the machine) do not bend; time to \
         relMSE: the time from which the curve stays at or below the common relMSE, interpolated in log-log between \
         checkpoints; × fastest: that time over the fastest integrator's.\n"
    );
    let _ = writeln!(s, "![relMSE against render time](convergence.png)\n");
    let _ = writeln!(
        s,
        "![each integrator's image at equal time](equal-time.png)"
    );
    s
}

/// What [`write_outputs`] wrote.
#[derive(Clone, Debug, Default)]
pub struct Written {
    pub files: Vec<PathBuf>,
}

/// Options for [`write_outputs`].
#[derive(Clone, Debug)]
pub struct OutputOptions {
    /// Write each run's final image (and the reference) as EXR.
    pub exr: bool,
    /// Exposure of the strip, in stops.
    pub exposure: f32,
    pub plot_size: (u32, u32),
}

impl Default for OutputOptions {
    fn default() -> Self {
        OutputOptions {
            exr: true,
            exposure: 0.0,
            plot_size: (900, 560),
        }
    }
}

/// Writes the CSV, summary, plot, strip (and EXRs) of `runs` into `dir`, which must exist.
pub fn write_outputs(
    dir: &Path,
    info: &RunInfo,
    runs: &[RunResult],
    reference: &Reference,
    opts: &OutputOptions,
) -> Result<(Summary, Written), String> {
    if !dir.is_dir() {
        return Err(format!("{}: not a folder", dir.display()));
    }
    let curves: Vec<&Curve> = runs.iter().map(|r| &r.curve).collect();
    let summary = Summary::from_curves(curves.iter().copied());
    let mut written = Written::default();
    let mut put = |name: &str, bytes: &[u8]| -> Result<(), String> {
        let p = dir.join(name);
        write_atomically(&p, bytes).map_err(|e| e.to_string())?;
        written.files.push(p);
        Ok(())
    };
    put("convergence.csv", csv_text(&curves).as_bytes())?;
    put("summary.md", summary_markdown(info, &summary).as_bytes())?;
    let title = format!(
        "{}: relMSE against render time ({}×{})",
        info.scene, info.width, info.height
    );
    let plot = dir.join("convergence.png");
    convergence_png(
        &plot,
        &title,
        &curves,
        summary.target_rel_mse,
        opts.plot_size,
    )?;
    written.files.push(plot);
    let mut tiles: Vec<Tile> = runs
        .iter()
        .zip(&summary.rows)
        .map(|(r, row)| Tile {
            image: &r.image,
            title: r.label.clone(),
            detail: format!("relMSE {:.3e} · {} spp", row.rel_mse, row.spp),
        })
        .collect();
    tiles.push(Tile {
        image: &reference.image,
        title: "reference".into(),
        detail: short_reference(&reference.description),
    });
    let strip = dir.join("equal-time.png");
    let strip_title = format!(
        "{}: each integrator after {} s of rendering",
        info.scene, info.time
    );
    strip_png(&strip, &strip_title, &tiles, opts.exposure)?;
    written.files.push(strip);
    if opts.exr {
        for r in runs {
            let p = dir.join(format!("{}.exr", file_stem(&r.label)));
            write_image(&p, &r.image, 0.0).map_err(|e| e.to_string())?;
            written.files.push(p);
        }
        let p = dir.join("reference.exr");
        write_image(&p, &reference.image, 0.0).map_err(|e| e.to_string())?;
        written.files.push(p);
    }
    Ok((summary, written))
}

/// The reference's description cut to what fits under a tile.
fn short_reference(d: &str) -> String {
    if d.starts_with("tests/data/") {
        "Mitsuba 3, shipped".into()
    } else if let Some(rest) = d.strip_prefix("rendered here with ") {
        rest.split(' ').next().unwrap_or(rest).to_string() + ", rendered here"
    } else {
        Path::new(d.split(' ').next().unwrap_or(d))
            .file_name()
            .map_or_else(|| d.to_string(), |f| f.to_string_lossy().into_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trips() {
        let mut a = Curve::new("mis:heuristic=power");
        a.checkpoints.push(Checkpoint {
            elapsed: 0.1234567890123,
            spp: 3,
            samples: 300,
            rmse: 0.1,
            rel_mse: 1.0 / 3.0,
            mape: 12.5,
            dropped: 2,
            overhead: 1e-4,
        });
        let b = Curve::new("empty");
        let text = csv_text(&[&a, &b]);
        let back = read_csv(&text).unwrap();
        assert_eq!(back, vec![a]);
        assert!(read_csv("x,y\n").is_err());
        assert!(read_csv(&format!("{CSV_HEADER}\nnee,0,1,2\n")).is_err());
    }

    #[test]
    fn file_stems_are_plain() {
        assert_eq!(
            file_stem("mis:heuristic=fixed:0.5"),
            "mis_heuristic-fixed_0.5"
        );
        assert_eq!(file_stem("a/b c"), "a_b_c");
    }

    #[test]
    fn reference_lines_shorten() {
        assert_eq!(
            short_reference("tests/data/cornell-box.exr (Mitsuba 3 …)"),
            "Mitsuba 3, shipped"
        );
        assert_eq!(
            short_reference("rendered here with mis (max_depth=3) for 2.0 s (40 spp)"),
            "mis, rendered here"
        );
        assert_eq!(short_reference("/tmp/ref.exr (given)"), "ref.exr");
    }
}
