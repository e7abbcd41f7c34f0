//! The image area: lays the image out (fit, zoom about the cursor, pan), turns mouse and keys
//! into camera moves, probes the pixel under the cursor, and paints the display callback with
//! the tile labels and the split divider on top.

use super::display::{DisplayCallback, Mode, Tonemap, BACKGROUND};
use super::feed::Frame;
use super::state::{Action, CameraMode, CompareView, ImageView, PixelProbe, ViewerState};
use eframe::egui;
use eframe::egui_wgpu;
use glam::Vec3;

/// Where a `size` image lies in `area` for this view: its rect and points per image pixel.
pub fn layout(view: &ImageView, area: egui::Rect, size: (u32, u32)) -> (egui::Rect, f32) {
    let (w, h) = (size.0.max(1) as f32, size.1.max(1) as f32);
    let fit = (area.width() / w).min(area.height() / h).max(1e-3);
    let scale = view.scale.unwrap_or(fit);
    let rect =
        egui::Rect::from_center_size(area.center() + view.pan, egui::vec2(w * scale, h * scale));
    (rect, scale)
}

/// The display mode for this frame.
pub fn mode(state: &ViewerState, frame: Option<&Frame>) -> Mode {
    match (state.compare, frame.and_then(|f| f.b.as_ref())) {
        (true, Some(_)) => match state.persisted.compare_view {
            CompareView::Split => Mode::Split,
            CompareView::Difference => Mode::Difference,
        },
        _ => Mode::Single,
    }
}

pub fn tonemap_of(state: &ViewerState, frame: Option<&Frame>) -> Tonemap {
    let p = &state.persisted;
    Tonemap {
        exposure: p.exposure,
        srgb: p.srgb,
        false_colour: p.false_colour,
        mode: mode(state, frame),
        divider: frame
            .map(|f| f.size.0 as f32 * state.divider)
            .unwrap_or(0.0),
    }
}

/// Shows the image and handles its input. `has_gpu` is false in tests without wgpu.
pub fn show(ui: &mut egui::Ui, state: &mut ViewerState, frame: Option<&Frame>, has_gpu: bool) {
    let area = ui.max_rect();
    let response = ui.allocate_rect(area, egui::Sense::click_and_drag());
    let size = frame.map(|f| f.size).unwrap_or((1, 1));
    let (rect, scale) = layout(&state.view, area, size);
    state.image_rect = rect;
    state.view_area = area;
    let t = tonemap_of(state, frame);
    let painter = ui.painter_at(area);
    if has_gpu {
        painter.add(egui_wgpu::Callback::new_paint_callback(
            area,
            DisplayCallback {
                image_rect: rect,
                image_size: size,
                a: frame.map(|f| f.a.clone()),
                b: frame.and_then(|f| f.b.clone()),
                tonemap: t,
            },
        ));
    } else {
        let bg = BACKGROUND.map(|v| (crate::image_io::linear_to_srgb(v) * 255.0) as u8);
        painter.rect_filled(area, 0.0, egui::Color32::from_rgb(bg[0], bg[1], bg[2]));
        painter.text(
            area.center(),
            egui::Align2::CENTER_CENTER,
            "no GPU display",
            egui::FontId::proportional(16.0),
            egui::Color32::GRAY,
        );
    }
    if frame.is_none() {
        painter.text(
            area.center(),
            egui::Align2::CENTER_CENTER,
            "rendering the first pass…",
            egui::FontId::proportional(16.0),
            egui::Color32::GRAY,
        );
    }
    decorate(ui, &painter, state, frame, rect, scale, t.mode);
    input(ui, &response, state, frame, area, rect, scale);
}

/// Tile labels and separators for the grid; the split divider with its handle.
fn decorate(
    ui: &mut egui::Ui,
    painter: &egui::Painter,
    state: &mut ViewerState,
    frame: Option<&Frame>,
    rect: egui::Rect,
    scale: f32,
    mode: Mode,
) {
    let Some(f) = frame else { return };
    if let Some(tiles) = &f.tiles {
        let (tw, th) = (tiles.tile.0 as f32 * scale, tiles.tile.1 as f32 * scale);
        for (label, &(c, r)) in tiles.labels.iter().zip(&tiles.cells) {
            let (c, r) = (c as f32, r as f32);
            let tile = egui::Rect::from_min_size(
                rect.min + egui::vec2(c * tw, r * th),
                egui::vec2(tw, th),
            );
            painter.rect_stroke(
                tile,
                0.0,
                egui::Stroke::new(1.0, egui::Color32::from_gray(90)),
                egui::StrokeKind::Inside,
            );
            let galley = painter.layout_no_wrap(
                label.clone(),
                egui::FontId::monospace(13.0),
                egui::Color32::WHITE,
            );
            let at = tile.min + egui::vec2(6.0, 4.0);
            painter.rect_filled(
                egui::Rect::from_min_size(
                    at - egui::vec2(3.0, 1.0),
                    galley.size() + egui::vec2(6.0, 2.0),
                ),
                3.0,
                egui::Color32::from_black_alpha(170),
            );
            painter.galley(at, galley, egui::Color32::WHITE);
        }
    }
    if mode == Mode::Split {
        let x = rect.min.x + rect.width() * state.divider;
        let line = egui::Rect::from_x_y_ranges(x - 5.0..=x + 5.0, rect.y_range());
        let id = ui.scope_id().with("divider");
        let r = ui.interact(line, id, egui::Sense::drag());
        if r.dragged() {
            if let Some(p) = r.interact_pointer_pos() {
                state.divider = ((p.x - rect.min.x) / rect.width()).clamp(0.0, 1.0);
            }
        }
        if r.hovered() || r.dragged() {
            ui.ctx().set_cursor_icon(egui::CursorIcon::ResizeHorizontal);
        }
        painter.line_segment(
            [egui::pos2(x, rect.min.y), egui::pos2(x, rect.max.y)],
            egui::Stroke::new(2.0, egui::Color32::WHITE),
        );
        for (text, align, dx) in [
            ("A", egui::Align2::RIGHT_TOP, -8.0),
            ("B", egui::Align2::LEFT_TOP, 8.0),
        ] {
            painter.text(
                egui::pos2(x + dx, rect.min.y + 6.0),
                align,
                text,
                egui::FontId::proportional(16.0),
                egui::Color32::WHITE,
            );
        }
    }
}

fn input(
    ui: &mut egui::Ui,
    response: &egui::Response,
    state: &mut ViewerState,
    frame: Option<&Frame>,
    area: egui::Rect,
    rect: egui::Rect,
    scale: f32,
) {
    let ctx = ui.ctx().clone();
    // Wheel: zoom the image about the cursor; with Shift, dolly the camera.
    if response.hovered() {
        let (scroll, shift) = ctx.input(|i| {
            (
                i.smooth_scroll_delta.y + i.smooth_scroll_delta.x,
                i.modifiers.shift,
            )
        });
        if scroll != 0.0 {
            if shift {
                state.camera.dolly((-scroll * 0.002).exp());
            } else if let Some(cursor) = response.hover_pos() {
                let new_scale = (scale * (scroll * 0.002).exp()).clamp(0.01, 64.0);
                let under = (cursor - rect.min) / scale;
                let min = cursor - under * new_scale;
                let size = rect.size() / scale * new_scale;
                state.view.scale = Some(new_scale);
                state.view.pan = (min + size * 0.5) - area.center();
            }
        }
    }
    let delta = response.drag_delta();
    if response.dragged_by(egui::PointerButton::Primary) {
        match state.persisted.camera_mode {
            CameraMode::Orbit => state.camera.orbit(delta.x, delta.y),
            CameraMode::Fly => state.camera.look(delta.x, delta.y),
        }
    } else if response.dragged_by(egui::PointerButton::Secondary) {
        state.camera.look(delta.x, delta.y);
    } else if response.dragged_by(egui::PointerButton::Middle) {
        state.view.pan += delta;
        if state.view.scale.is_none() {
            state.view.scale = Some(scale);
        }
    }
    // Keys, unless a text field has them.
    if !ctx.egui_wants_keyboard_input() {
        let (dir, fast, dt) = ctx.input(|i| {
            let k = |key| if i.key_down(key) { 1.0 } else { 0.0 };
            let d = Vec3::new(
                k(egui::Key::D) - k(egui::Key::A),
                k(egui::Key::E) - k(egui::Key::Q),
                k(egui::Key::W) - k(egui::Key::S),
            );
            (d, i.modifiers.shift, i.stable_dt.min(0.1))
        });
        if dir != Vec3::ZERO {
            let speed = state.persisted.fly_speed * if fast { 4.0 } else { 1.0 };
            state.camera.fly(dir, dt, speed);
            ctx.request_repaint();
        }
        ctx.input(|i| {
            if i.key_pressed(egui::Key::R) {
                state.actions.push(Action::ResetCamera);
            }
            if i.key_pressed(egui::Key::Space) {
                state.actions.push(Action::TogglePause);
            }
            if i.key_pressed(egui::Key::F) {
                state.view = ImageView::default();
            }
            if i.key_pressed(egui::Key::Num1) {
                state.view.scale = Some(1.0 / i.pixels_per_point);
                state.view.pan = egui::Vec2::ZERO;
            }
            if i.key_pressed(egui::Key::G) {
                state.persisted.grid = !state.persisted.grid;
            }
        });
    }
    state.probe = match (frame, response.hover_pos()) {
        (Some(f), Some(p)) if rect.contains(p) => probe(state, f, (p - rect.min) / scale),
        _ => None,
    };
}

/// The value at image position `at` (pixels): which layer (tile), which side, and its spp.
fn probe(state: &ViewerState, f: &Frame, at: egui::Vec2) -> Option<PixelProbe> {
    let (x, y) = (at.x.max(0.0) as u32, at.y.max(0.0) as u32);
    if x >= f.size.0 || y >= f.size.1 {
        return None;
    }
    let split_b = mode(state, Some(f)) == Mode::Split && at.x >= f.size.0 as f32 * state.divider;
    let (img, spp) = match (&f.b, split_b) {
        (Some(b), true) => (b, f.spp_b),
        _ => (&f.a, f.spp),
    };
    let v = img.fetch(x, y, f.size);
    let (layer, px, py) = match &f.tiles {
        Some(t) => {
            let cell = (x / t.tile.0.max(1), y / t.tile.1.max(1));
            // An empty cell of the pyramid is no layer.
            let i = t.cells.iter().position(|&c| c == cell)?;
            (
                t.labels[i].clone(),
                x % t.tile.0.max(1),
                y % t.tile.1.max(1),
            )
        }
        None => (state.persisted.layer.clone(), x, y),
    };
    let layer = if split_b {
        format!("{layer} (B)")
    } else {
        layer
    };
    Some(PixelProbe {
        x: px,
        y: py,
        layer,
        rgb: [v[0], v[1], v[2]],
        spp,
        preview: f.preview,
    })
}
