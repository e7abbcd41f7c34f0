//! The interactive viewer (feature `viewer`): an eframe window over the render session.
//!
//! It is a thin layer: [`state::ViewerState`] is what the panels show and edit;
//! [`sessions::Renderer`] turns the settings that state asks for into session restarts, pauses
//! and the preview; [`feed::Feed`] copies film snapshots into display images off the UI thread;
//! [`display`] tonemaps them on the GPU. Nothing here renders a ray.

pub mod bench;
pub mod camera_control;
pub mod dialog;
pub mod display;
pub mod export;
pub mod feed;
pub mod image_view;
pub mod panels;
pub mod record;
pub mod sessions;
pub mod state;

/// The window toolkit, re-exported so tests and tools use the very same egui.
pub use eframe;

use crate::scene::{builtin, Scene, SceneError};
use camera_control::CameraControl;
use eframe::egui;
use feed::{Feed, Frame, Job, Layers, Source};
use sessions::Renderer;
use state::{Action, Persisted, Reference, ViewerState};
use std::io::Write;
use std::path::PathBuf;
use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the viewer is started (from `bidirlab view`).
#[derive(Clone, Debug, Default)]
pub struct ViewerOptions {
    /// Scene to open; `None` reopens the last one (or the default).
    pub scene: Option<String>,
    pub integrator: Option<String>,
    pub size: Option<(u32, u32)>,
    /// Start showing this layer group as a grid (e.g. `weighted`).
    pub grid: Option<String>,
    /// Print a statistics line to stdout every second (for scripts and the window test).
    pub print_stats: bool,
    /// Close the window after this many seconds.
    pub exit_after: Option<f64>,
    /// Run the display benchmark, write its figures here (JSON) and close.
    pub bench: Option<PathBuf>,
    /// Window size in points.
    pub window: Option<(f32, f32)>,
    /// Start from default settings and do not save them.
    pub fresh: bool,
    /// Where settings are kept (default: the platform's config folder).
    pub settings_dir: Option<PathBuf>,
}

/// Opens the window; returns when it closes.
pub fn run(opts: ViewerOptions) -> Result<(), String> {
    let (w, h) = opts.window.unwrap_or((1280.0, 800.0));
    let mut native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("bidirlab")
            .with_inner_size([w, h])
            .with_drag_and_drop(true),
        persist_window: !opts.fresh && opts.window.is_none(),
        persistence_path: opts.settings_dir.as_ref().map(|d| d.join("viewer.ron")),
        ..Default::default()
    };
    if opts.bench.is_some() {
        // Measure what the display path can do, not the monitor's refresh rate.
        native.wgpu_options.surface.present_mode = eframe::wgpu::PresentMode::AutoNoVsync;
    }
    eframe::run_native(
        "bidirlab",
        native,
        Box::new(move |cc| {
            let app = ViewerApp::new(cc, opts)
                .map_err(|e| -> Box<dyn std::error::Error + Send + Sync> { e.into() })?;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| format!("cannot open the viewer window: {e}"))
}

/// Frame-to-frame times of the last few seconds.
#[derive(Default)]
pub struct FrameClock {
    last: Option<Instant>,
    pub intervals: Vec<f32>,
    pub count: u64,
}

impl FrameClock {
    fn tick(&mut self, now: Instant) {
        if let Some(l) = self.last {
            if self.intervals.len() >= 120 {
                self.intervals.remove(0);
            }
            self.intervals
                .push(now.duration_since(l).as_secs_f32() * 1000.0);
        }
        self.last = Some(now);
        self.count += 1;
    }

    /// Median frame interval of the recent frames, in ms.
    pub fn median_ms(&self) -> f32 {
        let mut v = self.intervals.clone();
        v.sort_by(f32::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    }
}

pub struct ViewerApp {
    pub state: ViewerState,
    pub renderer: Renderer,
    feed: Feed,
    pub frame: Option<Arc<Frame>>,
    has_gpu: bool,
    loading: Option<(String, mpsc::Receiver<Result<Scene, SceneError>>)>,
    opts: ViewerOptions,
    started: Instant,
    last_print: Instant,
    pub clock: FrameClock,
    bench: Option<bench::Bench>,
    /// How long the last UI pass took on the UI thread (ms), for the benchmark.
    pub last_pass_ms: f64,
    /// The GPU display's work so far, as of the last frame painted (for tests).
    pub display_work: display::Work,
    /// The desktop's file dialogs (Open, the export folder).
    pub dialogs: dialog::Dialogs,
    ctx: egui::Context,
}

fn open_scene(name: &str) -> Result<Scene, String> {
    builtin::open(name).map_err(|e| e.to_string())
}

fn camera_for(scene: &Scene) -> CameraControl {
    let (c, r) = scene.bounding_sphere();
    CameraControl::new(scene.camera, c, r)
}

impl ViewerApp {
    pub fn new(cc: &eframe::CreationContext, opts: ViewerOptions) -> Result<Self, String> {
        let mut persisted: Persisted = match (opts.fresh, cc.storage) {
            (false, Some(s)) => eframe::get_value(s, eframe::APP_KEY).unwrap_or_default(),
            _ => Persisted::default(),
        };
        if let Some(s) = &opts.scene {
            persisted.scene = s.clone();
        }
        if let Some(g) = &opts.grid {
            persisted.grid = true;
            persisted.grid_group = g.clone();
        }
        if let Some(i) = &opts.integrator {
            crate::integrators::find(i)?;
            persisted.integrator = state::IntegratorChoice::new(i);
        }
        if opts.size.is_some() {
            persisted.size = opts.size;
        }
        // A scene that fails to open (a bad file, or a saved path gone since) leaves the
        // window up on the default scene, with the error shown in it.
        let mut startup_error = None;
        let scene = match open_scene(&persisted.scene) {
            Ok(s) => s,
            Err(e) => {
                startup_error = Some(e);
                persisted.scene = builtin::DEFAULT_SCENE.to_string();
                open_scene(builtin::DEFAULT_SCENE)?
            }
        };
        if crate::integrators::find(&persisted.integrator.name).is_err() {
            persisted.integrator = Persisted::default().integrator;
        }
        let mut state = ViewerState::new(persisted, camera_for(&scene));
        if let Some(e) = startup_error {
            state.error(e);
        }
        let scene = Arc::new(scene);
        let renderer = Renderer::new(scene.clone(), state.desired(scene.default_resolution()))?;
        let ctx = cc.egui_ctx.clone();
        // A new image needs one UI pass. egui answers `request_repaint` with two passes ("to
        // give some things time to settle"), and on a software rasteriser every pass is about
        // 40 ms of a core taken from the render; a request with a delay gets exactly one.
        let feed = Feed::start(Box::new(move || {
            ctx.request_repaint_after(Duration::from_millis(1))
        }))?;
        let has_gpu = match &cc.wgpu_render_state {
            Some(rs) => {
                display::DisplayGpu::install(rs);
                true
            }
            None => false,
        };
        let bench = opts
            .bench
            .clone()
            .map(|out| bench::Bench::new(out, cc.egui_ctx.clone()));
        cc.egui_ctx
            .send_viewport_cmd(egui::ViewportCommand::Title(format!(
                "bidirlab — {}",
                scene.name
            )));
        Ok(ViewerApp {
            state,
            renderer,
            feed,
            frame: None,
            has_gpu,
            loading: None,
            opts,
            started: Instant::now(),
            last_print: Instant::now(),
            clock: FrameClock::default(),
            bench,
            last_pass_ms: 0.0,
            display_work: display::Work::default(),
            dialogs: dialog::Dialogs::default(),
            ctx: cc.egui_ctx.clone(),
        })
    }

    fn scene_default(&self) -> (u32, u32) {
        self.renderer.scene().default_resolution()
    }

    fn layer_index(&self) -> usize {
        let names = self.renderer.main().layer_names();
        names
            .iter()
            .position(|l| *l == self.state.persisted.layer)
            .unwrap_or(0)
    }

    fn layers_job(&self) -> Layers {
        let names = self.renderer.main().layer_names();
        let p = &self.state.persisted;
        if p.grid && !self.state.compare {
            let prefix = format!("{}/", p.grid_group);
            let tiles: Vec<(usize, String)> = names
                .iter()
                .enumerate()
                .filter(|(_, n)| n.starts_with(&prefix))
                .map(|(i, n)| (i, n.clone()))
                .collect();
            if !tiles.is_empty() {
                return Layers::Grid(tiles);
            }
        }
        Layers::One(self.layer_index())
    }

    fn job(&self) -> Job {
        let r = &self.renderer;
        let moving = r.is_moving();
        let st = r.stats();
        let label = self.state.persisted.integrator.label();
        let main = (!moving).then(|| Source {
            film: r.main().film().clone(),
            run: r.main_run(),
            label: label.clone(),
            clock: (st.elapsed, st.spp),
        });
        let preview = r.preview().map(|(p, run)| Source {
            film: p.film().clone(),
            run,
            label: label.clone(),
            clock: (0.0, 0),
        });
        let b = match (r.b(), r.b_run(), r.stats_b()) {
            (Some(b), Some(run), Some(s)) if !moving && self.state.compare => Some(Source {
                film: b.film().clone(),
                run,
                label: format!("{} (B)", self.state.persisted.compare_b.label()),
                clock: (s.elapsed, s.spp),
            }),
            _ => None,
        };
        let size = self.state.size(self.scene_default());
        let rendering = !st.finished && !self.state.paused
            || r.stats_b()
                .is_some_and(|s| !s.finished && !self.state.paused);
        Job {
            main,
            preview,
            b,
            layers: self.layers_job(),
            active: rendering || moving || r.preview().is_some(),
            reference: self.state.reference.as_ref().map(|r| r.image.clone()),
            size,
        }
    }

    fn stem(&self, label: &str, spp: u64) -> String {
        export::stem(&self.state.persisted.scene, label, spp)
    }

    fn apply(&mut self, action: Action) {
        let export_dir = PathBuf::from(self.state.persisted.export_dir.trim());
        match action {
            Action::OpenScene(name) => {
                if name.is_empty() {
                    self.state.error(
                        "no scene given: type a path or drop a .gltf/.glb file on the window",
                    );
                    return;
                }
                let (tx, rx) = mpsc::channel();
                let n = name.clone();
                // Loading (parsing, building the BVH) can take a while: not on the UI thread.
                let spawned = std::thread::Builder::new()
                    .name("bidirlab-load".into())
                    .spawn(move || {
                        let _ = tx.send(builtin::open(&n));
                    });
                match spawned {
                    Ok(_) => self.loading = Some((name, rx)),
                    Err(e) => self.state.error(format!("cannot load {name}: {e}")),
                }
            }
            Action::Browse(purpose) => {
                let folder = match purpose {
                    dialog::Purpose::OpenScene => {
                        let typed = PathBuf::from(self.state.scene_field.trim());
                        typed
                            .parent()
                            .map(|p| p.to_path_buf())
                            .filter(|p| p.is_dir())
                    }
                    dialog::Purpose::ExportFolder => Some(export_dir.clone()),
                }
                .or_else(|| std::env::current_dir().ok());
                let ctx = self.ctx.clone();
                let asked = self
                    .dialogs
                    .ask(dialog::Request { purpose, folder }, move || {
                        ctx.request_repaint()
                    });
                if let Err(e) = asked {
                    self.state.error(e);
                }
            }
            Action::ResetCamera => self.state.camera.reset(),
            Action::TogglePause => {
                self.state.paused = !self.state.paused;
                self.renderer.set_paused(self.state.paused);
            }
            Action::PinReference => {
                let st = self.renderer.stats().clone();
                if st.spp == 0 || self.renderer.is_moving() {
                    self.state
                        .error("nothing to pin yet: wait for a pass of the full render");
                    return;
                }
                self.state.reference = Some(Reference {
                    image: Arc::new(self.renderer.main().snapshot(0)),
                    label: format!(
                        "{} at {} spp",
                        self.state.persisted.integrator.label(),
                        st.spp
                    ),
                    camera: self.renderer.main().settings().camera,
                });
                self.state.runs.clear();
                self.state
                    .info(format!("pinned the reference: {} spp", st.spp));
            }
            Action::LoadReference(path) => {
                match crate::image_io::read_image(std::path::Path::new(&path)) {
                    Ok(img) => {
                        let (w, h) = self.state.size(self.scene_default());
                        let note = if (img.width, img.height) != (w, h) {
                            format!(" — it is {}×{}, the render {w}×{h}: no error until the sizes match", img.width, img.height)
                        } else {
                            String::new()
                        };
                        self.state.reference = Some(Reference {
                            image: Arc::new(img),
                            label: path.clone(),
                            camera: None,
                        });
                        self.state.runs.clear();
                        self.state
                            .info(format!("loaded the reference {path}{note}"));
                    }
                    Err(e) => self.state.error(e.to_string()),
                }
            }
            Action::ClearReference => {
                self.state.reference = None;
                self.state.runs.clear();
            }
            Action::ClearRuns => self.state.runs.clear(),
            Action::ExportScreenshot => {
                let Some(f) = self.frame.clone() else {
                    self.state.error("nothing shown yet to save");
                    return;
                };
                let t = image_view::tonemap_of(&self.state, Some(&f));
                let layer = self.layer_suffix();
                let stem = format!(
                    "{}{layer}",
                    self.stem(&self.state.persisted.integrator.label(), f.spp)
                );
                let r = export::screenshot(&export_dir, &stem, &f, &t);
                self.report(r.map(|p| vec![p]));
            }
            Action::ExportExr => {
                let st = self.renderer.stats().clone();
                let image = self.renderer.main().snapshot(self.layer_index());
                let stem = format!(
                    "{}{}",
                    self.stem(&self.state.persisted.integrator.label(), st.spp),
                    self.layer_suffix()
                );
                let r = export::exr(&export_dir, &stem, &image);
                self.report(r.map(|p| vec![p]));
            }
            Action::ExportPair => {
                let layer = self.layer_index();
                let (Some(b_img), Some(sb)) = (
                    self.renderer.b().map(|b| b.snapshot(layer)),
                    self.renderer.stats_b().cloned(),
                ) else {
                    self.state.error("turn on the comparison first");
                    return;
                };
                let a_img = self.renderer.main().snapshot(layer);
                let sa = self.stem(
                    &self.state.persisted.integrator.label(),
                    self.renderer.stats().spp,
                );
                let sb = self.stem(&self.state.persisted.compare_b.label(), sb.spp);
                let t = image_view::tonemap_of(&self.state, self.frame.as_deref());
                let r = export::pair(&export_dir, (&sa, &sb), &a_img, &b_img, &t);
                self.report(r);
            }
        }
    }

    /// `_weighted-bsdf` for a layer other than the image, so names say what was saved.
    fn layer_suffix(&self) -> String {
        let l = &self.state.persisted.layer;
        if l == "image" || self.layer_index() == 0 {
            String::new()
        } else {
            format!("_{}", export::safe(&l.replace('/', "-")))
        }
    }

    fn report(&mut self, r: Result<Vec<PathBuf>, String>) {
        match r {
            Ok(paths) => {
                let list: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
                self.state.info(format!("saved {}", list.join(", ")));
            }
            Err(e) => self.state.error(e),
        }
    }

    /// The answer of a file dialog: a scene opens, a folder becomes the export folder; with
    /// no dialog to be had, the message says so and the typed paths remain.
    fn poll_dialog(&mut self) {
        let Some((purpose, outcome)) = self.dialogs.poll() else {
            return;
        };
        match (purpose, outcome) {
            (dialog::Purpose::OpenScene, dialog::Outcome::Picked(p)) => {
                let p = p.display().to_string();
                self.state.scene_field = p.clone();
                self.apply(Action::OpenScene(p));
            }
            (dialog::Purpose::ExportFolder, dialog::Outcome::Picked(p)) => {
                self.state.persisted.export_dir = p.display().to_string();
                self.state.info(format!("exports go to {}", p.display()));
            }
            (_, dialog::Outcome::Cancelled) => {}
            (purpose, dialog::Outcome::Unavailable(why)) => {
                // What to do first: the reason (rfd's, often long) may not fit the line.
                let way = match purpose {
                    dialog::Purpose::OpenScene => {
                        "type the scene's path and press Open, or drop the file on the window"
                    }
                    dialog::Purpose::ExportFolder => "type the folder in the field",
                };
                self.state
                    .error(format!("no file dialog here: {way} ({why})"));
            }
        }
    }

    fn poll_loading(&mut self, ctx: &egui::Context) {
        let Some((name, rx)) = &self.loading else {
            return;
        };
        let result = match rx.try_recv() {
            Ok(r) => r,
            Err(mpsc::TryRecvError::Empty) => return,
            Err(mpsc::TryRecvError::Disconnected) => Err(SceneError {
                file: name.into(),
                message: "the loader stopped".into(),
            }),
        };
        let name = name.clone();
        self.loading = None;
        match result {
            Ok(scene) => {
                let scene = Arc::new(scene);
                self.state.camera = camera_for(&scene);
                let want = self.state.desired(scene.default_resolution());
                match self.renderer.set_scene(scene.clone(), want) {
                    Ok(()) => {
                        self.state.persisted.scene = name.clone();
                        self.state.scene_field = name;
                        self.state.reference = None;
                        self.state.runs.clear();
                        self.state.view = state::ImageView::default();
                        self.frame = None;
                        self.state.info(format!("opened {}", scene.name));
                        ctx.send_viewport_cmd(egui::ViewportCommand::Title(format!(
                            "bidirlab — {}",
                            scene.name
                        )));
                    }
                    Err(e) => self.state.error(e),
                }
            }
            // The current scene stays; the error names the file.
            Err(e) => self.state.error(e.to_string()),
        }
    }

    fn print_stats(&mut self) {
        if !self.opts.print_stats || self.last_print.elapsed() < Duration::from_secs(1) {
            return;
        }
        self.last_print = Instant::now();
        let s = self.renderer.stats();
        // The visible part of the image, in points (pixels at scale 1): where a screenshot
        // should find the picture.
        let r = self.state.image_rect.intersect(self.state.view_area);
        let mut out = std::io::stdout().lock();
        let _ = writeln!(
            out,
            "stats integrator={} spp={} elapsed={:.2} samples={} rays={} dropped={} frames={} frame_ms={:.1} shown_spp={} image_rect={:.0},{:.0},{:.0},{:.0}",
            s.integrator,
            s.spp,
            s.elapsed,
            s.samples,
            s.closest_rays + s.shadow_rays,
            s.dropped,
            self.clock.count,
            self.clock.median_ms(),
            self.frame.as_ref().map(|f| f.spp).unwrap_or(0),
            r.min.x.max(0.0),
            r.min.y.max(0.0),
            r.width().max(0.0),
            r.height().max(0.0)
        );
        let _ = out.flush();
    }

    /// One UI frame: panels, image, then the settings they ask for go to the renderer.
    pub fn frame_ui(&mut self, ui: &mut egui::Ui) {
        let now = Instant::now();
        self.clock.tick(now);
        let ctx = ui.ctx().clone();
        for f in ctx.input(|i| i.raw.dropped_files.clone()) {
            let p = f.path();
            if !p.as_os_str().is_empty() {
                self.state
                    .actions
                    .push(Action::OpenScene(p.display().to_string()));
            }
        }
        if let Some(f) = self.feed.latest() {
            self.frame = Some(f);
        }
        let layers = self.renderer.main().layer_names();
        if !layers.contains(&self.state.persisted.layer) {
            self.state.persisted.layer = "image".into();
        }
        let stats = self.renderer.stats().clone();
        let stats_b = self.renderer.stats_b().cloned();
        let scene_name = self.renderer.scene().name.clone();
        let info = panels::Info {
            scene: &scene_name,
            layers: &layers,
            stats: &stats,
            stats_b: stats_b.as_ref(),
            main_run: self.renderer.main_run(),
            b_run: self.renderer.b_run(),
            moving: self.renderer.is_moving(),
            frame: self.frame.as_deref(),
            scene_size: self.scene_default(),
            scene_radius: self.renderer.scene().bounding_sphere().1,
            loading: self.loading.is_some(),
            frame_ms: self.clock.median_ms(),
            dialog_open: self.dialogs.open().is_some(),
        };
        egui::Panel::top("top").show(ui, |ui| panels::top_bar(ui, &mut self.state, &info));
        egui::Panel::bottom("status").show(ui, |ui| panels::status_bar(ui, &self.state, &info));
        if self.state.persisted.panels.side_panel {
            egui::Panel::left("side")
                .resizable(true)
                .default_size(330.0)
                .show(ui, |ui| panels::side_panel(ui, &mut self.state, &info));
        }
        let frame = self.frame.clone();
        let has_gpu = self.has_gpu;
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| {
                image_view::show(ui, &mut self.state, frame.as_deref(), has_gpu)
            });
        if let Some(b) = &mut self.bench {
            b.step(
                &mut self.state,
                &self.renderer,
                self.frame.as_deref(),
                self.last_pass_ms,
                now,
            );
            if b.done() {
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            if b.wants_every_frame() {
                ctx.request_repaint();
            }
        }
        for a in std::mem::take(&mut self.state.actions) {
            self.apply(a);
        }
        self.poll_dialog();
        self.poll_loading(&ctx);
        // The panels above showed these statistics; `update` takes the poller's newer ones.
        let shown_finished = self.renderer.stats().finished;
        let want = self.state.desired(self.scene_default());
        let want_b = self
            .state
            .compare
            .then(|| self.state.desired_b(self.scene_default()));
        if let Err(e) = self.renderer.update(&want, want_b.as_ref(), now) {
            self.state.error(e);
        }
        self.feed.set_job(self.job());
        for (run, label, c) in self.feed.take_checkpoints() {
            self.state.runs.add(run, &label, c);
        }
        self.print_stats();
        if self
            .opts
            .exit_after
            .is_some_and(|t| self.started.elapsed().as_secs_f64() >= t)
        {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        // New images wake the UI through the feed, at the pace of `feed::refresh_interval`
        // while a render only refines: on software rasterisers every frame is CPU taken from
        // the render. Input wakes it at once. While moving or loading, look every few
        // milliseconds; while rendering, once a second at least, so the statistics and the end
        // of a limited render show even when no image comes. A render that has just finished
        // (seen only now, after the panels drew it as running) gets one more pass, or the
        // window would show it running until the next input (and `view --bench` would wait
        // for its end forever).
        let finished = self.renderer.stats().finished;
        if self.renderer.is_moving() || self.loading.is_some() {
            ctx.request_repaint_after(Duration::from_millis(8));
        } else if !self.state.paused && !finished {
            ctx.request_repaint_after(Duration::from_secs(1));
        } else if finished && !shown_finished {
            ctx.request_repaint();
        }
        if self.opts.print_stats {
            ctx.request_repaint_after(Duration::from_millis(500));
        }
        self.last_pass_ms = now.elapsed().as_secs_f64() * 1000.0;
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        if let Some(rs) = frame.wgpu_render_state() {
            if let Some(gpu) = rs
                .renderer
                .read()
                .callback_resources
                .get::<display::DisplayGpu>()
            {
                self.display_work = gpu.work;
            }
        }
        self.frame_ui(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if !self.opts.fresh {
            eframe::set_value(storage, eframe::APP_KEY, &self.state.persisted);
        }
    }
}
