//! Speed against accuracy: error checkpoints over render time, the convergence slope, and the
//! time each integrator needs to reach a common error.
//!
//! The pieces are usable one at a time, so that the `converge` command, the report generator
//! (`report`) and the viewer's live error plot share them:
//!
//! - [`Curve`] holds one render's [`Checkpoint`]s; [`Curve::checkpoint`] takes one from a live
//!   [`RenderSession`]: it pauses the session, waits for the pass in flight to settle, snapshots
//!   and scores the image against the reference, and resumes. The pause keeps the snapshot and
//!   scoring out of the render-time figure (`Stats::elapsed` excludes paused time); the wall time
//!   they took is kept in [`Checkpoint::overhead`].
//! - [`log_schedule`] spaces checkpoints evenly in log time; [`run_one`] drives one integrator
//!   through such a schedule.
//! - [`fit_log_log`] is the least-squares line through (ln t, ln relMSE): its slope is −1 for an
//!   unbiased Monte Carlo estimator whose error is all variance (variance ∝ 1/samples ∝ 1/time).
//! - [`Curve::time_to`] interpolates the curve (linearly in log-log) to the time at which it
//!   falls below a target relMSE for good; [`Summary`] puts every run against the common target.
//! - [`output`] writes the CSV, the summary table, the plot and the equal-time strip;
//!   [`report`] generates `docs/tradeoffs.md` from the built-in scenes.

pub mod output;
pub mod plot;
pub mod regions;
pub mod report;
pub mod text;

use crate::film::LayerImage;
use crate::integrators;
use crate::metrics;
use crate::scene::Scene;
use crate::session::{RenderSession, RenderSettings, Stats};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The floor on checkpoints per run.
pub const MIN_CHECKPOINTS: usize = 20;
/// Checkpoints per run unless told otherwise.
pub const DEFAULT_CHECKPOINTS: usize = 24;

/// The error of one render at one moment.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Checkpoint {
    /// Render seconds behind this image (paused time excluded).
    pub elapsed: f64,
    /// Samples per pixel every pixel has.
    pub spp: u64,
    /// Camera samples taken in all.
    pub samples: u64,
    pub rmse: f64,
    pub rel_mse: f64,
    /// Mean absolute percentage error where the reference is positive, in percent.
    pub mape: f64,
    /// Samples rejected so far for a NaN or infinite value.
    pub dropped: u64,
    /// Wall seconds spent snapshotting and scoring for this checkpoint (not in `elapsed`).
    pub overhead: f64,
}

impl Checkpoint {
    /// Scores `image` against `reference` (on the pixels its mask keeps) with the render's
    /// statistics.
    pub fn score(stats: &Stats, image: &LayerImage, reference: &Reference) -> Result<Self, String> {
        let m = metrics::compare_masked(image, &reference.image, reference.mask.as_deref())?;
        Ok(Checkpoint {
            elapsed: stats.elapsed,
            spp: stats.spp,
            samples: stats.samples,
            rmse: m.rmse,
            rel_mse: m.rel_mse,
            mape: m.mape,
            dropped: stats.dropped,
            overhead: 0.0,
        })
    }

    /// Whether this checkpoint can stand on a log-log plot and in a fit: a whole pass behind
    /// it, and positive, finite time and error.
    pub fn usable(&self) -> bool {
        self.spp >= 1
            && self.elapsed > 0.0
            && self.elapsed.is_finite()
            && self.rel_mse > 0.0
            && self.rel_mse.is_finite()
    }
}

/// A least-squares line through (ln t, ln relMSE).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    pub slope: f64,
    /// ln relMSE at t = 1 s.
    pub intercept: f64,
    /// Coefficient of determination: near 1 for a straight curve, lower for a jagged one.
    pub r2: f64,
    pub points: usize,
}

impl Fit {
    /// The fitted relMSE at `t` seconds.
    pub fn at(&self, t: f64) -> f64 {
        (self.intercept + self.slope * t.ln()).exp()
    }
}

/// Fits ln e = a + b ln t by least squares over the points with positive, finite t and e.
/// None for fewer than two such points or when they all share one time.
pub fn fit_log_log(points: impl IntoIterator<Item = (f64, f64)>) -> Option<Fit> {
    let pts: Vec<(f64, f64)> = points
        .into_iter()
        .filter(|&(t, e)| t > 0.0 && e > 0.0 && t.is_finite() && e.is_finite())
        .map(|(t, e)| (t.ln(), e.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx <= 1e-18 * n {
        return None;
    }
    let slope = sxy / sxx;
    let r2 = if syy > 0.0 {
        (sxy * sxy / (sxx * syy)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let fit = Fit {
        slope,
        intercept: my - slope * mx,
        r2,
        points: pts.len(),
    };
    (fit.slope.is_finite() && fit.intercept.is_finite()).then_some(fit)
}

/// When a curve reaches a target error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeToTarget {
    pub seconds: f64,
    /// The curve was below the target from its first checkpoint on, so the time was
    /// extrapolated backwards along the fitted line (or is the first checkpoint's, at most).
    pub extrapolated: bool,
}

/// `n` times from `first` to `last` seconds, evenly spaced in log time (both ends included).
pub fn log_schedule(first: f64, last: f64, n: usize) -> Vec<f64> {
    if n == 0 || !(first > 0.0 && last.is_finite()) {
        return Vec::new();
    }
    if n == 1 || last <= first {
        return vec![last.max(first)];
    }
    let ratio = last / first;
    (0..n)
        .map(|i| {
            if i + 1 == n {
                last
            } else {
                first * ratio.powf(i as f64 / (n - 1) as f64)
            }
        })
        .collect()
}

/// For open-ended renders (the viewer): when to take the next checkpoint after one at
/// `elapsed` render seconds, `per_decade` of them per factor of ten in time (from 1 ms on).
pub fn next_due(elapsed: f64, per_decade: usize) -> f64 {
    let e = if elapsed.is_finite() {
        elapsed.max(1e-3)
    } else {
        1e-3
    };
    e * 10f64.powf(1.0 / per_decade.max(1) as f64)
}

/// One render's checkpoints, in time order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curve {
    pub label: String,
    pub checkpoints: Vec<Checkpoint>,
}

impl Curve {
    pub fn new(label: &str) -> Self {
        Curve {
            label: label.to_string(),
            checkpoints: Vec::new(),
        }
    }

    /// Appends a checkpoint (kept in time order: one older than the last replaces the curve,
    /// which is what a restarted render in the viewer needs).
    pub fn push(&mut self, c: Checkpoint) {
        if self
            .checkpoints
            .last()
            .is_some_and(|l| c.elapsed < l.elapsed)
        {
            self.checkpoints.clear();
        }
        self.checkpoints.push(c);
    }

    /// Scores the paused `session` (the caller paused it with
    /// [`RenderSession::pause_and_wait`]) and appends the checkpoint; returns it with the
    /// image it scored.
    pub fn checkpoint_paused(
        &mut self,
        session: &RenderSession,
        reference: &Reference,
    ) -> Result<(Checkpoint, LayerImage), String> {
        let t0 = Instant::now();
        let stats = session.stats();
        let image = session.snapshot(0);
        let mut c = Checkpoint::score(&stats, &image, reference)?;
        c.overhead = t0.elapsed().as_secs_f64();
        self.push(c);
        Ok((c, image))
    }

    /// Takes a checkpoint of a live session without costing it render time: pauses it, waits
    /// for the pass in flight, scores the snapshot, and resumes it (unless it was paused
    /// before, as the viewer's user may have done).
    pub fn checkpoint(
        &mut self,
        session: &RenderSession,
        reference: &Reference,
    ) -> Result<(Checkpoint, LayerImage), String> {
        let was_paused = session.is_paused();
        session.pause_and_wait();
        let result = self.checkpoint_paused(session, reference);
        if !was_paused {
            session.resume();
        }
        result
    }

    pub fn last(&self) -> Option<&Checkpoint> {
        self.checkpoints.last()
    }

    /// The usable checkpoints as (seconds, relMSE).
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.checkpoints
            .iter()
            .filter(|c| c.usable())
            .map(|c| (c.elapsed, c.rel_mse))
    }

    /// The least-squares slope of ln relMSE against ln t over the usable checkpoints.
    pub fn fit(&self) -> Option<Fit> {
        fit_log_log(self.points())
    }

    /// The same fit against camera samples instead of seconds: the statistical rate alone,
    /// free of changes in throughput (a machine busy with other work renders fewer samples a
    /// second, which bends the curve in time but not in samples).
    pub fn fit_samples(&self) -> Option<Fit> {
        fit_log_log(
            self.checkpoints
                .iter()
                .filter(|c| c.usable())
                .map(|c| (c.samples as f64, c.rel_mse)),
        )
    }

    /// Total snapshot and scoring time of this curve's checkpoints.
    pub fn overhead(&self) -> f64 {
        self.checkpoints.iter().map(|c| c.overhead).sum()
    }

    /// The render time from which the curve stays at or below `target`: the crossing after
    /// its last checkpoint above the target, interpolated linearly in (ln t, ln relMSE).
    /// None if the curve never gets there (or the target is not a positive number).
    pub fn time_to(&self, target: f64) -> Option<TimeToTarget> {
        if !(target > 0.0 && target.is_finite()) {
            return None;
        }
        let pts: Vec<(f64, f64)> = self.points().collect();
        let &(_, e_end) = pts.last()?;
        if e_end > target {
            return None;
        }
        match pts.iter().rposition(|&(_, e)| e > target) {
            Some(i) => {
                let ((t0, e0), (t1, e1)) = (pts[i], pts[i + 1]);
                let (l0, l1, lt) = (e0.ln(), e1.ln(), target.ln());
                let f = if l0 > l1 {
                    ((l0 - lt) / (l0 - l1)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let seconds = (t0.ln() + f * (t1.ln() - t0.ln())).exp();
                Some(TimeToTarget {
                    seconds,
                    extrapolated: false,
                })
            }
            None => {
                // Below the target from the first checkpoint: go back along the fitted line,
                // never past the first checkpoint's time.
                let (t_first, e_first) = pts[0];
                let back = self
                    .fit()
                    .filter(|f| f.slope < 0.0)
                    .map(|f| t_first * (target / e_first).powf(1.0 / f.slope))
                    .filter(|s| s.is_finite() && *s > 0.0)
                    .unwrap_or(t_first);
                Some(TimeToTarget {
                    seconds: back.min(t_first),
                    extrapolated: true,
                })
            }
        }
    }
}

/// One entry of an integrator list: its label (as the user wrote it), the registry name, and
/// its own parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct IntegratorSpec {
    pub label: String,
    pub name: String,
    pub params: Vec<(String, String)>,
}

/// Parses `naive,nee,mis:heuristic=power` (entries split at commas; an entry's parameters
/// follow its name after colons, `name:key=value:key=value`). A colon inside a value is kept
/// when what follows it has no `=`, so `mis:heuristic=fixed:0.5` works. Every name and
/// parameter is checked against the registry.
pub fn parse_integrator_list(list: &str) -> Result<Vec<IntegratorSpec>, String> {
    let mut out: Vec<IntegratorSpec> = Vec::new();
    for entry in list.split(',').map(str::trim) {
        if entry.is_empty() {
            return Err(format!("--integrators '{list}': an empty entry"));
        }
        let mut parts = entry.split(':');
        let name = parts.next().unwrap_or_default().trim().to_string();
        let mut params: Vec<(String, String)> = Vec::new();
        for part in parts {
            match part.split_once('=') {
                Some((k, v)) => params.push((k.trim().to_string(), v.trim().to_string())),
                None => match params.last_mut() {
                    Some((_, v)) => {
                        v.push(':');
                        v.push_str(part.trim());
                    }
                    None => {
                        return Err(format!(
                            "--integrators entry '{entry}': expected NAME:KEY=VALUE[:KEY=VALUE...]"
                        ))
                    }
                },
            }
        }
        integrators::create(&name, &params)
            .map_err(|e| format!("--integrators entry '{entry}': {e}"))?;
        if out.iter().any(|s| s.label == entry) {
            return Err(format!("--integrators: '{entry}' is listed twice"));
        }
        out.push(IntegratorSpec {
            label: entry.to_string(),
            name,
            params,
        });
    }
    Ok(out)
}

/// Settings for one entry: `base` (size, seed, threads, shared parameters) with the entry's
/// integrator, the shared parameters it declares, and its own parameters over them.
/// A shared parameter that no entry declares is reported by [`check_shared_params`].
pub fn settings_for(
    spec: &IntegratorSpec,
    base: &RenderSettings,
    shared: &[(String, String)],
) -> Result<RenderSettings, String> {
    let info = integrators::find(&spec.name)?;
    let declared: Vec<&str> = (info.params)().iter().map(|p| p.name).collect();
    let mut s = base.clone();
    s.integrator = spec.name.clone();
    s.params = Vec::new();
    s.spp_limit = None;
    s.time_limit = None;
    for (k, v) in shared.iter().chain(&spec.params) {
        if declared.contains(&k.as_str()) || spec.params.iter().any(|(pk, _)| pk == k) {
            s = s.with_param(k, v);
        }
    }
    integrators::create(&s.integrator, &s.params).map_err(|e| format!("{}: {e}", spec.label))?;
    Ok(s)
}

/// Errors for shared `--param`s that none of `specs` declares (a typo would otherwise be
/// ignored silently).
pub fn check_shared_params(
    specs: &[IntegratorSpec],
    shared: &[(String, String)],
) -> Result<(), String> {
    for (k, _) in shared {
        let used = specs.iter().any(|s| {
            integrators::find(&s.name).is_ok_and(|info| (info.params)().iter().any(|p| p.name == k))
        });
        if !used {
            return Err(format!(
                "--param {k}: none of the integrators has this parameter"
            ));
        }
    }
    Ok(())
}

/// The longest path an integrator's settings allow.
pub fn max_depth_of(settings: &RenderSettings) -> Result<i64, String> {
    let (_, values) = integrators::create(&settings.integrator, &settings.params)?;
    Ok(values.int("max_depth"))
}

/// The image every run is scored against, and where it came from.
#[derive(Clone, Debug)]
pub struct Reference {
    pub image: LayerImage,
    /// One line for people: what made it (printed, and written into the summary).
    pub description: String,
    /// Its own noise as a relMSE contribution, when known (a rendered reference's
    /// variance of the mean, weighted as relMSE weighs errors). Errors below a few times
    /// this are the reference's, not the run's.
    pub noise_floor: Option<f64>,
    /// The pixels the error figures compare (true), one per pixel: where the reference's own
    /// method could not render a pixel completely, it is left out. None: every pixel.
    pub mask: Option<Vec<bool>>,
}

impl Reference {
    /// A reference image of every pixel, of unknown noise.
    pub fn new(image: LayerImage, description: &str) -> Self {
        Reference {
            image,
            description: description.to_string(),
            noise_floor: None,
            mask: None,
        }
    }
}

/// A converged image shipped with a built-in scene.
pub struct BuiltinReference {
    pub scene: &'static str,
    pub file: &'static str,
    pub description: &'static str,
    bytes: &'static [u8],
    /// Its mask (8-bit grey PNG, white = compared), where it has one.
    pub mask_file: Option<&'static str>,
    mask_bytes: Option<&'static [u8]>,
}

/// The Mitsuba 3 references of the built-in scenes (`tests/data`: how each was made, its
/// blend, mask and measured noise are in tests/data/README.md). They use unlimited depth,
/// which a max depth of 64 does not tell apart. Every built-in scene has one (a unit test
/// holds the two tables together).
pub const BUILTIN_REFERENCES: &[BuiltinReference] = &[
    BuiltinReference {
        scene: "cornell-box",
        file: "tests/data/cornell-box.exr",
        description: "Mitsuba 3 path tracer, unlimited depth, 9216 spp",
        bytes: include_bytes!("../tests/data/cornell-box.exr"),
        mask_file: None,
        mask_bytes: None,
    },
    BuiltinReference {
        scene: "caustic-glass",
        file: "tests/data/caustic-glass.exr",
        description: "Mitsuba 3 path tracer (8192 spp) on glass and mirror pixels, its light tracer (5120 spp) elsewhere, unlimited depth",
        bytes: include_bytes!("../tests/data/caustic-glass.exr"),
        mask_file: None,
        mask_bytes: None,
    },
    BuiltinReference {
        scene: "veach-mis",
        file: "tests/data/veach-mis.exr",
        description: "Mitsuba 3 path tracer, 2×16384 spp, unlimited depth",
        bytes: include_bytes!("../tests/data/veach-mis.exr"),
        mask_file: None,
        mask_bytes: None,
    },
    BuiltinReference {
        scene: "door",
        file: "tests/data/door.exr",
        description: "Mitsuba 3 light tracer, 2×4096 spp, unlimited depth (no pixel sees a light or a specular surface)",
        bytes: include_bytes!("../tests/data/door.exr"),
        mask_file: None,
        mask_bytes: None,
    },
    BuiltinReference {
        scene: "lamp-caustic",
        file: "tests/data/lamp-caustic.exr",
        description: "Mitsuba 3 light tracer (2×32768 spp) on diffuse first hits, its path tracer (2×4096 spp) on glass and mirror pixels, which the mask leaves out; unlimited depth. Camera-path integrators (naive, nee, mis) cannot render the point light's caustics and converge to tests/data/lamp-caustic-path.exr instead, so their error levels off here at that bias",
        bytes: include_bytes!("../tests/data/lamp-caustic.exr"),
        mask_file: Some("tests/data/lamp-caustic-mask.png"),
        mask_bytes: Some(include_bytes!("../tests/data/lamp-caustic-mask.png")),
    },
    BuiltinReference {
        scene: "glossy-corner",
        file: "tests/data/glossy-corner.exr",
        description: "Mitsuba 3 path tracer, 2×16384 spp, unlimited depth",
        bytes: include_bytes!("../tests/data/glossy-corner.exr"),
        mask_file: None,
        mask_bytes: None,
    },
];

/// The depth from which the shipped (unlimited-depth) references apply.
pub const BUILTIN_REFERENCE_MIN_DEPTH: i64 = 64;

impl BuiltinReference {
    pub fn find(scene: &str) -> Option<&'static BuiltinReference> {
        BUILTIN_REFERENCES.iter().find(|r| r.scene == scene)
    }

    pub fn image(&self) -> Result<LayerImage, String> {
        let img = image::load_from_memory_with_format(self.bytes, image::ImageFormat::OpenExr)
            .map_err(|e| format!("{}: cannot decode: {e}", self.file))?
            .to_rgb32f();
        Ok(LayerImage {
            width: img.width(),
            height: img.height(),
            pixels: img
                .pixels()
                .map(|p| crate::Color::new(p[0], p[1], p[2]))
                .collect(),
        })
    }

    /// The shipped mask at full size (true = compared), where the reference has one; it must
    /// be the reference's size.
    pub fn mask(&self) -> Result<Option<Vec<bool>>, String> {
        let (Some(file), Some(bytes)) = (self.mask_file, self.mask_bytes) else {
            return Ok(None);
        };
        let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
            .map_err(|e| format!("{file}: cannot decode: {e}"))?
            .to_luma8();
        let full = self.image()?;
        if (img.width(), img.height()) != (full.width, full.height) {
            return Err(format!(
                "{file}: the mask is {}×{} but its reference {} is {}×{}",
                img.width(),
                img.height(),
                self.file,
                full.width,
                full.height
            ));
        }
        Ok(Some(img.pixels().map(|p| p[0] >= 128).collect()))
    }

    /// The reference at `width`×`height`, if that size divides the shipped one by a whole
    /// factor in both directions (box-downsampled: with the box pixel filter of `SCENES.md` a
    /// pixel of the smaller image is exactly the mean of the k×k pixels it covers). A mask
    /// keeps a pixel of the smaller image only where it keeps all k×k pixels it covers.
    pub fn at_size(&self, width: u32, height: u32) -> Result<Option<Reference>, String> {
        let full = self.image()?;
        let Some(image) = downsample_box(&full, width, height) else {
            return Ok(None);
        };
        let k = full.width / width;
        let mask = self.mask()?.map(|m| {
            (0..width * height)
                .map(|i| {
                    let (x, y) = (i % width, i / width);
                    (0..k * k).all(|j| m[((y * k + j / k) * full.width + x * k + j % k) as usize])
                })
                .collect::<Vec<bool>>()
        });
        let size = if k == 1 {
            String::new()
        } else {
            format!(
                ", box-downsampled {}×{} → {width}×{height}",
                full.width, full.height
            )
        };
        let masked = match (&mask, self.mask_file) {
            (Some(m), Some(f)) => format!(
                "; compared on the {} of {} pixels that {f} keeps",
                m.iter().filter(|&&k| k).count(),
                m.len()
            ),
            _ => String::new(),
        };
        Ok(Some(Reference {
            image,
            description: format!("{} ({}{size}{masked})", self.file, self.description),
            noise_floor: None,
            mask,
        }))
    }
}

/// Box-downsamples `image` to `width`×`height` when both divide it by the same whole factor.
pub fn downsample_box(image: &LayerImage, width: u32, height: u32) -> Option<LayerImage> {
    if width == 0
        || height == 0
        || !image.width.is_multiple_of(width)
        || !image.height.is_multiple_of(height)
    {
        return None;
    }
    let k = image.width / width;
    if image.height / height != k {
        return None;
    }
    let mut out = LayerImage::new(width, height);
    let inv = 1.0 / (k * k) as f64;
    for y in 0..height {
        for x in 0..width {
            let mut s = glam::DVec3::ZERO;
            for dy in 0..k {
                for dx in 0..k {
                    s += image.get(x * k + dx, y * k + dy).as_dvec3();
                }
            }
            out.pixels[(y * width + x) as usize] = (s * inv).as_vec3();
        }
    }
    Some(out)
}

/// Refuses a reference with NaN or infinite values (every error against it would be NaN).
pub fn check_reference(image: &LayerImage, what: &str) -> Result<(), String> {
    let bad = image.pixels.iter().filter(|c| !c.is_finite()).count();
    if bad > 0 {
        return Err(format!(
            "{what}: {bad} pixels are NaN or infinite; a reference must be finite"
        ));
    }
    Ok(())
}

/// The seed offset of a rendered reference, so that it never shares sample streams with a run
/// of the same integrator (which would make their errors correlate and look too small).
pub const REFERENCE_SEED_OFFSET: u64 = 0x9E37_79B9_7F4A_7C15;

/// Renders a reference with `settings` for `seconds`, on a seed of its own.
pub fn render_reference(
    scene: Arc<Scene>,
    settings: &RenderSettings,
    seconds: f64,
) -> Result<(Reference, Stats), String> {
    if !(seconds > 0.0 && seconds.is_finite()) {
        return Err(format!(
            "--reference-time {seconds}: must be a positive number of seconds"
        ));
    }
    let mut s = settings.clone();
    s.seed = s.seed.wrapping_add(REFERENCE_SEED_OFFSET);
    s.spp_limit = None;
    s.time_limit = Some(seconds);
    let (film, stats) = crate::session::render_blocking(scene, s)?;
    let image = film.snapshot(0);
    let var = film.variance_of_mean();
    let n = (image.pixels.len() * 3).max(1) as f64;
    let floor: f64 = image
        .pixels
        .iter()
        .zip(&var.pixels)
        .map(|(r, v)| {
            (0..3)
                .map(|c| v[c] as f64 / ((r[c] as f64).powi(2) + 0.01))
                .sum::<f64>()
        })
        .sum::<f64>()
        / n;
    let params: Vec<String> = settings
        .params
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let params = if params.is_empty() {
        String::new()
    } else {
        format!(" ({})", params.join(", "))
    };
    Ok((
        Reference {
            image,
            description: format!(
                "rendered here with {}{params} for {:.1} s ({} spp)",
                settings.integrator, stats.elapsed, stats.spp
            ),
            noise_floor: (stats.spp >= 2 && floor.is_finite()).then_some(floor),
            mask: None,
        },
        stats,
    ))
}

/// Where the reference comes from.
#[derive(Clone, Debug)]
pub enum ReferenceChoice {
    /// A linear image file of the render's size.
    File(std::path::PathBuf),
    /// Render one with this integrator (and parameters) for this many seconds.
    Render {
        integrator: String,
        params: Vec<(String, String)>,
        seconds: f64,
    },
    /// The shipped reference of a built-in scene when it applies (size divides 256×256 by a
    /// whole factor, every run's max depth at least 64), else [`ReferenceChoice::Render`].
    Auto {
        integrator: String,
        params: Vec<(String, String)>,
        seconds: f64,
    },
}

/// Gets the reference `choice` asks for, for runs with `runs` settings on `scene` (named
/// `scene_name` on the command line). Returns it with notes on what was chosen and why.
pub fn obtain_reference(
    scene: &Arc<Scene>,
    scene_name: &str,
    choice: &ReferenceChoice,
    runs: &[RenderSettings],
    log: &mut dyn FnMut(&str),
) -> Result<(Reference, Vec<String>), String> {
    let Some(first) = runs.first() else {
        return Err("no integrator to compare".into());
    };
    let (w, h) = (first.width, first.height);
    let mut notes = Vec::new();
    let (integrator, params, seconds) = match choice {
        ReferenceChoice::File(path) => {
            let image =
                crate::image_io::read_image(path).map_err(|e| format!("--reference {e}"))?;
            check_reference(&image, &path.display().to_string())?;
            if (image.width, image.height) != (w, h) {
                return Err(format!(
                    "--reference {}: it is {}×{} but the render is {w}×{h}; give --width {} --height {}",
                    path.display(),
                    image.width,
                    image.height,
                    image.width,
                    image.height
                ));
            }
            let reference = Reference::new(image, &format!("{} (given)", path.display()));
            return Ok((reference, notes));
        }
        ReferenceChoice::Auto {
            integrator,
            params,
            seconds,
        } => {
            if let Some(b) = BuiltinReference::find(scene_name) {
                let depths = runs
                    .iter()
                    .map(max_depth_of)
                    .collect::<Result<Vec<_>, _>>()?;
                let shallow = depths.iter().any(|&d| d < BUILTIN_REFERENCE_MIN_DEPTH);
                match (shallow, b.at_size(w, h)?) {
                    (false, Some(r)) => return Ok((r, notes)),
                    (true, _) => notes.push(format!(
                        "the shipped reference {} has unlimited depth, and a run has max depth below {}: \
                         rendered a reference instead",
                        b.file, BUILTIN_REFERENCE_MIN_DEPTH
                    )),
                    (false, None) => notes.push(format!(
                        "the shipped reference {} is 256×256, which {w}×{h} does not divide by a whole factor: \
                         rendered a reference instead",
                        b.file
                    )),
                }
            }
            (integrator, params, *seconds)
        }
        ReferenceChoice::Render {
            integrator,
            params,
            seconds,
        } => (integrator, params, *seconds),
    };
    // The reference renders the deepest paths any run makes, so that it is the answer they
    // all converge to (where their depths agree).
    let depth = runs
        .iter()
        .map(max_depth_of)
        .collect::<Result<Vec<_>, _>>()?;
    let deepest = depth
        .iter()
        .copied()
        .max()
        .unwrap_or(BUILTIN_REFERENCE_MIN_DEPTH);
    if depth.iter().any(|&d| d != deepest) {
        notes.push(format!(
            "the runs differ in max depth ({}): those below {deepest} converge to a darker image than the reference",
            depth.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")
        ));
    }
    let mut s = first.clone();
    s.integrator = integrator.clone();
    s.params = params.clone();
    let declared = integrators::find(integrator)?;
    if (declared.params)().iter().any(|p| p.name == "max_depth")
        && !params.iter().any(|(k, _)| k == "max_depth")
    {
        s = s.with_param("max_depth", &deepest.to_string());
    }
    integrators::create(&s.integrator, &s.params).map_err(|e| format!("reference: {e}"))?;
    for n in &notes {
        log(&format!("note: {n}"));
    }
    log(&format!(
        "reference: rendering one with {integrator} for {seconds} s at {}×{} (seed offset from the runs') …",
        s.width, s.height
    ));
    let (reference, _) = render_reference(scene.clone(), &s, seconds)?;
    Ok((reference, notes))
}

/// What a converge run asks of each integrator.
#[derive(Clone, Debug)]
pub struct ConvergeOptions {
    /// Render seconds per integrator.
    pub time: f64,
    pub checkpoints: usize,
}

/// One integrator's run: its curve, its final image and statistics.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub label: String,
    pub settings: RenderSettings,
    pub curve: Curve,
    pub image: LayerImage,
    pub stats: Stats,
    /// Wall seconds this run held the machine: rendering, waking and pausing, checkpoints.
    pub wall: f64,
}

/// Renders `settings` for `opts.time` render seconds, taking `opts.checkpoints` checkpoints
/// evenly spaced in log time from the end of the first pass to the end, and calls `progress`
/// after each. The last checkpoint's image is the final image. (One run of [`run_all`].)
pub fn run_one(
    scene: Arc<Scene>,
    label: &str,
    settings: &RenderSettings,
    reference: &Reference,
    opts: &ConvergeOptions,
    progress: &mut dyn FnMut(&Checkpoint),
) -> Result<RunResult, String> {
    let runs = [(label.to_string(), settings.clone())];
    let mut out = run_all(scene, &runs, reference, opts, &mut |_, c| progress(c))?;
    out.pop().ok_or_else(|| "no run".to_string())
}

/// Render seconds one run renders before another takes its turn, at most (see [`run_all`]).
pub const SLICE_SECONDS: f64 = 0.05;

/// A turn's length for a run `elapsed` render seconds in: a quarter of that, from 2 ms up to
/// [`SLICE_SECONDS`], so that even the first tenths of a second are shared out finely.
pub fn slice_for(elapsed: f64) -> f64 {
    (0.25 * elapsed).clamp(0.002, SLICE_SECONDS)
}

/// One run in progress inside [`run_all`].
struct Live {
    label: String,
    settings: RenderSettings,
    session: RenderSession,
    curve: Curve,
    schedule: Vec<f64>,
    next: usize,
    elapsed: f64,
    samples: u64,
    image: Option<LayerImage>,
    wall: f64,
}

impl Live {
    fn done(&self) -> bool {
        self.image.is_some()
    }

    /// Lets the session render until `until` render seconds (by a wall-clock bound that never
    /// oversleeps it) or until `enough` says so of its statistics, if that is sooner; then
    /// pauses it.
    fn render_until(
        &mut self,
        until: f64,
        enough: impl Fn(&crate::session::Stats) -> bool,
    ) -> Result<(), String> {
        let t0 = Instant::now();
        let starts = self.session.pass_starts();
        self.session.resume();
        // Start the clock once the session renders again (a busy machine may take a while to
        // wake its thread): from then on wall time bounds render time from above.
        while self.session.pass_starts() == starts {
            std::thread::sleep(Duration::from_micros(50));
            if t0.elapsed() > Duration::from_secs(30) {
                return Err(format!("{}: the render thread does not answer", self.label));
            }
        }
        let resumed = Instant::now();
        loop {
            let estimate = self.elapsed + resumed.elapsed().as_secs_f64();
            if estimate >= until || enough(&self.session.stats()) {
                break;
            }
            // Short naps: `enough` may come at any moment, and turns are tens of milliseconds.
            let nap = (until - estimate).clamp(0.0, 0.001);
            std::thread::sleep(Duration::from_secs_f64(nap));
        }
        self.session.pause_and_wait();
        self.elapsed = self.session.stats().elapsed;
        self.wall += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// After a turn that rendered nothing (from `before` samples), renders on until a pass is
    /// done. A pass counts only whole once its light phase has run (light sub-paths are
    /// traced before any pixel gets a sample), and a pause ends it unfinished: a pass longer
    /// than the turns would be cut short at every turn for ever.
    fn finish_a_pass(&mut self, before: u64, time: f64) -> Result<(), String> {
        if self.session.stats().samples == before {
            self.render_until(self.elapsed + time, |s| s.samples > before)?;
        }
        Ok(())
    }

    fn too_slow(&self, elapsed: f64, time: f64) -> String {
        format!(
            "{}: one pass at {}×{} takes more than {elapsed:.3} s, too long for checkpoints within --time {time}: \
             give a longer time or a smaller image",
            self.label, self.settings.width, self.settings.height
        )
    }
}

/// Renders every one of `runs` (label, settings) for `opts.time` render seconds, as
/// [`run_one`] does for one, but taking turns: all sessions are open at once, and the one with
/// the least render time so far renders next, for a turn of [`slice_for`] its render time or
/// up to its next checkpoint, while the others are paused. So whatever else the machine is
/// doing (a shared machine's load comes and goes over seconds) falls on every integrator
/// alike, and their times stay comparable; paused time is not render time, so the figures are
/// unchanged by it.
/// `progress` hears each checkpoint with its run's index.
pub fn run_all(
    scene: Arc<Scene>,
    runs: &[(String, RenderSettings)],
    reference: &Reference,
    opts: &ConvergeOptions,
    progress: &mut dyn FnMut(usize, &Checkpoint),
) -> Result<Vec<RunResult>, String> {
    if !(opts.time > 0.0 && opts.time.is_finite()) {
        return Err(format!(
            "--time {}: must be a positive number of seconds",
            opts.time
        ));
    }
    if opts.checkpoints < 2 {
        return Err(format!("{} checkpoints: need at least 2", opts.checkpoints));
    }
    let mut lives = Vec::new();
    for (label, settings) in runs {
        let r = &reference.image;
        if (settings.width, settings.height) != (r.width, r.height) {
            return Err(format!(
                "{label}: the render is {}×{} but the reference {}×{}",
                settings.width, settings.height, r.width, r.height
            ));
        }
        let mut s = settings.clone();
        s.spp_limit = None;
        s.time_limit = None;
        let t0 = Instant::now();
        let session = RenderSession::new(scene.clone(), s)?;
        session.pause_and_wait();
        let elapsed = session.stats().elapsed;
        lives.push(Live {
            label: label.clone(),
            settings: settings.clone(),
            session,
            curve: Curve::new(label),
            schedule: Vec::new(),
            next: 1,
            elapsed,
            samples: 0,
            image: None,
            wall: t0.elapsed().as_secs_f64(),
        });
    }
    // The run with the least render time goes next.
    let behind = |lives: &[Live]| {
        (0..lives.len())
            .filter(|&i| !lives[i].done())
            .min_by(|&a, &b| lives[a].elapsed.total_cmp(&lives[b].elapsed))
    };
    while let Some(i) = behind(&lives) {
        let live = &mut lives[i];
        let slice = slice_for(live.elapsed);
        if live.curve.checkpoints.is_empty() {
            // The first checkpoint comes once every pixel has a sample: before that the image
            // has black bands, and its error says nothing about the integrator.
            let before = live.session.stats().samples;
            live.render_until(live.elapsed + slice, |s| s.spp >= 1)?;
            live.finish_a_pass(before, opts.time)?;
            if live.session.stats().spp < 1 {
                if live.elapsed >= 0.5 * opts.time {
                    return Err(live.too_slow(live.elapsed, opts.time));
                }
                continue;
            }
            let t0 = Instant::now();
            let (first, image) = live.curve.checkpoint_paused(&live.session, reference)?;
            live.wall += t0.elapsed().as_secs_f64();
            progress(i, &first);
            if first.elapsed >= 0.5 * opts.time {
                return Err(live.too_slow(first.elapsed, opts.time));
            }
            live.schedule = log_schedule(first.elapsed, opts.time, opts.checkpoints);
            live.samples = first.samples;
            if live.schedule.len() < 2 {
                live.image = Some(image);
            }
            continue;
        }
        let due = live.schedule[live.next];
        let slice_end = live.elapsed + slice;
        let at_checkpoint = slice_end >= due;
        let before = live.session.stats().samples;
        live.render_until(due.min(slice_end), |_| false)?;
        live.finish_a_pass(before, opts.time)?;
        if !at_checkpoint {
            continue;
        }
        if live.session.stats().samples == live.samples {
            continue; // nothing rendered since the last checkpoint: not a new point, go on
        }
        let t0 = Instant::now();
        let (c, image) = live.curve.checkpoint_paused(&live.session, reference)?;
        live.wall += t0.elapsed().as_secs_f64();
        progress(i, &c);
        live.samples = c.samples;
        live.next += 1;
        if live.next == live.schedule.len() {
            live.image = Some(image);
            live.session.stop();
        }
    }
    Ok(lives
        .into_iter()
        .map(|l| RunResult {
            stats: l.session.stats(),
            label: l.label,
            settings: l.settings,
            curve: l.curve,
            image: l.image.unwrap_or_else(|| LayerImage::new(1, 1)),
            wall: l.wall,
        })
        .collect())
}

/// Notes for the runs whose final error is within 3× of the reference's own noise: below
/// that, the curve flattens because of the reference, not the integrator.
pub fn floor_notes(runs: &[RunResult], floor: Option<f64>) -> Vec<String> {
    let Some(f) = floor.filter(|f| *f > 0.0) else {
        return Vec::new();
    };
    runs.iter()
        .filter_map(|r| r.curve.last().map(|c| (r, c.rel_mse)))
        .filter(|(_, e)| *e < 3.0 * f)
        .map(|(r, e)| {
            format!(
                "{}'s final relMSE {e:.2e} is within 3× of the reference's own noise ({f:.2e}): its late \
                 checkpoints measure the reference as much as the run (give a longer --reference-time)",
                r.label
            )
        })
        .collect()
}

/// One run's line of the summary.
#[derive(Clone, Debug)]
pub struct SummaryRow {
    pub label: String,
    pub spp: u64,
    pub samples: u64,
    pub elapsed: f64,
    pub rmse: f64,
    pub rel_mse: f64,
    pub mape: f64,
    pub dropped: u64,
    pub fit: Option<Fit>,
    /// The fit against samples (see [`Curve::fit_samples`]).
    pub fit_samples: Option<Fit>,
    pub time_to_target: Option<TimeToTarget>,
    /// Time to the target over the fastest run's time to it (1 for the fastest).
    pub ratio: Option<f64>,
    pub checkpoints: usize,
    pub overhead: f64,
}

/// Every run against the common target: the largest final relMSE among the runs (capped at
/// the lowest first-checkpoint relMSE, so every run that reaches it crosses it in its
/// measured range), the one error every run that converges reached within the time.
#[derive(Clone, Debug)]
pub struct Summary {
    pub target_rel_mse: Option<f64>,
    pub rows: Vec<SummaryRow>,
}

impl Summary {
    pub fn from_curves<'a>(curves: impl IntoIterator<Item = &'a Curve>) -> Summary {
        let curves: Vec<&Curve> = curves.into_iter().collect();
        // The worst final error, but no higher than the lowest first checkpoint: a run that is
        // below the target from its first checkpoint would need its time extrapolated (and a
        // biased run's plateau, which can be the worst final error, would put the target where
        // the others were at time ~0). A run that never gets down to it says so (None).
        let worst_final = curves
            .iter()
            .filter_map(|c| c.points().last().map(|p| p.1))
            .fold(None, |m: Option<f64>, e| Some(m.map_or(e, |m| m.max(e))));
        let lowest_first = curves
            .iter()
            .filter_map(|c| c.points().next().map(|p| p.1))
            .fold(f64::INFINITY, f64::min);
        let target = worst_final.map(|w| w.min(lowest_first));
        let times: Vec<Option<TimeToTarget>> = curves
            .iter()
            .map(|c| target.and_then(|t| c.time_to(t)))
            .collect();
        let best = times
            .iter()
            .flatten()
            .map(|t| t.seconds)
            .filter(|s| *s > 0.0)
            .fold(None, |m: Option<f64>, s| Some(m.map_or(s, |m| m.min(s))));
        let rows = curves
            .iter()
            .zip(&times)
            .map(|(c, t)| {
                let last = c.last().copied().unwrap_or_default();
                SummaryRow {
                    label: c.label.clone(),
                    spp: last.spp,
                    samples: last.samples,
                    elapsed: last.elapsed,
                    rmse: last.rmse,
                    rel_mse: last.rel_mse,
                    mape: last.mape,
                    dropped: last.dropped,
                    fit: c.fit(),
                    fit_samples: c.fit_samples(),
                    time_to_target: *t,
                    ratio: match (t, best) {
                        (Some(t), Some(b)) => Some(t.seconds / b).filter(|r| r.is_finite()),
                        _ => None,
                    },
                    checkpoints: c.checkpoints.len(),
                    overhead: c.overhead(),
                }
            })
            .collect();
        Summary {
            target_rel_mse: target,
            rows,
        }
    }

    /// The row that reaches the target first.
    pub fn fastest(&self) -> Option<&SummaryRow> {
        self.rows
            .iter()
            .filter(|r| r.ratio.is_some())
            .min_by(|a, b| {
                a.ratio
                    .partial_cmp(&b.ratio)
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(points: &[(f64, f64)]) -> Curve {
        let mut c = Curve::new("t");
        for (i, &(t, e)) in points.iter().enumerate() {
            c.push(Checkpoint {
                elapsed: t,
                spp: i as u64 + 1,
                rel_mse: e,
                ..Default::default()
            });
        }
        c
    }

    #[test]
    fn fit_recovers_a_power_law() {
        let pts: Vec<(f64, f64)> = (1..30)
            .map(|i| (i as f64 * 0.1, 0.5 * (i as f64 * 0.1).powf(-1.0)))
            .collect();
        let f = fit_log_log(pts.iter().copied()).unwrap();
        assert!((f.slope + 1.0).abs() < 1e-9, "{f:?}");
        assert!((f.at(1.0) - 0.5).abs() < 1e-9);
        assert!((f.r2 - 1.0).abs() < 1e-9);
    }

    #[test]
    fn fit_refuses_what_it_cannot_fit() {
        assert_eq!(fit_log_log([]), None);
        assert_eq!(fit_log_log([(1.0, 1.0)]), None);
        assert_eq!(fit_log_log([(1.0, 1.0), (1.0, 2.0)]), None, "one time only");
        // Zero, negative, NaN and infinite values are left out, never turned into NaN.
        let f = fit_log_log([
            (1.0, 1.0),
            (2.0, 0.5),
            (3.0, 0.0),
            (f64::NAN, 1.0),
            (4.0, f64::INFINITY),
            (0.0, 1.0),
        ])
        .unwrap();
        assert_eq!(f.points, 2);
        assert!((f.slope + 1.0).abs() < 1e-12);
        // A flat curve: slope 0 and r² 1, not 0/0.
        let f = fit_log_log([(1.0, 0.3), (2.0, 0.3)]).unwrap();
        assert_eq!((f.slope, f.r2), (0.0, 1.0));
    }

    #[test]
    fn schedule_is_log_spaced_and_ends_on_time() {
        let s = log_schedule(0.01, 10.0, 24);
        assert_eq!(s.len(), 24);
        assert_eq!((s[0], s[23]), (0.01, 10.0));
        let r = s[1] / s[0];
        for w in s.windows(2) {
            assert!((w[1] / w[0] - r).abs() < 1e-9);
        }
        assert_eq!(log_schedule(2.0, 1.0, 5), vec![2.0]);
        assert!((next_due(1.0, 10) - 10f64.powf(0.1)).abs() < 1e-12);
        assert!((next_due(0.0, 0) - 1e-2).abs() < 1e-12);
        assert!(next_due(f64::NAN, 5).is_finite());
        assert!(log_schedule(0.0, 1.0, 5).is_empty());
        assert!(log_schedule(1.0, f64::NAN, 5).is_empty());
    }

    #[test]
    fn time_to_target_interpolates_the_last_crossing() {
        // 1/t, with a bump above the target at t = 4 that the crossing must come after.
        let c = curve(&[(1.0, 1.0), (2.0, 0.5), (4.0, 0.6), (8.0, 0.125)]);
        let t = c.time_to(0.25).unwrap();
        assert!(!t.extrapolated);
        // Between (4, 0.6) and (8, 0.125) in log-log.
        let f = (0.6f64.ln() - 0.25f64.ln()) / (0.6f64.ln() - 0.125f64.ln());
        assert!((t.seconds - (4f64.ln() + f * 2f64.ln()).exp()).abs() < 1e-9);
        // Exactly the final value: reached at the end.
        assert!((c.time_to(0.125).unwrap().seconds - 8.0).abs() < 1e-9);
        assert_eq!(c.time_to(0.1), None, "never reached");
        assert_eq!(c.time_to(f64::NAN), None);
        assert_eq!(c.time_to(0.0), None);
        // Below from the start: extrapolated back along the fit, at most the first time.
        let c = curve(&[(1.0, 0.1), (2.0, 0.05), (4.0, 0.025)]);
        let t = c.time_to(0.2).unwrap();
        assert!(t.extrapolated && (t.seconds - 0.5).abs() < 1e-9, "{t:?}");
        assert_eq!(Curve::new("empty").time_to(1.0), None);
    }

    #[test]
    fn summary_uses_the_worst_final_error_as_common_target() {
        let fast = curve(&[(1.0, 1.0), (2.0, 0.5), (4.0, 0.25)]);
        let mut slow = curve(&[(1.0, 4.0), (2.0, 2.0), (4.0, 1.0)]);
        slow.label = "slow".into();
        let s = Summary::from_curves([&fast, &slow]);
        assert_eq!(s.target_rel_mse, Some(1.0));
        assert!((s.rows[0].time_to_target.unwrap().seconds - 1.0).abs() < 1e-9);
        assert!((s.rows[1].ratio.unwrap() - 4.0).abs() < 1e-9);
        assert_eq!(s.fastest().unwrap().label, "t");
        // A biased run's plateau above where another run started: the target drops to that
        // first checkpoint, and the plateau never reaches it (no time extrapolated to ~0).
        let mut plateau = curve(&[(1.0, 3.0), (2.0, 2.9), (4.0, 2.9)]);
        plateau.label = "plateau".into();
        let s = Summary::from_curves([&fast, &plateau]);
        assert_eq!(s.target_rel_mse, Some(1.0));
        assert!(s.rows[1].time_to_target.is_none() && s.rows[1].ratio.is_none());
        assert!((s.rows[0].time_to_target.unwrap().seconds - 1.0).abs() < 1e-9);
        // No usable checkpoint anywhere: no target, no NaN.
        let s = Summary::from_curves([&Curve::new("a")]);
        assert_eq!(s.target_rel_mse, None);
        assert!(s.rows[0].fit.is_none() && s.rows[0].ratio.is_none());
    }

    #[test]
    fn a_restarted_curve_starts_over() {
        let mut c = curve(&[(1.0, 1.0), (2.0, 0.5)]);
        c.push(Checkpoint {
            elapsed: 0.5,
            spp: 1,
            rel_mse: 3.0,
            ..Default::default()
        });
        assert_eq!(c.checkpoints.len(), 1);
    }

    #[test]
    fn integrator_lists_parse_and_check() {
        let l = parse_integrator_list("naive, nee,mis:heuristic=fixed:0.5:max_depth=3").unwrap();
        assert_eq!(l.len(), 3);
        assert_eq!(l[1].name, "nee");
        assert_eq!(l[2].label, "mis:heuristic=fixed:0.5:max_depth=3");
        assert_eq!(
            l[2].params,
            vec![
                ("heuristic".into(), "fixed:0.5".into()),
                ("max_depth".into(), "3".into())
            ]
        );
        for bad in [
            "",
            "naive,,nee",
            "bogus",
            "mis:heuristic",
            "mis:radius=1",
            "naive,naive",
            "mis:heuristic=fancy",
        ] {
            assert!(parse_integrator_list(bad).is_err(), "{bad}");
        }
        let e = parse_integrator_list("bogus").unwrap_err();
        assert!(e.contains("naive"), "names the valid integrators: {e}");
    }

    #[test]
    fn shared_params_go_where_declared() {
        let l = parse_integrator_list("naive,mis:heuristic=power").unwrap();
        let base = RenderSettings::new("mis", 8, 8);
        let shared = vec![
            ("heuristic".to_string(), "balance".to_string()),
            ("max_depth".to_string(), "5".to_string()),
        ];
        let a = settings_for(&l[0], &base, &shared).unwrap();
        assert_eq!(a.params, vec![("max_depth".to_string(), "5".to_string())]);
        let b = settings_for(&l[1], &base, &shared).unwrap();
        assert!(
            b.params
                .contains(&("heuristic".to_string(), "power".to_string())),
            "own value wins"
        );
        assert_eq!(max_depth_of(&b).unwrap(), 5);
        assert!(check_shared_params(&l, &shared).is_ok());
        assert!(
            check_shared_params(&l[..1], &shared).is_err(),
            "naive has no heuristic"
        );
    }

    #[test]
    fn box_downsampling_averages_whole_blocks() {
        let mut img = LayerImage::new(4, 2);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = crate::Color::splat(i as f32);
        }
        let d = downsample_box(&img, 2, 1).unwrap();
        assert_eq!(
            d.pixels,
            vec![crate::Color::splat(2.5), crate::Color::splat(4.5)]
        );
        assert!(downsample_box(&img, 3, 1).is_none());
        assert!(downsample_box(&img, 2, 2).is_none(), "aspect must be kept");
        assert!(downsample_box(&img, 0, 0).is_none());
        assert_eq!(downsample_box(&img, 4, 2).unwrap(), img);
    }

    #[test]
    fn shipped_references_decode() {
        for r in BUILTIN_REFERENCES {
            let img = r.image().unwrap();
            assert_eq!((img.width, img.height), (256, 256));
            check_reference(&img, r.file).unwrap();
            let small = r.at_size(64, 64).unwrap().unwrap();
            assert_eq!(small.mask.is_some(), r.mask_file.is_some(), "{}", r.scene);
            assert!(r.at_size(100, 100).unwrap().is_none());
        }
        // Every built-in scene has its reference, and every reference its scene.
        for name in crate::scene::builtin::names() {
            assert!(
                BuiltinReference::find(name).is_some(),
                "{name} has no reference"
            );
        }
        for r in BUILTIN_REFERENCES {
            assert!(
                crate::scene::builtin::names().contains(&r.scene),
                "{}",
                r.scene
            );
        }
        // lamp-caustic's mask leaves out the glass and mirror pixels (tests/data/README.md:
        // 9 370 of 65 536); downsampled, a pixel stays only where all it covers stays.
        let lamp = BuiltinReference::find("lamp-caustic").unwrap();
        let full = lamp.mask().unwrap().unwrap();
        assert_eq!(full.iter().filter(|&&k| !k).count(), 9370);
        let half = lamp.at_size(128, 128).unwrap().unwrap().mask.unwrap();
        for (i, &kept) in half.iter().enumerate() {
            let (x, y) = (i % 128, i / 128);
            let all = (0..4).all(|j| full[(2 * y + j / 2) * 256 + 2 * x + j % 2]);
            assert_eq!(kept, all);
        }
        let mut bad = LayerImage::new(2, 2);
        bad.pixels[1].x = f32::NAN;
        assert!(check_reference(&bad, "x").is_err());
    }
}
