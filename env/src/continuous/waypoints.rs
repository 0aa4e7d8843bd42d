//! Waypoint candidates: a geometric stand-in for VLN-CE's waypoint predictor (CWP), with no
//! training, proposing up to 5 navigable places around the agent.
//!
//! Design:
//! - The same output space as CWP: 120 heading bins (3° apart, bin 0 straight ahead) × 12
//!   distances (0.25 m to 3.0 m).
//! - A cell is navigable when the agent walks to it in a straight line over the navigable
//!   grid (which is eroded by the agent's radius, so the straight line is clear of walls and
//!   furniture for the capsule, and a place behind a wall is never reached through it). Along
//!   each heading the cells are walked outwards until the first one that is not.
//! - Score of a navigable cell: its reach d / 3 m plus [`OPENNESS_WEIGHT`] × its openness (the
//!   node's clearance capped at 1 m). Reach comes first so that the headings through doors and
//!   along corridors, the peaks of the free-space profile that a trained predictor learns to
//!   offer, beat the open middle of a room; with openness first (weights 1 and 0.3), the five
//!   proposals round a doorway all led back into the room and the waypoint oracle reached
//!   only 69–73 % on the synthetic train splits of seeds 7 and 8, against 97.5 % now (both
//!   weights were chosen there, on train). Each heading keeps its best cell; non-maximum
//!   suppression then takes headings best first, suppressing the others within 30°.
//! - Each proposal is turned into what choosing it executes (VLN-CE's high-to-low): the
//!   nearest whole number of turns toward it, then ⌊d / forward_step⌋ forward steps. The
//!   executed straight line is checked on the grid again (shortened until it passes), and the
//!   proposal reports that executed heading, distance and landing place.

use super::frame::{heading_direction, wrap_angle};
use super::geodesic::SNAP_RADIUS;
use super::motion::{AgentConfig, OFFSET};
use super::navgrid::NavGrid;
use crate::error::{EnvError, Result};

/// The weight of a cell's openness (clearance, capped at 1 m) against its reach (d / 3 m) in
/// its score; see the module notes.
pub const OPENNESS_WEIGHT: f64 = 0.7;

/// The predictor's output space and its decoding.
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointConfig {
    /// Heading bins over the full circle (120).
    pub headings: usize,
    /// Distance bins (12).
    pub distances: usize,
    /// The nearest distance (m, 0.25).
    pub min_distance: f64,
    /// The farthest distance (m, 3.0).
    pub max_distance: f64,
    /// The most waypoints proposed (5).
    pub max_waypoints: usize,
    /// Non-maximum suppression's half-window in heading (radians, 30°).
    pub nms_angle: f64,
}

impl Default for WaypointConfig {
    fn default() -> Self {
        Self {
            headings: 120,
            distances: 12,
            min_distance: 0.25,
            max_distance: 3.0,
            max_waypoints: 5,
            nms_angle: 30f64.to_radians(),
        }
    }
}

impl WaypointConfig {
    /// Checks the configuration, naming the first bad value.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(EnvError::Config(format!("waypoints: {m}")));
        if self.headings == 0 || self.distances == 0 || self.max_waypoints == 0 {
            return bad(format!(
                "headings ({}), distances ({}) and max_waypoints ({}) must be at least 1",
                self.headings, self.distances, self.max_waypoints
            ));
        }
        if !(self.min_distance.is_finite()
            && self.min_distance > 0.0
            && self.max_distance.is_finite()
            && self.max_distance >= self.min_distance)
        {
            return bad(format!(
                "distances must satisfy 0 < min_distance ≤ max_distance, not {} and {}",
                self.min_distance, self.max_distance
            ));
        }
        if !(self.nms_angle.is_finite() && self.nms_angle >= 0.0) {
            return bad(format!("nms_angle must be ≥ 0, not {}", self.nms_angle));
        }
        Ok(())
    }
}

/// One proposed waypoint, as choosing it executes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Turns to make first: positive = TURN_RIGHT, negative = TURN_LEFT.
    pub turns: i32,
    /// MOVE_FORWARD steps after the turns.
    pub forward_steps: usize,
    /// The executed heading relative to the agent's (`turns × turn_angle`, radians, clockwise
    /// positive).
    pub relative_heading: f64,
    /// The executed distance (`forward_steps × forward_step`, m).
    pub distance: f64,
    /// Where the agent's feet should land.
    pub position: [f64; 3],
    /// The predictor's score (higher = more open).
    pub score: f64,
}

/// Proposes up to `config.max_waypoints` waypoints for an agent with its feet at `feet`
/// facing `heading`; none when it stands off the grid.
pub fn propose(
    grid: &NavGrid,
    feet: [f64; 3],
    heading: f64,
    agent: &AgentConfig,
    config: &WaypointConfig,
) -> Vec<Waypoint> {
    let z = feet[2] - OFFSET;
    let near = grid.nearby_nodes([feet[0], feet[1], z], SNAP_RADIUS);
    let Some(&anchor) = near.iter().min_by(|&&a, &&b| {
        let d = |n: u32| {
            let p = grid.position(n);
            (p[0] - feet[0]).powi(2) + (p[1] - feet[1]).powi(2)
        };
        d(a).total_cmp(&d(b))
    }) else {
        return Vec::new();
    };
    let a = grid.position(anchor);
    let step_d = if config.distances > 1 {
        (config.max_distance - config.min_distance) / (config.distances - 1) as f64
    } else {
        0.0
    };
    // Best cell per heading bin: (score, relative angle, distance).
    let mut best: Vec<(f64, f64, f64)> = Vec::new();
    for b in 0..config.headings {
        let rel = wrap_angle(b as f64 * std::f64::consts::TAU / config.headings as f64);
        let [dx, dy] = heading_direction(heading + rel);
        let mut top: Option<(f64, f64, f64)> = None;
        for k in 0..config.distances {
            let d = config.min_distance + k as f64 * step_d;
            let p = [a[0] + dx * d, a[1] + dy * d, a[2]];
            let Some(n) = grid.walk_straight(anchor, p) else {
                break;
            };
            let score = OPENNESS_WEIGHT * grid.clearance(n).min(1.0) + d / config.max_distance;
            if top.is_none_or(|t| score > t.0) {
                top = Some((score, rel, d));
            }
        }
        if let Some(t) = top {
            best.push(t);
        }
    }
    best.sort_by(|x, y| y.0.total_cmp(&x.0));
    let mut out: Vec<Waypoint> = Vec::new();
    let mut taken: Vec<f64> = Vec::new();
    for (score, rel, d) in best {
        if out.len() >= config.max_waypoints {
            break;
        }
        if taken
            .iter()
            .any(|&t| wrap_angle(t - rel).abs() < config.nms_angle)
        {
            continue;
        }
        taken.push(rel);
        // What choosing it executes.
        let turns = (rel / agent.turn_angle).round() as i32;
        let exec = wrap_angle(turns as f64 * agent.turn_angle);
        let [dx, dy] = heading_direction(heading + exec);
        let mut steps = (d / agent.forward_step + 1e-9).floor() as usize;
        let mut landing = None;
        while steps >= 1 {
            let len = steps as f64 * agent.forward_step;
            let p = [feet[0] + dx * len, feet[1] + dy * len, a[2]];
            if let Some(n) = grid.walk_straight(anchor, p) {
                landing = Some([p[0], p[1], grid.position(n)[2] + OFFSET]);
                break;
            }
            steps -= 1;
        }
        let Some(position) = landing else {
            continue;
        };
        if out
            .iter()
            .any(|w| w.turns == turns && w.forward_steps == steps)
        {
            continue;
        }
        out.push(Waypoint {
            turns,
            forward_steps: steps,
            relative_heading: exec,
            distance: steps as f64 * agent.forward_step,
            position,
            score,
        });
    }
    out
}
