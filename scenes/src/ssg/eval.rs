//! The quality of a scene graph against ground truth: floors, rooms (polygon IoU), open-plan
//! rooms, room types and objects (3-D box IoU, per category).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::geometry::obb_iou;

use super::scene_graph::{ConnectionKind, Ssg};

/// The thresholds of the comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalConfig {
    /// A predicted room matches a true one at this polygon IoU or more (0.5).
    pub room_iou: f64,
    /// A predicted object matches a true one of its category at this 3-D IoU or more (0.25).
    pub object_iou: f64,
    /// A floor is right when its walking surface is within this many metres (0.25).
    pub floor_tolerance: f64,
    /// The raster cell of the polygon IoU (0.05 m).
    pub cell: f64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            room_iou: 0.5,
            object_iou: 0.25,
            floor_tolerance: 0.25,
            cell: 0.05,
        }
    }
}

/// True positives against the sizes of both sides.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct MatchCounts {
    /// Matched pairs.
    pub matched: usize,
    /// Predictions.
    pub predicted: usize,
    /// Ground-truth items.
    pub truth: usize,
}

impl MatchCounts {
    /// matched / predicted (1 when nothing was predicted and nothing was there).
    pub fn precision(&self) -> f64 {
        ratio(self.matched, self.predicted, self.truth == 0)
    }

    /// matched / truth (1 when there was nothing to find).
    pub fn recall(&self) -> f64 {
        ratio(self.matched, self.truth, true)
    }

    /// The harmonic mean of precision and recall.
    pub fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }

    fn add(&mut self, o: &MatchCounts) {
        self.matched += o.matched;
        self.predicted += o.predicted;
        self.truth += o.truth;
    }
}

fn ratio(a: usize, b: usize, empty_is_one: bool) -> f64 {
    if b == 0 {
        if empty_is_one {
            1.0
        } else {
            0.0
        }
    } else {
        a as f64 / b as f64
    }
}

/// The comparison of one predicted graph with its ground truth.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SsgReport {
    /// The scene.
    pub scene: String,
    /// Predicted and true floor counts.
    pub floors: (usize, usize),
    /// The largest walking-surface height error over floors matched by index (m).
    pub floor_height_error: f64,
    /// Same count and every height within tolerance.
    pub floors_correct: bool,
    /// Rooms at the IoU threshold.
    pub rooms: MatchCounts,
    /// Rooms of open-plan spaces only: true rooms with an open connection, and the predicted
    /// rooms that overlap such a room more than any other.
    pub open_plan_rooms: MatchCounts,
    /// Matched rooms whose type is right, and matched rooms.
    pub room_types: (usize, usize),
    /// Objects at the IoU threshold, same category.
    pub objects: MatchCounts,
    /// Objects per category name.
    pub objects_per_category: BTreeMap<String, MatchCounts>,
    /// The room matches: (predicted room, true room, IoU).
    pub room_matches: Vec<(usize, usize, f64)>,
}

/// Compares a predicted graph with the ground truth's.
pub fn evaluate(pred: &Ssg, truth: &Ssg, config: &EvalConfig) -> SsgReport {
    let mut report = SsgReport {
        scene: truth.scene.clone(),
        floors: (pred.floors.len(), truth.floors.len()),
        ..SsgReport::default()
    };
    // Floors by index when the counts agree; otherwise each predicted floor to the true floor
    // nearest in height.
    let floor_map: Vec<Option<usize>> = pred
        .floors
        .iter()
        .map(|f| {
            truth
                .floors
                .iter()
                .min_by(|a, b| {
                    (a.z_min - f.z_min)
                        .abs()
                        .total_cmp(&(b.z_min - f.z_min).abs())
                })
                .filter(|t| (t.z_min - f.z_min).abs() < 1.0)
                .map(|t| t.index)
        })
        .collect();
    report.floor_height_error = pred
        .floors
        .iter()
        .zip(&truth.floors)
        .map(|(p, t)| (p.z_min - t.z_min).abs())
        .fold(0.0, f64::max);
    report.floors_correct = pred.floors.len() == truth.floors.len()
        && report.floor_height_error <= config.floor_tolerance;

    // Rooms.
    let open: Vec<bool> = (0..truth.rooms.len())
        .map(|r| {
            truth
                .connections_of(r)
                .any(|c| c.kind == ConnectionKind::Open)
        })
        .collect();
    let overlaps = room_overlaps(pred, truth, &floor_map, config.cell);
    let mut pairs: Vec<(usize, usize, f64)> = overlaps
        .iter()
        .copied()
        .filter(|p| p.2 >= config.room_iou)
        .collect();
    pairs.sort_by(|a, b| b.2.total_cmp(&a.2).then((a.0, a.1).cmp(&(b.0, b.1))));
    let (mut pred_used, mut truth_used) = (
        vec![false; pred.rooms.len()],
        vec![false; truth.rooms.len()],
    );
    for (p, t, iou) in pairs {
        if !pred_used[p] && !truth_used[t] {
            pred_used[p] = true;
            truth_used[t] = true;
            report.room_matches.push((p, t, iou));
        }
    }
    report.rooms = MatchCounts {
        matched: report.room_matches.len(),
        predicted: pred.rooms.len(),
        truth: truth.rooms.len(),
    };
    let mut best_truth: Vec<Option<(usize, f64)>> = vec![None; pred.rooms.len()];
    for &(p, t, iou) in &overlaps {
        if best_truth[p].is_none_or(|(_, b)| iou > b) {
            best_truth[p] = Some((t, iou));
        }
    }
    report.open_plan_rooms = MatchCounts {
        matched: report.room_matches.iter().filter(|m| open[m.1]).count(),
        predicted: best_truth
            .iter()
            .filter(|b| b.is_some_and(|(t, _)| open[t]))
            .count(),
        truth: open.iter().filter(|&&o| o).count(),
    };
    report.room_types = (
        report
            .room_matches
            .iter()
            .filter(|m| pred.rooms[m.0].room_type == truth.rooms[m.1].room_type)
            .count(),
        report.room_matches.len(),
    );

    // Objects: greedy by IoU within each category.
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for (i, p) in pred.objects.iter().enumerate() {
        for (j, t) in truth.objects.iter().enumerate() {
            if p.category != t.category {
                continue;
            }
            let d2: f64 = (0..3)
                .map(|d| (p.obb.center[d] - t.obb.center[d]).powi(2))
                .sum();
            let reach: f64 = p
                .obb
                .radii
                .iter()
                .chain(&t.obb.radii)
                .map(|r| r.abs())
                .sum();
            if d2 > reach * reach {
                continue;
            }
            let iou = obb_iou(&p.obb, &t.obb);
            if iou >= config.object_iou {
                candidates.push((iou, i, j));
            }
        }
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let (mut pu, mut tu) = (
        vec![false; pred.objects.len()],
        vec![false; truth.objects.len()],
    );
    let mut per: BTreeMap<String, MatchCounts> = BTreeMap::new();
    for o in &pred.objects {
        per.entry(o.category.name().to_string())
            .or_default()
            .predicted += 1;
    }
    for o in &truth.objects {
        per.entry(o.category.name().to_string()).or_default().truth += 1;
    }
    for (_, i, j) in candidates {
        if !pu[i] && !tu[j] {
            pu[i] = true;
            tu[j] = true;
            per.entry(pred.objects[i].category.name().to_string())
                .or_default()
                .matched += 1;
        }
    }
    report.objects = per.values().fold(MatchCounts::default(), |mut a, c| {
        a.add(c);
        a
    });
    report.objects_per_category = per;
    report
}

/// The most raster cells of one floor's IoU grid.
const MAX_IOU_CELLS: f64 = 4e6;

/// Every (predicted room, true room, IoU > 0) on matched floors, by rasterising both outlines
/// on a common grid per floor.
fn room_overlaps(
    pred: &Ssg,
    truth: &Ssg,
    floor_map: &[Option<usize>],
    cell: f64,
) -> Vec<(usize, usize, f64)> {
    let mut out = Vec::new();
    for (pf, tf) in floor_map.iter().enumerate() {
        let Some(tf) = *tf else { continue };
        let prs: Vec<usize> = (0..pred.rooms.len())
            .filter(|&r| pred.rooms[r].floor == pf)
            .collect();
        let trs: Vec<usize> = (0..truth.rooms.len())
            .filter(|&r| truth.rooms[r].floor == tf)
            .collect();
        if prs.is_empty() || trs.is_empty() {
            continue;
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in prs
            .iter()
            .flat_map(|&r| &pred.rooms[r].polygon)
            .chain(trs.iter().flat_map(|&r| &truth.rooms[r].polygon))
        {
            for d in 0..2 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        // A floor kilometres wide (a stray room) is compared on a coarser grid rather than
        // allocating gigabytes.
        let cell = cell.max(((hi[0] - lo[0]) * (hi[1] - lo[1]) / MAX_IOU_CELLS).sqrt());
        let w = (((hi[0] - lo[0]) / cell).ceil() as usize + 1).min(1 << 14);
        let h = (((hi[1] - lo[1]) / cell).ceil() as usize + 1).min(1 << 14);
        let raster = |poly: &[[f64; 2]]| rasterise(poly, lo, cell, w, h);
        let mut truth_at: Vec<Vec<u32>> = vec![Vec::new(); w * h];
        let mut truth_size = vec![0usize; truth.rooms.len()];
        for &t in &trs {
            let cells = raster(&truth.rooms[t].polygon);
            truth_size[t] = cells.len();
            for k in cells {
                truth_at[k].push(t as u32);
            }
        }
        for &p in &prs {
            let cells = raster(&pred.rooms[p].polygon);
            let mut inter: BTreeMap<u32, usize> = BTreeMap::new();
            for &k in &cells {
                for &t in &truth_at[k] {
                    *inter.entry(t).or_default() += 1;
                }
            }
            for (t, i) in inter {
                let union = cells.len() + truth_size[t as usize] - i;
                out.push((p, t as usize, i as f64 / union as f64));
            }
        }
    }
    out
}

/// The cells whose centres lie inside a polygon (even-odd rule, scanline per row).
fn rasterise(poly: &[[f64; 2]], lo: [f64; 2], cell: f64, w: usize, h: usize) -> Vec<usize> {
    let mut cells = Vec::new();
    let n = poly.len();
    if n < 3 {
        return cells;
    }
    let mut xs: Vec<f64> = Vec::new();
    for j in 0..h {
        let y = lo[1] + (j as f64 + 0.5) * cell;
        xs.clear();
        for i in 0..n {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            if (a[1] > y) != (b[1] > y) {
                xs.push(a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
            }
        }
        xs.sort_by(f64::total_cmp);
        for pair in xs.chunks_exact(2) {
            let i0 = ((pair[0] - lo[0]) / cell - 0.5).ceil().max(0.0) as usize;
            let i1 = ((pair[1] - lo[0]) / cell - 0.5).floor();
            if i1 < 0.0 {
                continue;
            }
            for i in i0..=(i1 as usize).min(w - 1) {
                cells.push(j * w + i);
            }
        }
    }
    cells
}

/// The reports of many scenes summed up (micro-averages over all rooms and objects).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct QualitySummary {
    /// Scenes compared.
    pub houses: usize,
    /// Scenes whose floors are all right.
    pub floors_correct: usize,
    /// Rooms.
    pub rooms: MatchCounts,
    /// Open-plan rooms.
    pub open_plan_rooms: MatchCounts,
    /// Right types among matched rooms, matched rooms.
    pub room_types: (usize, usize),
    /// Objects.
    pub objects: MatchCounts,
    /// Objects per category.
    pub objects_per_category: BTreeMap<String, MatchCounts>,
    /// The largest floor height error seen (m).
    pub max_floor_height_error: f64,
}

impl QualitySummary {
    /// Adds one scene's report.
    pub fn add(&mut self, r: &SsgReport) {
        self.houses += 1;
        self.floors_correct += usize::from(r.floors_correct);
        self.rooms.add(&r.rooms);
        self.open_plan_rooms.add(&r.open_plan_rooms);
        self.room_types.0 += r.room_types.0;
        self.room_types.1 += r.room_types.1;
        self.objects.add(&r.objects);
        for (k, v) in &r.objects_per_category {
            self.objects_per_category
                .entry(k.clone())
                .or_default()
                .add(v);
        }
        self.max_floor_height_error = self.max_floor_height_error.max(r.floor_height_error);
    }

    /// The headline numbers, in the order and with the names `spatialnav ssg eval --json`
    /// prints.
    pub fn metrics(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("floors_acc", ratio(self.floors_correct, self.houses, false)),
            ("rooms_precision", self.rooms.precision()),
            ("rooms_recall", self.rooms.recall()),
            (
                "open_plan_rooms_precision",
                self.open_plan_rooms.precision(),
            ),
            ("open_plan_rooms_recall", self.open_plan_rooms.recall()),
            (
                "room_type_acc",
                ratio(self.room_types.0, self.room_types.1, false),
            ),
            ("objects_precision", self.objects.precision()),
            ("objects_recall", self.objects.recall()),
            ("objects_f1", self.objects.f1()),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::house::{generate, HouseConfig};

    #[test]
    fn a_graph_matches_itself_and_a_stray_room_far_away_is_cheap_and_unmatched() {
        let scene = generate(3, &HouseConfig::default()).unwrap();
        let truth = Ssg::from_ground_truth(&scene.ground_truth);
        let r = evaluate(&truth, &truth, &EvalConfig::default());
        assert!(r.floors_correct);
        assert_eq!(r.rooms.matched, truth.rooms.len());
        assert_eq!(r.objects.matched, truth.objects.len());
        assert_eq!(r.room_types, (truth.rooms.len(), truth.rooms.len()));
        assert!(r.room_matches.iter().all(|m| m.0 == m.1 && m.2 > 0.99));
        let mut moved = truth.clone();
        for p in &mut moved.rooms[0].polygon {
            p[0] += 5000.0;
        }
        let r = evaluate(&moved, &truth, &EvalConfig::default());
        assert_eq!(r.rooms.matched, truth.rooms.len() - 1);
        assert!(r.room_matches.iter().all(|m| m.0 != 0));
    }
}
