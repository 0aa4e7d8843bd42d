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

use spatialnav_scenes::glyphs::{draw_text_anchored, Anchor, Backdrop};
use spatialnav_scenes::Category;
use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

use crate::error::{EnvError, Result};
use crate::render::raster::{Frame, Rasteriser, RenderOptions};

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

/// The side of a compass image in pixels: 512, 768 or 1024.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CompassSize {
    /// 512×512 pixels (tiles of 171, 170 and 171 pixels).
    S512,
    /// 768×768 pixels (tiles of 256 pixels).
    #[default]
    S768,
    /// 1024×1024 pixels (tiles of 341, 342 and 341 pixels).
    S1024,
}

impl CompassSize {
    /// The size of a side of `pixels` pixels; [`EnvError::Config`] unless 512, 768 or 1024.
    pub fn from_pixels(pixels: u32) -> Result<Self> {
        match pixels {
            512 => Ok(Self::S512),
            768 => Ok(Self::S768),
            1024 => Ok(Self::S1024),
            _ => Err(EnvError::Config(format!(
                "compass image: size {pixels} must be 512, 768 or 1024 pixels"
            ))),
        }
    }

    /// The side of the image in pixels.
    pub fn pixels(self) -> u32 {
        match self {
            Self::S512 => 512,
            Self::S768 => 768,
            Self::S1024 => 1024,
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

    /// The scale of the direction labels of the tiles (2, 2 or 3 for 512, 768 or 1024).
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
/// 20 m, depth and semantic channels on, so the same frames serve [`text_panorama`]).
pub fn view_options() -> RenderOptions {
    RenderOptions::default()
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

/// The compass image seen from `position` facing `heading`: renders [`view_sequence`] at
/// [`CompassSize::view_side`] and composes it with [`compose_compass`].
pub fn compass_image(
    rasteriser: &Rasteriser,
    position: [f64; 3],
    heading: f64,
    size: CompassSize,
) -> Result<Pixmap> {
    let views = view_sequence(rasteriser, position, heading, size.view_side())?;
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
    let rgb = pixmap
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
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
    let mut pixmap = Pixmap::new(side, side)
        .ok_or_else(|| EnvError::Config(format!("compass image: cannot allocate {side}²")))?;
    let bounds = size.tile_bounds();
    let tile = |row: usize, col: usize| {
        (
            bounds[col],
            bounds[row],
            bounds[col + 1] - bounds[col],
            bounds[row + 1] - bounds[row],
        )
    };
    for (row, cells) in GRID.iter().enumerate() {
        for (col, cell) in cells.iter().enumerate() {
            let (x0, y0, w, h) = tile(row, col);
            if let Some(k) = cell {
                blit(&mut pixmap, &views[*k], x0, y0, w, h);
            }
        }
    }
    let (x0, y0, w, h) = tile(1, 1);
    draw_compass(&mut pixmap, x0, y0, w, h, heading);
    draw_separators(&mut pixmap, &bounds, size);
    let scale = size.label_scale();
    for (row, cells) in GRID.iter().enumerate() {
        for (col, cell) in cells.iter().enumerate() {
            if let Some(k) = cell {
                let (x0, y0, _, _) = tile(row, col);
                draw_text_anchored(
                    &mut pixmap,
                    DIRECTIONS[*k],
                    (x0 + 3 * scale) as i32,
                    (y0 + 3 * scale) as i32,
                    Anchor::TopLeft,
                    scale,
                    [255, 255, 255, 255],
                    Backdrop::Box {
                        colour: [0, 0, 0, 170],
                        padding: scale,
                    },
                );
            }
        }
    }
    Ok(pixmap)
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

/// Copies `frame` into the `w`×`h` tile at `(x0, y0)`, nearest-pixel resampled.
fn blit(pixmap: &mut Pixmap, frame: &Frame, x0: u32, y0: u32, w: u32, h: u32) {
    let stride = pixmap.width() as usize;
    let data = pixmap.data_mut();
    let (fw, fh) = (frame.width as u64, frame.height as u64);
    let src_x: Vec<usize> = (0..w as u64)
        .map(|x| ((2 * x + 1) * fw / (2 * w as u64)) as usize)
        .collect();
    for y in 0..h as u64 {
        let sy = ((2 * y + 1) * fh / (2 * h as u64)) as usize;
        let src_row = &frame.rgb[sy * fw as usize * 3..(sy + 1) * fw as usize * 3];
        let start = ((y0 as usize + y as usize) * stride + x0 as usize) * 4;
        let dst = &mut data[start..start + w as usize * 4];
        for (d, &sx) in dst.chunks_exact_mut(4).zip(&src_x) {
            d[..3].copy_from_slice(&src_row[sx * 3..sx * 3 + 3]);
            d[3] = 255;
        }
    }
}

/// A solid anti-aliased paint.
fn paint([r, g, b, a]: [u8; 4]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(r, g, b, a);
    p.anti_alias = true;
    p
}

/// Thin white lines between the tiles.
fn draw_separators(pixmap: &mut Pixmap, bounds: &[u32; 4], size: CompassSize) {
    let width = (size.label_scale() as f32 / 2.0).max(1.0);
    let side = size.pixels() as f32;
    let white = paint([255, 255, 255, 255]);
    for &b in &bounds[1..3] {
        let b = b as f32 - width / 2.0;
        for rect in [
            Rect::from_xywh(b, 0.0, width, side),
            Rect::from_xywh(0.0, b, side, width),
        ]
        .into_iter()
        .flatten()
        {
            pixmap.fill_rect(rect, &white, Transform::identity(), None);
        }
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

/// The centre tile: a ring with Front/Right/Rear/Left arrows around "me" and the north
/// marker.
fn draw_compass(pixmap: &mut Pixmap, x0: u32, y0: u32, w: u32, h: u32, heading: f64) {
    let background = paint([246, 244, 238, 255]);
    if let Some(rect) = Rect::from_xywh(x0 as f32, y0 as f32, w as f32, h as f32) {
        pixmap.fill_rect(rect, &background, Transform::identity(), None);
    }
    let t = w.min(h) as f32;
    let (cx, cy) = (x0 as f32 + w as f32 / 2.0, y0 as f32 + h as f32 / 2.0);
    let ink = [40, 40, 48, 255];
    let line = (t / 90.0).max(1.5);
    let radius = 0.34 * t;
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
        pixmap.stroke_path(ring, &paint(ink), &stroke, Transform::identity(), None);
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
            pixmap.stroke_path(&path, &paint(ink), &stroke, Transform::identity(), None);
        }
    }
    let me_radius = 0.075 * t;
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
            ink,
        );
    }
    // North marker: a red triangle on the ring pointing outwards, "N" just inside.
    let north = -heading;
    let (dx, dy) = image_direction(north);
    let (nx, ny) = (-dy, dx);
    let red = [210, 30, 30, 255];
    let marker = 0.075 * t;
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
    let small = (t / 128.0).floor().max(1.0) as u32;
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
            ink,
            halo,
        );
    }
}

/// The half-width of the central band of a view used by [`text_panorama`], as a fraction of
/// the half-width of the image: `tan 22.5°`, so that with a 90° field of view each view keeps
/// exactly the 45° wedge around its axis and the eight wedges partition the circle.
pub const CENTRAL_BAND: f64 = 0.414_213_562_373_095_1;

/// Per instance: the horizontal distances of its pixels and how many pixels each category has.
type Tally = (Vec<f64>, Vec<(u16, usize)>);

/// One object seen in one direction by [`panorama_objects`].
#[derive(Debug, Clone, PartialEq)]
pub struct SeenObject {
    /// The instance id.
    pub instance: u32,
    /// Its name (from the caller's table, else its mpcat40 category).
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
/// category is not structural ([`Category::is_structural`]); its name is `names(instance)`,
/// or the most common category of its pixels when that is `None`; its distance is the median
/// over those pixels of the horizontal distance from the camera (the depth along the level view
/// axis times `√(1 + u²)`, `u` the pixel's horizontal offset over the focal length).
pub fn panorama_objects(
    views: &[Frame],
    names: impl Fn(u32) -> Option<String>,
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
                let cat = semantic[i];
                let structural = u8::try_from(cat)
                    .ok()
                    .and_then(Category::from_index)
                    .is_none_or(Category::is_structural);
                if structural {
                    continue;
                }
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
            .map(|(id, (mut d, cats))| {
                d.sort_unstable_by(f64::total_cmp);
                let n = d.len();
                let median = if n % 2 == 1 {
                    d[n / 2]
                } else {
                    (d[n / 2 - 1] + d[n / 2]) / 2.0
                };
                let name = names(id).unwrap_or_else(|| {
                    cats.iter()
                        .max_by_key(|(c, n)| (*n, std::cmp::Reverse(*c)))
                        .and_then(|(c, _)| u8::try_from(*c).ok())
                        .and_then(Category::from_index)
                        .map_or_else(|| "object".to_string(), |c| c.name().to_string())
                });
                SeenObject {
                    instance: id,
                    name,
                    distance: median,
                    pixels: n,
                }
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
pub fn text_panorama(
    views: &[Frame],
    names: impl Fn(u32) -> Option<String>,
    min_pixels: usize,
) -> Result<String> {
    let objects = panorama_objects(views, names, min_pixels)?;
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
    Ok(lines.join("\n"))
}
