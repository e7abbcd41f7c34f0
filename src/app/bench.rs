//! The display-path benchmark (`bidirlab view --bench FILE`): run inside the real window, it
//! measures
//!
//! - what the window leaves to the render: render samples/s in the window (a `--time` limited
//!   run, started the way a settings change starts one) against `bidirlab render` on the same
//!   scene, size, integrator, parameters and threads, run by this benchmark as a child process
//!   while the window is idle; the two take turns, [`TRIALS_THROUGHPUT`] each, so other load
//!   on the machine falls on both alike. Each window trial also reports the CPU the display
//!   took (every thread but the render threads) and how busy the whole machine was;
//! - the process's CPU while paused and idle (no frames asked for);
//! - how fast the window answers a wake-up (what an input event is) while both cores render
//!   and the display refreshes at its own pace: the delay to the UI pass, and to the end of
//!   the frame it paints;
//! - frame intervals while both cores render and while paused, with frames drawn back to back;
//! - the delay from a camera move to the first frame that shows the moved view, and the image
//!   rate during a continuous drag.
//!
//! Figures go to stdout and, as JSON, to FILE.

use super::feed::Frame;
use super::sessions::Renderer;
use super::state::{Action, Limit, ViewerState};
use eframe::egui;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Warmup,
    /// Trial `trial` of the throughput comparison; even trials are the window's, odd ones the
    /// CLI's.
    Throughput {
        trial: u32,
        started: bool,
    },
    /// Back to an unlimited render, then paused: the process's idle CPU.
    Restore,
    Idle,
    /// Rendering at the display's own pace, woken now and then from another thread.
    Wake,
    Rendering,
    Paused,
    Settle,
    /// Waiting to move (at rest), or waiting for the moved view (since the move).
    Latency {
        moved: Option<Instant>,
        trial: u32,
    },
    Drag,
    Done,
}

const WARMUP: f64 = 4.0;
const MEASURE: f64 = 5.0;
const TRIALS: u32 = 12;
/// Render seconds of each throughput trial, window and CLI alike.
const THROUGHPUT_SECONDS: f64 = 6.0;
/// Throughput trials of each side.
const TRIALS_THROUGHPUT: u32 = 3;
const IDLE_SECONDS: f64 = 4.0;

/// One window trial of the throughput comparison.
#[derive(Clone, Debug, Default)]
struct WindowTrial {
    samples_per_second: f64,
    spp: u64,
    elapsed: f64,
    /// Cores' worth of CPU the process spent outside the render threads (the display: UI
    /// thread, llvmpipe, feed, pollers) over the trial.
    display_cores: f64,
    render_cores: f64,
    machine_busy: f64,
    /// UI passes during the trial.
    frames: u64,
}

#[derive(Clone, Debug, Default)]
struct CliTrial {
    samples_per_second: f64,
    machine_busy: f64,
    line: String,
}

/// A CLI trial in progress: its result arrives on `rx`.
struct Child {
    rx: mpsc::Receiver<Result<String, String>>,
    busy0: Option<(u64, u64)>,
}

/// Snapshot at the start of a window trial.
struct TrialStart {
    run_before: u64,
    wall: Instant,
    cpu: f64,
    threads: HashMap<u32, (String, f64)>,
    busy: Option<(u64, u64)>,
    frames: u64,
}

pub struct Bench {
    out: PathBuf,
    ctx: egui::Context,
    phase: Phase,
    since: Instant,
    last: Option<Instant>,
    rendering_ms: Vec<f64>,
    paused_ms: Vec<f64>,
    drag_ms: Vec<f64>,
    latency_ms: Vec<f64>,
    /// Distinct images shown during the drag.
    drag_images: u64,
    drag_last_seq: u64,
    run_before: u64,
    written: bool,
    /// Process CPU seconds and frame count at the start of the measured part of the pause.
    paused_cpu: Option<(f64, usize)>,
    paused_cpu_ms_per_frame: f64,
    pass_rendering: Vec<f64>,
    pass_paused: Vec<f64>,
    frames: u64,
    window_trials: Vec<WindowTrial>,
    cli_trials: Vec<CliTrial>,
    trial_start: Option<TrialStart>,
    child: Option<Child>,
    errors: Vec<String>,
    idle_cpu: Option<(f64, Instant, u64)>,
    idle_cpu_percent: f64,
    idle_frames_per_second: f64,
    /// Wake-ups: when the last one was sent (ns after `epoch`, 0 = none pending), and the
    /// delays to the UI pass and to the end of the frame it painted.
    wake: Arc<AtomicU64>,
    epoch: Instant,
    /// A woken pass was seen; the next pass measures when its frame was painted.
    wake_seen: bool,
    wake_to_pass_ms: Vec<f64>,
    wake_to_painted_ms: Vec<f64>,
    wake_frames: (u64, Option<Instant>),
    wake_frames_per_second: f64,
}

/// CPU seconds this process has used (all threads: the UI, llvmpipe's rasteriser threads, the
/// feed, and the render threads when they run). Per frame while paused, it is what the display
/// path costs whatever else loads the machine.
fn process_cpu_seconds() -> f64 {
    // SAFETY: getrusage fills the struct it is given and touches nothing else.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return f64::NAN;
    }
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

/// Each thread of this process: its name and CPU seconds so far (Linux's /proc; empty
/// elsewhere).
fn thread_cpu() -> HashMap<u32, (String, f64)> {
    let mut out = HashMap::new();
    // SAFETY: sysconf only reads a constant.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return out;
    };
    for e in dir.flatten() {
        let Ok(tid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // "tid (comm) state ... utime stime ...": comm may hold spaces, so split at the ')'.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let name = stat[open + 1..close].to_string();
        let f: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
        // Fields after the comm: state is 0, utime 11, stime 12.
        out.insert(tid, (name, (tick(11) + tick(12)) / hz));
    }
    out
}

/// The whole machine's busy and total jiffies (/proc/stat), to say how loaded it was.
fn machine_jiffies() -> Option<(u64, u64)> {
    let s = std::fs::read_to_string("/proc/stat").ok()?;
    let line = s.lines().next()?.strip_prefix("cpu ")?;
    let v: Vec<u64> = line
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    let total: u64 = v.iter().take(8).sum();
    let idle = v.get(3)? + v.get(4).unwrap_or(&0);
    Some((total - idle, total))
}

fn busy_share(a: Option<(u64, u64)>, b: Option<(u64, u64)>) -> f64 {
    match (a, b) {
        (Some((b0, t0)), Some((b1, t1))) if t1 > t0 => (b1 - b0) as f64 / (t1 - t0) as f64,
        _ => f64::NAN,
    }
}

fn is_render_thread(name: &str) -> bool {
    // Linux keeps 15 bytes of a thread name: "bidirlab-render-0" reads "bidirlab-render".
    name.starts_with("bidirlab-render")
}

fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return f64::NAN;
    }
    s[((s.len() - 1) as f64 * q).round() as usize]
}

fn summary(v: &[f64]) -> serde_json::Value {
    serde_json::json!({
        "count": v.len(),
        "median_ms": percentile(v, 0.5),
        "p95_ms": percentile(v, 0.95),
        "max_ms": percentile(v, 1.0),
        "fps_median": 1000.0 / percentile(v, 0.5),
    })
}

/// The samples/s figure of `bidirlab render`'s closing line
/// ("mis: 512 spp in 6.00 s, 2.845 M samples/s, …").
pub fn cli_samples_per_second(line: &str) -> Option<f64> {
    line.split(", ")
        .find_map(|p| p.trim().strip_suffix(" M samples/s"))
        .and_then(|v| v.trim().parse::<f64>().ok())
        .map(|m| m * 1e6)
}

/// Runs `bidirlab render` as the window's render is set up and hands back its closing line.
fn spawn_cli(
    scene: &str,
    settings: &crate::session::RenderSettings,
    ctx: egui::Context,
) -> mpsc::Receiver<Result<String, String>> {
    let (tx, rx) = mpsc::channel();
    let out = std::env::temp_dir().join(format!("bidirlab-bench-{}.exr", std::process::id()));
    let mut args: Vec<String> = vec![
        "render".into(),
        scene.into(),
        "-i".into(),
        settings.integrator.clone(),
        "--width".into(),
        settings.width.to_string(),
        "--height".into(),
        settings.height.to_string(),
        "--threads".into(),
        settings.threads.to_string(),
        "--seed".into(),
        settings.seed.to_string(),
        "--time".into(),
        THROUGHPUT_SECONDS.to_string(),
        "--quiet".into(),
        "-o".into(),
        out.display().to_string(),
    ];
    for (k, v) in &settings.params {
        args.push("--param".into());
        args.push(format!("{k}={v}"));
    }
    let _ = std::thread::Builder::new()
        .name("bidirlab-bench-cli".into())
        .spawn(move || {
            let r = std::env::current_exe()
                .map_err(|e| e.to_string())
                .and_then(|exe| {
                    std::process::Command::new(exe)
                        .args(&args)
                        .output()
                        .map_err(|e| e.to_string())
                })
                .and_then(|o| {
                    let text = String::from_utf8_lossy(&o.stdout).to_string();
                    if o.status.success() {
                        Ok(text.lines().last().unwrap_or_default().to_string())
                    } else {
                        Err(format!(
                            "bidirlab render failed: {}",
                            String::from_utf8_lossy(&o.stderr).trim()
                        ))
                    }
                });
            let _ = std::fs::remove_file(&out);
            let _ = tx.send(r);
            ctx.request_repaint();
        });
    rx
}

impl Bench {
    pub fn new(out: PathBuf, ctx: egui::Context) -> Self {
        Bench {
            out,
            ctx,
            phase: Phase::Warmup,
            since: Instant::now(),
            last: None,
            rendering_ms: Vec::new(),
            paused_ms: Vec::new(),
            drag_ms: Vec::new(),
            latency_ms: Vec::new(),
            drag_images: 0,
            drag_last_seq: 0,
            run_before: 0,
            written: false,
            paused_cpu: None,
            paused_cpu_ms_per_frame: f64::NAN,
            pass_rendering: Vec::new(),
            pass_paused: Vec::new(),
            frames: 0,
            window_trials: Vec::new(),
            cli_trials: Vec::new(),
            trial_start: None,
            child: None,
            errors: Vec::new(),
            idle_cpu: None,
            idle_cpu_percent: f64::NAN,
            idle_frames_per_second: f64::NAN,
            wake: Arc::new(AtomicU64::new(0)),
            epoch: Instant::now(),
            wake_seen: false,
            wake_to_pass_ms: Vec::new(),
            wake_to_painted_ms: Vec::new(),
            wake_frames: (0, None),
            wake_frames_per_second: f64::NAN,
        }
    }

    pub fn done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// Whether this phase draws frames back to back (frame intervals, latency) or lets the
    /// display refresh at its own pace (throughput, idle, wake-ups).
    pub fn wants_every_frame(&self) -> bool {
        !matches!(
            self.phase,
            Phase::Throughput { .. } | Phase::Restore | Phase::Idle | Phase::Wake | Phase::Done
        )
    }

    /// Moves to `phase`; its first step comes at once (a phase that lets the display keep
    /// its own pace would otherwise wait for the next image), and no frame interval spans
    /// two phases.
    fn to(&mut self, phase: Phase, now: Instant) {
        eprintln!(
            "bench: {:.1} s: {phase:?}",
            now.duration_since(self.epoch).as_secs_f64()
        );
        self.phase = phase;
        self.since = now;
        self.last = None;
        self.ctx.request_repaint();
    }

    /// Starts the thread that wakes the UI at irregular intervals during [`Phase::Wake`].
    fn start_waker(&self) {
        let (wake, ctx, epoch) = (self.wake.clone(), self.ctx.clone(), self.epoch);
        let end = Instant::now() + Duration::from_secs_f64(MEASURE);
        let _ = std::thread::Builder::new()
            .name("bidirlab-bench-wake".into())
            .spawn(move || {
                let mut k = 0u64;
                while Instant::now() < end {
                    // 230–470 ms apart, never in step with the display's own refreshes.
                    k += 1;
                    std::thread::sleep(Duration::from_millis(230 + (k * 97) % 240));
                    if wake.load(Ordering::Relaxed) == 0 {
                        let t = epoch.elapsed().as_nanos() as u64;
                        wake.store(t.max(1), Ordering::Relaxed);
                        ctx.request_repaint();
                    }
                }
            });
    }

    /// Called once per frame, after the UI was laid out.
    /// `pass_ms` is how long the previous UI pass took on the UI thread.
    pub fn step(
        &mut self,
        state: &mut ViewerState,
        renderer: &Renderer,
        frame: Option<&Frame>,
        pass_ms: f64,
        now: Instant,
    ) {
        self.frames += 1;
        match self.phase {
            Phase::Rendering => self.pass_rendering.push(pass_ms),
            Phase::Paused => self.pass_paused.push(pass_ms),
            _ => {}
        }

        let interval = self
            .last
            .map(|l| now.duration_since(l).as_secs_f64() * 1000.0);
        self.last = Some(now);
        let t = now.duration_since(self.since).as_secs_f64();
        match self.phase {
            Phase::Warmup => {
                if t >= WARMUP && frame.is_some_and(|f| f.spp >= 1 && !f.preview) {
                    self.to(
                        Phase::Throughput {
                            trial: 0,
                            started: false,
                        },
                        now,
                    );
                }
            }
            Phase::Throughput { trial, started } => {
                self.throughput(state, renderer, trial, started, now);
            }
            Phase::Restore => {
                // The unlimited render again, then pause it for the idle measurement.
                if state.persisted.limit == Limit::None
                    && !renderer.is_moving()
                    && renderer.stats().spp >= 1
                    && t >= 1.0
                {
                    state.actions.push(Action::TogglePause);
                    self.to(Phase::Idle, now);
                }
            }
            Phase::Idle => {
                // The first half second still holds the pause itself. Nothing asks for
                // frames here: only the wake-ups below end the wait.
                match self.idle_cpu {
                    None if t < 0.5 => {
                        self.ctx
                            .request_repaint_after(Duration::from_secs_f64(0.5 - t));
                    }
                    None => {
                        self.idle_cpu = Some((process_cpu_seconds(), now, self.frames));
                        self.ctx
                            .request_repaint_after(Duration::from_secs_f64(IDLE_SECONDS));
                    }
                    Some((c0, t0, f0)) => {
                        let wall = now.duration_since(t0).as_secs_f64();
                        if wall < IDLE_SECONDS {
                            self.ctx.request_repaint_after(Duration::from_secs_f64(
                                IDLE_SECONDS - wall,
                            ));
                            return;
                        }
                        self.idle_cpu_percent = (process_cpu_seconds() - c0) / wall * 100.0;
                        // The pass that ends the wait is not one of the idle window's own.
                        self.idle_frames_per_second = (self.frames - f0 - 1) as f64 / wall;
                        state.actions.push(Action::TogglePause);
                        self.to(Phase::Wake, now);
                        self.start_waker();
                        self.wake_frames = (self.frames, Some(now));
                    }
                }
            }
            Phase::Wake => {
                let since = now.duration_since(self.epoch).as_nanos() as u64;
                let w = self.wake.load(Ordering::Relaxed);
                let ms = |ns: u64| ns as f64 * 1e-6;
                if std::mem::take(&mut self.wake_seen) {
                    // The pass after the woken one: the woken frame has been painted.
                    self.wake_to_painted_ms.push(ms(since.saturating_sub(w)));
                    self.wake.store(0, Ordering::Relaxed);
                } else if w != 0 && since >= w {
                    self.wake_to_pass_ms.push(ms(since - w));
                    self.wake_seen = true;
                    self.ctx.request_repaint();
                }
                if t >= MEASURE + 0.5 {
                    if let (f0, Some(t0)) = self.wake_frames {
                        self.wake_frames_per_second =
                            (self.frames - f0) as f64 / now.duration_since(t0).as_secs_f64();
                    }
                    self.to(Phase::Rendering, now);
                } else {
                    self.ctx
                        .request_repaint_after(Duration::from_secs_f64(MEASURE + 0.5 - t));
                }
            }
            Phase::Rendering => {
                self.rendering_ms.extend(interval);
                if t >= MEASURE {
                    state.actions.push(Action::TogglePause);
                    self.to(Phase::Paused, now);
                }
            }
            Phase::Paused => {
                // The first interval still holds the pause itself.
                if t > 0.2 {
                    self.paused_ms.extend(interval);
                    if self.paused_cpu.is_none() {
                        self.paused_cpu = Some((process_cpu_seconds(), self.paused_ms.len()));
                    }
                }
                if t >= MEASURE {
                    if let Some((c0, n0)) = self.paused_cpu {
                        let frames = (self.paused_ms.len() - n0).max(1);
                        self.paused_cpu_ms_per_frame =
                            (process_cpu_seconds() - c0) * 1000.0 / frames as f64;
                    }
                    state.actions.push(Action::TogglePause);
                    self.to(Phase::Settle, now);
                }
            }
            Phase::Settle => {
                if t >= 1.5 {
                    self.to(
                        Phase::Latency {
                            moved: None,
                            trial: 0,
                        },
                        now,
                    );
                }
            }
            Phase::Latency { moved: None, trial } => {
                // Move from rest: the full render has been running for a while.
                if t >= 1.0 && !renderer.is_moving() {
                    self.run_before = frame.map(|f| f.run).unwrap_or(0);
                    state
                        .camera
                        .orbit(if trial % 2 == 0 { 12.0 } else { -12.0 }, 0.0);
                    self.phase = Phase::Latency {
                        moved: Some(now),
                        trial,
                    };
                }
            }
            Phase::Latency {
                moved: Some(t0),
                trial,
            } => {
                if frame.is_some_and(|f| f.run != self.run_before && f.made > t0) {
                    self.latency_ms
                        .push(now.duration_since(t0).as_secs_f64() * 1000.0);
                    if trial + 1 >= TRIALS {
                        self.to(Phase::Drag, now);
                    } else {
                        self.to(
                            Phase::Latency {
                                moved: None,
                                trial: trial + 1,
                            },
                            now,
                        );
                    }
                } else if now.duration_since(t0) > Duration::from_secs(5) {
                    self.latency_ms.push(f64::INFINITY);
                    self.to(
                        Phase::Latency {
                            moved: None,
                            trial: trial + 1,
                        },
                        now,
                    );
                }
            }
            Phase::Drag => {
                if t > 0.1 {
                    self.drag_ms.extend(interval);
                }
                state.camera.orbit(2.0, 0.0);
                if let Some(f) = frame {
                    if f.a.seq != self.drag_last_seq {
                        self.drag_last_seq = f.a.seq;
                        self.drag_images += 1;
                    }
                }
                if t >= MEASURE {
                    self.to(Phase::Done, now);
                    self.write(state, renderer, t);
                }
            }
            Phase::Done => {}
        }
    }

    /// One step of the throughput comparison: even trials time the window's render, odd
    /// trials `bidirlab render` while the window's (finished) render leaves it idle.
    fn throughput(
        &mut self,
        state: &mut ViewerState,
        renderer: &Renderer,
        trial: u32,
        started: bool,
        now: Instant,
    ) {
        if trial.is_multiple_of(2) {
            if !started {
                // A fresh run limited to THROUGHPUT_SECONDS, started the way any settings
                // change starts one (the preview first, the full render 150 ms later). Each
                // trial's limit differs by a millisecond so that it is a change.
                state.persisted.limit = Limit::Time(THROUGHPUT_SECONDS + 1e-3 * trial as f64);
                self.trial_start = Some(TrialStart {
                    run_before: renderer.main_run(),
                    wall: now,
                    cpu: process_cpu_seconds(),
                    threads: thread_cpu(),
                    busy: machine_jiffies(),
                    frames: self.frames,
                });
                self.phase = Phase::Throughput {
                    trial,
                    started: true,
                };
                return;
            }
            let Some(s) = &self.trial_start else { return };
            let st = renderer.stats();
            if renderer.main_run() == s.run_before || renderer.is_moving() || !st.finished {
                if now.duration_since(s.wall).as_secs_f64() > THROUGHPUT_SECONDS * 4.0 + 10.0 {
                    self.errors
                        .push(format!("window trial {trial} did not finish"));
                    self.next_trial(state, trial, now);
                }
                return;
            }
            // The session's own figures, as the CLI prints them: samples over render time.
            let exact = renderer.main().stats();
            let wall = now.duration_since(s.wall).as_secs_f64();
            let threads = thread_cpu();
            let render_cpu: f64 = threads
                .iter()
                .filter(|(_, (n, _))| is_render_thread(n))
                .map(|(tid, (_, c))| c - s.threads.get(tid).map_or(0.0, |(_, c0)| *c0))
                .sum();
            let total = process_cpu_seconds() - s.cpu;
            self.window_trials.push(WindowTrial {
                samples_per_second: exact.samples_per_second(),
                spp: exact.spp,
                elapsed: exact.elapsed,
                display_cores: (total - render_cpu) / wall,
                render_cores: render_cpu / wall,
                machine_busy: busy_share(s.busy, machine_jiffies()),
                frames: self.frames - s.frames,
            });
            self.next_trial(state, trial, now);
        } else {
            match &self.child {
                None => {
                    let settings = renderer.main().settings().clone();
                    self.child = Some(Child {
                        rx: spawn_cli(&state.persisted.scene, &settings, self.ctx.clone()),
                        busy0: machine_jiffies(),
                    });
                }
                Some(c) => match c.rx.try_recv() {
                    Err(mpsc::TryRecvError::Empty) => {}
                    r => {
                        let busy = busy_share(c.busy0, machine_jiffies());
                        self.child = None;
                        match r {
                            Ok(Ok(line)) => match cli_samples_per_second(&line) {
                                Some(sps) => self.cli_trials.push(CliTrial {
                                    samples_per_second: sps,
                                    machine_busy: busy,
                                    line,
                                }),
                                None => self.errors.push(format!("no samples/s in: {line}")),
                            },
                            Ok(Err(e)) => self.errors.push(e),
                            Err(e) => self.errors.push(e.to_string()),
                        }
                        self.next_trial(state, trial, now);
                    }
                },
            }
        }
    }

    fn next_trial(&mut self, state: &mut ViewerState, trial: u32, now: Instant) {
        if trial + 1 >= 2 * TRIALS_THROUGHPUT {
            state.persisted.limit = Limit::None;
            self.to(Phase::Restore, now);
        } else {
            self.to(
                Phase::Throughput {
                    trial: trial + 1,
                    started: false,
                },
                now,
            );
        }
    }

    fn throughput_report(&self) -> serde_json::Value {
        let w: Vec<f64> = self
            .window_trials
            .iter()
            .map(|t| t.samples_per_second * 1e-6)
            .collect();
        let c: Vec<f64> = self
            .cli_trials
            .iter()
            .map(|t| t.samples_per_second * 1e-6)
            .collect();
        let pairs: Vec<f64> = w.iter().zip(&c).map(|(a, b)| a / b).collect();
        serde_json::json!({
            "seconds_each": THROUGHPUT_SECONDS,
            "window_msamples_per_s": w,
            "cli_msamples_per_s": c,
            "window_median": percentile(&w, 0.5),
            "cli_median": percentile(&c, 0.5),
            "window_over_cli": percentile(&w, 0.5) / percentile(&c, 0.5),
            "window_over_cli_each_pair": pairs,
            "window_trials": self.window_trials.iter().map(|t| serde_json::json!({
                "spp": t.spp,
                "render_seconds": t.elapsed,
                "display_cpu_cores": t.display_cores,
                "render_cpu_cores": t.render_cores,
                "machine_busy": t.machine_busy,
                "ui_passes": t.frames,
            })).collect::<Vec<_>>(),
            "cli_trials": self.cli_trials.iter().map(|t| serde_json::json!({
                "line": t.line,
                "machine_busy": t.machine_busy,
            })).collect::<Vec<_>>(),
        })
    }

    fn write(&mut self, state: &ViewerState, renderer: &Renderer, drag_seconds: f64) {
        if self.written {
            return;
        }
        self.written = true;
        let main = renderer.main();
        let settings = main.settings();
        let report = serde_json::json!({
            "scene": renderer.scene().name,
            "integrator": settings.integrator,
            "framebuffer": [settings.width, settings.height],
            "exposure": state.persisted.exposure,
            "render_throughput": self.throughput_report(),
            "idle_paused_process_cpu_percent_of_a_core": self.idle_cpu_percent,
            "idle_paused_frames_per_second": self.idle_frames_per_second,
            "wake_while_rendering": {
                "to_ui_pass": summary(&self.wake_to_pass_ms),
                "to_frame_painted": summary(&self.wake_to_painted_ms),
                "frames_per_second": self.wake_frames_per_second,
            },
            "frame_interval_rendering": summary(&self.rendering_ms),
            "frame_interval_paused": summary(&self.paused_ms),
            "frame_interval_dragging": summary(&self.drag_ms),
            "paused_process_cpu_ms_per_frame": self.paused_cpu_ms_per_frame,
            "ui_pass_rendering": summary(&self.pass_rendering),
            "ui_pass_paused": summary(&self.pass_paused),
            "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
            "load_average": std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim(),
            "camera_move_to_new_image_ms": {
                "trials": self.latency_ms,
                "median": percentile(&self.latency_ms, 0.5),
                "max": percentile(&self.latency_ms, 1.0),
            },
            "images_per_second_while_dragging": self.drag_images as f64 / drag_seconds,
            "errors": self.errors,
        });
        let text = serde_json::to_string_pretty(&report).unwrap_or_default();
        println!("{text}");
        if let Err(e) = crate::image_io::write_atomically(&self.out, text.as_bytes()) {
            eprintln!("error: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_cli_closing_line() {
        let line = "mis: 412 spp in 6.00 s, 2.845 M samples/s, 16.93 M rays/s, 0 dropped \
                    samples, peak memory 40 MiB -> /tmp/x.exr";
        assert_eq!(cli_samples_per_second(line), Some(2.845e6));
        assert_eq!(cli_samples_per_second("error: no such scene"), None);
    }
}
