//! Scenes shipped inside the binary, addressable by name wherever a scene path is accepted.
//! Their sources live in `assets/` (what each is, where it comes from and how it is made:
//! assets/README.md). Each file states its purpose in one sentence, its top-level
//! `extras.purpose`; the table's `description` is that sentence (a test holds them equal).

use super::{load_from_slice_with, load_with, LoadOptions, Scene, SceneError};
use std::path::Path;

pub struct BuiltinScene {
    pub name: &'static str,
    pub description: &'static str,
    bytes: &'static [u8],
    /// Where the scene's point lies in parts that `bidirlab report` scores one by one: the
    /// prefix of the names of the materials whose pixels (seen first through their centres)
    /// make a part each. None: the report scores the whole image only.
    pub parts: Option<&'static str>,
}

pub const BUILTIN_SCENES: &[BuiltinScene] = &[
    BuiltinScene {
        name: "cornell-box",
        description: "The classic Cornell box, Lambertian walls and two boxes under a small one-sided ceiling light: every path is diffuse and the light is small, so connecting to the light (next event estimation) beats waiting to hit it by a wide margin, and every integrator must converge to the same image.",
        bytes: include_bytes!("../../assets/cornell-box.gltf"),
        parts: None,
    },
    BuiltinScene {
        name: "caustic-glass",
        description: "The Cornell box with a glass and a mirror sphere under a smaller, brighter light: the caustics they throw on the floor and walls are found by camera paths only when a BSDF-sampled ray happens to hit the light, by light paths easily, and light tracing cannot see what lies behind the glass or in the mirror.",
        bytes: include_bytes!("../../assets/caustic-glass.gltf"),
        parts: None,
    },
    BuiltinScene {
        name: "veach-mis",
        description: "Veach's multiple importance sampling scene: four GGX plates of decreasing roughness reflect four spherical lights of equal power whose radii span a factor of 64, so BSDF sampling wins where a sharp plate reflects a large light, light sampling where a rough plate reflects a small one, and MIS wins everywhere.",
        bytes: include_bytes!("../../assets/veach-mis.gltf"),
        parts: Some("plate_"),
    },
    BuiltinScene {
        name: "door",
        description: "A closed room lit only through a door left ajar from a lit room next to it: all light arrives after diffuse bounces through a 9 cm gap, which camera paths find rarely and light paths easily, so light tracing and virtual point lights win; BDPT, joining every pair of vertices of its long sub-paths, pays for all of them and gains little over the path tracer, and VCM's merges add only their cost on diffuse walls.",
        bytes: include_bytes!("../../assets/door.gltf"),
        parts: None,
    },
    BuiltinScene {
        name: "lamp-caustic",
        description: "A point light (a delta light: no camera path can hit it) over a diffuse table with a glass sphere and a mirror ring: their caustics on the table only light-started paths render, and the caustics seen through the glass (specular-diffuse-specular) only merging renders.",
        bytes: include_bytes!("../../assets/lamp-caustic.gltf"),
        parts: None,
    },
    BuiltinScene {
        name: "glossy-corner",
        description: "GGX and Lambertian surfaces meeting at corners right next to an area light: where virtual point lights splotch and clamping them darkens the corners, and where photon mapping blurs contact shadows and glossy reflections.",
        bytes: include_bytes!("../../assets/glossy-corner.gltf"),
        parts: None,
    },
];

pub const DEFAULT_SCENE: &str = "cornell-box";

/// The purpose of built-in scene `name` (its description), or "" for an unknown name.
pub fn description(name: &str) -> &'static str {
    BUILTIN_SCENES
        .iter()
        .find(|s| s.name == name)
        .map_or("", |s| s.description)
}

pub fn names() -> Vec<&'static str> {
    BUILTIN_SCENES.iter().map(|s| s.name).collect()
}

/// Opens a built-in scene by name, else a file by path.
pub fn open(name_or_path: &str) -> Result<Scene, SceneError> {
    open_with(name_or_path, &LoadOptions::default())
}

/// [`open`] with load options (e.g. a camera by name).
pub fn open_with(name_or_path: &str, options: &LoadOptions) -> Result<Scene, SceneError> {
    if let Some(s) = BUILTIN_SCENES.iter().find(|s| s.name == name_or_path) {
        return load_from_slice_with(s.name, s.bytes, options);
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
    load_with(path, options)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every built-in scene loads, and its description is its file's `extras.purpose`: one
    /// sentence, so the scene list, `info` and the report say what the file says.
    #[test]
    fn builtin_scenes_load_and_state_their_purpose() {
        for s in BUILTIN_SCENES {
            let scene = open(s.name).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(scene.purpose.as_deref(), Some(s.description), "{}", s.name);
            assert!(s.description.ends_with('.'), "{}: one sentence", s.name);
            assert_eq!(description(s.name), s.description);
        }
        assert_eq!(description("no-such-scene"), "");
    }
}
