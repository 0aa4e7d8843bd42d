//! The spatial scene graph (SSG): the paper's floor → room → object knowledge base, built once
//! after pre-exploration and reused by every episode.
//!
//! - [`scene_graph`]: the model ([`Ssg`]), its JSON form and its queries.
//! - [`build`]: the construction pipeline ([`SsgBuilder`]) over its stages, each a trait:
//!   [`voxels`] (fusion), [`floors`], [`objects`], [`rooms`], [`open_plan`] (functional split
//!   of open spaces), [`room_types`]; [`spatiallm`] reads SpatialLM layouts and can stand in
//!   for the object stage.
//! - [`mp3d_scan`]: the graph of a real Matterport3D scan from its navigation graph and
//!   object sightings alone ([`triangulate`], [`viewpoint_rooms`]), where there is no mesh.
//! - [`eval`]: the quality of a graph against ground truth; [`render`]: its pictures.

pub mod build;
pub mod eval;
pub mod floors;
pub mod mp3d_scan;
pub mod objects;
pub mod open_plan;
pub mod render;
pub mod room_types;
pub mod rooms;
pub mod scene_graph;
pub mod spatiallm;
pub mod triangulate;
pub mod viewpoint_rooms;
pub mod voxels;

pub use build::{BuildTiming, SsgBuilder};
pub use scene_graph::{Connection, ConnectionKind, Location, Ssg, SsgObject, SsgRoom, SSG_SCHEMA};
pub use spatiallm::{SpatialLmDetector, SpatialLmLayout};
