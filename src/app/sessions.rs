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
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, RwLock, RwLockReadGuard};
use std::time::{Duration, Instant};

/// How long settings must stay unchanged before the full-resolution render restarts.
pub const REST: Duration = Duration::from_millis(150);
/// What one preview pass should take (at the full render's rate on an idle machine), so a
/// moved view shows within the 50 ms target: the pass shares the cores with llvmpipe drawing
/// the frame of the move, and must be done before the next frame starts.
pub const PREVIEW_PASS: f64 = 0.005;
/// Passes a preview renders before it waits for the view to move again or rest.
const PREVIEW_SPP: u64 = 4;
/// A preview restart waits for the running preview's pass for at most this long, so a
/// continuous drag shows a stream of finished passes rather than none.
const PREVIEW_PATIENCE: Duration = Duration::from_millis(40);
/// Render-time slice of each comparison side before the other takes over.
const SLICE: f64 = 0.2;
/// How often the poller thread reads statistics (see [`Side`]).
const STATS_EVERY: Duration = Duration::from_millis(100);

/// Starts a session whose threads run at nice `nice` (+10 for full renders, so the UI thread
/// at nice 0 gets the core it asks for): Linux threads inherit the creator's niceness, so the
/// session is built on a short helper thread that sets its own priority first.
pub fn spawn_session(
    scene: Arc<Scene>,
    settings: RenderSettings,
    nice: i32,
) -> Result<RenderSession, String> {
    std::thread::Builder::new()
        .name("bidirlab-spawn".into())
        .spawn(move || {
            set_priority(nice);
            RenderSession::new(scene, settings)
        })
        .map_err(|e| format!("cannot start a render: {e}"))?
        .join()
        .map_err(|_| "the render failed to start".to_string())?
}

#[cfg(target_os = "linux")]
fn set_priority(nice: i32) {
    // SAFETY: setpriority on the calling thread (who = 0) only changes its nice value.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, nice);
    }
}

#[cfg(not(target_os = "linux"))]
fn set_priority(_: i32) {}

/// Niceness of full renders: below the UI, which must answer input while both cores render.
const RENDER_NICE: i32 = 10;
/// Niceness of the preview: the UI's own. Its passes are a few milliseconds and it runs only
/// while the view moves; at +10 it waited for llvmpipe to finish drawing a frame (both cores)
/// before its first pass, which put the moved image two frames after the move.
const PREVIEW_NICE: i32 = 0;

/// The preview's settings: the full ones at a resolution that renders a pass in about
/// [`PREVIEW_PASS`] at `samples_per_second`, and a few passes at most: the full render takes
/// over 150 ms after the view rests, and preview passes beyond the first few only took CPU from
/// the frames that show them.
pub fn preview_settings(full: &RenderSettings, samples_per_second: f64) -> RenderSettings {
    let pixels = (full.width as f64) * (full.height as f64);
    let budget = (samples_per_second * PREVIEW_PASS).max(1024.0);
    let factor = (pixels / budget).sqrt().ceil().clamp(1.0, 16.0) as u32;
    let mut s = full.clone();
    s.width = full.width.div_ceil(factor).max(1);
    s.height = full.height.div_ceil(factor).max(1);
    s.spp_limit = Some(PREVIEW_SPP);
    s.time_limit = None;
    s
}

/// One session, shared with a statistics poller thread. `RenderSession::stats` locks every
/// film band in turn and waits for the ones being rendered; with the render threads at a lower
/// priority and the machine busy, that wait reached a second in the benchmark. So the UI
/// thread never reads statistics itself: the poller does, and the UI takes its last copy.
struct Side {
    session: Arc<RwLock<RenderSession>>,
    run: u64,
    /// The poller's latest statistics of this run.
    stats: Stats,
    polled: Arc<Mutex<(u64, Stats)>>,
    /// Bumped by every restart, so statistics of an earlier run are not taken for this one.
    generation: Arc<AtomicU64>,
}

fn read(s: &RwLock<RenderSession>) -> RwLockReadGuard<'_, RenderSession> {
    s.read().unwrap_or_else(|e| e.into_inner())
}

impl Side {
    fn new(session: RenderSession, run: u64) -> Self {
        let stats = Stats {
            integrator: session.settings().integrator.clone(),
            ..Stats::default()
        };
        let side = Side {
            session: Arc::new(RwLock::new(session)),
            run,
            stats: stats.clone(),
            polled: Arc::new(Mutex::new((0, stats))),
            generation: Arc::new(AtomicU64::new(0)),
        };
        let (weak, polled, generation) = (
            Arc::downgrade(&side.session),
            side.polled.clone(),
            side.generation.clone(),
        );
        // Ends with the session (the weak reference no longer upgrades).
        let _ = std::thread::Builder::new()
            .name("bidirlab-stats".into())
            .spawn(move || loop {
                std::thread::sleep(STATS_EVERY);
                let Some(session) = weak.upgrade() else {
                    return;
                };
                let guard = read(&session);
                // Restarts happen under the write lock: the generation is stable while reading.
                let g = generation.load(Ordering::Relaxed);
                let st = guard.stats();
                drop(guard);
                *polled.lock().unwrap_or_else(|e| e.into_inner()) = (g, st);
            });
        side
    }

    fn get(&self) -> RwLockReadGuard<'_, RenderSession> {
        read(&self.session)
    }

    /// Restarts with `settings`; `Ok(false)` if the poller is reading just now (try again next
    /// frame rather than wait for it).
    fn restart(&mut self, settings: RenderSettings) -> Result<bool, String> {
        let mut guard = match self.session.try_write() {
            Ok(g) => g,
            Err(std::sync::TryLockError::WouldBlock) => return Ok(false),
            Err(std::sync::TryLockError::Poisoned(e)) => e.into_inner(),
        };
        guard.restart(settings)?;
        self.generation.fetch_add(1, Ordering::Relaxed);
        self.stats = Stats {
            integrator: guard.settings().integrator.clone(),
            ..Stats::default()
        };
        Ok(true)
    }

    /// Takes the poller's statistics if they are of the current run.
    fn refresh(&mut self) {
        let (g, st) = self
            .polled
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        if g == self.generation.load(Ordering::Relaxed) && st.integrator == self.stats.integrator {
            self.stats = st;
        }
    }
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
    /// Samples per second of the last full render, for sizing the preview.
    rate: f64,
}

impl Renderer {
    pub fn new(scene: Arc<Scene>, settings: RenderSettings) -> Result<Self, String> {
        let session = spawn_session(scene.clone(), settings, RENDER_NICE)?;
        Ok(Renderer {
            scene,
            main: Side::new(session, 1),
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
            rate: 1e6,
        })
    }

    pub fn scene(&self) -> &Arc<Scene> {
        &self.scene
    }

    pub fn main(&self) -> RwLockReadGuard<'_, RenderSession> {
        self.main.get()
    }

    pub fn b(&self) -> Option<RwLockReadGuard<'_, RenderSession>> {
        self.b.as_ref().map(|b| b.get())
    }

    pub fn main_run(&self) -> u64 {
        self.main.run
    }

    pub fn b_run(&self) -> Option<u64> {
        self.b.as_ref().map(|b| b.run)
    }

    /// The main render's statistics, as last read (a fraction of a second old).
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
    pub fn preview(&self) -> Option<(RwLockReadGuard<'_, RenderSession>, u64)> {
        let p = self.preview.as_ref()?;
        (self.pending.is_some() || self.filling).then(|| (p.get(), p.run))
    }

    fn run_id(&mut self) -> u64 {
        self.next_run += 1;
        self.next_run - 1
    }

    /// Replaces the scene: every session restarts on it.
    pub fn set_scene(&mut self, scene: Arc<Scene>, settings: RenderSettings) -> Result<(), String> {
        self.main
            .session
            .write()
            .unwrap_or_else(|e| e.into_inner())
            .set_scene(scene.clone(), settings)?;
        self.main.generation.fetch_add(1, Ordering::Relaxed);
        let integrator = self.main.get().settings().integrator.clone();
        self.main.stats = Stats {
            integrator,
            ..Stats::default()
        };
        self.scene = scene;
        self.main.run = self.run_id();
        self.preview = None;
        self.b = None;
        self.pending = None;
        self.failed = None;
        self.filling = false;
        Ok(())
    }

    pub fn set_paused(&mut self, paused: bool) {
        self.user_paused = paused;
        if paused {
            self.main.get().pause();
            if let Some(b) = &self.b {
                b.get().pause();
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
        self.refresh_stats();
        let stale = want != self.main.get().settings() && self.failed.as_ref() != Some(want);
        if !stale {
            self.pending = None;
        } else if self.pending.as_ref() != Some(want) {
            self.pending = Some(want.clone());
            self.last_change = now;
            self.preview_dirty = true;
            self.main.get().pause();
            if let Some(b) = &self.b {
                b.get().pause();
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
                match self.main.restart(want.clone()) {
                    Ok(false) => return result, // the poller is reading: next frame
                    Ok(true) => {
                        self.main.run = self.run_id();
                        self.filling = self.preview.is_some();
                        self.failed = None;
                        // Equal time: a comparison starts both sides together.
                        if let Some(b) = &mut self.b {
                            let s = b.get().settings().clone();
                            if matches!(b.restart(s), Ok(true)) {
                                b.run = self.next_run;
                                self.next_run += 1;
                            }
                        }
                    }
                    Err(e) => {
                        self.failed = Some(want);
                        result = Err(e);
                    }
                }
                self.pending = None;
                self.preview_dirty = false;
                if let Some(p) = &self.preview {
                    p.get().pause();
                }
            }
        }
        if self.pending.is_none() {
            if let Err(e) = self.follow_b(want_b) {
                result = Err(e);
            }
        }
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
            if p.get().settings() == &ps {
                self.preview_dirty = false;
                return Ok(());
            }
            if p.stats.spp < 1 && now.duration_since(self.preview_started) < PREVIEW_PATIENCE {
                return Ok(()); // try again next frame
            }
        }
        let run = self.next_run;
        match &mut self.preview {
            Some(p) => {
                if !p.restart(ps)? {
                    return Ok(());
                }
                p.run = run;
            }
            None => {
                let session = spawn_session(self.scene.clone(), ps, PREVIEW_NICE)?;
                self.preview = Some(Side::new(session, run));
            }
        }
        self.next_run += 1;
        self.preview_dirty = false;
        self.preview_started = now;
        Ok(())
    }

    fn follow_b(&mut self, want_b: Option<&RenderSettings>) -> Result<(), String> {
        let Some(w) = want_b else {
            self.b = None;
            return Ok(());
        };
        if self.failed.as_ref() == Some(w) {
            return Ok(());
        }
        match &mut self.b {
            Some(b) if b.get().settings() == w => return Ok(()),
            Some(b) => match b.restart(w.clone()) {
                Ok(false) => return Ok(()),
                Ok(true) => {
                    b.run = self.next_run;
                    self.next_run += 1;
                }
                Err(e) => {
                    self.failed = Some(w.clone());
                    return Err(e);
                }
            },
            None => {
                let session = spawn_session(self.scene.clone(), w.clone(), RENDER_NICE)
                    .inspect_err(|_| self.failed = Some(w.clone()))?;
                let run = self.run_id();
                self.b = Some(Side::new(session, run));
            }
        }
        // A fresh comparison: both sides start from zero time.
        let s = self.main.get().settings().clone();
        if matches!(self.main.restart(s), Ok(true)) {
            self.main.run = self.run_id();
        }
        Ok(())
    }

    fn refresh_stats(&mut self) {
        self.main.refresh();
        if self.main.stats.elapsed > 0.3
            && self.main.stats.samples_per_second() > 0.0
            && self.b.is_none()
        {
            self.rate = self.main.stats.samples_per_second();
        }
        for side in [self.preview.as_mut(), self.b.as_mut()]
            .into_iter()
            .flatten()
        {
            side.refresh();
        }
    }

    /// Which session renders now: none while paused or moving; with B, the side behind in
    /// render time (by more than a slice, so they do not swap every frame).
    fn schedule(&mut self) {
        if self.user_paused || self.pending.is_some() {
            return;
        }
        let Some(b) = &mut self.b else {
            let m = self.main.get();
            if m.is_paused() {
                m.resume();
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
            self.main.get().pause();
            b.get().resume();
        } else {
            b.get().pause();
            self.main.get().resume();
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
