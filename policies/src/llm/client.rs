//! The chat-completions client: retries with backoff, a bound on requests in flight, the cache,
//! and accounting. See the [module note](super) for the design.

use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use rand::Rng as _;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};

use super::cache::{CacheMode, ResponseCache};
use super::error::{served_models, LlmError, LlmResult};
use super::message::{canonical_json, ChatRequest};
use super::usage::Usage;

/// The settings of an [`LlmClient`]. It holds the *name* of the variable with the API key, never
/// the key itself, so it can be printed and logged freely.
#[derive(Debug, Clone, PartialEq)]
pub struct LlmConfig {
    /// The API root, for example `https://api.openai.com/v1` or `http://127.0.0.1:8000/v1`;
    /// requests go to `{base_url}/chat/completions`.
    pub base_url: String,
    /// The model name sent with every request.
    pub model: String,
    /// The environment variable that holds the API key (read at each call; when it is unset or
    /// empty no `Authorization` header is sent, as local servers expect).
    pub api_key_env: String,
    /// Sampling temperature (0 by default, for reproducible runs).
    pub temperature: f64,
    /// A sampling seed, for servers that take one.
    pub seed: Option<u64>,
    /// An upper bound on the reply's tokens (reasoning tokens included).
    pub max_completion_tokens: Option<u32>,
    /// The legacy `max_tokens` cap, for servers that ignore `max_completion_tokens`
    /// (llama.cpp's Python server generates to the end of its context without it).
    pub max_tokens: Option<u32>,
    /// `reasoning_effort` for reasoning models (`"low"`, `"medium"`, `"high"`).
    pub reasoning_effort: Option<String>,
    /// The time one attempt may take, from connecting to the end of the reply's body.
    pub timeout: Duration,
    /// Retries of one call after its first attempt.
    pub max_retries: u32,
    /// Retries allowed over the client's whole life, shared by all its calls.
    pub retry_budget: u64,
    /// The first backoff's upper bound; it doubles with each retry of a call.
    pub backoff_base: Duration,
    /// The largest backoff bound.
    pub backoff_cap: Duration,
    /// Requests on the wire at once, at most.
    pub max_in_flight: usize,
}

impl Default for LlmConfig {
    fn default() -> Self {
        Self {
            base_url: "https://api.openai.com/v1".to_string(),
            model: String::new(),
            api_key_env: "OPENAI_API_KEY".to_string(),
            temperature: 0.0,
            seed: None,
            max_completion_tokens: None,
            max_tokens: None,
            reasoning_effort: None,
            timeout: Duration::from_secs(120),
            max_retries: 6,
            retry_budget: 1000,
            backoff_base: Duration::from_secs(1),
            backoff_cap: Duration::from_secs(60),
            max_in_flight: 16,
        }
    }
}

impl LlmConfig {
    /// The defaults, with the base URL from `OPENAI_BASE_URL` and the model from
    /// `SPATIALNAV_LLM_MODEL` where those are set (the command line's defaults).
    pub fn from_env() -> Self {
        let var = |name: &str| std::env::var(name).ok().filter(|v| !v.trim().is_empty());
        let default = Self::default();
        Self {
            base_url: var("OPENAI_BASE_URL").unwrap_or(default.base_url.clone()),
            model: var("SPATIALNAV_LLM_MODEL").unwrap_or_default(),
            ..default
        }
    }

    /// Checks every setting, naming the first that is out of range.
    pub fn validate(&self) -> LlmResult<()> {
        let bad = |field, expected, found: String| {
            Err(LlmError::Config {
                field,
                expected,
                found,
            })
        };
        if !(self.base_url.starts_with("http://") || self.base_url.starts_with("https://")) {
            return bad(
                "base_url",
                "an http:// or https:// URL",
                format!("{:?}", self.base_url),
            );
        }
        if self.model.trim().is_empty() {
            return bad("model", "a model name", format!("{:?}", self.model));
        }
        let is_name = !self.api_key_env.is_empty()
            && !self.api_key_env.starts_with(|c: char| c.is_ascii_digit())
            && self
                .api_key_env
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !is_name {
            // Not echoed: what was given may be the key itself.
            return bad(
                "api_key_env",
                "the name of an environment variable (letters, digits, _)",
                "something else (not shown, in case it is the key itself)".to_string(),
            );
        }
        if !(0.0..=2.0).contains(&self.temperature) {
            return bad(
                "temperature",
                "a number in [0, 2]",
                self.temperature.to_string(),
            );
        }
        if self.timeout.is_zero() {
            return bad("timeout", "more than 0 s", "0 s".to_string());
        }
        if self.max_in_flight == 0 {
            return bad("max_in_flight", "at least 1", "0".to_string());
        }
        if self.backoff_cap < self.backoff_base {
            return bad(
                "backoff_cap",
                "at least backoff_base",
                format!("{:?} < {:?}", self.backoff_cap, self.backoff_base),
            );
        }
        Ok(())
    }

    /// `{base_url}/chat/completions`.
    pub fn endpoint(&self) -> String {
        format!("{}/chat/completions", self.base_url.trim_end_matches('/'))
    }

    /// The hint of a [`LlmError::NotCompatible`]: that the base URL usually ends in `/v1`,
    /// given only when this one does not.
    pub fn v1_hint(&self) -> &'static str {
        if self.base_url.trim_end_matches('/').ends_with("/v1") {
            ""
        } else {
            " (the base URL usually ends in /v1)"
        }
    }

    /// The cap a request is sent with: the settings' own when they set one (the override),
    /// else the request's [`ChatRequest::default_max_tokens`], as `(max_completion_tokens,
    /// max_tokens)`.
    pub fn caps(&self, request: &ChatRequest) -> (Option<u32>, Option<u32>) {
        if self.max_completion_tokens.is_some() || self.max_tokens.is_some() {
            (self.max_completion_tokens, self.max_tokens)
        } else {
            (request.default_max_tokens, request.default_max_tokens)
        }
    }
}

/// A reported prompt below this share of [`ChatRequest::estimated_prompt_tokens`] means the
/// server dropped part of the prompt. Tokenisers differ (a JSON id may take more tokens than
/// its characters / 4, an image fewer or more than OpenAI's count), but by far less than 3×.
pub const PROMPT_SHORTFALL: f64 = 1.0 / 3.0;

/// One answer of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct ChatReply {
    /// The reply's text (`choices[0].message.content`).
    pub content: String,
    /// The tokens it used: the server's report, or for a cached reply the original report.
    pub usage: Usage,
    /// Whether the model refused (`content` is then its refusal message).
    pub refused: bool,
    /// Whether it came from the cache (no request was made).
    pub from_cache: bool,
    /// Retries this call needed.
    pub retries: u32,
    /// Seconds from the call to the reply, backoff included.
    pub latency_s: f64,
    /// Why the model stopped, as the server said (`"stop"`; `"length"` when the completion
    /// cap cut the reply); `None` when it did not say, or for an entry cached before it was
    /// kept.
    pub finish_reason: Option<String>,
    /// Whether the server reported far fewer prompt tokens than the prompt has (below
    /// [`PROMPT_SHORTFALL`] of the estimate): it dropped part of the prompt, and the reply
    /// answers what was left.
    pub prompt_dropped: bool,
}

impl ChatReply {
    /// Whether the completion cap cut the reply (`finish_reason` `"length"`).
    pub fn truncated(&self) -> bool {
        self.finish_reason.as_deref() == Some("length")
    }
}

/// What a client has done so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LlmStats {
    /// HTTP requests sent (every attempt counts).
    pub requests: u64,
    /// Calls answered from the cache.
    pub cache_hits: u64,
    /// Retries made, over all calls.
    pub retries: u64,
    /// Calls that ended in an error.
    pub failures: u64,
    /// The usage of every reply, cached ones included (they stand for the tokens they cost).
    pub usage: Usage,
}

/// A client for an OpenAI-compatible chat-completions endpoint, shared by reference between the
/// threads of a run (it is `Sync`).
pub struct LlmClient {
    config: LlmConfig,
    agent: ureq::Agent,
    cache: Option<ResponseCache>,
    /// Shared with the clients made [`LlmClient::sharing_bound_with`] this one.
    in_flight: Arc<InFlight>,
    retries_left: AtomicU64,
    requests: AtomicU64,
    cache_hits: AtomicU64,
    retries: AtomicU64,
    failures: AtomicU64,
    prompt_tokens: AtomicU64,
    completion_tokens: AtomicU64,
    /// Set by [`LlmClient::cancel`]: no new attempt starts, backoffs end at once.
    cancelled: AtomicBool,
    /// Set once the client has warned that the endpoint dropped part of a prompt.
    warned_prompt: AtomicBool,
}

impl fmt::Debug for LlmClient {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LlmClient")
            .field("config", &self.config)
            .field("cache", &self.cache)
            .field("stats", &self.stats())
            .finish_non_exhaustive()
    }
}

/// A transient fault: worth another attempt.
struct Fault {
    /// What happened, for the error message.
    what: String,
    /// The server's `Retry-After`, when it sent one with a 429 or 503.
    retry_after: Option<Duration>,
    /// Whether no connection could be made (nothing answered at all).
    connection: bool,
}

/// A reply as the server sent it.
#[derive(Debug)]
struct Answer {
    content: String,
    usage: Usage,
    refused: bool,
    finish_reason: Option<String>,
}

/// How one attempt ended.
enum Attempt {
    Done(Answer),
    Retry(Fault),
    Fail(LlmError),
}

/// `s` with the key replaced by `[redacted]`, should a server echo it back.
fn redact_key(s: String, key: Option<&str>) -> String {
    match key {
        Some(k) => s.replace(k, "[redacted]"),
        None => s,
    }
}

/// TLS through *ring*. rustls 0.23.48 deprecates it for lacking post-quantum key exchange,
/// which the other provider (aws-lc-rs) has; but aws-lc-sys is a C build of minutes on 2 cores,
/// paid by every `pip install`, and classical TLS is what the API endpoints need.
#[allow(deprecated)]
fn tls_crypto() -> rustls::crypto::CryptoProvider {
    rustls::crypto::ring::default_provider()
}

impl LlmClient {
    /// A client with these settings and no cache.
    pub fn new(config: LlmConfig) -> LlmResult<Self> {
        config.validate()?;
        let tls = ureq::tls::TlsConfig::builder()
            .provider(ureq::tls::TlsProvider::Rustls)
            .unversioned_rustls_crypto_provider(std::sync::Arc::new(tls_crypto()))
            .build();
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .tls_config(tls)
            .timeout_global(Some(config.timeout))
            .http_status_as_error(false)
            .build()
            .into();
        Ok(Self {
            in_flight: Arc::new(InFlight::new(config.max_in_flight)),
            retries_left: AtomicU64::new(config.retry_budget),
            agent,
            cache: None,
            config,
            requests: AtomicU64::new(0),
            cache_hits: AtomicU64::new(0),
            retries: AtomicU64::new(0),
            failures: AtomicU64::new(0),
            prompt_tokens: AtomicU64::new(0),
            completion_tokens: AtomicU64::new(0),
            cancelled: AtomicBool::new(false),
            warned_prompt: AtomicBool::new(false),
        })
    }

    /// This client, its requests counted against `other`'s bound on requests in flight (the
    /// bound of `other` is kept): the cells of a sweep, whatever their model or token cap,
    /// share one bound on the endpoint.
    pub fn sharing_bound_with(mut self, other: &LlmClient) -> Self {
        self.in_flight = other.in_flight.clone();
        self
    }

    /// The same client answering from (and, in [`CacheMode::ReadWrite`], filling) `cache`.
    pub fn with_cache(mut self, cache: ResponseCache) -> Self {
        self.cache = Some(cache);
        self
    }

    /// The client's settings.
    pub fn config(&self) -> &LlmConfig {
        &self.config
    }

    /// What the client has done so far.
    pub fn stats(&self) -> LlmStats {
        LlmStats {
            requests: self.requests.load(Ordering::Relaxed),
            cache_hits: self.cache_hits.load(Ordering::Relaxed),
            retries: self.retries.load(Ordering::Relaxed),
            failures: self.failures.load(Ordering::Relaxed),
            usage: Usage {
                prompt_tokens: self.prompt_tokens.load(Ordering::Relaxed),
                completion_tokens: self.completion_tokens.load(Ordering::Relaxed),
            },
        }
    }

    /// The JSON body that `request` is sent as: model, messages, temperature, and the optional
    /// seed, `max_completion_tokens`, `max_tokens` (see [`LlmConfig::caps`]),
    /// `reasoning_effort` and `response_format`.
    pub fn request_body(&self, request: &ChatRequest) -> Value {
        let c = &self.config;
        let mut body = json!({
            "model": c.model,
            "messages": request.messages.iter().map(|m| m.to_wire()).collect::<Vec<_>>(),
            "temperature": c.temperature,
        });
        let fields = body.as_object_mut().expect("built as an object");
        if let Some(seed) = c.seed {
            fields.insert("seed".into(), json!(seed));
        }
        let (max_completion_tokens, max_tokens) = c.caps(request);
        if let Some(n) = max_completion_tokens {
            fields.insert("max_completion_tokens".into(), json!(n));
        }
        if let Some(n) = max_tokens {
            fields.insert("max_tokens".into(), json!(n));
        }
        if let Some(effort) = &c.reasoning_effort {
            fields.insert("reasoning_effort".into(), json!(effort));
        }
        if let Some(format) = &request.response_format {
            fields.insert("response_format".into(), format.clone());
        }
        body
    }

    /// The cache key of `request`: the SHA-256 hex of its canonical body, which holds neither the
    /// base URL nor the key.
    pub fn request_key(&self, request: &ChatRequest) -> String {
        self.wire_body_and_key(request).1
    }

    /// The body as sent (canonical JSON) and its cache key, its SHA-256 hex.
    fn wire_body_and_key(&self, request: &ChatRequest) -> (String, String) {
        let canonical = canonical_json(&self.request_body(request));
        let key = sha256_hex(canonical.as_bytes());
        (canonical, key)
    }

    /// Asks the model: from the cache when it has the reply, otherwise from the endpoint, with
    /// retries; stores a fresh reply in the cache.
    pub fn chat(&self, request: &ChatRequest) -> LlmResult<ChatReply> {
        let start = Instant::now();
        let result = self.chat_inner(request, start);
        match &result {
            Ok(reply) => {
                if reply.from_cache {
                    self.cache_hits.fetch_add(1, Ordering::Relaxed);
                }
                super::tally::answered(&self.config.model, reply.usage, reply.from_cache);
                self.prompt_tokens
                    .fetch_add(reply.usage.prompt_tokens, Ordering::Relaxed);
                self.completion_tokens
                    .fetch_add(reply.usage.completion_tokens, Ordering::Relaxed);
            }
            Err(_) => {
                self.failures.fetch_add(1, Ordering::Relaxed);
                super::tally::failed();
            }
        }
        result
    }

    /// The cached reply to `request`, if the cache has one; never calls the endpoint (and
    /// counts nothing: [`Self::chat`] counts the hit when the caller then asks).
    pub fn lookup(&self, request: &ChatRequest) -> LlmResult<Option<ChatReply>> {
        let Some(cache) = &self.cache else {
            return Ok(None);
        };
        let key = self.request_key(request);
        Ok(cache.get(&key)?.map(|entry| ChatReply {
            prompt_dropped: self.dropped(request, entry.usage),
            content: entry.content,
            usage: entry.usage,
            refused: entry.refused,
            from_cache: true,
            retries: 0,
            latency_s: 0.0,
            finish_reason: entry.finish_reason,
        }))
    }

    /// The reply of `answer` to `request`; warns once per client, on stderr, when the server
    /// reported far fewer prompt tokens than the prompt has.
    fn reply(
        &self,
        request: &ChatRequest,
        answer: Answer,
        from_cache: bool,
        retries: u32,
        start: Instant,
    ) -> ChatReply {
        let prompt_dropped = self.dropped(request, answer.usage);
        if prompt_dropped && !self.warned_prompt.swap(true, Ordering::Relaxed) {
            eprintln!(
                "spatialnav: WARNING: {}",
                self.dropped_prompt_warning(request, answer.usage, from_cache)
            );
        }
        ChatReply {
            content: answer.content,
            usage: answer.usage,
            refused: answer.refused,
            from_cache,
            retries,
            latency_s: start.elapsed().as_secs_f64(),
            finish_reason: answer.finish_reason,
            prompt_dropped,
        }
    }

    /// Whether `usage` reports far fewer prompt tokens than `request` has (a server that
    /// reports none, 0, is not judged).
    fn dropped(&self, request: &ChatRequest, usage: Usage) -> bool {
        let estimate = request.estimated_prompt_tokens() as f64;
        usage.prompt_tokens > 0 && (usage.prompt_tokens as f64) < PROMPT_SHORTFALL * estimate
    }

    /// The warning of a dropped prompt: what was reported against the estimate, the likely
    /// cause, and the observation presets that send no image.
    pub fn dropped_prompt_warning(
        &self,
        request: &ChatRequest,
        usage: Usage,
        cached: bool,
    ) -> String {
        let presets = spatialnav_env::observe::settings::PRESETS
            .iter()
            .map(|(name, _)| *name)
            .filter(|name| {
                spatialnav_env::observe::observer::ObservationConfig::preset(name)
                    .is_ok_and(|c| c.any() && c.image_shapes().is_empty())
            })
            .collect::<Vec<_>>()
            .join(", ");
        format!(
            "the endpoint at {} reported {} prompt tokens for a prompt of about {}{}: it dropped \
             part of the prompt (images or system messages; llama.cpp's chat templates keep only \
             string contents), and its replies answer what was left; try a text-only preset: {presets}",
            self.config.base_url,
            usage.prompt_tokens,
            request.estimated_prompt_tokens(),
            if cached { " (a cached reply)" } else { "" },
        )
    }

    /// Checks, before a run, that an OpenAI-compatible server answers at the base URL, takes
    /// the key and serves the model: `GET <base>/models`, and where the server has no such
    /// route (404, 405) or lists no model, one chat request of at most 1 token. Unreachable,
    /// not compatible, a refused or missing key and [`LlmError::ModelNotFound`] (naming up to
    /// ten of the models served) are errors that name the URL. The probe is not cached and
    /// not counted in [`Self::stats`]: it is the check's, not the run's.
    pub fn check_endpoint(&self) -> LlmResult<()> {
        let url = format!("{}/models", self.config.base_url.trim_end_matches('/'));
        let key = self.api_key();
        let mut req = self.agent.get(&url).header("Accept", "application/json");
        if let Some(k) = &key {
            req = req.header("Authorization", format!("Bearer {k}"));
        }
        let redact = |s: String| redact_key(s, key.as_deref());
        let mut response = req.call().map_err(|e| LlmError::Unreachable {
            url: url.clone(),
            message: redact(e.to_string()),
        })?;
        let status = response.status().as_u16();
        let text = response.body_mut().read_to_string().unwrap_or_default();
        match status {
            200..=299 => {
                let listed = serde_json::from_str::<Value>(&text).ok().and_then(|v| {
                    let ids = v.get("data")?.as_array()?.iter();
                    Some(
                        ids.filter_map(|m| m.get("id").and_then(Value::as_str))
                            .map(str::to_string)
                            .collect::<Vec<_>>(),
                    )
                });
                match listed {
                    None => Err(LlmError::NotCompatible {
                        url,
                        message: "the reply has no \"data\" list of models".into(),
                        hint: self.config.v1_hint(),
                    }),
                    // Some servers list nothing (or serve one model whatever the name): ask.
                    Some(ids) if ids.is_empty() => self.probe_model(),
                    Some(ids) if ids.contains(&self.config.model) => Ok(()),
                    Some(ids) => Err(LlmError::ModelNotFound {
                        url,
                        model: self.config.model.clone(),
                        detail: served_models(&ids),
                    }),
                }
            }
            401 | 403 => Err(self.refused_key(url, status, &text, key.is_some(), redact)),
            404 | 405 => self.probe_model(),
            _ => Err(LlmError::Status {
                url,
                status,
                message: redact(server_message(&text)),
            }),
        }
    }

    /// The check of a server without `/models`: one chat request of at most 1 token. A 404
    /// or a message that the model does not exist is [`LlmError::ModelNotFound`]; another
    /// 404 or 405 (no chat route either) is not compatible; 429 and 5xx pass, since the
    /// server is there and the run's retries deal with a busy one.
    fn probe_model(&self) -> LlmResult<()> {
        let url = self.config.endpoint();
        let key = self.api_key();
        let body = json!({
            "model": self.config.model,
            "messages": [{"role": "user", "content": "Say OK."}],
            "max_tokens": 1,
        });
        let mut req = self
            .agent
            .post(&url)
            .header("Content-Type", "application/json")
            .header("Accept", "application/json");
        if let Some(k) = &key {
            req = req.header("Authorization", format!("Bearer {k}"));
        }
        let redact = |s: String| redact_key(s, key.as_deref());
        let mut response = req
            .send(body.to_string())
            .map_err(|e| LlmError::Unreachable {
                url: url.clone(),
                message: redact(e.to_string()),
            })?;
        let status = response.status().as_u16();
        let text = response.body_mut().read_to_string().unwrap_or_default();
        if let Some(e) = self.model_missing(&url, status, &text, &redact) {
            return Err(e);
        }
        match status {
            200..=299 | 429 | 500.. => Ok(()),
            401 | 403 => Err(self.refused_key(url, status, &text, key.is_some(), redact)),
            404 | 405 => Err(LlmError::NotCompatible {
                url,
                message: format!("HTTP {status}: {}", redact(server_message(&text))),
                hint: self.config.v1_hint(),
            }),
            _ => Err(LlmError::Status {
                url,
                status,
                message: redact(server_message(&text)),
            }),
        }
    }

    /// [`LlmError::ModelNotFound`] when an error reply says the model does not exist: a 4xx
    /// whose message speaks of the model and says it "does not exist" (vLLM, OpenAI) or is
    /// "not found" (Ollama).
    fn model_missing(
        &self,
        url: &str,
        status: u16,
        text: &str,
        redact: &dyn Fn(String) -> String,
    ) -> Option<LlmError> {
        if !(400..500).contains(&status) || status == 429 || status == 401 || status == 403 {
            return None;
        }
        let message = redact(server_message(text));
        let lower = message.to_lowercase();
        // Not the model's name itself: a short one is in any message ("Not Found" has an "o").
        let names_model = lower.contains("model");
        let missing = lower.contains("does not exist")
            || lower.contains("not found")
            || lower.contains("no such model")
            || lower.contains("unknown model");
        (names_model && missing).then(|| LlmError::ModelNotFound {
            url: url.to_string(),
            model: self.config.model.clone(),
            detail: format!(" (it answered HTTP {status}: {message})"),
        })
    }

    /// The error of a 401 or 403: the server's message, and whether a key was sent.
    fn refused_key(
        &self,
        url: String,
        status: u16,
        text: &str,
        sent: bool,
        redact: impl Fn(String) -> String,
    ) -> LlmError {
        let mut message = redact(server_message(text));
        message.push_str(&if sent {
            format!(" (the key in {} was refused)", self.config.api_key_env)
        } else {
            format!(
                " (no API key was sent: set the environment variable {})",
                self.config.api_key_env
            )
        });
        LlmError::Status {
            url,
            status,
            message,
        }
    }

    /// The key, read now from its variable (`None` when it is unset or empty).
    fn api_key(&self) -> Option<String> {
        std::env::var(&self.config.api_key_env)
            .ok()
            .filter(|k| !k.is_empty())
    }

    /// Stops the client: requests waiting for a slot or a retry end with
    /// [`LlmError::Cancelled`], and none starts (a request already sent runs to its reply or
    /// its timeout). For Ctrl-C: a stopped run should not wait through backoffs.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }

    /// Whether [`Self::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }

    fn sleep_unless_cancelled(&self, total: Duration) {
        let end = Instant::now() + total;
        while !self.is_cancelled() {
            let now = Instant::now();
            if now >= end {
                return;
            }
            std::thread::sleep((end - now).min(Duration::from_millis(50)));
        }
    }

    /// Whether this client only replays its cache.
    pub fn is_replay(&self) -> bool {
        self.cache
            .as_ref()
            .is_some_and(|c| c.mode() == CacheMode::Replay)
    }

    fn chat_inner(&self, request: &ChatRequest, start: Instant) -> LlmResult<ChatReply> {
        let (canonical, key) = self.wire_body_and_key(request);
        if let Some(cache) = &self.cache {
            if let Some(entry) = cache.get(&key)? {
                let answer = Answer {
                    content: entry.content,
                    usage: entry.usage,
                    refused: entry.refused,
                    finish_reason: entry.finish_reason,
                };
                return Ok(self.reply(request, answer, true, 0, start));
            }
            if cache.mode() == CacheMode::Replay {
                return Err(LlmError::ReplayMiss { key });
            }
        }
        let url = self.config.endpoint();
        let mut retries = 0u32;
        loop {
            if self.is_cancelled() {
                return Err(LlmError::Cancelled);
            }
            let attempt = {
                let _slot = self.in_flight.acquire();
                if self.is_cancelled() {
                    return Err(LlmError::Cancelled);
                }
                self.requests.fetch_add(1, Ordering::Relaxed);
                super::tally::request_sent();
                self.attempt(&url, &canonical, request.response_format.is_some())
            };
            let fault = match attempt {
                Attempt::Done(a) => {
                    if let Some(cache) = &self.cache {
                        let (model, reason) = (&self.config.model, a.finish_reason.as_deref());
                        cache.put(&key, model, &a.content, a.usage, a.refused, reason)?;
                    }
                    return Ok(self.reply(request, a, false, retries, start));
                }
                Attempt::Fail(e) => return Err(e),
                Attempt::Retry(fault) => fault,
            };
            if retries >= self.config.max_retries {
                return Err(LlmError::RetriesExhausted {
                    url,
                    attempts: retries + 1,
                    last: fault.what,
                    unreachable: fault.connection,
                });
            }
            let took = self
                .retries_left
                .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| n.checked_sub(1));
            if took.is_err() {
                return Err(LlmError::RetryBudgetSpent {
                    url,
                    budget: self.config.retry_budget,
                    last: fault.what,
                });
            }
            retries += 1;
            self.retries.fetch_add(1, Ordering::Relaxed);
            super::tally::retried();
            self.sleep_unless_cancelled(self.backoff(retries, fault.retry_after));
        }
    }

    /// Full jitter: uniform in `[0, min(cap, base·2^(retry-1))]`, but never shorter than the
    /// server's `Retry-After`.
    fn backoff(&self, retry: u32, retry_after: Option<Duration>) -> Duration {
        let c = &self.config;
        let bound = c
            .backoff_base
            .saturating_mul(1u32 << (retry - 1).min(20))
            .min(c.backoff_cap);
        let jitter = bound.mul_f64(rand::rng().random_range(0.0..=1.0));
        jitter.max(retry_after.unwrap_or_default())
    }

    /// One HTTP exchange; `formatted` says whether the body has a `response_format`.
    fn attempt(&self, url: &str, body: &str, formatted: bool) -> Attempt {
        let key = std::env::var(&self.config.api_key_env)
            .ok()
            .filter(|k| !k.is_empty());
        let mut req = self
            .agent
            .post(url)
            .header("Content-Type", "application/json")
            .header("Accept", "application/json");
        if let Some(k) = &key {
            req = req.header("Authorization", format!("Bearer {k}"));
        }
        let redact = |s: String| match &key {
            Some(k) => s.replace(k.as_str(), "[redacted]"),
            None => s,
        };
        let mut response = match req.send(body) {
            Ok(r) => r,
            Err(e) => return transport_fault(url, e, redact),
        };
        let status = response.status().as_u16();
        let retry_after = response
            .headers()
            .get("retry-after")
            .and_then(|v| v.to_str().ok())
            .and_then(parse_retry_after);
        let text = match response.body_mut().read_to_string() {
            Ok(t) => t,
            Err(e) => {
                return Attempt::Retry(Fault {
                    what: redact(format!("HTTP {status}: reply body could not be read: {e}")),
                    retry_after: None,
                    connection: false,
                })
            }
        };
        if formatted && refuses_format(status, &text) {
            return Attempt::Fail(LlmError::FormatRefused {
                url: url.to_string(),
                status,
                message: redact(server_message(&text)),
            });
        }
        if status == 429 || status >= 500 {
            return Attempt::Retry(Fault {
                what: redact(format!("HTTP {status}: {}", server_message(&text))),
                retry_after: if status == 429 || status == 503 {
                    retry_after
                } else {
                    None
                },
                connection: false,
            });
        }
        if let Some(e) = self.model_missing(url, status, &text, &redact) {
            return Attempt::Fail(e);
        }
        if status == 404 || status == 405 {
            return Attempt::Fail(LlmError::NotCompatible {
                url: url.to_string(),
                message: format!("HTTP {status}: {}", redact(server_message(&text))),
                hint: self.config.v1_hint(),
            });
        }
        if !(200..300).contains(&status) {
            let mut message = redact(server_message(&text));
            if key.is_none() && (status == 401 || status == 403) {
                message.push_str(&format!(
                    " (no API key was sent: the environment variable {} is not set)",
                    self.config.api_key_env
                ));
            }
            return Attempt::Fail(LlmError::Status {
                url: url.to_string(),
                status,
                message,
            });
        }
        match parse_reply(&text) {
            Ok(answer) => Attempt::Done(answer),
            Err(what) => Attempt::Retry(Fault {
                what: redact(format!("HTTP {status}: malformed reply: {what}")),
                retry_after: None,
                connection: false,
            }),
        }
    }
}

fn transport_fault(url: &str, e: ureq::Error, redact: impl Fn(String) -> String) -> Attempt {
    use ureq::Error as E;
    let what = redact(e.to_string());
    match e {
        E::Timeout(_) => Attempt::Retry(Fault {
            what: format!("timed out ({what})"),
            retry_after: None,
            connection: false,
        }),
        E::Io(_) | E::ConnectionFailed | E::HostNotFound | E::Protocol(_) => {
            Attempt::Retry(Fault {
                what: format!("connection failed ({what})"),
                retry_after: None,
                connection: true,
            })
        }
        _ => Attempt::Fail(LlmError::Transport {
            url: url.to_string(),
            message: what,
        }),
    }
}

/// Whether an error reply says the server cannot produce the requested `response_format`:
/// a 400, 422 or 5xx whose body names it (llama.cpp, vLLM and Ollama all do), so that a
/// transient 500 is still retried.
fn refuses_format(status: u16, text: &str) -> bool {
    if !(status == 400 || status == 422 || status >= 500) || status == 503 {
        return false;
    }
    let t = text.to_ascii_lowercase();
    ["response_format", "json_schema", "response format"]
        .iter()
        .any(|w| t.contains(w))
}

/// `Retry-After` in seconds (an integer or a decimal; the HTTP-date form is not used by the
/// chat-completions servers we know and is ignored).
fn parse_retry_after(value: &str) -> Option<Duration> {
    let secs: f64 = value.trim().parse().ok()?;
    (secs.is_finite() && secs >= 0.0).then(|| Duration::from_secs_f64(secs.min(3600.0)))
}

/// The server's error message: `error.message` of an OpenAI error body, else the body itself
/// (shortened).
fn server_message(text: &str) -> String {
    let from_json = serde_json::from_str::<Value>(text).ok().and_then(|v| {
        let e = v.get("error")?;
        Some(match e.get("message").and_then(Value::as_str) {
            Some(m) => m.to_string(),
            None => e.as_str().map_or_else(|| e.to_string(), str::to_string),
        })
    });
    from_json.unwrap_or_else(|| {
        let t = text.trim();
        if t.is_empty() {
            "(empty body)".to_string()
        } else {
            t.chars().take(500).collect()
        }
    })
}

/// `choices[0].message.content` (or, for a refusal, `choices[0].message.refusal`),
/// `choices[0].finish_reason` and `usage`.
fn parse_reply(text: &str) -> Result<Answer, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("not JSON ({e})"))?;
    let choice = v.get("choices").and_then(|c| c.get(0));
    let message = choice
        .and_then(|c| c.get("message"))
        .ok_or_else(|| match v.get("error") {
            Some(_) => format!("an error instead of choices: {}", server_message(text)),
            None => "expected choices[0].message".to_string(),
        })?;
    let refusal = message.get("refusal").and_then(Value::as_str);
    let content = message.get("content").and_then(Value::as_str);
    let refused = content.is_none() && refusal.is_some();
    let content = content
        .or(refusal)
        .ok_or("expected a string at choices[0].message.content")?
        .to_string();
    let count = |field: &str| {
        v.get("usage")
            .and_then(|u| u.get(field))
            .and_then(Value::as_u64)
            .unwrap_or(0)
    };
    let usage = Usage {
        prompt_tokens: count("prompt_tokens"),
        completion_tokens: count("completion_tokens"),
    };
    let finish_reason = choice
        .and_then(|c| c.get("finish_reason"))
        .and_then(Value::as_str)
        .map(str::to_string);
    Ok(Answer {
        content,
        usage,
        refused,
        finish_reason,
    })
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A counting semaphore: at most `limit` holders of a [`Slot`] at once.
struct InFlight {
    limit: usize,
    used: Mutex<usize>,
    freed: Condvar,
}

/// A place in flight, given back when dropped.
struct Slot<'a>(&'a InFlight);

impl InFlight {
    fn new(limit: usize) -> Self {
        Self {
            limit,
            used: Mutex::new(0),
            freed: Condvar::new(),
        }
    }

    fn acquire(&self) -> Slot<'_> {
        let mut used = self.used.lock().unwrap_or_else(|p| p.into_inner());
        while *used >= self.limit {
            used = self.freed.wait(used).unwrap_or_else(|p| p.into_inner());
        }
        *used += 1;
        Slot(self)
    }
}

impl Drop for Slot<'_> {
    fn drop(&mut self) {
        let mut used = self.0.used.lock().unwrap_or_else(|p| p.into_inner());
        *used -= 1;
        self.0.freed.notify_one();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn retry_after_parses_seconds_only() {
        assert_eq!(parse_retry_after("1"), Some(Duration::from_secs(1)));
        assert_eq!(parse_retry_after(" 0.5 "), Some(Duration::from_millis(500)));
        assert_eq!(parse_retry_after("Wed, 21 Oct 2026 07:28:00 GMT"), None);
        assert_eq!(parse_retry_after("-1"), None);
    }

    #[test]
    fn backoff_grows_is_capped_and_respects_retry_after() {
        let c = LlmClient::new(LlmConfig {
            model: "m".into(),
            backoff_base: Duration::from_millis(10),
            backoff_cap: Duration::from_millis(40),
            ..LlmConfig::default()
        })
        .unwrap();
        for retry in 1..10 {
            assert!(c.backoff(retry, None) <= Duration::from_millis(40));
        }
        let ra = Duration::from_millis(700);
        assert!(c.backoff(3, Some(ra)) >= ra);
    }

    #[test]
    fn replies_parse_content_usage_and_refusals() {
        let ok = r#"{"choices":[{"message":{"content":"hi"},"finish_reason":"length"}],"usage":{"prompt_tokens":5,"completion_tokens":2}}"#;
        let a = parse_reply(ok).unwrap();
        assert_eq!(
            (
                a.content.as_str(),
                a.usage.prompt_tokens,
                a.usage.completion_tokens,
                a.refused
            ),
            ("hi", 5, 2, false)
        );
        assert_eq!(a.finish_reason.as_deref(), Some("length"));
        let refusal = r#"{"choices":[{"message":{"content":null,"refusal":"no"}}]}"#;
        let a = parse_reply(refusal).unwrap();
        assert_eq!(
            (a.content.as_str(), a.refused, a.finish_reason),
            ("no", true, None)
        );
        assert!(parse_reply(r#"{"choices":[{"mess"#).is_err());
        assert!(parse_reply(r#"{"error":{"message":"boom"}}"#)
            .unwrap_err()
            .contains("boom"));
    }

    #[test]
    fn the_key_covers_model_messages_images_and_parameters_but_not_url_or_key_name() {
        use crate::llm::{ContentPart, ImageDetail, Message, Role};
        let base = LlmConfig {
            model: "m".into(),
            ..LlmConfig::default()
        };
        let image = |png: Vec<u8>| {
            ChatRequest::new(vec![Message {
                role: Role::User,
                content: vec![
                    ContentPart::Text("x".into()),
                    ContentPart::Image {
                        png,
                        detail: ImageDetail::Low,
                    },
                ],
            }])
        };
        let key =
            |c: &LlmConfig, r: &ChatRequest| LlmClient::new(c.clone()).unwrap().request_key(r);
        let r = image(vec![1, 2, 3]);
        let k = key(&base, &r);
        assert_eq!(k.len(), 64);
        let same = LlmConfig {
            base_url: "http://127.0.0.1:9/v1".into(),
            api_key_env: "OTHER_KEY".into(),
            timeout: Duration::from_secs(5),
            ..base.clone()
        };
        assert_eq!(key(&same, &r), k);
        assert_ne!(key(&base, &image(vec![1, 2, 4])), k, "image bytes");
        let changed = [
            LlmConfig {
                model: "n".into(),
                ..base.clone()
            },
            LlmConfig {
                temperature: 0.5,
                ..base.clone()
            },
            LlmConfig {
                seed: Some(1),
                ..base.clone()
            },
            LlmConfig {
                max_completion_tokens: Some(9),
                ..base.clone()
            },
            LlmConfig {
                reasoning_effort: Some("low".into()),
                ..base.clone()
            },
        ];
        for c in &changed {
            assert_ne!(key(c, &r), k, "{c:?}");
        }
        let formatted = r
            .clone()
            .with_response_format(json!({"type": "json_object"}));
        assert_ne!(key(&base, &formatted), k, "response_format");
    }

    #[test]
    fn a_requests_own_cap_is_sent_unless_the_settings_set_one() {
        let base = LlmConfig {
            model: "m".into(),
            ..LlmConfig::default()
        };
        let r = ChatRequest::new(vec![crate::llm::Message::user("x")])
            .with_default_max_tokens(Some(256));
        let body = |c: &LlmConfig| LlmClient::new(c.clone()).unwrap().request_body(&r);
        let b = body(&base);
        assert_eq!(
            (b["max_completion_tokens"].clone(), b["max_tokens"].clone()),
            (json!(256), json!(256))
        );
        let b = body(&LlmConfig {
            max_completion_tokens: Some(9),
            max_tokens: Some(9),
            ..base.clone()
        });
        assert_eq!(
            (b["max_completion_tokens"].clone(), b["max_tokens"].clone()),
            (json!(9), json!(9))
        );
        let none = LlmClient::new(base)
            .unwrap()
            .request_body(&ChatRequest::new(vec![]));
        assert!(none.get("max_tokens").is_none() && none.get("max_completion_tokens").is_none());
    }

    #[test]
    fn the_v1_hint_is_given_only_when_the_url_lacks_it() {
        let hint = |url: &str| {
            LlmConfig {
                base_url: url.into(),
                ..LlmConfig::default()
            }
            .v1_hint()
        };
        assert_eq!(hint("http://127.0.0.1:8000/v1"), "");
        assert_eq!(hint("http://127.0.0.1:8000/v1/"), "");
        assert!(hint("http://127.0.0.1:8000").contains("/v1"));
    }

    #[test]
    fn model_not_found_names_the_model_and_what_is_served() {
        let ids: Vec<String> = (0..12).map(|k| format!("m{k}")).collect();
        let e = LlmError::ModelNotFound {
            url: "http://h/v1/models".into(),
            model: "fake".into(),
            detail: served_models(&ids),
        };
        let text = e.to_string();
        assert!(
            text.starts_with("model not found: http://h/v1/models has no model \"fake\""),
            "{text}"
        );
        assert!(
            text.ends_with("it serves m0, m1, m2, m3, m4, m5, m6, m7, m8, m9 (and 2 more)"),
            "{text}"
        );
    }

    #[test]
    fn from_env_takes_the_base_url_and_model_variables() {
        std::env::set_var("OPENAI_BASE_URL", "http://127.0.0.1:8000/v1/");
        std::env::set_var("SPATIALNAV_LLM_MODEL", "gemma3-270m");
        let c = LlmConfig::from_env();
        assert_eq!(c.endpoint(), "http://127.0.0.1:8000/v1/chat/completions");
        assert_eq!(
            (c.model.as_str(), c.api_key_env.as_str()),
            ("gemma3-270m", "OPENAI_API_KEY")
        );
        assert_eq!(c.temperature, 0.0);
    }

    #[test]
    fn bad_settings_name_the_field() {
        let e = LlmClient::new(LlmConfig {
            model: "m".into(),
            max_in_flight: 0,
            ..LlmConfig::default()
        })
        .unwrap_err();
        assert!(e.to_string().contains("max_in_flight"), "{e}");
        let e = LlmClient::new(LlmConfig {
            base_url: "localhost:8000".into(),
            model: "m".into(),
            ..LlmConfig::default()
        })
        .unwrap_err();
        assert!(e.to_string().contains("base_url"), "{e}");
    }
}
