//! Floors from a point cloud: the HOV-SG recipe (height histogram, smoothing, peaks, DBSCAN
//! over peak heights, floor/ceiling pairs), behind the [`FloorSegmenter`] trait.

use crate::error::{Result, SceneError};
use crate::scene::Floor;

use super::voxels::{robust_range, VoxelCloud};

/// The first stage of the scene-graph construction: split the cloud into storeys.
pub trait FloorSegmenter: Send + Sync {
    /// The storeys of a cloud, lowest first, each with its walking surface (`z_min`), the
    /// start of the next storey (`z_max`) and its ceiling height above `z_min`.
    fn floors(&self, cloud: &VoxelCloud) -> Result<Vec<Floor>>;
}

/// HOV-SG's floor segmentation (`hovsg/graph/graph.py`), with its parameters.
///
/// 1. a histogram of the heights of all voxels, `bin` metres per bin;
/// 2. Gaussian smoothing with `sigma_bins`;
/// 3. peaks: local maxima above the `percentile` of the bin values, at least
///    `min_peak_separation` apart (the higher peak wins);
/// 4. DBSCAN over the peak heights (`eps`, at least one sample): peaks closer than `eps` in
///    height form one cluster, the horizontal surfaces between two storeys;
/// 5. pairs: the lowest cluster's strongest peak is the ground floor; an inner cluster's two
///    strongest peaks are the ceiling below (lower) and the floor above (higher) — a single
///    strong peak (a slab seen from one side only) is both; the highest cluster's strongest
///    peak is the top ceiling;
/// 6. (ours) while two consecutive clusters are closer than `min_storey_height`, the weaker
///    one is dropped: a sparse cloud oversamples walls at the cameras' height, which HOV-SG's
///    dense RGB-D clouds do not, and that bump would otherwise pass for a floor.
///
/// A storey ends where the next begins; the top storey ends `top_margin` above its ceiling.
/// Degenerate clouds give a documented result rather than an error: one cluster only (no
/// ceiling seen) is one storey from that peak to the top of the cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct HistogramFloors {
    /// Histogram bin in metres (HOV-SG: 0.01).
    pub bin: f64,
    /// Gaussian smoothing, in bins (HOV-SG: 2).
    pub sigma_bins: f64,
    /// The percentile, in `[0, 1]`, of the bin values a peak must exceed (HOV-SG: 0.9).
    pub percentile: f64,
    /// The least height between two peaks (HOV-SG: 0.2 m).
    pub min_peak_separation: f64,
    /// DBSCAN's neighbourhood over peak heights (HOV-SG: 1.0 m).
    pub eps: f64,
    /// How strong, relative to the strongest, the second peak of an inner cluster must be to
    /// count as a separate surface (0.25).
    pub second_peak_ratio: f64,
    /// How far above the top ceiling the top storey ends (0.3 m, a slab).
    pub top_margin: f64,
    /// The least clear height of a storey (1.8 m); not in HOV-SG, see step 6.
    pub min_storey_height: f64,
}

impl Default for HistogramFloors {
    fn default() -> Self {
        Self {
            bin: 0.01,
            sigma_bins: 2.0,
            percentile: 0.9,
            min_peak_separation: 0.2,
            eps: 1.0,
            second_peak_ratio: 0.25,
            top_margin: 0.3,
            min_storey_height: 1.8,
        }
    }
}

impl FloorSegmenter for HistogramFloors {
    fn floors(&self, cloud: &VoxelCloud) -> Result<Vec<Floor>> {
        if cloud.is_empty() {
            return Err(SceneError::Config("floors: empty cloud".into()));
        }
        // Far strays are left out: one point kilometres up would stretch the histogram into
        // bins that are nearly all empty, and the percentile would no longer tell peaks apart.
        let mut heights: Vec<f64> = cloud.positions.iter().map(|p| p[2] as f64).collect();
        let Some((z_lo, z_hi)) = robust_range(&mut heights) else {
            return Err(SceneError::Config("floors: empty cloud".into()));
        };
        let bins = (((z_hi - z_lo) / self.bin).floor() as usize + 1).min(1 << 20);
        let mut hist = vec![0.0f64; bins];
        for p in &cloud.positions {
            let z = p[2] as f64;
            if z >= z_lo && z <= z_hi {
                hist[(((z - z_lo) / self.bin) as usize).min(bins - 1)] += 1.0;
            }
        }
        let smooth = gaussian_smooth(&hist, self.sigma_bins);
        let height = |b: usize| z_lo + (b as f64 + 0.5) * self.bin;
        let peaks = self.peaks(&smooth);
        if peaks.is_empty() {
            return Ok(vec![Floor {
                index: 0,
                z_min: z_lo,
                z_max: z_hi + self.top_margin,
                ceiling: z_hi - z_lo,
            }]);
        }
        // DBSCAN with min_samples 1 over sorted 1-D values is single linkage: a gap wider than
        // eps starts a new cluster.
        let mut clusters: Vec<Vec<usize>> = Vec::new();
        let mut sorted = peaks.clone();
        sorted.sort_unstable();
        for b in sorted {
            match clusters.last_mut() {
                Some(c) if height(b) - height(*c.last().expect("non-empty")) <= self.eps => {
                    c.push(b)
                }
                _ => clusters.push(vec![b]),
            }
        }
        let strongest = |c: &[usize]| -> Vec<usize> {
            let mut c = c.to_vec();
            c.sort_by(|a, b| smooth[*b].total_cmp(&smooth[*a]).then(a.cmp(b)));
            c
        };
        // (ceiling below, floor above) per cluster; the lowest and highest clusters hold one
        // surface each, their strongest peak.
        let surfaces = |clusters: &[Vec<usize>]| -> Vec<(f64, f64)> {
            let last = clusters.len() - 1;
            clusters
                .iter()
                .enumerate()
                .map(|(k, c)| {
                    let s = strongest(c);
                    match s.get(1) {
                        Some(&b)
                            if k != 0
                                && k != last
                                && smooth[b] >= self.second_peak_ratio * smooth[s[0]] =>
                        {
                            (height(s[0].min(b)), height(s[0].max(b)))
                        }
                        _ => (height(s[0]), height(s[0])),
                    }
                })
                .collect()
        };
        // A storey lower than min_storey_height is a spurious cluster (a bump at the cameras'
        // height on walls of a sparse cloud, a large table top): drop the weaker of the two
        // clusters around it, and look again.
        while clusters.len() > 1 {
            let s = surfaces(&clusters);
            let short = (0..s.len() - 1).find(|&k| s[k + 1].0 - s[k].1 < self.min_storey_height);
            let Some(k) = short else { break };
            let weight = |c: &[usize]| smooth[strongest(c)[0]];
            let drop = if weight(&clusters[k]) < weight(&clusters[k + 1]) {
                k
            } else {
                k + 1
            };
            clusters.remove(drop);
        }
        if clusters.len() == 1 {
            let z = height(strongest(&clusters[0])[0]);
            return Ok(vec![Floor {
                index: 0,
                z_min: z,
                z_max: z_hi.max(z) + self.top_margin,
                ceiling: (z_hi - z).max(0.0),
            }]);
        }
        let surfaces = surfaces(&clusters);
        let n = surfaces.len();
        let floor_of = |k: usize| surfaces[k].1;
        let ceiling_of = |k: usize| surfaces[k + 1].0;
        Ok((0..n - 1)
            .map(|k| {
                let z_min = floor_of(k);
                let ceiling = ceiling_of(k);
                let z_max = if k + 2 < n {
                    floor_of(k + 1)
                } else {
                    ceiling + self.top_margin
                };
                Floor {
                    index: k,
                    z_min,
                    z_max,
                    ceiling: ceiling - z_min,
                }
            })
            .collect())
    }
}

impl HistogramFloors {
    /// Bins that are local maxima above the percentile, greedily thinned by height.
    fn peaks(&self, h: &[f64]) -> Vec<usize> {
        let mut values: Vec<f64> = h.to_vec();
        values.sort_by(f64::total_cmp);
        let k = ((values.len() - 1) as f64 * self.percentile.clamp(0.0, 1.0)).round() as usize;
        let threshold = values[k];
        let mut candidates: Vec<usize> = (0..h.len())
            .filter(|&i| {
                let left = i == 0 || h[i] >= h[i - 1];
                let right = i + 1 == h.len() || h[i] > h[i + 1];
                left && right && h[i] > threshold
            })
            .collect();
        candidates.sort_by(|a, b| h[*b].total_cmp(&h[*a]).then(a.cmp(b)));
        let min_gap = (self.min_peak_separation / self.bin).round() as usize;
        let mut kept: Vec<usize> = Vec::new();
        for c in candidates {
            if kept.iter().all(|&k| k.abs_diff(c) >= min_gap) {
                kept.push(c);
            }
        }
        kept
    }
}

/// Convolution with a normalised Gaussian kernel truncated at 4 sigma (scipy's default), edges
/// reflected.
fn gaussian_smooth(h: &[f64], sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 {
        return h.to_vec();
    }
    let r = (4.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f64 = kernel.iter().sum();
    let n = h.len() as isize;
    (0..n)
        .map(|i| {
            kernel
                .iter()
                .enumerate()
                .map(|(k, w)| {
                    let mut j = i + k as isize - r;
                    if j < 0 {
                        j = -j - 1;
                    }
                    if j >= n {
                        j = 2 * n - j - 1;
                    }
                    w * h[j.clamp(0, n - 1) as usize]
                })
                .sum::<f64>()
                / total
        })
        .collect()
}
