//! SpatialLM layouts read as SpatialLM writes them, and the boxes they give compared by IoU.

use std::collections::HashSet;
use std::f64::consts::FRAC_PI_2;
use std::path::Path;

use spatialnav_scenes::category::Category;
use spatialnav_scenes::geometry::{obb_iou, Obb};
use spatialnav_scenes::ssg::spatiallm::{
    spatiallm_category, SpatialLmLayout, SPATIALLM_ALIASES, SPATIALLM_CLASSES,
};
use spatialnav_scenes::SceneError;

/// A layout in the structure SpatialLM's `inference.py` writes (walls, then doors, windows,
/// boxes; full-precision floats; walls standing on the floor at z = 1.20 with thickness 0),
/// with numbers of our own.
const LAYOUT: &str = "\
wall_0=Wall(-3.5,0.25,1.2,0.5,0.25,1.2,2.6000000000000001,0.0)
wall_1=Wall(-3.5,0.25,1.2,-3.5,5.25,1.2,2.6000000000000001,0.0)
wall_2=Wall(0.5,0.25,1.2,0.5,5.25,1.2,2.6000000000000001,0.0)
wall_3=Wall(-3.5,5.25,1.2,0.5,5.25,1.2,2.6000000000000001,0.2)
door_0=Door(wall_1,-3.5,4.5,2.2,0.9199999999999999,2.0)
window_0=Window(wall_0,-1.5,0.25,2.7,1.6,1.4000000000000001)
bbox_0=Bbox(sofa,-3.0,2.5,1.6,-1.5708000000000002,2.0625,0.9375,0.8)
bbox_1=Bbox(coffee_table,-1.75,2.5,1.425,-1.5708000000000002,1.1875,0.6875,0.45)
bbox_2=Bbox(tv_cabinet,0.25,2.5,1.45,1.5708,1.8,0.4375,0.5)
bbox_3=Bbox(tv,0.45,2.5,2.3,1.5708,1.4,0.0625,0.8125)
bbox_4=Bbox(carpet,-1.75,2.5,1.2,-1.5708000000000002,3.0,2.0,0.0)
bbox_5=Bbox(floor-standing_lamp,-3.2,4.9,1.95,0.0,0.375,0.375,1.5)
bbox_6=Bbox(micro-wave_oven,-0.2,5.0,2.2,3.1416,0.5,0.375,0.3125)
bbox_7=Bbox(hamster_wheel,-0.5,1.0,1.4,0.0,0.4,0.4,0.4)
";

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn a_layout_parses_to_its_boxes() {
    let layout = SpatialLmLayout::parse(LAYOUT, Path::new("room.txt")).unwrap();
    assert_eq!(layout.walls.len(), 4);
    assert_eq!(layout.doors.len(), 1);
    assert_eq!(layout.windows.len(), 1);
    assert_eq!(layout.objects.len(), 8);

    let w3 = &layout.walls[3];
    assert_eq!(w3.id, 3);
    assert_eq!(w3.start, [-3.5, 5.25, 1.2]);
    assert_eq!(w3.end, [0.5, 5.25, 1.2]);
    assert!(close(w3.height, 2.6) && close(w3.thickness, 0.2));
    // The wall stands on its bottom edge: centred half its height above it.
    let wall_box = w3.obb();
    assert!(close(wall_box.center[2], 1.2 + 1.3));
    assert!(close(wall_box.radii[0], 2.0) && close(wall_box.radii[1], 0.1));

    let door = &layout.doors[0];
    assert_eq!((door.id, door.wall), (0, 1));
    assert_eq!(door.center, [-3.5, 4.5, 2.2]);
    assert!(close(door.width, 0.92) && close(door.height, 2.0));
    // A door in wall_1 (which runs along +y) is turned like it.
    let door_box = layout.opening_obb(door).unwrap();
    assert!(close(door_box.axis0[0], 0.0) && close(door_box.axis0[1], 1.0));
    assert_eq!(layout.windows[0].wall, 0);

    let sofa = &layout.objects[0];
    assert_eq!((sofa.id, sofa.class.as_str()), (0, "sofa"));
    assert_eq!(sofa.center, [-3.0, 2.5, 1.6]);
    assert_eq!(sofa.angle_z, -1.570_800_000_000_000_2, "as written");
    assert_eq!(sofa.scale, [2.0625, 0.9375, 0.8]);
    // Centre and full size: the sofa's box spans 1.2 .. 2.0 in z, and turned by −π/2 its
    // 2.06 m length runs along y.
    let obb = sofa.obb();
    let (lo, hi) = obb.aabb();
    assert!(close(lo[2], 1.2) && close(hi[2], 2.0));
    assert!((hi[1] - lo[1] - 2.0625).abs() < 1e-3);
    assert!((hi[0] - lo[0] - 0.9375).abs() < 1e-3);

    let (objects, unmapped) = layout.to_ssg_objects(100);
    assert_eq!(unmapped, vec!["hamster_wheel".to_string()]);
    let names: Vec<&str> = objects.iter().map(|o| o.category.name()).collect();
    assert_eq!(
        names,
        [
            "sofa",
            "table",
            "cabinet",
            "tv_monitor",
            "floor",
            "lighting",
            "appliances"
        ]
    );
    let ids: Vec<u32> = objects.iter().map(|o| o.id).collect();
    assert_eq!(ids, (100..107).collect::<Vec<_>>());
    assert!(objects
        .iter()
        .all(|o| o.confidence == 1.0 && o.room.is_none()));
    assert_eq!(objects[0].obb, obb);
    // The carpet has no height: a degenerate box, IoU 0 with anything.
    assert_eq!(objects[4].obb.radii[2], 0.0);
    assert_eq!(obb_iou(&objects[4].obb, &objects[4].obb), 0.0);
}

#[test]
fn tolerated_variations_parse() {
    let text = "\u{feff}# a comment\n\n  bbox_0 = Bbox( Dining Table , 1.0, 2.0, 0.4, 0, -1.6, 0.9, 0.8 )  \r\n\
                door_4=Door(wall_9,1,2,1,0.9,2.1)\n";
    let layout = SpatialLmLayout::parse(text, Path::new("v.txt")).unwrap();
    let b = &layout.objects[0];
    assert_eq!(b.class, "Dining Table");
    assert_eq!(b.category(), Category::from_name("table"));
    assert_eq!(
        b.scale,
        [1.6, 0.9, 0.8],
        "scales made non-negative as SpatialLM does"
    );
    // A door in a wall the file does not declare is kept, but has no box.
    assert_eq!(layout.doors[0].wall, 9);
    assert!(layout.wall(9).is_none());
    assert!(layout.opening_obb(&layout.doors[0]).is_none());
    assert!(SpatialLmLayout::parse("", Path::new("e.txt"))
        .unwrap()
        .objects
        .is_empty());
}

fn error_of(text: &str) -> (String, String) {
    match SpatialLmLayout::parse(text, Path::new("bad.txt")) {
        Err(SceneError::Format {
            path,
            record,
            message,
        }) => {
            assert_eq!(path, Path::new("bad.txt"));
            (record, message)
        }
        other => panic!("expected a format error for {text:?}, got {other:?}"),
    }
}

#[test]
fn malformed_lines_fail_naming_the_line() {
    let good = "wall_0=Wall(0,0,0,1,0,0,2.5,0)\n";
    let cases: &[(&str, &str)] = &[
        ("cupboard_0=Cupboard(1,2,3)", "unknown entity \"cupboard\""),
        ("bbox_0=Bbox(sofa,1,2,3,0,1,1)", "7 fields, expected 8"),
        ("bbox_0=Bbox(sofa,1,2,3,0,1,1,1,1)", "9 fields, expected 8"),
        ("wall_1=Wall(0,0,0,1,0,0,2.5)", "7 fields, expected 8"),
        ("door_0=Door(wall_0,1,0,1,0.9)", "5 fields, expected 6"),
        ("bbox_0=Bbox(sofa,1,two,3,0,1,1,1)", "field 3 (position_y)"),
        ("bbox_0=Bbox(sofa,1,2,NaN,0,1,1,1)", "field 4 (position_z)"),
        ("bbox_0=Bbox(sofa,1,2,3,inf,1,1,1)", "field 5 (angle_z)"),
        ("wall_1=Wall(0,0,0,1,0,0,-2.5,0)", "field 7 (height)"),
        ("door_0=Door(0,1,0,1,0.9,2)", "field 1 (wall_id)"),
        ("bbox_0=Bbox(,1,2,3,0,1,1,1)", "field 1 (class)"),
        ("bbox_0=Wall(0,0,0,1,0,0,2.5,0)", "bbox_0=Bbox("),
        ("bbox_x=Bbox(sofa,1,2,3,0,1,1,1)", "the id \"x\""),
        ("bbox=Bbox(sofa,1,2,3,0,1,1,1)", "no `_<id>`"),
        ("bbox_0 Bbox(sofa,1,2,3,0,1,1,1)", "no `=`"),
        ("bbox_0=Bbox(sofa,1,2,3,0,1,1,1", "bbox_0=Bbox("),
        ("wall_0=Wall(0,0,0,2,0,0,2.5,0)", "a second wall_0"),
    ];
    for (line, expected) in cases {
        let text = format!("{good}\n{line}\n");
        let (record, message) = error_of(&text);
        assert_eq!(record, "line 3", "{line}");
        assert!(message.contains(expected), "{line}: {message}");
        assert!(
            message.contains(&format!("{line:?}")),
            "quotes the line: {message}"
        );
    }
    let shown = SpatialLmLayout::parse("\n\nbbox_0=Bbox(sofa)\n", Path::new("bad.txt"))
        .unwrap_err()
        .to_string();
    assert!(shown.starts_with("bad.txt: line 3: "), "{shown}");
}

#[test]
fn read_names_the_file() {
    let dir = std::env::temp_dir().join(format!("spatiallm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("layout.txt");
    std::fs::write(&path, LAYOUT).unwrap();
    let layout = SpatialLmLayout::read(&path).unwrap();
    assert_eq!(layout.objects.len(), 8);
    std::fs::remove_file(&path).unwrap();
    match SpatialLmLayout::read(&path) {
        Err(SceneError::Io { path: p, .. }) => assert_eq!(p, path),
        other => panic!("expected an I/O error, got {other:?}"),
    }
    std::fs::remove_dir(&dir).unwrap();
}

/// SpatialLM 1.1's object classes, as its `inference.py` lists them for `--category`.
const SPATIALLM_VOCABULARY: [&str; 59] = [
    "sofa",
    "chair",
    "dining_chair",
    "bar_chair",
    "stool",
    "bed",
    "pillow",
    "wardrobe",
    "nightstand",
    "tv_cabinet",
    "wine_cabinet",
    "bathroom_cabinet",
    "shoe_cabinet",
    "entrance_cabinet",
    "decorative_cabinet",
    "washing_cabinet",
    "wall_cabinet",
    "sideboard",
    "cupboard",
    "coffee_table",
    "dining_table",
    "side_table",
    "dressing_table",
    "desk",
    "integrated_stove",
    "gas_stove",
    "range_hood",
    "micro-wave_oven",
    "sink",
    "stove",
    "refrigerator",
    "hand_sink",
    "shower",
    "shower_room",
    "toilet",
    "tub",
    "illumination",
    "chandelier",
    "floor-standing_lamp",
    "wall_decoration",
    "painting",
    "curtain",
    "carpet",
    "plants",
    "potted_bonsai",
    "tv",
    "computer",
    "air_conditioner",
    "washing_machine",
    "clothes_rack",
    "mirror",
    "bookcase",
    "cushion",
    "bar",
    "screen",
    "combination_sofa",
    "dining_table_combination",
    "leisure_table_and_chair_combination",
    "multifunctional_combination_bed",
];

#[test]
fn every_class_of_the_vocabulary_maps_to_a_category() {
    let table: Vec<&str> = SPATIALLM_CLASSES.iter().map(|(c, _)| *c).collect();
    assert_eq!(
        table, SPATIALLM_VOCABULARY,
        "the table is the whole vocabulary"
    );
    for (class, mpcat40) in SPATIALLM_CLASSES.iter().chain(SPATIALLM_ALIASES.iter()) {
        let category = spatiallm_category(class);
        assert!(category.is_some(), "{class}");
        assert_eq!(category, Category::from_name(mpcat40), "{class}");
        // As eval.py spells the benchmark names: blanks for underscores, any case.
        let spaced = class.replace('_', " ").to_uppercase();
        assert_eq!(spatiallm_category(&spaced), category, "{spaced}");
    }
    let names: HashSet<&str> = SPATIALLM_CLASSES
        .iter()
        .chain(SPATIALLM_ALIASES.iter())
        .map(|(c, _)| *c)
        .collect();
    assert_eq!(names.len(), 59 + SPATIALLM_ALIASES.len(), "no name twice");
    assert_eq!(spatiallm_category("hamster_wheel"), None);
    // The benchmark's own names (eval.py OBJECTS) are all covered.
    for name in [
        "curtain",
        "nightstand",
        "chandelier",
        "wardrobe",
        "bed",
        "sofa",
        "chair",
        "cabinet",
        "dining table",
        "plants",
        "tv cabinet",
        "coffee table",
        "side table",
        "air conditioner",
        "dresser",
        "stool",
        "refrigerator",
        "painting",
        "carpet",
        "tv",
    ] {
        assert!(spatiallm_category(name).is_some(), "{name}");
    }
}

#[test]
fn detections_compare_to_ground_truth_by_iou() {
    // A ground-truth Matterport3D-style box (vertical in axis1) against a SpatialLM box of
    // the same object: a 2 × 1 × 0.8 sofa, the detection shifted 0.5 m along its length.
    let truth = Obb {
        center: [1.0, 2.0, 0.4],
        axis0: [0.0, 1.0, 0.0],
        axis1: [0.0, 0.0, 1.0],
        radii: [1.0, 0.4, 0.5],
    };
    let text = "bbox_0=Bbox(sofa,1.0,2.5,0.4,1.5707963267948966,2.0,1.0,0.8)\n";
    let layout = SpatialLmLayout::parse(text, Path::new("d.txt")).unwrap();
    let (objects, _) = layout.to_ssg_objects(0);
    let iou = obb_iou(&objects[0].obb, &truth);
    // Shared 1.5 × 1 × 0.8 of two 1.6 m³ boxes: 1.2 / 2.0.
    assert!((iou - 0.6).abs() < 1e-9, "{iou}");
    assert!((obb_iou(&truth, &objects[0].obb) - iou).abs() < 1e-12);
    let turned = Obb::upright(truth.center, FRAC_PI_2, [1.0, 0.5, 0.4]);
    assert!((obb_iou(&turned, &truth) - 1.0).abs() < 1e-9);
}
