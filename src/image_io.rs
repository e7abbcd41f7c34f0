//! Image files: linear OpenEXR (float32 RGB) and display PNG (exposure, then the sRGB curve,
//! clamped, 8 bits), chosen by extension. Writes go to a temporary file beside the target that
//! is renamed over it once complete, so a failed or interrupted export never leaves a broken
//! file nor destroys the previous one.

use crate::film::LayerImage;
use crate::scene::LoadLimits;
use crate::Color;
use std::path::{Path, PathBuf};

#[derive(Debug)]
pub struct ImageError {
    pub file: PathBuf,
    pub message: String,
}

impl std::fmt::Display for ImageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.file.display(), self.message)
    }
}

impl std::error::Error for ImageError {}

fn err(file: &Path, message: impl Into<String>) -> ImageError {
    ImageError {
        file: file.to_path_buf(),
        message: message.into(),
    }
}

/// The sRGB transfer curve (IEC 61966-2-1) of a linear value.
#[inline]
pub fn linear_to_srgb(v: f32) -> f32 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// The display mapping of `SCENES.md`: × 2^exposure, sRGB curve, clamp, 8 bits.
pub fn to_display_rgba8(image: &LayerImage, exposure: f32) -> Vec<u8> {
    let scale = exposure.exp2();
    let mut out = Vec::with_capacity(image.pixels.len() * 4);
    for c in &image.pixels {
        for v in [c.x, c.y, c.z] {
            let v = if v.is_finite() { v * scale } else { 0.0 };
            out.push((linear_to_srgb(v.max(0.0)).clamp(0.0, 1.0) * 255.0 + 0.5) as u8);
        }
        out.push(255);
    }
    out
}

/// Luminance of linear Rec. 709 RGB (ITU-R BT.709 weights).
#[inline]
pub fn luminance(c: Color) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// The mid grey that [`auto_exposure`] puts the image's key at (Reinhard et al. 2002's 0.18).
pub const MID_GREY: f32 = 0.18;

/// Automatic exposure, in stops: the one that puts the image's log-average luminance (the
/// geometric mean, Reinhard et al. 2002, "Photographic Tone Reproduction", eq. 1) at
/// [`MID_GREY`]. Black and non-finite pixels are left out of the mean (a black background
/// says nothing about how bright the scene is, and one zero would drag the geometric mean to
/// zero); an image with no lit pixel gets 0. Real files come in any units (lux, W, candela
/// over millimetres): this brings each to a viewable image, and it is what `render
/// --exposure auto` applies.
pub fn auto_exposure(image: &LayerImage) -> f32 {
    let (mut sum, mut n) = (0.0f64, 0u64);
    for c in &image.pixels {
        let y = luminance(*c);
        if y > 0.0 && y.is_finite() {
            sum += (y as f64).ln();
            n += 1;
        }
    }
    if n == 0 {
        return 0.0;
    }
    let key = (sum / n as f64).exp();
    ((MID_GREY as f64 / key).log2() as f32).clamp(-64.0, 64.0)
}

enum Format {
    Exr,
    Png,
}

fn format_of(path: &Path) -> Result<Format, ImageError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("exr") => Ok(Format::Exr),
        Some("png") => Ok(Format::Png),
        _ => Err(err(
            path,
            "unknown image type: use .exr (linear) or .png (display)",
        )),
    }
}

/// Writes `image` as linear EXR or display PNG (with `exposure` stops), atomically.
pub fn write_image(path: &Path, image: &LayerImage, exposure: f32) -> Result<(), ImageError> {
    let bytes = encode(path, image, exposure, format_of(path)?)?;
    write_via_temporary(path, &bytes, true)
}

/// [`write_image`] to a name that must not exist yet ([`write_new_atomically`]).
pub fn write_new_image(path: &Path, image: &LayerImage, exposure: f32) -> Result<(), ImageError> {
    let bytes = encode(path, image, exposure, format_of(path)?)?;
    write_via_temporary(path, &bytes, false)
}

fn encode(
    path: &Path,
    image: &LayerImage,
    exposure: f32,
    format: Format,
) -> Result<Vec<u8>, ImageError> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    match format {
        Format::Exr => {
            let data: Vec<f32> = image
                .pixels
                .iter()
                .flat_map(|c| {
                    let c = if c.is_finite() { *c } else { Color::ZERO };
                    [c.x, c.y, c.z]
                })
                .collect();
            let buf =
                image::ImageBuffer::<image::Rgb<f32>, _>::from_raw(image.width, image.height, data)
                    .ok_or_else(|| err(path, "image data does not match its size"))?;
            image::DynamicImage::ImageRgb32F(buf)
                .write_to(&mut bytes, image::ImageFormat::OpenExr)
                .map_err(|e| err(path, format!("cannot encode EXR: {e}")))?;
        }
        Format::Png => {
            let rgba = to_display_rgba8(image, exposure);
            let buf = image::RgbaImage::from_raw(image.width, image.height, rgba)
                .ok_or_else(|| err(path, "image data does not match its size"))?;
            image::DynamicImage::ImageRgba8(buf)
                .to_rgb8()
                .write_to(&mut bytes, image::ImageFormat::Png)
                .map_err(|e| err(path, format!("cannot encode PNG: {e}")))?;
        }
    }
    Ok(bytes.into_inner())
}

/// Writes `bytes` to a temporary sibling, syncs it, then renames it over `path`: a reader
/// sees the old file or the new one, never part of one, and a failed write (a full disk, a
/// read-only folder) leaves the old file as it was and no temporary behind.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    write_via_temporary(path, bytes, true)
}

/// [`write_atomically`] to a name that must not exist yet: an existing file is never replaced,
/// even one that appears between choosing the name and writing (the viewer's exports).
pub fn write_new_atomically(path: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    write_via_temporary(path, bytes, false)
}

fn write_via_temporary(path: &Path, bytes: &[u8], replace: bool) -> Result<(), ImageError> {
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(err(
            path,
            format!("the folder {} does not exist", dir.display()),
        ));
    }
    let name = path
        .file_name()
        .ok_or_else(|| err(path, "not a file name"))?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        if replace {
            return std::fs::rename(&tmp, path);
        }
        // A hard link fails where the name exists, atomically; rename would replace it.
        // Filesystems without hard links fall back to a check before the rename.
        match std::fs::hard_link(&tmp, path) {
            Ok(()) => std::fs::remove_file(&tmp),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(e),
            Err(_) if path.exists() => Err(std::io::ErrorKind::AlreadyExists.into()),
            Err(_) => std::fs::rename(&tmp, path),
        }
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            err(path, "already exists (it was left as it is)")
        } else {
            err(path, format!("cannot write: {e}"))
        }
    })
}

/// Reads a linear EXR (or any format the image crate knows, converted to linear float as is),
/// within the default [`LoadLimits`]: its size and its header's dimensions are checked before
/// it is read or decoded.
pub fn read_image(path: &Path) -> Result<LayerImage, ImageError> {
    read_image_with(path, &LoadLimits::default())
}

/// [`read_image`] within `limits`.
pub fn read_image_with(path: &Path, limits: &LoadLimits) -> Result<LayerImage, ImageError> {
    let size = std::fs::metadata(path)
        .map_err(|e| err(path, format!("cannot read image: {e}")))?
        .len();
    limits
        .check_bytes("the file", size)
        .map_err(|e| err(path, e))?;
    let bytes = std::fs::read(path).map_err(|e| err(path, format!("cannot read image: {e}")))?;
    read_image_bytes(path, &bytes, limits)
}

/// [`read_image`] of a file's bytes already in memory; `file` names it in errors.
pub fn read_image_bytes(
    file: &Path,
    bytes: &[u8],
    limits: &LoadLimits,
) -> Result<LayerImage, ImageError> {
    let img = decode_limited(bytes, "the image", limits, 0).map_err(|e| err(file, e))?;
    let rgb = img.to_rgb32f();
    Ok(LayerImage {
        width: rgb.width(),
        height: rgb.height(),
        pixels: rgb.pixels().map(|p| Color::new(p[0], p[1], p[2])).collect(),
    })
}

fn reader<'a>(
    bytes: &'a [u8],
    what: &str,
) -> Result<image::ImageReader<std::io::Cursor<&'a [u8]>>, String> {
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| format!("{what} cannot be read: {e}"))?;
    use image::ImageFormat::{Jpeg, OpenExr, Png};
    match reader.format() {
        Some(Png | Jpeg | OpenExr) => Ok(reader),
        Some(other) => Err(format!(
            "{what} is not a PNG, JPEG or EXR image (its bytes are {other:?})"
        )),
        None => Err(format!(
            "{what} is not a PNG, JPEG or EXR image (unknown format)"
        )),
    }
}

/// An encoded image's dimensions from its header, checked against the size limit (the pixel
/// budget is [`decode_limited`]'s, which knows what earlier textures took).
pub fn decode_header(bytes: &[u8], what: &str, limits: &LoadLimits) -> Result<(u32, u32), String> {
    let dims = reader(bytes, what)?
        .into_dimensions()
        .map_err(|e| format!("{what} cannot be decoded: {e}"))?;
    limits.check_image(what, dims, 0)?;
    Ok(dims)
}

/// Decodes an encoded image (PNG, JPEG or EXR, told by its first bytes) once its header's
/// dimensions pass `limits` (with `used` texels already taken; see [`LoadLimits::check_image`]),
/// so a small file claiming a huge size (a decompression bomb) is refused before any pixel is
/// allocated. The decoder's own allocation limit is set to what those dimensions need, as a
/// second guard for decoders that allocate by other header fields. `what` names the image.
pub fn decode_limited(
    bytes: &[u8],
    what: &str,
    limits: &LoadLimits,
    used: u64,
) -> Result<image::DynamicImage, String> {
    let dims = decode_header(bytes, what, limits)?;
    limits.check_image(what, dims, used)?;
    let mut reader = reader(bytes, what)?;
    let mut decoder_limits = image::Limits::default();
    decoder_limits.max_image_width = Some(dims.0);
    decoder_limits.max_image_height = Some(dims.1);
    // The largest decoded layout (4 channels of 32-bit floats), with room for a decoder's
    // working rows; at least the image crate's default so small images never hit it.
    let needed = dims.0 as u64 * dims.1 as u64 * 16 + (1 << 20);
    decoder_limits.max_alloc = Some(needed.max(512 << 20));
    reader.limits(decoder_limits);
    reader
        .decode()
        .map_err(|e| format!("{what} cannot be decoded: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_round_trips_and_png_is_display_mapped() {
        let dir = std::env::temp_dir().join(format!("bidirlab-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut img = LayerImage::new(3, 2);
        img.pixels[1] = Color::new(0.25, 1.5, 1e4);
        img.pixels[4] = Color::new(f32::NAN, 0.0, 0.0);
        let exr = dir.join("a.exr");
        write_image(&exr, &img, 0.0).unwrap();
        let back = read_image(&exr).unwrap();
        assert_eq!(back.pixels[1], img.pixels[1]);
        assert_eq!(back.pixels[4], Color::ZERO, "no NaN is ever written");
        let png = dir.join("a.png");
        write_image(&png, &img, 1.0).unwrap();
        let p = image::open(&png).unwrap().to_rgb8();
        // 0.25 × 2¹ = 0.5 → sRGB 0.735 → 188.
        assert_eq!(p.get_pixel(1, 0)[0], 188);
        assert!(write_image(&dir.join("a.tiff"), &img, 0.0).is_err());
        let e = write_image(&dir.join("missing/a.png"), &img, 0.0).unwrap_err();
        assert!(e.to_string().contains("does not exist"));
        // No temporary file is left behind.
        let leftovers = std::fs::read_dir(&dir).unwrap().filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".tmp")
        });
        assert_eq!(leftovers.count(), 0);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Two pixels of luminance 0.02 and 0.08 (geometric mean 0.04) and a black one: the
    /// exposure brings 0.04 to 0.18, log2(4.5) stops; scaling the image by 2^10 (other units)
    /// takes 10 stops off it; a black image keeps exposure 0.
    #[test]
    fn auto_exposure_puts_the_log_average_at_mid_grey() {
        let mut img = LayerImage::new(3, 1);
        img.pixels = vec![Color::splat(0.02), Color::splat(0.08), Color::ZERO];
        let e = auto_exposure(&img);
        assert!((e - 4.5f32.log2()).abs() < 1e-5, "{e}");
        for p in &mut img.pixels {
            *p *= 1024.0;
        }
        assert!((auto_exposure(&img) - (4.5f32.log2() - 10.0)).abs() < 1e-4);
        assert_eq!(auto_exposure(&LayerImage::new(2, 2)), 0.0);
        img.pixels[2] = Color::splat(f32::NAN);
        assert!(auto_exposure(&img).is_finite());
    }
}
