//! Broken scene files get an error that names the file and the problem, never a panic.

use bidirlab::scene::{builtin, load, load_with, LoadLimits, LoadOptions};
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
    let bytes = serde_json::to_vec(v).unwrap();
    std::fs::write(&p, &bytes).unwrap();
    // These files seed the fuzzers (fuzz/seeds/gltf_bytes was written this way).
    if let Some(dir) = std::env::var_os("BIDIRLAB_SEED_DIR") {
        std::fs::write(Path::new(&dir).join(name), &bytes).unwrap();
    }
    p
}

/// Loads `path`, expecting an error mentioning the file and every one of `words`.
fn expect_error(path: &Path, words: &[&str]) -> String {
    expect_error_with(path, &LoadOptions::default(), words)
}

/// [`expect_error`] with load `options`.
fn expect_error_with(path: &Path, options: &LoadOptions, words: &[&str]) -> String {
    let e = match load_with(path, options) {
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

/// Found by fuzzing (gltf_bytes): a GLB header stating a length under its own 12 bytes made
/// the gltf crate subtract past zero.
#[test]
fn glb_length_under_its_header() {
    let p = scratch("short-length.glb");
    let mut glb = b"glTF".to_vec();
    glb.extend(2u32.to_le_bytes());
    glb.extend(0u32.to_le_bytes());
    glb.extend([0; 9]);
    std::fs::write(&p, &glb).unwrap();
    expect_error(&p, &["glb", "length of 0 bytes"]);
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
    expect_error(
        &p,
        &[
            "accessor",
            "10000000000 elements",
            "16777216",
            "--max-accessor-count",
        ],
    );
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
        ..Default::default()
    };
    let high = bidirlab::scene::load_with(&p, &options).unwrap();
    assert_eq!(high.camera.position.y, 0.5);
    let missing = bidirlab::scene::LoadOptions {
        camera: Some("low".into()),
        ..Default::default()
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

/// Load options with `limits` changed from the defaults by `f`.
fn limited(f: impl FnOnce(&mut LoadLimits)) -> LoadOptions {
    let mut limits = LoadLimits::default();
    f(&mut limits);
    LoadOptions {
        camera: None,
        limits,
    }
}

/// CRC-32 (ISO 3309, as PNG chunks use it), bit by bit: the tests craft PNG headers.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// A PNG (8-bit RGBA) whose IHDR claims `width` × `height` and whose IDAT is `idat` as given:
/// with a real image's IDAT it is that image, with a few bytes a decompression bomb's header.
fn png(width: u32, height: u32, idat: &[u8]) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        out.extend((data.len() as u32).to_be_bytes());
        let body = [kind, data].concat();
        out.extend(&body);
        out.extend(crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend(width.to_be_bytes());
    ihdr.extend(height.to_be_bytes());
    ihdr.extend([8, 6, 0, 0, 0]); // 8 bits, RGBA, deflate, adaptive filters, no interlace
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", idat);
    chunk(b"IEND", &[]);
    out
}

/// An uncompressed zlib stream (stored deflate blocks) of `data`: a valid IDAT without a
/// compressor.
fn zlib_stored(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = data.chunks(65535).collect();
    for (i, block) in blocks.iter().enumerate() {
        out.push((i + 1 == blocks.len()) as u8);
        let len = block.len() as u16;
        out.extend(len.to_le_bytes());
        out.extend((!len).to_le_bytes());
        out.extend(*block);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &x in data {
        a = (a + x as u32) % 65521;
        b = (b + a) % 65521;
    }
    out.extend(((b << 16) | a).to_be_bytes());
    out
}

/// A real `side` × `side` RGBA PNG of mid grey.
fn grey_png(side: u32) -> Vec<u8> {
    let row: Vec<u8> = std::iter::once(0) // filter type None
        .chain(std::iter::repeat_n(128, side as usize * 4))
        .collect();
    png(side, side, &zlib_stored(&row.repeat(side as usize)))
}

/// The Cornell box with each of `images` (encoded bytes) as a data-URI image, and material 0's
/// base colour reading texture `t` for each `t` of `textures`, whose sources are image
/// indices: `textures[t]` is texture t's image.
fn with_textures(images: &[Vec<u8>], textures: &[usize]) -> Value {
    use base64_for_tests::encode;
    let mut v = cornell_json();
    v["images"] = images
        .iter()
        .map(|b| json!({ "uri": format!("data:image/png;base64,{}", encode(b)) }))
        .collect();
    v["textures"] = textures.iter().map(|&i| json!({ "source": i })).collect();
    // One material per texture, so each texture is decoded: the walls take them in turn.
    for (t, _) in textures.iter().enumerate() {
        v["materials"][t]["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": t });
    }
    v
}

/// Base64 (RFC 4648) for the data URIs above, so the tests need no dependency of their own.
mod base64_for_tests {
    pub fn encode(bytes: &[u8]) -> String {
        const ABC: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut out = String::new();
        for c in bytes.chunks(3) {
            let n = (c[0] as u32) << 16
                | (*c.get(1).unwrap_or(&0) as u32) << 8
                | *c.get(2).unwrap_or(&0) as u32;
            for i in 0..4 {
                if i <= c.len() {
                    out.push(ABC[(n >> (18 - 6 * i) & 63) as usize] as char);
                } else {
                    out.push('=');
                }
            }
        }
        out
    }
}

/// A textured scene within the limits loads, and its texture has the image's size: the
/// crafted PNGs below are real PNGs, so what fails on them is the limit.
#[test]
fn a_crafted_png_texture_loads() {
    let p = write_json("grey-texture.gltf", &with_textures(&[grey_png(4)], &[0]));
    let s = load(&p).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.textures[0].width, s.textures[0].height), (4, 4));
    // sRGB 128 is linear 0.216.
    assert!((s.textures[0].texels[0].x - 0.2158).abs() < 1e-3);
}

/// A decompression bomb: a 100-byte PNG whose header claims 65535 × 65535 pixels (16 GiB as
/// RGBA) is refused from its header, before the decoder allocates anything.
#[test]
fn png_bomb_is_refused_from_its_header() {
    let bomb = png(65535, 65535, &zlib_stored(&[0; 16]));
    let p = write_json("png-bomb.gltf", &with_textures(&[bomb], &[0]));
    expect_error(
        &p,
        &[
            "image 0",
            "65535 × 65535",
            "16384 × 16384",
            "--max-image-size",
        ],
    );
}

/// The texel budget counts every texture decoded: one 64 × 64 image used by three textures
/// is three textures' worth, so a small file cannot multiply one image without bound.
#[test]
fn texel_budget_counts_each_texture() {
    let p = write_json(
        "three-textures.gltf",
        &with_textures(&[grey_png(64)], &[0, 0, 0]),
    );
    let two = limited(|l| l.max_image_pixels = 2 * 64 * 64);
    expect_error_with(
        &p,
        &two,
        &[
            "image 0 (texture 2)",
            "64 × 64",
            "8192",
            "--max-image-pixels",
        ],
    );
    let three = limited(|l| l.max_image_pixels = 3 * 64 * 64);
    assert_eq!(load_with(&p, &three).unwrap().textures.len(), 3);
}

/// A texture whose image fails to decode is an error naming the image, never a black or
/// missing texture: a PNG header with a corrupt body, and bytes of no image format.
#[test]
fn undecodable_texture_is_an_error() {
    let corrupt = png(4, 4, b"not a zlib stream");
    let p = write_json("corrupt-texture.gltf", &with_textures(&[corrupt], &[0]));
    expect_error(&p, &["image 0", "cannot be decoded"]);
    let p = write_json(
        "not-an-image.gltf",
        &with_textures(&[b"GIF89a, or nothing".to_vec()], &[0]),
    );
    expect_error(&p, &["image 0", "not a PNG, JPEG or EXR"]);
}

/// A buffer whose byteLength claims a petabyte is refused before anything is read.
#[test]
fn huge_buffer_byte_length() {
    let mut v = cornell_json();
    v["buffers"][0]["byteLength"] = json!(1u64 << 50);
    let p = write_json("petabyte.gltf", &v);
    expect_error(
        &p,
        &[
            "buffer 0 (byteLength)",
            "1125899906842624",
            "--max-buffer-bytes",
        ],
    );
}

/// The node count, the hierarchy's depth and the triangle count each have their limit; the
/// Cornell box has 9 nodes, 36 triangles and depth 0, so it passes exactly at those values.
#[test]
fn node_and_triangle_limits() {
    let p = Path::new("assets/cornell-box.gltf");
    expect_error_with(
        p,
        &limited(|l| l.max_nodes = 8),
        &["9 nodes", "--max-nodes"],
    );
    expect_error_with(
        p,
        &limited(|l| l.max_triangles = 35),
        &["36", "over the limit of 35", "--max-triangles"],
    );
    let exact = limited(|l| {
        l.max_nodes = 9;
        l.max_triangles = 36;
        l.max_node_depth = 0;
    });
    assert_eq!(load_with(p, &exact).unwrap().triangles.len(), 36);
    // A chain of 2000 nodes, each the child of the one before: over the default depth.
    let mut v = cornell_json();
    let first = v["nodes"].as_array().unwrap().len();
    for i in 0..2000 {
        v["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "children": [first + i + 1] }));
    }
    v["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!({ "mesh": 0 }));
    v["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(first));
    let p = write_json("deep.gltf", &v);
    expect_error(
        &p,
        &[
            "1025 levels deep",
            "over the limit of 1024",
            "--max-node-depth",
        ],
    );
}

/// One mesh instanced by many nodes multiplies its triangles: the count is checked per
/// instance, before the instance's triangles are made.
#[test]
fn instanced_triangles_count_per_instance() {
    let mut v = cornell_json();
    let first = v["nodes"].as_array().unwrap().len();
    for i in 0..1000 {
        v["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "mesh": 0 }));
        v["scenes"][0]["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!(first + i));
    }
    let p = write_json("instanced.gltf", &v);
    let options = limited(|l| l.max_triangles = 500);
    let e = expect_error_with(&p, &options, &["over the limit of 500", "--max-triangles"]);
    assert!(e.contains("mesh 0"), "{e}");
}

/// The command line's limit flags reach the loader: the Cornell box fails `info` under
/// `--max-triangles 35` with the flag named, and loads under 36.
#[test]
fn limit_flags_override_the_defaults() {
    let info = |max: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_bidirlab"))
            .args(["info", "assets/cornell-box.gltf", "--max-triangles", max])
            .output()
            .unwrap()
    };
    let refused = info("35");
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success());
    assert!(
        stderr.contains("cornell-box.gltf") && stderr.contains("--max-triangles"),
        "{stderr}"
    );
    let ok = info("36");
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
}

/// Found by fuzzing (gltf_bytes): a POSITION accessor index past the end made the gltf
/// crate's validation panic (it reads the accessor before checking the index).
#[test]
fn position_accessor_out_of_range() {
    let mut v = cornell_json();
    v["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(999);
    let p = write_json("position-999.gltf", &v);
    expect_error(
        &p,
        &[
            "mesh 0 primitive 0",
            "POSITION",
            "accessor 999",
            "does not exist",
        ],
    );
}

/// Found by fuzzing (gltf_json): indices of floats reached an `unreachable!()` in the gltf
/// crate's reader; each accessor the loader reads must have the types glTF allows.
#[test]
fn accessor_types_outside_the_spec() {
    let mut v = cornell_json();
    let idx = v["meshes"][0]["primitives"][0]["indices"].as_u64().unwrap() as usize;
    v["accessors"][idx]["componentType"] = json!(5126); // FLOAT
    let p = write_json("float-indices.gltf", &v);
    expect_error(&p, &["(indices)", "Scalar of F32", "unsigned"]);
    let mut v = cornell_json();
    let pos = v["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
        .as_u64()
        .unwrap() as usize;
    v["accessors"][pos]["componentType"] = json!(5121); // UNSIGNED_BYTE
    let p = write_json("byte-positions.gltf", &v);
    expect_error(&p, &["(Positions)", "Vec3 of U8", "VEC3 of floats"]);
}

/// A file's name, the edit of the Cornell box it holds, and the words its error must contain.
type Edit = (&'static str, fn(&mut Value), &'static [&'static str]);

/// Found by fuzzing (gltf_json): members the gltf crate unwraps without checking. An image
/// with neither uri nor bufferView, one in a bufferView without a mimeType, and a camera
/// whose type names a member it lacks each panicked inside the crate.
#[test]
fn members_the_gltf_crate_assumes() {
    let edits: [Edit; 3] = [
        (
            "image-without-source.gltf",
            |v| v["images"] = json!([{ "name": "nothing" }]),
            &["image 0", "neither a uri nor a bufferView"],
        ),
        (
            "image-without-mime.gltf",
            |v| v["images"] = json!([{ "bufferView": 0 }]),
            &["image 0", "without a mimeType"],
        ),
        (
            "camera-without-perspective.gltf",
            |v| {
                let cam = v["cameras"][0].as_object_mut().unwrap();
                cam.remove("perspective");
                cam.insert(
                    "orthographic".into(),
                    json!({ "xmag": 1, "ymag": 1, "zfar": 10, "znear": 0.1 }),
                );
            },
            &["camera 0", "type perspective", "no 'perspective'"],
        ),
    ];
    for (name, edit, words) in edits {
        let mut v = cornell_json();
        edit(&mut v);
        expect_error(&write_json(name, &v), words);
    }
}

/// A sparse accessor without a buffer view is zeros that no buffer bounds: 3000 zero vertices
/// (1000 zero-area triangles) in place of the floor's are counted and dropped, not kept: a
/// 10 KB file of 2^24 such vertices used to keep 5.6 M triangles (879 MB).
#[test]
fn degenerate_geometry_is_not_kept() {
    let mut v = cornell_json();
    let acc = v["accessors"].as_array().unwrap().len();
    v["accessors"].as_array_mut().unwrap().push(json!({
        "componentType": 5126, "count": 3000, "type": "VEC3",
        "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0],
        "sparse": { "count": 1, "indices": { "bufferView": 0, "componentType": 5125 }, "values": { "bufferView": 0 } }
    }));
    let prim = &mut v["meshes"][0]["primitives"][0];
    prim["attributes"] = json!({ "POSITION": acc });
    prim.as_object_mut().unwrap().remove("indices");
    let s = load(&write_json("zeros.gltf", &v)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.triangles.len(), 34, "the Cornell box less its floor");
    assert!(
        s.notes.iter().any(|n| n.contains("1000 degenerate")),
        "{:?}",
        s.notes
    );
}

/// A mesh instanced 4 000 times at one place (found by fuzzing: obvhs's build is quadratic in
/// coincident triangles, and the 150 KB file took 3.3 s to open) loads with every instance's
/// triangles in the scene and each exact copy in the BVH once.
#[test]
fn coincident_instances_are_built_once() {
    let mut v = cornell_json();
    let nodes = v["nodes"].as_array().unwrap().len();
    let mesh = v["nodes"][0]["mesh"].clone();
    for i in 0..4000 {
        v["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "mesh": mesh, "name": format!("copy {i}") }));
    }
    v["scenes"][0]["nodes"] = json!((0..nodes + 4000).collect::<Vec<_>>());
    let s = load(&write_json("coincident.gltf", &v)).unwrap_or_else(|e| panic!("{e}"));
    let one = load(&write_json("once.gltf", &cornell_json())).unwrap();
    let copies = s.triangles.len() - one.triangles.len();
    assert_eq!(copies % 4000, 0, "{copies} extra triangles");
    assert!(copies > 0);
    assert_eq!(s.accel.triangle_count(), one.accel.triangle_count());
}
