//! Instant radiosity (`vpl`) and photon mapping (`photon`): known answers in the furnaces
//! (clamping's bias and its compensation predicted exactly), the progressive convergence the
//! radius schedule predicts, the fixed-radius bias growing as theory says, and the extremes.

mod common;
use bidirlab::image_io::read_image;
use bidirlab::scene::Scene;
use common::blocks::blocks;
use common::*;
use std::sync::Arc;

/// The image mean (red channel; the furnaces are grey) of `seeds` renders with different
/// seeds, and its standard error from their spread. Every pixel of a pass shares that pass's
/// virtual point lights, so pixels are not independent and their spread would understate the
/// noise; independent renders are.
fn seeded_mean(
    scene: &Arc<Scene>,
    name: &str,
    params: &[(&str, &str)],
    size: u32,
    spp: u64,
    seeds: u64,
) -> (f64, f64) {
    let means: Vec<f64> = (0..seeds)
        .map(|seed| {
            let mut s = settings(name, size, size, spp, params);
            s.seed = seed;
            let (film, stats) = render(scene, s);
            assert_eq!(stats.dropped, 0);
            let img = film.snapshot(0);
            assert_all_finite(&img);
            img.mean().x as f64
        })
        .collect();
    let n = seeds as f64;
    let m = means.iter().sum::<f64>() / n;
    let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// The furnace's exact value at `depth` on the tessellated sphere: the emissive furnace's is
/// exact on any closed surface; under the point light, next event estimation gives the
/// polyhedron's own answer to ~10⁻⁶ (see tests/furnace.rs).
fn exact(furnace: Furnace, scene: &Arc<Scene>, depth: u32) -> f64 {
    if furnace.has_delta_lights() {
        let d = depth.to_string();
        let (film, _) = render(scene, settings("nee", 16, 16, 64, &[("max_depth", &d)]));
        mean_and_standard_error(&film.snapshot(0), 0).0
    } else {
        furnace.expected(depth)
    }
}

/// Inside the unit sphere the geometry term between any two surface points is
/// G = cos θx cos θy / d² = 1/(4R²) = 1/4 (the chord makes equal angles with both normals,
/// cos θ = d/2R). Without clamping, `vpl` lands on the exact answer. Clamped at b = 1/8 every
/// VPL's contribution is scaled by b/G = 1/2, and only the one clamped segment per path (x to
/// its VPL) is: the image is the direct light plus half the indirect light, D + (E − D)/2.
/// Kollig and Keller's compensation restores E. (The polyhedron's G varies from 1/4 by under
/// 0.3%, which the 1%-of-indirect allowance covers; a clamp on the whole contribution, or a
/// compensation that stopped after one bounce, would miss by tens of percent of it.)
#[test]
fn vpl_furnaces_and_clamping_with_known_answers() {
    for (furnace, depth) in [
        (Furnace::PointLight, 4u32),
        (Furnace::PointLight, 64),
        (Furnace::Emissive, 3),
        (Furnace::Emissive, 64),
    ] {
        let (scene, _) = furnace.scene();
        let scene = Arc::new(scene);
        let e = exact(furnace, &scene, depth);
        let direct = exact(furnace, &scene, 2);
        let d = depth.to_string();
        let base = [("max_depth", d.as_str()), ("vpls", "128")];
        let with = |extra: &[(&'static str, &'static str)]| -> Vec<(&str, &str)> {
            base.iter().copied().chain(extra.iter().copied()).collect()
        };
        for (label, params, expected) in [
            ("unclamped", with(&[]), e),
            (
                "clamped at 1/8",
                with(&[("clamp", "0.125")]),
                direct + 0.5 * (e - direct),
            ),
            (
                "clamped and compensated",
                with(&[("clamp", "0.125"), ("compensate", "on")]),
                e,
            ),
        ] {
            let (m, se) = seeded_mean(&scene, "vpl", &params, 16, 4, 8);
            let tol = 5.5 * se + 0.01 * (e - direct) + 1e-6;
            println!("{furnace:?} depth {depth} vpl {label}: {m:.5} ± {se:.5} vs {expected:.5}");
            assert!(
                (m - expected).abs() <= tol,
                "{furnace:?} depth {depth} vpl {label}: {m} vs {expected} (se {se:.2e}, tolerance {tol:.2e})"
            );
            assert!(se < 0.01 * e, "too noisy to tell: {se}");
        }
    }
}

/// Renders `name` progressively and returns (passes, mean squared error of 8×8-pixel block
/// means against the Cornell box's reference) at doubling pass counts from `first` to `last`.
fn block_error_curve(
    name: &str,
    params: &[(&str, &str)],
    size: u32,
    first: u64,
    last: u64,
) -> Vec<(f64, f64)> {
    let scene = builtin("cornell-box");
    let reference = read_image(std::path::Path::new("tests/data/cornell-box.exr")).unwrap();
    let k = reference.width / size;
    let r = blocks(&reference, None, 8 * k, &None);
    let mut s = settings(name, size, size, last, params);
    s.spp_limit = Some(last);
    let session = bidirlab::session::RenderSession::new(scene, s).unwrap();
    let mut curve = Vec::new();
    let mut n = first;
    while n <= last {
        while session.stats().spp < n {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        session.pause_and_wait();
        let spp = session.stats().spp;
        let b = blocks(&session.snapshot(0), None, 8, &None);
        let mse = b
            .mean
            .iter()
            .zip(&r.mean)
            .map(|(a, r)| {
                (0..3)
                    .map(|c| (a[c] - r[c]).powi(2) / (r[c] * r[c] + 1e-4))
                    .sum::<f64>()
                    / 3.0
            })
            .sum::<f64>()
            / b.mean.len() as f64;
        curve.push((spp as f64, mse));
        session.resume();
        n *= 2;
    }
    curve
}

/// Least-squares slope of log y against log x.
fn log_slope(curve: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = curve.iter().map(|(x, y)| (x.ln(), y.ln())).collect();
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// Progressive photon mapping approaches the Cornell reference as passes add up, at the rate
/// its radius schedule predicts. With r²_i ∝ i^(α−1), pass i's bias is ∝ r²_i and its variance
/// ∝ 1/r²_i, so after N passes the mean's bias is ∝ N^(α−1) and its variance ∝ N^(−α) (Knaus and
/// Zwicker 2011, §4): at α = 2/3 both squared-error terms fall as N^(−2/3), and so does the
/// block-mean error whichever dominates. Instant radiosity, unbiased without clamping (a
/// fresh set of VPLs each pass), falls as N^(−1), like any unbiased Monte Carlo average.
#[test]
fn progressive_photon_mapping_and_vpl_converge_at_their_predicted_rates() {
    let photon = block_error_curve(
        "photon",
        &[
            ("radius", "0.02"),
            ("alpha", "0.6667"),
            ("photons", "32768"),
        ],
        64,
        8,
        512,
    );
    let slope = log_slope(&photon);
    println!("photon: {photon:?}, slope {slope:.3}");
    assert!(
        photon.last().unwrap().1 < photon[0].1 / 4.0,
        "the error falls"
    );
    assert!(
        (slope + 2.0 / 3.0).abs() < 0.15,
        "photon mapping's block error falls as N^{slope:.2}, not N^-2/3"
    );
    // With a radius large enough that the first-order bias along edges and corners dominates
    // (5% of the box), that bias is ∝ r_i, its average ∝ N^((α−1)/2), and its square falls as
    // N^(α−1) = N^(−1/3): the slowest term of photon mapping shows where the geometry has edges.
    let edges = block_error_curve(
        "photon",
        &[("radius", "0.1"), ("alpha", "0.6667"), ("photons", "32768")],
        64,
        8,
        512,
    );
    let slope = log_slope(&edges);
    println!("photon at r = 0.1: {edges:?}, slope {slope:.3}");
    assert!(
        (slope + 1.0 / 3.0).abs() < 0.12,
        "edge-dominated error falls as N^{slope:.2}, not N^-1/3"
    );
    let vpl = block_error_curve("vpl", &[("vpls", "32")], 64, 4, 128);
    let slope = log_slope(&vpl);
    println!("vpl: {vpl:?}, slope {slope:.3}");
    assert!(
        (slope + 1.0).abs() < 0.2,
        "instant radiosity's block error falls as N^{slope:.2}, not N^-1"
    );
}

/// A Lambertian floor (albedo ρ) and a camera straight above it, for the bias tests below.
fn lit_floor(
    half: [f32; 2],
    light: bidirlab::scene::PunctualLight,
    camera: bidirlab::camera::Camera,
) -> Arc<Scene> {
    use bidirlab::scene::{Material, SceneBuilder};
    use glam::Vec3;
    let mut b = SceneBuilder::new("lit floor");
    let floor = b.add_material(Material::lambertian(bidirlab::Color::splat(0.5)));
    let (x, z) = (half[0], half[1]);
    b.add_flat_triangle(
        [
            Vec3::new(-x, 0.0, -z),
            Vec3::new(-x, 0.0, z),
            Vec3::new(x, 0.0, z),
        ],
        floor,
    );
    b.add_flat_triangle(
        [
            Vec3::new(-x, 0.0, -z),
            Vec3::new(x, 0.0, z),
            Vec3::new(x, 0.0, -z),
        ],
        floor,
    );
    b.punctual.push(light);
    b.camera = Some(camera);
    Arc::new(b.build())
}

/// Photon mapping's bias at a fixed radius where the light varies smoothly grows as r², and
/// this has a closed form: under a point light of intensity I at height h the floor's
/// irradiance is E(ρ) = I h / (h² + ρ²)^(3/2), and the disc kernel estimates its mean over the
/// disc of radius r, Ē(r) = 2Ih (1/h − 1/√(h² + r²)) / r² at the centre (so Ē/E − 1 =
/// −(3/4)(r/h)² + …). The render straight below the light must land on Ē (computed per pixel by
/// quadrature over the disc) at each of three radii, and its bias grow fourfold per doubling.
#[test]
fn fixed_radius_bias_grows_as_r_squared_where_light_varies_smoothly() {
    use glam::{Vec2, Vec3};
    let h = 1.0f32;
    let intensity = 10.0f32;
    // A spot whose inner and outer cones coincide: uniform intensity within 31°, so photons
    // are not wasted on the far floor.
    let cone = 0.6f32.atan();
    let light = bidirlab::scene::PunctualLight::Spot {
        position: Vec3::new(0.0, h, 0.0),
        direction: -Vec3::Y,
        intensity: bidirlab::Color::splat(intensity),
        inner_cone: cone,
        outer_cone: cone,
    };
    // Looking straight down at the 0.1 × 0.1 m patch under the light.
    let camera =
        bidirlab::camera::Camera::look_at(Vec3::new(0.0, 2.0, 0.0), Vec3::ZERO, Vec3::Z, 0.05);
    let scene = lit_floor([10.0, 10.0], light, camera);
    let size = 8u32;
    let rays = scene.camera.raster_to_rays(Vec2::splat(size as f32));
    let irradiance = |q: Vec2| intensity * h / (h * h + q.length_squared()).powf(1.5);
    let mut relative = Vec::new();
    for r in [0.1f32, 0.2, 0.4] {
        let rs = r.to_string();
        let p = [
            ("radius", rs.as_str()),
            ("alpha", "1"),
            ("photons", "262144"),
            ("max_depth", "2"),
        ];
        let (film, stats) = render(&scene, settings("photon", size, size, 64, &p));
        assert_eq!(stats.dropped, 0);
        let img = film.snapshot(0);
        let (mut got, mut want, mut exact) = (0.0f64, 0.0f64, 0.0f64);
        for y in 0..size {
            for x in 0..size {
                let d = rays.direction(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
                let hit = rays.origin + d * (-rays.origin.y / d.y);
                let c = Vec2::new(hit.x, hit.z);
                // Ē over the disc around the pixel's point, by a polar midpoint rule.
                let (n_r, n_a) = (200, 64);
                let mut sum = 0.0f64;
                for i in 0..n_r {
                    let s = (i as f32 + 0.5) / n_r as f32 * r;
                    for j in 0..n_a {
                        let a = (j as f32 + 0.5) / n_a as f32 * std::f32::consts::TAU;
                        let q = c + s * Vec2::new(a.cos(), a.sin());
                        sum += (irradiance(q) * s) as f64;
                    }
                }
                let mean = sum * (r as f64 / n_r as f64) * (std::f64::consts::TAU / n_a as f64)
                    / (std::f64::consts::PI * (r * r) as f64);
                let albedo_over_pi = 0.5 / std::f64::consts::PI;
                got += img.get(x, y).x as f64;
                want += albedo_over_pi * mean;
                exact += albedo_over_pi * irradiance(c) as f64;
            }
        }
        let se = image_mean_and_se(&film, |_, _| true).1[0] * (size * size) as f64;
        let bias = want / exact - 1.0;
        println!(
            "r = {r}: rendered {:.5}, predicted {:.5} (bias {:+.3}%), exact {:.5}, se {:.5}",
            got,
            want,
            100.0 * bias,
            exact,
            se
        );
        assert!(
            (got - want).abs() < 4.5 * se + 1e-4 * want,
            "r {r}: {got} vs the predicted {want}"
        );
        relative.push(got / exact - 1.0);
    }
    let (a, b) = (relative[1] / relative[0], relative[2] / relative[1]);
    println!("bias ratios per doubling of r: {a:.2}, {b:.2}");
    assert!(
        (3.0..5.0).contains(&b),
        "the bias grows as r² (×4 per doubling), not ×{b:.2}"
    );
}

/// Along an edge the bias grows as r: at a point a distance s = t·r from the floor's edge the
/// disc loses the segment beyond it, a fraction A(t) = (acos t − t√(1 − t²))/π of its area, so
/// over a strip of width w ≥ r along the edge, under uniform light, the estimate is low by
/// (r/w)·∫₀¹ A(t) dt = (r/w)·(1/π)(1 − 1/3) = (2/3π)(r/w): twice as much for twice the radius.
#[test]
fn fixed_radius_bias_grows_as_r_along_an_edge() {
    use glam::{Vec2, Vec3};
    let light = bidirlab::scene::PunctualLight::Directional {
        direction: -Vec3::Y,
        irradiance: bidirlab::Color::splat(3.0),
    };
    // Straight down at x from 0.5 to 1.1 around the floor's edge at x = 1.
    let camera = bidirlab::camera::Camera::look_at(
        Vec3::new(0.8, 3.0, 0.0),
        Vec3::new(0.8, 0.0, 0.0),
        Vec3::Z,
        0.2,
    );
    let scene = lit_floor([1.0, 1.0], light, camera);
    let size = 32u32;
    let rays = scene.camera.raster_to_rays(Vec2::splat(size as f32));
    let x_of = |px: u32| {
        let d = rays.direction(Vec2::new(px as f32 + 0.5, size as f32 / 2.0));
        (rays.origin + d * (-rays.origin.y / d.y)).x
    };
    let uniform = 0.5 / std::f64::consts::PI * 3.0;
    // The strip: the pixels whose whole footprint lies within 0.2 of the edge on the floor (a
    // pixel straddling the edge would add its black part to the bias), so it spans [lo, hi].
    let half_pixel = 0.5 * (x_of(1) - x_of(0)).abs() as f64;
    let strip_pixels: Vec<u32> = (0..size)
        .filter(|&px| {
            let x = x_of(px) as f64;
            x - half_pixel > 0.8 && x + half_pixel < 1.0
        })
        .collect();
    let centres = strip_pixels.iter().map(|&px| x_of(px) as f64);
    let lo = centres.clone().fold(f64::INFINITY, f64::min) - half_pixel;
    let hi = centres.fold(f64::NEG_INFINITY, f64::max) + half_pixel;
    // The disc's lost fraction at distance s = t·r from the edge, averaged over [lo, hi].
    let lost = |t: f64| {
        if t >= 1.0 {
            0.0
        } else {
            (t.acos() - t * (1.0 - t * t).sqrt()) / std::f64::consts::PI
        }
    };
    let predicted_bias = |r: f64| {
        let steps = 20_000;
        let dx = (hi - lo) / steps as f64;
        -(0..steps)
            .map(|i| lost((1.0 - (lo + (i as f64 + 0.5) * dx)) / r))
            .sum::<f64>()
            / steps as f64
    };
    let mut biases = Vec::new();
    let mut predictions = Vec::new();
    for r in [0.05f32, 0.1, 0.2] {
        let rs = r.to_string();
        let p = [
            ("radius", rs.as_str()),
            ("alpha", "1"),
            ("photons", "262144"),
            ("max_depth", "2"),
        ];
        let (film, _) = render(&scene, settings("photon", size, size, 32, &p));
        let in_strip = |x: u32, _: u32| strip_pixels.contains(&x);
        let inland = |x: u32, _: u32| x_of(x) < 0.6;
        let (strip, se) = image_mean_and_se(&film, in_strip);
        let (control, se_c) = image_mean_and_se(&film, inland);
        let bias = strip[0] / uniform - 1.0;
        let predicted = predicted_bias(r as f64);
        println!(
            "r = {r}: strip [{lo:.4}, {hi:.4}] bias {:+.2}% (predicted {:+.2}%, se {:.2}%), inland {:+.2}%",
            100.0 * bias,
            100.0 * predicted,
            100.0 * se[0] / uniform,
            100.0 * (control[0] / uniform - 1.0)
        );
        assert!(
            (control[0] - uniform).abs() < 4.5 * se_c[0] + 2e-3 * uniform,
            "inland, far from the edge, unbiased"
        );
        assert!(
            (bias - predicted).abs() < 4.5 * se[0] / uniform + 0.005,
            "r {r}: {bias} vs {predicted}"
        );
        biases.push(bias);
        predictions.push(predicted);
    }
    // Nearly ×2 per doubling (exactly 2 for a strip reaching the edge, ∫ A = 2/3π · r).
    for i in 1..3 {
        let (measured, predicted) = (
            biases[i] / biases[i - 1],
            predictions[i] / predictions[i - 1],
        );
        println!("bias ratio per doubling: {measured:.3} (predicted {predicted:.3})");
        assert!(
            (measured - predicted).abs() < 0.25,
            "{biases:?} vs {predictions:?}"
        );
    }
}

/// `vpl` at its extremes, in the emissive furnace where the answer E is exact: one VPL per
/// pass and 10⁶ (occlusion off, which inside a convex sphere changes nothing and keeps the
/// million shadow rays per pixel out of the test) both land on E; a clamp of 10⁻⁹ removes
/// all indirect light (G = 1/4 everywhere, so each VPL keeps 4·10⁻⁹ of itself: the image is
/// the direct part D), and compensation restores E from BSDF-sampled paths alone.
#[test]
fn vpl_extremes_in_the_furnace() {
    let furnace = Furnace::Emissive;
    let scene = Arc::new(furnace.scene().0);
    let (e, direct) = (furnace.expected(64), furnace.expected(2));
    for (label, params, size, spp, seeds, expected) in [
        ("one VPL a pass", vec![("vpls", "1")], 16, 64, 8, e),
        (
            "a million VPLs a pass",
            vec![("vpls", "1000000"), ("occlusion", "off")],
            4,
            1,
            3,
            e,
        ),
        // 16 light paths a pass, not the default 1 024: clamped to 4·10⁻⁹ of themselves the
        // VPLs add nothing but their shadow rays, and compensation evaluates them again at
        // every BSDF-sampled bounce (at 1 024 this test took 6½ of CI's 90 minutes).
        (
            "clamp 1e-9",
            vec![("clamp", "1e-9"), ("vpls", "16")],
            16,
            4,
            8,
            direct,
        ),
        (
            "clamp 1e-9 compensated",
            vec![("clamp", "1e-9"), ("compensate", "on"), ("vpls", "16")],
            16,
            16,
            8,
            e,
        ),
    ] {
        let (m, se) = seeded_mean(&scene, "vpl", &params, size, spp, seeds);
        let tol = 5.5 * se + 0.01 * (e - direct);
        println!("vpl {label}: {m:.5} ± {se:.5} vs {expected:.5}");
        assert!(
            (m - expected).abs() <= tol,
            "vpl {label}: {m} vs {expected} (tolerance {tol:.2e})"
        );
        assert!(se < 0.05 * e, "vpl {label}: too noisy to tell ({se})");
    }
}

/// `photon` at its extremes in the emissive furnace (emission Le = 0.5 seen directly, exact
/// answer E): inside the sphere the disc of any radius r below the diameter covers exactly
/// πr² of surface, so every radius, kernel and schedule is unbiased there and lands on E:
/// `alpha` 0.01 and 0.99, one photon a pass, 10⁷ photons a pass. A radius far larger than
/// the scene (100 m around a unit sphere) spreads the photons' power over π·10⁴ m²: the
/// reflected light vanishes and the image is the emission seen directly, Le. At r = 10⁻⁷ a
/// pixel's gather point almost never has a photon within reach: sparse dots of huge but
/// finite value. `knn` 1 and above the photon count are finite and non-negative.
#[test]
fn photon_extremes_in_the_furnace() {
    let furnace = Furnace::Emissive;
    let scene = Arc::new(furnace.scene().0);
    let (e, seen) = (furnace.expected(64), furnace.expected(1));
    let fixed = |extra: &[(&'static str, &'static str)]| -> Vec<(&'static str, &'static str)> {
        [("radius", "0.05"), ("photons", "4096")]
            .into_iter()
            .chain(extra.iter().copied())
            .collect()
    };
    for (label, params, size, spp, seeds, expected, allowance) in [
        (
            "alpha 0.01",
            fixed(&[("alpha", "0.01")]),
            16,
            16,
            6,
            e,
            0.01,
        ),
        (
            "alpha 0.99",
            fixed(&[("alpha", "0.99")]),
            16,
            16,
            6,
            e,
            0.01,
        ),
        (
            "one photon a pass",
            vec![("radius", "0.3"), ("alpha", "1"), ("photons", "1")],
            16,
            256,
            8,
            e,
            0.01,
        ),
        (
            "10^7 photons a pass",
            vec![("radius", "0.01"), ("alpha", "1"), ("photons", "10000000")],
            4,
            1,
            2,
            e,
            0.01,
        ),
        (
            "radius 100",
            vec![("radius", "100"), ("alpha", "1"), ("photons", "4096")],
            8,
            2,
            2,
            seen,
            1e-3,
        ),
    ] {
        let (m, se) = seeded_mean(&scene, "photon", &params, size, spp, seeds);
        let tol = 5.5 * se + allowance * e;
        println!("photon {label}: {m:.5} ± {se:.5} vs {expected:.5}");
        assert!(
            (m - expected).abs() <= tol,
            "photon {label}: {m} vs {expected} (tolerance {tol:.2e})"
        );
        assert!(se < 0.05 * e, "photon {label}: too noisy to tell ({se})");
    }
    let box_scene = builtin("cornell-box");
    let dots = {
        let mut s = settings("photon", 32, 32, 4, &[("radius", "1e-7"), ("alpha", "1")]);
        s.seed = 1;
        let (film, stats) = render(&box_scene, s);
        assert_eq!(stats.dropped, 0);
        film.snapshot(0)
    };
    assert_all_finite(&dots);
    let black = dots
        .pixels
        .iter()
        .filter(|p| **p == bidirlab::Color::ZERO)
        .count();
    println!("radius 1e-7: {black} of 1024 pixels black");
    assert!(black > 1024 * 9 / 10, "{black} of 1024 pixels black");
    for knn in ["1", "100000"] {
        let p = [("knn", knn), ("photons", "2048")];
        let (film, stats) = render(&box_scene, settings("photon", 16, 16, 4, &p));
        assert_eq!(stats.dropped, 0);
        let img = film.snapshot(0);
        assert_all_finite(&img);
        assert!(img.mean().min_element() > 0.0, "knn {knn}: {}", img.mean());
    }
}
