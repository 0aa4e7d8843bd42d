//! Observations derived from the spatial scene graph, and ([`ssg_quality`]) how good the
//! graphs they are derived from are: built from each scene's point cloud as the observer
//! builds them, and compared with the ground truth.

pub mod compass;
pub mod explored;
pub mod object_names;
pub mod observation;
pub mod observer;
pub mod panorama;
pub mod remote_objects;
pub mod settings;
pub mod sighted;
pub mod skybox;
pub mod spatial_map;
pub mod ssg_quality;
pub mod timing;
