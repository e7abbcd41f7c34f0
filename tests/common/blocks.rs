//! Comparing a render with a reference on block means, each block judged against its own
//! standard error: the render's from the film's per-pixel variance, the reference's from its
//! own pixel-to-pixel noise. Pixels are never compared one by one (a reference of a few
//! thousand spp is itself noisy per pixel); block means of 16×16 pixels are good to a fraction
//! of a percent.

use bidirlab::film::{Film, LayerImage};

/// Per block and channel: mean and variance of the mean.
#[derive(Clone, Debug)]
pub struct BlockImage {
    pub blocks_x: u32,
    pub blocks_y: u32,
    pub mean: Vec<[f64; 3]>,
    pub var: Vec<[f64; 3]>,
    /// Pixels of the block that the mask keeps.
    pub kept: Vec<u32>,
}

/// A reference's mask: true where pixels are compared.
pub type Mask = Option<Vec<bool>>;

fn block_of(x: u32, y: u32, block: u32, blocks_x: u32) -> usize {
    ((y / block) * blocks_x + x / block) as usize
}

/// Block means of `img`, with `var` (per-pixel variance of the pixel's mean) summed into the
/// variance of each block mean; pixels outside `mask` are left out.
pub fn blocks(img: &LayerImage, var: Option<&LayerImage>, block: u32, mask: &Mask) -> BlockImage {
    let (bx, by) = (img.width / block, img.height / block);
    let n = (bx * by) as usize;
    let mut out = BlockImage {
        blocks_x: bx,
        blocks_y: by,
        mean: vec![[0.0; 3]; n],
        var: vec![[0.0; 3]; n],
        kept: vec![0; n],
    };
    for y in 0..by * block {
        for x in 0..bx * block {
            let i = (y * img.width + x) as usize;
            if mask.as_ref().is_some_and(|m| !m[i]) {
                continue;
            }
            let b = block_of(x, y, block, bx);
            out.kept[b] += 1;
            for c in 0..3 {
                out.mean[b][c] += img.pixels[i][c] as f64;
                if let Some(v) = var {
                    out.var[b][c] += v.pixels[i][c] as f64;
                }
            }
        }
    }
    for b in 0..n {
        let k = out.kept[b].max(1) as f64;
        for c in 0..3 {
            out.mean[b][c] /= k;
            out.var[b][c] /= k * k;
        }
    }
    out
}

/// Per-pixel noise variance of a converged image estimated from the image alone: the
/// difference between a pixel and the mean of its four neighbours has variance 1.25 σ² where
/// the signal is locally linear; the median over a block (divided by 0.455, the median of χ²₁)
/// keeps the edges and features inside the block, a minority of its pixels, from passing for
/// noise. Returns a per-pixel variance image (each pixel gets its block's estimate).
pub fn estimated_pixel_noise(img: &LayerImage, block: u32) -> LayerImage {
    let (w, h) = (img.width, img.height);
    let mut out = LayerImage::new(w, h);
    for by in 0..h / block {
        for bx in 0..w / block {
            let mut est = [0.0f32; 3];
            for (c, e) in est.iter_mut().enumerate() {
                let mut d2 = Vec::with_capacity((block * block) as usize);
                for y in by * block..(by + 1) * block {
                    for x in bx * block..(bx + 1) * block {
                        if x == 0 || y == 0 || x + 1 >= w || y + 1 >= h {
                            continue;
                        }
                        let n = (img.get(x - 1, y)[c]
                            + img.get(x + 1, y)[c]
                            + img.get(x, y - 1)[c]
                            + img.get(x, y + 1)[c])
                            / 4.0;
                        d2.push((img.get(x, y)[c] - n).powi(2));
                    }
                }
                if d2.is_empty() {
                    continue;
                }
                let mid = d2.len() / 2;
                let median = *d2.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
                *e = median / (1.25 * 0.455);
            }
            for y in by * block..(by + 1) * block {
                for x in bx * block..(bx + 1) * block {
                    out.pixels[(y * w + x) as usize] = glam::Vec3::from(est);
                }
            }
        }
    }
    out
}

/// How a render compares with a reference, over the blocks both judge meaningful.
#[derive(Debug)]
pub struct Comparison {
    pub worst_z: f64,
    pub worst_block: (u32, u32, usize),
    /// Per channel: Σ render / Σ reference − 1 over the compared blocks, and its standard error.
    pub relative_bias: [f64; 3],
    pub bias_se: [f64; 3],
    pub compared: usize,
    pub skipped: usize,
}

/// Compares block means of `ours` (with its per-pixel variance of the mean) against the
/// reference's (with its per-pixel noise variance). A block-channel is skipped when the
/// reference's own relative standard error there exceeds `max_reference_se` (not converged).
pub fn compare(ours: &BlockImage, reference: &BlockImage, max_reference_se: f64) -> Comparison {
    let mut c = Comparison {
        worst_z: 0.0,
        worst_block: (0, 0, 0),
        relative_bias: [0.0; 3],
        bias_se: [0.0; 3],
        compared: 0,
        skipped: 0,
    };
    let (mut sum_a, mut sum_r, mut var_a, mut var_r) =
        ([0.0f64; 3], [0.0f64; 3], [0.0f64; 3], [0.0f64; 3]);
    for b in 0..ours.mean.len() {
        if ours.kept[b] == 0 {
            continue;
        }
        for ch in 0..3 {
            let (a, r) = (ours.mean[b][ch], reference.mean[b][ch]);
            let (va, vr) = (ours.var[b][ch], reference.var[b][ch]);
            if r > 0.0 && vr.sqrt() > max_reference_se * r {
                c.skipped += 1;
                continue;
            }
            c.compared += 1;
            sum_a[ch] += a;
            sum_r[ch] += r;
            var_a[ch] += va;
            var_r[ch] += vr;
            let sd = (va + vr).sqrt();
            if sd < 1e-12 {
                assert!(
                    (a - r).abs() < 1e-6 * (1.0 + r),
                    "block {b} differs where both are exact: {a} vs {r}"
                );
                continue;
            }
            let z = (a - r).abs() / sd;
            if z > c.worst_z {
                c.worst_z = z;
                c.worst_block = (b as u32 % ours.blocks_x, b as u32 / ours.blocks_x, ch);
            }
        }
    }
    for ch in 0..3 {
        if sum_r[ch] > 0.0 {
            c.relative_bias[ch] = sum_a[ch] / sum_r[ch] - 1.0;
            c.bias_se[ch] = (var_a[ch] + var_r[ch]).sqrt() / sum_r[ch];
        }
    }
    c
}

/// The render's block image from its film's image layer.
pub fn film_blocks(film: &Film, block: u32, mask: &Mask) -> BlockImage {
    blocks(
        &film.snapshot(0),
        Some(&film.variance_of_mean()),
        block,
        mask,
    )
}

/// Block means of independent renders of one configuration (different seeds; `each` their
/// own block means, from [`blocks`] without variances), with each
/// block's variance of the mean taken from the spread of the renders' block means. For the
/// methods whose pixels share light-path products within a pass (a pass's VPLs or photon map
/// light every pixel), pixel errors are correlated across a block, so the per-pixel variance
/// of [`film_blocks`] would understate a block's error; independent renders do not.
pub fn batch_blocks(each: &[BlockImage]) -> BlockImage {
    assert!(each.len() >= 2, "a spread needs two renders or more");
    let n = each.len() as f64;
    let mut out = BlockImage {
        blocks_x: each[0].blocks_x,
        blocks_y: each[0].blocks_y,
        mean: vec![[0.0; 3]; each[0].mean.len()],
        var: vec![[0.0; 3]; each[0].mean.len()],
        kept: each[0].kept.clone(),
    };
    for b in 0..out.mean.len() {
        for c in 0..3 {
            let mean = each.iter().map(|e| e.mean[b][c]).sum::<f64>() / n;
            let spread = each
                .iter()
                .map(|e| (e.mean[b][c] - mean).powi(2))
                .sum::<f64>()
                / (n - 1.0);
            out.mean[b][c] = mean;
            out.var[b][c] = spread / n;
        }
    }
    out
}
