//! Where a plan sits in a picture and how shapes are drawn on it.
//!
//! A plan is drawn north (+y) up and east (+x) to the right. [`Bounds`] collects the extent
//! of what will be drawn (metres); [`Frame::fit`] turns it into a picture size and a
//! world-to-pixel mapping, leaving a margin, a title band above the plan, a legend band below it
//! when the picture has a legend, and a footer band for the scale bar and the north arrow
//! ([`super::marks`]), and lowering the scale
//! when a side would exceed the cap. [`Canvas`] pairs a pixmap with its frame and draws
//! polygons, lines, discs, rectangles and arrows, in world coordinates or in pixels (the
//! `*_px` methods), anti-aliased. [`encode`] writes a picture as PNG bytes.

use std::path::Path;

use tiny_skia::{
    FillRule, LineCap, LineJoin, Paint, Path as SkPath, PathBuilder, Pixmap, Stroke, StrokeDash,
    Transform,
};

use super::glyphs;
use super::labels::LabelPlacer;
use super::marks::Legend;
use crate::error::{Result, SceneError};

/// The bounding box of what a picture shows, in metres of the floor plane.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bounds {
    /// The lowest x and y (+∞ while empty).
    pub(crate) lo: [f64; 2],
    /// The highest x and y (−∞ while empty).
    pub(crate) hi: [f64; 2],
}

impl Default for Bounds {
    fn default() -> Self {
        Self {
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
        }
    }
}

impl Bounds {
    /// Grows the bounds to hold `p`; a point with a non-finite coordinate is ignored.
    pub(crate) fn add(&mut self, p: [f64; 2]) {
        if p[0].is_finite() && p[1].is_finite() {
            for (d, v) in p.into_iter().enumerate() {
                self.lo[d] = self.lo[d].min(v);
                self.hi[d] = self.hi[d].max(v);
            }
        }
    }

    /// Whether no point has been added.
    pub(crate) fn is_empty(&self) -> bool {
        !(self.lo[0] <= self.hi[0] && self.lo[1] <= self.hi[1])
    }

    /// These bounds, at least 1 m on each side (a unit square at the origin when empty).
    pub(crate) fn or_unit(self) -> Self {
        if self.is_empty() {
            return Self {
                lo: [0.0, 0.0],
                hi: [1.0, 1.0],
            };
        }
        let mut b = self;
        for d in 0..2 {
            let grow = (1.0 - (b.hi[d] - b.lo[d])).max(0.0) / 2.0;
            b.lo[d] -= grow;
            b.hi[d] += grow;
        }
        b
    }

    /// Whether the two boxes overlap or lie within `tol` of each other.
    pub(crate) fn touches(&self, o: &Bounds, tol: f64) -> bool {
        self.lo[0] <= o.hi[0] + tol
            && o.lo[0] <= self.hi[0] + tol
            && self.lo[1] <= o.hi[1] + tol
            && o.lo[1] <= self.hi[1] + tol
    }
}

/// What [`Frame::fit`] needs of a picture's style: the settings that the house plans'
/// `TopDownStyle` and the scene graphs' `SsgStyle` share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FrameStyle {
    /// The scale asked for (pixels per metre), lowered when a side would exceed
    /// `max_side_px`.
    pub(crate) pixels_per_metre: f32,
    /// The white border around the plan (pixels, at most 1000).
    pub(crate) margin_px: u32,
    /// The longest side the picture may have (pixels, at least 64).
    pub(crate) max_side_px: u32,
    /// The scale of the title (clamped to 1–8).
    pub(crate) label_scale: u32,
    /// Whether the title, the scale bar and the north arrow are drawn (their bands are left
    /// out otherwise).
    pub(crate) show_annotations: bool,
}

/// Where the plan sits in the picture: world metres to pixels, +y up.
#[derive(Debug, Clone)]
pub(crate) struct Frame {
    /// The scale actually used (pixels per metre).
    pub(crate) ppm: f64,
    /// The world point at the plan's top-left corner (`lo.x`, `hi.y`).
    origin: [f64; 2],
    /// Pixel position of the plan's top-left corner (world `lo.x`, `hi.y`).
    left: f64,
    top: f64,
    /// The picture's width (pixels).
    pub(crate) width: u32,
    /// The picture's height (pixels).
    pub(crate) height: u32,
    /// The band at the bottom for the scale bar and the north arrow.
    pub(crate) footer_band: u32,
    /// The band between the plan and the footer for the legend (0 without one).
    pub(crate) legend_band: u32,
    /// The white border around the plan (pixels).
    pub(crate) margin: u32,
}

impl Frame {
    /// The frame of a picture of `bounds` with a title line `title` (which may make the
    /// picture wider) and, when annotations are shown, a band for `legend` wrapped to the
    /// picture's width; or a [`SceneError::Config`] for a scale that is not a positive number.
    pub(crate) fn fit(
        bounds: &Bounds,
        style: &FrameStyle,
        title: &str,
        legend: Option<&Legend>,
    ) -> Result<Self> {
        let ppm = style.pixels_per_metre as f64;
        if !(ppm.is_finite() && ppm > 0.0) {
            return Err(SceneError::Config(format!(
                "pixels_per_metre must be a positive number, not {}",
                style.pixels_per_metre
            )));
        }
        let margin = style.margin_px.min(1000);
        let show = style.show_annotations;
        let label_scale = style.label_scale.clamp(1, 8);
        let title_band = if show {
            glyphs::text_size(title, label_scale).1 + 16
        } else {
            0
        };
        let footer_band = if show { 44 } else { 0 };
        let (w_m, h_m) = (bounds.hi[0] - bounds.lo[0], bounds.hi[1] - bounds.lo[1]);
        let fixed_w = 2.0 * margin as f64;
        let max_side = style.max_side_px.max(64) as f64;
        let title_w = if show {
            glyphs::text_size(title, label_scale).0 as f64 + 16.0
        } else {
            0.0
        };
        let legend = legend.filter(|l| show && !l.is_empty());
        // The picture is at least as wide as the title and the legend's widest entry.
        let title_w = title_w.max(legend.map_or(0.0, |l| l.min_width() as f64 + fixed_w));
        // The legend's rows wrap at the picture's width, which the scale sets; the band is
        // measured at the width before scaling down and again after.
        let band =
            |width: f64| legend.map_or(0, |l| l.size((width - fixed_w).max(1.0) as u32).1 + 8);
        let width_at = |ppm: f64| (fixed_w + w_m * ppm).max(title_w).max(240.0).min(max_side);
        let scaled = |legend_band: u32| {
            let fixed_h = 2.0 * margin as f64 + (title_band + footer_band + legend_band) as f64;
            // Scale down so that neither side exceeds the cap.
            let mut ppm = ppm;
            if fixed_w + w_m * ppm > max_side {
                ppm = ((max_side - fixed_w) / w_m).max(1.0);
            }
            if fixed_h + h_m * ppm > max_side {
                ppm = ppm.min(((max_side - fixed_h) / h_m).max(1.0));
            }
            (ppm, fixed_h)
        };
        let (ppm0, _) = scaled(band(width_at(ppm)));
        let legend_band = band(width_at(ppm0));
        let (ppm, fixed_h) = scaled(legend_band);
        let width = width_at(ppm);
        let height = (fixed_h + h_m * ppm).max(120.0).min(max_side);
        let width = width.ceil() as u32;
        let height = height.ceil() as u32;
        // Centre the plan horizontally when the title made the picture wider.
        let left = ((width as f64 - w_m * ppm) / 2.0).max(margin as f64);
        Ok(Self {
            ppm,
            origin: [bounds.lo[0], bounds.hi[1]],
            left,
            top: (margin + title_band) as f64,
            width,
            height,
            footer_band,
            legend_band,
            margin,
        })
    }

    /// The pixel position of a world point.
    pub(crate) fn px(&self, p: [f64; 2]) -> (f32, f32) {
        (
            (self.left + (p[0] - self.origin[0]) * self.ppm) as f32,
            (self.top + (self.origin[1] - p[1]) * self.ppm) as f32,
        )
    }

    /// The pixel positions of a world polygon, as the label placer takes regions.
    pub(crate) fn px_polygon(&self, polygon: &[[f64; 2]]) -> Vec<[f64; 2]> {
        polygon
            .iter()
            .map(|p| {
                let (x, y) = self.px(*p);
                [x as f64, y as f64]
            })
            .collect()
    }
}

/// A picture and the frame it is drawn in.
pub(crate) struct Canvas<'a> {
    /// The picture.
    pub(crate) pixmap: &'a mut Pixmap,
    /// How world points map to its pixels.
    pub(crate) frame: &'a Frame,
}

/// An anti-aliased solid paint of a straight-alpha RGBA colour.
pub(crate) fn paint(c: [u8; 4]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(c[0], c[1], c[2], c[3]);
    p.anti_alias = true;
    p
}

/// A stroke of `width` pixels with butt caps and round joins, dashed when `dash` is given
/// (a dash array as [`StrokeDash::new`] takes it).
pub(crate) fn stroke(width: f32, dash: Option<&[f32]>) -> Stroke {
    Stroke {
        width,
        line_cap: LineCap::Butt,
        line_join: LineJoin::Round,
        dash: dash.and_then(|d| StrokeDash::new(d.to_vec(), 0.0)),
        ..Stroke::default()
    }
}

impl Canvas<'_> {
    /// The path of a world polygon, closed when it has three points or more (`None` when it
    /// makes no path).
    pub(crate) fn polygon_path(&self, pts: &[[f64; 2]]) -> Option<SkPath> {
        let mut pb = PathBuilder::new();
        self.add_polygon(&mut pb, pts);
        pb.finish()
    }

    /// Adds a world polygon to a path being built.
    pub(crate) fn add_polygon(&self, pb: &mut PathBuilder, pts: &[[f64; 2]]) {
        for (k, p) in pts.iter().enumerate() {
            let (x, y) = self.frame.px(*p);
            if k == 0 {
                pb.move_to(x, y);
            } else {
                pb.line_to(x, y);
            }
        }
        if pts.len() > 2 {
            pb.close();
        }
    }

    /// Fills a world polygon.
    pub(crate) fn fill_polygon(&mut self, pts: &[[f64; 2]], c: [u8; 4]) {
        if let Some(path) = self.polygon_path(pts) {
            self.pixmap.fill_path(
                &path,
                &paint(c),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    /// Outlines a world polygon with a solid line.
    pub(crate) fn stroke_polygon(&mut self, pts: &[[f64; 2]], width: f32, c: [u8; 4]) {
        if let Some(path) = self.polygon_path(pts) {
            self.pixmap.stroke_path(
                &path,
                &paint(c),
                &stroke(width, None),
                Transform::identity(),
                None,
            );
        }
    }

    /// Outlines a world polygon with a dashed line.
    pub(crate) fn stroke_polygon_dashed(
        &mut self,
        pts: &[[f64; 2]],
        width: f32,
        c: [u8; 4],
        dash: &[f32],
    ) {
        if let Some(path) = self.polygon_path(pts) {
            self.pixmap.stroke_path(
                &path,
                &paint(c),
                &stroke(width, Some(dash)),
                Transform::identity(),
                None,
            );
        }
    }

    /// Fills many loops as one shape (non-zero rule), so that overlapping pieces merge
    /// without seams.
    pub(crate) fn fill_loops(&mut self, loops: &[Vec<[f64; 2]>], c: [u8; 4]) {
        let mut pb = PathBuilder::new();
        for l in loops {
            self.add_polygon(&mut pb, l);
        }
        if let Some(path) = pb.finish() {
            self.pixmap.fill_path(
                &path,
                &paint(c),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    /// A line between two world points.
    pub(crate) fn line(
        &mut self,
        a: [f64; 2],
        b: [f64; 2],
        width: f32,
        c: [u8; 4],
        dash: Option<&[f32]>,
    ) {
        let (ax, ay) = self.frame.px(a);
        let (bx, by) = self.frame.px(b);
        self.line_px((ax, ay), (bx, by), width, c, dash);
    }

    /// A line between two pixel positions.
    pub(crate) fn line_px(
        &mut self,
        a: (f32, f32),
        b: (f32, f32),
        width: f32,
        c: [u8; 4],
        dash: Option<&[f32]>,
    ) {
        let mut pb = PathBuilder::new();
        pb.move_to(a.0, a.1);
        pb.line_to(b.0, b.1);
        if let Some(path) = pb.finish() {
            self.pixmap.stroke_path(
                &path,
                &paint(c),
                &stroke(width, dash),
                Transform::identity(),
                None,
            );
        }
    }

    /// A filled disc of radius `r` around a pixel position, optionally outlined.
    pub(crate) fn disc_px(
        &mut self,
        c: (f32, f32),
        r: f32,
        fill: [u8; 4],
        outline: Option<[u8; 4]>,
    ) {
        if let Some(path) = PathBuilder::from_circle(c.0, c.1, r) {
            self.pixmap.fill_path(
                &path,
                &paint(fill),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
            if let Some(o) = outline {
                self.pixmap.stroke_path(
                    &path,
                    &paint(o),
                    &stroke(1.0, None),
                    Transform::identity(),
                    None,
                );
            }
        }
    }

    /// A filled rectangle in pixels.
    pub(crate) fn rect_px(&mut self, x: f32, y: f32, w: f32, h: f32, c: [u8; 4]) {
        if let Some(r) = tiny_skia::Rect::from_xywh(x, y, w, h) {
            self.pixmap
                .fill_rect(r, &paint(c), Transform::identity(), None);
        }
    }

    /// An arrow from `a` to `b` (pixels) with a filled head.
    pub(crate) fn arrow_px(
        &mut self,
        a: (f32, f32),
        b: (f32, f32),
        width: f32,
        head: f32,
        c: [u8; 4],
    ) {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dy * dy).sqrt();
        if len < 1.0 {
            return;
        }
        let (ux, uy) = (dx / len, dy / len);
        let base = (b.0 - ux * head, b.1 - uy * head);
        self.line_px(a, base, width, c, None);
        let mut pb = PathBuilder::new();
        pb.move_to(b.0, b.1);
        pb.line_to(base.0 - uy * head * 0.5, base.1 + ux * head * 0.5);
        pb.line_to(base.0 + uy * head * 0.5, base.1 - ux * head * 0.5);
        pb.close();
        if let Some(path) = pb.finish() {
            self.pixmap.fill_path(
                &path,
                &paint(c),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }
}

/// Encodes a picture as PNG bytes; `path` only names the picture in the error.
pub(crate) fn encode(pixmap: &Pixmap, path: &Path) -> Result<Vec<u8>> {
    pixmap.encode_png().map_err(|e| SceneError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(format!("cannot encode PNG: {e}")),
    })
}

/// A picture of `frame`'s size, filled with the [`BACKGROUND`](super::palette::BACKGROUND).
pub(crate) fn new_pixmap(frame: &Frame) -> Result<Pixmap> {
    let mut pixmap = Pixmap::new(frame.width, frame.height).ok_or_else(|| {
        SceneError::Config(format!(
            "cannot make a {}×{} picture",
            frame.width, frame.height
        ))
    })?;
    let [r, g, b] = super::palette::BACKGROUND;
    pixmap.fill(tiny_skia::Color::from_rgba8(r, g, b, 255));
    Ok(pixmap)
}

/// Where a plan sits in a finished picture: world metres of the floor plane to pixels, and
/// where its labels went, for drawing on top of the picture (an episode's path) or testing it.
#[derive(Debug, Clone)]
pub struct PlanFrame {
    frame: Frame,
    labels: LabelPlacer,
}

impl PlanFrame {
    /// The frame a picture was drawn in and the labels placed on it.
    pub(crate) fn new(frame: Frame, labels: LabelPlacer) -> Self {
        Self { frame, labels }
    }

    /// The pixel position `(x right, y down)` of a world point `[x, y]` (metres, z up).
    pub fn to_pixel(&self, p: [f64; 2]) -> (f32, f32) {
        self.frame.px(p)
    }

    /// The scale actually used, in pixels per metre (lower than asked for when the picture was
    /// capped at its style's largest side).
    pub fn pixels_per_metre(&self) -> f64 {
        self.frame.ppm
    }

    /// The picture's size in pixels, `(width, height)`.
    pub fn size(&self) -> (u32, u32) {
        (self.frame.width, self.frame.height)
    }

    /// The labels and legend placed on the picture and what they were kept off.
    pub fn labels(&self) -> &LabelPlacer {
        &self.labels
    }
}

/// A white plan of the region `lo`–`hi` (metres, north up) at `pixels_per_metre` (lowered to
/// keep each side within 4096 pixels), with a title, a scale bar and a north arrow, and the
/// frame that puts world points on it: for pictures whose content another crate draws, such as
/// a navigable grid with no floor plan under it.
pub fn blank_plan(
    lo: [f64; 2],
    hi: [f64; 2],
    title: &str,
    pixels_per_metre: f32,
) -> Result<(Pixmap, PlanFrame)> {
    let mut bounds = Bounds::default();
    bounds.add(lo);
    bounds.add(hi);
    let style = FrameStyle {
        pixels_per_metre,
        margin_px: 32,
        max_side_px: 4096,
        label_scale: 2,
        show_annotations: true,
    };
    let frame = Frame::fit(&bounds.or_unit(), &style, title, None)?;
    let mut pixmap = new_pixmap(&frame)?;
    let mut canvas = Canvas {
        pixmap: &mut pixmap,
        frame: &frame,
    };
    super::marks::draw_title(&mut canvas, title, style.label_scale);
    super::marks::draw_scale_bar(&mut canvas);
    super::marks::draw_north_arrow(&mut canvas);
    let labels = LabelPlacer::new(frame.width, frame.height);
    Ok((pixmap, PlanFrame::new(frame, labels)))
}
