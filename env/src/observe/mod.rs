//! Observations derived from the spatial scene graph.

pub mod compass;
pub mod object_names;
pub mod observer;
pub mod panorama;
pub mod remote_objects;
pub mod spatial_map;
pub mod timing;
