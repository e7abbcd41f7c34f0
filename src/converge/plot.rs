//! The pictures of a convergence run: the log-log error plot and the equal-time image strip.
//!
//! Drawn with plotters into an RGB buffer and written as PNG by [`crate::image_io`]. Text uses
//! the DejaVu Sans font bundled in `assets/fonts` (its licence beside it) through plotters'
//! `ab_glyph` backend, so no system font library is needed.

use super::{Curve, Fit};
use crate::film::LayerImage;
use crate::image_io::{to_display_rgba8, write_atomically};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::OnceLock;

const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Registers the bundled font with plotters (once per process).
fn font_ready() -> Result<(), String> {
    static READY: OnceLock<Result<(), String>> = OnceLock::new();
    READY
        .get_or_init(|| {
            plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
                .map_err(|_| "the bundled font DejaVuSans.ttf cannot be read".to_string())
        })
        .clone()
}

/// The Tableau 10 colours: distinct, and readable on white.
const PALETTE: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// The colour of curve number `i`, the same in the plot and anywhere else that names it.
pub fn curve_color(i: usize) -> RGBColor {
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    RGBColor(r, g, b)
}

fn draw_err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    format!("cannot draw: {e}")
}

/// A number for a log axis: plain where short, else scientific (`3e-4`).
pub fn axis_number(v: f64) -> String {
    if !v.is_finite() || v <= 0.0 {
        return String::new();
    }
    if (1e-2..1e4).contains(&v) {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        let e = v.log10().floor();
        let m = v / 10f64.powf(e);
        if (m - 1.0).abs() < 1e-6 {
            format!("1e{e}")
        } else {
            format!("{m:.0}e{e}")
        }
    }
}

fn encode_png(path: &Path, buf: Vec<u8>, w: u32, h: u32) -> Result<(), String> {
    let img = image::RgbImage::from_raw(w, h, buf).ok_or("plot buffer does not match its size")?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    // Best compression: these files are committed with the report.
    let encoder = image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Best,
        image::codecs::png::FilterType::Adaptive,
    );
    img.write_with_encoder(encoder)
        .map_err(|e| format!("{}: cannot encode PNG: {e}", path.display()))?;
    write_atomically(path, bytes.get_ref()).map_err(|e| e.to_string())
}

/// The plot's range over all usable points, widened a little, as powers-of-ten friendly bounds.
fn log_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| *v > 0.0 && v.is_finite())
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !(lo.is_finite() && hi > 0.0) {
        return None;
    }
    let (lo, hi) = if hi / lo < 1.5 {
        (lo / 1.5, hi * 1.5)
    } else {
        (lo, hi)
    };
    Some((lo / 1.25, hi * 1.25))
}

/// Writes the log-log plot of relMSE against render seconds: one line (with its checkpoints
/// marked) per curve, a legend with each fitted slope, a grey slope −1 guide and the common
/// target relMSE as a dotted line.
pub fn convergence_png(
    path: &Path,
    title: &str,
    curves: &[&Curve],
    target: Option<f64>,
    size: (u32, u32),
) -> Result<(), String> {
    font_ready()?;
    let (w, h) = size;
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    let xr = log_range(curves.iter().flat_map(|c| c.points().map(|p| p.0)));
    let yr = log_range(
        curves
            .iter()
            .flat_map(|c| c.points().map(|p| p.1))
            .chain(target),
    );
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (Some((x0, x1)), Some((y0, y1))) = (xr, yr) else {
            root.draw(&Text::new(
                "no checkpoint to plot",
                (20, 20),
                (FAMILY, 18).into_font().color(&BLACK),
            ))
            .map_err(draw_err)?;
            root.present().map_err(draw_err)?;
            drop(root);
            return encode_png(path, buf, w, h);
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FAMILY, 20).into_font())
            .margin(14)
            .margin_right(24)
            .x_label_area_size(46)
            .y_label_area_size(64)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("render time (seconds, log scale)")
            .y_desc("relMSE (log scale)")
            .x_label_formatter(&|v| axis_number(*v))
            .y_label_formatter(&|v| axis_number(*v))
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 15))
            .max_light_lines(4)
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()
            .map_err(draw_err)?;

        if let Some(t) = target {
            let style = ShapeStyle::from(&RGBColor(90, 90, 90)).stroke_width(1);
            chart
                .draw_series(DashedLineSeries::new([(x0, t), (x1, t)], 3, 4, style))
                .map_err(draw_err)?
                .label(format!("common relMSE {t:.2e}"))
                .legend(move |(x, y)| DashedPathElement::new([(x, y), (x + 22, y)], 3, 3, style));
        }
        // Slope −1 guide through the lowest final point, halved so that it sits below the curves.
        if let Some((tl, el)) = curves
            .iter()
            .filter_map(|c| c.points().last())
            .min_by(|a, b| a.1.partial_cmp(&b.1).unwrap_or(std::cmp::Ordering::Equal))
        {
            let guide = |t: f64| 0.5 * el * tl / t;
            let pts: Vec<(f64, f64)> = (0..=40)
                .map(|i| x0 * (x1 / x0).powf(i as f64 / 40.0))
                .map(|t| (t, guide(t)))
                .filter(|&(_, e)| e >= y0 && e <= y1)
                .collect();
            if pts.len() >= 2 {
                let style = ShapeStyle::from(&RGBColor(160, 160, 160)).stroke_width(2);
                chart
                    .draw_series(DashedLineSeries::new(pts, 8, 6, style))
                    .map_err(draw_err)?
                    .label("slope −1 (error all variance)")
                    .legend(move |(x, y)| {
                        DashedPathElement::new([(x, y), (x + 22, y)], 6, 4, style)
                    });
            }
        }
        for (i, c) in curves.iter().enumerate() {
            let color = curve_color(i);
            let pts: Vec<(f64, f64)> = c.points().collect();
            let label = match c.fit() {
                Some(Fit { slope, .. }) => format!("{}  (slope {slope:.2})", c.label),
                None => c.label.clone(),
            };
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(draw_err)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 22, y)], color.stroke_width(3))
                });
            let marker = i % 3;
            chart
                .draw_series(pts.iter().map(|&p| -> DynElement<_, _> {
                    match marker {
                        0 => Circle::new(p, 3, color.filled()).into_dyn(),
                        1 => TriangleMarker::new(p, 4, color.filled()).into_dyn(),
                        _ => Cross::new(p, 4, color.stroke_width(2)).into_dyn(),
                    }
                }))
                .map_err(draw_err)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(150, 150, 150))
            .label_font((FAMILY, 14))
            .margin(10)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    encode_png(path, buf, w, h)
}

/// One tile of the equal-time strip.
pub struct Tile<'a> {
    pub image: &'a LayerImage,
    /// First line under the image (the integrator's label).
    pub title: String,
    /// Second line (its relMSE and spp).
    pub detail: String,
}

/// Draws `text` in the box from `x` of `width` pixels at `y`, shrinking the font until it fits
/// (and cutting it short, with an ellipsis, if even the smallest size does not).
fn fitted_text(
    area: &DrawingArea<BitMapBackend, Shift>,
    text: &str,
    x: i32,
    y: i32,
    width: u32,
    size: u32,
    color: RGBColor,
) -> Result<(), String> {
    let mut s = size;
    let mut text = text.to_string();
    loop {
        let font = (FAMILY, s).into_font().color(&color);
        let (tw, _) = area.estimate_text_size(&text, &font).map_err(draw_err)?;
        if tw <= width || (s <= 9 && text.chars().count() <= 2) {
            let x = x + (width.saturating_sub(tw) / 2) as i32;
            return area.draw(&Text::new(text, (x, y), font)).map_err(draw_err);
        }
        if s > 9 {
            s -= 1;
        } else {
            let n = text.chars().count();
            text = text.chars().take(n.saturating_sub(2)).collect::<String>() + "…";
        }
    }
}

/// Writes the equal-time strip: the tiles side by side (scaled up by a whole factor when they
/// are too small to label), each with its two lines of text under it, and a title above.
/// Images go through the display mapping of `SCENES.md` at `exposure` stops.
pub fn strip_png(path: &Path, title: &str, tiles: &[Tile], exposure: f32) -> Result<(), String> {
    font_ready()?;
    let Some(first) = tiles.first() else {
        return Err("no image for the equal-time strip".into());
    };
    let (iw, ih) = (first.image.width, first.image.height);
    if tiles
        .iter()
        .any(|t| (t.image.width, t.image.height) != (iw, ih))
    {
        return Err("the strip's images differ in size".into());
    }
    let scale = 160u32.div_ceil(iw).clamp(1, 8);
    let (tw, th) = (iw * scale, ih * scale);
    let (gap, top, below) = (8u32, 34u32, 46u32);
    let w64 = gap as u64 + tiles.len() as u64 * (tw + gap) as u64;
    let h64 = (top + th + below) as u64;
    if w64 * h64 > 1 << 28 {
        return Err(format!(
            "the equal-time strip would be {w64}×{h64} pixels: too large"
        ));
    }
    let (w, h) = (w64 as u32, h64 as u32);
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    for (i, t) in tiles.iter().enumerate() {
        let rgba = to_display_rgba8(t.image, exposure);
        let x0 = gap + i as u32 * (tw + gap);
        for y in 0..th {
            for x in 0..tw {
                let s = ((y / scale) as usize * iw as usize + (x / scale) as usize) * 4;
                let d = ((top + y) as usize * w as usize + (x0 + x) as usize) * 3;
                buf[d..d + 3].copy_from_slice(&rgba[s..s + 3]);
            }
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        fitted_text(&root, title, 0, 8, w, 17, BLACK)?;
        for (i, t) in tiles.iter().enumerate() {
            let x0 = (gap + i as u32 * (tw + gap)) as i32;
            let y0 = (top + th) as i32;
            fitted_text(&root, &t.title, x0, y0 + 5, tw, 15, BLACK)?;
            fitted_text(&root, &t.detail, x0, y0 + 25, tw, 13, RGBColor(70, 70, 70))?;
        }
        root.present().map_err(draw_err)?;
    }
    encode_png(path, buf, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_numbers_read_well() {
        assert_eq!(axis_number(0.5), "0.5");
        assert_eq!(axis_number(2.0), "2");
        assert_eq!(axis_number(0.001), "1e-3");
        assert_eq!(axis_number(0.0003), "3e-4");
        assert_eq!(axis_number(0.0), "");
        assert_eq!(axis_number(f64::NAN), "");
    }
}
