//! Scene builders and statistics shared by the integration tests.
#![allow(dead_code)]

pub mod blocks;

use bidirlab::camera::Camera;
use bidirlab::film::{Film, LayerImage};
use bidirlab::scene::{Material, PunctualLight, Scene, SceneBuilder};
use bidirlab::session::{render_blocking, RenderSettings};
use bidirlab::Color;
use glam::Vec3;
use std::sync::Arc;

/// An icosphere of radius 1 around the origin with `levels` subdivisions, wound so that every
/// geometric (counter-clockwise) normal points inwards. Returns its triangles and the smallest
/// distance from the centre to a face plane (the tessellation's inscribed radius).
pub fn inward_icosphere(levels: u32) -> (Vec<[Vec3; 3]>, f32) {
    let mesh = bidirlab::math::icosphere(levels);
    let mut inscribed = f32::INFINITY;
    let tris = mesh
        .triangles()
        .map(|p| {
            let mut n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
            let outward = n.dot(p[0]) > 0.0;
            if outward {
                n = -n;
            }
            inscribed = inscribed.min(n.dot(-p[0]));
            if outward {
                [p[0], p[2], p[1]]
            } else {
                p
            }
        })
        .collect();
    (tris, inscribed)
}

/// The three furnace scenes of pbrt-v4's integrator tests: a Lambertian sphere of albedo 0.5
/// seen from its centre, lit by (a) one point light of intensity π at the centre, (b) four
/// coincident ones of π/4, or (c) emitting Le = 0.5 inwards itself.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Furnace {
    PointLight,
    FourPointLights,
    Emissive,
}

impl Furnace {
    /// The exact pixel value with at most K = max_depth − 1 scattering events.
    pub fn expected(self, max_depth: u32) -> f64 {
        let k = max_depth as i32 - 1;
        match self {
            Furnace::PointLight | Furnace::FourPointLights => 1.0 - 0.5f64.powi(k),
            Furnace::Emissive => 1.0 - 0.5f64.powi(k + 1),
        }
    }

    pub fn has_delta_lights(self) -> bool {
        self != Furnace::Emissive
    }

    /// The scene and the relative bias bound of its tessellation: on a polyhedron the first
    /// bounce's irradiance from a centred point light varies as h/d³ (h the face plane's
    /// distance, d the point's), which lies in [h, 1/h²]; every later bounce averages it, so the
    /// answer is off by at most a factor within that range. The emissive furnace is exact on
    /// any closed surface.
    pub fn scene(self) -> (Scene, f64) {
        let (tris, h) = inward_icosphere(5);
        let mut b = SceneBuilder::new("furnace");
        let material = match self {
            Furnace::Emissive => Material::emissive(Color::splat(0.5), Color::splat(0.5)),
            _ => Material::lambertian(Color::splat(0.5)),
        };
        let m = b.add_material(material);
        for t in tris {
            b.add_flat_triangle(t, m);
        }
        let lights = match self {
            Furnace::PointLight => 1,
            Furnace::FourPointLights => 4,
            Furnace::Emissive => 0,
        };
        for _ in 0..lights {
            b.punctual.push(PunctualLight::Point {
                position: Vec3::ZERO,
                intensity: Color::splat(std::f32::consts::PI / lights as f32),
            });
        }
        b.camera = Some(Camera::look_at(
            Vec3::ZERO,
            Vec3::new(0.3, 0.2, -1.0),
            Vec3::Y,
            1.2,
        ));
        let bias = match self {
            Furnace::Emissive => 0.0,
            _ => (1.0 / (h as f64 * h as f64) - 1.0).max(1.0 - h as f64),
        };
        (b.build(), bias)
    }
}

/// Mean and standard error of the mean of one channel over all pixels: pixels are independent
/// (each has its own sample stream), so their spread measures the estimator's noise.
pub fn mean_and_standard_error(img: &LayerImage, channel: usize) -> (f64, f64) {
    let n = img.pixels.len() as f64;
    let mean = img.pixels.iter().map(|p| p[channel] as f64).sum::<f64>() / n;
    let var = img
        .pixels
        .iter()
        .map(|p| (p[channel] as f64 - mean).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    (mean, (var / n).sqrt())
}

pub fn render(
    scene: &Arc<Scene>,
    settings: RenderSettings,
) -> (Arc<Film>, bidirlab::session::Stats) {
    render_blocking(scene.clone(), settings).expect("render")
}

pub fn settings(
    integrator: &str,
    w: u32,
    h: u32,
    spp: u64,
    params: &[(&str, &str)],
) -> RenderSettings {
    let mut s = RenderSettings::new(integrator, w, h);
    for (k, v) in params {
        s = s.with_param(k, v);
    }
    s.spp_limit = Some(spp);
    s
}

/// Every integrator configuration the tests sweep: name and parameters.
pub fn all_configurations() -> Vec<(&'static str, Vec<(&'static str, &'static str)>)> {
    vec![
        ("naive", vec![]),
        ("nee", vec![]),
        ("mis", vec![("heuristic", "balance")]),
        ("mis", vec![("heuristic", "power")]),
        ("mis", vec![("heuristic", "fixed:0.5")]),
        ("mis", vec![("heuristic", "fixed:0")]),
        ("mis", vec![("heuristic", "fixed:1")]),
    ]
}

/// The light-path integrators' configurations: light tracing, bidirectional path tracing with
/// both heuristics, and every mode of vertex connection and merging.
pub fn light_path_configurations() -> Vec<(&'static str, Vec<(&'static str, &'static str)>)> {
    vec![
        ("light", vec![]),
        ("bdpt", vec![("heuristic", "balance")]),
        ("bdpt", vec![("heuristic", "power")]),
        ("vcm", vec![("mode", "vcm")]),
        ("vcm", vec![("mode", "bpm")]),
        ("vcm", vec![("mode", "ppm")]),
        ("vcm", vec![("mode", "bpt")]),
    ]
}

/// Photon mapping with each density-estimation kernel.
pub fn photon_configurations() -> Vec<(&'static str, Vec<(&'static str, &'static str)>)> {
    vec![
        ("photon", vec![("kernel", "disc")]),
        ("photon", vec![("kernel", "cone")]),
        ("photon", vec![("kernel", "gaussian")]),
    ]
}

/// True for the configurations that merge (density estimation: consistent, biased at a fixed
/// radius).
pub fn merges(name: &str, params: &[(&str, &str)]) -> bool {
    name == "vcm" && !params.contains(&("mode", "bpt"))
}

/// Loads a built-in scene.
pub fn builtin(name: &str) -> Arc<Scene> {
    Arc::new(bidirlab::scene::builtin::open(name).expect("built-in scene"))
}

pub fn assert_all_finite(img: &LayerImage) {
    assert!(
        img.pixels
            .iter()
            .all(|p| p.is_finite() && p.min_element() >= 0.0),
        "a pixel is NaN, infinite or negative"
    );
}

/// Configurations that find light by BSDF sampling alone (noisier on small lights).
pub fn bsdf_only(name: &str, params: &[(&str, &str)]) -> bool {
    name == "naive" || params.contains(&("heuristic", "fixed:1"))
}

/// Standard base64 (RFC 4648, with padding), for glTF data URIs written by tests.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A glTF 2.0 document (one embedded buffer) of flat quads: each is four corners, wound
/// counter-clockwise around its front normal, and a material index into `materials`. The
/// camera node gets `camera_node`'s transform (translation, rotation) and `yfov`.
pub fn quads_gltf(
    quads: &[([[f32; 3]; 4], usize)],
    materials: serde_json::Value,
    camera_node: serde_json::Value,
    yfov: f32,
) -> serde_json::Value {
    use serde_json::json;
    let mut bin = Vec::new();
    let (mut views, mut accessors, mut primitives) = (vec![], vec![], vec![]);
    for (corners, material) in quads {
        let offset = bin.len();
        corners
            .iter()
            .flatten()
            .for_each(|f| bin.extend(f.to_le_bytes()));
        let normal = {
            let p: Vec<Vec3> = corners.iter().map(|c| Vec3::from(*c)).collect();
            (p[1] - p[0]).cross(p[2] - p[0]).normalize()
        };
        for _ in 0..4 {
            normal
                .to_array()
                .iter()
                .for_each(|f| bin.extend(f.to_le_bytes()));
        }
        [0u32, 1, 2, 0, 2, 3]
            .iter()
            .for_each(|i| bin.extend(i.to_le_bytes()));
        let (min, max) = corners.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), c| (lo.min(Vec3::from(*c)), hi.max(Vec3::from(*c))),
        );
        let a = accessors.len();
        views.push(json!({ "buffer": 0, "byteOffset": offset, "byteLength": 48 }));
        views.push(json!({ "buffer": 0, "byteOffset": offset + 48, "byteLength": 48 }));
        views.push(json!({ "buffer": 0, "byteOffset": offset + 96, "byteLength": 24 }));
        accessors.push(
            json!({ "bufferView": a, "componentType": 5126, "count": 4, "type": "VEC3",
                               "min": min.to_array(), "max": max.to_array() }),
        );
        accessors.push(
            json!({ "bufferView": a + 1, "componentType": 5126, "count": 4, "type": "VEC3" }),
        );
        accessors.push(
            json!({ "bufferView": a + 2, "componentType": 5125, "count": 6, "type": "SCALAR" }),
        );
        primitives.push(
            json!({ "attributes": { "POSITION": a, "NORMAL": a + 1 }, "indices": a + 2,
                                "material": material }),
        );
    }
    let mut camera = camera_node;
    camera["camera"] = json!(0);
    json!({
        "asset": { "version": "2.0" },
        "extensionsUsed": ["KHR_materials_emissive_strength", "KHR_materials_transmission", "KHR_materials_ior"],
        "scene": 0,
        "scenes": [{ "nodes": [0, 1] }],
        "nodes": [{ "mesh": 0 }, camera],
        "cameras": [{ "type": "perspective", "perspective": { "yfov": yfov, "znear": 0.01 } }],
        "meshes": [{ "primitives": primitives }],
        "materials": materials,
        "buffers": [{ "byteLength": bin.len(),
                      "uri": format!("data:application/octet-stream;base64,{}", base64(&bin)) }],
        "bufferViews": views,
        "accessors": accessors,
    })
}

/// glTF materials of SCENES.md's models.
pub mod gltf_material {
    use serde_json::{json, Value};

    pub fn lambert(albedo: f32) -> Value {
        json!({ "pbrMetallicRoughness": { "baseColorFactor": [albedo, albedo, albedo, 1.0],
                "metallicFactor": 0.0, "roughnessFactor": 1.0 } })
    }

    pub fn mirror(reflectance: f32) -> Value {
        json!({ "pbrMetallicRoughness": { "baseColorFactor": [reflectance, reflectance, reflectance, 1.0],
                "metallicFactor": 1.0, "roughnessFactor": 0.0 } })
    }

    pub fn glass(ior: f32) -> Value {
        json!({ "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                "metallicFactor": 0.0, "roughnessFactor": 0.0 },
                "extensions": { "KHR_materials_transmission": { "transmissionFactor": 1.0 },
                                "KHR_materials_ior": { "ior": ior } } })
    }

    /// A pure emitter of radiance `le` (black base colour): the factor scaled into [0, 1]
    /// and the rest as KHR_materials_emissive_strength.
    pub fn emitter(le: [f32; 3]) -> Value {
        let strength = le.iter().cloned().fold(0.0f32, f32::max).max(1e-30);
        json!({ "pbrMetallicRoughness": { "baseColorFactor": [0.0, 0.0, 0.0, 1.0],
                "metallicFactor": 0.0, "roughnessFactor": 1.0 },
                "emissiveFactor": [le[0] / strength, le[1] / strength, le[2] / strength],
                "extensions": { "KHR_materials_emissive_strength": { "emissiveStrength": strength } } })
    }
}

/// Mean over the pixels `keep` selects of the image layer, per channel, with its standard
/// error from each pixel's own sample variance (pixels are independent: each has its own
/// sample stream).
pub fn image_mean_and_se(film: &Film, keep: impl Fn(u32, u32) -> bool) -> ([f64; 3], [f64; 3]) {
    let (img, var) = (film.snapshot(0), film.variance_of_mean());
    let (mut sum, mut v, mut n) = ([0.0f64; 3], [0.0f64; 3], 0.0f64);
    for y in 0..img.height {
        for x in 0..img.width {
            if !keep(x, y) {
                continue;
            }
            n += 1.0;
            for c in 0..3 {
                sum[c] += img.get(x, y)[c] as f64;
                v[c] += var.get(x, y)[c] as f64;
            }
        }
    }
    let n = n.max(1.0);
    (sum.map(|s| s / n), v.map(|v| v.sqrt() / n))
}

/// Asserts that two renders' means (with standard errors) agree within 4.5 standard errors of
/// their difference, and that the test can see a `resolution` relative difference at all
/// (4.5 standard errors of the difference below it).
pub fn assert_means_agree(
    a: ([f64; 3], [f64; 3]),
    b: ([f64; 3], [f64; 3]),
    resolution: f64,
    label: &str,
) {
    for c in 0..3 {
        let sd = (a.1[c].powi(2) + b.1[c].powi(2)).sqrt();
        let scale = a.0[c].abs().max(b.0[c].abs());
        assert!(
            4.5 * sd <= resolution * scale + 1e-12,
            "{label} channel {c}: too noisy to see a {:.1}% difference (sd {sd:.2e} of {scale:.3e})",
            100.0 * resolution
        );
        assert!(
            (a.0[c] - b.0[c]).abs() <= 4.5 * sd + 1e-7 * scale,
            "{label} channel {c}: {} vs {} (sd of the difference {sd:.2e})",
            a.0[c],
            b.0[c]
        );
    }
}

/// A folder this process cannot write to: `dir`, created and made read-only, or, where that does
/// not stop us (root ignores permissions), /sys, which refuses new files to everyone.
pub fn unwritable_folder(dir: &std::path::Path) -> Option<std::path::PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::create_dir_all(dir).unwrap();
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o555)).unwrap();
    let probe = dir.join("probe");
    if std::fs::write(&probe, b"x").is_err() {
        return Some(dir.to_path_buf());
    }
    let _ = std::fs::remove_file(&probe);
    let sys = std::path::PathBuf::from("/sys");
    (sys.is_dir() && std::fs::write(sys.join("bidirlab-probe"), b"x").is_err()).then_some(sys)
}

/// Files in `dir` whose names say they are our temporaries.
pub fn temporaries(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default()
}

/// Resident memory of this process in MiB (Linux: /proc/self/statm), for the soak tests.
pub fn resident_mib() -> Option<f64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: f64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096.0 / (1024.0 * 1024.0))
}

/// How long the `--ignored soak` tests run: `BIDIRLAB_SOAK_SECONDS`, five minutes by default.
pub fn soak_duration() -> std::time::Duration {
    let seconds = std::env::var("BIDIRLAB_SOAK_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(300);
    std::time::Duration::from_secs(seconds)
}
