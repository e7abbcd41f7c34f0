//! Warps from the unit square to directions and points, each beside its density.

use super::trig::{sin_cos_quarter_pi, sin_cos_turns};
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};

/// Concentric square-to-disk map (Shirley & Chiu 1997), area-preserving up to a constant.
#[inline]
pub fn square_to_disk(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    // θ = π/4 · o.y/o.x, or π/2 − π/4 · o.x/o.y, whose cosine and sine are the sine and
    // cosine of π/4 · o.x/o.y.
    if o.x.abs() > o.y.abs() {
        let (sin, cos) = sin_cos_quarter_pi(o.y / o.x);
        o.x * Vec2::new(cos, sin)
    } else {
        let (sin, cos) = sin_cos_quarter_pi(o.x / o.y);
        o.y * Vec2::new(sin, cos)
    }
}

/// Cosine-weighted hemisphere around +z (Malley's method); pdf = cos θ / π.
#[inline]
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = square_to_disk(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

#[inline]
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// Uniform direction on the unit sphere; pdf = 1 / 4π.
#[inline]
pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (sin, cos) = sin_cos_turns(u.y);
    Vec3::new(r * cos, r * sin, z)
}

pub const UNIFORM_SPHERE_PDF: f32 = 1.0 / (4.0 * PI);

/// Uniform direction in the cone around +z of half-angle acos(cos_max);
/// pdf = 1 / (2π(1 − cos_max)).
#[inline]
pub fn square_to_uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    let z = 1.0 - u.x * (1.0 - cos_max);
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (sin, cos) = sin_cos_turns(u.y);
    Vec3::new(r * cos, r * sin, z)
}

#[inline]
pub fn uniform_cone_pdf(cos_max: f32) -> f32 {
    1.0 / (2.0 * PI * (1.0 - cos_max))
}

/// Uniform barycentrics on a triangle by the low-distortion map of Heitz,
/// "A Low-Distortion Map Between Triangle and Square" (2019). Returns (b1, b2); b0 = 1 − b1 − b2.
#[inline]
pub fn square_to_triangle(u: Vec2) -> Vec2 {
    let (b0, b1);
    if u.x < u.y {
        b0 = u.x / 2.0;
        b1 = u.y - b0;
    } else {
        b1 = u.y / 2.0;
        b0 = u.x - b1;
    }
    Vec2::new(b1, 1.0 - b0 - b1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Monte Carlo integral of the density over its domain must be 1: E[1/pdf] = measure.
    #[test]
    fn cosine_hemisphere_density_integrates_to_one() {
        let n = 200_000;
        let mut rng = crate::sampler::Pcg32::new(7, 1);
        let mut sum = 0.0f64;
        for _ in 0..n {
            let d = square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()));
            sum += (cosine_hemisphere_pdf(d.z) / UNIFORM_SPHERE_PDF) as f64;
        }
        let mean = sum / n as f64;
        assert!((mean - 1.0).abs() < 0.01, "{mean}");
        for _ in 0..1000 {
            let d = square_to_cosine_hemisphere(Vec2::new(rng.next_f32(), rng.next_f32()));
            assert!(d.z >= 0.0 && (d.length() - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn triangle_warp_stays_inside() {
        let mut rng = crate::sampler::Pcg32::new(3, 2);
        let mut mean = Vec2::ZERO;
        let n = 100_000;
        for _ in 0..n {
            let b = square_to_triangle(Vec2::new(rng.next_f32(), rng.next_f32()));
            assert!(b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 + 1e-6);
            mean += b;
        }
        mean /= n as f32;
        // The centroid of a uniform triangle distribution has barycentrics (1/3, 1/3).
        assert!((mean - Vec2::splat(1.0 / 3.0)).length() < 0.005, "{mean}");
    }
}
