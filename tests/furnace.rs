//! Furnace scenes with known answers (after pbrt-v4's analytic integrator tests): every
//! integrator, with every sampler, must land within a tolerance derived from its own measured
//! standard error (plus the tessellation's bounded bias).

mod common;
use common::*;
use std::sync::Arc;

/// The largest relative standard error a correct render of these 16×16-pixel, 128-spp furnaces
/// gives, with a factor of two to spare. Measured over every configuration and both samplers:
/// at most 7.6·10⁻⁵ while no path is long enough for Russian roulette (max depth ≤ 5: every
/// bounce's weight is the albedo exactly, so only light selection and the tessellation vary),
/// and at most 1.3·10⁻³ once roulette ends paths at random. A bug that adds noise cannot widen
/// its own band beyond these: 4.5 standard errors are then at most ±0.09% and ±1.2%.
fn furnace_se_bound(_integrator: &str, max_depth: u32) -> f64 {
    if max_depth <= 5 {
        2e-4
    } else {
        2.6e-3
    }
}

fn check(furnace: Furnace, max_depth: u32) {
    let (scene, bias) = furnace.scene();
    let scene = Arc::new(scene);
    let expected = furnace.expected(max_depth);
    let depth = max_depth.to_string();
    for sampler in ["independent", "sobol"] {
        for (name, params) in all_configurations() {
            let mut p = params.clone();
            p.push(("max_depth", &depth));
            p.push(("sampler", sampler));
            let (film, stats) = render(&scene, settings(name, 16, 16, 128, &p));
            assert_eq!(stats.dropped, 0);
            let img = film.snapshot(0);
            assert_all_finite(&img);
            let label = format!("{furnace:?} depth {max_depth} {name} {params:?} {sampler}");
            if name == "naive" && furnace.has_delta_lights() {
                // A delta light cannot be hit by a BSDF-sampled ray: naive's exact answer is 0.
                assert!(img.pixels.iter().all(|p| *p == glam::Vec3::ZERO), "{label}");
                continue;
            }
            for c in 0..3 {
                let (mean, se) = mean_and_standard_error(&img, c);
                let se_bound = furnace_se_bound(name, max_depth) * expected;
                let tol = 4.5 * se + bias * expected + 1e-6;
                assert!(
                    se <= se_bound,
                    "{label}: standard error {se:.2e} is above what a correct render gives ({se_bound:.2e})"
                );
                assert!(
                    (mean - expected).abs() <= tol,
                    "{label}: {mean} vs exact {expected} (se {se:.2e}, tolerance {tol:.2e})"
                );
            }
        }
    }
}

#[test]
fn point_light_furnace() {
    for d in [2, 3, 5, 64] {
        check(Furnace::PointLight, d);
    }
}

#[test]
fn four_point_lights_furnace() {
    for d in [2, 4, 64] {
        check(Furnace::FourPointLights, d);
    }
}

#[test]
fn emissive_furnace() {
    for d in [1, 2, 3, 6, 64] {
        check(Furnace::Emissive, d);
    }
}

/// The tessellation bias bound is small enough that the tests above can fail on a real error.
#[test]
fn tessellation_bias_is_below_a_tenth_of_a_percent() {
    let (_, bias) = Furnace::PointLight.scene();
    assert!(bias < 1e-3, "{bias}");
}
