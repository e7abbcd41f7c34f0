//! The public glTF files of `../shared/realworld/` (made by other people; read from there,
//! never copied here), loaded and rendered as a user would: each loads, renders finite
//! pixels, and shows what its authors meant (tests/materials.rs checks each feature on small
//! files with known answers). Where the folder is absent (a checkout without `../shared`),
//! the tests say so and pass nothing off as checked.

mod common;
use bidirlab::bsdf::Lobe;
use bidirlab::interaction::SurfaceInteraction;
use bidirlab::scene::{load, Scene};
use bidirlab::tracer::Tracer;
use common::*;
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn realworld(file: &str) -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/realworld")
        .join(file);
    if path.exists() {
        Some(path)
    } else {
        println!("NOTICE: {} is absent: not checked", path.display());
        None
    }
}

fn open(file: &str) -> Option<Arc<Scene>> {
    let path = realworld(file)?;
    let t = std::time::Instant::now();
    let scene = load(&path).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "{file}: {} triangles in {:.2} s; ignored {:?}; notes {:?}",
        scene.triangles.len(),
        t.elapsed().as_secs_f64(),
        scene.ignored,
        scene.notes
    );
    Some(Arc::new(scene))
}

/// The mean of a small `mis` render, after checking every pixel is finite.
fn rendered_mean(scene: &Arc<Scene>, spp: u64) -> glam::Vec3 {
    let (film, stats) = render(scene, settings("mis", 40, 30, spp, &[]));
    assert_eq!(stats.dropped, 0);
    let img = film.snapshot(0);
    assert_all_finite(&img);
    img.mean()
}

/// bevy's Cornell box (millimetres, no camera; light of emissive strength 100): framed from
/// outside, as the made-up camera sees an open box, and lit.
#[test]
fn bevy_cornell_box_renders_lit() {
    let Some(scene) = open("bevy-cornell-box/CornellBox.glb") else {
        return;
    };
    let m = rendered_mean(&scene, 16);
    println!("mean {m}");
    assert!(m.min_element() > 0.0, "{m}");
}

/// bevy's fog room: closed, lit only by a directional sun through openings, no camera. The
/// made-up camera must be inside (a camera framing the box from outside sees its black
/// outer walls), the sun's patches then light the room, and `mis` converges there.
#[test]
fn bevy_fog_room_gets_a_camera_inside_and_sunlit_patches() {
    let Some(scene) = open("bevy-volumetric-fog/VolumetricFogExample.glb") else {
        return;
    };
    let inside = scene.notes.iter().any(|n| n.contains("enclosed"));
    assert!(
        inside,
        "the camera note says the centre is enclosed: {:?}",
        scene.notes
    );
    let m = rendered_mean(&scene, 16);
    println!("mean {m}");
    assert!(m.max_element() > 0.0, "the sunlit room renders black: {m}");
    // And `mis` converges there: two renders from different seeds differ, per pixel, by a
    // mean square that falls as 1/spp (each is the answer plus noise of variance σ²/spp).
    let difference = |spp: u64| {
        let image = |seed: u64| {
            let mut s = settings("mis", 40, 30, spp, &[]);
            s.seed = seed;
            render(&scene, s).0.snapshot(0)
        };
        let (a, b) = (image(1), image(2));
        let sq: f64 = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .map(|(p, q)| (*p - *q).length_squared() as f64)
            .sum();
        sq / a.pixels.len() as f64
    };
    let (coarse, fine) = (difference(8), difference(32));
    println!("mean squared difference of two renders: {coarse:.4e} at 8 spp, {fine:.4e} at 32");
    let ratio = fine / coarse;
    assert!(
        (0.12..0.5).contains(&ratio),
        "4× the samples should quarter the difference: ×{ratio:.3}"
    );
}

/// FlightHelmet keeps its materials in the metallic-roughness texture (factors left at
/// glTF's default 1, which alone would make every surface rough metal): camera rays over the
/// model must meet Lambertian (non-metal) surfaces as well as conductors, the leather, rubber
/// and wood must read as non-metals and the metal parts as metal at their texels, and the
/// occlusion texture is ignored and said so.
#[test]
fn flight_helmet_reads_its_metallic_roughness_texture() {
    let Some(scene) = open("flight-helmet/FlightHelmet.gltf") else {
        return;
    };
    assert!(
        scene.ignored.iter().any(|i| i.contains("occlusion")),
        "{:?}",
        scene.ignored
    );
    // At known texels: the mean metalness over a 16×16 grid of texture coordinates.
    let metalness = |name: &str| {
        let m = scene
            .materials
            .iter()
            .find(|m| m.name == name)
            .unwrap_or_else(|| panic!("no material {name}"));
        let n = 16;
        let sum: f32 = (0..n * n)
            .map(|i| {
                let uv = glam::Vec2::new(
                    ((i % n) as f32 + 0.5) / n as f32,
                    ((i / n) as f32 + 0.5) / n as f32,
                );
                m.metallic_roughness(uv, &scene.textures).0
            })
            .sum();
        sum / (n * n) as f32
    };
    for (name, metal) in [
        ("LeatherPartsMat", false),
        ("RubberWoodMat", false),
        ("MetalPartsMat", true),
    ] {
        let m = metalness(name);
        println!("{name}: mean metalness {m:.3}");
        assert!((m > 0.5) == metal, "{name}: mean metalness {m}");
    }
    let rays = scene.camera.raster_to_rays(glam::Vec2::new(64.0, 64.0));
    let mut tracer = Tracer::new(&scene);
    let (mut lambert, mut metal, mut hits) = (0, 0, 0);
    for y in 0..64 {
        for x in 0..64 {
            let d = rays.direction(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            let Some(h) = tracer.intersect(rays.origin, d, bidirlab::accel::NO_TRIANGLE) else {
                continue;
            };
            hits += 1;
            let si = SurfaceInteraction::from_hit(&scene, &h);
            for lobe in &si.bsdf.lobes[..si.bsdf.count] {
                match lobe {
                    Lobe::Lambert { .. } => lambert += 1,
                    Lobe::Conductor { .. } => metal += 1,
                    _ => {}
                }
            }
        }
    }
    println!("{hits} hits: {lambert} Lambertian lobes, {metal} conductor lobes");
    assert!(hits > 500, "the camera frames the model ({hits} hits)");
    assert!(
        lambert > hits / 4 && metal > 0,
        "{lambert} Lambertian and {metal} metal lobes in {hits} hits"
    );
}
