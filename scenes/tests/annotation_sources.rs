//! The annotation readers of `sources/`: Matterport3D's derived region/object JSON, `.house`
//! files and habitat's region annotations, on the real files of the data directory (skipped
//! when it is absent) and on small hand-written and malformed inputs. The facts asserted on
//! real files were measured independently (python3 over the JSON).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use spatialnav_scenes::sources::habitat_regions::{room_type_of_label, HabitatRegions};
use spatialnav_scenes::sources::mp3d_annotations::{Mp3dAnnotations, ANNOTATIONS_FILE};
use spatialnav_scenes::sources::mp3d_house::House;
use spatialnav_scenes::{data_dir_for_test, Category, DoorKind, RoomType, SceneError};

const HABITAT_FILE: &str = "habitat/test_regions.semantic_config.json";

/// A real file of the data directory, or `None` (with a note) when it is absent.
fn data_file(relative: &str) -> Option<PathBuf> {
    data_dir_for_test(relative, &[relative]).map(|dir| dir.join(relative))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-4
}

/// The record and message of a format error (panics on any other result).
fn format_error<T: std::fmt::Debug>(result: Result<T, SceneError>) -> (PathBuf, String, String) {
    match result {
        Err(SceneError::Format {
            path,
            record,
            message,
        }) => (path, record, message),
        other => panic!("expected a format error, got {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------------
// Matterport3D annotations JSON, real file
// ---------------------------------------------------------------------------------------------

#[test]
fn mp3d_annotations_real_counts() {
    let Some(path) = data_file(ANNOTATIONS_FILE) else {
        return;
    };
    let a = Mp3dAnnotations::read(&path).unwrap();
    // scan → (regions, floors, objects, viewpoints)
    let expected: BTreeMap<&str, (usize, usize, usize, usize)> = [
        ("D7G3Y4RVNrH", (5, 3, 141, 49)),
        ("GdvgFV5R1Z5", (6, 1, 99, 12)),
        ("Pm6F8kyY3z2", (4, 2, 85, 34)),
        ("YmJkqBEsHnH", (4, 1, 109, 11)),
        ("gYvKGZ5eRqb", (1, 1, 88, 38)),
        ("gZ6f7yhEvPG", (1, 1, 31, 8)),
        ("gxdoqLR6rwA", (4, 2, 117, 169)),
        ("pLe4wQe7qrG", (2, 1, 35, 31)),
    ]
    .into();
    assert_eq!(a.scan_ids(), expected.keys().copied().collect::<Vec<_>>());
    let mut unlabeled = 0;
    for (scan, &(regions, floors, objects, viewpoints)) in &expected {
        let c = a.convert(scan).unwrap();
        let gt = &c.ground_truth;
        assert_eq!(gt.scene, *scan);
        assert_eq!(gt.rooms.len(), regions, "{scan} rooms");
        assert_eq!(gt.floors.len(), floors, "{scan} floors");
        // Every object is kept: the one without a region is placed by containment.
        assert_eq!(gt.objects.len(), objects, "{scan} objects");
        assert!(c.dropped_objects.is_empty(), "{scan} dropped");
        assert_eq!(c.viewpoint_rooms.len(), viewpoints, "{scan} viewpoints");
        // Region indices have no gaps here, so rooms keep them.
        assert!(c.region_rooms.iter().all(|(r, room)| r == room));
        assert!(gt.objects.iter().all(|o| o.id >= 1 && o.room < regions));
        assert!(gt
            .rooms
            .iter()
            .all(|r| r.area() > 0.0 && r.polygon.len() == 4));
        assert!(gt.doors.is_empty());
        unlabeled += gt
            .objects
            .iter()
            .filter(|o| o.category == Category::UNLABELED)
            .count();
    }
    // The seven objects whose mpcat40 is `?`.
    assert_eq!(unlabeled, 7);
}

#[test]
fn mp3d_annotations_real_geometry() {
    let Some(path) = data_file(ANNOTATIONS_FILE) else {
        return;
    };
    let a = Mp3dAnnotations::read(&path).unwrap();

    // Three storeys of D7G3Y4RVNrH: lowest region floor per level, the highest region's top,
    // median region heights.
    let gt = a.ground_truth("D7G3Y4RVNrH").unwrap();
    let floors: Vec<[f64; 3]> = gt
        .floors
        .iter()
        .map(|f| [f.z_min, f.z_max, f.ceiling])
        .collect();
    let want = [
        [-3.54211, -0.0175892, 3.52408],
        [-0.0175892, 1.22258, 3.48856],
        [1.22258, 4.52043, 2.697965],
    ];
    for (f, w) in floors.iter().zip(want) {
        assert!((0..3).all(|k| close(f[k], w[k])), "{f:?} vs {w:?}");
    }
    let histogram = |scan: &str| {
        let mut h: BTreeMap<RoomType, usize> = BTreeMap::new();
        for r in a.ground_truth(scan).unwrap().rooms {
            *h.entry(r.room_type).or_default() += 1;
        }
        h
    };
    assert_eq!(
        histogram("D7G3Y4RVNrH"),
        [
            (RoomType::Hallway, 1),
            (RoomType::Library, 1),
            (RoomType::Stairs, 3)
        ]
        .into()
    );
    assert_eq!(
        histogram("GdvgFV5R1Z5"),
        [
            (RoomType::Bathroom, 1),
            (RoomType::Bedroom, 1),
            (RoomType::DiningRoom, 1),
            (RoomType::Entryway, 1),
            (RoomType::Kitchen, 1),
            (RoomType::LivingRoom, 1),
        ]
        .into()
    );
    // Level 1's rooms of D7G3Y4RVNrH are regions 2 and 3 (stairs, library).
    assert_eq!(gt.rooms[3].floor, 1);
    assert_eq!(gt.rooms[3].room_type, RoomType::Library);

    // The one object without a region (gxdoqLR6rwA object 14, a floor) lies in region 1's box.
    let gt = a.ground_truth("gxdoqLR6rwA").unwrap();
    let o = gt.object(15).unwrap();
    assert_eq!((o.room, o.name.as_str()), (1, "floor"));
    assert_eq!(o.category, Category::FLOOR);

    // Object centres against their room's rectangle: 656 of 705 inside, all within 0.2 m.
    // Viewpoints: 350 of 352 inside, all within 0.26 m.
    let (mut inside, mut near, mut total) = (0, 0, 0);
    let (mut vp_inside, mut vp_near, mut vp_total) = (0, 0, 0);
    let excess = |poly: &[[f64; 2]], p: [f64; 3]| {
        let (lo, hi) = (poly[0], poly[2]);
        (0..2)
            .map(|d| (lo[d] - p[d]).max(p[d] - hi[d]).max(0.0))
            .fold(0.0, f64::max)
    };
    for scan in a.scan_ids() {
        let c = a.convert(scan).unwrap();
        for o in &c.ground_truth.objects {
            let e = excess(&c.ground_truth.rooms[o.room].polygon, o.obb.center);
            total += 1;
            inside += usize::from(e == 0.0);
            near += usize::from(e < 0.2);
        }
        let s = a.scan(scan).unwrap();
        for (id, room) in &c.viewpoint_rooms {
            let e = excess(
                &c.ground_truth.rooms[*room].polygon,
                s.viewpoints[id].position,
            );
            vp_total += 1;
            vp_inside += usize::from(e == 0.0);
            vp_near += usize::from(e < 0.26);
        }
    }
    assert_eq!((inside, near, total), (656, 705, 705));
    assert_eq!((vp_inside, vp_near, vp_total), (350, 352, 352));

    // Names read `#` as a blank.
    let names: Vec<String> = a
        .ground_truth("D7G3Y4RVNrH")
        .unwrap()
        .objects
        .into_iter()
        .map(|o| o.name)
        .collect();
    assert!(names.iter().all(|n| !n.contains('#')));
}

// ---------------------------------------------------------------------------------------------
// Matterport3D annotations JSON, malformed
// ---------------------------------------------------------------------------------------------

const SMALL_ANNOTATIONS: &str = r#"{"_source": "test", "scans": {"S1": {
  "regions": {"0": {"level": 0, "label": "b", "center": [1, 1, 0], "bbox_lo": [0, 0, 0], "bbox_hi": [2, 2, 2.5], "height": 2.5},
              "2": {"level": 0, "label": "-", "center": [3, 1, 0], "bbox_lo": [2, 0, 0], "bbox_hi": [4, 2, 2.5], "height": 2.5}},
  "viewpoints": {"v0": {"region_index": 2, "position": [3, 1, 1.5]}},
  "objects": [
    {"object_index": 0, "region_index": 2, "category_raw": "office#chair", "mpcat40": "chair", "center": [3, 1, 0.5], "axis0": [1, 0, 0], "axis1": [0, 1, 0], "radii": [0.3, 0.3, 0.5]},
    {"object_index": 1, "region_index": -1, "category_raw": "?", "mpcat40": "?", "center": [9, 9, 9], "axis0": [1, 0, 0], "axis1": [0, 1, 0], "radii": [0.1, 0.1, 0.1]}
  ]}}}"#;

#[test]
fn mp3d_annotations_small_file() {
    let path = Path::new("small.json");
    let a = Mp3dAnnotations::parse(SMALL_ANNOTATIONS, path).unwrap();
    let c = a.convert("S1").unwrap();
    // Region indices 0 and 2 become rooms 0 and 1.
    assert_eq!(c.region_rooms, [(0, 0), (2, 1)].into());
    assert_eq!(c.ground_truth.rooms[1].room_type, RoomType::Unlabeled);
    assert_eq!(c.viewpoint_rooms, [("v0".to_string(), 1)].into());
    let o = &c.ground_truth.objects[0];
    assert_eq!((o.id, o.room, o.name.as_str()), (1, 1, "office chair"));
    // Object 1 has no region and no box holds it.
    assert_eq!(c.dropped_objects, vec![1]);
    assert_eq!(c.ground_truth.objects.len(), 1);
    let (_, record, message) = format_error(a.convert("nope"));
    assert_eq!(record, "scans");
    assert!(message.contains("S1"), "{message}");
}

#[test]
fn mp3d_annotations_malformed() {
    let path = Path::new("bad.json");
    let parse = |text: &str| Mp3dAnnotations::parse(text, path);

    match parse("{\"scans\": {") {
        Err(e @ SceneError::Json { .. }) => assert!(e.to_string().contains("bad.json")),
        other => panic!("{other:?}"),
    }
    let (p, record, _) = format_error(parse("{\"scans\": []}"));
    assert_eq!((p.as_path(), record.as_str()), (path, "top level"));

    // A missing field.
    let text = SMALL_ANNOTATIONS.replacen("\"height\": 2.5}", "\"heigth\": 2.5}", 1);
    let (_, record, message) = format_error(parse(&text));
    assert_eq!(record, "scans.S1.regions.0");
    assert!(message.contains("missing field `height`"), "{message}");

    // A wrong type.
    let text = SMALL_ANNOTATIONS.replace("\"object_index\": 1,", "\"object_index\": \"one\",");
    let (_, record, message) = format_error(parse(&text));
    assert_eq!(record, "scans.S1.objects[1]");
    assert!(message.contains("invalid type"), "{message}");
    let err = parse(&text).unwrap_err().to_string();
    assert!(err.starts_with("bad.json: scans.S1.objects[1]: "), "{err}");

    // A region key that is not an index.
    let text = SMALL_ANNOTATIONS.replace("\"2\": {", "\"two\": {");
    assert_eq!(format_error(parse(&text)).1, "scans.S1.regions.two");

    // An unknown mpcat40 name: an error naming the scan and the object.
    let text = SMALL_ANNOTATIONS.replace("\"mpcat40\": \"chair\"", "\"mpcat40\": \"armchair\"");
    let (_, record, message) = format_error(parse(&text).unwrap().convert("S1"));
    assert_eq!(record, "scans.S1.objects[0] (object_index 0)");
    assert!(message.contains("armchair"), "{message}");

    // A region index the scan does not have.
    let text = SMALL_ANNOTATIONS.replace(
        "\"region_index\": 2, \"category_raw\"",
        "\"region_index\": 5, \"category_raw\"",
    );
    let (_, record, message) = format_error(parse(&text).unwrap().convert("S1"));
    assert_eq!(record, "scans.S1.objects[0] (object_index 0)");
    assert!(message.contains("`region_index` 5"), "{message}");

    // A label that is not a Matterport3D label.
    let text = SMALL_ANNOTATIONS.replace("\"label\": \"b\"", "\"label\": \"bedroom\"");
    let (_, record, _) = format_error(parse(&text).unwrap().convert("S1"));
    assert_eq!(record, "scans.S1.regions.0");

    // A missing file.
    assert!(matches!(
        Mp3dAnnotations::read(Path::new("/nonexistent/annotations.json")),
        Err(SceneError::Io { .. })
    ));
}

// ---------------------------------------------------------------------------------------------
// `.house` files
// ---------------------------------------------------------------------------------------------

/// Two levels, three regions (bedroom and kitchen below, bathroom above), a portal between
/// bedroom and kitchen, two categories, three objects, surfaces with vertices (the bedroom's
/// clockwise, the kitchen's an L, the bathroom's degenerate), two panoramas, one image and one
/// segment.
const HOUSE: &str = "ASCII 1.1
H test_house - 1 2 12 3 1 3 2 3 1 2  0 0 0 0 0  0 0 0 8 4 6  0 0 0 0 0
L 0 2 -  4 2 0  0 0 0 8 4 3  0 0 0 0 0
L 1 1 -  2 2 3  0 0 3 4 4 6  0 0 0 0 0
R 0 0 0 0 b  2 2 0  0 0 0 4 4 2.5  2.5 0 0 0 0
R 1 0 0 0 k  6 2 0  4 0 0 8 4 2.7  2.7 0 0 0 0
R 2 1 0 0 a  2 2 3  0 0 3 4 4 5.4  2.4 0 0 0 0
P 0 0 1 door  3.95 1 0 4.05 2 2.1  0 0 0 0
S 0 0 0 floor  2 2 0  0 0 1  0 0 0 4 4 0  0 0 0 0 0
V 0 0 floor  0 0 0  0 0 1  0 0 0
V 1 0 floor  0 4 0  0 0 1  0 0 0
V 2 0 floor  4 4 0  0 0 1  0 0 0
V 3 0 floor  4 0 0  0 0 1  0 0 0
S 1 1 0 floor  6 2 0  0 0 1  4 0 0 8 4 0  0 0 0 0 0
V 4 1 floor  4 0 0  0 0 1  0 0 0
V 5 1 floor  8 0 0  0 0 1  0 0 0
V 6 1 floor  8 2 0  0 0 1  0 0 0
V 7 1 floor  6 2 0  0 0 1  0 0 0
V 8 1 floor  6 4 0  0 0 1  0 0 0
V 9 1 floor  4 4 0  0 0 1  0 0 0
S 2 2 0 floor  2 2 3  0 0 1  0 0 3 4 4 3  0 0 0 0 0
V 10 2 floor  0 0 3  0 0 1  0 0 0
V 11 2 floor  4 4 3  0 0 1  0 0 0
P vp_a 0 0 0  1 1 1.5  0 0 0 0 0
P vp_b 1 -1 0  6 1 1.5  0 0 0 0 0
I 0 0 img0 0 0  1 0 0 1 0 1 0 1 0 0 1 1.5 0 0 0 1  500 0 320 0 500 240 0 0 1  640 480  1 1 1.5  0 0 0 0 0
C 0 3 kitchen#cabinet 7 cabinet 0 0 0 0 0
C 1 5 bed 11 bed 0 0 0 0 0
O 0 0 1  2 2 0.3  1 0 0  0 1 0  1 0.9 0.3  0 0 0 0 0 0 0 0
O 1 1 0  7 1 0.5  0 1 0  -1 0 0  0.3 1 0.5  0 0 0 0 0 0 0 0
O 2 -1 -1  1 3 4  1 0 0  0 1 0  0.2 0.2 0.2  0 0 0 0 0 0 0 0
E 0 0 1000001 0.5  2 2 0.3  1 1 0 3 3 0.6  0 0 0 0 0
";

/// `HOUSE` with the line starting with `prefix` replaced, and that line's number.
fn edit(prefix: &str, replacement: &str) -> (String, usize) {
    let mut number = 0;
    let text = HOUSE
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if l.starts_with(prefix) && number == 0 {
                number = i + 1;
                replacement.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(number > 0, "no line starts with {prefix:?}");
    (text, number)
}

fn house_path() -> &'static Path {
    Path::new("/data/house_segmentations/TESTSCAN.house")
}

#[test]
fn house_ground_truth() {
    let house = House::parse(HOUSE, house_path()).unwrap();
    assert_eq!(
        (house.name.as_str(), house.scene.as_str()),
        ("test_house", "TESTSCAN")
    );
    assert_eq!((house.portals.len(), house.panoramas.len()), (1, 2));
    assert_eq!(house.categories[0].mapping_name, "kitchen cabinet");
    let c = house.ground_truth().unwrap();
    let gt = &c.ground_truth;
    assert_eq!(gt.scene, "TESTSCAN");

    let floors: Vec<[f64; 3]> = gt
        .floors
        .iter()
        .map(|f| [f.z_min, f.z_max, f.ceiling])
        .collect();
    assert_eq!(floors, vec![[0.0, 3.0, 2.6], [3.0, 6.0, 2.4]]);

    let types: Vec<(RoomType, usize)> = gt.rooms.iter().map(|r| (r.room_type, r.floor)).collect();
    assert_eq!(
        types,
        vec![
            (RoomType::Bedroom, 0),
            (RoomType::Kitchen, 0),
            (RoomType::Bathroom, 1)
        ]
    );
    // The clockwise square is turned counter-clockwise; the L keeps its six corners; the
    // degenerate surface gives way to the region's box.
    let signed = |p: &[[f64; 2]]| spatialnav_scenes::geometry::polygon_area(p);
    assert_eq!(signed(&gt.rooms[0].polygon), 16.0);
    assert_eq!(gt.rooms[0].polygon.len(), 4);
    assert_eq!(signed(&gt.rooms[1].polygon), 12.0);
    assert_eq!(gt.rooms[1].polygon.len(), 6);
    assert!(!gt.rooms[1].contains_xy([7.0, 3.0]) && gt.rooms[1].contains_xy([5.0, 3.0]));
    assert_eq!(
        gt.rooms[2].polygon,
        vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]
    );

    assert_eq!(gt.doors.len(), 1);
    let d = &gt.doors[0];
    assert_eq!((d.kind, d.rooms), (DoorKind::Door, [0, 1]));
    assert_eq!(d.segment, [[3.95, 1.0], [4.05, 2.0]]);
    assert_eq!((d.z, d.height), (0.0, 2.1));

    let objects: Vec<(u32, Category, &str, usize)> = gt
        .objects
        .iter()
        .map(|o| (o.id, o.category, o.name.as_str(), o.room))
        .collect();
    assert_eq!(
        objects,
        vec![
            (1, Category::from_name("bed").unwrap(), "bed", 0),
            (
                2,
                Category::from_name("cabinet").unwrap(),
                "kitchen cabinet",
                1
            ),
            // Region -1, placed in the bathroom's box; category -1.
            (3, Category::UNLABELED, "unlabeled", 2),
        ]
    );
    assert_eq!(gt.objects[1].obb.axis1, [-1.0, 0.0, 0.0]);
    assert_eq!(gt.objects[1].obb.radii, [0.3, 1.0, 0.5]);
    assert!(c.dropped_objects.is_empty());
    // vp_b has no region and stands in the kitchen's box.
    assert_eq!(
        c.viewpoint_rooms,
        [("vp_a".to_string(), 0), ("vp_b".to_string(), 1)].into()
    );

    // An object without a region that no box holds is dropped.
    let (text, _) = edit(
        "O 2",
        "O 2 -1 -1  20 20 4  1 0 0  0 1 0  0.2 0.2 0.2  0 0 0 0 0 0 0 0",
    );
    let c = House::parse(&text, house_path())
        .unwrap()
        .ground_truth()
        .unwrap();
    assert_eq!(c.dropped_objects, vec![2]);
    assert_eq!(c.ground_truth.objects.len(), 2);
}

#[test]
fn house_malformed() {
    let parse = |text: &str| House::parse(text, house_path());
    let line = |n: usize, kind: &str| format!("line {n} ({kind})");

    // A truncated line names the first missing field.
    let (text, n) = edit("R 1", "R 1 0 0 0 k  6 2 0  4 0 0 8");
    let (path, record, message) = format_error(parse(&text));
    assert_eq!((path.as_path(), record), (house_path(), line(n, "R")));
    assert!(
        message.contains("truncated") && message.contains("field 13 `yhi`"),
        "{message}"
    );

    // A bad number names the field.
    let (text, n) = edit(
        "O 0",
        "O 0 0 1  2 abc 0.3  1 0 0  0 1 0  1 0.9 0.3  0 0 0 0 0 0 0 0",
    );
    let (_, record, message) = format_error(parse(&text));
    assert_eq!(record, line(n, "O"));
    assert!(
        message.contains("field 5 `py`") && message.contains("\"abc\""),
        "{message}"
    );
    let (text, n) = edit("V 3", "V 3 x floor  4 0 0  0 0 1  0 0 0");
    let (_, record, message) = format_error(parse(&text));
    assert_eq!(record, line(n, "V"));
    assert!(
        message.contains("`surface_index`: expected an integer"),
        "{message}"
    );

    // An unknown category index.
    let (text, n) = edit(
        "O 1",
        "O 1 1 5  7 1 0.5  0 1 0  -1 0 0  0.3 1 0.5  0 0 0 0 0 0 0 0",
    );
    let (_, record, message) = format_error(parse(&text).unwrap().ground_truth());
    assert_eq!(record, line(n, "O"));
    assert!(message.contains("`category_index` 5"), "{message}");

    // A region on an unknown level.
    let (text, n) = edit("R 2", "R 2 7 0 0 a  2 2 3  0 0 3 4 4 5.4  2.4 0 0 0 0");
    let (_, record, message) = format_error(parse(&text).unwrap().ground_truth());
    assert_eq!(record, line(n, "R"));
    assert!(message.contains("`level_index` 7"), "{message}");

    // A portal to a region the file does not have.
    let (text, n) = edit("P 0", "P 0 0 9 door  3.95 1 0 4.05 2 2.1  0 0 0 0");
    let (_, record, message) = format_error(parse(&text).unwrap().ground_truth());
    assert_eq!(record, line(n, "P"));
    assert!(message.contains("`region1_index` 9"), "{message}");

    // An unknown region label and an mpcat40 name that is not one.
    let (text, n) = edit("R 0", "R 0 0 0 0 q  2 2 0  0 0 0 4 4 2.5  2.5 0 0 0 0");
    let (_, record, _) = format_error(parse(&text).unwrap().ground_truth());
    assert_eq!(record, line(n, "R"));
    let (text, n) = edit("C 1", "C 1 5 bed 11 beds 0 0 0 0 0");
    let (_, record, message) = format_error(parse(&text).unwrap().ground_truth());
    assert_eq!(record, line(n, "C"));
    assert!(message.contains("\"beds\""), "{message}");

    // The header, an unknown record type, a count the H line gets wrong, a P line of neither
    // shape.
    let (_, record, _) = format_error(parse(&HOUSE.replace("ASCII 1.1", "ASCII 2.0")));
    assert_eq!(record, "line 1");
    let (text, n) = edit("E 0", "X 0 0");
    assert_eq!(format_error(parse(&text)).1, format!("line {n}"));
    let (text, _) = edit("E 0", "");
    let (_, record, message) = format_error(parse(&text));
    assert_eq!(record, line(2, "H"));
    assert!(
        message.contains("1 segments") && message.contains("0 E lines"),
        "{message}"
    );
    let (text, n) = edit("P 0", "P 0 0 1 door  3.95 1 0");
    let (_, record, message) = format_error(parse(&text));
    assert_eq!(record, line(n, "P"));
    assert!(message.contains("`xhi`"), "{message}");
    let (text, n) = edit("P vp_b", "P vp_b 1 -1 0  6 1 1.5  0 0 0 0 0 0");
    let (_, record, _) = format_error(parse(&text));
    assert_eq!(record, line(n, "P"));

    // The display form names the file.
    let (text, _) = edit("O 0", "O 0 0 1");
    let shown = parse(&text).unwrap_err().to_string();
    assert!(
        shown.starts_with("/data/house_segmentations/TESTSCAN.house: line "),
        "{shown}"
    );
}

// ---------------------------------------------------------------------------------------------
// habitat region annotations
// ---------------------------------------------------------------------------------------------

#[test]
fn habitat_regions_real_file() {
    let Some(path) = data_file(HABITAT_FILE) else {
        return;
    };
    let h = HabitatRegions::read(&path).unwrap();
    let names: Vec<&str> = h.regions.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, ["test_region_negativeX", "test_region_positiveX"]);
    let gt = h.ground_truth("test_regions");
    assert_eq!(gt.rooms.len(), 2);
    assert_eq!(gt.rooms[0].room_type, RoomType::Bedroom);
    assert_eq!(gt.rooms[1].room_type, RoomType::Bathroom);
    // (x, y, z)_habitat → (x, −z, y)_world; both loops are counter-clockwise in world x-y.
    assert_eq!(
        gt.rooms[0].polygon,
        vec![
            [-20.0, 10.0],
            [-25.0, 0.0],
            [-20.0, -10.0],
            [-10.0, -10.0],
            [-5.0, 0.0],
            [-10.0, 10.0]
        ]
    );
    assert_eq!(
        gt.rooms[1].polygon,
        vec![
            [10.0, 10.0],
            [5.0, 0.0],
            [10.0, -10.0],
            [20.0, -10.0],
            [25.0, 0.0],
            [20.0, 10.0]
        ]
    );
    assert!(gt.rooms.iter().all(|r| r.area() == 300.0 && r.floor == 0));
    assert!(gt.rooms[0].contains_xy([-15.0, 5.0]) && gt.rooms[1].contains_xy([15.0, -5.0]));
    // One floor at habitat y = −2, 4 m of extrusion.
    assert_eq!(gt.floors.len(), 1);
    let f = &gt.floors[0];
    assert_eq!((f.z_min, f.z_max, f.ceiling), (-2.0, 2.0, 4.0));
    let r = &h.regions[0];
    assert_eq!((r.lo, r.hi), ([-25.0, -10.0, -2.0], [-5.0, 10.0, 2.0]));
}

const HABITAT: &str = r#"{"region_annotations": [
  {"name": "a", "label": "Living_Room", "poly_loop": [[0, 0, 0], [0, 0, -4], [4, 0, -4], [4, 0, 0]],
   "floor_height": 0.0, "extrusion_height": 2.5, "min_bounds": [0, 0, -4], "max_bounds": [4, 2.5, 0]},
  {"name": "b", "label": "ballroom", "poly_loop": [[0, 3, 0], [4, 3, 0], [4, 3, -4], [0, 3, -4]],
   "floor_height": 3.0, "extrusion_height": 2.0, "min_bounds": [0, 3, -4], "max_bounds": [4, 5, 0]},
  {"name": "c", "label": "foyer", "poly_loop": [[0, 3.02, 0], [4, 3.02, 0], [4, 3.02, 4]],
   "floor_height": 3.02, "extrusion_height": 3.0, "min_bounds": [0, 3.02, 0], "max_bounds": [4, 6.02, 4]}
]}"#;

#[test]
fn habitat_regions_synthetic() {
    let h = HabitatRegions::parse(HABITAT, Path::new("h.json")).unwrap();
    let types: Vec<RoomType> = h.regions.iter().map(|r| r.room_type).collect();
    // An unknown label falls back to "other room" and is kept as written.
    assert_eq!(
        types,
        [
            RoomType::LivingRoom,
            RoomType::OtherRoom,
            RoomType::Entryway
        ]
    );
    assert_eq!(h.regions[1].label, "ballroom");
    let gt = h.ground_truth("h");
    // Every polygon is counter-clockwise whichever way the file lists it.
    assert!(gt
        .rooms
        .iter()
        .all(|r| spatialnav_scenes::geometry::polygon_area(&r.polygon) > 0.0));
    // Floor heights 3.0 and 3.02 are one floor.
    let floors: Vec<[f64; 3]> = gt
        .floors
        .iter()
        .map(|f| [f.z_min, f.z_max, f.ceiling])
        .collect();
    assert_eq!(floors, vec![[0.0, 3.0, 2.5], [3.0, 6.02, 2.5]]);
    assert_eq!(
        gt.rooms.iter().map(|r| r.floor).collect::<Vec<_>>(),
        [0, 1, 1]
    );

    assert_eq!(room_type_of_label("B"), Some(RoomType::Bar));
    assert_eq!(room_type_of_label("b"), Some(RoomType::Bedroom));
    assert_eq!(
        room_type_of_label("laundryroom/mudroom"),
        Some(RoomType::LaundryRoom)
    );
    assert_eq!(
        room_type_of_label("Dining Room"),
        Some(RoomType::DiningRoom)
    );
    assert_eq!(room_type_of_label("ballroom"), None);
}

#[test]
fn habitat_regions_malformed() {
    let path = Path::new("regions.json");
    let parse = |text: &str| HabitatRegions::parse(text, path);
    assert!(matches!(
        parse("{\"region_annotations\": ["),
        Err(SceneError::Json { .. })
    ));
    assert_eq!(format_error(parse("{\"regions\": []}")).1, "top level");

    let (p, record, message) = format_error(parse(&HABITAT.replace("\"floor_height\": 3.0,", "")));
    assert_eq!(
        (p.as_path(), record.as_str()),
        (path, "region_annotations[1] (\"b\")")
    );
    assert!(
        message.contains("missing field `floor_height`"),
        "{message}"
    );

    let (_, record, message) = format_error(parse(&HABITAT.replace(
        "\"extrusion_height\": 2.5",
        "\"extrusion_height\": \"tall\"",
    )));
    assert_eq!(record, "region_annotations[0] (\"a\")");
    assert!(message.contains("invalid type"), "{message}");

    // A point with two coordinates, and a loop that encloses nothing.
    let text = HABITAT.replace("[[0, 0, 0], [0, 0, -4]", "[[0, 0], [0, 0, -4]");
    assert_eq!(
        format_error(parse(&text)).1,
        "region_annotations[0] (\"a\")"
    );
    let text = HABITAT.replace(
        "[[0, 3.02, 0], [4, 3.02, 0], [4, 3.02, 4]]",
        "[[0, 3.02, 0], [4, 3.02, 0]]",
    );
    let (_, record, message) = format_error(parse(&text));
    assert_eq!(record, "region_annotations[2] (\"c\")");
    assert!(message.contains("`poly_loop`"), "{message}");

    let shown = parse(&HABITAT.replace("\"label\": \"foyer\",", ""))
        .unwrap_err()
        .to_string();
    assert!(
        shown.starts_with("regions.json: region_annotations[2]"),
        "{shown}"
    );
}
