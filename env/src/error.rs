//! Errors of the env crate.

use std::path::PathBuf;

use spatialnav_scenes::SceneError;

/// Everything that can go wrong while loading tasks, simulating or scoring.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// An error from reading scenes or navigation graphs.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A file is not valid JSON.
    #[error("{path}: not valid JSON: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's error, with line and column.
        source: serde_json::Error,
    },
    /// A record of a task or prediction file does not have the expected shape or content.
    #[error("{path}: {record}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// Which record, for example `record 3 (path_id 4332)`.
        record: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// Predictions that cannot be scored against the episodes.
    #[error("{0}")]
    Predictions(String),
    /// An action that the simulator cannot take.
    #[error("{0}")]
    InvalidAction(String),
    /// A configuration value out of range.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A split whose episode file the data directory does not have.
    #[error("{task} split {split:?} is not in {dir}: there is no {expected}; the splits there are {}", available_list(.available))]
    UnknownSplit {
        /// The task's display name (`R2R`, `REVERIE`).
        task: String,
        /// The split asked for.
        split: String,
        /// The data directory.
        dir: PathBuf,
        /// The file that would hold it, relative to `dir`.
        expected: String,
        /// The splits the directory has.
        available: Vec<String>,
    },
}

fn available_list(splits: &[String]) -> String {
    if splits.is_empty() {
        "none (no episode file at all: is this the data directory?)".into()
    } else {
        splits.join(", ")
    }
}

/// The result type of the env crate.
pub type Result<T, E = EnvError> = std::result::Result<T, E>;

/// Reads a JSON file, naming the file in every error.
pub(crate) fn read_json(path: &std::path::Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| EnvError::Json {
        path: path.to_path_buf(),
        source,
    })
}
