//! Geodesic distances over the navigable grid: straight in an open room, around a wall,
//! between floors by the stairs, and equal to a brute-force Dijkstra on a small layout.

use spatialnav_env::continuous::navgrid::NONE;
use spatialnav_env::continuous::{AgentConfig, DistanceField, NavGrid, NavGridConfig};
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::{Category, Obb, Surface, TriMesh};

fn surface(category: Category) -> Surface {
    Surface {
        category,
        instance: 0,
        colour: [9, 9, 9],
    }
}

/// A walled room `[0, w] × [0, d]` with a floor at z = 0 and 10 cm walls 2.5 m high, plus
/// boxes `[x0, y0, x1, y1, height]`.
fn room(w: f64, d: f64, boxes: &[[f64; 5]]) -> TriMesh {
    let mut m = TriMesh::new();
    m.push_quad(
        [[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, d, 0.0], [0.0, d, 0.0]],
        surface(Category::FLOOR),
    );
    let t = 0.1;
    let walls = [
        [-t, -t, w + t, 0.0],
        [-t, d, w + t, d + t],
        [-t, 0.0, 0.0, d],
        [w, 0.0, w + t, d],
    ];
    for r in walls {
        m.push_box(
            &Obb::from_corners([r[0], r[1], 0.0], [r[2], r[3], 2.5]),
            surface(Category::WALL),
        );
    }
    for b in boxes {
        m.push_box(
            &Obb::from_corners([b[0], b[1], 0.0], [b[2], b[3], b[4]]),
            surface(Category::WALL),
        );
    }
    m
}

fn grid_of(mesh: &TriMesh) -> NavGrid {
    NavGrid::build(mesh, &NavGridConfig::for_agent(&AgentConfig::r2r_ce())).unwrap()
}

#[test]
fn open_room_distances_are_within_5_percent_of_straight_lines() {
    let mesh = room(8.0, 8.0, &[]);
    let grid = grid_of(&mesh);
    let goal = [4.0, 4.0, 0.0];
    let field = DistanceField::new(&grid, goal).unwrap();
    let mut worst: f64 = 0.0;
    let mut count = 0;
    for k in 0..200 {
        let a = k as f64 * 0.1;
        let r = 0.5 + (k % 7) as f64 * 0.5;
        let p = [4.0 + r * a.cos(), 4.0 + r * a.sin(), 0.01];
        let Some(d) = field.distance(&grid, p) else {
            panic!("{p:?} has no distance");
        };
        let straight = ((p[0] - 4.0).powi(2) + (p[1] - 4.0).powi(2)).sqrt();
        let rel = (d - straight) / straight;
        assert!(
            rel > -0.01,
            "shorter than the straight line at {p:?}: {d} < {straight}"
        );
        if rel > worst {
            eprintln!(
                "r {r:.1} angle {:.1}°: {d:.4} vs {straight:.4} ({:.2} %)",
                a.to_degrees() % 360.0,
                rel * 100.0
            );
        }
        worst = worst.max(rel);
        count += 1;
    }
    eprintln!(
        "open room: worst relative excess over {count} points: {:.2} %",
        worst * 100.0
    );
    assert!(worst < 0.05, "discretisation error {worst}");
}

#[test]
fn distances_go_around_a_wall() {
    // A wall at x ∈ [3.95, 4.05] from y = 0 to y = 6 in an 8 × 8 room: from (2, 1) to (6, 1)
    // the way is round its end.
    let mesh = room(8.0, 8.0, &[[3.95, 0.0, 4.05, 6.0, 2.5]]);
    let grid = grid_of(&mesh);
    let field = DistanceField::new(&grid, [6.0, 1.0, 0.0]).unwrap();
    let d = field.distance(&grid, [2.0, 1.0, 0.01]).unwrap();
    // The shortest path bends round the wall's eroded end: a rectangle from the nearest
    // nodes left and right of the wall to the nearest node above its end.
    let nodes: Vec<[f64; 3]> = (0..grid.len() as u32).map(|v| grid.position(v)).collect();
    let beside = |left: bool| {
        nodes
            .iter()
            .filter(|p| (p[1] - 3.0).abs() < 0.03 && (p[0] < 4.0) == left)
            .map(|p| p[0])
            .fold(if left { f64::MIN } else { f64::MAX }, |a, x| {
                if left {
                    a.max(x)
                } else {
                    a.min(x)
                }
            })
    };
    let (x_l, x_r) = (beside(true), beside(false));
    let y_t = nodes
        .iter()
        .filter(|p| (p[0] - 4.0).abs() < 0.03)
        .map(|p| p[1])
        .fold(f64::MAX, f64::min);
    let leg = |x: f64, cx: f64| ((x - cx).powi(2) + (1.0 - y_t).powi(2)).sqrt();
    let expected = leg(2.0, x_l) + (x_r - x_l) + leg(6.0, x_r);
    eprintln!("around the wall: {d:.3} m, expected about {expected:.3} m (straight 4 m)");
    assert!(d > 4.0 * 2.0, "it must go round, not through: {d}");
    assert!(
        d >= expected * 0.98 && d <= expected * 1.03,
        "{d} vs {expected}"
    );
}

#[test]
fn the_grid_links_floors_through_the_stairs() {
    let config = HouseConfig {
        floors: Some(2),
        ..HouseConfig::default()
    };
    let scene = generate(5, &config).unwrap();
    let grid = grid_of(&scene.mesh);
    let floors = &scene.ground_truth.floors;
    assert_eq!(floors.len(), 2);
    // Every viewpoint of both floors stands on the grid and reaches a viewpoint of the other.
    let feet = |v: &spatialnav_scenes::Viewpoint| {
        let h = v.height.unwrap_or(1.5);
        [v.position[0], v.position[1], v.position[2] - h]
    };
    let vps = scene.graph.viewpoints();
    let upper: Vec<_> = vps
        .iter()
        .filter(|v| feet(v)[2] > floors[1].z_min - 0.05)
        .collect();
    let lower: Vec<_> = vps
        .iter()
        .filter(|v| feet(v)[2] < floors[0].z_min + 0.05)
        .collect();
    assert!(!upper.is_empty() && !lower.is_empty());
    let goal = feet(upper[0]);
    let field = DistanceField::new(&grid, goal).unwrap();
    let mut reached = 0;
    for v in &lower {
        let p = feet(v);
        let d = field.distance(&grid, [p[0], p[1], p[2] + 0.01]);
        let Some(d) = d else {
            continue;
        };
        let straight =
            ((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2) + (p[2] - goal[2]).powi(2)).sqrt();
        assert!(d >= straight * 0.99, "{d} < {straight}");
        // Up a flight at least: 3 m of rise over a 3.75 m run.
        assert!(d >= 4.5, "{d}");
        reached += 1;
    }
    assert!(
        reached * 10 >= lower.len() * 9,
        "only {reached} of {} ground-floor viewpoints reach the upper floor",
        lower.len()
    );
}

/// Brute force: an O(V²) Dijkstra over a graph built from scratch from the nodes' positions
/// (a move of 1, √2 or √5 cells is allowed when every column of the block it spans has a node),
/// on a one-floor layout.
fn brute_force(grid: &NavGrid, goal: [f64; 3], seeds: &[(u32, f64)]) -> Vec<f64> {
    let n = grid.len();
    let cell = grid.cell();
    let (nx, ny) = grid.dims();
    let mut has = vec![false; nx * ny];
    let mut ij = Vec::with_capacity(n);
    for v in 0..n as u32 {
        let p = grid.position(v);
        let (i, j) = grid.column_of(p[0], p[1]).unwrap();
        has[j * nx + i] = true;
        ij.push((i as i64, j as i64));
    }
    let _ = goal;
    let block_full = |a: (i64, i64), b: (i64, i64)| {
        for j in a.1.min(b.1)..=a.1.max(b.1) {
            for i in a.0.min(b.0)..=a.0.max(b.0) {
                if i < 0
                    || j < 0
                    || i >= nx as i64
                    || j >= ny as i64
                    || !has[j as usize * nx + i as usize]
                {
                    return false;
                }
            }
        }
        true
    };
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    for &(s, d) in seeds {
        dist[s as usize] = d;
    }
    for _ in 0..n {
        let Some(a) = (0..n)
            .filter(|&v| !done[v])
            .min_by(|&x, &y| dist[x].total_cmp(&dist[y]))
        else {
            break;
        };
        if !dist[a].is_finite() {
            break;
        }
        done[a] = true;
        for b in 0..n {
            let (di, dj) = (ij[b].0 - ij[a].0, ij[b].1 - ij[a].1);
            let s = di * di + dj * dj;
            if !(s == 1 || s == 2 || s == 5) || !block_full(ij[a], ij[b]) {
                continue;
            }
            let nd = dist[a] + (s as f64).sqrt() * cell;
            if nd < dist[b] {
                dist[b] = nd;
            }
        }
    }
    dist
}

#[test]
fn the_field_matches_a_brute_force_dijkstra_on_a_small_layout() {
    // 2 × 1.5 m with a box in the middle and one against a wall.
    let mesh = room(
        2.0,
        1.5,
        &[[0.8, 0.5, 1.1, 0.9, 0.8], [1.5, 1.2, 2.0, 1.5, 1.0]],
    );
    let grid = grid_of(&mesh);
    assert!(grid.len() > 300, "{} nodes", grid.len());
    let goal = [0.3, 0.3, 0.0];
    let field = DistanceField::new(&grid, goal).unwrap();
    let seeds: Vec<(u32, f64)> = (0..grid.len() as u32)
        // The field's seeds: nodes within 0.3 m of the goal with their exact distance.
        .filter(|&v| {
            field.at_node(v) <= 0.3 && {
                let p = grid.position(v);
                let h = ((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2)).sqrt();
                (field.at_node(v) - h).abs() < 1e-5
            }
        })
        .map(|v| (v, field.at_node(v)))
        .collect();
    assert!(!seeds.is_empty());
    let brute = brute_force(&grid, goal, &seeds);
    let mut compared = 0;
    for (v, &b) in brute.iter().enumerate() {
        let a = field.at_node(v as u32);
        if a.is_infinite() || b.is_infinite() {
            assert_eq!(
                a.is_infinite(),
                b.is_infinite(),
                "node {v} at {:?}: {a} vs {b}",
                grid.position(v as u32)
            );
            continue;
        }
        assert!(
            (a - b).abs() < 1e-4,
            "node {v} at {:?}: field {a}, brute force {b}",
            grid.position(v as u32)
        );
        compared += 1;
    }
    assert!(compared > 300);
    // And the links are symmetric.
    for v in 0..grid.len() as u32 {
        for &w in grid.links(v) {
            if w != NONE {
                assert!(grid.links(w).contains(&v));
            }
        }
    }
}

#[test]
fn a_goal_on_no_floor_is_refused() {
    let grid = grid_of(&room(4.0, 4.0, &[]));
    let e = DistanceField::new(&grid, [2.0, 2.0, 1.2])
        .unwrap_err()
        .to_string();
    assert!(e.contains("on no floor"), "{e}");
    let e = DistanceField::new(&grid, [20.0, 2.0, 0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("on no floor"), "{e}");
    let e = DistanceField::new(&grid, [f64::NAN, 2.0, 0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a finite point"), "{e}");
}
