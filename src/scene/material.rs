//! The mapping from glTF metallic-roughness materials to the small set of models the renderer
//! knows (`SCENES.md`, "Materials"), and the per-hit construction of their BSDFs.

use crate::bsdf::{Bsdf, Lobe};
use crate::Color;
use glam::Vec2;

use super::{Texture, TextureRef};

/// glTF's `alphaMode`: how the base colour's alpha (factor × texture) decides whether a ray
/// meets the surface at all. Every ray obeys it: camera, light and shadow rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AlphaMode {
    /// The alpha is ignored: the surface is solid everywhere.
    Opaque,
    /// glTF MASK: solid where alpha ≥ `cutoff`, a hole elsewhere (glTF 2.0 §3.9.6).
    Mask { cutoff: f32 },
    /// glTF BLEND, as stochastic coverage: a ray meets the surface with probability alpha and
    /// passes it otherwise, which in expectation is the "over" blend of the surface on what lies
    /// behind it (the rasteriser's alpha blend, without sorting).
    Blend,
}

/// Which model(s) a material maps to; `info` counts materials by this.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum MaterialModel {
    Lambertian,
    Mirror,
    RoughConductor,
    Dielectric,
    /// A stochastic blend of the above (see [`Material::bsdf`]).
    Blend,
    /// Metallic and roughness read per hit from a texture: any of the above, texel by texel.
    Textured,
}

impl MaterialModel {
    pub fn name(self) -> &'static str {
        match self {
            MaterialModel::Lambertian => "lambertian",
            MaterialModel::Mirror => "mirror",
            MaterialModel::RoughConductor => "rough conductor (GGX)",
            MaterialModel::Dielectric => "smooth dielectric",
            MaterialModel::Blend => "blend",
            MaterialModel::Textured => "metallic-roughness texture",
        }
    }
}

#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    pub base_color: Color,
    pub base_color_texture: Option<TextureRef>,
    /// The base colour factor's alpha (× the texture's alpha: the coverage).
    pub base_alpha: f32,
    pub alpha_mode: AlphaMode,
    pub metallic: f32,
    pub roughness: f32,
    /// glTF's metallic-roughness texture: roughness in G, metalness in B, each multiplying
    /// its factor (glTF 2.0 §3.9.2).
    pub metallic_roughness_texture: Option<TextureRef>,
    /// Tangent-space normal texture and its `scale` (glTF 2.0 §3.9.3), applied where the
    /// triangle has a tangent frame (`Scene::tangents`).
    pub normal_texture: Option<(TextureRef, f32)>,
    pub transmission: f32,
    pub ior: f32,
    /// Emitted radiance W/(sr·m²): emissiveFactor × emissiveStrength.
    pub emission: Color,
    pub emissive_texture: Option<TextureRef>,
}

impl Material {
    pub fn lambertian(albedo: Color) -> Self {
        Material {
            name: String::new(),
            base_color: albedo,
            base_color_texture: None,
            base_alpha: 1.0,
            alpha_mode: AlphaMode::Opaque,
            metallic: 0.0,
            roughness: 1.0,
            metallic_roughness_texture: None,
            normal_texture: None,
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
        if self.metallic_roughness_texture.is_some() && self.transmission < 1.0 {
            MaterialModel::Textured
        } else if self.transmission >= 1.0 {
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

    /// The coverage at texture coordinate `uv`: the base colour's alpha, factor × texture.
    #[inline]
    pub fn coverage(&self, uv: Vec2, textures: &[Texture]) -> f32 {
        match &self.base_color_texture {
            Some(t) => self.base_alpha * t.alpha(uv, textures),
            None => self.base_alpha,
        }
    }

    /// Metallic and roughness at `uv`: the factors, times the texture's B and G channels.
    #[inline(always)]
    pub fn metallic_roughness(&self, uv: Vec2, textures: &[Texture]) -> (f32, f32) {
        match &self.metallic_roughness_texture {
            Some(t) => {
                let texel = t.color(uv, textures);
                (
                    (self.metallic * texel.z).clamp(0.0, 1.0),
                    (self.roughness * texel.y).clamp(0.0, 1.0),
                )
            }
            None => (self.metallic, self.roughness),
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
    /// Metallic and roughness are read per hit when the material has their texture.
    #[inline(always)]
    pub fn bsdf(&self, uv: Vec2, textures: &[Texture]) -> Bsdf {
        let color = match &self.base_color_texture {
            Some(t) => self.base_color * t.color(uv, textures),
            None => self.base_color,
        };
        let (metallic, roughness) = self.metallic_roughness(uv, textures);
        let conductor = if roughness <= 0.0 {
            Lobe::Mirror { reflectance: color }
        } else {
            Lobe::Conductor {
                reflectance: color,
                alpha: (roughness * roughness).max(1e-4),
            }
        };
        let opaque = if metallic >= 1.0 {
            Bsdf::single(conductor)
        } else if metallic <= 0.0 {
            Bsdf::single(Lobe::Lambert { albedo: color })
        } else {
            Bsdf::mix(Lobe::Lambert { albedo: color }, conductor, metallic)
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
