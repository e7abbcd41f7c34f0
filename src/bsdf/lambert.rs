//! The ideal diffuse reflector: f = albedo / π, sampled by the cosine-weighted hemisphere.

use super::{to_upper, BsdfSample};
use crate::math::{cosine_hemisphere_pdf, square_to_cosine_hemisphere};
use crate::Color;
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

#[inline]
pub fn eval(albedo: Color, wo: Vec3, wi: Vec3) -> Color {
    if wo.z * wi.z <= 0.0 {
        return Color::ZERO;
    }
    albedo * FRAC_1_PI
}

#[inline]
pub fn pdf(wo: Vec3, wi: Vec3) -> f32 {
    let (_, wi) = to_upper(wo, wi);
    cosine_hemisphere_pdf(wi.z)
}

#[inline]
pub fn sample(albedo: Color, wo: Vec3, u: Vec2) -> Option<BsdfSample> {
    let mut wi = square_to_cosine_hemisphere(u);
    if wi.z <= 0.0 {
        return None;
    }
    let pdf = cosine_hemisphere_pdf(wi.z);
    if wo.z < 0.0 {
        wi = -wi;
    }
    Some(BsdfSample {
        wi,
        f: albedo * FRAC_1_PI,
        pdf,
        delta: false,
        eta: 1.0,
    })
}
