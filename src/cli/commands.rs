use super::{Exposure, RenderArgs};
use bidirlab::image_io::{read_image, write_image};
use bidirlab::integrators;
use bidirlab::metrics::compare as compare_images;
use bidirlab::scene::{builtin, MaterialModel, Scene};
use bidirlab::session::{RenderSession, RenderSettings};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

/// Splits `KEY=VALUE` strings.
pub fn parse_params(raw: &[String]) -> Result<Vec<(String, String)>, String> {
    raw.iter()
        .map(|p| {
            p.split_once('=')
                .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
                .ok_or_else(|| format!("--param {p}: expected KEY=VALUE"))
        })
        .collect()
}

/// Settings from the shared render options, with the scene's defaults.
pub fn settings_from(args: &RenderArgs, scene: &Scene) -> Result<RenderSettings, String> {
    let mut s = args.image.settings(&args.integrator, scene);
    s.params = parse_params(&args.params)?;
    if let Some(d) = args.image.max_depth {
        s = s.with_param("max_depth", &d.to_string());
    }
    integrators::create(&s.integrator, &s.params)?;
    Ok(s)
}

pub fn render(
    scene_name: &str,
    args: &RenderArgs,
    spp: Option<u64>,
    time: Option<f64>,
    output: &Path,
    exposure: Exposure,
    quiet: bool,
) -> Result<(), String> {
    // Check the output's type before spending time on the render.
    match output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("exr") | Some("png") => {}
        _ => {
            return Err(format!(
                "{}: use .exr (linear) or .png (display)",
                output.display()
            ))
        }
    }
    let options = args.limits.options(args.camera.clone());
    let scene = Arc::new(builtin::open_with(scene_name, &options).map_err(|e| e.to_string())?);
    let mut settings = settings_from(args, &scene)?;
    if let Some(t) = time {
        if !(t > 0.0 && t.is_finite()) {
            return Err(format!("--time {t}: must be a positive number of seconds"));
        }
        settings.time_limit = Some(t);
    } else {
        settings.spp_limit = Some(spp.unwrap_or(64).max(1));
    }
    let mut session = RenderSession::new(scene, settings.clone())?;
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else if let Some(t) = settings.time_limit {
        indicatif::ProgressBar::new((t * 1000.0) as u64)
    } else {
        indicatif::ProgressBar::new(settings.spp_limit.unwrap_or(1))
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    while !session.is_finished() && session.is_running() {
        std::thread::sleep(Duration::from_millis(100));
        let st = session.stats();
        if settings.time_limit.is_some() {
            bar.set_position((st.elapsed * 1000.0) as u64);
        } else {
            bar.set_position(st.spp);
        }
        bar.set_message(format!(
            "{} spp, {:.2} M samples/s",
            st.spp,
            st.samples_per_second() * 1e-6
        ));
    }
    let waited = session.wait();
    bar.finish_and_clear();
    waited.map_err(|e| e.to_string())?;
    if !session.is_finished() {
        return Err(
            "the render stopped before its limit (a render thread failed; see above)".into(),
        );
    }
    let st = session.stats();
    let image = session.snapshot(0);
    let stops = match exposure {
        Exposure::Stops(s) => s,
        Exposure::Auto => {
            let s = bidirlab::image_io::auto_exposure(&image);
            println!("auto exposure: {s:+.2} stops (log-average luminance at mid grey)");
            s
        }
    };
    write_image(output, &image, stops).map_err(|e| e.to_string())?;
    let light_paths = if st.light_paths > 0 {
        format!(
            ", {:.3} M light paths/s",
            st.light_paths_per_second() * 1e-6
        )
    } else {
        String::new()
    };
    let memory = peak_memory_mib()
        .map(|m| format!(", peak memory {m:.0} MiB"))
        .unwrap_or_default();
    println!(
        "{}: {} spp in {:.2} s, {:.3} M samples/s{light_paths}, {:.2} M rays/s, {} dropped samples{memory} -> {}",
        st.integrator,
        st.spp,
        st.elapsed,
        st.samples_per_second() * 1e-6,
        st.rays_per_second() * 1e-6,
        st.dropped,
        output.display()
    );
    Ok(())
}

/// The process's peak resident memory (Linux's VmHWM), for the closing line.
fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

pub fn compare(image: &Path, reference: &Path) -> Result<(), String> {
    let a = read_image(image).map_err(|e| e.to_string())?;
    let r = read_image(reference).map_err(|e| e.to_string())?;
    let m = compare_images(&a, &r).map_err(|e| format!("{}: {e}", image.display()))?;
    println!("RMSE   {:.6}", m.rmse);
    println!("relMSE {:.6}", m.rel_mse);
    println!("MAPE   {:.3}%", m.mape);
    Ok(())
}

pub fn info(
    scene: Option<&str>,
    list_integrators: bool,
    limits: &super::LimitArgs,
) -> Result<(), String> {
    if list_integrators || scene.is_none() {
        println!("integrators:");
        for i in integrators::registry() {
            println!("  {:<8} {}", i.name, i.summary);
            for p in (i.params)() {
                println!(
                    "    {:<10} {:<28} default {:<8} {}",
                    p.name,
                    p.describe_kind(),
                    p.default,
                    p.help
                );
            }
        }
        println!("built-in scenes:");
        for s in builtin::BUILTIN_SCENES {
            println!("  {:<14} {}", s.name, s.description);
        }
        if scene.is_none() {
            return Ok(());
        }
    }
    let Some(name) = scene else { return Ok(()) };
    let scene = builtin::open_with(name, &limits.options(None)).map_err(|e| e.to_string())?;
    print!("{}", describe_scene(&scene));
    Ok(())
}

/// What `info` prints about a loaded scene.
pub fn describe_scene(scene: &Scene) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "scene: {}", scene.name);
    if let Some(p) = &scene.purpose {
        let _ = writeln!(s, "purpose: {p}");
    }
    let _ = writeln!(
        s,
        "triangles: {} ({} in the BVH)",
        scene.triangles.len(),
        scene.accel.triangle_count()
    );
    let mut by_model: BTreeMap<MaterialModel, Vec<&str>> = BTreeMap::new();
    for m in &scene.materials {
        if m.name == "glTF default"
            && !scene
                .triangles
                .iter()
                .any(|t| scene.materials[t.material as usize].name == "glTF default")
        {
            continue;
        }
        by_model.entry(m.model()).or_default().push(&m.name);
    }
    let _ = writeln!(s, "materials:");
    for (model, names) in by_model {
        let _ = writeln!(
            s,
            "  {:<22} {} ({})",
            model.name(),
            names.len(),
            names.join(", ")
        );
    }
    let area: Vec<_> = scene.lights.iter().filter(|l| !l.is_delta()).collect();
    let (_, radius) = scene.bounding_sphere();
    let emissive_power: f32 = scene
        .lights
        .iter()
        .filter(|l| !l.is_delta())
        .map(|l| match l {
            bidirlab::light::Light::Area { triangle, .. } => l.power(
                radius,
                scene.materials[scene.triangles[*triangle as usize].material as usize].emission,
            ),
            _ => 0.0,
        })
        .sum();
    if area.is_empty() {
        let _ = writeln!(s, "emissive triangles: none");
    } else {
        let _ = writeln!(
            s,
            "emissive triangles: {} (total power {:.4} W, luminance-weighted)",
            area.len(),
            emissive_power
        );
    }
    let punctual: Vec<String> = scene
        .lights
        .iter()
        .filter_map(|l| match l {
            bidirlab::light::Light::Point {
                position,
                intensity,
            } => Some(format!("point at {position} intensity {intensity} W/sr")),
            bidirlab::light::Light::Spot {
                position,
                intensity,
                cos_inner,
                cos_outer,
                ..
            } => Some(format!(
                "spot at {position} intensity {intensity} W/sr, cone {:.1}°–{:.1}°",
                cos_inner.acos().to_degrees(),
                cos_outer.acos().to_degrees()
            )),
            bidirlab::light::Light::Directional {
                direction,
                irradiance,
            } => Some(format!(
                "directional towards {direction} irradiance {irradiance} W/m²"
            )),
            _ => None,
        })
        .collect();
    let _ = writeln!(s, "punctual lights: {}", punctual.len());
    for p in punctual {
        let _ = writeln!(s, "  {p}");
    }
    let c = &scene.camera;
    let _ = writeln!(
        s,
        "camera: at {} looking {} yfov {:.2}° ",
        c.position,
        c.forward,
        c.yfov.to_degrees()
    );
    let (w, h) = scene.default_resolution();
    let _ = writeln!(
        s,
        "resolution: {w}×{h}{}",
        if scene.resolution.is_some() {
            " (from the file)"
        } else {
            " (default)"
        }
    );
    for n in &scene.notes {
        let _ = writeln!(s, "note: {n}");
    }
    if scene.ignored.is_empty() {
        let _ = writeln!(s, "ignored: nothing");
    } else {
        let _ = writeln!(s, "ignored:");
        for i in &scene.ignored {
            let _ = writeln!(s, "  {i}");
        }
    }
    s
}
