//! Policies for spatialnav: the `Policy` trait and its registry, the baselines, the LLM client
//! with its response cache, and the rollout runner that evaluates a policy over many episodes.

#![warn(missing_docs)]

pub mod baselines;
pub mod error;
pub mod llm;
pub mod policy;
pub mod runner;

pub use baselines::{ForwardPolicy, OraclePolicy, RandomPolicy, StopPolicy};
pub use error::{PolicyError, Result};
pub use llm::{
    CacheMode, ChatReply, ChatRequest, LlmClient, LlmConfig, LlmError, Message, PriceTable,
    ResponseCache, Usage,
};
pub use policy::{Policy, PolicyFactory, PolicyRegistry};
pub use runner::{
    rollout, rollout_to_dir, EpisodeRecord, RolloutConfig, RolloutResult, RolloutWriter, StopSignal,
};
