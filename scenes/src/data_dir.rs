//! Where real datasets live on disk.
//!
//! Everything reads real data through one setting: the `SPATIALNAV_DATA` environment variable,
//! or else a `shared/data` folder beside the current directory or one of its ancestors (the
//! layout of a checkout next to its `shared/` folder).
//!
//! Tests that need that data go through [`data_dir_for_test`], so that they skip visibly
//! without it and fail, never pass silently, when `SPATIALNAV_REQUIRE_DATA=1`.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The environment variable that names the data directory.
pub const DATA_DIR_VAR: &str = "SPATIALNAV_DATA";

/// The environment variable that, set to `1`, makes a test whose data is missing fail instead
/// of skipping (`tests/run.sh` sets it whenever it found the data directory).
pub const REQUIRE_DATA_VAR: &str = "SPATIALNAV_REQUIRE_DATA";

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

/// For tests that need the real data: the data directory, when it exists and holds every path
/// of `needs` (relative to it: files or folders); else `None`, after printing
/// `skipped: <what>: <why>` to stderr.
///
/// With `SPATIALNAV_REQUIRE_DATA=1` a missing directory or path panics instead, naming what was
/// looked for: a run that found the data must not pass by skipping the tests that read it.
pub fn data_dir_for_test(what: &str, needs: &[&str]) -> Option<PathBuf> {
    let no_dir = format!("no data directory (set {DATA_DIR_VAR})");
    // (why it skips, what was looked for: said only when the data is required)
    let (missing, looked) = match default_data_dir() {
        None => (
            no_dir,
            format!(
                "looked for ${DATA_DIR_VAR}, then shared/data or ../shared/data above {}",
                std::env::current_dir()
                    .map(|d| d.display().to_string())
                    .unwrap_or_else(|_| "the current directory".into())
            ),
        ),
        // A `SPATIALNAV_DATA` naming nothing is as absent as no setting at all.
        Some(dir) if !dir.is_dir() => (no_dir, format!("{} is not a directory", dir.display())),
        Some(dir) => match needs.iter().map(|n| dir.join(n)).find(|p| !p.exists()) {
            Some(absent) => (
                format!("{} is absent", absent.display()),
                format!("needs {needs:?} in {}", dir.display()),
            ),
            None => return Some(dir),
        },
    };
    if std::env::var_os(REQUIRE_DATA_VAR).is_some_and(|v| v == "1") {
        panic!(
            "{what}: the data is required ({REQUIRE_DATA_VAR}=1) but missing: {missing}; {looked}"
        );
    }
    // Straight to stderr, since libtest captures `eprintln!` of passing tests, which would hide
    // the skip; in one write, so that the line is not split by the test runner's own lines.
    let line = format!("skipped: {what}: {missing}\n");
    let _ = std::io::stderr().write_all(line.as_bytes());
    None
}
