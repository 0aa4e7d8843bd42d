//! The discrete family: episodes on the navigation graph (MatterSim's semantics), scored by
//! the official R2R and REVERIE metrics, predictions in the leaderboard form.

use std::collections::BTreeMap;

use spatialnav_env::observe::observation::{HistoryStep, Observation};
use spatialnav_env::observe::observer::Observer;
use spatialnav_env::task::metrics::{score_episode, summarize};
use spatialnav_env::{Action, DiscreteSim, DiscreteWorld, EpisodeScore};

use super::{EpisodeRecord, RolloutWorld, Score, StepRecord, StoredEpisode, Trajectory};
use crate::error::{PolicyError, Result};
use crate::policy::{Decision, Needs, Policy};

/// What the policy sees in `sim` now, with `history` the way walked so far: the components
/// `observer` builds, and the goal when `needs` says so.
pub fn observe(
    sim: &DiscreteSim,
    observer: Option<&Observer>,
    needs: &Needs,
    history: Vec<HistoryStep>,
) -> Result<Observation> {
    let components = match observer {
        Some(o) => o.observe(&sim.place())?,
        None => Default::default(),
    };
    Ok(sim.observation_with_history(components, needs.privileged, history))
}

/// The action string of a decision in `sim` (before it is taken).
fn action_string(sim: &DiscreteSim, action: &Action) -> String {
    match action {
        Action::Stop { .. } => "STOP".into(),
        Action::Stay => "STAY".into(),
        Action::Move(k) => sim
            .candidates()
            .get(*k)
            .map(|c| sim.graph().viewpoint(c.viewpoint).id.clone())
            .unwrap_or_else(|| format!("#{k}")),
    }
}

fn record_of(sim: &DiscreteSim, steps: Vec<StepRecord>, stopped: bool) -> Result<EpisodeRecord> {
    let ids = sim.trajectory_ids();
    let score = score_episode(sim.episode(), sim.graph(), &ids, sim.predicted_object())?;
    let trajectory = ids
        .into_iter()
        .zip(sim.trajectory())
        .map(|(id, s)| (id, s.heading, s.elevation))
        .collect();
    let e = sim.episode();
    Ok(EpisodeRecord {
        instr_id: e.instr_id.clone(),
        scan: e.scan.clone(),
        instruction: e.instruction.clone(),
        trajectory: Trajectory::Graph(trajectory),
        actions: Vec::new(),
        pred_obj_id: sim.predicted_object().map(str::to_string),
        stopped,
        steps,
        score: Score::Graph(score),
        observation: None,
    })
}

/// Runs one episode of `world` with `policy` to its end and scores it; `None` when
/// `should_stop` turned true between two decisions (the episode is abandoned).
pub fn run_episode(
    world: &DiscreteWorld,
    index: usize,
    policy: &mut dyn Policy,
    needs: &Needs,
    observer: Option<&Observer>,
    should_stop: &dyn Fn() -> bool,
) -> Result<Option<(EpisodeRecord, usize)>> {
    let mut sim = world.start(index)?;
    let mut obs = observe(&sim, observer, needs, Vec::new())?;
    policy.reset(&obs)?;
    let mut stopped = false;
    let mut steps = Vec::new();
    while !sim.is_done() {
        if should_stop() {
            return Ok(None);
        }
        let Decision {
            action,
            thought,
            telemetry,
        } = policy.act(&obs)?;
        let step = StepRecord {
            action: action_string(&sim, &action),
            object: match &action {
                Action::Stop { object } => object.clone(),
                _ => None,
            },
            thought,
            telemetry,
        };
        let before = sim.trajectory().len();
        let outcome = sim.step(&action).map_err(|e| PolicyError::Act {
            instr_id: sim.episode().instr_id.clone(),
            message: e.to_string(),
        })?;
        if sim.trajectory().len() > before {
            obs.history.extend(sim.history_step());
        }
        steps.push(step);
        if !sim.is_done() {
            // The history moves from one observation to the next: each step costs the same
            // however long the episode is.
            obs = observe(&sim, observer, needs, std::mem::take(&mut obs.history))?;
        }
        stopped = matches!(action, Action::Stop { .. }) && outcome.terminated;
    }
    let decisions = steps.len();
    Ok(Some((record_of(&sim, steps, stopped)?, decisions)))
}

impl RolloutWorld for DiscreteWorld {
    fn episode_count(&self) -> usize {
        self.len()
    }

    fn episode_id(&self, index: usize) -> &str {
        &self.episodes()[index].instr_id
    }

    fn episode_scan(&self, index: usize) -> &str {
        &self.episodes()[index].scan
    }

    fn index_of(&self, id: &str) -> Option<usize> {
        DiscreteWorld::index_of(self, id)
    }

    fn label(&self) -> String {
        format!("{} {}", self.task().name(), self.episode_set().split)
    }

    fn scans(&self) -> Vec<String> {
        self.episode_set().scans()
    }

    fn run_episode(
        &self,
        index: usize,
        _seed: u64,
        policy: &mut dyn Policy,
        needs: &Needs,
        observer: Option<&Observer>,
        should_stop: &dyn Fn() -> bool,
    ) -> Result<Option<(EpisodeRecord, usize)>> {
        run_episode(self, index, policy, needs, observer, should_stop)
    }

    fn rescore(
        &self,
        index: usize,
        stored: StoredEpisode,
    ) -> std::result::Result<EpisodeRecord, String> {
        let episode = &self.episodes()[index];
        let graph = self
            .graph(&episode.scan)
            .ok_or_else(|| format!("scan {} has no graph", episode.scan))?;
        let trajectory: Vec<(String, f64, f64)> = serde_json::from_value(stored.trajectory)
            .map_err(|e| {
                format!("`trajectory`: expected [viewpoint, heading, elevation] poses ({e})")
            })?;
        let ids: Vec<String> = trajectory.iter().map(|(v, _, _)| v.clone()).collect();
        let score = score_episode(episode, graph, &ids, stored.pred_obj_id.as_deref())
            .map_err(|e| e.to_string())?;
        Ok(EpisodeRecord {
            instr_id: stored.instr_id,
            scan: episode.scan.clone(),
            instruction: episode.instruction.clone(),
            trajectory: Trajectory::Graph(trajectory),
            actions: Vec::new(),
            pred_obj_id: stored.pred_obj_id,
            stopped: stored.stopped,
            steps: stored.steps,
            score: Score::Graph(score),
            observation: None,
        })
    }

    fn summarize(&self, records: &[EpisodeRecord]) -> BTreeMap<String, f64> {
        let scores: Vec<EpisodeScore> = records
            .iter()
            .filter_map(|r| match &r.score {
                Score::Graph(s) => Some(s.clone()),
                Score::Continuous(_) => None,
            })
            .collect();
        summarize(self.task(), &scores)
    }

    fn predictions(&self, records: &[EpisodeRecord]) -> serde_json::Value {
        records
            .iter()
            .map(|r| {
                let poses = match &r.trajectory {
                    Trajectory::Graph(t) => t
                        .iter()
                        .map(|(v, h, e)| serde_json::json!([v, h, e]))
                        .collect::<Vec<_>>(),
                    Trajectory::Continuous(_) => Vec::new(),
                };
                let mut p = serde_json::json!({"instr_id": r.instr_id, "trajectory": poses});
                if let Some(o) = &r.pred_obj_id {
                    // REVERIE object ids are integers in the official files.
                    p["predObjId"] = o
                        .parse::<i64>()
                        .map(serde_json::Value::from)
                        .unwrap_or_else(|_| o.clone().into());
                }
                p
            })
            .collect()
    }
}
