//! glTF 2.0 loading (`.gltf` with external or data-URI buffers, and `.glb`), following the
//! conventions of `SCENES.md`. Every failure becomes a [`SceneError`] naming the file; the
//! loader never panics on bad input (a panic inside the gltf crate is caught and reported too).

use super::{
    AlphaMode, LoadLimits, Material, PunctualLight, SceneBuilder, SceneError, Texture, TextureRef,
    Triangle, UvTransform, WrapMode,
};
use crate::camera::Camera;
use crate::scene::Scene;
use crate::Color;
use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use gltf::mesh::Mode;
use std::borrow::Cow;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Extensions whose meaning the renderer models.
const SUPPORTED_EXTENSIONS: [&str; 5] = [
    "KHR_materials_emissive_strength",
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_lights_punctual",
    "KHR_texture_transform",
];

/// Choices a user can make about how a file is read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadOptions {
    /// The camera to use, by node or camera name (`SCENES.md`: the first camera node, "or the
    /// one named by the user").
    pub camera: Option<String>,
    /// What the file may make the loader allocate.
    pub limits: LoadLimits,
}

/// Loads a scene file from disk.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    load_with(path, &LoadOptions::default())
}

/// Loads a scene file from disk with `options`.
pub fn load_with(path: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
    let fail = |message: String| SceneError {
        file: path.to_path_buf(),
        message,
    };
    let size = std::fs::metadata(path)
        .map_err(|e| fail(format!("cannot read the file: {e}")))?
        .len();
    options.limits.check_bytes("the file", size).map_err(fail)?;
    let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read the file: {e}")))?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    guarded(path, || import(&name, &bytes, Some(&base), options))
}

/// Loads a self-contained scene (data-URI buffers or a `.glb`) from memory; `name` stands for
/// the file in error messages.
pub fn load_from_slice(name: &str, bytes: &[u8]) -> Result<Scene, SceneError> {
    load_from_slice_with(name, bytes, &LoadOptions::default())
}

/// [`load_from_slice`] with `options`.
pub fn load_from_slice_with(
    name: &str,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<Scene, SceneError> {
    guarded(Path::new(name), || import(name, bytes, None, options))
}

fn guarded(path: &Path, f: impl FnOnce() -> Result<Scene, String>) -> Result<Scene, SceneError> {
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    let message = match result {
        Ok(Ok(scene)) => return Ok(scene),
        Ok(Err(message)) => message,
        Err(panic) => {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            format!("malformed glTF (the reader failed: {what})")
        }
    };
    Err(SceneError {
        file: PathBuf::from(path),
        message,
    })
}

/// URI percent-decoding (RFC 3986 §2.1), as the gltf crate applies to file references.
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let (Some(h), Some(l)) = (hex(bytes[i + 1]), hex(bytes[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn describe(e: gltf::Error) -> String {
    match e {
        gltf::Error::Deserialize(e) => {
            format!("not valid glTF JSON (truncated or malformed?): {e}")
        }
        gltf::Error::Validation(errors) => {
            let list: Vec<String> = errors
                .iter()
                .take(5)
                .map(|(path, err)| format!("{}: {err}", path))
                .collect();
            format!("invalid glTF: {}", list.join("; "))
        }
        gltf::Error::Binary(e) => format!("not a valid binary glTF (.glb): {e:?}"),
        gltf::Error::BufferLength {
            buffer,
            expected,
            actual,
        } => format!("buffer {buffer} is truncated: {actual} bytes, {expected} expected"),
        other => other.to_string(),
    }
}

fn import(
    name: &str,
    bytes: &[u8],
    base: Option<&Path>,
    options: &LoadOptions,
) -> Result<Scene, String> {
    let limits = &options.limits;
    check_glb_header(bytes)?;
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(bytes).map_err(describe)?;
    let json = document.into_json();
    check_before_validation(&json)?;
    let document = gltf::Document::from_json(json).map_err(describe)?;
    // Name a missing external file before the gltf crate reports a bare I/O error.
    let external = |uri: &str, what: &str| -> Result<(), String> {
        if uri.starts_with("data:") {
            return Ok(());
        }
        if let Some((scheme, _)) = uri.split_once("://") {
            if scheme != "file" {
                return Err(format!(
                    "{what} refers to '{uri}': only files and data: URIs are supported"
                ));
            }
        }
        let Some(base) = base else {
            return Err(format!(
                "{what} refers to the external file '{uri}', which an embedded scene cannot have"
            ));
        };
        let file = external_path(base, uri);
        // The gltf crate reads a whole file without looking at its size.
        match std::fs::metadata(&file) {
            Ok(m) if m.is_file() => limits.check_bytes(&format!("{what} ('{uri}')"), m.len()),
            _ => Err(format!(
                "{what} refers to '{uri}', which does not exist ({})",
                file.display()
            )),
        }
    };
    for b in document.buffers() {
        limits.check_bytes(
            &format!("buffer {} (byteLength)", b.index()),
            b.length() as u64,
        )?;
        if let gltf::buffer::Source::Uri(uri) = b.source() {
            external(uri, &format!("buffer {}", b.index()))?;
        }
    }
    for img in document.images() {
        if let gltf::image::Source::Uri { uri, .. } = img.source() {
            external(uri, &format!("image {}", img.index()))?;
        }
    }
    let buffers = gltf::import_buffers(&document, base, blob).map_err(describe)?;
    // Each image's encoded bytes, its header read now (an unknown format or a size over the
    // limits fails here, before any pixel is allocated); it is decoded when a texture uses it.
    let mut images = Vec::new();
    for img in document.images() {
        let what = format!("image {}", img.index());
        let encoded = encoded_image(&img, base, &buffers).map_err(|e| format!("{what}: {e}"))?;
        crate::image_io::decode_header(&encoded, &what, limits)?;
        images.push(encoded);
    }
    let mut texels_used = 0u64;

    let mut b = SceneBuilder::new(name);
    let mut ignored = BTreeSet::new();
    for ext in document.extensions_used() {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            ignored.insert(format!("extension {ext}"));
        }
    }
    for ext in document.extensions_required() {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            return Err(format!("requires the unsupported extension {ext}"));
        }
    }
    if document.animations().len() > 0 {
        ignored.insert(format!("{} animation(s)", document.animations().len()));
    }
    if document.skins().len() > 0 {
        ignored.insert(format!("{} skin(s)", document.skins().len()));
    }
    b.resolution = top_level_resolution(&document)?;

    // Materials: glTF's default material takes the last slot.
    let mut textures: Vec<Texture> = Vec::new();
    let mut texture_cache = std::collections::HashMap::new();
    let mut texture_of = |t: gltf::texture::Texture, srgb: bool| -> Result<u32, String> {
        let key = (t.index(), srgb);
        if let Some(&i) = texture_cache.get(&key) {
            return Ok(i);
        }
        let image_index = t.source().index();
        let encoded = images
            .get(image_index)
            .ok_or_else(|| format!("texture {} points to a missing image", t.index()))?;
        let image = crate::image_io::decode_limited(
            encoded,
            &format!("image {image_index} (texture {})", t.index()),
            limits,
            texels_used,
        )?;
        texels_used += image.width() as u64 * image.height() as u64;
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::Repeat => WrapMode::Repeat,
            gltf::texture::WrappingMode::MirroredRepeat => WrapMode::MirroredRepeat,
            gltf::texture::WrappingMode::ClampToEdge => WrapMode::ClampToEdge,
        };
        let sampler = t.sampler();
        let tex = decode_image(
            &image,
            srgb,
            (wrap(sampler.wrap_s()), wrap(sampler.wrap_t())),
        );
        textures.push(tex);
        let i = (textures.len() - 1) as u32;
        texture_cache.insert(key, i);
        Ok(i)
    };
    let mut tex_coord_of_material = Vec::new();
    let mut notes = Vec::new();
    for m in document.materials() {
        let pbr = m.pbr_metallic_roughness();
        let bc = pbr.base_color_factor();
        let label = match m.name() {
            Some(n) => format!("material '{n}'"),
            None => format!("material {}", m.index().unwrap_or(0)),
        };
        let mut mat = Material {
            name: m
                .name()
                .map(str::to_string)
                .unwrap_or_else(|| label.clone()),
            base_color: Color::new(bc[0], bc[1], bc[2]),
            base_alpha: bc[3].clamp(0.0, 1.0),
            metallic: pbr.metallic_factor().clamp(0.0, 1.0),
            roughness: pbr.roughness_factor().clamp(0.0, 1.0),
            transmission: m
                .transmission()
                .map(|t| t.transmission_factor())
                .unwrap_or(0.0)
                .clamp(0.0, 1.0),
            ior: m.ior().unwrap_or(1.5),
            emission: Color::from(m.emissive_factor()) * m.emissive_strength().unwrap_or(1.0),
            ..Material::lambertian(Color::ONE)
        };
        if !(mat.ior > 0.0 && mat.ior.is_finite()) {
            return Err(format!("{label}: ior {} is not a positive number", mat.ior));
        }
        if !mat.emission.is_finite() || mat.emission.min_element() < 0.0 {
            return Err(format!(
                "{label}: emission {} is not a non-negative number",
                mat.emission
            ));
        }
        // The textures the renderer reads, each with its texCoord set (after any
        // KHR_texture_transform override) and uv transform. A triangle carries one set of
        // texture coordinates: the base colour's, else the first texture's.
        let mut tex_coord: Option<u32> = None;
        let mut read = |what: &str,
                        t: gltf::texture::Texture,
                        set: u32,
                        transform: Option<TextureTransform>,
                        srgb: bool|
         -> Result<Option<TextureRef>, String> {
            let (set, transform) = match transform {
                Some(tt) => (
                    tt.tex_coord.unwrap_or(set),
                    Some(uv_transform(&tt).map_err(|e| format!("{label}: {what}: {e}"))?),
                ),
                None => (set, None),
            };
            match tex_coord {
                Some(used) if used != set => {
                    ignored.insert(format!(
                        "{label}: {what} on texCoord set {set} (the material's textures are read with set {used})"
                    ));
                    return Ok(None);
                }
                _ => tex_coord = Some(set),
            }
            Ok(Some(TextureRef {
                texture: texture_of(t, srgb)?,
                transform,
            }))
        };
        if let Some(info) = pbr.base_color_texture() {
            let tt = info.texture_transform().map(|t| TextureTransform::of(&t));
            mat.base_color_texture = read(
                "base colour texture",
                info.texture(),
                info.tex_coord(),
                tt,
                true,
            )?;
        }
        if let Some(info) = pbr.metallic_roughness_texture() {
            let tt = info.texture_transform().map(|t| TextureTransform::of(&t));
            mat.metallic_roughness_texture = read(
                "metallic-roughness texture",
                info.texture(),
                info.tex_coord(),
                tt,
                false,
            )?;
        }
        if let Some(n) = m.normal_texture() {
            // The gltf crate parses the extension only on textureInfo, not on the normal
            // texture's own info structure: read it from the JSON.
            let tt = n
                .extension_value("KHR_texture_transform")
                .map(|v| {
                    serde_json::from_value::<gltf::json::extensions::texture::TextureTransform>(
                        v.clone(),
                    )
                    .map(|t| TextureTransform::of_json(&t))
                    .map_err(|e| format!("{label}: normal texture: KHR_texture_transform: {e}"))
                })
                .transpose()?;
            let scale = n.scale();
            if !scale.is_finite() {
                return Err(format!(
                    "{label}: normal texture scale {scale} is not finite"
                ));
            }
            mat.normal_texture =
                read("normal texture", n.texture(), n.tex_coord(), tt, false)?.map(|t| (t, scale));
        }
        if let Some(info) = m.emissive_texture() {
            let tt = info.texture_transform().map(|t| TextureTransform::of(&t));
            mat.emissive_texture = read(
                "emissive texture",
                info.texture(),
                info.tex_coord(),
                tt,
                true,
            )?;
        }
        if m.occlusion_texture().is_some() {
            ignored.insert(format!(
                "{label}: occlusion texture (baked ambient occlusion: the renderer traces the occlusion itself)"
            ));
        }
        mat.alpha_mode = match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => {
                let cutoff = m.alpha_cutoff().unwrap_or(0.5);
                if !cutoff.is_finite() || cutoff < 0.0 {
                    return Err(format!(
                        "{label}: alphaCutoff {cutoff} is not a non-negative number"
                    ));
                }
                AlphaMode::Mask { cutoff }
            }
            gltf::material::AlphaMode::Blend => {
                notes.push(format!(
                    "{label}: alpha mode BLEND rendered as stochastic coverage (each ray meets the surface \
                     with probability alpha, the blend in expectation)"
                ));
                AlphaMode::Blend
            }
        };
        if m.transmission()
            .is_some_and(|t| t.transmission_texture().is_some())
        {
            ignored.insert(format!("{label}: transmission texture"));
        }
        let textured_metal = mat.metallic_roughness_texture.is_some() && mat.metallic > 0.0;
        if !textured_metal && mat.metallic < 1.0 && mat.transmission < 1.0 && mat.roughness < 1.0 {
            ignored.insert(format!(
                "{label}: the specular layer of its non-metal part (roughness < 1): rendered Lambertian"
            ));
        }
        if textured_metal {
            ignored.insert(format!(
                "{label}: the specular layer of its non-metal texels (metallic < 1): rendered Lambertian"
            ));
        }
        if mat.transmission > 0.0 && mat.roughness > 0.0 {
            ignored.insert(format!(
                "{label}: roughness of a transmissive material (smooth glass is used)"
            ));
        }
        tex_coord_of_material.push(tex_coord.unwrap_or(0));
        b.materials.push(mat);
    }
    let default_material = b.materials.len() as u32;
    b.materials.push(Material {
        name: "glTF default".into(),
        metallic: 1.0,
        roughness: 1.0,
        ..Material::lambertian(Color::ONE)
    });
    tex_coord_of_material.push(0);
    b.textures = textures;
    b.notes.extend(notes);
    b.purpose = top_level_purpose(&document)?;
    if document
        .meshes()
        .flat_map(|m| m.primitives().collect::<Vec<_>>())
        .any(|p| p.material().index().is_none())
    {
        b.notes.push("primitives without a material use glTF's default: white, metallic 1, roughness 1 (a rough GGX conductor, α = 1)".into());
    }

    // Walk the scene graph.
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or_else(|| "the file has no scene".to_string())?;
    if document.scenes().len() > 1 {
        ignored.insert(format!(
            "{} scenes other than '{}'",
            document.scenes().len() - 1,
            scene.name().unwrap_or("the first")
        ));
    }
    let nodes = document.nodes().len() as u64;
    if nodes > limits.max_nodes {
        return Err(format!(
            "the file has {nodes} nodes, over the limit of {} (--max-nodes)",
            limits.max_nodes
        ));
    }
    let mut stack: Vec<(gltf::Node, Mat4, u64)> =
        scene.nodes().map(|n| (n, Mat4::IDENTITY, 0)).collect();
    stack.reverse();
    // glTF nodes form disjoint trees; a node reached twice (shared or in a cycle) would
    // otherwise be instanced again and again, exponentially in the depth.
    let mut visited = vec![false; document.nodes().len()];
    let mut camera = None;
    let mut cameras_seen = 0;
    let mut camera_names: Vec<String> = Vec::new();
    let mut degenerate = 0;
    while let Some((node, parent, depth)) = stack.pop() {
        if std::mem::replace(&mut visited[node.index()], true) {
            return Err(format!(
                "node {} is reached twice: it has two parents or is in a cycle (glTF nodes must form trees)",
                node.index()
            ));
        }
        if depth > limits.max_node_depth {
            return Err(format!(
                "node {} is {depth} levels deep, over the limit of {} (--max-node-depth)",
                node.index(),
                limits.max_node_depth
            ));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if !world.is_finite() {
            return Err(format!("node {} has a non-finite transform", node.index()));
        }
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                degenerate += add_primitive(
                    &mut b,
                    &buffers,
                    &prim,
                    world,
                    default_material,
                    &tex_coord_of_material,
                    &mut ignored,
                    limits,
                )
                .map_err(|e| {
                    format!(
                        "mesh {} ('{}') primitive {}: {e}",
                        mesh.index(),
                        mesh.name().unwrap_or(""),
                        prim.index()
                    )
                })?;
                if prim.morph_targets().len() > 0 {
                    ignored.insert("morph targets".into());
                }
            }
        }
        if let Some(cam) = node.camera() {
            cameras_seen += 1;
            let names = [node.name(), cam.name()];
            let wanted = match &options.camera {
                Some(want) => names.contains(&Some(want.as_str())),
                None => true,
            };
            camera_names.extend(names.iter().flatten().map(|n| n.to_string()));
            match cam.projection() {
                gltf::camera::Projection::Perspective(p) if camera.is_none() && wanted => {
                    let yfov = p.yfov();
                    if !(yfov > 0.0 && yfov < std::f32::consts::PI) {
                        return Err(format!(
                            "camera {}: yfov {yfov} is not in (0, π)",
                            cam.index()
                        ));
                    }
                    camera = Some(Camera::from_matrix(world, yfov));
                }
                gltf::camera::Projection::Orthographic(_) => {
                    ignored.insert(format!("orthographic camera {}", cam.index()));
                }
                _ => {}
            }
        }
        if let Some(light) = node.light() {
            let color = Color::from(light.color()) * light.intensity();
            let position = world.transform_point3(Vec3::ZERO);
            let direction = world.transform_vector3(-Vec3::Z).normalize_or(-Vec3::Z);
            if light.range().is_some() {
                ignored.insert("punctual light range (lights fall off as 1/r²)".into());
            }
            b.punctual.push(match light.kind() {
                gltf::khr_lights_punctual::Kind::Point => PunctualLight::Point {
                    position,
                    intensity: color,
                },
                gltf::khr_lights_punctual::Kind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                } => PunctualLight::Spot {
                    position,
                    direction,
                    intensity: color,
                    inner_cone: inner_cone_angle,
                    outer_cone: outer_cone_angle,
                },
                gltf::khr_lights_punctual::Kind::Directional => PunctualLight::Directional {
                    direction,
                    irradiance: color,
                },
            });
        }
        let first_child = stack.len();
        for child in node.children() {
            stack.push((child, world, depth + 1));
        }
        stack[first_child..].reverse();
    }
    if let (Some(want), None) = (&options.camera, &camera) {
        camera_names.dedup();
        return Err(format!(
            "no perspective camera named '{want}' (cameras: {})",
            if camera_names.is_empty() {
                "none".to_string()
            } else {
                camera_names.join(", ")
            }
        ));
    }
    if cameras_seen > 1 {
        ignored.insert(format!(
            "{} camera node(s) besides the one used",
            cameras_seen - 1
        ));
    }
    b.camera = camera;
    if degenerate > 0 {
        b.notes.push(format!(
            "{degenerate} degenerate (zero-area) triangle(s) skipped"
        ));
    }
    b.ignored = ignored.into_iter().collect();
    Ok(b.build())
}

/// A GLB's header (magic, version, length) is 12 bytes; the gltf crate (1.4.1, binary.rs:252)
/// subtracts 12 from the length it states without checking it (found by fuzzing: a stated
/// length under 12 overflows).
fn check_glb_header(bytes: &[u8]) -> Result<(), String> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let stated = bytes
        .get(8..12)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .ok_or("not a valid binary glTF (.glb): shorter than its 12-byte header")?;
    if stated < 12 {
        return Err(format!(
            "not a valid binary glTF (.glb): its header states a length of {stated} bytes, less than the header's 12"
        ));
    }
    Ok(())
}

/// What the gltf crate (1.4.1) assumes without checking, found by fuzzing: each would panic
/// instead of being reported. Its validation's POSITION hook indexes the accessors with the
/// primitive's POSITION index unchecked (gltf-json, mesh.rs:151); `Image::source` unwraps the
/// uri of an image without a bufferView, and the mimeType of one with (image.rs:125-128);
/// `Camera::projection` unwraps the object its type names (camera.rs:82-86).
fn check_before_validation(json: &gltf::json::Root) -> Result<(), String> {
    use gltf::json::camera::Type;
    use gltf::json::{mesh::Semantic, validation::Checked};
    for (i, img) in json.images.iter().enumerate() {
        match (&img.buffer_view, &img.uri, &img.mime_type) {
            (Some(_), _, None) => {
                return Err(format!(
                    "image {i} is in a bufferView without a mimeType (glTF requires one)"
                ))
            }
            (None, None, _) => return Err(format!("image {i} has neither a uri nor a bufferView")),
            _ => {}
        }
    }
    for (i, cam) in json.cameras.iter().enumerate() {
        let missing = match cam.type_ {
            Checked::Valid(Type::Perspective) if cam.perspective.is_none() => "perspective",
            Checked::Valid(Type::Orthographic) if cam.orthographic.is_none() => "orthographic",
            _ => continue,
        };
        return Err(format!(
            "camera {i} is of type {missing} but has no '{missing}' member"
        ));
    }
    for (m, mesh) in json.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if let Some(i) = prim.attributes.get(&Checked::Valid(Semantic::Positions)) {
                if i.value() >= json.accessors.len() {
                    return Err(format!(
                        "mesh {m} primitive {p}: POSITION is accessor {}, which does not exist ({} accessors)",
                        i.value(),
                        json.accessors.len()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The file's top-level `extras` as JSON (Null when it has none).
fn top_level_extras(document: &gltf::Document) -> Result<serde_json::Value, String> {
    match document.as_json().extras.as_ref() {
        Some(extras) => serde_json::from_str(extras.get()).map_err(|e| format!("extras: {e}")),
        None => Ok(serde_json::Value::Null),
    }
}

/// `extras.purpose`: what the scene is for, in one sentence.
fn top_level_purpose(document: &gltf::Document) -> Result<Option<String>, String> {
    match top_level_extras(document)?.get("purpose") {
        None => Ok(None),
        Some(serde_json::Value::String(p)) => Ok(Some(p.trim().to_string())),
        Some(other) => Err(format!("extras.purpose must be a string, found {other}")),
    }
}

/// A `KHR_texture_transform` as read from a textureInfo or from raw JSON.
struct TextureTransform {
    offset: [f32; 2],
    rotation: f32,
    scale: [f32; 2],
    tex_coord: Option<u32>,
}

impl TextureTransform {
    fn of(t: &gltf::texture::TextureTransform) -> Self {
        TextureTransform {
            offset: t.offset(),
            rotation: t.rotation(),
            scale: t.scale(),
            tex_coord: t.tex_coord(),
        }
    }

    fn of_json(t: &gltf::json::extensions::texture::TextureTransform) -> Self {
        TextureTransform {
            offset: t.offset.0,
            rotation: t.rotation.0,
            scale: t.scale.0,
            tex_coord: t.tex_coord,
        }
    }
}

fn uv_transform(t: &TextureTransform) -> Result<UvTransform, String> {
    let values = [t.offset[0], t.offset[1], t.rotation, t.scale[0], t.scale[1]];
    if !values.iter().all(|v| v.is_finite()) {
        return Err(format!(
            "KHR_texture_transform has a non-finite value (offset {:?}, rotation {}, scale {:?})",
            t.offset, t.rotation, t.scale
        ));
    }
    Ok(UvTransform::new(t.offset, t.rotation, t.scale))
}

fn top_level_resolution(document: &gltf::Document) -> Result<Option<(u32, u32)>, String> {
    let value = top_level_extras(document)?;
    let Some(res) = value.get("resolution") else {
        return Ok(None);
    };
    let dims: Option<Vec<u64>> = res
        .as_array()
        .and_then(|a| a.iter().map(|v| v.as_u64()).collect());
    match dims.as_deref() {
        Some(&[w, h]) if (1..=16384).contains(&w) && (1..=16384).contains(&h) => {
            Ok(Some((w as u32, h as u32)))
        }
        _ => Err(format!(
            "extras.resolution must be [width, height] in pixels (1 to 16384), found {res}"
        )),
    }
}

/// Where an external `uri` (not a data: URI) points, relative to the scene file's folder.
fn external_path(base: &Path, uri: &str) -> PathBuf {
    base.join(percent_decode(uri.strip_prefix("file://").unwrap_or(uri)))
}

/// An image's encoded bytes: a slice of its buffer view, its data URI decoded, or its file
/// (whose size [`import`] has checked). External files were checked to exist before.
fn encoded_image<'a>(
    img: &gltf::Image,
    base: Option<&Path>,
    buffers: &'a [gltf::buffer::Data],
) -> Result<Cow<'a, [u8]>, String> {
    match img.source() {
        gltf::image::Source::View { view, .. } => {
            let (start, len) = (view.offset(), view.length());
            buffers
                .get(view.buffer().index())
                .and_then(|b| b.0.get(start..start.checked_add(len)?))
                .map(Cow::Borrowed)
                .ok_or_else(|| {
                    format!(
                        "buffer view {} (bytes {start} to {start} + {len}) lies outside buffer {}",
                        view.index(),
                        view.buffer().index()
                    )
                })
        }
        gltf::image::Source::Uri { uri, .. } => match uri.strip_prefix("data:") {
            Some(data) => {
                let (_, payload) = data
                    .split_once(";base64,")
                    .ok_or("its data: URI is not base64 (';base64,' expected)")?;
                base64::decode(payload)
                    .map(Cow::Owned)
                    .map_err(|e| format!("its data: URI is not valid base64: {e}"))
            }
            None => {
                let file = external_path(base.unwrap_or(Path::new(".")), uri);
                std::fs::read(&file)
                    .map(Cow::Owned)
                    .map_err(|e| format!("cannot read '{uri}' ({}): {e}", file.display()))
            }
        },
    }
}

/// A decoded image as a texture: colour (sRGB-decoded for colour textures of integer
/// formats; float images are linear already) and alpha where the image has it.
fn decode_image(img: &image::DynamicImage, srgb: bool, wrap: (WrapMode, WrapMode)) -> Texture {
    use image::DynamicImage::*;
    let channels = img.color().channel_count() as usize;
    let n = img.width() as usize * img.height() as usize;
    let unorm8 = |v: u8| v as f32 / 255.0;
    let unorm16 = |v: u16| v as f32 / 65535.0;
    let (texels, alpha) = match img {
        ImageLuma8(_) | ImageLumaA8(_) | ImageRgb8(_) | ImageRgba8(_) => {
            texels(img.as_bytes(), channels, n, unorm8, srgb)
        }
        ImageLuma16(b) => texels(b.as_raw(), channels, n, unorm16, srgb),
        ImageLumaA16(b) => texels(b.as_raw(), channels, n, unorm16, srgb),
        ImageRgb16(b) => texels(b.as_raw(), channels, n, unorm16, srgb),
        ImageRgba16(b) => texels(b.as_raw(), channels, n, unorm16, srgb),
        ImageRgb32F(b) => texels(b.as_raw(), channels, n, |v: f32| v, false),
        ImageRgba32F(b) => texels(b.as_raw(), channels, n, |v: f32| v, false),
        other => texels(other.to_rgba8().as_raw(), 4, n, unorm8, srgb),
    };
    Texture {
        width: img.width(),
        height: img.height(),
        texels,
        alpha,
        wrap_s: wrap.0,
        wrap_t: wrap.1,
    }
}

/// `n` texels of `channels` samples each: one channel is grey, two grey + alpha, three RGB,
/// four RGB + alpha (alpha is linear in glTF, §3.9.2, so the sRGB curve skips it).
fn texels<T: Copy>(
    samples: &[T],
    channels: usize,
    n: usize,
    value: impl Fn(T) -> f32,
    srgb: bool,
) -> (Vec<Color>, Vec<f32>) {
    let decode = |v: f32| {
        if srgb {
            super::texture::srgb_to_linear(v)
        } else {
            v
        }
    };
    let pixels = samples.chunks_exact(channels).take(n);
    let colour = pixels
        .clone()
        .map(|p| {
            let c = |i: usize| decode(value(p[if channels <= 2 { 0 } else { i }]));
            Color::new(c(0), c(1), c(2))
        })
        .collect();
    let alpha = if channels == 2 || channels == 4 {
        pixels.map(|p| value(p[channels - 1])).collect()
    } else {
        Vec::new()
    };
    (colour, alpha)
}

/// Checks an accessor's element count and that its elements lie inside its buffer view, before
/// the gltf crate allocates and reads them (a sparse accessor without a view is filled with
/// `count` zeros, whatever that count says).
fn check_accessor(a: &gltf::Accessor, what: &str, limits: &LoadLimits) -> Result<(), String> {
    let count = a.count();
    if count == 0 {
        return Err(format!("accessor {} ({what}) has no elements", a.index()));
    }
    if count as u64 > limits.max_accessor_count {
        return Err(format!(
            "accessor {} ({what}) has {count} elements, over the limit of {} (--max-accessor-count)",
            a.index(),
            limits.max_accessor_count
        ));
    }
    if let Some(view) = a.view() {
        let stride = view.stride().unwrap_or(a.size());
        let end = a.offset() as u128 + stride as u128 * (count as u128 - 1) + a.size() as u128;
        if end > view.length() as u128 {
            return Err(format!(
                "accessor {} ({what}) reads {end} bytes of buffer view {}, which has {}",
                a.index(),
                view.index(),
                view.length()
            ));
        }
    }
    Ok(())
}

/// The component types and element types glTF 2.0 allows (§3.7.2.1, §3.7.2.2) for what the
/// loader reads. The gltf crate's readers assume them: any other reaches its `unreachable!()`
/// (found by fuzzing: float indices) or reads elements of the wrong size.
fn check_accessor_type(a: &gltf::Accessor, semantic: &gltf::Semantic) -> Result<(), String> {
    use gltf::accessor::{DataType::*, Dimensions::*};
    use gltf::Semantic::*;
    let (dims, types, allowed): (_, &[_], _) = match semantic {
        Positions | Normals => (Vec3, &[F32], "VEC3 of floats"),
        Tangents => (Vec4, &[F32], "VEC4 of floats"),
        TexCoords(_) => (
            Vec2,
            &[F32, U8, U16],
            "VEC2 of floats or normalized unsigned bytes or shorts",
        ),
        _ => return Ok(()),
    };
    if a.dimensions() != dims || !types.contains(&a.data_type()) {
        return Err(format!(
            "accessor {} ({semantic:?}) is {:?} of {:?}; glTF requires {allowed}",
            a.index(),
            a.dimensions(),
            a.data_type()
        ));
    }
    Ok(())
}

/// Indices are scalars of unsigned bytes, shorts or ints (glTF 2.0 §3.7.2.1).
fn check_index_type(a: &gltf::Accessor) -> Result<(), String> {
    use gltf::accessor::{DataType::*, Dimensions::Scalar};
    if a.dimensions() != Scalar || !matches!(a.data_type(), U8 | U16 | U32) {
        return Err(format!(
            "accessor {} (indices) is {:?} of {:?}; glTF requires SCALAR of unsigned bytes, shorts or ints",
            a.index(),
            a.dimensions(),
            a.data_type()
        ));
    }
    Ok(())
}

/// Adds a primitive's triangles under `world`; returns how many zero-area ones it left out.
#[allow(clippy::too_many_arguments)]
fn add_primitive(
    b: &mut SceneBuilder,
    buffers: &[gltf::buffer::Data],
    prim: &gltf::Primitive,
    world: Mat4,
    default_material: u32,
    tex_coord_of_material: &[u32],
    ignored: &mut BTreeSet<String>,
    limits: &LoadLimits,
) -> Result<usize, String> {
    let mode = prim.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Err(format!(
            "{mode:?} primitives are not supported (only triangles)"
        ));
    }
    for (semantic, accessor) in prim.attributes() {
        check_accessor(&accessor, &format!("{semantic:?}"), limits)?;
        check_accessor_type(&accessor, &semantic)?;
    }
    if let Some(indices) = prim.indices() {
        check_accessor(&indices, "indices", limits)?;
        check_index_type(&indices)?;
    }
    // The triangles this primitive will add, from its counts, before any is read.
    let vertices = match (prim.indices(), prim.get(&gltf::Semantic::Positions)) {
        (Some(a), _) | (None, Some(a)) => a.count() as u64,
        (None, None) => 0,
    };
    let adds = match mode {
        Mode::Triangles => vertices / 3,
        _ => vertices.saturating_sub(2),
    };
    let total = b.triangles.len() as u64 + adds;
    if total > limits.max_triangles {
        return Err(format!(
            "its {adds} triangles bring the scene to {total}, over the limit of {} (--max-triangles)",
            limits.max_triangles
        ));
    }
    let reader = prim.reader(|buf| buffers.get(buf.index()).map(|d| &d.0[..]));
    let positions: Vec<Vec3> = reader
        .read_positions()
        .ok_or("no POSITION attribute")?
        .map(Vec3::from)
        .collect();
    let normals: Option<Vec<Vec3>> = reader.read_normals().map(|n| n.map(Vec3::from).collect());
    let material = prim
        .material()
        .index()
        .map(|i| i as u32)
        .unwrap_or(default_material);
    let tex_coord = tex_coord_of_material
        .get(material as usize)
        .copied()
        .unwrap_or(0);
    let uvs: Option<Vec<Vec2>> = reader
        .read_tex_coords(tex_coord)
        .map(|t| t.into_f32().map(Vec2::from).collect());
    let count = positions.len();
    let mat = b.materials.get(material as usize);
    let textured = mat.is_some_and(|m| {
        m.base_color_texture.is_some()
            || m.emissive_texture.is_some()
            || m.metallic_roughness_texture.is_some()
            || m.normal_texture.is_some()
    });
    let normal_mapped = mat.is_some_and(|m| m.normal_texture.is_some());
    if textured && uvs.is_none() {
        ignored.insert(format!(
            "a textured primitive without TEXCOORD_{tex_coord} (its texture is read at uv = 0)"
        ));
    }
    if normals.as_ref().is_some_and(|n| n.len() != count) {
        return Err("NORMAL has a different count than POSITION".into());
    }
    if uvs.as_ref().is_some_and(|t| t.len() != count) {
        return Err(format!(
            "TEXCOORD_{tex_coord} has a different count than POSITION"
        ));
    }
    // Tangents for the normal texture: the file's TANGENT attribute, else one per triangle
    // from its texture coordinates (below).
    let file_tangents: Option<Vec<Vec4>> = if normal_mapped {
        reader.read_tangents().map(|t| t.map(Vec4::from).collect())
    } else {
        None
    };
    if file_tangents.as_ref().is_some_and(|t| t.len() != count) {
        return Err("TANGENT has a different count than POSITION".into());
    }
    if normal_mapped && b.tangents.len() < b.triangles.len() {
        b.tangents.resize(b.triangles.len(), [Vec4::ZERO; 3]);
    }
    let indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..count as u32).collect(),
    };
    if let Some(&bad) = indices.iter().find(|&&i| i as usize >= count) {
        return Err(format!("index {bad} is out of range ({count} vertices)"));
    }
    let triangles: Vec<[u32; 3]> = match mode {
        Mode::Triangles => {
            if !indices.len().is_multiple_of(3) {
                ignored.insert(format!(
                    "{} trailing index(es) of a TRIANGLES primitive (not a multiple of 3)",
                    indices.len() % 3
                ));
            }
            indices
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect()
        }
        Mode::TriangleStrip => (2..indices.len())
            .map(|i| {
                if i % 2 == 0 {
                    [indices[i - 2], indices[i - 1], indices[i]]
                } else {
                    [indices[i - 1], indices[i - 2], indices[i]]
                }
            })
            .collect(),
        _ => (2..indices.len())
            .map(|i| [indices[0], indices[i - 1], indices[i]])
            .collect(),
    };
    let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
    let mut degenerate = 0;
    // A mirroring transform turns counter-clockwise into clockwise: swap to keep the front face.
    let flip = Mat3::from_mat4(world).determinant() < 0.0;
    for [i0, i1, i2] in triangles {
        let mut idx = [i0 as usize, i1 as usize, i2 as usize];
        if flip {
            idx.swap(1, 2);
        }
        let p = idx.map(|i| world.transform_point3(positions[i]));
        if !p.iter().all(|v| v.is_finite()) {
            return Err("a vertex position is not finite".into());
        }
        let cross = (p[1] - p[0]).cross(p[2] - p[0]);
        // Zero-area triangles are never hit (the BVH leaves them out): not keeping them keeps
        // a file of degenerate geometry (a sparse accessor of zeros) from filling memory.
        let area = 0.5 * cross.length();
        if !(area > 0.0 && area.is_finite()) {
            degenerate += 1;
            continue;
        }
        let face = cross.normalize_or_zero();
        let n = match &normals {
            Some(ns) => idx.map(|i| (normal_matrix * ns[i]).normalize_or(face)),
            None => [face; 3],
        };
        let uv = match &uvs {
            Some(t) => idx.map(|i| t[i]),
            None => [Vec2::ZERO; 3],
        };
        if normal_mapped {
            let sign = if flip { -1.0 } else { 1.0 };
            let t = match &file_tangents {
                // A tangent is a direction on the surface: it maps with the world matrix
                // itself; a mirroring one flips the bitangent's handedness.
                Some(ts) => idx.map(|i| {
                    let xyz = Mat3::from_mat4(world) * ts[i].truncate();
                    let w = if ts[i].w < 0.0 { -1.0 } else { 1.0 };
                    xyz.normalize_or_zero().extend(w * sign)
                }),
                None => [triangle_tangent(p, uv, face); 3],
            };
            b.tangents.push(t);
        } else if !b.tangents.is_empty() {
            b.tangents.push([Vec4::ZERO; 3]);
        }
        b.triangles.push(Triangle { p, n, uv, material });
    }
    Ok(degenerate)
}

/// A triangle's tangent frame from its texture coordinates (Lengyel, "Computing Tangent Space
/// Basis Vectors for an Arbitrary Mesh", 2001): the surface directions dP/du and dP/dv. glTF's
/// v runs down the image while a normal texture's +Y is up (glTF 2.0 §3.9.3), so the bitangent
/// glTF means is −dP/dv, and w is the sign that makes w · (n × t) point along it. Zero where
/// the texture coordinates are degenerate (no frame: the normal texture is not applied).
fn triangle_tangent(p: [Vec3; 3], uv: [Vec2; 3], n: Vec3) -> Vec4 {
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let (d1, d2) = (uv[1] - uv[0], uv[2] - uv[0]);
    let det = d1.x * d2.y - d2.x * d1.y;
    if det.abs() < 1e-12 || !det.is_finite() {
        return Vec4::ZERO;
    }
    let dpdu = (e1 * d2.y - e2 * d1.y) / det;
    let dpdv = (e2 * d1.x - e1 * d2.x) / det;
    let t = (dpdu - n * n.dot(dpdu)).normalize_or_zero();
    if t == Vec3::ZERO {
        return Vec4::ZERO;
    }
    let w = if n.cross(t).dot(-dpdv) < 0.0 {
        -1.0
    } else {
        1.0
    };
    t.extend(w)
}
