//! Scenes for spatialnav: geometry, navigation graphs, dataset loaders for scene formats and,
//! later, procedural houses and the spatial scene graph.
//!
//! This crate knows nothing of simulators or policies.

#![warn(missing_docs)]

pub mod data_dir;
pub mod error;
pub mod navgraph;

pub use data_dir::{default_data_dir, DATA_DIR_VAR};
pub use error::{Result, SceneError};
pub use navgraph::{direction, distance, Edge, NavGraph, NavGraphSet, Viewpoint};
