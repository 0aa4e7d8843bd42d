//! The discrete navigation-graph simulator (Matterport3D simulator semantics) and what it
//! runs on.
//!
//! [`world`] loads a task split with the graphs of its scans, validated and with shortest
//! paths computed once; [`sim`] moves one agent over a graph, viewpoint to viewpoint;
//! [`vector`] steps many simulators together and writes their observations into flat arrays,
//! as a Python binding hands them to numpy.

pub mod sim;
pub mod vector;
pub mod world;
