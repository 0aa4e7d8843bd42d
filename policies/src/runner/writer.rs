//! The run folder: `run.json` (the run's identity), `episodes.jsonl` streamed as episodes
//! finish, then `predictions.json` and `metrics.json`.
//!
//! Design: a line is flushed as soon as its episode finishes, so a killed run loses only the
//! episodes in flight; reopening the folder for the same identity keeps the complete lines
//! (a torn last line is dropped) and the run goes on after them. The family's world scores
//! kept records again and writes the predictions in its own leaderboard form.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::{EpisodeRecord, RolloutResult, RolloutWorld, StoredEpisode};
use crate::error::{PolicyError, Result};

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
        world: &dyn RolloutWorld,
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
        world: &dyn RolloutWorld,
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
            kept.push(world.rescore(index, stored).map_err(at)?);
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
        world: &dyn RolloutWorld,
        result: &RolloutResult,
        extra: &BTreeMap<String, serde_json::Value>,
    ) -> Result<()> {
        let predictions = world.predictions(&result.records);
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
            ("predictions.json", predictions),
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
