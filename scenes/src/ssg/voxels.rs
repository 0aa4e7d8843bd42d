//! The fused voxel cloud every construction stage works on: one point per occupied voxel, at
//! the mean of the points that fell in it, with their majority label.
//!
//! A reconstruction sees most surfaces from several viewpoints; fusing the observations of one
//! voxel by majority vote is what a mapping pipeline does with per-frame semantic labels, and it
//! also evens out the density differences between surfaces seen from near and from far.

use crate::category::{Category, MPCAT40};
use crate::error::{Result, SceneError};
use crate::pointcloud::PointCloud;

/// One point per occupied voxel.
#[derive(Debug, Clone, Default)]
pub struct VoxelCloud {
    /// The voxel side in metres.
    pub voxel: f32,
    /// The mean position of the points of each voxel.
    pub positions: Vec<[f32; 3]>,
    /// The majority label of each voxel (ties go to the lower mpcat40 index).
    pub labels: Vec<Category>,
    /// How many input points each voxel fused.
    pub counts: Vec<u32>,
}

impl VoxelCloud {
    /// Fuses a cloud into voxels of side `voxel` metres.
    ///
    /// Fails on an empty cloud, a point that is not finite (naming its index), attribute lists
    /// of different lengths, or a voxel that is not a positive size.
    pub fn fuse(cloud: &PointCloud, voxel: f32) -> Result<Self> {
        let bad = |m: String| Err(SceneError::Config(format!("point cloud: {m}")));
        if !(voxel.is_finite() && voxel > 0.0) {
            return bad(format!(
                "voxel size {voxel} (expected a positive number of metres)"
            ));
        }
        if cloud.is_empty() {
            return bad("no points (expected the reconstruction of a scene)".into());
        }
        if cloud.labels.len() != cloud.len() {
            return bad(format!(
                "{} positions but {} labels (expected one label per point)",
                cloud.len(),
                cloud.labels.len()
            ));
        }
        if let Some(i) = cloud
            .positions
            .iter()
            .position(|p| !p.iter().all(|x| x.is_finite()))
        {
            return bad(format!(
                "point {i} is at {:?} (expected finite coordinates)",
                cloud.positions[i]
            ));
        }
        let inv = 1.0 / voxel as f64;
        let mut lo = [i64::MAX; 3];
        let keys: Vec<[i64; 3]> = cloud
            .positions
            .iter()
            .map(|p| {
                let k = p.map(|x| (x as f64 * inv).floor() as i64);
                for d in 0..3 {
                    lo[d] = lo[d].min(k[d]);
                }
                k
            })
            .collect();
        // Pack the offset keys into one u64 (21 bits per axis: 100 km at 5 cm), then sort.
        let span_ok = keys.iter().all(|k| (0..3).all(|d| k[d] - lo[d] < 1 << 21));
        if !span_ok {
            return bad("the cloud spans more than 2^21 voxels along an axis (expected one building, in metres)".into());
        }
        let mut order: Vec<(u64, u32)> = keys
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let packed = ((k[2] - lo[2]) as u64) << 42
                    | ((k[1] - lo[1]) as u64) << 21
                    | (k[0] - lo[0]) as u64;
                (packed, i as u32)
            })
            .collect();
        order.sort_unstable();
        let mut out = Self {
            voxel,
            ..Self::default()
        };
        let mut votes = [0u32; MPCAT40.len()];
        let mut start = 0;
        while start < order.len() {
            let key = order[start].0;
            let mut end = start;
            let mut sum = [0.0f64; 3];
            while end < order.len() && order[end].0 == key {
                let i = order[end].1 as usize;
                let p = cloud.positions[i];
                for d in 0..3 {
                    sum[d] += p[d] as f64;
                }
                votes[cloud.labels[i].index() as usize] += 1;
                end += 1;
            }
            let n = (end - start) as u32;
            let mut best = 0;
            for (k, &v) in votes.iter().enumerate() {
                if v > votes[best] {
                    best = k;
                }
            }
            votes = [0; MPCAT40.len()];
            out.positions.push(sum.map(|s| (s / n as f64) as f32));
            out.labels
                .push(Category::from_index(best as u8).unwrap_or(Category::UNLABELED));
            out.counts.push(n);
            start = end;
        }
        Ok(out)
    }

    /// The number of voxels.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there is no voxel.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// The range of coordinates without far strays (a misregistered depth reading kilometres
/// away), `None` for no value: the least and greatest values within the span between the
/// 0.1 % and 99.9 % quantiles plus 1 m beyond them, so it is the exact range of any set
/// without such strays, and a stray changes nothing. Reorders `values`.
pub(crate) fn robust_range(values: &mut [f64]) -> Option<(f64, f64)> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let k = n / 1000;
    let q_lo = *values.select_nth_unstable_by(k, f64::total_cmp).1;
    let q_hi = *values.select_nth_unstable_by(n - 1 - k, f64::total_cmp).1;
    let reach = q_hi - q_lo + 1.0;
    let (lo, hi) = (q_lo - reach, q_hi + reach);
    Some(
        values
            .iter()
            .filter(|&&x| x >= lo && x <= hi)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fuses_by_majority_and_rejects_bad_clouds() {
        let mut c = PointCloud::new();
        let sofa = Category::from_name("sofa").unwrap();
        let chair = Category::from_name("chair").unwrap();
        c.push([0.01, 0.01, 0.01], [0; 3], sofa, 0);
        c.push([0.03, 0.02, 0.01], [0; 3], sofa, 0);
        c.push([0.02, 0.04, 0.03], [0; 3], chair, 0);
        c.push([1.0, 1.0, 1.0], [0; 3], chair, 0);
        let v = VoxelCloud::fuse(&c, 0.05).unwrap();
        assert_eq!(v.len(), 2);
        let i = v.counts.iter().position(|&n| n == 3).unwrap();
        assert_eq!(v.labels[i], sofa);
        assert!((v.positions[i][0] - 0.02).abs() < 1e-6);
        assert!(VoxelCloud::fuse(&PointCloud::new(), 0.05).is_err());
        c.push([f32::NAN, 0.0, 0.0], [0; 3], sofa, 0);
        let e = VoxelCloud::fuse(&c, 0.05).unwrap_err().to_string();
        assert!(e.contains("point 4"), "{e}");
    }
}
