//! Environments for spatialnav: episodes and task formats, the discrete navigation-graph
//! simulator, the continuous simulator, the vectorised env and the official metrics.
//!
//! - [`task`]: episodes and their formats (R2R, REVERIE, R2R-CE and RxR-CE), predictions and
//!   the official metrics (discrete, and continuous as VLN-CE computes them);
//! - [`discrete`]: the graph simulator ([`discrete::sim`]), the split it runs on
//!   ([`discrete::world`]) and the vector env ([`discrete::vector`]);
//! - [`continuous`]: the agent's capsule on rapier against the scene mesh, geodesic distance
//!   fields over a navigable grid, waypoint candidates and the continuous simulator;
//! - [`episode_map`]: top-down plans of a scan for a person reading an episode, and an
//!   episode's paths on them;
//! - [`observe`]: the observations a policy sees (spatial map, compass image, remote objects,
//!   text) and the quality report of the scene graphs they are derived from;
//! - [`render`]: the egocentric rasteriser;
//! - [`synthetic`]: generated episodes and instructions, and datasets of procedural houses.
//!
//! The types users need most are re-exported here ([`DiscreteWorld`], [`DiscreteSim`],
//! [`Action`], [`Task`], [`Episode`], ...).
//!
//! This crate knows nothing of policies or Python.

#![warn(missing_docs)]

pub mod continuous;
pub mod discrete;
pub mod episode_map;
pub mod error;
pub mod observe;
pub mod render;
pub mod synthetic;
pub mod task;

pub use discrete::sim::{Action, AgentState, Candidate, DiscreteConfig, DiscreteSim, StepResult};
pub use discrete::vector::{DiscreteVecEnv, EpisodeSchedule, VecObs};
pub use discrete::world::DiscreteWorld;
pub use error::{EnvError, Result};
pub use task::episode::{Episode, EpisodeSet, ObjectGoal, Task, VisibleObject, VisibleObjects};
pub use task::metrics::{
    evaluate, score_episode, summarize, EpisodeScore, EvalOptions, EvalReport, Metrics, R2rMetrics,
    ReverieMetrics,
};
pub use task::predictions::{Prediction, PredictionSet};
