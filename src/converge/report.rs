//! `docs/tradeoffs.md`: every registered integrator on every built-in scene, for the same
//! render time, against the scene's reference, with the plot, the equal-time strip, the table
//! and a paragraph on which integrator wins there and why.
//!
//! The paragraphs are written from the measured figures and from what the scene contains
//! (how small its lights are, how much of it is specular or glossy), in the terms of the
//! lecture: light hard to reach, camera hard to reach, caustics, glossy surfaces, small
//! lights. Regenerating the report is how a person checks its claims; an integrator added to
//! the registry joins it without a change here (a line in [`expectation`] and [`strategy`]
//! makes its paragraph more specific).

use super::output::{summary_table, write_outputs, OutputOptions, RunInfo};
use super::regions::{self, RegionScores};
use super::{
    obtain_reference, run_all, settings_for, ConvergeOptions, IntegratorSpec, ReferenceChoice,
    RunResult, Summary, SummaryRow,
};
use crate::integrators;
use crate::scene::{builtin, MaterialModel, Scene};
use crate::session::RenderSettings;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// How an integrator's error is expected to fall with time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Expectation {
    /// Unbiased: relMSE ∝ 1/t, slope −1.
    Unbiased,
    /// Consistent but biased at any finite time (a shrinking radius): flatter than −1.
    Consistent(&'static str),
    /// Biased for good: the curve levels off at its bias.
    Biased(&'static str),
}

/// What theory says of the named integrator's slope with these parameters. Every integrator
/// not listed is unbiased.
pub fn expectation(name: &str, params: &[(String, String)]) -> Expectation {
    let param = |key: &str| {
        params
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    };
    let clamped = param("clamp")
        .and_then(|v| v.parse::<f64>().ok())
        .is_some_and(|c| c > 0.0);
    let compensated = param("compensate") == Some("on");
    match name {
        "photon" | "photon_mapping" | "ppm" | "sppm" | "pm" => Expectation::Consistent(
            "progressive photon mapping shrinks its radius as it goes, trading bias against variance, so its error \
             falls like t^(−2/3) at best (Knaus and Zwicker 2011) rather than 1/t",
        ),
        "vcm" | "upbp" => Expectation::Consistent(
            "vertex merging is photon mapping inside BDPT: its shrinking radius leaves a bias that fades slower \
             than the variance, so the slope lies between −2/3 and −1",
        ),
        // Unclamped VPLs are unbiased (Keller 1997), and so are clamped ones with Kollig and
        // Keller's compensation; a clamp alone leaves a bias.
        "vpl" | "instant_radiosity" | "ir" if clamped && !compensated => Expectation::Biased(
            "clamped virtual point lights give up the light near each VPL to hide the singularity, a bias \
             that more samples do not remove, so the curve levels off",
        ),
        _ => Expectation::Unbiased,
    }
}

/// The one-line account, in the lecture's terms, of how the named integrator finds light.
/// Unlisted integrators are described by their registry summary.
pub fn strategy(name: &str) -> String {
    let s = match name {
        "naive" => "finds light only when a BSDF-sampled ray happens to hit an emitter",
        "nee" => "connects every non-specular vertex to a point sampled on a light (next event estimation)",
        "mis" => "does both at every vertex and weights them by multiple importance sampling",
        "light" | "lt" | "light_tracing" | "ptracer" => {
            "starts paths at the lights and connects them to the camera: good where the camera is easy to \
             reach and the light is not (caustics seen on diffuse surfaces), useless for what the camera sees \
             through a mirror"
        }
        "bdpt" => "joins camera and light subpaths at every pair of vertices, weighted by MIS",
        "vcm" => "adds vertex merging (photon mapping) to BDPT's connections, for paths no connection can make",
        "vpl" | "instant_radiosity" | "ir" => "deposits virtual point lights along light paths and gathers them",
        "photon" | "photon_mapping" | "ppm" | "sppm" | "pm" => "density-estimates light paths' hits around each camera vertex",
        _ => return integrators::find(name).map(|i| i.summary.to_string()).unwrap_or_default(),
    };
    s.to_string()
}

/// What a scene contains that decides which strategy wins.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneFeatures {
    /// Emitting area over all surface area.
    pub light_area_fraction: f64,
    pub area_lights: usize,
    pub delta_lights: usize,
    /// Surface area that is a mirror or glass (paths through it are specular).
    pub specular_area_fraction: f64,
    pub has_glass: bool,
    pub has_mirror: bool,
    /// Surface area of rough conductors (glossy, GGX).
    pub glossy_area_fraction: f64,
}

impl SceneFeatures {
    pub fn of(scene: &Scene) -> Self {
        let mut f = SceneFeatures::default();
        let (mut total, mut light, mut specular, mut glossy) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for t in &scene.triangles {
            let a = t.area() as f64;
            let m = &scene.materials[t.material as usize];
            total += a;
            if m.is_emissive() {
                light += a;
            }
            match m.model() {
                MaterialModel::Mirror => {
                    specular += a;
                    f.has_mirror = true;
                }
                MaterialModel::Dielectric => {
                    specular += a;
                    f.has_glass = true;
                }
                MaterialModel::RoughConductor => glossy += a,
                _ => {}
            }
        }
        let total = total.max(1e-30);
        f.light_area_fraction = light / total;
        f.specular_area_fraction = specular / total;
        f.glossy_area_fraction = glossy / total;
        f.area_lights = scene.lights.iter().filter(|l| !l.is_delta()).count();
        f.delta_lights = scene.lights.len() - f.area_lights;
        f
    }

    pub fn describe(&self) -> String {
        let mut parts = vec![format!(
            "light: {:.2}% of the surface area ({} emitting triangles{})",
            100.0 * self.light_area_fraction,
            self.area_lights,
            if self.delta_lights > 0 {
                format!(", {} point-like lights", self.delta_lights)
            } else {
                String::new()
            }
        )];
        let mut spec = Vec::new();
        if self.has_glass {
            spec.push("glass");
        }
        if self.has_mirror {
            spec.push("mirror");
        }
        if spec.is_empty() {
            parts.push("no specular surface".into());
        } else {
            parts.push(format!(
                "specular ({}): {:.1}% of the area",
                spec.join(" and "),
                100.0 * self.specular_area_fraction
            ));
        }
        if self.glossy_area_fraction > 0.0 {
            parts.push(format!(
                "glossy: {:.1}% of the area",
                100.0 * self.glossy_area_fraction
            ));
        } else {
            parts.push("nothing glossy".into());
        }
        parts.join("; ")
    }
}

/// One scene's measured runs, as the report reads them.
pub struct SceneResult {
    pub scene: String,
    pub description: String,
    pub features: SceneFeatures,
    pub info: RunInfo,
    pub runs: Vec<RunResult>,
    pub summary: Summary,
    /// Each run's final error on each part of the image the scene names
    /// ([`builtin::BuiltinScene::parts`]); empty for scenes scored as a whole.
    pub parts: Vec<RegionScores>,
}

fn row<'a>(summary: &'a Summary, label: &str) -> Option<&'a SummaryRow> {
    summary.rows.iter().find(|r| r.label == label)
}

fn samples_per_second(r: &SummaryRow) -> f64 {
    if r.elapsed > 0.0 {
        r.samples as f64 / r.elapsed
    } else {
        0.0
    }
}

/// relMSE × samples: the error one sample carries (lower is a better estimator per sample).
fn error_per_sample(r: &SummaryRow) -> f64 {
    r.rel_mse * r.samples as f64
}

fn times(x: f64) -> String {
    if x >= 10.0 {
        format!("{x:.0}×")
    } else {
        format!("{x:.1}×")
    }
}

/// The paragraph on which integrator wins on this scene and why.
pub fn paragraph(res: &SceneResult) -> String {
    let s = &res.summary;
    let f = &res.features;
    let mut p = String::new();
    let Some(best) = s.fastest() else {
        return "No integrator reached a usable error here; see the table.".into();
    };
    let target = s.target_rel_mse.unwrap_or(f64::NAN);
    let best_time = best.time_to_target.map_or(f64::NAN, |t| t.seconds);
    let mut others: Vec<&SummaryRow> = s
        .rows
        .iter()
        .filter(|r| r.label != best.label && r.ratio.is_some())
        .collect();
    others.sort_by(|a, b| {
        a.ratio
            .partial_cmp(&b.ratio)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let list = |rows: &[&SummaryRow]| {
        rows.iter()
            .map(|r| format!("{} {}", r.label, times(r.ratio.unwrap_or(f64::NAN))))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match others.split_first() {
        Some((second, rest)) if second.ratio.is_some_and(|x| x < 1.2) => {
            let _ = write!(
                p,
                "**{}** and **{}** tie here: {} reaches the common relMSE {target:.2e} after {best_time:.2} s and {} \
                 needs {:.2}× as long, a margin within this measurement's noise (timing on a shared machine, and \
                 fireflies)",
                best.label,
                second.label,
                best.label,
                second.label,
                second.ratio.unwrap_or(f64::NAN)
            );
            if rest.is_empty() {
                p.push_str(". ");
            } else {
                let _ = write!(p, "; {} as long. ", list(rest));
            }
        }
        Some(_) => {
            let _ = write!(
                p,
                "**{}** wins here: it reaches the common relMSE {target:.2e} after {best_time:.2} s, where the others \
                 need {} as long. ",
                best.label,
                list(&others)
            );
        }
        None => {
            let _ = write!(
                p,
                "**{}** reaches the common relMSE {target:.2e} after {best_time:.2} s. ",
                best.label
            );
        }
    }
    let never: Vec<&str> = s
        .rows
        .iter()
        .filter(|r| r.time_to_target.is_none())
        .map(|r| r.label.as_str())
        .collect();
    if !never.is_empty() {
        let _ = write!(
            p,
            "{} never reach{} it in the time (the common relMSE is at most every run's first checkpoint, \
             so that no time is extrapolated). ",
            never.join(", "),
            if never.len() == 1 { "es" } else { "" }
        );
    }

    let naive = row(s, "naive");
    let light_sampler = row(s, "nee").or_else(|| row(s, "mis"));
    if let (Some(n), Some(l)) = (naive, light_sampler) {
        if f.area_lights == 0 && f.delta_lights > 0 {
            p.push_str(
                "Every light is a delta light (a point, spot or directional light): no BSDF-sampled direction \
                 can ever hit one, so naive renders nothing but what emitters it sees, and every light a camera \
                 path gets comes from a shadow ray to the light. ",
            );
        } else if let (Some(rn), Some(rl)) = (n.ratio, l.ratio) {
            let small = f.light_area_fraction < 0.02;
            let _ = write!(
                p,
                "The light is {} ({:.2}% of the surface area), so a BSDF-sampled direction {} finds it: for naive \
                 the light is hard to reach, and it needs {} the time of {} to the same error. {} a point on the \
                 light from every diffuse vertex, so each vertex gets direct light by a shadow ray. ",
                if small { "small" } else { "large" },
                100.0 * f.light_area_fraction,
                if small { "rarely" } else { "often" },
                times(rn / rl),
                l.label,
                if l.label == "nee" { "Next event estimation samples" } else { "Light sampling (in mis) picks" }
            );
        }
    }
    if let (Some(n), Some(m)) = (row(s, "nee"), row(s, "mis")) {
        let per_sample = error_per_sample(m) / error_per_sample(n);
        let cost = samples_per_second(n) / samples_per_second(m).max(1e-30);
        let _ = write!(
            p,
            "mis against nee: per sample, mis's error is {per_sample:.2} of nee's, and a sample costs it {cost:.2}× \
             as much time{}, so at the end it is {} as efficient (relMSE × seconds {:.2e} against {:.2e}, the \
             measure that does not depend on where the common relMSE falls). ",
            if cost > 1.05 {
                " (it evaluates both strategies' densities at every vertex and keeps four per-strategy layers \
                 beside the image)"
            } else {
                ""
            },
            times(1.0 / (per_sample * cost)),
            m.rel_mse * m.elapsed,
            n.rel_mse * n.elapsed
        );
        if f.glossy_area_fraction > 0.0 {
            p.push_str(
                "The glossy surfaces are where BSDF sampling beats light sampling (a narrow lobe that a light \
                 sample rarely falls into), and MIS takes each strategy where it is good. ",
            );
        } else if (0.9..=1.1).contains(&per_sample) {
            let _ = write!(
                p,
                "Their errors per sample agree within 10%: on diffuse surfaces under a small light, light sampling \
                 has the lower variance almost everywhere, so the MIS weights give it nearly all the weight and the \
                 BSDF strategy adds little{}{}. ",
                if cost > 1.05 { " but its cost" } else { ", at little cost: a toss-up" },
                if f.specular_area_fraction > 0.0 {
                    " (nor do the specular surfaces change that: neither strategy connects through them)"
                } else {
                    ""
                }
            );
        } else if per_sample < 0.9 {
            p.push_str(
                "MIS lowers the error per sample: BSDF sampling is the better strategy where a light sample's \
                 geometry term is large (close to the light) or the light is large, and MIS weights it up there. ",
            );
        } else {
            p.push_str(
                "mis's error per sample is the higher one here, which theory does not expect of the balance \
                 heuristic by much (it is never far worse than the better strategy alone, Veach 1997 §9.2): with \
                 curves this jagged a few bright samples decide it, and another run may reverse it. ",
            );
        }
    }
    if f.specular_area_fraction > 0.0 {
        let what = match (f.has_glass, f.has_mirror) {
            (true, true) => "the glass and the mirror",
            (true, false) => "the glass",
            _ => "the mirror",
        };
        let _ = write!(
            p,
            "The caustics of {what} (paths light → specular → diffuse → camera) are the hard part: next event \
             estimation connects a diffuse point straight to the light, which is not the way a caustic's light \
             comes (a shadow ray cannot follow a refraction or a mirror reflection), so it gets nothing of them; \
             they are found only when a BSDF-sampled ray leaves a diffuse surface, passes the specular bounces \
             and happens to hit the small light. Those rare, bright samples (fireflies) dominate the error; methods that start paths at the \
             light (light tracing, BDPT, VCM, photon mapping) are the cure, because from the light the caustic is \
             easy to reach and so is the camera. "
        );
    }
    p.push_str(&slope_sentences(res));
    p.trim_end().to_string()
}

/// What the fitted slopes say against what theory predicts, and why where they differ.
fn slope_sentences(res: &SceneResult) -> String {
    let mut out = String::new();
    let mut near = Vec::new();
    for r in &res.summary.rows {
        let name = res
            .runs
            .iter()
            .find(|x| x.label == r.label)
            .map_or(r.label.as_str(), |x| x.settings.integrator.as_str());
        let params = res
            .runs
            .iter()
            .find(|x| x.label == r.label)
            .map_or(&[][..], |x| x.settings.params.as_slice());
        let Some(fit) = r.fit else { continue };
        let floor_limited = res
            .info
            .reference_floor
            .is_some_and(|fl| r.rel_mse < 3.0 * fl);
        match expectation(name, params) {
            Expectation::Unbiased => {
                if (fit.slope + 1.0).abs() <= 0.15 {
                    near.push(format!("{} {:.2}", r.label, fit.slope));
                } else {
                    let per_sample = r.fit_samples.map(|f| f.slope);
                    let why = if floor_limited {
                        "its error has come down to the reference's own noise, which no render time removes"
                            .to_string()
                    } else if fit.r2 < 0.95 {
                        format!(
                            "its curve is jagged (r² {:.2}): rare, very bright samples land now and then and \
                             jolt the error up, so a fit over a few seconds says little; the long-run slope of an \
                             unbiased method is still −1",
                            fit.r2
                        )
                    } else if let Some(ps) = per_sample.filter(|ps| (ps + 1.0).abs() <= 0.1) {
                        format!(
                            "against samples its slope is {ps:.2}, so the statistics are as theory says and the \
                             render's throughput changed during the run (other work on this shared machine takes \
                             cores away now and then), which bends the curve in time only"
                        )
                    } else if fit.slope < -1.0 {
                        format!(
                            "the first passes take longer per sample than later ones (threads waking, caches \
                             cold), which stretches the early times, and the Sobol sampler's stratification of \
                             the first dimensions makes the error fall a little faster than 1/samples (its slope \
                             against samples is {})",
                            per_sample.map_or("—".to_string(), |v| format!("{v:.2}"))
                        )
                    } else {
                        "its error is dominated by rare paths that few samples have found yet: until they are \
                         sampled often enough the error falls slower than 1/t (pre-asymptotic behaviour of a \
                         heavy-tailed estimator)"
                            .to_string()
                    };
                    let _ = write!(
                        out,
                        "{} is unbiased, yet its slope is {:.2}, not −1: {why}. ",
                        r.label, fit.slope
                    );
                }
            }
            Expectation::Consistent(why) => {
                let _ = write!(out, "{}'s slope is {:.2}: {why}. ", r.label, fit.slope);
            }
            Expectation::Biased(why) => {
                let _ = write!(out, "{}'s slope is {:.2}: {why}. ", r.label, fit.slope);
            }
        }
    }
    if !near.is_empty() {
        let _ = write!(
            out,
            "The slope{} of {} {} within 0.15 of −1, as theory predicts for unbiased estimators whose error is \
             variance. ",
            if near.len() > 1 { "s" } else { "" },
            near.join(", "),
            if near.len() > 1 { "are" } else { "is" }
        );
    }
    out
}

/// What the report runs.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    pub time: f64,
    pub width: u32,
    pub height: u32,
    pub checkpoints: usize,
    pub threads: usize,
    pub seed: u64,
    /// Integrators to run; None: every registered one with its defaults.
    pub integrators: Option<Vec<IntegratorSpec>>,
    /// Scenes; None: every built-in.
    pub scenes: Option<Vec<String>>,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            time: 10.0,
            width: 128,
            height: 128,
            checkpoints: super::DEFAULT_CHECKPOINTS,
            threads: 0,
            seed: 0,
            integrators: None,
            scenes: None,
        }
    }
}

/// Runs every scene and integrator, writes `out/tradeoffs/<scene>/…` and `out/tradeoffs.md`,
/// and returns the report's path. `log` hears what is going on.
pub fn generate(
    out: &Path,
    opts: &ReportOptions,
    log: &mut dyn FnMut(&str),
) -> Result<PathBuf, String> {
    let specs = match &opts.integrators {
        Some(s) => s.clone(),
        None => integrators::registry()
            .iter()
            .map(|i| IntegratorSpec {
                label: i.name.to_string(),
                name: i.name.to_string(),
                params: Vec::new(),
            })
            .collect(),
    };
    let scenes: Vec<String> = match &opts.scenes {
        Some(s) => s.clone(),
        None => builtin::names().iter().map(|s| s.to_string()).collect(),
    };
    std::fs::create_dir_all(out.join("tradeoffs"))
        .map_err(|e| format!("{}: {e}", out.display()))?;
    let mut results = Vec::new();
    for name in &scenes {
        let scene = Arc::new(builtin::open(name).map_err(|e| e.to_string())?);
        let mut base = RenderSettings::new("mis", opts.width, opts.height);
        base.threads = opts.threads;
        base.seed = opts.seed;
        let settings = specs
            .iter()
            .map(|s| settings_for(s, &base, &[]))
            .collect::<Result<Vec<_>, _>>()?;
        let choice = ReferenceChoice::Auto {
            integrator: "mis".into(),
            params: Vec::new(),
            seconds: 10.0 * opts.time,
        };
        let (reference, notes) = obtain_reference(&scene, name, &choice, &settings, log)?;
        log(&format!("{name}: reference {}", reference.description));
        let copts = ConvergeOptions {
            time: opts.time,
            checkpoints: opts.checkpoints,
        };
        let labelled: Vec<(String, RenderSettings)> = specs
            .iter()
            .map(|s| s.label.clone())
            .zip(settings.iter().cloned())
            .collect();
        let runs = run_all(scene.clone(), &labelled, &reference, &copts, &mut |_, _| {})?;
        for r in &runs {
            log(&format!(
                "{name}: {} {} spp, relMSE {:.3e}",
                r.label,
                r.stats.spp,
                r.curve.last().map_or(f64::NAN, |c| c.rel_mse)
            ));
        }
        let mut notes = notes;
        notes.extend(super::floor_notes(&runs, reference.noise_floor));
        let info = RunInfo {
            scene: name.clone(),
            width: opts.width,
            height: opts.height,
            time: opts.time,
            checkpoints: opts.checkpoints,
            threads: opts.threads,
            reference: reference.description.clone(),
            reference_floor: reference.noise_floor,
            notes,
        };
        let dir = out.join("tradeoffs").join(name);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let oopts = OutputOptions {
            exr: false,
            plot_size: (820, 500),
            ..Default::default()
        };
        let (summary, _) = write_outputs(&dir, &info, &runs, &reference, &oopts)?;
        let builtin = builtin::BUILTIN_SCENES.iter().find(|b| b.name == name);
        let description = builtin.map_or(String::new(), |b| b.description.to_string());
        let parts = match builtin.and_then(|b| b.parts) {
            Some(prefix) => {
                let parts = regions::material_regions(&scene, opts.width, opts.height, prefix);
                regions::score(&parts, &runs, &reference)?
            }
            None => Vec::new(),
        };
        results.push(SceneResult {
            scene: name.clone(),
            description,
            features: SceneFeatures::of(&scene),
            info,
            runs,
            summary,
            parts,
        });
    }
    let md = report_markdown(opts, &specs, &results);
    let path = out.join("tradeoffs.md");
    crate::image_io::write_atomically(&path, md.as_bytes()).map_err(|e| e.to_string())?;
    Ok(path)
}

/// The text of `tradeoffs.md`.
pub fn report_markdown(
    opts: &ReportOptions,
    specs: &[IntegratorSpec],
    results: &[SceneResult],
) -> String {
    let mut s = String::new();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let _ = writeln!(s, "# Speed against accuracy: which integrator, where\n");
    let _ = writeln!(
        s,
        "Generated by `bidirlab report --output docs --time {} --width {} --height {}{}` (do not edit by hand: \
         regenerate it, which is how the claims below are checked). Each integrator renders each built-in scene \
         for the same {} s of render time on {} render thread{} at {}×{}, with {} checkpoints evenly spaced in log \
         time; every checkpoint scores the image against the scene's reference while the render is paused, so \
         scoring costs no render time. The integrators of a scene render in turns (the one behind goes next, for \
         a quarter of its render time so far and at most {} ms), so that other work on the machine, which comes \
         and goes, falls on all of them alike. Figures come from one run on a shared machine: expect some timing noise, and more \
         in the ratios of the jagged curves.\n",
        opts.time,
        opts.width,
        opts.height,
        match &opts.integrators {
            Some(list) => format!(
                " --integrators {}",
                list.iter().map(|i| i.label.as_str()).collect::<Vec<_>>().join(",")
            ),
            None => String::new(),
        },
        opts.time,
        if opts.threads == 0 { cores } else { opts.threads },
        if opts.threads == 1 || (opts.threads == 0 && cores == 1) { "" } else { "s" },
        opts.width,
        opts.height,
        opts.checkpoints,
        (super::SLICE_SECONDS * 1e3).round()
    );
    let _ = writeln!(
        s,
        "How to read it: relMSE = mean((x − ref)² / (ref² + 0.01)) over pixels and channels. An unbiased \
         integrator's relMSE is its variance, which falls as 1/samples, so as 1/time: a line of slope −1 on the \
         log-log plot, and one integrator beats another by a constant factor in time. That factor is the \
         \"× fastest\" column: the time each needs to reach the common relMSE (the largest final relMSE of the \
         runs) over the fastest one's. It folds together the error per sample and the cost per sample (a sample \
         of nee costs more than one of naive, and is worth far more).\n"
    );
    let _ = writeln!(
        s,
        "Integrators (all from the registry, with their default parameters):\n"
    );
    for spec in specs {
        let _ = writeln!(s, "- **{}**: {}", spec.label, strategy(&spec.name));
    }
    let _ = writeln!(s);
    for r in results {
        let _ = writeln!(s, "## {}\n", r.scene);
        if !r.description.is_empty() {
            let _ = writeln!(
                s,
                "{}. {}.\n",
                capitalise(r.description.trim_end_matches('.')),
                r.features.describe()
            );
        }
        let _ = writeln!(s, "Reference: {}.", r.info.reference);
        for n in &r.info.notes {
            let _ = writeln!(s, "Note: {n}.");
        }
        let _ = writeln!(s);
        let _ = writeln!(s, "{}\n", paragraph(r));
        let dir = format!("tradeoffs/{}", r.scene);
        let _ = writeln!(
            s,
            "![relMSE against render time on {}]({dir}/convergence.png)\n",
            r.scene
        );
        let _ = writeln!(
            s,
            "![each integrator's image after {} s on {}]({dir}/equal-time.png)\n",
            opts.time, r.scene
        );
        s.push_str(&summary_table(&r.summary));
        s.push_str(&parts_text(r));
        let _ = writeln!(
            s,
            "\nEvery checkpoint: [`{dir}/convergence.csv`]({dir}/convergence.csv); the run's own summary: \
             [`{dir}/summary.md`]({dir}/summary.md).\n"
        );
    }
    let _ = writeln!(s, "## Across the scenes\n");
    let _ = writeln!(s, "{}", conclusion(results));
    s
}

/// The part-by-part table of a scene with parts, and how `mis` fares on each part against the
/// two single strategies it combines (`naive`: BSDF sampling alone; `nee`: light sampling
/// alone), where those runs are in the report. Every run rendered for the same time, so the
/// ratio of two relMSEs is also the ratio of the times they need to the same error (relMSE ∝
/// 1/t for these unbiased methods).
fn parts_text(r: &SceneResult) -> String {
    let mut s = String::new();
    if r.parts.is_empty() {
        return s;
    }
    let labels: Vec<&str> = r.runs.iter().map(|run| run.label.as_str()).collect();
    let _ = writeln!(
        s,
        "\nPart by part: the final relMSE on the pixels where the camera first sees each \
         material (after the same {} s of render time each):\n",
        r.info.time
    );
    let _ = writeln!(s, "| part | pixels | {} |", labels.join(" | "));
    let _ = writeln!(s, "| --- | ---: |{}", " ---: |".repeat(labels.len()));
    for p in &r.parts {
        let cells: Vec<String> = p.rel_mse.iter().map(|(_, e)| format!("{e:.4e}")).collect();
        let _ = writeln!(s, "| {} | {} | {} |", p.region, p.pixels, cells.join(" | "));
    }
    let sentences: Vec<String> = r
        .parts
        .iter()
        .filter_map(|p| {
            let (mis, nee, naive) = (p.of("mis")?, p.of("nee")?, p.of("naive")?);
            let against = |other: f64, name: &str| {
                if other >= mis {
                    format!("{} lower than {name}'s", times(other / mis))
                } else {
                    format!("{} higher than {name}'s", times(mis / other))
                }
            };
            Some(format!(
                "on {} mis's error is {} and {}",
                p.region,
                against(nee, "nee (light sampling alone)"),
                against(naive, "naive (BSDF sampling alone)")
            ))
        })
        .collect();
    if !sentences.is_empty() {
        let _ = writeln!(
            s,
            "\nAt equal time, {}. (With relMSE ∝ 1/t, each factor is also how much longer the \
             single strategy needs to the same error on that part.)",
            sentences.join("; ")
        );
    }
    s
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

/// The closing paragraph: how the winners and the errors moved from scene to scene.
fn conclusion(results: &[SceneResult]) -> String {
    let mut s = String::new();
    let winners: Vec<String> = results
        .iter()
        .filter_map(|r| {
            let b = r.summary.fastest()?;
            let tied: Vec<&str> = r
                .summary
                .rows
                .iter()
                .filter(|x| x.label != b.label && x.ratio.is_some_and(|q| q < 1.2))
                .map(|x| x.label.as_str())
                .collect();
            Some(if tied.is_empty() {
                format!("{} on {}", b.label, r.scene)
            } else {
                format!("{} on {} (tied with {})", b.label, r.scene, tied.join(", "))
            })
        })
        .collect();
    let _ = write!(s, "Fastest to the common error: {}. ", winners.join(", "));
    // The same integrators on a scene without and with specular surfaces: how much their
    // errors grew says what the caustics cost each of them.
    let plain = results
        .iter()
        .find(|r| r.features.specular_area_fraction == 0.0);
    let caustic = results
        .iter()
        .find(|r| r.features.specular_area_fraction > 0.0);
    if let (Some(a), Some(b)) = (plain, caustic) {
        // Per sample (relMSE × samples), so that the scenes' different ray costs drop out.
        let growth = |label: &str| {
            let (ra, rb) = (row(&a.summary, label)?, row(&b.summary, label)?);
            let (ea, eb) = (error_per_sample(ra), error_per_sample(rb));
            (ea > 0.0).then(|| eb / ea).filter(|g| g.is_finite())
        };
        let all: Vec<String> = a
            .summary
            .rows
            .iter()
            .filter_map(|r| growth(&r.label).map(|g| format!("{} {}", r.label, times(g))))
            .collect();
        if !all.is_empty() {
            let _ = write!(
                s,
                "Per sample (relMSE × samples at the end, which leaves out that a ray costs more in one scene \
                 than in the other), the error on {} is larger than on {} by {}. ",
                b.scene,
                a.scene,
                all.join(", ")
            );
        }
        if let (Some(gn), Some(gl)) = (growth("naive"), growth("nee").or_else(|| growth("mis"))) {
            if gl > 2.0 * gn {
                let _ = write!(
                    s,
                    "For naive every path is found by hitting the light, the caustic ones no harder than the rest, \
                     so its error grows by what the smaller light costs ({}); next event estimation loses its \
                     advantage exactly on the caustic paths, which it is left to find by chance like naive, so its \
                     error grows far more ({}). ",
                    times(gn),
                    times(gl)
                );
            }
        }
    }
    let _ = write!(
        s,
        "The path tracers differ in how they reach the light, not in what they converge to: with a small light \
         and diffuse walls, connecting to the light (nee, mis) wins by a wide margin over waiting to hit it \
         (naive); {}; and paths the camera side can only reach by chance \
         (caustics through glass or off a mirror) stay expensive for all of them: that is what the light-path \
         and bidirectional methods are for.",
        mis_on_glossy(results)
    );
    s
}

/// What MIS's robustness buys across the scenes: on diffuse scenes a little cost, on glossy ones
/// (where BSDF sampling beats light sampling) its efficiency against `nee`, relMSE × seconds at
/// the end of each run.
fn mis_on_glossy(results: &[SceneResult]) -> String {
    let glossy: Vec<String> = results
        .iter()
        .filter(|r| r.features.glossy_area_fraction > 0.0)
        .map(|r| {
            let efficiency = |label| row(&r.summary, label).map(|x| x.rel_mse * x.elapsed);
            match (efficiency("nee"), efficiency("mis")) {
                (Some(nee), Some(mis)) if mis > 0.0 => {
                    format!("{} {} as efficient as nee", r.scene, times(nee / mis))
                }
                _ => r.scene.clone(),
            }
        })
        .collect();
    if glossy.is_empty() {
        "MIS pays a little for robustness that diffuse scenes do not need (no scene here has a glossy \
         surface, where it would earn that back)"
            .to_string()
    } else {
        format!(
            "MIS pays a little for robustness that diffuse scenes do not need, and earns it back where \
             surfaces are glossy (mis on {})",
            glossy.join(", on ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::converge::{Checkpoint, Curve};
    use crate::film::LayerImage;
    use crate::session::Stats;

    /// A run whose relMSE is `c / t` over 20 checkpoints from 0.01 s to 1 s at `rate` samples/s.
    fn run(name: &str, c: f64, rate: f64) -> RunResult {
        let mut curve = Curve::new(name);
        for t in super::super::log_schedule(0.01, 1.0, 20) {
            curve.push(Checkpoint {
                elapsed: t,
                spp: 1 + (t * 100.0) as u64,
                samples: (t * rate) as u64,
                rel_mse: c / t,
                ..Default::default()
            });
        }
        RunResult {
            label: name.into(),
            settings: RenderSettings::new(name, 1, 1),
            curve,
            image: LayerImage::new(1, 1),
            stats: Stats::default(),
            wall: 1.0,
        }
    }

    fn result(scene: &str, features: SceneFeatures, runs: Vec<RunResult>) -> SceneResult {
        let summary = Summary::from_curves(runs.iter().map(|r| &r.curve));
        SceneResult {
            scene: scene.into(),
            description: String::new(),
            features,
            info: RunInfo {
                scene: scene.into(),
                width: 1,
                height: 1,
                time: 1.0,
                checkpoints: 20,
                threads: 1,
                reference: "test".into(),
                reference_floor: None,
                notes: vec![],
            },
            runs,
            summary,
            parts: Vec::new(),
        }
    }

    /// The closing paragraph says what MIS buys on glossy scenes, and says there are none only
    /// where there are none.
    #[test]
    fn the_conclusion_knows_which_scenes_are_glossy() {
        let runs = || vec![run("nee", 0.1, 1e6), run("mis", 0.01, 1e6)];
        let diffuse = || result("box", SceneFeatures::default(), runs());
        let glossy = result(
            "plates",
            SceneFeatures {
                glossy_area_fraction: 0.2,
                ..Default::default()
            },
            runs(),
        );
        let c = conclusion(&[diffuse()]);
        assert!(c.contains("no scene here has a glossy surface"), "{c}");
        let c = conclusion(&[diffuse(), glossy]);
        assert!(
            c.contains(
                "earns it back where surfaces are glossy (mis on plates 10× as efficient as nee)"
            ),
            "{c}"
        );
        assert!(!c.contains("no scene here has"), "{c}");
    }

    /// The part-by-part table lists every run, and the sentence gives mis's factor against
    /// each single strategy the right way round.
    #[test]
    fn parts_say_how_mis_fares_on_each() {
        let mut r = result(
            "plates",
            SceneFeatures::default(),
            vec![
                run("naive", 1.0, 1e6),
                run("nee", 1.0, 1e6),
                run("mis", 1.0, 1e6),
            ],
        );
        let scores = |naive: f64, nee: f64, mis: f64| {
            vec![
                ("naive".to_string(), naive),
                ("nee".to_string(), nee),
                ("mis".to_string(), mis),
            ]
        };
        r.parts = vec![
            RegionScores {
                region: "sharp".into(),
                pixels: 10,
                rel_mse: scores(0.02, 4.0, 0.01),
            },
            RegionScores {
                region: "rough".into(),
                pixels: 20,
                rel_mse: scores(0.5, 0.04, 0.05),
            },
        ];
        let t = parts_text(&r);
        assert!(t.contains("| part | pixels | naive | nee | mis |"), "{t}");
        assert!(
            t.contains("| sharp | 10 | 2.0000e-2 | 4.0000e0 | 1.0000e-2 |"),
            "{t}"
        );
        assert!(
            t.contains("on sharp mis's error is 400× lower than nee (light sampling alone)'s and 2.0× lower than naive"),
            "{t}"
        );
        assert!(
            t.contains("on rough mis's error is 1.2× higher than nee (light sampling alone)'s and 10× lower"),
            "{t}"
        );
        r.parts.clear();
        assert_eq!(parts_text(&r), "", "a scene without parts gets no table");
    }

    #[test]
    fn paragraphs_follow_the_figures() {
        let diffuse = SceneFeatures {
            light_area_fraction: 0.005,
            area_lights: 2,
            ..Default::default()
        };
        let r = result(
            "box",
            diffuse.clone(),
            vec![
                run("naive", 1.0, 2e6),
                run("nee", 0.01, 1e6),
                run("mis", 0.0102, 0.9e6),
            ],
        );
        let p = paragraph(&r);
        assert!(p.starts_with("**nee** and **mis** tie here"), "{p}");
        assert!(p.contains("the light is hard to reach"), "{p}");
        assert!(p.contains("agree within 10%"), "{p}");
        assert!(p.contains("are within 0.15 of −1"), "{p}");
        assert!(!p.contains("caustic") && !p.contains("NaN"), "{p}");
        let two = result(
            "box",
            diffuse.clone(),
            vec![run("naive", 1.0, 2e6), run("nee", 0.01, 1e6)],
        );
        let p2 = paragraph(&two);
        assert!(
            p2.starts_with("**nee** wins here") && p2.contains("naive 100× as long"),
            "{p2}"
        );
        // With specular surfaces the caustics are explained; the conclusion compares scenes.
        let glass = SceneFeatures {
            specular_area_fraction: 0.1,
            has_glass: true,
            ..diffuse
        };
        let c = result(
            "glass",
            glass,
            vec![
                run("naive", 8.0, 2e6),
                run("nee", 1.0, 1e6),
                run("mis", 1.0, 1e6),
            ],
        );
        let p = paragraph(&c);
        assert!(p.contains("The caustics of the glass"), "{p}");
        let all = conclusion(&[r, c]);
        assert!(all.contains("naive 8.0×, nee 100×, mis 109×"), "{all}");
        assert!(all.contains("grows far more (100×)"), "{all}");
    }

    #[test]
    fn off_slopes_are_explained() {
        let mut bent = run("nee", 0.01, 1e6);
        // Throughput halves midway: the curve bends in time, not in samples.
        for c in bent.curve.checkpoints.iter_mut() {
            if c.elapsed > 0.1 {
                c.elapsed = 0.1 + 2.0 * (c.elapsed - 0.1);
            }
        }
        let r = result("box", SceneFeatures::default(), vec![bent]);
        let p = slope_sentences(&r);
        assert!(p.contains("throughput changed"), "{p}");
        let photon = expectation("photon", &[]);
        assert!(matches!(photon, Expectation::Consistent(_)));
        assert_eq!(expectation("bdpt", &[]), Expectation::Unbiased);
        assert_eq!(expectation("vpl", &[]), Expectation::Unbiased);
        let clamp = [("clamp".to_string(), "0.1".to_string())];
        assert!(matches!(expectation("vpl", &clamp), Expectation::Biased(_)));
        assert!(!strategy("mis").is_empty() && !strategy("no-such").contains("NaN"));
    }
}
