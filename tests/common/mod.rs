//! Scene builders and statistics shared by the integration tests.
#![allow(dead_code)]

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
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut verts: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut cache = std::collections::HashMap::new();
        let mut mid = |a: usize, b: usize, verts: &mut Vec<Vec3>| {
            *cache.entry((a.min(b), a.max(b))).or_insert_with(|| {
                verts.push(((verts[a] + verts[b]) * 0.5).normalize());
                verts.len() - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = mid(a, b, &mut verts);
            let bc = mid(b, c, &mut verts);
            let ca = mid(c, a, &mut verts);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    let mut inscribed = f32::INFINITY;
    let tris = faces
        .iter()
        .map(|&[a, b, c]| {
            let p = [verts[a], verts[b], verts[c]];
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
