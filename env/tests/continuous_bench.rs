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

/// How a forward move is made.
#[derive(Clone, Copy, PartialEq)]
enum Way {
    /// `ContinuousScene::forward`: the fast path where it applies, else the controller.
    Ours,
    /// `ContinuousScene::forward_exact`: always the controller.
    Exact,
    /// `naive_forward`: default settings, a fresh world per move.
    Naive,
}

/// Runs `n` low-level steps (forward with probability `p_forward`, else a turn), put back at
/// the next start every 100 steps, and returns steps per second.
fn run(cs: &ContinuousScene, starts: &[[f64; 3]], n: usize, p_forward: f64, way: Way) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let turn = cs.mover().config().turn_angle;
    let mut feet = starts[0];
    let mut heading = 0.0;
    let t = Instant::now();
    for i in 0..n {
        if i % 100 == 0 {
            feet = starts[(i / 100) % starts.len()];
        }
        let a: f64 = rng.random();
        if a < p_forward {
            let out = match way {
                Way::Ours => cs.forward(feet, heading),
                Way::Exact => cs.forward_exact(feet, heading),
                Way::Naive => naive_forward(cs.mover(), cs.world(), feet, heading),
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
    let cs = ContinuousScene::new(&scene.mesh, &config).unwrap();
    let starts: Vec<[f64; 3]> = scene
        .graph
        .viewpoints()
        .iter()
        .filter_map(|v| {
            let f = floor_of(v);
            cs.mover()
                .settle(cs.world(), [f[0], f[1], f[2] + 0.05], 0.5)
        })
        .collect();
    println!(
        "scene house seed 1: {} triangles, collision world built in {:.1} ms",
        world.report().kept,
        build.as_secs_f64() * 1e3
    );
    println!(
        "| actions | ours (steps/s) | controller only (steps/s) | naive (steps/s) | ours / naive |"
    );
    println!("|---|---|---|---|---|");
    for (label, p) in [("forward only", 1.0), ("uniform F/L/R", 1.0 / 3.0)] {
        let n = 20_000;
        let naive = run(&cs, &starts, n / 4, p, Way::Naive);
        let exact = run(&cs, &starts, n / 4, p, Way::Exact);
        let ours = run(&cs, &starts, n, p, Way::Ours);
        println!(
            "| {label} | {ours:.0} | {exact:.0} | {naive:.0} | {:.1}× |",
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

/// `spatialnav bench continuous`'s own measurement, in a one-thread pool as the command runs
/// it.
#[test]
#[ignore = "a benchmark: run with --ignored --nocapture, in release"]
fn bench_continuous_json() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let t = pool
        .install(|| spatialnav_env::continuous::timing::time_continuous(1, 20_000, 60))
        .unwrap();
    println!("{}", serde_json::to_string(&t).unwrap());
}

/// Where a forward move's time goes: the whole move against its parts, timed on the states of
/// a random walk (uniform F/L/R).
#[test]
#[ignore = "a benchmark: run with --ignored --nocapture, in release"]
fn forward_cost_breakdown() {
    let scene = generate(1, &HouseConfig::default()).unwrap();
    let world = CollisionWorld::from_mesh(&scene.mesh).unwrap();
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
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut states = Vec::new();
    let (mut feet, mut heading) = (starts[0], 0.0);
    for i in 0..12_000 {
        if i % 400 == 0 {
            feet = starts[(i / 400) % starts.len()];
        }
        match rng.random_range(0..3) {
            0 => {
                states.push((feet, heading));
                feet = mover.forward(&world, feet, heading).position;
            }
            1 => heading += config.turn_angle,
            _ => heading -= config.turn_angle,
        }
    }
    let n = states.len() as f64;
    let time = |f: &dyn Fn([f64; 3], f64)| {
        let t = Instant::now();
        for &(p, h) in &states {
            f(p, h);
        }
        t.elapsed().as_secs_f64() / n * 1e6
    };
    let blocked = states
        .iter()
        .filter(|&&(p, h)| mover.forward(&world, p, h).collided)
        .count();
    let whole = time(&|p, h| {
        std::hint::black_box(mover.forward(&world, p, h));
    });
    let inter = time(&|p, _| {
        std::hint::black_box(world.capsule_intersects(p, config.radius, config.height));
    });
    let settle = time(&|p, _| {
        std::hint::black_box(mover.settle(&world, p, 0.25));
    });
    let ray = time(&|p, _| {
        std::hint::black_box(world.cast_ray([p[0], p[1], p[2] + 0.02], [0.0, 0.0, -1.0], 0.3));
    });
    let part = |blocked: bool| {
        let sel: Vec<_> = states
            .iter()
            .filter(|&&(p, h)| mover.forward(&world, p, h).collided == blocked)
            .collect();
        let t = Instant::now();
        for &&(p, h) in &sel {
            std::hint::black_box(mover.forward(&world, p, h));
        }
        t.elapsed().as_secs_f64() / sel.len().max(1) as f64 * 1e6
    };
    println!(
        "blocked moves {:.1} µs each, the others {:.1} µs",
        part(true),
        part(false)
    );
    println!(
        "{} forward moves, {:.0} % blocked (collided)",
        states.len(),
        blocked as f64 / n * 100.0
    );
    println!("| part | µs per forward move |");
    println!("|---|---|");
    println!("| whole forward | {whole:.1} |");
    println!("| capsule intersection test | {inter:.1} |");
    println!(
        "| downward capsule cast (settle − intersection) | {:.1} |",
        settle - inter
    );
    println!("| downward ray | {ray:.1} |");
}

/// The oracle's walks (a decision and a step per action) in a 3-storey house, steps per
/// second: the oracle judges the moves it takes, which the simulator's memo then finds.
#[test]
#[ignore = "a benchmark: run with --ignored --nocapture, in release"]
fn oracle_steps_per_second() {
    let config = HouseConfig {
        floors: Some(3),
        ..HouseConfig::default()
    };
    let scene = generate(11, &config).unwrap();
    let cs =
        std::sync::Arc::new(ContinuousScene::new(&scene.mesh, &AgentConfig::r2r_ce()).unwrap());
    let points: Vec<[f64; 3]> = scene
        .graph
        .viewpoints()
        .iter()
        .map(floor_of)
        .filter(|p| cs.grid().node_at(*p).is_some())
        .collect();
    let mut sim = ContinuousSim::new(cs);
    let (mut steps, mut elapsed) = (0usize, 0.0);
    for k in 0..30 {
        let goal = points[(k * 7 + 3) % points.len()];
        if sim.reset(points[k % points.len()], 0.0, goal).is_err() {
            continue;
        }
        let t = Instant::now();
        while !sim.state().done {
            let a = sim.oracle_action();
            sim.step(a).unwrap();
            steps += 1;
        }
        elapsed += t.elapsed().as_secs_f64();
    }
    println!(
        "oracle walks, house seed 11 (3 floors): {steps} steps, {:.0} steps/s",
        steps as f64 / elapsed
    );
}
