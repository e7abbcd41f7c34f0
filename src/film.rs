//! The film: per-layer f64 sums, exact past millions of samples per pixel, in horizontal bands
//! that render threads own one at a time (each band behind its own lock, so a snapshot never
//! waits for more than one band's work). Layer 0 is the image; integrators add per-strategy
//! layers after it. A sample with a NaN or infinite value in any layer is dropped whole and
//! counted, never stored; each pixel divides by the samples it actually kept.
//!
//! Light-path methods splat into a [`SplatBuffer`] per thread; a pass's buffers are merged at
//! once with [`Film::add_splat_pass`] into sums of their own, divided by the number of light
//! passes, so a pause in the middle of a pass cannot scale the splats of one band differently
//! from another's. A pixel's value is its camera samples' mean plus its splats' mean per pass,
//! in every layer.

use crate::Color;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, TryLockError};

/// Rows per band: small enough that cancelling or snapshotting waits little, large enough that
/// a band is worth a task.
pub const BAND_ROWS: u32 = 4;

pub struct Band {
    pub y0: u32,
    pub rows: u32,
    /// Pixel-major: for each pixel, every layer's RGB.
    sums: Vec<f64>,
    /// Σ x² of the image layer, per pixel and channel, for variance estimates.
    squares: Vec<f64>,
    /// Samples kept per pixel.
    counts: Vec<u64>,
    /// Light-path splats per layer (pixel-major RGB), each allocated when first splatted to.
    splats: Vec<Vec<f64>>,
    /// Σ over passes of the square of a pass's image-layer splat, per pixel and channel.
    splat_squares: Vec<f64>,
    /// Complete passes over this band.
    pub passes: u64,
}

pub struct Film {
    pub width: u32,
    pub height: u32,
    layers: Vec<String>,
    bands: Vec<Mutex<Band>>,
    dropped: AtomicU64,
    splat_passes: AtomicU64,
    /// Splat buffers of earlier passes, zeroed, for the next light phase
    /// ([`Film::splat_buffers`]).
    spare_splats: Mutex<Vec<SplatBuffer>>,
}

/// Mean RGB values of one layer, row-major, y down.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Color>,
}

impl LayerImage {
    pub fn new(width: u32, height: u32) -> Self {
        LayerImage {
            width,
            height,
            pixels: vec![Color::ZERO; (width * height) as usize],
        }
    }

    pub fn get(&self, x: u32, y: u32) -> Color {
        self.pixels[(y * self.width + x) as usize]
    }

    pub fn mean(&self) -> Color {
        let s: glam::DVec3 = self.pixels.iter().map(|c| c.as_dvec3()).sum();
        (s / self.pixels.len().max(1) as f64).as_vec3()
    }
}

impl Film {
    /// A film with the given layers (at least the image).
    pub fn new(width: u32, height: u32, layers: Vec<String>) -> Self {
        assert!(!layers.is_empty(), "a film has at least the image layer");
        let stride = layers.len() * 3;
        let bands = (0..height.div_ceil(BAND_ROWS))
            .map(|b| {
                let y0 = b * BAND_ROWS;
                let rows = BAND_ROWS.min(height - y0);
                let n = (rows * width) as usize;
                Mutex::new(Band {
                    y0,
                    rows,
                    sums: vec![0.0; n * stride],
                    squares: vec![0.0; n * 3],
                    counts: vec![0; n],
                    splats: vec![Vec::new(); layers.len()],
                    splat_squares: Vec::new(),
                    passes: 0,
                })
            })
            .collect();
        Film {
            width,
            height,
            layers,
            bands,
            dropped: AtomicU64::new(0),
            splat_passes: AtomicU64::new(0),
            spare_splats: Mutex::new(Vec::new()),
        }
    }

    pub fn layer_names(&self) -> &[String] {
        &self.layers
    }

    pub fn layer_index(&self, name: &str) -> Option<usize> {
        self.layers.iter().position(|l| l == name)
    }

    pub fn band_count(&self) -> usize {
        self.bands.len()
    }

    pub fn lock_band(&self, i: usize) -> MutexGuard<'_, Band> {
        self.bands[i].lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Samples rejected for a NaN or infinite value.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    pub fn count_dropped(&self, n: u64) {
        if n > 0 {
            self.dropped.fetch_add(n, Ordering::Relaxed);
        }
    }

    /// Visits every band once: first those no render thread holds, then, waiting, the rest.
    /// A reader that locked bands in order kept running into the band a render thread had
    /// just taken (they go in the same order), and waited a band's render time each time:
    /// with render threads at low priority on a busy machine, a snapshot of a 1024² film
    /// took most of a second. Now it waits for at most one band per render thread.
    fn visit_bands(&self, visit: impl FnMut(&Band)) {
        self.visit_bands_unless(&|| false, visit);
    }

    /// [`Film::visit_bands`], giving up (false) as soon as `stop` says so between two bands.
    fn visit_bands_unless(&self, stop: &dyn Fn() -> bool, mut visit: impl FnMut(&Band)) -> bool {
        let mut busy = Vec::new();
        for (i, band) in self.bands.iter().enumerate() {
            if stop() {
                return false;
            }
            match band.try_lock() {
                Ok(b) => visit(&b),
                Err(TryLockError::Poisoned(e)) => visit(&e.into_inner()),
                Err(TryLockError::WouldBlock) => busy.push(i),
            }
        }
        for i in busy {
            if stop() {
                return false;
            }
            visit(&self.lock_band(i));
        }
        true
    }

    /// Complete passes over each band, in band order.
    pub fn band_passes(&self) -> Vec<u64> {
        let mut passes = vec![0; self.bands.len()];
        self.visit_bands(|b| passes[(b.y0 / BAND_ROWS) as usize] = b.passes);
        passes
    }

    /// Fewest passes over any band: the spp every pixel has.
    pub fn min_passes(&self) -> u64 {
        self.band_passes().into_iter().min().unwrap_or(0)
    }

    /// Mean of `layer` per pixel: camera samples over the samples kept, plus splats over the
    /// light passes. Pixels with no sample yet are black.
    pub fn snapshot(&self, layer: usize) -> LayerImage {
        self.snapshot_unless(layer, &|| false)
            .unwrap_or_else(|| LayerImage::new(self.width, self.height))
    }

    /// [`Film::snapshot`], abandoned (`None`) as soon as `stop` says so: for a display that
    /// would rather show something newer than wait for this.
    pub fn snapshot_unless(&self, layer: usize, stop: &dyn Fn() -> bool) -> Option<LayerImage> {
        let mut img = LayerImage::new(self.width, self.height);
        let stride = self.layers.len() * 3;
        let splat_passes = self.splat_passes.load(Ordering::Acquire);
        let inv_splat = if splat_passes > 0 {
            1.0 / splat_passes as f64
        } else {
            0.0
        };
        let complete = self.visit_bands_unless(stop, |band| {
            let base = (band.y0 * self.width) as usize;
            for p in 0..(band.rows * self.width) as usize {
                let at = p * stride + layer * 3;
                let n = band.counts[p];
                let inv = if n > 0 { 1.0 / n as f64 } else { 0.0 };
                let mut c = [0.0f32; 3];
                let splats = &band.splats[layer];
                for (k, ck) in c.iter_mut().enumerate() {
                    let splat = splats.get(p * 3 + k).copied().unwrap_or(0.0);
                    *ck = (band.sums[at + k] * inv + splat * inv_splat) as f32;
                }
                img.pixels[base + p] = Color::from(c);
            }
        });
        complete.then_some(img)
    }

    /// Per-pixel variance of the image layer's mean, for error bars: the camera samples'
    /// sample variance over their count, plus (for light-path methods) the variance of a
    /// pass's splats over the number of passes (the two parts come from different light
    /// sub-paths, so they are taken as independent).
    pub fn variance_of_mean(&self) -> LayerImage {
        let mut img = LayerImage::new(self.width, self.height);
        let stride = self.layers.len() * 3;
        let passes = self.splat_passes.load(Ordering::Acquire) as f64;
        self.visit_bands(|band| {
            let base = (band.y0 * self.width) as usize;
            for p in 0..(band.rows * self.width) as usize {
                let n = band.counts[p] as f64;
                let mut v = [0.0f32; 3];
                for (c, vc) in v.iter_mut().enumerate() {
                    let mut var_of_mean = 0.0;
                    if n >= 2.0 {
                        let mean = band.sums[p * stride + c] / n;
                        let var =
                            (band.squares[p * 3 + c] / n - mean * mean).max(0.0) * n / (n - 1.0);
                        var_of_mean += var / n;
                    }
                    if passes >= 2.0 && !band.splat_squares.is_empty() {
                        let mean = band.splats[0][p * 3 + c] / passes;
                        let var = (band.splat_squares[p * 3 + c] / passes - mean * mean).max(0.0)
                            * passes
                            / (passes - 1.0);
                        var_of_mean += var / passes;
                    }
                    *vc = var_of_mean as f32;
                }
                img.pixels[base + p] = Color::from(v);
            }
        });
        img
    }

    /// `count` empty splat buffers for a light phase: those an earlier pass gave back
    /// ([`Film::recycle_splat_buffers`]), with the layer images they had, zeroed, and new ones
    /// for the rest. `bdpt` at its default `strategy_depth` splats to 13 full-size layers a
    /// thread; new buffers were new pages every pass, zeroed by the kernel at their first touch
    /// and unmapped after the merge (page faults and TLB shootdowns: 6.7% of its time in the
    /// kernel on SmallVCM's box, 256², 2 threads, 4.0% with the buffers kept, and 5–6% more
    /// samples/s).
    pub fn splat_buffers(&self, count: usize) -> Vec<SplatBuffer> {
        let mut buffers =
            std::mem::take(&mut *self.spare_splats.lock().unwrap_or_else(|e| e.into_inner()));
        // Spares past `count` (a pass on fewer threads than the last) are freed, not kept.
        buffers.truncate(count);
        buffers.resize_with(count, || {
            SplatBuffer::new(self.width, self.height, self.layers.len())
        });
        buffers
    }

    /// Takes back a light phase's splat buffers, merged or not: zeroes every layer image they
    /// hold (on the pass's thread pool) and keeps them for the next [`Film::splat_buffers`].
    pub fn recycle_splat_buffers(&self, mut buffers: Vec<SplatBuffer>) {
        buffers.retain(|b| {
            b.width == self.width && b.height == self.height && b.layers.len() == self.layers.len()
        });
        buffers
            .iter_mut()
            .flat_map(|b| {
                b.dropped = 0;
                b.layers.iter_mut()
            })
            .filter(|image| !image.is_empty())
            .collect::<Vec<_>>()
            .into_par_iter()
            .for_each(|image| image.fill(Color::ZERO));
        self.spare_splats
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .extend(buffers);
    }

    /// [`Film::add_splat_pass`] on band `i`: `used[l]` holds the full-image components of
    /// every buffer that splatted to layer `l`, and `pass_value` is scratch. Flat loops over
    /// the components, which the compiler vectorises: a loop over pixels and their three
    /// channels did not (with [`Band::add_sample`]'s, these loops cut `bdpt`'s instructions by
    /// 5.7% at its default `strategy_depth`, whose 13 splat layers all take a merge).
    #[inline(always)]
    fn add_band_splats(&self, i: usize, used: &[Vec<&[f32]>], pass_value: &mut Vec<f64>) {
        let mut band = self.lock_band(i);
        let band = &mut *band;
        let (start, end) = (
            (band.y0 * self.width) as usize * 3,
            ((band.y0 + band.rows) * self.width) as usize * 3,
        );
        for (l, images) in used.iter().enumerate() {
            if images.is_empty() && l > 0 {
                continue;
            }
            if band.splats[l].is_empty() {
                band.splats[l] = vec![0.0; end - start];
            }
            if l == 0 && band.splat_squares.is_empty() {
                band.splat_squares = vec![0.0; end - start];
            }
            // Nothing splatted to the image this pass: its pass value is zero, which adds
            // nothing to the sums or the squares.
            let Some((first, rest)) = images.split_first() else {
                continue;
            };
            // The pass's value, summed over the threads' buffers in their order (the first
            // stands for 0 + first: the same sum, but for the sign of a zero, which adding it
            // to a sum that starts at +0 cannot show).
            pass_value.clear();
            pass_value.extend(first[start..end].iter().map(|&x| x as f64));
            for b in rest {
                for (s, &x) in pass_value.iter_mut().zip(&b[start..end]) {
                    *s += x as f64;
                }
            }
            for (s, v) in band.splats[l].iter_mut().zip(pass_value.iter()) {
                *s += v;
            }
            if l == 0 {
                for (q, v) in band.splat_squares.iter_mut().zip(pass_value.iter()) {
                    *q += v * v;
                }
            }
        }
    }

    /// Light passes whose splats have been added.
    pub fn splat_passes(&self) -> u64 {
        self.splat_passes.load(Ordering::Acquire)
    }

    /// Adds one pass's splats, the per-thread buffers of its light phase (each already scaled
    /// so that the pass's light sub-paths weigh like one sample per pixel), and counts the
    /// pass: the splats' divisor. Non-finite splats the buffers dropped are counted.
    pub fn add_splat_pass(&self, buffers: &[SplatBuffer]) {
        for b in buffers {
            self.count_dropped(b.dropped);
        }
        // Band by band on the pass's thread pool: each band's sums are its own, so the result
        // is the same whichever thread adds them. Run by one thread, this merge left the others
        // idle (`bench`'s film column: 7% of `bdpt`'s time on 2 threads, 2–3% of `light`'s).
        // Each layer's splat images, from the buffers that splatted to it: the same for every
        // band, so found once a pass.
        let used: Vec<Vec<&[f32]>> = (0..self.layers.len())
            .map(|l| {
                buffers
                    .iter()
                    .filter_map(|b| b.layers.get(l).filter(|v| !v.is_empty()))
                    .map(|v| components(v))
                    .collect()
            })
            .collect();
        (0..self.bands.len()).into_par_iter().for_each_init(
            Vec::new,
            |pass_value: &mut Vec<f64>, i| {
                crate::simd::with_avx2(
                    #[inline(always)]
                    || self.add_band_splats(i, &used, pass_value),
                )
            },
        );
        self.splat_passes.fetch_add(1, Ordering::Release);
    }
}

/// The components of `colors` in memory order: x, y, z of each.
#[inline(always)]
fn components(colors: &[Color]) -> &[f32] {
    // SAFETY: glam's Vec3 is `#[repr(C)]` over three f32s with no padding (asserted below), so
    // `colors` is 3 × len f32s, suitably aligned, borrowed for as long as `colors` is.
    unsafe { std::slice::from_raw_parts(colors.as_ptr().cast::<f32>(), colors.len() * 3) }
}

const _: () = assert!(
    std::mem::size_of::<Color>() == 3 * std::mem::size_of::<f32>()
        && std::mem::align_of::<Color>() == std::mem::align_of::<f32>()
);

impl Band {
    /// Accumulates one sample (one value per layer) at pixel `p` of this band (row-major inside
    /// the band). Returns false, storing nothing, if any value is NaN or infinite.
    #[inline(always)]
    pub fn add_sample(&mut self, p: usize, values: &[Color]) -> bool {
        let v = components(values);
        // Every component tested, without an early exit, and the sums added as one flat loop:
        // both vectorise, where a loop over layers and channels did not (`bdpt` has 44 layers
        // at its default `strategy_depth`).
        if !v.iter().fold(true, |finite, x| finite & x.is_finite()) {
            return false;
        }
        let stride = v.len();
        for (s, &x) in self.sums[p * stride..(p + 1) * stride].iter_mut().zip(v) {
            *s += x as f64;
        }
        for (q, &x) in self.squares[p * 3..p * 3 + 3].iter_mut().zip(&v[..3]) {
            let x = x as f64;
            *q += x * x;
        }
        self.counts[p] += 1;
        true
    }

    /// Accumulates a sample that is zero in every layer at pixel `p`: only its count moves
    /// (adding zeros leaves every sum and square as it was, bit for bit).
    #[inline(always)]
    pub fn add_zero_sample(&mut self, p: usize) {
        self.counts[p] += 1;
    }

    /// Samples kept at pixel `p` of this band.
    pub fn samples_at(&self, p: usize) -> u64 {
        self.counts[p]
    }
}

/// One thread's splats from light paths, full image size, per layer; a layer's image is
/// allocated when first splatted to (most per-strategy layers of a method receive none).
pub struct SplatBuffer {
    pub width: u32,
    pub height: u32,
    pub layers: Vec<Vec<Color>>,
    pub dropped: u64,
}

impl SplatBuffer {
    pub fn new(width: u32, height: u32, layer_count: usize) -> Self {
        SplatBuffer {
            width,
            height,
            layers: vec![Vec::new(); layer_count],
            dropped: 0,
        }
    }

    /// The pixel of the image at `raster`, if it lies on the image.
    #[inline(always)]
    fn pixel(&self, raster: glam::Vec2) -> Option<usize> {
        let (x, y) = (raster.x as u32, raster.y as u32);
        (raster.x >= 0.0 && raster.y >= 0.0 && x < self.width && y < self.height)
            .then_some((y * self.width + x) as usize)
    }

    /// Adds `value` to `layer` at raster position `raster` (the pixel it falls in); non-finite
    /// values are dropped and counted. Inlined always, into the light walks' AVX2 builds.
    #[inline(always)]
    pub fn splat(&mut self, layer: usize, raster: glam::Vec2, value: Color) {
        if !value.is_finite() {
            self.dropped += 1;
            return;
        }
        if let Some(p) = self.pixel(raster) {
            let image = &mut self.layers[layer];
            if image.is_empty() {
                image.resize((self.width * self.height) as usize, Color::ZERO);
            }
            image[p] += value;
        }
    }

    /// Asks the processor to bring `layer`'s pixel at `raster` into the cache, for a splat
    /// that follows a visibility ray: the load then overlaps the ray instead of waiting after
    /// it. A hint only; nothing is read or written.
    #[inline(always)]
    pub fn prefetch(&self, layer: usize, raster: glam::Vec2) {
        if let (Some(p), Some(image)) = (self.pixel(raster), self.layers.get(layer)) {
            if let Some(pixel) = image.get(p) {
                crate::simd::prefetch(pixel);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reader visits the bands nobody holds before it waits for a held one, and a reader
    /// that may give up does so instead of waiting.
    #[test]
    fn snapshots_read_free_bands_first_and_can_give_up() {
        let film = Film::new(4, 4 * BAND_ROWS, vec!["image".into()]);
        for b in 0..film.band_count() {
            let mut band = film.lock_band(b);
            band.add_sample(0, &[Color::splat(b as f32 + 1.0)]);
            band.passes = b as u64 + 1;
        }
        let held = film.lock_band(1);
        let visited = std::sync::Mutex::new(Vec::new());
        let checks = std::sync::atomic::AtomicUsize::new(0);
        // Give up at the first check after the free bands: nothing may have waited for band 1.
        let stop = || checks.fetch_add(1, Ordering::Relaxed) >= film.band_count();
        let complete =
            film.visit_bands_unless(&stop, |b| visited.lock().unwrap().push(b.y0 / BAND_ROWS));
        assert!(!complete);
        assert_eq!(*visited.lock().unwrap(), vec![0, 2, 3]);
        assert!(film.snapshot_unless(0, &|| true).is_none());
        drop(held);
        // Unhindered, every band is read, in whatever order, into its own place.
        let img = film.snapshot(0);
        for b in 0..4u32 {
            assert_eq!(img.get(0, b * BAND_ROWS).x, b as f32 + 1.0);
        }
        assert_eq!(film.band_passes(), vec![1, 2, 3, 4]);
        assert_eq!(film.min_passes(), 1);
    }

    #[test]
    fn accumulates_means_and_rejects_non_finite_samples() {
        let film = Film::new(3, 5, vec!["image".into(), "extra".into()]);
        for b in 0..film.band_count() {
            let mut band = film.lock_band(b);
            let n = (band.rows * 3) as usize;
            for p in 0..n {
                assert!(band.add_sample(p, &[Color::ONE, Color::splat(2.0)]));
                assert!(band.add_sample(p, &[Color::splat(3.0), Color::ZERO]));
                assert!(!band.add_sample(p, &[Color::splat(f32::NAN), Color::ZERO]));
                assert!(!band.add_sample(p, &[Color::ONE, Color::splat(f32::INFINITY)]));
            }
            band.passes += 4;
        }
        // The two dropped samples neither count nor darken: the mean is over the two kept.
        let img = film.snapshot(0);
        assert!(img.pixels.iter().all(|&c| c == Color::splat(2.0)));
        let extra = film.snapshot(1);
        assert!(extra.pixels.iter().all(|&c| c == Color::ONE));
        // Samples 1 and 3: sample variance 2, so variance of the mean 1.
        let v = film.variance_of_mean();
        assert!(v.pixels.iter().all(|c| (c.x - 1.0).abs() < 1e-6));
    }

    /// A million samples of one pixel: f64 sums keep the mean exact to far below f32 precision,
    /// where a running f32 sum would have drifted by percent.
    #[test]
    fn a_million_samples_do_not_drift() {
        let film = Film::new(1, 1, vec!["image".into()]);
        let mut band = film.lock_band(0);
        let mut f32_sum = 0.0f32;
        let n = 1_000_000u64;
        for i in 0..n {
            let v = if i % 2 == 0 { 0.1 } else { 0.3 };
            band.add_sample(0, &[Color::splat(v)]);
            f32_sum += v;
        }
        band.passes = n;
        drop(band);
        let mean = film.snapshot(0).pixels[0].x;
        assert!((mean - 0.2).abs() < 1e-6, "{mean}");
        assert!(
            (f32_sum / n as f32 - 0.2).abs() > 1e-4,
            "the naive sum would drift"
        );
    }

    #[test]
    fn splats_land_in_their_pixels_and_count_passes() {
        let film = Film::new(4, 6, vec!["image".into(), "extra".into()]);
        let mut a = SplatBuffer::new(4, 6, 2);
        let mut b = SplatBuffer::new(4, 6, 2);
        a.splat(0, glam::Vec2::new(1.5, 5.9), Color::splat(4.0));
        a.splat(0, glam::Vec2::new(1.5, 5.9), Color::splat(f32::NAN));
        b.splat(0, glam::Vec2::new(1.0, 5.0), Color::splat(2.0));
        b.splat(1, glam::Vec2::new(0.2, 0.2), Color::splat(1.0));
        a.splat(0, glam::Vec2::new(-0.5, 0.0), Color::splat(9.0)); // off the image
        assert!(
            a.layers[1].is_empty(),
            "a layer nobody splats to costs nothing"
        );
        film.add_splat_pass(&[a, b]);
        film.add_splat_pass(&[SplatBuffer::new(4, 6, 2)]);
        assert_eq!(film.dropped(), 1);
        assert_eq!(film.splat_passes(), 2);
        let img = film.snapshot(0);
        assert_eq!(img.get(1, 5), Color::splat(3.0));
        assert_eq!(img.get(0, 0), Color::ZERO);
        assert_eq!(film.snapshot(1).get(0, 0), Color::splat(0.5));
        // Passes of 6 and 0: sample variance 18, variance of the mean 9.
        assert!((film.variance_of_mean().get(1, 5).x - 9.0).abs() < 1e-5);
    }

    /// A pass's splat buffers, given back, are the next pass's: zeroed, their layer images'
    /// memory kept, their drop counts cleared; and the next pass's splats through them land
    /// as through new ones. Buffers of another size are not kept.
    #[test]
    fn recycled_splat_buffers_come_back_zeroed_with_their_memory() {
        let film = Film::new(4, 6, vec!["image".into(), "extra".into()]);
        let mut first = film.splat_buffers(2);
        assert_eq!(first.len(), 2);
        first[0].splat(1, glam::Vec2::new(2.5, 3.5), Color::splat(4.0));
        first[1].splat(0, glam::Vec2::new(0.5, 0.5), Color::splat(f32::INFINITY));
        let memory = first[0].layers[1].as_ptr();
        film.add_splat_pass(&first);
        film.recycle_splat_buffers(first);
        film.recycle_splat_buffers(vec![SplatBuffer::new(5, 6, 2), SplatBuffer::new(4, 6, 1)]);

        let mut second = film.splat_buffers(3);
        assert_eq!(second.len(), 3);
        let reused = second
            .iter()
            .position(|b| !b.layers[1].is_empty())
            .expect("the buffer that splatted to layer 1 comes back with its image");
        assert_eq!(second[reused].layers[1].as_ptr(), memory);
        assert!(second
            .iter()
            .all(|b| b.dropped == 0 && b.width == 4 && b.height == 6 && b.layers.len() == 2));
        assert!(second
            .iter()
            .flat_map(|b| b.layers.iter().flatten())
            .all(|c| *c == Color::ZERO));
        second[reused].splat(1, glam::Vec2::new(0.5, 0.5), Color::splat(2.0));
        film.add_splat_pass(&second);
        assert_eq!(film.dropped(), 1);
        // Two passes: 4 then 0 at (2, 3), 0 then 2 at (0, 0).
        let extra = film.snapshot(1);
        assert_eq!(extra.get(2, 3), Color::splat(2.0));
        assert_eq!(extra.get(0, 0), Color::splat(1.0));
        assert_eq!(film.snapshot(0).get(0, 0), Color::ZERO);
    }
}
