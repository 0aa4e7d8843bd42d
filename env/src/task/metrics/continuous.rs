//! Continuous-navigation metrics as VLN-CE computes them (habitat's `vlnce` measures):
//! - NE: the geodesic distance from where the agent ends to the goal;
//! - success: STOP called within 3.0 m (geodesic) of the goal; an episode that ran out of
//!   steps never succeeds, wherever it ended; OSR: any position within 3.0 m;
//! - TL: the sum of the Euclidean steps; SPL: success · d_geo(start, goal) / max(TL, d_geo);
//! - nDTW: the positions, appended only when they change, against the dense ground truth
//!   `locations`, `exp(−DTW / (|locations| · 3.0))` with the Euclidean distance as the cost.
//!   VLN-CE computes DTW with `fastdtw` (radius 1), an approximation never below the exact
//!   value: both are given, `nDTW` is VLN-CE's and `nDTW_exact` the exact one;
//! - collisions and steps, as the simulator counted them.

/// The success distance (m).
pub const SUCCESS_DISTANCE: f64 = 3.0;

/// An angle wrapped into `[−π, π)`.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

fn euclid(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Exact dynamic time warping between two paths (Euclidean cost).
pub fn dtw(x: &[[f64; 3]], y: &[[f64; 3]]) -> f64 {
    if x.is_empty() || y.is_empty() {
        return if x.len() == y.len() {
            0.0
        } else {
            f64::INFINITY
        };
    }
    let m = y.len();
    let mut prev = vec![f64::INFINITY; m + 1];
    prev[0] = 0.0;
    let mut cur = vec![f64::INFINITY; m + 1];
    for a in x {
        cur[0] = f64::INFINITY;
        for j in 1..=m {
            let best = prev[j].min(cur[j - 1]).min(prev[j - 1]);
            cur[j] = best + euclid(a, &y[j - 1]);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[m]
}

/// DTW within a window of cells `(i, j)` (0-based, sorted by `i` then `j`), with the path, as
/// the `fastdtw` package computes it (ties: from above, then from the left, then diagonal).
fn windowed_dtw(
    x: &[[f64; 3]],
    y: &[[f64; 3]],
    window: &[(usize, usize)],
) -> (f64, Vec<(usize, usize)>) {
    use std::collections::HashMap;
    let inf = (f64::INFINITY, 0usize, 0usize);
    let mut d: HashMap<(usize, usize), (f64, usize, usize)> =
        HashMap::with_capacity(window.len() + 1);
    d.insert((0, 0), (0.0, 0, 0));
    for &(i0, j0) in window {
        let (i, j) = (i0 + 1, j0 + 1);
        let dt = euclid(&x[i0], &y[j0]);
        let up = d.get(&(i - 1, j)).copied().unwrap_or(inf);
        let left = d.get(&(i, j - 1)).copied().unwrap_or(inf);
        let diag = d.get(&(i - 1, j - 1)).copied().unwrap_or(inf);
        let options = [
            (up.0 + dt, i - 1, j),
            (left.0 + dt, i, j - 1),
            (diag.0 + dt, i - 1, j - 1),
        ];
        let mut best = options[0];
        for o in &options[1..] {
            if o.0 < best.0 {
                best = *o;
            }
        }
        d.insert((i, j), best);
    }
    let (n, m) = (x.len(), y.len());
    let total = d.get(&(n, m)).map_or(f64::INFINITY, |v| v.0);
    let mut path = Vec::new();
    let (mut i, mut j) = (n, m);
    while !(i == 0 && j == 0) {
        path.push((i - 1, j - 1));
        match d.get(&(i, j)) {
            Some(&(_, pi, pj)) => (i, j) = (pi, pj),
            None => break,
        }
    }
    path.reverse();
    (total, path)
}

fn reduce_by_half(x: &[[f64; 3]]) -> Vec<[f64; 3]> {
    (0..x.len() - x.len() % 2)
        .step_by(2)
        .map(|i| std::array::from_fn(|k| (x[i][k] + x[i + 1][k]) / 2.0))
        .collect()
}

fn expand_window(
    path: &[(usize, usize)],
    len_x: usize,
    len_y: usize,
    radius: usize,
) -> Vec<(usize, usize)> {
    use std::collections::HashSet;
    let r = radius as i64;
    let mut near: HashSet<(i64, i64)> = HashSet::new();
    for &(i, j) in path {
        for a in -r..=r {
            for b in -r..=r {
                near.insert((i as i64 + a, j as i64 + b));
            }
        }
    }
    let mut cells: HashSet<(i64, i64)> = HashSet::new();
    for (i, j) in near {
        for (a, b) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            cells.insert((i * 2 + a, j * 2 + b));
        }
    }
    let mut window = Vec::new();
    let mut start_j = 0usize;
    for i in 0..len_x {
        let mut new_start: Option<usize> = None;
        for j in start_j..len_y {
            if cells.contains(&(i as i64, j as i64)) {
                window.push((i, j));
                new_start.get_or_insert(j);
            } else if new_start.is_some() {
                break;
            }
        }
        // As the package does: a row with no cell leaves the next row starting at 0.
        start_j = new_start.unwrap_or(0);
    }
    window
}

fn fastdtw_inner(x: &[[f64; 3]], y: &[[f64; 3]], radius: usize) -> (f64, Vec<(usize, usize)>) {
    let min_size = radius + 2;
    if x.len() < min_size || y.len() < min_size {
        let full: Vec<(usize, usize)> = (0..x.len())
            .flat_map(|i| (0..y.len()).map(move |j| (i, j)))
            .collect();
        return windowed_dtw(x, y, &full);
    }
    let (_, path) = fastdtw_inner(&reduce_by_half(x), &reduce_by_half(y), radius);
    let window = expand_window(&path, x.len(), y.len(), radius);
    windowed_dtw(x, y, &window)
}

/// FastDTW (Salvador and Chan) with radius `radius`, the approximation VLN-CE's nDTW uses
/// (`fastdtw` package, radius 1): never below the exact DTW.
pub fn fastdtw(x: &[[f64; 3]], y: &[[f64; 3]], radius: usize) -> f64 {
    if x.is_empty() || y.is_empty() {
        return dtw(x, y);
    }
    fastdtw_inner(x, y, radius).0
}

/// The positions of a walk with repeats removed, as VLN-CE's nDTW appends them.
pub fn changed_positions(trajectory: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(trajectory.len());
    for p in trajectory {
        if out.last() != Some(p) {
            out.push(*p);
        }
    }
    out
}

/// The summary keys of a continuous run, in report order.
pub const CONTINUOUS_METRICS: [&str; 10] = [
    "TL",
    "NE",
    "OSR",
    "SR",
    "SPL",
    "nDTW",
    "SDTW",
    "nDTW_exact",
    "collisions",
    "steps",
];

/// What one continuous episode scores.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ContinuousScore {
    /// Trajectory length (m).
    #[serde(rename = "TL")]
    pub tl: f64,
    /// Navigation error: geodesic distance to the goal at the end (m).
    #[serde(rename = "NE")]
    pub ne: f64,
    /// Oracle success.
    #[serde(rename = "OSR")]
    pub osr: f64,
    /// Success.
    #[serde(rename = "SR")]
    pub sr: f64,
    /// Success weighted by path length.
    #[serde(rename = "SPL")]
    pub spl: f64,
    /// nDTW as VLN-CE computes it (fastdtw).
    #[serde(rename = "nDTW")]
    pub ndtw: f64,
    /// Success weighted by nDTW.
    #[serde(rename = "SDTW")]
    pub sdtw: f64,
    /// nDTW with the exact DTW.
    #[serde(rename = "nDTW_exact")]
    pub ndtw_exact: f64,
    /// Collisions counted by the simulator.
    pub collisions: f64,
    /// Steps taken.
    pub steps: f64,
}

/// One finished episode, as the simulator recorded it.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousOutcome<'a> {
    /// The position after every step, the start first.
    pub trajectory: &'a [[f64; 3]],
    /// The geodesic distance to the goal at each of those positions.
    pub goal_distances: &'a [f64],
    /// Whether the episode ended by STOP (not by the step limit).
    pub stopped: bool,
    /// The geodesic start-goal distance.
    pub start_distance: f64,
    /// The dense ground-truth locations.
    pub reference: &'a [[f64; 3]],
    /// Collisions counted.
    pub collisions: usize,
    /// Steps taken.
    pub steps: usize,
}

/// Scores one episode.
pub fn score(o: &ContinuousOutcome) -> ContinuousScore {
    let tl: f64 = o.trajectory.windows(2).map(|w| euclid(&w[0], &w[1])).sum();
    let ne = o.goal_distances.last().copied().unwrap_or(f64::INFINITY);
    let success = o.stopped && ne < SUCCESS_DISTANCE;
    let osr = o.goal_distances.iter().any(|&d| d < SUCCESS_DISTANCE);
    let sr = f64::from(u8::from(success));
    let spl = if success {
        o.start_distance / tl.max(o.start_distance).max(1e-12)
    } else {
        0.0
    };
    let walked = changed_positions(o.trajectory);
    let norm = (o.reference.len() as f64 * SUCCESS_DISTANCE).max(1e-12);
    let ndtw = (-fastdtw(&walked, o.reference, 1) / norm).exp();
    let ndtw_exact = (-dtw(&walked, o.reference) / norm).exp();
    ContinuousScore {
        tl,
        ne,
        osr: f64::from(u8::from(osr)),
        sr,
        spl,
        ndtw,
        sdtw: sr * ndtw,
        ndtw_exact,
        collisions: o.collisions as f64,
        steps: o.steps as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize, dx: f64) -> Vec<[f64; 3]> {
        (0..n).map(|i| [i as f64 * dx, 0.0, 0.0]).collect()
    }

    #[test]
    fn dtw_and_fastdtw() {
        let a = line(20, 0.25);
        assert_eq!(dtw(&a, &a), 0.0);
        assert_eq!(fastdtw(&a, &a, 1), 0.0);
        let b: Vec<[f64; 3]> = a.iter().map(|p| [p[0], 1.0, 0.0]).collect();
        assert!((dtw(&a, &b) - 20.0).abs() < 1e-9);
        // A brute force over all monotone paths on a small case.
        let x = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 1.0, 0.0]];
        let y = [[0.0, 0.5, 0.0], [2.0, 0.0, 0.0]];
        let brute = {
            fn go(x: &[[f64; 3]], y: &[[f64; 3]], i: usize, j: usize) -> f64 {
                let c = super::euclid(&x[i], &y[j]);
                if i == 0 && j == 0 {
                    return c;
                }
                let mut best = f64::INFINITY;
                if i > 0 {
                    best = best.min(go(x, y, i - 1, j));
                }
                if j > 0 {
                    best = best.min(go(x, y, i, j - 1));
                }
                if i > 0 && j > 0 {
                    best = best.min(go(x, y, i - 1, j - 1));
                }
                best + c
            }
            go(&x, &y, 2, 1)
        };
        assert!((dtw(&x, &y) - brute).abs() < 1e-12);
        // fastdtw approximates from above.
        let wiggle: Vec<[f64; 3]> = (0..40)
            .map(|i| [i as f64 * 0.2, (i as f64 * 0.7).sin(), 0.0])
            .collect();
        let exact = dtw(&wiggle, &a);
        assert!(fastdtw(&wiggle, &a, 1) >= exact - 1e-9);
    }

    #[test]
    fn success_needs_stop_within_three_metres() {
        let t = line(5, 1.0);
        let d = [4.0, 3.5, 2.9, 2.0, 1.0];
        let mut o = ContinuousOutcome {
            trajectory: &t,
            goal_distances: &d,
            stopped: true,
            start_distance: 4.0,
            reference: &t,
            collisions: 2,
            steps: 5,
        };
        let s = score(&o);
        assert_eq!((s.sr, s.osr, s.ne, s.tl), (1.0, 1.0, 1.0, 4.0));
        assert_eq!(s.spl, 1.0);
        assert_eq!(s.ndtw, 1.0);
        o.stopped = false;
        let s = score(&o);
        assert_eq!((s.sr, s.osr, s.spl), (0.0, 1.0, 0.0));
        assert_eq!(
            changed_positions(&[[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0]]).len(),
            2
        );
    }
}
