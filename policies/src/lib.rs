//! Policies for spatialnav: the `Policy` trait and its registry, the baselines, and the
//! rollout runner that evaluates a policy over many episodes.

#![warn(missing_docs)]

pub mod baselines;
pub mod error;
pub mod policy;
pub mod runner;

pub use baselines::{ForwardPolicy, OraclePolicy, RandomPolicy, StopPolicy};
pub use error::{PolicyError, Result};
pub use policy::{Policy, PolicyFactory, PolicyRegistry};
pub use runner::{
    rollout, rollout_to_dir, EpisodeRecord, RolloutConfig, RolloutResult, RolloutWriter, StopSignal,
};
