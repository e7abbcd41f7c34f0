//! The glTF material features real files rely on, each on a small file written here with a
//! known answer: the metallic-roughness texture, normal textures, `alphaMode` MASK and BLEND
//! (for camera, light and shadow rays alike), and `KHR_texture_transform` with its texCoord
//! override.

mod common;
use bidirlab::accel::NO_TRIANGLE;
use bidirlab::bsdf::Lobe;
use bidirlab::interaction::SurfaceInteraction;
use bidirlab::scene::{load, Scene};
use bidirlab::tracer::Tracer;
use common::base64;
use glam::{Vec2, Vec3};
use serde_json::{json, Value};
use std::path::PathBuf;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("bidirlab-materials-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A PNG data URI of `w`×`h` RGBA texels.
fn png(w: u32, h: u32, rgba: &[[u8; 4]]) -> String {
    let img = image::RgbaImage::from_raw(w, h, rgba.concat()).unwrap();
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
    format!("data:image/png;base64,{}", base64(&bytes.into_inner()))
}

/// Square quads x, y ∈ [−1, 1] at the given depths z, facing +Z, each with its material.
/// TEXCOORD_0 is glTF's image layout, u = (x + 1)/2 across and v = (1 − y)/2 down (so the
/// image's up is +y); TEXCOORD_1 is the same mirrored, u = (1 − x)/2; with `tangents`, a
/// TANGENT of (1, 0, 0, 1). `images` are data URIs, texture i showing image i with a nearest,
/// clamped sampler.
fn quads(quads: &[(f32, usize)], materials: Value, images: &[String], tangents: bool) -> Scene {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = vec![];
    let mut accessors = vec![];
    let mut add = |bytes: Vec<u8>, count: usize, kind: &str, component: u32| {
        views.push(json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len() }));
        bin.extend(&bytes);
        accessors.push(
            json!({ "bufferView": views.len() - 1, "componentType": component,
                               "count": count, "type": kind }),
        );
        accessors.len() - 1
    };
    let floats = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
    let corners = [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    let (mut primitives, mut bounds) = (vec![], vec![]);
    for &(z, material) in quads {
        let p: Vec<f32> = corners.iter().flat_map(|&(x, y)| [x, y, z]).collect();
        let n: Vec<f32> = corners.iter().flat_map(|_| [0.0, 0.0, 1.0]).collect();
        let uv0: Vec<f32> = corners
            .iter()
            .flat_map(|&(x, y)| [(x + 1.0) / 2.0, (1.0 - y) / 2.0])
            .collect();
        let uv1: Vec<f32> = corners
            .iter()
            .flat_map(|&(x, y)| [(1.0 - x) / 2.0, (1.0 - y) / 2.0])
            .collect();
        let t: Vec<f32> = corners.iter().flat_map(|_| [1.0, 0.0, 0.0, 1.0]).collect();
        let idx: Vec<u8> = [0u32, 1, 2, 0, 2, 3]
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let pa = add(floats(&p), 4, "VEC3", 5126);
        bounds.push((pa, z));
        let mut attributes = json!({
            "POSITION": pa,
            "NORMAL": add(floats(&n), 4, "VEC3", 5126),
            "TEXCOORD_0": add(floats(&uv0), 4, "VEC2", 5126),
            "TEXCOORD_1": add(floats(&uv1), 4, "VEC2", 5126),
        });
        if tangents {
            attributes["TANGENT"] = json!(add(floats(&t), 4, "VEC4", 5126));
        }
        let ia = add(idx, 6, "SCALAR", 5125);
        primitives.push(json!({ "attributes": attributes, "indices": ia, "material": material }));
    }
    for (pa, z) in bounds {
        accessors[pa]["min"] = json!([-1.0, -1.0, z]);
        accessors[pa]["max"] = json!([1.0, 1.0, z]);
    }
    let doc = json!({
        "asset": { "version": "2.0" },
        "extensionsUsed": ["KHR_texture_transform"],
        "scene": 0,
        "scenes": [{ "nodes": [0, 1] }],
        "nodes": [{ "mesh": 0 }, { "camera": 0, "translation": [0.0, 0.0, 3.0] }],
        "cameras": [{ "type": "perspective", "perspective": { "yfov": 0.8, "znear": 0.01 } }],
        "meshes": [{ "primitives": primitives }],
        "materials": materials,
        "images": images.iter().map(|uri| json!({ "uri": uri })).collect::<Vec<_>>(),
        "textures": (0..images.len()).map(|i| json!({ "source": i, "sampler": 0 })).collect::<Vec<_>>(),
        "samplers": [{ "magFilter": 9728, "minFilter": 9728, "wrapS": 33071, "wrapT": 33071 }],
        "buffers": [{ "byteLength": bin.len(),
                      "uri": format!("data:application/octet-stream;base64,{}", base64(&bin)) }],
        "bufferViews": views,
        "accessors": accessors,
    });
    let mut doc = doc;
    if images.is_empty() {
        for k in ["images", "textures", "samplers"] {
            doc.as_object_mut().unwrap().remove(k);
        }
    }
    let path = dir().join(format!("quads-{}.gltf", rand_name(&doc)));
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// A file name unique to the document (tests run in parallel in one folder).
fn rand_name(doc: &Value) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    doc.to_string().hash(&mut h);
    h.finish()
}

fn lambert() -> Value {
    json!({ "pbrMetallicRoughness": { "baseColorFactor": [0.5, 0.5, 0.5, 1.0],
            "metallicFactor": 0.0, "roughnessFactor": 1.0 } })
}

/// The surface a ray from (x, y, 3) straight down −Z meets, if any.
fn hit_at(scene: &Scene, x: f32, y: f32) -> Option<SurfaceInteraction> {
    let mut tracer = Tracer::new(scene);
    tracer
        .intersect(Vec3::new(x, y, 3.0), Vec3::new(0.0, 0.0, -1.0), NO_TRIANGLE)
        .map(|h| SurfaceInteraction::from_hit(scene, &h))
}

fn albedo(si: &SurfaceInteraction) -> Vec3 {
    match si.bsdf.lobes[0] {
        Lobe::Lambert { albedo } => albedo,
        other => panic!("not Lambertian: {other:?}"),
    }
}

/// glTF 2.0 §3.9.2: roughness is the texture's G channel and metalness its B, each times its
/// factor. A 2×1 texture: left texel a rough non-metal, right texel a metal of roughness
/// 128/255, under factors of 1 (glTF's defaults, which FlightHelmet leaves as they are).
#[test]
fn metallic_roughness_texture_is_read_per_hit() {
    let materials = json!([{ "pbrMetallicRoughness": {
        "baseColorFactor": [0.8, 0.8, 0.8, 1.0],
        "metallicRoughnessTexture": { "index": 0 } } }]);
    let tex = png(2, 1, &[[255, 255, 0, 255], [255, 128, 255, 255]]);
    let s = quads(&[(0.0, 0)], materials, &[tex], false);
    let m = &s.materials[0];
    assert_eq!((m.metallic, m.roughness), (1.0, 1.0), "the factors");
    let left = m.metallic_roughness(Vec2::new(0.25, 0.5), &s.textures);
    let right = m.metallic_roughness(Vec2::new(0.75, 0.5), &s.textures);
    assert_eq!(left, (0.0, 1.0));
    assert!((right.0 - 1.0).abs() < 1e-6 && (right.1 - 128.0 / 255.0).abs() < 1e-6);
    // At a hit: Lambertian on the left half, GGX with α = roughness² on the right.
    let l = hit_at(&s, -0.5, 0.0).unwrap();
    assert!((albedo(&l) - Vec3::splat(0.8)).abs().max_element() < 1e-6);
    let r = hit_at(&s, 0.5, 0.0).unwrap();
    match r.bsdf.lobes[0] {
        Lobe::Conductor { alpha, .. } => {
            assert!((alpha - (128.0f32 / 255.0).powi(2)).abs() < 1e-5, "{alpha}")
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(r.bsdf.count, 1);
}

/// KHR_texture_transform on a 2×1 black|white base colour texture: an offset of half the
/// texture moves the white half over the black one; a quarter turn counter-clockwise after a
/// scale (1, 2) maps uv (u, v) to (−2v, u), clamped to the black texel (turned clockwise it
/// would be (2v, −u): white at v > 0.25); a texCoord override reads TEXCOORD_1 (u mirrored).
#[test]
fn texture_transform_and_tex_coord_override() {
    let tex = png(2, 1, &[[0, 0, 0, 255], [255, 255, 255, 255]]);
    let material = |transform: Value| {
        json!({ "pbrMetallicRoughness": {
            "baseColorTexture": { "index": 0, "extensions": { "KHR_texture_transform": transform } },
            "metallicFactor": 0.0, "roughnessFactor": 1.0 } })
    };
    let white_at = |transform: Value, x: f32| {
        let s = quads(
            &[(0.0, 0)],
            json!([material(transform)]),
            std::slice::from_ref(&tex),
            false,
        );
        albedo(&hit_at(&s, x, 0.3).unwrap()).x > 0.5
    };
    // No transform: the left half (u < 0.5) is black.
    assert!(!white_at(json!({}), -0.5) && white_at(json!({}), 0.5));
    // u 0.25 + 0.5 reads the white texel; u 0.75 + 0.5 clamps to it.
    assert!(white_at(json!({ "offset": [0.5, 0.0] }), -0.5));
    assert!(white_at(json!({ "offset": [0.5, 0.0] }), 0.5));
    // Offset in v only: nothing changes across.
    assert!(!white_at(json!({ "offset": [0.0, 0.3] }), -0.5));
    // (u, v) → (−2v, u): u' < 0 everywhere, the black texel.
    let turn = json!({ "rotation": std::f32::consts::FRAC_PI_2, "scale": [1.0, 2.0] });
    assert!(!white_at(turn.clone(), 0.5) && !white_at(turn, -0.5));
    // texCoord 1 is u mirrored: the left half reads white.
    let set1 = json!({ "texCoord": 1 });
    assert!(white_at(set1.clone(), -0.5) && !white_at(set1, 0.5));
}

/// alphaMode MASK (glTF 2.0 §3.9.6): the base colour's alpha (factor × texture) below
/// `alphaCutoff` (default 0.5) is a hole for every ray. A quad whose left texel has alpha
/// 0.2 and right 0.4 in front of an opaque one: with the default cutoff both halves are holes,
/// with cutoff 0.3 only the left; camera rays and shadow rays alike; OPAQUE ignores alpha.
#[test]
fn alpha_mask_is_a_hole_for_every_ray() {
    let tex = png(2, 1, &[[255, 255, 255, 51], [255, 255, 255, 102]]);
    let masked = |mode: Value| {
        let mut m = json!({ "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 },
                            "metallicFactor": 0.0, "roughnessFactor": 1.0 } });
        for (k, v) in mode.as_object().unwrap() {
            m[k] = v.clone();
        }
        quads(
            &[(0.0, 0), (-1.0, 1)],
            json!([m, lambert()]),
            std::slice::from_ref(&tex),
            false,
        )
    };
    // (front quad's surface met at x = −0.5, at x = +0.5)
    let front_met = |s: &Scene| {
        [-0.5f32, 0.5].map(|x| {
            let si = hit_at(s, x, 0.0).unwrap();
            let camera = si.p.z > -0.5;
            // A shadow ray from the back quad to a point light in front of both.
            let mut tracer = Tracer::new(s);
            let from = Vec3::new(x, 0.0, -1.0 + 1e-4);
            let blocked = tracer.occluded(from, Vec3::new(x, 0.0, 2.0), NO_TRIANGLE, NO_TRIANGLE);
            assert_eq!(camera, blocked, "camera and shadow rays see the same holes");
            camera
        })
    };
    let default = masked(json!({ "alphaMode": "MASK" }));
    assert!(default.alpha_tested);
    assert_eq!(front_met(&default), [false, false]);
    let low = masked(json!({ "alphaMode": "MASK", "alphaCutoff": 0.3 }));
    assert_eq!(front_met(&low), [false, true]);
    let opaque = masked(json!({}));
    assert!(!opaque.alpha_tested);
    assert_eq!(front_met(&opaque), [true, true]);
}

/// alphaMode BLEND as stochastic coverage: a ray meets a surface of alpha 0.25 a quarter of
/// the time (within 4.5 binomial standard errors over 40 000 rays), and one ray always
/// decides the same way.
#[test]
fn alpha_blend_is_met_with_probability_alpha() {
    let m = json!({ "alphaMode": "BLEND", "pbrMetallicRoughness": {
        "baseColorFactor": [1.0, 1.0, 1.0, 0.25], "metallicFactor": 0.0, "roughnessFactor": 1.0 } });
    let s = quads(&[(0.0, 0), (-1.0, 1)], json!([m, lambert()]), &[], false);
    let n = 40_000;
    let mut met = 0;
    for i in 0..n {
        let (x, y) = (
            (i % 200) as f32 / 200.0 - 0.5,
            (i / 200) as f32 / 200.0 - 0.5,
        );
        let si = hit_at(&s, x, y).unwrap();
        if si.p.z > -0.5 {
            met += 1;
        }
        if i % 1000 == 0 {
            let again = hit_at(&s, x, y).unwrap();
            assert_eq!(again.p, si.p, "the same ray decides the same way");
        }
    }
    let share = met as f64 / n as f64;
    let se = (0.25 * 0.75 / n as f64).sqrt();
    assert!((share - 0.25).abs() < 4.5 * se, "{share}");
}

/// Normal textures (glTF 2.0 §3.9.3): the texel (2·rgb − 1, x and y times `scale`) in the
/// frame (tangent, bitangent = w · normal × tangent, normal). On the quad the tangent (along
/// +u) is +x and the bitangent, the image's up, +y. A texel tilted 45° towards +x tilts the
/// shading normal towards +x, one tilted towards green's +y towards +y; the frame from the
/// TANGENT attribute and the one computed from the texture coordinates agree; scale 0 leaves
/// the normal alone; the occlusion texture is listed as ignored.
#[test]
fn normal_texture_tilts_the_shading_normal() {
    let c = (128.0 + 127.0 * std::f32::consts::FRAC_1_SQRT_2).round() as u8;
    let red = png(1, 1, &[[c, 128, c, 255]]);
    let green = png(1, 1, &[[128, c, c, 255]]);
    let material = |scale: f32| {
        json!([{ "pbrMetallicRoughness": { "metallicFactor": 0.0, "roughnessFactor": 1.0 },
                 "normalTexture": { "index": 0, "scale": scale },
                 "occlusionTexture": { "index": 0 } }])
    };
    let expect = |texel: [u8; 3]| {
        let v = Vec3::from(texel.map(|t| t as f32 / 255.0 * 2.0 - 1.0));
        v.normalize()
    };
    for tangents in [false, true] {
        let s = quads(
            &[(0.0, 0)],
            material(1.0),
            std::slice::from_ref(&red),
            tangents,
        );
        let n = hit_at(&s, 0.2, 0.1).unwrap().shading.z;
        assert!(
            (n - expect([c, 128, c])).length() < 1e-3,
            "{n} (TANGENT: {tangents})"
        );
        let s = quads(
            &[(0.0, 0)],
            material(1.0),
            std::slice::from_ref(&green),
            tangents,
        );
        let n = hit_at(&s, 0.2, 0.1).unwrap().shading.z;
        assert!(
            (n - expect([128, c, c])).length() < 1e-3,
            "{n} (TANGENT: {tangents})"
        );
    }
    let s = quads(&[(0.0, 0)], material(0.0), &[red], false);
    assert!((hit_at(&s, 0.2, 0.1).unwrap().shading.z - Vec3::Z).length() < 1e-3);
    assert!(
        s.ignored.iter().any(|i| i.contains("occlusion texture")),
        "{:?}",
        s.ignored
    );
}
