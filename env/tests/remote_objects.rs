//! Remote object localization on procedural houses and on a hand-built scene graph.

use std::collections::BTreeMap;

use spatialnav_env::observe::object_names::{category_label, plural_name, ObjectNamer};
use spatialnav_env::observe::remote_objects::{
    format_line, remote_objects, remote_objects_text, CandidateObjects, RemoteObjectsConfig,
};
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::ssg::{Ssg, SsgObject, SsgRoom};
use spatialnav_scenes::{Category, Floor, Obb, RoomType, Scene};

const SEEDS: [u64; 6] = [1, 2, 3, 4, 5, 6];

fn house(seed: u64) -> Scene {
    generate(seed, &HouseConfig::default()).expect("the default house config is valid")
}

fn candidates_of(scene: &Scene) -> Vec<(usize, [f64; 3])> {
    scene
        .graph
        .viewpoints()
        .iter()
        .enumerate()
        .map(|(i, v)| (i, v.position))
        .collect()
}

fn cat(name: &str) -> Category {
    Category::from_name(name).unwrap()
}

fn unlimited() -> RemoteObjectsConfig {
    RemoteObjectsConfig {
        max_per_category: usize::MAX,
        ..RemoteObjectsConfig::default()
    }
}

/// The expected groups of a viewpoint, computed straight from the ground truth: the
/// non-structural objects of its room, per category, with duplicates (closer than 0.4 m to
/// a nearer same-category object already kept) removed; distances horizontal and ascending.
fn expected_groups(scene: &Scene, room_id: usize, p: [f64; 3]) -> BTreeMap<Category, Vec<f64>> {
    let mut per_category: BTreeMap<Category, Vec<([f64; 3], f64)>> = BTreeMap::new();
    for o in &scene.ground_truth.objects {
        if o.room != room_id || o.category.is_structural() {
            continue;
        }
        let c = o.obb.center;
        let d = ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2)).sqrt();
        per_category.entry(o.category).or_default().push((c, d));
    }
    per_category
        .into_iter()
        .map(|(category, mut objects)| {
            objects.sort_by(|a, b| a.1.partial_cmp(&b.1).unwrap());
            let mut kept: Vec<([f64; 3], f64)> = Vec::new();
            for (c, d) in objects {
                let close = kept.iter().any(|(k, _)| {
                    let dd = (k[0] - c[0]).powi(2) + (k[1] - c[1]).powi(2) + (k[2] - c[2]).powi(2);
                    dd.sqrt() < 0.4
                });
                if !close {
                    kept.push((c, d));
                }
            }
            (category, kept.into_iter().map(|(_, d)| d).collect())
        })
        .collect()
}

#[test]
fn house_viewpoints_list_exactly_their_rooms_objects() {
    let structural_labels: Vec<String> = (0..42u8)
        .filter_map(Category::from_index)
        .filter(|c| c.is_structural())
        .flat_map(|c| [category_label(c, 1), category_label(c, 2)])
        .collect();
    let mut checked = 0;
    let mut non_empty = 0;
    let mut on_flights = 0;
    for seed in SEEDS {
        let scene = house(seed);
        let ssg = Ssg::from_ground_truth(&scene.ground_truth);
        let candidates = candidates_of(&scene);
        let out = remote_objects(&ssg, &ObjectNamer::categories(), &candidates, &unlimited());
        assert_eq!(out.len(), candidates.len());
        for (c, &(i, p)) in out.iter().zip(&candidates) {
            assert_eq!(c.candidate, i);
            // The room the house put the viewpoint in. A tread viewpoint high on a flight is
            // filed under the lower stairs room, while the graph locates points by height and
            // puts it in the upper floor's stairs room, right above; only those may differ.
            let vp_room = scene.viewpoint_rooms[i];
            let vp_index = scene
                .ground_truth
                .rooms
                .iter()
                .position(|r| r.id == vp_room)
                .unwrap();
            let (room_index, room_type) = c.room.expect("every house viewpoint is in a room");
            if room_index != vp_index {
                assert_eq!(room_type, RoomType::Stairs, "seed {seed}, viewpoint {i}");
                assert_eq!(
                    scene.ground_truth.rooms[vp_index].room_type,
                    RoomType::Stairs,
                    "seed {seed}, viewpoint {i}"
                );
                on_flights += 1;
            }
            let room_id = scene.ground_truth.rooms[room_index].id;
            assert_eq!(
                room_type, scene.ground_truth.rooms[room_index].room_type,
                "seed {seed}, viewpoint {i}"
            );

            let expected = expected_groups(&scene, room_id, p);
            // (display name, count) sets agree.
            let mut got_set: Vec<(String, usize)> =
                c.groups.iter().map(|(n, d)| (n.clone(), d.len())).collect();
            let mut want_set: Vec<(String, usize)> = expected
                .iter()
                .map(|(k, d)| (category_label(*k, d.len()), d.len()))
                .collect();
            got_set.sort();
            want_set.sort();
            assert_eq!(got_set, want_set, "seed {seed}, viewpoint {i}");

            // Distances are correct and sorted, groups ordered by their nearest distance.
            for (name, distances) in &c.groups {
                assert!(!structural_labels.contains(name), "structural {name}");
                assert!(distances.windows(2).all(|w| w[0] <= w[1]));
                let (_, want) = expected
                    .iter()
                    .find(|(k, d)| category_label(**k, d.len()) == *name)
                    .unwrap();
                assert_eq!(distances.len(), want.len());
                for (a, b) in distances.iter().zip(want) {
                    assert!((a - b).abs() < 1e-9, "{name}: {a} vs {b}");
                }
            }
            assert!(c.groups.windows(2).all(|w| w[0].1[0] <= w[1].1[0]));
            checked += 1;
            non_empty += usize::from(!c.groups.is_empty());
        }

        // With the default config, at most 3 distances per category, nearest kept.
        let capped = remote_objects(
            &ssg,
            &ObjectNamer::categories(),
            &candidates,
            &RemoteObjectsConfig::default(),
        );
        for (a, b) in capped.iter().zip(&out) {
            assert_eq!(a.groups.len(), b.groups.len());
            for ((na, da), (nb, db)) in a.groups.iter().zip(&b.groups) {
                assert_eq!(na, nb);
                assert_eq!(da.as_slice(), &db[..db.len().min(3)]);
            }
        }
    }
    assert!(checked > 50, "only {checked} viewpoints checked");
    assert!(
        non_empty * 2 > checked,
        "most viewpoints should see objects"
    );
    assert!(
        on_flights * 10 < checked,
        "{on_flights} of {checked} located elsewhere"
    );
    println!("{checked} viewpoints, {non_empty} with objects, {on_flights} high on a flight");
}

#[test]
fn house_text_is_deterministic_and_one_line_per_candidate() {
    for seed in SEEDS {
        let scene = house(seed);
        let ssg = Ssg::from_ground_truth(&scene.ground_truth);
        let candidates = candidates_of(&scene);
        let config = RemoteObjectsConfig::default();
        let a = remote_objects_text(&ssg, &ObjectNamer::categories(), &candidates, &config);
        let again = house(seed);
        let ssg2 = Ssg::from_ground_truth(&again.ground_truth);
        let b = remote_objects_text(
            &ssg2,
            &ObjectNamer::categories(),
            &candidates_of(&again),
            &config,
        );
        assert_eq!(a, b);
        assert_eq!(a.lines().count(), candidates.len());
        for (line, (i, _)) in a.lines().zip(&candidates) {
            assert!(line.starts_with(&format!("{i}: ")), "{line}");
            assert!(line.contains(" — "), "{line}");
        }
        if seed == 1 {
            // Printed for the record (`cargo test -- --nocapture`).
            let mut lines: Vec<&str> = a.lines().collect();
            lines.sort_by_key(|l| std::cmp::Reverse(l.matches(" m").count()));
            println!("{}", lines[..3.min(lines.len())].join("\n"));
        }
    }
}

fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

fn object(id: u32, category: &str, room: Option<usize>, center: [f64; 3]) -> SsgObject {
    SsgObject {
        id,
        category: cat(category),
        confidence: 1.0,
        room,
        obb: Obb::upright(center, 0.0, [0.2, 0.2, 0.2]),
        name: None,
        seen_from: Vec::new(),
    }
}

/// A bedroom (0..4 × 0..4) and a hallway (4..6 × 0..4) with nothing in it, on one floor; the
/// area beyond x = 6 belongs to no room.
fn hand_built() -> Ssg {
    let floors = vec![Floor {
        index: 0,
        z_min: 0.0,
        z_max: 3.0,
        ceiling: 2.7,
    }];
    let rooms = vec![
        SsgRoom::new(0, 0, RoomType::Bedroom, 1.0, square(0.0, 0.0, 4.0, 4.0)),
        SsgRoom::new(1, 0, RoomType::Hallway, 1.0, square(4.0, 0.0, 6.0, 4.0)),
    ];
    let mut objects = vec![
        object(1, "bed", Some(0), [1.0, 1.2, 0.3]),
        // Two chairs 0.3 m apart: one chair.
        object(2, "chair", Some(0), [2.0, 0.0, 0.5]),
        object(3, "chair", Some(0), [2.3, 0.0, 0.5]),
        object(4, "chest_of_drawers", Some(0), [0.0, 3.0, 0.5]),
        object(5, "chest_of_drawers", Some(0), [0.0, 3.5, 0.5]),
        object(6, "tv_monitor", Some(0), [3.0, 3.0, 1.2]),
        object(7, "shelving", Some(0), [3.5, 0.5, 1.0]),
        object(8, "shelving", Some(0), [3.5, 1.5, 1.0]),
        object(9, "window", Some(0), [0.0, 2.0, 1.5]),
        object(10, "door", Some(0), [4.0, 2.0, 1.0]),
        object(11, "plant", Some(0), [0.5, 0.5, 0.3]),
        // Outside every room, near (8, 2).
        object(20, "chair", None, [8.0, 4.0, 0.5]),
        object(21, "plant", None, [8.0, 5.5, 0.5]),
        object(22, "stairs", None, [8.5, 2.0, 0.5]),
    ];
    // A dim detection, left out once min_confidence is raised.
    let mut dim = object(12, "lighting", Some(0), [1.0, 0.0, 2.5]);
    dim.confidence = 0.2;
    objects.push(dim);
    Ssg::new("hand", floors, rooms, objects, Vec::new())
}

#[test]
fn hand_built_graph_merges_groups_and_formats() {
    let ssg = hand_built();
    let config = RemoteObjectsConfig::default();
    let out = remote_objects(
        &ssg,
        &ObjectNamer::categories(),
        &[(3, [1.0, 0.0, 1.5])],
        &config,
    );
    assert_eq!(out.len(), 1);
    let c = &out[0];
    assert_eq!(c.candidate, 3);
    assert_eq!(c.room, Some((0, RoomType::Bedroom)));
    let names: Vec<&str> = c.groups.iter().map(|(n, _)| n.as_str()).collect();
    // Nearest first: lighting 0.0, plant 0.71, chair 1.0 (the 1.3 m one merged away),
    // bed 1.2, shelving 2.55/2.92, tv monitor 3.61, chests of drawers 3.16/3.64.
    assert_eq!(
        names,
        [
            "lighting",
            "plant",
            "chair",
            "bed",
            "shelving",
            "chests of drawers",
            "tv monitor"
        ]
    );
    let chair = &c.groups[2].1;
    assert_eq!(chair.len(), 1, "two chairs 0.3 m apart are one");
    assert!((chair[0] - 1.0).abs() < 1e-12, "the nearer chair is kept");
    assert_eq!(
        format_line(c),
        "3: bedroom — lighting (0.0 m), plant (0.7 m), chair (1.0 m), bed (1.2 m), \
         shelving (2.5 m, 2.9 m), chests of drawers (3.2 m, 3.6 m), tv monitor (3.6 m)"
    );

    // Raising min_confidence drops the dim lamp; max_per_category caps each group.
    let strict = RemoteObjectsConfig {
        min_confidence: 0.5,
        max_per_category: 1,
        ..config
    };
    let line = format_line(
        &remote_objects(
            &ssg,
            &ObjectNamer::categories(),
            &[(3, [1.0, 0.0, 1.5])],
            &strict,
        )[0],
    );
    assert_eq!(
        line,
        "3: bedroom — plant (0.7 m), chair (1.0 m), bed (1.2 m), shelving (2.5 m), \
         chests of drawers (3.2 m), tv monitor (3.6 m)"
    );

    // A larger merge distance merges the two chests of drawers too (0.5 m apart).
    let wide = RemoteObjectsConfig {
        merge_distance: 0.6,
        ..config
    };
    let groups = &remote_objects(
        &ssg,
        &ObjectNamer::categories(),
        &[(3, [1.0, 0.0, 1.5])],
        &wide,
    )[0]
    .groups;
    assert!(groups
        .iter()
        .any(|(n, d)| n == "chest of drawers" && d.len() == 1));
}

#[test]
fn hand_built_graph_no_room_and_empty_room() {
    let ssg = hand_built();
    let config = RemoteObjectsConfig::default();
    let out = remote_objects(
        &ssg,
        &ObjectNamer::categories(),
        &[
            (0, [8.0, 2.0, 1.5]),
            (1, [5.0, 2.0, 1.5]),
            (2, [20.0, 20.0, 1.5]),
        ],
        &config,
    );
    // In no room: the chair 2 m away is listed, the plant 3.5 m away and the stairs are not.
    assert_eq!(out[0].room, None);
    assert_eq!(format_line(&out[0]), "0: no room — chair (2.0 m)");
    // The hallway holds nothing (the door belongs to the bedroom and is structural anyway).
    assert_eq!(out[1].room, Some((1, RoomType::Hallway)));
    assert_eq!(format_line(&out[1]), "1: hallway — nothing nearby");
    assert_eq!(format_line(&out[2]), "2: no room — nothing nearby");

    let wider = RemoteObjectsConfig {
        no_room_radius: 4.0,
        ..config
    };
    assert_eq!(
        format_line(
            &remote_objects(
                &ssg,
                &ObjectNamer::categories(),
                &[(0, [8.0, 2.0, 1.5])],
                &wider
            )[0]
        ),
        "0: no room — chair (2.0 m), plant (3.5 m)"
    );

    let text = remote_objects_text(
        &ssg,
        &ObjectNamer::categories(),
        &[(0, [8.0, 2.0, 1.5]), (1, [5.0, 2.0, 1.5])],
        &config,
    );
    assert_eq!(
        text,
        "0: no room — chair (2.0 m)\n1: hallway — nothing nearby"
    );
}

#[test]
fn empty_candidates_give_empty_output() {
    let ssg = hand_built();
    let config = RemoteObjectsConfig::default();
    assert!(remote_objects(&ssg, &ObjectNamer::categories(), &[], &config).is_empty());
    assert_eq!(
        remote_objects_text(&ssg, &ObjectNamer::categories(), &[], &config),
        ""
    );
}

#[test]
fn pluralisation_rules() {
    assert_eq!(plural_name("lamp", 2), "lamps");
    assert_eq!(plural_name("lamp", 1), "lamp");
    assert_eq!(plural_name("shelving", 3), "shelving");
    assert_eq!(plural_name("lighting", 2), "lighting");
    assert_eq!(plural_name("railing", 2), "railings");
    assert_eq!(plural_name("painting", 3), "paintings");
    assert_eq!(plural_name("chest_of_drawers", 2), "chests of drawers");
    assert_eq!(plural_name("chest_of_drawers", 1), "chest of drawers");
    assert_eq!(plural_name("tv_monitor", 1), "tv monitor");
    assert_eq!(plural_name("tv_monitor", 2), "tv monitors");
    assert_eq!(plural_name("gym_equipment", 2), "gym equipment");
    assert_eq!(plural_name("clothes", 2), "clothes");
    assert_eq!(plural_name("furniture", 2), "furniture");
    assert_eq!(plural_name("bench", 2), "benches");
    assert_eq!(plural_name("sofa", 2), "sofas");
    assert_eq!(plural_name("bathtub", 2), "bathtubs");
    assert_eq!(plural_name("board_panel", 2), "board panels");
    assert_eq!(plural_name("library", 2), "libraries");
    assert_eq!(plural_name("tray", 2), "trays");
    assert_eq!(category_label(cat("chair"), 4), "chairs");
    // Every mpcat40 name gives a non-empty label without underscores.
    for c in (0..42u8).filter_map(Category::from_index) {
        for n in [1, 2] {
            let label = category_label(c, n);
            assert!(!label.is_empty() && !label.contains('_'), "{label}");
        }
    }
}

#[test]
fn candidate_objects_is_plain_data() {
    let c = CandidateObjects {
        candidate: 7,
        room: Some((2, RoomType::LivingRoom)),
        groups: vec![
            ("sofa".into(), vec![1.24]),
            ("lamps".into(), vec![1.5, 2.94]),
        ],
    };
    assert_eq!(
        format_line(&c),
        "7: living room — sofa (1.2 m), lamps (1.5 m, 2.9 m)"
    );
    assert_eq!(c.clone(), c);
}
