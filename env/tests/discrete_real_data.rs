//! The discrete simulator and the vectorised env on real R2R val_unseen episodes.

use std::sync::Arc;

use spatialnav_env::{Action, DiscreteConfig, DiscreteVecEnv, DiscreteWorld, Task};
use spatialnav_scenes::data_dir_for_test;

fn world() -> Option<Arc<DiscreteWorld>> {
    let dir = data_dir_for_test("R2R val_unseen discrete world", &[])?;
    Some(Arc::new(
        DiscreteWorld::open(&dir, Task::R2r, "val_unseen", DiscreteConfig::default())
            .expect("val_unseen loads"),
    ))
}

#[test]
fn oracle_reaches_every_goal_and_follows_the_shortest_path() {
    let Some(world) = world() else { return };
    assert_eq!(world.len(), 783 * 3);
    for i in 0..world.len() {
        let mut sim = world.start(i).unwrap();
        let start = sim.state().viewpoint;
        let goal = sim.goals()[0];
        loop {
            let a = sim.oracle_action();
            if sim.step(&a).unwrap().terminated {
                break;
            }
        }
        assert!(sim.goal_distance() < 1e-9, "{}", sim.episode().instr_id);
        let expected = sim.graph().shortest_path(start, goal).unwrap();
        let walked: Vec<usize> = sim.trajectory().iter().map(|s| s.viewpoint).collect();
        assert_eq!(walked, expected);
    }
}

#[test]
fn every_candidate_is_a_graph_neighbour_with_consistent_geometry() {
    let Some(world) = world() else { return };
    let sim = world.start(0).unwrap();
    let g = sim.graph().clone();
    let here = sim.state().viewpoint;
    assert_eq!(sim.candidates().len(), g.neighbours(here).len());
    for c in sim.candidates() {
        assert!(g.is_edge(here, c.viewpoint));
        let d = spatialnav_scenes::distance(
            &g.viewpoint(here).position,
            &g.viewpoint(c.viewpoint).position,
        );
        assert!((d - c.distance).abs() < 1e-12);
        assert!(
            c.rel_heading > -std::f64::consts::PI - 1e-12
                && c.rel_heading <= std::f64::consts::PI + 1e-12
        );
    }
    let angles: Vec<f64> = sim
        .candidates()
        .iter()
        .map(|c| c.rel_heading.hypot(c.rel_elevation))
        .collect();
    assert!(
        angles.windows(2).all(|w| w[0] <= w[1]),
        "sorted by angular distance: {angles:?}"
    );
}

fn random_run(world: &Arc<DiscreteWorld>, num_envs: usize, threads: usize) -> (Vec<f64>, Vec<i64>) {
    let mut env = DiscreteVecEnv::new(world.clone(), num_envs, 16, 0, threads, true, 7).unwrap();
    let mut rewards = Vec::new();
    let mut episodes = Vec::new();
    let mut state: u64 = 12345;
    for _ in 0..200 {
        let obs = env.obs();
        let actions: Vec<i64> = obs
            .candidate_count
            .iter()
            .map(|&k| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 33) % (k as u64 + 1)) as i64
            })
            .collect();
        env.step(&actions, None).unwrap();
        rewards.extend_from_slice(&env.obs().reward);
        episodes.extend_from_slice(&env.obs().episode);
    }
    (rewards, episodes)
}

#[test]
fn vector_env_is_deterministic_across_thread_counts() {
    let Some(world) = world() else { return };
    let one = random_run(&world, 16, 1);
    let two = random_run(&world, 16, 2);
    assert_eq!(one, two);
    // Large enough batches are stepped on the pool: the same results there too.
    let n = spatialnav_env::discrete::vector::PARALLEL_MIN_ENVS;
    assert_eq!(random_run(&world, n, 1), random_run(&world, n, 2));
    assert!(
        one.1.iter().collect::<std::collections::HashSet<_>>().len() > 16,
        "autoreset draws new episodes"
    );
}

#[test]
fn vector_env_treats_padded_slots_as_staying_and_checks_shapes() {
    let Some(world) = world() else { return };
    let mut env = DiscreteVecEnv::new(world.clone(), 2, 16, 0, 1, false, 0).unwrap();
    let before = env.obs().pose.clone();
    // Outside the action space: an error, and nothing moves.
    assert!(env.step(&[99, -3], None).is_err());
    assert_eq!(env.obs().step, vec![0, 0]);
    // The last slot is padded at these viewpoints: inside the space, it stays put.
    env.step(&[16, 16], None).unwrap();
    assert_eq!(env.obs().pose, before, "padded slots do not move");
    assert_eq!(env.obs().step, vec![1, 1], "but they use a decision");
    assert!(env.step(&[1], None).is_err(), "one action per sub-env");
    assert!(
        DiscreteVecEnv::new(world, 2, 4, 0, 1, false, 0).is_err(),
        "too few candidate slots"
    );
    let _ = Action::Move(0);
}
