//! Scenes for spatialnav: geometry, navigation graphs, readers of scene formats and
//! annotations, procedural houses, the spatial scene graph (model, construction,
//! evaluation), and the 2-D drawing kit every picture uses ([`draw`]).
//!
//! This crate knows nothing of simulators or policies.

#![warn(missing_docs)]

pub mod category;
pub mod data_dir;
pub mod draw;
pub mod error;
pub mod exploration;
mod free_grid;
pub mod geometry;
pub mod gltf;
pub mod house;
pub mod mesh;
pub mod navgraph;
pub mod ply;
pub mod pointcloud;
pub mod scene;
pub mod sources;
pub mod ssg;
pub mod worker_pool;

pub use category::{Category, RoomType};
pub use data_dir::{data_dir_for_test, default_data_dir, DATA_DIR_VAR, REQUIRE_DATA_VAR};
pub use error::{Result, SceneError};
pub use geometry::Obb;
pub use mesh::{Surface, TriMesh};
pub use navgraph::{direction, distance, Edge, NavGraph, NavGraphSet, Viewpoint};
pub use pointcloud::PointCloud;
pub use scene::{Door, DoorKind, Floor, GroundTruth, Room, Scene, SceneObject};
pub use worker_pool::WorkerPool;
