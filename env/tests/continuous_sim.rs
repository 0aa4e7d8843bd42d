//! The continuous simulator end to end: the oracle walks up and down every staircase, the
//! agent walks the habitat test scenes and the ProcTHOR houses without passing through
//! geometry, waypoints are
//! reachable and never behind a wall, and bad starts and goals are refused with a message.

mod continuous_common;

use std::sync::Arc;
use std::time::Instant;

use continuous_common::{floor_of, Referee};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spatialnav_env::continuous::{
    AgentConfig, ContinuousScene, ContinuousSim, LowLevelAction, NavGrid,
};
use spatialnav_env::synthetic::house_dataset::BUILTIN_SEEDS;
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::sources::habitat_stage::read_stage;
use spatialnav_scenes::{data_dir_for_test, Scene};

fn house(seed: u64, floors: usize) -> Scene {
    generate(
        seed,
        &HouseConfig {
            floors: Some(floors),
            ..HouseConfig::default()
        },
    )
    .unwrap()
}

/// Floor-level viewpoint positions of storey `f`, the ones the grid can stand on.
fn on_floor(scene: &Scene, grid: &NavGrid, f: usize) -> Vec<[f64; 3]> {
    let fl = &scene.ground_truth.floors[f];
    scene
        .graph
        .viewpoints()
        .iter()
        .map(floor_of)
        .filter(|p| (p[2] - fl.z_min).abs() < 0.05 && grid.node_at(*p).is_some())
        .collect()
}

/// Drives the oracle from `start` to `goal`; returns the final distance and the steps.
fn oracle_walk(
    sim: &mut ContinuousSim,
    referee: &Referee,
    start: [f64; 3],
    goal: [f64; 3],
) -> (f64, usize) {
    sim.reset(start, 0.0, goal).unwrap();
    let agent = sim.agent().clone();
    while !sim.state().done {
        let a = sim.oracle_action();
        sim.step(a).unwrap();
        let p = sim.state().position;
        if let Some(fault) = referee.fault(p, agent.radius, agent.height) {
            panic!(
                "oracle from {start:?} to {goal:?}, step {}: {fault}",
                sim.state().steps
            );
        }
    }
    (sim.distance_to_goal(), sim.state().steps)
}

#[test]
fn the_oracle_walks_up_and_down_every_staircase() {
    // Two houses of set storeys, and the built-in houses as generated (one of which once hung
    // a ceiling light over its second flight, where the RxR-CE agent could not pass).
    let houses = [(11u64, Some(3usize)), (12, Some(2))]
        .into_iter()
        .chain(BUILTIN_SEEDS.map(|s| (s, None)));
    for (seed, storeys) in houses {
        let scene = match storeys {
            Some(n) => house(seed, n),
            None => generate(seed, &HouseConfig::default()).unwrap(),
        };
        let floors = scene.ground_truth.floors.len();
        for agent in [AgentConfig::r2r_ce(), AgentConfig::rxr_ce()] {
            let mut agent = agent;
            agent.max_steps = 2000;
            let t = Instant::now();
            let cs = Arc::new(ContinuousScene::new(&scene.mesh, &agent).unwrap());
            let build = t.elapsed();
            let referee = Referee::new(&scene.mesh);
            let mut sim = ContinuousSim::new(cs.clone());
            for f in 0..floors - 1 {
                let lower = on_floor(&scene, cs.grid(), f);
                let upper = on_floor(&scene, cs.grid(), f + 1);
                assert!(
                    !lower.is_empty() && !upper.is_empty(),
                    "seed {seed} floor {f}"
                );
                for (start, goal) in [
                    (lower[0], upper[0]),
                    (upper[upper.len() - 1], lower[lower.len() - 1]),
                ] {
                    let t = Instant::now();
                    sim.reset(start, 0.0, goal).unwrap();
                    let reset = t.elapsed();
                    let d0 = sim.distance_to_goal();
                    let (d, steps) = oracle_walk(&mut sim, &referee, start, goal);
                    let z = sim.state().position[2];
                    eprintln!(
                        "seed {seed} {}: floor {f}↔{}: {d0:.2} m → {d:.2} m in {steps} steps, {} collisions (scene built in {:.0} ms, reset {:.1} ms)",
                        agent.name,
                        f + 1,
                        sim.state().collisions,
                        build.as_secs_f64() * 1e3,
                        reset.as_secs_f64() * 1e3
                    );
                    assert!(
                        sim.state().stopped,
                        "the oracle never stopped ({steps} steps, {d:.2} m left)"
                    );
                    assert!(d < 0.5, "stopped {d:.2} m from the goal");
                    assert!(
                        (z - goal[2]).abs() < 0.1,
                        "ended at height {z}, goal at {}",
                        goal[2]
                    );
                }
            }
        }
    }
}

#[test]
fn waypoints_are_reachable_and_never_behind_a_wall() {
    let scene = house(13, 2);
    let agent = AgentConfig::r2r_ce();
    let cs = Arc::new(ContinuousScene::new(&scene.mesh, &agent).unwrap());
    let referee = Referee::new(&scene.mesh);
    let mut sim = ContinuousSim::new(cs.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let starts: Vec<[f64; 3]> = (0..2)
        .flat_map(|f| on_floor(&scene, cs.grid(), f))
        .collect();
    let goal = starts[0];
    let (mut proposed, mut walked, mut close, mut time) = (0, 0, 0, 0.0);
    for (e, &start) in starts.iter().enumerate().take(12) {
        sim.reset(start, rng.random_range(-3.0..3.0), goal).unwrap();
        for _ in 0..4 {
            let t = Instant::now();
            let ws = sim.waypoints().to_vec();
            time += t.elapsed().as_secs_f64();
            assert!(ws.len() <= 5);
            if ws.is_empty() {
                break;
            }
            let here = sim.state().position;
            for w in &ws {
                // Not behind a wall: the straight line half a metre above the feet, from here to
                // the landing place, crosses no surface.
                let a = [here[0], here[1], here[2] + 0.5];
                let b = [w.position[0], w.position[1], w.position[2] + 0.5];
                let dir = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let len = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
                let unit = dir.map(|v| v / len);
                let hit = cs.world().cast_ray(a, unit, len);
                assert!(
                    hit.is_none(),
                    "episode {e}: waypoint {w:?} from {here:?} is behind a surface: {hit:?}"
                );
            }
            proposed += ws.len();
            let k = rng.random_range(0..ws.len());
            let w = ws[k];
            let out = sim.step_waypoint(k).unwrap();
            let p = sim.state().position;
            if let Some(fault) = referee.fault(p, agent.radius, agent.height) {
                panic!("after waypoint {w:?}: {fault}");
            }
            let miss = ((p[0] - w.position[0]).powi(2) + (p[1] - w.position[1]).powi(2)).sqrt();
            assert!(
                miss < 0.15,
                "waypoint {w:?} reached {p:?}: {miss:.3} m off (collided: {})",
                out.collided
            );
            close += (!out.collided) as usize;
            walked += 1;
            assert_eq!(
                out.actions,
                w.turns.unsigned_abs() as usize + w.forward_steps
            );
        }
    }
    eprintln!(
        "{proposed} waypoints proposed, {walked} walked, {close} of them without a collision; {:.2} ms per proposal",
        time * 1e3 / walked.max(1) as f64
    );
    assert!(proposed > 50);
}

#[test]
fn bad_starts_goals_and_actions_are_refused() {
    let scene = house(14, 2);
    let cs = Arc::new(ContinuousScene::new(&scene.mesh, &AgentConfig::r2r_ce()).unwrap());
    let mut sim = ContinuousSim::new(cs.clone());
    let good = on_floor(&scene, cs.grid(), 0)[0];
    let err = |r: spatialnav_env::Result<()>| r.unwrap_err().to_string();
    // Never reset.
    assert!(sim
        .step(LowLevelAction::MoveForward)
        .unwrap_err()
        .to_string()
        .contains("never started"));
    assert!(err(sim.reset(good, 0.0, [good[0], good[1], good[2] + 1.0])).contains("on no floor"));
    assert!(err(sim.reset(good, 0.0, [1e4, 0.0, 0.0])).contains("on no floor"));
    assert!(err(sim.reset([f64::NAN, 0.0, 0.0], 0.0, good)).contains("not a finite pose"));
    assert!(err(sim.reset(good, f64::INFINITY, good)).contains("not a finite pose"));
    assert!(err(sim.reset(good, 0.0, [f64::NAN, 1.0, 0.0])).contains("not a finite point"));
    // Inside a wall: the centre of a wall box.
    let wall = (0..scene.mesh.len())
        .find(|&t| {
            scene.mesh.categories[t] == spatialnav_scenes::Category::WALL
                && scene.mesh.normal(t)[2] > 0.9
        })
        .unwrap();
    let c = scene.mesh.triangle(wall);
    let inside = [
        (c[0][0] + c[1][0] + c[2][0]) as f64 / 3.0,
        (c[0][1] + c[1][1] + c[2][1]) as f64 / 3.0,
        good[2],
    ];
    let e = err(sim.reset(inside, 0.0, good));
    assert!(
        e.contains("inside geometry") || e.contains("off the navigable grid"),
        "{e}"
    );
    // In mid-air, above the house.
    let e = err(sim.reset([good[0], good[1], good[2] + 20.0], 0.0, good));
    assert!(e.contains("not above a floor"), "{e}");
    // Off the grid: outside the house, on no floor at all.
    let e = err(sim.reset([-50.0, -50.0, 0.0], 0.0, good));
    assert!(
        e.contains("not above a floor") || e.contains("off the navigable grid"),
        "{e}"
    );
    // R2R-CE has no tilt; waypoint index out of range; stepping after STOP.
    sim.reset(good, 0.0, good).unwrap();
    assert!(sim
        .step(LowLevelAction::LookUp)
        .unwrap_err()
        .to_string()
        .contains("no tilt"));
    assert!(sim
        .step_waypoint(99)
        .unwrap_err()
        .to_string()
        .contains("candidates here"));
    sim.step(LowLevelAction::Stop).unwrap();
    assert!(sim.state().stopped && sim.state().done);
    assert!(sim
        .step(LowLevelAction::TurnLeft)
        .unwrap_err()
        .to_string()
        .contains("episode is over"));
    // RxR-CE tilts, clamped at ±90°.
    let rxr = Arc::new(ContinuousScene::new(&scene.mesh, &AgentConfig::rxr_ce()).unwrap());
    let mut sim = ContinuousSim::new(rxr);
    sim.reset(good, 0.0, good).unwrap();
    for _ in 0..5 {
        sim.step(LowLevelAction::LookUp).unwrap();
    }
    assert!((sim.state().elevation - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    sim.step(LowLevelAction::LookDown).unwrap();
    assert!((sim.state().elevation - 60f64.to_radians()).abs() < 1e-9);
}

/// Random low-level actions from up to `episodes` starts at the most open places of a mesh
/// (300 actions each), every pose checked by the referee; returns (episodes, steps).
fn walk_randomly(name: &str, mesh: &spatialnav_scenes::TriMesh, episodes: usize) -> (usize, usize) {
    let agent = AgentConfig::r2r_ce();
    let cs = Arc::new(ContinuousScene::new(mesh, &agent).unwrap());
    let referee = Referee::new(mesh);
    let grid = cs.grid();
    assert!(
        grid.len() > 100,
        "{name}: only {} places to stand",
        grid.len()
    );
    // Start at places of the largest open area: the nodes with the most clearance.
    let mut nodes: Vec<u32> = (0..grid.len() as u32).collect();
    nodes.sort_by(|&a, &b| grid.clearance(b).total_cmp(&grid.clearance(a)));
    let mut sim = ContinuousSim::new(cs.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut steps, mut started) = (0, 0);
    for &n in nodes.iter().step_by(37).take(episodes) {
        let start = grid.position(n);
        let goal = grid.position(nodes[rng.random_range(0..nodes.len() / 4)]);
        if sim.reset(start, rng.random_range(-3.0..3.0), goal).is_err() {
            continue;
        }
        started += 1;
        for _ in 0..300 {
            let a = match rng.random_range(0..4) {
                0 | 1 => LowLevelAction::MoveForward,
                2 => LowLevelAction::TurnLeft,
                _ => LowLevelAction::TurnRight,
            };
            sim.step(a).unwrap();
            steps += 1;
            let p = sim.state().position;
            if let Some(fault) = referee.fault(p, agent.radius, agent.height) {
                panic!("{name}: {fault}");
            }
        }
    }
    eprintln!(
        "{name}: {} triangles, {} places, {started} episodes, {steps} steps",
        mesh.len(),
        grid.len()
    );
    (started, steps)
}

#[test]
fn the_agent_walks_the_habitat_test_scenes() {
    let Some(dir) = data_dir_for_test(
        "continuous simulator in habitat test scenes",
        &["habitat/simple_room.glb", "habitat/stage_floor1.glb"],
    ) else {
        return;
    };
    for name in ["simple_room.glb", "stage_floor1.glb"] {
        // Placed as their stage configs say (simple_room is authored z up).
        let mesh = read_stage(&dir.join("habitat").join(name)).unwrap();
        let (episodes, _) = walk_randomly(name, &mesh, 8);
        assert!(
            episodes >= 3,
            "{name}: only {episodes} episodes could start"
        );
    }
}

#[test]
fn the_agent_walks_the_procthor_houses() {
    let Some(dir) = data_dir_for_test(
        "continuous simulator in the ProcTHOR houses",
        &["procthor/asset-database.json"],
    ) else {
        return;
    };
    let houses = spatialnav_scenes::sources::procthor::read_data_dir(&dir).unwrap();
    assert!(houses.len() >= 10, "{} houses", houses.len());
    for house in &houses {
        let (episodes, _) = walk_randomly(house.id(), &house.mesh, 3);
        assert!(
            episodes >= 2,
            "{}: only {episodes} episodes could start",
            house.id()
        );
    }
}
