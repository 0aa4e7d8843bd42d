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
    /// A setting is out of range (names the setting and what it takes).
    #[error("{0}")]
    Setting(String),
    /// A prompt template could not be read or parsed.
    #[error("prompt template {origin}: {message}")]
    Template {
        /// The file or folder.
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// An LLM policy was asked for without an LLM endpoint.
    #[error("policy {policy:?} asks an LLM: give an endpoint (--llm-base-url or OPENAI_BASE_URL) and a model (--llm-model or SPATIALNAV_LLM_MODEL)")]
    NeedsLlm {
        /// The policy.
        policy: String,
    },
    /// The LLM endpoint failed in a way no retry mends (unreachable, not OpenAI-compatible,
    /// the key refused, the cache unwritable).
    #[error("episode {instr_id} step {step}: {source}")]
    Llm {
        /// The episode.
        instr_id: String,
        /// The step (0 = the first decision).
        step: usize,
        /// The client's error.
        source: crate::llm::LlmError,
    },
    /// `--replay` found no cached reply for a request.
    #[error("replay: the cache has no reply for episode {instr_id} step {step} (request {key}); run without --replay to fill it")]
    ReplayMiss {
        /// The episode.
        instr_id: String,
        /// The step (0 = the first decision).
        step: usize,
        /// The request's cache key.
        key: String,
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
