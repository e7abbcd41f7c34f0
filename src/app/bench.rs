//! The display-path benchmark (`bidirlab view --bench FILE`): run inside the real window, it
//! measures frame intervals while both cores render and while paused, the delay from a camera
//! move to the first frame that shows the moved view, and the image rate during a continuous
//! drag. Figures go to stdout and, as JSON, to FILE.

use super::feed::Frame;
use super::sessions::Renderer;
use super::state::ViewerState;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Warmup,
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

pub struct Bench {
    out: PathBuf,
    phase: Phase,
    since: Instant,
    frames: Vec<f64>,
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

impl Bench {
    pub fn new(out: PathBuf) -> Self {
        Bench {
            out,
            phase: Phase::Warmup,
            since: Instant::now(),
            frames: Vec::new(),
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
        }
    }

    pub fn done(&self) -> bool {
        self.phase == Phase::Done
    }

    fn to(&mut self, phase: Phase, now: Instant) {
        self.phase = phase;
        self.since = now;
        self.frames.clear();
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
                    self.to(Phase::Rendering, now);
                }
            }
            Phase::Rendering => {
                self.rendering_ms.extend(interval);
                if t >= MEASURE {
                    state.actions.push(super::state::Action::TogglePause);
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
                    state.actions.push(super::state::Action::TogglePause);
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
                if let Some(f) = frame.filter(|f| f.run != self.run_before && f.made > t0) {
                    let _ = f;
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
        });
        let text = serde_json::to_string_pretty(&report).unwrap_or_default();
        println!("{text}");
        if let Err(e) = crate::image_io::write_atomically(&self.out, text.as_bytes()) {
            eprintln!("error: {e}");
        }
    }
}
