//! What every client of this process sent, and what the calls made on this thread cost.
//!
//! Design: a run's accounting cannot rest on what its policies choose to report. A Python
//! plugin calls `spatialnav.LlmClient` itself and reports nothing, and an episode abandoned by
//! Ctrl-C never reaches its record, yet both spent requests. So every [`super::LlmClient`]
//! adds each request, retry, cache hit and reply to two tallies as it happens: one for the
//! whole process (the runner's "sent" totals are its change over a run) and one for the
//! calling thread (the runner reads its change around one decision, which runs on one worker
//! thread, to account a policy that reported nothing).

use std::cell::Cell;
use std::sync::Mutex;

use serde::Serialize;

use super::usage::{PriceTable, Usage};

/// Counts of LLM traffic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Tally {
    /// HTTP requests sent (every attempt counts).
    pub requests: u64,
    /// Retries after timeouts, 429 and 5xx.
    pub retries: u64,
    /// Calls answered from a response cache.
    pub cache_hits: u64,
    /// Calls that ended in an error.
    pub failures: u64,
    /// Prompt tokens of every reply (a cached reply keeps its original count).
    pub prompt_tokens: u64,
    /// Completion tokens of every reply.
    pub completion_tokens: u64,
    /// The cost of every reply by the default price table (0 for a model it does not know).
    pub cost_usd: f64,
    /// Prompt tokens of the replies fetched from the endpoint (not from a cache).
    pub sent_prompt_tokens: u64,
    /// Completion tokens of the replies fetched from the endpoint.
    pub sent_completion_tokens: u64,
    /// The cost of the replies fetched from the endpoint.
    pub sent_cost_usd: f64,
}

impl Tally {
    /// What was added since `earlier`, a snapshot of the same tally.
    pub fn since(&self, earlier: &Tally) -> Tally {
        Tally {
            requests: self.requests - earlier.requests,
            retries: self.retries - earlier.retries,
            cache_hits: self.cache_hits - earlier.cache_hits,
            failures: self.failures - earlier.failures,
            prompt_tokens: self.prompt_tokens - earlier.prompt_tokens,
            completion_tokens: self.completion_tokens - earlier.completion_tokens,
            cost_usd: self.cost_usd - earlier.cost_usd,
            sent_prompt_tokens: self.sent_prompt_tokens - earlier.sent_prompt_tokens,
            sent_completion_tokens: self.sent_completion_tokens - earlier.sent_completion_tokens,
            sent_cost_usd: self.sent_cost_usd - earlier.sent_cost_usd,
        }
    }

    /// Whether nothing was counted.
    pub fn is_empty(&self) -> bool {
        self.requests == 0 && self.cache_hits == 0 && self.failures == 0
    }
}

static PROCESS: Mutex<Tally> = Mutex::new(Tally {
    requests: 0,
    retries: 0,
    cache_hits: 0,
    failures: 0,
    prompt_tokens: 0,
    completion_tokens: 0,
    cost_usd: 0.0,
    sent_prompt_tokens: 0,
    sent_completion_tokens: 0,
    sent_cost_usd: 0.0,
});

thread_local! {
    static THREAD: Cell<Tally> = Cell::new(Tally::default());
}

/// Everything every client of this process has counted so far.
pub fn process() -> Tally {
    *PROCESS.lock().expect("tally poisoned")
}

/// Everything counted for calls made on this thread so far.
pub fn thread() -> Tally {
    THREAD.with(Cell::get)
}

fn add(change: impl Fn(&mut Tally)) {
    change(&mut PROCESS.lock().expect("tally poisoned"));
    THREAD.with(|t| {
        let mut v = t.get();
        change(&mut v);
        t.set(v);
    });
}

/// One request went on the wire.
pub(super) fn request_sent() {
    add(|t| t.requests += 1);
}

/// A call will try again.
pub(super) fn retried() {
    add(|t| t.retries += 1);
}

/// A call failed after its retries.
pub(super) fn failed() {
    add(|t| t.failures += 1);
}

/// A call was answered, from the cache or fresh from the endpoint, by `model`.
pub(super) fn answered(model: &str, usage: Usage, from_cache: bool) {
    let cost = PriceTable::default().cost_usd(model, usage).unwrap_or(0.0);
    add(|t| {
        t.prompt_tokens += usage.prompt_tokens;
        t.completion_tokens += usage.completion_tokens;
        t.cost_usd += cost;
        if from_cache {
            t.cache_hits += 1;
        } else {
            t.sent_prompt_tokens += usage.prompt_tokens;
            t.sent_completion_tokens += usage.completion_tokens;
            t.sent_cost_usd += cost;
        }
    });
}
