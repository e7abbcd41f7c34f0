//! Text on an RGB buffer, with the bundled DejaVu Sans through `ab_glyph`: kerned, each glyph
//! at its own bearing, anti-aliased. (plotters' own `ab_glyph` text drops each glyph's left
//! bearing, which spaces letters unevenly, so the plots draw their text with this instead.)

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use std::sync::OnceLock;

const FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn font() -> Result<&'static FontRef<'static>, String> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).ok())
        .as_ref()
        .ok_or_else(|| "the bundled font DejaVuSans.ttf cannot be read".to_string())
}

/// Where `x` is on the text.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Anchor {
    Left,
    Center,
    Right,
}

/// An RGB8 image to draw on, row-major.
pub struct Canvas<'a> {
    pub buf: &'a mut [u8],
    pub width: u32,
    pub height: u32,
}

impl Canvas<'_> {
    /// Blends `color` over the pixel at (x, y) with coverage `a` (outside: nothing).
    #[inline]
    pub fn blend(&mut self, x: i64, y: i64, color: [u8; 3], a: f32) {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 || a <= 0.0 {
            return;
        }
        let a = a.min(1.0);
        let i = (y as usize * self.width as usize + x as usize) * 3;
        for (c, &v) in color.iter().enumerate() {
            let d = self.buf[i + c] as f32;
            self.buf[i + c] = (d + (v as f32 - d) * a).round() as u8;
        }
    }
}

/// The advance width of `text` at pixel height `size`.
pub fn text_width(text: &str, size: f32) -> Result<f32, String> {
    let f = font()?;
    let sf = f.as_scaled(PxScale::from(size));
    let mut w = 0.0;
    let mut prev = None;
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(p) = prev {
            w += sf.kern(p, id);
        }
        w += sf.h_advance(id);
        prev = Some(id);
    }
    Ok(w)
}

/// The distance from the baseline to the top of capitals, roughly, at pixel height `size`.
pub fn ascent(size: f32) -> Result<f32, String> {
    Ok(font()?.as_scaled(PxScale::from(size)).ascent() * 0.8)
}

/// How a piece of text looks and where it stands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Style {
    /// Pixel height of the font.
    pub size: f32,
    pub color: [u8; 3],
    pub anchor: Anchor,
    /// Runs upwards (rotated 90° counter-clockwise).
    pub vertical: bool,
}

impl Style {
    pub fn new(size: f32, anchor: Anchor) -> Self {
        Style {
            size,
            color: [0, 0, 0],
            anchor,
            vertical: false,
        }
    }
}

/// Draws `text` with its baseline at `baseline`, placed at `x` by the style's anchor. Vertical
/// text has `x` for its baseline and `baseline` for the point along it that the anchor names.
pub fn draw_text(
    canvas: &mut Canvas,
    text: &str,
    x: f32,
    baseline: f32,
    style: &Style,
) -> Result<(), String> {
    let Style {
        size,
        color,
        anchor,
        vertical,
    } = *style;
    let f = font()?;
    let sf = f.as_scaled(PxScale::from(size));
    let w = text_width(text, size)?;
    let start = match anchor {
        Anchor::Left => 0.0,
        Anchor::Center => -0.5 * w,
        Anchor::Right => -w,
    };
    let mut pen = start;
    let mut prev = None;
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(p) = prev {
            pen += sf.kern(p, id);
        }
        // Laid out along +x with the baseline at y = 0, then placed (and turned).
        let glyph = id.with_scale_and_position(PxScale::from(size), point(pen, 0.0));
        if let Some(outline) = f.outline_glyph(glyph) {
            let b = outline.px_bounds();
            outline.draw(|gx, gy, cov| {
                let (u, v) = (b.min.x + gx as f32, b.min.y + gy as f32);
                let (px, py) = if vertical {
                    (x + v, baseline - u)
                } else {
                    (x + u, baseline + v)
                };
                canvas.blend(px.floor() as i64, py.floor() as i64, color, cov);
            });
        }
        pen += sf.h_advance(id);
        prev = Some(id);
    }
    Ok(())
}

/// Draws `text` centred in the box from `x` of `width` pixels, shrinking it from `size` until
/// it fits (and cutting it short, with an ellipsis, if even 9 pixels is too wide).
pub fn fitted_text(
    canvas: &mut Canvas,
    text: &str,
    x: f32,
    baseline: f32,
    width: f32,
    size: f32,
    color: [u8; 3],
) -> Result<(), String> {
    let mut s = size;
    let mut t = text.to_string();
    while text_width(&t, s)? > width {
        if s > 9.0 {
            s -= 1.0;
        } else if t.chars().count() > 2 {
            let n = t.chars().count();
            t = t.chars().take(n - 2).collect::<String>() + "…";
        } else {
            break;
        }
    }
    let style = Style {
        color,
        ..Style::new(s, Anchor::Center)
    };
    draw_text(canvas, &t, x + 0.5 * width, baseline, &style)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_lands_where_anchored() {
        let (w, h) = (120u32, 40u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let mut c = Canvas {
                buf: &mut buf,
                width: w,
                height: h,
            };
            draw_text(
                &mut c,
                "relMSE",
                60.0,
                25.0,
                &Style::new(16.0, Anchor::Center),
            )
            .unwrap();
            // Drawing off the canvas is clipped, not a panic.
            let up = Style {
                vertical: true,
                ..Style::new(16.0, Anchor::Left)
            };
            draw_text(&mut c, "x", -50.0, 500.0, &up).unwrap();
        }
        let inked: Vec<(u32, u32)> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| buf[((y * w + x) * 3) as usize] < 128)
            .collect();
        assert!(!inked.is_empty());
        let (x0, x1) = (
            inked.iter().map(|p| p.0).min().unwrap(),
            inked.iter().map(|p| p.0).max().unwrap(),
        );
        let (y0, y1) = (
            inked.iter().map(|p| p.1).min().unwrap(),
            inked.iter().map(|p| p.1).max().unwrap(),
        );
        let width = text_width("relMSE", 16.0).unwrap();
        assert!(
            ((x0 + x1) as f32 / 2.0 - 60.0).abs() < 3.0,
            "centred: {x0}..{x1}"
        );
        assert!(((x1 - x0) as f32 - width).abs() < 4.0);
        assert!(y1 <= 25 && y0 >= 10, "above the baseline: {y0}..{y1}");
    }
}
