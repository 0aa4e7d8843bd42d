//! Stopping a rollout early (Ctrl-C) and failing policies, on the built-in houses.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use spatialnav_env::house_dataset::builtin_world;
use spatialnav_env::{Action, DiscreteConfig, DiscreteSim, DiscreteWorld, Task};
use spatialnav_policies::{
    rollout, rollout_to_dir, OraclePolicy, Policy, PolicyError, RolloutConfig, StopSignal,
};

/// The oracle, which asks the run to stop once `after` decisions were taken over all episodes.
struct StopsTheRun {
    decisions: Arc<AtomicUsize>,
    after: usize,
    stop: StopSignal,
}

impl Policy for StopsTheRun {
    fn act(&mut self, sim: &DiscreteSim) -> spatialnav_policies::Result<Action> {
        if self.decisions.fetch_add(1, Ordering::SeqCst) + 1 >= self.after {
            self.stop.request();
        }
        OraclePolicy.act(sim)
    }
}

/// Fails in one episode; the rest move on.
struct FailsOnce {
    target: usize,
    index: usize,
}

impl Policy for FailsOnce {
    fn act(&mut self, sim: &DiscreteSim) -> spatialnav_policies::Result<Action> {
        if self.index == self.target {
            return Err(PolicyError::Act {
                instr_id: sim.episode().instr_id.clone(),
                message: "boom".into(),
            });
        }
        OraclePolicy.act(sim)
    }
}

fn world() -> DiscreteWorld {
    builtin_world(Task::R2r, DiscreteConfig::default()).unwrap()
}

#[test]
fn a_stop_request_ends_the_run_with_the_finished_episodes_written_as_partial() {
    let world = world();
    let dir = std::env::temp_dir().join(format!("spatialnav-stop-{}", std::process::id()));
    for threads in [1, 2] {
        let stop = StopSignal::default();
        let decisions = Arc::new(AtomicUsize::new(0));
        let make = |_seed: u64| -> Box<dyn Policy> {
            Box::new(StopsTheRun {
                decisions: decisions.clone(),
                after: 40,
                stop: stop.clone(),
            })
        };
        let config = RolloutConfig {
            episodes: None,
            seed: 0,
            threads,
        };
        let r = rollout_to_dir(&world, &make, &config, &dir, &BTreeMap::new(), &stop).unwrap();
        assert!(r.interrupted, "threads {threads}");
        assert_eq!(r.planned, world.len());
        assert!(
            !r.records.is_empty() && r.records.len() < 40,
            "{}",
            r.records.len()
        );
        // Only finished episodes are scored: the oracle succeeds in every one of them.
        assert_eq!(r.summary["SR"], 1.0);
        // The run took at most one more decision per worker after the request.
        assert!(decisions.load(Ordering::SeqCst) <= 40 + threads);
        let metrics: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap())
                .unwrap();
        assert_eq!(metrics["partial"], true);
        assert_eq!(metrics["episodes"], r.records.len());
        assert_eq!(metrics["episodes_planned"], world.len());
        let predictions: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("predictions.json")).unwrap())
                .unwrap();
        assert_eq!(predictions.as_array().unwrap().len(), r.records.len());
        let lines = std::fs::read_to_string(dir.join("episodes.jsonl")).unwrap();
        assert_eq!(lines.lines().count(), r.records.len());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_complete_run_is_not_partial() {
    let world = world();
    let make = |_seed: u64| -> Box<dyn Policy> { Box::new(OraclePolicy) };
    let r = rollout(
        &world,
        &make,
        &RolloutConfig::default(),
        &|_| {},
        &StopSignal::default(),
    )
    .unwrap();
    assert!(!r.interrupted);
    assert_eq!((r.records.len(), r.planned), (world.len(), world.len()));
}

#[test]
fn a_failing_policy_stops_the_run_and_reports_its_episode() {
    let world = world();
    let started = AtomicUsize::new(0);
    let make = |_seed: u64| -> Box<dyn Policy> {
        Box::new(FailsOnce {
            target: 3,
            index: started.fetch_add(1, Ordering::SeqCst),
        })
    };
    let e = rollout(
        &world,
        &make,
        &RolloutConfig::default(),
        &|_| {},
        &StopSignal::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("boom"), "{e}");
    // One worker: the episodes after the failing one never start.
    assert_eq!(started.load(Ordering::SeqCst), 4);
}
