//! The navigable grid: where the agent can stand, as nodes on a square grid over the floor
//! plane, several per column where floors stack, built once per scene from the mesh.
//!
//! Design:
//! - **Columns.** Every triangle is rasterised into the grid's columns. A floor-like triangle
//!   (facing up, no steeper than the agent's slope limit) gives a *surface* at the height of
//!   its plane over each column centre it covers. Every triangle also gives, for each column
//!   whose square its footprint touches (conservatively: the triangle clipped to the square),
//!   a *blocker*: the z-interval it occupies there. Thin things (a wall plane, a table leg) are
//!   never missed.
//! - **Standing places.** A surface is a place to stand when no blocker occupies the space of
//!   the agent above it, from `max_climb` (anything lower is stepped over, as the controller's
//!   autostep does) to the agent's height plus the controller's offset. Of two surfaces within
//!   `max_climb` of each other in one column only the higher is kept (the lower one is covered),
//!   and a surface with a down-facing triangle just above it (within `max_climb`: the bottom
//!   of a box standing on it) is inside something, not a place.
//! - **Links.** A place links to the place of each of its 8 neighbouring columns whose height
//!   differs by at most `max_climb`: floors link to stairs and stairs to the floor above by
//!   height continuity, so one graph holds every storey; a diagonal link needs both
//!   orthogonal ones (no corner cutting).
//! - **Erosion.** Places with fewer than 8 links are the boundary (a wall, furniture, a drop).
//!   Their distance over the graph (a multi-source Dijkstra) is each place's *clearance*, and
//!   places closer than the agent's radius plus a margin to the boundary are dropped. The wall
//!   lies between half a cell and a cell and a half beyond a boundary place, so the kept places
//!   leave the capsule at least `margin − cell / 2` of room.
//! - The kept places are renumbered into the final graph: per column a run of nodes sorted by
//!   height, each with its height, its clearance and its 8 links.
//! - **Open floor**, for the simulator's fast path: per column, the heights `h` where level
//!   floor-like triangles (corners within [`LEVEL_TOLERANCE`]) cover the whole square (their
//!   clipped areas add up to it) and no other triangle reaches into the square between just
//!   above `h` and the agent's height plus [`OPEN_HEADROOM`]. Unlike nodes these are not
//!   eroded: a column beside a wall is open if the wall does not reach into it. A move is
//!   vouched for ([`NavGrid::corridor_open`]) when every column within the capsule's reach of
//!   its segment has the same open floor as the start, which rests on it: the controller
//!   would touch nothing but that floor, so the move is exactly one step along the heading at
//!   the same height. This is a scan of the few dozen columns around the move (no distance
//!   transform: the open columns beside walls count too, and a scan needs no storage).
//!
//! The grid knows no storeys of a scene's ground truth: it works on any mesh (procedural
//! houses, glTF scenes).

use super::motion::{AgentConfig, OFFSET};
use crate::error::{EnvError, Result};
use spatialnav_scenes::{SceneError, TriMesh};

/// "No node".
pub const NONE: u32 = u32::MAX;

/// The 8 neighbour offsets, orthogonal first: `(di, dj)`.
pub const NEIGHBOURS: [(i32, i32); 8] = [
    (1, 0),
    (0, 1),
    (-1, 0),
    (0, -1),
    (1, 1),
    (-1, 1),
    (-1, -1),
    (1, -1),
];

/// How the grid is built.
#[derive(Debug, Clone, PartialEq)]
pub struct NavGridConfig {
    /// Cell side (m).
    pub cell: f64,
    /// The agent's radius (m).
    pub radius: f64,
    /// The agent's height (m).
    pub height: f64,
    /// The tallest step (m).
    pub max_climb: f64,
    /// The steepest walkable surface (radians).
    pub max_slope: f64,
    /// Clearance kept beyond the agent's radius (m).
    pub margin: f64,
    /// Largest clearance recorded (m): the clearance field is exact up to here.
    pub max_clearance: f64,
}

impl NavGridConfig {
    /// The grid for an agent: 5 cm cells, a 3 cm margin, clearance recorded up to 1.5 m.
    pub fn for_agent(agent: &AgentConfig) -> Self {
        Self {
            cell: 0.05,
            radius: agent.radius,
            height: agent.height,
            max_climb: agent.max_climb,
            max_slope: agent.max_slope,
            margin: 0.03,
            max_clearance: 1.5,
        }
    }

    fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("cell", self.cell),
            ("radius", self.radius),
            ("height", self.height),
            ("max_climb", self.max_climb),
            ("max_slope", self.max_slope),
            ("max_clearance", self.max_clearance),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(EnvError::Config(format!(
                    "navigable grid: {name} must be a positive finite number, not {v}"
                )));
            }
        }
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return Err(EnvError::Config(format!(
                "navigable grid: margin must be a finite number ≥ 0, not {}",
                self.margin
            )));
        }
        if self.cell > 0.5 {
            return Err(EnvError::Config(format!(
                "navigable grid: cell {} m is too coarse (at most 0.5 m)",
                self.cell
            )));
        }
        Ok(())
    }
}

/// The navigable grid of a scene.
#[derive(Debug, Clone)]
pub struct NavGrid {
    config: NavGridConfig,
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    /// Nodes of column `c` are `col_start[c]..col_start[c + 1]`, by height.
    col_start: Vec<u32>,
    /// Each node's surface height.
    height: Vec<f32>,
    /// Each node's column.
    column: Vec<u32>,
    /// Each node's links, in [`NEIGHBOURS`] order ([`NONE`] where there is none).
    links: Vec<[u32; 8]>,
    /// Each node's clearance (m), capped at `max_clearance`.
    clearance: Vec<f32>,
    /// Open floors of column `c` are `open_height[open_start[c]..open_start[c + 1]]`, by
    /// height (see [`NavGrid::open_heights`]).
    open_start: Vec<u32>,
    open_height: Vec<f32>,
}

/// What a column holds while the grid is built.
#[derive(Default, Clone)]
struct Column {
    surfaces: Vec<f32>,
    /// Heights of down-facing triangles over the centre (the bottoms of boxes).
    undersides: Vec<f32>,
    blockers: Vec<[f32; 2]>,
    /// Level floor-like triangles over the square: their height and the area of their part
    /// inside it (m²).
    level: Vec<(f32, f32)>,
}

/// How far (m) a triangle's corners may differ in height for it to count as level, and two
/// level heights as the same floor.
pub const LEVEL_TOLERANCE: f64 = 1e-6;

/// The free height kept above the agent's head for open floor (m): more than the controller's
/// gap to a ceiling.
pub const OPEN_HEADROOM: f64 = 0.05;

impl NavGrid {
    /// Builds the grid of a mesh. Fails on non-finite coordinates, on a mesh with no extent,
    /// or when the grid would exceed 50 million cells.
    pub fn build(mesh: &TriMesh, config: &NavGridConfig) -> Result<Self> {
        config.validate()?;
        let invalid =
            |m: String| EnvError::Scene(SceneError::Invalid(format!("navigable grid: {m}")));
        if mesh
            .positions
            .iter()
            .any(|p| !p.iter().all(|v| v.is_finite()))
        {
            return Err(invalid("the mesh has non-finite vertex coordinates".into()));
        }
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in &mesh.positions {
            for d in 0..2 {
                lo[d] = lo[d].min(p[d] as f64);
                hi[d] = hi[d].max(p[d] as f64);
            }
        }
        if !(lo[0] < hi[0] && lo[1] < hi[1]) {
            return Err(invalid("the mesh has no extent on the floor plane".into()));
        }
        let cell = config.cell;
        let origin = [lo[0] - cell, lo[1] - cell];
        let nx = ((hi[0] - origin[0]) / cell).ceil() as usize + 1;
        let ny = ((hi[1] - origin[1]) / cell).ceil() as usize + 1;
        if nx.saturating_mul(ny) > 50_000_000 {
            return Err(invalid(format!(
                "{nx} × {ny} cells of {cell} m: the mesh spans too much for one grid"
            )));
        }
        let mut columns = vec![Column::default(); nx * ny];
        let cos_slope = config.max_slope.cos();
        for t in 0..mesh.triangles.len() {
            let tri = mesh.triangles[t];
            if tri.iter().any(|&i| i as usize >= mesh.positions.len()) {
                return Err(invalid(format!(
                    "triangle {t} names a vertex past the {} the mesh has",
                    mesh.positions.len()
                )));
            }
            let c = tri.map(|i| {
                let p = mesh.positions[i as usize];
                [p[0] as f64, p[1] as f64, p[2] as f64]
            });
            rasterise(&c, origin, cell, nx, ny, cos_slope, &mut columns);
        }
        let climb = config.max_climb as f32;
        let top = (config.height + OFFSET) as f32;
        let level_tol = LEVEL_TOLERANCE as f32;
        let headroom = (config.height + OPEN_HEADROOM) as f32;
        let full = (cell * cell * (1.0 - 1e-5)) as f32;
        // Standing places of each column.
        let mut raw_start = Vec::with_capacity(nx * ny + 1);
        let mut raw_height: Vec<f32> = Vec::new();
        raw_start.push(0u32);
        let mut open_start = Vec::with_capacity(nx * ny + 1);
        let mut open_height: Vec<f32> = Vec::new();
        open_start.push(0u32);
        for col in &mut columns {
            col.surfaces.sort_by(f32::total_cmp);
            // Open floor: level floor covering the whole square at `h`, nothing else in the
            // square from just above `h` to the agent's height and the headroom.
            for (k, &h) in col.surfaces.iter().enumerate() {
                if k > 0 && h - col.surfaces[k - 1] <= level_tol {
                    continue;
                }
                let area: f32 = col
                    .level
                    .iter()
                    .filter(|l| (l.0 - h).abs() <= level_tol)
                    .map(|l| l.1)
                    .sum();
                let clear = col
                    .blockers
                    .iter()
                    .all(|b| b[1] <= h + level_tol || b[0] >= h + headroom);
                if area >= full && clear {
                    open_height.push(h);
                }
            }
            open_start.push(open_height.len() as u32);
            let s = &col.surfaces;
            for (k, &h) in s.iter().enumerate() {
                // Covered by a surface just above (within a step).
                if s[k + 1..].iter().any(|&g| g > h + 0.005 && g <= h + climb) {
                    continue;
                }
                // The same surface twice (shared edges, coplanar pieces).
                if s[k + 1..].iter().any(|&g| g <= h + 0.005) {
                    continue;
                }
                // Something stands on this surface: the space above is inside it.
                let inside = col
                    .undersides
                    .iter()
                    .any(|&d| d >= h - 0.01 && d <= h + climb);
                let blocked = inside
                    || col
                        .blockers
                        .iter()
                        .any(|b| b[1] > h + climb && b[0] < h + top);
                if !blocked {
                    raw_height.push(h);
                }
            }
            raw_start.push(raw_height.len() as u32);
            *col = Column::default();
        }
        drop(columns);
        let raw = Layered {
            nx,
            ny,
            col_start: raw_start,
            height: raw_height,
        };
        let raw_links = raw.links(climb);
        // Clearance: distance over the graph to the nearest boundary node.
        let n = raw.height.len();
        let boundary: Vec<u32> = (0..n as u32)
            .filter(|&i| raw_links[i as usize].contains(&NONE))
            .collect();
        let cap = config.max_clearance as f32;
        let clearance = multi_source(&raw, &raw_links, &boundary, cap, cell as f32);
        let keep_from = (config.radius + config.margin - cell / 2.0) as f32;
        let kept: Vec<bool> = (0..n)
            .map(|i| !raw_links[i].contains(&NONE) && clearance[i] >= keep_from)
            .collect();
        // Renumber the kept nodes.
        let mut new_id = vec![NONE; n];
        let mut col_start = Vec::with_capacity(nx * ny + 1);
        let mut height = Vec::new();
        let mut column = Vec::new();
        let mut clear = Vec::new();
        col_start.push(0u32);
        for c in 0..nx * ny {
            for i in raw.col_start[c]..raw.col_start[c + 1] {
                if kept[i as usize] {
                    new_id[i as usize] = height.len() as u32;
                    height.push(raw.height[i as usize]);
                    column.push(c as u32);
                    clear.push(clearance[i as usize]);
                }
            }
            col_start.push(height.len() as u32);
        }
        let mut links = vec![[NONE; 8]; height.len()];
        for i in 0..n {
            let id = new_id[i];
            if id == NONE {
                continue;
            }
            for k in 0..8 {
                let j = raw_links[i][k];
                if j != NONE {
                    links[id as usize][k] = new_id[j as usize];
                }
            }
        }
        // No corner cutting among the kept nodes either.
        for l in links.iter_mut() {
            for k in 4..8 {
                let (a, b) = DIAGONAL_SIDES[k - 4];
                if l[a] == NONE || l[b] == NONE {
                    l[k] = NONE;
                }
            }
        }
        Ok(Self {
            config: config.clone(),
            origin,
            nx,
            ny,
            col_start,
            height,
            column,
            links,
            clearance: clear,
            open_start,
            open_height,
        })
    }

    /// How the grid was built.
    pub fn config(&self) -> &NavGridConfig {
        &self.config
    }

    /// Cell side (m).
    pub fn cell(&self) -> f64 {
        self.config.cell
    }

    /// Columns along x and y.
    pub fn dims(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// The number of nodes (places to stand).
    pub fn len(&self) -> usize {
        self.height.len()
    }

    /// Whether the grid has no place to stand.
    pub fn is_empty(&self) -> bool {
        self.height.is_empty()
    }

    /// A node's position: its column's centre at its surface height.
    pub fn position(&self, node: u32) -> [f64; 3] {
        let c = self.column[node as usize] as usize;
        let [x, y] = self.centre(c);
        [x, y, self.height[node as usize] as f64]
    }

    /// A node's clearance: its distance to the nearest wall, furniture or drop, less about
    /// half a cell, capped at [`NavGridConfig::max_clearance`] (m).
    pub fn clearance(&self, node: u32) -> f64 {
        self.clearance[node as usize] as f64
    }

    /// A node's links in [`NEIGHBOURS`] order ([`NONE`] where there is none).
    pub fn links(&self, node: u32) -> &[u32; 8] {
        &self.links[node as usize]
    }

    /// The column `(i, j)` of a point of the floor plane, if inside the grid.
    pub fn column_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let i = ((x - self.origin[0]) / self.config.cell).floor();
        let j = ((y - self.origin[1]) / self.config.cell).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny)
            .then_some((i as usize, j as usize))
    }

    pub(crate) fn centre(&self, c: usize) -> [f64; 2] {
        let cell = self.config.cell;
        [
            self.origin[0] + ((c % self.nx) as f64 + 0.5) * cell,
            self.origin[1] + ((c / self.nx) as f64 + 0.5) * cell,
        ]
    }

    pub(crate) fn column_index(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }

    pub(crate) fn column_nodes(&self, c: usize) -> std::ops::Range<u32> {
        self.col_start[c]..self.col_start[c + 1]
    }

    pub(crate) fn column_of_node(&self, node: u32) -> (usize, usize) {
        let c = self.column[node as usize] as usize;
        (c % self.nx, c / self.nx)
    }

    pub(crate) fn node_height(&self, node: u32) -> f64 {
        self.height[node as usize] as f64
    }

    /// The open floors of column `(i, j)`, by height: heights `h` where level floor-like
    /// triangles cover the column's whole square and no other geometry reaches into the
    /// square between `h` (within [`LEVEL_TOLERANCE`]) and `h` + the agent's height +
    /// [`OPEN_HEADROOM`]. Eroded columns beside walls keep theirs (unlike nodes).
    pub fn open_heights(&self, i: usize, j: usize) -> &[f32] {
        if i >= self.nx || j >= self.ny {
            return &[];
        }
        self.open_in(self.column_index(i, j))
    }

    /// Whether a capsule with its feet at `feet`, resting `offset` above an open floor (within
    /// `rest_tolerance`), can move straight to `to` on that floor with nothing but the floor
    /// within `reach` of its axis: every column whose square comes within `reach` of the
    /// segment (conservatively: whose centre is within `reach` + half a cell's diagonal) has
    /// the same open floor ([`Self::open_heights`]). Then the controller has nothing to hit,
    /// climb or snap to, and the feet go exactly to `to` on that floor. Returns the floor's
    /// height, or `None`.
    pub fn corridor_open(
        &self,
        feet: [f64; 3],
        to: [f64; 2],
        reach: f64,
        rest_tolerance: f64,
    ) -> Option<f64> {
        let (si, sj) = self.column_of(feet[0], feet[1])?;
        let rest = feet[2] - OFFSET;
        let &floor = self
            .open_heights(si, sj)
            .iter()
            .find(|&&h| (h as f64 - rest).abs() <= rest_tolerance)?;
        let level_tol = LEVEL_TOLERANCE as f32;
        self.all_columns_near([feet[0], feet[1]], to, reach, |c| {
            self.open_in(c)
                .iter()
                .any(|&h| (h - floor).abs() <= level_tol)
        })
        .then_some(floor as f64)
    }

    fn open_in(&self, c: usize) -> &[f32] {
        &self.open_height[self.open_start[c] as usize..self.open_start[c + 1] as usize]
    }

    /// Whether `f` holds for every column whose square comes within `reach` of the segment
    /// `a`–`b` on the floor plane (conservatively: whose centre is within `reach` plus half a
    /// cell's diagonal); false when some of them would be off the grid (or for NaN).
    fn all_columns_near(
        &self,
        a: [f64; 2],
        b: [f64; 2],
        reach: f64,
        mut f: impl FnMut(usize) -> bool,
    ) -> bool {
        let cell = self.config.cell;
        let pad = reach + cell * std::f64::consts::FRAC_1_SQRT_2;
        let index = |v: f64, o: f64| ((v - o) / cell).floor();
        let (i0, i1) = (
            index(a[0].min(b[0]) - pad, self.origin[0]),
            index(a[0].max(b[0]) + pad, self.origin[0]),
        );
        let (j0, j1) = (
            index(a[1].min(b[1]) - pad, self.origin[1]),
            index(a[1].max(b[1]) + pad, self.origin[1]),
        );
        // Written so that NaN fails too.
        if !(i0 >= 0.0 && j0 >= 0.0 && i1 < self.nx as f64 && j1 < self.ny as f64) {
            return false;
        }
        let (sx, sy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = sx * sx + sy * sy;
        for j in j0 as usize..=j1 as usize {
            for i in i0 as usize..=i1 as usize {
                let c = self.column_index(i, j);
                let [cx, cy] = self.centre(c);
                let (px, py) = (cx - a[0], cy - a[1]);
                let t = if len2 > 0.0 {
                    ((px * sx + py * sy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (ex, ey) = (px - t * sx, py - t * sy);
                if ex * ex + ey * ey <= pad * pad && !f(c) {
                    return false;
                }
            }
        }
        true
    }

    /// The node of column `(i, j)` an agent with its feet at height `z` stands on: the one
    /// whose surface is closest to `z` within `max_climb` (or `None`).
    pub fn node_in_column(&self, i: usize, j: usize, z: f64) -> Option<u32> {
        if i >= self.nx || j >= self.ny {
            return None;
        }
        let tol = self.config.max_climb + OFFSET + 0.01;
        self.column_nodes(self.column_index(i, j))
            .filter(|&n| (self.height[n as usize] as f64 - z).abs() <= tol)
            .min_by(|&a, &b| {
                let da = (self.height[a as usize] as f64 - z).abs();
                let db = (self.height[b as usize] as f64 - z).abs();
                da.total_cmp(&db)
            })
    }

    /// The node under a point (feet height `z`), if its column has one at that height.
    pub fn node_at(&self, p: [f64; 3]) -> Option<u32> {
        let (i, j) = self.column_of(p[0], p[1])?;
        self.node_in_column(i, j, p[2])
    }

    /// The nodes nearest to `p` on its level within `radius` on the floor plane: the ring of
    /// columns nearest to `p` that holds one, and the next ring (the agent may stand in the
    /// eroded margin beside a wall, where there is no node).
    pub fn nearby_nodes(&self, p: [f64; 3], radius: f64) -> Vec<u32> {
        let mut out = Vec::new();
        let Some((ci, cj)) = self.column_of(p[0], p[1]) else {
            return out;
        };
        let rings = (radius / self.config.cell).ceil() as i64;
        let mut found_at = None;
        for r in 0..=rings {
            if found_at.is_some_and(|f| r > f + 1) {
                break;
            }
            for dj in -r..=r {
                for di in -r..=r {
                    if di.abs().max(dj.abs()) != r {
                        continue;
                    }
                    let (i, j) = (ci as i64 + di, cj as i64 + dj);
                    if i < 0 || j < 0 {
                        continue;
                    }
                    if let Some(n) = self.node_in_column(i as usize, j as usize, p[2]) {
                        out.push(n);
                        found_at.get_or_insert(r);
                    }
                }
            }
        }
        out
    }

    /// Whether an agent can walk straight from node `from` to the point `to` (with feet
    /// height near `to[2]`) over grid nodes, climbing at most `max_climb` between
    /// neighbouring samples; returns the node reached at `to`.
    pub fn walk_straight(&self, from: u32, to: [f64; 3]) -> Option<u32> {
        let p0 = self.position(from);
        let (dx, dy) = (to[0] - p0[0], to[1] - p0[1]);
        let len = (dx * dx + dy * dy).sqrt();
        let samples = (len / (self.config.cell * 0.5)).ceil().max(1.0) as usize;
        let mut node = from;
        for s in 1..=samples {
            let f = s as f64 / samples as f64;
            let (x, y) = (p0[0] + dx * f, p0[1] + dy * f);
            let (i, j) = self.column_of(x, y)?;
            let (ni, nj) = self.column_of_node(node);
            if (ni, nj) == (i, j) {
                continue;
            }
            // Step to the neighbouring column through a link (both orthogonal sides for a
            // diagonal step, as the links demand).
            let di = i as i64 - ni as i64;
            let dj = j as i64 - nj as i64;
            if di.abs() > 1 || dj.abs() > 1 {
                return None;
            }
            let k = NEIGHBOURS
                .iter()
                .position(|&(a, b)| a as i64 == di && b as i64 == dj)?;
            let next = self.links[node as usize][k];
            if next == NONE {
                return None;
            }
            node = next;
        }
        ((self.node_height(node) - to[2]).abs() <= self.config.max_climb + 0.05).then_some(node)
    }
}

/// For each diagonal (NEIGHBOURS[4 + k]), its two orthogonal sides.
const DIAGONAL_SIDES: [(usize, usize); 4] = [(0, 1), (2, 1), (2, 3), (0, 3)];

/// Places per column, before erosion.
struct Layered {
    nx: usize,
    ny: usize,
    col_start: Vec<u32>,
    height: Vec<f32>,
}

impl Layered {
    fn links(&self, climb: f32) -> Vec<[u32; 8]> {
        let n = self.height.len();
        let mut links = vec![[NONE; 8]; n];
        for j in 0..self.ny {
            for i in 0..self.nx {
                let c = j * self.nx + i;
                for a in self.col_start[c]..self.col_start[c + 1] {
                    let h = self.height[a as usize];
                    for (k, &(di, dj)) in NEIGHBOURS.iter().enumerate().take(4) {
                        let (ii, jj) = (i as i64 + di as i64, j as i64 + dj as i64);
                        if ii < 0 || jj < 0 || ii >= self.nx as i64 || jj >= self.ny as i64 {
                            continue;
                        }
                        let cc = jj as usize * self.nx + ii as usize;
                        let best = (self.col_start[cc]..self.col_start[cc + 1])
                            .filter(|&b| (self.height[b as usize] - h).abs() <= climb)
                            .min_by(|&x, &y| {
                                (self.height[x as usize] - h)
                                    .abs()
                                    .total_cmp(&(self.height[y as usize] - h).abs())
                            });
                        if let Some(b) = best {
                            links[a as usize][k] = b;
                        }
                    }
                }
            }
        }
        // Diagonals: through both orthogonal sides, to the same node.
        for a in 0..n {
            for (k, &(s1, s2)) in DIAGONAL_SIDES.iter().enumerate() {
                let (p, q) = (links[a][s1], links[a][s2]);
                if p == NONE || q == NONE {
                    continue;
                }
                let via_p = links[p as usize][s2];
                let via_q = links[q as usize][s1];
                if via_p != NONE && via_p == via_q {
                    links[a][4 + k] = via_p;
                }
            }
        }
        links
    }
}

/// Distances over the 8-linked graph from `sources`, capped at `cap`.
fn multi_source(
    grid: &Layered,
    links: &[[u32; 8]],
    sources: &[u32],
    cap: f32,
    cell: f32,
) -> Vec<f32> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let mut dist = vec![cap; grid.height.len()];
    let mut heap = BinaryHeap::new();
    for &s in sources {
        dist[s as usize] = 0.0;
        heap.push(Reverse((0u32, s)));
    }
    let step = [
        cell,
        cell,
        cell,
        cell,
        cell * std::f32::consts::SQRT_2,
        cell * std::f32::consts::SQRT_2,
        cell * std::f32::consts::SQRT_2,
        cell * std::f32::consts::SQRT_2,
    ];
    while let Some(Reverse((d, a))) = heap.pop() {
        let d = f32::from_bits(d);
        if d > dist[a as usize] {
            continue;
        }
        for k in 0..8 {
            let b = links[a as usize][k];
            if b == NONE {
                continue;
            }
            let nd = d + step[k];
            if nd < dist[b as usize] {
                dist[b as usize] = nd;
                heap.push(Reverse((nd.to_bits(), b)));
            }
        }
    }
    dist
}

/// Adds one triangle's surfaces and blockers to the columns.
fn rasterise(
    c: &[[f64; 3]; 3],
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    cos_slope: f64,
    columns: &mut [Column],
) {
    let u = [c[1][0] - c[0][0], c[1][1] - c[0][1], c[1][2] - c[0][2]];
    let v = [c[2][0] - c[0][0], c[2][1] - c[0][1], c[2][2] - c[0][2]];
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if len < 1e-12 {
        return;
    }
    let floor_like = n[2] / len >= cos_slope;
    let facing_down = n[2] / len <= -0.5;
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in c {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    let i0 = (((x0 - origin[0]) / cell).floor().max(0.0)) as usize;
    let j0 = (((y0 - origin[1]) / cell).floor().max(0.0)) as usize;
    let i1 = (((x1 - origin[0]) / cell).floor() as usize).min(nx - 1);
    let j1 = (((y1 - origin[1]) / cell).floor() as usize).min(ny - 1);
    let tri: Vec<[f64; 3]> = c.to_vec();
    let zs = [c[0][2], c[1][2], c[2][2]];
    let level = floor_like
        && zs.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
            - zs.iter().fold(f64::INFINITY, |a, &b| a.min(b))
            <= LEVEL_TOLERANCE;
    for j in j0..=j1 {
        for i in i0..=i1 {
            let cx0 = origin[0] + i as f64 * cell;
            let cy0 = origin[1] + j as f64 * cell;
            let col = &mut columns[j * nx + i];
            if floor_like || facing_down {
                let (px, py) = (cx0 + cell / 2.0, cy0 + cell / 2.0);
                if let Some(z) = height_over(c, px, py) {
                    if floor_like {
                        col.surfaces.push(z as f32);
                    } else {
                        col.undersides.push(z as f32);
                    }
                }
            }
            if let Some((zlo, zhi, area)) = clip_z_range(&tri, cx0, cy0, cx0 + cell, cy0 + cell) {
                col.blockers.push([zlo as f32, zhi as f32]);
                if level && area > 0.0 {
                    col.level.push((c[0][2] as f32, area as f32));
                }
            }
        }
    }
}

/// The height of a triangle's plane over `(x, y)` when the point lies inside its footprint
/// (edges included).
fn height_over(c: &[[f64; 3]; 3], x: f64, y: f64) -> Option<f64> {
    let (ax, ay) = (c[0][0], c[0][1]);
    let (bx, by) = (c[1][0] - ax, c[1][1] - ay);
    let (cx, cy) = (c[2][0] - ax, c[2][1] - ay);
    let det = bx * cy - by * cx;
    if det.abs() < 1e-14 {
        return None;
    }
    let (px, py) = (x - ax, y - ay);
    let s = (px * cy - py * cx) / det;
    let t = (bx * py - by * px) / det;
    let e = -1e-9;
    (s >= e && t >= e && s + t <= 1.0 - e)
        .then(|| c[0][2] + s * (c[1][2] - c[0][2]) + t * (c[2][2] - c[0][2]))
}

/// The z-range of the part of a polygon over the square `[x0, x1] × [y0, y1]` (clipped with
/// Sutherland–Hodgman) and that part's area on the floor plane, or `None` when it does not
/// reach the square.
fn clip_z_range(poly: &[[f64; 3]], x0: f64, y0: f64, x1: f64, y1: f64) -> Option<(f64, f64, f64)> {
    let mut p: Vec<[f64; 3]> = poly.to_vec();
    // (axis, bound, keep ≥ bound?)
    for (axis, bound, keep_above) in [(0, x0, true), (0, x1, false), (1, y0, true), (1, y1, false)]
    {
        if p.is_empty() {
            return None;
        }
        let inside = |q: &[f64; 3]| {
            if keep_above {
                q[axis] >= bound
            } else {
                q[axis] <= bound
            }
        };
        let mut out = Vec::with_capacity(p.len() + 2);
        for k in 0..p.len() {
            let a = p[k];
            let b = p[(k + 1) % p.len()];
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                out.push(a);
            }
            if ia != ib {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                out.push([
                    a[0] + (b[0] - a[0]) * t,
                    a[1] + (b[1] - a[1]) * t,
                    a[2] + (b[2] - a[2]) * t,
                ]);
            }
        }
        p = out;
    }
    if p.is_empty() {
        return None;
    }
    let lo = p.iter().map(|q| q[2]).fold(f64::INFINITY, f64::min);
    let hi = p.iter().map(|q| q[2]).fold(f64::NEG_INFINITY, f64::max);
    let twice: f64 = (0..p.len())
        .map(|k| {
            let (a, b) = (p[k], p[(k + 1) % p.len()]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    Some((lo, hi, twice.abs() / 2.0))
}
