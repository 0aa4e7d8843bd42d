//! The continuous depth sensor against known truth: in a box room a wall straight ahead reads
//! its distance along the optical axis at every pixel that sees it, a tilted view reads the
//! floor where the ray meets it, open space reads the far end, bad settings are refused
//! naming the field, and a built-in house gives finite values in range.

use std::sync::Arc;
use std::time::Instant;

use spatialnav_env::continuous::{
    AgentConfig, ContinuousScene, ContinuousSim, DepthCamera, DepthConfig, LowLevelAction,
    CAMERA_HEIGHT,
};
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::{Category, Obb, Surface, TriMesh};

fn surface(category: Category) -> Surface {
    Surface {
        category,
        instance: 0,
        colour: [9, 9, 9],
    }
}

/// A walled room `[0, w] × [0, d]` with a floor at z = 0 and 10 cm walls 2.5 m high, open
/// above.
fn room(w: f64, d: f64) -> TriMesh {
    let mut m = TriMesh::new();
    m.push_quad(
        [[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, d, 0.0], [0.0, d, 0.0]],
        surface(Category::FLOOR),
    );
    let t = 0.1;
    for r in [
        [-t, -t, w + t, 0.0],
        [-t, d, w + t, d + t],
        [-t, 0.0, 0.0, d],
        [w, 0.0, w + t, d],
    ] {
        m.push_box(
            &Obb::from_corners([r[0], r[1], 0.0], [r[2], r[3], 2.5]),
            surface(Category::WALL),
        );
    }
    m
}

/// A simulator in `mesh` for `agent`, standing at floor point `start` facing `heading`.
fn standing(mesh: &TriMesh, agent: &AgentConfig, start: [f64; 3], heading: f64) -> ContinuousSim {
    let scene = Arc::new(ContinuousScene::new(mesh, agent).unwrap());
    let mut sim = ContinuousSim::new(scene);
    sim.reset(start, heading, start).unwrap();
    sim
}

/// The value at pixel `(x, y)` of a camera's last image.
fn at(image: &[f32], config: &DepthConfig, x: u32, y: u32) -> f64 {
    f64::from(image[(y * config.width + x) as usize])
}

/// The world direction of pixel `(x, y)`'s ray, scaled to unit length along the optical axis,
/// from the conventions alone (heading 0 = +y, clockwise positive, elevation positive up;
/// image y downwards; square pixels).
fn ray(config: &DepthConfig, heading: f64, elevation: f64, x: u32, y: u32) -> [f64; 3] {
    let (sh, ch) = heading.sin_cos();
    let (se, ce) = elevation.sin_cos();
    let forward = [sh * ce, ch * ce, se];
    let right = [ch, -sh, 0.0];
    let up = [-sh * se, -ch * se, ce];
    let focal = f64::from(config.width) / 2.0 / (config.hfov / 2.0).tan();
    let a = (f64::from(x) + 0.5 - f64::from(config.width) / 2.0) / focal;
    let b = -(f64::from(y) + 0.5 - f64::from(config.height) / 2.0) / focal;
    std::array::from_fn(|k| forward[k] + a * right[k] + b * up[k])
}

#[test]
fn a_wall_ahead_reads_its_distance_along_the_optical_axis() {
    // 6 m along x, 12 m across: the agent at x = 1 faces the wall at x = 6.
    let mesh = room(6.0, 12.0);
    let sim = standing(
        &mesh,
        &AgentConfig::r2r_ce(),
        [1.0, 6.0, 0.0],
        std::f64::consts::FRAC_PI_2,
    );
    let feet = sim.state().position;
    let truth = 6.0 - feet[0];
    let config = DepthConfig::r2r_ce();
    let mut camera = DepthCamera::new(config.clone()).unwrap();
    let image = camera.render(&sim).unwrap();
    assert_eq!(image.len(), 256 * 256);
    // The centre, and pixels off the axis whose rays are up to 20 % longer than the axis
    // distance: z depth is the same over the whole wall.
    for (x, y) in [
        (128, 128),
        (127, 127),
        (40, 128),
        (216, 128),
        (128, 110),
        (128, 150),
    ] {
        let d = at(image, &config, x, y) * config.max_depth;
        assert!(
            (d - truth).abs() < 0.01,
            "pixel ({x}, {y}) reads {d:.4} m, the wall is {truth:.4} m ahead"
        );
    }
    // Metres when not normalised.
    let metres = DepthConfig {
        normalize: false,
        ..DepthConfig::r2r_ce()
    };
    let mut camera = DepthCamera::new(metres.clone()).unwrap();
    let image = camera.render(&sim).unwrap();
    let d = at(image, &metres, 128, 128);
    assert!((d - truth).abs() < 0.01, "{d} vs {truth}");
}

#[test]
fn a_tilted_view_reads_the_floor_where_each_ray_meets_it() {
    let mesh = room(8.0, 8.0);
    let mut sim = standing(
        &mesh,
        &AgentConfig::rxr_ce(),
        [1.0, 4.0, 0.0],
        std::f64::consts::FRAC_PI_2,
    );
    let config = DepthConfig::rxr_ce();
    assert_eq!((config.width, config.height), (640, 480));
    let mut camera = DepthCamera::new(config.clone()).unwrap();
    let eye_z = sim.state().position[2] + CAMERA_HEIGHT;
    for tilt in 1..=2 {
        sim.step(LowLevelAction::LookDown).unwrap();
        let s = sim.state().clone();
        assert!((s.elevation + tilt as f64 * 30f64.to_radians()).abs() < 1e-9);
        let image = camera.render(&sim).unwrap();
        for (x, y) in [(320, 240), (319, 239), (100, 400), (600, 300), (320, 470)] {
            let r = ray(&config, s.heading, s.elevation, x, y);
            // The ray meets the floor z = 0 at `t` times its axis-unit direction: its z depth.
            let truth = eye_z / -r[2];
            let d =
                config.min_depth + at(image, &config, x, y) * (config.max_depth - config.min_depth);
            assert!(
                (d - truth).abs() < 0.01,
                "tilt {tilt}: pixel ({x}, {y}) reads {d:.4} m, the floor is {truth:.4} m away"
            );
        }
        // Straight down the axis the floor is `eye_z / sin(tilt)` away.
        let axis = eye_z / (tilt as f64 * 30f64.to_radians()).sin();
        let centre =
            config.min_depth + at(image, &config, 320, 240) * (config.max_depth - config.min_depth);
        assert!((centre - axis).abs() < 0.02, "{centre} vs {axis}");
    }
}

#[test]
fn nothing_within_range_reads_the_far_end() {
    let mesh = room(8.0, 8.0);
    // Every surface is farther than 0.5 m: the whole image is the far end.
    let sim = standing(
        &mesh,
        &AgentConfig::r2r_ce(),
        [4.0, 4.0, 0.0],
        std::f64::consts::FRAC_PI_2,
    );
    for normalize in [true, false] {
        let config = DepthConfig {
            max_depth: 0.5,
            normalize,
            ..DepthConfig::r2r_ce()
        };
        let far = if normalize { 1.0 } else { 0.5 };
        let mut camera = DepthCamera::new(config).unwrap();
        let image = camera.render(&sim).unwrap();
        assert!(image.iter().all(|&v| v == far), "normalize {normalize}");
    }
    // Looking up over the walls of a room open above: the sky is the far end too, and the
    // walls below it are nearer.
    let mut sim = standing(
        &mesh,
        &AgentConfig::rxr_ce(),
        [1.0, 4.0, 0.0],
        std::f64::consts::FRAC_PI_2,
    );
    sim.step(LowLevelAction::LookUp).unwrap();
    let config = DepthConfig {
        max_depth: 10.0,
        ..DepthConfig::rxr_ce()
    };
    let mut camera = DepthCamera::new(config.clone()).unwrap();
    let image = camera.render(&sim).unwrap();
    assert_eq!(at(image, &config, 320, 240), 1.0);
    assert!((0..640).all(|x| at(image, &config, x, 0) == 1.0));
    let bottom = at(image, &config, 320, 479);
    assert!(
        bottom < 1.0,
        "the far wall is in view at the bottom: {bottom}"
    );
}

#[test]
fn bad_settings_are_refused_naming_the_field() {
    let base = DepthConfig::r2r_ce();
    for (config, field) in [
        (
            DepthConfig {
                width: 0,
                ..base.clone()
            },
            "width",
        ),
        (
            DepthConfig {
                height: 9000,
                ..base.clone()
            },
            "height",
        ),
        (
            DepthConfig {
                hfov: 0.0,
                ..base.clone()
            },
            "hfov",
        ),
        (
            DepthConfig {
                hfov: 90.0,
                ..base.clone()
            },
            "hfov",
        ),
        (
            DepthConfig {
                hfov: f64::NAN,
                ..base.clone()
            },
            "hfov",
        ),
        (
            DepthConfig {
                min_depth: -0.1,
                ..base.clone()
            },
            "min_depth",
        ),
        (
            DepthConfig {
                min_depth: f64::NAN,
                ..base.clone()
            },
            "min_depth",
        ),
        (
            DepthConfig {
                max_depth: 0.0,
                ..base.clone()
            },
            "max_depth",
        ),
        (
            DepthConfig {
                max_depth: f64::INFINITY,
                ..base.clone()
            },
            "max_depth",
        ),
        (
            DepthConfig {
                min_depth: 3.0,
                max_depth: 2.0,
                ..base.clone()
            },
            "max_depth",
        ),
    ] {
        let e = DepthCamera::new(config.clone()).unwrap_err().to_string();
        assert!(e.contains(field), "{config:?}: {e}");
    }
    // Before any episode there is no pose to render from.
    let scene = Arc::new(ContinuousScene::new(&room(4.0, 4.0), &AgentConfig::r2r_ce()).unwrap());
    let sim = ContinuousSim::new(scene);
    let e = DepthCamera::new(base).unwrap().render(&sim).unwrap_err();
    assert!(e.to_string().contains("reset"), "{e}");
}

#[test]
fn a_built_in_house_gives_finite_depth_in_range_with_one_rasteriser() {
    let house = generate(1, &HouseConfig::default()).unwrap();
    let agent = AgentConfig::r2r_ce();
    let t = Instant::now();
    let scene = Arc::new(ContinuousScene::new(&house.mesh, &agent).unwrap());
    let scene_s = t.elapsed().as_secs_f64();
    let start = house
        .graph
        .viewpoints()
        .iter()
        .map(|v| {
            let h = v.height.unwrap_or(1.5);
            [v.position[0], v.position[1], v.position[2] - h]
        })
        .find(|&p| scene.grid().node_at(p).is_some())
        .expect("a viewpoint on the grid");
    let mut sim = ContinuousSim::new(scene.clone());
    sim.reset(start, 0.3, start).unwrap();
    let config = DepthConfig::r2r_ce();
    let mut camera = DepthCamera::new(config).unwrap();
    let t = Instant::now();
    let first = camera.render(&sim).unwrap().to_vec();
    let first_s = t.elapsed().as_secs_f64();
    assert!(first
        .iter()
        .all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
    assert!(first.iter().any(|&v| v < 1.0), "a house is seen");
    // The scene's rasteriser is built once and shared by every simulator of the scene.
    let raster = scene.rasteriser().unwrap() as *const _;
    assert!(std::ptr::eq(raster, scene.rasteriser().unwrap()));
    let frames = 40;
    let mut render_s = 0.0;
    for k in 0..frames {
        let action = if k % 4 == 0 {
            LowLevelAction::TurnLeft
        } else {
            LowLevelAction::MoveForward
        };
        sim.step(action).unwrap();
        let t = Instant::now();
        let image = camera.render(&sim).unwrap();
        render_s += t.elapsed().as_secs_f64();
        assert!(image
            .iter()
            .all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
    }
    eprintln!(
        "depth 256×256 in house 1 ({} triangles): {:.2} ms per frame; the \
         scene took {:.0} ms, its first image (building the rasteriser) {:.0} ms",
        house.mesh.len(),
        render_s * 1e3 / frames as f64,
        scene_s * 1e3,
        first_s * 1e3
    );
    assert!(std::ptr::eq(raster, scene.rasteriser().unwrap()));
}
