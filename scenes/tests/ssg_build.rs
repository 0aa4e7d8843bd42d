//! The scene-graph construction end to end: procedural houses with known ground truth are
//! explored into noisy clouds (2 cm position noise, 10 % wrong labels), built into an `Ssg` and
//! compared with their ground truth; the JSON form and its errors; the queries on a ground-truth
//! graph against brute force; malformed and degenerate clouds (never a panic); and custom
//! stages plugged into `SsgBuilder`.
//!
//! The quality bounds below were measured first (numbers in the comments, from this file's
//! clouds) and are asserted with a margin, so that a tuning change elsewhere does not trip them
//! while a broken stage does.

use std::path::{Path, PathBuf};

use spatialnav_scenes::exploration::{explore, ExplorationConfig};
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::ssg::eval::{evaluate, EvalConfig, QualitySummary, SsgReport};
use spatialnav_scenes::ssg::floors::FloorSegmenter;
use spatialnav_scenes::ssg::objects::ObjectDetector;
use spatialnav_scenes::ssg::open_plan::NoSplit;
use spatialnav_scenes::ssg::room_types::{RoomClassifier, RoomEvidence};
use spatialnav_scenes::ssg::rooms::WatershedRooms;
use spatialnav_scenes::ssg::voxels::VoxelCloud;
use spatialnav_scenes::ssg::{Ssg, SsgBuilder, SsgObject, SsgRoom, SSG_SCHEMA};
use spatialnav_scenes::{Category, Floor, Obb, PointCloud, RoomType, Scene, SceneError};

/// Points per explored house: enough for every stage, cheap enough in a debug build.
const POINTS: usize = 150_000;

fn house(seed: u64, floors: usize, open_plan_probability: f64) -> Scene {
    let config = HouseConfig {
        floors: Some(floors),
        open_plan_probability,
        ..HouseConfig::default()
    };
    generate(seed, &config).expect("a procedural house")
}

fn viewpoints(scene: &Scene) -> Vec<[f64; 3]> {
    scene
        .graph
        .viewpoints()
        .iter()
        .map(|v| v.position)
        .collect()
}

/// The pre-exploration cloud of a house: 2 cm position noise, 10 % wrong labels.
fn cloud_of(scene: &Scene, points: usize, seed: u64) -> PointCloud {
    let config = ExplorationConfig {
        points,
        position_noise: 0.02,
        label_noise: 0.1,
        seed,
        ..ExplorationConfig::default()
    };
    explore(&scene.mesh, &viewpoints(scene), &config).expect("an explored cloud")
}

fn build(scene: &Scene, cloud: &PointCloud) -> Ssg {
    SsgBuilder::default()
        .build(scene.id(), cloud, &viewpoints(scene))
        .expect("a scene graph")
}

fn is_open_plan(scene: &Scene) -> bool {
    scene
        .ground_truth
        .rooms
        .iter()
        .any(|r| !r.open_to.is_empty())
}

/// A scratch directory of this test binary.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ssg_build");
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    dir.join(name)
}

/// The floor of a height under `Ssg::floor_at`'s documented rule: the storey whose
/// `[z_min − 0.3, z_max − 0.3)` holds it, the lowest below, the highest above.
fn floor_by_rule(floors: &[Floor], z: f64) -> usize {
    floors
        .iter()
        .position(|f| z < f.z_max - 0.3)
        .unwrap_or(floors.len() - 1)
}

fn ratio(a: usize, b: usize) -> f64 {
    a as f64 / b.max(1) as f64
}

/// Builds one house and checks what holds per house: the floors, objects inside their rooms,
/// viewpoints on their floors. Returns the report against ground truth.
fn build_and_check(seed: u64, floors: usize, open_plan: f64) -> (SsgReport, bool) {
    let scene = house(seed, floors, open_plan);
    let gt = &scene.ground_truth;
    assert_eq!(gt.floors.len(), floors, "house {seed}");
    let cloud = cloud_of(&scene, POINTS, seed);
    let ssg = build(&scene, &cloud);
    ssg.validate().expect("a built graph is consistent");
    let truth = Ssg::from_ground_truth(gt);
    let report = evaluate(&ssg, &truth, &EvalConfig::default());
    let tag = format!("house {seed} ({floors} floors, open plan {open_plan})");

    // Floors: the count, and every walking surface within 0.1 m (measured: at most 0.006 m).
    assert_eq!(ssg.floors.len(), floors, "{tag}: {:?}", ssg.floors);
    for (p, t) in ssg.floors.iter().zip(&gt.floors) {
        assert!(
            (p.z_min - t.z_min).abs() < 0.1,
            "{tag}: floor {} at {} (truth {})",
            p.index,
            p.z_min,
            t.z_min
        );
    }
    // Every object with a room is inside it, as `locate` sees it.
    for o in &ssg.objects {
        if let Some(room) = o.room {
            let at = ssg.locate(o.obb.center).expect("a graph with floors");
            assert_eq!(
                at.room,
                Some(room),
                "{tag}: object {} ({}) at {:?}",
                o.id,
                o.category,
                o.obb.center
            );
            assert_eq!(at.floor, ssg.rooms[room].floor, "{tag}: object {}", o.id);
        }
    }
    // Every viewpoint on its true floor (by the graph's rule: a point less than 0.3 m under
    // the next storey's floor, a camera on the stairs, belongs to that storey), and (when its
    // predicted room was matched to a true one) in the room its ground truth names.
    let mut in_matched_room = (0, 0);
    for (i, v) in viewpoints(&scene).iter().enumerate() {
        let at = ssg.locate(*v).expect("a graph with floors");
        assert_eq!(
            at.floor,
            floor_by_rule(&gt.floors, v[2]),
            "{tag}: viewpoint {i}"
        );
        if let Some(m) = at
            .room
            .and_then(|r| report.room_matches.iter().find(|m| m.0 == r))
        {
            in_matched_room.1 += 1;
            in_matched_room.0 += usize::from(m.1 == scene.viewpoint_rooms[i]);
        }
    }
    // Measured: 0.93–1.0 per house (viewpoints near the cut between two functional areas of
    // an open-plan space fall on the other side).
    assert!(
        ratio(in_matched_room.0, in_matched_room.1) >= 0.85,
        "{tag}: viewpoints in their matched room {in_matched_room:?}"
    );
    eprintln!(
        "{tag}: rooms {}/{}/{} (matched/predicted/truth), open-plan {}/{}, types {}/{}, objects {}/{}/{} F1 {:.3}, floor error {:.3} m, viewpoints in their matched room {}/{}",
        report.rooms.matched,
        report.rooms.predicted,
        report.rooms.truth,
        report.open_plan_rooms.matched,
        report.open_plan_rooms.truth,
        report.room_types.0,
        report.room_types.1,
        report.objects.matched,
        report.objects.predicted,
        report.objects.truth,
        report.objects.f1(),
        report.floor_height_error,
        in_matched_room.0,
        in_matched_room.1,
    );
    (report, is_open_plan(&scene))
}

fn assert_group(name: &str, s: &QualitySummary) {
    let m: std::collections::BTreeMap<_, _> = s.metrics().into_iter().collect();
    eprintln!("{name}: {m:?}");
    for key in ["rooms_precision", "rooms_recall"] {
        assert!(m[key] >= 0.75, "{name}: {key} {}", m[key]);
    }
    assert!(
        m["room_type_acc"] >= 0.8,
        "{name}: room types {}",
        m["room_type_acc"]
    );
    assert!(
        m["objects_f1"] >= 0.75,
        "{name}: objects F1 {}",
        m["objects_f1"]
    );
}

/// Eight houses: 1, 2 and 3 floors, three of them open-plan (the first open-plan seed of each
/// floor count; open-plan recall is asserted over more houses below).
///
/// Measured (150k points, 2 cm noise, 10 % label noise):
/// 1 floor (3 houses): rooms P 1.00 R 1.00, types 1.00, objects F1 0.93;
/// 2 floors (2 houses): rooms P 1.00 R 1.00, types 1.00, objects F1 0.98;
/// 3 floors (3 houses): rooms P 1.00 R 0.97, types 1.00, objects F1 0.91;
/// open-plan houses (3): rooms P 1.00 R 0.97, types 1.00, objects F1 0.93;
/// objects F1 0.85–1.00 per house; floor heights within 0.004 m (0.006 m with other seeds).
/// An earlier state of the working tree gave room recall 0.94 here. Asserted: rooms P and R
/// ≥ 0.75, types ≥ 0.8, objects F1 ≥ 0.75 per group; objects F1 ≥ 0.7 per house.
#[test]
fn construction_recovers_floors_rooms_types_and_objects() {
    let houses: [(u64, usize, f64); 8] = [
        (2, 1, 0.0),
        (7, 1, 0.0),
        (1, 1, 1.0),
        (3, 2, 0.0),
        (1, 2, 1.0),
        (5, 3, 0.0),
        (2, 3, 0.0),
        (4, 3, 1.0),
    ];
    let mut by_floors = vec![QualitySummary::default(); 4];
    let mut open_plan = QualitySummary::default();
    for (seed, floors, op) in houses {
        let (report, open) = build_and_check(seed, floors, op);
        by_floors[floors].add(&report);
        if open {
            open_plan.add(&report);
        }
        // Per house, too: no house is far off.
        assert!(report.floors_correct, "house {seed}");
        assert!(
            report.objects.f1() >= 0.7,
            "house {seed}: {:?}",
            report.objects
        );
    }
    for (floors, group) in by_floors.iter().enumerate().skip(1) {
        assert_eq!(group.houses, if floors == 2 { 2 } else { 3 });
        assert_group(&format!("{floors} floor(s)"), group);
    }
    assert!(
        open_plan.houses >= 2,
        "{} open-plan houses",
        open_plan.houses
    );
    assert_group("open-plan houses", &open_plan);
}

/// Open-plan spaces (kitchen, dining and living room without walls between them) come out of
/// the geometric segmentation as one region; the functional split must recover the rooms.
/// Over the first three open-plan seeds of each floor count (nine houses, 27 open-plan rooms).
///
/// Measured: 22/27 = 0.81 here, every miss a house recovering 2 of its 3 (0.84 over all 37
/// open-plan houses of seeds 1–30 and 1–3 floors). The room missed is the dining area (≈ 13
/// m², the smallest), merged into the kitchen or the living room. This bound has the least
/// margin of the file: an earlier state of the working tree measured 16/27 = 0.59 here.
/// Asserted: ≥ 2/3 in aggregate, and every house recovers at least one of its open-plan rooms.
#[test]
fn open_plan_rooms_are_recovered() {
    let mut total = QualitySummary::default();
    for floors in 1..=3 {
        let seeds: Vec<u64> = (1..)
            .filter(|&s| is_open_plan(&house(s, floors, 1.0)))
            .take(3)
            .collect();
        for seed in seeds {
            let scene = house(seed, floors, 1.0);
            let ssg = build(&scene, &cloud_of(&scene, POINTS, seed));
            let truth = Ssg::from_ground_truth(&scene.ground_truth);
            let r = evaluate(&ssg, &truth, &EvalConfig::default());
            eprintln!(
                "open-plan house {seed} ({floors} floors): {}/{} open-plan rooms ({} predicted)",
                r.open_plan_rooms.matched, r.open_plan_rooms.truth, r.open_plan_rooms.predicted
            );
            assert_eq!(r.open_plan_rooms.truth, 3, "house {seed}");
            assert!(r.open_plan_rooms.matched >= 1, "house {seed}: {r:?}");
            total.add(&r);
        }
    }
    let recall = total.open_plan_rooms.recall();
    eprintln!(
        "open-plan recall {recall:.3} precision {:.3} over {} houses",
        total.open_plan_rooms.precision(),
        total.houses
    );
    assert_eq!(total.open_plan_rooms.truth, 27);
    assert!(recall >= 2.0 / 3.0, "open-plan recall {recall}");
}

#[test]
fn the_same_cloud_gives_the_same_graph() {
    let scene = house(4, 2, 1.0);
    let cloud = cloud_of(&scene, 120_000, 4);
    let vps = viewpoints(&scene);
    let a = SsgBuilder::default()
        .build(scene.id(), &cloud, &vps)
        .unwrap();
    // Again, from a fresh builder on another thread with a copy of the cloud.
    let copy = cloud.clone();
    let id = scene.id().to_string();
    let vps2 = vps.clone();
    let (b, timing) = std::thread::spawn(move || {
        SsgBuilder::default()
            .build_timed(&id, &copy, &vps2)
            .unwrap()
    })
    .join()
    .unwrap();
    assert!(!a.rooms.is_empty() && !a.objects.is_empty() && !a.connections.is_empty());
    assert!(a.to_json() == b.to_json(), "two builds of one cloud differ");
    assert_eq!(a, b);
    let stages = [
        timing.fuse_s,
        timing.floors_s,
        timing.objects_s,
        timing.rooms_s,
        timing.types_s,
    ];
    assert!(stages.iter().all(|&s| s >= 0.0));
    assert!(
        timing.total_s + 1e-9 >= stages.iter().sum::<f64>(),
        "{timing:?}"
    );
}

/// A small, hand-made graph: one floor, two rooms, two objects, a door.
fn tiny_graph() -> Ssg {
    let floor = Floor {
        index: 0,
        z_min: 0.0,
        z_max: 3.0,
        ceiling: 2.7,
    };
    let square = |x0: f64| vec![[x0, 0.0], [x0 + 4.0, 0.0], [x0 + 4.0, 4.0], [x0, 4.0]];
    let rooms = vec![
        SsgRoom::new(0, 0, RoomType::Kitchen, 0.9, square(0.0)),
        SsgRoom::new(1, 0, RoomType::Bedroom, 0.8, square(4.0)),
    ];
    let chair = Category::from_name("chair").unwrap();
    let bed = Category::from_name("bed").unwrap();
    let objects = vec![
        SsgObject {
            id: 1,
            category: chair,
            confidence: 0.7,
            room: Some(0),
            obb: Obb::upright([1.0, 1.0, 0.5], 0.3, [0.3, 0.3, 0.5]),
            name: None,
            seen_from: Vec::new(),
        },
        SsgObject {
            id: 2,
            category: bed,
            confidence: 0.9,
            room: Some(1),
            obb: Obb::upright([6.0, 2.0, 0.3], 0.0, [1.0, 0.8, 0.3]),
            name: None,
            seen_from: Vec::new(),
        },
    ];
    let connections = vec![spatialnav_scenes::ssg::Connection {
        rooms: [0, 1],
        kind: spatialnav_scenes::ssg::ConnectionKind::Door,
        position: [4.0, 2.0],
    }];
    Ssg::new("tiny", vec![floor], rooms, objects, connections)
}

fn format_error(e: &SceneError) -> (&Path, &str, &str) {
    match e {
        SceneError::Format {
            path,
            record,
            message,
        } => (path.as_path(), record.as_str(), message.as_str()),
        other => panic!("expected a format error, got {other:?}"),
    }
}

#[test]
fn json_round_trip_and_malformed_files() {
    // A built graph survives a write and a read.
    let scene = house(1, 1, 1.0);
    let ssg = build(&scene, &cloud_of(&scene, 100_000, 1));
    let path = scratch("round_trip.json");
    ssg.write_json(&path).unwrap();
    let back = Ssg::read_json(&path).unwrap();
    // Exact to the last bit (the workspace builds serde_json with `float_roundtrip`).
    assert_eq!(back, ssg);
    assert_eq!(back.schema, SSG_SCHEMA);
    assert_eq!(
        (back.floors.len(), back.rooms.len(), back.objects.len()),
        (ssg.floors.len(), ssg.rooms.len(), ssg.objects.len())
    );
    assert_eq!(back.connections.len(), ssg.connections.len());
    // A graph of round numbers survives exactly.
    let tiny = tiny_graph();
    let path = scratch("tiny.json");
    tiny.write_json(&path).unwrap();
    assert_eq!(Ssg::read_json(&path).unwrap(), tiny);
    // The queries work on what was read (its index is rebuilt).
    let c = ssg.objects[0].obb.center;
    assert_eq!(back.locate(c), ssg.locate(c));

    // A wrong schema.
    let text = tiny_graph().to_json();
    let wrong = text.replace(SSG_SCHEMA, "spatialnav.ssg/0");
    let src = Path::new("wrong_schema.json");
    let e = Ssg::from_json_str(&wrong, src).unwrap_err();
    let (p, record, message) = format_error(&e);
    assert_eq!((p, record), (src, "schema"));
    assert!(message.contains(SSG_SCHEMA) && message.contains("spatialnav.ssg/0"));
    assert!(
        e.to_string().starts_with("wrong_schema.json: schema:"),
        "{e}"
    );

    // A dangling room reference, from an object, a connection and a room's floor.
    let mut g = tiny_graph();
    g.objects[1].room = Some(7);
    let e = Ssg::from_json_str(&g.to_json(), Path::new("dangling.json")).unwrap_err();
    let (_, record, message) = format_error(&e);
    assert_eq!(record, "graph");
    assert!(message.starts_with("object 2: room Some(7)"), "{message}");
    let mut g = tiny_graph();
    g.connections[0].rooms = [0, 5];
    let e = Ssg::from_json_str(&g.to_json(), Path::new("c.json")).unwrap_err();
    assert!(format_error(&e).2.starts_with("connection [0, 5]"), "{e}");
    let mut g = tiny_graph();
    g.rooms[1].floor = 3;
    let e = Ssg::from_json_str(&g.to_json(), Path::new("f.json")).unwrap_err();
    assert!(
        format_error(&e).2.starts_with("room 1: floor 3 of 1"),
        "{e}"
    );

    // NaN coordinates: the graph says which record, the writer refuses it (JSON would hold a
    // `null` no reader takes), and a file holding one fails with its line.
    let mut g = tiny_graph();
    g.objects[0].obb.center[2] = f64::NAN;
    assert_eq!(g.validate().unwrap_err(), "object 1: box is not finite");
    let path = scratch("nan.json");
    let e = g.write_json(&path).unwrap_err();
    let (p, record, message) = format_error(&e);
    assert_eq!((p, record), (path.as_path(), "graph"));
    assert_eq!(message, "object 1: box is not finite");
    let mut g = tiny_graph();
    g.rooms[0].polygon[2][0] = f64::NAN;
    let e = g.write_json(&path).unwrap_err();
    assert!(format_error(&e).2.starts_with("room 0: an outline"), "{e}");
    let mut g = tiny_graph();
    g.floors[0].z_max = f64::INFINITY;
    assert!(format_error(&g.write_json(&path).unwrap_err())
        .2
        .starts_with("floor 0:"));
    for bad in ["NaN", "null", "1e999"] {
        let text =
            tiny_graph()
                .to_json()
                .replacen("\"z_min\": 0.0", &format!("\"z_min\": {bad}"), 1);
        let e = Ssg::from_json_str(&text, Path::new("nan.json")).unwrap_err();
        assert!(matches!(e, SceneError::Json { .. }), "{bad}: {e}");
        assert!(
            e.to_string().starts_with("nan.json: not valid JSON") && e.to_string().contains("line"),
            "{bad}: {e}"
        );
    }
    // Not there, not JSON.
    let e = Ssg::read_json(&scratch("missing.json")).unwrap_err();
    assert!(matches!(e, SceneError::Io { .. }), "{e}");
    let e = Ssg::from_json_str("{\"schema\":", Path::new("cut.json")).unwrap_err();
    assert!(matches!(e, SceneError::Json { .. }), "{e}");
}

/// The queries of a ground-truth graph, against the ground truth and against brute force.
#[test]
fn queries_on_a_ground_truth_graph() {
    for (seed, floors) in [(1u64, 1usize), (4, 3)] {
        let scene = house(seed, floors, 1.0);
        let gt = &scene.ground_truth;
        let ssg = Ssg::from_ground_truth(gt);
        ssg.validate().unwrap();
        let index_of = |id: usize| gt.rooms.iter().position(|r| r.id == id);
        // Where the graph's floor rule and the ground truth's (`z_min ≤ z < z_max`) pick the
        // same storey, `locate` agrees with `GroundTruth::room_at`; they differ only in the
        // top 0.3 m of a storey (a camera high on the stairs).
        let same_floor = |z: f64| gt.floor_at(z) == Some(floor_by_rule(&gt.floors, z));
        let mut own_room = 0;
        for o in &gt.objects {
            let at = ssg.locate(o.obb.center).unwrap();
            assert_eq!(at.floor, floor_by_rule(&gt.floors, o.obb.center[2]));
            assert!(same_floor(o.obb.center[2]), "object {}", o.id);
            let expected = gt.room_at(o.obb.center).and_then(index_of);
            assert_eq!(at.room, expected, "house {seed}: object {}", o.id);
            if let Some(r) = at.room {
                assert_eq!(ssg.rooms[r].floor, at.floor);
            }
            own_room += usize::from(at.room == index_of(o.room));
        }
        // Measured: every object's centre lies in the room it is annotated in.
        assert_eq!(own_room, gt.objects.len(), "house {seed}");
        // Every viewpoint: the camera where `room_at` puts it, the feet (the scene's
        // `viewpoint_rooms` are by the feet: a camera 1.5 m above a stair may already be on
        // the next storey) in the room the scene says.
        let vps = viewpoints(&scene);
        let mut checked = 0;
        for (i, v) in vps.iter().enumerate() {
            let at = ssg.locate(*v).unwrap();
            assert_eq!(at.floor, floor_by_rule(&gt.floors, v[2]), "viewpoint {i}");
            if same_floor(v[2]) {
                let expected = gt.room_at(*v).and_then(index_of);
                assert_eq!(at.room, expected, "house {seed}: viewpoint {i}");
            }
            let feet = [v[0], v[1], v[2] - HouseConfig::default().camera_height];
            if same_floor(feet[2]) {
                checked += 1;
                let room = ssg.locate(feet).unwrap().room;
                assert_eq!(
                    room,
                    index_of(scene.viewpoint_rooms[i]),
                    "house {seed}: viewpoint {i}"
                );
            }
            // rooms_within(p, 0) holds the room it stands in, at distance 0, first.
            let near = ssg.rooms_within(*v, 0.0);
            let room = at.room.unwrap();
            assert!(near.contains(&(room, 0.0)), "viewpoint {i}: {near:?}");
            assert!(near.iter().all(|&(_, d)| d == 0.0));
        }
        // Measured: every viewpoint's feet are outside the 0.3 m band (29 of 29, 74 of 74).
        eprintln!(
            "house {seed}: {checked} of {} viewpoints' feet checked",
            vps.len()
        );
        assert!(checked * 10 >= vps.len() * 9, "{checked} of {}", vps.len());
        // objects_within: sorted, within the radius, equal to brute force; rooms_within
        // likewise, on the point's floor.
        let probes: Vec<[f64; 3]> = vps
            .iter()
            .copied()
            .chain([[-50.0, -50.0, 1.0], [1e6, 0.0, 1e6]])
            .collect();
        for p in &probes {
            for radius in [0.0, 0.5, 1.5, 3.0, 8.0, 1e9] {
                let got = ssg.objects_within(*p, radius);
                let mut brute: Vec<(usize, f64)> = ssg
                    .objects
                    .iter()
                    .enumerate()
                    .map(|(i, o)| {
                        let c = o.obb.center;
                        let d =
                            ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2))
                                .sqrt();
                        (i, d)
                    })
                    .filter(|&(_, d)| d <= radius)
                    .collect();
                brute.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
                assert!(got.windows(2).all(|w| w[0].1 <= w[1].1));
                assert!(got.iter().all(|&(_, d)| d <= radius));
                assert_eq!(got.len(), brute.len(), "{p:?} {radius}");
                for (g, b) in got.iter().zip(&brute) {
                    assert_eq!(g.0, b.0);
                    assert!((g.1 - b.1).abs() < 1e-9);
                }
                let rooms = ssg.rooms_within(*p, radius);
                let floor = ssg.floor_at(p[2]).unwrap();
                let mut brute: Vec<(usize, f64)> = ssg
                    .rooms
                    .iter()
                    .filter(|r| r.floor == floor)
                    .map(|r| (r.id, r.distance_xy([p[0], p[1]])))
                    .filter(|&(_, d)| d <= radius)
                    .collect();
                brute.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
                assert_eq!(rooms, brute, "{p:?} {radius}");
            }
        }
        assert_eq!(ssg.objects_within(vps[0], 1e9).len(), ssg.objects.len());
        // Containment lists equal the filters over the children.
        for r in 0..ssg.rooms.len() {
            let filter: Vec<usize> = (0..ssg.objects.len())
                .filter(|&i| ssg.objects[i].room == Some(r))
                .collect();
            assert_eq!(ssg.objects_in(r), filter.as_slice(), "room {r}");
            assert!(ssg.connections_of(r).all(|c| c.rooms.contains(&r)));
            assert!(ssg.connections_of(r).count() > 0, "room {r} is reachable");
        }
        let mut all = 0;
        for f in 0..ssg.floors.len() {
            let filter: Vec<usize> = (0..ssg.rooms.len())
                .filter(|&r| ssg.rooms[r].floor == f)
                .collect();
            assert_eq!(ssg.rooms_on(f), filter.as_slice());
            assert!(!filter.is_empty());
            all += filter.len();
        }
        assert_eq!(all, ssg.rooms.len());
        assert!(ssg.objects_in(ssg.rooms.len()).is_empty());
        assert!(ssg.rooms_on(ssg.floors.len()).is_empty());
        // Outside the building: the floor of the height, no room.
        let out = ssg.locate([-50.0, -50.0, 1.0]).unwrap();
        assert_eq!((out.floor, out.room), (0, None));
        assert_eq!(ssg.floor_at(1e6), Some(ssg.floors.len() - 1));
        assert_eq!(ssg.floor_at(-1e6), Some(0));
    }
    // A graph without floors answers nothing, and does not panic.
    let empty = Ssg::new("empty", Vec::new(), Vec::new(), Vec::new(), Vec::new());
    assert_eq!(empty.locate([0.0; 3]), None);
    assert_eq!(empty.floor_at(0.0), None);
    assert!(empty.rooms_within([0.0; 3], 10.0).is_empty());
    assert!(empty.objects_within([0.0; 3], 10.0).is_empty());
    assert!(empty.rooms_on(0).is_empty() && empty.objects_in(0).is_empty());
}

// ---- Bad and degenerate clouds: an error or a documented result, never a panic. ----

fn config_error(r: spatialnav_scenes::Result<Ssg>) -> String {
    match r {
        Err(SceneError::Config(m)) => m,
        Err(e) => panic!("expected a configuration error, got {e}"),
        Ok(s) => panic!("expected an error, got {} rooms", s.rooms.len()),
    }
}

/// A `w × d` m plane at height `z`, a point every 5 cm.
fn plane(cloud: &mut PointCloud, w: f32, d: f32, z: f32, label: Category) {
    let (nx, ny) = ((w / 0.05) as usize, (d / 0.05) as usize);
    for i in 0..=nx {
        for j in 0..=ny {
            cloud.push([i as f32 * 0.05, j as f32 * 0.05, z], [128; 3], label, 0);
        }
    }
}

#[test]
fn malformed_clouds_are_errors() {
    let b = SsgBuilder::default();
    let m = config_error(b.build("empty", &PointCloud::new(), &[]));
    assert!(m.contains("no points"), "{m}");

    let mut c = PointCloud::new();
    plane(&mut c, 6.0, 4.0, 0.0, Category::FLOOR);
    c.positions[123][1] = f32::NAN;
    let m = config_error(b.build("nan", &c, &[]));
    assert!(m.contains("point 123 "), "{m}");
    c.positions[123][1] = 1.0;
    c.positions[7][2] = f32::NEG_INFINITY;
    let m = config_error(b.build("inf", &c, &[]));
    assert!(m.contains("point 7 "), "{m}");
    c.positions[7][2] = 0.0;

    let mut short = c.clone();
    short.labels.truncate(c.len() - 3);
    let m = config_error(b.build("short", &short, &[]));
    assert!(m.contains("labels"), "{m}");

    // A cloud spanning more than the voxel keys hold (2^21 voxels of 5 cm ≈ 105 km).
    let mut wide = c.clone();
    wide.push([1e7, 0.0, 0.0], [0; 3], Category::WALL, 0);
    let m = config_error(b.build("wide", &wide, &[]));
    assert!(m.contains("spans"), "{m}");

    // A stage configured into a raster of billions of cells: an error, not an allocation.
    let fine = SsgBuilder {
        rooms: Box::new(WatershedRooms {
            cell: 1e-4,
            ..WatershedRooms::default()
        }),
        ..SsgBuilder::default()
    };
    let m = config_error(fine.build("fine", &c, &[]));
    assert!(m.starts_with("rooms: floor 0 spans"), "{m}");
    let zero = SsgBuilder {
        voxel: 0.0,
        ..SsgBuilder::default()
    };
    assert!(config_error(zero.build("zero", &c, &[])).contains("voxel size"));
}

/// One flat floor plane, nothing else: the documented degenerate graph is one storey from the
/// plane up (no ceiling seen) and the plane's footprint as its one room (the walls that would
/// split it are missing), no object.
#[test]
fn a_floor_plane_alone_is_one_floor_and_its_footprint() {
    let mut c = PointCloud::new();
    plane(&mut c, 6.0, 4.0, 0.0, Category::FLOOR);
    let ssg = SsgBuilder::default().build("plane", &c, &[]).unwrap();
    ssg.validate().unwrap();
    assert_eq!(ssg.floors.len(), 1, "{:?}", ssg.floors);
    assert!(ssg.floors[0].z_min.abs() < 0.05);
    assert!(ssg.rooms.len() <= 1);
    // Measured: one room of 24.3 m² (the 6 × 4 m plane, its outline on the 5 cm raster).
    if let Some(r) = ssg.rooms.first() {
        eprintln!("floor plane: one room of {:.2} m²", r.area);
        assert!((r.area - 24.0).abs() < 2.0, "{}", r.area);
        assert!(r.contains_xy([3.0, 2.0]));
    }
    assert!(ssg.objects.is_empty() && ssg.connections.is_empty());
    // A slightly bumpy plane (±2 cm) is the same.
    let mut bumpy = c.clone();
    for (k, p) in bumpy.positions.iter_mut().enumerate() {
        p[2] += ((k * 7919) % 101) as f32 * 0.0004 - 0.02;
    }
    let again = SsgBuilder::default().build("bumpy", &bumpy, &[]).unwrap();
    assert_eq!(again.floors.len(), 1);
    assert_eq!(again.rooms.len(), ssg.rooms.len());
}

/// A floor and a ceiling, no walls: one floor with its ceiling height, one room or none.
#[test]
fn floor_and_ceiling_without_walls() {
    let mut c = PointCloud::new();
    plane(&mut c, 6.0, 4.0, 0.0, Category::FLOOR);
    plane(&mut c, 6.0, 4.0, 2.7, Category::CEILING);
    let camera = [3.0, 2.0, 1.5];
    let ssg = SsgBuilder::default().build("open", &c, &[camera]).unwrap();
    ssg.validate().unwrap();
    assert_eq!(ssg.floors.len(), 1, "{:?}", ssg.floors);
    let f = &ssg.floors[0];
    assert!(
        f.z_min.abs() < 0.05 && (f.ceiling - 2.7).abs() < 0.05,
        "{f:?}"
    );
    assert!(ssg.rooms.len() <= 1);
    assert!(ssg.objects.is_empty());
    let at = ssg.locate(camera).unwrap();
    assert_eq!(at.floor, 0);
    // Measured: one room, the footprint; the camera stands in it.
    if !ssg.rooms.is_empty() {
        assert_eq!(at.room, Some(0));
    }
}

/// A thousand points at one spot, and a single point: one floor, no room, no object.
#[test]
fn points_at_one_location() {
    for n in [1000, 1] {
        let mut c = PointCloud::new();
        for _ in 0..n {
            c.push([1.0, 2.0, 3.0], [0; 3], Category::WALL, 0);
        }
        let ssg = SsgBuilder::default().build("spot", &c, &[]).unwrap();
        ssg.validate().unwrap();
        assert_eq!(ssg.floors.len(), 1);
        assert!((ssg.floors[0].z_min - 3.0).abs() < 0.05);
        assert!(ssg.rooms.is_empty() && ssg.objects.is_empty());
        // Even labelled as an object: too few voxels for one.
        c.labels.fill(Category::from_name("chair").unwrap());
        let ssg = SsgBuilder::default().build("spot", &c, &[]).unwrap();
        assert!(ssg.objects.is_empty());
    }
}

/// A single-floor house and its cloud with every label `unlabeled` or `void`: the same floors
/// and rooms (they come from geometry), no object.
#[test]
fn unlabelled_points_give_no_objects() {
    let scene = house(3, 1, 0.0);
    let cloud = cloud_of(&scene, 100_000, 3);
    let labelled = build(&scene, &cloud);
    assert_eq!(labelled.floors.len(), 1);
    assert!(!labelled.objects.is_empty());
    let mut blank = cloud.clone();
    for (k, l) in blank.labels.iter_mut().enumerate() {
        *l = if k % 3 == 0 {
            Category::VOID
        } else {
            Category::UNLABELED
        };
    }
    let ssg = build(&scene, &blank);
    ssg.validate().unwrap();
    eprintln!(
        "unlabelled: {} rooms ({} labelled, {} true), {} objects ({} labelled)",
        ssg.rooms.len(),
        labelled.rooms.len(),
        scene.ground_truth.rooms.len(),
        ssg.objects.len(),
        labelled.objects.len()
    );
    assert!(ssg.objects.is_empty(), "{} objects", ssg.objects.len());
    assert_eq!(ssg.floors, labelled.floors);
    // Measured: 4 rooms either way (the house has 4).
    assert_eq!(ssg.rooms.len(), labelled.rooms.len());
    assert_eq!(ssg.rooms.len(), scene.ground_truth.rooms.len());
}

fn shifted(cloud: &PointCloud, by: [f64; 3]) -> PointCloud {
    let mut c = cloud.clone();
    for p in &mut c.positions {
        for d in 0..3 {
            p[d] = (p[d] as f64 + by[d]) as f32;
        }
    }
    c
}

/// A house 1 km from the origin (and 1 km up) is the same house: measured 2 floors, 6 rooms,
/// 18 objects, 4 connections in both places.
#[test]
fn a_house_far_from_the_origin_is_built_the_same() {
    let scene = house(3, 2, 0.0);
    let cloud = cloud_of(&scene, 100_000, 3);
    let vps = viewpoints(&scene);
    let here = SsgBuilder::default().build("here", &cloud, &vps).unwrap();
    let by = [1000.0, -1000.0, 1000.0];
    let far_vps: Vec<[f64; 3]> = vps
        .iter()
        .map(|v| [v[0] + by[0], v[1] + by[1], v[2] + by[2]])
        .collect();
    let there = SsgBuilder::default()
        .build("there", &shifted(&cloud, by), &far_vps)
        .unwrap();
    there.validate().unwrap();
    assert_eq!(there.floors.len(), here.floors.len());
    for (a, b) in here.floors.iter().zip(&there.floors) {
        assert!((b.z_min - by[2] - a.z_min).abs() < 0.01, "{a:?} {b:?}");
    }
    eprintln!(
        "far from the origin: {} floors, {} rooms, {} objects, {} connections (at the origin {}, {}, {}, {})",
        there.floors.len(),
        there.rooms.len(),
        there.objects.len(),
        there.connections.len(),
        here.floors.len(),
        here.rooms.len(),
        here.objects.len(),
        here.connections.len()
    );
    assert_eq!(there.rooms.len(), here.rooms.len());
    assert_eq!(there.objects.len(), here.objects.len());
    assert_eq!(there.connections.len(), here.connections.len());
    for (a, b) in here.rooms.iter().zip(&there.rooms) {
        assert_eq!(a.room_type, b.room_type);
        assert!(
            (a.area - b.area).abs() < 0.05 * a.area,
            "{} {}",
            a.area,
            b.area
        );
        assert!((b.centroid[0] - by[0] - a.centroid[0]).abs() < 0.1);
    }
    for (v, w) in vps.iter().zip(&far_vps) {
        let (a, b) = (here.locate(*v).unwrap(), there.locate(*w).unwrap());
        assert_eq!(a, b);
    }
}

/// Coordinates of 1e7 m (where an f32 holds whole metres only): an error or some graph,
/// never a panic. Measured: a graph either way (no rooms when shifted along x-y, one storey
/// with no ceiling when shifted up).
#[test]
fn huge_coordinates_do_not_panic() {
    let scene = house(3, 1, 0.0);
    let cloud = cloud_of(&scene, 60_000, 3);
    for by in [[1e7, 1e7, 0.0], [0.0, 0.0, 1e7], [-1e7, 0.0, 1e7]] {
        let vps: Vec<[f64; 3]> = viewpoints(&scene)
            .iter()
            .map(|v| [v[0] + by[0], v[1] + by[1], v[2] + by[2]])
            .collect();
        let r = SsgBuilder::default().build("huge", &shifted(&cloud, by), &vps);
        match &r {
            Ok(s) => eprintln!(
                "shifted by {by:?}: {} floors {:?}, {} rooms, {} objects",
                s.floors.len(),
                s.floors.iter().map(|f| f.ceiling).collect::<Vec<_>>(),
                s.rooms.len(),
                s.objects.len()
            ),
            Err(e) => eprintln!("shifted by {by:?}: {e}"),
        }
        match r {
            Ok(ssg) => {
                ssg.validate().unwrap();
                assert!(!ssg.floors.is_empty());
            }
            Err(e) => assert!(matches!(e, SceneError::Config(_)), "{e}"),
        }
    }
    // Viewpoints that are not finite are only left out of the rooms' evidence.
    let ssg = SsgBuilder::default()
        .build(
            "vp",
            &cloud,
            &[[f64::NAN, 0.0, 1.5], [f64::INFINITY, -1e300, 1e300]],
        )
        .unwrap();
    ssg.validate().unwrap();
}

/// A stray point kilometres away (a misregistered depth reading) changes nothing. Before the
/// fixes in `rooms.rs` and `floors.rs` (extents from `voxels::robust_range`), one point 3 km
/// away in x-y sized the room raster at 20 000 × 20 000 cells and the build aborted on a
/// 3.2 GB allocation; one point 3 km up stretched the height histogram until the floor was
/// taken at the ceiling (one storey at 2.70 m with a 2997 m ceiling, 1 room instead of 4).
#[test]
fn stray_points_far_away_change_nothing() {
    let scene = house(3, 1, 0.0);
    let cloud = cloud_of(&scene, 100_000, 3);
    let vps = viewpoints(&scene);
    let clean = SsgBuilder::default().build("h", &cloud, &vps).unwrap();
    assert_eq!(clean.rooms.len(), 4);
    for stray in [
        [3000.0, 3000.0, 1.0],
        [-2500.0, 10.0, 1.2],
        [1.0, 1.0, 3000.0],
        [1.0, 1.0, -800.0],
    ] {
        let mut c = cloud.clone();
        c.push(stray, [0; 3], Category::WALL, 0);
        let ssg = SsgBuilder::default().build("h", &c, &vps).unwrap();
        assert!(
            ssg.to_json() == clean.to_json(),
            "stray point at {stray:?}: {} rooms, {} objects, floors {:?}",
            ssg.rooms.len(),
            ssg.objects.len(),
            ssg.floors
        );
    }
    // Two copies of the house 2 km apart: both are built.
    let mut two = cloud.clone();
    two.append(&shifted(&cloud, [2000.0, 0.0, 0.0]));
    let ssg = SsgBuilder::default().build("two", &two, &vps).unwrap();
    ssg.validate().unwrap();
    assert_eq!(ssg.floors.len(), 1);
    assert_eq!(ssg.rooms.len(), 2 * clean.rooms.len());
}

// ---- Custom stages through the trait seams. ----

/// Says every room is a kitchen, half sure, and counts what it was shown.
struct AlwaysKitchen;

impl RoomClassifier for AlwaysKitchen {
    fn classify(&self, room: &RoomEvidence) -> spatialnav_scenes::Result<(RoomType, f64)> {
        assert!(room.area > 0.0 && room.polygon.len() >= 3);
        assert!(room.points.iter().all(|&i| i < room.cloud.len()));
        Ok((RoomType::Kitchen, 0.5))
    }
}

struct NoObjects;

impl ObjectDetector for NoObjects {
    fn detect(&self, _: &VoxelCloud) -> spatialnav_scenes::Result<Vec<SsgObject>> {
        Ok(Vec::new())
    }
}

struct NoFloors;

impl FloorSegmenter for NoFloors {
    fn floors(&self, _: &VoxelCloud) -> spatialnav_scenes::Result<Vec<Floor>> {
        Ok(Vec::new())
    }
}

struct Refuses;

impl RoomClassifier for Refuses {
    fn classify(&self, _: &RoomEvidence) -> spatialnav_scenes::Result<(RoomType, f64)> {
        Err(SceneError::Config("classifier: endpoint down".into()))
    }
}

#[test]
fn custom_stages_plug_into_the_builder() {
    let scene = house(1, 1, 1.0);
    let cloud = cloud_of(&scene, 100_000, 1);
    let vps = viewpoints(&scene);
    let default = SsgBuilder::default().build("h", &cloud, &vps).unwrap();
    assert!(default
        .rooms
        .iter()
        .any(|r| r.room_type != RoomType::Kitchen));

    // A classifier: only the types change.
    let kitchens = SsgBuilder {
        classifier: Box::new(AlwaysKitchen),
        ..SsgBuilder::default()
    }
    .build("h", &cloud, &vps)
    .unwrap();
    assert!(!kitchens.rooms.is_empty());
    assert!(kitchens
        .rooms
        .iter()
        .all(|r| r.room_type == RoomType::Kitchen && r.type_confidence == 0.5));
    let polygons =
        |s: &Ssg| -> Vec<Vec<[f64; 2]>> { s.rooms.iter().map(|r| r.polygon.clone()).collect() };
    assert_eq!(polygons(&kitchens), polygons(&default));
    assert_eq!(kitchens.objects, default.objects);
    assert_eq!(kitchens.connections, default.connections);

    // An object detector that finds nothing: no objects, so nothing to split the open-plan
    // space by; the floors are the same.
    let bare = SsgBuilder {
        objects: Box::new(NoObjects),
        ..SsgBuilder::default()
    }
    .build("h", &cloud, &vps)
    .unwrap();
    assert!(bare.objects.is_empty());
    assert_eq!(bare.floors, default.floors);
    assert!(
        bare.rooms.len() < default.rooms.len(),
        "{} vs {}",
        bare.rooms.len(),
        default.rooms.len()
    );

    // No functional split: the open-plan space stays one room (measured: 5 rooms against 6; 5 without objects too).
    let unsplit = SsgBuilder {
        splitter: Box::new(NoSplit),
        ..SsgBuilder::default()
    }
    .build("h", &cloud, &vps)
    .unwrap();
    eprintln!(
        "custom stages: {} rooms by default, {} without objects, {} unsplit",
        default.rooms.len(),
        bare.rooms.len(),
        unsplit.rooms.len()
    );
    assert!(unsplit.rooms.len() < default.rooms.len());
    assert_eq!(unsplit.objects.len(), default.objects.len());

    // A stage's error comes through; a floor stage that finds nothing is an error.
    let e = SsgBuilder {
        classifier: Box::new(Refuses),
        ..SsgBuilder::default()
    }
    .build("h", &cloud, &vps)
    .unwrap_err();
    assert!(e.to_string().contains("endpoint down"), "{e}");
    let m = config_error(
        SsgBuilder {
            floors: Box::new(NoFloors),
            ..SsgBuilder::default()
        }
        .build("h", &cloud, &vps),
    );
    assert!(m.contains("no floor"), "{m}");
}
