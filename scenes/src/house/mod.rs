//! Procedural multi-floor houses.

pub mod topdown;
