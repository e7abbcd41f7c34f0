//! The settings a user types: `--integrators` lists (`mis:heuristic=power,nee`), `--param
//! KEY=VALUE` pairs and the image size, through the checks the command line and the viewer
//! run before a render (`RenderSession::validate`, which builds the integrator from its
//! parameters).
#![no_main]
use bidirlab::session::{RenderSession, RenderSettings};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let mut lines = text.lines();
    // The first line as a `--integrators` list, as `converge` parses it.
    if let Some(list) = lines.next() {
        let _ = bidirlab::converge::parse_integrator_list(list);
    }
    // The second: an integrator name, then a size; the rest `--param` pairs, split as the
    // command line splits them.
    let name = lines.next().unwrap_or("mis").trim();
    let size = |s: Option<&str>| s.and_then(|s| s.trim().parse().ok()).unwrap_or(64);
    let (width, height) = (size(lines.next()), size(lines.next()));
    let mut settings = RenderSettings::new(name, width, height);
    for line in lines {
        if let Some((k, v)) = line.split_once('=') {
            settings = settings.with_param(k.trim(), v.trim());
        }
    }
    let _ = RenderSession::validate(&settings);
});
