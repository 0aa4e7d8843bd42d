//! The continuous simulator (VLN-CE style): an agent capsule moved by rapier's character
//! controller through a scene's triangle mesh.
//!
//! Design:
//! - [`motion`]: the capsule and its controller. The collision world is built once per scene;
//!   a step borrows a query pipeline from it and rebuilds nothing.
//! - [`navgrid`]: where the agent can stand, per column of a grid over the floor plane, all
//!   storeys in one graph linked through the stairs by height continuity; built once per scene.
//!   It also knows where the floor is open and level, which lets a forward move there skip
//!   the controller (the fast path of [`ContinuousScene::forward`]).
//! - [`geodesic`]: a goal's distance field over that grid, computed once per episode; each
//!   step's distance to the goal is a lookup.
//! - [`waypoints`]: up to 5 navigable places around the agent (VLN-CE's 120 × 12 waypoint
//!   space, scored by openness, non-maximum suppression), each as the turns and forward steps
//!   that choosing it executes.
//! - [`sim`]: [`ContinuousSim`], tying them together: reset, low-level and waypoint steps,
//!   distance to goal and an oracle (geodesic follower).
//! - [`depth`]: the optional depth sensor ([`DepthCamera`], VLN-CE's R2R-CE and RxR-CE
//!   presets in [`DepthConfig`]): z depth rendered by the CPU rasteriser at the agent's exact
//!   pose, [`CAMERA_HEIGHT`] above its feet; each scene's rasteriser is built on its first
//!   depth image and kept.
//! - [`frame`]: the one place where `[f64; 3]` world points become rapier's glam vectors and
//!   headings become directions (z up, heading 0 = +y, clockwise positive).
//!
//! - [`timing`]: what `spatialnav bench continuous` measures, with its reference.
//! - [`vector`]: many simulators stepped together in parallel (Gymnasium's `make_vec`), their
//!   results in flat arrays.
//! - [`world`]: a continuous split: its episodes (`task::vlnce`), their dense ground truth and
//!   every scene built once; the built-in split carries the procedural houses' R2R episodes
//!   into continuous space.
//!
//! The simulator knows nothing of task formats or metrics: [`world`] joins it to them.

pub mod depth;
pub mod frame;
pub mod geodesic;
pub mod motion;
pub mod navgrid;
pub mod sim;
pub mod timing;
pub mod vector;
pub mod waypoints;
pub mod world;

pub use depth::{DepthCamera, DepthConfig};
pub use geodesic::DistanceField;
pub use motion::{AgentConfig, CollisionWorld, MeshReport, MoveOutcome, Mover, RayHit};
pub use navgrid::{NavGrid, NavGridConfig};
pub use sim::{AgentState, ContinuousScene, ContinuousSim, LowLevelAction, StepOutcome};
pub use vector::{ActionSpace, ContinuousVecEnv, SubEnv};
pub use waypoints::{Waypoint, WaypointConfig};
pub use world::{mean_scores, ContinuousWorld};

/// The camera above the agent's feet where the continuous envs' observations (compass image,
/// panorama, depth) are rendered (m): the procedural houses' camera height.
pub const CAMERA_HEIGHT: f64 = 1.5;
