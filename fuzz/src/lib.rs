//! What the fuzz targets share: the limits they load under and the structure-aware glTF
//! mutator.

use bidirlab::scene::{LoadLimits, LoadOptions};
use serde_json::{json, Value};
use std::sync::OnceLock;

/// The load limits under fuzzing: the defaults scaled down so that everything they admit fits
/// well inside `run.sh`'s `-rss_limit_mb` and its 2 s timeout. A run that still exceeds either
/// has found an allocation or a loop that no limit bounds: a finding, not a large scene.
pub fn options() -> LoadOptions {
    LoadOptions {
        camera: None,
        limits: LoadLimits {
            max_buffer_bytes: 16 << 20,
            max_accessor_count: 1 << 18,
            max_image_size: 2048,
            max_image_pixels: 1 << 20,
            max_triangles: 1 << 16,
            max_nodes: 1 << 14,
            max_node_depth: 256,
        },
    }
}

/// A 2 × 2 RGBA PNG, for the textured base scene and the URI values.
const TINY_PNG: &str = "data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAIAAAACCAYAAABytg0kAAAAEUlEQVR4nGM4kWL0H4QZYAwAVEAJdaZokMIAAAAASUVORK5CYII=";

/// The scenes the edits start from: the small built-in ones, and the Cornell box with a
/// texture on every material (so the texture paths are reached without an edit adding one).
fn bases() -> &'static [Value] {
    static BASES: OnceLock<Vec<Value>> = OnceLock::new();
    BASES.get_or_init(|| {
        let parse = |b: &[u8]| serde_json::from_slice::<Value>(b).expect("a built-in scene");
        let cornell = parse(include_bytes!("../../assets/cornell-box.gltf"));
        let mut textured = cornell.clone();
        textured["images"] = json!([{ "uri": TINY_PNG }]);
        textured["samplers"] = json!([{ "wrapS": 33648, "wrapT": 33071 }]);
        textured["textures"] = json!([{ "source": 0, "sampler": 0 }]);
        for m in textured["materials"].as_array_mut().into_iter().flatten() {
            m["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
            m["normalTexture"] = json!({ "index": 0, "scale": 0.5 });
        }
        vec![
            cornell,
            textured,
            parse(include_bytes!("../../assets/door.gltf")),
            parse(include_bytes!("../../assets/glossy-corner.gltf")),
        ]
    })
}

/// Reads the fuzz input as a stream of small numbers; past its end, zeros.
struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn byte(&mut self) -> u8 {
        let (&b, rest) = self.0.split_first().unwrap_or((&0, &[]));
        self.0 = rest;
        b
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.byte(), self.byte()])
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.byte(), self.byte(), self.byte(), self.byte()])
    }
}

/// Numbers at the edges of what counts, offsets and indices hold (each integer width's
/// extremes, f32's overflow) and the small ones that are valid indices.
const INTERESTING: [f64; 17] = [
    0.0,
    1.0,
    2.0,
    3.0,
    4.0,
    -1.0,
    255.0,
    256.0,
    65535.0,
    65536.0,
    2147483647.0,
    2147483648.0,
    4294967295.0,
    4294967296.0,
    9007199254740992.0,
    1e39,
    1.8446744073709552e19,
];

/// URIs: empty and malformed data URIs, a real image, paths outside the scene's folder, other
/// schemes and broken percent-encoding (an embedded scene must refuse every external one).
const URIS: [&str; 10] = [
    "",
    "data:",
    "data:application/octet-stream;base64,",
    "data:application/octet-stream;base64,AAAA",
    "data:image/png;base64,iVBORw0KGgo=",
    TINY_PNG,
    "../../etc/passwd",
    "file:///dev/zero",
    "http://example.com/a.bin",
    "%zz%",
];

/// Where a value sits in the document: the keys and indices from the root.
#[derive(Clone)]
enum Step {
    Key(String),
    Index(usize),
}

fn paths(v: &Value, at: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(at.clone());
    match v {
        Value::Object(m) => {
            for (k, child) in m {
                at.push(Step::Key(k.clone()));
                paths(child, at, out);
                at.pop();
            }
        }
        Value::Array(a) => {
            for (i, child) in a.iter().enumerate() {
                at.push(Step::Index(i));
                paths(child, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn get_mut<'v>(mut v: &'v mut Value, path: &[Step]) -> Option<&'v mut Value> {
    for step in path {
        v = match step {
            Step::Key(k) => v.get_mut(k.as_str())?,
            Step::Index(i) => v.get_mut(*i)?,
        };
    }
    Some(v)
}

const LIGHT_TYPES: [&str; 3] = ["point", "spot", "directional"];

/// Members glTF objects may have, each filled from the input: sparse accessors, strides,
/// every supported extension, textures on materials, children, indices and modes on
/// primitives, matrices on nodes.
fn template(kind: u8, n: u32, f: f32) -> (&'static str, Value) {
    let small = n % 8;
    match kind % 14 {
        0 => (
            "sparse",
            json!({ "count": small + 1, "indices": { "bufferView": n % 4, "componentType": 5125, "byteOffset": n % 16 },
                    "values": { "bufferView": (n >> 8) % 4, "byteOffset": (n >> 16) % 64 } }),
        ),
        1 => ("byteStride", json!(n % 300)),
        2 => (
            "extensions",
            json!({ "KHR_texture_transform": { "offset": [f, 0.5], "scale": [f, 2.0], "rotation": f, "texCoord": small } }),
        ),
        3 => (
            "extensions",
            json!({ "KHR_materials_emissive_strength": { "emissiveStrength": f } }),
        ),
        4 => ("extensions", json!({ "KHR_materials_ior": { "ior": f } })),
        5 => (
            "extensions",
            json!({ "KHR_materials_transmission": { "transmissionFactor": f, "transmissionTexture": { "index": small } } }),
        ),
        6 => (
            "extensions",
            json!({ "KHR_lights_punctual": { "lights": [
                { "type": LIGHT_TYPES[n as usize % 3], "intensity": f, "range": f,
                  "spot": { "innerConeAngle": f, "outerConeAngle": f * 2.0 } } ] } }),
        ),
        7 => (
            "extensions",
            json!({ "KHR_lights_punctual": { "light": small } }),
        ),
        8 => (
            "baseColorTexture",
            json!({ "index": small, "texCoord": n % 3 }),
        ),
        9 => ("normalTexture", json!({ "index": small, "scale": f })),
        10 => ("children", json!([small, (n >> 8) % 16])),
        11 => ("indices", json!(n % 64)),
        12 => ("mode", json!(n % 8)),
        _ => (
            "matrix",
            json!([f, 0, 0, 0, 0, f, 0, 0, 0, 0, f, 0, 0, 0, 0, 1]),
        ),
    }
}

/// A glTF file from `data`: its first byte picks a base scene, each following group of 7
/// bytes one edit (what to do, at which value of the document, with which number), at most
/// 32 edits.
pub fn mutate(data: &[u8]) -> Vec<u8> {
    let mut input = Input(data);
    let bases = bases();
    let mut doc = bases[input.byte() as usize % bases.len()].clone();
    for _ in 0..32 {
        if input.0.is_empty() {
            break;
        }
        let (op, at, n) = (input.byte(), input.u16(), input.u32());
        let mut all = Vec::new();
        paths(&doc, &mut Vec::new(), &mut all);
        let path = &all[at as usize % all.len()];
        let float = f32::from_bits(n);
        let f = if float.is_finite() { float } else { n as f32 };
        let other = all[n as usize % all.len()].clone();
        // Only small values are copied: copying the document into itself 32 times would
        // grow it 2^32-fold here, before the loader sees it.
        let copied = get_mut(&mut doc, &other)
            .map(|v| v.clone())
            .filter(|v| v.to_string().len() <= 4096);
        let Some(target) = get_mut(&mut doc, path) else {
            continue;
        };
        match op % 10 {
            0 if target.is_number() => *target = json!(INTERESTING[n as usize % INTERESTING.len()]),
            1 if target.is_number() => *target = json!(n),
            2 if target.is_number() => *target = json!(n % 64),
            3 if target.is_number() => *target = json!(f),
            4 if target.is_string() => *target = json!(URIS[n as usize % URIS.len()]),
            5 => {
                // Delete: the member from its object, the element from its array.
                if let Some((last, parent)) = path.split_last() {
                    match (get_mut(&mut doc, parent), last) {
                        (Some(Value::Object(m)), Step::Key(k)) => {
                            m.remove(k);
                        }
                        (Some(Value::Array(a)), Step::Index(i)) if *i < a.len() => {
                            a.remove(*i);
                        }
                        _ => {}
                    }
                }
            }
            6 => {
                if let Value::Array(a) = target {
                    if let Some(first) = a.first().cloned() {
                        a.push(first);
                    }
                }
            }
            7 => {
                if let Some(v) = copied {
                    *target = v;
                }
            }
            8 => {
                if let Value::Object(m) = target {
                    let (key, value) = template(n as u8, n >> 8, f);
                    m.insert(key.into(), value);
                }
            }
            _ => {
                // A value of another type where a number, string or array is expected.
                *target = match n % 4 {
                    0 => Value::Null,
                    1 => json!(true),
                    2 => json!("1"),
                    _ => json!({}),
                };
            }
        }
    }
    serde_json::to_vec(&doc).unwrap_or_default()
}
