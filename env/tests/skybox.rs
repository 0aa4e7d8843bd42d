//! Skyboxes written from a procedural house's mesh read back to the views the mesh renders.

use spatialnav_env::observe::compass::{picture_options, VIEW_COUNT};
use spatialnav_env::observe::skybox::{
    level_camera_rotation, read_cube_map, render_faces, ring_from_cube, write_faces, CubeFrame,
    GENERATED_SKYBOX_SIDE,
};
use spatialnav_env::render::raster::{Frame, Rasteriser};
use spatialnav_scenes::house::{self, HouseConfig};

fn psnr(a: &Frame, b: &Frame) -> f64 {
    let mse = a
        .rgb
        .iter()
        .zip(&b.rgb)
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
        .sum::<f64>()
        / a.rgb.len() as f64;
    10.0 * (255.0f64.powi(2) / mse.max(1e-12)).log10()
}

/// The PSNR of each of the 8 views sampled from a skybox of `face`-pixel faces against the
/// views the mesh renders, at viewpoint `index` of house 1 (camera yaw `yaw`), `side`-pixel views.
fn view_psnr(
    face: u32,
    side: u32,
    index: usize,
    yaw: f64,
    faces_edit: impl Fn(&mut Vec<Frame>),
) -> Vec<f64> {
    let scene = house::generate(1, &HouseConfig::default()).unwrap();
    let rasteriser = Rasteriser::new(&scene.mesh).unwrap();
    let v = scene.graph.viewpoint(index);
    let rotation = level_camera_rotation(yaw);
    let mut faces = render_faces(&rasteriser, v.position, rotation, face).unwrap();
    faces_edit(&mut faces);
    let dir = std::env::temp_dir().join(format!("skybox-it-{}-{face}-{index}", std::process::id()));
    write_faces(&dir, &v.id, &faces).unwrap();
    let cube = read_cube_map(&dir, &v.id).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let sky = ring_from_cube(&cube, &CubeFrame::new(rotation), side);
    let mesh = rasteriser
        .render_views(v.position, 0.0, 0.0, VIEW_COUNT, side, &picture_options())
        .unwrap();
    sky.iter().zip(&mesh).map(|(a, b)| psnr(a, b)).collect()
}

/// At the default face side (`SKYBOX_FACE=<pixels>` measures another, as the numbers at
/// [`GENERATED_SKYBOX_SIDE`] were), 1024² compass views, three viewpoints and camera yaws.
#[test]
fn skybox_views_match_the_mesh_views() {
    let face = std::env::var("SKYBOX_FACE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(GENERATED_SKYBOX_SIDE);
    for (index, yaw) in [(0, 0.0), (3, 2.0), (7, -0.7)] {
        let p = view_psnr(face, 342, index, yaw, |_| {});
        eprintln!(
            "face {face} viewpoint {index}: {}",
            p.iter()
                .map(|x| format!("{x:.1}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
        assert!(p.iter().all(|&x| x >= 30.0), "{p:?}");
    }
}

#[test]
fn a_rotated_or_swapped_face_does_not_match() {
    let rotate = |faces: &mut Vec<Frame>| {
        // Face 3 (the camera's front) turned by 90°.
        let f = &mut faces[3];
        let n = f.width as usize;
        let old = f.rgb.clone();
        for y in 0..n {
            for x in 0..n {
                let (sx, sy) = (y, n - 1 - x);
                f.rgb[(y * n + x) * 3..(y * n + x) * 3 + 3]
                    .copy_from_slice(&old[(sy * n + sx) * 3..(sy * n + sx) * 3 + 3]);
            }
        }
    };
    let p = view_psnr(256, 171, 3, 2.0, rotate);
    assert!(p.iter().any(|&x| x < 30.0), "{p:?}");
    let p = view_psnr(256, 171, 3, 2.0, |faces| faces.swap(2, 4));
    assert!(p.iter().any(|&x| x < 30.0), "{p:?}");
}
