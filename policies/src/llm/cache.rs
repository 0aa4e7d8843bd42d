//! The response cache on disk: one JSON file per request, written atomically.
//!
//! An entry lives at `dir/<first 2 hex>/<key>.json`, where the key is the SHA-256 hex of the
//! canonical request body (see [`crate::llm::LlmClient::request_key`]). It is written to a
//! temporary file in the same folder and renamed into place, so readers see either no entry or a
//! whole one: concurrent writers of the same key race harmlessly (both write the same reply, the
//! last rename wins) and a kill at any moment leaves at most a stray temporary file, never a torn
//! entry.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

use super::error::{LlmError, LlmResult};
use super::usage::Usage;

/// The `schema` field of a cache entry.
pub const CACHE_SCHEMA: &str = "spatialnav.llm_cache/1";

/// How the client uses its cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CacheMode {
    /// Answer from the cache when it can, otherwise ask the endpoint and store the reply.
    #[default]
    ReadWrite,
    /// Answer only from the cache; never call the endpoint, and fail on a miss.
    Replay,
    /// Neither read nor write the cache.
    Off,
}

/// One cached reply, as stored on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CacheEntry {
    /// Always `"spatialnav.llm_cache/1"`.
    pub schema: String,
    /// The request's key (SHA-256 hex of its canonical body).
    pub key: String,
    /// The model that answered.
    pub model: String,
    /// The reply's text.
    pub content: String,
    /// The usage the server reported when it first answered.
    pub usage: Usage,
    /// Whether the model refused (then `content` is its refusal message).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub refused: bool,
    /// Why the model stopped (`"stop"`, `"length"` for a reply cut by the cap), when the
    /// server said; entries written before it was kept have none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finish_reason: Option<String>,
}

/// A folder of cached replies, keyed by request.
#[derive(Debug)]
pub struct ResponseCache {
    dir: PathBuf,
    mode: CacheMode,
}

/// Distinguishes the temporary files of one process's concurrent writers.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

impl ResponseCache {
    /// A cache in `dir` (created on the first write) used in `mode`.
    pub fn new(dir: impl Into<PathBuf>, mode: CacheMode) -> Self {
        Self {
            dir: dir.into(),
            mode,
        }
    }

    /// The cache's folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// How the cache is used.
    pub fn mode(&self) -> CacheMode {
        self.mode
    }

    /// Where the entry of `key` lives.
    pub fn entry_path(&self, key: &str) -> PathBuf {
        let shard = key.get(..2).unwrap_or(key);
        self.dir.join(shard).join(format!("{key}.json"))
    }

    /// The entry of `key`, `None` when there is none (or the mode is [`CacheMode::Off`]).
    pub fn get(&self, key: &str) -> LlmResult<Option<CacheEntry>> {
        if self.mode == CacheMode::Off {
            return Ok(None);
        }
        let path = self.entry_path(key);
        let text = match fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(cache_error(&path, e)),
        };
        let entry: CacheEntry = serde_json::from_str(&text).map_err(|e| LlmError::Cache {
            path: path.clone(),
            message: format!("not a cache entry ({e}); delete the file to ask again"),
        })?;
        if entry.schema != CACHE_SCHEMA || entry.key != key {
            return Err(LlmError::Cache {
                path,
                message: format!(
                    "expected schema {CACHE_SCHEMA:?} and key {key}, found {:?} and {}",
                    entry.schema, entry.key
                ),
            });
        }
        Ok(Some(entry))
    }

    /// Stores a reply under `key` atomically (temporary file in the same folder, then rename).
    /// Does nothing unless the mode is [`CacheMode::ReadWrite`].
    pub fn put(
        &self,
        key: &str,
        model: &str,
        content: &str,
        usage: Usage,
        refused: bool,
        finish_reason: Option<&str>,
    ) -> LlmResult<()> {
        if self.mode != CacheMode::ReadWrite {
            return Ok(());
        }
        let path = self.entry_path(key);
        let folder = path.parent().unwrap_or(&self.dir);
        fs::create_dir_all(folder).map_err(|e| cache_error(folder, e))?;
        let entry = CacheEntry {
            schema: CACHE_SCHEMA.to_string(),
            key: key.to_string(),
            model: model.to_string(),
            content: content.to_string(),
            usage,
            refused,
            finish_reason: finish_reason.map(str::to_string),
        };
        let text = serde_json::to_string(&entry).map_err(|e| LlmError::Cache {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let temp = folder.join(format!(".{key}.{}.{n}.tmp", std::process::id()));
        let written = fs::File::create(&temp).and_then(|mut f| {
            f.write_all(text.as_bytes())?;
            f.sync_all()
        });
        if let Err(e) = written.and_then(|()| fs::rename(&temp, &path)) {
            let _ = fs::remove_file(&temp);
            return Err(cache_error(&path, e));
        }
        Ok(())
    }
}

fn cache_error(path: &Path, e: std::io::Error) -> LlmError {
    LlmError::Cache {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("spatialnav-cache-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn put_then_get_round_trips_and_leaves_no_temporary_file() {
        let dir = temp_dir("roundtrip");
        let c = ResponseCache::new(&dir, CacheMode::ReadWrite);
        let key = "ab".repeat(32);
        assert_eq!(c.get(&key).unwrap(), None);
        let u = Usage {
            prompt_tokens: 3,
            completion_tokens: 4,
        };
        c.put(&key, "m", "hello", u, false, Some("length")).unwrap();
        let e = c.get(&key).unwrap().unwrap();
        assert_eq!((e.content.as_str(), e.usage), ("hello", u));
        assert_eq!(e.finish_reason.as_deref(), Some("length"));
        assert!(c.entry_path(&key).starts_with(dir.join("ab")));
        let files: Vec<_> = fs::read_dir(dir.join("ab")).unwrap().collect();
        assert_eq!(files.len(), 1);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_foreign_file_is_an_error_naming_its_path() {
        let dir = temp_dir("foreign");
        let c = ResponseCache::new(&dir, CacheMode::ReadWrite);
        let key = "cd".repeat(32);
        let p = c.entry_path(&key);
        fs::create_dir_all(p.parent().unwrap()).unwrap();
        fs::write(&p, "{\"torn\":").unwrap();
        let err = c.get(&key).unwrap_err().to_string();
        assert!(err.contains(&key), "{err}");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_temporary_file_left_by_a_killed_writer_is_no_entry() {
        let dir = temp_dir("killed");
        let c = ResponseCache::new(&dir, CacheMode::ReadWrite);
        let key = "ef".repeat(32);
        let shard = c.entry_path(&key).parent().unwrap().to_path_buf();
        fs::create_dir_all(&shard).unwrap();
        fs::write(shard.join(format!(".{key}.1.0.tmp")), "{\"schema\":\"spa").unwrap();
        assert_eq!(c.get(&key).unwrap(), None);
        c.put(&key, "m", "ok", Usage::default(), false, None)
            .unwrap();
        assert_eq!(c.get(&key).unwrap().unwrap().content, "ok");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_entry_written_before_finish_reason_was_kept_still_reads() {
        let dir = temp_dir("old");
        let c = ResponseCache::new(&dir, CacheMode::ReadWrite);
        let key = "aa".repeat(32);
        let p = c.entry_path(&key);
        fs::create_dir_all(p.parent().unwrap()).unwrap();
        let old = format!(
            r#"{{"schema":"{CACHE_SCHEMA}","key":"{key}","model":"m","content":"hi","usage":{{"prompt_tokens":1,"completion_tokens":2}}}}"#
        );
        fs::write(&p, old).unwrap();
        let e = c.get(&key).unwrap().unwrap();
        assert_eq!((e.content.as_str(), e.finish_reason), ("hi", None));
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn replay_and_off_never_write() {
        let dir = temp_dir("nowrite");
        for mode in [CacheMode::Replay, CacheMode::Off] {
            let c = ResponseCache::new(&dir, mode);
            c.put("ef", "m", "x", Usage::default(), false, None)
                .unwrap();
        }
        assert!(!dir.exists());
    }
}
