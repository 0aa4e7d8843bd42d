//! Walking recorded episodes again (`runner::replay`): the same places, the observations of the
//! chosen decisions, and clear errors for a record that is not from the world.

use std::collections::BTreeSet;

use spatialnav_env::observe::observer::{Annotation, ObservationConfig, Observer, SceneSource};
use spatialnav_env::synthetic::house_dataset::builtin_world;
use spatialnav_env::{DiscreteConfig, DiscreteWorld, Task};
use spatialnav_policies::runner::{replay_episode, StoredEpisode};
use spatialnav_policies::{
    rollout, Agent, Needs, RandomPolicy, RolloutConfig, RolloutWorld, StopSignal,
};

fn world() -> DiscreteWorld {
    builtin_world(Task::R2r, DiscreteConfig::default()).unwrap()
}

/// The stored form of `n` random episodes, as `episodes.jsonl` holds them.
fn records(world: &DiscreteWorld, n: usize) -> Vec<StoredEpisode> {
    let agent = Agent::new("random", Needs::default(), |seed| {
        Ok(Box::new(RandomPolicy::new(seed)))
    });
    let config = RolloutConfig {
        episodes: Some(n),
        seed: 3,
        ..RolloutConfig::default()
    };
    let r = rollout(world, &agent, &config, &|_| {}, &StopSignal::default()).unwrap();
    r.records
        .iter()
        .map(|rec| serde_json::from_value(serde_json::to_value(rec).unwrap()).unwrap())
        .collect()
}

fn map_only() -> (Observer, Needs) {
    let config = ObservationConfig {
        spatial_map: Annotation::GroundTruth,
        ..ObservationConfig::default()
    };
    let needs = Needs {
        observation: config,
        privileged: false,
    };
    (Observer::new(config, SceneSource::Builtin).unwrap(), needs)
}

#[test]
fn a_replay_stands_where_the_record_stood_and_returns_only_the_asked_decisions() {
    let world = world();
    let (observer, needs) = map_only();
    for record in records(&world, 3) {
        let index = world.index_of(&record.instr_id).unwrap();
        let poses = record.trajectory.as_array().unwrap();
        let all: BTreeSet<usize> = (0..record.steps.len()).collect();
        let seen =
            replay_episode(&world, index, &record, &all, &observer, &needs, None, None).unwrap();
        assert_eq!(seen.len(), record.steps.len(), "{}", record.instr_id);
        // Decision k is taken where the walk stood after k moves (a STAY keeps the place).
        let mut places = vec![poses[0][0].as_str().unwrap().to_string()];
        for (k, s) in record.steps.iter().enumerate() {
            assert_eq!(seen[k].step, k);
            assert_eq!(&seen[k].observation.place, places.last().unwrap());
            assert!(seen[k].observation.components.spatial_map.is_some());
            assert!(seen[k].prompt.is_none() && seen[k].prompt_matches.is_none());
            if s.action != "STOP" && s.action != "STAY" {
                places.push(s.action.clone());
            }
        }
        let some: BTreeSet<usize> = [0, 99].into_iter().collect();
        let seen =
            replay_episode(&world, index, &record, &some, &observer, &needs, None, None).unwrap();
        assert_eq!(seen.iter().map(|s| s.step).collect::<Vec<_>>(), vec![0]);
    }
}

#[test]
fn a_record_from_another_world_is_an_error_that_says_so() {
    let world = world();
    let (observer, needs) = map_only();
    let record = records(&world, 1).remove(0);
    let index = world.index_of(&record.instr_id).unwrap();
    let none = BTreeSet::new();

    let mut moved = record.clone();
    let k = moved
        .steps
        .iter()
        .position(|s| s.action != "STOP" && s.action != "STAY")
        .expect("a random walk moves");
    moved.steps[k].action = "no-such-viewpoint".into();
    let e =
        replay_episode(&world, index, &moved, &none, &observer, &needs, None, None).unwrap_err();
    let text = e.to_string();
    assert!(text.contains(&record.instr_id), "{text}");
    assert!(text.contains(&format!("decision {k}")), "{text}");
    assert!(
        text.contains("no-such-viewpoint") && text.contains("not a candidate"),
        "{text}"
    );

    let mut short = record.clone();
    short.steps.truncate(k);
    let e =
        replay_episode(&world, index, &short, &none, &observer, &needs, None, None).unwrap_err();
    assert!(e.to_string().contains("the record ends after"), "{e}");

    // The world runs its episodes by index; the record names its own.
    assert_eq!(world.episode_id(index), record.instr_id);
}
