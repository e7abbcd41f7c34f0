//! The glTF loader against hand-made files with known answers: external buffers and images,
//! node hierarchies, sRGB textures and KHR_lights_punctual lights whose direct lighting has a
//! closed form.

mod common;
use bidirlab::scene::load;
use common::*;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::Arc;

/// The rotation (a quaternion, x y z w) that turns a node's −Z onto −Y: straight down.
const LOOK_DOWN: [f32; 4] = [
    -std::f32::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
    std::f32::consts::FRAC_1_SQRT_2,
];

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("bidirlab-loader-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 2×2 m floor quad in the xz-plane (normal +y) with uvs, in an external `floor.bin`, lit by
/// `lights`, seen from `height` above its centre looking down. The floor's node sits under a
/// parent that scales by 2 and moves it down by 1, so the floor in the world is 4×4 m at y = −1.
fn floor_scene(
    name: &str,
    lights: Value,
    light_nodes: Value,
    material: Value,
    extra: Value,
) -> PathBuf {
    let d = dir();
    let positions: [[f32; 3]; 4] = [
        [-1.0, 0.0, -1.0],
        [1.0, 0.0, -1.0],
        [1.0, 0.0, 1.0],
        [-1.0, 0.0, 1.0],
    ];
    let uvs: [[f32; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    // Counter-clockwise seen from +y.
    let indices: [u16; 6] = [0, 2, 1, 0, 3, 2];
    let mut bin = Vec::new();
    positions
        .iter()
        .flatten()
        .for_each(|f| bin.extend(f.to_le_bytes()));
    uvs.iter()
        .flatten()
        .for_each(|f| bin.extend(f.to_le_bytes()));
    indices.iter().for_each(|i| bin.extend(i.to_le_bytes()));
    std::fs::write(d.join(format!("{name}.bin")), &bin).unwrap();
    let mut nodes = vec![
        json!({ "name": "ground", "scale": [2.0, 2.0, 2.0], "translation": [0.0, -1.0, 0.0], "children": [1] }),
        json!({ "name": "floor", "mesh": 0 }),
        // Camera 2 m above the floor (y = 1), looking down −y.
        json!({ "name": "camera", "camera": 0, "translation": [0.0, 1.0, 0.0],
                "rotation": LOOK_DOWN }),
    ];
    let mut roots = vec![0, 2];
    for n in light_nodes.as_array().unwrap() {
        roots.push(nodes.len());
        nodes.push(n.clone());
    }
    let mut v = json!({
        "asset": { "version": "2.0" },
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": { "KHR_lights_punctual": { "lights": lights } },
        "scene": 0,
        "scenes": [{ "nodes": roots }],
        "nodes": nodes,
        "cameras": [{ "type": "perspective", "perspective": { "yfov": 0.05, "znear": 0.01 } }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0, "TEXCOORD_0": 1 }, "indices": 2, "material": 0 }] }],
        "materials": [material],
        "buffers": [{ "uri": format!("{name}.bin"), "byteLength": bin.len() }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 48 },
            { "buffer": 0, "byteOffset": 48, "byteLength": 32 },
            { "buffer": 0, "byteOffset": 80, "byteLength": 12 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1.0, 0.0, -1.0], "max": [1.0, 0.0, 1.0] },
            { "bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2" },
            { "bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR" }
        ]
    });
    for (k, val) in extra.as_object().unwrap() {
        v[k] = val.clone();
    }
    let p = d.join(format!("{name}.gltf"));
    std::fs::write(&p, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
    p
}

fn lambert(albedo: f32) -> Value {
    json!({ "pbrMetallicRoughness": { "baseColorFactor": [albedo, albedo, albedo, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0 } })
}

/// Mean of the centre 4×4 pixels of a 16×16 direct-lighting render (max depth 2).
fn centre_value(path: &std::path::Path, integrator: &str) -> f32 {
    let scene = Arc::new(load(path).unwrap());
    let (film, stats) = render(
        &scene,
        settings(integrator, 16, 16, 16, &[("max_depth", "2")]),
    );
    assert_eq!(stats.dropped, 0);
    let img = film.snapshot(0);
    let mut s = 0.0;
    for y in 6..10 {
        for x in 6..10 {
            s += img.get(x, y).x;
        }
    }
    s / 16.0
}

#[test]
fn hierarchy_transforms_and_camera() {
    let p = floor_scene("plain", json!([]), json!([]), lambert(0.5), json!({}));
    let s = load(&p).unwrap();
    assert_eq!(s.triangles.len(), 2);
    assert!((s.bounds_min - glam::Vec3::new(-2.0, -1.0, -2.0)).length() < 1e-5);
    assert!((s.bounds_max - glam::Vec3::new(2.0, -1.0, 2.0)).length() < 1e-5);
    assert!((s.camera.forward - -glam::Vec3::Y).length() < 1e-5);
    // Counter-clockwise from +y: the geometric normal faces up, towards the camera.
    assert!(s.triangles[0].cross().normalize().y > 0.99);
}

#[test]
fn point_light_irradiance() {
    // 2 m above the floor's centre, intensity 3 W/sr: E = I/d² = 0.75, L = ρE/π.
    let p = floor_scene(
        "point",
        json!([{ "type": "point", "color": [1.0, 1.0, 1.0], "intensity": 3.0 }]),
        json!([{ "translation": [0.0, 1.0, 0.0], "extensions": { "KHR_lights_punctual": { "light": 0 } } }]),
        lambert(0.5),
        json!({}),
    );
    let expected = 0.5 * 0.75 / std::f32::consts::PI;
    for integrator in ["nee", "mis"] {
        let v = centre_value(&p, integrator);
        assert!(
            (v - expected).abs() < 2e-3 * expected,
            "{integrator}: {v} vs {expected}"
        );
    }
    assert_eq!(
        centre_value(&p, "naive"),
        0.0,
        "naive cannot see a delta light"
    );
}

#[test]
fn spot_light_cone() {
    // Pointing down (−z of the node rotated onto −y); inner 0.2, outer 0.4 rad.
    let p = floor_scene(
        "spot",
        json!([{ "type": "spot", "color": [1.0, 1.0, 1.0], "intensity": 3.0, "spot": { "innerConeAngle": 0.2, "outerConeAngle": 0.4 } }]),
        json!([{ "translation": [0.0, 1.0, 0.0], "rotation": LOOK_DOWN, "extensions": { "KHR_lights_punctual": { "light": 0 } } }]),
        lambert(0.5),
        json!({}),
    );
    let expected = 0.5 * 0.75 / std::f32::consts::PI;
    let v = centre_value(&p, "mis");
    assert!((v - expected).abs() < 2e-3 * expected, "{v} vs {expected}");
    // Off-axis: the camera cone is tiny, so probe with the loaded light directly.
    let s = load(&p).unwrap();
    if let bidirlab::light::Light::Spot {
        cos_inner,
        cos_outer,
        frame,
        ..
    } = s.lights[0]
    {
        assert!((frame.z - -glam::Vec3::Y).length() < 1e-5);
        let f = bidirlab::light::spot_falloff(0.3f32.cos(), cos_inner, cos_outer);
        let lin = (0.3f32.cos() - 0.4f32.cos()) / (0.2f32.cos() - 0.4f32.cos());
        assert!((f - lin * lin).abs() < 1e-5);
        assert_eq!(
            bidirlab::light::spot_falloff(0.5f32.cos(), cos_inner, cos_outer),
            0.0
        );
    } else {
        panic!("not a spot light");
    }
}

#[test]
fn directional_light_irradiance() {
    let p = floor_scene(
        "sun",
        json!([{ "type": "directional", "color": [1.0, 1.0, 1.0], "intensity": 3.0 }]),
        json!([{ "rotation": LOOK_DOWN, "extensions": { "KHR_lights_punctual": { "light": 0 } } }]),
        lambert(0.5),
        json!({}),
    );
    let expected = 0.5 * 3.0 / std::f32::consts::PI;
    let v = centre_value(&p, "nee");
    assert!((v - expected).abs() < 1e-3 * expected, "{v} vs {expected}");
}

#[test]
fn srgb_base_color_texture_from_an_external_png() {
    let d = dir();
    // 2×2 texture: sRGB 188 (linear 0.5) everywhere but one texel.
    let mut img = image::RgbImage::from_pixel(2, 2, image::Rgb([188, 188, 188]));
    img.put_pixel(1, 1, image::Rgb([255, 0, 0]));
    img.save(d.join("checker.png")).unwrap();
    let material = json!({ "pbrMetallicRoughness": { "baseColorTexture": { "index": 0, "texCoord": 0 },
                           "metallicFactor": 0.0, "roughnessFactor": 1.0 } });
    let p = floor_scene(
        "textured",
        json!([]),
        json!([]),
        material,
        json!({ "images": [{ "uri": "checker.png" }], "textures": [{ "source": 0, "sampler": 0 }],
                "samplers": [{ "wrapS": 33071, "wrapT": 33648 }] }),
    );
    let s = load(&p).unwrap();
    assert_eq!(s.textures.len(), 1);
    let t = &s.textures[0];
    assert_eq!(t.wrap_s, bidirlab::scene::WrapMode::ClampToEdge);
    assert_eq!(t.wrap_t, bidirlab::scene::WrapMode::MirroredRepeat);
    assert!(
        (t.texels[0].x - 0.5029).abs() < 1e-3,
        "sRGB 188 decodes to 0.503: {}",
        t.texels[0].x
    );
    assert_eq!(t.texels[3], glam::Vec3::new(1.0, 0.0, 0.0));
    let bsdf = s.materials[0].bsdf(glam::Vec2::new(0.25, 0.25), &s.textures);
    match bsdf.lobes[0] {
        bidirlab::bsdf::Lobe::Lambert { albedo } => assert!((albedo.x - 0.5029).abs() < 1e-3),
        other => panic!("{other:?}"),
    }
}

/// The Cornell box repacked as binary glTF (JSON chunk + BIN chunk) loads to the same scene.
#[test]
fn binary_gltf_loads() {
    let mut v: Value =
        serde_json::from_slice(&std::fs::read("assets/cornell-box.gltf").unwrap()).unwrap();
    let uri = v["buffers"][0]["uri"].as_str().unwrap().to_string();
    let b64 = uri.split(',').nth(1).unwrap();
    let bin = decode_base64(b64);
    v["buffers"][0].as_object_mut().unwrap().remove("uri");
    let mut json_bytes = serde_json::to_vec(&v).unwrap();
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    let mut bin_bytes = bin.clone();
    while !bin_bytes.len().is_multiple_of(4) {
        bin_bytes.push(0);
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin_bytes.len();
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend((total as u32).to_le_bytes());
    glb.extend((json_bytes.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&json_bytes);
    glb.extend((bin_bytes.len() as u32).to_le_bytes());
    glb.extend(b"BIN\0");
    glb.extend(&bin_bytes);
    let p = dir().join("cornell.glb");
    std::fs::write(&p, &glb).unwrap();
    let a = load(&p).unwrap();
    let b = load(std::path::Path::new("assets/cornell-box.gltf")).unwrap();
    assert_eq!(a.triangles.len(), b.triangles.len());
    assert_eq!(a.triangles[7].p, b.triangles[7].p);
    assert_eq!(a.lights.len(), 2);
}

fn decode_base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=').collect();
    let mut out = Vec::new();
    for chunk in bytes.chunks(4) {
        let n = chunk
            .iter()
            .fold(0u32, |acc, &c| (acc << 6) | val(c) as u32)
            << (6 * (4 - chunk.len()));
        let got = chunk.len() * 6 / 8;
        out.extend(&n.to_be_bytes()[1..1 + got]);
    }
    out
}

/// A mirroring transform (negative determinant) flips the winding: the loader swaps vertices so
/// the front face, and so the emitting side and the geometric normal, stay where the file put
/// them; and a TRIANGLE_STRIP gives the same triangles as the list.
#[test]
fn mirrored_nodes_and_strips_keep_the_front_face() {
    let p = floor_scene("mirrored", json!([]), json!([]), lambert(0.5), json!({}));
    let mut v: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    v["nodes"][0]["scale"] = json!([-2.0, 2.0, 2.0]);
    let mirrored = dir().join("mirrored2.gltf");
    std::fs::write(&mirrored, serde_json::to_vec(&v).unwrap()).unwrap();
    let s = load(&mirrored).unwrap();
    for t in &s.triangles {
        assert!(
            t.cross().normalize().y > 0.99,
            "the front face must still point up"
        );
    }
    // The same quad as a TRIANGLE_STRIP over vertices 0 1 3 2 (glTF: triangle k is
    // (v_k, v_k+1, v_k+2) for even k, (v_k, v_k+2, v_k+1) for odd k): both faces point up,
    // as the list's do.
    let mut v: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    let strip_indices: Vec<u8> = [0u16, 3, 1, 2]
        .iter()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    std::fs::write(dir().join("strip.bin"), &strip_indices).unwrap();
    v["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({ "uri": "strip.bin", "byteLength": 8 }));
    v["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({ "buffer": 1, "byteOffset": 0, "byteLength": 8 }));
    v["accessors"]
        .as_array_mut()
        .unwrap()
        .push(json!({ "bufferView": 3, "componentType": 5123, "count": 4, "type": "SCALAR" }));
    v["meshes"][0]["primitives"][0]["mode"] = json!(5);
    v["meshes"][0]["primitives"][0]["indices"] = json!(3);
    let strip = dir().join("strip.gltf");
    std::fs::write(&strip, serde_json::to_vec(&v).unwrap()).unwrap();
    let s = load(&strip).unwrap();
    assert_eq!(s.triangles.len(), 2);
    let area: f32 = s.triangles.iter().map(|t| t.area()).sum();
    assert!(
        (area - 16.0).abs() < 1e-3,
        "the strip covers the 4×4 m floor: {area}"
    );
    for t in &s.triangles {
        assert!(
            t.cross().normalize().y > 0.99,
            "strip triangle faces down: {:?}",
            t.p
        );
    }
}
