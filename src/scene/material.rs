//! The mapping from glTF metallic-roughness materials to the small set of models the renderer
//! knows (`SCENES.md`, "Materials"), and the per-hit construction of their BSDFs.

use crate::bsdf::{Bsdf, Lobe};
use crate::Color;
use glam::Vec2;

use super::Texture;

/// Which model(s) a material maps to; `info` counts materials by this.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum MaterialModel {
    Lambertian,
    Mirror,
    RoughConductor,
    Dielectric,
    /// A stochastic blend of the above (see [`Material::bsdf`]).
    Blend,
}

impl MaterialModel {
    pub fn name(self) -> &'static str {
        match self {
            MaterialModel::Lambertian => "lambertian",
            MaterialModel::Mirror => "mirror",
            MaterialModel::RoughConductor => "rough conductor (GGX)",
            MaterialModel::Dielectric => "smooth dielectric",
            MaterialModel::Blend => "blend",
        }
    }
}

#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    pub base_color: Color,
    pub base_color_texture: Option<u32>,
    pub metallic: f32,
    pub roughness: f32,
    pub transmission: f32,
    pub ior: f32,
    /// Emitted radiance W/(sr·m²): emissiveFactor × emissiveStrength.
    pub emission: Color,
    pub emissive_texture: Option<u32>,
}

impl Material {
    pub fn lambertian(albedo: Color) -> Self {
        Material {
            name: String::new(),
            base_color: albedo,
            base_color_texture: None,
            metallic: 0.0,
            roughness: 1.0,
            transmission: 0.0,
            ior: 1.5,
            emission: Color::ZERO,
            emissive_texture: None,
        }
    }

    pub fn emissive(albedo: Color, emission: Color) -> Self {
        Material {
            emission,
            ..Material::lambertian(albedo)
        }
    }

    pub fn mirror(reflectance: Color) -> Self {
        Material {
            metallic: 1.0,
            roughness: 0.0,
            ..Material::lambertian(reflectance)
        }
    }

    pub fn conductor(reflectance: Color, roughness: f32) -> Self {
        Material {
            metallic: 1.0,
            roughness,
            ..Material::lambertian(reflectance)
        }
    }

    pub fn dielectric(ior: f32) -> Self {
        Material {
            transmission: 1.0,
            roughness: 0.0,
            ior,
            ..Material::lambertian(Color::ONE)
        }
    }

    pub fn is_emissive(&self) -> bool {
        self.emission.max_element() > 0.0
    }

    pub fn model(&self) -> MaterialModel {
        if self.transmission >= 1.0 {
            MaterialModel::Dielectric
        } else if self.transmission > 0.0 || (self.metallic > 0.0 && self.metallic < 1.0) {
            MaterialModel::Blend
        } else if self.metallic <= 0.0 {
            // Whatever the roughness: a non-metal's specular layer is not modelled.
            MaterialModel::Lambertian
        } else if self.roughness <= 0.0 {
            MaterialModel::Mirror
        } else {
            MaterialModel::RoughConductor
        }
    }

    /// The BSDF at a point with texture coordinate `uv`.
    ///
    /// The blend rule for materials between the pure models, documented for users:
    /// - a transmission fraction `t` picks the smooth dielectric with probability `t` (its
    ///   roughness is ignored: only smooth glass is modelled);
    /// - of the rest, a fraction `metallic` is the conductor (mirror when roughness = 0, GGX with
    ///   α = roughness² otherwise) and `1 − metallic` is Lambertian with the base colour.
    ///   A non-metal's specular layer (roughness < 1, metallic = 0) is not modelled: it renders
    ///   as Lambertian, which conserves energy.
    ///
    /// Every weight is a probability, so the mixture conserves energy when its parts do.
    #[inline(always)]
    pub fn bsdf(&self, uv: Vec2, textures: &[Texture]) -> Bsdf {
        let color = match self.base_color_texture {
            Some(t) => self.base_color * textures[t as usize].lookup(uv),
            None => self.base_color,
        };
        let conductor = if self.roughness <= 0.0 {
            Lobe::Mirror { reflectance: color }
        } else {
            Lobe::Conductor {
                reflectance: color,
                alpha: (self.roughness * self.roughness).max(1e-4),
            }
        };
        let opaque = if self.metallic >= 1.0 {
            Bsdf::single(conductor)
        } else if self.metallic <= 0.0 {
            Bsdf::single(Lobe::Lambert { albedo: color })
        } else {
            Bsdf::mix(Lobe::Lambert { albedo: color }, conductor, self.metallic)
        };
        if self.transmission <= 0.0 {
            opaque
        } else {
            let glass = Lobe::Dielectric { eta: self.ior };
            if self.transmission >= 1.0 {
                Bsdf::single(glass)
            } else {
                opaque.mixed_with(glass, self.transmission)
            }
        }
    }
}
