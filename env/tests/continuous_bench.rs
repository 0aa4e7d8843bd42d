//! The continuous simulator's speed, as a table: low-level steps per second on one core without
//! images, ours against the naive reference (the controller's default settings and a fresh
//! physics world and query pipeline per step) in the same run.
//!
//! `cargo test --release -p spatialnav-env --test continuous_bench -- --ignored --nocapture`

mod continuous_common;

use std::time::Instant;

use continuous_common::floor_of;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spatialnav_env::continuous::motion::naive_forward;
use spatialnav_env::continuous::{
    AgentConfig, CollisionWorld, ContinuousScene, ContinuousSim, Mover,
};
use spatialnav_scenes::house::{generate, HouseConfig};

/// Runs `n` low-level steps (forward with probability `p_forward`, else a turn) and returns
/// steps per second.
fn run(
    world: &CollisionWorld,
    mover: &Mover,
    starts: &[[f64; 3]],
    n: usize,
    p_forward: f64,
    naive: bool,
) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let turn = mover.config().turn_angle;
    let mut feet = starts[0];
    let mut heading = 0.0;
    let t = Instant::now();
    for i in 0..n {
        if i % 100 == 0 {
            feet = starts[(i / 100) % starts.len()];
        }
        let a: f64 = rng.random();
        if a < p_forward {
            let out = if naive {
                naive_forward(mover, world, feet, heading)
            } else {
                mover.forward(world, feet, heading)
            };
            feet = out.position;
        } else if a < (1.0 + p_forward) / 2.0 {
            heading += turn;
        } else {
            heading -= turn;
        }
    }
    n as f64 / t.elapsed().as_secs_f64()
}

#[test]
#[ignore = "a benchmark: run with --ignored --nocapture, in release"]
fn steps_per_second() {
    let scene = generate(1, &HouseConfig::default()).unwrap();
    let t = Instant::now();
    let world = CollisionWorld::from_mesh(&scene.mesh).unwrap();
    let build = t.elapsed();
    let config = AgentConfig::r2r_ce();
    let mover = Mover::new(&config).unwrap();
    let starts: Vec<[f64; 3]> = scene
        .graph
        .viewpoints()
        .iter()
        .filter_map(|v| {
            let f = floor_of(v);
            mover.settle(&world, [f[0], f[1], f[2] + 0.05], 0.5)
        })
        .collect();
    println!(
        "scene house seed 1: {} triangles, collision world built in {:.1} ms",
        world.report().kept,
        build.as_secs_f64() * 1e3
    );
    println!("| actions | ours (steps/s) | naive (steps/s) | ratio |");
    println!("|---|---|---|---|");
    for (label, p) in [("forward only", 1.0), ("uniform F/L/R", 1.0 / 3.0)] {
        let n = 20_000;
        let naive = run(&world, &mover, &starts, n / 4, p, true);
        let ours = run(&world, &mover, &starts, n, p, false);
        println!(
            "| {label} | {ours:.0} | {naive:.0} | {:.1}× |",
            ours / naive
        );
    }
}

#[test]
#[ignore = "a benchmark: run with --ignored --nocapture, in release"]
fn reset_and_waypoint_times() {
    let scene = generate(
        11,
        &HouseConfig {
            floors: Some(3),
            ..HouseConfig::default()
        },
    )
    .unwrap();
    let agent = AgentConfig::r2r_ce();
    let t = Instant::now();
    let cs = std::sync::Arc::new(ContinuousScene::new(&scene.mesh, &agent).unwrap());
    let build = t.elapsed().as_secs_f64() * 1e3;
    let mut sim = ContinuousSim::new(cs.clone());
    let points: Vec<[f64; 3]> = scene
        .graph
        .viewpoints()
        .iter()
        .map(floor_of)
        .filter(|p| cs.grid().node_at(*p).is_some())
        .collect();
    let (mut resets, mut n_resets, mut wps, mut n_wps) = (0.0, 0, 0.0, 0);
    for (k, &start) in points.iter().enumerate().take(20) {
        let goal = points[(k * 7 + 3) % points.len()];
        let t = Instant::now();
        if sim.reset(start, 0.0, goal).is_err() {
            continue;
        }
        resets += t.elapsed().as_secs_f64();
        n_resets += 1;
        for _ in 0..3 {
            let t = Instant::now();
            let n = sim.waypoints().len();
            wps += t.elapsed().as_secs_f64();
            n_wps += 1;
            if n == 0 || sim.step_waypoint(0).unwrap().done {
                break;
            }
        }
    }
    println!("| house seed 11, 3 floors | value |");
    println!("|---|---|");
    println!("| grid nodes | {} |", cs.grid().len());
    println!("| scene build (collision world + grid) | {build:.0} ms |");
    println!(
        "| reset (distance field) | {:.1} ms |",
        resets * 1e3 / n_resets.max(1) as f64
    );
    println!(
        "| waypoint proposal | {:.2} ms |",
        wps * 1e3 / n_wps.max(1) as f64
    );
}
