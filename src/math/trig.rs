//! Sine and cosine of the angles the sampling warps make, without libm's general range
//! reduction. Every warp's angle is a fraction of a known range (2π·u for u in [0, 1), π/4·q
//! for q in [−1, 1] in the concentric disk map), so the reduction to [−π/4, π/4] is exact
//! arithmetic on that fraction, and what is left is the two short polynomials of Cephes's
//! `sinf`/`cosf` kernels (Moshier, "Methods and Programs for Mathematical Functions", 1989),
//! accurate to about an ulp there. Inlined into the walks: libm's `sincosf` was an out-of-line
//! call (3.5% of `mis` on `door` in `perf`) whose argument reduction handles any float.

use std::f32::consts::FRAC_PI_4;

/// (sin, cos) of `q · π/4` for q in [−1, 1].
#[inline(always)]
pub fn sin_cos_quarter_pi(q: f32) -> (f32, f32) {
    let x = q * FRAC_PI_4;
    let z = x * x;
    let sin = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * x + x;
    let cos = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    (sin, cos)
}

/// (sin, cos) of `2π · turns`, for `turns` in [0, 1] (a sample number): split into the nearest
/// quarter turn k and a remainder of at most an eighth of a turn, both exact in f32, then
/// rotated by k quarter turns.
#[inline(always)]
pub fn sin_cos_turns(turns: f32) -> (f32, f32) {
    let quarters = 4.0 * turns;
    // Rounded to the nearest integer by adding and taking away 1.5 · 2²³ (exact for |x| < 2²²):
    // `f32::round` is a call to libm's `roundf` in the baseline x86-64 build.
    const ROUNDER: f32 = 12_582_912.0;
    let k = (quarters + ROUNDER) - ROUNDER;
    let (s, c) = sin_cos_quarter_pi(2.0 * (quarters - k));
    // sin and cos of (θ + kπ/2): swap for odd k, negate by the quadrant.
    let (s, c) = if (k as i32) & 1 == 0 { (s, c) } else { (c, -s) };
    if (k as i32) & 2 == 0 {
        (s, c)
    } else {
        (-s, -c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against f64's sin and cos on a dense grid of each function's domain: within 2.5e-7 of
    /// the exact value in absolute terms (the f32 result's own rounding is up to 6e-8 near 1),
    /// and sin² + cos² within 5e-7 of one.
    #[test]
    fn match_f64_sin_and_cos_within_2_5e_7() {
        let n = 1 << 20;
        let mut worst = 0.0f64;
        for i in 0..=n {
            let q = -1.0 + 2.0 * i as f32 / n as f32;
            let (s, c) = sin_cos_quarter_pi(q);
            let a = q as f64 * std::f64::consts::FRAC_PI_4;
            worst = worst.max((s as f64 - a.sin()).abs().max((c as f64 - a.cos()).abs()));
            assert!(((s * s + c * c) - 1.0).abs() < 5e-7, "q = {q}");

            let t = i as f32 / n as f32;
            let (s, c) = sin_cos_turns(t);
            let a = t as f64 * std::f64::consts::TAU;
            worst = worst.max((s as f64 - a.sin()).abs().max((c as f64 - a.cos()).abs()));
        }
        assert!(worst < 2.5e-7, "largest error {worst:e}");
        // Exact values where the rotation alone decides them (`==` takes either sign of
        // zero; no caller depends on it).
        assert_eq!(sin_cos_turns(0.0), (0.0, 1.0));
        assert_eq!(sin_cos_turns(0.25), (1.0, 0.0));
        assert_eq!(sin_cos_turns(0.5), (0.0, -1.0));
        assert_eq!(sin_cos_turns(0.75), (-1.0, -0.0));
        assert_eq!(sin_cos_turns(1.0), (-0.0, 1.0));
    }
}
