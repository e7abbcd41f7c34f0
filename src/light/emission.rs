//! Emission: the rays light paths start from (pbrt-v4 §12.1's `SampleLe`, SmallVCM's `Emit`),
//! and the densities with which they, and next event estimation, produce a given point and
//! direction on a light (`PdfLe`): what the MIS weights of every bidirectional method need.
//!
//! A light is chosen in proportion to its power, the same choice [`super::sample_li`] makes,
//! so the selection probability cancels wherever the two strategies' densities are compared.
//! Per light type, position and direction are sampled as follows:
//!
//! | light | position (pdf_pos) | direction (pdf_dir) |
//! | --- | --- | --- |
//! | area triangle | uniform by area (1/A) | cosine about the emitting normal (cos θ/π), one-sided |
//! | point | its position (delta) | uniform sphere (1/4π) |
//! | spot | its position (delta) | uniform within the outer cone (1/(2π(1 − cos θ_outer))), weighted by glTF's falloff |
//! | directional | uniform on a disc of the scene's bounding-sphere radius R, perpendicular to the light, outside the sphere (1/(πR²)) | its direction (delta) |

use super::{spot_falloff, Light};
use crate::math::{
    square_to_cosine_hemisphere, square_to_disk, square_to_triangle, square_to_uniform_cone,
    square_to_uniform_sphere, uniform_cone_pdf, Frame, UNIFORM_SPHERE_PDF,
};
use crate::scene::Scene;
use crate::Color;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};

/// A ray leaving a light.
#[derive(Clone, Copy, Debug)]
pub struct EmissionSample {
    /// The light it left.
    pub light: u32,
    pub origin: Vec3,
    pub dir: Vec3,
    /// Le·|cos θ| / (pmf · pdf_pos · pdf_dir): the power the light path carries.
    pub beta: Color,
    /// pmf · pdf_pos · pdf_dir, area density times solid-angle density (SmallVCM's
    /// `emissionPdfW`).
    pub pdf_emit: f32,
    /// pmf · pdf_pos: the density with which next event estimation picks this point, in
    /// area measure (for lights with a delta position, the selection probability alone).
    pub pdf_direct: f32,
    /// Cosine at the light between the emitting normal and `dir` (1 for punctual lights).
    pub cos_light: f32,
    /// A delta position or direction: no path from the camera can reach the light, only a
    /// connection to it.
    pub delta: bool,
    /// False for directional lights, whose first segment has no distance to square.
    pub finite: bool,
    /// The emitting triangle, for rays to skip (`u32::MAX` for punctual lights).
    pub triangle: u32,
}

/// Samples an emitted ray: `u_select` picks the light, `u_pos` the point, `u_dir` the direction.
/// Inlined always, into the light walk's AVX2 build (`crate::simd`): a call, it ran the
/// baseline build (3.3% of `light`'s time on `cornell-box` in `perf`).
#[inline(always)]
pub fn sample_le(
    scene: &Scene,
    u_select: Vec2,
    u_pos: Vec2,
    u_dir: Vec2,
) -> Option<EmissionSample> {
    let (index, pmf) = scene.light_sampler.sample(u_select)?;
    let light = index as u32;
    match scene.lights[index] {
        Light::Area {
            triangle,
            area,
            normal,
            vertices: v,
            material,
            ..
        } => {
            let b = square_to_triangle(u_pos);
            let b0 = 1.0 - b.x - b.y;
            let origin = v[0] * b0 + v[1] * b.x + v[2] * b.y;
            let local = square_to_cosine_hemisphere(u_dir);
            let cos_light = local.z;
            if !(cos_light > 0.0) {
                return None; // a direction in the light's plane carries nothing
            }
            let dir = Frame::from_normal(normal).to_world(local);
            let pdf_direct = pmf / area;
            let pdf_emit = pdf_direct * cos_light * FRAC_1_PI;
            Some(EmissionSample {
                light,
                origin,
                dir,
                beta: scene.emission_at(triangle, material, b) * (cos_light / pdf_emit),
                pdf_emit,
                pdf_direct,
                cos_light,
                delta: false,
                finite: true,
                triangle,
            })
        }
        Light::Point {
            position,
            intensity,
        } => {
            let dir = square_to_uniform_sphere(u_dir);
            Some(punctual(
                light,
                position,
                dir,
                intensity,
                pmf,
                UNIFORM_SPHERE_PDF,
            ))
        }
        Light::Spot {
            position,
            frame,
            intensity,
            cos_inner,
            cos_outer,
        } => {
            let local = square_to_uniform_cone(u_dir, cos_outer);
            let falloff = spot_falloff(local.z, cos_inner, cos_outer);
            if !(falloff > 0.0) {
                return None;
            }
            let dir = frame.to_world(local);
            let pdf_dir = uniform_cone_pdf(cos_outer);
            Some(punctual(
                light,
                position,
                dir,
                intensity * falloff,
                pmf,
                pdf_dir,
            ))
        }
        Light::Directional {
            direction,
            irradiance,
        } => {
            let (centre, radius) = scene.bounding_sphere();
            let d = square_to_disk(u_pos) * radius;
            let frame = Frame::from_normal(direction);
            // The disc touches the bounding sphere on the side the light comes from, so every
            // ray starts outside the scene; its points are spread over the disc's area πR².
            let origin = centre + frame.x * d.x + frame.y * d.y - direction * radius;
            let pdf_direct = pmf;
            let pdf_emit = pmf / (PI * radius * radius);
            Some(EmissionSample {
                light,
                origin,
                dir: direction,
                beta: irradiance / pdf_emit,
                pdf_emit,
                pdf_direct,
                cos_light: 1.0,
                delta: true,
                finite: false,
                triangle: u32::MAX,
            })
        }
    }
}

#[inline]
fn punctual(
    light: u32,
    position: Vec3,
    dir: Vec3,
    intensity: Color,
    pmf: f32,
    pdf_dir: f32,
) -> EmissionSample {
    let pdf_emit = pmf * pdf_dir;
    EmissionSample {
        light,
        origin: position,
        dir,
        beta: intensity / pdf_emit,
        pdf_emit,
        pdf_direct: pmf,
        cos_light: 1.0,
        delta: true,
        finite: true,
        triangle: u32::MAX,
    }
}

/// Densities of emitting from `point` on light `light` along `dir` (away from the light):
/// (pdf_emit, pdf_direct) as [`EmissionSample`] defines them, selection included; zero where
/// the light cannot emit that way. `point` is ignored for punctual lights.
#[inline]
pub fn pdf_le(scene: &Scene, light: u32, dir: Vec3) -> (f32, f32) {
    let pmf = scene.light_sampler.pmf(light as usize);
    match scene.lights[light as usize] {
        Light::Area { area, normal, .. } => {
            let cos = normal.dot(dir);
            if cos <= 0.0 {
                return (0.0, pmf / area);
            }
            (pmf / area * cos * FRAC_1_PI, pmf / area)
        }
        Light::Point { .. } => (pmf * UNIFORM_SPHERE_PDF, pmf),
        Light::Spot {
            frame, cos_outer, ..
        } => {
            let inside = frame.z.dot(dir) > cos_outer;
            (
                if inside {
                    pmf * uniform_cone_pdf(cos_outer)
                } else {
                    0.0
                },
                pmf,
            )
        }
        Light::Directional { .. } => {
            let (_, radius) = scene.bounding_sphere();
            (pmf / (PI * radius * radius), pmf)
        }
    }
}
