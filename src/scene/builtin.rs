//! Scenes shipped inside the binary, addressable by name wherever a scene path is accepted.
//! Their sources live in `assets/` (copied from the shared reference set; see assets/README.md).

use super::{load, load_from_slice, Scene, SceneError};
use std::path::Path;

pub struct BuiltinScene {
    pub name: &'static str,
    pub description: &'static str,
    bytes: &'static [u8],
}

pub const BUILTIN_SCENES: &[BuiltinScene] = &[
    BuiltinScene {
        name: "cornell-box",
        description:
            "the classic box: Lambertian walls, two boxes, a small one-sided ceiling light",
        bytes: include_bytes!("../../assets/cornell-box.gltf"),
    },
    BuiltinScene {
        name: "caustic-glass",
        description:
            "the box with a glass and a mirror sphere under a smaller, brighter light: caustics",
        bytes: include_bytes!("../../assets/caustic-glass.gltf"),
    },
];

pub const DEFAULT_SCENE: &str = "cornell-box";

pub fn names() -> Vec<&'static str> {
    BUILTIN_SCENES.iter().map(|s| s.name).collect()
}

/// Opens a built-in scene by name, else a file by path.
pub fn open(name_or_path: &str) -> Result<Scene, SceneError> {
    if let Some(s) = BUILTIN_SCENES.iter().find(|s| s.name == name_or_path) {
        return load_from_slice(s.name, s.bytes);
    }
    let path = Path::new(name_or_path);
    if !path.exists() {
        return Err(SceneError {
            file: path.to_path_buf(),
            message: format!(
                "no such file, and not a built-in scene (built-in: {})",
                names().join(", ")
            ),
        });
    }
    load(path)
}
