//! Errors of the LLM client and its cache.

use std::path::PathBuf;

/// Everything that can go wrong while asking an LLM endpoint. No variant ever holds the API key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LlmError {
    /// A setting of [`crate::llm::LlmConfig`] is out of range.
    #[error("LLM setting `{field}`: expected {expected}, found {found}")]
    Config {
        /// The field.
        field: &'static str,
        /// What it must be.
        expected: &'static str,
        /// What it was.
        found: String,
    },
    /// The endpoint answered with a status that is not worth retrying (a 4xx other than 429).
    #[error("{url}: HTTP {status}: {message}")]
    Status {
        /// The URL that was called.
        url: String,
        /// The HTTP status.
        status: u16,
        /// The server's error message (with the key redacted, should it echo it).
        message: String,
    },
    /// A request that cannot succeed however often it is sent (a bad URL, a TLS failure).
    #[error("{url}: {message}")]
    Transport {
        /// The URL that was called.
        url: String,
        /// What went wrong.
        message: String,
    },
    /// Every allowed attempt of one call failed with a transient fault.
    #[error("{url}: gave up after {attempts} attempts; last fault: {last}")]
    RetriesExhausted {
        /// The URL that was called.
        url: String,
        /// Attempts made (the first one plus the retries).
        attempts: u32,
        /// The last fault (a timeout, a connection error, an HTTP 5xx, a malformed reply).
        last: String,
        /// Whether the last attempt could not even connect (the endpoint is gone).
        unreachable: bool,
    },
    /// The client's retry budget, shared by all its calls, is spent.
    #[error("{url}: retry budget of {budget} retries spent; last fault: {last}")]
    RetryBudgetSpent {
        /// The URL that was called.
        url: String,
        /// The budget the client was given.
        budget: u64,
        /// The fault that would have needed another retry.
        last: String,
    },
    /// Nothing answers at the endpoint (connection refused, no such host, a timeout).
    #[error("the LLM endpoint {url} cannot be reached: {message}")]
    Unreachable {
        /// The URL that was called.
        url: String,
        /// What went wrong.
        message: String,
    },
    /// The endpoint answers, but not as an OpenAI-compatible server does.
    #[error("{url} is not an OpenAI-compatible endpoint: {message}{hint}")]
    NotCompatible {
        /// The URL that was called.
        url: String,
        /// What it answered.
        message: String,
        /// ` (the base URL usually ends in /v1)` when the base URL does not, else empty: a
        /// hint that is wrong is worse than none.
        hint: &'static str,
    },
    /// The endpoint does not serve the model asked for.
    #[error("model not found: {url} has no model {model:?}{detail}")]
    ModelNotFound {
        /// The URL that said so (`…/models`, or `…/chat/completions`).
        url: String,
        /// The model asked for.
        model: String,
        /// `; it serves a, b (and 3 more)` from `/models` (see [`served_models`]), or what the
        /// server answered a request.
        detail: String,
    },
    /// The endpoint refused the request's `response_format` (llama.cpp's Python server answers
    /// `json_schema` with HTTP 500): the caller may ask again in a simpler format.
    #[error("{url}: HTTP {status}: the endpoint refused the response_format: {message}")]
    FormatRefused {
        /// The URL that was called.
        url: String,
        /// The HTTP status.
        status: u16,
        /// The server's error message.
        message: String,
    },
    /// The client was cancelled (the run is stopping).
    #[error("cancelled: the run is stopping")]
    Cancelled,
    /// In replay mode the cache has no reply for this request.
    #[error("replay: no cached reply for request {key}")]
    ReplayMiss {
        /// The request's cache key (SHA-256 hex).
        key: String,
    },
    /// A cache entry could not be read or written.
    #[error("LLM cache {path}: {message}")]
    Cache {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// How many of the models a server lists a [`LlmError::ModelNotFound`] names.
pub const MODELS_NAMED: usize = 10;

/// The detail of a [`LlmError::ModelNotFound`] from the ids `/models` listed: `; it serves
/// a, b, c (and 7 more)`, the first [`MODELS_NAMED`] named.
pub fn served_models(ids: &[String]) -> String {
    let named = ids.iter().take(MODELS_NAMED).cloned().collect::<Vec<_>>();
    let more = ids.len() - named.len();
    let tail = if more > 0 {
        format!(" (and {more} more)")
    } else {
        String::new()
    };
    format!("; it serves {}{tail}", named.join(", "))
}

/// The result type of the LLM client.
pub type LlmResult<T, E = LlmError> = std::result::Result<T, E>;
