//! Stopping a rollout early (Ctrl-C) and failing policies, on the built-in houses.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use spatialnav_env::observe::observation::Observation;
use spatialnav_env::synthetic::house_dataset::builtin_world;
use spatialnav_env::{DiscreteConfig, DiscreteWorld, Task};
use spatialnav_policies::{
    rollout, rollout_to_dir, Agent, Decision, Needs, OraclePolicy, Policy, PolicyError,
    RolloutConfig, StopSignal,
};

/// What the oracle needs: the goal.
fn oracle_needs() -> Needs {
    Needs {
        privileged: true,
        ..Needs::default()
    }
}

fn config(concurrency: usize) -> RolloutConfig {
    RolloutConfig {
        concurrency,
        ..RolloutConfig::default()
    }
}

/// The oracle, which asks the run to stop once `after` decisions were taken over all episodes.
struct StopsTheRun {
    decisions: Arc<AtomicUsize>,
    after: usize,
    stop: StopSignal,
}

impl Policy for StopsTheRun {
    fn act(&mut self, obs: &Observation) -> spatialnav_policies::Result<Decision> {
        if self.decisions.fetch_add(1, Ordering::SeqCst) + 1 >= self.after {
            self.stop.request();
        }
        OraclePolicy.act(obs)
    }
}

/// Fails in one episode; the rest move on.
struct FailsOnce {
    target: usize,
    index: usize,
}

impl Policy for FailsOnce {
    fn act(&mut self, obs: &Observation) -> spatialnav_policies::Result<Decision> {
        if self.index == self.target {
            return Err(PolicyError::Act {
                instr_id: obs.instr_id.clone(),
                message: "boom".into(),
            });
        }
        OraclePolicy.act(obs)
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
        let _ = std::fs::remove_dir_all(&dir);
        let stop = StopSignal::default();
        let decisions = Arc::new(AtomicUsize::new(0));
        let (d, s) = (decisions.clone(), stop.clone());
        let agent = Agent::new("stops-the-run", oracle_needs(), move |_seed| {
            Ok(Box::new(StopsTheRun {
                decisions: d.clone(),
                after: 40,
                stop: s.clone(),
            }))
        });
        let r = rollout_to_dir(
            &world,
            &agent,
            &config(threads),
            &dir,
            &BTreeMap::new(),
            &BTreeMap::new(),
            &stop,
        )
        .unwrap();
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
    let agent = Agent::new("oracle", oracle_needs(), |_| Ok(Box::new(OraclePolicy)));
    let r = rollout(
        &world,
        &agent,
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
    let started = Arc::new(AtomicUsize::new(0));
    let counter = started.clone();
    let agent = Agent::new("fails-once", oracle_needs(), move |_| {
        Ok(Box::new(FailsOnce {
            target: 3,
            index: counter.fetch_add(1, Ordering::SeqCst),
        }))
    });
    let e = rollout(
        &world,
        &agent,
        &RolloutConfig::default(),
        &|_| {},
        &StopSignal::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("boom"), "{e}");
    // One worker: the episodes after the failing one never start.
    assert_eq!(started.load(Ordering::SeqCst), 4);
}

#[test]
fn a_killed_run_resumes_with_every_episode_once() {
    let world = world();
    let dir = std::env::temp_dir().join(format!("spatialnav-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let agent = Agent::new("oracle", oracle_needs(), |_| Ok(Box::new(OraclePolicy)));
    let identity: BTreeMap<String, serde_json::Value> =
        [("policy".to_string(), "oracle".into())].into();
    let run = |stop: &StopSignal| {
        rollout_to_dir(
            &world,
            &agent,
            &config(2),
            &dir,
            &identity,
            &BTreeMap::new(),
            stop,
        )
    };
    let full = run(&StopSignal::default()).unwrap();
    // A kill mid-way: keep the first 25 lines and half of the 26th.
    let text = std::fs::read_to_string(dir.join("episodes.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let torn = format!(
        "{}\n{}",
        lines[..25].join("\n"),
        &lines[25][..lines[25].len() / 2]
    );
    std::fs::write(dir.join("episodes.jsonl"), torn).unwrap();
    let resumed = run(&StopSignal::default()).unwrap();
    assert_eq!(resumed.resumed, 25);
    // A line torn inside a multi-byte character (thoughts hold "90°") is dropped the same way.
    let text = std::fs::read_to_string(dir.join("episodes.jsonl")).unwrap();
    let mut bytes: Vec<u8> = text
        .lines()
        .take(25)
        .flat_map(|l| format!("{l}\n").into_bytes())
        .collect();
    bytes.extend_from_slice(b"{\"instr_id\":\"zz\",\"thought\":\"90\xc2");
    std::fs::write(dir.join("episodes.jsonl"), bytes).unwrap();
    assert_eq!(run(&StopSignal::default()).unwrap().resumed, 25);
    // While a run holds the folder, a second one is refused.
    let all: Vec<usize> = (0..world.len()).collect();
    let holder = spatialnav_policies::RolloutWriter::open(&dir, &world, &all, &identity);
    assert!(holder.is_ok());
    let e = run(&StopSignal::default()).unwrap_err().to_string();
    assert!(e.contains("in use by another run"), "{e}");
    drop(holder);
    assert!(!resumed.interrupted);
    assert_eq!(resumed.records, full.records);
    let text = std::fs::read_to_string(dir.join("episodes.jsonl")).unwrap();
    let mut ids: Vec<String> = text
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["instr_id"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_eq!(ids.len(), world.len());
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), world.len(), "no episode twice");
    // Another setup in the same folder is refused, naming what differs.
    let other: BTreeMap<String, serde_json::Value> =
        [("policy".to_string(), "random".into())].into();
    let e = rollout_to_dir(
        &world,
        &agent,
        &config(1),
        &dir,
        &other,
        &BTreeMap::new(),
        &StopSignal::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("another setup") && e.contains("policy"), "{e}");
    // A damaged line that is not the last is an error naming the line.
    let mut broken: Vec<String> = text.lines().map(str::to_string).collect();
    broken[3] = "{not json".into();
    std::fs::write(dir.join("episodes.jsonl"), broken.join("\n") + "\n").unwrap();
    let e = run(&StopSignal::default()).unwrap_err().to_string();
    assert!(e.contains("line 4"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
