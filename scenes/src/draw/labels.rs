//! Labels on a picture that must not cover one another nor what the picture marks.
//!
//! Every picture places its labels through one [`LabelPlacer`]: the picture first tells it
//! what must stay visible (marker boxes, strokes such as the spatial map's candidate lines,
//! the legend), then asks for a spot for each label; the placer answers with the first free
//! box among candidate positions, greedily, in the order the picture asks (so the label that
//! matters most, or has the fewest spots, is asked for first). A label is moved within its
//! room (or beside its object), then shrunk (each size the picture offers, for example a
//! smaller scale or an abbreviation), and left out only when no spot of any size is free.
//! A picture keeps the placer after drawing, so that tests can check what it placed.
//!
//! The cost is a few hundred box tests per label against a few dozen obstacles, well under a
//! millisecond for a picture's labels; candidate spots are capped per size
//! ([`MAX_SPOTS`]) so that a huge room does not cost more.
//!
//! Also here: the point inside a room where its label is wanted ([`label_point`]) and the
//! object labels of plans ([`draw_object_label`]).

use super::canvas::{Bounds, Canvas};
use super::glyphs;
use crate::geometry::{point_segment_distance, polygon_contains};

/// The most candidate spots tried for one size of one label.
pub const MAX_SPOTS: usize = 600;

/// Where a room's label goes: its centroid, unless that lies outside the room or within
/// 0.4 m of its outline (an L-shaped room), then the point of the room farthest from its
/// outline on a 10 cm grid.
pub fn label_point(room: &crate::scene::Room) -> [f64; 2] {
    let poly = &room.polygon;
    let clearance = |p: [f64; 2]| {
        (0..poly.len())
            .map(|i| point_segment_distance(p, poly[i], poly[(i + 1) % poly.len()]))
            .fold(f64::INFINITY, f64::min)
    };
    let c = room.centroid();
    if poly.len() < 3 || (room.contains_xy(c) && clearance(c) >= 0.4) {
        return c;
    }
    let mut b = Bounds::default();
    poly.iter().for_each(|p| b.add(*p));
    if b.is_empty() {
        return c;
    }
    // At most 60 steps a side, at least 10 cm apart.
    let step = ((b.hi[0] - b.lo[0]).max(b.hi[1] - b.lo[1]) / 60.0).max(0.1);
    let mut best = (f64::NEG_INFINITY, c);
    let mut y = b.lo[1] + step / 2.0;
    while y < b.hi[1] {
        let mut x = b.lo[0] + step / 2.0;
        while x < b.hi[0] {
            let p = [x, y];
            if room.contains_xy(p) {
                // Prefer points near the centroid among those nearly as clear as the best.
                let d = clearance(p) - 0.05 * ((x - c[0]).hypot(y - c[1]));
                if d > best.0 {
                    best = (d, p);
                }
            }
            x += step;
        }
        y += step;
    }
    best.1
}

/// A box of pixels, `x0 ≤ x < x1`, `y0 ≤ y < y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PxBox {
    /// The left edge (inclusive).
    pub x0: i32,
    /// The top edge (inclusive).
    pub y0: i32,
    /// The right edge (exclusive).
    pub x1: i32,
    /// The bottom edge (exclusive).
    pub y1: i32,
}

impl PxBox {
    /// The box `w × h` pixels wide and high with its top-left corner at `(x, y)`.
    pub fn new(x: i32, y: i32, w: u32, h: u32) -> Self {
        Self {
            x0: x,
            y0: y,
            x1: x.saturating_add(w.min(i32::MAX as u32) as i32),
            y1: y.saturating_add(h.min(i32::MAX as u32) as i32),
        }
    }

    /// The box `w × h` centred on `(x, y)` (rounded to whole pixels).
    pub fn centred(x: f32, y: f32, w: u32, h: u32) -> Self {
        let x0 = (x - w as f32 / 2.0).round();
        let y0 = (y - h as f32 / 2.0).round();
        Self::new(to_i32(x0), to_i32(y0), w, h)
    }

    /// The box around a disc of radius `r` centred on `(x, y)`.
    pub fn around(x: f32, y: f32, r: f32) -> Self {
        Self {
            x0: to_i32((x - r).floor()),
            y0: to_i32((y - r).floor()),
            x1: to_i32((x + r).ceil()),
            y1: to_i32((y + r).ceil()),
        }
    }

    /// The box grown by `d` pixels on every side.
    pub fn grow(self, d: i32) -> Self {
        Self {
            x0: self.x0.saturating_sub(d),
            y0: self.y0.saturating_sub(d),
            x1: self.x1.saturating_add(d),
            y1: self.y1.saturating_add(d),
        }
    }

    /// The smallest box holding both.
    pub fn union(self, o: PxBox) -> Self {
        Self {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }

    /// The width in pixels.
    pub fn width(&self) -> u32 {
        (self.x1 as i64 - self.x0 as i64).max(0) as u32
    }

    /// The height in pixels.
    pub fn height(&self) -> u32 {
        (self.y1 as i64 - self.y0 as i64).max(0) as u32
    }

    /// Whether the two boxes share a pixel.
    pub fn overlaps(&self, o: &PxBox) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    /// Whether a stroke (a segment drawn `2·half_width` wide) covers part of the box.
    pub fn crosses(&self, s: &Stroke) -> bool {
        let hw = s.half_width.max(0.0);
        segment_hits_rect(
            s.a,
            s.b,
            [
                self.x0 as f32 - hw,
                self.y0 as f32 - hw,
                self.x1 as f32 + hw,
                self.y1 as f32 + hw,
            ],
        )
    }

    /// Whether the box lies within a `width × height` picture.
    pub fn within(&self, width: u32, height: u32) -> bool {
        self.x0 >= 0
            && self.y0 >= 0
            && self.x1 as i64 <= width as i64
            && self.y1 as i64 <= height as i64
    }
}

fn to_i32(v: f32) -> i32 {
    if v.is_finite() {
        v.clamp(i32::MIN as f32 / 2.0, i32::MAX as f32 / 2.0) as i32
    } else {
        i32::MIN / 2
    }
}

/// Whether the segment `a`–`b` meets the rectangle `[x0, y0, x1, y1]`, in pixels.
fn segment_hits_rect(a: (f32, f32), b: (f32, f32), r: [f32; 4]) -> bool {
    crate::geometry::segment_meets_rect(
        [a.0 as f64, a.1 as f64],
        [b.0 as f64, b.1 as f64],
        r.map(f64::from),
    )
}

/// A straight stroke of a picture, in pixels: from `a` to `b`, `2·half_width` wide.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stroke {
    /// One end.
    pub a: (f32, f32),
    /// The other end.
    pub b: (f32, f32),
    /// Half the drawn width.
    pub half_width: f32,
}

/// What a placed box holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelKind {
    /// A room's label (its type, and on plans its id).
    Room,
    /// An object's name.
    Object,
    /// The legend.
    Legend,
}

/// Places labels greedily where they cover neither what the picture marks nor one another;
/// see the module documentation.
#[derive(Debug, Clone)]
pub struct LabelPlacer {
    width: u32,
    height: u32,
    /// Marker boxes; `true` for those that may be covered when nothing else is free.
    boxes: Vec<(PxBox, bool)>,
    /// Strokes; `true` as for boxes.
    strokes: Vec<(Stroke, bool)>,
    placed: Vec<(LabelKind, PxBox)>,
}

/// The pixels kept free between a label and anything else: with the labels' halos, a little
/// more than the font's word space, so that two labels side by side do not read as one.
const GAP: i32 = 4;

impl LabelPlacer {
    /// A placer for a `width × height` picture with nothing on it yet.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            boxes: Vec::new(),
            strokes: Vec::new(),
            placed: Vec::new(),
        }
    }

    /// Keeps labels off a box the picture marks (a dot, a number, an arrow).
    pub fn block(&mut self, b: PxBox) {
        self.boxes.push((b, false));
    }

    /// Keeps labels off a box when any other spot is free (for example a viewpoint dot).
    pub fn avoid(&mut self, b: PxBox) {
        self.boxes.push((b, true));
    }

    /// Keeps labels off a stroke from `a` to `b`, `width` pixels wide.
    pub fn block_line(&mut self, a: (f32, f32), b: (f32, f32), width: f32) {
        if let Some(s) = stroke_of(a, b, width) {
            self.strokes.push((s, false));
        }
    }

    /// Keeps labels off a stroke when any other spot is free (for example the trail).
    pub fn avoid_line(&mut self, a: (f32, f32), b: (f32, f32), width: f32) {
        if let Some(s) = stroke_of(a, b, width) {
            self.strokes.push((s, true));
        }
    }

    /// Records a box a picture placed itself (its legend in a band of its own), so that the
    /// record of what was placed is whole.
    pub fn record(&mut self, kind: LabelKind, b: PxBox) {
        self.placed.push((kind, b));
    }

    /// The boxes placed so far, in the order they were placed.
    pub fn placed(&self) -> &[(LabelKind, PxBox)] {
        &self.placed
    }

    /// The strokes labels are kept off (the soft ones included).
    pub fn strokes(&self) -> impl Iterator<Item = &Stroke> {
        self.strokes.iter().map(|(s, _)| s)
    }

    /// The marker boxes labels are kept off that may never be covered.
    pub fn blocked(&self) -> impl Iterator<Item = &PxBox> {
        self.boxes.iter().filter(|(_, soft)| !soft).map(|(b, _)| b)
    }

    /// Whether a label may take `b`: inside the picture, clear of every placed label and hard
    /// obstacle, and with `strict` of the soft ones too.
    pub fn is_free(&self, b: &PxBox, strict: bool) -> bool {
        if !b.within(self.width, self.height) {
            return false;
        }
        let g = b.grow(GAP);
        self.placed.iter().all(|(_, p)| !p.overlaps(&g))
            && self
                .boxes
                .iter()
                .all(|(o, soft)| (*soft && !strict) || !o.overlaps(&g))
            && self
                .strokes
                .iter()
                .all(|(s, soft)| (*soft && !strict) || !g.crosses(s))
    }

    /// Takes the first free box of `spots` (clear of the soft obstacles if any is, else of the
    /// hard ones only) and returns it, or `None` when none is free.
    pub fn place_first(&mut self, kind: LabelKind, spots: &[PxBox]) -> Option<PxBox> {
        let found = [true, false]
            .into_iter()
            .find_map(|strict| spots.iter().find(|b| self.is_free(b, strict)))
            .copied()?;
        self.placed.push((kind, found));
        Some(found)
    }

    /// Places a label of one of `sizes` (pixels, the preferred first) inside `region` (a
    /// polygon in pixels; empty for anywhere in the picture), as near `at` as is free: the
    /// first size that fits somewhere, clear of the soft obstacles where it can be. Returns
    /// the index of the size used and the box taken, or `None` when no size fits anywhere.
    pub fn place_in(
        &mut self,
        kind: LabelKind,
        region: &[[f64; 2]],
        at: (f32, f32),
        sizes: &[(u32, u32)],
    ) -> Option<(usize, PxBox)> {
        if !(at.0.is_finite() && at.1.is_finite()) {
            return None;
        }
        for (k, &(w, h)) in sizes.iter().enumerate() {
            if w == 0 || h == 0 || w > self.width || h > self.height {
                continue;
            }
            // One pass, nearest first: the first spot clear of everything wins; failing that,
            // the first clear of the hard obstacles. Containment is tested only for spots
            // that get that far.
            let mut relaxed = None;
            for b in self.spots(region, at, w, h) {
                if region.len() >= 3 && !box_inside(&b, region) {
                    continue;
                }
                if self.is_free(&b, true) {
                    self.placed.push((kind, b));
                    return Some((k, b));
                }
                if relaxed.is_none() && self.is_free(&b, false) {
                    relaxed = Some(b);
                }
            }
            if let Some(b) = relaxed {
                self.placed.push((kind, b));
                return Some((k, b));
            }
        }
        None
    }

    /// Boxes `w × h` within the extent of `region` (and the picture) on a grid around `at`,
    /// nearest first, at most [`MAX_SPOTS`]; whether each lies inside `region` is the caller's
    /// test.
    fn spots(&self, region: &[[f64; 2]], at: (f32, f32), w: u32, h: u32) -> Vec<PxBox> {
        // The area the box's centre may lie in: the region's extent within the picture.
        let (half_w, half_h) = (w as f64 / 2.0, h as f64 / 2.0);
        let (mut lo, mut hi) = ([0.0f64, 0.0], [self.width as f64, self.height as f64]);
        if region.len() >= 3 {
            let mut b = Bounds::default();
            region.iter().for_each(|p| b.add(*p));
            if b.is_empty() {
                return Vec::new();
            }
            lo = [lo[0].max(b.lo[0]), lo[1].max(b.lo[1])];
            hi = [hi[0].min(b.hi[0]), hi[1].min(b.hi[1])];
        }
        let (lo, hi) = (
            [lo[0] + half_w, lo[1] + half_h],
            [hi[0] - half_w, hi[1] - half_h],
        );
        if lo[0] > hi[0] || lo[1] > hi[1] {
            return Vec::new();
        }
        // Steps of a quarter of the width and half the height, coarser when the area would
        // give too many spots.
        let (mut sx, mut sy) = ((w as f64 / 4.0).max(2.0), (h as f64 / 2.0).max(2.0));
        let count = |sx: f64, sy: f64| {
            (((hi[0] - lo[0]) / sx).floor() + 1.0) * (((hi[1] - lo[1]) / sy).floor() + 1.0)
        };
        let n = count(sx, sy);
        if n > MAX_SPOTS as f64 {
            let f = (n / MAX_SPOTS as f64).sqrt();
            sx *= f;
            sy *= f;
        }
        // The grid is anchored on `at` (clamped into the area), so that `at` itself is a spot.
        let ax = (at.0 as f64).clamp(lo[0], hi[0]);
        let ay = (at.1 as f64).clamp(lo[1], hi[1]);
        let i0 = -((ax - lo[0]) / sx).floor() as i64;
        let i1 = ((hi[0] - ax) / sx).floor() as i64;
        let j0 = -((ay - lo[1]) / sy).floor() as i64;
        let j1 = ((hi[1] - ay) / sy).floor() as i64;
        let mut out: Vec<(f64, PxBox)> = Vec::new();
        for j in j0..=j1 {
            for i in i0..=i1 {
                let (x, y) = (ax + i as f64 * sx, ay + j as f64 * sy);
                let b = PxBox::centred(x as f32, y as f32, w, h);
                let d = (x - at.0 as f64).powi(2) + (y - at.1 as f64).powi(2);
                out.push((d, b));
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out.truncate(MAX_SPOTS);
        out.into_iter().map(|(_, b)| b).collect()
    }
}

fn stroke_of(a: (f32, f32), b: (f32, f32), width: f32) -> Option<Stroke> {
    let finite = [a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite());
    finite.then_some(Stroke {
        a,
        b,
        half_width: width.max(0.0) / 2.0,
    })
}

/// Whether a box lies inside a polygon: its corners inside and none of the polygon's corners
/// strictly inside the box (which catches the notch of an L-shaped room).
fn box_inside(b: &PxBox, poly: &[[f64; 2]]) -> bool {
    let (x0, y0, x1, y1) = (b.x0 as f64, b.y0 as f64, b.x1 as f64, b.y1 as f64);
    [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
        .iter()
        .all(|&c| polygon_contains(poly, c))
        && !poly
            .iter()
            .any(|p| p[0] > x0 && p[0] < x1 && p[1] > y0 && p[1] < y1)
}

/// Writes a label on an object's box, or just above, below, right or left of it when that
/// spot is taken; leaves it out when all are.
pub(crate) fn draw_object_label(
    canvas: &mut Canvas,
    name: &str,
    obb: &crate::geometry::Obb,
    placer: &mut LabelPlacer,
) {
    let (w, h) = glyphs::text_size(name, 1);
    // The halo adds a pixel on every side.
    let (bw, bh) = (w + 2, h + 2);
    let foot = obb.footprint().map(|p| canvas.frame.px(p));
    let fold = |f: fn(f32, f32) -> f32, init: f32, k: usize| {
        foot.iter()
            .map(|p| if k == 0 { p.0 } else { p.1 })
            .fold(init, f)
    };
    let (left, right) = (
        fold(f32::min, f32::INFINITY, 0),
        fold(f32::max, f32::NEG_INFINITY, 0),
    );
    let (top, bottom) = (
        fold(f32::min, f32::INFINITY, 1),
        fold(f32::max, f32::NEG_INFINITY, 1),
    );
    let (cx, cy) = canvas.frame.px([obb.center[0], obb.center[1]]);
    let (hw, hh) = (bw as f32 / 2.0, bh as f32 / 2.0);
    let spots = [
        (cx, cy),
        (cx, top - 2.0 - hh),
        (cx, bottom + 2.0 + hh),
        (right + 2.0 + hw, cy),
        (left - 2.0 - hw, cy),
    ]
    .map(|(x, y)| PxBox::centred(x, y, bw, bh));
    if let Some(b) = placer.place_first(LabelKind::Object, &spots) {
        glyphs::draw_text(
            canvas.pixmap,
            name,
            b.x0 + 1,
            b.y0 + 1,
            1,
            [20, 20, 25, 255],
            Some([255, 255, 255, 190]),
        );
    }
}

/// A shorter form of a room's name for a label that does not fit: without its "room" ("living
/// room" → "living", "bedroom" → "bed"), else its first word, else its first four letters and
/// a dot. `None` when the name is short already.
pub fn abbreviate(name: &str) -> Option<String> {
    let short = if let Some(s) = name.strip_suffix(" room") {
        s.to_string()
    } else if let Some(s) = name.strip_suffix("room").filter(|s| !s.is_empty()) {
        s.to_string()
    } else if let Some((first, _)) = name.split_once(' ') {
        first.to_string()
    } else {
        let head: String = name.chars().take(4).collect();
        format!("{head}.")
    };
    (short.chars().count() < name.chars().count()).then_some(short)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strokes_and_boxes_block_spots() {
        let mut p = LabelPlacer::new(200, 100);
        p.block_line((0.0, 50.0), (200.0, 50.0), 2.0);
        let b = PxBox::centred(100.0, 50.0, 40, 10);
        assert!(!p.is_free(&b, false));
        assert!(p.is_free(&PxBox::centred(100.0, 30.0, 40, 10), true));
        // Moved off the line, inside the room.
        let room = [[10.0, 10.0], [190.0, 10.0], [190.0, 90.0], [10.0, 90.0]];
        let (k, got) = p
            .place_in(LabelKind::Room, &room, (100.0, 50.0), &[(40, 10)])
            .unwrap();
        assert_eq!(k, 0);
        assert!(!got.crosses(&p.strokes().next().copied().unwrap()));
        assert!(box_inside(&got, &room));
        // A second label avoids the first.
        let (_, second) = p
            .place_in(LabelKind::Room, &room, (100.0, 50.0), &[(40, 10)])
            .unwrap();
        assert!(!second.grow(GAP).overlaps(&got));
        // Too large for the room: the smaller size, or nothing.
        let small = [[0.0, 0.0], [30.0, 0.0], [30.0, 20.0], [0.0, 20.0]];
        assert_eq!(
            p.place_in(LabelKind::Room, &small, (15.0, 10.0), &[(60, 10), (20, 8)])
                .map(|(k, _)| k),
            Some(1)
        );
        assert!(p
            .place_in(LabelKind::Room, &small, (15.0, 10.0), &[(60, 10)])
            .is_none());
    }

    #[test]
    fn soft_obstacles_are_covered_only_when_nothing_else_is_free() {
        let mut p = LabelPlacer::new(100, 20);
        p.avoid(PxBox::new(0, 0, 50, 20));
        let spots = [PxBox::new(10, 5, 20, 10), PxBox::new(60, 5, 20, 10)];
        assert_eq!(p.place_first(LabelKind::Object, &spots), Some(spots[1]));
        assert_eq!(p.place_first(LabelKind::Object, &spots), Some(spots[0]));
        assert_eq!(p.place_first(LabelKind::Object, &spots), None);
    }

    #[test]
    fn segments_meet_rectangles() {
        let r = [0.0, 0.0, 10.0, 10.0];
        assert!(segment_hits_rect((-5.0, 5.0), (15.0, 5.0), r));
        assert!(segment_hits_rect((5.0, 5.0), (6.0, 6.0), r));
        assert!(!segment_hits_rect((-5.0, -1.0), (15.0, -1.0), r));
        assert!(!segment_hits_rect((-5.0, 20.0), (20.0, 12.0), r));
        assert!(segment_hits_rect((-5.0, 12.0), (12.0, -5.0), r));
    }

    #[test]
    fn abbreviations_are_shorter() {
        assert_eq!(abbreviate("living room").as_deref(), Some("living"));
        assert_eq!(abbreviate("bedroom").as_deref(), Some("bed"));
        assert_eq!(abbreviate("laundry room").as_deref(), Some("laundry"));
        assert_eq!(abbreviate("hallway").as_deref(), Some("hall."));
        assert_eq!(abbreviate("gym"), None);
    }
}
