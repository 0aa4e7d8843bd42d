//! The continuous family of the runner: episodes in continuous space with VLN-CE's low-level
//! actions, or in the waypoint action space, as a [`RolloutWorld`] ([`ContinuousEpisodes`]).
//!
//! Design: on a `-Waypoint` id every policy chooses among the waypoints through the same
//! [`Observation`](spatialnav_env::observe::observation::Observation) as on the graph, and on
//! a low-level id every policy but the three low-level baselines does too, its choices executed
//! as low-level actions (VLN-CE's high-to-low, [`runs_low_level`]). The baselines walk with
//! low-level actions: `oracle`, a geodesic path follower that reads the goal; `random`, uniform
//! over MOVE_FORWARD, TURN_LEFT and TURN_RIGHT until the step limit; `forward`, MOVE_FORWARD
//! until a move collides, then STOP. Either way the record holds every low-level action and
//! pose (so predictions are VLN-CE's per-step form, `{episode_id: [{"position", "heading",
//! "stop"}]}` in habitat's frame) and the policy's decisions apart, and the runner gives the
//! continuous runs everything it gives the graph: streaming, resume, Ctrl-C, accounting.

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use spatialnav_env::continuous::{ContinuousSim, ContinuousWorld, LowLevelAction};
use spatialnav_env::observe::observer::{Observer, SceneSource};
use spatialnav_env::task::metrics::continuous::ContinuousScore;
use spatialnav_env::task::vlnce::world_to_habitat;

use crate::error::{PolicyError, Result};
use crate::policy::{Decision, Needs, Policy};
use crate::runner::{EpisodeRecord, RolloutWorld, Score, StepRecord, StoredEpisode, Trajectory};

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

/// The low-level baseline `policy` walking episode `index`, with `seed` for `random`;
/// `None` when `should_stop` turned true between two actions.
fn walk_low_level(
    world: &ContinuousWorld,
    index: usize,
    policy: &str,
    seed: u64,
    should_stop: &dyn Fn() -> bool,
) -> Result<Option<EpisodeRecord>> {
    let mut sim = world.start(index)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut walk = Walk::new(&sim);
    while !sim.state().done {
        if should_stop() {
            return Ok(None);
        }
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
        walk.push(action, &sim);
        if policy == "forward" && outcome.collided && !sim.state().done {
            sim.step(LowLevelAction::Stop)?;
            walk.push(LowLevelAction::Stop, &sim);
        }
    }
    walk.finish(world, index, &sim, Vec::new()).map(Some)
}

/// The poses and low-level actions of a walk so far.
struct Walk {
    poses: Vec<[f64; 4]>,
    actions: Vec<String>,
}

impl Walk {
    fn new(sim: &ContinuousSim) -> Self {
        let mut walk = Self {
            poses: Vec::new(),
            actions: Vec::new(),
        };
        walk.poses.push(pose_of(sim.state()));
        walk
    }

    fn push(&mut self, action: LowLevelAction, sim: &ContinuousSim) {
        self.push_state(action, sim.state());
    }

    fn push_state(
        &mut self,
        action: LowLevelAction,
        state: &spatialnav_env::continuous::AgentState,
    ) {
        self.actions.push(action.name().to_string());
        self.poses.push(pose_of(state));
    }

    /// The record of the finished walk of episode `index`, scored.
    fn finish(
        self,
        world: &ContinuousWorld,
        index: usize,
        sim: &ContinuousSim,
        steps: Vec<StepRecord>,
    ) -> Result<EpisodeRecord> {
        let e = &world.episodes()[index];
        let positions: Vec<[f64; 3]> = self.poses.iter().map(|p| [p[0], p[1], p[2]]).collect();
        let state = sim.state();
        let score = world.score_walk(
            index,
            &positions,
            state.stopped,
            state.collisions,
            state.steps,
        )?;
        Ok(EpisodeRecord {
            instr_id: e.episode_id.clone(),
            scan: e.scan.clone(),
            instruction: e.instruction.clone(),
            trajectory: Trajectory::Continuous(self.poses),
            actions: self.actions,
            pred_obj_id: None,
            stopped: state.stopped,
            steps,
            score: Score::Continuous(score),
            observation: None,
        })
    }
}

fn pose_of(s: &spatialnav_env::continuous::AgentState) -> [f64; 4] {
    [s.position[0], s.position[1], s.position[2], s.heading]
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
/// decision sees an [`Observation`](spatialnav_env::observe::observation::Observation) whose
/// candidates are the waypoints (ids `w1`…`w5`, their direction, distance and landing place),
/// with the components `observer` builds at the agent's exact pose, and the goal when
/// `needs.privileged` (the oracle's waypoint: the one that brings the agent closest to the
/// goal, or STOP within reach). The record holds every low-level action and pose the waypoints
/// expanded into (so its predictions are VLN-CE's per-step form, scored as a low-level run's),
/// and each decision as a step with its thought and telemetry. `None` when `should_stop`
/// turned true between two decisions.
pub fn walk_waypoints(
    world: &ContinuousWorld,
    index: usize,
    policy: &mut dyn Policy,
    needs: &Needs,
    observer: Option<&Observer>,
    should_stop: &dyn Fn() -> bool,
) -> Result<Option<EpisodeRecord>> {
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
    let mut walk = Walk::new(&sim);
    let mut history: Vec<HistoryStep> = Vec::new();
    let mut steps: Vec<StepRecord> = Vec::new();
    let place_of = |p: [f64; 3]| format!("{:.2},{:.2},{:.2}", p[0], p[1], p[2]);
    while !sim.state().done {
        if should_stop() {
            return Ok(None);
        }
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
            // The history moves into the observation and back: each step costs the same
            // however long the episode is.
            history: std::mem::take(&mut history),
            candidates,
            visible_objects: Vec::new(),
            components,
            privileged,
        };
        if obs.history.is_empty() {
            policy.reset(&obs)?;
        }
        let Decision {
            action,
            thought,
            telemetry,
        } = policy.act(&obs)?;
        history = obs.history;
        let chosen = match &action {
            Action::Move(k) if *k < waypoints.len() => {
                sim.step_waypoint_observed(*k, |a, s| walk.push_state(a, s))?;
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
            walk.push(LowLevelAction::Stop, &sim);
        }
        steps.push(StepRecord {
            action: chosen.clone(),
            object: None,
            thought,
            telemetry,
        });
        history.push(HistoryStep {
            place: place_of(here),
            chosen,
        });
    }
    walk.finish(world, index, &sim, steps).map(Some)
}

/// A continuous split as the runner runs it: its episodes walked in the waypoint action space,
/// or, for a low-level baseline on a low-level id, with low-level actions.
#[derive(Debug, Clone, Copy)]
pub struct ContinuousEpisodes<'a> {
    /// The split.
    pub world: &'a ContinuousWorld,
    /// The low-level baseline that walks every episode (see [`runs_low_level`]); `None`: the
    /// run's policy chooses waypoints.
    pub low_level: Option<&'a str>,
}

impl<'a> ContinuousEpisodes<'a> {
    /// The episodes of `world` as `policy` runs them: with low-level actions when it is a
    /// low-level baseline on a low-level id (`waypoint_id` false), else through waypoints.
    pub fn new(world: &'a ContinuousWorld, policy: &'a str, waypoint_id: bool) -> Self {
        Self {
            world,
            low_level: runs_low_level(policy, waypoint_id).then_some(policy),
        }
    }
}

impl RolloutWorld for ContinuousEpisodes<'_> {
    fn episode_count(&self) -> usize {
        self.world.episodes().len()
    }

    fn episode_id(&self, index: usize) -> &str {
        &self.world.episodes()[index].episode_id
    }

    fn episode_scan(&self, index: usize) -> &str {
        &self.world.episodes()[index].scan
    }

    fn index_of(&self, id: &str) -> Option<usize> {
        self.world
            .episodes()
            .iter()
            .position(|e| e.episode_id == id)
    }

    fn label(&self) -> String {
        format!("{} {}", self.world.dataset().name(), self.world.name())
    }

    fn scans(&self) -> Vec<String> {
        let scans: std::collections::BTreeSet<&str> = self
            .world
            .episodes()
            .iter()
            .map(|e| e.scan.as_str())
            .collect();
        scans.into_iter().map(str::to_string).collect()
    }

    fn scenes(&self) -> Option<SceneSource> {
        Some(self.world.scene_source())
    }

    fn run_episode(
        &self,
        index: usize,
        seed: u64,
        policy: &mut dyn Policy,
        needs: &Needs,
        observer: Option<&Observer>,
        should_stop: &dyn Fn() -> bool,
    ) -> Result<Option<(EpisodeRecord, usize)>> {
        let record = match self.low_level {
            Some(baseline) => walk_low_level(self.world, index, baseline, seed, should_stop)?,
            None => walk_waypoints(self.world, index, policy, needs, observer, should_stop)?,
        };
        Ok(record.map(|r| {
            let decisions = if r.steps.is_empty() {
                r.actions.len()
            } else {
                r.steps.len()
            };
            (r, decisions)
        }))
    }

    fn rescore(
        &self,
        index: usize,
        stored: StoredEpisode,
    ) -> std::result::Result<EpisodeRecord, String> {
        let e = &self.world.episodes()[index];
        let poses: Vec<[f64; 4]> = serde_json::from_value(stored.trajectory)
            .map_err(|err| format!("`trajectory`: expected [x, y, z, heading] poses ({err})"))?;
        if poses.is_empty() || poses.iter().flatten().any(|x| !x.is_finite()) {
            return Err("`trajectory`: expected a non-empty list of finite poses".into());
        }
        // The poses cannot tell the collisions: they are read from the score as written.
        let collisions = stored
            .score
            .get("collisions")
            .and_then(Value::as_f64)
            .unwrap_or(0.0) as usize;
        let positions: Vec<[f64; 3]> = poses.iter().map(|p| [p[0], p[1], p[2]]).collect();
        let score = self
            .world
            .score_walk(
                index,
                &positions,
                stored.stopped,
                collisions,
                stored.actions.len(),
            )
            .map_err(|err| err.to_string())?;
        Ok(EpisodeRecord {
            instr_id: stored.instr_id,
            scan: e.scan.clone(),
            instruction: e.instruction.clone(),
            trajectory: Trajectory::Continuous(poses),
            actions: stored.actions,
            pred_obj_id: None,
            stopped: stored.stopped,
            steps: stored.steps,
            score: Score::Continuous(score),
            observation: None,
        })
    }

    fn summarize(&self, records: &[EpisodeRecord]) -> BTreeMap<String, f64> {
        let scores: Vec<ContinuousScore> = records
            .iter()
            .filter_map(|r| match &r.score {
                Score::Continuous(s) => Some(s.clone()),
                Score::Graph(_) => None,
            })
            .collect();
        spatialnav_env::continuous::mean_scores(&scores)
    }

    fn predictions(&self, records: &[EpisodeRecord]) -> Value {
        let map: serde_json::Map<String, Value> = records
            .iter()
            .map(|r| {
                let poses = match &r.trajectory {
                    Trajectory::Continuous(p) => p.as_slice(),
                    Trajectory::Graph(_) => &[],
                };
                let n = poses.len();
                let steps: Vec<Value> = poses
                    .iter()
                    .enumerate()
                    .map(|(k, p)| {
                        json!({
                            "position": world_to_habitat([p[0], p[1], p[2]]),
                            "heading": p[3],
                            "stop": r.stopped && k + 1 == n,
                        })
                    })
                    .collect();
                (r.instr_id.clone(), Value::Array(steps))
            })
            .collect();
        Value::Object(map)
    }
}
