//! The rough conductor: Trowbridge–Reitz (GGX) microfacets with α = roughness², separable
//! Smith masking–shadowing G1(ωo)·G1(ωi), and a constant reflectance in place of Fresnel
//! (`SCENES.md`). Sampled by the distribution of visible normals (Heitz, "Sampling the GGX
//! Distribution of Visible Normals", JCGT 2018), so the pdf is D_ωo(ωh) / (4 |ωo·ωh|).

use super::{to_upper, BsdfSample};
use crate::Color;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// D(ωh) = 1 / (π α² cos⁴θh (1 + tan²θh/α²)²) (Walter et al. 2007, eq. 33).
#[inline]
fn d(alpha: f32, wh: Vec3) -> f32 {
    let a2 = alpha * alpha;
    let t = wh.x * wh.x / a2 + wh.y * wh.y / a2 + wh.z * wh.z;
    1.0 / (PI * a2 * t * t)
}

/// Smith's Λ for GGX (Heitz 2014, eq. 72).
#[inline]
fn lambda(alpha: f32, w: Vec3) -> f32 {
    let cos2 = w.z * w.z;
    if cos2 <= 0.0 {
        return f32::INFINITY;
    }
    let tan2 = (1.0 - cos2).max(0.0) / cos2;
    0.5 * ((1.0 + alpha * alpha * tan2).sqrt() - 1.0)
}

#[inline]
fn g1(alpha: f32, w: Vec3) -> f32 {
    1.0 / (1.0 + lambda(alpha, w))
}

#[inline(always)]
pub fn eval(reflectance: Color, alpha: f32, wo: Vec3, wi: Vec3) -> Color {
    let (wo, wi) = to_upper(wo, wi);
    if wi.z <= 0.0 || wo.z <= 0.0 {
        return Color::ZERO;
    }
    let wh = (wo + wi).normalize_or_zero();
    if wh == Vec3::ZERO {
        return Color::ZERO;
    }
    reflectance * (d(alpha, wh) * g1(alpha, wo) * g1(alpha, wi) / (4.0 * wo.z * wi.z))
}

#[inline]
pub fn pdf(alpha: f32, wo: Vec3, wi: Vec3) -> f32 {
    let (wo, wi) = to_upper(wo, wi);
    if wi.z <= 0.0 || wo.z <= 0.0 {
        return 0.0;
    }
    let wh = (wo + wi).normalize_or_zero();
    if wh == Vec3::ZERO {
        return 0.0;
    }
    // Visible normal density D_ωo(ωh) = G1(ωo) max(0, ωo·ωh) D(ωh) / cos θo (Heitz 2018, eq. 3),
    // then the reflection Jacobian 1 / (4 ωo·ωh).
    let dv = g1(alpha, wo) * wo.dot(wh).max(0.0) * d(alpha, wh) / wo.z;
    dv / (4.0 * wo.dot(wh))
}

/// Inlined always so that it is compiled into the integrators' AVX2 walks: called, it ran the
/// baseline build (veach-mis: 8% of `mis`'s time, outside the walk).
#[inline(always)]
pub fn sample(reflectance: Color, alpha: f32, wo: Vec3, u: Vec2) -> Option<BsdfSample> {
    let flip = wo.z < 0.0;
    let wo_up = if flip { -wo } else { wo };
    if wo_up.z == 0.0 {
        return None;
    }
    let wh = sample_visible_normal(alpha, wo_up, u);
    let wi_up = 2.0 * wo_up.dot(wh) * wh - wo_up;
    if wi_up.z <= 0.0 {
        return None;
    }
    let wi = if flip { -wi_up } else { wi_up };
    let pdf = pdf(alpha, wo, wi);
    if pdf <= 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi,
        f: eval(reflectance, alpha, wo, wi),
        pdf,
        delta: false,
        eta: 1.0,
    })
}

/// Heitz 2018, listing 1: stretch, sample the projected hemisphere, unstretch. Inlined always,
/// as [`sample`] is: left to LLVM it stayed a call into the baseline build (5.6% of `mis` on
/// `glossy-corner` in `perf`).
#[inline(always)]
fn sample_visible_normal(alpha: f32, wo: Vec3, u: Vec2) -> Vec3 {
    let vh = Vec3::new(alpha * wo.x, alpha * wo.y, wo.z).normalize();
    let len2 = vh.x * vh.x + vh.y * vh.y;
    let t1 = if len2 > 0.0 {
        Vec3::new(-vh.y, vh.x, 0.0) / len2.sqrt()
    } else {
        Vec3::X
    };
    let t2 = vh.cross(t1);
    let r = u.x.sqrt();
    let (sin, cos) = crate::math::sin_cos_turns(u.y);
    let p1 = r * cos;
    let mut p2 = r * sin;
    let s = 0.5 * (1.0 + vh.z);
    p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
    let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
    Vec3::new(alpha * nh.x, alpha * nh.y, nh.z.max(1e-6)).normalize()
}
