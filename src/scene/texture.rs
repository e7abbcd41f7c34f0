use crate::Color;
use glam::Vec2;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WrapMode {
    Repeat,
    MirroredRepeat,
    ClampToEdge,
}

/// A linear-RGB texture (sRGB-encoded sources are decoded at load), bilinearly filtered.
#[derive(Clone, Debug)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Color>,
    pub wrap_s: WrapMode,
    pub wrap_t: WrapMode,
}

impl Texture {
    /// Decodes 8-bit sRGB texels to linear (IEC 61966-2-1).
    pub fn from_srgb8(
        width: u32,
        height: u32,
        rgb: &[[u8; 3]],
        wrap: (WrapMode, WrapMode),
    ) -> Self {
        let lut: Vec<f32> = (0..256).map(|v| srgb_to_linear(v as f32 / 255.0)).collect();
        Texture {
            width,
            height,
            texels: rgb
                .iter()
                .map(|c| Color::new(lut[c[0] as usize], lut[c[1] as usize], lut[c[2] as usize]))
                .collect(),
            wrap_s: wrap.0,
            wrap_t: wrap.1,
        }
    }

    fn wrap(i: i64, n: u32, mode: WrapMode) -> usize {
        let n = n as i64;
        (match mode {
            WrapMode::Repeat => i.rem_euclid(n),
            WrapMode::ClampToEdge => i.clamp(0, n - 1),
            WrapMode::MirroredRepeat => {
                let p = i.rem_euclid(2 * n);
                if p < n {
                    p
                } else {
                    2 * n - 1 - p
                }
            }
        }) as usize
    }

    /// Bilinear lookup; glTF's uv has v pointing down the image.
    pub fn lookup(&self, uv: Vec2) -> Color {
        if self.texels.is_empty() || !uv.is_finite() {
            return Color::ONE;
        }
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let texel = |xi: i64, yi: i64| {
            let xs = Self::wrap(xi, self.width, self.wrap_s);
            let ys = Self::wrap(yi, self.height, self.wrap_t);
            self.texels[ys * self.width as usize + xs]
        };
        let top = texel(x0, y0) * (1.0 - fx) + texel(x0 + 1, y0) * fx;
        let bottom = texel(x0, y0 + 1) * (1.0 - fx) + texel(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_decode_and_wrap_modes() {
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(0.5) - 0.214).abs() < 1e-3);
        let t = Texture::from_srgb8(
            2,
            1,
            &[[0, 0, 0], [255, 255, 255]],
            (WrapMode::Repeat, WrapMode::ClampToEdge),
        );
        // Texel centres: u = 0.25 is black, u = 0.75 white; repeat makes u = 1.25 black again.
        assert!(t.lookup(Vec2::new(0.25, 0.5)).x < 1e-6);
        assert!((t.lookup(Vec2::new(0.75, 0.5)).x - 1.0).abs() < 1e-6);
        assert!(t.lookup(Vec2::new(1.25, 0.5)).x < 1e-6);
        assert_eq!(Texture::wrap(-1, 4, WrapMode::MirroredRepeat), 0);
        assert_eq!(Texture::wrap(4, 4, WrapMode::MirroredRepeat), 3);
        assert_eq!(Texture::wrap(-3, 4, WrapMode::ClampToEdge), 0);
    }
}
