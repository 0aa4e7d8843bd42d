//! The continuous simulator (VLN-CE style): an agent capsule moved by rapier's character
//! controller through a scene's triangle mesh.
//!
//! Design:
//! - [`motion`]: the capsule and its controller. The collision world is built once per scene;
//!   a step borrows a query pipeline from it and rebuilds nothing.
//! - [`navgrid`]: where the agent can stand, per column of a grid over the floor plane, all
//!   storeys in one graph linked through the stairs by height continuity; built once per scene.
//! - [`geodesic`]: a goal's distance field over that grid, computed once per episode; each
//!   step's distance to the goal is a lookup.
//! - [`frame`]: the one place where `[f64; 3]` world points become rapier's glam vectors and
//!   headings become directions (z up, heading 0 = +y, clockwise positive).
//!
//! Nothing here knows about episodes, task formats or metrics: those build on
//! this module's small API.

pub mod frame;
pub mod geodesic;
pub mod motion;
pub mod navgrid;

pub use geodesic::DistanceField;
pub use motion::{AgentConfig, CollisionWorld, MeshReport, MoveOutcome, Mover, RayHit};
pub use navgrid::{NavGrid, NavGridConfig};
