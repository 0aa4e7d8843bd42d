//! Where real datasets live on disk.
//!
//! Everything reads real data through one setting: the `SPATIALNAV_DATA` environment variable,
//! or else a `shared/data` folder beside the current directory or one of its ancestors (the
//! layout of a checkout next to its `shared/` folder).

use std::path::{Path, PathBuf};

/// The environment variable that names the data directory.
pub const DATA_DIR_VAR: &str = "SPATIALNAV_DATA";

/// The data directory: `SPATIALNAV_DATA` if set, else the first `<ancestor>/../shared/data`
/// (or `<ancestor>/shared/data`) of the current directory that exists.
pub fn default_data_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os(DATA_DIR_VAR) {
        if !dir.is_empty() {
            return Some(PathBuf::from(dir));
        }
    }
    let cwd = std::env::current_dir().ok()?;
    for ancestor in cwd.ancestors() {
        for candidate in [
            ancestor.join("shared/data"),
            ancestor.join("../shared/data"),
        ] {
            if candidate.is_dir() {
                return Some(candidate);
            }
        }
    }
    None
}

/// The first of `candidates` (paths relative to `root`) that exists, or the first candidate
/// when none does (so that an error message names the canonical place).
pub fn first_existing(root: &Path, candidates: &[String]) -> PathBuf {
    candidates
        .iter()
        .map(|c| root.join(c))
        .find(|p| p.exists())
        .unwrap_or_else(|| root.join(&candidates[0]))
}
