//! Pictures of spatial scene graphs, checked pixel by pixel on decoded PNGs: room fills by
//! type, background outside the rooms, object footprints, the green / red / orange of a
//! comparison, and the errors and edge cases (a floor that does not exist, a floor without
//! rooms).

use std::path::PathBuf;

use spatialnav_scenes::draw::palette::room_colour;
use spatialnav_scenes::geometry::{point_segment_distance, polygon_contains};
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::ssg::render::{
    comparison_png, comparison_score, floor_png, render_comparison, render_comparison_framed,
    render_floor, render_floor_framed, write_floor_pngs, PlanFrame, SsgStyle, BACKGROUND,
    MATCHED_COLOUR, MISSED_COLOUR, MISSED_FILL_ALPHA, OBJECT_FILL_ALPHA, PREDICTED_FILL_ALPHA,
    UNMATCHED_COLOUR,
};
use spatialnav_scenes::ssg::{ConnectionKind, Ssg, SsgObject, SsgRoom};
use spatialnav_scenes::{Category, Floor, Obb, RoomType, SceneError};
use tiny_skia::Pixmap;

const SEEDS: [u64; 3] = [1, 2, 3];

fn truth_of(seed: u64) -> Ssg {
    let scene = generate(seed, &HouseConfig::default()).expect("a default house");
    Ssg::from_ground_truth(&scene.ground_truth)
}

fn decode(bytes: &[u8]) -> Pixmap {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    Pixmap::decode_png(bytes).expect("a PNG tiny-skia can read")
}

/// The RGBA of the pixel a world point falls in (`None` outside the picture).
fn at(p: &Pixmap, frame: &PlanFrame, w: [f64; 2]) -> Option<[u8; 4]> {
    let (x, y) = frame.to_pixel(w);
    if x < 0.0 || y < 0.0 {
        return None;
    }
    let c = p.pixel(x.floor() as u32, y.floor() as u32)?;
    Some([c.red(), c.green(), c.blue(), c.alpha()])
}

/// `c` at opacity `a` over an opaque `under`.
fn over(c: [u8; 3], a: u8, under: [u8; 3]) -> [u8; 3] {
    let a = a as f64 / 255.0;
    [0, 1, 2].map(|i| (c[i] as f64 * a + under[i] as f64 * (1.0 - a)).round() as u8)
}

fn near(px: [u8; 4], c: [u8; 3], tol: i32) -> bool {
    px[3] == 255 && (0..3).all(|i| (px[i] as i32 - c[i] as i32).abs() <= tol)
}

fn rgb(px: [u8; 4]) -> [u8; 3] {
    [px[0], px[1], px[2]]
}

fn clearance(poly: &[[f64; 2]], p: [f64; 2]) -> f64 {
    (0..poly.len())
        .map(|i| point_segment_distance(p, poly[i], poly[(i + 1) % poly.len()]))
        .fold(f64::INFINITY, f64::min)
}

/// Grid points (10 cm) inside a polygon at least `margin` metres from its outline.
fn interior(poly: &[[f64; 2]], margin: f64) -> Vec<[f64; 2]> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in poly {
        for d in 0..2 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    let mut out = Vec::new();
    let mut y = lo[1] + 0.05;
    while y < hi[1] {
        let mut x = lo[0] + 0.05;
        while x < hi[0] {
            let p = [x, y];
            if polygon_contains(poly, p) && clearance(poly, p) >= margin {
                out.push(p);
            }
            x += 0.1;
        }
        y += 0.1;
    }
    out
}

fn objects_of_floor(ssg: &Ssg, floor: usize) -> Vec<&SsgObject> {
    ssg.objects
        .iter()
        .filter(|o| o.room.is_some_and(|r| ssg.rooms[r].floor == floor))
        .collect()
}

/// Whether a point is on or within `margin` of an object's footprint.
fn near_object(objects: &[&SsgObject], p: [f64; 2], margin: f64) -> bool {
    objects.iter().any(|o| {
        let f = o.obb.footprint();
        polygon_contains(&f, p) || clearance(&f, p) < margin
    })
}

/// Whether a point is within `margin` of a passage marker of the floor (a door's bar, a stairs
/// triangle, or the dashed line of an open connection).
fn near_connection(ssg: &Ssg, floor: usize, p: [f64; 2], margin: f64) -> bool {
    ssg.connections.iter().any(|c| {
        let (a, b) = (&ssg.rooms[c.rooms[0]], &ssg.rooms[c.rooms[1]]);
        if a.floor != floor && b.floor != floor {
            return false;
        }
        let d = (p[0] - c.position[0]).hypot(p[1] - c.position[1]);
        match c.kind {
            ConnectionKind::Open => point_segment_distance(p, a.centroid, b.centroid) < margin,
            _ => d < 0.6 + margin,
        }
    })
}

fn plain() -> SsgStyle {
    SsgStyle {
        label_rooms: false,
        label_objects: false,
        ..SsgStyle::default()
    }
}

#[test]
fn rooms_are_filled_with_their_type_colour() {
    let mut checked = 0;
    for seed in SEEDS {
        let ssg = truth_of(seed);
        for floor in 0..ssg.floors.len() {
            let rooms: Vec<&SsgRoom> = ssg.rooms.iter().filter(|r| r.floor == floor).collect();
            assert!(!rooms.is_empty());
            // Without labels, objects or passages, the centroid of a room shows its colour.
            let bare = SsgStyle {
                show_objects: false,
                show_connections: false,
                ..plain()
            };
            let (_, frame) = render_floor_framed(&ssg, floor, &bare).unwrap();
            let png = decode(&floor_png(&ssg, floor, &bare).unwrap());
            for r in &rooms {
                if polygon_contains(&r.polygon, r.centroid)
                    && clearance(&r.polygon, r.centroid) > 0.2
                {
                    let px = at(&png, &frame, r.centroid).unwrap();
                    assert_eq!(
                        rgb(px),
                        room_colour(r.room_type),
                        "seed {seed} floor {floor}: room {} ({:?}) at its centroid",
                        r.id,
                        r.room_type
                    );
                    assert_eq!(px[3], 255);
                    checked += 1;
                }
            }

            // With everything drawn, the room colour still shows wherever no object, passage or
            // label covers the floor, and a label is written at each room.
            let style = SsgStyle::default();
            let (_, frame) = render_floor_framed(&ssg, floor, &style).unwrap();
            let png = decode(&floor_png(&ssg, floor, &style).unwrap());
            let objects = objects_of_floor(&ssg, floor);
            let (mut total, mut coloured) = (0, 0);
            for r in &rooms {
                let free: Vec<[f64; 2]> = interior(&r.polygon, 0.25)
                    .into_iter()
                    .filter(|&p| !near_object(&objects, p, 0.15))
                    .filter(|&p| !near_connection(&ssg, floor, p, 0.15))
                    .collect();
                let hits = free
                    .iter()
                    .filter(|&&p| rgb(at(&png, &frame, p).unwrap()) == room_colour(r.room_type))
                    .count();
                if free.len() >= 20 {
                    assert!(
                        hits * 2 >= free.len(),
                        "seed {seed} floor {floor}: room {} ({:?}) shows its colour at only {hits} of {} free points",
                        r.id,
                        r.room_type,
                        free.len()
                    );
                }
                total += free.len();
                coloured += hits;
                // Label ink (dark text) within 30 px of the room's centroid or inside it.
                let (cx, cy) = frame.to_pixel(r.centroid);
                let ink = (-30..=30)
                    .flat_map(|dy| (-60..=60).map(move |dx| (dx, dy)))
                    .filter(|(dx, dy)| {
                        png.pixel((cx as i32 + dx) as u32, (cy as i32 + dy) as u32)
                            .is_some_and(|c| c.red() < 70 && c.green() < 70 && c.blue() < 80)
                    })
                    .count();
                assert!(
                    ink > 20,
                    "seed {seed} floor {floor}: no label at room {}",
                    r.id
                );
            }
            assert!(
                coloured * 10 >= total * 8,
                "seed {seed} floor {floor}: {coloured} of {total} free room points coloured"
            );
        }
    }
    assert!(checked >= 10, "only {checked} centroids checked");
}

#[test]
fn outside_every_room_is_background() {
    for seed in SEEDS {
        let ssg = truth_of(seed);
        for floor in 0..ssg.floors.len() {
            let (_, frame) = render_floor_framed(&ssg, floor, &plain()).unwrap();
            let png = decode(&floor_png(&ssg, floor, &plain()).unwrap());
            let rooms: Vec<&SsgRoom> = ssg.rooms.iter().filter(|r| r.floor == floor).collect();
            let objects = objects_of_floor(&ssg, floor);
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in rooms.iter().flat_map(|r| &r.polygon) {
                for d in 0..2 {
                    lo[d] = lo[d].min(p[d]);
                    hi[d] = hi[d].max(p[d]);
                }
            }
            // A 10 cm grid over the rooms' bounds grown by 0.6 m (still inside the margin).
            let (mut probed, mut y) = (0, lo[1] - 0.6);
            while y <= hi[1] + 0.6 {
                let mut x = lo[0] - 0.6;
                while x <= hi[0] + 0.6 {
                    let p = [x, y];
                    let outside = rooms.iter().all(|r| {
                        !polygon_contains(&r.polygon, p) && clearance(&r.polygon, p) > 0.3
                    });
                    if outside && !near_object(&objects, p, 0.3) {
                        let px = at(&png, &frame, p).unwrap();
                        assert!(
                            near(px, BACKGROUND, 0),
                            "seed {seed} floor {floor}: {px:?} at {p:?}, outside every room"
                        );
                        probed += 1;
                    }
                    x += 0.1;
                }
                y += 0.1;
            }
            assert!(probed > 100, "only {probed} points outside the rooms");
        }
    }
}

#[test]
fn objects_are_their_footprints_in_their_category_colour() {
    let (mut checked, mut good) = (0, 0);
    for seed in SEEDS {
        let ssg = truth_of(seed);
        for floor in 0..ssg.floors.len() {
            let (_, frame) = render_floor_framed(&ssg, floor, &plain()).unwrap();
            let png = decode(&floor_png(&ssg, floor, &plain()).unwrap());
            let objects = objects_of_floor(&ssg, floor);
            let z0 = ssg.floors[floor].z_min;
            for (i, o) in objects.iter().enumerate() {
                let c = [o.obb.center[0], o.obb.center[1]];
                let standing = o.obb.aabb().0[2] < z0 + 1.0;
                let alone = objects.iter().enumerate().all(|(j, other)| {
                    j == i || {
                        let f = other.obb.footprint();
                        !polygon_contains(&f, c) && clearance(&f, c) > 0.05
                    }
                });
                let room = &ssg.rooms[o.room.unwrap()];
                let inside =
                    polygon_contains(&room.polygon, c) && clearance(&room.polygon, c) > 0.1;
                if !(standing && alone && inside) || near_connection(&ssg, floor, c, 0.15) {
                    continue;
                }
                let expected = over(
                    o.category.colour(),
                    OBJECT_FILL_ALPHA,
                    room_colour(room.room_type),
                );
                checked += 1;
                if near(at(&png, &frame, c).unwrap(), expected, 3) {
                    good += 1;
                }
            }
        }
    }
    assert!(checked >= 15, "only {checked} objects checked");
    assert!(
        good * 10 >= checked * 9,
        "{good} of {checked} object centres in their colour"
    );
}

/// A prediction made by hand from the ground truth: every room kept except `drop` (on floor
/// 0), plus a bogus office east of the house; and the matches of the kept rooms.
struct Prediction {
    predicted: Ssg,
    matches: Vec<(usize, usize, f64)>,
    dropped: usize,
    bogus: usize,
}

fn predict(truth: &Ssg) -> Prediction {
    // Drop the floor-0 room with the most clearance around its centroid.
    let dropped = (0..truth.rooms.len())
        .filter(|&i| truth.rooms[i].floor == 0)
        .max_by(|&a, &b| {
            let c = |i: usize| clearance(&truth.rooms[i].polygon, truth.rooms[i].centroid);
            c(a).total_cmp(&c(b))
        })
        .unwrap();
    let mut rooms = Vec::new();
    let mut matches = Vec::new();
    for (i, r) in truth.rooms.iter().enumerate() {
        if i == dropped {
            continue;
        }
        let id = rooms.len();
        rooms.push(SsgRoom::new(
            id,
            r.floor,
            r.room_type,
            0.8,
            r.polygon.clone(),
        ));
        matches.push((id, i, 0.9 - 0.01 * id as f64));
    }
    let max_x = truth
        .rooms
        .iter()
        .flat_map(|r| r.polygon.iter().map(|p| p[0]))
        .fold(f64::NEG_INFINITY, f64::max);
    let (x0, x1) = (max_x + 2.0, max_x + 6.0);
    let bogus = rooms.len();
    rooms.push(SsgRoom::new(
        bogus,
        0,
        RoomType::Office,
        0.4,
        vec![[x0, 0.0], [x1, 0.0], [x1, 4.0], [x0, 4.0]],
    ));
    let predicted = Ssg::new(
        truth.scene.clone(),
        truth.floors.clone(),
        rooms,
        vec![],
        vec![],
    );
    Prediction {
        predicted,
        matches,
        dropped,
        bogus,
    }
}

#[test]
fn comparison_marks_matched_unmatched_and_missed_rooms() {
    for seed in SEEDS {
        let truth = truth_of(seed);
        let pr = predict(&truth);
        let style = SsgStyle::default();
        let (_, frame) =
            render_comparison_framed(&pr.predicted, &truth, 0, &pr.matches, &style).unwrap();
        let png = decode(&comparison_png(&pr.predicted, &truth, 0, &pr.matches, &style).unwrap());
        let green = over(MATCHED_COLOUR, PREDICTED_FILL_ALPHA, BACKGROUND);
        let red = over(UNMATCHED_COLOUR, PREDICTED_FILL_ALPHA, BACKGROUND);
        let missed_fill = over(MISSED_COLOUR, MISSED_FILL_ALPHA, BACKGROUND);

        // Without labels: the exact colours at the centroids.
        let bare = SsgStyle {
            label_rooms: false,
            ..style.clone()
        };
        let (_, bare_frame) =
            render_comparison_framed(&pr.predicted, &truth, 0, &pr.matches, &bare).unwrap();
        let bare_png =
            decode(&comparison_png(&pr.predicted, &truth, 0, &pr.matches, &bare).unwrap());
        let bogus = &pr.predicted.rooms[pr.bogus];
        let px = at(&bare_png, &bare_frame, bogus.centroid).unwrap();
        assert!(
            near(px, red, 3),
            "seed {seed}: unmatched room centroid {px:?}, expected {red:?}"
        );
        let mut greens = 0;
        for r in pr
            .predicted
            .rooms
            .iter()
            .filter(|r| r.floor == 0 && r.id != pr.bogus)
        {
            if clearance(&r.polygon, r.centroid) > 0.2 && polygon_contains(&r.polygon, r.centroid) {
                let px = at(&bare_png, &bare_frame, r.centroid).unwrap();
                assert!(
                    near(px, green, 3),
                    "seed {seed}: matched room {} {px:?}",
                    r.id
                );
                greens += 1;
            }
        }
        assert!(greens > 0);

        // With labels: most of each region's interior still shows its colour.
        let share = |poly: &[[f64; 2]], want: [u8; 3], tol: i32| {
            let pts = interior(poly, 0.3);
            let hits = pts
                .iter()
                .filter(|&&p| near(at(&png, &frame, p).unwrap(), want, tol))
                .count();
            (hits, pts.len())
        };
        let (h, n) = share(&bogus.polygon, red, 3);
        assert!(
            n > 100 && h * 10 >= n * 7,
            "seed {seed}: bogus room red at {h} of {n}"
        );
        for r in pr
            .predicted
            .rooms
            .iter()
            .filter(|r| r.floor == 0 && r.id != pr.bogus)
        {
            let (h, n) = share(&r.polygon, green, 3);
            assert!(
                h * 2 >= n,
                "seed {seed}: matched room {} green at {h} of {n}",
                r.id
            );
            let (reds, _) = share(&r.polygon, red, 3);
            assert_eq!(reds, 0, "seed {seed}: matched room {} has red", r.id);
        }
        // The dropped ground-truth room: a light orange fill hatched in orange, no green.
        let gone = &truth.rooms[pr.dropped];
        let (fill, n) = share(&gone.polygon, missed_fill, 3);
        let (hatch, _) = share(&gone.polygon, MISSED_COLOUR, 12);
        let (greens, _) = share(&gone.polygon, green, 3);
        assert!(n > 50, "seed {seed}: dropped room too small ({n})");
        assert!(fill * 3 >= n, "seed {seed}: missed fill at {fill} of {n}");
        assert!(hatch * 20 >= n, "seed {seed}: hatching at {hatch} of {n}");
        assert_eq!(greens, 0);

        // The frame covers the bogus room east of the house.
        let (w, h) = frame.size();
        assert_eq!((png.width(), png.height()), (w, h));
        for p in &bogus.polygon {
            let (x, y) = frame.to_pixel(*p);
            assert!(
                x >= 0.0 && y >= 0.0 && x <= w as f32 && y <= h as f32,
                "{p:?}"
            );
        }

        // The scores of the title.
        let on0 = |g: &Ssg| g.rooms.iter().filter(|r| r.floor == 0).count();
        let s = comparison_score(&pr.predicted, &truth, 0, &pr.matches).unwrap();
        assert_eq!(s.predicted, on0(&pr.predicted));
        assert_eq!(s.truth, on0(&truth));
        assert_eq!(s.matched_predicted, s.predicted - 1);
        assert_eq!(s.matched_truth, s.truth - 1);
        assert!(
            (s.precision().unwrap() - (s.predicted - 1) as f64 / s.predicted as f64).abs() < 1e-12
        );
        assert!((s.recall().unwrap() - (s.truth - 1) as f64 / s.truth as f64).abs() < 1e-12);
        // Title and legend ink above the plan.
        let dark = (0..60u32)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                png.pixel(x, y)
                    .is_some_and(|c| c.red() < 70 && c.green() < 70)
            })
            .count();
        assert!(
            dark > 500,
            "seed {seed}: only {dark} dark pixels in the header"
        );
    }
}

#[test]
fn a_floor_only_one_graph_has_is_drawn_and_one_neither_has_is_an_error() {
    let truth = truth_of(2);
    let n = truth.floors.len();
    // A prediction with no floors and no rooms: every ground-truth room is missed.
    let empty = Ssg::new(truth.scene.clone(), vec![], vec![], vec![], vec![]);
    let p = render_comparison(&empty, &truth, n - 1, &[], &SsgStyle::default()).unwrap();
    assert!(p.width() > 100);
    let s = comparison_score(&empty, &truth, n - 1, &[]).unwrap();
    assert_eq!((s.precision(), s.recall()), (None, Some(0.0)));
    let err = render_comparison(&empty, &truth, n, &[], &SsgStyle::default()).unwrap_err();
    assert!(matches!(err, SceneError::Config(_)), "{err}");
    assert!(err.to_string().contains(&format!("no floor {n}")), "{err}");
    // A match naming a room past the end.
    let err =
        comparison_png(&truth, &truth, 0, &[(0, 999, 0.5)], &SsgStyle::default()).unwrap_err();
    assert!(matches!(err, SceneError::Config(_)), "{err}");
    assert!(err.to_string().contains("matches[0]"), "{err}");
}

#[test]
fn a_floor_that_does_not_exist_is_a_config_error() {
    let ssg = truth_of(1);
    let n = ssg.floors.len();
    for floor in [n, n + 5, usize::MAX] {
        let err = render_floor(&ssg, floor, &SsgStyle::default()).unwrap_err();
        assert!(matches!(err, SceneError::Config(_)), "{err}");
        let msg = err.to_string();
        assert!(msg.contains(&format!("no floor {floor}")), "{msg}");
        assert!(msg.contains(&ssg.scene), "{msg}");
        assert!(floor_png(&ssg, floor, &SsgStyle::default()).is_err());
    }
    let none = Ssg::new("bare", vec![], vec![], vec![], vec![]);
    let err = render_floor(&none, 0, &SsgStyle::default()).unwrap_err();
    assert!(err.to_string().contains("no floors"), "{err}");
    // A style that cannot be drawn is a config error too, not a panic.
    let bad = SsgStyle {
        pixels_per_metre: f32::NAN,
        ..SsgStyle::default()
    };
    assert!(matches!(
        render_floor(&ssg, 0, &bad),
        Err(SceneError::Config(_))
    ));
}

#[test]
fn a_floor_without_rooms_shows_its_objects_and_title() {
    let truth = truth_of(1);
    let mut floors = truth.floors.clone();
    let top = floors.last().unwrap().z_max;
    let k = floors.len();
    floors.push(Floor {
        index: k,
        z_min: top,
        z_max: top + 3.0,
        ceiling: 2.7,
    });
    let table = Category::from_name("table").unwrap();
    let mut objects = truth.objects.clone();
    objects.push(SsgObject {
        id: 9999,
        category: table,
        confidence: 0.7,
        room: None,
        obb: Obb::upright([3.0, 2.0, top + 0.4], 0.3, [0.8, 0.5, 0.4]),
        name: None,
        seen_from: Vec::new(),
    });
    let ssg = Ssg::new(
        truth.scene.clone(),
        floors,
        truth.rooms.clone(),
        objects,
        truth.connections.clone(),
    );
    let (_, frame) = render_floor_framed(&ssg, k, &plain()).unwrap();
    let png = decode(&floor_png(&ssg, k, &plain()).unwrap());
    let px = at(&png, &frame, [3.0, 2.0]).unwrap();
    let expected = over(table.colour(), OBJECT_FILL_ALPHA, BACKGROUND);
    assert!(near(px, expected, 3), "{px:?}, expected {expected:?}");
    assert!(near(at(&png, &frame, [3.0, 3.5]).unwrap(), BACKGROUND, 0));
    // The title: dark ink in the band above the plan.
    let dark = (0..30u32)
        .flat_map(|y| (0..png.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| png.pixel(x, y).is_some_and(|c| c.red() < 70))
        .count();
    assert!(dark > 100, "only {dark} title pixels");
    // The default style (labels on) and a floor with nothing at all render too.
    render_floor(&ssg, k, &SsgStyle::default()).unwrap();
    let bare = Ssg::new("bare", ssg.floors.clone(), vec![], vec![], vec![]);
    let p = render_floor(&bare, 0, &SsgStyle::default()).unwrap();
    assert!(p.width() >= 240 && p.height() >= 120);
}

#[test]
fn writes_one_png_per_floor() {
    let ssg = truth_of(2);
    let dir = std::env::temp_dir().join(format!("ssg_render_test_{}", std::process::id()));
    let style = SsgStyle::default();
    let paths = write_floor_pngs(&ssg, &dir, "house", &style).unwrap();
    let expected: Vec<PathBuf> = (0..ssg.floors.len())
        .map(|k| dir.join(format!("house_floor{k}.png")))
        .collect();
    assert_eq!(paths, expected);
    for (k, p) in paths.iter().enumerate() {
        let bytes = std::fs::read(p).unwrap();
        assert_eq!(bytes, floor_png(&ssg, k, &style).unwrap());
        decode(&bytes);
    }
    std::fs::remove_dir_all(&dir).unwrap();
    let err =
        write_floor_pngs(&ssg, std::path::Path::new("/proc/no/such"), "x", &style).unwrap_err();
    assert!(matches!(err, SceneError::Io { .. }), "{err}");
}

#[test]
fn a_huge_plan_is_scaled_to_the_cap() {
    let truth = truth_of(1);
    let mut rooms = truth.rooms.clone();
    rooms.push(SsgRoom::new(
        rooms.len(),
        0,
        RoomType::Garage,
        1.0,
        vec![[0.0, 0.0], [400.0, 0.0], [400.0, 5.0], [0.0, 5.0]],
    ));
    let ssg = Ssg::new(
        truth.scene.clone(),
        truth.floors.clone(),
        rooms,
        vec![],
        vec![],
    );
    let p = render_floor(&ssg, 0, &SsgStyle::default()).unwrap();
    assert!(p.width() <= 4096 && p.height() <= 4096);
    assert!(p.width() > 3000);
}

/// Writes sample pictures for a person to look at: `cargo test -p spatialnav-scenes --test
/// ssg_render render_samples -- --ignored`, into `$SSG_RENDER_DIR` (default
/// `<tmp>/ssg_render`).
#[test]
#[ignore]
fn render_samples() {
    let dir = std::env::var_os("SSG_RENDER_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("ssg_render"));
    for seed in SEEDS {
        let truth = truth_of(seed);
        let paths =
            write_floor_pngs(&truth, &dir, &format!("seed{seed}"), &SsgStyle::default()).unwrap();
        // Make the prediction look like one: outlines a little off, a type wrong.
        let mut pr = predict(&truth);
        let mut rooms = pr.predicted.rooms.clone();
        for r in rooms.iter_mut().filter(|r| r.id != pr.bogus) {
            let poly = r
                .polygon
                .iter()
                .map(|p| [p[0] + 0.15, p[1] - 0.1])
                .collect();
            let t = if r.id == 1 {
                RoomType::Office
            } else {
                r.room_type
            };
            *r = SsgRoom::new(r.id, r.floor, t, 0.7, poly);
        }
        pr.predicted = Ssg::new(
            truth.scene.clone(),
            truth.floors.clone(),
            rooms,
            vec![],
            vec![],
        );
        let bytes =
            comparison_png(&pr.predicted, &truth, 0, &pr.matches, &SsgStyle::default()).unwrap();
        let path = dir.join(format!("seed{seed}_comparison_floor0.png"));
        std::fs::write(&path, bytes).unwrap();
        eprintln!("seed {seed}: {paths:?} {path:?}");
    }
}

#[test]
fn broken_inputs_and_odd_styles_do_not_panic() {
    let truth = truth_of(3);
    let mut rooms = truth.rooms.clone();
    rooms[0] = SsgRoom {
        polygon: vec![[f64::NAN, 0.0], [1.0, f64::INFINITY], [2.0, 2.0]],
        centroid: [f64::NAN, f64::NAN],
        type_confidence: f64::NAN,
        ..rooms[0].clone()
    };
    rooms[1].polygon.clear();
    let mut objects = truth.objects.clone();
    objects[0].room = Some(10_000);
    objects[1].obb.center[0] = f64::NAN;
    objects[2].confidence = f64::NAN;
    let ssg = Ssg::new(
        truth.scene.clone(),
        truth.floors.clone(),
        rooms,
        objects,
        truth.connections.clone(),
    );
    let odd = SsgStyle {
        pixels_per_metre: 0.001,
        margin_px: u32::MAX,
        max_side_px: 0,
        label_scale: 1000,
        min_object_confidence: 0.5,
        ..SsgStyle::default()
    };
    for style in [SsgStyle::default(), odd] {
        for floor in 0..ssg.floors.len() {
            decode(&floor_png(&ssg, floor, &style).unwrap());
        }
        let matches = [(0, 0, f64::NAN), (2, 2, -1.0), (3, 3, f64::INFINITY)];
        decode(&comparison_png(&ssg, &truth, 0, &matches, &style).unwrap());
    }
}
