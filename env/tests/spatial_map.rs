//! The agent-centric spatial map: geometry of the picture, its text form, errors, and a real
//! procedural house.

use spatialnav_env::observe::spatial_map::{
    map_text, sector, to_pixel, try_map_text, Background, SpatialMap, SpatialMapConfig,
};
use spatialnav_env::EnvError;
use spatialnav_scenes::draw::glyphs::{draw_text, text_size};
use spatialnav_scenes::draw::labels::{LabelKind, LabelPlacer, PxBox, Stroke};
use spatialnav_scenes::draw::palette::room_colour;
use spatialnav_scenes::exploration::{explore, ExplorationConfig};
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::ssg::{Ssg, SsgRoom};
use spatialnav_scenes::{Floor, PointCloud, RoomType};
use tiny_skia::Pixmap;

const CYAN: [u8; 3] = [0, 200, 230];
const Z: f64 = 1.5;

fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

/// Floor 0: a kitchen around the origin, a bedroom 3–5 m to the east, a bathroom to the
/// north-west. Floor 1: a garage covering everything.
fn ssg() -> Ssg {
    let floors = vec![
        Floor {
            index: 0,
            z_min: 0.0,
            z_max: 3.0,
            ceiling: 2.7,
        },
        Floor {
            index: 1,
            z_min: 3.0,
            z_max: 6.0,
            ceiling: 2.7,
        },
    ];
    let rooms = vec![
        SsgRoom::new(0, 0, RoomType::Kitchen, 1.0, square(-1.0, -1.0, 1.0, 1.0)),
        SsgRoom::new(1, 0, RoomType::Bedroom, 1.0, square(3.0, -1.0, 5.0, 1.0)),
        SsgRoom::new(2, 0, RoomType::Bathroom, 1.0, square(-4.0, 2.0, -2.0, 4.0)),
        SsgRoom::new(
            3,
            1,
            RoomType::Garage,
            1.0,
            square(-20.0, -20.0, 20.0, 20.0),
        ),
    ];
    Ssg::new("test", floors, rooms, Vec::new(), Vec::new())
}

fn plain() -> SpatialMapConfig {
    SpatialMapConfig {
        show_room_labels: false,
        background: Background::None,
        show_legend: false,
        ..SpatialMapConfig::default()
    }
}

fn pixel(p: &Pixmap, x: f32, y: f32) -> [u8; 3] {
    let c = p
        .pixel(x.floor() as u32, y.floor() as u32)
        .expect("probe inside the picture")
        .demultiply();
    [c.red(), c.green(), c.blue()]
}

fn probe(p: &Pixmap, q: (f32, f32)) -> [u8; 3] {
    pixel(p, q.0, q.1)
}

#[test]
fn defaults_match_the_paper() {
    let c = SpatialMapConfig::default();
    assert_eq!(c.size_px, 1024);
    assert!((c.radius - 7.68).abs() < 1e-12);
    assert!((c.metres_per_pixel() - 0.015).abs() < 1e-12);
    assert!(c.heading_up);
    assert_eq!(c.background, Background::Occupancy);
}

#[test]
fn to_pixel_rotates_the_world_so_the_heading_is_up() {
    let c = SpatialMapConfig::default();
    let a = [0.0, 0.0, Z];
    let centre = 512.0;
    // Heading 0 faces +y: +x is to the right.
    let (x, y) = to_pixel(a, 0.0, [1.5, 0.0, Z], &c);
    assert!((x - (centre + 100.0)).abs() < 1e-3 && (y - centre).abs() < 1e-3);
    let (x, y) = to_pixel(a, 0.0, [0.0, 1.5, Z], &c);
    assert!((x - centre).abs() < 1e-3 && (y - (centre - 100.0)).abs() < 1e-3);
    // Facing +x, +x is up and +y (now on the left) is left.
    let h = std::f64::consts::FRAC_PI_2;
    let (x, y) = to_pixel(a, h, [1.5, 0.0, Z], &c);
    assert!((x - centre).abs() < 1e-3 && (y - (centre - 100.0)).abs() < 1e-3);
    let (x, y) = to_pixel(a, h, [0.0, 1.5, Z], &c);
    assert!((x - (centre - 100.0)).abs() < 1e-3 && (y - centre).abs() < 1e-3);
    // North-up ignores the heading.
    let n = SpatialMapConfig {
        heading_up: false,
        ..c
    };
    assert_eq!(
        to_pixel(a, h, [1.5, 0.0, Z], &n),
        to_pixel(a, 0.0, [1.5, 0.0, Z], &n)
    );
    // The agent is the centre whatever its position.
    assert_eq!(
        to_pixel([3.0, -7.0, Z], 1.0, [3.0, -7.0, 0.0], &c),
        (512.0, 512.0)
    );
}

#[test]
fn a_room_to_the_right_is_drawn_right_then_above_after_turning() {
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let c = plain();
    let a = [0.0, 0.0, Z];
    let bedroom = room_colour(RoomType::Bedroom);
    let white = [255, 255, 255];
    let mpp = c.metres_per_pixel() as f32;
    let right_of_centre = (512.0 + 4.0 / mpp, 512.0);
    let above_centre = (512.0, 512.0 - 4.0 / mpp);

    let p = map.render(a, 0.0, &[], &[], &c).unwrap();
    assert_eq!(probe(&p, right_of_centre), bedroom);
    assert_eq!(probe(&p, above_centre), white);
    assert_eq!(probe(&p, (512.0 - 4.0 / mpp, 512.0)), white);

    let p = map
        .render(a, std::f64::consts::FRAC_PI_2, &[], &[], &c)
        .unwrap();
    assert_eq!(probe(&p, above_centre), bedroom);
    assert_eq!(probe(&p, right_of_centre), white);

    // Facing -y (heading 180°), the bedroom is on the left.
    let p = map.render(a, std::f64::consts::PI, &[], &[], &c).unwrap();
    assert_eq!(probe(&p, (512.0 - 4.0 / mpp, 512.0)), bedroom);
}

#[test]
fn north_up_does_not_turn_with_the_agent() {
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let c = SpatialMapConfig {
        heading_up: false,
        ..plain()
    };
    let a = [0.0, 0.0, Z];
    let mpp = c.metres_per_pixel() as f32;
    let bedroom = room_colour(RoomType::Bedroom);
    let bathroom = room_colour(RoomType::Bathroom);
    for h in [0.0, 1.0, std::f64::consts::FRAC_PI_2, -2.5] {
        let p = map.render(a, h, &[], &[], &c).unwrap();
        assert_eq!(
            probe(&p, (512.0 + 4.0 / mpp, 512.0)),
            bedroom,
            "heading {h}"
        );
        assert_eq!(
            probe(&p, (512.0 - 3.0 / mpp, 512.0 - 3.0 / mpp)),
            bathroom,
            "heading {h}"
        );
    }
}

#[test]
fn a_candidate_ahead_is_drawn_above_the_centre_with_its_number() {
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let c = plain();
    let mpp = c.metres_per_pixel() as f32;
    for (h, ahead) in [
        (0.0, [0.0, 2.0, Z]),
        (std::f64::consts::FRAC_PI_2, [2.0, 0.0, Z]),
        (
            -std::f64::consts::FRAC_PI_4,
            [-2.0f64.sqrt(), 2.0f64.sqrt(), Z],
        ),
    ] {
        let p = map
            .render([0.0, 0.0, Z], h, &[(7, ahead)], &[], &c)
            .unwrap();
        let (x, y) = (512.0, 512.0 - 2.0 / mpp);
        assert_eq!(probe(&p, (x, y)), CYAN, "heading {h}");
        // Not where a wrong sign would put it.
        assert_ne!(probe(&p, (x, 512.0 + 2.0 / mpp)), CYAN, "heading {h}");

        // The number: the dark ink right of and above the dot spells "7".
        let (x0, y0, x1, y1) = ink_box(&p, x as u32 + 12, y as u32 - 45, x as u32 + 45, y as u32);
        let (w, hgt) = text_size("7", 2);
        assert_eq!((x1 - x0 + 1, y1 - y0 + 1), (w, hgt - 4), "heading {h}");
        let mut reference = Pixmap::new(w + 4, hgt + 4).unwrap();
        draw_text(&mut reference, "7", 2, 2, 2, [0, 0, 0, 255], None);
        for dy in 0..hgt - 4 {
            for dx in 0..w {
                let r = reference.pixel(dx + 2, dy + 2).unwrap().alpha() > 0;
                let q = is_ink(pixel(&p, (x0 + dx) as f32, (y0 + dy) as f32));
                assert_eq!(r, q, "glyph pixel ({dx}, {dy}), heading {h}");
            }
        }
    }
}

/// Whether a pixel is text ink (near black).
fn is_ink(q: [u8; 3]) -> bool {
    q.iter().all(|&v| v < 100)
}

/// The bounding box of the dark pixels in a window.
fn ink_box(p: &Pixmap, x0: u32, y0: u32, x1: u32, y1: u32) -> (u32, u32, u32, u32) {
    let mut b = (u32::MAX, u32::MAX, 0, 0);
    for y in y0..y1 {
        for x in x0..x1 {
            if is_ink(pixel(p, x as f32, y as f32)) {
                b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
            }
        }
    }
    assert!(b.0 != u32::MAX, "no ink found");
    b
}

#[test]
fn only_the_agents_floor_is_drawn() {
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let c = plain();
    let garage = room_colour(RoomType::Garage);
    let p = map.render([0.0, 0.0, Z], 0.0, &[], &[], &c).unwrap();
    assert!(
        p.pixels().iter().all(|q| {
            let d = q.demultiply();
            [d.red(), d.green(), d.blue()] != garage
        }),
        "the garage of floor 1 appears on floor 0"
    );
    assert_eq!(probe(&p, (100.0, 900.0)), [255, 255, 255]);
    // Upstairs, the garage is everywhere and the kitchen nowhere.
    let p = map.render([0.0, 0.0, 4.5], 0.0, &[], &[], &c).unwrap();
    assert_eq!(probe(&p, (100.0, 900.0)), garage);
    let mpp = c.metres_per_pixel() as f32;
    assert_eq!(probe(&p, (512.0 + 4.0 / mpp, 512.0)), garage);
}

#[test]
fn radius_and_size_set_the_scale() {
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let cand = [(1, [0.0, 2.0, Z])];
    for (radius, size) in [
        (3.84, 1024),
        (7.68, 1024),
        (11.52, 1024),
        (7.68, 512),
        (3.84, 256),
    ] {
        let c = SpatialMapConfig {
            radius,
            size_px: size,
            ..plain()
        };
        let mpp = 2.0 * radius / size as f64;
        assert!((c.metres_per_pixel() - mpp).abs() < 1e-12);
        let p = map.render([0.0, 0.0, Z], 0.0, &cand, &[], &c).unwrap();
        assert_eq!((p.width(), p.height()), (size, size));
        let centre = size as f32 / 2.0;
        let y = centre - (2.0 / mpp) as f32;
        assert_eq!(probe(&p, (centre, y)), CYAN, "radius {radius}, size {size}");
        // The bedroom's near edge (3 m to the right) moves with the scale.
        let edge = centre + (3.0 / mpp) as f32;
        if edge + 3.0 < size as f32 {
            let bedroom = room_colour(RoomType::Bedroom);
            assert_eq!(probe(&p, (edge + 3.0, centre + 3.0)), bedroom);
            assert_eq!(probe(&p, (edge - 3.0, centre + 3.0)), [255, 255, 255]);
        }
    }
}

#[test]
fn occupancy_draws_walls_between_floor_and_ceiling_only() {
    let mut cloud = PointCloud::new();
    let mut add = |x: f64, y: f64, z: f64| {
        cloud.positions.push([x as f32, y as f32, z as f32]);
        cloud.colours.push([128, 128, 128]);
        cloud.labels.push(spatialnav_scenes::Category::WALL);
        cloud.instances.push(0);
    };
    for i in 0..200 {
        let y = -1.0 + i as f64 * 0.01;
        for z in [0.5, 1.0, 1.5, 2.0] {
            add(2.0, y, z); // a wall east of the agent
            add(-2.0, y, 0.1); // the floor: ignored
            add(-2.5, y, 2.6); // the ceiling: ignored
            add(-3.0, y, 4.0); // a wall upstairs
        }
    }
    add(0.0, -3.0, 1.0); // an isolated outlier: dropped
    add(f64::NAN, 0.0, 1.0); // not finite: skipped
    let map = SpatialMap::new(&ssg(), Some(&cloud)).unwrap();
    assert!(map.occupied_cells()[0] > 0 && map.occupied_cells()[1] > 0);
    let c = SpatialMapConfig {
        show_room_labels: false,
        ..SpatialMapConfig::default()
    };
    let a = [0.0, 0.0, Z];
    let mpp = c.metres_per_pixel() as f32;
    let p = map.render(a, 0.0, &[], &[], &c).unwrap();
    let dark = |q: [u8; 3]| q[0] < 80 && q[1] < 80 && q[2] < 80;
    // A one-cell wall is drawn within a cell (two pixels) of where its points are.
    let dark_near = |p: &Pixmap, (x, y): (f32, f32)| {
        (-2..=2).any(|dx| (-2..=2).any(|dy| dark(pixel(p, x + dx as f32, y + dy as f32))))
    };
    assert!(dark_near(&p, (512.0 + 2.0 / mpp, 512.0 + 20.0)));
    assert!(!dark_near(&p, (512.0 - 2.0 / mpp, 512.0 + 20.0)));
    assert!(!dark_near(&p, (512.0 - 2.5 / mpp, 512.0 + 20.0)));
    assert!(!dark(probe(&p, (512.0 - 3.0 / mpp, 512.0 + 20.0))));
    assert!(!dark(probe(&p, (512.0, 512.0 + 3.0 / mpp))));
    // Turned to face +x, the wall is ahead.
    let p = map
        .render(a, std::f64::consts::FRAC_PI_2, &[], &[], &c)
        .unwrap();
    assert!(dark_near(&p, (512.0 + 20.0, 512.0 - 2.0 / mpp)));
    // Zoomed out, the thin wall is still drawn; without the background it is not.
    for size in [128, 256] {
        let small = SpatialMapConfig { size_px: size, ..c };
        let mpp = small.metres_per_pixel() as f32;
        let p = map.render(a, 0.0, &[], &[], &small).unwrap();
        let col = (size as f32 / 2.0 + 2.0 / mpp) as u32;
        // Coarse cells may shift the wall by up to a cell (two pixels here).
        let hit = (col - 2..=col + 2)
            .any(|x| (size / 2..size / 2 + 5).any(|row| dark(pixel(&p, x as f32, row as f32))));
        assert!(hit, "wall missing at size {size}");
    }
    let none = SpatialMapConfig {
        background: Background::None,
        ..c
    };
    let p = map.render(a, 0.0, &[], &[], &none).unwrap();
    assert!(!dark_near(&p, (512.0 + 2.0 / mpp, 512.0 + 20.0)));
    // Upstairs, only the upstairs wall.
    let p = map.render([0.0, 0.0, 4.5], 0.0, &[], &[], &c).unwrap();
    assert!(dark_near(&p, (512.0 - 3.0 / mpp, 512.0 + 20.0)));
    assert!(!dark_near(&p, (512.0 + 2.0 / mpp, 512.0 + 20.0)));
}

#[test]
fn the_trail_is_drawn_on_the_agents_floor() {
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let c = plain();
    let mpp = c.metres_per_pixel() as f32;
    let trail = [[0.0, -4.0, Z], [0.0, -2.0, Z], [5.0, 5.0, 4.5]];
    let p = map.render([0.0, 0.0, Z], 0.0, &[], &trail, &c).unwrap();
    let q = probe(&p, (512.0, 512.0 + 3.0 / mpp));
    assert!(
        q[0] > 200 && q[1] > 100 && q[1] < 190 && q[2] < 100,
        "{q:?}"
    );
    // The upstairs place is not joined.
    assert_eq!(
        probe(&p, (512.0 + 2.5 / mpp, 512.0 - 1.5 / mpp)),
        [255, 255, 255]
    );
    let off = SpatialMapConfig {
        show_trail: false,
        ..c
    };
    let p = map.render([0.0, 0.0, Z], 0.0, &[], &trail, &off).unwrap();
    assert_eq!(probe(&p, (512.0, 512.0 + 3.0 / mpp)), [255, 255, 255]);
}

#[test]
fn the_agent_is_a_red_dot_at_the_centre_with_an_arrow_up() {
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let c = plain();
    let red = |q: [u8; 3]| q[0] > 180 && q[1] < 80 && q[2] < 80;
    for h in [0.0, 1.0, -2.0] {
        let p = map.render([0.3, -0.2, Z], h, &[], &[], &c).unwrap();
        assert!(red(probe(&p, (512.0, 512.0))));
        assert!(
            red(probe(&p, (512.0, 512.0 - 30.0))),
            "arrow up, heading {h}"
        );
        assert!(!red(probe(&p, (512.0, 512.0 + 30.0))));
    }
    // North-up, facing east: the arrow points right.
    let n = SpatialMapConfig {
        heading_up: false,
        ..c
    };
    let p = map
        .render([0.0, 0.0, Z], std::f64::consts::FRAC_PI_2, &[], &[], &n)
        .unwrap();
    assert!(red(probe(&p, (512.0 + 30.0, 512.0))));
    assert!(!red(probe(&p, (512.0, 512.0 - 30.0))));
}

#[test]
fn room_labels_are_written_inside_rooms() {
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let with = SpatialMapConfig {
        background: Background::None,
        ..SpatialMapConfig::default()
    };
    let a = [0.0, 0.0, Z];
    let p = map.render(a, 0.0, &[], &[], &with).unwrap();
    let mpp = with.metres_per_pixel() as f32;
    // Dark ink near the bedroom's centroid (4, 0) and none without labels.
    let (cx, cy) = (512.0 + 4.0 / mpp, 512.0);
    let inked = |p: &Pixmap| {
        (-20..20).any(|dy| (-60..60).any(|dx| pixel(p, cx + dx as f32, cy + dy as f32)[0] < 100))
    };
    assert!(inked(&p));
    let p = map.render(a, 0.0, &[], &[], &plain()).unwrap();
    assert!(!inked(&p));
}

#[test]
fn rendering_is_deterministic() {
    let cand = [(1, [0.0, 2.0, Z]), (2, [4.0, 0.5, Z])];
    let trail = [[0.0, -3.0, Z], [0.0, -1.0, Z]];
    let c = SpatialMapConfig::default();
    let a = SpatialMap::new(&ssg(), None).unwrap();
    let b = SpatialMap::new(&ssg(), None).unwrap();
    let x = a.render([0.1, 0.2, Z], 0.7, &cand, &trail, &c).unwrap();
    let y = b.render([0.1, 0.2, Z], 0.7, &cand, &trail, &c).unwrap();
    assert_eq!(x.data(), y.data());
    let (w, h, rgb) = a.render_rgb([0.1, 0.2, Z], 0.7, &cand, &trail, &c).unwrap();
    assert_eq!((w, h), (1024, 1024));
    assert_eq!(rgb.len(), 1024 * 1024 * 3);
    let first = x.pixel(0, 0).unwrap().demultiply();
    assert_eq!(&rgb[..3], &[first.red(), first.green(), first.blue()]);
}

#[test]
fn bad_input_is_an_error() {
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let ok = SpatialMapConfig::default();
    let a = [0.0, 0.0, Z];
    let is_config = |r: Result<Pixmap, EnvError>| matches!(r, Err(EnvError::Config(_)));
    for c in [
        SpatialMapConfig { size_px: 0, ..ok },
        SpatialMapConfig {
            size_px: 100_000,
            ..ok
        },
        SpatialMapConfig { radius: 0.0, ..ok },
        SpatialMapConfig { radius: -1.0, ..ok },
        SpatialMapConfig {
            radius: f64::NAN,
            ..ok
        },
        SpatialMapConfig {
            radius: f64::INFINITY,
            ..ok
        },
    ] {
        assert!(is_config(map.render(a, 0.0, &[], &[], &c)), "{c:?}");
        assert!(try_map_text(&ssg(), a, 0.0, &[], &c).is_err());
        assert!(map_text(&ssg(), a, 0.0, &[], &c).starts_with("Spatial map unavailable"));
    }
    assert!(is_config(map.render(
        [f64::NAN, 0.0, Z],
        0.0,
        &[],
        &[],
        &ok
    )));
    assert!(is_config(map.render(
        [0.0, 0.0, f64::INFINITY],
        0.0,
        &[],
        &[],
        &ok
    )));
    assert!(is_config(map.render(a, f64::NAN, &[], &[], &ok)));
    assert!(is_config(map.render(
        a,
        0.0,
        &[(1, [f64::NAN, 0.0, Z])],
        &[],
        &ok
    )));
    assert!(is_config(map.render(
        a,
        0.0,
        &[],
        &[[0.0, f64::NAN, Z]],
        &ok
    )));
    assert!(try_map_text(&ssg(), [f64::NAN, 0.0, Z], 0.0, &[], &ok).is_err());
    // Extreme but valid scales and far-away symbols draw without failing.
    let far = [(1, [1e7, -1e7, Z]), (2, [0.0, 2.0, Z])];
    for radius in [1e-6, 1e6] {
        let c = SpatialMapConfig { radius, ..ok };
        assert!(map.render(a, 0.3, &far, &[[1e8, 0.0, Z], a], &c).is_ok());
    }
    // A graph with no floors draws an empty map rather than failing.
    let empty = Ssg::new("empty", Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let m = SpatialMap::new(&empty, None).unwrap();
    assert!(m.render(a, 0.0, &[], &[], &ok).is_ok());
    assert!(map_text(&empty, a, 0.0, &[], &ok).contains("no floors"));
}

#[test]
fn sectors_follow_the_heading() {
    let a = [0.0, 0.0, Z];
    let at = |x: f64, y: f64| [x, y, Z];
    assert_eq!(sector(a, 0.0, at(0.0, 1.0)), "front");
    assert_eq!(sector(a, 0.0, at(1.0, 1.0)), "front-right");
    assert_eq!(sector(a, 0.0, at(1.0, 0.0)), "right");
    assert_eq!(sector(a, 0.0, at(1.0, -1.0)), "rear-right");
    assert_eq!(sector(a, 0.0, at(0.0, -1.0)), "rear");
    assert_eq!(sector(a, 0.0, at(-1.0, -1.0)), "rear-left");
    assert_eq!(sector(a, 0.0, at(-1.0, 0.0)), "left");
    assert_eq!(sector(a, 0.0, at(-1.0, 1.0)), "front-left");
    // ±22.5° bounds the front sector.
    assert_eq!(sector(a, 0.0, at(0.4, 1.0)), "front");
    assert_eq!(sector(a, 0.0, at(0.42, 1.0)), "front-right");
    let h = std::f64::consts::FRAC_PI_2;
    assert_eq!(sector(a, h, at(1.0, 0.0)), "front");
    assert_eq!(sector(a, h, at(0.0, 1.0)), "left");
    assert_eq!(sector(a, h, at(0.0, -1.0)), "right");
}

#[test]
fn map_text_names_sectors_distances_and_rooms() {
    let g = ssg();
    let c = SpatialMapConfig::default();
    let a = [0.0, 0.0, Z];
    let cands = [(5, [4.0, 0.0, Z]), (9, [0.0, 2.0, Z])];
    let t = map_text(&g, a, 0.0, &cands, &c);
    println!("{t}");
    assert!(
        t.starts_with("Spatial map of floor 0 (radius 7.7 m): you are in the kitchen (room 0).")
    );
    // The agent's own room has no direction or distance.
    assert!(t.contains("- kitchen (room 0): you are here\n"), "{t}");
    assert!(!t.contains("0.0 m (you are here)"), "{t}");
    assert!(t.contains("- bedroom (room 1): right, 3.0 m\n"), "{t}");
    // The bathroom's nearest corner is (-2, 2): 2.83 m away; its centroid (-3, 3) front-left.
    assert!(
        t.contains("- bathroom (room 2): front-left, 2.8 m\n"),
        "{t}"
    );
    assert!(!t.contains("garage"), "{t}");
    assert!(t.contains("- 5: right, 4.0 m, bedroom (room 1)\n"), "{t}");
    assert!(t.contains("- 9: front, 2.0 m, no room\n"), "{t}");
    // Rooms are listed nearest first.
    let k = t.find("kitchen (room 0):").unwrap();
    let b = t.find("bedroom (room 1):").unwrap();
    let w = t.find("bathroom (room 2):").unwrap();
    assert!(k < w && w < b);

    // Facing +x, the bedroom is ahead and the bathroom behind on the left.
    let t = map_text(&g, a, std::f64::consts::FRAC_PI_2, &cands, &c);
    assert!(t.contains("- bedroom (room 1): front, 3.0 m\n"), "{t}");
    assert!(t.contains("- bathroom (room 2): rear-left, 2.8 m\n"), "{t}");
    assert!(t.contains("- 5: front, 4.0 m, bedroom (room 1)\n"), "{t}");
    assert!(t.contains("- 9: left, 2.0 m, no room\n"), "{t}");

    // A small radius leaves the far rooms out.
    let small = SpatialMapConfig { radius: 2.9, ..c };
    let t = map_text(&g, a, 0.0, &[], &small);
    assert!(
        t.contains("bathroom (room 2)") && !t.contains("bedroom"),
        "{t}"
    );
    assert!(t.contains("Candidates:\n- none\n"), "{t}");

    // Upstairs: the garage only, and a candidate downstairs says so.
    let t = map_text(&g, [0.0, 0.0, 4.5], 0.0, &[(1, [4.0, 0.0, Z])], &c);
    assert!(t.contains("you are in the garage (room 3)"), "{t}");
    assert!(!t.contains("kitchen (room 0):"), "{t}");
    assert!(
        t.contains("- 1: right, 4.0 m, bedroom (room 1) on floor 0\n"),
        "{t}"
    );
}

/// The map of a house, its cloud, the agent's position and heading, candidates and trail.
type House = (
    SpatialMap,
    PointCloud,
    [f64; 3],
    f64,
    Vec<(usize, [f64; 3])>,
    Vec<[f64; 3]>,
);

/// A real procedural house: the cloud of its pre-exploration, the agent at its best-connected
/// viewpoint facing its neighbour most nearly east or west, its neighbours as candidates, the path from the
/// farthest viewpoint of its floor as the trail.
fn house_map() -> House {
    let scene = generate(3, &HouseConfig::default()).unwrap();
    let g = &scene.graph;
    let positions: Vec<[f64; 3]> = g.viewpoints().iter().map(|v| v.position).collect();
    let cloud = explore(
        &scene.mesh,
        &positions,
        &ExplorationConfig {
            points: 100_000,
            ..ExplorationConfig::default()
        },
    )
    .unwrap();
    let ssg = Ssg::from_ground_truth(&scene.ground_truth);
    let map = SpatialMap::new(&ssg, Some(&cloud)).unwrap();
    let agent_vp = (0..g.len())
        .max_by_key(|&i| (g.neighbours(i).len(), std::cmp::Reverse(i)))
        .unwrap();
    let agent = positions[agent_vp];
    let edges = g.neighbours(agent_vp);
    // Face the neighbour most nearly east or west, so the heading-up map is visibly turned.
    let heading = edges
        .iter()
        .map(|e| e.heading)
        .max_by(|a, b| a.sin().abs().total_cmp(&b.sin().abs()))
        .unwrap();
    let candidates: Vec<(usize, [f64; 3])> = edges
        .iter()
        .enumerate()
        .map(|(k, e)| (k + 1, positions[e.to]))
        .collect();
    let far = (0..g.len())
        .filter(|&i| ssg.floor_at(positions[i][2]) == ssg.floor_at(agent[2]))
        .max_by(|&i, &j| {
            g.shortest_distance(i, agent_vp)
                .total_cmp(&g.shortest_distance(j, agent_vp))
        })
        .unwrap();
    let trail: Vec<[f64; 3]> = g
        .shortest_path(far, agent_vp)
        .unwrap_or_default()
        .iter()
        .map(|&i| positions[i])
        .collect();
    (map, cloud, agent, heading, candidates, trail)
}

#[test]
fn a_procedural_house_renders_to_a_png() {
    let (map, cloud, agent, heading, candidates, trail) = house_map();
    let floor = map.ssg().floor_at(agent[2]).unwrap();
    assert!(
        map.occupied_cells()[floor] > 1000,
        "{:?}",
        map.occupied_cells()
    );
    let c = SpatialMapConfig::default();
    let p = map.render(agent, heading, &candidates, &trail, &c).unwrap();
    p.save_png("/tmp/spatial_map.png").unwrap();
    let north = SpatialMapConfig {
        heading_up: false,
        ..c
    };
    map.render(agent, heading, &candidates, &trail, &north)
        .unwrap()
        .save_png("/tmp/spatial_map_north_up.png")
        .unwrap();
    // Walls below door height only: the door gaps stay open.
    let low = SpatialMap::with_band(map.ssg(), Some(&cloud), 0.3, 1.8).unwrap();
    low.render(agent, heading, &candidates, &trail, &c)
        .unwrap()
        .save_png("/tmp/spatial_map_doors.png")
        .unwrap();
    assert!(SpatialMap::with_band(map.ssg(), None, 1.0, 0.5).is_err());
    assert!(SpatialMap::with_band(map.ssg(), None, f64::NAN, 2.0).is_err());
    for radius in [3.84, 11.52] {
        let c = SpatialMapConfig { radius, ..c };
        map.render(agent, heading, &candidates, &trail, &c)
            .unwrap()
            .save_png(format!("/tmp/spatial_map_{radius}.png"))
            .unwrap();
    }
    let dark = p
        .pixels()
        .iter()
        .filter(|q| q.red() < 80 && q.green() < 80 && q.blue() < 80)
        .count();
    assert!(dark > 2000, "only {dark} wall pixels");
    // Every candidate is drawn where to_pixel says.
    for (_, q) in &candidates {
        let (x, y) = to_pixel(agent, heading, *q, &c);
        if (0.0..1024.0).contains(&x) && (0.0..1024.0).contains(&y) {
            assert_eq!(probe(&p, (x, y)), CYAN);
        }
    }
    let t = map_text(map.ssg(), agent, heading, &candidates, &c);
    println!("{t}");
    assert!(t.contains("you are in the "), "{t}");
    for (n, _) in &candidates {
        assert!(t.contains(&format!("- {n}: ")), "{t}");
    }
}

#[test]
#[ignore = "timing: run with --release -- --ignored --nocapture"]
fn render_timing() {
    let (map, cloud, agent, heading, candidates, trail) = house_map();
    let c = SpatialMapConfig::default();
    let n = 50;
    let t = std::time::Instant::now();
    for k in 0..n {
        let h = heading + k as f64 * 0.1;
        std::hint::black_box(map.render(agent, h, &candidates, &trail, &c).unwrap());
    }
    let mean = t.elapsed().as_secs_f64() / n as f64;
    let t = std::time::Instant::now();
    for k in 0..n {
        let h = heading + k as f64 * 0.1;
        std::hint::black_box(map.render_rgb(agent, h, &candidates, &trail, &c).unwrap());
    }
    let mean_rgb = t.elapsed().as_secs_f64() / n as f64;
    let t = std::time::Instant::now();
    let built = SpatialMap::new(map.ssg(), Some(&cloud)).unwrap();
    let build = t.elapsed().as_secs_f64();
    std::hint::black_box(built);
    println!(
        "spatial map 1024 px: render {:.2} ms, render_rgb {:.2} ms (mean of {n}); \
         SpatialMap::new {:.1} ms for {} points",
        mean * 1e3,
        mean_rgb * 1e3,
        build * 1e3,
        cloud.positions.len()
    );
}

/// Checks the labels a map placed: none overlaps another, none covers a candidate's line, dot
/// or the agent (recomputed here from `to_pixel`, not taken from the placer), and every one
/// lies inside the picture. Returns the room labels and the legend's box.
fn check_labels(
    placer: &LabelPlacer,
    agent: [f64; 3],
    heading: f64,
    candidates: &[(usize, [f64; 3])],
    c: &SpatialMapConfig,
) -> (Vec<PxBox>, Option<PxBox>) {
    let s = c.size_px as f32 / 1024.0;
    let centre = to_pixel(agent, heading, agent, c);
    let placed = placer.placed();
    for (i, (ka, a)) in placed.iter().enumerate() {
        assert!(a.within(c.size_px, c.size_px), "{ka:?} {a:?} outside");
        for (kb, b) in &placed[i + 1..] {
            assert!(!a.overlaps(b), "{ka:?} {a:?} overlaps {kb:?} {b:?}");
        }
        if *ka == LabelKind::Legend {
            continue;
        }
        assert!(
            !a.overlaps(&PxBox::around(centre.0, centre.1, 11.0 * s)),
            "{a:?} covers the agent"
        );
        for (n, p) in candidates {
            let q = to_pixel(agent, heading, *p, c);
            let line = Stroke {
                a: centre,
                b: q,
                half_width: 1.25 * s,
            };
            assert!(
                !a.crosses(&line),
                "{ka:?} {a:?} crosses candidate {n}'s line"
            );
            assert!(
                !a.overlaps(&PxBox::around(q.0, q.1, 10.0 * s)),
                "{a:?} covers candidate {n}"
            );
        }
    }
    let rooms = placed
        .iter()
        .filter(|(k, _)| *k == LabelKind::Room)
        .map(|(_, b)| *b)
        .collect();
    let legend = placed
        .iter()
        .find(|(k, _)| *k == LabelKind::Legend)
        .map(|(_, b)| *b);
    (rooms, legend)
}

#[test]
fn room_labels_of_a_house_map_cover_no_line_no_symbol_and_no_other_label() {
    let (map, _, agent, heading, candidates, trail) = house_map();
    let c = SpatialMapConfig::default();
    let mut labelled = 0;
    // Turning in place sweeps the candidate lines across the rooms.
    for k in 0..12 {
        let h = heading + k as f64 * std::f64::consts::PI / 6.0;
        let (_, placer) = map
            .render_labelled(agent, h, &candidates, &trail, &c)
            .unwrap();
        let (rooms, legend) = check_labels(&placer, agent, h, &candidates, &c);
        assert!(legend.is_some(), "heading {h}: no legend");
        labelled += rooms.len();
    }
    assert!(labelled >= 12, "only {labelled} room labels in 12 maps");
}

#[test]
fn the_agents_room_is_labelled_even_where_a_line_crosses_its_centre() {
    // A candidate straight through the kitchen's centre, as in the README's picture where
    // the line to candidate 2 crossed "hallway".
    let map = SpatialMap::new(&ssg(), None).unwrap();
    let c = SpatialMapConfig {
        background: Background::None,
        ..SpatialMapConfig::default()
    };
    let a = [0.8, 0.0, Z];
    let cands = [(1, [-0.9, 0.0, Z]), (2, [-0.9, 0.4, Z])];
    let (p, placer) = map.render_labelled(a, 0.0, &cands, &[], &c).unwrap();
    let (rooms, _) = check_labels(&placer, a, 0.0, &cands, &c);
    // The kitchen (2 m wide, centred at the origin) keeps a label, off the lines.
    let kitchen = rooms.iter().find(|b| {
        let (x0, y0) = to_pixel(a, 0.0, [-1.0, 1.0, Z], &c);
        let (x1, y1) = to_pixel(a, 0.0, [1.0, -1.0, Z], &c);
        b.x0 as f32 >= x0 && (b.x1 as f32) <= x1 && b.y0 as f32 >= y0 && (b.y1 as f32) <= y1
    });
    let b = kitchen.expect("the kitchen is labelled");
    let ink = (b.y0..b.y1)
        .flat_map(|y| (b.x0..b.x1).map(move |x| (x, y)))
        .filter(|&(x, y)| is_ink(pixel(&p, x as f32, y as f32)))
        .count();
    assert!(ink > 20, "{ink} ink pixels in the kitchen's label");
}

#[test]
fn the_map_has_a_legend_of_its_marks() {
    let (map, _, agent, heading, candidates, trail) = house_map();
    let c = SpatialMapConfig::default();
    let (p, placer) = map
        .render_labelled(agent, heading, &candidates, &trail, &c)
        .unwrap();
    let (_, legend) = check_labels(&placer, agent, heading, &candidates, &c);
    let b = legend.expect("a legend");
    let colours: Vec<[u8; 3]> = (b.y0..b.y1)
        .flat_map(|y| (b.x0..b.x1).map(move |x| (x, y)))
        .map(|(x, y)| pixel(&p, x as f32, y as f32))
        .collect();
    let has = |c: [u8; 3]| colours.contains(&c);
    // The agent's red, the candidates' cyan, the trail's orange over white, the walls' grey
    // and text ink.
    assert!(has([220, 30, 30]), "no agent key");
    assert!(has(CYAN), "no candidate key");
    assert!(
        colours
            .iter()
            .any(|q| q[0] > 240 && q[1] > 130 && q[1] < 160 && q[2] < 60),
        "no trail key"
    );
    assert!(has([45, 45, 52]), "no wall key");
    assert!(colours.iter().filter(|&&q| is_ink(q)).count() > 200);
    // Without it, the same corner shows the map.
    let off = SpatialMapConfig {
        show_legend: false,
        ..c
    };
    let (q, placer) = map
        .render_labelled(agent, heading, &candidates, &trail, &off)
        .unwrap();
    assert!(placer.placed().iter().all(|(k, _)| *k != LabelKind::Legend));
    assert_ne!(p.data(), q.data());
}

/// The map of a real scan as the observer builds it: the scan graph's rooms (overlapping
/// convex hulls), its edges as routes and its objects as dots.
#[test]
fn real_scan_maps_keep_labels_apart_and_hulls_readable() {
    use spatialnav_scenes::sources::reverie_bbox::Sightings;
    use spatialnav_scenes::ssg::mp3d_scan::{ScanGraph, ScanGraphConfig};
    use spatialnav_scenes::ssg::room_types::NaiveBayesRooms;
    const BBOX: &str = "reverie/BBox_val_unseen_scans.json";
    let Some(dir) = spatialnav_scenes::data_dir_for_test("real-scan spatial maps", &[BBOX]) else {
        return;
    };
    let sightings = Sightings::read(&dir.join(BBOX)).unwrap();
    let graphs = spatialnav_scenes::NavGraphSet::in_data_dir(&dir);
    let c = SpatialMapConfig::default();
    let mut scans: Vec<&String> = sightings.scans.keys().collect();
    scans.sort();
    let mut maps = 0;
    for scan in scans.into_iter().take(4) {
        let graph = graphs.get(scan).unwrap();
        let built = ScanGraph::build(
            &graph,
            &sightings.scans[scan],
            NaiveBayesRooms::default_model(),
            &ScanGraphConfig::default(),
        )
        .unwrap();
        let routes: Vec<(usize, [f64; 2], [f64; 2])> = (0..graph.len())
            .flat_map(|a| {
                let (built, graph) = (&built, &graph);
                graph.neighbours(a).iter().filter_map(move |e| {
                    let (p, q) = (graph.viewpoint(a).position, graph.viewpoint(e.to).position);
                    let f = built.viewpoint_floor[a];
                    (a < e.to && f == built.viewpoint_floor[e.to]).then_some((
                        f,
                        [p[0], p[1]],
                        [q[0], q[1]],
                    ))
                })
            })
            .collect();
        let map = SpatialMap::new(&built.ssg, None)
            .unwrap()
            .with_routes(routes)
            .with_object_marks();
        for v in (0..graph.len()).step_by((graph.len() / 5).max(1)) {
            let agent = graph.viewpoint(v).position;
            let cands: Vec<(usize, [f64; 3])> = graph
                .neighbours(v)
                .iter()
                .enumerate()
                .map(|(k, e)| (k + 1, graph.viewpoint(e.to).position))
                .collect();
            let heading = graph.neighbours(v).first().map_or(0.0, |e| e.heading);
            let (p, placer) = map
                .render_labelled(agent, heading, &cands, &[], &c)
                .unwrap();
            check_labels(&placer, agent, heading, &cands, &c);
            if maps == 0 {
                p.save_png(std::env::temp_dir().join("spatial_map_real_scan.png"))
                    .unwrap();
            }
            maps += 1;
        }
    }
    assert!(maps > 0);
}
