//! The vector env's action space and its expert on the built-in houses.

use std::sync::Arc;

use spatialnav_env::discrete::vector::{check_action, default_candidate_slots};
use spatialnav_env::synthetic::house_dataset::builtin_world;
use spatialnav_env::task::metrics::score_episode;
use spatialnav_env::{DiscreteConfig, DiscreteVecEnv, Metrics, Task};

fn vec_env(task: Task, n: usize) -> DiscreteVecEnv {
    let world = Arc::new(builtin_world(task, DiscreteConfig::default()).unwrap());
    let (k, o) = (default_candidate_slots(&world), world.max_visible_objects());
    DiscreteVecEnv::new(world, n, k, o, 1, true, 0).unwrap()
}

#[test]
fn actions_outside_the_space_are_errors_and_padded_slots_are_not() {
    let mut env = vec_env(Task::R2r, 2);
    let k = env.max_candidates() as i64;
    for bad in [k + 1, 999, -1] {
        let e = env.step(&[0, bad], None).unwrap_err().to_string();
        assert!(
            e.contains("sub-env 1") && e.contains(&bad.to_string()),
            "{e}"
        );
    }
    // Nothing was stepped by the rejected calls.
    assert!(env.obs().step.iter().all(|&s| s == 0));
    // The last slot is inside the space (a padded slot when the viewpoint has fewer
    // candidates): it stays put.
    env.step(&[k, k], None).unwrap();
    assert!(check_action(0, 1, 4, 0).is_err());
    assert!(check_action(4, 0, 4, 0).is_ok());
}

#[test]
fn the_reverie_expert_names_the_target_and_succeeds() {
    let n = 4;
    let mut env = vec_env(Task::Reverie, n);
    let mut finished = 0;
    let mut steps = 0;
    while finished < 12 {
        let moves = env.obs().oracle_action.clone();
        let objects = env.obs().oracle_object.clone();
        for i in 0..n {
            if moves[i] == 0 {
                assert!(objects[i] > 0, "the expert stops without naming an object");
                let slot = env.obs().objects[i * env.max_objects() + objects[i] as usize - 1];
                let sim = &env.sims()[i];
                let target = &sim.episode().target.as_ref().unwrap().obj_id;
                assert_eq!(slot.to_string(), *target);
            }
        }
        env.step(&moves, Some(&objects)).unwrap();
        for i in 0..n {
            if env.obs().terminated[i] {
                let sim = &env.sims()[i];
                let ids = sim.trajectory_ids();
                let score = score_episode(sim.episode(), sim.graph(), &ids, sim.predicted_object())
                    .unwrap();
                match score.metrics {
                    Metrics::Reverie(m) => assert_eq!((m.success, m.rgs), (1.0, 1.0)),
                    other => panic!("not REVERIE metrics: {other:?}"),
                }
                finished += 1;
            }
        }
        steps += 1;
        assert!(steps < 500, "the expert did not finish episodes");
    }
}
