//! Baseline rollouts on real R2R and REVERIE val_unseen episodes.

use std::sync::Arc;

use spatialnav_env::{DiscreteConfig, DiscreteWorld, Task};
use spatialnav_policies::{rollout, PolicyRegistry, PolicySetup, RolloutConfig, StopSignal};
use spatialnav_scenes::data_dir_for_test;

fn world(task: Task) -> Option<Arc<DiscreteWorld>> {
    let dir = data_dir_for_test(&format!("{} val_unseen rollouts", task.name()), &[])?;
    Some(Arc::new(
        DiscreteWorld::open(&dir, task, "val_unseen", DiscreteConfig::default()).unwrap(),
    ))
}

fn run(
    world: &DiscreteWorld,
    policy: &str,
    threads: usize,
    episodes: Option<usize>,
) -> spatialnav_policies::RolloutResult {
    let agent = PolicyRegistry::default()
        .build(policy, &PolicySetup::default())
        .unwrap();
    let config = RolloutConfig {
        episodes,
        seed: 11,
        concurrency: threads,
        scenes: None,
        ..RolloutConfig::default()
    };
    rollout(world, &agent, &config, &|_| {}, &StopSignal::default()).unwrap()
}

#[test]
fn oracle_succeeds_everywhere_with_shortest_path_metrics() {
    let Some(w) = world(Task::R2r) else { return };
    let r = run(&w, "oracle", 2, None);
    assert_eq!(r.records.len(), 2349);
    assert_eq!(r.summary["SR"], 1.0);
    assert_eq!(r.summary["SPL"], 1.0);
    assert!(
        (r.summary["TL"] - 9.479686302659548).abs() < 1e-9,
        "{}",
        r.summary["TL"]
    );
    assert!(r.records.iter().all(|x| x.stopped));
}

#[test]
fn stop_policy_scores_like_the_stop_at_start_agent() {
    let Some(w) = world(Task::R2r) else { return };
    let r = run(&w, "stop", 1, None);
    assert_eq!(r.summary["TL"], 0.0);
    assert!((r.summary["NE"] - 9.479686302659548).abs() < 1e-9);
    assert_eq!(r.summary["SR"], 0.0);
}

#[test]
fn random_rollouts_repeat_with_any_thread_count() {
    let Some(w) = world(Task::R2r) else { return };
    let a = run(&w, "random", 1, Some(300));
    let b = run(&w, "random", 2, Some(300));
    assert_eq!(a.records, b.records);
    assert_eq!(a.records.len(), 300);
    assert!(
        a.records
            .iter()
            .all(|r| !r.stopped && r.trajectory.len() == 16),
        "random walks hit the 15-step limit"
    );
    assert!(a.summary["SR"] < 0.2);
}

#[test]
fn forward_policy_moves_and_stops_on_its_own() {
    let Some(w) = world(Task::R2r) else { return };
    let r = run(&w, "forward", 2, Some(200));
    assert!(r.records.iter().any(|x| x.stopped));
    assert!(r.summary["TL"] > 1.0);
}

#[test]
fn reverie_oracle_finds_and_grounds_every_object() {
    let Some(w) = world(Task::Reverie) else {
        return;
    };
    let r = run(&w, "oracle", 2, None);
    assert_eq!(r.summary["SR"], 1.0);
    assert_eq!(r.summary["RGS"], 1.0);
    assert_eq!(r.summary["RGSPL"], r.summary["SPL"]);
}

#[test]
fn unknown_policy_names_the_known_ones() {
    let e = PolicyRegistry::default()
        .build("nope", &PolicySetup::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("oracle") && e.contains("random"), "{e}");
    // An LLM policy without an endpoint says what to give it.
    let e = PolicyRegistry::default()
        .build("spatialnav", &PolicySetup::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--llm-base-url") && e.contains("--llm-model"),
        "{e}"
    );
}

/// The grounding policy from Rust: the real scans' explored scene comes from the data
/// directory's object boxes; a sample of R2R and REVERIE val_unseen.
#[test]
fn grounding_plans_over_the_real_scans() {
    use spatialnav_env::observe::observer::SceneSource;
    for (task, least) in [(Task::R2r, 0.35), (Task::Reverie, 0.45)] {
        let Some(w) = world(task) else { return };
        let dir = data_dir_for_test("grounding rollouts", &[]).unwrap();
        let agent = PolicyRegistry::default()
            .build("grounding", &PolicySetup::default())
            .unwrap();
        let config = RolloutConfig {
            episodes: Some(400),
            seed: 5,
            concurrency: 2,
            scenes: Some(SceneSource::Dataset(dir)),
            ..RolloutConfig::default()
        };
        let r = rollout(w.as_ref(), &agent, &config, &|_| {}, &StopSignal::default()).unwrap();
        println!("{} grounding on 400 episodes: {:?}", task.name(), r.summary);
        assert!(r.summary["SR"] >= least, "{:?}", r.summary);
        assert!(r.records.iter().all(|x| x.stopped));
        if task == Task::Reverie {
            assert!(r.records.iter().any(|x| x.pred_obj_id.is_some()));
        }
    }
}
