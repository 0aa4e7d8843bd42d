//! The rollout runner: a policy over many episodes of any env family, many in flight at once,
//! scored as it goes, streamed to disk and resumable.
//!
//! Design: one runner serves every family. What differs between the discrete graph and
//! continuous space (how an episode is walked, scored, summarised and written as predictions)
//! is a [`RolloutWorld`]; everything a run promises is here, once: the seeded episode draw,
//! the worker threads, Ctrl-C, streaming `episodes.jsonl`, resume, partial files and the LLM
//! accounting. A family that implements the trait gets all of it.
//!
//! Episodes run on `concurrency` worker threads, one policy instance per episode, seeded from
//! the rollout seed and the episode index, so that the trajectories and metrics do not depend
//! on how many run at once. The concurrency is the endpoint's, not the cores': an LLM policy
//! spends its time waiting on replies, so 16 episodes in flight on 2 cores is the normal case.
//! Each worker builds the observations its policy declared ([`Needs`]) with one shared
//! [`Observer`], so scene assets and panoramas are built once for all of them.
//!
//! A run can be stopped from outside (Ctrl-C) through a [`StopSignal`]: each episode checks it
//! between decisions, episodes in flight are abandoned, and the result holds the finished ones,
//! marked interrupted, so that a stopped run still leaves predictions and metrics to read. A
//! failing policy stops the other workers the same way instead of letting the run go on. A
//! killed run resumes from its `episodes.jsonl` (see [`RolloutWriter::open`]).
//!
//! A recorded episode can be walked again through the same code to see what its agent saw
//! ([`replay_episode`]).
//!
//! The LLM totals come from two places, reported apart: the records (what the finished
//! episodes stand for, kept ones included) and the process-wide [`tally`] of every client,
//! whose change over the run is what this run sent, abandoned episodes and plugins' own
//! clients included.

mod graph;
mod replay;
mod writer;

use std::collections::{BTreeMap, HashSet};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use spatialnav_env::observe::observer::{Observer, SceneSource};
use spatialnav_env::task::metrics::continuous::ContinuousScore;
use spatialnav_env::EpisodeScore;

use crate::error::{PolicyError, Result};
use crate::llm::tally::{self, Tally};
use crate::policy::{Agent, Needs, Policy, Telemetry};

pub use graph::{observe, run_episode};
pub use replay::{replay_episode, viewing_observation, ReplayedStep};
pub use writer::{RolloutWriter, RUN_SCHEMA};

/// Which episodes a rollout runs, and how.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RolloutConfig {
    /// Run only this many episodes, drawn with `seed` from the split (all when `None`).
    pub episodes: Option<usize>,
    /// Run exactly these episodes, by id (a sweep's written sample, or one shard of it);
    /// `episodes` then must be `None`.
    pub subset: Option<Vec<String>>,
    /// The seed of the episode draw and of every policy's generator.
    pub seed: u64,
    /// Episodes in flight at once (1 = one after another on the calling thread).
    pub concurrency: usize,
    /// Where the scenes of the observations are (needed when the policy asks for any
    /// scene-graph component; a world that knows its own scenes ignores it).
    pub scenes: Option<SceneSource>,
    /// Whether [`rollout_to_dir`] draws its progress bar (a sweep draws one for all its cells).
    pub progress: bool,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        Self {
            episodes: None,
            subset: None,
            seed: 0,
            concurrency: 1,
            scenes: None,
            progress: true,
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

/// One decision of an episode, as `episodes.jsonl` records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// `"STOP"` or the id of the candidate moved to (`"STAY"` for a no-op).
    pub action: String,
    /// The object named at STOP (REVERIE).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object: Option<String>,
    /// The policy's reasoning.
    #[serde(default)]
    pub thought: Option<String>,
    /// Requests, tokens, latency, faults, prompt hashes.
    #[serde(flatten)]
    pub telemetry: Telemetry,
}

/// The way an episode went, in its family's terms.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Trajectory {
    /// On the navigation graph: `[viewpoint, heading, elevation]` per pose, the start first.
    Graph(Vec<(String, f64, f64)>),
    /// In continuous space: `[x, y, z, heading]` (world frame) after every low-level action,
    /// the start first.
    Continuous(Vec<[f64; 4]>),
}

impl Trajectory {
    /// The poses, the start included.
    pub fn len(&self) -> usize {
        match self {
            Trajectory::Graph(t) => t.len(),
            Trajectory::Continuous(t) => t.len(),
        }
    }

    /// Whether there is no pose at all.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// An episode's metrics, in its family's terms.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Score {
    /// The official R2R and REVERIE metrics.
    Graph(EpisodeScore),
    /// VLN-CE's metrics.
    Continuous(ContinuousScore),
}

/// One finished episode: what the agent did and how it scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRecord {
    /// The instruction id (the episode id in continuous space).
    pub instr_id: String,
    /// The scan.
    pub scan: String,
    /// The instruction.
    pub instruction: String,
    /// The poses visited.
    pub trajectory: Trajectory,
    /// In continuous space, the low-level actions taken (VLN-CE's names), which a waypoint
    /// decision expands into; empty on the graph.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub actions: Vec<String>,
    /// The object named at STOP (REVERIE).
    #[serde(rename = "predObjId", skip_serializing_if = "Option::is_none")]
    pub pred_obj_id: Option<String>,
    /// Whether the agent called STOP (else the step limit ended the episode).
    pub stopped: bool,
    /// Every decision of the policy, in order (none for a low-level baseline, whose decisions
    /// are its `actions`).
    pub steps: Vec<StepRecord>,
    /// The metrics of the episode.
    pub score: Score,
    /// The observation settings the episode was seen with, every key resolved (absent for a
    /// policy that reads no observation); the runner fills it in.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub observation: Option<serde_json::Map<String, serde_json::Value>>,
}

/// An [`EpisodeRecord`] as read back from `episodes.jsonl`, before its world scores it again.
#[derive(Debug, Clone, Deserialize)]
pub struct StoredEpisode {
    /// The instruction id.
    pub instr_id: String,
    /// The poses, in the family's form (see [`Trajectory`]).
    pub trajectory: serde_json::Value,
    /// The low-level actions (continuous space).
    #[serde(default)]
    pub actions: Vec<String>,
    /// The object named at STOP.
    #[serde(rename = "predObjId", default)]
    pub pred_obj_id: Option<String>,
    /// Whether the agent called STOP.
    pub stopped: bool,
    /// The decisions.
    #[serde(default)]
    pub steps: Vec<StepRecord>,
    /// The score as written (a world reads from it what the poses cannot tell, such as
    /// collisions).
    #[serde(default)]
    pub score: serde_json::Value,
}

/// What the runner needs of a world: its episodes, how a policy walks one, and how records
/// are scored, summarised and written as predictions. The discrete graph
/// ([`spatialnav_env::DiscreteWorld`]) and continuous space
/// ([`crate::continuous::ContinuousEpisodes`]) implement it.
pub trait RolloutWorld: Sync {
    /// How many episodes the split has.
    fn episode_count(&self) -> usize;

    /// The id of episode `index`, as records and predictions name it.
    fn episode_id(&self, index: usize) -> &str;

    /// The scan episode `index` is in.
    fn episode_scan(&self, index: usize) -> &str;

    /// The index of the episode with this id.
    fn index_of(&self, id: &str) -> Option<usize>;

    /// What the progress bar names: the task and the split.
    fn label(&self) -> String;

    /// Every scan the split's episodes are in, once each.
    fn scans(&self) -> Vec<String>;

    /// The scenes the observer renders from, when the world knows them itself.
    fn scenes(&self) -> Option<SceneSource> {
        None
    }

    /// Walks episode `index` with `policy` to its end and scores it; `None` when
    /// `should_stop` turned true between two decisions (the episode is abandoned). `seed` is
    /// the episode's seed, the one its policy was made with. Returns the record and the
    /// decisions taken.
    fn run_episode(
        &self,
        index: usize,
        seed: u64,
        policy: &mut dyn Policy,
        needs: &Needs,
        observer: Option<&Observer>,
        should_stop: &dyn Fn() -> bool,
    ) -> Result<Option<(EpisodeRecord, usize)>>;

    /// The record of a stored episode, scored again on this world (a resume).
    fn rescore(
        &self,
        index: usize,
        stored: StoredEpisode,
    ) -> std::result::Result<EpisodeRecord, String>;

    /// The mean of each metric over `records`.
    fn summarize(&self, records: &[EpisodeRecord]) -> BTreeMap<String, f64>;

    /// `predictions.json`: the family's leaderboard form.
    fn predictions(&self, records: &[EpisodeRecord]) -> serde_json::Value;
}

/// All episodes of a rollout and their mean metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct RolloutResult {
    /// The finished episodes, in the split's order (those kept from an earlier run included).
    pub records: Vec<EpisodeRecord>,
    /// The episodes the run was asked to run.
    pub planned: usize,
    /// How many of `records` an earlier run of the same command had finished.
    pub resumed: usize,
    /// Whether a [`StopSignal`] ended the run before every planned episode finished; the
    /// summary then covers only `records`.
    pub interrupted: bool,
    /// The mean of each metric.
    pub summary: BTreeMap<String, f64>,
    /// Decisions taken over all episodes.
    pub decisions: usize,
    /// Wall-clock seconds of this run.
    pub elapsed_s: f64,
    /// What every LLM client of this process sent while the run ran: the episodes that
    /// finished, the abandoned ones and plugins' own clients alike.
    pub sent: Tally,
    /// The LLM totals of the episodes kept from an earlier run (as [`llm_totals`] counts them).
    pub kept: serde_json::Value,
}

impl RolloutResult {
    /// The LLM totals: over every step of `records` (`requests`, `cache_hits`, `retries`,
    /// `faults`, `prompt_tokens`, `completion_tokens`, `cost_usd`, `faults_by_kind`), then
    /// apart what this run `sent` and what the episodes `kept` from an earlier run stand for.
    pub fn llm_totals(&self) -> serde_json::Value {
        let mut totals = llm_totals(self.records.iter());
        totals["kept"] = self.kept.clone();
        totals["sent"] = serde_json::json!({
            "requests": self.sent.requests,
            "retries": self.sent.retries,
            "cache_hits": self.sent.cache_hits,
            "failures": self.sent.failures,
            "prompt_tokens": self.sent.sent_prompt_tokens,
            "completion_tokens": self.sent.sent_completion_tokens,
            "cost_usd": self.sent.sent_cost_usd,
        });
        totals
    }
}

fn llm_totals<'a>(records: impl Iterator<Item = &'a EpisodeRecord>) -> serde_json::Value {
    let mut t = Telemetry::default();
    for step in records.flat_map(|r| &r.steps) {
        t.add(&step.telemetry);
    }
    let mut kinds: BTreeMap<String, usize> = BTreeMap::new();
    for f in &t.faults {
        // "fallback:stop" and "format_refused:JsonSchema" count under their kind.
        let kind = f.split(':').next().unwrap_or(f);
        *kinds.entry(kind.to_string()).or_default() += 1;
    }
    serde_json::json!({
        "requests": t.requests,
        "cache_hits": t.cache_hits,
        "retries": t.retries,
        "faults": t.faults.len(),
        "faults_by_kind": kinds,
        "prompt_tokens": t.prompt_tokens,
        "completion_tokens": t.completion_tokens,
        "cost_usd": t.cost_usd,
    })
}

/// The episode indices a rollout runs, in the split's order: all, or a seeded sample of
/// `episodes` (the paper's 100 R2R-CE and 200 RxR-CE subsets). Asking for more episodes than
/// the split has is an error, so that a run never silently runs fewer than it was asked to.
pub fn select_episodes(len: usize, episodes: Option<usize>, seed: u64) -> Result<Vec<usize>> {
    let mut all: Vec<usize> = (0..len).collect();
    match episodes {
        Some(n) if n > len => Err(PolicyError::Setting(format!(
            "{n} episodes were asked for, but the split has only {len}: ask for at most {len}, or leave the count out to run them all"
        ))),
        Some(n) if n < len => {
            all.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
            all.truncate(n);
            all.sort_unstable();
            Ok(all)
        }
        _ => Ok(all),
    }
}

/// The episode indices a rollout runs, in the split's order: its `subset` by id, else
/// [`select_episodes`]. An id the split does not have is an error naming it.
pub fn planned_episodes(world: &dyn RolloutWorld, config: &RolloutConfig) -> Result<Vec<usize>> {
    let Some(ids) = &config.subset else {
        return select_episodes(world.episode_count(), config.episodes, config.seed);
    };
    if config.episodes.is_some() {
        return Err(PolicyError::Setting(
            "a run is given either a count of episodes or a list of their ids, not both".into(),
        ));
    }
    let mut out = Vec::with_capacity(ids.len());
    for id in ids {
        let index = world.index_of(id).ok_or_else(|| {
            PolicyError::Setting(format!(
                "episode {id:?} is not in {} ({} episodes)",
                world.label(),
                world.episode_count()
            ))
        })?;
        out.push(index);
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// A seeded sample of a world's episode ids, in the split's order: all episodes, or those of
/// `scans` scans drawn first (the paper's "50 episodes on 5 scans"), then `n` of them by
/// [`select_episodes`] (without `scans`, the very episodes a run of `n` with `seed` runs).
/// Asking for more scans or episodes than there are is an error that says how many there are.
pub fn sample_episodes(
    world: &dyn RolloutWorld,
    n: Option<usize>,
    scans: Option<usize>,
    seed: u64,
) -> Result<Vec<String>> {
    let mut pool: Vec<usize> = (0..world.episode_count()).collect();
    if let Some(k) = scans {
        let mut all = world.scans();
        all.sort();
        if k > all.len() || k == 0 {
            return Err(PolicyError::Setting(format!(
                "{k} scans were asked for, but {} has {} scans: ask for 1 to {}",
                world.label(),
                all.len(),
                all.len()
            )));
        }
        all.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        let chosen: HashSet<&str> = all[..k].iter().map(String::as_str).collect();
        pool.retain(|&i| chosen.contains(world.episode_scan(i)));
    }
    if let Some(n) = n {
        if n > pool.len() {
            let place = scans.map_or(String::new(), |k| format!(" on the {k} scans drawn"));
            return Err(PolicyError::Setting(format!(
                "{n} episodes were asked for, but {} has only {}{place}: ask for at most {}",
                world.label(),
                pool.len(),
                pool.len()
            )));
        }
        // The draw of `rollout --episodes n --seed seed`, over what the scans left.
        pool = select_episodes(pool.len(), Some(n), seed)?
            .into_iter()
            .map(|k| pool[k])
            .collect();
    }
    Ok(pool
        .iter()
        .map(|&i| world.episode_id(i).to_string())
        .collect())
}

/// The seed of episode `index`'s policy: a SplitMix64 step over the rollout seed and the index.
pub fn episode_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The observer of a policy's needs: `None` when it needs no scene-graph component.
pub fn observer_for(needs: &Needs, scenes: Option<&SceneSource>) -> Result<Option<Observer>> {
    if !needs.observation.any() {
        return Ok(None);
    }
    let scenes = scenes.ok_or_else(|| {
        PolicyError::Setting(
            "this policy observes the scene graph, but the run has no scenes (use the built-in houses or a dataset from spatialnav generate)".into(),
        )
    })?;
    // The runs of one process (a sweep's cells) load and render each scene once.
    Ok(Some(Observer::shared(needs.observation, scenes.clone())?))
}

/// [`observer_for`] the world's scenes, checked against every scan of `world`: observations
/// its scans cannot give (a predicted graph or rendered views of a real scan) fail here,
/// before an episode runs or a file is written, naming the policy.
fn checked_observer(
    world: &dyn RolloutWorld,
    agent: &Agent,
    config: &RolloutConfig,
) -> Result<Option<Observer>> {
    let scenes = world.scenes().or_else(|| config.scenes.clone());
    let observer = observer_for(&agent.needs, scenes.as_ref())?;
    if let Some(o) = &observer {
        o.check(&world.scans())
            .map_err(|e| PolicyError::Setting(format!("policy {}: {e}", agent.name)))?;
    }
    Ok(observer)
}

/// Runs an agent over the episodes of a world, skipping those in `done` (kept from an
/// earlier run, in the result). `on_record` is called as each episode finishes, from the
/// worker that ran it. When `stop` is requested (or a policy reports
/// [`PolicyError::Interrupted`]) the episodes in flight are abandoned and the result holds the
/// finished ones, with `interrupted` set. The first failure stops the other workers and is
/// returned.
pub fn rollout_resuming(
    world: &dyn RolloutWorld,
    agent: &Agent,
    config: &RolloutConfig,
    done: Vec<EpisodeRecord>,
    on_record: &(dyn Fn(&EpisodeRecord) + Sync),
    stop: &StopSignal,
) -> Result<RolloutResult> {
    let start = Instant::now();
    let sent_before = tally::process();
    let planned = planned_episodes(world, config)?;
    let kept: HashSet<&str> = done.iter().map(|r| r.instr_id.as_str()).collect();
    let todo: Vec<usize> = planned
        .iter()
        .copied()
        .filter(|&i| !kept.contains(world.episode_id(i)))
        .collect();
    let observer = checked_observer(world, agent, config)?;
    let failed = AtomicBool::new(false);
    let first_error: Mutex<Option<PolicyError>> = Mutex::new(None);
    let finished: Mutex<Vec<(usize, EpisodeRecord, usize)>> = Mutex::new(Vec::new());
    let next = AtomicUsize::new(0);
    let should_stop = || stop.is_requested() || failed.load(Ordering::Relaxed);
    let work = || {
        while !should_stop() {
            let k = next.fetch_add(1, Ordering::Relaxed);
            let Some(&index) = todo.get(k) else { break };
            let seed = episode_seed(config.seed, index);
            let outcome = agent.make(seed).and_then(|mut policy| {
                world.run_episode(
                    index,
                    seed,
                    policy.as_mut(),
                    &agent.needs,
                    observer.as_ref(),
                    &should_stop,
                )
            });
            match outcome {
                Ok(Some((mut record, n))) => {
                    let seen = &agent.needs.observation;
                    record.observation = seen.any().then(|| seen.settings());
                    on_record(&record);
                    finished
                        .lock()
                        .expect("finished episodes poisoned")
                        .push((index, record, n));
                }
                Ok(None) => {}
                Err(PolicyError::Interrupted) => stop.request(),
                Err(e) => {
                    failed.store(true, Ordering::Relaxed);
                    first_error
                        .lock()
                        .expect("error slot poisoned")
                        .get_or_insert(e);
                }
            }
        }
    };
    let workers = config.concurrency.clamp(1, todo.len().max(1));
    if workers == 1 {
        work();
    } else {
        std::thread::scope(|scope| {
            for _ in 0..workers {
                scope.spawn(work);
            }
        });
    }
    if let Some(e) = first_error.into_inner().expect("error slot poisoned") {
        return Err(e);
    }
    let mut fresh = finished.into_inner().expect("finished episodes poisoned");
    fresh.sort_by_key(|(i, _, _)| *i);
    let decisions: usize = fresh.iter().map(|(_, _, n)| n).sum::<usize>()
        + done.iter().map(decisions_of).sum::<usize>();
    let resumed = done.len();
    let kept_llm = llm_totals(done.iter());
    let mut records: Vec<(usize, EpisodeRecord)> = done
        .into_iter()
        .filter_map(|r| world.index_of(&r.instr_id).map(|i| (i, r)))
        .chain(fresh.into_iter().map(|(i, r, _)| (i, r)))
        .collect();
    records.sort_by_key(|(i, _)| *i);
    let records: Vec<EpisodeRecord> = records.into_iter().map(|(_, r)| r).collect();
    Ok(RolloutResult {
        summary: world.summarize(&records),
        planned: planned.len(),
        resumed,
        interrupted: records.len() < planned.len(),
        records,
        decisions,
        elapsed_s: start.elapsed().as_secs_f64(),
        sent: tally::process().since(&sent_before),
        kept: kept_llm,
    })
}

/// The decisions a record holds: its policy's steps, or a low-level baseline's actions.
fn decisions_of(r: &EpisodeRecord) -> usize {
    if r.steps.is_empty() {
        r.actions.len()
    } else {
        r.steps.len()
    }
}

/// [`rollout_resuming`] with nothing kept: every planned episode runs.
pub fn rollout(
    world: &dyn RolloutWorld,
    agent: &Agent,
    config: &RolloutConfig,
    on_record: &(dyn Fn(&EpisodeRecord) + Sync),
    stop: &StopSignal,
) -> Result<RolloutResult> {
    rollout_resuming(world, agent, config, Vec::new(), on_record, stop)
}

/// Runs a rollout, streaming it into `dir` with a progress bar on stderr (hidden when stderr is
/// not a terminal: ETA, tokens and cost), and writes the final files (also when `stop` ended
/// it early: then they hold the finished episodes and `metrics.json` says `"partial": true`).
/// The same call on the same `dir` resumes a killed run (see [`RolloutWriter::open`]);
/// `identity` is what must match for that, and goes into `metrics.json` with `extra`.
pub fn rollout_to_dir(
    world: &dyn RolloutWorld,
    agent: &Agent,
    config: &RolloutConfig,
    dir: &std::path::Path,
    identity: &BTreeMap<String, serde_json::Value>,
    extra: &BTreeMap<String, serde_json::Value>,
    stop: &StopSignal,
) -> Result<RolloutResult> {
    let planned = planned_episodes(world, config)?;
    // A run its scans cannot observe leaves no folder behind.
    checked_observer(world, agent, config)?;
    let (writer, kept) = RolloutWriter::open(dir, world, &planned, identity)?;
    let bar = if config.progress {
        indicatif::ProgressBar::new(planned.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let bar = bar.with_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} {bar:30} {pos}/{len} episodes [{elapsed_precise} < {eta_precise}] {msg}",
        )
        .expect("valid template"),
    );
    bar.set_prefix(format!("{} {}", agent.name, world.label()));
    bar.set_position(kept.len() as u64);
    bar.reset_eta();
    let usage = Mutex::new(llm_counts(kept.iter()));
    let failure: Mutex<Option<PolicyError>> = Mutex::new(None);
    let on_record = |r: &EpisodeRecord| {
        if let Err(e) = writer.write_episode(r) {
            failure
                .lock()
                .expect("failure slot poisoned")
                .get_or_insert(e);
            // Episodes that cannot be written are not worth running (or paying for).
            stop.request();
        }
        let mut u = usage.lock().expect("usage poisoned");
        let add = llm_counts(std::iter::once(r));
        u.0 += add.0;
        u.1 += add.1;
        u.2 += add.2;
        if u.0 > 0 {
            bar.set_message(format!("{} tokens, ${:.4}, {} faults", u.0, u.1, u.2));
        }
        bar.inc(1);
    };
    let result = rollout_resuming(world, agent, config, kept, &on_record, stop);
    bar.finish_and_clear();
    if let Some(e) = failure.into_inner().expect("failure slot poisoned") {
        return Err(e);
    }
    let result = result?;
    let mut extra = extra.clone();
    extra.extend(identity.iter().map(|(k, v)| (k.clone(), v.clone())));
    writer.finish(world, &result, &extra)?;
    Ok(result)
}

/// Tokens, cost and faults of some records.
fn llm_counts<'a>(records: impl Iterator<Item = &'a EpisodeRecord>) -> (u64, f64, usize) {
    let mut out = (0, 0.0, 0);
    for t in records.flat_map(|r| &r.steps).map(|s| &s.telemetry) {
        out.0 += t.prompt_tokens + t.completion_tokens;
        out.1 += t.cost_usd;
        out.2 += t.faults.len();
    }
    out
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

    #[test]
    fn a_sample_larger_than_the_split_is_refused() {
        assert_eq!(select_episodes(5, None, 0).unwrap(), vec![0, 1, 2, 3, 4]);
        assert_eq!(select_episodes(5, Some(5), 0).unwrap().len(), 5);
        assert_eq!(select_episodes(5, Some(2), 0).unwrap().len(), 2);
        let e = select_episodes(300, Some(100_000), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("100000") && e.contains("only 300"), "{e}");
    }
}
