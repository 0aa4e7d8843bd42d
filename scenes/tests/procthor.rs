//! ProcTHOR houses read from the real files in the data directory: every house loads, and its
//! ground truth, mesh and navigation graph agree with the JSON (read here independently, as
//! plain `serde_json::Value`s) and with each other. Skips with a note when the data is absent.

use std::path::{Path, PathBuf};

use serde_json::Value;
use spatialnav_scenes::exploration::{explore, ExplorationConfig, SceneRaycaster};
use spatialnav_scenes::geometry::point_segment_distance;
use spatialnav_scenes::sources::procthor::{
    house_to_scene, object_category, read_houses, ProcthorAssets, CAMERA_HEIGHT, OBJECT_CATEGORIES,
};
use spatialnav_scenes::{data_dir_for_test, Category, RoomType, Scene, SceneError};

const FILES: [&str; 5] = [
    "procthor_train_1.json",
    "zhiyuan-gao_procthor_houses_20_house_6.json",
    "zhiyuan-gao_procthor_klbr_house_9.json",
    "michael-quinlan_procthor_temp.json",
    "michael-quinlan_procthor_hallway_houses.json",
];

/// The ProcTHOR folder, or `None` (with a note) when it or a file is absent.
fn data() -> Option<PathBuf> {
    let needs: Vec<String> = FILES
        .iter()
        .chain(&["asset-database.json"])
        .map(|f| format!("procthor/{f}"))
        .collect();
    let needs: Vec<&str> = needs.iter().map(String::as_str).collect();
    data_dir_for_test("ProcTHOR houses", &needs).map(|root| root.join("procthor"))
}

fn assets(dir: &Path) -> ProcthorAssets {
    ProcthorAssets::read(&dir.join("asset-database.json")).expect("asset database")
}

/// Every house of the files as (scene, its JSON).
fn houses(dir: &Path, assets: &ProcthorAssets) -> Vec<(Scene, Value)> {
    let mut out = Vec::new();
    for f in FILES {
        let path = dir.join(f);
        let scenes = read_houses(&path, assets).unwrap_or_else(|e| panic!("{e}"));
        let json: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let jsons = match json {
            Value::Array(list) => list,
            one => vec![one],
        };
        assert_eq!(scenes.len(), jsons.len(), "{f}");
        out.extend(scenes.into_iter().zip(jsons));
    }
    out
}

fn count_objects(list: &Value) -> usize {
    list.as_array().map_or(0, |objects| {
        objects
            .iter()
            .map(|o| 1 + count_objects(&o["children"]))
            .sum()
    })
}

fn outline_distance(polygon: &[[f64; 2]], p: [f64; 2]) -> f64 {
    (0..polygon.len())
        .map(|i| point_segment_distance(p, polygon[i], polygon[(i + 1) % polygon.len()]))
        .fold(f64::INFINITY, f64::min)
}

/// Whether segments `p q` and `a b` cross.
fn crosses(p: [f64; 2], q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> bool {
    let side = |s: [f64; 2], t: [f64; 2], x: [f64; 2]| {
        (t[0] - s[0]) * (x[1] - s[1]) - (t[1] - s[1]) * (x[0] - s[0])
    };
    side(p, q, a) * side(p, q, b) < 0.0 && side(a, b, p) * side(a, b, q) < 0.0
}

#[test]
fn all_houses_match_their_json() {
    let Some(dir) = data() else { return };
    let assets = assets(&dir);
    let houses = houses(&dir, &assets);
    assert_eq!(houses.len(), 14);
    eprintln!("house | rooms | objects | viewpoints | edges | triangles");
    for (scene, json) in &houses {
        let id = scene.id();
        let gt = &scene.ground_truth;
        // Rooms: as many, of the same types, in order.
        let types: Vec<RoomType> = json["rooms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| match r["roomType"].as_str().unwrap() {
                "Kitchen" => RoomType::Kitchen,
                "LivingRoom" => RoomType::LivingRoom,
                "Bedroom" => RoomType::Bedroom,
                "Bathroom" => RoomType::Bathroom,
                other => panic!("{id}: unexpected roomType {other}"),
            })
            .collect();
        let got: Vec<RoomType> = gt.rooms.iter().map(|r| r.room_type).collect();
        assert_eq!(got, types, "{id}");
        for r in &gt.rooms {
            assert!(r.area() > 1.0, "{id}: room {} area {}", r.id, r.area());
        }
        // Objects: all of them, children included (no skips), each centred in its room.
        assert_eq!(gt.objects.len(), count_objects(&json["objects"]), "{id}");
        for o in &gt.objects {
            let c = o.obb.center;
            assert!(gt.rooms[o.room].contains_xy([c[0], c[1]]), "{id}: {o:?}");
            let (lo, hi) = o.obb.aabb();
            assert!(
                lo[2] > -0.03 && hi[2] < gt.floors[0].ceiling + 0.01,
                "{id}: {} from {} to {}",
                o.name,
                lo[2],
                hi[2]
            );
        }
        // Doors sit on the wall between their two rooms: on both outlines, each side in one.
        let caster = SceneRaycaster::new(&scene.mesh).unwrap();
        let doors_json = json["doors"].as_array().unwrap();
        let interior = doors_json
            .iter()
            .filter(|d| d["room0"] != d["room1"])
            .count();
        assert_eq!(gt.doors.len(), interior, "{id}");
        for d in &gt.doors {
            let c = d.center();
            let [a, b] = d.segment;
            let n = [-(b[1] - a[1]) / d.width(), (b[0] - a[0]) / d.width()];
            let side = |s: f64| [c[0] + s * 0.2 * n[0], c[1] + s * 0.2 * n[1]];
            let [r0, r1] = d.rooms.map(|r| &gt.rooms[r]);
            assert!(outline_distance(&r0.polygon, c) < 0.01, "{id}: {d:?}");
            assert!(outline_distance(&r1.polygon, c) < 0.01, "{id}: {d:?}");
            assert!(
                (r0.contains_xy(side(1.0)) && r1.contains_xy(side(-1.0)))
                    || (r1.contains_xy(side(1.0)) && r0.contains_xy(side(-1.0))),
                "{id}: {d:?}"
            );
            assert!(
                (0.9..2.1).contains(&d.width()) && d.height > 2.0,
                "{id}: {d:?}"
            );
            // The opening is free in the mesh, and an edge of the graph walks through it.
            let o = side(1.5);
            let hit = caster.cast(
                [o[0] as f32, o[1] as f32, 1.0],
                [-n[0] as f32, -n[1] as f32, 0.0],
                0.6,
            );
            assert!(hit.is_none(), "{id}: doorway {d:?} blocked: {hit:?}");
            let through = (0..scene.graph.len()).any(|i| {
                scene.graph.neighbours(i).iter().any(|e| {
                    let (p, q) = (
                        scene.graph.viewpoint(i).position,
                        scene.graph.viewpoint(e.to).position,
                    );
                    crosses([p[0], p[1]], [q[0], q[1]], a, b)
                })
            });
            assert!(through, "{id}: no edge through {d:?}");
        }
        // Navigation graph: connected, every room has a viewpoint, rooms right.
        let g = &scene.graph;
        assert_eq!(scene.viewpoint_rooms.len(), g.len());
        for i in 0..g.len() {
            assert!(g.shortest_distance(0, i).is_finite(), "{id}: viewpoint {i}");
            let v = g.viewpoint(i);
            assert_eq!(v.position[2], CAMERA_HEIGHT);
            let room = &gt.rooms[scene.viewpoint_rooms[i]];
            assert!(room.contains_xy([v.position[0], v.position[1]]), "{id}");
        }
        for r in &gt.rooms {
            assert!(scene.viewpoint_rooms.contains(&r.id), "{id}: room {}", r.id);
        }
        let ids: std::collections::HashSet<&str> =
            g.viewpoints().iter().map(|v| v.id.as_str()).collect();
        assert_eq!(ids.len(), g.len(), "{id}: viewpoint ids repeat");
        // Mesh: valid, labelled, and bounded by the room outlines and the ceiling.
        let m = &scene.mesh;
        m.validate().unwrap();
        let (lo, hi) = m.bounds().unwrap();
        let (plo, phi) = gt.rooms.iter().flat_map(|r| &r.polygon).fold(
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0]), hi[1].max(p[1])],
                )
            },
        );
        for d in 0..2 {
            assert!((lo[d] as f64 - plo[d]).abs() < 0.03, "{id}: {lo:?} {plo:?}");
            assert!((hi[d] as f64 - phi[d]).abs() < 0.03, "{id}: {hi:?} {phi:?}");
        }
        assert!(lo[2].abs() < 1e-6 && (hi[2] as f64 - gt.floors[0].ceiling).abs() < 1e-4);
        for o in &gt.objects {
            assert_eq!(m.instances.iter().filter(|&&i| i == o.id).count(), 12);
        }
        eprintln!(
            "{id} | {} | {} | {} | {} | {}",
            gt.rooms.len(),
            gt.objects.len(),
            g.len(),
            g.edge_count(),
            m.len()
        );
    }
}

#[test]
fn every_asset_type_has_a_category() {
    let Some(dir) = data() else { return };
    let assets = assets(&dir);
    assert_eq!(assets.len(), 1653);
    for t in assets.object_types() {
        assert!(
            OBJECT_CATEGORIES.iter().any(|(n, _)| *n == t),
            "{t} has no mpcat40 category"
        );
    }
    assert_eq!(object_category("CounterTop").name(), "counter");
}

#[test]
fn exploration_sees_walls_floor_and_objects() {
    let Some(dir) = data() else { return };
    let assets = assets(&dir);
    let scene = read_houses(&dir.join("procthor_train_1.json"), &assets)
        .unwrap()
        .remove(0);
    let vps: Vec<[f64; 3]> = scene
        .graph
        .viewpoints()
        .iter()
        .map(|v| v.position)
        .collect();
    let config = ExplorationConfig {
        points: 30_000,
        ..Default::default()
    };
    let cloud = explore(&scene.mesh, &vps, &config).unwrap();
    assert!(cloud.len() > 25_000, "{}", cloud.len());
    let share =
        |c: Category| cloud.labels.iter().filter(|&&l| l == c).count() as f64 / cloud.len() as f64;
    let objects = cloud.instances.iter().filter(|&&i| i > 0).count() as f64 / cloud.len() as f64;
    eprintln!(
        "wall {:.3} floor {:.3} ceiling {:.3} objects {objects:.3}",
        share(Category::WALL),
        share(Category::FLOOR),
        share(Category::CEILING)
    );
    assert!(share(Category::WALL) > 0.1 && share(Category::FLOOR) > 0.1 && objects > 0.05);
    // Points stay inside the house (no ray escapes through a doorway to nowhere).
    let (lo, hi) = scene.mesh.bounds().unwrap();
    let inside = cloud
        .positions
        .iter()
        .filter(|p| (0..3).all(|d| p[d] > lo[d] - 0.1 && p[d] < hi[d] + 0.1))
        .count();
    assert!(inside as f64 > 0.99 * cloud.len() as f64);
}

/// A minimal valid house: one 4 × 3 m room with four walls and a chair.
fn tiny_house() -> Value {
    let wall = |id: &str, a: [f64; 2], b: [f64; 2]| {
        serde_json::json!({"id": id, "roomId": "room|1", "polygon": [
            {"x": a[0], "y": 0, "z": a[1]}, {"x": b[0], "y": 0, "z": b[1]},
            {"x": a[0], "y": 2.5, "z": a[1]}, {"x": b[0], "y": 2.5, "z": b[1]}]})
    };
    serde_json::json!({
        "rooms": [{"id": "room|1", "roomType": "Bedroom", "floorPolygon": [
            {"x": 0, "y": 0, "z": 0}, {"x": 0, "y": 0, "z": 3},
            {"x": 4, "y": 0, "z": 3}, {"x": 4, "y": 0, "z": 0}]}],
        "walls": [wall("w0", [0.0, 0.0], [0.0, 3.0]), wall("w1", [0.0, 3.0], [4.0, 3.0]),
                  wall("w2", [4.0, 3.0], [4.0, 0.0]), wall("w3", [4.0, 0.0], [0.0, 0.0])],
        "doors": [{"id": "door|1|1", "room0": "room|1", "room1": "room|1", "wall0": "w3",
                   "wall1": "wall|exterior|0|0|4|0",
                   "holePolygon": [{"x": 1, "y": 0, "z": 0}, {"x": 2, "y": 2.1, "z": 0}]}],
        "objects": [{"id": "1|0", "assetId": "chair", "position": {"x": 1, "y": 0.45, "z": 1},
                     "rotation": {"x": 0, "y": 30, "z": 0}}]
    })
}

fn tiny_assets() -> ProcthorAssets {
    let db = r#"{"Chair": [{"assetId": "chair", "boundingBox": {"x": 0.5, "y": 0.9, "z": 0.6}}]}"#;
    ProcthorAssets::from_json(db, Path::new("db.json")).unwrap()
}

#[test]
fn a_minimal_house_builds() {
    let scene = house_to_scene(&tiny_house(), "tiny", &tiny_assets(), Path::new("t.json")).unwrap();
    let gt = &scene.ground_truth;
    assert_eq!(gt.rooms.len(), 1);
    // The front door leads outside: no door of the ground truth, a closed leaf in the mesh.
    assert!(gt.doors.is_empty());
    assert_eq!(
        scene
            .mesh
            .categories
            .iter()
            .filter(|&&c| c == Category::DOOR)
            .count(),
        12
    );
    let chair = &gt.objects[0];
    assert_eq!(
        (chair.name.as_str(), chair.category.name()),
        ("chair", "chair")
    );
    // ProcTHOR (1, 0.45, 1) is world (1, −1, 0.45); Unity's 30° is 30° counter-clockwise.
    assert_eq!(chair.obb.center, [1.0, -1.0, 0.45]);
    let yaw = chair.obb.axis0[1].atan2(chair.obb.axis0[0]);
    assert!((yaw - 30f64.to_radians()).abs() < 1e-9);
    assert_eq!(chair.obb.radii, [0.25, 0.3, 0.45]);
    assert!(scene.graph.len() >= 2);
}

fn error_of(house: Value) -> String {
    let e = house_to_scene(&house, "bad", &tiny_assets(), Path::new("bad.json")).unwrap_err();
    assert!(matches!(e, SceneError::Format { .. }), "{e:?}");
    e.to_string()
}

#[test]
fn malformed_houses_give_clear_errors() {
    let mut h = tiny_house();
    h.as_object_mut().unwrap().remove("rooms");
    let e = error_of(h);
    assert!(
        e.contains("bad.json") && e.contains("missing field `rooms`"),
        "{e}"
    );

    let mut h = tiny_house();
    h["rooms"][0]["floorPolygon"]
        .as_array_mut()
        .unwrap()
        .truncate(2);
    let e = error_of(h);
    assert!(
        e.contains("rooms[0] (room|1)") && e.contains("2 distinct"),
        "{e}"
    );

    let mut h = tiny_house();
    h["objects"][0]["assetId"] = "Sofa_999".into();
    let e = error_of(h);
    assert!(
        e.contains("objects[0] (1|0)") && e.contains("Sofa_999"),
        "{e}"
    );

    let mut h = tiny_house();
    h["objects"][0]["position"]["x"] = Value::Null;
    let e = error_of(h);
    assert!(e.contains("objects[0]") && e.contains("null"), "{e}");

    let mut h = tiny_house();
    h["rooms"][0]["roomType"] = "Ballroom".into();
    assert!(error_of(h).contains("Ballroom"));

    let mut h = tiny_house();
    h["doors"][0]["wall0"] = "nowhere".into();
    assert!(error_of(h).contains("wall0 \"nowhere\""));

    let mut h = tiny_house();
    h["walls"] = serde_json::json!([]);
    assert!(error_of(h).contains("no wall"));

    assert!(error_of(serde_json::json!([1, 2])).contains("expected a house object"));

    // Absurd coordinates are refused before they can blow up the viewpoint layout.
    let mut h = tiny_house();
    h["objects"][0]["position"]["z"] = 1e300.into();
    assert!(error_of(h).contains("coordinates beyond"));
    let mut h = tiny_house();
    h["rooms"][0]["floorPolygon"][2]["x"] = 400.into();
    h["rooms"][0]["floorPolygon"][3]["x"] = 400.into();
    assert!(error_of(h).contains("the rooms span 400 m"));

    // NaN and infinity cannot be written in JSON: the file is rejected as such, naming it.
    let dir = std::env::temp_dir().join(format!("procthor_test_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = tiny_house().to_string();
    for bad in ["NaN", "1e999"] {
        let path = dir.join("nan.json");
        std::fs::write(
            &path,
            text.replace("\"x\":1,\"y\":0.45", &format!("\"x\":{bad},\"y\":0.45")),
        )
        .unwrap();
        let e = read_houses(&path, &tiny_assets()).unwrap_err();
        assert!(
            matches!(e, SceneError::Json { .. }) && e.to_string().contains("nan.json"),
            "{e}"
        );
    }
    let e = read_houses(&dir.join("absent.json"), &tiny_assets()).unwrap_err();
    assert!(matches!(e, SceneError::Io { .. }));
    let e = ProcthorAssets::from_json(r#"{"Chair": [{"assetId": "c"}]}"#, Path::new("db.json"))
        .unwrap_err();
    assert!(e.to_string().contains("boundingBox"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
