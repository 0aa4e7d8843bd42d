//! The rollout runner: a policy over many episodes, many in flight at once, scored as it goes,
//! streamed to disk and resumable.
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

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use spatialnav_env::observe::observation::{HistoryStep, Observation};
use spatialnav_env::observe::observer::{Observer, SceneSource};
use spatialnav_env::task::metrics::{score_episode, summarize};
use spatialnav_env::{Action, DiscreteSim, DiscreteWorld, EpisodeScore};

use crate::error::{PolicyError, Result};
use crate::policy::{Agent, Decision, Needs, Policy, Telemetry};

/// Which episodes a rollout runs, and how.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RolloutConfig {
    /// Run only this many episodes, drawn with `seed` from the split (all when `None`).
    pub episodes: Option<usize>,
    /// The seed of the episode draw and of every policy's generator.
    pub seed: u64,
    /// Episodes in flight at once (1 = one after another on the calling thread).
    pub concurrency: usize,
    /// Where the scenes of the observations are (needed when the policy asks for any
    /// scene-graph component).
    pub scenes: Option<SceneSource>,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        Self {
            episodes: None,
            seed: 0,
            concurrency: 1,
            scenes: None,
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
    /// Every decision, in order.
    pub steps: Vec<StepRecord>,
    /// The metrics of the episode.
    pub score: EpisodeScore,
}

/// An [`EpisodeRecord`] as read back from `episodes.jsonl` (its score is computed again).
#[derive(Debug, Deserialize)]
struct StoredEpisode {
    instr_id: String,
    trajectory: Vec<(String, f64, f64)>,
    #[serde(rename = "predObjId", default)]
    pred_obj_id: Option<String>,
    stopped: bool,
    #[serde(default)]
    steps: Vec<StepRecord>,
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
}

impl RolloutResult {
    /// The LLM totals over every step: `requests`, `cache_hits`, `retries`, `faults`,
    /// `prompt_tokens`, `completion_tokens`, `cost_usd`, and the faults by kind.
    pub fn llm_totals(&self) -> serde_json::Value {
        llm_totals(self.records.iter())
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

/// The episode indices a rollout runs, in the split's order.
pub fn select_episodes(world: &DiscreteWorld, episodes: Option<usize>, seed: u64) -> Vec<usize> {
    select_episodes_n(world.len(), episodes, seed)
}

/// [`select_episodes`] over `len` episodes of any world: all, or a seeded sample of
/// `episodes` in file order (the paper's 100 R2R-CE and 200 RxR-CE subsets).
pub fn select_episodes_n(len: usize, episodes: Option<usize>, seed: u64) -> Vec<usize> {
    let mut all: Vec<usize> = (0..len).collect();
    if let Some(n) = episodes.filter(|&n| n < len) {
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
    Ok(Some(Observer::new(needs.observation, scenes.clone())?))
}

/// [`observer_for`], checked against every scan of `world`: observations its scans cannot
/// give (a predicted graph or rendered views of a real scan) fail here, before an episode runs
/// or a file is written, naming the policy.
fn checked_observer(
    world: &DiscreteWorld,
    agent: &Agent,
    config: &RolloutConfig,
) -> Result<Option<Observer>> {
    let observer = observer_for(&agent.needs, config.scenes.as_ref())?;
    if let Some(o) = &observer {
        o.check(&world.episode_set().scans())
            .map_err(|e| PolicyError::Setting(format!("policy {}: {e}", agent.name)))?;
    }
    Ok(observer)
}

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
        trajectory,
        pred_obj_id: sim.predicted_object().map(str::to_string),
        stopped,
        steps,
        score,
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

/// Runs an agent over the episodes of a world, skipping those in `done` (kept from an
/// earlier run, in the result). `on_record` is called as each episode finishes, from the
/// worker that ran it. When `stop` is requested (or a policy reports
/// [`PolicyError::Interrupted`]) the episodes in flight are abandoned and the result holds the
/// finished ones, with `interrupted` set. The first failure stops the other workers and is
/// returned.
pub fn rollout_resuming(
    world: &DiscreteWorld,
    agent: &Agent,
    config: &RolloutConfig,
    done: Vec<EpisodeRecord>,
    on_record: &(dyn Fn(&EpisodeRecord) + Sync),
    stop: &StopSignal,
) -> Result<RolloutResult> {
    let start = Instant::now();
    let planned = select_episodes(world, config.episodes, config.seed);
    let kept: HashSet<&str> = done.iter().map(|r| r.instr_id.as_str()).collect();
    let todo: Vec<usize> = planned
        .iter()
        .copied()
        .filter(|&i| !kept.contains(world.episodes()[i].instr_id.as_str()))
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
            let outcome = agent
                .make(episode_seed(config.seed, index))
                .and_then(|mut policy| {
                    run_episode(
                        world,
                        index,
                        policy.as_mut(),
                        &agent.needs,
                        observer.as_ref(),
                        &should_stop,
                    )
                });
            match outcome {
                Ok(Some((record, n))) => {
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
        + done.iter().map(|r| r.steps.len()).sum::<usize>();
    let resumed = done.len();
    let mut records: Vec<(usize, EpisodeRecord)> = done
        .into_iter()
        .filter_map(|r| world.index_of(&r.instr_id).map(|i| (i, r)))
        .chain(fresh.into_iter().map(|(i, r, _)| (i, r)))
        .collect();
    records.sort_by_key(|(i, _)| *i);
    let records: Vec<EpisodeRecord> = records.into_iter().map(|(_, r)| r).collect();
    let scores: Vec<EpisodeScore> = records.iter().map(|r| r.score.clone()).collect();
    Ok(RolloutResult {
        summary: summarize(world.task(), &scores),
        planned: planned.len(),
        resumed,
        interrupted: records.len() < planned.len(),
        records,
        decisions,
        elapsed_s: start.elapsed().as_secs_f64(),
    })
}

/// [`rollout_resuming`] with nothing kept: every planned episode runs.
pub fn rollout(
    world: &DiscreteWorld,
    agent: &Agent,
    config: &RolloutConfig,
    on_record: &(dyn Fn(&EpisodeRecord) + Sync),
    stop: &StopSignal,
) -> Result<RolloutResult> {
    rollout_resuming(world, agent, config, Vec::new(), on_record, stop)
}

/// Streams a rollout to a folder: `episodes.jsonl` (one record per line, as episodes finish),
/// then `predictions.json` (leaderboard format) and `metrics.json`.
#[derive(Debug)]
pub struct RolloutWriter {
    dir: PathBuf,
    episodes: Mutex<BufWriter<File>>,
    /// The folder's lock, held while the writer lives.
    _lock: Option<File>,
}

/// The schema of `run.json`, the identity of a run that a resume must match.
pub const RUN_SCHEMA: &str = "spatialnav.run/1";

fn out_err(path: &Path, e: impl std::fmt::Display) -> PolicyError {
    PolicyError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl RolloutWriter {
    /// Creates the folder and a new, empty `episodes.jsonl`.
    pub fn create(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| out_err(dir, e))?;
        let path = dir.join("episodes.jsonl");
        let file = File::create(&path).map_err(|e| out_err(&path, e))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            episodes: Mutex::new(BufWriter::new(file)),
            _lock: None,
        })
    }

    /// Opens `dir` for the run `identity` (what must be equal for a resume: the env, split,
    /// policy, seed, episode count, …), written to `run.json`. When `dir` already holds that
    /// run, its finished episodes are kept and returned (scored again on `world`): a torn last
    /// line, left by a kill mid-write, is dropped, and new episodes are appended after the
    /// kept ones. A folder of another run is an error that says what differs.
    pub fn open(
        dir: &Path,
        world: &DiscreteWorld,
        planned: &[usize],
        identity: &BTreeMap<String, serde_json::Value>,
    ) -> Result<(Self, Vec<EpisodeRecord>)> {
        std::fs::create_dir_all(dir).map_err(|e| out_err(dir, e))?;
        let run_path = dir.join("run.json");
        let episodes_path = dir.join("episodes.jsonl");
        let mut identity = identity.clone();
        identity.insert("schema".into(), RUN_SCHEMA.into());
        // Only the complete lines count: a kill mid-write leaves a torn last line, which may
        // end inside a multi-byte character, so the file is cut at its last newline before
        // it is decoded.
        let previous_text = match std::fs::read(&episodes_path) {
            Ok(bytes) => {
                let good = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
                String::from_utf8(bytes[..good].to_vec()).map_err(|e| {
                    out_err(
                        &episodes_path,
                        format!("not UTF-8 text before its last line ({e})"),
                    )
                })?
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(out_err(&episodes_path, e)),
        };
        // One run per folder at a time: a second one would interleave its lines with ours.
        let lock_path = dir.join(".lock");
        let lock = File::create(&lock_path).map_err(|e| out_err(&lock_path, e))?;
        if let Err(e) = lock.try_lock() {
            return Err(PolicyError::Setting(format!(
                "{} is in use by another run ({e}); wait for it, or use another --out",
                dir.display()
            )));
        }
        if run_path.exists() {
            let text = std::fs::read_to_string(&run_path).map_err(|e| out_err(&run_path, e))?;
            let old: BTreeMap<String, serde_json::Value> =
                serde_json::from_str(&text).map_err(|e| out_err(&run_path, e))?;
            let differs = identity
                .keys()
                .chain(old.keys())
                .find(|k| identity.get(*k) != old.get(*k));
            if let Some(key) = differs {
                let show = |v: Option<&serde_json::Value>| {
                    v.map_or("(none)".to_string(), |v| v.to_string())
                };
                return Err(PolicyError::Setting(format!(
                    "{} holds a run of another setup ({key} was {}, is now {}): a run resumes only with the same command; use another --out or remove that folder",
                    dir.display(),
                    show(old.get(key)),
                    show(identity.get(key)),
                )));
            }
        } else if !previous_text.trim().is_empty() {
            return Err(PolicyError::Setting(format!(
                "{} holds episodes.jsonl but no run.json, so it cannot be resumed; use another --out or remove that folder",
                dir.display()
            )));
        }
        let text = serde_json::to_string_pretty(&identity).expect("json serialises") + "\n";
        std::fs::write(&run_path, text).map_err(|e| out_err(&run_path, e))?;
        let (kept, good_len) = Self::kept_episodes(&episodes_path, &previous_text, world, planned)?;
        // Drop a torn last line, then append after the kept ones.
        OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&episodes_path)
            .and_then(|f| f.set_len(good_len as u64))
            .map_err(|e| out_err(&episodes_path, e))?;
        let file = OpenOptions::new()
            .append(true)
            .open(&episodes_path)
            .map_err(|e| out_err(&episodes_path, e))?;
        Ok((
            Self {
                dir: dir.to_path_buf(),
                episodes: Mutex::new(BufWriter::new(file)),
                _lock: Some(lock),
            },
            kept,
        ))
    }

    /// The episodes of an earlier run's `episodes.jsonl` and the length of its complete
    /// lines.
    fn kept_episodes(
        path: &Path,
        text: &str,
        world: &DiscreteWorld,
        planned: &[usize],
    ) -> Result<(Vec<EpisodeRecord>, usize)> {
        let good_len = text.rfind('\n').map_or(0, |i| i + 1);
        let planned: HashSet<usize> = planned.iter().copied().collect();
        let mut seen: HashMap<String, usize> = HashMap::new();
        let mut kept = Vec::new();
        for (n, line) in text[..good_len].lines().enumerate() {
            let at = |message: String| out_err(path, format!("line {}: {message}", n + 1));
            if line.trim().is_empty() {
                continue;
            }
            let stored: StoredEpisode = serde_json::from_str(line)
                .map_err(|e| at(format!("not an episode record ({e})")))?;
            let index = world
                .index_of(&stored.instr_id)
                .filter(|i| planned.contains(i))
                .ok_or_else(|| {
                    at(format!(
                        "episode {} is not one this run plans",
                        stored.instr_id
                    ))
                })?;
            if let Some(first) = seen.insert(stored.instr_id.clone(), n + 1) {
                return Err(at(format!(
                    "episode {} again (first on line {first})",
                    stored.instr_id
                )));
            }
            let episode = &world.episodes()[index];
            let graph = world
                .graph(&episode.scan)
                .ok_or_else(|| at(format!("scan {} has no graph", episode.scan)))?;
            let ids: Vec<String> = stored
                .trajectory
                .iter()
                .map(|(v, _, _)| v.clone())
                .collect();
            let score = score_episode(episode, graph, &ids, stored.pred_obj_id.as_deref())
                .map_err(|e| at(e.to_string()))?;
            kept.push(EpisodeRecord {
                instr_id: stored.instr_id,
                scan: episode.scan.clone(),
                instruction: episode.instruction.clone(),
                trajectory: stored.trajectory,
                pred_obj_id: stored.pred_obj_id,
                stopped: stored.stopped,
                steps: stored.steps,
                score,
            });
        }
        Ok((kept, good_len))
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
        metrics.insert("episodes_resumed".into(), result.resumed.into());
        metrics.insert("decisions".into(), result.decisions.into());
        metrics.insert("llm".into(), result.llm_totals());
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
/// not a terminal: ETA, tokens and cost), and writes the final files (also when `stop` ended
/// it early: then they hold the finished episodes and `metrics.json` says `"partial": true`).
/// The same call on the same `dir` resumes a killed run (see [`RolloutWriter::open`]);
/// `identity` is what must match for that, and goes into `metrics.json` with `extra`.
pub fn rollout_to_dir(
    world: &DiscreteWorld,
    agent: &Agent,
    config: &RolloutConfig,
    dir: &Path,
    identity: &BTreeMap<String, serde_json::Value>,
    extra: &BTreeMap<String, serde_json::Value>,
    stop: &StopSignal,
) -> Result<RolloutResult> {
    let planned = select_episodes(world, config.episodes, config.seed);
    checked_observer(world, agent, config)?;
    let (writer, kept) = RolloutWriter::open(dir, world, &planned, identity)?;
    let bar = indicatif::ProgressBar::new(planned.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} {bar:30} {pos}/{len} episodes [{elapsed_precise} < {eta_precise}] {msg}",
        )
        .expect("valid template"),
    );
    bar.set_prefix(format!(
        "{} {} {}",
        agent.name,
        world.task().name(),
        world.episode_set().split
    ));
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
    writer.finish(&result, &extra)?;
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
}
