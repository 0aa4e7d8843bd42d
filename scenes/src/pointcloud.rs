//! Labelled point clouds: what a pre-exploration reconstruction gives the scene-graph builder.

use crate::category::Category;

/// A point cloud in the world frame (z up, metres), with a colour, a semantic label and an
/// instance per point (instance 0 = none).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Point positions.
    pub positions: Vec<[f32; 3]>,
    /// Point colours (sRGB).
    pub colours: Vec<[u8; 3]>,
    /// Point semantic labels (mpcat40).
    pub labels: Vec<Category>,
    /// Point instances (0 = none).
    pub instances: Vec<u32>,
}

impl PointCloud {
    /// An empty cloud.
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty cloud with room for `n` points.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            positions: Vec::with_capacity(n),
            colours: Vec::with_capacity(n),
            labels: Vec::with_capacity(n),
            instances: Vec::with_capacity(n),
        }
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the cloud has no point.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Adds a point.
    pub fn push(&mut self, position: [f32; 3], colour: [u8; 3], label: Category, instance: u32) {
        self.positions.push(position);
        self.colours.push(colour);
        self.labels.push(label);
        self.instances.push(instance);
    }

    /// Appends another cloud.
    pub fn append(&mut self, other: &PointCloud) {
        self.positions.extend_from_slice(&other.positions);
        self.colours.extend_from_slice(&other.colours);
        self.labels.extend_from_slice(&other.labels);
        self.instances.extend_from_slice(&other.instances);
    }

    /// Checks that every attribute list has one entry per point and every position is finite.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len();
        for (name, len) in [
            ("colours", self.colours.len()),
            ("labels", self.labels.len()),
            ("instances", self.instances.len()),
        ] {
            if len != n {
                return Err(format!("{n} points but {len} {name}"));
            }
        }
        if let Some(i) = self
            .positions
            .iter()
            .position(|p| p.iter().any(|x| !x.is_finite()))
        {
            return Err(format!("point {i} is not finite"));
        }
        Ok(())
    }
}
