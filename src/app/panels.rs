//! The panels: functions of the plain [`ViewerState`] (and a read-only [`Info`] about what is
//! rendering). They edit the state and queue [`Action`]s; they never touch a session. The
//! parameter widgets come from the integrators' one-place declaration, so an integrator added
//! later appears here with no change.

use super::dialog::Purpose;
use super::feed::Frame;
use super::record::RunLog;
use super::state::{
    Action, CameraMode, CompareView, IntegratorChoice, Limit, MessageKind, ViewerState,
};
use crate::integrators::{self, params::Heuristic, params::ParamKind, params::ParamSpec};
use crate::session::Stats;
use eframe::egui;

/// What the panels show but do not edit.
pub struct Info<'a> {
    pub scene: &'a str,
    pub layers: &'a [String],
    pub stats: &'a Stats,
    pub stats_b: Option<&'a Stats>,
    pub main_run: u64,
    pub b_run: Option<u64>,
    pub moving: bool,
    pub frame: Option<&'a Frame>,
    pub scene_size: (u32, u32),
    /// The scene's bounding-sphere radius: lengths such as a merge radius are shown against it.
    pub scene_radius: f32,
    pub loading: bool,
    pub frame_ms: f32,
    /// A file dialog is open (on its own thread; the window goes on meanwhile).
    pub dialog_open: bool,
}

/// Groups of `group/strategy` layers, in order of first appearance.
pub fn layer_groups(layers: &[String]) -> Vec<String> {
    let mut groups: Vec<String> = Vec::new();
    for l in layers {
        if let Some((g, _)) = l.split_once('/') {
            if !groups.iter().any(|x| x == g) {
                groups.push(g.to_string());
            }
        }
    }
    groups
}

fn section(ui: &mut egui::Ui, title: &str, open: &mut bool, body: impl FnOnce(&mut egui::Ui)) {
    let r = egui::CollapsingHeader::new(title)
        .open(Some(*open))
        .show(ui, body);
    if r.header_response.clicked() {
        *open = !*open;
    }
}

pub fn top_bar(ui: &mut egui::Ui, state: &mut ViewerState, info: &Info) {
    ui.horizontal(|ui| {
        let builtin = crate::scene::builtin::names();
        let mut pick = state.persisted.scene.clone();
        egui::ComboBox::from_label("scene")
            .selected_text(info.scene)
            .show_ui(ui, |ui| {
                for n in &builtin {
                    ui.selectable_value(&mut pick, n.to_string(), *n)
                        .on_hover_text(crate::scene::builtin::description(n));
                }
            });
        if pick != state.persisted.scene {
            state.actions.push(Action::OpenScene(pick));
        }
        let field = ui.add(
            egui::TextEdit::singleline(&mut state.scene_field)
                .hint_text("scene file (.gltf/.glb) or drop one here")
                .desired_width(260.0),
        );
        let enter = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if ui.button("Open").clicked() || enter {
            state
                .actions
                .push(Action::OpenScene(state.scene_field.trim().to_string()));
        }
        if ui
            .button("Browse…")
            .on_hover_text("choose a scene file in the desktop's file dialog")
            .clicked()
        {
            state.actions.push(Action::Browse(Purpose::OpenScene));
        }
        if info.dialog_open {
            ui.weak("file dialog open…");
        }
        if info.loading {
            ui.spinner();
            ui.label("loading…");
        }
        ui.separator();
        let label = if state.paused { "Resume" } else { "Pause" };
        if ui.button(label).on_hover_text("Space").clicked() {
            state.actions.push(Action::TogglePause);
        }
        ui.checkbox(&mut state.persisted.panels.side_panel, "panels");
        ui.label(format!("{:.1} ms/frame", info.frame_ms));
    });
}

/// Statistics, always visible; then the pixel under the cursor; then the last message.
pub fn status_bar(ui: &mut egui::Ui, state: &ViewerState, info: &Info) {
    ui.horizontal_wrapped(|ui| {
        ui.monospace(stats_line("", info.stats, info.moving, state.paused));
        if let Some(b) = info.stats_b {
            ui.separator();
            ui.monospace(stats_line("B ", b, info.moving, state.paused));
        }
    });
    ui.horizontal(|ui| {
        match &state.probe {
            Some(p) => {
                ui.monospace(format!(
                    "pixel ({}, {}) {}: {:.4} {:.4} {:.4} at {} spp{}",
                    p.x,
                    p.y,
                    p.layer,
                    p.rgb[0],
                    p.rgb[1],
                    p.rgb[2],
                    p.spp,
                    if p.preview { " (preview)" } else { "" }
                ));
            }
            None => {
                ui.weak("hover the image to inspect a pixel");
            }
        }
        if let Some(m) = &state.message {
            ui.separator();
            let colour = match m.kind {
                MessageKind::Error => egui::Color32::from_rgb(255, 110, 100),
                MessageKind::Info => egui::Color32::from_rgb(140, 220, 140),
            };
            ui.colored_label(colour, &m.text);
        }
    });
}

pub fn stats_line(prefix: &str, s: &Stats, moving: bool, paused: bool) -> String {
    let state = if moving {
        "preview"
    } else if s.finished {
        "finished"
    } else if paused || s.paused {
        "paused"
    } else {
        "rendering"
    };
    let light_paths = if s.light_paths > 0 {
        format!(
            " | {:.2} M light paths/s",
            s.light_paths_per_second() * 1e-6
        )
    } else {
        String::new()
    };
    format!(
        "{prefix}{} | {} spp | {:.1} s | {:.2} M samples/s{light_paths} | {:.2} M rays/s | {} dropped | {state}",
        s.integrator,
        s.spp,
        s.elapsed,
        s.samples_per_second() * 1e-6,
        s.rays_per_second() * 1e-6,
        s.dropped
    )
}

pub fn side_panel(ui: &mut egui::Ui, state: &mut ViewerState, info: &Info) {
    let mut open = state.persisted.panels.clone();
    egui::ScrollArea::vertical().show(ui, |ui| {
        section(ui, "Render", &mut open.render, |ui| {
            render_section(ui, state, info)
        });
        section(ui, "Display", &mut open.display, |ui| {
            display_section(ui, state)
        });
        section(ui, "Camera", &mut open.camera, |ui| {
            camera_section(ui, state)
        });
        section(ui, "Layers", &mut open.layers, |ui| {
            layers_section(ui, state, info)
        });
        section(ui, "Compare", &mut open.compare, |ui| {
            compare_section(ui, state, info)
        });
        section(ui, "Reference", &mut open.reference, |ui| {
            reference_section(ui, state, info)
        });
        section(ui, "Export", &mut open.export, |ui| {
            export_section(ui, state)
        });
    });
    open.side_panel = state.persisted.panels.side_panel;
    state.persisted.panels = open;
}

/// An integrator combo box and its parameters, generated from the declaration.
fn integrator_editor(
    ui: &mut egui::Ui,
    label: &str,
    choice: &mut IntegratorChoice,
    scene_radius: f32,
) {
    let mut name = choice.name.clone();
    egui::ComboBox::from_label(label)
        .selected_text(&name)
        .show_ui(ui, |ui| {
            for i in integrators::registry() {
                ui.selectable_value(&mut name, i.name.to_string(), i.name)
                    .on_hover_text(i.summary);
            }
        });
    if name != choice.name {
        choice.name = name;
    }
    if let Ok(info) = integrators::find(&choice.name) {
        ui.weak(info.summary);
    }
    let id = ui.scope_id().with(label);
    for spec in choice.specs() {
        let old = choice.value(&spec);
        let new = ui
            .push_id(id.with(spec.name), |ui| param_widget(ui, &spec, &old))
            .inner;
        if matches!(spec.name, "radius" | "caustic_map") {
            // A world-space radius means little without the scene's scale beside it.
            let r: f32 = new.parse().unwrap_or(0.0);
            ui.weak(if r > 0.0 {
                format!(
                    "= {:.2e} × the scene's radius ({scene_radius:.3})",
                    r / scene_radius
                )
            } else if spec.name == "radius" {
                format!(
                    "0: 0.003 × the scene's radius = {:.4}",
                    0.003 * scene_radius
                )
            } else {
                "0: off".to_string()
            });
        }
        if new != old && spec.validate(&new).is_ok() {
            choice.set(spec.name, new);
        }
    }
    if ui
        .button("defaults")
        .on_hover_text("every parameter back to its default")
        .clicked()
    {
        choice.reset();
    }
}

/// One parameter's widget; returns the (possibly) new value as text.
fn param_widget(ui: &mut egui::Ui, spec: &ParamSpec, value: &str) -> String {
    let help = format!(
        "{} ({}; default {})",
        spec.help,
        spec.describe_kind(),
        spec.default
    );
    match &spec.kind {
        ParamKind::Int { min, max } => {
            let mut v: i64 = value.parse().unwrap_or(*min);
            // Wide ranges (1..100000) need a log slider to reach small values.
            let log = *min >= 0 && *max - *min > 1000;
            ui.add(
                egui::Slider::new(&mut v, *min..=*max)
                    .text(spec.name)
                    .logarithmic(log),
            )
            .on_hover_text(help);
            v.to_string()
        }
        ParamKind::Float { min, max } => {
            let mut v: f64 = value.parse().unwrap_or(*min);
            // Wide ranges (a radius in [0, 10⁶] m, a clamp in [0, 10⁹]) need a log slider to
            // reach the small values people use; from zero it starts at 10⁻⁶.
            let log = *max / min.max(1e-6) >= 100.0;
            ui.add(
                egui::Slider::new(&mut v, *min..=*max)
                    .text(spec.name)
                    .logarithmic(log)
                    .smallest_positive(1e-6),
            )
            .on_hover_text(help);
            // Round-trip exactly what the slider holds.
            format!("{v}")
        }
        ParamKind::Choice(options) => {
            let mut v = value.to_string();
            egui::ComboBox::from_label(spec.name)
                .selected_text(&v)
                .show_ui(ui, |ui| {
                    for o in options.iter() {
                        ui.selectable_value(&mut v, o.to_string(), *o);
                    }
                });
            v
        }
        ParamKind::Heuristic => {
            let h = Heuristic::parse(value).unwrap_or(Heuristic::Balance);
            let mut kind = match h {
                Heuristic::Balance => "balance",
                Heuristic::Power => "power",
                Heuristic::Fixed(_) => "fixed",
            };
            let mut w = match h {
                Heuristic::Fixed(w) => w,
                _ => 0.5,
            };
            egui::ComboBox::from_label(spec.name)
                .selected_text(kind)
                .show_ui(ui, |ui| {
                    for k in ["balance", "power", "fixed"] {
                        ui.selectable_value(&mut kind, k, k);
                    }
                })
                .response
                .on_hover_text(help);
            if kind == "fixed" {
                ui.add(
                    egui::Slider::new(&mut w, 0.0..=1.0).text(format!("{} BSDF weight", spec.name)),
                );
                format!("fixed:{}", (w * 1000.0).round() / 1000.0)
            } else {
                kind.to_string()
            }
        }
    }
}

fn render_section(ui: &mut egui::Ui, state: &mut ViewerState, info: &Info) {
    integrator_editor(
        ui,
        "integrator",
        &mut state.persisted.integrator,
        info.scene_radius,
    );
    ui.separator();
    let mut own = state.persisted.size.is_none();
    ui.checkbox(
        &mut own,
        format!("scene's size ({}×{})", info.scene_size.0, info.scene_size.1),
    );
    if own {
        state.persisted.size = None;
    } else {
        let (mut w, mut h) = state.persisted.size.unwrap_or(info.scene_size);
        ui.horizontal(|ui| {
            ui.label("size");
            ui.add(egui::DragValue::new(&mut w).range(1..=8192));
            ui.label("×");
            ui.add(egui::DragValue::new(&mut h).range(1..=8192));
        });
        state.persisted.size = Some((w, h));
    }
    ui.horizontal(|ui| {
        let l = &mut state.persisted.limit;
        ui.label("limit");
        if ui.radio(matches!(l, Limit::None), "none").clicked() {
            *l = Limit::None;
        }
        if ui.radio(matches!(l, Limit::Spp(_)), "spp").clicked() && !matches!(l, Limit::Spp(_)) {
            *l = Limit::Spp(64);
        }
        if ui.radio(matches!(l, Limit::Time(_)), "time").clicked() && !matches!(l, Limit::Time(_)) {
            *l = Limit::Time(10.0);
        }
        match l {
            Limit::Spp(n) => {
                ui.add(egui::DragValue::new(n).range(1..=1_000_000).suffix(" spp"));
            }
            Limit::Time(t) => {
                ui.add(
                    egui::DragValue::new(t)
                        .range(0.1..=86_400.0)
                        .speed(0.1)
                        .suffix(" s"),
                );
            }
            Limit::None => {}
        }
    });
    ui.weak("changing a limit starts the render again");
}

fn display_section(ui: &mut egui::Ui, state: &mut ViewerState) {
    let p = &mut state.persisted;
    ui.add(
        egui::Slider::new(&mut p.exposure, -10.0..=10.0)
            .step_by(0.1)
            .text("exposure"),
    )
    .on_hover_text("stops: the image is multiplied by 2^exposure");
    ui.checkbox(&mut p.srgb, "sRGB curve");
    ui.checkbox(&mut p.false_colour, "false colour")
        .on_hover_text(
        "log2 luminance from −10 (dark blue) to +2 stops (dark red) around white, Turbo colour map",
    );
    ui.horizontal(|ui| {
        if ui.button("fit").on_hover_text("F").clicked() {
            state.view.scale = None;
            state.view.pan = egui::Vec2::ZERO;
        }
        if ui
            .button("1:1")
            .on_hover_text("1: one image pixel per screen pixel")
            .clicked()
        {
            state.view.scale = Some(1.0 / ui.ctx().pixels_per_point());
            state.view.pan = egui::Vec2::ZERO;
        }
    });
}

fn camera_section(ui: &mut egui::Ui, state: &mut ViewerState) {
    let p = &mut state.persisted;
    ui.horizontal(|ui| {
        ui.radio_value(&mut p.camera_mode, CameraMode::Orbit, "orbit");
        ui.radio_value(&mut p.camera_mode, CameraMode::Fly, "fly");
    });
    let mut fov = state.camera.yfov.to_degrees();
    if ui
        .add(egui::Slider::new(&mut fov, 5.0..=120.0).text("field of view °"))
        .changed()
    {
        state.camera.set_yfov(fov.to_radians());
    }
    ui.add(
        egui::Slider::new(&mut p.fly_speed, 0.05..=5.0)
            .logarithmic(true)
            .text("fly speed"),
    )
    .on_hover_text("scene radii per second (Shift: ×4)");
    if ui.button("reset camera").on_hover_text("R").clicked() {
        state.actions.push(Action::ResetCamera);
    }
    let c = state.camera.position;
    ui.weak(format!(
        "at ({:.2}, {:.2}, {:.2}){}",
        c.x,
        c.y,
        c.z,
        if state.camera.is_moved() {
            ""
        } else {
            ": the scene's camera"
        }
    ));
    ui.weak("left drag: orbit (or look, in fly mode) · right drag: look · middle drag: pan image · wheel: zoom image · Shift+wheel: dolly · WASD, Q/E: fly");
}

fn layers_section(ui: &mut egui::Ui, state: &mut ViewerState, info: &Info) {
    let p = &mut state.persisted;
    let current = if info.layers.contains(&p.layer) {
        p.layer.clone()
    } else {
        "image".into()
    };
    let mut pick = current.clone();
    egui::ComboBox::from_label("layer")
        .selected_text(&pick)
        .show_ui(ui, |ui| {
            for l in info.layers {
                ui.selectable_value(&mut pick, l.clone(), l);
            }
        });
    if pick != current {
        p.layer = pick;
        p.grid = false;
    }
    let groups = layer_groups(info.layers);
    if groups.is_empty() {
        ui.weak("this integrator has no per-strategy layers");
        p.grid = false;
        return;
    }
    ui.checkbox(&mut p.grid, "grid of a group")
        .on_hover_text("every strategy of one group at once, each tile labelled (G)");
    if p.grid {
        if !groups.contains(&p.grid_group) {
            p.grid_group = groups[0].clone();
        }
        egui::ComboBox::from_label("group")
            .selected_text(&p.grid_group)
            .show_ui(ui, |ui| {
                for g in &groups {
                    ui.selectable_value(&mut p.grid_group, g.clone(), g);
                }
            });
    }
}

fn compare_section(ui: &mut egui::Ui, state: &mut ViewerState, info: &Info) {
    ui.checkbox(&mut state.compare, "compare A with B")
        .on_hover_text(
            "B renders the same scene and view; A and B take turns so each gets equal time",
        );
    if !state.compare {
        return;
    }
    ui.label("B:");
    integrator_editor(
        ui,
        "B integrator",
        &mut state.persisted.compare_b,
        info.scene_radius,
    );
    ui.horizontal(|ui| {
        ui.radio_value(
            &mut state.persisted.compare_view,
            CompareView::Split,
            "split",
        );
        ui.radio_value(
            &mut state.persisted.compare_view,
            CompareView::Difference,
            "difference A − B",
        );
    });
    if state.persisted.compare_view == CompareView::Split {
        ui.add(egui::Slider::new(&mut state.divider, 0.0..=1.0).text("divider"));
    }
    side_errors(ui, "A", &state.runs, info.main_run, Some(info.stats));
    if let Some(b) = info.b_run {
        side_errors(ui, "B", &state.runs, b, info.stats_b);
    }
}

fn side_errors(ui: &mut egui::Ui, side: &str, runs: &RunLog, run: u64, stats: Option<&Stats>) {
    let Some(s) = stats else { return };
    let err = match runs.latest(run) {
        Some(c) => format!(
            "relMSE {:.3e} · RMSE {:.3e} · MAPE {:.2}%",
            c.rel_mse, c.rmse, c.mape
        ),
        None => "no error yet (pin a reference)".into(),
    };
    ui.monospace(format!(
        "{side}: {} · {} spp · {:.1} s · {err}",
        s.integrator, s.spp, s.elapsed
    ));
}

fn reference_section(ui: &mut egui::Ui, state: &mut ViewerState, info: &Info) {
    ui.horizontal(|ui| {
        if ui
            .button("pin current render")
            .on_hover_text("use the image as it is now as the reference")
            .clicked()
        {
            state.actions.push(Action::PinReference);
        }
        if state.reference.is_some() && ui.button("clear").clicked() {
            state.actions.push(Action::ClearReference);
        }
    });
    ui.horizontal(|ui| {
        ui.add(
            egui::TextEdit::singleline(&mut state.reference_field)
                .hint_text("reference .exr")
                .desired_width(180.0),
        );
        if ui.button("load EXR").clicked() {
            state.actions.push(Action::LoadReference(
                state.reference_field.trim().to_string(),
            ));
        }
    });
    match &state.reference {
        None => {
            ui.weak("no reference: pin a converged render or load an EXR");
            return;
        }
        Some(r) => {
            ui.label(format!(
                "reference: {} ({}×{})",
                r.label, r.image.width, r.image.height
            ));
        }
    }
    if let Some(c) = state.runs.latest(info.main_run) {
        egui::Grid::new("metrics").striped(true).show(ui, |ui| {
            ui.label("RMSE");
            ui.monospace(format!("{:.4e}", c.rmse));
            ui.end_row();
            ui.label("relMSE");
            ui.monospace(format!("{:.4e}", c.rel_mse));
            ui.end_row();
            ui.label("MAPE");
            ui.monospace(format!("{:.3}%", c.mape));
            ui.end_row();
        });
    }
    relmse_plot(ui, &state.runs);
    if ui.button("clear runs").clicked() {
        state.actions.push(Action::ClearRuns);
    }
}

/// relMSE against render time, log-log, one line per run.
fn relmse_plot(ui: &mut egui::Ui, runs: &RunLog) {
    use egui_plot::{Legend, Line, Plot, PlotPoints};
    let fmt = |m: egui_plot::GridMark, _: &std::ops::RangeInclusive<f64>| {
        format!("1e{}", m.value.round())
    };
    Plot::new("relmse")
        .height(180.0)
        .legend(Legend::default())
        .x_axis_label("log10 seconds")
        .y_axis_label("log10 relMSE")
        .x_axis_formatter(fmt)
        .y_axis_formatter(fmt)
        .show(ui, |plot| {
            for r in &runs.runs {
                let pts: PlotPoints = r
                    .curve
                    .points()
                    .map(|(t, e)| [t.log10(), e.log10()])
                    .collect();
                // The same least-squares slope `bidirlab converge` reports.
                let slope = r
                    .curve
                    .fit()
                    .map(|f| format!("  slope {:.2}", f.slope))
                    .unwrap_or_default();
                plot.line(Line::new(
                    format!("{} #{}{slope}", r.curve.label, r.id),
                    pts,
                ));
            }
        });
}

fn export_section(ui: &mut egui::Ui, state: &mut ViewerState) {
    ui.horizontal(|ui| {
        ui.label("folder");
        // Narrow enough that the row with Choose… fits the side panel's default width (a wider row
        // would widen the panel and move the image when this section opens).
        ui.add(egui::TextEdit::singleline(&mut state.persisted.export_dir).desired_width(170.0));
        if ui
            .button("Choose…")
            .on_hover_text("choose the folder in the desktop's file dialog")
            .clicked()
        {
            state.actions.push(Action::Browse(Purpose::ExportFolder));
        }
    });
    ui.horizontal_wrapped(|ui| {
        if ui
            .button("screenshot PNG")
            .on_hover_text("the image exactly as shown: exposure, curve, false colour, split")
            .clicked()
        {
            state.actions.push(Action::ExportScreenshot);
        }
        if ui
            .button("linear EXR")
            .on_hover_text("the current layer, linear radiance")
            .clicked()
        {
            state.actions.push(Action::ExportExr);
        }
        if ui
            .add_enabled(state.compare, egui::Button::new("side-by-side pair"))
            .on_hover_text("A and B: a PNG of both and each one's EXR")
            .clicked()
        {
            state.actions.push(Action::ExportPair);
        }
    });
    ui.weak("file names say scene, integrator and spp; files are written whole or not at all");
}
