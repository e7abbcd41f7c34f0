//! Broken scene files get an error that names the file and the problem, never a panic.

use bidirlab::scene::{builtin, load};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn cornell_json() -> Value {
    serde_json::from_slice(&std::fs::read("assets/cornell-box.gltf").unwrap()).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bidirlab-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn write_json(name: &str, v: &Value) -> PathBuf {
    let p = scratch(name);
    std::fs::write(&p, serde_json::to_vec(v).unwrap()).unwrap();
    p
}

/// Loads `path`, expecting an error mentioning the file and every one of `words`.
fn expect_error(path: &Path, words: &[&str]) -> String {
    let e = match load(path) {
        Ok(_) => panic!("{} loaded without error", path.display()),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains(&path.display().to_string()),
        "error does not name the file: {e}"
    );
    for w in words {
        assert!(
            e.to_lowercase().contains(&w.to_lowercase()),
            "error lacks '{w}': {e}"
        );
    }
    println!("{e}");
    e
}

#[test]
fn the_reference_scenes_load() {
    for name in builtin::names() {
        let s = builtin::open(name).unwrap();
        assert!(!s.triangles.is_empty() && !s.lights.is_empty() && s.ignored.is_empty());
        assert_eq!(s.resolution, Some((256, 256)));
    }
    // The same file from disk, through the path loader.
    let s = load(Path::new("assets/cornell-box.gltf")).unwrap();
    assert_eq!(s.triangles.len(), 36);
}

#[test]
fn missing_file() {
    let p = scratch("does-not-exist.gltf");
    expect_error(&p, &["cannot read"]);
    let e = match builtin::open(p.to_str().unwrap()) {
        Ok(_) => panic!("opened a missing file"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("not a built-in scene") && e.contains("cornell-box"),
        "{e}"
    );
}

#[test]
fn malformed_json() {
    let p = scratch("broken.gltf");
    std::fs::write(
        &p,
        b"{ \"asset\": { \"version\": \"2.0\" }, \"meshes\": [ { oops",
    )
    .unwrap();
    expect_error(&p, &["json"]);
}

#[test]
fn truncated_file() {
    let bytes = std::fs::read("assets/cornell-box.gltf").unwrap();
    let p = scratch("truncated.gltf");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    expect_error(&p, &["truncated or malformed"]);
}

#[test]
fn truncated_glb() {
    let p = scratch("truncated.glb");
    // A GLB header claiming 1000 bytes, followed by nothing.
    let mut glb = b"glTF".to_vec();
    glb.extend(2u32.to_le_bytes());
    glb.extend(1000u32.to_le_bytes());
    std::fs::write(&p, &glb).unwrap();
    expect_error(&p, &["glb"]);
}

#[test]
fn missing_external_buffer() {
    let mut v = cornell_json();
    v["buffers"][0]["uri"] = json!("geometry.bin");
    let p = write_json("missing-buffer.gltf", &v);
    expect_error(&p, &["buffer 0", "geometry.bin", "does not exist"]);
}

#[test]
fn buffer_shorter_than_declared() {
    let mut v = cornell_json();
    let len = v["buffers"][0]["byteLength"].as_u64().unwrap();
    v["buffers"][0]["byteLength"] = json!(len * 2);
    let p = write_json("short-buffer.gltf", &v);
    expect_error(&p, &["buffer"]);
}

#[test]
fn missing_image() {
    let mut v = cornell_json();
    v["images"] = json!([{ "uri": "wood.png" }]);
    v["textures"] = json!([{ "source": 0 }]);
    v["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
    let p = write_json("missing-image.gltf", &v);
    expect_error(&p, &["image 0", "wood.png", "does not exist"]);
}

#[test]
fn non_triangle_primitives() {
    let mut v = cornell_json();
    v["meshes"][0]["primitives"][0]["mode"] = json!(1); // LINES
    let p = write_json("lines.gltf", &v);
    expect_error(&p, &["mesh 0", "not supported", "triangles"]);
}

#[test]
fn index_out_of_range() {
    // A primitive whose indices accessor reads the positions' bytes: values far beyond the count.
    let mut v = cornell_json();
    let pos = v["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
        .as_u64()
        .unwrap();
    let pos_view = v["accessors"][pos as usize]["bufferView"].clone();
    let idx = v["meshes"][0]["primitives"][0]["indices"].as_u64().unwrap() as usize;
    v["accessors"][idx]["bufferView"] = pos_view;
    v["accessors"][idx]["componentType"] = json!(5125); // UNSIGNED_INT
    v["accessors"][idx]["count"] = json!(3);
    v["accessors"][idx].as_object_mut().unwrap().remove("max");
    v["accessors"][idx].as_object_mut().unwrap().remove("min");
    let p = write_json("bad-index.gltf", &v);
    expect_error(&p, &["out of range"]);
}

#[test]
fn unsupported_required_extension() {
    let mut v = cornell_json();
    v["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    v["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
    let p = write_json("draco.gltf", &v);
    expect_error(&p, &["KHR_draco_mesh_compression"]);
}

#[test]
fn bad_resolution_extra() {
    let mut v = cornell_json();
    v["extras"]["resolution"] = json!([256]);
    let p = write_json("resolution.gltf", &v);
    expect_error(&p, &["resolution"]);
}

#[test]
fn negative_emission_and_bad_camera() {
    let mut v = cornell_json();
    v["materials"][3]["emissiveFactor"] = json!([1.0, -1.0, 0.0]);
    let p = write_json("negative.gltf", &v);
    expect_error(&p, &["emission"]);
    let mut v = cornell_json();
    v["cameras"][0]["perspective"]["yfov"] = json!(4.0);
    let p = write_json("camera.gltf", &v);
    expect_error(&p, &["yfov"]);
}

/// What a scene uses but the renderer does not model is named, not silently dropped; how it
/// reads what it models in its own way (BLEND as stochastic coverage) is said in the notes.
#[test]
fn ignored_features_are_listed() {
    let mut v = cornell_json();
    v["extensionsUsed"] = json!(["KHR_materials_emissive_strength", "KHR_materials_clearcoat"]);
    v["materials"][0]["alphaMode"] = json!("BLEND");
    let p = write_json("ignored.gltf", &v);
    let s = load(&p).unwrap();
    let all = s.ignored.join("\n");
    assert!(all.contains("KHR_materials_clearcoat"), "{all}");
    let notes = s.notes.join("\n");
    assert!(
        notes.contains("alpha mode BLEND") && notes.contains("stochastic coverage"),
        "{notes}"
    );
    assert!(s.alpha_tested);
}

/// A scene without a camera is framed from +Z, and says so.
#[test]
fn scene_without_camera_is_framed() {
    let mut v = cornell_json();
    v.as_object_mut().unwrap().remove("cameras");
    v["nodes"][8].as_object_mut().unwrap().remove("camera");
    let p = write_json("no-camera.gltf", &v);
    let s = load(&p).unwrap();
    assert!(
        s.notes.iter().any(|n| n.contains("no camera")),
        "{:?}",
        s.notes
    );
    assert!(s.camera.position.z > 1.0 && s.camera.forward.z < -0.99);
}

#[test]
fn shared_or_cyclic_nodes() {
    // A node listed twice as a child: in a tree-walk it would be instanced 2^depth times.
    let mut v = cornell_json();
    let n = v["nodes"].as_array().unwrap().len();
    v["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!({ "name": "twice", "children": [0, 0] }));
    v["scenes"][0]["nodes"] = json!([n]);
    let p = write_json("shared-node.gltf", &v);
    expect_error(&p, &["node 0", "reached twice"]);
    // A cycle: 0 → 1 → 0.
    let mut v = cornell_json();
    v["nodes"][0]["children"] = json!([1]);
    v["nodes"][1]["children"] = json!([0]);
    v["scenes"][0]["nodes"] = json!([0]);
    let p = write_json("cycle.gltf", &v);
    let e = match load(&p) {
        Ok(_) => panic!("a cyclic hierarchy loaded"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("cycle") || e.contains("reached twice") || e.contains("invalid"),
        "{e}"
    );
}

#[test]
fn absurd_accessor_counts() {
    // A sparse accessor without a buffer view would be filled with `count` zeros: refuse
    // a count no real file has instead of allocating it.
    let mut v = cornell_json();
    let acc = v["accessors"].as_array().unwrap().len();
    v["accessors"].as_array_mut().unwrap().push(json!({
        "componentType": 5126, "count": 10_000_000_000u64, "type": "VEC3",
        "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0],
        "sparse": { "count": 1, "indices": { "bufferView": 0, "componentType": 5125 }, "values": { "bufferView": 0 } }
    }));
    v["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(acc);
    let p = write_json("huge.gltf", &v);
    expect_error(&p, &["accessor"]);
    let mut v = cornell_json();
    v["accessors"][0]["count"] = json!(0);
    let p = write_json("empty.gltf", &v);
    expect_error(&p, &["accessor"]);
    // More elements than the buffer view holds.
    let mut v = cornell_json();
    let count = v["accessors"][0]["count"].as_u64().unwrap();
    v["accessors"][0]["count"] = json!(count * 50);
    let p = write_json("overrun.gltf", &v);
    expect_error(&p, &["accessor"]);
}

/// `SCENES.md`: the first camera node's camera, "or the one named by the user".
#[test]
fn camera_by_name() {
    let mut v = cornell_json();
    let mut second = v["nodes"][8].clone();
    second["name"] = json!("high");
    second["translation"] = json!([0.0, 0.5, 3.9]);
    let n = v["nodes"].as_array().unwrap().len();
    v["nodes"].as_array_mut().unwrap().push(second);
    v["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(n));
    let p = write_json("two-cameras.gltf", &v);
    let first = load(&p).unwrap();
    assert_eq!(first.camera.position.y, 0.0);
    assert!(first.ignored.iter().any(|i| i.contains("camera node")));
    let options = bidirlab::scene::LoadOptions {
        camera: Some("high".into()),
    };
    let high = bidirlab::scene::load_with(&p, &options).unwrap();
    assert_eq!(high.camera.position.y, 0.5);
    let missing = bidirlab::scene::LoadOptions {
        camera: Some("low".into()),
    };
    let e = match bidirlab::scene::load_with(&p, &missing) {
        Ok(_) => panic!("a missing camera name was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("'low'") && e.contains("high") && e.contains("two-cameras.gltf"),
        "{e}"
    );
}
