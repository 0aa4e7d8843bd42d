//! The navigation graph of a house, laid out as Matterport3D's are: viewpoints at camera
//! height about two metres apart over every room's free floor, at doorways and on the stairs;
//! edges between viewpoints an agent can walk between in a straight line.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::error::{Result, SceneError};
use crate::free_grid::{components, FreeGrid};
use crate::navgraph::{NavGraph, Viewpoint};
use crate::scene::{DoorKind, SceneObject};

use super::building::Storeys;
use super::layout::{Plan, Rect, HALF_WALL, STEP_COUNT, WALKWAY_X};

/// How far a viewpoint keeps from walls, furniture and stairwells (m).
pub const VIEWPOINT_CLEARANCE: f64 = 0.3;
/// How far the straight line of an edge keeps from them (m).
pub const EDGE_CLEARANCE: f64 = 0.15;

/// What stands in the way on one floor, as rectangles `x0, y0, x1, y1` in metres.
#[derive(Debug, Clone, Default)]
pub struct FloorObstacles {
    /// Wall pieces (door gaps left open), furniture footprints, stair flights and stairwells.
    pub rects: Vec<[f64; 4]>,
}

impl FloorObstacles {
    /// The obstacles of a floor: walls without their door gaps, every object whose bottom is
    /// below head height, the flights that start on this floor and the holes of those that
    /// arrive from below.
    pub fn of_floor(plan: &Plan, objects: &[SceneObject], floor: usize, h: Storeys) -> Self {
        let mut rects = Vec::new();
        let t = HALF_WALL as f64 / 100.0;
        for (s, _, _) in plan.boundaries(floor) {
            let at = s.at as f64 / 100.0;
            for piece in s.minus(&plan.gaps_on(floor, &s), 0) {
                let (a, b) = (piece.lo as f64 / 100.0, piece.hi as f64 / 100.0);
                rects.push(if s.along_x {
                    [a, at - t, b, at + t]
                } else {
                    [at - t, a, at + t, b]
                });
            }
        }
        let base = floor as f64 * h.storey;
        for o in objects.iter().filter(|o| plan.rooms[o.room].floor == floor) {
            let (lo, hi) = o.obb.aabb();
            if lo[2] - base < 1.6 {
                rects.push([lo[0], lo[1], hi[0], hi[1]]);
            }
        }
        for fl in plan.flights_from(floor) {
            rects.push(metres(fl.footprint));
        }
        for hole in plan.holes(floor) {
            rects.push(metres(hole));
        }
        Self { rects }
    }

    /// The distance from a point to the nearest obstacle (infinite when there is none).
    pub fn clearance(&self, p: [f64; 2]) -> f64 {
        self.rects
            .iter()
            .map(|r| {
                let dx = (r[0] - p[0]).max(p[0] - r[2]).max(0.0);
                let dy = (r[1] - p[1]).max(p[1] - r[3]).max(0.0);
                dx.hypot(dy)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether the straight line from `a` to `b` keeps `clearance` from every obstacle.
    pub fn line_is_clear(&self, a: [f64; 2], b: [f64; 2], clearance: f64) -> bool {
        self.rects.iter().all(|r| {
            let grown = [
                r[0] - clearance,
                r[1] - clearance,
                r[2] + clearance,
                r[3] + clearance,
            ];
            !crate::geometry::segment_meets_rect(a, b, grown)
        })
    }
}

fn metres(r: Rect) -> [f64; 4] {
    [
        r.x0 as f64 / 100.0,
        r.y0 as f64 / 100.0,
        r.x1 as f64 / 100.0,
        r.y1 as f64 / 100.0,
    ]
}

/// A viewpoint being laid out: floor-plane position, camera height, floor and room.
#[derive(Debug, Clone)]
struct Spot {
    xy: [f64; 2],
    z: f64,
    floor: usize,
    room: usize,
    /// Spots on a flight connect only along the flight.
    on_flight: bool,
}

/// Lays out the viewpoints and edges of a house.
#[allow(clippy::too_many_arguments)]
pub fn build(
    plan: &Plan,
    objects: &[SceneObject],
    h: Storeys,
    camera: f64,
    spacing: f64,
    rng: &mut ChaCha8Rng,
    scan: &str,
) -> Result<(NavGraph, Vec<usize>)> {
    let obstacles: Vec<FloorObstacles> = (0..plan.floors)
        .map(|f| FloorObstacles::of_floor(plan, objects, f, h))
        .collect();
    let mut spots: Vec<Spot> = Vec::new();
    let mut fixed_edges: Vec<(usize, usize)> = Vec::new();

    // Stairs first: the foot, two treads and the head of every flight.
    let rise = h.storey / STEP_COUNT as f64;
    for fl in &plan.flights {
        let z0 = fl.from_floor as f64 * h.storey;
        let x = fl.center_x() / 100.0;
        let dir = (fl.y_top - fl.y_bottom).signum() as f64;
        let foot = Spot {
            xy: [x, (fl.y_bottom as f64 - dir * 30.0) / 100.0],
            z: z0 + camera,
            floor: fl.from_floor,
            room: fl.lower_room,
            on_flight: false,
        };
        let tread = |k: i32| Spot {
            xy: [x, fl.tread_y(k) / 100.0],
            z: z0 + k as f64 * rise + camera,
            floor: fl.from_floor,
            room: fl.lower_room,
            on_flight: true,
        };
        // The head: the middle of the landing between the top step and the far wall.
        let far = plan.rooms[fl.upper_room]
            .rects
            .iter()
            .map(|r| if dir < 0.0 { r.y0 } else { r.y1 })
            .next()
            .unwrap_or(fl.y_top);
        let head = Spot {
            xy: [x, (fl.y_top + far) as f64 / 200.0],
            z: z0 + h.storey + camera,
            floor: fl.from_floor + 1,
            room: fl.upper_room,
            on_flight: false,
        };
        // Beside the head, in the walkway that leads off the landing.
        let walkway = WALKWAY_X as f64 / 100.0;
        let beside = Spot {
            xy: [walkway, head.xy[1]],
            ..head.clone()
        };
        // And beside the foot, on the landing in front of the first step, so the rest of the
        // stairs room is reached round the flight.
        let foot_beside = Spot {
            xy: [walkway, foot.xy[1]],
            ..foot.clone()
        };
        let base = spots.len();
        spots.extend([
            foot,
            tread(STEP_COUNT / 3),
            tread(2 * STEP_COUNT / 3),
            head,
            beside,
            foot_beside,
        ]);
        fixed_edges.extend([
            (base, base + 1),
            (base + 1, base + 2),
            (base + 2, base + 3),
            (base + 3, base + 4),
            (base, base + 5),
        ]);
    }
    // Doorways: a viewpoint on each side of every gap, facing it, so that the walk through the
    // gap is one straight edge.
    for d in plan.doors.iter().filter(|d| d.kind != DoorKind::Stairs) {
        let m = d.segment.mid();
        let floor = d.floor;
        let sides = if d.segment.along_x {
            [[m[0], m[1] + 45.0], [m[0], m[1] - 45.0]]
        } else {
            [[m[0] + 45.0, m[1]], [m[0] - 45.0, m[1]]]
        };
        let mut ends = Vec::new();
        for p in sides {
            let Some(room) = plan.room_at(floor, p[0], p[1]) else {
                continue;
            };
            let xy = [p[0] / 100.0, p[1] / 100.0];
            let near = spots
                .iter()
                .position(|s| s.floor == floor && s.room == room && dist(s.xy, xy) < 0.6);
            let index = match near {
                Some(i) => i,
                None if obstacles[floor].clearance(xy) >= VIEWPOINT_CLEARANCE - 0.1 => {
                    spots.push(Spot {
                        xy,
                        z: floor as f64 * h.storey + camera,
                        floor,
                        room,
                        on_flight: false,
                    });
                    spots.len() - 1
                }
                None => continue,
            };
            ends.push(index);
        }
        if let [a, b] = ends[..] {
            if obstacles[floor].line_is_clear(spots[a].xy, spots[b].xy, EDGE_CLEARANCE * 0.5) {
                fixed_edges.push((a, b));
            }
        }
    }
    // Room grids.
    for (room_id, room) in plan.rooms.iter().enumerate() {
        let f = room.floor;
        let obs = &obstacles[f];
        for r in &room.rects {
            let (w, d) = (r.width() as f64 / 100.0, r.depth() as f64 / 100.0);
            let nx = (w / spacing).round().max(1.0) as usize;
            let ny = (d / spacing).round().max(1.0) as usize;
            for i in 0..nx {
                for j in 0..ny {
                    let c = [
                        r.x0 as f64 / 100.0 + (i as f64 + 0.5) * w / nx as f64,
                        r.y0 as f64 / 100.0 + (j as f64 + 0.5) * d / ny as f64,
                    ];
                    // Real captures are not on a perfect grid: jitter a little.
                    let c = [
                        c[0] + rng.random_range(-0.15..=0.15),
                        c[1] + rng.random_range(-0.15..=0.15),
                    ];
                    if let Some(p) = free_spot_near(obs, r, c, spacing * 0.45) {
                        if !near_existing(&spots, f, p, spacing * 0.55) {
                            spots.push(Spot {
                                xy: p,
                                z: f as f64 * h.storey + camera,
                                floor: f,
                                room: room_id,
                                on_flight: false,
                            });
                        }
                    }
                }
            }
        }
        let has_spot = spots[..].iter().any(|s| s.room == room_id);
        if !has_spot {
            // A cramped room: take its clearest point.
            let best = room
                .rects
                .iter()
                .flat_map(fine_grid)
                .map(|p| (obs.clearance(p), p))
                .filter(|(c, _)| *c >= VIEWPOINT_CLEARANCE - 0.05)
                .max_by(|a, b| a.0.total_cmp(&b.0));
            match best {
                Some((_, p)) => spots.push(Spot {
                    xy: p,
                    z: f as f64 * h.storey + camera,
                    floor: f,
                    room: room_id,
                    on_flight: false,
                }),
                None => {
                    return Err(SceneError::Config(format!(
                        "room {room_id} ({}) has no free floor for a viewpoint",
                        room.room_type
                    )))
                }
            }
        }
    }

    // Edges: every pair on one floor within reach whose straight line is clear.
    let n = spots.len();
    let max_edge = spacing * 1.8;
    let mut edges = fixed_edges.clone();
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (&spots[i], &spots[j]);
            if a.floor != b.floor || a.on_flight || b.on_flight {
                continue;
            }
            let d = dist(a.xy, b.xy);
            if d <= max_edge && obstacles[a.floor].line_is_clear(a.xy, b.xy, EDGE_CLEARANCE) {
                edges.push((i, j));
            }
        }
    }
    // Join what is still apart: walk the free floor from a stranded group of viewpoints to the
    // nearest other viewpoint and put viewpoints along the way, as a capture crew would.
    let grids: Vec<FreeGrid> = (0..plan.floors)
        .map(|f| {
            let r = &plan.footprints[f];
            FreeGrid::outside_rects(
                [r.x0 as f64 / 100.0, r.y0 as f64 / 100.0],
                [r.width() as f64 / 100.0, r.depth() as f64 / 100.0],
                &obstacles[f].rects,
                EDGE_CLEARANCE + 0.05,
            )
        })
        .collect();
    let mut dropped = vec![false; spots.len()];
    loop {
        let comp = components(spots.len(), &edges);
        let main = comp[0];
        let Some(stray) = (0..spots.len()).find(|&i| comp[i] != main && !dropped[i]) else {
            break;
        };
        let group: Vec<usize> = (0..spots.len())
            .filter(|&i| comp[i] == comp[stray])
            .collect();
        let mut joined = false;
        // Try each floor the group stands on (a flight's group spans two).
        let mut floors: Vec<usize> = group
            .iter()
            .filter(|&&i| !spots[i].on_flight)
            .map(|&i| spots[i].floor)
            .collect();
        floors.sort_unstable();
        floors.dedup();
        for f in floors {
            let sources: Vec<[f64; 2]> = group
                .iter()
                .filter(|&&i| spots[i].floor == f && !spots[i].on_flight)
                .map(|&i| spots[i].xy)
                .collect();
            let targets: Vec<(usize, [f64; 2])> = (0..spots.len())
                .filter(|&i| {
                    comp[i] != comp[stray]
                        && spots[i].floor == f
                        && !spots[i].on_flight
                        && !dropped[i]
                })
                .map(|i| (i, spots[i].xy))
                .collect();
            let Some((path, target)) = grids[f].path(&sources, &targets) else {
                continue;
            };
            // The path runs from a group spot to the target spot; keep only the corners a straight
            // clear line cannot skip.
            let start = group
                .iter()
                .copied()
                .filter(|&i| spots[i].floor == f && !spots[i].on_flight)
                .min_by(|&a, &b| dist(spots[a].xy, path[0]).total_cmp(&dist(spots[b].xy, path[0])))
                .expect("the path starts at a group spot");
            let mut prev = start;
            let mut at = 0;
            while at < path.len() - 1 {
                let mut next = at + 1;
                for k in (at + 1..path.len()).rev() {
                    if dist(path[at], path[k]) <= spacing * 1.2
                        && obstacles[f].line_is_clear(spots[prev].xy, path[k], EDGE_CLEARANCE)
                    {
                        next = k;
                        break;
                    }
                }
                if next == path.len() - 1 {
                    edges.push((prev, target));
                    break;
                }
                let p = path[next];
                let room = plan
                    .room_at(f, p[0] * 100.0, p[1] * 100.0)
                    .unwrap_or(spots[prev].room);
                spots.push(Spot {
                    xy: p,
                    z: f as f64 * h.storey + camera,
                    floor: f,
                    room,
                    on_flight: false,
                });
                dropped.push(false);
                edges.push((prev, spots.len() - 1));
                prev = spots.len() - 1;
                at = next;
            }
            joined = true;
            break;
        }
        if !joined {
            // A pocket no walk reaches (boxed in by furniture): leave its viewpoints out.
            for &i in &group {
                dropped[i] = true;
            }
            edges.retain(|&(a, b)| !dropped[a] && !dropped[b]);
        }
    }
    // Renumber without the dropped viewpoints; every room must keep one.
    let keep: Vec<usize> = (0..spots.len()).filter(|&i| !dropped[i]).collect();
    let mut new_index = vec![usize::MAX; spots.len()];
    for (k, &i) in keep.iter().enumerate() {
        new_index[i] = k;
    }
    let edges: Vec<(usize, usize)> = edges
        .iter()
        .map(|&(a, b)| (new_index[a], new_index[b]))
        .collect();
    let spots: Vec<Spot> = keep.iter().map(|&i| spots[i].clone()).collect();
    for (room_id, room) in plan.rooms.iter().enumerate() {
        if !spots.iter().any(|s| s.room == room_id) {
            return Err(SceneError::Config(format!(
                "{scan}: room {room_id} ({}) has no reachable viewpoint",
                room.room_type
            )));
        }
    }

    let viewpoints = spots
        .iter()
        .map(|s| Viewpoint {
            id: random_id(rng),
            position: [s.xy[0], s.xy[1], s.z],
            height: Some(camera),
        })
        .collect();
    let rooms = spots.iter().map(|s| s.room).collect();
    Ok((NavGraph::new(scan, viewpoints, &edges), rooms))
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// A 32-digit hexadecimal id, as Matterport3D names its panoramas.
fn random_id(rng: &mut ChaCha8Rng) -> String {
    format!("{:016x}{:016x}", rng.random::<u64>(), rng.random::<u64>())
}

fn near_existing(spots: &[Spot], floor: usize, p: [f64; 2], r: f64) -> bool {
    spots.iter().any(|s| s.floor == floor && dist(s.xy, p) < r)
}

/// The free point nearest to `c` within `reach`, inside rectangle `r` (cm).
fn free_spot_near(obs: &FloorObstacles, r: &Rect, c: [f64; 2], reach: f64) -> Option<[f64; 2]> {
    let inside = |p: [f64; 2]| r.contains(p[0] * 100.0, p[1] * 100.0);
    if inside(c) && obs.clearance(c) >= VIEWPOINT_CLEARANCE {
        return Some(c);
    }
    let step = 0.1;
    let rings = (reach / step).ceil() as i32;
    for ring in 1..=rings {
        let rad = ring as f64 * step;
        let k = 8 * ring;
        for s in 0..k {
            let a = s as f64 / k as f64 * std::f64::consts::TAU;
            let p = [c[0] + rad * a.cos(), c[1] + rad * a.sin()];
            if inside(p) && obs.clearance(p) >= VIEWPOINT_CLEARANCE {
                return Some(p);
            }
        }
    }
    None
}

fn fine_grid(r: &Rect) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let mut x = r.x0 + 5;
    while x < r.x1 {
        let mut y = r.y0 + 5;
        while y < r.y1 {
            out.push([x as f64 / 100.0, y as f64 / 100.0]);
            y += 10;
        }
        x += 10;
    }
    out
}
