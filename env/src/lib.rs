//! Environments for spatialnav: episodes and task formats, the discrete navigation-graph
//! simulator, the vectorised env and the official metrics.
//!
//! This crate knows nothing of policies or Python.

#![warn(missing_docs)]

pub mod continuous;
pub mod discrete;
pub mod episode;
pub mod error;
pub mod house_dataset;
pub mod metrics;
pub mod observe;
pub mod predictions;
pub(crate) mod record;
pub mod render;
pub mod ssg_quality;
pub mod synthetic;
pub mod vector;
pub mod world;

pub use discrete::{Action, AgentState, Candidate, DiscreteConfig, DiscreteSim, StepResult};
pub use episode::{Episode, EpisodeSet, ObjectGoal, Task, VisibleObject, VisibleObjects};
pub use error::{EnvError, Result};
pub use metrics::{
    evaluate, score_episode, summarize, EpisodeScore, EvalOptions, EvalReport, Metrics, R2rMetrics,
    ReverieMetrics,
};
pub use predictions::{Prediction, PredictionSet};
pub use vector::{DiscreteVecEnv, EpisodeSchedule, VecObs};
pub use world::DiscreteWorld;
