//! UI tests of the viewer: egui_kittest drives the real panels of the real app (rendered through
//! wgpu, Mesa's lavapipe in CI) and the tests check the render session and the files that result.
//! Render threads run for real, so waits are by wall clock with generous limits.
#![cfg(feature = "viewer")]

mod common;

use bidirlab::app::dialog::{Outcome, Picker, Purpose, Request};
use bidirlab::app::eframe::egui;
use bidirlab::app::{ViewerApp, ViewerOptions};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

/// The app in a headless harness, or `None` (with a notice) where no wgpu adapter exists, so
/// that `cargo test --release` passes on a machine without Mesa's software Vulkan. CI installs
/// it (`.ci/setup-viewer.sh`) and sets `BIDIRLAB_REQUIRE_GPU_TESTS=1`, which makes a missing
/// adapter a failure instead: there these tests always run.
fn harness() -> Option<Harness<'static, ViewerApp>> {
    let build = || {
        Harness::builder()
            .with_size(egui::vec2(1200.0, 860.0))
            .wgpu()
            .build_eframe(|cc| {
                ViewerApp::new(
                    cc,
                    ViewerOptions {
                        fresh: true,
                        ..Default::default()
                    },
                )
                .expect("the viewer starts on the built-in scene")
            })
    };
    if std::env::var_os("BIDIRLAB_REQUIRE_GPU_TESTS").is_some() {
        return Some(build());
    }
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(build)) {
        Ok(h) => Some(h),
        Err(_) => {
            eprintln!(
                "NOTICE: viewer UI test skipped: no wgpu adapter (run `bash .ci/setup-viewer.sh` \
                 for Mesa's software Vulkan and set WGPU_BACKEND=vulkan)"
            );
            None
        }
    }
}

/// Steps frames (in real time: the renderer's rest timer and the render threads need it) until
/// `done` holds.
fn wait_for(
    h: &mut Harness<'static, ViewerApp>,
    what: &str,
    mut done: impl FnMut(&ViewerApp) -> bool,
) {
    let t0 = Instant::now();
    while !done(h.state()) {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}"
        );
        h.step();
        std::thread::sleep(Duration::from_millis(15));
    }
    h.step();
}

/// Steps frames until the message line says `text`; the message.
fn wait_for_message(h: &mut Harness<'static, ViewerApp>, text: &str) -> String {
    wait_for(h, &format!("a message with {text:?}"), |a| {
        a.state
            .message
            .as_ref()
            .is_some_and(|m| m.text.contains(text))
    });
    h.state()
        .state
        .message
        .as_ref()
        .expect("message")
        .text
        .clone()
}

/// Clicks the one widget labelled `label` and runs the frames that show the result (a panel
/// opened by a click shows its contents one frame later).
fn click(h: &mut Harness<'static, ViewerApp>, label: &str) {
    h.get_by_label(label).click();
    h.run_steps(2);
}

fn param(app: &ViewerApp, key: &str) -> Option<String> {
    let main = app.renderer.main();
    let found = main.settings().params.iter().find(|(k, _)| k == key);
    found.map(|(_, v)| v.clone())
}

#[test]
fn switching_integrator_and_moving_a_parameter_restart_the_session() {
    let Some(mut h) = harness() else { return };
    wait_for(&mut h, "a first frame", |a| a.frame.is_some());
    assert_eq!(h.state().renderer.main().settings().integrator, "mis");

    // A click that changes nothing in the picture never restarts the render.
    let run = h.state().renderer.main_run();
    click(&mut h, "Camera");
    std::thread::sleep(Duration::from_millis(300));
    h.run_steps(3);
    assert_eq!(
        h.state().renderer.main_run(),
        run,
        "opening a panel restarted the render"
    );

    click(&mut h, "integrator");
    click(&mut h, "nee");
    wait_for(&mut h, "the nee render", |a| {
        a.renderer.main().settings().integrator == "nee" && !a.renderer.is_moving()
    });
    assert_ne!(h.state().renderer.main_run(), run);
    // nee declares no heuristic: its panel is generated from its own declaration.
    assert!(h.query_by_label("heuristic").is_none());

    // The slider and its number box share the label; either takes the value.
    h.get_all_by_label("max_depth")
        .next()
        .expect("a max_depth slider")
        .set_value_accesskit(8.0);
    wait_for(&mut h, "max_depth=8", |a| {
        param(a, "max_depth").as_deref() == Some("8")
    });
    let st = h.state().renderer.main().settings().clone();
    assert_eq!(
        st.params,
        vec![("max_depth".to_string(), "8".to_string())],
        "only non-default values are passed"
    );
    wait_for(&mut h, "a pass at the new settings", |a| {
        a.renderer.stats().spp >= 1
    });
}

#[test]
fn picking_a_layer_and_a_grid_shows_the_strategies() {
    let Some(mut h) = harness() else { return };
    wait_for(&mut h, "a first full pass", |a| {
        a.frame.as_ref().is_some_and(|f| f.spp >= 2 && !f.preview)
    });
    click(&mut h, "Layers");
    click(&mut h, "layer");
    click(&mut h, "weighted/light");
    assert_eq!(h.state().state.persisted.layer, "weighted/light");
    // The shown image is now the light-sampling share: dimmer than the whole image.
    let image_mean = h.state().renderer.main().snapshot(0).mean().element_sum();
    wait_for(&mut h, "a frame of the layer", |a| {
        a.frame.as_ref().is_some_and(|f| {
            let m: f32 = f.a.pixels.iter().map(|p| p[0] + p[1] + p[2]).sum::<f32>()
                / f.a.pixels.len() as f32;
            m > 0.0 && m < 0.95 * image_mean
        })
    });
    click(&mut h, "grid of a group");
    wait_for(&mut h, "a grid frame", |a| {
        a.frame.as_ref().is_some_and(|f| f.tiles.is_some())
    });
    let f = h.state().frame.clone().expect("frame");
    let tiles = f.tiles.as_ref().expect("tiles");
    assert_eq!(tiles.labels, vec!["weighted/bsdf", "weighted/light"]);
    assert_eq!(f.size, (2 * tiles.tile.0, tiles.tile.1));
    // Picking a layer changes no render setting: the session was never restarted.
    assert_eq!(h.state().renderer.main_run(), 1);
}

#[test]
fn screenshot_is_the_picture_shown_and_exr_the_linear_layer() {
    let dir = std::env::temp_dir().join(format!("bidirlab-ui-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let Some(mut h) = harness() else { return };
    h.state_mut().state.persisted.export_dir = dir.display().to_string();
    h.state_mut().state.persisted.exposure = 1.0;
    wait_for(&mut h, "a few passes", |a| {
        a.frame.as_ref().is_some_and(|f| f.spp >= 4 && !f.preview)
    });
    click(&mut h, "Pause");
    // Let the last snapshot land, then show it one image pixel per screen pixel.
    std::thread::sleep(Duration::from_millis(400));
    h.state_mut().state.view.scale = Some(1.0);
    h.run_steps(3);
    let shown = h.render().expect("render");
    click(&mut h, "Export");
    click(&mut h, "screenshot PNG");
    click(&mut h, "linear EXR");
    let msg = h
        .state()
        .state
        .message
        .clone()
        .expect("a message says where the files went");
    assert!(
        msg.text.contains(&dir.display().to_string()),
        "{}",
        msg.text
    );

    let files: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().to_string())
        .collect();
    let spp = h.state().frame.as_ref().expect("frame").spp;
    let png = format!("cornell-box_mis_{spp}spp.png");
    let exr = format!("cornell-box_mis_{}spp.exr", h.state().renderer.stats().spp);
    assert!(files.contains(&png) && files.contains(&exr), "{files:?}");
    assert!(
        !files.iter().any(|f| f.ends_with(".tmp")),
        "no temporary file left: {files:?}"
    );

    // The PNG is what the window showed, pixel for pixel (within GPU rounding).
    let saved = image::open(dir.join(&png)).expect("png").to_rgba8();
    let rect = h.state().state.image_rect;
    assert_eq!((saved.width(), saved.height()), (256, 256));
    let (mut bad, mut total) = (0, 0);
    for y in 0..saved.height() {
        for x in 0..saved.width() {
            let (sx, sy) = (rect.min.x as u32 + x, rect.min.y as u32 + y);
            if sx >= shown.width() || sy >= shown.height() {
                continue;
            }
            let (a, b) = (saved.get_pixel(x, y), shown.get_pixel(sx, sy));
            total += 1;
            if (0..3).any(|c| (a[c] as i32 - b[c] as i32).abs() > 2) {
                bad += 1;
            }
        }
    }
    assert!(
        total > 60_000 && bad * 1000 <= total,
        "{bad} of {total} pixels differ from the window"
    );

    // The EXR is the linear image layer as the session holds it.
    let back = bidirlab::image_io::read_image(&dir.join(&exr)).expect("exr");
    let now = h.state().renderer.main().snapshot(0);
    assert_eq!(back.pixels, now.pixels);
    std::fs::remove_dir_all(&dir).ok();
}

/// Live bytes on Rust's heap (ours, egui's, wgpu's), to tell a leak of ours from growth in
/// the C libraries beneath (Mesa allocates with its own malloc calls, not through this).
struct CountingAllocator;

static LIVE_HEAP_BYTES: std::sync::atomic::AtomicIsize = std::sync::atomic::AtomicIsize::new(0);

// SAFETY: every call is forwarded to the system allocator unchanged; only a counter is added.
unsafe impl std::alloc::GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        LIVE_HEAP_BYTES.fetch_add(layout.size() as isize, std::sync::atomic::Ordering::Relaxed);
        std::alloc::System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        LIVE_HEAP_BYTES.fetch_sub(layout.size() as isize, std::sync::atomic::Ordering::Relaxed);
        std::alloc::System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn live_heap_mib() -> f64 {
    LIVE_HEAP_BYTES.load(std::sync::atomic::Ordering::Relaxed) as f64 / (1024.0 * 1024.0)
}

/// The viewer's own threads (the session feed and the snapshot poller) through hundreds of
/// restarts: every integrator in turn, pauses, the comparison on and off, frames stepped in
/// between. Each switch must reach its new render within the watchdog's minute (a deadlock
/// fails here, not on CI's time limit), and the heap stays flat after the first two rounds.
/// `soak_viewer_short` runs four rounds in the ordinary suite; `cargo test --release
/// -- --ignored soak` runs `soak_viewer_long` beside the session's `soak_long`, for
/// `BIDIRLAB_SOAK_SECONDS` (300 by default).
fn soak_viewer(duration: Duration, min_rounds: usize) {
    let Some(mut h) = harness() else { return };
    wait_for(&mut h, "a first frame", |a| a.frame.is_some());
    let names = bidirlab::integrators::names();
    let rss = common::resident_mib;
    let (mut warm, mut switches) = (None, 0);
    let t0 = Instant::now();
    let mut round = 0;
    while round < min_rounds || t0.elapsed() < duration {
        for name in &names {
            click(&mut h, "integrator");
            click(&mut h, name);
            wait_for(&mut h, &format!("the {name} render"), |a| {
                a.renderer.main().settings().integrator == *name
            });
            switches += 1;
            if switches % 3 == 0 {
                click(&mut h, "Pause");
                h.run_steps(2);
                click(&mut h, "Resume");
            }
            if switches % 5 == 0 {
                let on = h.state().state.compare;
                h.state_mut().state.compare = !on;
            }
            h.run_steps(3);
        }
        eprintln!(
            "round {round}: resident {:?} MiB, Rust heap {:.1} MiB",
            rss(),
            live_heap_mib()
        );
        if round == 1 {
            warm = Some(live_heap_mib());
        }
        round += 1;
    }
    h.state_mut().state.compare = false;
    wait_for(&mut h, "a frame after the last switch", |a| {
        a.frame.as_ref().is_some_and(|f| f.spp >= 1)
    });
    let (heap, resident) = (live_heap_mib(), rss());
    eprintln!(
        "{switches} switches in {:.0} s; Rust heap {warm:?} MiB after two rounds, {heap:.1} at the end; resident {resident:?} MiB",
        t0.elapsed().as_secs_f64()
    );
    // Measured on 2026-12-15 (lavapipe): the Rust heap stayed between 11 and 29 MiB over 26
    // rounds with no trend, while resident memory rose from 167 to 285 MiB over the first 15
    // rounds and stayed there: that growth is beneath Rust's allocator (Mesa's software
    // Vulkan, glibc's arenas), so the heap is what is held flat, and resident memory only
    // against a gross leak.
    let warm = warm.unwrap_or(heap);
    assert!(
        heap - warm < 32.0,
        "the Rust heap grew {:.1} MiB after warm-up",
        heap - warm
    );
    assert!(
        resident.is_none_or(|r| r < 1024.0),
        "resident {resident:?} MiB"
    );
}

#[test]
fn soak_viewer_short() {
    soak_viewer(Duration::ZERO, 4);
}

#[test]
#[ignore = "minutes long: cargo test --release -- --ignored soak"]
fn soak_viewer_long() {
    soak_viewer(common::soak_duration(), 4);
}

/// An export into a folder that cannot be written says so in the window, naming the file,
/// and leaves nothing there.
#[test]
fn a_failed_export_says_why_in_the_window() {
    let base = std::env::temp_dir().join(format!("bidirlab-ui-ro-{}", std::process::id()));
    let Some(dir) = common::unwritable_folder(&base) else {
        eprintln!("NOTICE: no unwritable folder here: the failed export is not checked");
        return;
    };
    let Some(mut h) = harness() else { return };
    h.state_mut().state.persisted.export_dir = dir.display().to_string();
    wait_for(&mut h, "a frame", |a| a.frame.is_some());
    click(&mut h, "Export");
    click(&mut h, "screenshot PNG");
    let msg = h.state().state.message.clone().expect("a message");
    assert!(
        matches!(msg.kind, bidirlab::app::state::MessageKind::Error)
            && msg.text.contains(&dir.display().to_string())
            && msg.text.contains("cannot write"),
        "{}",
        msg.text
    );
    assert!(common::temporaries(&dir).is_empty());
}

#[test]
fn a_failed_scene_load_keeps_the_scene_and_says_why() {
    let Some(mut h) = harness() else { return };
    wait_for(&mut h, "a first frame", |a| a.frame.is_some());
    let run = h.state().renderer.main_run();
    h.state_mut().state.scene_field = "/nonexistent/broken.gltf".into();
    h.step();
    click(&mut h, "Open");
    wait_for_message(&mut h, "broken.gltf");
    assert_eq!(h.state().renderer.scene().name, "cornell-box");
    assert_eq!(h.state().state.persisted.scene, "cornell-box");
    assert_eq!(h.state().renderer.main_run(), run, "the render went on");
    // The error is shown in the window.
    assert!(h.query_by_label_contains("broken.gltf").is_some());
}

#[test]
fn comparison_gives_both_sides_equal_time_and_errors_against_a_pinned_reference() {
    let Some(mut h) = harness() else { return };
    wait_for(&mut h, "a few passes", |a| a.renderer.stats().spp >= 8);
    click(&mut h, "Reference");
    click(&mut h, "pin current render");
    assert!(h.state().state.reference.is_some());
    click(&mut h, "Compare");
    click(&mut h, "compare A with B");
    wait_for(&mut h, "B to start", |a| {
        a.renderer.b().is_some() && a.renderer.stats_b().is_some_and(|s| s.elapsed > 1.0)
    });
    wait_for(&mut h, "both sides to render a while", |a| {
        a.renderer.stats().elapsed > 1.5
    });
    let (ta, tb) = (
        h.state().renderer.stats().elapsed,
        h.state().renderer.stats_b().expect("b").elapsed,
    );
    assert!((ta - tb).abs() < 0.6, "A {ta:.2} s against B {tb:.2} s");
    assert_eq!(
        h.state().renderer.b().expect("b").settings().integrator,
        "nee"
    );
    wait_for(&mut h, "error checkpoints of both runs", |a| {
        let runs = &a.state.runs;
        let (ra, rb) = (a.renderer.main_run(), a.renderer.b_run().unwrap_or(0));
        runs.latest(ra).is_some() && runs.latest(rb).is_some()
    });
    wait_for(&mut h, "a split frame", |a| {
        a.frame.as_ref().is_some_and(|f| f.b.is_some())
    });
}

/// A render that only refines refreshes the picture a few times a second, not every frame; a
/// paused one shows nothing new and asks for no frames; a frame that shows nothing new draws
/// the cached tonemapped image, and only a new image or display setting tonemaps again.
#[test]
fn refining_refreshes_at_its_own_pace_and_idle_asks_for_nothing() {
    let Some(mut h) = harness() else { return };
    wait_for(&mut h, "a full pass", |a| {
        a.frame.as_ref().is_some_and(|f| f.spp >= 1 && !f.preview)
    });
    // Past the first seconds of the run, at most 2.5 images a second (feed::refresh_interval),
    // however often the UI runs: step every 10 ms for 2 s and count the distinct images.
    std::thread::sleep(Duration::from_secs(4));
    let seq = |h: &Harness<'static, ViewerApp>| h.state().frame.as_ref().map(|f| f.a.seq);
    let mut seen = std::collections::HashSet::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(2) {
        h.step();
        seen.extend(seq(&h));
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        (1..=7).contains(&seen.len()),
        "{} images in 2 s of refinement",
        seen.len()
    );

    click(&mut h, "Pause");
    std::thread::sleep(Duration::from_millis(500));
    h.run_steps(3);
    // The harness paints only on render(); the app reads the display's counters on the next
    // step.
    h.render().expect("render");
    h.step();
    let (shown, work) = (seq(&h), h.state().display_work);
    for _ in 0..5 {
        std::thread::sleep(Duration::from_millis(100));
        h.render().expect("render");
        h.step();
    }
    assert_eq!(seq(&h), shown, "a paused render made a new image");
    let idle = h.state().display_work;
    assert!(idle.frames > work.frames, "frames were drawn: {idle:?}");
    assert_eq!(
        idle.tonemap_passes, work.tonemap_passes,
        "a frame with nothing new tonemapped again"
    );
    let delay = h.output().viewport_output[&egui::ViewportId::ROOT].repaint_delay;
    assert!(
        delay >= Duration::from_secs(1),
        "paused and idle, the app asks for a frame in {delay:?}"
    );

    // A display setting is applied to the cached pixels: one more tonemap, no new image.
    h.state_mut().state.persisted.exposure = 1.0;
    h.step();
    h.render().expect("render");
    h.step();
    let after = h.state().display_work;
    assert_eq!(after.tonemap_passes, idle.tonemap_passes + 1, "{after:?}");
    assert_eq!(after.uploaded_bytes, idle.uploaded_bytes, "{after:?}");
    assert_eq!(seq(&h), shown);
}

type Asked = Arc<Mutex<Option<Request>>>;

/// A file dialog that keeps what it was asked and answers `outcome`, once `gate` (if any) lets
/// it, as a person would.
fn dialog_answering(outcome: Outcome, gate: Option<mpsc::Receiver<()>>) -> (Picker, Asked) {
    let asked: Asked = Arc::default();
    let (seen, gate) = (asked.clone(), Mutex::new(gate));
    let picker: Picker = Arc::new(move |r: &Request| {
        *seen.lock().expect("lock") = Some(r.clone());
        if let Some(g) = gate.lock().expect("lock").as_ref() {
            let _ = g.recv();
        }
        outcome.clone()
    });
    (picker, asked)
}

fn asked_for(asked: &Asked) -> Request {
    let r = asked.lock().expect("lock").clone();
    r.expect("the dialog was asked for")
}

/// The file dialogs run on a thread of their own: the window goes on rendering and
/// repainting while one is open; a chosen folder becomes the export folder and a chosen scene
/// file opens. With no dialog to be had (no portal, no zenity), the message says why, the
/// typed path and the scene stay as they were, and the typed path still opens with Open.
#[test]
fn file_dialogs_never_hold_the_window_and_fail_into_the_typed_path() {
    let Some(mut h) = harness() else { return };
    wait_for(&mut h, "a first full pass", |a| {
        a.frame.as_ref().is_some_and(|f| f.spp >= 1 && !f.preview)
    });
    let dir = std::env::temp_dir().join(format!("bidirlab-ui-dialog-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    // A dialog that stays open until the test answers it, as a person would.
    let (answer, answered) = mpsc::channel::<()>();
    let (picker, asked) = dialog_answering(Outcome::Picked(dir.clone()), Some(answered));
    h.state_mut().dialogs.set_picker(picker);
    click(&mut h, "Export");
    click(&mut h, "Choose…");
    assert_eq!(h.state().dialogs.open(), Some(Purpose::ExportFolder));
    assert!(h.query_by_label("file dialog open…").is_some());
    let spp = h.state().frame.as_ref().map_or(0, |f| f.spp);
    wait_for(&mut h, "new images while the dialog is open", |a| {
        a.frame.as_ref().is_some_and(|f| f.spp > spp)
    });
    assert_eq!(h.state().dialogs.open(), Some(Purpose::ExportFolder));
    assert_eq!(asked_for(&asked).purpose, Purpose::ExportFolder);
    answer.send(()).expect("the dialog thread waits");
    wait_for(&mut h, "the chosen folder", |a| {
        a.state.persisted.export_dir == dir.display().to_string()
    });
    assert!(h.state().dialogs.open().is_none());

    // No dialog here at all: say so, keep what was typed and the scene.
    h.state_mut().dialogs.set_picker(Arc::new(|_: &Request| {
        Outcome::Unavailable("Failed to connect to session bus".into())
    }));
    h.state_mut().state.scene_field = "/somewhere/typed.glb".into();
    let run = h.state().renderer.main_run();
    click(&mut h, "Browse…");
    let msg = wait_for_message(&mut h, "no file dialog here");
    assert!(msg.contains("session bus") && msg.contains("type"), "{msg}");
    assert_eq!(h.state().state.scene_field, "/somewhere/typed.glb");
    assert_eq!(h.state().renderer.scene().name, "cornell-box");
    assert_eq!(h.state().renderer.main_run(), run);

    // The typed path still opens the scene.
    let asset = |f: &str| format!("{}/assets/{f}", env!("CARGO_MANIFEST_DIR"));
    let typed = asset("glossy-corner.gltf");
    h.state_mut().state.scene_field = typed.clone();
    h.step();
    click(&mut h, "Open");
    wait_for(&mut h, "the typed scene", |a| {
        a.state.persisted.scene == typed
    });
    assert_ne!(h.state().renderer.scene().name, "cornell-box");

    // A scene file chosen in the dialog opens; the dialog starts in the typed file's folder.
    let picked = asset("door.gltf");
    let (picker, asked) = dialog_answering(Outcome::Picked(picked.clone().into()), None);
    h.state_mut().dialogs.set_picker(picker);
    click(&mut h, "Browse…");
    wait_for(&mut h, "the picked scene", |a| {
        a.state.persisted.scene == picked
    });
    assert_eq!(h.state().state.scene_field, picked);
    let request = asked_for(&asked);
    assert_eq!(request.purpose, Purpose::OpenScene);
    assert_eq!(
        request.folder.as_deref(),
        Some(std::path::Path::new(&typed).parent().expect("a folder"))
    );
    std::fs::remove_dir_all(&dir).ok();
}
