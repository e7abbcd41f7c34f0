//! The display-path benchmark (`bidirlab view --bench FILE`): run inside the real window, it
//! measures frame intervals while both cores render and while paused, the delay from a camera
//! move to the first frame that shows the moved view, and the image rate during a continuous
//! drag. Figures go to stdout and, as JSON, to FILE.

use super::feed::Frame;
use super::sessions::Renderer;
use super::state::ViewerState;
use super::FrameClock;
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
    pub fn step(
        &mut self,
        state: &mut ViewerState,
        renderer: &Renderer,
        frame: Option<&Frame>,
        _clock: &FrameClock,
        now: Instant,
    ) {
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
                }
                if t >= MEASURE {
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
        let settings = renderer.main().settings();
        let report = serde_json::json!({
            "scene": renderer.scene().name,
            "integrator": settings.integrator,
            "framebuffer": [settings.width, settings.height],
            "exposure": state.persisted.exposure,
            "frame_interval_rendering": summary(&self.rendering_ms),
            "frame_interval_paused": summary(&self.paused_ms),
            "frame_interval_dragging": summary(&self.drag_ms),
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
