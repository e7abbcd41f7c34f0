//! Geometry helpers: orthonormal frames, sampling warps with their pdfs, and the
//! solid-angle ↔ area conversions every integrator uses.

mod frame;
mod icosphere;
mod trig;
mod warp;

pub use frame::Frame;
pub use icosphere::{icosphere, IndexedMesh};
pub use trig::{sin_cos_quarter_pi, sin_cos_turns};
pub use warp::*;

use glam::Vec3;

/// Luminance of linear Rec.709 RGB, used to weigh lights by power and for Russian roulette.
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Converts a solid-angle density at `from` towards a point at distance² `dist2`, whose surface
/// normal makes cosine `cos_at_target` with the connecting direction, into an area density
/// (pbrt-v4 eq. 4.9: dω = cos θ dA / r²).
#[inline]
pub fn solid_angle_to_area(pdf_solid_angle: f32, dist2: f32, cos_at_target: f32) -> f32 {
    pdf_solid_angle * cos_at_target.abs() / dist2
}

/// The inverse of [`solid_angle_to_area`].
#[inline]
pub fn area_to_solid_angle(pdf_area: f32, dist2: f32, cos_at_target: f32) -> f32 {
    let c = cos_at_target.abs();
    if c <= 0.0 {
        0.0
    } else {
        pdf_area * dist2 / c
    }
}
