//! The LLM side of the agents: one client for any OpenAI-compatible chat-completions endpoint
//! (OpenAI, vLLM, Ollama, llama.cpp's server, Gemini's OpenAI-compatible API) and its response
//! cache with replay.
//!
//! # Design note
//!
//! Every LLM call of every policy goes through one [`LlmClient`], so the properties that make an
//! evaluation cheap, robust and reproducible are written once:
//!
//! - **Retries that back off.** Timeouts, connection errors, malformed replies, 429 and 5xx are
//!   retried with exponential backoff and full jitter (`sleep = uniform(0, min(cap, base·2^n))`),
//!   never sooner than a `Retry-After` the server sent. Each call has `max_retries`; the client as
//!   a whole has a `retry_budget`, so a dead endpoint cannot make a long run retry forever. Other
//!   4xx fail at once with the status and the server's own message.
//! - **A bound on requests in flight.** A counting semaphore ([`std::sync::Mutex`] +
//!   [`std::sync::Condvar`]) is held only while a request is on the wire, not while a call sleeps
//!   between retries, so `max_in_flight` is the endpoint's concurrency and nothing else.
//! - **A cache keyed by the request.** [`ResponseCache`] keys an entry by the SHA-256 of the
//!   canonical JSON of the request body: model, messages (image bytes included), temperature,
//!   seed, `max_completion_tokens`, `reasoning_effort` and `response_format`. The base URL and the
//!   key are not in it, so the same evaluation against a mirror of the same model hits the cache.
//!   An entry keeps the reply's original usage, so a cached or replayed run still reports the
//!   tokens and cost it stands for. [`CacheMode::Replay`] never calls the endpoint.
//! - **What a server gets wrong, caught.** The pre-flight check
//!   ([`LlmClient::check_endpoint`]) lists `/models` (or, without it, sends one request of 1
//!   token) and fails with "model not found" for a model the server lacks. A request carries
//!   its own completion cap (a prompt template's) unless the settings set one; a reply's
//!   `finish_reason` is kept (and cached), so a reply cut by the cap can be told apart. A
//!   server that reports far fewer prompt tokens than the prompt has (below
//!   [`PROMPT_SHORTFALL`] of [`ChatRequest::estimated_prompt_tokens`]) dropped part
//!   of it: the reply says so, and the client warns once on stderr.
//! - **A key that is never written anywhere.** The client holds only the *name* of the
//!   environment variable ([`LlmConfig::api_key_env`]) and reads the key at call time, for the
//!   `Authorization` header alone. No struct, `Debug` output, error, log or cache entry holds it;
//!   a server message that echoes it back is redacted before it becomes an error.
//! - **Accounting.** Every reply carries its [`Usage`]; the client sums them in [`LlmStats`], and a
//!   [`PriceTable`] (defaults for a few models, overridable) turns usage into US dollars. Every
//!   client also adds to [`tally`], per process and per thread, so that a run accounts what
//!   a plugin's own client or an abandoned episode spent.

mod cache;
mod client;
mod error;
mod message;
pub mod tally;
mod usage;

pub use cache::{CacheEntry, CacheMode, ResponseCache, CACHE_SCHEMA};
pub use client::{ChatReply, LlmClient, LlmConfig, LlmStats, PROMPT_SHORTFALL};
pub use error::{LlmError, LlmResult};
pub(crate) use message::canonical_json;
pub use message::{ChatRequest, ContentPart, ImageDetail, Message, Role};
pub use usage::{ModelPrice, PriceTable, Usage};
