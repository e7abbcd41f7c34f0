//! The light-path methods (`light`, `bdpt`, `vcm` in every mode) against the Mitsuba
//! references, against each other, and on the scenes where only they can find the light.

mod common;
use bidirlab::film::Film;
use bidirlab::image_io::read_image;
use bidirlab::scene::{Material, PunctualLight, Scene, SceneBuilder};
use bidirlab::session::{RenderSession, RenderSettings};
use bidirlab::Color;
use common::blocks::{blocks, compare, estimated_pixel_noise, film_blocks, BlockImage, Mask};
use common::*;
use glam::Vec3;
use std::sync::Arc;

fn reference_blocks(file: &str, block: u32, mask: &Mask) -> BlockImage {
    let r = read_image(std::path::Path::new(file)).expect("reference");
    let noise = estimated_pixel_noise(&r, block);
    blocks(&r, Some(&noise), block, mask)
}

fn clean(
    scene: &Arc<Scene>,
    name: &str,
    params: &[(&str, &str)],
    w: u32,
    h: u32,
    spp: u64,
) -> Arc<Film> {
    let (film, stats) = render(scene, settings(name, w, h, spp, params));
    assert_eq!(stats.dropped, 0, "{name} {params:?} dropped samples");
    for l in 0..film.layer_names().len() {
        assert_all_finite(&film.snapshot(l));
    }
    film
}

fn assert_agrees(label: &str, c: &common::blocks::Comparison, max_z: f64) {
    println!(
        "{label}: worst block z {:.2} at {:?}, image mean {:+.3}% {:+.3}% {:+.3}% (se {:.3}%), {} block-channels",
        c.worst_z,
        c.worst_block,
        100.0 * c.relative_bias[0],
        100.0 * c.relative_bias[1],
        100.0 * c.relative_bias[2],
        100.0 * c.bias_se[1],
        c.compared,
    );
    assert!(
        c.worst_z < max_z,
        "{label}: block {:?} is {:.2} standard errors off",
        c.worst_block,
        c.worst_z
    );
    for ch in 0..3 {
        assert!(
            c.relative_bias[ch].abs() < 4.5 * c.bias_se[ch] + 1e-4,
            "{label}: channel {ch} image mean off by {:.3}% (se {:.3}%)",
            100.0 * c.relative_bias[ch],
            100.0 * c.bias_se[ch]
        );
    }
}

/// Each light-path configuration against the Cornell box's Mitsuba reference, on a 128×128
/// render (a pixel covers 2×2 reference pixels) judged on 8×8-pixel blocks: 768
/// block-channels at 5.5 standard deviations. The merging modes run at the default radius
/// (5 mm, shrinking): their bias there is far below these blocks' noise.
#[test]
fn light_path_methods_match_mitsuba_on_the_cornell_box() {
    let scene = builtin("cornell-box");
    let reference = reference_blocks("tests/data/cornell-box.exr", 16, &None);
    for (name, params) in light_path_configurations() {
        let spp = match name {
            "light" => 512,
            _ if merges(name, &params) => 128,
            _ => 64,
        };
        let film = clean(&scene, name, &params, 128, 128, spp);
        let c = compare(&film_blocks(&film, 8, &None), &reference, 0.01);
        assert_agrees(&format!("cornell-box {name} {params:?}"), &c, 5.5);
    }
}

/// The pixels whose camera rays, through any corner or the centre of the pixel, first meet
/// a specular (delta) surface: what light tracing cannot see (false in the mask).
fn sees_specular(scene: &Scene, w: u32, h: u32) -> Mask {
    specular_view(scene, w, h, false)
}

/// With `all`, the pixels whose every one of those rays meets a specular surface first.
fn specular_view(scene: &Scene, w: u32, h: u32, all: bool) -> Mask {
    let size = glam::Vec2::new(w as f32, h as f32);
    let rays = scene.camera.raster_to_rays(size);
    let mut mask = vec![true; (w * h) as usize];
    let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)];
    for y in 0..h {
        for x in 0..w {
            let specular = corners.map(|(dx, dy)| {
                let r = glam::Vec2::new(x as f32 + dx, y as f32 + dy);
                scene
                    .accel
                    .intersect(rays.origin, rays.direction(r), f32::INFINITY, u32::MAX)
                    .is_some_and(|hit| {
                        let m = scene.material_of(hit.triangle);
                        m.bsdf(glam::Vec2::ZERO, &scene.textures).is_delta()
                    })
            });
            let out = if all {
                specular.iter().all(|&s| s)
            } else {
                specular.iter().any(|&s| s)
            };
            mask[(y * w + x) as usize] = !out;
        }
    }
    Some(mask)
}

/// The caustic scene against its reference (Mitsuba `path` where the camera first meets glass
/// or mirror, its light tracer elsewhere): `bdpt` and `vcm` on every pixel, light tracing on
/// the pixels that do not see the spheres (which it cannot render); and the three agree with
/// each other there. 64×64, 8×8-pixel blocks.
#[test]
fn light_path_methods_match_mitsuba_on_the_caustic_scene() {
    let scene = builtin("caustic-glass");
    let (w, h) = (64, 64);
    let diffuse_view = sees_specular(&scene, w, h);
    let reference_mask = diffuse_view.as_ref().map(|m| {
        // The same pixels at the reference's 256×256.
        (0..256 * 256)
            .map(|i| m[((i / 256 / 4) * w + (i % 256) / 4) as usize])
            .collect()
    });
    let everywhere = reference_blocks("tests/data/caustic-glass.exr", 32, &None);
    let off_spheres = reference_blocks("tests/data/caustic-glass.exr", 32, &reference_mask);
    let light = clean(&scene, "light", &[], w, h, 4096);
    let c = compare(&film_blocks(&light, 8, &diffuse_view), &off_spheres, 0.01);
    assert_agrees("caustic-glass light (off the spheres)", &c, 5.5);
    for (name, params, spp) in [
        ("bdpt", vec![], 1024),
        ("vcm", vec![("mode", "vcm")], 1024),
        ("vcm", vec![("mode", "bpm")], 1024),
    ] {
        let film = clean(&scene, name, &params, w, h, spp);
        let label = format!("caustic-glass {name} {params:?}");
        let c = compare(&film_blocks(&film, 8, &None), &everywhere, 0.01);
        assert_agrees(&label, &c, 5.5);
        // With each other: this method against light tracing, off the spheres.
        let c = compare(
            &film_blocks(&film, 8, &diffuse_view),
            &film_blocks(&light, 8, &diffuse_view),
            1.0,
        );
        assert_agrees(&format!("{label} vs light"), &c, 5.5);
    }
}

/// `vcm` with `mode=bpt` is bidirectional path tracing: the same image as `bdpt`, sample for
/// sample, on every built-in scene.
#[test]
fn vcm_without_merging_is_bdpt() {
    for scene_name in bidirlab::scene::builtin::names() {
        let scene = builtin(scene_name);
        let a = clean(&scene, "vcm", &[("mode", "bpt")], 32, 32, 4).snapshot(0);
        let b = clean(&scene, "bdpt", &[("strategy_depth", "0")], 32, 32, 4).snapshot(0);
        for (x, y) in a.pixels.iter().zip(&b.pixels) {
            assert!(
                (*x - *y).abs().max_element() <= 1e-5 * (1.0 + y.max_element()),
                "{scene_name}: {x} vs {y}"
            );
        }
    }
}

/// A floor lit by a point light straight above a glass ball: under the ball the light
/// arrives through the glass, as a caustic (L S S D E, four segments). `mis` can find none of
/// it (a light sample from the floor is blocked by the ball, and no BSDF-sampled ray hits a
/// point); light tracing, `bdpt` and `vcm` render it and agree on its power.
#[test]
fn point_light_caustic_through_a_glass_ball() {
    let mut b = SceneBuilder::new("ball caustic");
    let floor = b.add_material(Material::lambertian(Color::splat(0.7)));
    let glass = b.add_material(Material::dielectric(1.5));
    let s = 4.0;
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
    let (tris, _) = inward_icosphere(4);
    let (centre, radius) = (Vec3::new(0.0, 0.6, 0.0), 0.5);
    for t in tris {
        // Outward-facing: swap the winding of the inward sphere.
        b.add_flat_triangle(
            [
                centre + t[0] * radius,
                centre + t[2] * radius,
                centre + t[1] * radius,
            ],
            glass,
        );
    }
    b.punctual.push(PunctualLight::Point {
        position: Vec3::new(0.0, 2.0, 0.0),
        intensity: Color::splat(10.0),
    });
    // Looking down at the floor under the ball from the side, the ball in view.
    b.camera = Some(bidirlab::camera::Camera::look_at(
        Vec3::new(0.0, 2.2, 2.6),
        Vec3::new(0.0, 0.1, 0.0),
        Vec3::Y,
        0.7,
    ));
    let scene = Arc::new(b.build());
    let (w, h) = (48, 48);
    let depth = [("max_depth", "4")];
    // The floor pixels in the ball's shadow: the primary ray meets the floor first, and the
    // floor point's segment to the light crosses the ball.
    let size = glam::Vec2::new(w as f32, h as f32);
    let rays = scene.camera.raster_to_rays(size);
    let shadow: Vec<bool> = (0..w * h)
        .map(|i| {
            let r = glam::Vec2::new((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
            match scene
                .accel
                .intersect(rays.origin, rays.direction(r), f32::INFINITY, u32::MAX)
            {
                Some(hit) if scene.triangles[hit.triangle as usize].material == floor => {
                    let p = rays.origin + rays.direction(r) * hit.t + Vec3::Y * 1e-4;
                    let d = Vec3::new(0.0, 2.0, 0.0) - p;
                    scene.accel.occluded(p, d, 1.0, hit.triangle, u32::MAX)
                }
                _ => false,
            }
        })
        .collect();
    assert!(
        shadow.iter().filter(|&&s| s).count() > 30,
        "the shadow is in view"
    );
    let in_shadow = |x: u32, y: u32| shadow[(y * w + x) as usize];
    let mis = image_mean_and_se(&clean(&scene, "mis", &depth, w, h, 256), in_shadow);
    println!("mis: under the ball {:?} ± {:?}", mis.0, mis.1);
    let mut means = Vec::new();
    for (name, params, spp) in [
        ("light", vec![], 2048u64),
        ("bdpt", vec![], 512),
        ("vcm", vec![("mode", "vcm")], 512),
    ] {
        let mut p = params.clone();
        p.extend(depth);
        let film = clean(&scene, name, &p, w, h, spp);
        let m = image_mean_and_se(&film, in_shadow);
        println!("{name}: caustic mean {:?} ± {:?}", m.0, m.1);
        assert!(m.0[0] > 20.0 * m.1[0], "{name} renders the caustic");
        means.push((name, m));
    }
    // What `mis` finds under the ball is the ball's outer reflection of the lit floor
    // (D S D, which a light sample at the lit floor reaches): measured at 4.9% of what the
    // light-path methods find there; the caustic itself is missing.
    assert!(mis.0[0] < 0.1 * means[0].1 .0[0], "mis misses the caustic");
    for k in 1..means.len() {
        assert_means_agree(
            means[k].1,
            means[0].1,
            0.1,
            &format!("caustic: {} vs {}", means[k].0, means[0].0),
        );
    }
}

fn layer_mean(film: &Film, name: &str) -> glam::DVec3 {
    let i = film
        .layer_index(name)
        .unwrap_or_else(|| panic!("no layer {name}"));
    film.snapshot(i).mean().as_dvec3()
}

/// `bdpt`'s per-strategy layers: the MIS-weighted ones add up to the image, as do the
/// per-length sums, to floating-point accuracy (max depth within the strategy depth).
#[test]
fn bdpt_weighted_layers_sum_to_the_image() {
    let scene = builtin("cornell-box");
    let film = clean(
        &scene,
        "bdpt",
        &[("max_depth", "5"), ("strategy_depth", "5")],
        32,
        32,
        8,
    );
    let names = film.layer_names().to_vec();
    let image = film.snapshot(0);
    let sum_of = |prefix: &str| {
        let mut sum = vec![glam::DVec3::ZERO; image.pixels.len()];
        for (i, n) in names
            .iter()
            .enumerate()
            .filter(|(_, n)| n.starts_with(prefix))
        {
            let _ = n;
            for (s, p) in sum.iter_mut().zip(&film.snapshot(i).pixels) {
                *s += p.as_dvec3();
            }
        }
        sum
    };
    for prefix in ["weighted/", "length/"] {
        for (s, p) in sum_of(prefix).iter().zip(&image.pixels) {
            let p = p.as_dvec3();
            assert!(
                (*s - p).abs().max_element() <= 1e-5 * (1.0 + p.max_element()),
                "{prefix}: {s} vs {p}"
            );
        }
    }
    // 1 + (3 + 4 + 5 + 6) strategies, weighted and unweighted, and 5 lengths.
    assert_eq!(names.len(), 1 + 2 * 19 + 5);
    assert!(
        names.contains(&"weighted/s0t2".to_string())
            && names.contains(&"unweighted/s5t1".to_string())
    );
}

/// Each unweighted (s, t) layer alone estimates all the light carried by paths of its
/// length where the strategy can make every such path. In the emissive furnace every strategy
/// can (an area light, only diffuse surfaces, every pixel alike), and the light carried by
/// paths of k segments is exactly Le·ρ^(k−1) = 2^−k on any closed surface: each unweighted
/// layer, and each length's weighted sum, must land on it within 4.5 standard errors (the
/// pixels are independent estimates of the same value, so their spread measures the noise).
#[test]
fn bdpt_unweighted_strategies_each_converge_to_their_length() {
    let (scene, _) = Furnace::Emissive.scene();
    let scene = Arc::new(scene);
    let film = clean(
        &scene,
        "bdpt",
        &[("max_depth", "4"), ("strategy_depth", "4")],
        32,
        32,
        256,
    );
    for k in 1..=4u32 {
        let exact = 0.5f64.powi(k as i32);
        let mut layers = vec![format!("length/{k}")];
        let most = if k == 1 { 0 } else { k };
        layers.extend((0..=most).map(|s| format!("unweighted/s{s}t{}", k + 1 - s)));
        for name in layers {
            let img = film.snapshot(film.layer_index(&name).unwrap());
            let (mean, se) = mean_and_standard_error(&img, 0);
            println!("{name}: {mean:.6} ± {se:.6} (exact {exact})");
            assert!(
                (mean - exact).abs() <= 4.5 * se + 1e-6,
                "{name}: {mean} vs {exact} ± {se}"
            );
            assert!(se < 0.01 * exact, "{name}: too noisy to tell ({se})");
        }
    }
}

/// The strategies that cannot sample a path read zero for it: under point lights no camera
/// path can hit the light (s = 0), and through a mirror or glass no light vertex can be joined
/// to the camera (t = 1: there is none at a specular surface, and the glass blocks the join).
#[test]
fn bdpt_strategies_that_cannot_sample_a_path_read_zero() {
    let (furnace, _) = Furnace::PointLight.scene();
    let furnace = Arc::new(furnace);
    let film = clean(
        &furnace,
        "bdpt",
        &[("max_depth", "4"), ("strategy_depth", "4")],
        16,
        16,
        4,
    );
    for n in film.layer_names().iter().filter(|n| n.contains("/s0t")) {
        let i = film.layer_index(n).unwrap();
        assert!(
            film.snapshot(i).pixels.iter().all(|p| *p == Color::ZERO),
            "{n}"
        );
    }
    assert!(layer_mean(&film, "length/3").x > 0.1);
    let scene = builtin("caustic-glass");
    let (w, h) = (64, 64);
    // Pixels wholly on a sphere (false in this mask), with their neighbours, so that no part
    // of the pixel between the rays that tested it sees past the sphere's edge.
    let Some(on_sphere) = specular_view(&scene, w, h, true) else {
        unreachable!()
    };
    let diffuse_view: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as i32, (i / w) as i32);
            let around = |dx: i32, dy: i32| {
                let (u, v) = (x + dx, y + dy);
                u < 0
                    || v < 0
                    || u >= w as i32
                    || v >= h as i32
                    || on_sphere[(v as u32 * w + u as u32) as usize]
            };
            (-1..=1).any(|dy| (-1..=1).any(|dx| around(dx, dy)))
        })
        .collect();
    let film = clean(&scene, "bdpt", &[("strategy_depth", "4")], w, h, 8);
    let mut checked = 0;
    for n in film
        .layer_names()
        .iter()
        .filter(|n| n.starts_with("unweighted/") && n.ends_with("t1"))
    {
        let img = film.snapshot(film.layer_index(n).unwrap());
        for (i, (p, diffuse)) in img.pixels.iter().zip(&diffuse_view).enumerate() {
            if !diffuse {
                assert_eq!(
                    *p,
                    Color::ZERO,
                    "{n} through a sphere at {}, {}",
                    i as u32 % w,
                    i as u32 / w
                );
                checked += 1;
            }
        }
        assert!(img.mean().x > 0.0, "{n} renders the rest");
    }
    assert!(checked > 100, "{checked}");
}

/// The sub-paths' products depend on (seed, pass, light sub-path index) only: 1 and 2 render
/// threads give the same images (splat sums up to floating-point order).
#[test]
fn light_path_images_do_not_depend_on_the_thread_count() {
    let scene = builtin("cornell-box");
    for (name, params) in [
        ("light", vec![]),
        ("bdpt", vec![]),
        ("vcm", vec![("mode", "vcm")]),
    ] {
        let run = |threads: usize| {
            let mut s = settings(name, 40, 32, 4, &params);
            s.threads = threads;
            render(&scene, s).0.snapshot(0)
        };
        let (a, b) = (run(1), run(2));
        for (x, y) in a.pixels.iter().zip(&b.pixels) {
            assert!(
                (*x - *y).abs().max_element() <= 1e-5 * (1.0 + y.max_element()),
                "{name}: {x} vs {y}"
            );
        }
    }
}

/// A stop during a long light phase takes effect within a chunk of light sub-paths: with a
/// million per pass, the first pass's light phase is cut short.
#[test]
fn a_stop_interrupts_the_light_phase() {
    let scene = builtin("cornell-box");
    let s = RenderSettings::new("vcm", 32, 32).with_param("light_paths", "1000000");
    let mut session = RenderSession::new(scene, s).unwrap();
    let t0 = std::time::Instant::now();
    while session.stats().light_paths == 0 {
        assert!(t0.elapsed().as_secs() < 60, "the light phase never started");
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    session.stop();
    let st = session.stats();
    assert!(
        st.light_paths < 500_000,
        "stop waited for the light phase: {}",
        st.light_paths
    );
    assert_eq!(st.spp, 0);
    assert_eq!(
        session.film().splat_passes(),
        0,
        "no splat of a cut pass reaches the film"
    );
}

/// The merge radius at its extremes: 10⁻⁶ (merges almost never find a light vertex: `vcm`
/// is then bidirectional path tracing, and `bpm` an image of black with rare bright dots,
/// never NaN or infinite), and ten times the scene (every light vertex merges everywhere:
/// the estimate is the whole scene's photon power spread over a disc far larger than the
/// scene, so the image darkens, finite). Shrinking as fast as α = 0.01 allows, and hardly at
/// α = 0.99, `vcm` still agrees with the reference.
#[test]
fn merge_radius_and_alpha_extremes() {
    let scene = builtin("cornell-box");
    let reference = reference_blocks("tests/data/cornell-box.exr", 16, &None);
    let bpt = clean(&scene, "vcm", &[("mode", "bpt")], 64, 64, 32);
    let tiny = clean(
        &scene,
        "vcm",
        &[("mode", "vcm"), ("radius", "1e-6")],
        64,
        64,
        32,
    );
    let c = compare(
        &film_blocks(&tiny, 8, &None),
        &film_blocks(&bpt, 8, &None),
        1.0,
    );
    assert_agrees("vcm at r = 1e-6 vs bpt", &c, 5.5);
    let dots = clean(
        &scene,
        "vcm",
        &[("mode", "bpm"), ("radius", "1e-6")],
        32,
        32,
        8,
    );
    let black = dots
        .snapshot(0)
        .pixels
        .iter()
        .filter(|p| **p == Color::ZERO)
        .count();
    assert!(black > 32 * 32 * 8 / 10, "{black} of 1024 pixels black");
    let scene_size = 2.0 * scene.bounding_sphere().1;
    let huge = format!("{}", 10.0 * scene_size);
    for mode in ["vcm", "bpm", "ppm"] {
        let film = clean(
            &scene,
            "vcm",
            &[("mode", mode), ("radius", &huge)],
            32,
            32,
            4,
        );
        let m = film.snapshot(0).mean();
        let r = bpt.snapshot(0).mean();
        assert!(
            m.max_element() <= r.max_element(),
            "{mode} at r = {huge}: {m} vs {r}"
        );
    }
    for alpha in ["0.01", "0.99"] {
        let film = clean(
            &scene,
            "vcm",
            &[("mode", "vcm"), ("alpha", alpha)],
            128,
            128,
            32,
        );
        let c = compare(&film_blocks(&film, 8, &None), &reference, 0.01);
        assert_agrees(&format!("vcm alpha {alpha}"), &c, 5.5);
    }
}

/// A point light inside a closed glass sphere over a floor: no camera path can reach it (a
/// light sample is blocked by the glass), so `mis` is black; light sub-paths leave through the
/// glass (or bounce inside it until roulette ends them) and light the floor: the three
/// light-path methods and photon mapping agree, and instant radiosity is black.
#[test]
fn point_light_inside_a_closed_glass_sphere() {
    let mut b = SceneBuilder::new("lamp in glass");
    let floor = b.add_material(Material::lambertian(Color::splat(0.6)));
    let glass = b.add_material(Material::dielectric(1.5));
    let s = 3.0;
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
    let (tris, _) = inward_icosphere(3);
    let centre = Vec3::new(0.0, 1.0, 0.0);
    for t in tris {
        b.add_flat_triangle(
            [
                centre + t[0] * 0.4,
                centre + t[2] * 0.4,
                centre + t[1] * 0.4,
            ],
            glass,
        );
    }
    b.punctual.push(PunctualLight::Point {
        position: centre,
        intensity: Color::splat(5.0),
    });
    b.camera = Some(bidirlab::camera::Camera::look_at(
        Vec3::new(0.0, 1.6, 3.0),
        Vec3::new(0.0, 0.3, 0.0),
        Vec3::Y,
        0.9,
    ));
    let scene = Arc::new(b.build());
    let floor_only = |film: &Film| image_mean_and_se(film, |_, y| y > 20);
    let mis = clean(&scene, "mis", &[], 32, 32, 16).snapshot(0);
    assert!(
        mis.pixels.iter().all(|p| *p == Color::ZERO),
        "mis sees the lamp through glass"
    );
    let light = clean(&scene, "light", &[], 32, 32, 1024);
    assert!(floor_only(&light).0[0] > 0.01);
    for (name, params) in [("bdpt", vec![]), ("vcm", vec![("mode", "vcm")])] {
        let film = clean(&scene, name, &params, 32, 32, 256);
        assert_means_agree(
            floor_only(&film),
            floor_only(&light),
            0.1,
            &format!("{name} vs light"),
        );
    }
    // Photons leave the glass and land on the floor; a pass's photons light many pixels at
    // once, so the floor's mean is judged over independent renders, not its pixels.
    let photon_means: Vec<f64> = (0..6)
        .map(|seed| {
            let mut s = settings("photon", 32, 32, 64, &[("photons", "8192")]);
            s.seed = seed;
            let film = render(&scene, s).0;
            assert_all_finite(&film.snapshot(0));
            floor_only(&film).0[0]
        })
        .collect();
    let n = photon_means.len() as f64;
    let m = photon_means.iter().sum::<f64>() / n;
    let se = (photon_means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    let (l, l_se) = (floor_only(&light).0[0], floor_only(&light).1[0]);
    println!("photon floor {m:.5} ± {se:.5}, light {l:.5} ± {l_se:.5}");
    assert!(
        (m - l).abs() < 4.5 * (se * se + l_se * l_se).sqrt() + 0.02 * l,
        "photon vs light on the floor: {m} vs {l}"
    );
    // Every path here is light, glass, one diffuse floor point, camera (the floor sees no other
    // floor point): a VPL needs a second diffuse vertex and the shadow ray to the lamp meets
    // the glass, so instant radiosity renders it black, as the path tracer does.
    let vpl = clean(&scene, "vpl", &[], 32, 32, 4).snapshot(0);
    assert!(
        vpl.pixels.iter().all(|p| *p == Color::ZERO),
        "vpl renders light that reached the floor only through glass"
    );
}

/// A light facing away from everything (the Cornell box's ceiling light lifted above the
/// ceiling and turned to face up, out of the box): every light sub-path leaves the scene and
/// nothing the camera sees is lit, so every method renders exactly black.
#[test]
fn a_light_facing_away_from_everything() {
    let mut b = SceneBuilder::new("light facing away");
    let box_scene = builtin("cornell-box");
    b.materials = box_scene.materials.clone();
    b.camera = Some(box_scene.camera);
    for (i, t) in box_scene.triangles.iter().enumerate() {
        let mut t = *t;
        if box_scene.triangle_light[i] != u32::MAX {
            t.p.swap(1, 2);
            t.p.iter_mut().for_each(|p| p.y += 0.1);
        }
        b.triangles.push(t);
    }
    let scene = Arc::new(b.build());
    assert!(!scene.lights.is_empty());
    for (name, params) in light_path_configurations() {
        let img = clean(&scene, name, &params, 24, 24, 4).snapshot(0);
        assert!(
            img.pixels.iter().all(|p| *p == Color::ZERO),
            "{name} {params:?}"
        );
    }
}

/// One light sub-path per pass and a million: both finite and sensible (a single light
/// sub-path per pass is an unbiased if noisy estimate), and a million light sub-paths' vertices
/// stay within the memory their count states (the CLI reports the process's peak).
#[test]
fn one_light_path_per_pass_and_a_million() {
    let scene = builtin("cornell-box");
    let one = clean(
        &scene,
        "vcm",
        &[("mode", "bpt"), ("light_paths", "1")],
        32,
        32,
        64,
    );
    assert!(one.snapshot(0).mean().x > 0.0);
    let out = std::env::temp_dir().join(format!("bidirlab-million-{}.exr", std::process::id()));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_bidirlab"))
        .args([
            "render",
            "cornell-box",
            "-i",
            "vcm",
            "-p",
            "light_paths=1000000",
            "--spp",
            "2",
            "--width",
            "32",
            "--height",
            "32",
            "--quiet",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let _ = std::fs::remove_file(&out);
    println!("{text}");
    // At most 4 stored vertices per light sub-path of the box on average (measured 3.1), each
    // `size_of::<LightVertex>()` bytes, held twice while the chunks are joined, plus their
    // grid (positions, indices and buckets: 20 bytes a vertex), plus 100 MiB for the rest.
    let vertex = std::mem::size_of::<bidirlab::path_vertex::LightVertex>() as f64;
    let bound_mib = 1e6 * 4.0 * (2.0 * vertex + 20.0) / (1024.0 * 1024.0) + 100.0;
    let peak: f64 = text
        .split("peak memory ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .expect("the closing line reports peak memory");
    assert!(
        peak < bound_mib,
        "peak {peak} MiB, bound {bound_mib:.0} MiB"
    );
}

/// The strategy layers at their extremes: none (`strategy_depth` 0: the image alone) and the
/// most (every (s, t) up to 10 segments), which still add up to the image.
#[test]
fn strategy_depth_zero_and_its_maximum() {
    let scene = builtin("cornell-box");
    let none = clean(&scene, "bdpt", &[("strategy_depth", "0")], 16, 16, 2);
    assert_eq!(none.layer_names(), &["image".to_string()]);
    let all = clean(
        &scene,
        "bdpt",
        &[("strategy_depth", "10"), ("max_depth", "10")],
        16,
        16,
        4,
    );
    // 1 + (3 + 4 + … + 11) = 64 strategies, weighted and unweighted, and 10 lengths.
    assert_eq!(all.layer_names().len(), 1 + 2 * 64 + 10);
    let image = all.snapshot(0);
    let mut sum = vec![glam::DVec3::ZERO; image.pixels.len()];
    for (i, _) in all
        .layer_names()
        .iter()
        .enumerate()
        .filter(|(_, n)| n.starts_with("length/"))
    {
        for (s, p) in sum.iter_mut().zip(&all.snapshot(i).pixels) {
            *s += p.as_dvec3();
        }
    }
    for (s, p) in sum.iter().zip(&image.pixels) {
        assert!((*s - p.as_dvec3()).abs().max_element() <= 1e-5 * (1.0 + p.max_element() as f64));
    }
}
