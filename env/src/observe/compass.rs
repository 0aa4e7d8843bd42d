//! The compass image and its alternatives: eight egocentric views 45° apart around the agent.
//!
//! * [`compass_image`]: the paper's picture, a 3×3 grid of the eight views
//!   `[[front-left, front, front-right], [left, compass, right], [rear-left, rear, rear-right]]`,
//!   each tile labelled with its direction, and in the centre a compass: Front (up), Right,
//!   Rear and Left arrows around "me", with a red north marker showing the agent's absolute
//!   orientation (north = +y).
//! * [`view_sequence`]: the same eight views as separate images ("seq").
//! * [`text_panorama`]: the objects seen in each of the eight directions, as text.
//!
//! View `k` looks `k·45°` right of the agent's heading, level (elevation 0), with the
//! rasteriser's 90° field of view: [`DIRECTIONS`]`[k]` names it. Rendering
//! ([`view_sequence`]) and composition ([`compose_compass`]) are separate, so rendered views
//! can be cached and composition timed alone.

use std::sync::OnceLock;

use spatialnav_scenes::draw::glyphs::{
    backdrop_box, draw_text_anchored, draw_text_styled, Anchor, Backdrop,
};
use spatialnav_scenes::Category;
use tiny_skia::{FillRule, IntSize, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

use crate::error::{EnvError, Result};
use crate::render::raster::{Frame, Rasteriser, RenderOptions};

use super::object_names::ObjectNamer;

/// The number of views around the agent.
pub const VIEW_COUNT: usize = 8;

/// The name of view `k`, which looks `k·45°` right of the agent's heading.
pub const DIRECTIONS: [&str; VIEW_COUNT] = [
    "front",
    "front-right",
    "right",
    "rear-right",
    "rear",
    "rear-left",
    "left",
    "front-left",
];

/// Which view fills each tile of the compass grid, row by row (top row first); `None` is the
/// centre tile, the compass itself.
pub const GRID: [[Option<usize>; 3]; 3] = [
    [Some(7), Some(0), Some(1)],
    [Some(6), None, Some(2)],
    [Some(5), Some(4), Some(3)],
];

/// The side of a compass image in pixels: 512, 768, 1024 or 1536.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CompassSize {
    /// 512×512 pixels (tiles of 171, 170 and 171 pixels).
    S512,
    /// 768×768 pixels (tiles of 256 pixels).
    #[default]
    S768,
    /// 1024×1024 pixels (tiles of 341, 342 and 341 pixels).
    S1024,
    /// 1536×1536 pixels (tiles of 512 pixels): the largest of the paper's Table 5.
    S1536,
}

impl CompassSize {
    /// The size of a side of `pixels` pixels; [`EnvError::Config`] unless 512, 768, 1024 or
    /// 1536.
    pub fn from_pixels(pixels: u32) -> Result<Self> {
        match pixels {
            512 => Ok(Self::S512),
            768 => Ok(Self::S768),
            1024 => Ok(Self::S1024),
            1536 => Ok(Self::S1536),
            _ => Err(EnvError::Config(format!(
                "compass image: size {pixels} must be 512, 768, 1024 or 1536 pixels"
            ))),
        }
    }

    /// The side of the image in pixels.
    pub fn pixels(self) -> u32 {
        match self {
            Self::S512 => 512,
            Self::S768 => 768,
            Self::S1024 => 1024,
            Self::S1536 => 1536,
        }
    }

    /// The pixel boundaries of the three tile columns (and rows): `round(i·size/3)` for
    /// `i = 0..=3`. Tiles are `size/3` rounded; when 3 does not divide the size the remainder
    /// is spread so tiles differ by at most one pixel and exactly fill the image (512 →
    /// 171 + 170 + 171, 1024 → 341 + 342 + 341).
    pub fn tile_bounds(self) -> [u32; 4] {
        let s = self.pixels();
        std::array::from_fn(|i| (i as u32 * s * 2 + 3) / 6)
    }

    /// The side of the largest tile, `ceil(size/3)`: the size at which [`compass_image`]
    /// renders its views (a tile one pixel smaller shows the view resampled).
    pub fn view_side(self) -> u32 {
        self.pixels().div_ceil(3)
    }

    /// The scale of the direction labels of the tiles (2, 2, 3 or 4 for 512, 768, 1024 or 1536).
    fn label_scale(self) -> u32 {
        (self.pixels() / 3 / 110).max(2)
    }
}

impl TryFrom<u32> for CompassSize {
    type Error = EnvError;

    fn try_from(pixels: u32) -> Result<Self> {
        Self::from_pixels(pixels)
    }
}

/// The render options of the views: [`RenderOptions::default`] (shading, fog from 8 m to
/// 20 m, depth and semantic channels on, so the same frames serve [`text_panorama`]), with back
/// faces culled: observations render the procedural houses (built in, or written by
/// `spatialnav generate`), whose every surface faces the space the agent stands in.
pub fn view_options() -> RenderOptions {
    RenderOptions {
        cull_back_faces: true,
        ..RenderOptions::default()
    }
}

/// The eight views ("seq"), each `side`×`side` pixels: view `k` looks `k·45°` right of
/// `heading` (radians, 0 = +y, positive turns right), level, from `position` (the camera, z up,
/// metres), with depth, semantic and instance channels. Errors when the pose is not finite or
/// `side` is 0 or too large.
pub fn view_sequence(
    rasteriser: &Rasteriser,
    position: [f64; 3],
    heading: f64,
    side: u32,
) -> Result<Vec<Frame>> {
    rasteriser.render_views(position, heading, 0.0, VIEW_COUNT, side, &view_options())
}

/// The render options of views that are only looked at: [`view_options`] without the depth,
/// semantic and instance channels, which the picture does not show.
pub fn picture_options() -> RenderOptions {
    RenderOptions {
        depth: false,
        semantics: false,
        ..view_options()
    }
}

/// The views a compass image of `size` shows: those of [`view_sequence`], colour only
/// ([`picture_options`]), at [`CompassSize::view_side`].
pub fn compass_views(
    rasteriser: &Rasteriser,
    position: [f64; 3],
    heading: f64,
    size: CompassSize,
) -> Result<Vec<Frame>> {
    rasteriser.render_views(
        position,
        heading,
        0.0,
        VIEW_COUNT,
        size.view_side(),
        &picture_options(),
    )
}

/// The compass image seen from `position` facing `heading`: [`compass_views`] composed with
/// [`compose_compass`].
pub fn compass_image(
    rasteriser: &Rasteriser,
    position: [f64; 3],
    heading: f64,
    size: CompassSize,
) -> Result<Pixmap> {
    let views = compass_views(rasteriser, position, heading, size)?;
    compose_compass(&views, heading, size)
}

/// As [`compass_image`], as `(width, height, row-major RGB bytes)`.
pub fn compass_image_rgb(
    rasteriser: &Rasteriser,
    position: [f64; 3],
    heading: f64,
    size: CompassSize,
) -> Result<(u32, u32, Vec<u8>)> {
    Ok(pixmap_to_rgb(&compass_image(
        rasteriser, position, heading, size,
    )?))
}

/// The RGB bytes of an opaque pixmap: `(width, height, row-major RGB)`.
pub fn pixmap_to_rgb(pixmap: &Pixmap) -> (u32, u32, Vec<u8>) {
    // Two pixels at a time as one 64-bit word, dropping the alpha bytes with shifts and masks:
    // about twice as fast as copying bytes, and collecting arrays from an exact-size iterator
    // writes straight into the vector.
    let data = pixmap.data();
    let pairs = data.chunks_exact(8);
    let odd = pairs.remainder();
    let rgb: Vec<[u8; 6]> = pairs
        .map(|p| {
            let word = u64::from_le_bytes(p.try_into().unwrap_or_default());
            let packed = (word & 0xff_ffff) | ((word >> 8) & 0xffff_ff00_0000);
            let b = packed.to_le_bytes();
            [b[0], b[1], b[2], b[3], b[4], b[5]]
        })
        .collect();
    let mut rgb = rgb.into_flattened();
    rgb.extend_from_slice(odd.get(..3).unwrap_or_default());
    (pixmap.width(), pixmap.height(), rgb)
}

/// Composes eight views (view `k` looking `k·45°` right of the agent's heading, as
/// [`view_sequence`] renders them) into the compass grid of `size`; `heading` (radians) only
/// places the north marker of the centre tile. Each view fills its tile, resampled (nearest
/// pixel) when its size differs from the tile's. Errors unless there are exactly 8 non-empty
/// views with consistent buffers, or when `heading` is not finite.
pub fn compose_compass(views: &[Frame], heading: f64, size: CompassSize) -> Result<Pixmap> {
    check_views(views)?;
    if !heading.is_finite() {
        return Err(EnvError::Config(format!(
            "compass image: heading {heading} must be finite"
        )));
    }
    let side = size.pixels();
    let too_big = || EnvError::Config(format!("compass image: cannot allocate {side}²"));
    let bounds = size.tile_bounds();
    let span = |i: usize| bounds[i + 1] - bounds[i];
    let layers = Layers::of(size);
    // Every pixel is written exactly once, top row first, so the image needs no clearing.
    let mut pixels: Vec<[u8; 4]> = Vec::with_capacity(side as usize * side as usize);
    for (row, cells) in GRID.iter().enumerate() {
        let h = span(row);
        let tiles: [Option<Tile>; 3] =
            std::array::from_fn(|col| cells[col].map(|k| Tile::new(&views[k], span(col), h)));
        for y in 0..h as usize {
            for (col, tile) in tiles.iter().enumerate() {
                match tile {
                    Some(tile) => tile.push_row(&mut pixels, y),
                    None => {
                        let w = span(col) as usize;
                        pixels.extend_from_slice(&layers.dial[y * w..(y + 1) * w]);
                    }
                }
            }
        }
    }
    let int_size = IntSize::from_wh(side, side).ok_or_else(too_big)?;
    let mut pixmap = Pixmap::from_vec(pixels.into_flattened(), int_size).ok_or_else(too_big)?;
    Dial::centre(size).draw_top(&mut pixmap, heading);
    for stamp in &layers.separators {
        stamp.apply(&mut pixmap);
    }
    let scale = size.label_scale();
    for ((text, x, y), backdrop) in tile_labels(size).zip(&layers.label_boxes) {
        backdrop.apply(&mut pixmap);
        draw_text_styled(&mut pixmap, text, x, y, scale, WHITE, Backdrop::None);
    }
    Ok(pixmap)
}

/// The colour of the direction labels of the views.
const WHITE: [u8; 4] = [255, 255, 255, 255];

/// The translucent box behind the direction labels of the views.
const LABEL_BOX: [u8; 4] = [0, 0, 0, 170];

/// The direction labels of the view tiles of `size` in [`GRID`] order: the text and its
/// top-left corner.
fn tile_labels(size: CompassSize) -> impl Iterator<Item = (&'static str, i32, i32)> {
    let bounds = size.tile_bounds();
    let scale = size.label_scale();
    GRID.iter().enumerate().flat_map(move |(row, cells)| {
        cells.iter().enumerate().filter_map(move |(col, cell)| {
            cell.map(|k| {
                let (x, y) = (bounds[col] + 3 * scale, bounds[row] + 3 * scale);
                (DIRECTIONS[k], x as i32, y as i32)
            })
        })
    })
}

/// Checks that there are 8 non-empty views whose colour buffers match their sizes.
fn check_views(views: &[Frame]) -> Result<()> {
    if views.len() != VIEW_COUNT {
        return Err(EnvError::Config(format!(
            "compass: {} views given, {VIEW_COUNT} expected",
            views.len()
        )));
    }
    for (k, v) in views.iter().enumerate() {
        let pixels = v.width as usize * v.height as usize;
        if pixels == 0 || v.rgb.len() != pixels * 3 {
            return Err(EnvError::Config(format!(
                "compass: view {k} ({}) is {}×{} with {} colour bytes",
                DIRECTIONS[k],
                v.width,
                v.height,
                v.rgb.len()
            )));
        }
    }
    Ok(())
}

/// A view filling a `w`×`h` tile, nearest-pixel resampled.
struct Tile<'a> {
    frame: &'a Frame,
    h: u32,
    /// The frame columns the tile's columns show, left to right, as runs of consecutive
    /// columns `(first, count)`: one run when the widths match, two when the tile is a pixel
    /// narrower, so rows copy in bulk.
    runs: Vec<(usize, usize)>,
}

impl<'a> Tile<'a> {
    /// The tile of `frame` at `w`×`h` pixels.
    fn new(frame: &'a Frame, w: u32, h: u32) -> Self {
        let (fw, w) = (frame.width as u64, w as u64);
        let mut runs: Vec<(usize, usize)> = Vec::new();
        for x in 0..w {
            let sx = ((2 * x + 1) * fw / (2 * w)) as usize;
            match runs.last_mut() {
                Some((first, count)) if *first + *count == sx => *count += 1,
                _ => runs.push((sx, 1)),
            }
        }
        Self { frame, h, runs }
    }

    /// Appends row `y` of the tile to `out` as opaque RGBA.
    fn push_row(&self, out: &mut Vec<[u8; 4]>, y: usize) {
        let (fw, fh) = (self.frame.width as usize, self.frame.height as u64);
        let sy = ((2 * y as u64 + 1) * fh / (2 * self.h as u64)) as usize;
        let row = &self.frame.rgb[sy * fw * 3..(sy + 1) * fw * 3];
        for &(first, count) in &self.runs {
            push_opaque(out, &row[first * 3..(first + count) * 3]);
        }
    }
}

/// Appends RGB pixels to `out` as opaque RGBA.
fn push_opaque(out: &mut Vec<[u8; 4]>, rgb: &[u8]) {
    // Reading each pixel as 4 bytes (its own 3 and the next pixel's first) and forcing the
    // fourth opaque is one load, or and store a pixel; the last pixel has no next one.
    let Some(last) = (rgb.len() / 3).checked_sub(1) else {
        return;
    };
    out.extend((0..last).map(|i| {
        let word = u32::from_le_bytes(rgb[3 * i..3 * i + 4].try_into().unwrap_or_default());
        (word | 0xff00_0000).to_le_bytes()
    }));
    out.push([rgb[3 * last], rgb[3 * last + 1], rgb[3 * last + 2], 255]);
}

/// A solid anti-aliased paint.
fn paint([r, g, b, a]: [u8; 4]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(r, g, b, a);
    p.anti_alias = true;
    p
}

/// The thin white lines between the tiles, in drawing order.
fn separator_rects(size: CompassSize) -> Vec<Rect> {
    let width = (size.label_scale() as f32 / 2.0).max(1.0);
    let side = size.pixels() as f32;
    let bounds = size.tile_bounds();
    let mut rects = Vec::with_capacity(4);
    for &b in &bounds[1..3] {
        let b = b as f32 - width / 2.0;
        rects.extend(Rect::from_xywh(b, 0.0, width, side));
        rects.extend(Rect::from_xywh(0.0, b, side, width));
    }
    rects
}

/// A layer drawn over the views that changes every pixel of a rectangle by the same
/// function of each colour channel (anti-aliased white lines, a translucent box), so it can
/// be replayed with table lookups instead of being drawn again. Only for opaque pixels, which
/// such layers leave opaque.
#[derive(Debug, Clone, PartialEq)]
struct Stamp {
    /// `[x0, y0, x1, y1]`, exclusive of `x1` and `y1`.
    rect: [usize; 4],
    /// The new value of each value of red, green and blue.
    lut: [[u8; 256]; 3],
}

impl Stamp {
    /// Applies the stamp to an image.
    fn apply(&self, pixmap: &mut Pixmap) {
        let [x0, y0, x1, y1] = self.rect;
        let stride = pixmap.width() as usize * 4;
        let data = pixmap.data_mut();
        for y in y0..y1 {
            for p in data[y * stride + x0 * 4..y * stride + x1 * 4].chunks_exact_mut(4) {
                for (c, lut) in p.iter_mut().zip(&self.lut) {
                    *c = lut[*c as usize];
                }
            }
        }
    }

    /// The stamps of the separators of `size` ([`separator_rects`]) in drawing order, one per
    /// column (or row) each touches. A separator spans the image, so each column of a
    /// vertical one (row of a horizontal one) sees one function, read off by drawing it over
    /// a ramp of all 256 levels running along it.
    fn separators(size: CompassSize) -> Vec<Stamp> {
        let side = size.pixels() as usize;
        let mut ramp = Pixmap::new(side as u32, side as u32).expect("a 1536² image at most");
        let mut stamps = Vec::new();
        for rect in separator_rects(size) {
            let vertical = rect.height() > rect.width();
            for (y, row) in ramp.data_mut().chunks_exact_mut(side * 4).enumerate() {
                for (x, p) in row.chunks_exact_mut(4).enumerate() {
                    let level = (if vertical { y } else { x } % 256) as u8;
                    p.copy_from_slice(&[level, level, level, 255]);
                }
            }
            ramp.fill_rect(rect, &paint(WHITE), Transform::identity(), None);
            let data = ramp.data();
            // Anti-aliasing touches only the pixels the rectangle overlaps.
            let (from, to) = match vertical {
                true => (rect.left(), rect.right()),
                false => (rect.top(), rect.bottom()),
            };
            let (from, to) = (from.floor() as usize, (to.ceil() as usize).min(side));
            for across in from..to {
                let at = |level: usize| match vertical {
                    true => (level * side + across) * 4,
                    false => (across * side + level) * 4,
                };
                let lut: [[u8; 256]; 3] =
                    std::array::from_fn(|c| std::array::from_fn(|v| data[at(v) + c]));
                let identity = lut
                    .iter()
                    .all(|l| l.iter().enumerate().all(|(v, &out)| out as usize == v));
                if !identity {
                    let rect = match vertical {
                        true => [across, 0, across + 1, side],
                        false => [0, across, side, across + 1],
                    };
                    stamps.push(Stamp { rect, lut });
                }
            }
        }
        stamps
    }

    /// The box [`Backdrop::Box`] draws behind `text` at `(x, y)` (padding `scale`, as the
    /// view labels have) on a `side`² image, with `lut` the function of the box colour.
    fn label_box(text: &str, x: i32, y: i32, scale: u32, side: usize, lut: [[u8; 256]; 3]) -> Self {
        let clip = |v: i64| v.clamp(0, side as i64) as usize;
        Self {
            rect: backdrop_box(text, x, y, scale, scale).map(clip),
            lut,
        }
    }

    /// The function the label box applies to each channel: the box drawn over a ramp of all
    /// 256 levels.
    fn label_box_lut() -> [[u8; 256]; 3] {
        let mut ramp = Pixmap::new(256, 1).expect("a 256×1 image");
        for (level, p) in ramp.data_mut().chunks_exact_mut(4).enumerate() {
            p.copy_from_slice(&[level as u8, level as u8, level as u8, 255]);
        }
        let backdrop = Backdrop::Box {
            colour: LABEL_BOX,
            padding: 256,
        };
        draw_text_styled(&mut ramp, " ", 0, 0, 1, WHITE, backdrop);
        let data = ramp.data();
        std::array::from_fn(|c| std::array::from_fn(|v| data[v * 4 + c]))
    }
}

/// The unit vector in image coordinates (y down) of a direction `angle` radians clockwise
/// from "up".
fn image_direction(angle: f64) -> (f32, f32) {
    let (s, c) = angle.sin_cos();
    (s as f32, -c as f32)
}

/// An arrow from radius `r0` to `r1` around `(cx, cy)` in direction `angle` (clockwise from
/// up), with a triangular head.
#[allow(clippy::too_many_arguments)]
fn draw_arrow(
    pixmap: &mut Pixmap,
    cx: f32,
    cy: f32,
    angle: f64,
    r0: f32,
    r1: f32,
    width: f32,
    colour: [u8; 4],
) {
    let (dx, dy) = image_direction(angle);
    let (nx, ny) = (-dy, dx);
    let head = width * 3.5;
    let base = r1 - head;
    let mut shaft = PathBuilder::new();
    shaft.move_to(cx + dx * r0, cy + dy * r0);
    shaft.line_to(cx + dx * base, cy + dy * base);
    let p = paint(colour);
    if let Some(path) = shaft.finish() {
        let stroke = Stroke {
            width,
            ..Stroke::default()
        };
        pixmap.stroke_path(&path, &p, &stroke, Transform::identity(), None);
    }
    let half = head * 0.6;
    let mut tip = PathBuilder::new();
    tip.move_to(cx + dx * r1, cy + dy * r1);
    tip.line_to(cx + dx * base + nx * half, cy + dy * base + ny * half);
    tip.line_to(cx + dx * base - nx * half, cy + dy * base - ny * half);
    tip.close();
    if let Some(path) = tip.finish() {
        pixmap.fill_path(&path, &p, FillRule::Winding, Transform::identity(), None);
    }
}

/// The dial's ink colour.
const INK: [u8; 4] = [40, 40, 48, 255];

/// What composing a compass image of one size reuses, drawn once per size: the anti-aliased
/// paths and translucent boxes are most of the cost of drawing them.
struct Layers {
    /// The centre tile below the north marker ([`Dial::draw_base`]), as the RGBA pixels of
    /// its rows, top first. Drawn at its place in a full-size image, so every pixel is exactly
    /// what drawing it in place gives.
    dial: Vec<[u8; 4]>,
    /// The separators between the tiles, in drawing order.
    separators: Vec<Stamp>,
    /// The boxes behind the direction labels of the views, in [`tile_labels`] order.
    label_boxes: Vec<Stamp>,
}

impl Layers {
    /// The layers of `size`, drawn on first use.
    fn of(size: CompassSize) -> &'static Self {
        static LAYERS: [OnceLock<Layers>; 4] = [const { OnceLock::new() }; 4];
        let slot = match size {
            CompassSize::S512 => 0,
            CompassSize::S768 => 1,
            CompassSize::S1024 => 2,
            CompassSize::S1536 => 3,
        };
        LAYERS[slot].get_or_init(|| Self::draw(size))
    }

    /// Draws the layers of `size`.
    fn draw(size: CompassSize) -> Self {
        let side = size.pixels() as usize;
        let mut pixmap = Pixmap::new(side as u32, side as u32).expect("a 1536² image at most");
        let dial = Dial::centre(size);
        dial.draw_base(&mut pixmap);
        let (x0, y0, w, h) = (
            dial.x0 as usize,
            dial.y0 as usize,
            dial.w as usize,
            dial.h as usize,
        );
        let mut rows = Vec::with_capacity(w * h);
        for y in y0..y0 + h {
            let start = (y * side + x0) * 4;
            rows.extend(
                pixmap.data()[start..start + w * 4]
                    .chunks_exact(4)
                    .map(|p| [p[0], p[1], p[2], p[3]]),
            );
        }
        let lut = Stamp::label_box_lut();
        let scale = size.label_scale();
        Self {
            dial: rows,
            separators: Stamp::separators(size),
            label_boxes: tile_labels(size)
                .map(|(text, x, y)| Stamp::label_box(text, x, y, scale, side, lut))
                .collect(),
        }
    }
}

/// The layout of the centre tile: a ring with Front/Right/Rear/Left arrows around "me" and
/// the north marker, in a `w`×`h` tile at `(x0, y0)`.
struct Dial {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
    /// The side of the largest square in the tile.
    t: f32,
    cx: f32,
    cy: f32,
    /// The width of the ring's line.
    line: f32,
    radius: f32,
    me_radius: f32,
    /// The size of the north marker.
    marker: f32,
    /// The text scale of "N" and "me".
    small: u32,
}

impl Dial {
    /// The centre tile of a compass image of `size`.
    fn centre(size: CompassSize) -> Self {
        let bounds = size.tile_bounds();
        let (x0, y0) = (bounds[1], bounds[1]);
        let (w, h) = (bounds[2] - bounds[1], bounds[2] - bounds[1]);
        let t = w.min(h) as f32;
        Self {
            x0,
            y0,
            w,
            h,
            t,
            cx: x0 as f32 + w as f32 / 2.0,
            cy: y0 as f32 + h as f32 / 2.0,
            line: (t / 90.0).max(1.5),
            radius: 0.34 * t,
            me_radius: 0.075 * t,
            marker: 0.075 * t,
            small: (t / 128.0).floor().max(1.0) as u32,
        }
    }

    /// The layers below the north marker: background, ring, ticks and arrows.
    fn draw_base(&self, pixmap: &mut Pixmap) {
        let Self {
            x0,
            y0,
            w,
            h,
            t,
            cx,
            cy,
            line,
            radius,
            me_radius,
            ..
        } = *self;
        let background = paint([246, 244, 238, 255]);
        if let Some(rect) = Rect::from_xywh(x0 as f32, y0 as f32, w as f32, h as f32) {
            pixmap.fill_rect(rect, &background, Transform::identity(), None);
        }
        let ring = PathBuilder::from_circle(cx, cy, radius);
        if let Some(ring) = &ring {
            pixmap.fill_path(
                ring,
                &paint([255, 255, 255, 255]),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
            let stroke = Stroke {
                width: line,
                ..Stroke::default()
            };
            pixmap.stroke_path(ring, &paint(INK), &stroke, Transform::identity(), None);
        }
        // Ticks at the diagonals.
        for k in [1, 3, 5, 7] {
            let (dx, dy) = image_direction(k as f64 * std::f64::consts::FRAC_PI_4);
            let mut tick = PathBuilder::new();
            tick.move_to(cx + dx * (radius - 0.05 * t), cy + dy * (radius - 0.05 * t));
            tick.line_to(cx + dx * radius, cy + dy * radius);
            if let Some(path) = tick.finish() {
                let stroke = Stroke {
                    width: line * 0.7,
                    ..Stroke::default()
                };
                pixmap.stroke_path(&path, &paint(INK), &stroke, Transform::identity(), None);
            }
        }
        for k in 0..4 {
            let angle = k as f64 * std::f64::consts::FRAC_PI_2;
            draw_arrow(
                pixmap,
                cx,
                cy,
                angle,
                me_radius + line,
                radius - line,
                line * 1.2,
                INK,
            );
        }
    }

    /// The layers from the north marker up, drawn over [`Dial::draw_base`]: the red north
    /// marker for `heading`, "me" and the direction labels (the last two are cheap, and
    /// drawing them after the marker keeps them on top of it).
    fn draw_top(&self, pixmap: &mut Pixmap, heading: f64) {
        let Self {
            t,
            cx,
            cy,
            line,
            radius,
            me_radius,
            marker,
            small,
            ..
        } = *self;
        // North marker: a red triangle on the ring pointing outwards, "N" just inside.
        let north = -heading;
        let (dx, dy) = image_direction(north);
        let (nx, ny) = (-dy, dx);
        let red = [210, 30, 30, 255];
        let mut tri = PathBuilder::new();
        tri.move_to(cx + dx * (radius + marker), cy + dy * (radius + marker));
        tri.line_to(
            cx + dx * (radius - marker * 0.3) + nx * marker * 0.6,
            cy + dy * (radius - marker * 0.3) + ny * marker * 0.6,
        );
        tri.line_to(
            cx + dx * (radius - marker * 0.3) - nx * marker * 0.6,
            cy + dy * (radius - marker * 0.3) - ny * marker * 0.6,
        );
        tri.close();
        if let Some(path) = tri.finish() {
            pixmap.fill_path(
                &path,
                &paint(red),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
        let n_at = radius - marker * 0.3 - 0.06 * t;
        draw_text_anchored(
            pixmap,
            "N",
            (cx + dx * n_at).round() as i32,
            (cy + dy * n_at).round() as i32,
            Anchor::Center,
            small,
            red,
            Backdrop::Halo([255, 255, 255, 255]),
        );
        // "me" in the middle.
        if let Some(dot) = PathBuilder::from_circle(cx, cy, me_radius) {
            pixmap.fill_path(
                &dot,
                &paint([40, 90, 200, 255]),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
        draw_text_anchored(
            pixmap,
            "me",
            cx.round() as i32,
            cy.round() as i32,
            Anchor::Center,
            small,
            [255, 255, 255, 255],
            Backdrop::None,
        );
        // Direction labels: Front and Rear outside the ring, Left and Right inside, above their
        // arrows.
        let label = (t / 100.0).floor().max(1.0) as u32;
        let gap = (0.02 * t).max(2.0);
        let halo = Backdrop::Halo([255, 255, 255, 255]);
        let labels = [
            (
                "Front",
                cx,
                cy - radius - gap - marker * 0.2,
                Anchor::Bottom,
            ),
            ("Rear", cx, cy + radius + gap, Anchor::Top),
            ("Right", cx + 0.2 * t, cy - line - gap, Anchor::Bottom),
            ("Left", cx - 0.2 * t, cy - line - gap, Anchor::Bottom),
        ];
        for (text, x, y, anchor) in labels {
            draw_text_anchored(
                pixmap,
                text,
                x.round() as i32,
                y.round() as i32,
                anchor,
                label,
                INK,
                halo,
            );
        }
    }
}

/// The half-width of the central band of a view used by [`text_panorama`], as a fraction of
/// the half-width of the image: `tan 22.5°`, so that with a 90° field of view each view keeps
/// exactly the 45° wedge around its axis and the eight wedges partition the circle.
pub const CENTRAL_BAND: f64 = 0.414_213_562_373_095_1;

/// Per instance: the horizontal distances of its pixels and how many pixels each category has.
type Tally = (Vec<f64>, Vec<(Category, usize)>);

/// One object seen in one direction by [`panorama_objects`].
#[derive(Debug, Clone, PartialEq)]
pub struct SeenObject {
    /// The instance id.
    pub instance: u32,
    /// Its display name ([`ObjectNamer::label`] of its instance and the most common category
    /// of its pixels).
    pub name: String,
    /// The median horizontal distance (m) from the camera to its visible pixels.
    pub distance: f64,
    /// How many of its pixels lie in the central band.
    pub pixels: usize,
}

/// The objects seen in each of the eight directions of `views` (as [`view_sequence`] renders
/// them, with depth, semantic and instance channels and a 90° field of view), nearest first.
///
/// Adjacent views overlap by 45°, so only the columns whose rays lie within ±22.5° of a view's
/// axis count (the central [`CENTRAL_BAND`] of the columns, about 41 %): the eight wedges
/// partition the circle and an object is listed in the direction(s) its pixels fall in. An
/// object is an instance (≠ 0) with at least `min_pixels` pixels in the band whose semantic
/// category is not structural ([`Category::is_structural`]); its name is what `names` calls
/// the instance, given the most common category of its pixels; its distance is the median
/// over those pixels of the horizontal distance from the camera (the depth along the level view
/// axis times `√(1 + u²)`, `u` the pixel's horizontal offset over the focal length).
pub fn panorama_objects(
    views: &[Frame],
    names: &ObjectNamer,
    min_pixels: usize,
) -> Result<Vec<Vec<SeenObject>>> {
    check_views(views)?;
    let mut out = Vec::with_capacity(VIEW_COUNT);
    for (k, v) in views.iter().enumerate() {
        let pixels = v.width as usize * v.height as usize;
        let (Some(depth), Some(semantic), Some(instance)) = (&v.depth, &v.semantic, &v.instance)
        else {
            return Err(EnvError::Config(format!(
                "text panorama: view {k} ({}) lacks its depth, semantic or instance channel",
                DIRECTIONS[k]
            )));
        };
        if depth.len() != pixels || semantic.len() != pixels || instance.len() != pixels {
            return Err(EnvError::Config(format!(
                "text panorama: view {k} ({}) has channels of the wrong length",
                DIRECTIONS[k]
            )));
        }
        let half = v.width as f64 / 2.0;
        let mut seen: std::collections::BTreeMap<u32, Tally> = Default::default();
        for x in 0..v.width as usize {
            let u = (x as f64 + 0.5 - half) / half;
            if u.abs() > CENTRAL_BAND {
                continue;
            }
            let stretch = (1.0 + u * u).sqrt();
            for y in 0..v.height as usize {
                let i = y * v.width as usize + x;
                let id = instance[i];
                let d = depth[i];
                if id == 0 || !d.is_finite() {
                    continue;
                }
                let Some(cat) = u8::try_from(semantic[i])
                    .ok()
                    .and_then(Category::from_index)
                    .filter(|c| !c.is_structural())
                else {
                    continue;
                };
                let entry = seen.entry(id).or_default();
                entry.0.push(d as f64 * stretch);
                match entry.1.iter_mut().find(|(c, _)| *c == cat) {
                    Some((_, n)) => *n += 1,
                    None => entry.1.push((cat, 1)),
                }
            }
        }
        let mut objects: Vec<SeenObject> = seen
            .into_iter()
            .filter(|(_, (d, _))| d.len() >= min_pixels.max(1))
            .filter_map(|(id, (mut d, cats))| {
                d.sort_unstable_by(f64::total_cmp);
                let n = d.len();
                let median = if n % 2 == 1 {
                    d[n / 2]
                } else {
                    (d[n / 2 - 1] + d[n / 2]) / 2.0
                };
                // Every counted pixel has a category, so an instance always has one.
                let (category, _) = cats
                    .iter()
                    .max_by_key(|(c, n)| (*n, std::cmp::Reverse(*c)))?;
                Some(SeenObject {
                    instance: id,
                    name: names.label(id, *category, 1),
                    distance: median,
                    pixels: n,
                })
            })
            .collect();
        objects.sort_by(|a, b| {
            a.distance
                .total_cmp(&b.distance)
                .then(a.instance.cmp(&b.instance))
        });
        out.push(objects);
    }
    Ok(out)
}

/// The text panorama: one line per direction in [`DIRECTIONS`] order, e.g.
/// `front: sofa (2.1 m), table (3.0 m)` or `front-right: nothing`, listing
/// [`panorama_objects`] with distances to one decimal; lines joined by `\n`.
pub fn text_panorama(views: &[Frame], names: &ObjectNamer, min_pixels: usize) -> Result<String> {
    Ok(panorama_lines(&panorama_objects(views, names, min_pixels)?))
}

/// The text panorama of the objects seen in each of the 8 directions ([`DIRECTIONS`] order),
/// however they were found (rendered views, or a real scan's object boxes).
pub fn panorama_lines(objects: &[Vec<SeenObject>]) -> String {
    let lines: Vec<String> = objects
        .iter()
        .zip(DIRECTIONS)
        .map(|(objs, dir)| {
            if objs.is_empty() {
                format!("{dir}: nothing")
            } else {
                let list: Vec<String> = objs
                    .iter()
                    .map(|o| format!("{} ({:.1} m)", o.name, o.distance))
                    .collect();
                format!("{dir}: {}", list.join(", "))
            }
        })
        .collect();
    lines.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eight `side`² views of pseudo-random colours.
    fn noise_views(side: u32, seed: u64) -> Vec<Frame> {
        let mut state = seed;
        let mut byte = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 56) as u8
        };
        (0..VIEW_COUNT)
            .map(|_| Frame {
                width: side,
                height: side,
                rgb: (0..side * side * 3).map(|_| byte()).collect(),
                depth: None,
                semantic: None,
                instance: None,
            })
            .collect()
    }

    /// The compass image drawn directly, layer by layer, without the cached layers.
    fn drawn_directly(views: &[Frame], heading: f64, size: CompassSize) -> Pixmap {
        let side = size.pixels();
        let bounds = size.tile_bounds();
        let mut pixmap = Pixmap::new(side, side).unwrap();
        for (row, cells) in GRID.iter().enumerate() {
            for (col, cell) in cells.iter().enumerate() {
                let Some(k) = cell else { continue };
                let frame = &views[*k];
                let (w, h) = (bounds[col + 1] - bounds[col], bounds[row + 1] - bounds[row]);
                for y in 0..h {
                    let sy = ((2 * y + 1) * frame.height / (2 * h)) as usize;
                    for x in 0..w {
                        let sx = ((2 * x + 1) * frame.width / (2 * w)) as usize;
                        let s = (sy * frame.width as usize + sx) * 3;
                        let d = (((bounds[row] + y) * side + bounds[col] + x) * 4) as usize;
                        pixmap.data_mut()[d..d + 3].copy_from_slice(&frame.rgb[s..s + 3]);
                        pixmap.data_mut()[d + 3] = 255;
                    }
                }
            }
        }
        let dial = Dial::centre(size);
        dial.draw_base(&mut pixmap);
        dial.draw_top(&mut pixmap, heading);
        for rect in separator_rects(size) {
            pixmap.fill_rect(rect, &paint(WHITE), Transform::identity(), None);
        }
        let scale = size.label_scale();
        for (text, x, y) in tile_labels(size) {
            let backdrop = Backdrop::Box {
                colour: LABEL_BOX,
                padding: scale,
            };
            draw_text_anchored(
                &mut pixmap,
                text,
                x,
                y,
                Anchor::TopLeft,
                scale,
                WHITE,
                backdrop,
            );
        }
        pixmap
    }

    #[test]
    fn cached_layers_give_the_directly_drawn_image() {
        for size in [
            CompassSize::S512,
            CompassSize::S768,
            CompassSize::S1024,
            CompassSize::S1536,
        ] {
            // The size the views are rendered at, and smaller and larger ones (resampled).
            for (i, view_side) in [size.view_side(), 200, 400].into_iter().enumerate() {
                let views = noise_views(view_side, i as u64);
                for heading in [0.0, 0.3, -1.9, std::f64::consts::PI, 5.5, 123.4] {
                    let fast = compose_compass(&views, heading, size).unwrap();
                    let direct = drawn_directly(&views, heading, size);
                    assert!(
                        fast.data() == direct.data(),
                        "{size:?}, views of {view_side}², heading {heading}"
                    );
                }
            }
        }
    }

    #[test]
    fn rgb_drops_alpha() {
        for side in [1, 3, 4] {
            let mut pixmap = Pixmap::new(side, side).unwrap();
            for (i, b) in pixmap.data_mut().iter_mut().enumerate() {
                *b = (i * 37 % 256) as u8;
            }
            let expected: Vec<u8> = pixmap
                .data()
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect();
            assert_eq!(pixmap_to_rgb(&pixmap), (side, side, expected));
        }
    }
}
