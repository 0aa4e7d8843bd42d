//! The annotations of a plan: the title line at the top left, and in the footer band the
//! scale bar (5 m with a tick every metre, or 1 m when 5 m do not fit) at the left and the
//! north arrow at the right. Where they go follows from the picture's [`Frame`](super::canvas::Frame).

use tiny_skia::{PathBuilder, Transform};

use super::canvas::{paint, stroke, Canvas};
use super::glyphs::{self, Anchor, Backdrop};
use super::palette::INK;

/// Writes the title line at the top left of the picture, on white.
pub(crate) fn draw_title(canvas: &mut Canvas, title: &str, scale: u32) {
    let scale = scale.clamp(1, 8);
    glyphs::draw_text(
        canvas.pixmap,
        title,
        8,
        8,
        scale,
        INK,
        Some([255, 255, 255, 255]),
    );
}

/// Draws the scale bar at the left of the footer band: 5 m in alternating dark and white
/// metres, or 1 m when 5 m do not fit.
pub(crate) fn draw_scale_bar(canvas: &mut Canvas) {
    let f = canvas.frame;
    let ppm = f.ppm as f32;
    let x0 = f.margin as f32;
    let y = f.height as f32 - f.footer_band as f32 / 2.0 - 2.0;
    // 5 m, with a tick every metre; fall back to 1 m when 5 m do not fit.
    let metres = if 5.0 * ppm + x0 + 80.0 < f.width as f32 {
        5
    } else {
        1
    };
    for k in 0..metres {
        let c = if k % 2 == 0 {
            [40, 40, 45, 255]
        } else {
            [255, 255, 255, 255]
        };
        canvas.rect_px(x0 + k as f32 * ppm, y - 3.0, ppm, 6.0, c);
    }
    let mut pb = PathBuilder::new();
    pb.push_rect(
        tiny_skia::Rect::from_xywh(x0, y - 3.0, metres as f32 * ppm, 6.0)
            .unwrap_or(tiny_skia::Rect::from_xywh(0.0, 0.0, 1.0, 1.0).unwrap()),
    );
    if let Some(path) = pb.finish() {
        canvas.pixmap.stroke_path(
            &path,
            &paint([40, 40, 45, 255]),
            &stroke(1.0, None),
            Transform::identity(),
            None,
        );
    }
    for k in 0..=metres {
        let x = x0 + k as f32 * ppm;
        let long = k == 0 || k == metres;
        let t = if long { 8.0 } else { 5.0 };
        canvas.line_px((x, y - 3.0 - t), (x, y - 3.0), 1.0, [40, 40, 45, 255], None);
        if long {
            let label = if k == 0 {
                "0".to_string()
            } else {
                format!("{k} m")
            };
            glyphs::draw_text_anchored(
                canvas.pixmap,
                &label,
                x.round() as i32,
                (y + 6.0).round() as i32,
                if k == 0 { Anchor::Top } else { Anchor::TopLeft },
                1,
                INK,
                Backdrop::None,
            );
        }
    }
    if metres == 5 {
        glyphs::draw_text_anchored(
            canvas.pixmap,
            "1",
            (x0 + ppm).round() as i32,
            (y + 6.0).round() as i32,
            Anchor::Top,
            1,
            INK,
            Backdrop::None,
        );
    }
}

/// Draws the north arrow, an upward arrow marked "N", at the right of the footer band.
pub(crate) fn draw_north_arrow(canvas: &mut Canvas) {
    let f = canvas.frame;
    let x = f.width as f32 - f.margin as f32 - 8.0;
    let y_base = f.height as f32 - 8.0;
    let y_tip = y_base - (f.footer_band as f32 - 12.0).max(20.0);
    canvas.arrow_px((x, y_base), (x, y_tip), 2.0, 10.0, INK);
    glyphs::draw_text_anchored(
        canvas.pixmap,
        "N",
        x.round() as i32 - 8,
        ((y_base + y_tip) / 2.0).round() as i32,
        Anchor::Right,
        2,
        INK,
        Backdrop::Halo([255, 255, 255, 255]),
    );
}
