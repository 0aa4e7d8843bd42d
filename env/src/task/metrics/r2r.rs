//! R2R scoring of one episode, as Matterport3DSimulator `tasks/R2R/eval.py` (`_score_item`,
//! `score`) and google-research `r4r/` compute it.

use serde::Serialize;
use spatialnav_scenes::NavGraph;

use super::dtw::{self, SUCCESS_DISTANCE};
use super::{path_length, spl_weight};

/// The R2R metrics of one episode. Rates are 0 or 1 per episode; their means are the
/// summary's rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct R2rMetrics {
    /// Trajectory length: the sum of shortest distances between consecutive trajectory
    /// viewpoints (a repeated viewpoint adds 0), in metres.
    #[serde(rename = "TL")]
    pub trajectory_length: f64,
    /// Navigation error: the shortest distance from the final viewpoint to the goal (the last
    /// reference viewpoint), in metres.
    #[serde(rename = "NE")]
    pub nav_error: f64,
    /// Oracle error: the smallest shortest distance to the goal over every visited viewpoint,
    /// the start included, in metres.
    #[serde(rename = "OE")]
    pub oracle_error: f64,
    /// Oracle success: 1 when the oracle error is below 3.0 m.
    #[serde(rename = "OSR")]
    pub oracle_success: f64,
    /// Success: 1 when the navigation error is below 3.0 m (strictly).
    #[serde(rename = "SR")]
    pub success: f64,
    /// Success weighted by path length: success · d(start, goal) / max(TL, d(start, goal)),
    /// with d(start, goal) the shortest distance (not the reference path's length).
    #[serde(rename = "SPL")]
    pub spl: f64,
    /// Normalised dynamic time warping against the reference path.
    #[serde(rename = "nDTW")]
    pub ndtw: f64,
    /// Success-weighted nDTW (success here is `NE <= 3.0`, as r4r tests it).
    #[serde(rename = "SDTW")]
    pub sdtw: f64,
    /// Coverage weighted by length score against the reference path.
    #[serde(rename = "CLS")]
    pub cls: f64,
}

impl R2rMetrics {
    /// The metrics by their summary names, in [`super::R2R_METRICS`] order.
    pub fn values(&self) -> [(&'static str, f64); 9] {
        [
            ("TL", self.trajectory_length),
            ("NE", self.nav_error),
            ("OE", self.oracle_error),
            ("OSR", self.oracle_success),
            ("SR", self.success),
            ("SPL", self.spl),
            ("nDTW", self.ndtw),
            ("SDTW", self.sdtw),
            ("CLS", self.cls),
        ]
    }
}

/// Scores a trajectory (viewpoint indices, start first, already checked to be a walk along
/// edges from the start) against a reference path; `None` when a reference step is not an edge.
pub(super) fn score(
    graph: &NavGraph,
    trajectory: &[usize],
    reference: &[usize],
) -> Option<R2rMetrics> {
    let (&start, &goal) = (reference.first()?, reference.last()?);
    let &last = trajectory.last()?;
    let d = |a: usize, b: usize| graph.shortest_distance(a, b);
    let trajectory_length = path_length(graph, trajectory);
    let nav_error = d(last, goal);
    let oracle_error = trajectory
        .iter()
        .map(|&v| d(v, goal))
        .fold(f64::INFINITY, f64::min);
    let success = f64::from(u8::from(nav_error < SUCCESS_DISTANCE));
    let oracle_success = f64::from(u8::from(oracle_error < SUCCESS_DISTANCE));
    let shortest = d(start, goal);
    Some(R2rMetrics {
        trajectory_length,
        nav_error,
        oracle_error,
        oracle_success,
        success,
        spl: success * spl_weight(shortest, trajectory_length),
        ndtw: dtw::ndtw(graph, trajectory, reference),
        sdtw: dtw::sdtw(graph, trajectory, reference),
        cls: dtw::cls(graph, trajectory, reference)?,
    })
}
