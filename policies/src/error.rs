//! Errors of the policies crate.

use spatialnav_env::EnvError;

/// Everything that can go wrong while running policies.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// An error from the environment (loading, stepping, scoring).
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A policy name the registry does not know.
    #[error("unknown policy {name:?}: known policies are {known}")]
    UnknownPolicy {
        /// The name asked for.
        name: String,
        /// The registered names.
        known: String,
    },
    /// A policy failed to decide (for example a Python policy raised).
    #[error("policy failed in episode {instr_id}: {message}")]
    Act {
        /// The episode.
        instr_id: String,
        /// What went wrong.
        message: String,
    },
    /// The run was asked to stop (Ctrl-C) while the policy was deciding.
    #[error("interrupted")]
    Interrupted,
    /// Output could not be written.
    #[error("{path}: {message}")]
    Output {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// The result type of the policies crate.
pub type Result<T, E = PolicyError> = std::result::Result<T, E>;
