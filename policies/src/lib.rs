//! Policies for spatialnav: the `Policy` trait and its registry, the baselines, the LLM client
//! with its response cache, the LLM policies driven by prompt templates, the offline
//! language-grounding policy, the MLLM room classifier of the scene-graph pipeline, and the
//! rollout runner that evaluates a policy over many episodes at once.

#![warn(missing_docs)]

pub mod baselines;
pub mod continuous;
pub mod error;
pub mod grounding;
pub mod llm;
pub mod llm_policy;
pub mod policy;
pub mod room_classifier;
pub mod runner;

pub use baselines::{ForwardPolicy, OraclePolicy, RandomPolicy, StopPolicy};
pub use continuous::ContinuousEpisodes;
pub use error::{PolicyError, Result};
pub use grounding::{GroundingModel, GroundingPolicy};
pub use llm::{
    CacheMode, ChatReply, ChatRequest, LlmClient, LlmConfig, LlmError, Message, PriceTable,
    ResponseCache, Usage,
};
pub use llm_policy::{Fallback, LlmPolicy, PromptTemplate};
pub use policy::{
    resolve_settings, Agent, Decision, Needs, Policy, PolicyFactory, PolicyRegistry, PolicySetup,
    SettingKind, SettingSpec, Settings, Telemetry,
};
pub use room_classifier::{
    LlmRoomClassifier, RoomClassifierConfig, RoomClassifierStats, RoomPrompt,
};
pub use runner::{
    planned_episodes, rollout, rollout_resuming, rollout_to_dir, sample_episodes, EpisodeRecord,
    RolloutConfig, RolloutResult, RolloutWorld, RolloutWriter, Score, StepRecord, StopSignal,
    Trajectory,
};
