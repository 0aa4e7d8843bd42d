//! The annotations of a picture: the title line at the top left, the legend, and in the
//! footer band the scale bar (5 m with a tick every metre, or 1 m when 5 m do not fit) at the
//! left and the north arrow at the right. Where they go on a plan follows from the picture's
//! [`Frame`](super::canvas::Frame): its legend band lies between the plan and the footer.
//!
//! A [`Legend`] is a list of keys, each a small sample drawn the way the picture draws the
//! thing (a swatch, a line, a dot, a sample of text such as `#7`) followed by what it means.
//! The entries flow left to right in rows no wider than the space given, on a white box with
//! a thin border, so that it reads the same over a plan or over a map. A picture that is not a
//! plan (the spatial map) measures it ([`Legend::size`]), finds a free spot with the
//! [`LabelPlacer`](super::labels::LabelPlacer) and draws it there ([`Legend::draw`]).

use tiny_skia::{FillRule, PathBuilder, Pixmap, Transform};

use super::canvas::{paint, stroke, Canvas};
use super::glyphs::{self, Anchor, Backdrop, ADVANCE, CAP_HEIGHT, LINE_HEIGHT};
use super::labels::PxBox;
use super::palette::INK;

/// The sample a legend entry shows.
#[derive(Debug, Clone, PartialEq)]
pub enum Key {
    /// A filled square with an outline (a room, a wall, an object's footprint).
    Swatch {
        /// The fill.
        fill: [u8; 4],
        /// The outline.
        outline: [u8; 4],
    },
    /// A square outlined with a dashed line (an object hanging high).
    DashedSquare {
        /// The outline's colour.
        colour: [u8; 4],
    },
    /// A short horizontal line.
    Line {
        /// Its colour.
        colour: [u8; 4],
        /// Its width at legend scale 1 (pixels).
        width: f32,
        /// Whether it is dashed.
        dashed: bool,
    },
    /// A dot with an outline (the agent, a candidate, a viewpoint, an object on a map).
    Dot {
        /// The fill.
        fill: [u8; 4],
        /// The outline.
        outline: [u8; 4],
    },
    /// A sample of text drawn as the picture draws it, on a light box (`#7`, `UP`, `(0.62)`).
    Text {
        /// The sample.
        text: String,
        /// Its ink.
        colour: [u8; 4],
    },
}

/// What a picture marks and what each mark means, drawn as a box of keyed entries.
#[derive(Debug, Clone, PartialEq)]
pub struct Legend {
    /// The text scale (each font pixel becomes `scale²` pixels; clamped to 1–8).
    pub scale: u32,
    /// The entries, in reading order.
    pub entries: Vec<(Key, String)>,
}

/// The placement of a legend's entries: each entry's top-left offset in the box, and the box's
/// size.
struct Layout {
    at: Vec<(u32, u32)>,
    width: u32,
    height: u32,
}

impl Legend {
    /// An empty legend at a text scale.
    pub fn new(scale: u32) -> Self {
        Self {
            scale: scale.clamp(1, 8),
            entries: Vec::new(),
        }
    }

    /// Adds an entry.
    pub fn push(&mut self, key: Key, text: impl Into<String>) {
        self.entries.push((key, text.into()));
    }

    /// Whether the legend has no entry.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    fn key_width(&self, key: &Key) -> u32 {
        let s = self.scale;
        match key {
            Key::Text { text, .. } => glyphs::text_size(text, s).0 + 2 * s,
            _ => 3 * ADVANCE * s,
        }
    }

    fn entry_width(&self, (key, text): &(Key, String)) -> u32 {
        self.key_width(key) + ADVANCE * self.scale + glyphs::text_size(text, self.scale).0
    }

    fn layout(&self, max_width: u32) -> Layout {
        let s = self.scale;
        let pad = 4 * s;
        let gap = 3 * ADVANCE * s;
        let row = (LINE_HEIGHT + 2) * s;
        let inner = max_width.saturating_sub(2 * pad).max(1);
        let (mut x, mut y, mut widest) = (0u32, 0u32, 0u32);
        let mut at = Vec::with_capacity(self.entries.len());
        for e in &self.entries {
            let w = self.entry_width(e);
            if x > 0 && x + gap + w > inner {
                x = 0;
                y += row;
            }
            let left = if x > 0 { x + gap } else { 0 };
            at.push((pad + left, pad + y));
            x = left + w;
            widest = widest.max(x);
        }
        let rows = if self.entries.is_empty() { 0 } else { y + row };
        Layout {
            at,
            width: widest + 2 * pad,
            height: rows + 2 * pad - 2 * s,
        }
    }

    /// The narrowest box that holds every entry on a row of its own (pixels).
    pub fn min_width(&self) -> u32 {
        let widest = self.entries.iter().map(|e| self.entry_width(e)).max();
        widest.map_or(0, |w| w + 8 * self.scale)
    }

    /// The size `(width, height)` in pixels of the legend's box when its rows may be at most
    /// `max_width` wide (an entry wider than that gets a row of its own and makes the box
    /// wider).
    pub fn size(&self, max_width: u32) -> (u32, u32) {
        let l = self.layout(max_width);
        (l.width, l.height)
    }

    /// Draws the legend with its box's top-left corner at `(x, y)`, rows at most `max_width`
    /// wide, and returns the box it covers.
    pub fn draw(&self, pixmap: &mut Pixmap, x: i32, y: i32, max_width: u32) -> PxBox {
        let l = self.layout(max_width);
        let b = PxBox::new(x, y, l.width, l.height);
        if self.entries.is_empty() {
            return b;
        }
        let s = self.scale as f32;
        fill_rect(
            pixmap,
            x as f32,
            y as f32,
            l.width as f32,
            l.height as f32,
            [255, 255, 255, 240],
        );
        stroke_rect(
            pixmap,
            x as f32 + 0.5,
            y as f32 + 0.5,
            l.width as f32 - 1.0,
            l.height as f32 - 1.0,
            1.0,
            [120, 120, 128, 255],
        );
        let cap = (CAP_HEIGHT * self.scale) as f32;
        for ((key, text), &(ex, ey)) in self.entries.iter().zip(&l.at) {
            let (kx, ky) = ((x + ex as i32) as f32, (y + ey as i32) as f32);
            let kw = self.key_width(key) as f32;
            let mid = ky + cap / 2.0;
            match key {
                Key::Swatch { fill, outline } => {
                    let side = cap;
                    let x0 = kx + (kw - 2.0 * side) / 2.0;
                    fill_rect(pixmap, x0, ky, 2.0 * side, side, *fill);
                    stroke_rect(pixmap, x0, ky, 2.0 * side, side, s.max(1.0), *outline);
                }
                Key::DashedSquare { colour } => {
                    let side = cap;
                    let x0 = kx + (kw - 2.0 * side) / 2.0;
                    stroke_rect_dashed(
                        pixmap,
                        x0,
                        ky,
                        2.0 * side,
                        side,
                        s.max(1.0),
                        *colour,
                        &[3.0 * s, 2.0 * s],
                    );
                }
                Key::Line {
                    colour,
                    width,
                    dashed,
                } => {
                    let dash = [5.0 * s, 3.0 * s];
                    let mut pb = PathBuilder::new();
                    pb.move_to(kx + s, mid);
                    pb.line_to(kx + kw - s, mid);
                    if let Some(path) = pb.finish() {
                        pixmap.stroke_path(
                            &path,
                            &paint(*colour),
                            &stroke(width * s, dashed.then_some(&dash[..])),
                            Transform::identity(),
                            None,
                        );
                    }
                }
                Key::Dot { fill, outline } => {
                    let r = cap / 2.0 + s;
                    if let Some(path) = PathBuilder::from_circle(kx + kw / 2.0, mid, r) {
                        pixmap.fill_path(
                            &path,
                            &paint(*fill),
                            FillRule::Winding,
                            Transform::identity(),
                            None,
                        );
                        pixmap.stroke_path(
                            &path,
                            &paint(*outline),
                            &stroke(s.max(1.0), None),
                            Transform::identity(),
                            None,
                        );
                    }
                }
                Key::Text { text, colour } => {
                    glyphs::draw_text_styled(
                        pixmap,
                        text,
                        kx as i32 + self.scale as i32,
                        ky as i32,
                        self.scale,
                        *colour,
                        Backdrop::Box {
                            colour: [236, 236, 240, 255],
                            padding: self.scale,
                        },
                    );
                }
            }
            let tx = kx + kw + (ADVANCE * self.scale) as f32;
            glyphs::draw_text(pixmap, text, tx as i32, ky as i32, self.scale, INK, None);
        }
        b
    }
}

fn fill_rect(pixmap: &mut Pixmap, x: f32, y: f32, w: f32, h: f32, c: [u8; 4]) {
    if let Some(r) = tiny_skia::Rect::from_xywh(x, y, w, h) {
        pixmap.fill_rect(r, &paint(c), Transform::identity(), None);
    }
}

fn stroke_rect(pixmap: &mut Pixmap, x: f32, y: f32, w: f32, h: f32, width: f32, c: [u8; 4]) {
    stroke_rect_dashed(pixmap, x, y, w, h, width, c, &[]);
}

#[allow(clippy::too_many_arguments)]
fn stroke_rect_dashed(
    pixmap: &mut Pixmap,
    x: f32,
    y: f32,
    w: f32,
    h: f32,
    width: f32,
    c: [u8; 4],
    dash: &[f32],
) {
    let Some(r) = tiny_skia::Rect::from_xywh(x, y, w, h) else {
        return;
    };
    let path = PathBuilder::from_rect(r);
    let dash = (!dash.is_empty()).then_some(dash);
    pixmap.stroke_path(
        &path,
        &paint(c),
        &stroke(width, dash),
        Transform::identity(),
        None,
    );
}

/// Draws a plan's legend in the frame's legend band (nothing when the band is empty).
pub(crate) fn draw_legend(canvas: &mut Canvas, legend: &Legend) -> Option<PxBox> {
    let f = canvas.frame;
    if f.legend_band == 0 || legend.is_empty() {
        return None;
    }
    let max_w = f.width.saturating_sub(2 * f.margin);
    let y = f.height.saturating_sub(f.footer_band + f.legend_band) + 4;
    Some(legend.draw(canvas.pixmap, f.margin as i32, y as i32, max_w))
}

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
