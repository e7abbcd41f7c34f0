//! The in-memory scene: triangles with their materials, textures, lights, a camera and the
//! acceleration structure over them. Built by the glTF loader ([`load`]), by the built-in scene
//! table ([`builtin`]), or directly with [`SceneBuilder`] (tests build analytic scenes this way).

pub mod builtin;
mod gltf_load;
mod limits;
mod material;
mod texture;

pub use gltf_load::{load, load_from_slice, load_from_slice_with, load_with, LoadOptions};
pub use limits::LoadLimits;
pub use material::{AlphaMode, Material, MaterialModel};
pub use texture::{Texture, TextureRef, UvTransform, WrapMode};

use crate::accel::{Accel, NO_TRIANGLE};
use crate::camera::Camera;
use crate::light::{Light, LightSampler};
use crate::Color;
use glam::{Vec2, Vec3, Vec4};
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
    /// Per triangle, the tangent of each vertex (xyz) and the bitangent's sign (w), as glTF's
    /// TANGENT attribute has them: bitangent = w · (normal × tangent). Empty when no material
    /// has a normal texture; a zero tangent means no tangent frame (the normal texture is not
    /// applied there).
    pub tangents: Vec<[Vec4; 3]>,
    /// Some material's `alphaMode` is not OPAQUE: ray queries must test coverage at hits.
    pub alpha_tested: bool,
    /// What the scene is for, in one sentence (the file's top-level `extras.purpose`).
    pub purpose: Option<String>,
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

    /// Asks the processor to bring what a hit on triangle `tri` is read for next into the
    /// cache: its record (100 bytes, over up to three cache lines) and geometric normal, which
    /// `SurfaceInteraction::from_hit` reads, and its light index, which every integrator asks
    /// next (that one measured within noise: +1.1–1.5% on `caustic-glass` and `lamp-caustic`).
    /// A hint: nothing is read, and an index out of range asks for nothing.
    #[inline(always)]
    pub fn prefetch_triangle(&self, tri: u32) {
        if let (Some(t), Some(ng), Some(light)) = (
            self.triangles.get(tri as usize),
            self.geometric_normals.get(tri as usize),
            self.triangle_light.get(tri as usize),
        ) {
            // Its first, middle and last bytes: each cache line a 100-byte record can span.
            const RECORD: usize = std::mem::size_of::<Triangle>();
            let record = (t as *const Triangle).cast::<u8>();
            crate::simd::prefetch(record);
            crate::simd::prefetch(record.wrapping_add(RECORD / 2));
            crate::simd::prefetch(record.wrapping_add(RECORD - 1));
            crate::simd::prefetch(ng);
            crate::simd::prefetch(light);
        }
    }

    #[inline(always)]
    pub fn material_of(&self, tri: u32) -> &Material {
        &self.materials[self.triangles[tri as usize].material as usize]
    }

    /// Emitted radiance of triangle `tri` at texture coordinate `uv`, towards the side its
    /// geometric normal faces (zero for non-emissive triangles). Inlined always, as
    /// [`Scene::emission_at`] is, so that it is compiled into the integrators' AVX2 walks:
    /// called, both ran out of line in the baseline build (0.2–0.6% of `mis`'s time in
    /// `perf` on `cornell-box`, `veach-mis` and `glossy-corner`).
    #[inline(always)]
    pub fn emission(&self, tri: u32, uv: Vec2) -> Color {
        self.emitted_by(self.material_of(tri), || uv)
    }

    /// [`Scene::emission`] of triangle `tri`, whose material is `material`, at barycentrics
    /// (b1, b2) = `b`: the triangle's record is read only for a textured emitter, for its
    /// texture coordinates (an area light keeps its material, [`crate::light::Light::Area`]).
    #[inline(always)]
    pub fn emission_at(&self, tri: u32, material: u32, b: Vec2) -> Color {
        self.emitted_by(&self.materials[material as usize], || {
            self.uv_at(tri, b.x, b.y)
        })
    }

    /// The radiance material `m` emits, its emissive texture read at the coordinate `uv`
    /// gives; `uv` is called only for a textured emitter.
    #[inline(always)]
    fn emitted_by(&self, m: &Material, uv: impl FnOnce() -> Vec2) -> Color {
        match &m.emissive_texture {
            Some(t) => m.emission * t.color(uv(), &self.textures),
            None => m.emission,
        }
    }

    /// The texture coordinate of triangle `tri` at barycentrics (b1, b2).
    #[inline]
    pub fn uv_at(&self, tri: u32, b1: f32, b2: f32) -> Vec2 {
        let t = &self.triangles[tri as usize];
        t.uv[0] * (1.0 - b1 - b2) + t.uv[1] * b1 + t.uv[2] * b2
    }

    /// Whether a ray meets triangle `tri` at barycentrics (b1, b2), by its material's
    /// `alphaMode` ([`AlphaMode`]). `ray_key` ([`ray_key`]) is the ray's own random number for
    /// BLEND coverage, so that each ray decides independently and the same ray the same way.
    #[inline]
    pub fn meets(&self, tri: u32, b1: f32, b2: f32, ray_key: u32) -> bool {
        let m = self.material_of(tri);
        match m.alpha_mode {
            AlphaMode::Opaque => true,
            AlphaMode::Mask { cutoff } => {
                m.coverage(self.uv_at(tri, b1, b2), &self.textures) >= cutoff
            }
            AlphaMode::Blend => {
                let u = (hash32(ray_key ^ tri.wrapping_mul(0x9E37_79B9)) >> 8) as f32
                    * (1.0 / (1u32 << 24) as f32);
                u < m.coverage(self.uv_at(tri, b1, b2), &self.textures)
            }
        }
    }

    /// Default render size: the file's, else 256×256 (`SCENES.md`).
    pub fn default_resolution(&self) -> (u32, u32) {
        self.resolution.unwrap_or((256, 256))
    }
}

/// A ray's own random number for [`Scene::meets`]: a hash of its origin and direction.
#[inline]
pub fn ray_key(origin: Vec3, dir: Vec3) -> u32 {
    [origin.x, origin.y, origin.z, dir.x, dir.y, dir.z]
        .iter()
        .fold(0x2545_F491u32, |h, v| hash32(h ^ v.to_bits()))
}

/// A 32-bit integer hash (Chris Wellons' "lowbias32": two multiply-xorshift rounds).
#[inline]
fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^ (x >> 16)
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
    /// Per-triangle tangents, parallel to `triangles` (see [`Scene::tangents`]); may be left
    /// empty, or shorter (the rest get none).
    pub tangents: Vec<[Vec4; 3]>,
    pub purpose: Option<String>,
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
        let accel = Accel::build(&self.triangles);
        let camera = match self.camera {
            Some(c) => c,
            None => {
                let (camera, note) =
                    default_camera(&accel, &self.triangles, bounds_min, bounds_max);
                notes.push(note);
                camera
            }
        };
        let mut tangents = self.tangents;
        if !tangents.is_empty() {
            tangents.resize(self.triangles.len(), [Vec4::ZERO; 3]);
        }
        let alpha_tested = self
            .triangles
            .iter()
            .any(|t| self.materials[t.material as usize].alpha_mode != AlphaMode::Opaque);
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
            tangents,
            alpha_tested,
            purpose: self.purpose,
            ignored: self.ignored,
            notes,
        }
    }
}

/// Of the rays cast from the centre of a camera-less scene's bounds, the share that must meet
/// the front (the counter-clockwise side) of a surface for the scene to be taken for a room
/// seen from inside. A closed room with a few openings (the bevy fog room: 99.8%) passes; an
/// open box (a Cornell box seen through its missing wall: about 5/6) and a closed object,
/// whose faces turn their backs to its centre, do not.
pub const ENCLOSED_SHARE: f32 = 0.9;

/// The vertical field of view of a camera placed inside a room: wide, as a room is seen.
const YFOV_INSIDE_DEG: f32 = 65.0;

/// The camera for a scene that has none, and the note that says so: from inside when the
/// bounds' centre is enclosed (rays from it in 512 directions spread evenly over the sphere,
/// a Fibonacci lattice, meet front faces at least [`ENCLOSED_SHARE`] of the time), looking
/// along the horizontal axis with the most room from half-way back towards the wall behind;
/// else framing the bounding box from +Z (`SCENES.md`).
pub fn default_camera(
    accel: &Accel,
    triangles: &[Triangle],
    min: Vec3,
    max: Vec3,
) -> (Camera, String) {
    let centre = 0.5 * (min + max);
    let free = |dir: Vec3| {
        accel
            .intersect(centre, dir, f32::INFINITY, NO_TRIANGLE)
            .map(|h| (h.t, triangles[h.triangle as usize].cross().dot(dir) < 0.0))
    };
    const RAYS: u32 = 512;
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    let front = (0..RAYS)
        .filter(|&i| {
            let z = 1.0 - (2.0 * i as f32 + 1.0) / RAYS as f32;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let (sin, cos) = (golden * i as f32).sin_cos();
            free(Vec3::new(r * cos, z, r * sin)).is_some_and(|(_, front)| front)
        })
        .count();
    let share = front as f32 / RAYS as f32;
    if share >= ENCLOSED_SHARE {
        let depth = |d: Vec3| free(d).map_or(0.0, |(t, _)| t);
        // −Z first, and only a longer view displaces it: glTF's own cameras look down −Z, so
        // a model faces +Z and a symmetric room is seen as from the +Z framing.
        let ahead = [Vec3::Z, Vec3::NEG_X, Vec3::X]
            .into_iter()
            .fold(
                Vec3::NEG_Z,
                |best, d| if depth(d) > depth(best) { d } else { best },
            );
        let position = centre - ahead * (0.5 * depth(-ahead));
        let yfov = YFOV_INSIDE_DEG.to_radians();
        (
            Camera::look_at(position, position + ahead, Vec3::Y, yfov),
            format!(
                "no camera in the scene: its bounds' centre is enclosed ({:.0}% of the rays from it meet a \
                 front face), so the camera stands inside, looking along {ahead} with a {YFOV_INSIDE_DEG}° field of view",
                100.0 * share
            ),
        )
    } else {
        (
            Camera::framing(min, max),
            format!(
                "no camera in the scene: framed its bounding box from +Z (its centre is not enclosed: {:.0}% \
                 of the rays from it meet a front face)",
                100.0 * share
            ),
        )
    }
}
