//! Times the pre-exploration on a synthetic house of about 5 000 triangles seen from 60
//! viewpoints.
//!
//! ```text
//! RAYON_NUM_THREADS=1 cargo run --release -p spatialnav-scenes --example explore_timing [points]
//! ```

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spatialnav_scenes::exploration::{
    explore_with, visible_objects_with, ExplorationConfig, SceneRaycaster,
};
use spatialnav_scenes::{Category, Obb, Surface, TriMesh};

fn surface(category: Category, instance: u32, colour: [u8; 3]) -> Surface {
    Surface {
        category,
        instance,
        colour,
    }
}

/// A 24 m × 16 m single-storey house: tiled floor and ceiling, subdivided outer walls, a 3 × 2
/// grid of rooms separated by wall slabs with door gaps, and furniture boxes; plus a 10 × 6
/// grid of viewpoints at 1.5 m.
fn house() -> (TriMesh, Vec<[f64; 3]>) {
    let (w, d, h) = (24.0, 16.0, 3.0);
    let mut m = TriMesh::new();
    let floor = surface(Category::FLOOR, 0, [120, 110, 100]);
    let ceiling = surface(Category::CEILING, 0, [240, 240, 240]);
    let wall = surface(Category::WALL, 0, [200, 190, 170]);
    for i in 0..24 {
        for j in 0..16 {
            let (x, y) = (i as f64, j as f64);
            m.push_quad(
                [
                    [x, y, 0.0],
                    [x + 1.0, y, 0.0],
                    [x + 1.0, y + 1.0, 0.0],
                    [x, y + 1.0, 0.0],
                ],
                floor,
            );
            m.push_quad(
                [
                    [x, y, h],
                    [x, y + 1.0, h],
                    [x + 1.0, y + 1.0, h],
                    [x + 1.0, y, h],
                ],
                ceiling,
            );
        }
    }
    for k in 0..3 {
        let (z0, z1) = (k as f64, k as f64 + 1.0);
        for i in 0..24 {
            let (x0, x1) = (i as f64, i as f64 + 1.0);
            m.push_quad(
                [[x0, 0.0, z0], [x0, 0.0, z1], [x1, 0.0, z1], [x1, 0.0, z0]],
                wall,
            );
            m.push_quad([[x0, d, z0], [x1, d, z0], [x1, d, z1], [x0, d, z1]], wall);
        }
        for j in 0..16 {
            let (y0, y1) = (j as f64, j as f64 + 1.0);
            m.push_quad(
                [[0.0, y0, z0], [0.0, y1, z0], [0.0, y1, z1], [0.0, y0, z1]],
                wall,
            );
            m.push_quad([[w, y0, z0], [w, y0, z1], [w, y1, z1], [w, y1, z0]], wall);
        }
    }
    // Interior walls at x = 8, 16 and y = 8, each segment with a 1 m door gap in its middle.
    for x in [8.0, 16.0] {
        for (y0, y1) in [(0.0, 8.0), (8.0, 16.0)] {
            let mid = (y0 + y1) / 2.0;
            m.push_box(
                &Obb::from_corners([x - 0.05, y0, 0.0], [x + 0.05, mid - 0.5, h]),
                wall,
            );
            m.push_box(
                &Obb::from_corners([x - 0.05, mid + 0.5, 0.0], [x + 0.05, y1, h]),
                wall,
            );
        }
    }
    for (x0, x1) in [(0.0, 8.0), (8.0, 16.0), (16.0, 24.0)] {
        let mid = (x0 + x1) / 2.0;
        m.push_box(
            &Obb::from_corners([x0, 7.95, 0.0], [mid - 0.5, 8.05, h]),
            wall,
        );
        m.push_box(
            &Obb::from_corners([mid + 0.5, 7.95, 0.0], [x1, 8.05, h]),
            wall,
        );
    }
    let viewpoints: Vec<[f64; 3]> = (0..10)
        .flat_map(|i| (0..6).map(move |j| [1.2 + 2.4 * i as f64, 1.33 + 2.67 * j as f64, 1.5]))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut instance = 1;
    while m.len() < 5000 {
        let c = [
            rng.random_range(0.5..w - 0.5),
            rng.random_range(0.5..d - 0.5),
        ];
        let r = [rng.random_range(0.15..0.6), rng.random_range(0.15..0.6)];
        let top = rng.random_range(0.3..2.0);
        let clear = viewpoints
            .iter()
            .all(|v| (v[0] - c[0]).abs() > r[0] + 0.3 || (v[1] - c[1]).abs() > r[1] + 0.3);
        if !clear {
            continue;
        }
        let category = Category::from_index(rng.random_range(3..40)).unwrap();
        m.push_box(
            &Obb::upright(
                [c[0], c[1], top / 2.0],
                rng.random_range(0.0..3.0),
                [r[0], r[1], top / 2.0],
            ),
            surface(
                category,
                instance,
                [rng.random(), rng.random(), rng.random()],
            ),
        );
        instance += 1;
    }
    (m, viewpoints)
}

fn main() {
    let points: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let (mesh, viewpoints) = house();
    println!(
        "{} triangles, {} viewpoints, {} rayon threads",
        mesh.len(),
        viewpoints.len(),
        rayon::current_num_threads()
    );
    let t = Instant::now();
    let caster = SceneRaycaster::new(&mesh).expect("mesh");
    println!("BVH build: {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let config = ExplorationConfig {
        points,
        ..ExplorationConfig::default()
    };
    let mut times = Vec::new();
    let mut len = 0;
    for _ in 0..5 {
        let t = Instant::now();
        let cloud = explore_with(&caster, &mesh, &viewpoints, &config).expect("explore");
        times.push(t.elapsed().as_secs_f64());
        len = cloud.len();
    }
    times.sort_by(f64::total_cmp);
    println!(
        "explore: {len} points in {:.3} s (best of 5; median {:.3} s) = {:.2} M points/s",
        times[0],
        times[2],
        len as f64 / times[0] / 1e6
    );
    let quiet = ExplorationConfig {
        position_noise: 0.0,
        outlier_fraction: 0.0,
        ..config
    };
    let t = Instant::now();
    let cloud = explore_with(&caster, &mesh, &viewpoints, &quiet).expect("explore");
    println!(
        "explore without noise or outliers: {} points in {:.3} s",
        cloud.len(),
        t.elapsed().as_secs_f64()
    );
    let rays = 2000;
    let t = Instant::now();
    let seen = visible_objects_with(&caster, &mesh, &viewpoints, rays, 5, 10.0).expect("visible");
    let dt = t.elapsed().as_secs_f64();
    let mean = seen.iter().map(Vec::len).sum::<usize>() as f64 / seen.len() as f64;
    println!(
        "visible_objects: {rays} rays × {} viewpoints in {:.1} ms, {mean:.1} objects per viewpoint",
        viewpoints.len(),
        dt * 1e3
    );
}
