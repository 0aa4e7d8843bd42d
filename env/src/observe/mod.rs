//! Observations derived from the spatial scene graph.

pub mod compass;
pub mod explored;
pub mod object_names;
pub mod observation;
pub mod observer;
pub mod panorama;
pub mod remote_objects;
pub mod settings;
pub mod sighted;
pub mod spatial_map;
pub mod timing;
