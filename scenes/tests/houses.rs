//! Property tests of procedural houses over many seeds: the checks here are independent of the
//! generator's own bookkeeping (they read the ground truth, the mesh and the graph as a user
//! would).

use std::collections::BTreeSet;

use spatialnav_scenes::house::{generate, layout, HouseConfig};
use spatialnav_scenes::{Category, Obb, RoomType, Scene, SceneError};

const SEEDS: u64 = 200;

/// The axis-aligned boxes of every wall piece (`push_box` writes 12 consecutive triangles per
/// box).
fn boxes_of(scene: &Scene, category: Category) -> Vec<([f32; 3], [f32; 3])> {
    let m = &scene.mesh;
    let mut out = Vec::new();
    let mut i = 0;
    while i < m.len() {
        if m.categories[i] == category && i + 12 <= m.len() {
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            for t in i..i + 12 {
                for p in m.triangle(t) {
                    for d in 0..3 {
                        lo[d] = lo[d].min(p[d]);
                        hi[d] = hi[d].max(p[d]);
                    }
                }
            }
            out.push((lo, hi));
            i += 12;
        } else {
            i += 1;
        }
    }
    out
}

fn inside(b: &([f32; 3], [f32; 3]), p: [f64; 3], margin: f64) -> bool {
    (0..3).all(|d| p[d] > b.0[d] as f64 - margin && p[d] < b.1[d] as f64 + margin)
}

fn check_house(scene: &Scene) -> Result<(), String> {
    let gt = &scene.ground_truth;
    let g = &scene.graph;
    let camera = 1.5;
    let n_rooms = gt.rooms.len();
    if !(4..=14).contains(&n_rooms) {
        return Err(format!("{n_rooms} rooms"));
    }
    if !(1..=3).contains(&gt.floors.len()) {
        return Err(format!("{} floors", gt.floors.len()));
    }
    // Connected: every viewpoint reachable from the first.
    for i in 0..g.len() {
        if !g.shortest_distance(0, i).is_finite() {
            return Err(format!("viewpoint {i} unreachable"));
        }
    }
    // Every room reachable: it holds a viewpoint.
    for r in &gt.rooms {
        if !scene.viewpoint_rooms.contains(&r.id) {
            return Err(format!("room {} ({}) has no viewpoint", r.id, r.room_type));
        }
    }
    let walls = boxes_of(scene, Category::WALL);
    let blocking: Vec<&Obb> = gt
        .objects
        .iter()
        .map(|o| &o.obb)
        .filter(|b| {
            let floor = gt.floor_at(b.center[2]).unwrap_or(0);
            b.aabb().0[2] - gt.floors[floor].z_min < 1.6
        })
        .collect();
    for (i, v) in g.viewpoints().iter().enumerate() {
        let [x, y, z] = v.position;
        let feet = [x, y, z - camera];
        // Inside the room it is said to be in.
        if gt.room_at(feet) != Some(scene.viewpoint_rooms[i]) {
            return Err(format!(
                "viewpoint {i} at {:?} is in room {:?}, not {}",
                v.position,
                gt.room_at(feet),
                scene.viewpoint_rooms[i]
            ));
        }
        // In free space: not in a wall, not in furniture (checked at knee and chest height).
        for h in [0.5, 1.0] {
            let p = [x, y, z - camera + h];
            if walls.iter().any(|b| inside(b, p, 0.05)) {
                return Err(format!("viewpoint {i} at {:?} is in a wall", v.position));
            }
            if blocking.iter().any(|b| b.contains(p, 0.1)) {
                return Err(format!("viewpoint {i} at {:?} is in furniture", v.position));
            }
        }
    }
    // Edges are straight walkable lines on one floor (stairs excepted).
    for i in 0..g.len() {
        for e in g.neighbours(i) {
            let (a, b) = (g.viewpoint(i).position, g.viewpoint(e.to).position);
            if (a[2] - b[2]).abs() > 1e-9 {
                continue;
            }
            let steps = (e.length / 0.05).ceil() as usize;
            for k in 0..=steps {
                let t = k as f64 / steps as f64;
                let p = [
                    a[0] + t * (b[0] - a[0]),
                    a[1] + t * (b[1] - a[1]),
                    a[2] - camera + 0.5,
                ];
                if walls.iter().any(|w| inside(w, p, 0.0))
                    || blocking.iter().any(|o| o.contains(p, 0.0))
                {
                    return Err(format!(
                        "edge {i}–{} passes through a wall or furniture at {p:?}",
                        e.to
                    ));
                }
            }
        }
    }
    // Objects: inside their rooms, apart from each other and from walls.
    for (k, o) in gt.objects.iter().enumerate() {
        let room = &gt.rooms[o.room];
        for c in o.obb.footprint() {
            if !room.contains_xy(c) {
                return Err(format!(
                    "object {} ({}) leaves room {}",
                    o.id, o.name, room.id
                ));
            }
        }
        for p in &gt.objects[k + 1..] {
            if o.obb.overlaps(&p.obb, 1e-6) {
                return Err(format!(
                    "objects {} ({}) and {} ({}) overlap",
                    o.id, o.name, p.id, p.name
                ));
            }
        }
        let (lo, hi) = o.obb.aabb();
        for w in &walls {
            let overlap =
                (0..3).all(|d| lo[d] < w.1[d] as f64 - 1e-6 && w.0[d] as f64 + 1e-6 < hi[d]);
            if overlap {
                return Err(format!("object {} ({}) overlaps a wall", o.id, o.name));
            }
        }
    }
    // Stairs climbable: step tops rise by at most 0.2 m from one floor to the next.
    let steps = boxes_of(scene, Category::STAIRS);
    if gt.floors.len() > 1 {
        let mut tops: Vec<f64> = steps.iter().map(|b| b.1[2] as f64).collect();
        tops.extend(gt.floors.iter().map(|f| f.z_min));
        tops.sort_by(f64::total_cmp);
        for w in tops.windows(2) {
            if w[1] - w[0] > 0.2 + 1e-4 {
                return Err(format!("a riser of {:.3} m", w[1] - w[0]));
            }
        }
        let stairs_rooms = gt
            .rooms
            .iter()
            .filter(|r| r.room_type == RoomType::Stairs)
            .count();
        if stairs_rooms != gt.floors.len() {
            return Err(format!(
                "{stairs_rooms} stairs rooms on {} floors",
                gt.floors.len()
            ));
        }
    } else if !steps.is_empty() {
        return Err("stairs in a one-floor house".into());
    }
    Ok(())
}

#[test]
fn houses_hold_their_invariants_over_many_seeds() {
    let mut room_types = BTreeSet::new();
    let mut categories = BTreeSet::new();
    let mut open_plan = 0;
    let mut floors = [0; 4];
    let mut failures = Vec::new();
    for seed in 0..SEEDS {
        let scene =
            generate(seed, &HouseConfig::default()).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        if let Err(e) = check_house(&scene) {
            failures.push(format!("seed {seed}: {e}"));
        }
        let gt = &scene.ground_truth;
        room_types.extend(gt.rooms.iter().map(|r| r.room_type));
        categories.extend(gt.objects.iter().map(|o| o.category));
        open_plan += usize::from(gt.rooms.iter().any(|r| !r.open_to.is_empty()));
        floors[gt.floors.len()] += 1;
    }
    assert!(
        failures.is_empty(),
        "{} houses fail:\n{}",
        failures.len(),
        failures.join("\n")
    );
    eprintln!(
        "{SEEDS} houses: floors 1/2/3 = {:?}, open plan {open_plan}, {} room types, {} categories",
        &floors[1..],
        room_types.len(),
        categories.len()
    );
    assert!(
        open_plan as f64 >= 0.3 * SEEDS as f64,
        "only {open_plan} open-plan houses"
    );
    assert!(room_types.len() >= 12, "room types {room_types:?}");
    assert!(categories.len() >= 25, "categories {categories:?}");
    assert!(floors[1] > 0 && floors[2] > 0 && floors[3] > 0);
}

#[test]
fn the_same_seed_gives_the_same_house() {
    for seed in [3, 77] {
        let a = generate(seed, &HouseConfig::default()).unwrap();
        let b = generate(seed, &HouseConfig::default()).unwrap();
        assert_eq!(
            serde_json::to_string(&a.ground_truth).unwrap(),
            serde_json::to_string(&b.ground_truth).unwrap()
        );
        assert_eq!(a.mesh, b.mesh);
        assert_eq!(
            a.graph.to_connectivity_json().to_string(),
            b.graph.to_connectivity_json().to_string()
        );
        let c = generate(seed + 1, &HouseConfig::default()).unwrap();
        assert_ne!(a.mesh, c.mesh);
    }
}

#[test]
fn the_graph_reads_back_through_the_connectivity_loader() {
    let scene = generate(5, &HouseConfig::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("spatialnav-houses-{}", std::process::id()));
    let path = scene.graph.write_connectivity_file(&dir).unwrap();
    let back = spatialnav_scenes::NavGraph::from_connectivity_file(scene.id(), &path).unwrap();
    assert_eq!(back.len(), scene.graph.len());
    assert_eq!(back.edge_count(), scene.graph.edge_count());
    for i in 0..back.len() {
        assert_eq!(back.viewpoint(i).id, scene.graph.viewpoint(i).id);
        let d = (back.shortest_distance(0, i) - scene.graph.shortest_distance(0, i)).abs();
        assert!(d < 1e-6);
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn impossible_configurations_are_refused_with_a_reason() {
    let cases: Vec<(HouseConfig, &str)> = vec![
        (
            HouseConfig {
                rooms: Some(0),
                ..Default::default()
            },
            "at least one room",
        ),
        (
            HouseConfig {
                floors: Some(0),
                ..Default::default()
            },
            "at least 1 floor",
        ),
        (
            HouseConfig {
                floors: Some(4),
                ..Default::default()
            },
            "too many floors",
        ),
        (
            HouseConfig {
                floors: Some(1),
                rooms: Some(40),
                ..Default::default()
            },
            "do not fit",
        ),
        (
            HouseConfig {
                floors: Some(3),
                rooms: Some(5),
                ..Default::default()
            },
            "do not fit",
        ),
        (
            HouseConfig {
                storey_height: -3.0,
                ..Default::default()
            },
            "positive",
        ),
        (
            HouseConfig {
                ceiling_height: f64::NAN,
                ..Default::default()
            },
            "positive",
        ),
        (
            HouseConfig {
                storey_height: 4.0,
                ..Default::default()
            },
            "climbable",
        ),
        (
            HouseConfig {
                viewpoint_spacing: 9.0,
                ..Default::default()
            },
            "outside 1–4 m",
        ),
        (
            HouseConfig {
                open_plan_probability: 1.5,
                ..Default::default()
            },
            "[0, 1]",
        ),
    ];
    for (config, needle) in cases {
        match generate(1, &config) {
            Err(SceneError::Config(m)) => assert!(m.contains(needle), "{m:?} lacks {needle:?}"),
            other => panic!(
                "{config:?}: expected a config error, got {:?}",
                other.map(|s| s.id().to_string())
            ),
        }
    }
    // Every room count the limits allow is generated.
    for floors in 1..=3 {
        for rooms in [layout::min_rooms(floors), layout::max_rooms(floors)] {
            let config = HouseConfig {
                floors: Some(floors),
                rooms: Some(rooms),
                ..Default::default()
            };
            let scene = generate(11, &config)
                .unwrap_or_else(|e| panic!("{floors} floors, {rooms} rooms: {e}"));
            assert_eq!(scene.ground_truth.rooms.len(), rooms);
            assert_eq!(scene.ground_truth.floors.len(), floors);
        }
    }
}
