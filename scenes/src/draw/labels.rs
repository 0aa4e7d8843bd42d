//! Labels on a plan that must not cover one another: boxes of pixels ([`PxBox`]) that labels
//! already drawn have taken, object labels placed on, above or below their object
//! ([`draw_object_label`]), and the point inside a room where its label goes
//! ([`label_point`]).

use super::canvas::{Bounds, Canvas};
use super::glyphs;
use crate::geometry::point_segment_distance;

/// Where a room's label goes: its centroid, unless that lies outside the room or within
/// 0.4 m of its outline (an L-shaped room), then the point of the room farthest from its
/// outline on a 10 cm grid.
pub(crate) fn label_point(room: &crate::scene::Room) -> [f64; 2] {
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PxBox {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

impl PxBox {
    /// The box `w × h` pixels wide and high with its top-left corner at `(x, y)`.
    pub(crate) fn new(x: i32, y: i32, w: u32, h: u32) -> Self {
        Self {
            x0: x,
            y0: y,
            x1: x.saturating_add(w as i32),
            y1: y.saturating_add(h as i32),
        }
    }

    /// The box grown by `d` pixels on every side.
    pub(crate) fn grow(self, d: i32) -> Self {
        Self {
            x0: self.x0 - d,
            y0: self.y0 - d,
            x1: self.x1 + d,
            y1: self.y1 + d,
        }
    }

    /// Whether the two boxes share a pixel.
    pub(crate) fn overlaps(&self, o: &PxBox) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// Writes a label on an object's box, or just above or below it when that spot is taken by
/// another label; leaves it out when all three are taken.
pub(crate) fn draw_object_label(
    canvas: &mut Canvas,
    name: &str,
    obb: &crate::geometry::Obb,
    taken: &mut Vec<PxBox>,
) {
    let (w, h) = glyphs::text_size(name, 1);
    let foot = obb.footprint().map(|p| canvas.frame.px(p));
    let top = foot.iter().map(|p| p.1).fold(f32::INFINITY, f32::min);
    let bottom = foot.iter().map(|p| p.1).fold(f32::NEG_INFINITY, f32::max);
    let (cx, cy) = canvas.frame.px([obb.center[0], obb.center[1]]);
    let cx = cx.round() as i32 - w as i32 / 2;
    let candidates = [
        cy.round() as i32 - h as i32 / 2,
        top.floor() as i32 - 2 - h as i32,
        bottom.ceil() as i32 + 2,
    ];
    for y in candidates {
        let b = PxBox::new(cx, y, w, h).grow(1);
        if taken.iter().any(|t| t.overlaps(&b)) {
            continue;
        }
        glyphs::draw_text(
            canvas.pixmap,
            name,
            cx,
            y,
            1,
            [20, 20, 25, 255],
            Some([255, 255, 255, 190]),
        );
        taken.push(b);
        return;
    }
}
