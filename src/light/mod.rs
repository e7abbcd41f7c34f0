//! Emitters: one-sided emissive triangles, and the punctual lights of KHR_lights_punctual
//! (point, spot, directional), which are delta lights: they can be connected to, never hit.
//!
//! A light is chosen in proportion to its power ([`LightSampler`]); a point on an emissive
//! triangle uniformly by area. [`sample_li`] samples a light towards a receiving point and
//! [`pdf_li`] gives the same strategy's density for a direction found by BSDF sampling, as MIS
//! needs; both are solid-angle densities that include the light-selection probability.

mod clearance;
mod distribution;
mod emission;
mod on_screen;

pub use clearance::ClearBall;
pub use distribution::Distribution1D;
pub use emission::{pdf_le, sample_le, EmissionSample};
pub use on_screen::EmitterFootprint;

use crate::math::{area_to_solid_angle, luminance, square_to_triangle, Frame};
use crate::scene::{Material, PunctualLight, Scene, Triangle};
use crate::Color;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

#[derive(Clone, Debug)]
pub enum Light {
    /// Emissive triangle `triangle`, emitting towards its counter-clockwise normal. Its
    /// vertices and material are copied here, so that sampling a point on it reads this one
    /// record rather than following the index to the triangle's (a light chosen at random is
    /// rarely in cache: on `veach-mis`, 5 120 emissive triangles, the loads of the light and
    /// then of its triangle were 13% of `mis`'s time in `perf`).
    Area {
        triangle: u32,
        area: f32,
        normal: Vec3,
        vertices: [Vec3; 3],
        material: u32,
        /// The ball round this triangle's emitter that shadow rays to it need not enter, or
        /// [`ClearBall::NONE`].
        clear: ClearBall,
    },
    /// Radiant intensity in W/sr.
    Point { position: Vec3, intensity: Color },
    /// glTF spot: intensity times the smooth cone falloff between the inner and outer angles.
    Spot {
        position: Vec3,
        frame: Frame,
        intensity: Color,
        cos_inner: f32,
        cos_outer: f32,
    },
    /// Irradiance in W/m² perpendicular to `direction` (the way the light travels).
    Directional { direction: Vec3, irradiance: Color },
}

impl Light {
    pub fn is_delta(&self) -> bool {
        !matches!(self, Light::Area { .. })
    }

    /// Emitted power (luminance of W), the light-selection weight. `radius` bounds the scene,
    /// so that a directional light's power is what crosses the scene's disk.
    pub fn power(&self, scene_radius: f32, emission: Color) -> f32 {
        match self {
            // ∫∫ Le cos θ dω dA = π Le A for a one-sided Lambertian emitter.
            Light::Area { area, .. } => PI * area * luminance(emission),
            Light::Point { intensity, .. } => 4.0 * PI * luminance(*intensity),
            Light::Spot {
                intensity,
                cos_inner,
                cos_outer,
                ..
            } => {
                // ∫ falloff dω: full intensity inside the inner cone, then the squared linear
                // ramp in cos θ, whose mean over the ramp is 1/3.
                let ramp = (cos_inner - cos_outer).max(0.0) / 3.0;
                2.0 * PI * ((1.0 - cos_inner) + ramp) * luminance(*intensity)
            }
            Light::Directional { irradiance, .. } => {
                PI * scene_radius * scene_radius * luminance(*irradiance)
            }
        }
    }
}

/// glTF's spot falloff: the square of a linear ramp in cos θ between the outer and inner
/// cone (KHR_lights_punctual, "Inner and Outer Cone Angles").
#[inline]
pub fn spot_falloff(cos_theta: f32, cos_inner: f32, cos_outer: f32) -> f32 {
    let scale = 1.0 / (cos_inner - cos_outer).max(0.001);
    let a = ((cos_theta - cos_outer) * scale).clamp(0.0, 1.0);
    a * a
}

/// Builds the light list: one area light per emissive triangle of non-zero area, then the
/// punctual lights. Returns the lights and, per triangle, its light index (or `u32::MAX`).
pub fn collect_lights(
    triangles: &[Triangle],
    materials: &[Material],
    punctual: &[PunctualLight],
) -> (Vec<Light>, Vec<u32>) {
    let mut lights = Vec::new();
    let mut triangle_light = vec![u32::MAX; triangles.len()];
    let emissive: Vec<u32> = (0..triangles.len() as u32)
        .filter(|&i| {
            let t = &triangles[i as usize];
            let area = t.area();
            materials[t.material as usize].is_emissive() && area > 0.0 && area.is_finite()
        })
        .collect();
    let balls = clearance::clear_balls(triangles, &emissive);
    for (&i, clear) in emissive.iter().zip(balls) {
        let t = &triangles[i as usize];
        let c = t.cross();
        triangle_light[i as usize] = lights.len() as u32;
        lights.push(Light::Area {
            triangle: i,
            area: 0.5 * c.length(),
            normal: c.normalize(),
            vertices: t.p,
            material: t.material,
            clear,
        });
    }
    for p in punctual {
        lights.push(match *p {
            PunctualLight::Point {
                position,
                intensity,
            } => Light::Point {
                position,
                intensity,
            },
            PunctualLight::Spot {
                position,
                direction,
                intensity,
                inner_cone,
                outer_cone,
            } => Light::Spot {
                position,
                frame: Frame::from_normal(direction.normalize()),
                intensity,
                cos_inner: inner_cone.cos(),
                cos_outer: outer_cone.cos(),
            },
            PunctualLight::Directional {
                direction,
                irradiance,
            } => Light::Directional {
                direction: direction.normalize(),
                irradiance,
            },
        });
    }
    (lights, triangle_light)
}

/// Chooses lights in proportion to power.
pub struct LightSampler {
    distribution: Distribution1D,
}

impl LightSampler {
    /// `powers[i]` is light i's emitted power ([`Light::power`]).
    pub fn new(powers: &[f32]) -> Self {
        LightSampler {
            distribution: Distribution1D::new(powers),
        }
    }

    /// Picks a light: (index, probability).
    #[inline]
    pub fn sample(&self, u: Vec2) -> Option<(usize, f32)> {
        self.distribution.sample(u.x, u.y)
    }

    #[inline]
    pub fn pmf(&self, light: usize) -> f32 {
        self.distribution.pmf(light)
    }

    pub fn is_empty(&self) -> bool {
        self.distribution.is_empty()
    }
}

/// A light sample towards a receiving point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Incident radiance (area lights) or intensity/r² (point and spot) or irradiance
    /// (directional) arriving along `wi`, before visibility.
    pub li: Color,
    /// Unit direction from the receiver towards the light.
    pub wi: Vec3,
    /// The sampled point on the light (for directional lights: a point beyond the scene).
    pub point: Vec3,
    pub distance: f32,
    /// Solid-angle density including the selection probability; for delta lights, the
    /// selection probability alone.
    pub pdf: f32,
    pub delta: bool,
    /// The light's triangle, for the shadow ray to skip (`u32::MAX` for punctual lights).
    pub triangle: u32,
    /// Its index in the scene's light list.
    pub light: u32,
    /// False for directional lights (`distance` is then a point beyond the scene, not a
    /// distance to square).
    pub finite: bool,
    /// How much of the segment's light end nothing can block ([`ClearBall`]): the shadow ray
    /// stops this far short of `point`. Zero for punctual lights.
    pub clear_distance: f32,
}

/// Samples a light and a point on it as seen from `p` (pbrt-v4 §12.2).
#[inline(always)]
pub fn sample_li(scene: &Scene, p: Vec3, u_select: Vec2, u: Vec2) -> Option<LightSample> {
    let (index, pmf) = scene.light_sampler.sample(u_select)?;
    match scene.lights[index] {
        Light::Area {
            triangle,
            area,
            normal,
            vertices: v,
            material,
            clear,
        } => {
            let b = square_to_triangle(u);
            let b0 = 1.0 - b.x - b.y;
            let q = v[0] * b0 + v[1] * b.x + v[2] * b.y;
            let d = q - p;
            let dist2 = d.length_squared();
            if !(dist2 > 0.0) {
                return None;
            }
            let distance = dist2.sqrt();
            let wi = d / distance;
            let cos_light = -wi.dot(normal);
            if cos_light <= 0.0 {
                return None; // the back of a one-sided emitter
            }
            Some(LightSample {
                li: scene.emission_at(triangle, material, b),
                wi,
                point: q,
                distance,
                // Uniform by area (pdf 1/A), converted to solid angle at p.
                pdf: pmf * area_to_solid_angle(1.0 / area, dist2, cos_light),
                delta: false,
                triangle,
                light: index as u32,
                finite: true,
                clear_distance: clear.clear_distance(p, wi, distance),
            })
        }
        Light::Point {
            position,
            intensity,
        } => point_sample(p, position, intensity, pmf, index),
        Light::Spot {
            position,
            frame,
            intensity,
            cos_inner,
            cos_outer,
        } => {
            let mut s = point_sample(p, position, intensity, pmf, index)?;
            s.li *= spot_falloff((-s.wi).dot(frame.z), cos_inner, cos_outer);
            Some(s)
        }
        Light::Directional {
            direction,
            irradiance,
        } => {
            let (_, radius) = scene.bounding_sphere();
            let distance = 2.0 * radius + (p - scene.bounding_sphere().0).length();
            Some(LightSample {
                li: irradiance,
                wi: -direction,
                point: p - direction * distance,
                distance,
                pdf: pmf,
                delta: true,
                triangle: u32::MAX,
                light: index as u32,
                finite: false,
                clear_distance: 0.0,
            })
        }
    }
}

#[inline]
fn point_sample(
    p: Vec3,
    position: Vec3,
    intensity: Color,
    pmf: f32,
    index: usize,
) -> Option<LightSample> {
    let d = position - p;
    let dist2 = d.length_squared();
    if !(dist2 > 0.0) {
        return None;
    }
    let distance = dist2.sqrt();
    Some(LightSample {
        li: intensity / dist2,
        wi: d / distance,
        point: position,
        distance,
        pdf: pmf,
        delta: true,
        triangle: u32::MAX,
        light: index as u32,
        finite: true,
        clear_distance: 0.0,
    })
}

/// The density with which [`sample_li`] from `p` would have produced the point `q` on emissive
/// triangle `triangle` (solid angle at `p`, selection included): the light strategy's pdf for
/// a direction found by BSDF sampling.
#[inline(always)]
pub fn pdf_li(scene: &Scene, p: Vec3, triangle: u32, q: Vec3) -> f32 {
    let index = scene.triangle_light[triangle as usize];
    if index == u32::MAX {
        return 0.0;
    }
    if let Light::Area { area, normal, .. } = scene.lights[index as usize] {
        let d = q - p;
        let dist2 = d.length_squared();
        let cos_light = -d.dot(normal) / dist2.sqrt();
        if cos_light <= 0.0 {
            return 0.0;
        }
        scene.light_sampler.pmf(index as usize) * area_to_solid_angle(1.0 / area, dist2, cos_light)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{SceneBuilder, Texture, TextureRef, WrapMode};

    /// The barycentric weights (b1, b2) of `q` on the triangle `p`.
    fn barycentrics(p: [Vec3; 3], q: Vec3) -> Vec2 {
        let (e1, e2, d) = (p[1] - p[0], p[2] - p[0], q - p[0]);
        let n = e1.cross(e2);
        let inv = 1.0 / n.length_squared();
        Vec2::new(d.cross(e2).dot(n) * inv, e1.cross(d).dot(n) * inv)
    }

    /// An area light keeps a copy of its triangle's vertices and material, and reads the
    /// triangle itself only for a textured emitter's texture coordinates: on a triangle whose
    /// emission is a texture varying across it, the radiance of every light sample
    /// ([`sample_li`]) and emitted ray ([`sample_le`]) is the texture's at the sampled point,
    /// and the point lies on the triangle.
    #[test]
    fn textured_emitters_are_sampled_with_the_texture_at_the_point() {
        let mut b = SceneBuilder::new("textured emitter");
        // Four texels, red to blue along u, bilinearly filtered: the radiance varies with the
        // point across the whole triangle.
        b.textures.push(Texture {
            width: 4,
            height: 1,
            texels: vec![
                Color::new(4.0, 0.0, 0.0),
                Color::new(0.0, 3.0, 0.0),
                Color::new(0.0, 0.0, 2.0),
                Color::new(1.0, 1.0, 1.0),
            ],
            alpha: Vec::new(),
            wrap_s: WrapMode::ClampToEdge,
            wrap_t: WrapMode::ClampToEdge,
        });
        let mut m = Material::emissive(Color::splat(0.5), Color::new(1.0, 2.0, 0.5));
        m.emissive_texture = Some(TextureRef::plain(0));
        let material = b.add_material(m);
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y];
        b.add_flat_triangle(p, material);
        b.triangles[0].uv = [
            Vec2::new(0.0, 0.5),
            Vec2::new(1.0, 0.5),
            Vec2::new(0.5, 0.5),
        ];
        let scene = b.build();
        let expected = |q: Vec3| {
            let bary = barycentrics(p, q);
            scene.emission(0, scene.uv_at(0, bary.x, bary.y))
        };
        let receiver = Vec3::new(0.2, 0.2, -1.0);
        let mut rng = crate::sampler::Pcg32::new(7, 3);
        let mut u2 = || Vec2::new(rng.next_f32(), rng.next_f32());
        let (mut reds, mut blues) = (0, 0);
        for _ in 0..2_000 {
            // The triangle faces +z, so the receiver below it sees only its back: sample
            // from above.
            let above = receiver * Vec3::new(1.0, 1.0, -1.0);
            let ls = sample_li(&scene, above, u2(), u2()).expect("the light faces the point");
            let bary = barycentrics(p, ls.point);
            assert!(bary.min_element() > -1e-5 && bary.x + bary.y < 1.0 + 1e-5);
            assert!((ls.li - expected(ls.point)).abs().max_element() < 1e-4);
            reds += (ls.li.x > ls.li.z) as u32;
            blues += (ls.li.z > ls.li.x) as u32;
            let le = sample_le(&scene, u2(), u2(), u2()).expect("an emitted ray");
            let radiance = le.beta * (le.pdf_emit / le.cos_light);
            assert!((radiance - expected(le.origin)).abs().max_element() < 1e-3);
        }
        // The texture did vary over the points drawn, so the comparison was not of constants.
        assert!(reds > 100 && blues > 100, "{reds} red, {blues} blue");
    }
}
