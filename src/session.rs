//! The progressive render session the viewer and the command line drive: it renders pass after
//! pass on a background thread (bands spread over its own thread pool), reports statistics,
//! hands out snapshots of any layer at any time, and stops or restarts within one band's work.

use crate::camera::Camera;
use crate::film::{Film, LayerImage};
use crate::integrators;
use crate::integrators::path::sampler_kind;
use crate::pass::PassTotals;
use crate::render::{render_pass, PassContext};
use crate::scene::Scene;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub integrator: String,
    /// `--param KEY=VALUE` pairs; validated against the integrator's declaration.
    pub params: Vec<(String, String)>,
    pub width: u32,
    pub height: u32,
    pub seed: u64,
    /// Render threads; 0 means one per core.
    pub threads: usize,
    /// Overrides the scene's camera (the viewer's moved camera).
    pub camera: Option<Camera>,
    pub spp_limit: Option<u64>,
    /// Seconds of rendering (paused time excluded).
    pub time_limit: Option<f64>,
}

impl RenderSettings {
    pub fn new(integrator: &str, width: u32, height: u32) -> Self {
        RenderSettings {
            integrator: integrator.to_string(),
            params: Vec::new(),
            width,
            height,
            seed: 0,
            threads: 0,
            camera: None,
            spp_limit: None,
            time_limit: None,
        }
    }

    pub fn with_param(mut self, key: &str, value: &str) -> Self {
        self.params.retain(|(k, _)| k != key);
        self.params.push((key.to_string(), value.to_string()));
        self
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stats {
    pub integrator: String,
    /// Samples per pixel every pixel has.
    pub spp: u64,
    /// Seconds spent rendering (paused time excluded).
    pub elapsed: f64,
    pub samples: u64,
    /// Light sub-paths (photons, VPL paths) traced by the light phases.
    pub light_paths: u64,
    /// Seconds of the light phases' tracing, of merge-grid and photon-map builds, and of
    /// adding splats to the film (the rest of `elapsed` is the camera phases).
    pub light_seconds: f64,
    pub build_seconds: f64,
    pub splat_seconds: f64,
    pub closest_rays: u64,
    pub shadow_rays: u64,
    /// Samples rejected for a NaN or infinite value.
    pub dropped: u64,
    pub paused: bool,
    /// The spp or time limit was reached.
    pub finished: bool,
}

impl Stats {
    pub fn samples_per_second(&self) -> f64 {
        if self.elapsed > 0.0 {
            self.samples as f64 / self.elapsed
        } else {
            0.0
        }
    }

    pub fn light_paths_per_second(&self) -> f64 {
        if self.elapsed > 0.0 {
            self.light_paths as f64 / self.elapsed
        } else {
            0.0
        }
    }

    pub fn rays_per_second(&self) -> f64 {
        if self.elapsed > 0.0 {
            (self.closest_rays + self.shadow_rays) as f64 / self.elapsed
        } else {
            0.0
        }
    }
}

/// How long [`RenderSession::stop`] waits for the render thread before leaving it behind. A
/// pass honours a stop within one band (or one chunk of 64 light paths); this bound only
/// matters if that promise breaks, and then a stop must still return.
pub const STOP_GRACE: Duration = Duration::from_secs(30);

/// Why [`RenderSession::wait`] or [`RenderSession::wait_timeout`] returned before the render
/// thread ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaitError {
    /// The render has neither an spp nor a time limit: it goes on until stopped.
    NoLimit,
    /// The render is paused, and nothing can resume it while the caller waits on it.
    Paused,
    /// The timeout passed first; the render goes on.
    TimedOut,
}

impl std::fmt::Display for WaitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            WaitError::NoLimit => {
                "the render has no spp or time limit, so waiting for its end would never return"
            }
            WaitError::Paused => "the render is paused, so waiting for its end would never return",
            WaitError::TimedOut => "the render did not end within the time given",
        })
    }
}

impl std::error::Error for WaitError {}

struct RunState {
    cancel: AtomicBool,
    paused: AtomicBool,
    finished: AtomicBool,
    /// True while a pass is running: a pause has taken effect once it is false.
    busy: AtomicBool,
    /// Passes started (or resumed after a pause): tells a caller that rendering has restarted.
    starts: AtomicU64,
    elapsed_nanos: AtomicU64,
    /// When the pass now running started: `stats` adds its time so far, so rates are right
    /// in the middle of a long pass too.
    pass_started: std::sync::Mutex<Option<Instant>>,
    totals: PassTotals,
}

struct Run {
    settings: RenderSettings,
    film: Arc<Film>,
    state: Arc<RunState>,
    thread: Option<JoinHandle<()>>,
}

pub struct RenderSession {
    scene: Arc<Scene>,
    pool: Arc<rayon::ThreadPool>,
    pool_threads: usize,
    run: Run,
}

fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn make_pool(threads: usize) -> Result<Arc<rayon::ThreadPool>, String> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("bidirlab-render-{i}"))
        .build()
        .map(Arc::new)
        .map_err(|e| format!("cannot start render threads: {e}"))
}

impl RenderSession {
    /// Validates the settings and starts rendering at once.
    pub fn new(scene: Arc<Scene>, settings: RenderSettings) -> Result<Self, String> {
        let pool_threads = settings.threads;
        let pool = make_pool(pool_threads)?;
        let run = Self::start_run(&scene, &pool, settings)?;
        Ok(RenderSession {
            scene,
            pool,
            pool_threads,
            run,
        })
    }

    /// Everything that can make `settings` unusable, checked before anything is stopped.
    pub fn validate(settings: &RenderSettings) -> Result<(), String> {
        let ok = |n: u32| (1..=16384).contains(&n);
        if !ok(settings.width) || !ok(settings.height) {
            return Err(format!(
                "image size {}×{} must be within 1..16384",
                settings.width, settings.height
            ));
        }
        if settings.time_limit.is_some_and(|t| !(t >= 0.0)) {
            return Err("the time limit must be a non-negative number of seconds".into());
        }
        integrators::create(&settings.integrator, &settings.params).map(|_| ())
    }

    fn start_run(
        scene: &Arc<Scene>,
        pool: &Arc<rayon::ThreadPool>,
        settings: RenderSettings,
    ) -> Result<Run, String> {
        Self::validate(&settings)?;
        let (integrator, values) = integrators::create(&settings.integrator, &settings.params)?;
        let film = Arc::new(Film::new(
            settings.width,
            settings.height,
            integrator.layers(),
        ));
        let state = Arc::new(RunState {
            cancel: AtomicBool::new(false),
            paused: AtomicBool::new(false),
            finished: AtomicBool::new(false),
            busy: AtomicBool::new(false),
            starts: AtomicU64::new(0),
            elapsed_nanos: AtomicU64::new(0),
            pass_started: std::sync::Mutex::new(None),
            totals: PassTotals::default(),
        });
        let (scene, pool, film2, state2) =
            (scene.clone(), pool.clone(), film.clone(), state.clone());
        let sampler = sampler_kind(&values);
        let camera = settings.camera.unwrap_or(scene.camera);
        let (seed, spp_limit, time_limit) =
            (settings.seed, settings.spp_limit, settings.time_limit);
        let thread = std::thread::Builder::new()
            .name("bidirlab-session".into())
            .spawn(move || {
                let ctx = PassContext {
                    scene: &scene,
                    integrator: integrator.as_ref(),
                    camera,
                    sampler,
                    seed,
                };
                // Looked at before each band: a cancel, a pause or the time limit ends a pass
                // early (the bands already done keep their extra sample).
                let over_time = || {
                    time_limit.is_some_and(|t| {
                        let running =
                            lock(&state2.pass_started).map_or(0.0, |t0| t0.elapsed().as_secs_f64());
                        state2.elapsed_nanos.load(Ordering::Relaxed) as f64 * 1e-9 + running >= t
                    })
                };
                let stop = || {
                    state2.cancel.load(Ordering::Relaxed)
                        || state2.paused.load(Ordering::Relaxed)
                        || over_time()
                };
                let mut pass = 0u64;
                while !state2.cancel.load(Ordering::Relaxed) {
                    if state2.paused.load(Ordering::Relaxed) {
                        // `resume` unparks this thread, so rendering restarts at once.
                        std::thread::park_timeout(Duration::from_millis(5));
                        continue;
                    }
                    let elapsed = state2.elapsed_nanos.load(Ordering::Relaxed) as f64 * 1e-9;
                    if spp_limit.is_some_and(|n| pass >= n)
                        || time_limit.is_some_and(|t| elapsed >= t)
                    {
                        state2.finished.store(true, Ordering::Relaxed);
                        break;
                    }
                    // Busy before looking at the pause flag once more (both SeqCst): either
                    // `pause_and_wait` sees busy and waits, or this thread sees the pause.
                    state2.busy.store(true, Ordering::SeqCst);
                    if state2.paused.load(Ordering::SeqCst) {
                        state2.busy.store(false, Ordering::SeqCst);
                        continue;
                    }
                    state2.starts.fetch_add(1, Ordering::SeqCst);
                    let t0 = Instant::now();
                    *lock(&state2.pass_started) = Some(t0);
                    let done =
                        pool.install(|| render_pass(&ctx, &film2, pass, &stop, &state2.totals));
                    {
                        // Under the lock, so `stats` never counts this pass twice or not at all.
                        let mut started = lock(&state2.pass_started);
                        state2
                            .elapsed_nanos
                            .fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
                        *started = None;
                    }
                    state2.busy.store(false, Ordering::SeqCst);
                    if done {
                        pass += 1;
                    }
                }
                crate::memory::release_kept();
            })
            .map_err(|e| format!("cannot start the session thread: {e}"))?;
        Ok(Run {
            settings,
            film,
            state,
            thread: Some(thread),
        })
    }

    pub fn scene(&self) -> &Arc<Scene> {
        &self.scene
    }

    pub fn settings(&self) -> &RenderSettings {
        &self.run.settings
    }

    /// Stops the current render (within one band's work) and starts anew with `settings`.
    /// On invalid settings the current render is kept and the error returned.
    pub fn restart(&mut self, settings: RenderSettings) -> Result<(), String> {
        Self::validate(&settings)?;
        let pool = if settings.threads != self.pool_threads {
            make_pool(settings.threads)?
        } else {
            self.pool.clone()
        };
        self.stop();
        self.pool = pool;
        self.pool_threads = settings.threads;
        self.run = Self::start_run(&self.scene, &self.pool, settings)?;
        Ok(())
    }

    /// Replaces the scene and restarts (invalid settings keep the current scene and render).
    pub fn set_scene(&mut self, scene: Arc<Scene>, settings: RenderSettings) -> Result<(), String> {
        Self::validate(&settings)?;
        self.stop();
        self.scene = scene;
        self.restart(settings)
    }

    /// Cancels the render and waits for its thread (at most one band's work). Should the
    /// thread not end within [`STOP_GRACE`], it is left to finish on its own (it holds only its
    /// own film and the scene, shared), and this returns all the same.
    pub fn stop(&mut self) {
        self.run.state.cancel.store(true, Ordering::Relaxed);
        if let Some(t) = self.run.thread.take() {
            if wait_until(|| t.is_finished(), Some(STOP_GRACE)) {
                let _ = t.join();
            } else {
                eprintln!(
                    "warning: a render thread did not stop within {} s; it was left to end on its own",
                    STOP_GRACE.as_secs()
                );
            }
        }
    }

    pub fn pause(&self) {
        self.run.state.paused.store(true, Ordering::Relaxed);
    }

    /// Pauses and returns once no pass is running (at most one band's work later): the film
    /// is settled and `stats().elapsed` counts exactly the render time behind a snapshot taken
    /// now. Used by checkpoints that must not cost render time (`converge`). False if the pass
    /// did not settle within [`STOP_GRACE`] (the pause stays asked for).
    pub fn pause_and_wait(&self) -> bool {
        self.run.state.paused.store(true, Ordering::SeqCst);
        let running = || self.run.thread.as_ref().is_some_and(|t| !t.is_finished());
        wait_until(
            || !(self.run.state.busy.load(Ordering::SeqCst) && running()),
            Some(STOP_GRACE),
        )
    }

    /// How many times a pass has started, counting a pass resumed after a pause anew: once it
    /// has moved on from its value at a `resume`, rendering is under way again.
    pub fn pass_starts(&self) -> u64 {
        self.run.state.starts.load(Ordering::SeqCst)
    }

    pub fn resume(&self) {
        self.run.state.paused.store(false, Ordering::SeqCst);
        if let Some(t) = &self.run.thread {
            t.thread().unpark();
        }
    }

    pub fn is_paused(&self) -> bool {
        self.run.state.paused.load(Ordering::Relaxed)
    }

    /// Blocks until the render thread ends: the spp or time limit reached, or the render
    /// stopped or failed (`is_finished` tells which). A render that can never end while the
    /// caller waits, one with no limit or one paused, is an error at once rather than a hang.
    pub fn wait(&mut self) -> Result<(), WaitError> {
        self.wait_for(None)
    }

    /// [`RenderSession::wait`] for at most `timeout`; [`WaitError::TimedOut`] leaves the
    /// render running.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Result<(), WaitError> {
        self.wait_for(Some(timeout))
    }

    fn wait_for(&mut self, timeout: Option<Duration>) -> Result<(), WaitError> {
        let Some(t) = self.run.thread.take() else {
            return Ok(());
        };
        let settings = &self.run.settings;
        let error = if t.is_finished() {
            None
        } else if settings.spp_limit.is_none() && settings.time_limit.is_none() {
            Some(WaitError::NoLimit)
        } else if self.is_paused() {
            Some(WaitError::Paused)
        } else if !wait_until(|| t.is_finished(), timeout) {
            Some(WaitError::TimedOut)
        } else {
            None
        };
        match error {
            Some(e) => {
                self.run.thread = Some(t);
                Err(e)
            }
            None => {
                let _ = t.join();
                Ok(())
            }
        }
    }

    pub fn is_finished(&self) -> bool {
        self.run.state.finished.load(Ordering::Relaxed)
    }

    /// True while the render thread is alive (false once finished, stopped, or failed).
    pub fn is_running(&self) -> bool {
        self.run.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    pub fn stats(&self) -> Stats {
        let s = &self.run.state;
        let elapsed = {
            let started = lock(&s.pass_started);
            let running = started.map_or(0.0, |t| t.elapsed().as_secs_f64());
            s.elapsed_nanos.load(Ordering::Relaxed) as f64 * 1e-9 + running
        };
        Stats {
            integrator: self.run.settings.integrator.clone(),
            spp: self.run.film.min_passes(),
            elapsed,
            samples: s.totals.samples.load(Ordering::Relaxed),
            light_paths: s.totals.light_paths.load(Ordering::Relaxed),
            light_seconds: s.totals.light_nanos.load(Ordering::Relaxed) as f64 * 1e-9,
            build_seconds: s.totals.build_nanos.load(Ordering::Relaxed) as f64 * 1e-9,
            splat_seconds: s.totals.splat_nanos.load(Ordering::Relaxed) as f64 * 1e-9,
            closest_rays: s.totals.closest_rays.load(Ordering::Relaxed),
            shadow_rays: s.totals.shadow_rays.load(Ordering::Relaxed),
            dropped: self.run.film.dropped(),
            paused: self.is_paused(),
            finished: self.is_finished(),
        }
    }

    pub fn layer_names(&self) -> Vec<String> {
        self.run.film.layer_names().to_vec()
    }

    /// The current mean of layer `layer` (0 is the image).
    pub fn snapshot(&self, layer: usize) -> LayerImage {
        self.run
            .film
            .snapshot(layer.min(self.run.film.layer_names().len() - 1))
    }

    pub fn film(&self) -> &Arc<Film> {
        &self.run.film
    }
}

/// Polls `done` until it holds (true) or `timeout` passes (false). std's `JoinHandle` has no
/// timed join; a millisecond's poll is far below a band's work.
fn wait_until(mut done: impl FnMut() -> bool, timeout: Option<Duration>) -> bool {
    let start = Instant::now();
    loop {
        if done() {
            return true;
        }
        if timeout.is_some_and(|limit| start.elapsed() >= limit) {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

impl Drop for RenderSession {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Renders to completion on the calling thread's behalf: the one-call form used by tests and
/// the command line.
pub fn render_blocking(
    scene: Arc<Scene>,
    settings: RenderSettings,
) -> Result<(Arc<Film>, Stats), String> {
    if settings.spp_limit.is_none() && settings.time_limit.is_none() {
        return Err("a blocking render needs an spp or time limit".into());
    }
    let mut session = RenderSession::new(scene, settings)?;
    session.wait().map_err(|e| e.to_string())?;
    let stats = session.stats();
    Ok((session.film().clone(), stats))
}
