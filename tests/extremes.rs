//! Numerical extremes, over every integrator configuration: each asserts a value or a bound,
//! not just "no panic", and every render must be free of NaN, infinities and dropped samples.

mod common;
use bidirlab::camera::Camera;
use bidirlab::film::LayerImage;
use bidirlab::scene::{load_from_slice, Material, Scene, SceneBuilder};
use bidirlab::Color;
use common::*;
use glam::Vec3;
use serde_json::{json, Value};
use std::sync::Arc;

fn cornell_json() -> Value {
    serde_json::from_slice(&std::fs::read("assets/cornell-box.gltf").unwrap()).unwrap()
}

fn from_json(v: &Value) -> Arc<Scene> {
    Arc::new(load_from_slice("variant.gltf", &serde_json::to_vec(v).unwrap()).unwrap())
}

/// Renders and checks the universal invariants: no dropped sample, every pixel finite and ≥ 0.
fn clean_film(
    scene: &Arc<Scene>,
    name: &str,
    params: &[(&str, &str)],
    size: u32,
    spp: u64,
) -> Arc<bidirlab::film::Film> {
    let (film, stats) = render(scene, settings(name, size, size, spp, params));
    assert_eq!(stats.dropped, 0, "{name} {params:?} dropped samples");
    for l in 0..film.layer_names().len() {
        assert_all_finite(&film.snapshot(l));
    }
    film
}

fn clean_render(
    scene: &Arc<Scene>,
    name: &str,
    params: &[(&str, &str)],
    size: u32,
    spp: u64,
) -> LayerImage {
    clean_film(scene, name, params, size, spp).snapshot(0)
}

/// The spp at which two 32×32 renders of the Cornell box can tell apart means that differ by
/// the returned fraction over the pixels off the light (at 4.5 standard deviations of the
/// difference): 2% for the strategies that sample the light, 3% for the plain average of both
/// strategies (at three times the spp: half its weight is on BSDF sampling), 5% for BSDF
/// sampling alone, which finds the small light only by chance.
fn noise_level(name: &str, params: &[(&str, &str)]) -> (u64, f64) {
    if bsdf_only(name, params) {
        (6144, 0.05)
    } else if params.contains(&("heuristic", "fixed:0.5")) {
        (3072, 0.03)
    } else {
        (1024, 0.02)
    }
}

/// The pixels that do not see the Cornell box's light (radiance 18) even in part: a pixel on
/// its edge, hit or missed by each camera sample, carries most of the image mean's variance.
fn off_the_light(img: LayerImage) -> impl Fn(u32, u32) -> bool {
    move |x, y| img.get(x, y).max_element() < 2.0
}

/// True when every pixel is 0 or a whole number of `quantum`s: what a strategy gives when each
/// of its samples either misses or finds the same exact contribution.
fn quantised(img: &LayerImage, quantum: f32) -> bool {
    img.pixels.iter().all(|p| {
        let k = p.x / quantum;
        (k - k.round()).abs() < 1e-3 && (p.y - p.x).abs() <= 1e-6 * p.x
    })
}

fn max_relative_difference(a: &LayerImage, b: &LayerImage) -> f32 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .map(|(x, y)| ((*x - *y).abs() / (y.abs() + Color::splat(1e-3))).max_element())
        .fold(0.0, f32::max)
}

/// W = 0 keeps only light sampling and W = 1 only BSDF sampling: with the same sample streams,
/// `mis` must then reproduce `nee` and `naive` exactly, path for path.
#[test]
fn fixed_mis_weights_zero_and_one_are_nee_and_naive() {
    let scene = builtin("cornell-box");
    for (w, twin) in [("fixed:0", "nee"), ("fixed:1", "naive")] {
        let a = clean_render(&scene, "mis", &[("heuristic", w)], 48, 16);
        let b = clean_render(&scene, twin, &[], 48, 16);
        let d = max_relative_difference(&a, &b);
        assert!(d < 1e-4, "mis {w} vs {twin}: {d}");
    }
}

/// A 1e-8 m² light of radiance 1e8, 1 m above a Lambertian floor: E = Le·A/d² = 1 straight
/// below it, so L = ρ/π there. Strategies that sample the light get it; naive, which must hit
/// it by chance, stays finite and never overshoots.
#[test]
fn tiny_bright_light() {
    let mut b = SceneBuilder::new("tiny light");
    let floor = b.add_material(Material::lambertian(Color::splat(0.5)));
    let light = b.add_material(Material::emissive(Color::ZERO, Color::splat(1e8)));
    let s = 2.0;
    b.add_flat_triangle(
        [
            Vec3::new(-s, 0.0, -s),
            Vec3::new(-s, 0.0, s),
            Vec3::new(s, 0.0, s),
        ],
        floor,
    );
    b.add_flat_triangle(
        [
            Vec3::new(-s, 0.0, -s),
            Vec3::new(s, 0.0, s),
            Vec3::new(s, 0.0, -s),
        ],
        floor,
    );
    let h = 0.5e-4; // a 1e-4 × 1e-4 square: area 1e-8, emitting downwards
    b.add_flat_triangle(
        [
            Vec3::new(-h, 1.0, -h),
            Vec3::new(h, 1.0, h),
            Vec3::new(-h, 1.0, h),
        ],
        light,
    );
    b.add_flat_triangle(
        [
            Vec3::new(-h, 1.0, -h),
            Vec3::new(h, 1.0, -h),
            Vec3::new(h, 1.0, h),
        ],
        light,
    );
    b.camera = Some(Camera::look_at(
        Vec3::new(0.0, 0.5, 0.0),
        Vec3::ZERO,
        Vec3::Z,
        0.01,
    ));
    let scene = Arc::new(b.build());
    // Straight below the light E = Le·A/d² = 1 (to 10⁻⁸ over the light and the 2.5 mm patch the
    // camera sees), so the floor's radiance is ρ/π.
    let expected = 0.5 / std::f32::consts::PI;
    let spp = 64;
    // A BSDF-sampled ray finds 10⁻⁸ m² at 1 m with probability A/(π d²) ≈ 3·10⁻⁹: over this
    // render's 4096 samples almost surely never (1.3·10⁻⁵), and a sample that does carries
    // exactly its weight ρ times Le; its pixel then holds whole multiples of ρ·Le/spp.
    let bsdf_quantum = 0.5 * 1e8 / spp as f32;
    for (name, params) in all_configurations() {
        let p: Vec<(&str, &str)> = params.iter().copied().chain([("max_depth", "2")]).collect();
        let film = clean_film(&scene, name, &p, 8, spp);
        let img = film.snapshot(0);
        let m = img.mean().x;
        let label = format!("{name} {params:?}");
        let layer = |n: &str| film.snapshot(film.layer_index(n).unwrap());
        if bsdf_only(name, &params) {
            assert!(quantised(&img, bsdf_quantum), "{label}: {m}");
        } else if params.contains(&("heuristic", "fixed:0.5")) {
            // The lecture's point about fixed weights: light sampling keeps only half its
            // weight, and BSDF sampling, which gets the other half, almost never finds the
            // light: the light half is exactly half the answer, the BSDF half 0 (or spikes).
            let light = layer("weighted/light").mean().x;
            assert!(
                (light - 0.5 * expected).abs() < 1e-4 * expected,
                "{label}: light half {light} vs {}",
                0.5 * expected
            );
            assert!(
                quantised(&layer("weighted/bsdf"), 0.5 * bsdf_quantum),
                "{label}"
            );
        } else {
            assert!(
                (m - expected).abs() < 1e-4 * expected,
                "{label}: {m} vs {expected}"
            );
        }
    }
}

/// A camera exactly in the floor's plane sees the floor edge-on: nothing breaks, and the upper
/// half of the image (rays leaving the floor's plane upwards) agrees with one taken a
/// millimetre higher. (Below the horizon they differ for real: from the plane, downward rays
/// pass under the floor; from above it, they hit it.)
#[test]
fn grazing_camera() {
    let mut v = cornell_json();
    let at = |y: f32| {
        let mut v = v.clone();
        v["nodes"][8]["translation"] = json!([0.0, y, 0.9]);
        from_json(&v)
    };
    for (name, params) in all_configurations() {
        let (spp, resolution) = noise_level(name, &params);
        let fa = clean_film(&at(-1.0), name, &params, 32, 2 * spp);
        let fb = clean_film(&at(-0.999), name, &params, 32, 2 * spp);
        let keep = off_the_light(fa.snapshot(0));
        let upper = |x, y| y < 16 && keep(x, y);
        let (a, b) = (image_mean_and_se(&fa, upper), image_mean_and_se(&fb, upper));
        assert_means_agree(a, b, resolution, &format!("grazing {name} {params:?}"));
    }
    v["nodes"][8]["rotation"] = json!([0.0, 1.0, 0.0, 0.0]); // facing away from the box
    let away = from_json(&v);
    for (name, params) in all_configurations() {
        let img = clean_render(&away, name, &params, 16, 4);
        assert!(
            img.pixels.iter().all(|p| *p == Color::ZERO),
            "{name}: looking out of the box sees nothing"
        );
    }
}

/// Above the ceiling, looking down at it and at the back of the one-sided light: no light may
/// leak through the ceiling or out of the light's back face, so the image is exactly black.
#[test]
fn no_light_leaks_through_the_ceiling_or_the_back_of_the_light() {
    let mut v = cornell_json();
    v["nodes"][8]["translation"] = json!([0.0, 1.5, 0.0]);
    v["nodes"][8]["rotation"] = json!([
        -std::f32::consts::FRAC_1_SQRT_2,
        0.0,
        0.0,
        std::f32::consts::FRAC_1_SQRT_2
    ]);
    v["cameras"][0]["perspective"]["yfov"] = json!(1.6);
    let scene = from_json(&v);
    for (name, params) in all_configurations() {
        let img = clean_render(&scene, name, &params, 32, 16);
        assert!(
            img.pixels.iter().all(|p| *p == Color::ZERO),
            "{name} {params:?} sees light above the ceiling"
        );
    }
}

/// Max depth 1 shows only lights seen directly, at exactly their radiance; max depth 1000
/// agrees with 64 (Russian roulette ends paths long before either).
#[test]
fn max_depth_one_and_one_thousand() {
    let scene = builtin("cornell-box");
    let le = Color::new(1.0, 0.760_716_8, 0.367_301_35) * 18.387;
    for (name, params) in all_configurations() {
        let p: Vec<(&str, &str)> = params.iter().copied().chain([("max_depth", "1")]).collect();
        let img = clean_render(&scene, name, &p, 64, 4);
        let lit = img.pixels.iter().filter(|c| **c != Color::ZERO).count();
        assert!(lit > 0, "{name}: the light must be visible");
        for c in &img.pixels {
            // A pixel is the light's radiance times the fraction of its samples that hit it.
            let f = c.x / le.x;
            assert!(
                f <= 1.0 + 1e-5 && ((*c - le * f).abs().max_element() < 1e-3 * le.x),
                "{name}: {c}"
            );
        }
        let full = img
            .pixels
            .iter()
            .filter(|c| (**c - le).abs().max_element() < 1e-3)
            .count();
        assert!(
            full > 10,
            "{name}: pixels entirely inside the light show exactly Le"
        );
    }
    for (name, params) in all_configurations()
        .into_iter()
        .filter(|(n, _)| *n != "naive")
    {
        let deep: Vec<(&str, &str)> = params
            .iter()
            .copied()
            .chain([("max_depth", "1000")])
            .collect();
        let (spp, resolution) = noise_level(name, &params);
        let fa = clean_film(&scene, name, &deep, 32, spp);
        let fb = clean_film(&scene, name, &params, 32, spp);
        let keep = off_the_light(fb.snapshot(0));
        let (a, b) = (image_mean_and_se(&fa, &keep), image_mean_and_se(&fb, &keep));
        assert_means_agree(
            a,
            b,
            resolution,
            &format!("depth 1000 vs 64 {name} {params:?}"),
        );
    }
}

/// No light at all: a black image, no error, nothing dropped.
#[test]
fn scene_without_lights_is_black() {
    let mut v = cornell_json();
    v["materials"][3]
        .as_object_mut()
        .unwrap()
        .remove("emissiveFactor");
    let scene = from_json(&v);
    assert!(scene.lights.is_empty());
    for (name, params) in all_configurations() {
        let img = clean_render(&scene, name, &params, 16, 4);
        assert!(img.pixels.iter().all(|p| *p == Color::ZERO), "{name}");
    }
}

/// Zero-area triangles (one of them emissive) change nothing: the image is the same as without.
#[test]
fn degenerate_triangles_change_nothing() {
    let scene = builtin("cornell-box");
    let mut b = SceneBuilder::new("degenerate");
    b.materials = scene.materials.clone();
    b.triangles = scene.triangles.clone();
    b.camera = Some(scene.camera);
    let light_material = scene.triangles[scene
        .lights
        .iter()
        .find_map(|l| match l {
            bidirlab::light::Light::Area { triangle, .. } => Some(*triangle as usize),
            _ => None,
        })
        .unwrap()]
    .material;
    let p = Vec3::new(0.1, 0.2, 0.3);
    b.add_flat_triangle([p, p, p], 0);
    b.add_flat_triangle([p, p + Vec3::X, p + 2.0 * Vec3::X], light_material);
    b.add_flat_triangle([Vec3::ZERO, Vec3::ZERO, Vec3::Y], 1);
    let with = Arc::new(b.build());
    assert_eq!(
        with.lights.len(),
        scene.lights.len(),
        "a zero-area emitter is no light"
    );
    for (name, params) in all_configurations() {
        let a = clean_render(&with, name, &params, 32, 8);
        let b = clean_render(&scene, name, &params, 32, 8);
        assert!(max_relative_difference(&a, &b) < 1e-4, "{name} {params:?}");
    }
}

/// 10⁶ samples of one pixel of the emissive furnace (exact value 1 − 2^−(K+1)) land within the
/// estimator's standard error: the f64 film does not drift.
#[test]
fn a_million_samples_of_one_pixel() {
    let (scene, _) = Furnace::Emissive.scene();
    let scene = Arc::new(scene);
    let (film, stats) = render(
        &scene,
        settings(
            "nee",
            1,
            1,
            1_000_000,
            &[("max_depth", "4"), ("sampler", "independent")],
        ),
    );
    assert_eq!(stats.spp, 1_000_000);
    assert_eq!(stats.dropped, 0);
    let mean = film.snapshot(0).pixels[0].x as f64;
    let se = (film.variance_of_mean().pixels[0].x as f64).sqrt();
    let expected = Furnace::Emissive.expected(4);
    assert!(se > 0.0 && se < 1e-3, "{se}");
    assert!(
        (mean - expected).abs() < 4.5 * se,
        "{mean} vs {expected} ± {se}"
    );
}

/// Radiance is scale invariant: the box at 1e-3 and 1e3 times its size renders the same image.
#[test]
fn tiny_and_huge_scene_scales() {
    let base = cornell_json();
    let scaled = |k: f32| {
        let mut v = base.clone();
        let roots = v["scenes"][0]["nodes"].clone();
        let n = v["nodes"].as_array().unwrap().len();
        v["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "name": "scale", "scale": [k, k, k], "children": roots }));
        v["scenes"][0]["nodes"] = json!([n]);
        from_json(&v)
    };
    let reference_scene = from_json(&base);
    for (name, params) in all_configurations() {
        let (spp, resolution) = noise_level(name, &params);
        let fr = clean_film(&reference_scene, name, &params, 32, spp);
        let keep = off_the_light(fr.snapshot(0));
        let r = image_mean_and_se(&fr, &keep);
        for k in [1e-3, 1e3] {
            let m = image_mean_and_se(&clean_film(&scaled(k), name, &params, 32, spp), &keep);
            assert_means_agree(m, r, resolution, &format!("{name} {params:?} at scale {k}"));
        }
    }
}

/// Lights of radiance 1e-6 and 1e9 give the same image scaled by the same factor: nothing
/// underflows to zero or overflows to infinity.
#[test]
fn very_dim_and_very_bright_lights() {
    let base = cornell_json();
    let strength = base["materials"][3]["extensions"]["KHR_materials_emissive_strength"]
        ["emissiveStrength"]
        .as_f64()
        .unwrap();
    let with_strength = |s: f64| {
        let mut v = base.clone();
        v["materials"][3]["emissiveFactor"] = json!([1.0, 1.0, 1.0]);
        v["materials"][3]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] =
            json!(s);
        from_json(&v)
    };
    let _ = strength;
    for (name, params) in all_configurations() {
        let one = clean_render(&with_strength(1.0), name, &params, 24, 8);
        for s in [1e-6f32, 1e9] {
            let img = clean_render(&with_strength(s as f64), name, &params, 24, 8);
            let mut rescaled = img.clone();
            rescaled.pixels.iter_mut().for_each(|p| *p /= s);
            assert!(
                max_relative_difference(&rescaled, &one) < 1e-3,
                "{name} {params:?} at {s}"
            );
            assert!(img.mean().max_element() > 0.0);
        }
    }
}
