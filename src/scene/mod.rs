//! The in-memory scene: triangles with their materials, textures, lights, a camera and the
//! acceleration structure over them. Built by the glTF loader ([`load`]), by the built-in scene
//! table ([`builtin`]), or directly with [`SceneBuilder`] (tests build analytic scenes this way).

pub mod builtin;
mod gltf_load;
mod material;
mod texture;

pub use gltf_load::{load, load_from_slice};
pub use material::{Material, MaterialModel};
pub use texture::{Texture, WrapMode};

use crate::accel::Accel;
use crate::camera::Camera;
use crate::light::{Light, LightSampler};
use crate::Color;
use glam::{Vec2, Vec3};
use std::fmt;
use std::path::PathBuf;

/// One triangle as loaded: world-space positions, shading normals and texture coordinates.
#[derive(Clone, Copy, Debug)]
pub struct Triangle {
    pub p: [Vec3; 3],
    pub n: [Vec3; 3],
    pub uv: [Vec2; 3],
    pub material: u32,
}

impl Triangle {
    /// Unnormalised geometric normal, following the counter-clockwise winding (glTF's front face).
    #[inline]
    pub fn cross(&self) -> Vec3 {
        (self.p[1] - self.p[0]).cross(self.p[2] - self.p[0])
    }

    #[inline]
    pub fn area(&self) -> f32 {
        0.5 * self.cross().length()
    }
}

/// What went wrong while reading a scene: always names the file.
#[derive(Debug, Clone)]
pub struct SceneError {
    pub file: PathBuf,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.file.display(), self.message)
    }
}

impl std::error::Error for SceneError {}

/// A renderable scene. Immutable once built; shared between render threads behind an `Arc`.
pub struct Scene {
    pub name: String,
    pub triangles: Vec<Triangle>,
    /// Unit geometric normal of each triangle, on its counter-clockwise (front) side.
    pub geometric_normals: Vec<Vec3>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    pub lights: Vec<Light>,
    /// For each triangle, the index of its area light in `lights`, or `u32::MAX`.
    pub triangle_light: Vec<u32>,
    pub light_sampler: LightSampler,
    pub camera: Camera,
    /// The file's own render size (`extras.resolution`), when it states one.
    pub resolution: Option<(u32, u32)>,
    pub accel: Accel,
    pub bounds_min: Vec3,
    pub bounds_max: Vec3,
    /// Things in the source file that the renderer does not model, one line each.
    pub ignored: Vec<String>,
    /// Notes on choices made while loading (e.g. "no camera: framed the bounding box").
    pub notes: Vec<String>,
}

impl Scene {
    /// Centre and radius of the bounding sphere (directional lights emit from its disk).
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        let c = 0.5 * (self.bounds_min + self.bounds_max);
        (
            c,
            (0.5 * (self.bounds_max - self.bounds_min).length()).max(1e-6),
        )
    }

    pub fn material_of(&self, tri: u32) -> &Material {
        &self.materials[self.triangles[tri as usize].material as usize]
    }

    /// Emitted radiance of triangle `tri` at texture coordinate `uv`, towards the side its
    /// geometric normal faces (zero for non-emissive triangles).
    #[inline]
    pub fn emission(&self, tri: u32, uv: Vec2) -> Color {
        let m = self.material_of(tri);
        match m.emissive_texture {
            Some(t) => m.emission * self.textures[t as usize].lookup(uv),
            None => m.emission,
        }
    }

    /// Default render size: the file's, else 256×256 (`SCENES.md`).
    pub fn default_resolution(&self) -> (u32, u32) {
        self.resolution.unwrap_or((256, 256))
    }
}

/// A punctual light as given by a scene description, before the scene computes powers.
#[derive(Clone, Debug)]
pub enum PunctualLight {
    Point {
        position: Vec3,
        intensity: Color,
    },
    Spot {
        position: Vec3,
        direction: Vec3,
        intensity: Color,
        inner_cone: f32,
        outer_cone: f32,
    },
    Directional {
        direction: Vec3,
        irradiance: Color,
    },
}

/// Collects triangles, materials, lights and a camera, then builds the acceleration structure
/// and the light distribution once, in [`SceneBuilder::build`].
#[derive(Default)]
pub struct SceneBuilder {
    pub name: String,
    pub triangles: Vec<Triangle>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    pub punctual: Vec<PunctualLight>,
    pub camera: Option<Camera>,
    pub resolution: Option<(u32, u32)>,
    pub ignored: Vec<String>,
    pub notes: Vec<String>,
}

impl SceneBuilder {
    pub fn new(name: &str) -> Self {
        SceneBuilder {
            name: name.to_string(),
            ..Default::default()
        }
    }

    pub fn add_material(&mut self, m: Material) -> u32 {
        self.materials.push(m);
        (self.materials.len() - 1) as u32
    }

    /// Adds a flat-shaded triangle (shading normal = geometric normal, zero texture coordinates).
    pub fn add_flat_triangle(&mut self, p: [Vec3; 3], material: u32) {
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        self.triangles.push(Triangle {
            p,
            n: [n; 3],
            uv: [Vec2::ZERO; 3],
            material,
        });
    }

    pub fn build(self) -> Scene {
        let mut bounds_min = Vec3::splat(f32::INFINITY);
        let mut bounds_max = Vec3::splat(f32::NEG_INFINITY);
        for t in &self.triangles {
            for p in t.p {
                bounds_min = bounds_min.min(p);
                bounds_max = bounds_max.max(p);
            }
        }
        let mut notes = self.notes;
        if self.triangles.is_empty() {
            bounds_min = Vec3::splat(-1.0);
            bounds_max = Vec3::splat(1.0);
        }
        let camera = match self.camera {
            Some(c) => c,
            None => {
                notes.push("no camera in the scene: framed its bounding box from +Z".into());
                Camera::framing(bounds_min, bounds_max)
            }
        };
        let accel = Accel::build(&self.triangles);
        let (lights, triangle_light) =
            crate::light::collect_lights(&self.triangles, &self.materials, &self.punctual);
        let radius = (0.5 * (bounds_max - bounds_min).length()).max(1e-6);
        let powers: Vec<f32> = lights
            .iter()
            .map(|l| {
                let emission = match l {
                    Light::Area { triangle, .. } => {
                        self.materials[self.triangles[*triangle as usize].material as usize]
                            .emission
                    }
                    _ => Color::ZERO,
                };
                l.power(radius, emission)
            })
            .collect();
        let light_sampler = LightSampler::new(&powers);
        let geometric_normals = self
            .triangles
            .iter()
            .map(|t| t.cross().normalize_or_zero())
            .collect();
        Scene {
            name: self.name,
            geometric_normals,
            triangles: self.triangles,
            materials: self.materials,
            textures: self.textures,
            lights,
            triangle_light,
            light_sampler,
            camera,
            resolution: self.resolution,
            accel,
            bounds_min,
            bounds_max,
            ignored: self.ignored,
            notes,
        }
    }
}
