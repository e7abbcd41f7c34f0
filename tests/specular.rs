//! Specular scenes with closed-form images, loaded from glTF so that the file's mirror
//! reflectance and glass `ior` are what reach the image: a reflectance 10% off or an ior of
//! 1.33 instead of 1.5 fails these (the caustic scene's reference test is too noisy to see
//! either on its own).

mod common;
use bidirlab::bsdf::fresnel_dielectric;
use bidirlab::film::Film;
use bidirlab::scene::load_from_slice;
use common::gltf_material::{emitter, glass, lambert, mirror};
use common::*;
use serde_json::json;
use std::sync::Arc;

const LE: [f32; 3] = [2.0, 1.0, 0.5];
const SIZE: u32 = 32;

/// The camera at the origin looking down −Z with a narrow field of view.
fn camera() -> serde_json::Value {
    json!({ "translation": [0.0, 0.0, 0.0] })
}

const YFOV: f32 = 0.2;

/// A square of half-size `h` at depth `z` facing +Z (towards the camera) or −Z.
fn square_z(z: f32, h: f32, towards_camera: bool) -> [[f32; 3]; 4] {
    let c = [[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]];
    if towards_camera {
        c
    } else {
        [c[0], c[3], c[2], c[1]]
    }
}

/// Mean, and standard error of the mean, of the image over pixels, per channel, from each
/// pixel's own sample variance; and the per-pixel expected value's mean.
fn judge(film: &Film, expected: impl Fn(u32, u32) -> [f64; 3], label: &str) {
    let (img, var) = (film.snapshot(0), film.variance_of_mean());
    assert_all_finite(&img);
    let n = (img.width * img.height) as f64;
    for c in 0..3 {
        let (mut sum, mut exp, mut v) = (0.0f64, 0.0f64, 0.0f64);
        for y in 0..img.height {
            for x in 0..img.width {
                sum += img.get(x, y)[c] as f64;
                exp += expected(x, y)[c];
                v += var.get(x, y)[c] as f64;
            }
        }
        let (mean, exp, se) = (sum / n, exp / n, v.sqrt() / n);
        println!("{label} channel {c}: {mean:.6} vs exact {exp:.6} (se {se:.1e})");
        assert!(
            (mean - exp).abs() <= 4.5 * se + 1e-5 * exp,
            "{label} channel {c}: {mean} vs exact {exp} (se {se:.2e})"
        );
    }
}

/// A mirror of reflectance R at 45° reflects the camera's view up onto a downward-facing
/// emitter: every pixel is exactly R·Le (a delta reflection, no noise at all).
#[test]
fn mirror_facing_an_emitter_shows_r_times_le() {
    let r = 0.9f32;
    // The mirror's normal (0, 1, 1)/√2 turns −Z into +Y.
    let mirror_quad = [
        [-1.0, -1.0, -3.0],
        [1.0, -1.0, -3.0],
        [1.0, 1.0, -5.0],
        [-1.0, 1.0, -5.0],
    ];
    let light = [
        [-20.0, 3.0, -20.0],
        [20.0, 3.0, -20.0],
        [20.0, 3.0, 20.0],
        [-20.0, 3.0, 20.0],
    ]; // counter-clockwise seen from below: emits downwards
    let doc = quads_gltf(
        &[(mirror_quad, 0), (light, 1)],
        json!([mirror(r), emitter(LE)]),
        camera(),
        YFOV,
    );
    let scene =
        Arc::new(load_from_slice("mirror.gltf", &serde_json::to_vec(&doc).unwrap()).unwrap());
    for (name, params) in all_configurations() {
        let (film, stats) = render(&scene, settings(name, SIZE, SIZE, 4, &params));
        assert_eq!(stats.dropped, 0);
        for p in &film.snapshot(0).pixels {
            for c in 0..3 {
                let exact = r * LE[c];
                assert!(
                    (p[c] - exact).abs() <= 1e-5 * exact,
                    "{name} {params:?}: {p} vs R·Le {exact}"
                );
            }
        }
    }
}

/// A glass slab (two parallel faces, ior 1.5) in front of an emitter, nothing else lit: the
/// light crosses both faces after any even number of internal reflections, so each pixel is
/// Le·(1 − F)²·Σ F²ᵏ = Le·(1 − F)/(1 + F), with F the Fresnel reflectance at that pixel's
/// angle (the radiance's η² in and 1/η² out cancel). The estimate is 0 or Le per sample.
#[test]
fn glass_slab_transmits_le_times_one_minus_f_over_one_plus_f() {
    let ior = 1.5f32;
    let doc = quads_gltf(
        &[
            (square_z(-1.0, 30.0, true), 0), // front face, normal towards the camera
            (square_z(-1.1, 30.0, false), 0), // back face, normal away from it
            (square_z(-3.0, 60.0, true), 1), // the emitter, facing the slab
        ],
        json!([glass(ior), emitter(LE)]),
        camera(),
        YFOV,
    );
    let scene = Arc::new(load_from_slice("slab.gltf", &serde_json::to_vec(&doc).unwrap()).unwrap());
    let size = glam::Vec2::splat(SIZE as f32);
    let expected = |x: u32, y: u32| {
        let d = scene
            .camera
            .direction(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5), size);
        let f = fresnel_dielectric(-d.z, ior) as f64;
        let t = (1.0 - f) / (1.0 + f);
        [LE[0] as f64 * t, LE[1] as f64 * t, LE[2] as f64 * t]
    };
    for (name, params) in all_configurations() {
        let (film, stats) = render(&scene, settings(name, SIZE, SIZE, 64, &params));
        assert_eq!(stats.dropped, 0);
        judge(&film, expected, &format!("slab {name} {params:?}"));
    }
}

/// The slab in front of a Lambertian wall lit through it would mix in other light; this one
/// checks that the back of a one-sided emitter seen through glass stays black.
#[test]
fn glass_slab_before_the_back_of_an_emitter_is_black() {
    let doc = quads_gltf(
        &[
            (square_z(-1.0, 30.0, true), 0),
            (square_z(-1.1, 30.0, false), 0),
            (square_z(-3.0, 60.0, false), 1), // facing away
            (square_z(-4.0, 60.0, true), 2),  // a wall behind it, lit by nothing
        ],
        json!([glass(1.5), emitter(LE), lambert(0.5)]),
        camera(),
        YFOV,
    );
    let scene = Arc::new(load_from_slice("slab.gltf", &serde_json::to_vec(&doc).unwrap()).unwrap());
    for (name, params) in all_configurations() {
        let (film, _) = render(&scene, settings(name, 8, 8, 4, &params));
        assert!(
            film.snapshot(0)
                .pixels
                .iter()
                .all(|p| *p == glam::Vec3::ZERO),
            "{name} {params:?}"
        );
    }
}
