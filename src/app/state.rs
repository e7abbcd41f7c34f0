//! The viewer's plain state: everything the panels show and edit, and nothing else. The UI is
//! a function of this struct; the app turns it into render settings ([`ViewerState::desired`])
//! and restarts a session only when those differ from what is rendering, so clicks that do not
//! change the picture never restart it.

use super::camera_control::CameraControl;
use super::record::RunLog;
use crate::film::LayerImage;
use crate::integrators::{self, params::ParamSpec};
use crate::session::RenderSettings;
use eframe::egui;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CameraMode {
    /// Left drag turns the camera around a pivot in front of it.
    Orbit,
    /// Left drag turns the camera where it stands.
    Fly,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Limit {
    None,
    Spp(u64),
    /// Seconds of rendering.
    Time(f64),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CompareView {
    /// A left of the divider, B right of it.
    Split,
    /// A − B, signed: red where A is brighter, blue where B is.
    Difference,
}

/// Which sections of the side panel are open.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PanelsOpen {
    pub render: bool,
    pub display: bool,
    pub camera: bool,
    pub layers: bool,
    pub compare: bool,
    pub reference: bool,
    pub export: bool,
    pub side_panel: bool,
}

impl Default for PanelsOpen {
    fn default() -> Self {
        PanelsOpen {
            render: true,
            display: true,
            camera: false,
            layers: false,
            compare: false,
            reference: false,
            export: false,
            side_panel: true,
        }
    }
}

/// One integrator choice with its parameter values (every declared parameter has one).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IntegratorChoice {
    pub name: String,
    /// Values per integrator, kept when switching away so that coming back restores them.
    pub values: BTreeMap<String, BTreeMap<String, String>>,
}

impl IntegratorChoice {
    pub fn new(name: &str) -> Self {
        IntegratorChoice {
            name: name.to_string(),
            values: BTreeMap::new(),
        }
    }

    pub fn specs(&self) -> Vec<ParamSpec> {
        integrators::find(&self.name)
            .map(|i| (i.params)())
            .unwrap_or_default()
    }

    /// The current value of parameter `spec` (its default until changed).
    pub fn value(&self, spec: &ParamSpec) -> String {
        self.values
            .get(&self.name)
            .and_then(|v| v.get(spec.name))
            .cloned()
            .unwrap_or_else(|| spec.default.to_string())
    }

    pub fn set(&mut self, key: &str, value: String) {
        self.values
            .entry(self.name.clone())
            .or_default()
            .insert(key.to_string(), value);
    }

    pub fn reset(&mut self) {
        self.values.remove(&self.name);
    }

    /// The values that differ from the defaults, in declaration order, as the session takes
    /// them (so the settings read like the command line's `--param` list). Stale values that
    /// no longer validate (e.g. from an older settings file) are left out.
    pub fn params(&self) -> Vec<(String, String)> {
        self.specs()
            .iter()
            .filter_map(|s| {
                let v = self.value(s);
                (v != s.default && s.validate(&v).is_ok()).then(|| (s.name.to_string(), v))
            })
            .collect()
    }

    /// "mis" or "mis max_depth=8 heuristic=power": a label for plots and file names.
    pub fn label(&self) -> String {
        let mut s = self.name.clone();
        for (k, v) in self.params() {
            s.push_str(&format!(" {k}={v}"));
        }
        s
    }
}

/// What survives between runs (eframe's storage in the config folder).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Persisted {
    /// A built-in scene name or a file path.
    pub scene: String,
    pub integrator: IntegratorChoice,
    /// Framebuffer size; `None` is the scene's own.
    pub size: Option<(u32, u32)>,
    pub limit: Limit,
    pub exposure: f32,
    pub srgb: bool,
    pub false_colour: bool,
    /// The layer shown, by name (kept when it exists in the next integrator too).
    pub layer: String,
    /// Show every layer of `grid_group` as labelled tiles.
    pub grid: bool,
    pub grid_group: String,
    pub camera_mode: CameraMode,
    /// Fly speed in scene radii per second.
    pub fly_speed: f32,
    pub compare_b: IntegratorChoice,
    pub compare_view: CompareView,
    pub export_dir: String,
    pub panels: PanelsOpen,
}

impl Default for Persisted {
    fn default() -> Self {
        Persisted {
            scene: crate::scene::builtin::DEFAULT_SCENE.to_string(),
            integrator: IntegratorChoice::new("mis"),
            size: None,
            limit: Limit::None,
            exposure: 0.0,
            srgb: true,
            false_colour: false,
            layer: "image".into(),
            grid: false,
            grid_group: String::new(),
            camera_mode: CameraMode::Orbit,
            fly_speed: 0.5,
            compare_b: IntegratorChoice::new("nee"),
            compare_view: CompareView::Split,
            export_dir: std::env::current_dir()
                .map(|d| d.display().to_string())
                .unwrap_or_else(|_| ".".into()),
            panels: PanelsOpen::default(),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum MessageKind {
    Info,
    Error,
}

#[derive(Clone, Debug)]
pub struct Message {
    pub kind: MessageKind,
    pub text: String,
    pub at: Instant,
}

/// A pinned reference image and the view it belongs to.
#[derive(Clone)]
pub struct Reference {
    pub image: Arc<LayerImage>,
    /// Where it came from: "mis at 4096 spp" or a file name.
    pub label: String,
    /// The camera it was rendered with (`None`: the scene's).
    pub camera: Option<crate::camera::Camera>,
}

/// Image zoom and pan: `scale` screen points per image pixel (`None` fits the view), and the
/// image centre's offset from the view centre in points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageView {
    pub scale: Option<f32>,
    pub pan: egui::Vec2,
}

impl Default for ImageView {
    fn default() -> Self {
        ImageView {
            scale: None,
            pan: egui::Vec2::ZERO,
        }
    }
}

/// The value under the cursor.
#[derive(Clone, Debug, PartialEq)]
pub struct PixelProbe {
    pub x: u32,
    pub y: u32,
    pub layer: String,
    pub rgb: [f32; 3],
    pub spp: u64,
    /// From the low-resolution preview, not yet the full render.
    pub preview: bool,
}

/// Commands the panels hand to the app: things that are not a settings change.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    OpenScene(String),
    /// Open the desktop's file dialog for this.
    Browse(super::dialog::Purpose),
    ResetCamera,
    TogglePause,
    PinReference,
    LoadReference(String),
    ClearReference,
    ExportScreenshot,
    ExportExr,
    ExportPair,
    ClearRuns,
}

pub struct ViewerState {
    pub persisted: Persisted,
    pub camera: CameraControl,
    pub view: ImageView,
    /// Side-by-side comparison of `persisted.compare_b` against the main integrator.
    pub compare: bool,
    /// Divider position as a fraction of the image width.
    pub divider: f32,
    pub paused: bool,
    pub reference: Option<Reference>,
    pub runs: RunLog,
    pub probe: Option<PixelProbe>,
    pub message: Option<Message>,
    /// Text fields: the scene path and reference EXR to open.
    pub scene_field: String,
    pub reference_field: String,
    pub actions: Vec<Action>,
    /// Where the image was drawn last frame (points), for tests and the benchmark.
    pub image_rect: egui::Rect,
    /// The area the image is shown in.
    pub view_area: egui::Rect,
}

impl ViewerState {
    pub fn new(persisted: Persisted, camera: CameraControl) -> Self {
        let scene_field = persisted.scene.clone();
        ViewerState {
            persisted,
            camera,
            view: ImageView::default(),
            compare: false,
            divider: 0.5,
            paused: false,
            reference: None,
            runs: RunLog::default(),
            probe: None,
            message: None,
            scene_field,
            reference_field: String::new(),
            actions: Vec::new(),
            image_rect: egui::Rect::NOTHING,
            view_area: egui::Rect::NOTHING,
        }
    }

    pub fn info(&mut self, text: impl Into<String>) {
        self.message = Some(Message {
            kind: MessageKind::Info,
            text: text.into(),
            at: Instant::now(),
        });
    }

    pub fn error(&mut self, text: impl Into<String>) {
        self.message = Some(Message {
            kind: MessageKind::Error,
            text: text.into(),
            at: Instant::now(),
        });
    }

    /// The framebuffer size: the chosen one, else the scene's.
    pub fn size(&self, scene_default: (u32, u32)) -> (u32, u32) {
        self.persisted.size.unwrap_or(scene_default)
    }

    /// The settings the main render should have now.
    pub fn desired(&self, scene_default: (u32, u32)) -> RenderSettings {
        self.settings_for(&self.persisted.integrator, scene_default)
    }

    /// The settings of comparison side B: the same view and limits, its own integrator.
    pub fn desired_b(&self, scene_default: (u32, u32)) -> RenderSettings {
        self.settings_for(&self.persisted.compare_b, scene_default)
    }

    fn settings_for(&self, choice: &IntegratorChoice, scene_default: (u32, u32)) -> RenderSettings {
        let (w, h) = self.size(scene_default);
        let mut s = RenderSettings::new(&choice.name, w, h);
        s.params = choice.params();
        s.camera = self.camera.camera();
        match self.persisted.limit {
            Limit::None => {}
            Limit::Spp(n) => s.spp_limit = Some(n.max(1)),
            Limit::Time(t) => s.time_limit = Some(t.max(0.01)),
        }
        s
    }
}
