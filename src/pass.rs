//! What an integrator sees of a pass. A pass has two phases (`ARCHITECTURE.md`): the light
//! phase, in which light-path methods trace their light sub-paths, photons or virtual point
//! lights in parallel and keep what the camera phase will read (and splat what lands on the
//! camera), and the camera phase, one camera sample per pixel. The pass driver
//! ([`crate::render`]) runs both on the session's thread pool; this module is the light phase's
//! side of it, so integrators need not know how the pass is scheduled.
//!
//! Light sub-path `i` of pass `p` draws its numbers from its own stream (seed, i, p), and the
//! sub-paths' products are kept in index order, so a pass's products are the same whatever
//! the thread count (splat sums only up to floating-point order).

use crate::camera::Camera;
use crate::film::{Film, SplatBuffer};
use crate::path_vertex::CameraView;
use crate::sampler::{mix64, Sampler, SamplerKind};
use crate::scene::Scene;
use crate::tracer::Tracer;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

fn add_nanos(total: &AtomicU64, since: Instant) {
    total.fetch_add(since.elapsed().as_nanos() as u64, Ordering::Relaxed);
}

/// Running totals shared by the pass workers (both phases), and where the light phases'
/// time went, for the benchmark's breakdown.
#[derive(Default)]
pub struct PassTotals {
    pub samples: AtomicU64,
    pub light_paths: AtomicU64,
    pub closest_rays: AtomicU64,
    pub shadow_rays: AtomicU64,
    /// Wall time of the light phases' sub-path tracing (their splats' merge excluded).
    pub light_nanos: AtomicU64,
    /// Wall time of merge-grid and photon-map builds.
    pub build_nanos: AtomicU64,
    /// Wall time of adding splats to the film.
    pub splat_nanos: AtomicU64,
}

impl PassTotals {
    pub fn add_rays(&self, tracer: &Tracer) {
        self.closest_rays
            .fetch_add(tracer.counts.closest, Ordering::Relaxed);
        self.shadow_rays
            .fetch_add(tracer.counts.shadow, Ordering::Relaxed);
    }
}

/// One camera sample: the pixel it belongs to, where on the raster it lies, and its ray.
#[derive(Clone, Copy, Debug)]
pub struct CameraSample {
    /// Linear pixel index, y · width + x.
    pub pixel: u64,
    pub raster: Vec2,
    pub origin: Vec3,
    pub dir: Vec3,
}

/// The light sub-paths' products in index order: path `i` left `items[ends[i−1]..ends[i]]`.
/// Dropped, it leaves its vector (emptied, its memory kept) for the next pass's light phase
/// ([`crate::memory::keep`]: a pass's items are megabytes, and a new vector
/// each pass came back from the system as fresh pages, zeroed at their first touch, which cost
/// `bdpt` 4% of its samples/s on SmallVCM's box at 256²).
#[derive(Debug, Default)]
pub struct LightPaths<T: Send + 'static> {
    pub items: Vec<T>,
    pub ends: Vec<u32>,
}

impl<T: Send + 'static> Drop for LightPaths<T> {
    fn drop(&mut self) {
        crate::memory::keep(std::mem::take(&mut self.items));
    }
}

impl<T: Send + 'static> LightPaths<T> {
    pub fn path(&self, i: usize) -> &[T] {
        if i >= self.ends.len() {
            return &[];
        }
        let start = if i == 0 { 0 } else { self.ends[i - 1] as usize };
        &self.items[start..self.ends[i] as usize]
    }

    pub fn count(&self) -> usize {
        self.ends.len()
    }
}

/// What a light sub-path's tracing gets: the scene's ray queries, its own sample stream, and
/// the splat image of the thread running it.
pub struct LightPathContext<'a, 'b> {
    pub tracer: &'b mut Tracer<'a>,
    pub sampler: &'b mut Sampler,
    pub index: u64,
    pub splats: &'b mut SplatBuffer,
}

/// The light phase of one pass, as the pass driver hands it to an integrator.
pub struct LightPhase<'a> {
    pub scene: &'a Scene,
    pub view: CameraView,
    pub width: u32,
    pub height: u32,
    /// The pass number (0 for the first).
    pub pass: u64,
    pub seed: u64,
    pub sampler: SamplerKind,
    pub(crate) film: &'a Film,
    pub(crate) stop: &'a (dyn Fn() -> bool + Sync),
    pub(crate) totals: &'a PassTotals,
    /// When set, every ray the light phase traces is appended here (benchmark replays only).
    pub(crate) log: Option<&'a Mutex<Vec<crate::tracer::LoggedRay>>>,
}

/// Light sub-paths per task: enough to be worth a task, few enough that a stop waits little.
const CHUNK: usize = 64;

/// Chunks per thread traced between two appends to the pass's items: enough that the threads
/// rarely wait for each other at the end of a wave, few enough that a wave's items are a small
/// part of the pass's.
const CHUNKS_PER_THREAD_IN_A_WAVE: usize = 16;

/// Keeps the light sub-paths' streams apart from the pixels' under the same seed.
const LIGHT_STREAM_SALT: u64 = 0x6C69_6768_745F_7061;

impl<'a> LightPhase<'a> {
    pub fn camera(&self) -> Camera {
        self.view.camera
    }

    pub fn pixel_count(&self) -> usize {
        (self.width * self.height) as usize
    }

    /// True once the session asks the pass to stop: a light phase that sees it returns None.
    pub fn stopped(&self) -> bool {
        (self.stop)()
    }

    /// Runs `build` (a merge grid's or a photon map's construction), its time counted as such.
    pub fn build<R>(&self, build: impl FnOnce() -> R) -> R {
        let started = Instant::now();
        let r = build();
        add_nanos(&self.totals.build_nanos, started);
        r
    }

    /// Traces `count` light sub-paths in parallel: `trace` gets each one's context and pushes
    /// what it keeps onto the vector it is given. Returns the kept items in index order, or
    /// None if the session asked the pass to stop first (nothing is kept then, and no splat
    /// reaches the film). Splats reach the film once the whole phase is done, scaled as the
    /// trace function wrote them (one pass of light sub-paths is one sample per pixel of the
    /// splat image), and only once per pass: a pass resumed after a stop traces its light
    /// phase again, identically, and keeps the splats it added the first time.
    pub fn trace<T: Send + 'static>(
        &self,
        count: usize,
        trace: impl Fn(&mut LightPathContext, &mut Vec<T>) + Sync,
    ) -> Option<LightPaths<T>> {
        let threads = rayon::current_num_threads().max(1);
        let buffers: Vec<Mutex<SplatBuffer>> = self
            .film
            .splat_buffers(threads)
            .into_iter()
            .map(Mutex::new)
            .collect();
        let seed = mix64(self.seed ^ LIGHT_STREAM_SALT);
        let started = Instant::now();
        let trace_chunk = |c: usize| -> Option<(Vec<T>, Vec<u32>)> {
            if self.stopped() {
                return None;
            }
            let slot = rayon::current_thread_index().unwrap_or(0) % threads;
            let mut splats = buffers[slot].lock().unwrap_or_else(|e| e.into_inner());
            let mut tracer = Tracer::new(self.scene);
            if self.log.is_some() {
                tracer.log = Some(Vec::new());
            }
            let (mut items, mut ends) = (Vec::new(), Vec::new());
            for index in (c * CHUNK..((c + 1) * CHUNK).min(count)).map(|i| i as u64) {
                let mut sampler = Sampler::new(self.sampler, seed, index, self.pass);
                let mut ctx = LightPathContext {
                    tracer: &mut tracer,
                    sampler: &mut sampler,
                    index,
                    splats: &mut splats,
                };
                trace(&mut ctx, &mut items);
                ends.push(items.len() as u32);
            }
            self.totals.add_rays(&tracer);
            if let (Some(log), Some(rays)) = (self.log, tracer.log.take()) {
                log.lock().unwrap_or_else(|e| e.into_inner()).extend(rays);
            }
            self.totals
                .light_paths
                .fetch_add(ends.len() as u64, Ordering::Relaxed);
            Some((items, ends))
        };
        // Chunks are traced a wave at a time and each wave appended in index order, so the
        // pass's items are held once: collecting every chunk first and then copying them into
        // one vector held them twice at the end of the phase (bdpt on SmallVCM's box, 256²:
        // about 16 MB of light vertices a pass, twice).
        let mut out = LightPaths {
            items: crate::memory::reuse(),
            ends: Vec::with_capacity(count),
        };
        let chunk_count = count.div_ceil(CHUNK);
        let wave = (threads * CHUNKS_PER_THREAD_IN_A_WAVE).max(1);
        let mut stopped = false;
        for first in (0..chunk_count).step_by(wave) {
            let chunks: Vec<Option<(Vec<T>, Vec<u32>)>> = (first..(first + wave).min(chunk_count))
                .into_par_iter()
                .map(trace_chunk)
                .collect();
            for chunk in chunks {
                let Some((items, ends)) = chunk else {
                    stopped = true;
                    break;
                };
                let base = out.items.len() as u32;
                out.ends.extend(ends.iter().map(|e| e + base));
                out.items.extend(items);
            }
            if stopped {
                break;
            }
        }
        add_nanos(&self.totals.light_nanos, started);
        let splats: Vec<SplatBuffer> = buffers
            .into_iter()
            .map(|b| b.into_inner().unwrap_or_else(|e| e.into_inner()))
            .collect();
        if stopped || self.stopped() {
            self.film.recycle_splat_buffers(splats);
            return None;
        }
        let started = Instant::now();
        if self.film.splat_passes() == self.pass {
            self.film.add_splat_pass(&splats);
        }
        self.film.recycle_splat_buffers(splats);
        add_nanos(&self.totals.splat_nanos, started);
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pass's dropped item vector is the next pass's, emptied (the store is the process's,
    /// so the items are of a type no other test keeps).
    #[test]
    fn the_next_pass_reuses_the_last_pass_item_vector() {
        #[derive(Debug)]
        struct Item(#[allow(dead_code)] u64);
        let mut paths = LightPaths {
            items: Vec::with_capacity(1000),
            ends: vec![1],
        };
        paths.items.push(Item(7));
        let memory = paths.items.as_ptr();
        drop(paths);
        let next: Vec<Item> = crate::memory::reuse();
        assert!(next.is_empty() && next.capacity() >= 1000);
        assert_eq!(next.as_ptr(), memory);
    }
}
