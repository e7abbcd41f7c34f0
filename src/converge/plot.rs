//! The pictures of a convergence run: the log-log error plot and the equal-time image strip.
//!
//! Lines and markers are drawn with plotters into an RGB buffer; text (title, ticks, legend,
//! labels) with [`super::text`] and the DejaVu Sans font bundled in `assets/fonts` (its licence
//! beside it), so no system font library is needed. The PNGs are written by the image crate.

use super::text::{ascent, draw_text, fitted_text, text_width, Anchor, Canvas, Style};
use super::{Curve, Fit};
use crate::film::LayerImage;
use crate::image_io::{to_display_rgba8, write_atomically};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::Path;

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

/// Tick values of a log axis from `lo` to `hi`: (value, is a power of ten, is labelled).
/// Powers of ten are labelled; when fewer than three fall in the range, the 2× and 5× too.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<(f64, bool, bool)> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mut t = Vec::new();
    for k in k0..=k1 {
        for m in 1..=9 {
            let v = m as f64 * 10f64.powi(k);
            if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                t.push((v, m == 1, m == 1));
            }
        }
    }
    if t.iter().filter(|x| x.1).count() < 3 {
        for x in t.iter_mut() {
            let m = (x.0 / 10f64.powf(x.0.log10().floor())).round();
            x.2 = x.1 || m == 2.0 || m == 5.0;
        }
    }
    t
}

/// A piece of text to draw once plotters has let go of the buffer.
struct Label {
    text: String,
    x: f32,
    y: f32,
    style: Style,
}

impl Label {
    fn new(text: impl Into<String>, x: f32, y: f32, size: f32, anchor: Anchor) -> Self {
        Label {
            text: text.into(),
            x,
            y,
            style: Style::new(size, anchor),
        }
    }
}

/// What a legend line looks like.
enum Key {
    Line(RGBColor, usize),
    Dashed(RGBColor, u32),
}

fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: (i32, i32),
    color: RGBColor,
    kind: usize,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    match kind % 3 {
        0 => area.draw(&Circle::new(p, 3, color.filled())),
        1 => area.draw(&TriangleMarker::new(p, 4, color.filled())),
        _ => area.draw(&Cross::new(p, 4, color.stroke_width(2))),
    }
    .map_err(draw_err)
}

/// `-1.04` with a true minus sign.
fn signed(v: f64) -> String {
    let s = format!("{v:.2}");
    match s.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => s,
    }
}

/// Writes the log-log plot of relMSE against render seconds: one line (with its checkpoints
/// marked) per curve, a legend with each fitted slope, a grey slope −1 guide and the common
/// target relMSE as a dashed line.
pub fn convergence_png(
    path: &Path,
    title: &str,
    curves: &[&Curve],
    target: Option<f64>,
    size: (u32, u32),
) -> Result<(), String> {
    let (w, h) = size;
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    let xr = log_range(curves.iter().flat_map(|c| c.points().map(|p| p.0)));
    let yr = log_range(
        curves
            .iter()
            .flat_map(|c| c.points().map(|p| p.1))
            .chain(target),
    );
    let mut labels = vec![Label::new(
        title,
        w as f32 / 2.0,
        28.0,
        20.0,
        Anchor::Center,
    )];
    if let (Some((x0, x1)), Some((y0, y1))) = (xr, yr) {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let mut chart = ChartBuilder::on(&root)
            .margin(14)
            .margin_top(44)
            .margin_right(24)
            .x_label_area_size(44)
            .y_label_area_size(62)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(draw_err)?;
        let (pxr, pyr) = chart.plotting_area().get_pixel_range();
        let (xticks, yticks) = (log_ticks(x0, x1), log_ticks(y0, y1));
        let grid = |major: bool| {
            if major {
                RGBColor(205, 205, 205)
            } else {
                RGBColor(238, 238, 238)
            }
        };
        for &(v, major, _) in &xticks {
            chart
                .draw_series(LineSeries::new([(v, y0), (v, y1)], grid(major)))
                .map_err(draw_err)?;
        }
        for &(v, major, _) in &yticks {
            chart
                .draw_series(LineSeries::new([(x0, v), (x1, v)], grid(major)))
                .map_err(draw_err)?;
        }
        let mut keys: Vec<(Key, String)> = Vec::new();
        if let Some(t) = target {
            let gray = RGBColor(90, 90, 90);
            let style = ShapeStyle::from(&gray).stroke_width(1);
            chart
                .draw_series(DashedLineSeries::new([(x0, t), (x1, t)], 4, 4, style))
                .map_err(draw_err)?;
            keys.push((Key::Dashed(gray, 1), format!("common relMSE {t:.2e}")));
        }
        // Slope −1 guide through the lowest final point, halved so that it sits below the curves.
        if let Some((tl, el)) = curves
            .iter()
            .filter_map(|c| c.points().last())
            .min_by(|a, b| a.1.total_cmp(&b.1))
        {
            let pts: Vec<(f64, f64)> = (0..=40)
                .map(|i| x0 * (x1 / x0).powf(i as f64 / 40.0))
                .map(|t| (t, 0.5 * el * tl / t))
                .filter(|&(_, e)| e >= y0 && e <= y1)
                .collect();
            if pts.len() >= 2 {
                let gray = RGBColor(160, 160, 160);
                let style = ShapeStyle::from(&gray).stroke_width(2);
                chart
                    .draw_series(DashedLineSeries::new(pts, 8, 6, style))
                    .map_err(draw_err)?;
                keys.push((Key::Dashed(gray, 2), "slope −1 (error all variance)".into()));
            }
        }
        for (i, c) in curves.iter().enumerate() {
            let color = curve_color(i);
            let pts: Vec<(f64, f64)> = c.points().collect();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(draw_err)?;
            for &p in &pts {
                draw_marker(&root, chart.backend_coord(&p), color, i)?;
            }
            let label = match c.fit() {
                Some(Fit { slope, .. }) => format!("{}   slope {}", c.label, signed(slope)),
                None => c.label.clone(),
            };
            keys.push((Key::Line(color, i), label));
        }
        // The frame, the ticks and their labels, the axis titles.
        let frame = RGBColor(60, 60, 60);
        root.draw(&Rectangle::new(
            [(pxr.start, pyr.start), (pxr.end, pyr.end)],
            frame,
        ))
        .map_err(draw_err)?;
        for &(v, major, labelled) in &xticks {
            let (sx, _) = chart.backend_coord(&(v, y0));
            let len = if major { 6 } else { 3 };
            root.draw(&PathElement::new(
                [(sx, pyr.end), (sx, pyr.end + len)],
                frame,
            ))
            .map_err(draw_err)?;
            if labelled {
                labels.push(Label::new(
                    axis_number(v),
                    sx as f32,
                    pyr.end as f32 + 20.0,
                    13.0,
                    Anchor::Center,
                ));
            }
        }
        for &(v, major, labelled) in &yticks {
            let (_, sy) = chart.backend_coord(&(x0, v));
            let len = if major { 6 } else { 3 };
            root.draw(&PathElement::new(
                [(pxr.start - len, sy), (pxr.start, sy)],
                frame,
            ))
            .map_err(draw_err)?;
            if labelled {
                labels.push(Label::new(
                    axis_number(v),
                    pxr.start as f32 - 9.0,
                    sy as f32 + 5.0,
                    13.0,
                    Anchor::Right,
                ));
            }
        }
        let (cx, cy) = (
            (pxr.start + pxr.end) as f32 / 2.0,
            (pyr.start + pyr.end) as f32 / 2.0,
        );
        labels.push(Label::new(
            "render time (seconds, log scale)",
            cx,
            pyr.end as f32 + 40.0,
            15.0,
            Anchor::Center,
        ));
        let mut y_title = Label::new("relMSE (log scale)", 24.0, cy, 15.0, Anchor::Center);
        y_title.style.vertical = true;
        labels.push(y_title);
        // The legend, top right inside the plot.
        let (ts, line_h, key_w, pad) = (14.0f32, 21i32, 28i32, 10i32);
        let mut text_w = 0.0f32;
        for (_, t) in &keys {
            text_w = text_w.max(text_width(t, ts)?);
        }
        let bw = pad * 3 + key_w + text_w.ceil() as i32;
        let bh = pad * 2 + line_h * keys.len() as i32 - 6;
        let (bx, by) = (pxr.end - bw - 10, pyr.start + 10);
        root.draw(&Rectangle::new(
            [(bx, by), (bx + bw, by + bh)],
            WHITE.mix(0.92).filled(),
        ))
        .map_err(draw_err)?;
        root.draw(&Rectangle::new(
            [(bx, by), (bx + bw, by + bh)],
            RGBColor(150, 150, 150),
        ))
        .map_err(draw_err)?;
        for (k, (key, text)) in keys.iter().enumerate() {
            let y = by + pad + 7 + line_h * k as i32;
            let (kx0, kx1) = (bx + pad, bx + pad + key_w);
            match key {
                Key::Line(color, i) => {
                    root.draw(&PathElement::new(
                        [(kx0, y), (kx1, y)],
                        color.stroke_width(3),
                    ))
                    .map_err(draw_err)?;
                    draw_marker(&root, ((kx0 + kx1) / 2, y), *color, *i)?;
                }
                Key::Dashed(color, width) => {
                    let style = ShapeStyle::from(color).stroke_width(*width);
                    root.draw(&DashedPathElement::new([(kx0, y), (kx1, y)], 5, 3, style))
                        .map_err(draw_err)?;
                }
            }
            let mut l = Label::new(
                text.clone(),
                (kx1 + pad) as f32,
                y as f32 + 5.0,
                ts,
                Anchor::Left,
            );
            l.style.color = [30, 30, 30];
            labels.push(l);
        }
        root.present().map_err(draw_err)?;
    } else {
        labels.push(Label::new(
            "no checkpoint to plot",
            w as f32 / 2.0,
            h as f32 / 2.0,
            18.0,
            Anchor::Center,
        ));
    }
    let mut canvas = Canvas {
        buf: &mut buf,
        width: w,
        height: h,
    };
    for l in &labels {
        draw_text(&mut canvas, &l.text, l.x, l.y, &l.style)?;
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

/// Writes the equal-time strip: the tiles side by side (scaled up by a whole factor when they
/// are too small to label), each with its two lines of text under it, and a title above.
/// Images go through the display mapping of `SCENES.md` at `exposure` stops.
pub fn strip_png(path: &Path, title: &str, tiles: &[Tile], exposure: f32) -> Result<(), String> {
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
    let mut canvas = Canvas {
        buf: &mut buf,
        width: w,
        height: h,
    };
    let title_size = 17.0;
    let base = 6.0 + ascent(title_size)?;
    fitted_text(
        &mut canvas,
        title,
        0.0,
        base + 4.0,
        w as f32,
        title_size,
        [0, 0, 0],
    )?;
    for (i, t) in tiles.iter().enumerate() {
        let x0 = (gap + i as u32 * (tw + gap)) as f32;
        let y0 = (top + th) as f32;
        fitted_text(
            &mut canvas,
            &t.title,
            x0,
            y0 + 19.0,
            tw as f32,
            15.0,
            [0, 0, 0],
        )?;
        fitted_text(
            &mut canvas,
            &t.detail,
            x0,
            y0 + 38.0,
            tw as f32,
            13.0,
            [70, 70, 70],
        )?;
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
