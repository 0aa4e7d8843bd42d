//! Open-plan spaces split into functional areas, from the layout of the objects in them.
//!
//! A living room, a dining area and a kitchen with no wall between them come out of the
//! geometric segmentation as one region. The paper checked every region over 20 m² by hand;
//! here [`FunctionalSplit`] cuts a large region along straight lines wherever the objects on the
//! two sides are much better explained as two different room types than as one.

use crate::category::Category;
use crate::geometry::polygon_area;

use super::room_types::{elongation, NaiveBayesRooms};
use super::scene_graph::SsgObject;

/// A cut: its gain and the two sides' outlines.
type Cut = (f64, Vec<[f64; 2]>, Vec<[f64; 2]>);

/// Cut positions in a row that put the same objects on each side: (sides, first, last, gain).
type CutRun = (Vec<bool>, f64, f64, f64);

/// The stage that may split a region into several rooms.
pub trait RegionSplitter: Send + Sync {
    /// The parts of a region (its outline, counter-clockwise) given the objects inside it; one
    /// part, the region itself, when it is one room.
    fn split(&self, outline: &[[f64; 2]], objects: &[&SsgObject]) -> Vec<Vec<[f64; 2]>>;
}

/// Never splits.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoSplit;

impl RegionSplitter for NoSplit {
    fn split(&self, outline: &[[f64; 2]], _: &[&SsgObject]) -> Vec<Vec<[f64; 2]>> {
        vec![outline.to_vec()]
    }
}

/// Recursive straight cuts scored by a room-type model.
///
/// A region of at least `min_area` m² is tried against every cut parallel to x or y, `step`
/// metres apart, that leaves each side at least `min_part_area` m² and `min_objects` objects.
/// A cut's gain is `score(side A) + score(side B) − score(whole) − penalty`, where a score is
/// the best type's log joint probability of the side's object categories and shape under the
/// model; the best cut with a positive gain whose two sides get different types is made, and
/// each side is tried again, up to `max_parts` parts. Among cuts that split the objects the
/// same way, the middle one is taken (the widest margin).
#[derive(Debug, Clone)]
pub struct FunctionalSplit {
    /// The room-type model that scores the sides.
    pub model: NaiveBayesRooms,
    /// The least area (m²) of a region that is tried (12).
    pub min_area: f64,
    /// The least area (m²) of a side (4).
    pub min_part_area: f64,
    /// The least number of objects on a side (2).
    pub min_objects: usize,
    /// The spacing of candidate cuts (0.1 m).
    pub step: f64,
    /// The log-likelihood a cut must gain (6).
    pub penalty: f64,
    /// The most parts a region is cut into (4).
    pub max_parts: usize,
}

impl FunctionalSplit {
    /// The splitter with default parameters over a model.
    pub fn new(model: NaiveBayesRooms) -> Self {
        Self {
            model,
            min_area: 12.0,
            min_part_area: 4.0,
            min_objects: 2,
            step: 0.1,
            penalty: 6.0,
            max_parts: 4,
        }
    }

    fn score(&self, outline: &[[f64; 2]], cats: &[Category]) -> (crate::category::RoomType, f64) {
        let area = polygon_area(outline).abs();
        let (t, _, s) = self
            .model
            .best(cats, Some((area, elongation(outline), false)));
        (t, s)
    }

    /// The best cut of a region: (gain, side A, side B).
    fn best_cut(&self, outline: &[[f64; 2]], objects: &[&SsgObject]) -> Option<Cut> {
        let area = polygon_area(outline).abs();
        if area < self.min_area || objects.len() < 2 * self.min_objects {
            return None;
        }
        let cats: Vec<Category> = objects.iter().map(|o| o.category).collect();
        let (_, whole) = self.score(outline, &cats);
        let mut best: Option<Cut> = None;
        for axis in 0..2 {
            let lo = outline
                .iter()
                .map(|p| p[axis])
                .fold(f64::INFINITY, f64::min);
            let hi = outline
                .iter()
                .map(|p| p[axis])
                .fold(f64::NEG_INFINITY, f64::max);
            // Runs of cut positions that split the objects identically: keep the middle one.
            let mut run: Option<CutRun> = None;
            let consider = |run: &Option<CutRun>, best: &mut Option<Cut>| {
                let Some((_, first, last, gain)) = run else {
                    return;
                };
                if best.as_ref().is_some_and(|b| b.0 >= *gain) {
                    return;
                }
                let c = (first + last) / 2.0;
                let a = clip_half_plane(outline, axis, c, true);
                let b = clip_half_plane(outline, axis, c, false);
                *best = Some((*gain, a, b));
            };
            let mut c = lo + self.step;
            while c < hi - self.step / 2.0 {
                let a = clip_half_plane(outline, axis, c, true);
                let b = clip_half_plane(outline, axis, c, false);
                let (aa, ab) = (polygon_area(&a).abs(), polygon_area(&b).abs());
                let sides: Vec<bool> = objects.iter().map(|o| o.obb.center[axis] < c).collect();
                let na = sides.iter().filter(|&&s| s).count();
                let feasible = aa >= self.min_part_area
                    && ab >= self.min_part_area
                    && na >= self.min_objects
                    && objects.len() - na >= self.min_objects;
                let gain = feasible.then(|| {
                    let ca: Vec<Category> = objects
                        .iter()
                        .zip(&sides)
                        .filter(|x| *x.1)
                        .map(|x| x.0.category)
                        .collect();
                    let cb: Vec<Category> = objects
                        .iter()
                        .zip(&sides)
                        .filter(|x| !*x.1)
                        .map(|x| x.0.category)
                        .collect();
                    let (ta, sa) = self.score(&a, &ca);
                    let (tb, sb) = self.score(&b, &cb);
                    (ta != tb).then_some(sa + sb - whole - self.penalty)
                });
                match (&mut run, gain.flatten()) {
                    (Some(r), Some(g)) if r.0 == sides => {
                        r.2 = c;
                        r.3 = r.3.max(g);
                    }
                    (_, g) => {
                        consider(&run, &mut best);
                        run = g.map(|g| (sides, c, c, g));
                    }
                }
                c += self.step;
            }
            consider(&run, &mut best);
        }
        best.filter(|b| b.0 > 0.0)
    }
}

impl RegionSplitter for FunctionalSplit {
    fn split(&self, outline: &[[f64; 2]], objects: &[&SsgObject]) -> Vec<Vec<[f64; 2]>> {
        let mut done: Vec<Vec<[f64; 2]>> = Vec::new();
        let mut todo: Vec<Vec<[f64; 2]>> = vec![outline.to_vec()];
        while let Some(part) = todo.pop() {
            if done.len() + todo.len() + 1 >= self.max_parts {
                done.push(part);
                continue;
            }
            let inside: Vec<&SsgObject> = objects
                .iter()
                .copied()
                .filter(|o| {
                    crate::geometry::polygon_contains(&part, [o.obb.center[0], o.obb.center[1]])
                })
                .collect();
            match self.best_cut(&part, &inside) {
                Some((_, a, b)) => {
                    todo.push(a);
                    todo.push(b);
                }
                None => done.push(part),
            }
        }
        done.sort_by(|a, b| {
            let (ca, cb) = (
                crate::geometry::polygon_centroid(a),
                crate::geometry::polygon_centroid(b),
            );
            ca[0].total_cmp(&cb[0]).then(ca[1].total_cmp(&cb[1]))
        });
        done
    }
}

/// The part of a polygon on one side of the line `p[axis] = c` (`below`: `p[axis] ≤ c`),
/// Sutherland–Hodgman against one half-plane (exact for any simple polygon's area).
pub fn clip_half_plane(poly: &[[f64; 2]], axis: usize, c: f64, below: bool) -> Vec<[f64; 2]> {
    let inside = |p: &[f64; 2]| if below { p[axis] <= c } else { p[axis] >= c };
    let n = poly.len();
    let mut out = Vec::with_capacity(n + 2);
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let (ia, ib) = (inside(&a), inside(&b));
        if ia {
            out.push(a);
        }
        if ia != ib {
            let t = (c - a[axis]) / (b[axis] - a[axis]);
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    }
    out
}
