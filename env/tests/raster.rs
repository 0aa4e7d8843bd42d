//! The egocentric rasteriser against geometry with known answers.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};

use spatialnav_env::render::raster::{Camera, Frame, Rasteriser, RenderOptions};
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::{Surface, TriMesh};

use common::{push_cube, surface};

const RED: [u8; 3] = [220, 20, 20];
const BLUE: [u8; 3] = [20, 20, 220];

fn flat() -> RenderOptions {
    RenderOptions {
        shading: false,
        fog_start: f64::INFINITY,
        fog_end: f64::INFINITY,
        ..RenderOptions::default()
    }
}

/// Centroid and count of the pixels whose instance is `instance`.
fn centroid(frame: &Frame, instance: u32) -> Option<([f64; 2], usize)> {
    let inst = frame.instance.as_ref().unwrap();
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
    for y in 0..frame.height {
        for x in 0..frame.width {
            if inst[frame.index(x, y).unwrap()] == instance {
                sx += x as f64 + 0.5;
                sy += y as f64 + 0.5;
                n += 1;
            }
        }
    }
    (n > 0).then(|| ([sx / n as f64, sy / n as f64], n))
}

fn camera(heading: f64, elevation: f64) -> Camera {
    Camera::new([0.0, 0.0, 0.0], heading, elevation)
}

#[test]
fn a_box_straight_ahead_is_centred_and_red() {
    let mut mesh = TriMesh::new();
    push_cube(&mut mesh, [0.0, 4.0, 0.0], 0.5, surface(5, 7, RED));
    let r = Rasteriser::new(&mesh).unwrap();
    let frame = r.render(&camera(0.0, 0.0), &flat()).unwrap();
    let ([cx, cy], n) = centroid(&frame, 7).expect("box visible");
    assert!(
        (cx - 128.0).abs() < 2.0 && (cy - 128.0).abs() < 2.0,
        "{cx} {cy}"
    );
    assert!(n > 1000, "{n} pixels");
    assert_eq!(frame.rgb_at(128, 128), Some(RED));
    assert_eq!(frame.rgb_at(0, 0), Some(flat().background));
    assert_eq!(
        frame.semantic.as_ref().unwrap()[frame.index(128, 128).unwrap()],
        5
    );
    assert_eq!(frame.semantic.as_ref().unwrap()[0], 0);
    assert_eq!(frame.instance.as_ref().unwrap()[0], 0);
    assert_eq!(frame.depth.as_ref().unwrap()[0], f32::INFINITY);
    // A face at 3.5 m spanning 1 m is 128 / 3.5 ≈ 36.6 px wide (focal 128 px).
    let side = (n as f64).sqrt();
    assert!((side - 128.0 / 3.5).abs() < 1.0, "{side}");
}

#[test]
fn heading_turns_right_towards_plus_x() {
    let mut mesh = TriMesh::new();
    push_cube(&mut mesh, [4.0, 0.0, 0.0], 0.5, surface(5, 1, RED));
    push_cube(&mut mesh, [0.0, 4.0, 0.0], 0.5, surface(6, 2, BLUE));
    let r = Rasteriser::new(&mesh).unwrap();
    let frame = r.render(&camera(FRAC_PI_2, 0.0), &flat()).unwrap();
    let ([cx, cy], _) = centroid(&frame, 1).expect("+x box visible");
    assert!(
        (cx - 128.0).abs() < 2.0 && (cy - 128.0).abs() < 2.0,
        "{cx} {cy}"
    );
    // The +y box is now 90° to the left: out of view or at the left edge.
    if let Some(([bx, _], _)) = centroid(&frame, 2) {
        assert!(bx < 20.0, "{bx}");
    }
    // At heading 0 the +x box is right of centre (here 90° right: out of view) …
    let frame = r.render(&camera(0.0, 0.0), &flat()).unwrap();
    if let Some(([ax, _], _)) = centroid(&frame, 1) {
        assert!(ax > 236.0, "{ax}");
    }
}

#[test]
fn a_box_to_the_right_appears_right_of_centre() {
    let mut mesh = TriMesh::new();
    push_cube(&mut mesh, [1.5, 4.0, 0.0], 0.3, surface(5, 3, RED));
    let r = Rasteriser::new(&mesh).unwrap();
    let frame = r.render(&camera(0.0, 0.0), &flat()).unwrap();
    let ([cx, cy], _) = centroid(&frame, 3).expect("visible");
    assert!(cx > 160.0, "{cx}");
    assert!((cy - 128.0).abs() < 2.0, "{cy}");
    // The projection of the centre of the front face agrees with Camera::project.
    let p = camera(0.0, 0.0).project([1.5, 3.7, 0.0]).unwrap();
    assert!((p[0] - (128.0 + 128.0 * 1.5 / 3.7)).abs() < 1e-9);
    assert!((p[1] - 128.0).abs() < 1e-9 && (p[2] - 3.7).abs() < 1e-12);
}

#[test]
fn looking_up_moves_a_box_below_the_centre() {
    let mut mesh = TriMesh::new();
    push_cube(&mut mesh, [0.0, 4.0, 0.0], 0.5, surface(5, 4, RED));
    let r = Rasteriser::new(&mesh).unwrap();
    let frame = r.render(&camera(0.0, 0.3), &flat()).unwrap();
    let ([cx, cy], _) = centroid(&frame, 4).expect("visible");
    assert!((cx - 128.0).abs() < 2.0, "{cx}");
    assert!(cy > 150.0, "{cy}");
    let frame = r.render(&camera(0.0, -0.3), &flat()).unwrap();
    let ([_, cy], _) = centroid(&frame, 4).expect("visible");
    assert!(cy < 106.0, "{cy}");
}

/// A wall across y = `y`, spanning x, z in ±`half`.
fn wall(y: f64, half: f64, s: Surface) -> TriMesh {
    let mut mesh = TriMesh::new();
    mesh.push_quad(
        [
            [-half, y, -half],
            [half, y, -half],
            [half, y, half],
            [-half, y, half],
        ],
        s,
    );
    mesh
}

#[test]
fn depth_of_a_wall_is_the_distance_along_the_view_axis() {
    let mesh = wall(3.0, 10.0, surface(1, 0, RED));
    let r = Rasteriser::new(&mesh).unwrap();
    let frame = r.render(&camera(0.0, 0.0), &flat()).unwrap();
    let depth = frame.depth.as_ref().unwrap();
    let centre = depth[frame.index(128, 128).unwrap()];
    assert!((centre - 3.0).abs() < 0.01, "{centre}");
    // Planar depth, not Euclidean: the same at the corners of the image.
    for (x, y) in [(0, 0), (255, 0), (0, 255), (255, 255), (40, 200)] {
        let d = depth[frame.index(x, y).unwrap()];
        assert!((d - 3.0).abs() < 0.01, "({x}, {y}): {d}");
    }
    // Turned by 30°, the centre ray meets the wall at 3 / cos 30°.
    let frame = r.render(&camera(PI / 6.0, 0.0), &flat()).unwrap();
    let d = frame.depth.as_ref().unwrap()[frame.index(128, 128).unwrap()];
    let want = 3.0 / (PI / 6.0).cos() as f32;
    assert!((d - want).abs() < 0.01, "{d} vs {want}");
}

#[test]
fn a_near_box_hides_a_far_box() {
    let mut mesh = TriMesh::new();
    // The far one first, so drawing order alone would get it wrong.
    push_cube(&mut mesh, [0.0, 6.0, 0.0], 0.5, surface(6, 2, BLUE));
    push_cube(&mut mesh, [0.0, 3.0, 0.0], 0.5, surface(5, 1, RED));
    let r = Rasteriser::new(&mesh).unwrap();
    let frame = r.render(&camera(0.0, 0.0), &flat()).unwrap();
    assert_eq!(frame.rgb_at(128, 128), Some(RED));
    let d = frame.depth.as_ref().unwrap()[frame.index(128, 128).unwrap()];
    assert!((d - 2.5).abs() < 0.01, "{d}");
    assert!(centroid(&frame, 2).is_none(), "the far box is hidden");
    // From behind (heading 180°, camera beyond the far box) the order flips.
    let back = Camera::new([0.0, 9.0, 0.0], PI, 0.0);
    let frame = r.render(&back, &flat()).unwrap();
    assert_eq!(frame.rgb_at(128, 128), Some(BLUE));
}

#[test]
fn a_wall_crossing_the_near_plane_is_clipped_not_dropped() {
    // A wall 0.2 m ahead, and a floor under the camera that reaches behind it.
    let mut mesh = wall(0.2, 3.0, surface(1, 9, RED));
    mesh.push_quad(
        [
            [-5.0, -5.0, -1.5],
            [5.0, -5.0, -1.5],
            [5.0, 5.0, -1.5],
            [-5.0, 5.0, -1.5],
        ],
        surface(2, 8, BLUE),
    );
    let r = Rasteriser::new(&mesh).unwrap();
    let frame = r.render(&camera(0.0, 0.0), &flat()).unwrap();
    let inst = frame.instance.as_ref().unwrap();
    assert!(inst.iter().all(|&i| i == 9), "the wall fills the image");
    // Looking down steeply, the wall (which crosses the near plane) and the floor both show.
    let frame = r.render(&camera(0.0, -1.2), &flat()).unwrap();
    let ([_, wy], _) = centroid(&frame, 9).expect("wall visible");
    let (_, floor) = centroid(&frame, 8).expect("floor visible");
    assert!(wy < 128.0 && floor > 1000, "{wy} {floor}");
    // A wall the camera stands beside (from behind the camera to far ahead) fills the right.
    let mut side = TriMesh::new();
    side.push_quad(
        [
            [0.3, -5.0, -2.0],
            [0.3, 5.0, -2.0],
            [0.3, 5.0, 2.0],
            [0.3, -5.0, 2.0],
        ],
        surface(1, 5, RED),
    );
    let frame = Rasteriser::new(&side)
        .unwrap()
        .render(&camera(0.0, 0.0), &flat())
        .unwrap();
    assert_eq!(frame.rgb_at(255, 128), Some(RED));
    assert_eq!(frame.rgb_at(200, 128), Some(RED));
    assert_eq!(frame.rgb_at(100, 128), Some(flat().background));
}

#[test]
fn shared_edges_cover_every_pixel_once() {
    // Two triangles of a quad filling the image: no gap along the diagonal.
    let mesh = wall(1.0, 5.0, surface(1, 3, RED));
    let frame = Rasteriser::new(&mesh)
        .unwrap()
        .render(
            &Camera {
                width: 97,
                height: 61,
                ..camera(0.0, 0.0)
            },
            &flat(),
        )
        .unwrap();
    assert!(frame.instance.unwrap().iter().all(|&i| i == 3));
}

#[test]
fn rendering_is_deterministic_and_options_are_respected() {
    let scene = generate(3, &HouseConfig::default()).unwrap();
    let r = Rasteriser::new(&scene.mesh).unwrap();
    let vp = scene.graph.viewpoints()[0].position;
    let options = RenderOptions::default();
    let a = r.render(&Camera::new(vp, 0.7, 0.1), &options).unwrap();
    let b = r.render(&Camera::new(vp, 0.7, 0.1), &options).unwrap();
    assert_eq!(a, b);
    let views = r.render_views(vp, 0.7, 0.1, 4, 256, &options).unwrap();
    assert_eq!(views.len(), 4);
    assert_eq!(views[0], a);
    let quiet = RenderOptions {
        depth: false,
        semantics: false,
        ..options
    };
    let c = r.render(&Camera::new(vp, 0.7, 0.1), &quiet).unwrap();
    assert!(c.depth.is_none() && c.semantic.is_none() && c.instance.is_none());
    assert_eq!(c.rgb, a.rgb);
}

#[test]
fn bad_cameras_and_options_are_errors() {
    let mesh = wall(3.0, 1.0, surface(1, 0, RED));
    let r = Rasteriser::new(&mesh).unwrap();
    let o = flat();
    let base = camera(0.0, 0.0);
    let bad = [
        Camera { width: 0, ..base },
        Camera { height: 0, ..base },
        Camera {
            width: 100_000,
            ..base
        },
        Camera {
            position: [f64::NAN, 0.0, 0.0],
            ..base
        },
        Camera {
            heading: f64::INFINITY,
            ..base
        },
        Camera {
            elevation: f64::NAN,
            ..base
        },
        Camera { hfov: 0.0, ..base },
        Camera { hfov: PI, ..base },
        Camera { hfov: -1.0, ..base },
        Camera {
            hfov: f64::NAN,
            ..base
        },
        Camera { near: 0.0, ..base },
        Camera {
            near: f64::NAN,
            ..base
        },
        Camera { far: 0.01, ..base },
    ];
    for c in bad {
        assert!(r.render(&c, &o).is_err(), "{c:?}");
    }
    assert!(r
        .render(
            &base,
            &RenderOptions {
                fog_start: 5.0,
                fog_end: 1.0,
                ..o
            }
        )
        .is_err());
    assert!(r
        .render(
            &base,
            &RenderOptions {
                fog_start: f64::NAN,
                ..o
            }
        )
        .is_err());
    assert!(r.render_views([0.0; 3], 0.0, 0.0, 0, 64, &o).is_err());
    assert!(r.render_views([0.0; 3], 0.0, 0.0, 4, 0, &o).is_err());
    let msg = r
        .render(&Camera { hfov: 4.0, ..base }, &o)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("hfov"), "{msg}");
    // An inconsistent mesh is an error too, not a panic.
    let mut broken = wall(3.0, 1.0, surface(1, 0, RED));
    broken.colours.pop();
    assert!(Rasteriser::new(&broken).is_err());
    // An empty mesh renders background.
    let empty = Rasteriser::new(&TriMesh::new()).unwrap();
    let frame = empty.render(&base, &o).unwrap();
    assert!(frame.rgb.chunks(3).all(|p| p == o.background));
}

#[test]
fn a_procedural_house_renders_from_a_viewpoint() {
    let scene = generate(7, &HouseConfig::default()).unwrap();
    let r = Rasteriser::new(&scene.mesh).unwrap();
    let vp = scene.graph.viewpoints()[0].position;
    let frames = r
        .render_views(vp, 0.0, 0.0, 4, 256, &RenderOptions::default())
        .unwrap();
    for f in &frames {
        let sem = f.semantic.as_ref().unwrap();
        let seen = sem.iter().filter(|&&s| s != 0).count();
        // Indoors, almost every pixel sees a wall, floor, ceiling or object.
        assert!(seen > sem.len() * 9 / 10, "{seen}");
        let depth = f.depth.as_ref().unwrap();
        assert!(depth.iter().all(|d| *d > 0.0));
    }
    // The four views side by side as one picture, for a look.
    let (w, h) = (256 * 4, 256);
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..256 {
        for f in &frames {
            rgb.extend_from_slice(&f.rgb[y * 256 * 3..(y + 1) * 256 * 3]);
        }
    }
    let mut ppm = format!("P6\n{w} {h}\n255\n").into_bytes();
    ppm.extend_from_slice(&rgb);
    let path = std::env::temp_dir().join("spatialnav_raster_house.ppm");
    std::fs::write(&path, ppm).unwrap();
    std::fs::write(
        std::env::temp_dir().join("spatialnav_raster_view0.ppm"),
        frames[0].to_ppm(),
    )
    .unwrap();
}

#[test]
#[ignore = "timing; run with --release -- --ignored --nocapture"]
fn timing_of_eight_views_of_a_three_floor_house() {
    let config = HouseConfig {
        floors: Some(3),
        ..HouseConfig::default()
    };
    let scene = generate(11, &config).unwrap();
    time_mesh(&scene, &scene.mesh);
    // The same house with every triangle cut into 25, for a mesh of a real scan's size.
    time_mesh(&scene, &scene.mesh.subdivided(5));
}

fn time_mesh(scene: &spatialnav_scenes::Scene, mesh: &TriMesh) {
    let t0 = std::time::Instant::now();
    let r = Rasteriser::new(mesh).unwrap();
    let build = t0.elapsed();
    let viewpoints = scene.graph.viewpoints();
    let full = RenderOptions::default();
    let plain = RenderOptions {
        shading: false,
        fog_start: f64::INFINITY,
        fog_end: f64::INFINITY,
        depth: false,
        semantics: false,
        ..full
    };
    println!(
        "rasteriser: {} triangles, {} viewpoints, build {build:?}, {} rayon threads",
        r.len(),
        viewpoints.len(),
        rayon::current_num_threads()
    );
    let culled = RenderOptions {
        cull_back_faces: true,
        ..full
    };
    for (name, options) in [
        ("all channels", full),
        ("all channels, back faces culled", culled),
        ("rgb only, flat", plain),
    ] {
        // Warm up, then time every viewpoint three times.
        r.render_views(viewpoints[0].position, 0.0, 0.0, 8, 256, &options)
            .unwrap();
        let mut times = Vec::new();
        for _ in 0..3 {
            for v in viewpoints {
                let t = std::time::Instant::now();
                r.render_views(v.position, 0.0, 0.0, 8, 256, &options)
                    .unwrap();
                times.push(t.elapsed());
            }
        }
        times.sort();
        report(name, &times);
        // The same, reusing the frames' buffers.
        let mut frames = Vec::new();
        let mut times = Vec::new();
        for _ in 0..3 {
            for v in viewpoints {
                let t = std::time::Instant::now();
                let camera = Camera {
                    width: 256,
                    height: 256,
                    ..Camera::new(v.position, 0.0, 0.0)
                };
                r.render_ring_into(&camera, 8, &options, &mut frames)
                    .unwrap();
                times.push(t.elapsed());
            }
        }
        times.sort();
        report(&format!("{name}, reused frames"), &times);
    }
}

fn report(name: &str, times: &[std::time::Duration]) {
    {
        println!(
            "render_views(8 × 256²), {name}: min {:?}, median {:?}, mean {:?}",
            times[0],
            times[times.len() / 2],
            times.iter().sum::<std::time::Duration>() / times.len() as u32
        );
    }
}

/// The colour `c` scaled by `factor`, then mixed with `fog` by `weight`, rounded.
fn shaded(c: [u8; 3], factor: f64, fog: [u8; 3], weight: f64) -> [f64; 3] {
    std::array::from_fn(|d| {
        let s = c[d] as f64 * factor;
        s + (fog[d] as f64 - s) * weight
    })
}

fn assert_colour_near(got: Option<[u8; 3]>, want: [f64; 3], what: &str) {
    let got = got.expect("pixel in the image");
    for d in 0..3 {
        assert!(
            (got[d] as f64 - want[d]).abs() <= 1.0,
            "{what}: {got:?} vs {want:?}"
        );
    }
}

#[test]
fn shading_follows_the_angle_between_ray_and_normal_and_fog_the_distance() {
    // A wall facing the camera 3 m ahead, filling the view.
    let mesh = wall(3.0, 10.0, surface(1, 1, RED));
    let r = Rasteriser::new(&mesh).unwrap();
    let cam = camera(0.0, 0.0);
    let shade_only = RenderOptions {
        fog_start: f64::INFINITY,
        fog_end: f64::INFINITY,
        ..RenderOptions::default()
    };
    let frame = r.render(&cam, &shade_only).unwrap();
    // At the centre the ray meets the wall head on: factor 0.6 + 0.4 = 1.
    assert_colour_near(frame.rgb_at(128, 128), shaded(RED, 1.0, RED, 0.0), "centre");
    // At pixel column 255 the ray (a, 0, 1) has a = 127.5/128: cos = 1/|ray|.
    let a: f64 = 127.5 / 128.0;
    let cos = 1.0 / (1.0 + a * a).sqrt();
    let edge = shaded(RED, 0.6 + 0.4 * cos, RED, 0.0);
    assert_colour_near(frame.rgb_at(255, 128), edge, "right edge");
    assert_colour_near(frame.rgb_at(0, 128), edge, "left edge");
    // Fog from 2 m to 4 m, no shading: at the centre the wall is 3 m away, half fogged; at
    // column 255 it is 3·|ray| ≈ 4.2 m away, fully fogged.
    let fog = [200, 210, 220];
    let fog_only = RenderOptions {
        shading: false,
        fog_start: 2.0,
        fog_end: 4.0,
        fog_colour: fog,
        ..RenderOptions::default()
    };
    let frame = r.render(&cam, &fog_only).unwrap();
    assert_colour_near(
        frame.rgb_at(128, 128),
        shaded(RED, 1.0, fog, 0.5),
        "centre fog",
    );
    assert_eq!(frame.rgb_at(255, 128), Some(fog));
    // Nearer than the fog's start, no fog at all.
    let near_fog = RenderOptions {
        fog_start: 3.5,
        fog_end: 9.0,
        ..fog_only
    };
    let frame = r.render(&cam, &near_fog).unwrap();
    assert_eq!(frame.rgb_at(128, 128), Some(RED));
}

#[test]
fn a_box_half_behind_a_wall_shows_exactly_its_uncovered_half() {
    // Occlusion culling may skip only what is hidden: the box's pixels right of the wall's
    // edge are exactly those it has without the wall.
    let mut with_wall = TriMesh::new();
    // A wall 2 m ahead covering the left half of the view (x < 0), drawn after the box.
    push_cube(&mut with_wall, [0.0, 5.0, 0.0], 1.0, surface(6, 2, BLUE));
    with_wall.push_quad(
        [
            [-3.0, 2.0, -3.0],
            [0.0, 2.0, -3.0],
            [0.0, 2.0, 3.0],
            [-3.0, 2.0, 3.0],
        ],
        surface(1, 1, RED),
    );
    let mut alone = TriMesh::new();
    push_cube(&mut alone, [0.0, 5.0, 0.0], 1.0, surface(6, 2, BLUE));
    for n in [1, 5] {
        let a = Rasteriser::new(&with_wall.subdivided(n)).unwrap();
        let b = Rasteriser::new(&alone.subdivided(n)).unwrap();
        let cam = camera(0.0, 0.0);
        let fa = a.render(&cam, &flat()).unwrap();
        let fb = b.render(&cam, &flat()).unwrap();
        let (ia, ib) = (fa.instance.as_ref().unwrap(), fb.instance.as_ref().unwrap());
        let mut seen = 0;
        for y in 0..256 {
            for x in 0..256 {
                let i = fa.index(x, y).unwrap();
                if x >= 128 {
                    assert_eq!(ia[i], ib[i], "subdivided {n}: pixel ({x}, {y})");
                    seen += usize::from(ia[i] == 2);
                } else if ib[i] == 2 {
                    assert_eq!(ia[i], 1, "subdivided {n}: the wall covers ({x}, {y})");
                }
            }
        }
        assert!(seen > 1000, "the box's right half shows: {seen} pixels");
    }
}

#[test]
fn a_subdivided_house_renders_as_the_original() {
    // The same surfaces cut into 25 times as many triangles: other clusters, small
    // triangles drawn by the box path, other occlusion culling; the same picture, up to
    // pixels on edges shared with rounding of the cut points.
    let scene = generate(1, &HouseConfig::default()).unwrap();
    let base = Rasteriser::new(&scene.mesh).unwrap();
    let fine = Rasteriser::new(&scene.mesh.subdivided(5)).unwrap();
    let options = RenderOptions::default();
    let (mut differ, mut total) = (0usize, 0usize);
    for (i, vp) in scene.graph.viewpoints().iter().enumerate().take(6) {
        for (k, side) in [256, 97].into_iter().enumerate() {
            let cam = Camera {
                width: side,
                height: side,
                ..Camera::new(vp.position, i as f64 * 1.3 + k as f64, 0.0)
            };
            let a = base.render(&cam, &options).unwrap();
            let b = fine.render(&cam, &options).unwrap();
            let (sa, sb) = (a.instance.as_ref().unwrap(), b.instance.as_ref().unwrap());
            differ += sa.iter().zip(sb).filter(|(x, y)| x != y).count();
            total += sa.len();
        }
    }
    assert!(
        differ * 1000 < total,
        "{differ} of {total} pixels see another object"
    );
}

#[test]
fn a_box_before_a_floor_and_a_far_wall_is_drawn_whole() {
    // The floor is drawn first (its nearest point is at the camera) and, with the far wall,
    // covers every tile under the box with something behind the box: nothing may cull it.
    let cube = |mesh: &mut TriMesh| push_cube(mesh, [0.3, 5.0, -0.5], 0.5, surface(6, 2, BLUE));
    let mut room = TriMesh::new();
    room.push_quad(
        [
            [-6.0, 0.0, -1.0],
            [6.0, 0.0, -1.0],
            [6.0, 9.0, -1.0],
            [-6.0, 9.0, -1.0],
        ],
        surface(2, 3, [90, 90, 90]),
    );
    room.append(&wall(9.0, 8.0, surface(1, 4, RED)));
    cube(&mut room);
    let mut alone = TriMesh::new();
    cube(&mut alone);
    for n in [1, 4] {
        let cam = camera(0.0, 0.0);
        // Which pixels show the box.
        let box_pixels = |mesh: &TriMesh| -> Vec<bool> {
            let frame = Rasteriser::new(&mesh.subdivided(n))
                .unwrap()
                .render(&cam, &flat())
                .unwrap();
            frame.instance.unwrap().iter().map(|&i| i == 2).collect()
        };
        let (box_a, box_b) = (box_pixels(&room), box_pixels(&alone));
        assert!(box_b.iter().filter(|&&b| b).count() > 500);
        assert!(box_a == box_b, "subdivided {n}: the box's pixels change");
    }
}

#[test]
fn a_wide_image_keeps_exact_corners_far_out_in_the_guard_band() {
    // Fixed-point corners grow with the image: at 8000 px a corner 3.9 half-widths right of
    // the centre (inside the guard band of 4, so not clipped) lies at 19,600 px, past 2²²
    // sub-pixel units. The wall's top edge rises along z = x/160 at 1 m: on screen, row
    // 50 - 25·x for x = (column + ½ - 4000)/4000, which only holds if that far corner is exact.
    let mut mesh = TriMesh::new();
    mesh.push_quad(
        [
            [-0.5, 1.0, -0.02],
            [3.9, 1.0, -0.02],
            [3.9, 1.0, 3.9 / 160.0],
            [-0.5, 1.0, -0.5 / 160.0],
        ],
        surface(1, 7, RED),
    );
    let r = Rasteriser::new(&mesh).unwrap();
    let cam = Camera {
        width: 8000,
        height: 100,
        ..camera(0.0, 0.0)
    };
    let frame = r.render(&cam, &flat()).unwrap();
    let background = Some(flat().background);
    // Column 7999: the edge at row 25; column 6000: at row 37.5.
    for (x, below, above) in [(7999, 30, 20), (6000, 40, 35)] {
        assert_eq!(frame.rgb_at(x, below), Some(RED), "({x}, {below})");
        assert_eq!(frame.rgb_at(x, above), background, "({x}, {above})");
    }
    assert_eq!(frame.rgb_at(1900, 60), background);
}

#[test]
fn every_pixel_sees_what_a_ray_through_its_centre_hits() {
    // An independent reference: parry's ray cast through each pixel centre. On a house cut
    // into 36 times as many triangles (slivers, triangles cut by the image border, every
    // path of the rasteriser), the object seen and its depth must agree but for pixels that
    // the rounding of corners to 1/256 px moves across an edge.
    let scene = generate(3, &HouseConfig::default()).unwrap();
    let mesh = scene.mesh.subdivided(6);
    let raster = Rasteriser::new(&mesh).unwrap();
    let caster = spatialnav_scenes::exploration::SceneRaycaster::new(&mesh).unwrap();
    // Drawn from both sides and with back faces culled: every surface of the house faces the
    // free space, so culling must change nothing the ray sees.
    for cull_back_faces in [false, true] {
        let options = RenderOptions {
            semantics: true,
            depth: true,
            cull_back_faces,
            ..flat()
        };
        rays_agree_with_pixels(&scene, &mesh, &raster, &caster, &options);
    }
}

fn rays_agree_with_pixels(
    scene: &spatialnav_scenes::Scene,
    mesh: &TriMesh,
    raster: &Rasteriser,
    caster: &spatialnav_scenes::exploration::SceneRaycaster,
    options: &RenderOptions,
) {
    let (mut other, mut far_off, mut total) = (0usize, 0usize, 0usize);
    for (i, vp) in scene.graph.viewpoints().iter().enumerate().take(4) {
        for (k, elevation) in [0.0, 0.5].into_iter().enumerate() {
            let cam = Camera {
                width: 96,
                height: 80,
                ..Camera::new(vp.position, i as f64 * 1.9 + k as f64, elevation)
            };
            let frame = raster.render(&cam, options).unwrap();
            let [right, up, forward] = cam.axes();
            let focal = cam.focal();
            let origin = cam.position.map(|v| v as f32);
            for y in 0..cam.height {
                for x in 0..cam.width {
                    let a = (x as f64 + 0.5 - cam.width as f64 / 2.0) / focal;
                    let b = -(y as f64 + 0.5 - cam.height as f64 / 2.0) / focal;
                    let dir: [f32; 3] =
                        std::array::from_fn(|d| (a * right[d] + b * up[d] + forward[d]) as f32);
                    let at = frame.index(x, y).unwrap();
                    let seen = frame.instance.as_ref().unwrap()[at];
                    let depth = frame.depth.as_ref().unwrap()[at];
                    total += 1;
                    match caster.cast(origin, dir, 100.0) {
                        Some(hit) => {
                            let ray_len = (1.0 + a * a + b * b).sqrt() as f32;
                            if mesh.instances[hit.triangle] != seen {
                                other += 1;
                            } else if (hit.distance / ray_len - depth).abs() > 1e-3 * depth {
                                far_off += 1;
                            }
                        }
                        None => other += usize::from(depth.is_finite()),
                    }
                }
            }
        }
    }
    let cull = options.cull_back_faces;
    assert!(
        other * 2000 < total,
        "{other} of {total} pixels see another object than the ray (culling {cull})"
    );
    assert_eq!(
        far_off, 0,
        "pixels seeing the ray's object at another depth (culling {cull})"
    );
}

/// A quad at `y = 3` before a camera at the origin looking along +y, counter-clockwise seen
/// from the camera (facing it) or, `reversed`, from behind.
fn facing_quad(reversed: bool) -> TriMesh {
    let mut corners = [
        [-1.0, 3.0, -1.0],
        [1.0, 3.0, -1.0],
        [1.0, 3.0, 1.0],
        [-1.0, 3.0, 1.0],
    ];
    if reversed {
        corners.reverse();
    }
    let mut mesh = TriMesh::new();
    mesh.push_quad(corners, surface(1, 7, RED));
    mesh
}

#[test]
fn back_faces_are_skipped_only_when_culling_is_asked_for() {
    let cam = Camera {
        width: 64,
        height: 64,
        ..camera(0.0, 0.0)
    };
    let cull = RenderOptions {
        cull_back_faces: true,
        ..flat()
    };
    let seen = |mesh: &TriMesh, options: &RenderOptions| -> usize {
        let frame = Rasteriser::new(mesh)
            .unwrap()
            .render(&cam, options)
            .unwrap();
        frame.instance.unwrap().iter().filter(|&&i| i == 7).count()
    };
    let (front, back) = (facing_quad(false), facing_quad(true));
    // The quad spans a third of the view each way: about 21² pixels.
    let full = seen(&front, &flat());
    assert!((400..=560).contains(&full), "{full} pixels");
    assert_eq!(seen(&front, &cull), full, "a face towards the camera stays");
    assert_eq!(
        seen(&back, &flat()),
        full,
        "both sides are drawn by default"
    );
    assert_eq!(
        seen(&back, &cull),
        0,
        "a face away from the camera is culled"
    );
}

#[test]
fn culling_back_faces_leaves_the_houses_as_they_are() {
    // Every surface of a procedural house faces the space the agent stands in: from every
    // viewpoint, what is seen with back faces culled is what is seen with both sides drawn.
    // Only ties may differ (a box face against the back of another at the same depth).
    let both = RenderOptions::default();
    let cull = RenderOptions {
        cull_back_faces: true,
        ..both
    };
    let (mut pixels, mut other, mut deeper) = (0usize, 0usize, 0usize);
    for seed in 0..3 {
        let scene = generate(seed, &HouseConfig::default()).unwrap();
        let raster = Rasteriser::new(&scene.mesh).unwrap();
        for (i, at) in scene.graph.positions().into_iter().enumerate() {
            for elevation in [0.0, 0.5] {
                let cam = Camera {
                    width: 64,
                    height: 64,
                    ..Camera::new(at, i as f64 * 0.7, elevation)
                };
                let a = raster.render_ring(&cam, 8, &both).unwrap();
                let b = raster.render_ring(&cam, 8, &cull).unwrap();
                for (fa, fb) in a.iter().zip(&b) {
                    let (ia, ib) = (fa.instance.as_ref().unwrap(), fb.instance.as_ref().unwrap());
                    let (da, db) = (fa.depth.as_ref().unwrap(), fb.depth.as_ref().unwrap());
                    pixels += ia.len();
                    other += ia.iter().zip(ib).filter(|(x, y)| x != y).count();
                    deeper += da
                        .iter()
                        .zip(db)
                        .filter(|(x, y)| (*y - *x).abs() > 1e-4 * x.abs())
                        .count();
                }
            }
        }
    }
    assert!(pixels > 1_000_000, "{pixels} pixels compared");
    assert!(
        other * 100_000 <= pixels,
        "{other} of {pixels} pixels see another object"
    );
    assert!(
        deeper * 100_000 <= pixels,
        "{deeper} of {pixels} pixels at another depth"
    );
}
