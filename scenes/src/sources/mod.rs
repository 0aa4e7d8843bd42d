//! Readers of other tools' scene annotations, each turned into our [`GroundTruth`]
//! (and, where a format describes geometry, a [`Scene`]).
//!
//! [`GroundTruth`]: crate::scene::GroundTruth
//! [`Scene`]: crate::scene::Scene

pub mod habitat_regions;
pub mod habitat_stage;
pub mod mp3d_annotations;
pub mod mp3d_house;
pub mod procthor;
pub mod reverie_bbox;
