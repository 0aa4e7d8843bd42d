//! Objects from a point cloud: voxels of one semantic label, clustered by adjacency, each
//! cluster fitted with an upright oriented box; behind the [`ObjectDetector`] trait (SpatialLM's
//! boxes, read by [`super::spatiallm`], are the other source).

use std::collections::{HashMap, HashSet};

use crate::category::Category;
use crate::error::Result;
use crate::geometry::Obb;

use super::scene_graph::SsgObject;
use super::voxels::VoxelCloud;

/// The object stage of the scene-graph construction.
pub trait ObjectDetector: Send + Sync {
    /// The objects of a cloud, ids from 1, `room` left `None` (the builder assigns rooms).
    fn detect(&self, cloud: &VoxelCloud) -> Result<Vec<SsgObject>>;
}

/// Connected components of same-label voxels (26-neighbourhood over `cell`-sized cells), one
/// box each.
///
/// Structural labels (walls, floors, ceilings, doors, windows, stairs, …, see
/// [`Category::is_structural`]) are not objects. A cluster of fewer than `min_voxels` voxels is
/// noise (a wrong label here and there inside another object). The box is upright: its yaw is
/// that of the smallest-area rectangle around the cluster's footprint, its extents the
/// `trim`…`1 − trim` quantiles along each axis, so a few stray voxels do not stretch it.
/// Confidence grows with the cluster's size: `1 − exp(−voxels / confidence_scale)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelClusters {
    /// The clustering cell in metres (default 0.1): voxels of one label in touching cells join.
    /// Coarser than the fused voxels, so that a sparse cloud's objects are not in pieces.
    pub cell: f64,
    /// The least number of voxels of a kept cluster (default 12).
    pub min_voxels: usize,
    /// Neighbourhood reach in voxels: 1 joins voxels that touch, 2 bridges one empty voxel
    /// (default 1).
    pub reach: i32,
    /// The quantile trimmed off each end of each extent (default 0.01).
    pub trim: f64,
    /// Half-extents never drop below this, in metres (default 0.02: a picture is thin but not
    /// flat).
    pub min_radius: f64,
    /// See the type's documentation (default 60 voxels).
    pub confidence_scale: f64,
}

impl Default for LabelClusters {
    fn default() -> Self {
        Self {
            cell: 0.1,
            min_voxels: 12,
            reach: 1,
            trim: 0.01,
            min_radius: 0.02,
            confidence_scale: 60.0,
        }
    }
}

impl ObjectDetector for LabelClusters {
    fn detect(&self, cloud: &VoxelCloud) -> Result<Vec<SsgObject>> {
        let inv = 1.0 / self.cell.max(cloud.voxel as f64);
        // Cell → voxel indices, per label, over object labels only.
        let mut by_label: HashMap<Category, HashMap<[i32; 3], Vec<usize>>> = HashMap::new();
        for (i, (p, &l)) in cloud.positions.iter().zip(&cloud.labels).enumerate() {
            if l.is_structural() {
                continue;
            }
            let key = p.map(|x| (x as f64 * inv).floor() as i32);
            by_label
                .entry(l)
                .or_default()
                .entry(key)
                .or_default()
                .push(i);
        }
        let mut labels: Vec<Category> = by_label.keys().copied().collect();
        labels.sort();
        let mut objects = Vec::new();
        let r = self.reach.max(1);
        for label in labels {
            let voxels = &by_label[&label];
            let mut keys: Vec<&[i32; 3]> = voxels.keys().collect();
            keys.sort();
            let mut seen: HashSet<[i32; 3]> = HashSet::with_capacity(voxels.len());
            for &start in keys {
                if !seen.insert(start) {
                    continue;
                }
                let mut stack = vec![start];
                let mut members: Vec<usize> = Vec::new();
                while let Some(k) = stack.pop() {
                    members.extend_from_slice(&voxels[&k]);
                    for dx in -r..=r {
                        for dy in -r..=r {
                            for dz in -r..=r {
                                let n = [k[0] + dx, k[1] + dy, k[2] + dz];
                                if voxels.contains_key(&n) && seen.insert(n) {
                                    stack.push(n);
                                }
                            }
                        }
                    }
                }
                if members.len() < self.min_voxels {
                    continue;
                }
                members.sort_unstable();
                let points: Vec<[f64; 3]> = members
                    .iter()
                    .map(|&i| cloud.positions[i].map(f64::from))
                    .collect();
                let obb = self.fit_box(&points);
                objects.push(SsgObject {
                    id: objects.len() as u32 + 1,
                    category: label,
                    confidence: 1.0 - (-(members.len() as f64) / self.confidence_scale).exp(),
                    room: None,
                    obb,
                    name: None,
                    seen_from: Vec::new(),
                });
            }
        }
        Ok(objects)
    }
}

impl LabelClusters {
    /// An upright box around points: yaw of the least-area rectangle of the footprint's hull,
    /// trimmed quantile extents.
    pub fn fit_box(&self, points: &[[f64; 3]]) -> Obb {
        let xy: Vec<[f64; 2]> = points.iter().map(|p| [p[0], p[1]]).collect();
        let yaw = min_area_yaw(&convex_hull(&xy));
        let (s, c) = yaw.sin_cos();
        let mut u: Vec<f64> = points.iter().map(|p| c * p[0] + s * p[1]).collect();
        let mut v: Vec<f64> = points.iter().map(|p| -s * p[0] + c * p[1]).collect();
        let mut z: Vec<f64> = points.iter().map(|p| p[2]).collect();
        let (u0, u1) = quantile_range(&mut u, self.trim);
        let (v0, v1) = quantile_range(&mut v, self.trim);
        let (z0, z1) = quantile_range(&mut z, self.trim);
        let (uc, vc) = ((u0 + u1) / 2.0, (v0 + v1) / 2.0);
        Obb::upright(
            [c * uc - s * vc, s * uc + c * vc, (z0 + z1) / 2.0],
            yaw,
            [
                ((u1 - u0) / 2.0).max(self.min_radius),
                ((v1 - v0) / 2.0).max(self.min_radius),
                ((z1 - z0) / 2.0).max(self.min_radius),
            ],
        )
    }
}

/// The `q` and `1 − q` quantiles of values (reordered in place).
fn quantile_range(values: &mut [f64], q: f64) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    let k = ((n - 1) as f64 * q.clamp(0.0, 0.5)).round() as usize;
    (values[k], values[n - 1 - k])
}

/// Andrew's monotone chain, counter-clockwise, collinear points dropped.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// The yaw in `[0, π/2)` of the least-area rectangle around a convex polygon (one of its
/// sides lies on a hull edge).
pub fn min_area_yaw(hull: &[[f64; 2]]) -> f64 {
    let n = hull.len();
    if n < 3 {
        return 0.0;
    }
    let mut best = (f64::INFINITY, 0.0);
    for i in 0..n {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        let yaw = (b[1] - a[1])
            .atan2(b[0] - a[0])
            .rem_euclid(std::f64::consts::FRAC_PI_2);
        let (s, c) = yaw.sin_cos();
        let (mut u0, mut u1, mut v0, mut v1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in hull {
            let (u, v) = (c * p[0] + s * p[1], -s * p[0] + c * p[1]);
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        let area = (u1 - u0) * (v1 - v0);
        // Prefer the axis-aligned answer on near-ties, so boxes of a grid-built house stay square.
        if area < best.0 * (1.0 - 1e-3) {
            best = (area, yaw);
        }
    }
    best.1
}
