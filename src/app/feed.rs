//! The snapshot feed: a thread that copies the films' means into display images and posts the
//! newest, so the UI thread never waits for a film band a render thread holds. While the camera
//! moves it watches the low-resolution preview and posts its first pass at once; when a full
//! render restarts it fills the bands that have no pass yet from the preview, so the picture
//! refines in place instead of going black. It also takes the error checkpoints against the
//! reference (comparison against a 1024² reference costs milliseconds: not for the UI thread).

use super::display::GpuImage;
use super::record::{is_due, Checkpoint};
use crate::film::{Film, LayerImage};
use crate::metrics;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long the display waits between images of a render that only refines: ten a second in
/// the first second, when the picture changes most, easing to 2.5 a second from the fourth
/// on. Every image costs the render CPU (on software Vulkan a frame of the window is about
/// 40 ms of it), and past the first seconds one more sample per pixel changes the picture
/// less than a person can follow at this rate. A moved camera, a new run or any other change
/// of what is shown is not held back by this: the feed shows it at once.
pub fn refresh_interval(age: Duration) -> Duration {
    let t = age.as_secs_f64();
    Duration::from_secs_f64((0.1 + 0.1 * (t - 1.0).max(0.0)).min(0.4))
}

/// How soon the feed looks again when the film had nothing new (no band finished a pass).
const RECHECK: Duration = Duration::from_millis(30);

/// A film and the run it belongs to.
#[derive(Clone)]
pub struct Source {
    pub film: Arc<Film>,
    pub run: u64,
    /// For the error plot: "mis max_depth=8".
    pub label: String,
    /// Seconds rendered and spp, as the UI last read them (for checkpoints).
    pub clock: (f64, u64),
}

#[derive(Clone, Debug, PartialEq)]
pub enum Layers {
    One(usize),
    /// Tiles in a grid, each with its label.
    Grid(Vec<(usize, String)>),
}

#[derive(Clone)]
pub struct Job {
    /// The full-resolution render; `None` while the camera moves (its film shows the old view).
    pub main: Option<Source>,
    /// The low-resolution preview of the view being moved to.
    pub preview: Option<Source>,
    /// Comparison side B.
    pub b: Option<Source>,
    pub layers: Layers,
    /// Something renders: keep taking snapshots.
    pub active: bool,
    /// Checkpoints are taken for runs whose image matches this reference's size.
    pub reference: Option<Arc<LayerImage>>,
    /// Full-resolution size of one layer: a preview is shown stretched to it, so zoom and pan
    /// do not jump when the full render takes over.
    pub size: (u32, u32),
}

impl Job {
    fn same_shape(&self, o: &Job) -> bool {
        let run = |s: &Option<Source>| s.as_ref().map(|s| s.run);
        run(&self.main) == run(&o.main)
            && run(&self.preview) == run(&o.preview)
            && run(&self.b) == run(&o.b)
            && self.layers == o.layers
            && self.active == o.active
            && self.reference.as_ref().map(Arc::as_ptr) == o.reference.as_ref().map(Arc::as_ptr)
            && self.size == o.size
    }
}

/// Tile layout of a grid frame, in full-resolution pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Tiles {
    pub cols: u32,
    pub tile: (u32, u32),
    pub labels: Vec<String>,
    /// Each label's tile: (column, row).
    pub cells: Vec<(u32, u32)>,
}

/// Where the tiles of a grid go. Strategy layers named `…/s{s}t{t}` are laid out as Veach's
/// pyramid (thesis fig. 10.3): a row per path length k = s + t − 1, the k + 1 strategies of
/// that length side by side, s from the left; anything else in rows of ⌈√n⌉.
#[derive(Clone, Debug, PartialEq)]
pub struct GridLayout {
    pub cols: u32,
    pub rows: u32,
    pub cells: Vec<(u32, u32)>,
}

impl GridLayout {
    pub fn of(labels: &[String]) -> Self {
        let strategies: Option<Vec<(u32, u32)>> = labels.iter().map(|l| strategy_of(l)).collect();
        let cells: Vec<(u32, u32)> = match strategies {
            Some(st) if !st.is_empty() => st.iter().map(|&(s, t)| (s, s + t - 2)).collect(),
            _ => {
                let cols = grid_cols(labels.len());
                (0..labels.len() as u32)
                    .map(|i| (i % cols, i / cols))
                    .collect()
            }
        };
        GridLayout {
            cols: cells.iter().map(|c| c.0 + 1).max().unwrap_or(1),
            rows: cells.iter().map(|c| c.1 + 1).max().unwrap_or(1),
            cells,
        }
    }

    fn single() -> Self {
        GridLayout {
            cols: 1,
            rows: 1,
            cells: vec![(0, 0)],
        }
    }
}

/// (s, t) of a layer named `…/s{s}t{t}` with s + t ≥ 2.
fn strategy_of(label: &str) -> Option<(u32, u32)> {
    let name = label.rsplit('/').next()?;
    let (s, t) = name.strip_prefix('s')?.split_once('t')?;
    let (s, t) = (s.parse::<u32>().ok()?, t.parse::<u32>().ok()?);
    (s + t >= 2).then_some((s, t))
}

/// One display image (and B's, when comparing) with what the inspector needs.
#[derive(Clone, Debug)]
pub struct Frame {
    pub a: Arc<GpuImage>,
    pub b: Option<Arc<GpuImage>>,
    /// Full-resolution size the images are shown at (a preview is stretched over it).
    pub size: (u32, u32),
    pub tiles: Option<Tiles>,
    /// Some of the picture still comes from the preview.
    pub preview: bool,
    /// Run ids of A (main, or the preview while moving) and B.
    pub run: u64,
    pub run_b: Option<u64>,
    pub spp: u64,
    pub spp_b: u64,
    pub made: Instant,
}

struct Shared {
    job: Option<Job>,
    job_changed: bool,
    frame: Option<Arc<Frame>>,
    checkpoints: Vec<(u64, String, Checkpoint)>,
    quit: bool,
    repaint: Option<Box<dyn Fn() + Send>>,
}

pub struct Feed {
    shared: Arc<(Mutex<Shared>, Condvar)>,
    superseded: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Feed {
    /// `repaint` is called whenever a new frame is ready (egui's `request_repaint`).
    pub fn start(repaint: Box<dyn Fn() + Send>) -> Result<Self, String> {
        let shared = Arc::new((
            Mutex::new(Shared {
                job: None,
                job_changed: false,
                frame: None,
                checkpoints: Vec::new(),
                quit: false,
                repaint: Some(repaint),
            }),
            Condvar::new(),
        ));
        let s2 = shared.clone();
        let superseded = Arc::new(AtomicBool::new(false));
        let sup2 = superseded.clone();
        let thread = std::thread::Builder::new()
            .name("bidirlab-feed".into())
            .spawn(move || worker(s2, sup2))
            .map_err(|e| format!("cannot start the display feed: {e}"))?;
        Ok(Feed {
            shared,
            superseded,
            thread: Some(thread),
        })
    }

    /// Hands over what to show; wakes the thread only when that changed in shape (a clock
    /// update alone does not).
    pub fn set_job(&self, job: Job) {
        let (m, cv) = &*self.shared;
        let mut s = lock(m);
        let changed = s.job.as_ref().is_none_or(|old| !old.same_shape(&job));
        s.job = Some(job);
        if changed {
            s.job_changed = true;
            self.superseded.store(true, Ordering::Relaxed);
            cv.notify_one();
        }
    }

    pub fn latest(&self) -> Option<Arc<Frame>> {
        lock(&self.shared.0).frame.clone()
    }

    pub fn take_checkpoints(&self) -> Vec<(u64, String, Checkpoint)> {
        std::mem::take(&mut lock(&self.shared.0).checkpoints)
    }
}

impl Drop for Feed {
    fn drop(&mut self) {
        lock(&self.shared.0).quit = true;
        self.shared.1.notify_one();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Pass counts per band, read before a snapshot so that a band counted as done surely is.
/// Layer `layer` of `film`; bands with no pass yet come from `preview` (stretched) when given.
/// `None` if `stop` said so first.
fn layer_image(
    film: &Film,
    passes: &[u64],
    layer: usize,
    preview: Option<&LayerImage>,
    stop: &dyn Fn() -> bool,
) -> Option<LayerImage> {
    let mut img = film.snapshot_unless(layer, stop)?;
    if let Some(p) = preview {
        let (w, h) = (film.width, film.height);
        for (b, &n) in passes.iter().enumerate() {
            if n > 0 {
                continue;
            }
            let y0 = b as u32 * crate::film::BAND_ROWS;
            for y in y0..(y0 + crate::film::BAND_ROWS).min(h) {
                let py = ((y as u64 * p.height as u64) / h as u64) as u32;
                for x in 0..w {
                    let px = ((x as u64 * p.width as u64) / w as u64) as u32;
                    img.pixels[(y * w + x) as usize] = p.get(px, py);
                }
            }
        }
    }
    Some(img)
}

/// Packs layer images into one RGBA float image, each at its cell of `layout`.
fn pack(images: &[LayerImage], layout: &GridLayout, seq: u64) -> GpuImage {
    let (tw, th) = (images[0].width, images[0].height);
    let (w, h) = (tw * layout.cols, th * layout.rows);
    let mut pixels = vec![[0.0f32; 4]; (w * h) as usize];
    for (img, &(c, r)) in images.iter().zip(&layout.cells) {
        let (ox, oy) = (c * tw, r * th);
        for y in 0..th {
            let dst = ((oy + y) * w + ox) as usize;
            for (d, c) in pixels[dst..dst + tw as usize]
                .iter_mut()
                .zip(&img.pixels[(y * tw) as usize..((y + 1) * tw) as usize])
            {
                *d = [c.x, c.y, c.z, 1.0];
            }
        }
    }
    GpuImage {
        seq,
        width: w,
        height: h,
        pixels,
    }
}

struct Worker {
    seq: u64,
    /// The preview's last images, per layer index, and the run they are of.
    preview_cache: Option<(u64, HashMap<usize, LayerImage>)>,
    preview_passes: (u64, u64),
    last_checkpoint: HashMap<u64, f64>,
    /// Checkpoints not yet handed to the UI.
    pending: Vec<(u64, String, Checkpoint)>,
    /// Set when the UI hands over a job of another shape: a full-size snapshot in progress is
    /// abandoned then (it took up to 100 ms on a busy machine, and a moved view waited for it).
    superseded: Arc<AtomicBool>,
    /// What the last full-render image showed: a frame with the same is not made again.
    shown: Option<Shown>,
}

/// The runs, band passes and layout behind an image: equal means the same picture.
#[derive(Clone, Debug, PartialEq)]
struct Shown {
    run: u64,
    passes: Vec<u64>,
    b: Option<(u64, Vec<u64>)>,
    layers: Layers,
    size: (u32, u32),
}

fn grid_cols(n: usize) -> u32 {
    (n as f64).sqrt().ceil().max(1.0) as u32
}

impl Worker {
    fn layer_list(layers: &Layers) -> Vec<usize> {
        match layers {
            Layers::One(l) => vec![*l],
            Layers::Grid(g) => g.iter().map(|(l, _)| *l).collect(),
        }
    }

    /// Makes a frame from the job, or `None` if there is nothing new to show.
    fn frame(&mut self, job: &Job) -> Option<Frame> {
        let layers = Self::layer_list(&job.layers);
        let layout = match &job.layers {
            Layers::One(_) => GridLayout::single(),
            Layers::Grid(g) => {
                GridLayout::of(&g.iter().map(|(_, n)| n.clone()).collect::<Vec<_>>())
            }
        };
        let tiles = |w: u32, h: u32| match &job.layers {
            Layers::One(_) => None,
            Layers::Grid(g) => Some(Tiles {
                cols: layout.cols,
                tile: (w, h),
                labels: g.iter().map(|(_, n)| n.clone()).collect(),
                cells: layout.cells.clone(),
            }),
        };
        // Keep the preview's newest pass: the moving view, and the filler for a restart.
        if let Some(p) = &job.preview {
            let spp = p.film.min_passes();
            let fresh = self
                .preview_cache
                .as_ref()
                .is_none_or(|(run, _)| *run != p.run);
            if spp >= 1 && (fresh || self.preview_passes != (p.run, spp)) {
                let passes = p.film.band_passes();
                let imgs = layers
                    .iter()
                    .filter_map(|&l| Some((l, layer_image(&p.film, &passes, l, None, &|| false)?)))
                    .collect();
                self.preview_cache = Some((p.run, imgs));
                self.preview_passes = (p.run, spp);
                if job.main.is_none() {
                    return self.preview_frame(job, &layers, &layout, tiles);
                }
            }
        }
        let main = job.main.as_ref()?;
        let passes = main.film.band_passes();
        let b_passes = job.b.as_ref().map(|b| (b.run, b.film.band_passes()));
        let shown = Shown {
            run: main.run,
            passes: passes.clone(),
            b: b_passes.clone(),
            layers: job.layers.clone(),
            size: job.size,
        };
        // No band finished a pass since the last image: it would show nothing new.
        if self.shown.as_ref() == Some(&shown) {
            return None;
        }
        let spp = passes.iter().copied().min().unwrap_or(0);
        let cache = self.preview_cache.take();
        let filler = cache.as_ref().map(|(_, m)| m).filter(|_| spp == 0);
        let superseded = self.superseded.clone();
        let stop = move || superseded.load(Ordering::Relaxed);
        let imgs: Option<Vec<LayerImage>> = layers
            .iter()
            .map(|&l| {
                layer_image(
                    &main.film,
                    &passes,
                    l,
                    filler.and_then(|m| m.get(&l)),
                    &stop,
                )
            })
            .collect();
        let Some(imgs) = imgs else {
            self.preview_cache = cache;
            return None;
        };
        self.seq += 1;
        let a = Arc::new(pack(&imgs, &layout, self.seq));
        let (b, run_b, spp_b) = match (&job.b, &b_passes) {
            (Some(bs), Some((_, bp))) => {
                let img = layer_image(&bs.film, bp, layers[0], None, &stop)?;
                self.seq += 1;
                (
                    Some(Arc::new(pack(&[img], &GridLayout::single(), self.seq))),
                    Some(bs.run),
                    bp.iter().copied().min().unwrap_or(0),
                )
            }
            _ => (None, None, 0),
        };
        let preview = filler.is_some();
        self.shown = Some(shown);
        self.preview_cache = cache;
        self.checkpoints(job, &layers, &imgs);
        let (w, h) = (main.film.width, main.film.height);
        Some(Frame {
            a,
            b,
            size: (w * layout.cols, h * layout.rows),
            tiles: tiles(w, h),
            preview,
            run: main.run,
            run_b,
            spp,
            spp_b,
            made: Instant::now(),
        })
    }

    fn preview_frame(
        &mut self,
        job: &Job,
        layers: &[usize],
        layout: &GridLayout,
        tiles: impl Fn(u32, u32) -> Option<Tiles>,
    ) -> Option<Frame> {
        let p = job.preview.as_ref()?;
        let (_, cache) = self.preview_cache.as_ref()?;
        // The full render's next image must replace this one even if its film is unchanged
        // (settings changed and changed back before the full render restarted).
        self.shown = None;
        let imgs: Vec<LayerImage> = layers
            .iter()
            .filter_map(|l| cache.get(l).cloned())
            .collect();
        if imgs.len() != layers.len() {
            return None;
        }
        self.seq += 1;
        let a = Arc::new(pack(&imgs, layout, self.seq));
        let (w, h) = job.size;
        Some(Frame {
            b: None,
            size: (w * layout.cols, h * layout.rows),
            tiles: tiles(w, h),
            preview: true,
            run: p.run,
            run_b: None,
            spp: self.preview_passes.1,
            spp_b: 0,
            made: Instant::now(),
            a,
        })
    }

    /// Error against the reference, log-spaced in time, for A and B.
    fn checkpoints(&mut self, job: &Job, layers: &[usize], imgs: &[LayerImage]) {
        let Some(reference) = &job.reference else {
            return;
        };
        for src in [job.main.as_ref(), job.b.as_ref()].into_iter().flatten() {
            let (elapsed, spp) = src.clock;
            if spp == 0 || src.film.width != reference.width || src.film.height != reference.height
            {
                continue;
            }
            let due = is_due(self.last_checkpoint.get(&src.run).copied(), elapsed);
            if !due {
                continue;
            }
            let owned;
            let image = if job.main.as_ref().is_some_and(|m| m.run == src.run)
                && layers.first() == Some(&0)
            {
                &imgs[0]
            } else {
                owned = src.film.snapshot(0);
                &owned
            };
            if let Ok(m) = metrics::compare(image, reference) {
                self.last_checkpoint.insert(src.run, elapsed);
                self.pending.push((
                    src.run,
                    src.label.clone(),
                    Checkpoint {
                        elapsed,
                        spp,
                        rmse: m.rmse,
                        rel_mse: m.rel_mse,
                        mape: m.mape,
                        ..Default::default()
                    },
                ));
            }
        }
    }
}

fn worker(shared: Arc<(Mutex<Shared>, Condvar)>, superseded: Arc<AtomicBool>) {
    let (m, cv) = &*shared;
    let mut w = Worker {
        seq: 0,
        preview_cache: None,
        preview_passes: (0, 0),
        last_checkpoint: HashMap::new(),
        pending: Vec::new(),
        superseded,
        shown: None,
    };
    let mut wait = Duration::from_millis(30);
    // When the main run now shown started, and when its last image was made.
    let mut run_seen: Option<(u64, Instant)> = None;
    let mut last_image = Instant::now();
    loop {
        let job = {
            let mut s = lock(m);
            if !s.job_changed && !s.quit {
                s = cv
                    .wait_timeout(s, wait)
                    .map(|(g, _)| g)
                    .unwrap_or_else(|e| e.into_inner().0);
            }
            if s.quit {
                return;
            }
            let changed = s.job_changed;
            s.job_changed = false;
            w.superseded.store(false, Ordering::Relaxed);
            match &s.job {
                Some(j) if j.active || changed => j.clone(),
                _ => {
                    wait = Duration::from_millis(100);
                    continue;
                }
            }
        };
        let t0 = Instant::now();
        let frame = w.frame(&job);
        let cost = t0.elapsed();
        if let Some(main) = &job.main {
            if run_seen.is_none_or(|(run, _)| run != main.run) {
                run_seen = Some((main.run, t0));
            }
        }
        if frame.is_some() {
            last_image = t0;
        }
        // While moving, look for the preview's pass every few milliseconds (the first
        // updated image is the latency that matters). Otherwise the next image of a refining
        // render waits for the refresh interval (and for three times what this one cost, so
        // the feed's own share of a core stays small); when there was nothing new, look again
        // soon. A changed job wakes the thread at once whatever the wait.
        wait = if job.main.is_none() {
            Duration::from_millis(2)
        } else {
            let age = run_seen.map_or(Duration::ZERO, |(_, t)| t0.duration_since(t));
            let due =
                last_image + refresh_interval(age).max((cost * 3).min(Duration::from_secs(1)));
            due.saturating_duration_since(Instant::now()).max(RECHECK)
        };
        let mut s = lock(m);
        s.checkpoints.append(&mut w.pending);
        if let Some(f) = frame {
            s.frame = Some(Arc::new(f));
            if let Some(r) = &s.repaint {
                r();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fast while the picture changes most, then a few images a second, never slower.
    #[test]
    fn refresh_slows_to_a_few_images_a_second() {
        let ms = |t: f64| refresh_interval(Duration::from_secs_f64(t)).as_millis();
        assert_eq!(ms(0.0), 100);
        assert_eq!(ms(0.9), 100);
        assert!(
            ms(1.0) <= ms(2.0) && ms(2.0) <= ms(3.0),
            "never faster later on"
        );
        assert_eq!(ms(2.5), 250);
        assert_eq!(ms(4.0), 400);
        assert_eq!(ms(3600.0), 400);
    }

    /// bdpt's (s, t) layers form Veach's pyramid: a row per length, s across; other groups
    /// fill rows of ⌈√n⌉.
    #[test]
    fn strategy_layers_are_laid_out_as_a_pyramid() {
        let labels: Vec<String> = [
            "s0t2", "s0t3", "s1t2", "s2t1", "s0t4", "s1t3", "s2t2", "s3t1",
        ]
        .iter()
        .map(|l| format!("weighted/{l}"))
        .collect();
        let g = GridLayout::of(&labels);
        assert_eq!((g.cols, g.rows), (4, 3));
        assert_eq!(
            g.cells,
            vec![
                (0, 0),
                (0, 1),
                (1, 1),
                (2, 1),
                (0, 2),
                (1, 2),
                (2, 2),
                (3, 2)
            ]
        );
        let other = GridLayout::of(&[
            "weighted/bsdf".into(),
            "weighted/light".into(),
            "x/y".into(),
        ]);
        assert_eq!((other.cols, other.rows), (2, 2));
        assert_eq!(other.cells, vec![(0, 0), (1, 0), (0, 1)]);
    }
}
