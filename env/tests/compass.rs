//! The compass image, the view sequence and the text panorama against hand-built scenes.

mod common;

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use spatialnav_env::observe::compass::{
    compass_image, compass_image_rgb, compose_compass, panorama_objects, text_panorama,
    view_sequence, CompassSize, DIRECTIONS, GRID,
};
use spatialnav_env::observe::object_names::{ObjectNamer, ObjectNames};
use spatialnav_env::render::raster::Rasteriser;
use spatialnav_env::EnvError;
use spatialnav_scenes::geometry::Obb;
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::TriMesh;

use common::{push_cube, surface};
use tiny_skia::Pixmap;

/// Eight distinct colours, one per direction.
const COLOURS: [[u8; 3]; 8] = [
    [220, 30, 30],  // red
    [30, 200, 30],  // green
    [30, 30, 220],  // blue
    [220, 220, 30], // yellow
    [220, 30, 220], // magenta
    [30, 220, 220], // cyan
    [240, 140, 20], // orange
    [120, 40, 200], // purple
];

/// A point `distance` m from the origin, `angle` radians right of +y, at height 0.
fn around(angle: f64, distance: f64) -> [f64; 3] {
    [distance * angle.sin(), distance * angle.cos(), 0.0]
}

/// The pixel colour of a pixmap (opaque).
fn pixel(p: &Pixmap, x: u32, y: u32) -> [u8; 3] {
    let c = p.pixel(x, y).unwrap();
    [c.red(), c.green(), c.blue()]
}

/// The centre pixel of grid cell `(row, col)`.
fn tile_centre(size: CompassSize, row: usize, col: usize) -> (u32, u32) {
    let b = size.tile_bounds();
    ((b[col] + b[col + 1]) / 2, (b[row] + b[row + 1]) / 2)
}

/// The index of the palette colour with the closest chromaticity (shading scales colours),
/// with the distance.
fn classify(c: [u8; 3]) -> (usize, f64) {
    let chroma = |c: [u8; 3]| {
        let s = (c[0] as f64 + c[1] as f64 + c[2] as f64).max(1.0);
        [c[0] as f64 / s, c[1] as f64 / s, c[2] as f64 / s]
    };
    let a = chroma(c);
    COLOURS
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let b = chroma(p);
            let d = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
            (i, d)
        })
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .unwrap()
}

/// The grid cell of view `k`.
fn cell_of(k: usize) -> (usize, usize) {
    for (r, row) in GRID.iter().enumerate() {
        for (c, cell) in row.iter().enumerate() {
            if *cell == Some(k) {
                return (r, c);
            }
        }
    }
    panic!("view {k} not in the grid");
}

fn one_box(angle: f64) -> Rasteriser {
    let mut mesh = TriMesh::new();
    push_cube(
        &mut mesh,
        around(angle, 3.0),
        0.5,
        surface(10, 1, COLOURS[0]),
    );
    Rasteriser::new(&mesh).unwrap()
}

/// Whether the centre of view `k`'s tile shows the red box.
fn tile_is_red(p: &Pixmap, size: CompassSize, k: usize) -> bool {
    let (r, c) = cell_of(k);
    let (x, y) = tile_centre(size, r, c);
    let (i, d) = classify(pixel(p, x, y));
    i == 0 && d < 0.05 && pixel(p, x, y) != [200, 200, 200]
}

#[test]
fn grid_order_is_the_documented_one() {
    assert_eq!(DIRECTIONS[0], "front");
    assert_eq!(DIRECTIONS[2], "right");
    assert_eq!(DIRECTIONS[4], "rear");
    assert_eq!(DIRECTIONS[6], "left");
    let names: Vec<Vec<&str>> = GRID
        .iter()
        .map(|row| {
            row.iter()
                .map(|c| c.map_or("compass", |k| DIRECTIONS[k]))
                .collect()
        })
        .collect();
    assert_eq!(
        names,
        [
            ["front-left", "front", "front-right"],
            ["left", "compass", "right"],
            ["rear-left", "rear", "rear-right"],
        ]
    );
}

#[test]
fn a_box_straight_ahead_is_in_the_front_tile_only() {
    let r = one_box(0.0);
    let size = CompassSize::S768;
    let p = compass_image(&r, [0.0; 3], 0.0, size).unwrap();
    assert!(tile_is_red(&p, size, 0), "front tile");
    for (k, name) in DIRECTIONS.iter().enumerate().skip(1) {
        assert!(!tile_is_red(&p, size, k), "{name} tile");
    }
}

#[test]
fn a_box_to_the_right_is_in_the_right_tile_and_turning_moves_it_to_the_front() {
    let r = one_box(FRAC_PI_2);
    let size = CompassSize::S512;
    let p = compass_image(&r, [0.0; 3], 0.0, size).unwrap();
    assert!(tile_is_red(&p, size, 2), "right tile");
    assert!(!tile_is_red(&p, size, 0), "front tile");
    let turned = compass_image(&r, [0.0; 3], FRAC_PI_2, size).unwrap();
    assert!(tile_is_red(&turned, size, 0), "front tile after turning");
    assert!(!tile_is_red(&turned, size, 2), "right tile after turning");
    // A full turn changes nothing; facing -y puts it on the left.
    let more = compass_image(&r, [0.0; 3], 4.0 * FRAC_PI_2, size).unwrap();
    assert!(tile_is_red(&more, size, 2), "a full turn changes nothing");
    let back = compass_image(&r, [0.0; 3], std::f64::consts::PI, size).unwrap();
    assert!(tile_is_red(&back, size, 6), "left tile when facing -y");
}

#[test]
fn eight_boxes_land_in_their_tiles_at_every_size() {
    let mut mesh = TriMesh::new();
    for (k, &colour) in COLOURS.iter().enumerate() {
        let at = around(k as f64 * FRAC_PI_4, 3.0);
        push_cube(&mut mesh, at, 0.45, surface(5, k as u32 + 1, colour));
    }
    let r = Rasteriser::new(&mesh).unwrap();
    for size in [
        CompassSize::S512,
        CompassSize::S768,
        CompassSize::S1024,
        CompassSize::S1536,
    ] {
        let p = compass_image(&r, [0.0; 3], 0.0, size).unwrap();
        assert_eq!((p.width(), p.height()), (size.pixels(), size.pixels()));
        for (k, name) in DIRECTIONS.iter().enumerate() {
            let (row, col) = cell_of(k);
            let (x, y) = tile_centre(size, row, col);
            let (i, d) = classify(pixel(&p, x, y));
            assert_eq!(i, k, "{size:?}: tile of {name} shows colour {i}");
            assert!(d < 0.05, "{size:?}: {name} colour off by {d}");
        }
    }
    // A heading of 45° shifts everything by one view.
    let size = CompassSize::S768;
    let p = compass_image(&r, [0.0; 3], FRAC_PI_4, size).unwrap();
    for k in 0..8 {
        let (row, col) = cell_of(k);
        let (x, y) = tile_centre(size, row, col);
        assert_eq!(classify(pixel(&p, x, y)).0, (k + 1) % 8);
    }
}

#[test]
fn sizes_and_tiles() {
    for (n, size) in [
        (512, CompassSize::S512),
        (768, CompassSize::S768),
        (1024, CompassSize::S1024),
        (1536, CompassSize::S1536),
    ] {
        assert_eq!(CompassSize::from_pixels(n).unwrap(), size);
        assert_eq!(CompassSize::try_from(n).unwrap(), size);
        assert_eq!(size.pixels(), n);
        let b = size.tile_bounds();
        assert_eq!((b[0], b[3]), (0, n));
        for i in 0..3 {
            let t = b[i + 1] - b[i];
            assert!(t.abs_diff((n as f64 / 3.0).round() as u32) <= 1);
            assert!(t <= size.view_side());
        }
    }
    assert_eq!(CompassSize::S512.tile_bounds(), [0, 171, 341, 512]);
    assert_eq!(CompassSize::S1024.tile_bounds(), [0, 341, 683, 1024]);
    for bad in [0, 256, 511, 513, 800, 2048] {
        assert!(matches!(
            CompassSize::from_pixels(bad),
            Err(EnvError::Config(_))
        ));
    }
    let r = one_box(0.0);
    let (w, h, rgb) = compass_image_rgb(&r, [0.0; 3], 0.0, CompassSize::S512).unwrap();
    assert_eq!((w, h, rgb.len()), (512, 512, 512 * 512 * 3));
}

#[test]
fn bad_inputs_are_errors() {
    let r = one_box(0.0);
    let views = view_sequence(&r, [0.0; 3], 0.0, 64).unwrap();
    assert_eq!(views.len(), 8);
    assert!(matches!(
        compose_compass(&views[..7], 0.0, CompassSize::S512),
        Err(EnvError::Config(_))
    ));
    assert!(compose_compass(&views, f64::NAN, CompassSize::S512).is_err());
    let mut broken = views.clone();
    broken[3].rgb.pop();
    assert!(compose_compass(&broken, 0.0, CompassSize::S512).is_err());
    assert!(compass_image(&r, [f64::NAN, 0.0, 0.0], 0.0, CompassSize::S512).is_err());
    assert!(view_sequence(&r, [0.0; 3], 0.0, 0).is_err());
    let mut no_depth = views.clone();
    no_depth[0].depth = None;
    assert!(text_panorama(&no_depth, &ObjectNamer::categories(), 1).is_err());
    // Small views are resampled into the tiles.
    let p = compose_compass(&views, 0.0, CompassSize::S512).unwrap();
    assert!(tile_is_red(&p, CompassSize::S512, 0));
}

#[test]
fn the_centre_tile_is_a_compass_with_a_north_marker() {
    let r = one_box(0.0);
    let size = CompassSize::S768;
    let b = size.tile_bounds();
    let red_centroid = |p: &Pixmap| {
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
        let (mut ink, mut light) = (0, 0);
        for y in b[1]..b[2] {
            for x in b[1]..b[2] {
                let c = pixel(p, x, y);
                if c[0] > 180 && c[1] < 80 && c[2] < 80 {
                    sx += x as f64 - (b[1] + b[2]) as f64 / 2.0;
                    sy += y as f64 - (b[1] + b[2]) as f64 / 2.0;
                    n += 1.0;
                }
                if c.iter().all(|&v| v < 100) {
                    ink += 1;
                }
                if c != [246, 244, 238] {
                    light += 1;
                }
            }
        }
        assert!(ink > 500, "dark ink pixels: {ink}");
        assert!(light > 5000, "non-background pixels: {light}");
        assert!(n > 20.0, "red pixels: {n}");
        (sx / n, sy / n)
    };
    // Facing north: the marker is at the top.
    let p = compass_image(&r, [0.0; 3], 0.0, size).unwrap();
    let (x, y) = red_centroid(&p);
    assert!(y < -50.0 && x.abs() < 10.0, "{x} {y}");
    // Facing east (+x): north is on the left.
    let p = compass_image(&r, [0.0; 3], FRAC_PI_2, size).unwrap();
    let (x, y) = red_centroid(&p);
    assert!(x < -50.0 && y.abs() < 10.0, "{x} {y}");
    // Facing south-west: north is rear-right.
    let p = compass_image(&r, [0.0; 3], -3.0 * FRAC_PI_4, size).unwrap();
    let (x, y) = red_centroid(&p);
    assert!(x > 30.0 && y > 30.0, "{x} {y}");
}

#[test]
fn images_are_deterministic() {
    let mut mesh = TriMesh::new();
    for k in 0..8 {
        let at = around(k as f64 * FRAC_PI_4 + 0.3, 2.0 + k as f64 * 0.4);
        push_cube(&mut mesh, at, 0.3, surface(3, k + 1, COLOURS[k as usize]));
    }
    let r = Rasteriser::new(&mesh).unwrap();
    let a = compass_image(&r, [0.1, -0.2, 0.3], 0.7, CompassSize::S768).unwrap();
    let b = compass_image(&r, [0.1, -0.2, 0.3], 0.7, CompassSize::S768).unwrap();
    assert!(a.data() == b.data());
    let views = view_sequence(&r, [0.1, -0.2, 0.3], 0.7, 256).unwrap();
    let c = compose_compass(&views, 0.7, CompassSize::S768).unwrap();
    assert!(
        a.data() == c.data(),
        "compass_image = compose(view_sequence)"
    );
}

#[test]
fn the_text_panorama_lists_objects_where_they_are() {
    let mut mesh = TriMesh::new();
    // A sofa straight ahead, front face 2.0 m away.
    mesh.push_box(
        &Obb::from_corners([-0.4, 2.0, -0.4], [0.4, 2.8, 0.4]),
        surface(10, 11, COLOURS[0]),
    );
    // A table to the right, front face 3.0 m away.
    mesh.push_box(
        &Obb::from_corners([3.0, -0.3, -0.3], [3.6, 0.3, 0.3]),
        surface(5, 12, COLOURS[1]),
    );
    // A chair further ahead, partly hidden behind the sofa.
    mesh.push_box(
        &Obb::from_corners([0.5, 4.0, -0.3], [1.1, 4.6, 0.5]),
        surface(3, 13, COLOURS[2]),
    );
    // A wall at the rear (structural, with an instance id: dropped).
    mesh.push_box(
        &Obb::from_corners([-3.0, -2.6, -1.5], [3.0, -2.5, 1.5]),
        surface(1, 14, COLOURS[3]),
    );
    // A plant unknown to the name table: named after its category.
    let plant = around(-3.0 * FRAC_PI_4, 2.5);
    push_cube(&mut mesh, plant, 0.25, surface(14, 15, COLOURS[4]));
    let r = Rasteriser::new(&mesh).unwrap();
    let views = view_sequence(&r, [0.0; 3], 0.0, 256).unwrap();
    let table = [(11u32, "sofa"), (12, "coffee table"), (13, "armchair")];
    let names = ObjectNamer::new(
        ObjectNames::Name,
        table.map(|(id, name)| (id, name.to_string())),
    );
    let objects = panorama_objects(&views, &names, 20).unwrap();
    let front = &objects[0];
    assert_eq!(front.len(), 2, "{front:?}");
    assert_eq!(
        (front[0].name.as_str(), front[1].name.as_str()),
        ("sofa", "armchair")
    );
    assert!(
        (front[0].distance - 2.0).abs() <= 0.1,
        "{}",
        front[0].distance
    );
    assert!(front[1].distance > 4.0 && front[1].distance < 4.6);
    let right = &objects[2];
    assert_eq!(right.len(), 1);
    assert_eq!(right[0].name, "coffee table");
    assert!(
        (right[0].distance - 3.0).abs() <= 0.1,
        "{}",
        right[0].distance
    );
    assert_eq!(objects[5].len(), 1);
    assert_eq!(objects[5][0].name, "plant");
    assert!((objects[5][0].distance - 2.25).abs() <= 0.1);
    for k in [1, 3, 4, 6, 7] {
        assert!(objects[k].is_empty(), "{}: {:?}", DIRECTIONS[k], objects[k]);
    }
    let text = text_panorama(&views, &names, 20).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 8);
    assert!(
        lines[0].starts_with("front: sofa (2.0 m), armchair (4."),
        "{text}"
    );
    assert_eq!(lines[1], "front-right: nothing");
    assert!(
        lines[2].starts_with("right: coffee table (3.0 m)"),
        "{text}"
    );
    assert_eq!(lines[4], "rear: nothing");
    assert!(lines[5].starts_with("rear-left: plant (2."), "{text}");
    // A high pixel threshold hides everything.
    let none = text_panorama(&views, &names, 1_000_000).unwrap();
    assert!(none.lines().all(|l| l.ends_with(": nothing")), "{none}");
    // Named by category, the same objects are called what their pixels are.
    let by_category = text_panorama(&views, &ObjectNamer::categories(), 20).unwrap();
    let lines: Vec<&str> = by_category.lines().collect();
    assert!(
        lines[0].starts_with("front: sofa (2.0 m), chair (4."),
        "{by_category}"
    );
    assert!(
        lines[2].starts_with("right: table (3.0 m)"),
        "{by_category}"
    );
}

#[test]
fn a_real_house_to_png() {
    let scene = generate(3, &HouseConfig::default()).unwrap();
    let r = Rasteriser::new(&scene.mesh).unwrap();
    let vp = &scene.graph.viewpoints()[0];
    let heading = 0.6;
    let p = compass_image(&r, vp.position, heading, CompassSize::S768).unwrap();
    assert_eq!(p.width(), 768);
    p.save_png("/tmp/compass.png").unwrap();
    compass_image(&r, vp.position, heading, CompassSize::S512)
        .unwrap()
        .save_png("/tmp/compass512.png")
        .unwrap();
    let views = view_sequence(&r, vp.position, heading, 256).unwrap();
    let names = ObjectNamer::of_ground_truth(ObjectNames::Name, &scene.ground_truth);
    let text = text_panorama(&views, &names, 30).unwrap();
    println!("{text}");
    assert_eq!(text.lines().count(), 8);
}

#[test]
#[ignore = "timing; run with --release -- --ignored --nocapture and RAYON_NUM_THREADS=1"]
fn timing() {
    let scene = generate(3, &HouseConfig::default()).unwrap();
    let r = Rasteriser::new(&scene.mesh).unwrap();
    let position = scene.graph.viewpoints()[0].position;
    let size = CompassSize::S768;
    let views = view_sequence(&r, position, 0.6, size.view_side()).unwrap();
    let n = 50;
    let t = std::time::Instant::now();
    for i in 0..n {
        std::hint::black_box(compose_compass(&views, 0.6 + i as f64 * 0.01, size).unwrap());
    }
    let compose = t.elapsed().as_secs_f64() / n as f64;
    let t = std::time::Instant::now();
    for i in 0..n {
        std::hint::black_box(compass_image(&r, position, 0.6 + i as f64 * 0.01, size).unwrap());
    }
    let whole = t.elapsed().as_secs_f64() / n as f64;
    println!(
        "compass 768: compose_compass {:.2} ms, whole compass_image {:.2} ms ({} triangles)",
        compose * 1e3,
        whole * 1e3,
        r.len()
    );
}
