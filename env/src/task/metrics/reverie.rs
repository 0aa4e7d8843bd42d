//! REVERIE scoring of one episode, as the official evaluator computes it: YuankaiQi/REVERIE
//! `tasks/REVERIE/eval_release.py` (`Evaluation._score_item`, `Evaluation.score` with
//! `evalType='whole'`).
//!
//! What that evaluator does, and this follows:
//! - success: the target object is listed (with a non-empty `visible_pos`) at the final
//!   viewpoint; oracle success: at any visited viewpoint, the start included. These are the
//!   episode's goal viewpoints ([`crate::Episode::goal_viewpoints`]).
//! - TL: the sum of shortest distances between consecutive trajectory viewpoints, as in R2R.
//! - L, the length that SPL and RGSPL weigh by, is the shortest distance from the start to the
//!   *last viewpoint of the reference path* (`distances[scan][start][gt['path'][-1]]`) — neither
//!   the reference path's summed length nor the distance to the nearest goal viewpoint (the
//!   evaluator collects the goal viewpoints reachable from the start as `candidate_vps` but
//!   never uses them) — and it is not clamped: SPL = success · L / max(TL, L).
//! - RGS: `objId == str(predObjId)`, independent of navigation success; RGSPL = RGS · L /
//!   max(TL, L).
//!
//! VLN-DUET's `map_nav_src/reverie/env.py` (`_eval_item`), used by many later papers, differs:
//! it weighs by the summed length of the reference path and divides by max(TL, L, 0.01). The
//! two agree when the reference path is a shortest path and TL is not tiny; 9 of the 1328
//! REVERIE val_unseen reference paths are not shortest paths (by up to 1.32 m).

use serde::Serialize;
use spatialnav_scenes::NavGraph;

use super::{path_length, spl_weight};

/// The REVERIE metrics of one episode. Rates are 0 or 1 per episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReverieMetrics {
    /// Trajectory length: the sum of shortest distances between consecutive trajectory
    /// viewpoints, in metres.
    #[serde(rename = "TL")]
    pub trajectory_length: f64,
    /// Oracle success: 1 when some visited viewpoint sees the target.
    #[serde(rename = "OSR")]
    pub oracle_success: f64,
    /// Success: 1 when the final viewpoint sees the target.
    #[serde(rename = "SR")]
    pub success: f64,
    /// Success weighted by path length: success · L / max(TL, L), L the shortest distance
    /// from the start to the reference path's end.
    #[serde(rename = "SPL")]
    pub spl: f64,
    /// Remote grounding success: 1 when the predicted object id is the target's.
    #[serde(rename = "RGS")]
    pub rgs: f64,
    /// Remote grounding success weighted by path length: RGS · L / max(TL, L).
    #[serde(rename = "RGSPL")]
    pub rgspl: f64,
}

impl ReverieMetrics {
    /// The metrics by their summary names, in [`super::REVERIE_METRICS`] order.
    pub fn values(&self) -> [(&'static str, f64); 6] {
        [
            ("TL", self.trajectory_length),
            ("OSR", self.oracle_success),
            ("SR", self.success),
            ("SPL", self.spl),
            ("RGS", self.rgs),
            ("RGSPL", self.rgspl),
        ]
    }
}

/// Scores a trajectory (viewpoint ids and indices, start first, already checked) of an episode
/// whose target is `target_obj_id`, seen from `goal_viewpoints`.
pub(super) fn score(
    graph: &NavGraph,
    viewpoints: &[&str],
    trajectory: &[usize],
    reference: &[usize],
    goal_viewpoints: &[&str],
    target_obj_id: &str,
    pred_obj_id: Option<&str>,
) -> Option<ReverieMetrics> {
    let (&start, &end) = (reference.first()?, reference.last()?);
    let &last = viewpoints.last()?;
    let sees = |v: &str| goal_viewpoints.contains(&v);
    let trajectory_length = path_length(graph, trajectory);
    let success = f64::from(u8::from(sees(last)));
    let oracle_success = f64::from(u8::from(viewpoints.iter().any(|v| sees(v))));
    // Both sides are text: the official evaluator compares objId with str(predObjId).
    let rgs = f64::from(u8::from(pred_obj_id == Some(target_obj_id)));
    let weight = spl_weight(graph.shortest_distance(start, end), trajectory_length);
    Some(ReverieMetrics {
        trajectory_length,
        oracle_success,
        success,
        spl: success * weight,
        rgs,
        rgspl: rgs * weight,
    })
}
