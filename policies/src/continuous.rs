//! Rollouts in continuous space with VLN-CE's low-level actions: the baselines (`oracle`, a
//! geodesic path follower that reads the goal; `random`, uniform over MOVE_FORWARD, TURN_LEFT
//! and TURN_RIGHT until the step limit; `forward`, MOVE_FORWARD until a move collides, then
//! STOP), run over a [`ContinuousWorld`] in parallel, scored as VLN-CE scores them, and written
//! as a run folder: `predictions.json` (VLN-CE's leaderboard form, habitat frame:
//! `{episode_id: [{"position", "heading", "stop"}]}`), `episodes.jsonl` and `metrics.json`.

use std::collections::BTreeMap;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde_json::{json, Value};
use spatialnav_env::continuous::{ContinuousRecord, ContinuousWorld, LowLevelAction};
use spatialnav_env::task::vlnce::world_to_habitat;

use crate::error::{PolicyError, Result};
use crate::runner::{episode_seed, select_episodes_n};

/// The low-level baselines.
pub const LOW_LEVEL_POLICIES: [(&str, &str); 3] = [
    ("oracle", "the geodesic path follower (reads the goal)"),
    (
        "random",
        "uniform over MOVE_FORWARD, TURN_LEFT, TURN_RIGHT until the step limit",
    ),
    ("forward", "MOVE_FORWARD until a move collides, then STOP"),
];

/// The metrics `metrics.json` reports, in order.
pub const CONTINUOUS_METRICS: [&str; 10] = [
    "TL",
    "NE",
    "OSR",
    "SR",
    "SPL",
    "nDTW",
    "SDTW",
    "nDTW_exact",
    "collisions",
    "steps",
];

/// Walks episode `index` with a baseline.
pub fn walk(
    world: &ContinuousWorld,
    index: usize,
    policy: &str,
    seed: u64,
) -> Result<ContinuousRecord> {
    let mut sim = world.start(index)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut poses = vec![(sim.state().position, sim.state().heading)];
    let mut actions = Vec::new();
    while !sim.state().done {
        let action = match policy {
            "oracle" => sim.oracle_action(),
            "random" => [LowLevelAction::MoveForward, LowLevelAction::TurnLeft, LowLevelAction::TurnRight]
                [rng.random_range(0..3)],
            "forward" => LowLevelAction::MoveForward,
            other => {
                return Err(PolicyError::Setting(format!(
                    "policy {other:?} does not run in continuous space with low-level actions: expected one of {}",
                    LOW_LEVEL_POLICIES.map(|p| p.0).join(", ")
                )))
            }
        };
        let outcome = sim.step(action)?;
        actions.push(action);
        poses.push((sim.state().position, sim.state().heading));
        if policy == "forward" && outcome.collided && !sim.state().done {
            sim.step(LowLevelAction::Stop)?;
            actions.push(LowLevelAction::Stop);
            poses.push((sim.state().position, sim.state().heading));
        }
    }
    let e = &world.episodes()[index];
    Ok(ContinuousRecord {
        episode_id: e.episode_id.clone(),
        scan: e.scan.clone(),
        score: world.score(index, &sim, &poses)?,
        poses,
        actions,
        stopped: sim.state().stopped,
    })
}

/// Walks the selected episodes (all, or a seeded sample of `episodes`) on the worker pool.
pub fn rollout_continuous(
    world: &ContinuousWorld,
    policy: &str,
    episodes: Option<usize>,
    seed: u64,
) -> Result<Vec<ContinuousRecord>> {
    let chosen = select_episodes_n(world.episodes().len(), episodes, seed);
    spatialnav_scenes::worker_pool::install(|| {
        chosen
            .par_iter()
            .map(|&i| walk(world, i, policy, episode_seed(seed, i)))
            .collect()
    })
}

/// The mean of every metric over the records, with `episodes`.
pub fn summarize_continuous(records: &[ContinuousRecord]) -> BTreeMap<String, f64> {
    let n = records.len().max(1) as f64;
    let mut out = BTreeMap::new();
    for r in records {
        let v = serde_json::to_value(&r.score).expect("scores serialise");
        for (k, x) in v.as_object().into_iter().flatten() {
            *out.entry(k.clone()).or_insert(0.0) += x.as_f64().unwrap_or(0.0) / n;
        }
    }
    out.insert("episodes".into(), records.len() as f64);
    out
}

/// Writes a run folder (created; an existing one is refused): predictions, records, metrics.
pub fn write_continuous_run(
    dir: &Path,
    records: &[ContinuousRecord],
    identity: Value,
) -> Result<BTreeMap<String, f64>> {
    let io = |e: std::io::Error| PolicyError::Setting(format!("{}: {e}", dir.display()));
    if dir.exists() && std::fs::read_dir(dir).map_err(io)?.next().is_some() {
        return Err(PolicyError::Setting(format!(
            "{}: the folder exists and is not empty (a continuous run is written whole)",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir).map_err(io)?;
    let predictions: serde_json::Map<String, Value> = records
        .iter()
        .map(|r| {
            let n = r.poses.len();
            let steps: Vec<Value> = r
                .poses
                .iter()
                .enumerate()
                .map(|(k, (p, h))| json!({"position": world_to_habitat(*p), "heading": h, "stop": r.stopped && k + 1 == n}))
                .collect();
            (r.episode_id.clone(), Value::Array(steps))
        })
        .collect();
    let write = |name: &str, text: String| std::fs::write(dir.join(name), text).map_err(io);
    write(
        "predictions.json",
        serde_json::to_string(&predictions).expect("serialises"),
    )?;
    let mut lines = String::new();
    for r in records {
        let actions: Vec<&str> = r.actions.iter().map(|a| a.name()).collect();
        lines.push_str(&serde_json::to_string(&json!({"episode_id": r.episode_id, "scan": r.scan, "actions": actions, "stopped": r.stopped, "score": r.score})).expect("serialises"));
        lines.push('\n');
    }
    write("episodes.jsonl", lines)?;
    let summary = summarize_continuous(records);
    let mut metrics = serde_json::Map::new();
    for k in CONTINUOUS_METRICS {
        metrics.insert(k.into(), json!(summary.get(k).copied().unwrap_or(0.0)));
    }
    metrics.insert("episodes".into(), json!(records.len()));
    if let Value::Object(extra) = identity {
        metrics.extend(extra);
    }
    write(
        "metrics.json",
        serde_json::to_string_pretty(&metrics).expect("serialises"),
    )?;
    Ok(summary)
}
