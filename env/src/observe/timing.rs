//! The timings behind `spatialnav bench observations`.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use spatialnav_scenes::exploration::{self, ExplorationConfig};
use spatialnav_scenes::house::{self, HouseConfig};
use spatialnav_scenes::ssg::Ssg;

use crate::discrete::sim::{Action, DiscreteConfig};
use crate::error::Result;
use crate::render::raster::Rasteriser;
use crate::synthetic::house_dataset::builtin_world;
use crate::task::episode::Task;

use super::compass::{compass_views, compose_compass, CompassSize};
use super::observer::{ObservationConfig, Observer, SceneSource};
use super::spatial_map::{SpatialMap, SpatialMapConfig};

/// Milliseconds per component and env steps per second with every component on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservationTiming {
    /// One 1024 px spatial map (0.015 m/px), mean.
    pub map_ms: f64,
    /// One compass image: 8 views of 256×256 rendered and composed at 768 px, mean, on a mesh
    /// of `triangles` triangles.
    pub compass_ms: f64,
    /// The composition alone.
    pub compose_ms: f64,
    /// Triangles of the mesh the compass was timed on.
    pub triangles: usize,
    /// Discrete env steps per second (random moves) with map, compass and remote objects on,
    /// every step observed, on the calling thread pool; scenes loaded before the clock starts,
    /// panoramas rendered as viewpoints are first reached.
    pub full_obs_steps_per_s: f64,
    /// Steps in that measurement.
    pub steps: usize,
}

/// Times the observation components on procedural house `seed` (for the compass, its mesh
/// subdivided `n²`-fold with the smallest `n` that gives at least `min_triangles` triangles, to
/// reach a real scan's size) and runs `steps` observed env steps over the built-in houses
/// (none when `steps` is 0).
pub fn time_observations(
    seed: u64,
    min_triangles: usize,
    repeats: usize,
    steps: usize,
) -> Result<ObservationTiming> {
    let scene = house::generate(seed, &HouseConfig::default())?;
    let viewpoints: Vec<[f64; 3]> = scene.graph.positions();
    let cloud = exploration::explore(&scene.mesh, &viewpoints, &ExplorationConfig::default())?;
    let ssg = Ssg::from_ground_truth(&scene.ground_truth);
    let map = SpatialMap::with_band(&ssg, Some(&cloud), 0.3, 1.8)?;
    let config = SpatialMapConfig::default();
    let repeats = repeats.max(1);
    // Run 0 of each is an untimed warm-up: first-use work (buffers, the compass image's
    // cached layers) is not what a step costs.
    let mut map_s = 0.0;
    for i in 0..=repeats {
        let at = viewpoints[i % viewpoints.len()];
        let cands: Vec<(usize, [f64; 3])> =
            viewpoints.iter().take(6).copied().enumerate().collect();
        let t = Instant::now();
        std::hint::black_box(map.render_rgb(
            at,
            i as f64 * 0.7,
            &cands,
            &viewpoints[..3],
            &config,
        )?);
        if i > 0 {
            map_s += t.elapsed().as_secs_f64();
        }
    }
    let map_ms = map_s * 1e3 / repeats as f64;

    let base = scene.mesh.len().max(1);
    let subdivide = (1..).find(|n| n * n * base >= min_triangles).unwrap_or(1);
    let mesh = scene.mesh.subdivided(subdivide);
    let raster = Rasteriser::new(&mesh)?;
    let size = CompassSize::default();
    let (mut compass, mut compose) = (0.0, 0.0);
    for i in 0..=repeats {
        let at = viewpoints[i % viewpoints.len()];
        let t = Instant::now();
        let views = compass_views(&raster, at, i as f64 * 0.7, size)?;
        let t1 = Instant::now();
        std::hint::black_box(compose_compass(&views, i as f64 * 0.7, size)?);
        let t2 = Instant::now();
        if i > 0 {
            compass += (t2 - t).as_secs_f64();
            compose += (t2 - t1).as_secs_f64();
        }
    }

    let mut timing = ObservationTiming {
        map_ms,
        compass_ms: compass * 1e3 / repeats as f64,
        compose_ms: compose * 1e3 / repeats as f64,
        triangles: mesh.len(),
        full_obs_steps_per_s: 0.0,
        steps: 0,
    };
    if steps == 0 {
        return Ok(timing);
    }
    let world = builtin_world(Task::R2r, DiscreteConfig::default())?;
    let observer = Observer::new(ObservationConfig::spatialnav(), SceneSource::Builtin)?;
    // Load every scene before the clock starts.
    let mut scans = std::collections::BTreeMap::new();
    for i in 0..world.len() {
        scans.entry(world.episodes()[i].scan.clone()).or_insert(i);
    }
    for &i in scans.values() {
        observer.observe(&world.start(i)?.place())?;
    }
    let workers = rayon::current_num_threads().max(1);
    let per = steps.div_ceil(workers);
    let t = Instant::now();
    let done: usize = (0..workers)
        .into_par_iter()
        .map(|w| -> Result<usize> {
            let mut rng = ChaCha8Rng::seed_from_u64(seed + w as u64);
            let mut n = 0;
            while n < per {
                let mut sim = world.start(rng.random_range(0..world.len()))?;
                while !sim.is_done() && n < per {
                    observer.observe(&sim.place())?;
                    let k = sim.candidates().len();
                    let action = if k == 0 {
                        Action::Stop { object: None }
                    } else {
                        Action::Move(rng.random_range(0..k))
                    };
                    sim.step(&action)?;
                    n += 1;
                }
            }
            Ok(n)
        })
        .collect::<Result<Vec<usize>>>()?
        .into_iter()
        .sum();
    timing.full_obs_steps_per_s = done as f64 / t.elapsed().as_secs_f64();
    timing.steps = done;
    Ok(timing)
}
