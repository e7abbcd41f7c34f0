//! glTF 2.0 loading (`.gltf` with external or data-URI buffers, and `.glb`), following the
//! conventions of `SCENES.md`. Every failure becomes a [`SceneError`] naming the file; the
//! loader never panics on bad input (a panic inside the gltf crate is caught and reported too).

use super::{Material, PunctualLight, SceneBuilder, SceneError, Texture, Triangle, WrapMode};
use crate::camera::Camera;
use crate::scene::Scene;
use crate::Color;
use glam::{Mat3, Mat4, Vec2, Vec3};
use gltf::mesh::Mode;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Extensions whose meaning the renderer models.
const SUPPORTED_EXTENSIONS: [&str; 4] = [
    "KHR_materials_emissive_strength",
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_lights_punctual",
];

/// Loads a scene file from disk.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let fail = |message: String| SceneError {
        file: path.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read the file: {e}")))?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    guarded(path, || import(&name, &bytes, Some(&base)))
}

/// Loads a self-contained scene (data-URI buffers or a `.glb`) from memory; `name` stands for
/// the file in error messages.
pub fn load_from_slice(name: &str, bytes: &[u8]) -> Result<Scene, SceneError> {
    guarded(Path::new(name), || import(name, bytes, None))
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

fn import(name: &str, bytes: &[u8], base: Option<&Path>) -> Result<Scene, String> {
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice(bytes).map_err(describe)?;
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
        let decoded = percent_decode(uri.strip_prefix("file://").unwrap_or(uri));
        let file = base.join(&decoded);
        if file.is_file() {
            Ok(())
        } else {
            Err(format!(
                "{what} refers to '{uri}', which does not exist ({})",
                file.display()
            ))
        }
    };
    for b in document.buffers() {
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
    let mut images = Vec::new();
    for img in document.images() {
        let data =
            gltf::image::Data::from_source(img.source(), base.or(Some(Path::new("."))), &buffers)
                .map_err(|e| format!("image {} cannot be decoded: {}", img.index(), describe(e)))?;
        images.push(data);
    }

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
    let mut texture_of = |info: gltf::texture::Info, srgb: bool| -> Result<u32, String> {
        let key = (info.texture().index(), srgb);
        if let Some(&i) = texture_cache.get(&key) {
            return Ok(i);
        }
        let t = info.texture();
        let image = images
            .get(t.source().index())
            .ok_or_else(|| format!("texture {} points to a missing image", t.index()))?;
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::Repeat => WrapMode::Repeat,
            gltf::texture::WrappingMode::MirroredRepeat => WrapMode::MirroredRepeat,
            gltf::texture::WrappingMode::ClampToEdge => WrapMode::ClampToEdge,
        };
        let sampler = t.sampler();
        let tex = decode_image(
            image,
            srgb,
            (wrap(sampler.wrap_s()), wrap(sampler.wrap_t())),
        )
        .map_err(|e| format!("image {}: {e}", t.source().index()))?;
        textures.push(tex);
        let i = (textures.len() - 1) as u32;
        texture_cache.insert(key, i);
        Ok(i)
    };
    let mut tex_coord_of_material = Vec::new();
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
            base_color_texture: None,
            metallic: pbr.metallic_factor().clamp(0.0, 1.0),
            roughness: pbr.roughness_factor().clamp(0.0, 1.0),
            transmission: m
                .transmission()
                .map(|t| t.transmission_factor())
                .unwrap_or(0.0)
                .clamp(0.0, 1.0),
            ior: m.ior().unwrap_or(1.5),
            emission: Color::from(m.emissive_factor()) * m.emissive_strength().unwrap_or(1.0),
            emissive_texture: None,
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
        let mut tex_coord = 0;
        if let Some(info) = pbr.base_color_texture() {
            tex_coord = info.tex_coord();
            mat.base_color_texture = Some(texture_of(info, true)?);
        }
        if let Some(info) = m.emissive_texture() {
            if mat.base_color_texture.is_none() {
                tex_coord = info.tex_coord();
            } else if info.tex_coord() != tex_coord {
                ignored.insert(format!(
                    "{label}: emissive texture on a second texCoord set (it uses the base colour's)"
                ));
            }
            mat.emissive_texture = Some(texture_of(info, true)?);
        }
        if m.normal_texture().is_some() {
            ignored.insert(format!("{label}: normal texture"));
        }
        if m.occlusion_texture().is_some() {
            ignored.insert(format!("{label}: occlusion texture"));
        }
        if pbr.metallic_roughness_texture().is_some() {
            ignored.insert(format!(
                "{label}: metallic-roughness texture (the factors are used)"
            ));
        }
        if m.alpha_mode() != gltf::material::AlphaMode::Opaque {
            ignored.insert(format!(
                "{label}: alpha mode {:?} (rendered opaque)",
                m.alpha_mode()
            ));
        }
        if m.transmission()
            .is_some_and(|t| t.transmission_texture().is_some())
        {
            ignored.insert(format!("{label}: transmission texture"));
        }
        if mat.metallic < 1.0 && mat.transmission < 1.0 && mat.roughness < 1.0 {
            ignored.insert(format!(
                "{label}: the specular layer of its non-metal part (roughness < 1): rendered Lambertian"
            ));
        }
        if mat.transmission > 0.0 && mat.roughness > 0.0 {
            ignored.insert(format!(
                "{label}: roughness of a transmissive material (smooth glass is used)"
            ));
        }
        tex_coord_of_material.push(tex_coord);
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
    let mut stack: Vec<(gltf::Node, Mat4, usize)> =
        scene.nodes().map(|n| (n, Mat4::IDENTITY, 0)).collect();
    stack.reverse();
    // glTF nodes form disjoint trees; a node reached twice (shared or in a cycle) would
    // otherwise be instanced again and again, exponentially in the depth.
    let mut visited = vec![false; document.nodes().len()];
    let mut camera = None;
    let mut cameras_seen = 0;
    while let Some((node, parent, depth)) = stack.pop() {
        if std::mem::replace(&mut visited[node.index()], true) {
            return Err(format!(
                "node {} is reached twice: it has two parents or is in a cycle (glTF nodes must form trees)",
                node.index()
            ));
        }
        if depth > 1024 {
            return Err("the node hierarchy is deeper than 1024 levels".into());
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if !world.is_finite() {
            return Err(format!("node {} has a non-finite transform", node.index()));
        }
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                add_primitive(
                    &mut b,
                    &buffers,
                    &prim,
                    world,
                    default_material,
                    &tex_coord_of_material,
                    &mut ignored,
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
            match cam.projection() {
                gltf::camera::Projection::Perspective(p) if camera.is_none() => {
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
    if cameras_seen > 1 {
        ignored.insert(format!(
            "{} camera node(s) after the first",
            cameras_seen - 1
        ));
    }
    b.camera = camera;
    let degenerate = b.triangles.iter().filter(|t| !(t.area() > 0.0)).count();
    if degenerate > 0 {
        b.notes.push(format!(
            "{degenerate} degenerate (zero-area) triangle(s) skipped"
        ));
    }
    b.ignored = ignored.into_iter().collect();
    Ok(b.build())
}

fn top_level_resolution(document: &gltf::Document) -> Result<Option<(u32, u32)>, String> {
    let Some(extras) = document.as_json().extras.as_ref() else {
        return Ok(None);
    };
    let value: serde_json::Value =
        serde_json::from_str(extras.get()).map_err(|e| format!("extras: {e}"))?;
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

fn decode_image(
    img: &gltf::image::Data,
    srgb: bool,
    wrap: (WrapMode, WrapMode),
) -> Result<Texture, String> {
    use gltf::image::Format::*;
    let (w, h) = (img.width, img.height);
    let n = (w as usize) * (h as usize);
    let (channels, bytes_per) = match img.format {
        R8 => (1, 1),
        R8G8 => (2, 1),
        R8G8B8 => (3, 1),
        R8G8B8A8 => (4, 1),
        R16 => (1, 2),
        R16G16 => (2, 2),
        R16G16B16 => (3, 2),
        R16G16B16A16 => (4, 2),
        R32G32B32FLOAT => (3, 4),
        R32G32B32A32FLOAT => (4, 4),
    };
    if img.pixels.len() < n * channels * bytes_per {
        return Err("pixel data is shorter than its size".into());
    }
    let channel = |i: usize, c: usize| -> f32 {
        let c = c.min(channels - 1);
        let at = (i * channels + c) * bytes_per;
        match bytes_per {
            1 => img.pixels[at] as f32 / 255.0,
            2 => u16::from_le_bytes([img.pixels[at], img.pixels[at + 1]]) as f32 / 65535.0,
            _ => f32::from_le_bytes([
                img.pixels[at],
                img.pixels[at + 1],
                img.pixels[at + 2],
                img.pixels[at + 3],
            ]),
        }
    };
    let float = bytes_per == 4;
    let decode = |v: f32| {
        if srgb && !float {
            super::texture::srgb_to_linear(v)
        } else {
            v
        }
    };
    let texels = (0..n)
        .map(|i| {
            // One channel is grey; two are grey + alpha.
            let (r, g, bch) = if channels <= 2 { (0, 0, 0) } else { (0, 1, 2) };
            Color::new(
                decode(channel(i, r)),
                decode(channel(i, g)),
                decode(channel(i, bch)),
            )
        })
        .collect();
    Ok(Texture {
        width: w,
        height: h,
        texels,
        wrap_s: wrap.0,
        wrap_t: wrap.1,
    })
}

/// More vertices or indices than this in one accessor is taken for a corrupt file rather than
/// allocated (2^28 elements: 3 GiB of positions).
const MAX_ACCESSOR_COUNT: usize = 1 << 28;

/// Checks an accessor's element count and that its elements lie inside its buffer view, before
/// the gltf crate allocates and reads them (a sparse accessor without a view is filled with
/// `count` zeros, whatever that count says).
fn check_accessor(a: &gltf::Accessor, what: &str) -> Result<(), String> {
    let count = a.count();
    if count == 0 || count > MAX_ACCESSOR_COUNT {
        return Err(format!(
            "accessor {} ({what}) has {count} elements (1 to {MAX_ACCESSOR_COUNT} allowed)",
            a.index()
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

fn add_primitive(
    b: &mut SceneBuilder,
    buffers: &[gltf::buffer::Data],
    prim: &gltf::Primitive,
    world: Mat4,
    default_material: u32,
    tex_coord_of_material: &[u32],
    ignored: &mut BTreeSet<String>,
) -> Result<(), String> {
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
        check_accessor(&accessor, &format!("{semantic:?}"))?;
    }
    if let Some(indices) = prim.indices() {
        check_accessor(&indices, "indices")?;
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
    let textured = b
        .materials
        .get(material as usize)
        .is_some_and(|m| m.base_color_texture.is_some() || m.emissive_texture.is_some());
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
    let indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..count as u32).collect(),
    };
    if let Some(&bad) = indices.iter().find(|&&i| i as usize >= count) {
        return Err(format!("index {bad} is out of range ({count} vertices)"));
    }
    let triangles: Vec<[u32; 3]> = match mode {
        Mode::Triangles => {
            if indices.len() % 3 != 0 {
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
        let face = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        let n = match &normals {
            Some(ns) => idx.map(|i| (normal_matrix * ns[i]).normalize_or(face)),
            None => [face; 3],
        };
        let uv = match &uvs {
            Some(t) => idx.map(|i| t[i]),
            None => [Vec2::ZERO; 3],
        };
        b.triangles.push(Triangle { p, n, uv, material });
    }
    Ok(())
}
