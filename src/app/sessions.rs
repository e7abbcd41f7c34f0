//! The viewer's hold on the render core: the main session, a low-resolution preview session
//! for views being moved to, and comparison side B. Nothing here renders; it only decides which
//! session runs when, from the settings the UI state asks for:
//!
//! - a settings change (camera, integrator, parameter, size) restarts the *preview* at once at
//!   a resolution whose pass takes about [`PREVIEW_PASS`], and pauses the full render;
//! - once the settings have rested for [`REST`], the full render restarts with them (the feed
//!   fills its first pass from the preview), and the preview pauses;
//! - when comparing, A and B take turns in slices so each gets the same render time.
//!
//! Render threads run at a lower priority than the window (see [`spawn_session`]): on two
//! cores, software rasterisation competes with them, and the UI must answer input at once.

use crate::scene::Scene;
use crate::session::{RenderSession, RenderSettings, Stats};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long settings must stay unchanged before the full-resolution render restarts.
pub const REST: Duration = Duration::from_millis(150);
/// What one preview pass should take, so a moved view shows within the 50 ms target.
pub const PREVIEW_PASS: f64 = 0.015;
/// A preview restart waits for the running preview's pass for at most this long, so a
/// continuous drag shows a stream of finished passes rather than none.
const PREVIEW_PATIENCE: Duration = Duration::from_millis(40);
/// Render-time slice of each comparison side before the other takes over.
const SLICE: f64 = 0.2;
/// How often statistics are read (each read locks every band in turn).
const STATS_EVERY: Duration = Duration::from_millis(50);

/// Starts a session whose threads run at nice +10, so the UI thread (nice 0) gets the core it
/// asks for: Linux threads inherit the creator's niceness, so the session is built on a short
/// helper thread that lowers its own priority first.
pub fn spawn_session(scene: Arc<Scene>, settings: RenderSettings) -> Result<RenderSession, String> {
    std::thread::Builder::new()
        .name("bidirlab-spawn".into())
        .spawn(move || {
            lower_priority();
            RenderSession::new(scene, settings)
        })
        .map_err(|e| format!("cannot start a render: {e}"))?
        .join()
        .map_err(|_| "the render failed to start".to_string())?
}

#[cfg(target_os = "linux")]
fn lower_priority() {
    // SAFETY: setpriority on the calling thread (who = 0) only changes its nice value.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, 10);
    }
}

#[cfg(not(target_os = "linux"))]
fn lower_priority() {}

/// The preview's settings: the full ones at a resolution that renders a pass in about
/// [`PREVIEW_PASS`] at `samples_per_second`, and a modest spp cap.
pub fn preview_settings(full: &RenderSettings, samples_per_second: f64) -> RenderSettings {
    let pixels = (full.width as f64) * (full.height as f64);
    let budget = (samples_per_second * PREVIEW_PASS).max(1024.0);
    let factor = (pixels / budget).sqrt().ceil().clamp(1.0, 16.0) as u32;
    let mut s = full.clone();
    s.width = full.width.div_ceil(factor).max(1);
    s.height = full.height.div_ceil(factor).max(1);
    s.spp_limit = Some(256);
    s.time_limit = None;
    s
}

struct Side {
    session: RenderSession,
    run: u64,
    stats: Stats,
}

pub struct Renderer {
    scene: Arc<Scene>,
    main: Side,
    preview: Option<Side>,
    preview_started: Instant,
    b: Option<Side>,
    next_run: u64,
    /// Settings asked for but not yet given to the main render (the view is moving).
    pending: Option<RenderSettings>,
    /// The preview is behind `pending` (its restart waits for a pass, see PREVIEW_PATIENCE).
    preview_dirty: bool,
    last_change: Instant,
    /// Settings that failed to start, so they are not retried every frame.
    failed: Option<RenderSettings>,
    /// Main still needs the preview to fill its first pass.
    filling: bool,
    running_b: bool,
    user_paused: bool,
    stats_at: Instant,
    /// Samples per second of the last full render, for sizing the preview.
    rate: f64,
}

impl Renderer {
    pub fn new(scene: Arc<Scene>, settings: RenderSettings) -> Result<Self, String> {
        let session = spawn_session(scene.clone(), settings)?;
        let stats = session.stats();
        Ok(Renderer {
            scene,
            main: Side {
                session,
                run: 1,
                stats,
            },
            preview: None,
            preview_started: Instant::now(),
            b: None,
            next_run: 2,
            pending: None,
            preview_dirty: false,
            last_change: Instant::now(),
            failed: None,
            filling: false,
            running_b: false,
            user_paused: false,
            stats_at: Instant::now(),
            rate: 1e6,
        })
    }

    pub fn scene(&self) -> &Arc<Scene> {
        &self.scene
    }

    pub fn main(&self) -> &RenderSession {
        &self.main.session
    }

    pub fn b(&self) -> Option<&RenderSession> {
        self.b.as_ref().map(|b| &b.session)
    }

    pub fn main_run(&self) -> u64 {
        self.main.run
    }

    pub fn b_run(&self) -> Option<u64> {
        self.b.as_ref().map(|b| b.run)
    }

    pub fn stats(&self) -> &Stats {
        &self.main.stats
    }

    pub fn stats_b(&self) -> Option<&Stats> {
        self.b.as_ref().map(|b| &b.stats)
    }

    /// The view is moving (or settings just changed): the full render shows an old view.
    pub fn is_moving(&self) -> bool {
        self.pending.is_some()
    }

    /// The preview to show (while moving) or to fill the main render's first pass from.
    pub fn preview(&self) -> Option<(&RenderSession, u64)> {
        let p = self.preview.as_ref()?;
        (self.pending.is_some() || self.filling).then_some((&p.session, p.run))
    }

    fn run_id(&mut self) -> u64 {
        self.next_run += 1;
        self.next_run - 1
    }

    /// Replaces the scene: every session restarts on it.
    pub fn set_scene(&mut self, scene: Arc<Scene>, settings: RenderSettings) -> Result<(), String> {
        self.main.session.set_scene(scene.clone(), settings)?;
        self.scene = scene;
        self.main.run = self.run_id();
        self.preview = None;
        self.b = None;
        self.pending = None;
        self.failed = None;
        self.filling = false;
        self.refresh_stats(true);
        Ok(())
    }

    pub fn set_paused(&mut self, paused: bool) {
        self.user_paused = paused;
        if paused {
            self.main.session.pause();
            if let Some(b) = &self.b {
                b.session.pause();
            }
        }
    }

    /// One step per UI frame: follows `want` (and `want_b` when comparing). Returns an error
    /// to show once when settings could not start; the current render is kept then.
    pub fn update(
        &mut self,
        want: &RenderSettings,
        want_b: Option<&RenderSettings>,
        now: Instant,
    ) -> Result<(), String> {
        let mut result = Ok(());
        let stale = want != self.main.session.settings() && self.failed.as_ref() != Some(want);
        if !stale {
            self.pending = None;
        } else if self.pending.as_ref() != Some(want) {
            self.pending = Some(want.clone());
            self.last_change = now;
            self.preview_dirty = true;
            self.main.session.pause();
            if let Some(b) = &self.b {
                b.session.pause();
            }
        }
        if self.preview_dirty {
            if let Some(want) = self.pending.clone() {
                if let Err(e) = self.restart_preview(&want, now) {
                    result = Err(e);
                }
            } else {
                self.preview_dirty = false;
            }
        }
        if let Some(want) = self.pending.clone() {
            if now.duration_since(self.last_change) >= REST {
                match self.main.session.restart(want.clone()) {
                    Ok(()) => {
                        self.main.run = self.run_id();
                        self.filling = self.preview.is_some();
                        self.failed = None;
                    }
                    Err(e) => {
                        self.failed = Some(want);
                        result = Err(e);
                    }
                }
                self.pending = None;
                self.preview_dirty = false;
                if let Some(p) = &self.preview {
                    p.session.pause();
                }
                self.refresh_stats(true);
            }
        }
        if self.pending.is_none() {
            if let Err(e) = self.follow_b(want_b) {
                result = Err(e);
            }
        }
        self.refresh_stats(false);
        if self.filling && self.main.stats.spp >= 1 {
            self.filling = false;
        }
        self.schedule();
        result
    }

    /// Restarts the preview on `want`'s view, unless its current pass is young and unfinished.
    fn restart_preview(&mut self, want: &RenderSettings, now: Instant) -> Result<(), String> {
        let ps = preview_settings(want, self.rate);
        if let Some(p) = &self.preview {
            if p.session.settings() == &ps {
                self.preview_dirty = false;
                return Ok(());
            }
            let done = p.session.film().min_passes() >= 1;
            if !done && now.duration_since(self.preview_started) < PREVIEW_PATIENCE {
                return Ok(()); // try again next frame
            }
        }
        self.preview_dirty = false;
        self.preview_started = now;
        let run = self.run_id();
        match &mut self.preview {
            Some(p) => {
                p.session.restart(ps)?;
                p.run = run;
            }
            None => {
                let session = spawn_session(self.scene.clone(), ps)?;
                let stats = session.stats();
                self.preview = Some(Side {
                    session,
                    run,
                    stats,
                });
            }
        }
        Ok(())
    }

    fn follow_b(&mut self, want_b: Option<&RenderSettings>) -> Result<(), String> {
        match (want_b, &mut self.b) {
            (None, _) => self.b = None,
            (Some(w), Some(b)) if b.session.settings() == w => {}
            (Some(w), Some(b)) => {
                if self.failed.as_ref() == Some(w) {
                    return Ok(());
                }
                if let Err(e) = b.session.restart(w.clone()) {
                    self.failed = Some(w.clone());
                    return Err(e);
                }
                b.run = self.next_run;
                self.next_run += 1;
                // A fresh comparison: both sides start from zero time.
                if self.main.stats.elapsed > 0.0 {
                    let s = self.main.session.settings().clone();
                    self.main.session.restart(s)?;
                    self.main.run = self.run_id();
                }
            }
            (Some(w), None) => {
                if self.failed.as_ref() == Some(w) {
                    return Ok(());
                }
                let session = spawn_session(self.scene.clone(), w.clone())
                    .inspect_err(|_| self.failed = Some(w.clone()))?;
                let stats = session.stats();
                let run = self.run_id();
                self.b = Some(Side {
                    session,
                    run,
                    stats,
                });
                let s = self.main.session.settings().clone();
                self.main.session.restart(s)?;
                self.main.run = self.run_id();
            }
        }
        Ok(())
    }

    fn refresh_stats(&mut self, now: bool) {
        if !now && self.stats_at.elapsed() < STATS_EVERY {
            return;
        }
        self.stats_at = Instant::now();
        self.main.stats = self.main.session.stats();
        if self.main.stats.elapsed > 0.3
            && self.main.stats.samples_per_second() > 0.0
            && self.b.is_none()
        {
            self.rate = self.main.stats.samples_per_second();
        }
        if let Some(b) = &mut self.b {
            b.stats = b.session.stats();
        }
    }

    /// Which session renders now: none while paused or moving; with B, the side behind in
    /// render time (by more than a slice, so they do not swap every frame).
    fn schedule(&mut self) {
        if self.user_paused || self.pending.is_some() {
            return;
        }
        let Some(b) = &mut self.b else {
            if self.main.session.is_paused() {
                self.main.session.resume();
            }
            return;
        };
        let (ta, tb) = (self.main.stats.elapsed, b.stats.elapsed);
        let (fa, fb) = (self.main.stats.finished, b.stats.finished);
        if fb || (!fa && self.running_b && tb - ta > SLICE) {
            self.running_b = false;
        } else if fa || (!self.running_b && ta - tb > SLICE) {
            self.running_b = true;
        }
        if self.running_b {
            self.main.session.pause();
            b.session.resume();
        } else {
            b.session.pause();
            self.main.session.resume();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preview_pass_fits_the_budget() {
        let full = RenderSettings::new("mis", 1024, 1024);
        let p = preview_settings(&full, 2e6);
        let pass = (p.width * p.height) as f64 / 2e6;
        assert!(
            pass <= PREVIEW_PASS * 1.05 && p.width < 1024,
            "{}×{}: {pass}",
            p.width,
            p.height
        );
        let tiny = preview_settings(&RenderSettings::new("mis", 16, 16), 2e6);
        assert_eq!((tiny.width, tiny.height), (16, 16));
    }
}
