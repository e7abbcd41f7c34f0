//! Furnace scenes with known answers (after pbrt-v4's analytic integrator tests): every
//! integrator, with every sampler, must land within a tolerance derived from its own measured
//! standard error (plus the tessellation's bounded bias).

mod common;
use common::*;
use std::sync::Arc;

/// How each configuration renders the 16×16-pixel furnaces: its spp, any parameters it
/// needs there, and the largest relative standard error a correct render gives, with a factor
/// of two to spare (measured over every depth, furnace and sampler), so that a bug that adds
/// noise cannot widen its own band.
///
/// - The forward family at 128 spp: at most 7.6·10⁻⁵ while no path is long enough for Russian
///   roulette (max depth ≤ 5: every bounce's weight is the albedo exactly, so only light
///   selection and the tessellation vary), 1.3·10⁻³ once roulette ends paths at random.
/// - Light tracing splats a few light vertices per pixel and pass: 2048 passes, measured
///   ≤ 4.6·10⁻³.
/// - Bidirectional path tracing (and `vcm`'s `bpt` mode), 512 spp: ≤ 8.5·10⁻⁴.
/// - The merging modes estimate density from the light vertices within r: at a fixed radius of
///   0.03 (smaller than half a pixel's footprint on the sphere, 0.075, so that pixels share
///   few light vertices and stay independent) with 2¹⁴ light sub-paths per pass, about 7 light
///   vertices fall in a pixel's disc each pass; 128 passes, measured ≤ 2.8·10⁻³. Their bias is
///   nil here: the sphere's area within chord distance r of a point is exactly πr²
///   (Archimedes: a cap of height h = r²/2R has area 2πRh), and the light vertices' density is
///   uniform over it, so the constant kernel 1/(πr²) integrates the density exactly; what is
///   left is the tessellation's bound below.
fn plan(
    name: &str,
    params: &[(&str, &str)],
    max_depth: u32,
) -> (u64, Vec<(&'static str, &'static str)>, f64) {
    match name {
        "light" => (2048, vec![], 1e-2),
        "bdpt" => (512, vec![], 1.6e-3),
        "vcm" if merges(name, params) => (
            128,
            vec![("radius", "0.03"), ("alpha", "1"), ("light_paths", "16384")],
            5e-3,
        ),
        "vcm" => (512, vec![], 1.6e-3),
        // Photon mapping as the merging modes above, every kernel.
        "photon" => (
            128,
            vec![("radius", "0.03"), ("alpha", "1"), ("photons", "16384")],
            5e-3,
        ),
        _ if max_depth <= 5 => (128, vec![], 2e-4),
        _ => (128, vec![], 2.6e-3),
    }
}

/// The light-path methods are slower per sample: they are checked at fewer depths (the
/// shortest paths, where every strategy is exact but for light selection, and depth 64, deep
/// into Russian roulette), `vcm`'s modes with one sampler, and its merging modes (the slowest,
/// with many light sub-paths per pass) on the emissive furnace and at depth 64.
fn light_path_depths(furnace: Furnace, merging: bool) -> &'static [u32] {
    // (Photon mapping counts as merging.)
    match (furnace, merging) {
        (Furnace::PointLight, false) => &[2, 64],
        (Furnace::PointLight, true) => &[64],
        (Furnace::FourPointLights, false) => &[2],
        (Furnace::FourPointLights, true) => &[],
        (Furnace::Emissive, false) => &[1, 2, 64],
        (Furnace::Emissive, true) => &[2, 64],
    }
}

fn check(furnace: Furnace, max_depth: u32) {
    let (scene, bias) = furnace.scene();
    let scene = Arc::new(scene);
    let expected = furnace.expected(max_depth);
    let depth = max_depth.to_string();
    for sampler in ["independent", "sobol"] {
        let checked = |name: &str, params: &[(&str, &str)]| {
            let merging = merges(name, params) || name == "photon";
            light_path_depths(furnace, merging).contains(&max_depth)
                && (name != "vcm" || sampler == "sobol")
        };
        let light_paths = light_path_depths(furnace, false).contains(&max_depth)
            || light_path_depths(furnace, true).contains(&max_depth);
        // On the tessellated sphere a centred point light's answer is off the sphere's by up
        // to `bias` (the first bounce's irradiance varies over a facet); next event estimation
        // computes the polyhedron's own answer to a standard error of ~10⁻⁶, against which
        // the light-path methods are judged. (The emissive furnace is exact on any closed
        // surface.)
        let polyhedron = (light_paths && furnace.has_delta_lights()).then(|| {
            let p = [("max_depth", depth.as_str()), ("sampler", sampler)];
            let (film, _) = render(&scene, settings("nee", 16, 16, 128, &p));
            let img = film.snapshot(0);
            let m: Vec<(f64, f64)> = (0..3).map(|c| mean_and_standard_error(&img, c)).collect();
            (
                m.iter().map(|x| x.0).collect::<Vec<_>>(),
                m.iter().map(|x| x.1).collect::<Vec<_>>(),
            )
        });
        for (name, params) in all_configurations().into_iter().chain(
            light_path_configurations()
                .into_iter()
                .chain(photon_configurations())
                .filter(|(n, p)| checked(n, p)),
        ) {
            let (spp, extra, relative_se_bound) = plan(name, &params, max_depth);
            let mut p = params.clone();
            p.extend(extra);
            p.push(("max_depth", &depth));
            p.push(("sampler", sampler));
            let (film, stats) = render(&scene, settings(name, 16, 16, spp, &p));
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
                let se_bound = relative_se_bound * expected;
                // The light-path methods are held to the polyhedron's own answer where there is
                // one (see `polyhedron`), with no allowance for the tessellation, except for the
                // merges' density estimate across facets.
                let (exact, tol) = match (
                    &polyhedron,
                    light_path_configurations().contains(&(name, params.clone()))
                        || name == "photon",
                ) {
                    (Some((m, se_m)), true) => {
                        let allowance = if merges(name, &params) || name == "photon" {
                            bias * expected
                        } else {
                            0.0
                        };
                        (
                            m[c],
                            4.5 * (se * se + se_m[c] * se_m[c]).sqrt() + allowance + 1e-6,
                        )
                    }
                    _ => (expected, 4.5 * se + bias * expected + 1e-6),
                };
                assert!(
                    se <= se_bound,
                    "{label}: standard error {se:.2e} is above what a correct render gives ({se_bound:.2e})"
                );
                assert!(
                    (mean - exact).abs() <= tol,
                    "{label}: {mean} vs exact {exact} (se {se:.2e}, tolerance {tol:.2e})"
                );
            }
        }
    }
}

#[test]
fn point_light_furnace() {
    for d in [2, 3, 5, 6, 64] {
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
