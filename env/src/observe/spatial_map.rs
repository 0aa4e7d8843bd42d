//! SpatialNav's agent-centric spatial map: a top-down picture of the agent's floor centred on
//! the agent, and its text form for text-only models.
//!
//! The picture ([`SpatialMap::render`]) covers a square of `2·radius` metres on a side around
//! the agent, [`SpatialMapConfig::size_px`] pixels wide, so one pixel is
//! [`SpatialMapConfig::metres_per_pixel`] = `2·radius / size` metres (0.015 m at the defaults,
//! as in the paper). It shows, bottom to top:
//!
//! 1. the rooms of the agent's floor ([`Ssg::floor_at`] of its height) as polygons filled with
//!    the pastel colour of their type ([`room_colour`]), every outline drawn over every fill;
//!    where rooms overlap (the convex hulls of a real scan's scan graph), the fills are lighter
//!    and translucent, so that each outline and the overlap stay visible;
//! 2. with [`Background::Occupancy`], walls and obstacles as dark pixels: the points of the
//!    pre-exploration cloud between 0.3 m above the floor and 0.3 m below the ceiling, binned
//!    once per floor into a world-aligned raster of [`OCCUPANCY_CELL`] cells when the map is
//!    built ([`SpatialMap::new`]);
//! 3. the room types written inside the rooms (the part of each room inside the picture);
//! 4. the trail of visited places on this floor as an orange polyline;
//! 5. each candidate as a cyan dot with its number, joined to the agent by a dashed line;
//! 6. the agent as a red dot at the centre with an arrow along its heading;
//! 7. a legend of what the map marks, in a corner free of the agent and the candidates.
//!
//! Room labels are placed with the drawing kit's
//! [`LabelPlacer`](spatialnav_scenes::draw::labels::LabelPlacer), after the agent, its arrow,
//! the candidates, their numbers, their lines and the legend have claimed their pixels (and
//! avoiding the trail where they can): each label is moved within the visible part of its
//! room, then abbreviated or drawn smaller, and left out only when no spot is free.
//! [`SpatialMap::render_labelled`] returns the placer with the picture, for checking.
//!
//! Layers 1 and 2 do not move with the agent: they are drawn north up once per floor and scale
//! (pixel size, picture size, background) on first use and kept, and each render resamples
//! them with the agent's pose (nearest pixel), then draws the rest on top. A scale so fine that
//! this layer would be too large draws them directly instead.
//!
//! With [`SpatialMapConfig::heading_up`] (the default) the world is rotated so that the agent's
//! heading points up and what lies to its right is drawn right of the centre; otherwise north
//! (+y) is up and east (+x) right, and the arrow turns with the agent. Every world-to-pixel
//! conversion goes through [`to_pixel`].
//!
//! [`map_text`] says the same in words: the room the agent is in, each room of its floor
//! within the radius with its direction (one of 8 sectors relative to the heading, by the
//! angle of the room's centroid) and distance (to the room's outline, 0 inside), and each
//! candidate with its number, direction, distance and room:
//!
//! ```text
//! Spatial map of floor 0 (radius 7.7 m): you are in the kitchen (room 2).
//! Rooms within 7.7 m:
//! - kitchen (room 2): you are here
//! - living room (room 3): right, 1.5 m
//! Candidates:
//! - 1: front, 2.0 m, kitchen (room 2)
//! ```

use spatialnav_scenes::draw::glyphs::{
    draw_text_anchored, draw_text_styled, text_size, Anchor, Backdrop,
};
use spatialnav_scenes::draw::labels::{abbreviate, LabelKind, LabelPlacer, PxBox};
use spatialnav_scenes::draw::marks::{Key, Legend};
use spatialnav_scenes::draw::palette::room_colour;
use spatialnav_scenes::geometry::{polygon_area, polygon_centroid, polygon_contains};
use spatialnav_scenes::ssg::Ssg;
use spatialnav_scenes::PointCloud;
use std::sync::{Arc, Mutex};
use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, PremultipliedColorU8, Stroke,
    StrokeDash, Transform,
};

use super::compass::{pixmap_to_rgb, DIRECTIONS};
use crate::error::{EnvError, Result};

/// The side of an occupancy cell at full resolution (m).
pub const OCCUPANCY_CELL: f64 = 0.025;
/// Points closer than this (m) to the floor or the ceiling are not walls or obstacles.
pub const OCCUPANCY_MARGIN: f64 = 0.3;
/// The largest picture side [`SpatialMap::render`] accepts (pixels).
pub const MAX_SIZE_PX: u32 = 8192;
/// The most cells one floor's full-resolution raster may have; a larger floor gets coarser
/// cells.
const MAX_CELLS: usize = 64 << 20;
/// The empty cells around a floor's raster.
const PAD: usize = 2;
/// The most pixels a pre-rendered static layer may have; a larger one (a tiny scale on a
/// large floor) is not cached and the map is drawn directly instead.
const MAX_LAYER_PIXELS: f64 = (24u64 << 20) as f64;
/// The most static layers a map keeps (one per floor and scale drawn).
const MAX_CACHED_LAYERS: usize = 8;

const BACKGROUND: [u8; 3] = [255, 255, 255];
const OCCUPIED: [u8; 3] = [45, 45, 52];
const ROUTE: [u8; 4] = [120, 120, 128, 255];
const AGENT: [u8; 4] = [220, 30, 30, 255];
const CANDIDATE: [u8; 4] = [0, 200, 230, 255];
const CANDIDATE_LINE: [u8; 4] = [0, 150, 180, 255];
const TRAIL: [u8; 4] = [245, 140, 20, 230];
const INK: [u8; 4] = [25, 25, 30, 255];
const HALO: [u8; 4] = [255, 255, 255, 230];
const CANDIDATE_OUTLINE: [u8; 4] = [0, 90, 110, 255];
/// The opacity of room fills where rooms overlap.
const OVERLAP_FILL_ALPHA: u8 = 120;

/// What is drawn under the map's symbols besides the room fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Background {
    /// Only the rooms.
    None,
    /// Walls and obstacles from the point cloud as dark pixels (the default; nothing is drawn
    /// when the map was built without a cloud).
    #[default]
    Occupancy,
}

/// How the spatial map is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialMapConfig {
    /// Half the side of the square the map covers, in metres (default 7.68; the paper's
    /// ablation uses 3.84, 7.68 and 11.52).
    pub radius: f64,
    /// The side of the picture in pixels (default 1024, at most [`MAX_SIZE_PX`]).
    pub size_px: u32,
    /// Rotate the world so the agent's heading points up (default true); false draws north
    /// (+y) up.
    pub heading_up: bool,
    /// Draw the trail of visited places (default true).
    pub show_trail: bool,
    /// Write the room types inside the rooms (default true).
    pub show_room_labels: bool,
    /// What is drawn besides the room fills (default [`Background::Occupancy`]).
    pub background: Background,
    /// Draw a legend of what the map marks in a free corner (default true).
    pub show_legend: bool,
}

impl Default for SpatialMapConfig {
    fn default() -> Self {
        Self {
            radius: 7.68,
            size_px: 1024,
            heading_up: true,
            show_trail: true,
            show_room_labels: true,
            background: Background::Occupancy,
            show_legend: true,
        }
    }
}

impl SpatialMapConfig {
    /// The size of one pixel in metres: `2·radius / size_px`.
    pub fn metres_per_pixel(&self) -> f64 {
        2.0 * self.radius / self.size_px as f64
    }

    /// Checks the configuration: a finite positive radius, a size from 1 to [`MAX_SIZE_PX`].
    pub fn validate(&self) -> Result<()> {
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(EnvError::Config(format!(
                "spatial map radius must be a finite number of metres above 0, got {}",
                self.radius
            )));
        }
        if self.size_px == 0 || self.size_px > MAX_SIZE_PX {
            return Err(EnvError::Config(format!(
                "spatial map size_px must be between 1 and {MAX_SIZE_PX}, got {}",
                self.size_px
            )));
        }
        Ok(())
    }
}

/// The unit vectors of the map's right and up directions in the world's x-y plane.
fn basis(heading: f64, heading_up: bool) -> ([f64; 2], [f64; 2]) {
    if heading_up {
        // Heading 0 faces +y and positive turns right (clockwise seen from above).
        let (s, c) = heading.sin_cos();
        ([c, -s], [s, c])
    } else {
        ([1.0, 0.0], [0.0, 1.0])
    }
}

/// Where a world point `p` (its x-y; z is ignored) is drawn on the map of an agent at `agent`
/// facing `heading` (radians, 0 = +y, clockwise positive): `(x, y)` in pixels from the
/// picture's top-left corner, y down, the agent at `(size/2, size/2)`.
///
/// Heading-up: `x = size/2 + right/mpp`, `y = size/2 − ahead/mpp`, where `ahead` and `right`
/// are the offsets of `p` along the heading and along the direction 90° to its right. North-up:
/// the same with east (+x) as right and north (+y) as ahead. `mpp` is
/// [`SpatialMapConfig::metres_per_pixel`]. Points outside the map get coordinates outside
/// `[0, size]`.
pub fn to_pixel(
    agent: [f64; 3],
    heading: f64,
    p: [f64; 3],
    config: &SpatialMapConfig,
) -> (f32, f32) {
    let (right, up) = basis(heading, config.heading_up);
    let mpp = config.metres_per_pixel();
    let c = config.size_px as f64 / 2.0;
    let d = [p[0] - agent[0], p[1] - agent[1]];
    let x = c + (d[0] * right[0] + d[1] * right[1]) / mpp;
    let y = c - (d[0] * up[0] + d[1] * up[1]) / mpp;
    (x as f32, y as f32)
}

/// One resolution of a floor's occupancy raster.
#[derive(Debug, Clone)]
struct Level {
    cell: f64,
    width: usize,
    height: usize,
    /// Row-major, row 0 at the lowest y; 1 = occupied.
    cells: Vec<u8>,
}

impl Level {
    fn get(&self, origin: [f64; 2], x: f64, y: f64) -> bool {
        let i = ((x - origin[0]) / self.cell).floor();
        let j = ((y - origin[1]) / self.cell).floor();
        if i < 0.0 || j < 0.0 || i >= self.width as f64 || j >= self.height as f64 {
            return false;
        }
        self.cells[j as usize * self.width + i as usize] != 0
    }

    /// The next coarser level: each cell is occupied when any of its 2×2 children is.
    fn coarser(&self) -> Self {
        let (w, h) = (self.width.div_ceil(2), self.height.div_ceil(2));
        let mut cells = vec![0u8; w * h];
        for j in 0..self.height {
            for i in 0..self.width {
                if self.cells[j * self.width + i] != 0 {
                    cells[(j / 2) * w + i / 2] = 1;
                }
            }
        }
        Self {
            cell: self.cell * 2.0,
            width: w,
            height: h,
            cells,
        }
    }
}

/// The occupancy raster of one floor, at full resolution and max-pooled coarser ones, so that
/// a zoomed-out map does not miss thin walls.
#[derive(Debug, Clone, Default)]
struct FloorOccupancy {
    origin: [f64; 2],
    levels: Vec<Level>,
}

impl FloorOccupancy {
    fn build(points: &[[f64; 2]]) -> Self {
        if points.is_empty() {
            return Self::default();
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let mut cell = OCCUPANCY_CELL;
        // A margin of PAD cells on every side, so that closing does not lose the border.
        let dims = |cell: f64| {
            (
                ((hi[0] - lo[0]) / cell).floor() as usize + 1 + 2 * PAD,
                ((hi[1] - lo[1]) / cell).floor() as usize + 1 + 2 * PAD,
            )
        };
        while {
            let (w, h) = dims(cell);
            w.saturating_mul(h) > MAX_CELLS
        } {
            cell *= 2.0;
        }
        let lo = [lo[0] - PAD as f64 * cell, lo[1] - PAD as f64 * cell];
        let (w, h) = dims(cell);
        let mut counts = vec![0u8; w * h];
        for p in points {
            let i = (((p[0] - lo[0]) / cell).floor() as usize).min(w - 1);
            let j = (((p[1] - lo[1]) / cell).floor() as usize).min(h - 1);
            let c = &mut counts[j * w + i];
            *c = c.saturating_add(1);
        }
        // A cell is occupied when it holds a point and its 3×3 neighbourhood holds another:
        // isolated points (outliers, noise) are dropped, sparse walls kept.
        let mut cells = vec![0u8; w * h];
        for j in 0..h {
            for i in 0..w {
                let own = counts[j * w + i] as u32;
                if own == 0 {
                    continue;
                }
                let mut total = 0u32;
                for jj in j.saturating_sub(1)..(j + 2).min(h) {
                    for ii in i.saturating_sub(1)..(i + 2).min(w) {
                        total += counts[jj * w + ii] as u32;
                    }
                }
                if total >= 2 {
                    cells[j * w + i] = 1;
                }
            }
        }
        // Closing (3×3 dilation, then erosion) fills the gaps of sparsely sampled surfaces
        // without thickening walls.
        let cells = erode(&dilate(&cells, w, h), w, h);
        let mut levels = vec![Level {
            cell,
            width: w,
            height: h,
            cells,
        }];
        while levels.len() < 8 {
            let last = &levels[levels.len() - 1];
            if last.width <= 1 && last.height <= 1 {
                break;
            }
            let next = last.coarser();
            levels.push(next);
        }
        Self { origin: lo, levels }
    }

    /// The level to sample for pixels of `mpp` metres: the finest whose cells are at least
    /// at least a pixel, so that no wall falls between two samples.
    fn level_for(&self, mpp: f64) -> Option<&Level> {
        self.levels
            .iter()
            .find(|l| l.cell >= mpp)
            .or(self.levels.last())
    }
}

/// The cells of a `w × h` raster with any occupied cell in their 3×3 neighbourhood.
fn dilate(cells: &[u8], w: usize, h: usize) -> Vec<u8> {
    morph(cells, w, h, |n| n > 0)
}

/// The cells of a `w × h` raster whose whole 3×3 neighbourhood is occupied.
fn erode(cells: &[u8], w: usize, h: usize) -> Vec<u8> {
    morph(cells, w, h, |n| n == 9)
}

/// Each cell set when `keep(occupied cells in its 3×3 neighbourhood)`; cells beyond the border
/// count as empty (the raster's margin of [`PAD`] empty cells keeps this from mattering).
fn morph(cells: &[u8], w: usize, h: usize, keep: impl Fn(u32) -> bool) -> Vec<u8> {
    let mut out = vec![0u8; w * h];
    for j in 0..h {
        for i in 0..w {
            let mut n = 0u32;
            for jj in [j.wrapping_sub(1), j, j + 1] {
                for ii in [i.wrapping_sub(1), i, i + 1] {
                    if jj < h && ii < w && cells[jj * w + ii] != 0 {
                        n += 1;
                    }
                }
            }
            if keep(n) {
                out[j * w + i] = 1;
            }
        }
    }
    out
}

/// The spatial map of one scene: its scene graph and, per floor, the occupancy raster of the
/// pre-exploration cloud. Build it once per scene with [`SpatialMap::new`], then
/// [`SpatialMap::render`] for every step.
#[derive(Debug, Clone)]
pub struct SpatialMap {
    ssg: Ssg,
    occupancy: Vec<FloorOccupancy>,
    occupied_cells: Vec<usize>,
    /// Per floor, the walkable segments drawn under the symbols (the navigation graph's edges
    /// on a scan that has no point cloud to show its walls).
    routes: Vec<Vec<[[f64; 2]; 2]>>,
    /// Whether the graph's objects are drawn as dots (where no point cloud shows them).
    object_marks: bool,
    /// Per floor, whether some of its rooms overlap (drawn with lighter, translucent fills).
    overlapping: Vec<bool>,
    layers: LayerCache,
}

/// What a static layer depends on: the floor, the pixel size (its bits), the picture size
/// (which sets the outline width) and whether it holds the occupancy.
type LayerKey = (usize, u64, u32, bool);

/// The static layers drawn so far, oldest first; `None` marks a layer too large to cache.
#[derive(Default)]
struct LayerCache(Mutex<Vec<(LayerKey, Option<Arc<StaticLayer>>)>>);

impl LayerCache {
    fn entries(&self) -> std::sync::MutexGuard<'_, Vec<(LayerKey, Option<Arc<StaticLayer>>)>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Clone for LayerCache {
    fn clone(&self) -> Self {
        Self(Mutex::new(self.entries().clone()))
    }
}

impl std::fmt::Debug for LayerCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "LayerCache({} layers)", self.entries().len())
    }
}

/// The static part of a floor's map (room fills and outlines, then the occupancy) drawn once,
/// north up, at the map's pixel size, so that a render only resamples it with the agent's
/// pose.
struct StaticLayer {
    /// The world x of the left edge and the world y of the top edge.
    origin: [f64; 2],
    width: usize,
    height: usize,
    /// Row-major, row 0 at the top (the highest y).
    pixels: Vec<PremultipliedColorU8>,
}

impl StaticLayer {
    /// Fills `out` (a `size × size` picture) with the layer seen from `agent` facing
    /// `heading`: each pixel takes the layer pixel under its centre (nearest), white outside.
    fn resample(
        &self,
        out: &mut [PremultipliedColorU8],
        size: usize,
        agent: [f64; 3],
        heading: f64,
        config: &SpatialMapConfig,
    ) {
        let white = opaque(BACKGROUND);
        let (right, up) = basis(heading, config.heading_up);
        let mpp = config.metres_per_pixel();
        let c = size as f64 / 2.0;
        // The layer coordinates (pixels, y down) of the world point at picture pixel centre
        // (col + 0.5, row + 0.5) are u = ua + a·right.x + b·up.x, v = va − a·right.y − b·up.y
        // with a = col + 0.5 − c and b = c − row − 0.5.
        let ua = (agent[0] - self.origin[0]) / mpp;
        let va = (self.origin[1] - agent[1]) / mpp;
        let (du, dv) = (right[0], -right[1]);
        const ONE: f64 = (1u64 << 32) as f64;
        let (fdu, fdv) = ((du * ONE).round() as i64, (dv * ONE).round() as i64);
        let (w, h) = (self.width as u64, self.height as u64);
        for (row, line) in out.chunks_exact_mut(size).enumerate() {
            let b = c - (row as f64 + 0.5);
            let a0 = 0.5 - c;
            let u0 = ua + a0 * du + b * up[0];
            let v0 = va + a0 * dv - b * up[1];
            // The columns whose centres may fall inside the layer (one more on each side).
            let (mut lo, mut hi) = (0.0f64, size as f64);
            for (x0, d, n) in [(u0, du, w as f64), (v0, dv, h as f64)] {
                if d.abs() < 1e-12 {
                    if !(x0 >= 0.0 && x0 < n) {
                        hi = lo;
                    }
                } else {
                    let (t0, t1) = (-x0 / d, (n - x0) / d);
                    lo = lo.max(t0.min(t1));
                    hi = hi.min(t0.max(t1));
                }
            }
            if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
                line.fill(white);
                continue;
            }
            let start = (lo.floor() - 1.0).max(0.0) as usize;
            let end = ((hi.ceil() + 1.0).min(size as f64) as usize).max(start);
            line[..start].fill(white);
            line[end..].fill(white);
            let mut fu = ((u0 + start as f64 * du) * ONE).floor() as i64;
            let mut fv = ((v0 + start as f64 * dv) * ONE).floor() as i64;
            for px in &mut line[start..end] {
                let (i, j) = ((fu >> 32) as u64, (fv >> 32) as u64);
                *px = if i < w && j < h {
                    self.pixels[(j * w + i) as usize]
                } else {
                    white
                };
                fu += fdu;
                fv += fdv;
            }
        }
    }
}

impl SpatialMap {
    /// Builds the map of a scene from its scene graph and, when given, its point cloud: each
    /// point between 0.3 m above a floor and 0.3 m below its ceiling (the floor's
    /// `z_min + ceiling`; `z_max` when the ceiling is not usable) marks its [`OCCUPANCY_CELL`]
    /// cell of that floor; cells holding a single isolated point are dropped as noise.
    /// Non-finite points are skipped.
    pub fn new(ssg: &Ssg, cloud: Option<&PointCloud>) -> Result<Self> {
        Self::with_band(ssg, cloud, OCCUPANCY_MARGIN, f64::INFINITY)
    }

    /// [`SpatialMap::new`] with another height band for walls and obstacles: points from
    /// `low` metres above a floor up to `high` metres above it (and never closer than 0.3 m
    /// to its ceiling). A band below door height, such as `(0.3, 1.8)`, keeps the lintels
    /// above doors from closing the door gaps on the map.
    ///
    /// Fails unless `0 ≤ low < high` (`high` may be infinite).
    pub fn with_band(ssg: &Ssg, cloud: Option<&PointCloud>, low: f64, high: f64) -> Result<Self> {
        if !(low.is_finite() && low >= 0.0 && high > low) {
            return Err(EnvError::Config(format!(
                "spatial map occupancy band must satisfy 0 <= low < high, got {low} to {high}"
            )));
        }
        let mut per_floor: Vec<Vec<[f64; 2]>> = vec![Vec::new(); ssg.floors.len()];
        let bands: Vec<(f64, f64)> = ssg
            .floors
            .iter()
            .map(|f| {
                let top = if f.ceiling.is_finite() && f.ceiling > 2.0 * OCCUPANCY_MARGIN {
                    f.z_min + f.ceiling
                } else {
                    f.z_max
                };
                (f.z_min + low, (top - OCCUPANCY_MARGIN).min(f.z_min + high))
            })
            .collect();
        if let Some(cloud) = cloud {
            for p in &cloud.positions {
                let [x, y, z] = p.map(f64::from);
                if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                    continue;
                }
                if let Some(f) = bands.iter().position(|&(lo, hi)| z >= lo && z <= hi) {
                    per_floor[f].push([x, y]);
                }
            }
        }
        let occupancy: Vec<FloorOccupancy> =
            per_floor.iter().map(|p| FloorOccupancy::build(p)).collect();
        let occupied_cells = occupancy
            .iter()
            .map(|o| {
                o.levels
                    .first()
                    .map_or(0, |l| l.cells.iter().filter(|&&c| c != 0).count())
            })
            .collect();
        let overlapping = (0..ssg.floors.len())
            .map(|f| rooms_overlap(ssg, f))
            .collect();
        Ok(Self {
            ssg: ssg.clone(),
            occupancy,
            occupied_cells,
            overlapping,
            routes: vec![Vec::new(); ssg.floors.len()],
            object_marks: false,
            layers: LayerCache::default(),
        })
    }

    /// The map with walkable segments `(floor, from, to)` drawn as thin grey lines over the
    /// rooms: the navigation graph, where no point cloud shows the walls. Segments of a floor
    /// the graph does not have are ignored.
    pub fn with_routes(
        mut self,
        segments: impl IntoIterator<Item = (usize, [f64; 2], [f64; 2])>,
    ) -> Self {
        for (floor, a, b) in segments {
            if let Some(r) = self.routes.get_mut(floor) {
                r.push([a, b]);
            }
        }
        self.layers = LayerCache::default();
        self
    }

    /// The map with every non-structural object of the graph drawn as a dot in its category's
    /// colour, where no point cloud shows the furniture (the real scans).
    pub fn with_object_marks(mut self) -> Self {
        self.object_marks = true;
        self.layers = LayerCache::default();
        self
    }

    /// The scene graph the map draws.
    pub fn ssg(&self) -> &Ssg {
        &self.ssg
    }

    /// The number of occupied full-resolution cells of each floor.
    pub fn occupied_cells(&self) -> &[usize] {
        &self.occupied_cells
    }

    /// Draws the map of an agent at `agent` (world, z up) facing `heading` (radians, 0 = +y,
    /// clockwise positive), with the candidates `(number, position)` it may move to and the
    /// places it visited (`trail`, oldest first; only those on its floor are drawn). Only the
    /// agent's floor is drawn. The picture is opaque, `size_px × size_px`.
    ///
    /// Fails on an invalid configuration or a non-finite agent, heading, candidate or trail
    /// point.
    pub fn render(
        &self,
        agent: [f64; 3],
        heading: f64,
        candidates: &[(usize, [f64; 3])],
        trail: &[[f64; 3]],
        config: &SpatialMapConfig,
    ) -> Result<Pixmap> {
        self.render_labelled(agent, heading, candidates, trail, config)
            .map(|(p, _)| p)
    }

    /// [`SpatialMap::render`], also returning where its room labels and legend went and what
    /// they were kept off (pixels), for checking that none covers another.
    pub fn render_labelled(
        &self,
        agent: [f64; 3],
        heading: f64,
        candidates: &[(usize, [f64; 3])],
        trail: &[[f64; 3]],
        config: &SpatialMapConfig,
    ) -> Result<(Pixmap, LabelPlacer)> {
        check_inputs(agent, heading, candidates, config)?;
        if let Some(p) = trail.iter().find(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(EnvError::Config(format!(
                "spatial map trail has a non-finite position {p:?}"
            )));
        }
        let size = config.size_px;
        let mut pixmap = Pixmap::new(size, size).ok_or_else(|| {
            EnvError::Config(format!("cannot allocate a {size}×{size} spatial map"))
        })?;
        let floor = self.ssg.floor_at(agent[2]);
        let px = |p: [f64; 3]| to_pixel(agent, heading, p, config);
        // The size of symbols follows the picture, so a small map stays legible.
        let s = symbol_scale(size);
        let label_scale = (size / 512).max(1);
        let trail_drawn = config.show_trail
            && trail.len() > 1
            && trail.iter().any(|p| self.ssg.floor_at(p[2]) == floor);
        let (mut placer, legend_at) = self.claim_symbols(
            agent,
            heading,
            candidates,
            trail,
            floor,
            config,
            trail_drawn,
        );

        if let Some(floor) = floor {
            // 1–2. Rooms and occupancy: resampled from the floor's pre-rendered layer, or drawn
            // directly when the scale makes that layer too large.
            if let Some(layer) = self.static_layer(floor, config) {
                let size = size as usize;
                layer.resample(pixmap.pixels_mut(), size, agent, heading, config);
            } else {
                pixmap.fill(rgb(BACKGROUND));
                let overlap = self.overlapping.get(floor).copied().unwrap_or(false);
                draw_rooms(&mut pixmap, &self.ssg, floor, s, overlap, |q| {
                    px([q[0], q[1], 0.0])
                });
                if config.background == Background::Occupancy {
                    self.draw_occupancy(&mut pixmap, floor, agent, heading, config);
                }
            }
            // 3. Room labels, kept off the symbols and the legend.
            if config.show_room_labels {
                self.draw_room_labels(&mut pixmap, floor, agent, heading, config, &mut placer);
            }
        } else {
            pixmap.fill(rgb(BACKGROUND));
        }

        // 4. Trail: the runs of consecutive places on the agent's floor.
        if config.show_trail && trail.len() > 1 {
            let on_floor = |p: &[f64; 3]| self.ssg.floor_at(p[2]) == floor;
            let paint = paint_of(TRAIL);
            let stroke = Stroke {
                width: 4.0 * s,
                line_cap: LineCap::Round,
                line_join: LineJoin::Round,
                ..Stroke::default()
            };
            let mut pb = PathBuilder::new();
            let mut open = false;
            for p in trail {
                if !on_floor(p) {
                    open = false;
                    continue;
                }
                let (x, y) = px(*p);
                if open {
                    pb.line_to(x, y);
                } else {
                    pb.move_to(x, y);
                    open = true;
                }
            }
            if let Some(path) = pb.finish() {
                pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
            }
            for p in trail.iter().filter(|p| on_floor(p)) {
                let (x, y) = px(*p);
                fill_circle(&mut pixmap, x, y, 4.5 * s, TRAIL);
            }
        }

        let (cx, cy) = px(agent);
        // 5. Candidates: dashed lines first, then dots and numbers on top.
        let dash = StrokeDash::new(vec![10.0 * s, 7.0 * s], 0.0);
        let line = Stroke {
            width: 2.5 * s,
            line_cap: LineCap::Butt,
            dash,
            ..Stroke::default()
        };
        for (_, p) in candidates {
            let (x, y) = px(*p);
            let mut pb = PathBuilder::new();
            pb.move_to(cx, cy);
            pb.line_to(x, y);
            if let Some(path) = pb.finish() {
                let paint = paint_of(CANDIDATE_LINE);
                pixmap.stroke_path(&path, &paint, &line, Transform::identity(), None);
            }
        }
        let radius = 10.0 * s;
        for (n, p) in candidates {
            let (x, y) = px(*p);
            fill_circle(&mut pixmap, x, y, radius, CANDIDATE);
            stroke_circle(&mut pixmap, x, y, radius, 1.5 * s, CANDIDATE_OUTLINE);
            draw_text_anchored(
                &mut pixmap,
                &n.to_string(),
                (x + radius + 2.0 * s) as i32,
                (y - radius - 2.0 * s) as i32,
                Anchor::BottomLeft,
                label_scale,
                INK,
                Backdrop::Box {
                    colour: [255, 255, 255, 235],
                    padding: label_scale + 1,
                },
            );
        }

        // 6. The agent and its heading.
        // The heading in picture coordinates (y down): up when heading-up, else the heading.
        let (hs, hc) = heading.sin_cos();
        let dir = if config.heading_up {
            [0.0f32, -1.0]
        } else {
            [hs as f32, -hc as f32]
        };
        let len = 42.0 * s;
        let (tx, ty) = (cx + dir[0] * len, cy + dir[1] * len);
        let mut pb = PathBuilder::new();
        pb.move_to(cx, cy);
        pb.line_to(
            cx + dir[0] * (len - 12.0 * s),
            cy + dir[1] * (len - 12.0 * s),
        );
        if let Some(path) = pb.finish() {
            let stroke = Stroke {
                width: 5.0 * s,
                line_cap: LineCap::Butt,
                ..Stroke::default()
            };
            pixmap.stroke_path(
                &path,
                &paint_of(AGENT),
                &stroke,
                Transform::identity(),
                None,
            );
        }
        let (nx, ny) = (-dir[1], dir[0]);
        let back = len - 18.0 * s;
        let half = 10.0 * s;
        let mut pb = PathBuilder::new();
        pb.move_to(tx, ty);
        pb.line_to(
            cx + dir[0] * back + nx * half,
            cy + dir[1] * back + ny * half,
        );
        pb.line_to(
            cx + dir[0] * back - nx * half,
            cy + dir[1] * back - ny * half,
        );
        pb.close();
        if let Some(path) = pb.finish() {
            pixmap.fill_path(
                &path,
                &paint_of(AGENT),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
        fill_circle(&mut pixmap, cx, cy, 11.0 * s, AGENT);
        stroke_circle(&mut pixmap, cx, cy, 11.0 * s, 2.0 * s, [255, 255, 255, 255]);

        // 7. The legend, over everything.
        if let Some((legend, b, max_w)) = legend_at {
            legend.draw(&mut pixmap, b.x0, b.y0, max_w);
        }
        Ok((pixmap, placer))
    }

    /// The pixels the map's symbols take (the agent and its arrow, the candidates, their
    /// numbers and lines; the trail as pixels to avoid where possible), and the legend's
    /// place: the first corner free of them (the bottom left when none is).
    #[allow(clippy::too_many_arguments)]
    fn claim_symbols(
        &self,
        agent: [f64; 3],
        heading: f64,
        candidates: &[(usize, [f64; 3])],
        trail: &[[f64; 3]],
        floor: Option<usize>,
        config: &SpatialMapConfig,
        trail_drawn: bool,
    ) -> (LabelPlacer, Option<(Legend, PxBox, u32)>) {
        let size = config.size_px;
        let s = symbol_scale(size);
        let label_scale = (size / 512).max(1);
        let px = |p: [f64; 3]| to_pixel(agent, heading, p, config);
        let mut placer = LabelPlacer::new(size, size);
        let (cx, cy) = px(agent);
        placer.block(PxBox::around(cx, cy, 12.0 * s + 1.0));
        let (hs, hc) = heading.sin_cos();
        let dir = if config.heading_up {
            [0.0f32, -1.0]
        } else {
            [hs as f32, -hc as f32]
        };
        let len = 42.0 * s;
        placer.block_line((cx, cy), (cx + dir[0] * len, cy + dir[1] * len), 20.0 * s);
        let radius = 10.0 * s;
        for (n, p) in candidates {
            let (x, y) = px(*p);
            placer.block_line((cx, cy), (x, y), 2.5 * s);
            placer.block(PxBox::around(x, y, radius + 1.5 * s));
            // The number's box, as drawn: anchored bottom-left above the dot, with padding.
            let (w, h) = text_size(&n.to_string(), label_scale);
            let pad = label_scale + 1;
            let (x0, y1) = ((x + radius + 2.0 * s) as i32, (y - radius - 2.0 * s) as i32);
            placer.block(PxBox::new(x0, y1.saturating_sub(h as i32), w, h).grow(pad as i32));
        }
        if trail_drawn {
            let on_floor: Vec<(f32, f32)> = trail
                .iter()
                .filter(|p| self.ssg.floor_at(p[2]) == floor)
                .map(|p| px(*p))
                .collect();
            for w in on_floor.windows(2) {
                placer.avoid_line(w[0], w[1], 4.0 * s);
            }
            for &(x, y) in &on_floor {
                placer.avoid(PxBox::around(x, y, 4.5 * s));
            }
        }
        if !config.show_legend {
            return (placer, None);
        }
        let legend = self.legend(floor, candidates, trail_drawn, config);
        if legend.is_empty() {
            return (placer, None);
        }
        // A corner box a little over half the picture wide at most.
        let max_w = (size as f32 * 0.55) as u32;
        let (w, h) = legend.size(max_w);
        let m = 4;
        let (right, bottom) = (size as i32 - m - w as i32, size as i32 - m - h as i32);
        let spots =
            [(m, bottom), (right, bottom), (m, m), (right, m)].map(|(x, y)| PxBox::new(x, y, w, h));
        let b = match placer.place_first(LabelKind::Legend, &spots) {
            Some(b) => b,
            None => {
                placer.record(LabelKind::Legend, spots[0]);
                spots[0]
            }
        };
        (placer, Some((legend, b, max_w)))
    }

    /// The legend of the map: an entry for each kind of mark it shows.
    fn legend(
        &self,
        floor: Option<usize>,
        candidates: &[(usize, [f64; 3])],
        trail_drawn: bool,
        config: &SpatialMapConfig,
    ) -> Legend {
        let mut l = Legend::new((config.size_px / 512).clamp(1, 8));
        l.push(
            Key::Dot {
                fill: AGENT,
                outline: [255, 255, 255, 255],
            },
            if config.heading_up {
                "you (arrow: heading, up)"
            } else {
                "you (arrow: heading; north up)"
            },
        );
        if !candidates.is_empty() {
            l.push(
                Key::Dot {
                    fill: CANDIDATE,
                    outline: CANDIDATE_OUTLINE,
                },
                "candidate and its number",
            );
            l.push(
                Key::Line {
                    colour: CANDIDATE_LINE,
                    width: 2.5,
                    dashed: true,
                },
                "way to a candidate",
            );
        }
        if trail_drawn {
            l.push(
                Key::Line {
                    colour: TRAIL,
                    width: 4.0,
                    dashed: false,
                },
                "places visited",
            );
        }
        let Some(floor) = floor else { return l };
        if let Some(&r) = self.ssg.rooms_on(floor).first() {
            let [r, g, b] = room_colour(self.ssg.rooms[r].room_type);
            let [or, og, ob] = [r, g, b].map(|c| (c as f32 * 0.7) as u8);
            l.push(
                Key::Swatch {
                    fill: [r, g, b, 255],
                    outline: [or, og, ob, 255],
                },
                if config.show_room_labels {
                    "room (type written inside)"
                } else {
                    "room, coloured by type"
                },
            );
        }
        let occupancy = config.background == Background::Occupancy
            && self.occupied_cells.get(floor).is_some_and(|&n| n > 0);
        if occupancy {
            l.push(
                Key::Swatch {
                    fill: [OCCUPIED[0], OCCUPIED[1], OCCUPIED[2], 255],
                    outline: INK,
                },
                "wall or obstacle",
            );
        }
        if self.routes.get(floor).is_some_and(|r| !r.is_empty()) {
            l.push(
                Key::Line {
                    colour: ROUTE,
                    width: 1.2,
                    dashed: false,
                },
                "walkable edge",
            );
        }
        if self.object_marks {
            l.push(
                Key::Dot {
                    fill: [188, 189, 34, 255],
                    outline: INK,
                },
                "object, coloured by category",
            );
        }
        l
    }

    /// [`SpatialMap::render`] as `(width, height, RGB bytes)`, rows top first, for numpy
    /// (`array.reshape(height, width, 3)`).
    pub fn render_rgb(
        &self,
        agent: [f64; 3],
        heading: f64,
        candidates: &[(usize, [f64; 3])],
        trail: &[[f64; 3]],
        config: &SpatialMapConfig,
    ) -> Result<(u32, u32, Vec<u8>)> {
        let pixmap = self.render(agent, heading, candidates, trail, config)?;
        // The picture is opaque (an opaque background under source-over drawing), where the
        // fast conversion applies; the check is one vectorised pass.
        let opaque = pixmap.data().chunks_exact(4).fold(255u8, |m, p| m & p[3]) == 255;
        if opaque {
            return Ok(pixmap_to_rgb(&pixmap));
        }
        let mut out = vec![0u8; pixmap.pixels().len() * 3];
        for (o, p) in out.chunks_exact_mut(3).zip(pixmap.pixels()) {
            // The picture is opaque, so premultiplied and straight colours agree.
            if p.alpha() == 255 {
                o.copy_from_slice(&[p.red(), p.green(), p.blue()]);
            } else {
                let c = p.demultiply();
                o.copy_from_slice(&[c.red(), c.green(), c.blue()]);
            }
        }
        Ok((pixmap.width(), pixmap.height(), out))
    }

    /// The static layer of a floor for a configuration, drawn on first use and cached; `None`
    /// when it would be too large.
    fn static_layer(&self, floor: usize, config: &SpatialMapConfig) -> Option<Arc<StaticLayer>> {
        let key: LayerKey = (
            floor,
            config.metres_per_pixel().to_bits(),
            config.size_px,
            config.background == Background::Occupancy,
        );
        if let Some((_, layer)) = self.layers.entries().iter().find(|(k, _)| *k == key) {
            return layer.clone();
        }
        // Drawn without the lock, so that other floors and scales are not held up; a layer
        // drawn twice at once is the same both times.
        let layer = self.build_layer(floor, config).map(Arc::new);
        let mut entries = self.layers.entries();
        if let Some((_, existing)) = entries.iter().find(|(k, _)| *k == key) {
            return existing.clone();
        }
        if entries.len() >= MAX_CACHED_LAYERS {
            entries.remove(0);
        }
        entries.push((key, layer.clone()));
        layer
    }

    /// Draws the rooms of a floor and, with [`Background::Occupancy`], its occupied cells
    /// north up at the configuration's pixel size, over the floor's extent and a margin.
    fn build_layer(&self, floor: usize, config: &SpatialMapConfig) -> Option<StaticLayer> {
        let mpp = config.metres_per_pixel();
        let s = symbol_scale(config.size_px);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let mut extend = |p: [f64; 2]| {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        };
        for &r in self.ssg.rooms_on(floor) {
            for q in &self.ssg.rooms[r].polygon {
                if q[0].is_finite() && q[1].is_finite() {
                    extend([q[0], q[1]]);
                }
            }
        }
        let occupancy = match config.background {
            Background::Occupancy => self
                .occupancy
                .get(floor)
                .and_then(|o| Some((o.origin, o.level_for(mpp)?))),
            Background::None => None,
        };
        if let Some((origin, level)) = occupancy {
            extend(origin);
            extend([
                origin[0] + level.width as f64 * level.cell,
                origin[1] + level.height as f64 * level.cell,
            ]);
        }
        if !(lo[0] <= hi[0] && lo[1] <= hi[1]) {
            // Nothing on this floor: an empty layer resamples to white.
            return Some(StaticLayer {
                origin: [0.0; 2],
                width: 0,
                height: 0,
                pixels: Vec::new(),
            });
        }
        // A margin for the outlines.
        let pad = (1.5 * s).max(1.0) as f64 + 2.0;
        let (fw, fh) = (
            ((hi[0] - lo[0]) / mpp + 2.0 * pad).ceil(),
            ((hi[1] - lo[1]) / mpp + 2.0 * pad).ceil(),
        );
        if !(fw * fh).is_finite() || fw * fh > MAX_LAYER_PIXELS {
            return None;
        }
        let (width, height) = (fw.max(1.0) as usize, fh.max(1.0) as usize);
        let origin = [lo[0] - pad * mpp, hi[1] + pad * mpp];
        let mut pixmap = Pixmap::new(width as u32, height as u32)?;
        pixmap.fill(rgb(BACKGROUND));
        let to_layer = |q: [f64; 2]| {
            (
                ((q[0] - origin[0]) / mpp) as f32,
                ((origin[1] - q[1]) / mpp) as f32,
            )
        };
        let overlap = self.overlapping.get(floor).copied().unwrap_or(false);
        draw_rooms(&mut pixmap, &self.ssg, floor, s, overlap, to_layer);
        draw_routes(&mut pixmap, &self.routes[floor], s, to_layer);
        if self.object_marks {
            for o in &self.ssg.objects {
                let on_floor = self.ssg.floor_at(o.obb.center[2]) == Some(floor);
                if on_floor && !o.category.is_structural() {
                    let (x, y) = to_layer([o.obb.center[0], o.obb.center[1]]);
                    let [r, g, b] = o.category.colour();
                    fill_circle(&mut pixmap, x, y, (3.0 * s).max(2.0), [r, g, b, 255]);
                    stroke_circle(&mut pixmap, x, y, (3.0 * s).max(2.0), 1.0, INK);
                }
            }
        }
        if let Some((occ_origin, level)) = occupancy {
            // The cell column of each pixel column and the cell row of each pixel row, as
            // `Level::get` finds them for the pixel centres.
            let cell_index = |t: f64, o: f64, n: usize| {
                let i = ((t - o) / level.cell).floor();
                (i >= 0.0 && i < n as f64).then_some(i as usize)
            };
            let cols: Vec<Option<usize>> = (0..width)
                .map(|col| {
                    let x = origin[0] + (col as f64 + 0.5) * mpp;
                    cell_index(x, occ_origin[0], level.width)
                })
                .collect();
            let ink = opaque(OCCUPIED);
            for (row, line) in pixmap.pixels_mut().chunks_exact_mut(width).enumerate() {
                let y = origin[1] - (row as f64 + 0.5) * mpp;
                let Some(j) = cell_index(y, occ_origin[1], level.height) else {
                    continue;
                };
                let cells = &level.cells[j * level.width..(j + 1) * level.width];
                for (p, i) in line.iter_mut().zip(&cols) {
                    if i.is_some_and(|i| cells[i] != 0) {
                        *p = ink;
                    }
                }
            }
        }
        Some(StaticLayer {
            origin,
            width,
            height,
            pixels: pixmap.pixels().to_vec(),
        })
    }

    /// Darkens the pixels whose centre falls in an occupied cell of the floor.
    fn draw_occupancy(
        &self,
        pixmap: &mut Pixmap,
        floor: usize,
        agent: [f64; 3],
        heading: f64,
        config: &SpatialMapConfig,
    ) {
        let Some(occ) = self.occupancy.get(floor) else {
            return;
        };
        let mpp = config.metres_per_pixel();
        let Some(level) = occ.level_for(mpp) else {
            return;
        };
        let (right, up) = basis(heading, config.heading_up);
        let size = config.size_px as usize;
        let c = config.size_px as f64 / 2.0;
        let ink = opaque(OCCUPIED);
        let pixels = pixmap.pixels_mut();
        for row in 0..size {
            // World = agent + a·right + b·up with a = (x − c)·mpp, b = (c − y)·mpp.
            let b = (c - (row as f64 + 0.5)) * mpp;
            let row_x = agent[0] + b * up[0];
            let row_y = agent[1] + b * up[1];
            for col in 0..size {
                let a = ((col as f64 + 0.5) - c) * mpp;
                let x = row_x + a * right[0];
                let y = row_y + a * right[1];
                if level.get(occ.origin, x, y) {
                    pixels[row * size + col] = ink;
                }
            }
        }
    }

    /// Writes each room's type inside the part of it within the picture, as near that part's
    /// centre as `placer` finds free: at the map's text scale, else abbreviated, else at scale
    /// 1; left out when no form fits. The smallest parts, with the fewest spots, go first.
    fn draw_room_labels(
        &self,
        pixmap: &mut Pixmap,
        floor: usize,
        agent: [f64; 3],
        heading: f64,
        config: &SpatialMapConfig,
        placer: &mut LabelPlacer,
    ) {
        let size = config.size_px as f64;
        let scale = (config.size_px / 512).max(1);
        let mut visible: Vec<(f64, usize, Vec<[f64; 2]>)> = Vec::new();
        for &r in self.ssg.rooms_on(floor) {
            let poly: Vec<[f64; 2]> = self.ssg.rooms[r]
                .polygon
                .iter()
                .map(|q| {
                    let (x, y) = to_pixel(agent, heading, [q[0], q[1], 0.0], config);
                    [x as f64, y as f64]
                })
                .collect();
            let part = clip_to_square(&poly, size);
            if part.len() >= 3 {
                visible.push((polygon_area(&part).abs(), r, part));
            }
        }
        visible.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (_, r, part) in visible {
            let full = self.ssg.rooms[r].room_type.name();
            let short = abbreviate(full);
            let mut forms: Vec<(&str, u32)> = vec![(full, scale)];
            if let Some(a) = &short {
                forms.push((a, scale));
            }
            if scale > 1 {
                forms.push((full, 1));
                if let Some(a) = &short {
                    forms.push((a, 1));
                }
            }
            // The drawn box: the text and its halo (a font pixel on every side).
            let sizes: Vec<(u32, u32)> = forms
                .iter()
                .map(|&(t, k)| {
                    let (w, h) = text_size(t, k);
                    (w + 2 * k, h + 2 * k)
                })
                .collect();
            let [cx, cy] = polygon_centroid(&part);
            let at = if polygon_contains(&part, [cx, cy]) {
                (cx as f32, cy as f32)
            } else {
                // A concave part whose centroid lies outside: start from its first corner.
                (part[0][0] as f32, part[0][1] as f32)
            };
            if let Some((k, b)) = placer.place_in(LabelKind::Room, &part, at, &sizes) {
                let (text, k_scale) = forms[k];
                draw_text_styled(
                    pixmap,
                    text,
                    b.x0 + k_scale as i32,
                    b.y0 + k_scale as i32,
                    k_scale,
                    INK,
                    Backdrop::Halo(HALO),
                );
            }
        }
    }
}

/// Fails unless the agent's position and heading are finite.
/// The checks both the picture and the text make: a valid configuration, a finite pose and
/// finite candidates.
fn check_inputs(
    agent: [f64; 3],
    heading: f64,
    candidates: &[(usize, [f64; 3])],
    config: &SpatialMapConfig,
) -> Result<()> {
    config.validate()?;
    check_pose(agent, heading)?;
    match candidates
        .iter()
        .find(|(_, p)| !p.iter().all(|v| v.is_finite()))
    {
        Some((n, p)) => Err(EnvError::Config(format!(
            "spatial map candidate {n} has a non-finite position {p:?}"
        ))),
        None => Ok(()),
    }
}

fn check_pose(agent: [f64; 3], heading: f64) -> Result<()> {
    if !agent.iter().all(|v| v.is_finite()) {
        return Err(EnvError::Config(format!(
            "spatial map agent position must be finite, got {agent:?}"
        )));
    }
    if !heading.is_finite() {
        return Err(EnvError::Config(format!(
            "spatial map agent heading must be finite, got {heading}"
        )));
    }
    Ok(())
}

/// The size of the map's symbols relative to a 1024-pixel picture.
fn symbol_scale(size_px: u32) -> f32 {
    (size_px as f32 / 1024.0).max(0.25)
}

fn opaque(c: [u8; 3]) -> PremultipliedColorU8 {
    PremultipliedColorU8::from_rgba(c[0], c[1], c[2], 255)
        .unwrap_or(PremultipliedColorU8::TRANSPARENT)
}

/// Fills each room of a floor with the colour of its type, then outlines every room a little
/// darker over all the fills, `px` placing its world x-y corners on the pixmap. With
/// `overlapping`, the fills are translucent, so that where rooms overlap both show.
fn draw_rooms(
    pixmap: &mut Pixmap,
    ssg: &Ssg,
    floor: usize,
    s: f32,
    overlapping: bool,
    px: impl Fn([f64; 2]) -> (f32, f32),
) {
    let paths: Vec<(tiny_skia::Path, [u8; 3])> = ssg
        .rooms_on(floor)
        .iter()
        .filter_map(|&r| {
            let room = &ssg.rooms[r];
            let path = polygon_path(room.polygon.iter().map(|q| px([q[0], q[1]])))?;
            Some((path, room_colour(room.room_type)))
        })
        .collect();
    let alpha = if overlapping { OVERLAP_FILL_ALPHA } else { 255 };
    for (path, [cr, cg, cb]) in &paths {
        let mut paint = Paint::default();
        paint.set_color_rgba8(*cr, *cg, *cb, alpha);
        paint.anti_alias = true;
        pixmap.fill_path(path, &paint, FillRule::Winding, Transform::identity(), None);
    }
    let stroke = Stroke {
        width: (1.5 * s).max(1.0),
        line_join: LineJoin::Round,
        ..Stroke::default()
    };
    // Darker outlines where fills overlap, so that each hull reads as a line of its own.
    let shade = if overlapping { 0.55 } else { 0.7 };
    for (path, c) in &paths {
        let [r, g, b] = c.map(|v| (v as f32 * shade) as u8);
        let mut paint = Paint::default();
        paint.set_color_rgba8(r, g, b, 255);
        paint.anti_alias = true;
        pixmap.stroke_path(path, &paint, &stroke, Transform::identity(), None);
    }
}

/// Whether two rooms of a floor overlap by more than a sliver: a corner of one, moved 5 cm
/// towards its room's centroid, lies inside the other. Rooms that only share a wall do not.
fn rooms_overlap(ssg: &Ssg, floor: usize) -> bool {
    let rooms: Vec<&Vec<[f64; 2]>> = ssg
        .rooms_on(floor)
        .iter()
        .map(|&r| &ssg.rooms[r].polygon)
        .filter(|p| p.len() >= 3)
        .collect();
    let inset = |poly: &[[f64; 2]]| -> Vec<[f64; 2]> {
        let c = polygon_centroid(poly);
        poly.iter()
            .map(|p| {
                let (dx, dy) = (c[0] - p[0], c[1] - p[1]);
                let d = dx.hypot(dy);
                if d > 0.05 {
                    [p[0] + dx / d * 0.05, p[1] + dy / d * 0.05]
                } else {
                    c
                }
            })
            .collect()
    };
    let insets: Vec<Vec<[f64; 2]>> = rooms.iter().map(|p| inset(p)).collect();
    (0..rooms.len()).any(|i| {
        (0..rooms.len()).any(|j| i != j && insets[i].iter().any(|&p| polygon_contains(rooms[j], p)))
    })
}

fn draw_routes(
    pixmap: &mut Pixmap,
    segments: &[[[f64; 2]; 2]],
    s: f32,
    px: impl Fn([f64; 2]) -> (f32, f32),
) {
    if segments.is_empty() {
        return;
    }
    let mut pb = PathBuilder::new();
    for [a, b] in segments {
        let ((ax, ay), (bx, by)) = (px(*a), px(*b));
        pb.move_to(ax, ay);
        pb.line_to(bx, by);
    }
    let Some(path) = pb.finish() else { return };
    let stroke = Stroke {
        width: (1.2 * s).max(1.0),
        ..Stroke::default()
    };
    pixmap.stroke_path(
        &path,
        &paint_of(ROUTE),
        &stroke,
        Transform::identity(),
        None,
    );
}

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgba8(c[0], c[1], c[2], 255)
}

fn paint_of(c: [u8; 4]) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color_rgba8(c[0], c[1], c[2], c[3]);
    paint.anti_alias = true;
    paint
}

fn polygon_path(points: impl Iterator<Item = (f32, f32)>) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    let mut n = 0;
    for (x, y) in points {
        if n == 0 {
            pb.move_to(x, y);
        } else {
            pb.line_to(x, y);
        }
        n += 1;
    }
    if n < 3 {
        return None;
    }
    pb.close();
    pb.finish()
}

fn fill_circle(pixmap: &mut Pixmap, x: f32, y: f32, r: f32, c: [u8; 4]) {
    if let Some(path) = PathBuilder::from_circle(x, y, r) {
        pixmap.fill_path(
            &path,
            &paint_of(c),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
}

fn stroke_circle(pixmap: &mut Pixmap, x: f32, y: f32, r: f32, width: f32, c: [u8; 4]) {
    if let Some(path) = PathBuilder::from_circle(x, y, r) {
        let stroke = Stroke {
            width,
            ..Stroke::default()
        };
        pixmap.stroke_path(&path, &paint_of(c), &stroke, Transform::identity(), None);
    }
}

/// The part of a polygon inside the square `[0, size]²` (Sutherland–Hodgman).
fn clip_to_square(poly: &[[f64; 2]], size: f64) -> Vec<[f64; 2]> {
    let mut out = poly.to_vec();
    // Each edge of the square as (axis, bound, keep the side below the bound).
    for (axis, bound, below) in [
        (0, 0.0, false),
        (0, size, true),
        (1, 0.0, false),
        (1, size, true),
    ] {
        let inside = |p: &[f64; 2]| {
            if below {
                p[axis] <= bound
            } else {
                p[axis] >= bound
            }
        };
        let input = std::mem::take(&mut out);
        let n = input.len();
        for i in 0..n {
            let (a, b) = (input[i], input[(i + 1) % n]);
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                out.push(a);
            }
            if ia != ib {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

/// The 8 direction sectors, clockwise from straight ahead, each 45° wide: the compass
/// image's direction names, so that every observation speaks of directions in the same words.
pub const SECTORS: [&str; 8] = DIRECTIONS;

/// The sector ([`SECTORS`]) in which `p` lies as seen by an agent at `agent` facing `heading`
/// (radians, 0 = +y, clockwise positive), by the angle of its x-y offset from the heading:
/// "front" within ±22.5°, "front-right" from 22.5° to 67.5° to the right, and so on. A point at
/// the agent's position is "front".
pub fn sector(agent: [f64; 3], heading: f64, p: [f64; 3]) -> &'static str {
    let (right, ahead) = basis(heading, true);
    let d = [p[0] - agent[0], p[1] - agent[1]];
    let a = d[0] * ahead[0] + d[1] * ahead[1];
    let r = d[0] * right[0] + d[1] * right[1];
    // Clockwise angle from the heading, in [0, 360).
    let angle = r.atan2(a).to_degrees().rem_euclid(360.0);
    let index = ((angle + 22.5) / 45.0).floor() as usize % 8;
    SECTORS[index]
}

/// The spatial map in words for text-only models; see the module documentation for the form.
/// Directions are relative to the agent's heading whatever [`SpatialMapConfig::heading_up`]
/// says; distances are horizontal, in metres to 0.1 m. On invalid input (see
/// [`try_map_text`]) the text says why there is no map.
pub fn map_text(
    ssg: &Ssg,
    agent: [f64; 3],
    heading: f64,
    candidates: &[(usize, [f64; 3])],
    config: &SpatialMapConfig,
) -> String {
    try_map_text(ssg, agent, heading, candidates, config)
        .unwrap_or_else(|e| format!("Spatial map unavailable: {e}.\n"))
}

/// [`map_text`], failing on an invalid configuration or a non-finite agent pose or candidate.
pub fn try_map_text(
    ssg: &Ssg,
    agent: [f64; 3],
    heading: f64,
    candidates: &[(usize, [f64; 3])],
    config: &SpatialMapConfig,
) -> Result<String> {
    use std::fmt::Write;
    check_inputs(agent, heading, candidates, config)?;
    let room_name = |r: usize| format!("{} (room {})", ssg.rooms[r].room_type.name(), r);
    let mut out = String::new();
    let location = ssg.locate(agent);
    let here = location.and_then(|l| l.room);
    match location {
        None => {
            let _ = writeln!(out, "Spatial map: the scene has no floors.");
        }
        Some(l) => {
            let place = match here {
                Some(r) => format!("you are in the {}", room_name(r)),
                None => "you are in no room".to_string(),
            };
            let _ = writeln!(
                out,
                "Spatial map of floor {} (radius {:.1} m): {place}.",
                l.floor, config.radius
            );
        }
    }
    let rooms = ssg.rooms_within(agent, config.radius);
    let _ = writeln!(out, "Rooms within {:.1} m:", config.radius);
    if rooms.is_empty() {
        let _ = writeln!(out, "- none");
    }
    for (r, d) in rooms {
        // The agent's own room has no direction or distance: it is all around.
        if Some(r) == here {
            let _ = writeln!(out, "- {}: you are here", room_name(r));
            continue;
        }
        let c = ssg.rooms[r].centroid;
        let dir = sector(agent, heading, [c[0], c[1], agent[2]]);
        let _ = writeln!(out, "- {}: {dir}, {d:.1} m", room_name(r));
    }
    let _ = writeln!(out, "Candidates:");
    if candidates.is_empty() {
        let _ = writeln!(out, "- none");
    }
    let agent_floor = location.map(|l| l.floor);
    for (n, p) in candidates {
        let d = ((p[0] - agent[0]).powi(2) + (p[1] - agent[1]).powi(2)).sqrt();
        let dir = sector(agent, heading, *p);
        let loc = ssg.locate(*p);
        let room = match loc.and_then(|l| l.room) {
            Some(r) => room_name(r),
            None => "no room".to_string(),
        };
        let floor = match loc.map(|l| l.floor) {
            Some(f) if Some(f) != agent_floor => format!(" on floor {f}"),
            _ => String::new(),
        };
        let _ = writeln!(out, "- {n}: {dir}, {d:.1} m, {room}{floor}");
    }
    Ok(out)
}
