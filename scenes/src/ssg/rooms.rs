//! Rooms of one floor from a point cloud: a wall map from a height band, free space, a distance
//! transform, watershed from the cores of the free space, small regions merged, and outlines
//! traced from the region raster; behind the [`RoomSegmenter`] trait.
//!
//! This is HOV-SG's room recipe with two changes that make it need no tuning per scene: the
//! walls are taken from the band between door height and the ceiling, so lintels close
//! doorways and rooms come out as separate regions even where the floor runs on; and every
//! connected piece of free space large enough to be a room gets a seed, so narrow rooms
//! (corridors, closets) are not lost to a global seed threshold.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

use crate::error::{Result, SceneError};
use crate::scene::Floor;

use super::voxels::{robust_range, VoxelCloud};

/// A raster of one floor, `cell` metres per cell, cell `(i, j)` covering
/// `[x0 + i·cell, x0 + (i+1)·cell) × [y0 + j·cell, …)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The west edge.
    pub x0: f64,
    /// The south edge.
    pub y0: f64,
    /// The cell side in metres.
    pub cell: f64,
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
}

impl Grid {
    /// The cell holding a point, if inside.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<usize> {
        let i = ((x - self.x0) / self.cell).floor();
        let j = ((y - self.y0) / self.cell).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.width && (j as usize) < self.height)
            .then(|| j as usize * self.width + i as usize)
    }

    /// The centre of a cell.
    pub fn center(&self, k: usize) -> [f64; 2] {
        let (i, j) = (k % self.width, k / self.width);
        [
            self.x0 + (i as f64 + 0.5) * self.cell,
            self.y0 + (j as f64 + 0.5) * self.cell,
        ]
    }

    /// The 4-neighbours of a cell.
    pub fn neighbours4(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        let (i, j) = (k % self.width, k / self.width);
        [
            (i > 0).then(|| k - 1),
            (i + 1 < self.width).then(|| k + 1),
            (j > 0).then(|| k - self.width),
            (j + 1 < self.height).then(|| k + self.width),
        ]
        .into_iter()
        .flatten()
    }
}

/// The segmentation of one floor: a label per cell (0 = no room, k = region k − 1) and the
/// doorway cells (wall above door height, nothing below it).
#[derive(Debug, Clone, PartialEq)]
pub struct FloorPlan {
    /// The raster.
    pub grid: Grid,
    /// A region label per cell.
    pub labels: Vec<u32>,
    /// The number of regions.
    pub regions: usize,
    /// Cells under a lintel: candidate doorways.
    pub doorways: Vec<bool>,
}

impl FloorPlan {
    /// The outline of region `r` (0-based), counter-clockwise, simplified; `None` for an empty
    /// region.
    pub fn outline(&self, r: usize, tolerance: f64) -> Option<Vec<[f64; 2]>> {
        let target = r as u32 + 1;
        let g = &self.grid;
        let loops = trace_boundaries(g.width, g.height, |k| self.labels[k] == target);
        let best = loops
            .into_iter()
            .map(|l| {
                let pts: Vec<[f64; 2]> = l
                    .iter()
                    .map(|&(i, j)| [g.x0 + i as f64 * g.cell, g.y0 + j as f64 * g.cell])
                    .collect();
                let a = crate::geometry::polygon_area(&pts);
                (a, pts)
            })
            .filter(|(a, _)| *a > 0.0)
            .max_by(|a, b| a.0.total_cmp(&b.0))?;
        Some(simplify(&best.1, tolerance))
    }
}

/// The room stage: segment one floor into regions.
pub trait RoomSegmenter: Send + Sync {
    /// The regions of one floor of the cloud.
    fn segment(&self, cloud: &VoxelCloud, floor: &Floor) -> Result<FloorPlan>;
}

/// The wall-band watershed segmentation (see the module documentation), with its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct WatershedRooms {
    /// Raster cell in metres (HOV-SG: 0.05).
    pub cell: f64,
    /// The wall band starts this far above the floor (HOV-SG: 1.5 m). The band reaches into
    /// the lintels above doorways, so a doorway's column holds wall points there.
    pub band_bottom: f64,
    /// The wall band ends this far below the ceiling (HOV-SG: 0.3 m).
    pub band_top_gap: f64,
    /// The least number of voxels in a column of the band for a wall cell (2).
    pub wall_voxels: u32,
    /// Below this height above the floor (and above 0.3 m) a doorway column is empty (1.6 m).
    pub doorway_top: f64,
    /// Walls are grown by this many cells before free space is taken (1).
    pub wall_dilation: usize,
    /// Free space that is this far, in metres, from any wall is a room's core (0.45 m: a
    /// doorway 0.9 m wide does not join two cores).
    pub seed_distance: f64,
    /// Cores smaller than this (m²) are dropped when their piece of free space has another
    /// (HOV-SG: 0.5).
    pub min_seed_area: f64,
    /// Regions smaller than this (m²) are merged into a neighbour or dropped (1.0).
    pub min_room_area: f64,
    /// Regions grow this far (m) into wall cells afterwards, so outlines reach the middle of
    /// walls as annotated outlines do (0.1).
    pub wall_reach: f64,
}

impl Default for WatershedRooms {
    fn default() -> Self {
        Self {
            cell: 0.05,
            band_bottom: 1.5,
            band_top_gap: 0.3,
            wall_voxels: 2,
            doorway_top: 1.6,
            wall_dilation: 1,
            seed_distance: 0.45,
            min_seed_area: 0.5,
            min_room_area: 1.0,
            wall_reach: 0.1,
        }
    }
}

impl RoomSegmenter for WatershedRooms {
    fn segment(&self, cloud: &VoxelCloud, floor: &Floor) -> Result<FloorPlan> {
        if self.cell.is_nan() || self.cell <= 0.0 {
            return Err(SceneError::Config(format!(
                "rooms: cell {} (expected > 0)",
                self.cell
            )));
        }
        let (z0, top) = (floor.z_min, floor.z_min + floor.ceiling);
        let in_storey = |z: f64| z >= z0 - 0.15 && z <= top + 0.15;
        let Some((lo, hi)) = storey_extent(cloud, in_storey) else {
            return Ok(empty_plan(self.cell));
        };
        let pad = 4.0 * self.cell;
        let cells = |d: usize| ((hi[d] - lo[d] + 2.0 * pad) / self.cell).ceil().max(1.0);
        if cells(0) * cells(1) > MAX_RASTER_CELLS {
            return Err(SceneError::Config(format!(
                "rooms: floor {} spans {:.0} m × {:.0} m, more than {MAX_RASTER_CELLS:.0} cells of {} m (expected one building)",
                floor.index,
                hi[0] - lo[0],
                hi[1] - lo[1],
                self.cell
            )));
        }
        let grid = Grid {
            x0: lo[0] - pad,
            y0: lo[1] - pad,
            cell: self.cell,
            width: cells(0) as usize,
            height: cells(1) as usize,
        };
        let n = grid.width * grid.height;
        let mut interior = vec![false; n];
        let mut band = vec![0u32; n];
        let mut low = vec![0u32; n];
        let band_lo = z0 + self.band_bottom;
        let band_hi = (top - self.band_top_gap).max(band_lo + self.cell);
        for p in &cloud.positions {
            let z = p[2] as f64;
            if !in_storey(z) {
                continue;
            }
            let Some(k) = grid.cell_of(p[0] as f64, p[1] as f64) else {
                continue;
            };
            interior[k] = true;
            if z >= band_lo && z <= band_hi {
                band[k] += 1;
            } else if z >= z0 + 0.3 && z < z0 + self.doorway_top {
                low[k] += 1;
            }
        }
        let interior = erode(&grid, &dilate(&grid, &interior, 2), 2);
        let wall_raw: Vec<bool> = band.iter().map(|&c| c >= self.wall_voxels).collect();
        let doorways: Vec<bool> = (0..n).map(|k| wall_raw[k] && low[k] == 0).collect();
        let wall = dilate(&grid, &wall_raw, self.wall_dilation);
        let free: Vec<bool> = (0..n).map(|k| interior[k] && !wall[k]).collect();
        let dist = distance_transform(&grid, &free);
        let cell_area = self.cell * self.cell;

        // Cores and their pieces of free space.
        let pieces = components(&grid, &free);
        let seed_cells = self.seed_distance / self.cell;
        let core_mask: Vec<bool> = (0..n).map(|k| free[k] && dist[k] >= seed_cells).collect();
        let cores = components(&grid, &core_mask);
        let mut seeds: Vec<Vec<usize>> = Vec::new();
        let mut piece_has_seed = vec![false; pieces.count];
        let mut core_cells: Vec<Vec<usize>> = vec![Vec::new(); cores.count];
        for k in 0..n {
            if let Some(c) = cores.label[k] {
                core_cells[c].push(k);
            }
        }
        // Largest core of each piece first, so a piece always keeps one.
        let mut order: Vec<usize> = (0..cores.count).collect();
        order.sort_by_key(|&c| (Reverse(core_cells[c].len()), core_cells[c][0]));
        for c in order {
            let piece = pieces.label[core_cells[c][0]].expect("cores are free");
            let big = core_cells[c].len() as f64 * cell_area >= self.min_seed_area;
            if big || !piece_has_seed[piece] {
                piece_has_seed[piece] = true;
                seeds.push(std::mem::take(&mut core_cells[c]));
            }
        }
        // Pieces too narrow for a core: seeded at their most open cells.
        let mut piece_cells: Vec<Vec<usize>> = vec![Vec::new(); pieces.count];
        for k in 0..n {
            if let Some(p) = pieces.label[k] {
                piece_cells[p].push(k);
            }
        }
        for (p, cells) in piece_cells.iter().enumerate() {
            if piece_has_seed[p] || (cells.len() as f64 * cell_area) < self.min_room_area {
                continue;
            }
            let max = cells.iter().map(|&k| dist[k]).fold(0.0, f64::max);
            seeds.push(
                cells
                    .iter()
                    .copied()
                    .filter(|&k| dist[k] >= 0.7 * max)
                    .collect(),
            );
        }

        let mut labels = watershed(&grid, &free, &dist, &seeds);
        let regions = merge_small(
            &grid,
            &mut labels,
            seeds.len(),
            (self.min_room_area / cell_area) as usize,
        );
        grow(
            &grid,
            &mut labels,
            &interior,
            (self.wall_reach / self.cell).round() as usize,
        );
        Ok(FloorPlan {
            grid,
            labels,
            regions,
            doorways,
        })
    }
}

/// The most cells a floor's raster may have (about 70 bytes each while it is segmented: a
/// 250 m × 250 m floor at 5 cm).
const MAX_RASTER_CELLS: f64 = 25e6;

/// The x-y extent of a storey's points without far strays (see [`robust_range`]), `None`
/// without any point.
fn storey_extent(
    cloud: &VoxelCloud,
    in_storey: impl Fn(f64) -> bool,
) -> Option<([f64; 2], [f64; 2])> {
    let mut axes: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for p in &cloud.positions {
        if in_storey(p[2] as f64) {
            for (d, axis) in axes.iter_mut().enumerate() {
                axis.push(p[d] as f64);
            }
        }
    }
    let [x, y] = &mut axes;
    let ((x0, x1), (y0, y1)) = (robust_range(x)?, robust_range(y)?);
    Some(([x0, y0], [x1, y1]))
}

fn empty_plan(cell: f64) -> FloorPlan {
    FloorPlan {
        grid: Grid {
            x0: 0.0,
            y0: 0.0,
            cell,
            width: 1,
            height: 1,
        },
        labels: vec![0],
        regions: 0,
        doorways: vec![false],
    }
}

/// Square dilation by `r` cells (two separable passes).
fn dilate(g: &Grid, m: &[bool], r: usize) -> Vec<bool> {
    if r == 0 {
        return m.to_vec();
    }
    let (w, h) = (g.width, g.height);
    let mut a = vec![false; m.len()];
    for j in 0..h {
        for i in 0..w {
            if m[j * w + i] {
                for ii in i.saturating_sub(r)..=(i + r).min(w - 1) {
                    a[j * w + ii] = true;
                }
            }
        }
    }
    let mut b = vec![false; m.len()];
    for j in 0..h {
        for i in 0..w {
            if a[j * w + i] {
                for jj in j.saturating_sub(r)..=(j + r).min(h - 1) {
                    b[jj * w + i] = true;
                }
            }
        }
    }
    b
}

/// Square erosion by `r` cells (outside the grid counts as empty).
fn erode(g: &Grid, m: &[bool], r: usize) -> Vec<bool> {
    let inv: Vec<bool> = m.iter().map(|&v| !v).collect();
    let mut out: Vec<bool> = dilate(g, &inv, r).iter().map(|&v| !v).collect();
    for j in 0..g.height {
        for i in 0..g.width {
            if i < r || j < r || i + r >= g.width || j + r >= g.height {
                out[j * g.width + i] = false;
            }
        }
    }
    out
}

/// Exact Euclidean distance (in cells) from each free cell to the nearest non-free cell
/// (Felzenszwalb–Huttenlocher, two 1-D passes of the lower envelope of parabolas); the grid's
/// outside counts as non-free.
fn distance_transform(g: &Grid, free: &[bool]) -> Vec<f64> {
    let (w, h) = (g.width, g.height);
    let inf = 1e12;
    let mut f: Vec<f64> = free.iter().map(|&v| if v { inf } else { 0.0 }).collect();
    let pass = |line: &mut Vec<f64>| {
        // Pad with a blocked cell at each end: the grid's outside.
        let n = line.len() + 2;
        let mut src = Vec::with_capacity(n);
        src.push(0.0);
        src.extend_from_slice(line);
        src.push(0.0);
        let mut v = vec![0usize; n];
        let mut z = vec![0.0f64; n + 1];
        let mut k = 0;
        z[0] = f64::NEG_INFINITY;
        z[1] = f64::INFINITY;
        for q in 1..n {
            loop {
                let p = v[k];
                let s = ((src[q] + (q * q) as f64) - (src[p] + (p * p) as f64))
                    / (2.0 * (q as f64 - p as f64));
                if s <= z[k] && k > 0 {
                    k -= 1;
                } else {
                    k += 1;
                    v[k] = q;
                    z[k] = s;
                    z[k + 1] = f64::INFINITY;
                    break;
                }
            }
        }
        k = 0;
        for (q, out) in line.iter_mut().enumerate() {
            let q = q + 1;
            while z[k + 1] < q as f64 {
                k += 1;
            }
            let p = v[k];
            *out = (q as f64 - p as f64).powi(2) + src[p];
        }
    };
    let mut col = vec![0.0; h];
    for i in 0..w {
        for j in 0..h {
            col[j] = f[j * w + i];
        }
        pass(&mut col);
        for j in 0..h {
            f[j * w + i] = col[j];
        }
    }
    let mut row = vec![0.0; w];
    for j in 0..h {
        row.copy_from_slice(&f[j * w..(j + 1) * w]);
        pass(&mut row);
        f[j * w..(j + 1) * w].copy_from_slice(&row);
    }
    f.iter().map(|v| v.sqrt()).collect()
}

/// 4-connected components of a mask.
struct Components {
    label: Vec<Option<usize>>,
    count: usize,
}

fn components(g: &Grid, m: &[bool]) -> Components {
    let mut label = vec![None; m.len()];
    let mut count = 0;
    let mut queue = VecDeque::new();
    for s in 0..m.len() {
        if !m[s] || label[s].is_some() {
            continue;
        }
        label[s] = Some(count);
        queue.push_back(s);
        while let Some(k) = queue.pop_front() {
            for nb in g.neighbours4(k) {
                if m[nb] && label[nb].is_none() {
                    label[nb] = Some(count);
                    queue.push_back(nb);
                }
            }
        }
        count += 1;
    }
    Components { label, count }
}

/// Flooding from the seeds over free cells, most open cells first (labels 1-based, 0 = none).
fn watershed(g: &Grid, free: &[bool], dist: &[f64], seeds: &[Vec<usize>]) -> Vec<u32> {
    let mut labels = vec![0u32; free.len()];
    let mut heap = BinaryHeap::new();
    let key = |k: usize| (dist[k] * 1000.0) as i64;
    for (s, cells) in seeds.iter().enumerate() {
        for &k in cells {
            labels[k] = s as u32 + 1;
        }
    }
    for (s, cells) in seeds.iter().enumerate() {
        for &k in cells {
            for nb in g.neighbours4(k) {
                if free[nb] && labels[nb] == 0 {
                    heap.push((key(nb), Reverse(nb), s as u32 + 1));
                }
            }
        }
    }
    while let Some((_, Reverse(k), l)) = heap.pop() {
        if labels[k] != 0 {
            continue;
        }
        labels[k] = l;
        for nb in g.neighbours4(k) {
            if free[nb] && labels[nb] == 0 {
                heap.push((key(nb), Reverse(nb), l));
            }
        }
    }
    labels
}

/// Merges regions smaller than `min_cells` into the neighbour they share the longest border
/// with (or drops them when they touch none), then renumbers densely; returns the count.
fn merge_small(g: &Grid, labels: &mut [u32], count: usize, min_cells: usize) -> usize {
    loop {
        let mut size = vec![0usize; count + 1];
        for &l in labels.iter() {
            size[l as usize] += 1;
        }
        let Some(small) = (1..=count)
            .filter(|&l| size[l] > 0 && size[l] < min_cells)
            .min_by_key(|&l| (size[l], l))
        else {
            break;
        };
        let mut border = vec![0usize; count + 1];
        for k in 0..labels.len() {
            if labels[k] as usize == small {
                for nb in g.neighbours4(k) {
                    let l = labels[nb] as usize;
                    if l != 0 && l != small {
                        border[l] += 1;
                    }
                }
            }
        }
        let target = (1..=count)
            .filter(|&l| border[l] > 0)
            .max_by_key(|&l| (border[l], Reverse(l)));
        let to = target.unwrap_or(0) as u32;
        for l in labels.iter_mut() {
            if *l as usize == small {
                *l = to;
            }
        }
    }
    let mut map = vec![0u32; count + 1];
    let mut next = 0;
    for l in labels.iter_mut() {
        if *l != 0 {
            if map[*l as usize] == 0 {
                next += 1;
                map[*l as usize] = next;
            }
            *l = map[*l as usize];
        }
    }
    next as usize
}

/// Grows labels by breadth-first rounds into unlabelled interior cells, `steps` rounds.
fn grow(g: &Grid, labels: &mut [u32], interior: &[bool], steps: usize) {
    for _ in 0..steps {
        let mut changes = Vec::new();
        for k in 0..labels.len() {
            if labels[k] != 0 || !interior[k] {
                continue;
            }
            if let Some(l) = g
                .neighbours4(k)
                .map(|nb| labels[nb])
                .filter(|&l| l != 0)
                .min()
            {
                changes.push((k, l));
            }
        }
        if changes.is_empty() {
            break;
        }
        for (k, l) in changes {
            labels[k] = l;
        }
    }
}

/// The boundary loops of a cell mask as corner coordinates `(i, j)`, the inside on the left
/// (outer boundaries counter-clockwise, holes clockwise).
fn trace_boundaries(
    w: usize,
    h: usize,
    inside: impl Fn(usize) -> bool,
) -> Vec<Vec<(usize, usize)>> {
    use std::collections::HashMap;
    let is_in = |i: isize, j: isize| {
        i >= 0
            && j >= 0
            && (i as usize) < w
            && (j as usize) < h
            && inside(j as usize * w + i as usize)
    };
    // Directed edges from corner to corner.
    let mut out: HashMap<(usize, usize), Vec<(usize, usize)>> = HashMap::new();
    for j in 0..h {
        for i in 0..w {
            if !inside(j * w + i) {
                continue;
            }
            let (ii, jj) = (i as isize, j as isize);
            if !is_in(ii, jj - 1) {
                out.entry((i, j)).or_default().push((i + 1, j));
            }
            if !is_in(ii + 1, jj) {
                out.entry((i + 1, j)).or_default().push((i + 1, j + 1));
            }
            if !is_in(ii, jj + 1) {
                out.entry((i + 1, j + 1)).or_default().push((i, j + 1));
            }
            if !is_in(ii - 1, jj) {
                out.entry((i, j + 1)).or_default().push((i, j));
            }
        }
    }
    let mut starts: Vec<(usize, usize)> = out.keys().copied().collect();
    starts.sort();
    let mut loops = Vec::new();
    for s in starts {
        while out.get(&s).is_some_and(|v| !v.is_empty()) {
            let mut lp = vec![s];
            let mut prev = s;
            let mut cur = out.get_mut(&s).and_then(|v| v.pop()).expect("non-empty");
            while cur != s {
                lp.push(cur);
                let din = (
                    cur.0 as isize - prev.0 as isize,
                    cur.1 as isize - prev.1 as isize,
                );
                let Some(nexts) = out.get_mut(&cur) else {
                    break;
                };
                if nexts.is_empty() {
                    break;
                }
                // At a pinch (two cells meeting at a corner) turn left: keeps loops simple.
                let turn = |n: &(usize, usize)| {
                    let d = (n.0 as isize - cur.0 as isize, n.1 as isize - cur.1 as isize);
                    din.0 * d.1 - din.1 * d.0
                };
                let pick = (0..nexts.len())
                    .max_by_key(|&x| turn(&nexts[x]))
                    .expect("non-empty");
                let next = nexts.swap_remove(pick);
                prev = cur;
                cur = next;
            }
            loops.push(lp);
        }
    }
    loops
}

/// Drops collinear corners, then Douglas–Peucker with `tolerance` metres on the closed loop.
fn simplify(points: &[[f64; 2]], tolerance: f64) -> Vec<[f64; 2]> {
    let n = points.len();
    if n < 4 {
        return points.to_vec();
    }
    // Split the loop at its two farthest-apart corners (approximately: first and farthest).
    let far = (0..n)
        .max_by(|&a, &b| {
            let d = |k: usize| {
                (points[k][0] - points[0][0]).powi(2) + (points[k][1] - points[0][1]).powi(2)
            };
            d(a).total_cmp(&d(b))
        })
        .expect("non-empty");
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[far] = true;
    let chain_a: Vec<usize> = (0..=far).collect();
    let chain_b: Vec<usize> = (far..n).chain(std::iter::once(0)).collect();
    for chain in [chain_a, chain_b] {
        douglas_peucker(points, &chain, tolerance, &mut keep);
    }
    let out: Vec<[f64; 2]> = (0..n).filter(|&k| keep[k]).map(|k| points[k]).collect();
    if out.len() >= 3 {
        out
    } else {
        points.to_vec()
    }
}

fn douglas_peucker(p: &[[f64; 2]], chain: &[usize], tol: f64, keep: &mut [bool]) {
    if chain.len() < 3 {
        return;
    }
    let (a, b) = (p[chain[0]], p[chain[chain.len() - 1]]);
    let (k, d) = chain[1..chain.len() - 1]
        .iter()
        .map(|&k| (k, crate::geometry::point_segment_distance(p[k], a, b)))
        .fold((0, -1.0), |best, x| if x.1 > best.1 { x } else { best });
    if d > tol {
        keep[k] = true;
        let at = chain.iter().position(|&c| c == k).expect("in chain");
        douglas_peucker(p, &chain[..=at], tol, keep);
        douglas_peucker(p, &chain[at..], tol, keep);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_transform_of_a_square() {
        let g = Grid {
            x0: 0.0,
            y0: 0.0,
            cell: 1.0,
            width: 7,
            height: 7,
        };
        let free: Vec<bool> = (0..49)
            .map(|k| {
                let (i, j) = (k % 7, k / 7);
                (1..6).contains(&i) && (1..6).contains(&j)
            })
            .collect();
        let d = distance_transform(&g, &free);
        assert_eq!(d[3 * 7 + 3], 3.0);
        assert_eq!(d[7 + 1], 1.0);
        assert_eq!(d[0], 0.0);
    }

    #[test]
    fn outline_of_an_l_shape() {
        let g = Grid {
            x0: 0.0,
            y0: 0.0,
            cell: 1.0,
            width: 4,
            height: 4,
        };
        // An L: the bottom row and the left column of a 3×3 block.
        let labels: Vec<u32> = (0..16)
            .map(|k| {
                let (i, j) = (k % 4, k / 4);
                u32::from((j == 0 && i < 3) || (i == 0 && j < 3))
            })
            .collect();
        let plan = FloorPlan {
            grid: g,
            labels,
            regions: 1,
            doorways: vec![false; 16],
        };
        let o = plan.outline(0, 0.01).unwrap();
        assert_eq!(o.len(), 6, "{o:?}");
        assert!((crate::geometry::polygon_area(&o) - 5.0).abs() < 1e-9);
    }
}
