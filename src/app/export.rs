//! Exports into a chosen folder, each written atomically (a temporary file renamed over the
//! target, see `image_io`), with names that say scene, integrator and spp. An existing file is
//! never replaced: a `-2`, `-3`… suffix keeps earlier exports.

use super::display::{tonemap, GpuImage, Mode, Tonemap};
use super::feed::Frame;
use crate::film::LayerImage;
use crate::image_io::{write_new_atomically, write_new_image};
use std::path::{Path, PathBuf};

/// A file-name-safe version of `s`: letters, digits, `.`, `_` and `-`; anything else `-`.
pub fn safe(s: &str) -> String {
    let out: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '_' || c == '-' {
                c
            } else {
                '-'
            }
        })
        .collect();
    out.trim_matches('-').to_string()
}

/// `cornell-box_mis_64spp`; parameters that differ from the defaults follow the integrator.
pub fn stem(scene: &str, integrator_label: &str, spp: u64) -> String {
    let scene = Path::new(scene)
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    format!(
        "{}_{}_{}spp",
        safe(&scene),
        safe(&integrator_label.replace(' ', "_")),
        spp
    )
}

/// `dir/stem.ext`, or `dir/stem-N.ext` for the first N that does not exist yet.
pub fn free_path(dir: &Path, stem: &str, ext: &str) -> PathBuf {
    let first = dir.join(format!("{stem}.{ext}"));
    if !first.exists() {
        return first;
    }
    (2..)
        .map(|n| dir.join(format!("{stem}-{n}.{ext}")))
        .find(|p| !p.exists())
        .unwrap_or(first)
}

fn check_dir(dir: &Path) -> Result<(), String> {
    if dir.is_dir() {
        Ok(())
    } else {
        Err(format!("export folder {} does not exist", dir.display()))
    }
}

/// The frame's pixels as the display shows them, at the image's own resolution.
pub fn displayed_rgba(frame: &Frame, t: &Tonemap) -> image::RgbaImage {
    let (w, h) = frame.size;
    let black = GpuImage {
        seq: 0,
        width: 1,
        height: 1,
        pixels: vec![[0.0; 4]],
    };
    let b = frame.b.as_deref().unwrap_or(&black);
    let t = if frame.b.is_none() {
        Tonemap {
            mode: Mode::Single,
            ..*t
        }
    } else {
        *t
    };
    let mut img = image::RgbaImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let px = tonemap(
                &t,
                x as f32 + 0.5,
                frame.a.fetch(x, y, (w, h)),
                b.fetch(x, y, (w, h)),
            );
            img.put_pixel(x, y, image::Rgba(px));
        }
    }
    img
}

fn write_png(path: &Path, img: &image::RgbaImage) -> Result<(), String> {
    let mut bytes = Vec::new();
    image::DynamicImage::ImageRgba8(img.clone())
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| format!("{}: cannot encode PNG: {e}", path.display()))?;
    write_new_atomically(path, &bytes).map_err(|e| e.to_string())
}

/// The screenshot: the displayed picture as a PNG.
pub fn screenshot(dir: &Path, stem: &str, frame: &Frame, t: &Tonemap) -> Result<PathBuf, String> {
    check_dir(dir)?;
    let path = free_path(dir, stem, "png");
    write_png(&path, &displayed_rgba(frame, t))?;
    Ok(path)
}

/// A linear EXR of one layer.
pub fn exr(dir: &Path, stem: &str, image: &LayerImage) -> Result<PathBuf, String> {
    check_dir(dir)?;
    let path = free_path(dir, stem, "exr");
    write_new_image(&path, image, 0.0).map_err(|e| e.to_string())?;
    Ok(path)
}

/// The comparison pair: A and B side by side in one display PNG (with the current exposure),
/// plus each one's linear EXR.
pub fn pair(
    dir: &Path,
    stems: (&str, &str),
    a: &LayerImage,
    b: &LayerImage,
    t: &Tonemap,
) -> Result<Vec<PathBuf>, String> {
    check_dir(dir)?;
    if (a.width, a.height) != (b.width, b.height) {
        return Err("A and B differ in size".into());
    }
    let single = Tonemap {
        mode: Mode::Single,
        ..*t
    };
    let gap = 8;
    let mut img =
        image::RgbaImage::from_pixel(a.width * 2 + gap, a.height, image::Rgba([28, 28, 30, 255]));
    for (i, side) in [a, b].into_iter().enumerate() {
        let ox = i as u32 * (a.width + gap);
        for y in 0..a.height {
            for x in 0..a.width {
                let c = side.get(x, y);
                img.put_pixel(
                    ox + x,
                    y,
                    image::Rgba(tonemap(&single, 0.0, [c.x, c.y, c.z, 1.0], [0.0; 4])),
                );
            }
        }
    }
    let png = free_path(dir, &format!("{}_vs_{}", stems.0, stems.1), "png");
    write_png(&png, &img)?;
    let ea = exr(dir, stems.0, a)?;
    let eb = exr(dir, stems.1, b)?;
    Ok(vec![png, ea, eb])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_safe_and_never_overwrite() {
        assert_eq!(
            stem("cornell-box", "mis heuristic=fixed:0.5", 64),
            "cornell-box_mis_heuristic-fixed-0.5_64spp"
        );
        assert_eq!(stem("/tmp/My Scene.gltf", "nee", 1), "My-Scene_nee_1spp");
        let dir = std::env::temp_dir().join(format!("bidirlab-export-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let img = LayerImage::new(2, 2);
        let a = exr(&dir, "x", &img).unwrap();
        let b = exr(&dir, "x", &img).unwrap();
        assert_eq!(a.file_name().unwrap(), "x.exr");
        assert_eq!(b.file_name().unwrap(), "x-2.exr");
        assert!(exr(&dir.join("missing"), "x", &img)
            .unwrap_err()
            .contains("does not exist"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
