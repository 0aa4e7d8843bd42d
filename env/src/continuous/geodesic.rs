//! Geodesic distance to a goal: a distance field over the navigable grid, computed once per
//! episode, so that every step's distance is a lookup.
//!
//! Design:
//! - Dijkstra from the goal over the grid's nodes with **16-connectivity**: the 8 links plus
//!   the 8 knight moves `(±1, ±2)`, `(±2, ±1)`, a knight move being allowed when both of its
//!   two-step paths through the links exist and meet (so the whole 2 × 3 block of columns it
//!   crosses is walkable, on one level). Edge lengths are 3-D (stairs count their rise).
//! - The goal is anchored at its nearest node; every node within 0.3 m that an agent walks to
//!   straight from the anchor is seeded with its exact distance to the goal, so the field is
//!   right near the goal (and the grid's offset from the goal adds no error further out).
//! - Discretisation error: a path made of the 16 directions is at most `1 / cos(13.3°)` =
//!   2.7 % longer than the straight line (the widest gap between two of the directions is
//!   26.6°), 8-connectivity would be 8.2 %; measured in the tests.
//! - Lookup at a point `p` (feet): the minimum over the nearest nodes on `p`'s level of
//!   `field[n] + |p − n|`, which equals the field at nodes and interpolates between them; the
//!   nearest ring of nodes is found even when the agent stands in the eroded margin beside a
//!   wall, where there is none under it.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::motion::OFFSET;
use super::navgrid::{NavGrid, NONE};
use crate::error::{EnvError, Result};
use spatialnav_scenes::SceneError;

/// How far from a goal or an agent the nearest node may be (m).
pub const SNAP_RADIUS: f64 = 0.5;

/// Nodes this close to the goal, walked to straight from the nearest, start with their exact
/// distance (m).
const SEED_RADIUS: f64 = 0.3;

fn planar(p: [f64; 3], q: [f64; 3]) -> f64 {
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()
}

fn nearest(grid: &NavGrid, nodes: &[u32], p: [f64; 3]) -> u32 {
    *nodes
        .iter()
        .min_by(|&&a, &&b| planar(grid.position(a), p).total_cmp(&planar(grid.position(b), p)))
        .expect("a non-empty list of nodes")
}

/// The knight moves: `(orthogonal link, diagonal link)` whose sum is the move, in
/// `navgrid::NEIGHBOURS` indices, and the move `(di, dj)`.
const KNIGHT: [(usize, usize, (i32, i32)); 8] = [
    (0, 4, (2, 1)),
    (0, 7, (2, -1)),
    (1, 4, (1, 2)),
    (1, 5, (-1, 2)),
    (2, 5, (-2, 1)),
    (2, 6, (-2, -1)),
    (3, 7, (1, -2)),
    (3, 6, (-1, -2)),
];

/// The geodesic distance from every node of a grid to one goal.
#[derive(Debug, Clone)]
pub struct DistanceField {
    goal: [f64; 3],
    dist: Vec<f32>,
}

impl DistanceField {
    /// The field of `goal` (a floor-level point: its z is the height of the floor it is on)
    /// over `grid`. Fails, naming the goal, when it is not finite or is on no floor: no node
    /// within [`SNAP_RADIUS`] on the floor plane at its height.
    pub fn new(grid: &NavGrid, goal: [f64; 3]) -> Result<Self> {
        if !goal.iter().all(|v| v.is_finite()) {
            return Err(EnvError::Scene(SceneError::Invalid(format!(
                "goal {goal:?} is not a finite point"
            ))));
        }
        let seeds = grid.nearby_nodes(goal, SNAP_RADIUS);
        if seeds.is_empty() {
            return Err(EnvError::Scene(SceneError::Invalid(format!(
                "goal ({:.3}, {:.3}, {:.3}) is on no floor: the navigable grid has no place to stand within {SNAP_RADIUS} m of it at that height",
                goal[0], goal[1], goal[2]
            ))));
        }
        // The nearest node anchors the goal; every node within SEED_RADIUS that an agent
        // walks to straight from it is seeded with its exact distance.
        let anchor = nearest(grid, &seeds, goal);
        let a = grid.position(anchor);
        let (ci, cj) = grid.column_of_node(anchor);
        let r = (SEED_RADIUS / grid.cell()).ceil() as i64;
        let mut seeded = vec![(anchor, planar(a, goal) as f32)];
        for dj in -r..=r {
            for di in -r..=r {
                let (i, j) = (ci as i64 + di, cj as i64 + dj);
                if i < 0 || j < 0 || (di, dj) == (0, 0) {
                    continue;
                }
                let Some(n) = grid.node_in_column(i as usize, j as usize, a[2]) else {
                    continue;
                };
                let p = grid.position(n);
                if planar(p, goal) <= SEED_RADIUS && grid.walk_straight(anchor, p) == Some(n) {
                    seeded.push((n, planar(p, goal) as f32));
                }
            }
        }
        let seeds = seeded;
        Ok(Self {
            goal,
            dist: dijkstra16(grid, &seeds),
        })
    }

    /// The goal.
    pub fn goal(&self) -> [f64; 3] {
        self.goal
    }

    /// The field at a node (infinite where the goal cannot be reached).
    pub fn at_node(&self, node: u32) -> f64 {
        self.dist[node as usize] as f64
    }

    /// The geodesic distance from an agent whose feet are at `p` to the goal, or `None` when
    /// `p` is off the grid or cannot reach the goal.
    pub fn distance(&self, grid: &NavGrid, p: [f64; 3]) -> Option<f64> {
        let z = p[2] - OFFSET;
        let best = grid
            .nearby_nodes([p[0], p[1], z], SNAP_RADIUS)
            .into_iter()
            .map(|n| {
                let q = grid.position(n);
                let d = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - z).powi(2)).sqrt();
                self.dist[n as usize] as f64 + d
            })
            .fold(f64::INFINITY, f64::min);
        best.is_finite().then_some(best)
    }
}

/// Dijkstra over 16-connectivity from seeded nodes.
pub(crate) fn dijkstra16(grid: &NavGrid, seeds: &[(u32, f32)]) -> Vec<f32> {
    let mut dist = vec![f32::INFINITY; grid.len()];
    let mut heap = BinaryHeap::new();
    for &(n, d) in seeds {
        if d < dist[n as usize] {
            dist[n as usize] = d;
            heap.push(Reverse((d.to_bits(), n)));
        }
    }
    let cell = grid.cell() as f32;
    let planar = |k: usize| -> f32 {
        if k < 4 {
            cell
        } else {
            cell * std::f32::consts::SQRT_2
        }
    };
    let knight = cell * 5f32.sqrt();
    while let Some(Reverse((bits, a))) = heap.pop() {
        let d = f32::from_bits(bits);
        if d > dist[a as usize] {
            continue;
        }
        let ha = grid.node_height(a) as f32;
        let links = grid.links(a);
        let mut relax = |b: u32, flat: f32, heap: &mut BinaryHeap<Reverse<(u32, u32)>>| {
            let dh = grid.node_height(b) as f32 - ha;
            let nd = d + (flat * flat + dh * dh).sqrt();
            if nd < dist[b as usize] {
                dist[b as usize] = nd;
                heap.push(Reverse((nd.to_bits(), b)));
            }
        };
        for (k, &b) in links.iter().enumerate() {
            if b != NONE {
                relax(b, planar(k), &mut heap);
            }
        }
        for &(o, g, _) in &KNIGHT {
            let (p, q) = (links[o], links[g]);
            if p == NONE || q == NONE {
                continue;
            }
            let via_p = grid.links(p)[g];
            if via_p != NONE && via_p == grid.links(q)[o] {
                relax(via_p, knight, &mut heap);
            }
        }
    }
    dist
}
