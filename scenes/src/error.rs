//! Errors of the scenes crate.

use std::path::PathBuf;

/// Everything that can go wrong while reading or querying scenes.
///
/// Every variant names the file (when there is one) and says what was expected, so that a
/// user can fix the input without reading our code.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A file could not be opened or read.
    #[error("{path}: cannot read: {source}")]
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
    /// A record of a file does not have the expected shape.
    #[error("{path}: {record}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// Which record, for example `record 12 (image_id 10c252…)`.
        record: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A scan that the data directory does not hold.
    #[error("unknown scan {scan:?}: no connectivity file {path}")]
    UnknownScan {
        /// The scan id.
        scan: String,
        /// Where its file was looked for.
        path: PathBuf,
    },
    /// A viewpoint that the scan's navigation graph does not hold.
    #[error("scan {scan}: unknown viewpoint {viewpoint:?} (not an included viewpoint of its navigation graph)")]
    UnknownViewpoint {
        /// The scan id.
        scan: String,
        /// The viewpoint id.
        viewpoint: String,
    },
    /// Inputs that are each well formed but do not fit together (an object id that is not a
    /// Matterport3D index, a graph with no viewpoint).
    #[error("{0}")]
    Invalid(String),
    /// A configuration that cannot be satisfied (for example more rooms than fit).
    #[error("invalid configuration: {0}")]
    Config(String),
    /// No data directory was given and none was found.
    #[error("no data directory: set SPATIALNAV_DATA or pass --data-dir (Matterport3D connectivity graphs and R2R come from the Matterport3DSimulator and R2R releases; see the README)")]
    NoDataDir,
}

/// The result type of the scenes crate.
pub type Result<T, E = SceneError> = std::result::Result<T, E>;

/// A short name of a JSON value's kind (`"an array"`), for error messages that say what was
/// found instead of what was expected.
pub fn json_kind(v: &serde_json::Value) -> &'static str {
    use serde_json::Value;
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}
