//! The rollout runner: a policy over many episodes, in parallel, scored as it goes.
//!
//! Episodes run on a private thread pool, one policy instance per episode, seeded from the
//! rollout seed and the episode index, so that the trajectories and metrics do not depend on
//! the number of threads. Each finished episode is handed to a callback (to stream it to disk
//! and advance a progress bar); the result lists every episode in the split's order.
//!
//! A run can be stopped from outside (Ctrl-C) through a [`StopSignal`]: each episode checks it
//! between decisions, episodes in flight are abandoned, and the result holds the finished ones,
//! marked interrupted, so that a stopped run still leaves predictions and metrics to read. A
//! failing policy stops the other workers the same way instead of letting the run go on.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use spatialnav_env::metrics::{score_episode, summarize};
use spatialnav_env::{Action, DiscreteWorld, EpisodeScore};

use crate::error::{PolicyError, Result};
use crate::policy::Policy;

/// Which episodes a rollout runs, and how.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutConfig {
    /// Run only this many episodes, drawn with `seed` from the split (all when `None`).
    pub episodes: Option<usize>,
    /// The seed of the episode draw and of every policy's generator.
    pub seed: u64,
    /// Worker threads (1 = run on the calling thread).
    pub threads: usize,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        Self {
            episodes: None,
            seed: 0,
            threads: 1,
        }
    }
}

/// A request to stop a rollout early, shared between the caller and the workers.
#[derive(Debug, Clone, Default)]
pub struct StopSignal(Arc<AtomicBool>);

impl StopSignal {
    /// Asks every worker to stop after its current decision.
    pub fn request(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether a stop was asked for.
    pub fn is_requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// One finished episode: what the agent did and how it scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRecord {
    /// The instruction id.
    pub instr_id: String,
    /// The scan.
    pub scan: String,
    /// The instruction.
    pub instruction: String,
    /// The poses visited, start first: `[viewpoint, heading, elevation]`.
    pub trajectory: Vec<(String, f64, f64)>,
    /// The object named at STOP (REVERIE).
    #[serde(rename = "predObjId", skip_serializing_if = "Option::is_none")]
    pub pred_obj_id: Option<String>,
    /// Whether the agent called STOP (else the step limit ended the episode).
    pub stopped: bool,
    /// The metrics of the episode.
    pub score: EpisodeScore,
}

/// All episodes of a rollout and their mean metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct RolloutResult {
    /// The finished episodes, in the split's order.
    pub records: Vec<EpisodeRecord>,
    /// The episodes the run was asked to run.
    pub planned: usize,
    /// Whether a [`StopSignal`] ended the run before every planned episode finished; the
    /// summary then covers only `records`.
    pub interrupted: bool,
    /// The mean of each metric.
    pub summary: BTreeMap<String, f64>,
    /// Decisions taken over all episodes.
    pub decisions: usize,
    /// Wall-clock seconds.
    pub elapsed_s: f64,
}

/// The episode indices a rollout runs, in the split's order.
pub fn select_episodes(world: &DiscreteWorld, episodes: Option<usize>, seed: u64) -> Vec<usize> {
    let mut all: Vec<usize> = (0..world.len()).collect();
    if let Some(n) = episodes.filter(|&n| n < world.len()) {
        all.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        all.truncate(n);
        all.sort_unstable();
    }
    all
}

/// The seed of episode `index`'s policy: a SplitMix64 step over the rollout seed and the index.
pub fn episode_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Runs one episode of `world` with `policy` to its end and scores it; `None` when
/// `should_stop` turned true between two decisions (the episode is abandoned).
pub fn run_episode(
    world: &DiscreteWorld,
    index: usize,
    policy: &mut dyn Policy,
    should_stop: &dyn Fn() -> bool,
) -> Result<Option<(EpisodeRecord, usize)>> {
    let mut sim = world.start(index)?;
    policy.reset(&sim);
    let mut stopped = false;
    let mut decisions = 0;
    while !sim.is_done() {
        if should_stop() {
            return Ok(None);
        }
        let action = policy.act(&sim)?;
        let outcome = sim.step(&action).map_err(|e| PolicyError::Act {
            instr_id: sim.episode().instr_id.clone(),
            message: e.to_string(),
        })?;
        decisions += 1;
        stopped = matches!(action, Action::Stop { .. }) && outcome.terminated;
    }
    let ids = sim.trajectory_ids();
    let score = score_episode(sim.episode(), sim.graph(), &ids, sim.predicted_object())?;
    let trajectory = ids
        .into_iter()
        .zip(sim.trajectory())
        .map(|(id, s)| (id, s.heading, s.elevation))
        .collect();
    let e = sim.episode();
    Ok(Some((
        EpisodeRecord {
            instr_id: e.instr_id.clone(),
            scan: e.scan.clone(),
            instruction: e.instruction.clone(),
            trajectory,
            pred_obj_id: sim.predicted_object().map(str::to_string),
            stopped,
            score,
        },
        decisions,
    )))
}

/// Runs a policy over the episodes of a world. `make_policy(seed)` makes the policy of one
/// episode; `on_record` is called as each episode finishes, from the worker that ran it.
/// When `stop` is requested (or a policy reports [`PolicyError::Interrupted`]) the episodes in
/// flight are abandoned and the result holds the finished ones, with `interrupted` set. The
/// first failure stops the other workers and is returned.
pub fn rollout(
    world: &DiscreteWorld,
    make_policy: &(dyn Fn(u64) -> Box<dyn Policy> + Sync),
    config: &RolloutConfig,
    on_record: &(dyn Fn(&EpisodeRecord) + Sync),
    stop: &StopSignal,
) -> Result<RolloutResult> {
    let start = Instant::now();
    let indices = select_episodes(world, config.episodes, config.seed);
    let failed = AtomicBool::new(false);
    let should_stop = || stop.is_requested() || failed.load(Ordering::Relaxed);
    let run = |&index: &usize| -> Result<Option<(EpisodeRecord, usize)>> {
        if should_stop() {
            return Ok(None);
        }
        let mut policy = make_policy(episode_seed(config.seed, index));
        match run_episode(world, index, policy.as_mut(), &should_stop) {
            Ok(Some(out)) => {
                on_record(&out.0);
                Ok(Some(out))
            }
            Ok(None) => Ok(None),
            Err(PolicyError::Interrupted) => {
                stop.request();
                Ok(None)
            }
            Err(e) => {
                failed.store(true, Ordering::Relaxed);
                Err(e)
            }
        }
    };
    type Outcome = Result<Option<(EpisodeRecord, usize)>>;
    let results: Vec<Outcome> = if config.threads > 1 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(config.threads)
            .build()
            .map_err(|e| PolicyError::Act {
                instr_id: "-".into(),
                message: format!("cannot start {} threads: {e}", config.threads),
            })?;
        pool.install(|| indices.par_iter().map(run).collect())
    } else {
        indices.iter().map(run).collect()
    };
    let mut records = Vec::with_capacity(results.len());
    let mut decisions = 0;
    for r in results {
        if let Some((record, n)) = r? {
            decisions += n;
            records.push(record);
        }
    }
    let scores: Vec<EpisodeScore> = records.iter().map(|r| r.score.clone()).collect();
    Ok(RolloutResult {
        summary: summarize(world.task(), &scores),
        planned: indices.len(),
        interrupted: records.len() < indices.len(),
        records,
        decisions,
        elapsed_s: start.elapsed().as_secs_f64(),
    })
}

/// Streams a rollout to a folder: `episodes.jsonl` (one record per line, as episodes finish),
/// then `predictions.json` (leaderboard format) and `metrics.json`.
#[derive(Debug)]
pub struct RolloutWriter {
    dir: PathBuf,
    episodes: Mutex<BufWriter<File>>,
}

impl RolloutWriter {
    /// Creates the folder and opens `episodes.jsonl`.
    pub fn create(dir: &Path) -> Result<Self> {
        let out_err = |path: &Path, e: std::io::Error| PolicyError::Output {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        std::fs::create_dir_all(dir).map_err(|e| out_err(dir, e))?;
        let path = dir.join("episodes.jsonl");
        let file = File::create(&path).map_err(|e| out_err(&path, e))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            episodes: Mutex::new(BufWriter::new(file)),
        })
    }

    /// Appends one episode record to `episodes.jsonl` and flushes it, so that a crashed or
    /// interrupted run keeps every finished episode.
    pub fn write_episode(&self, record: &EpisodeRecord) -> Result<()> {
        let line = serde_json::to_string(record).expect("records serialise");
        let mut f = self.episodes.lock().expect("episode writer poisoned");
        writeln!(f, "{line}")
            .and_then(|_| f.flush())
            .map_err(|e| PolicyError::Output {
                path: self.dir.join("episodes.jsonl"),
                message: e.to_string(),
            })
    }

    /// Writes `predictions.json` and `metrics.json` (the summary plus `extra` fields).
    pub fn finish(
        &self,
        result: &RolloutResult,
        extra: &BTreeMap<String, serde_json::Value>,
    ) -> Result<()> {
        let predictions: Vec<serde_json::Value> = result
            .records
            .iter()
            .map(|r| {
                let mut p = serde_json::json!({
                    "instr_id": r.instr_id,
                    "trajectory": r.trajectory.iter().map(|(v, h, e)| serde_json::json!([v, h, e])).collect::<Vec<_>>(),
                });
                if let Some(o) = &r.pred_obj_id {
                    // REVERIE object ids are integers in the official files.
                    p["predObjId"] = o.parse::<i64>().map(serde_json::Value::from).unwrap_or_else(|_| o.clone().into());
                }
                p
            })
            .collect();
        let mut metrics: BTreeMap<String, serde_json::Value> = result
            .summary
            .iter()
            .map(|(k, v)| (k.clone(), (*v).into()))
            .collect();
        metrics.insert("episodes".into(), result.records.len().into());
        // A stopped run says so, so that nobody reads its metrics as the whole split's.
        metrics.insert("partial".into(), result.interrupted.into());
        metrics.insert("episodes_planned".into(), result.planned.into());
        metrics.insert("decisions".into(), result.decisions.into());
        metrics.insert("elapsed_s".into(), result.elapsed_s.into());
        metrics.extend(extra.iter().map(|(k, v)| (k.clone(), v.clone())));
        for (name, value) in [
            ("predictions.json", serde_json::Value::from(predictions)),
            (
                "metrics.json",
                serde_json::to_value(metrics).expect("metrics serialise"),
            ),
        ] {
            let path = self.dir.join(name);
            let text = serde_json::to_string_pretty(&value).expect("json serialises");
            std::fs::write(&path, text + "\n").map_err(|e| PolicyError::Output {
                path,
                message: e.to_string(),
            })?;
        }
        Ok(())
    }
}

/// Runs a rollout, streaming it into `dir` with a progress bar on stderr (hidden when stderr is
/// not a terminal), and writes the final files (also when `stop` ended it early: then they
/// hold the finished episodes and `metrics.json` says `"partial": true`). `extra` goes into
/// `metrics.json`.
pub fn rollout_to_dir(
    world: &DiscreteWorld,
    make_policy: &(dyn Fn(u64) -> Box<dyn Policy> + Sync),
    config: &RolloutConfig,
    dir: &Path,
    extra: &BTreeMap<String, serde_json::Value>,
    stop: &StopSignal,
) -> Result<RolloutResult> {
    let writer = RolloutWriter::create(dir)?;
    let total = select_episodes(world, config.episodes, config.seed).len();
    let bar = indicatif::ProgressBar::new(total as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{msg} {bar:40} {pos}/{len} episodes [{elapsed_precise} < {eta_precise}]",
        )
        .expect("valid template"),
    );
    bar.set_message(format!(
        "{} {}",
        world.task().name(),
        world.episode_set().split
    ));
    let failure: Mutex<Option<PolicyError>> = Mutex::new(None);
    let on_record = |r: &EpisodeRecord| {
        if let Err(e) = writer.write_episode(r) {
            failure
                .lock()
                .expect("failure slot poisoned")
                .get_or_insert(e);
        }
        bar.inc(1);
    };
    let result = rollout(world, make_policy, config, &on_record, stop);
    bar.finish_and_clear();
    if let Some(e) = failure.into_inner().expect("failure slot poisoned") {
        return Err(e);
    }
    let result = result?;
    writer.finish(&result, extra)?;
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_seeds_differ_and_repeat() {
        assert_eq!(episode_seed(3, 7), episode_seed(3, 7));
        assert_ne!(episode_seed(3, 7), episode_seed(3, 8));
        assert_ne!(episode_seed(3, 7), episode_seed(4, 7));
    }
}
