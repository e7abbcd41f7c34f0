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
    /// The image's alpha channel (linear, as glTF stores it), or empty when it has none.
    pub alpha: Vec<f32>,
    pub wrap_s: WrapMode,
    pub wrap_t: WrapMode,
}

/// `KHR_texture_transform`: uv' = T · R · S · (u, v, 1), the extension's matrices (its GLSL
/// builds them with column-major `mat3` constructors): T translates by `offset`,
/// R = [[cos r, −sin r], [sin r, cos r]] turns the uv counter-clockwise by r (the image turns
/// clockwise), S = diag(scale). Stored as the two rows of the 2×3 product.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    pub rows: [[f32; 3]; 2],
}

impl UvTransform {
    pub fn new(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> Self {
        let (sin, cos) = rotation.sin_cos();
        UvTransform {
            rows: [
                [cos * scale[0], -sin * scale[1], offset[0]],
                [sin * scale[0], cos * scale[1], offset[1]],
            ],
        }
    }

    #[inline]
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let [a, b] = self.rows;
        Vec2::new(
            a[0] * uv.x + a[1] * uv.y + a[2],
            b[0] * uv.x + b[1] * uv.y + b[2],
        )
    }
}

/// A material's use of a texture (glTF's textureInfo): which texture, and the transform of
/// the material's texture coordinate before the lookup.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureRef {
    pub texture: u32,
    pub transform: Option<UvTransform>,
}

impl TextureRef {
    pub fn plain(texture: u32) -> Self {
        TextureRef {
            texture,
            transform: None,
        }
    }

    /// The texture coordinate to look up for the surface's `uv`.
    #[inline]
    pub fn uv(&self, uv: Vec2) -> Vec2 {
        match &self.transform {
            Some(t) => t.apply(uv),
            None => uv,
        }
    }

    /// The texel colour at the surface's `uv`.
    #[inline]
    pub fn color(&self, uv: Vec2, textures: &[Texture]) -> Color {
        textures[self.texture as usize].lookup(self.uv(uv))
    }

    /// The texel alpha at the surface's `uv` (1 where the image has no alpha channel).
    #[inline]
    pub fn alpha(&self, uv: Vec2, textures: &[Texture]) -> f32 {
        textures[self.texture as usize].lookup_alpha(self.uv(uv))
    }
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
            alpha: Vec::new(),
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
        self.bilinear(uv, |i| self.texels[i])
    }

    /// Bilinear lookup of the alpha channel; 1 (opaque) where the image has none.
    pub fn lookup_alpha(&self, uv: Vec2) -> f32 {
        if self.alpha.is_empty() || !uv.is_finite() {
            return 1.0;
        }
        self.bilinear(uv, |i| self.alpha[i])
    }

    /// The bilinear blend of `texel(index)` around `uv`, with the wrap modes.
    #[inline]
    fn bilinear<T>(&self, uv: Vec2, texel: impl Fn(usize) -> T) -> T
    where
        T: std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
    {
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let at = |xi: i64, yi: i64| {
            let xs = Self::wrap(xi, self.width, self.wrap_s);
            let ys = Self::wrap(yi, self.height, self.wrap_t);
            texel(ys * self.width as usize + xs)
        };
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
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
        assert_eq!(
            t.lookup_alpha(Vec2::new(0.25, 0.5)),
            1.0,
            "no alpha channel: opaque"
        );
    }

    /// Worked by hand from the extension's matrices: scale (2, 3), then a quarter turn
    /// counter-clockwise, then offset (0.5, 0): uv (1, 0) → (2, 0) → (0, 2) → (0.5, 2), and
    /// (0, 1) → (0, 3) → (−3, 0) → (−2.5, 0).
    #[test]
    fn texture_transform_is_offset_rotation_scale() {
        let t = UvTransform::new([0.5, 0.0], std::f32::consts::FRAC_PI_2, [2.0, 3.0]);
        assert!((t.apply(Vec2::new(1.0, 0.0)) - Vec2::new(0.5, 2.0)).length() < 1e-6);
        assert!((t.apply(Vec2::new(0.0, 1.0)) - Vec2::new(-2.5, 0.0)).length() < 1e-6);
        let id = UvTransform::new([0.0; 2], 0.0, [1.0; 2]);
        assert_eq!(id.apply(Vec2::new(0.3, 0.7)), Vec2::new(0.3, 0.7));
    }
}
