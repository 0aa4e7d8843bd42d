//! Rollouts in continuous space with VLN-CE's low-level actions (any other policy chooses
//! waypoints, executed as low-level actions: [`runs_low_level`]): the baselines (`oracle`, a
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

/// Whether `policy` runs with low-level actions: a low-level baseline on a low-level id. Every
/// other policy runs in the waypoint space, its choices executed as low-level actions
/// (VLN-CE's high-to-low), so on a low-level id its record is a low-level run all the same.
pub fn runs_low_level(policy: &str, waypoint_id: bool) -> bool {
    !waypoint_id && LOW_LEVEL_POLICIES.iter().any(|(name, _)| *name == policy)
}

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
    finish(world, index, &sim, poses, actions, Vec::new())
}

/// The record of a finished walk of episode `index`, scored.
fn finish(
    world: &ContinuousWorld,
    index: usize,
    sim: &spatialnav_env::continuous::ContinuousSim,
    poses: Vec<([f64; 3], f64)>,
    actions: Vec<LowLevelAction>,
    decisions: Vec<String>,
) -> Result<ContinuousRecord> {
    let e = &world.episodes()[index];
    Ok(ContinuousRecord {
        episode_id: e.episode_id.clone(),
        scan: e.scan.clone(),
        score: world.score(index, sim, &poses)?,
        poses,
        actions,
        decisions,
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
        let mut line = json!({"episode_id": r.episode_id, "scan": r.scan, "actions": actions, "stopped": r.stopped, "score": r.score});
        if !r.decisions.is_empty() {
            line["decisions"] = json!(r.decisions);
        }
        lines.push_str(&serde_json::to_string(&line).expect("serialises"));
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

/// Decisions a waypoint episode may take before it is cut off (the low-level step limit
/// still applies underneath).
pub const MAX_WAYPOINT_DECISIONS: usize = 40;

/// The camera above the agent's feet, where observations are rendered (m), defined with the
/// continuous simulator so that the depth sensor uses the same one.
pub use spatialnav_env::continuous::CAMERA_HEIGHT;

/// The waypoint oracle stops within this geodesic distance of the goal (m).
const ORACLE_REACH: f64 = 1.0;

/// Walks episode `index` of `world` in the waypoint action space with any [`Policy`]: each
/// decision sees an [`Observation`] whose candidates are the waypoints (ids `w1`…`w5`, their
/// direction, distance and landing place), with the components `observer` builds at the
/// agent's exact pose, and the goal when `needs.privileged` (the oracle's waypoint: the one
/// that brings the agent closest to the goal, or STOP within reach). The record holds every
/// low-level action and pose the waypoints expanded into (so its predictions are VLN-CE's
/// per-step form, scored as a low-level run's), and the decisions apart.
pub fn walk_waypoints(
    world: &ContinuousWorld,
    index: usize,
    policy: &mut dyn crate::policy::Policy,
    needs: &crate::policy::Needs,
    observer: Option<&spatialnav_env::observe::observer::Observer>,
) -> Result<ContinuousRecord> {
    use spatialnav_env::continuous::DistanceField;
    use spatialnav_env::observe::observation::{
        CandidateView, HistoryStep, Observation, Privileged,
    };
    use spatialnav_env::{Action, Task};
    let e = &world.episodes()[index];
    let scene = world
        .scene(&e.scan)
        .ok_or_else(|| PolicyError::Setting(format!("no scene {}", e.scan)))?;
    let field = DistanceField::new(scene.grid(), e.goal)?;
    let mut sim = world.start(index)?;
    let mut poses = vec![(sim.state().position, sim.state().heading)];
    let mut actions = Vec::new();
    let mut history: Vec<HistoryStep> = Vec::new();
    let place_of = |p: [f64; 3]| format!("{:.2},{:.2},{:.2}", p[0], p[1], p[2]);
    // One entry per decision: the history the policy sees is also the record's decisions.
    while !sim.state().done {
        let here = sim.state().position;
        let waypoints = sim.waypoints().to_vec();
        // The camera's place: the agent's and the waypoints' positions at camera height.
        let place = sim.agent_place(&e.scan, CAMERA_HEIGHT);
        let candidates: Vec<CandidateView> = waypoints
            .iter()
            .zip(&place.candidates)
            .enumerate()
            .map(|(k, (w, &position))| CandidateView {
                slot: k + 1,
                id: format!("w{}", k + 1),
                rel_heading: w.relative_heading,
                rel_elevation: 0.0,
                distance: w.distance,
                position,
            })
            .collect();
        let state = sim.state().clone();
        let components = match observer {
            Some(o) => o.observe(&place)?,
            None => Default::default(),
        };
        let distance = sim.distance_to_goal();
        let privileged = needs.privileged.then(|| {
            let best = waypoints
                .iter()
                .enumerate()
                .filter_map(|(k, w)| Some((k, field.distance(scene.grid(), w.position)?)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            // STOP within reach; else the waypoint closest to the goal, even one that gains
            // nothing (round a corner the five waypoints may all lead sideways).
            let oracle_action = match best {
                Some((k, _)) if distance > ORACLE_REACH => Action::Move(k),
                _ => Action::Stop { object: None },
            };
            Privileged {
                oracle_action,
                goal_distance: distance,
            }
        });
        let obs = Observation {
            task: Task::R2r,
            instr_id: e.episode_id.clone(),
            scan: e.scan.clone(),
            instruction: e.instruction.clone(),
            step: history.len(),
            max_steps: MAX_WAYPOINT_DECISIONS,
            place: place_of(here),
            position: place.position,
            heading: state.heading,
            elevation: state.elevation,
            history: history.clone(),
            candidates,
            visible_objects: Vec::new(),
            components,
            privileged,
        };
        if history.is_empty() {
            policy.reset(&obs)?;
        }
        let decision = policy.act(&obs)?;
        let mut record = |a: LowLevelAction, s: &spatialnav_env::continuous::AgentState| {
            actions.push(a);
            poses.push((s.position, s.heading));
        };
        let chosen = match &decision.action {
            Action::Move(k) if *k < waypoints.len() => {
                sim.step_waypoint_observed(*k, &mut record)?;
                format!("w{}", k + 1)
            }
            Action::Move(k) => {
                return Err(PolicyError::Act {
                    instr_id: e.episode_id.clone(),
                    message: format!(
                        "waypoint {} is not offered ({} here)",
                        k + 1,
                        waypoints.len()
                    ),
                })
            }
            _ => "STOP".to_string(),
        };
        let cut_off = history.len() + 1 >= MAX_WAYPOINT_DECISIONS && !sim.state().done;
        if chosen == "STOP" || cut_off {
            sim.step(LowLevelAction::Stop)?;
            record(LowLevelAction::Stop, sim.state());
        }
        history.push(HistoryStep {
            place: place_of(here),
            chosen,
        });
    }
    let decisions = history.into_iter().map(|h| h.chosen).collect();
    finish(world, index, &sim, poses, actions, decisions)
}

/// Runs an agent over a continuous world in the waypoint action space, `concurrency`
/// episodes at a time (an LLM-bound run waits on its endpoint, not on the cores).
pub fn rollout_waypoints(
    world: &ContinuousWorld,
    agent: &crate::policy::Agent,
    episodes: Option<usize>,
    seed: u64,
    concurrency: usize,
) -> Result<Vec<ContinuousRecord>> {
    let chosen = select_episodes_n(world.episodes().len(), episodes, seed);
    let observer = crate::runner::observer_for(&agent.needs, Some(&world.scene_source()))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(concurrency.max(1))
        .build()
        .map_err(|e| PolicyError::Setting(e.to_string()))?;
    pool.install(|| {
        chosen
            .par_iter()
            .map(|&i| {
                let mut policy = (agent.factory)(episode_seed(seed, i))?;
                walk_waypoints(world, i, policy.as_mut(), &agent.needs, observer.as_ref())
            })
            .collect()
    })
}
