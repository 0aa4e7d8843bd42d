//! How well the shortest path to a candidate goal fits an instruction's shape: a log-linear
//! score over 38 features of the path (its length against a length prior, its number of
//! hops, its first move against the first direction, its turns against the turn words, its
//! floor change against the stairs, its straightness, the goal's degree), with weights fitted
//! on R2R train only (`policies/data/grounding/weights.json`; see its `_source`).
//!
//! The features are named here, once; the weights file must list the same names in the same
//! order, so a file fitted for another feature set fails to load instead of scoring nonsense.
//!
//! An ablation scores with part of the model ([`RouteScore`]): the length features alone (with
//! their weights as fitted jointly with the rest, not refitted), or nothing at all.

use serde::Deserialize;

use crate::error::{PolicyError, Result};

use spatialnav_env::task::metrics::continuous::wrap_angle as wrap;

use super::plan::{Plan, Stairs};

/// The embedded weights.
const WEIGHTS_JSON: &str = include_str!("../../data/grounding/weights.json");

/// Hop counts have one feature each up to this many (more count as this many).
pub const HOPS: usize = 8;

/// A move turns when the heading changes by more than this (40°).
const TURN: f64 = 40.0 * std::f64::consts::PI / 180.0;

/// A goal more than this above or below the start is on another floor (m).
const FLOOR_CHANGE: f64 = 1.0;

const DIRECTIONS: [char; 5] = ['L', 'R', 'A', 'S', 'N'];
const STAIRS: [&str; 4] = ["up", "down", "any", "none"];
const CHANGES: [&str; 3] = ["up", "down", "same"];

/// The first features, `r2`, `r` and `logd`: the path length against the length prior.
pub const LENGTH_FEATURES: usize = 3;

/// How much of the route model scores a candidate route (the `route_model` setting).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RouteScore {
    /// Every feature with its fitted weight (the policy as it always ran).
    Fitted,
    /// Only the [`LENGTH_FEATURES`]: how the path's length fits the length prior; no hops,
    /// first direction, turns, stairs, straightness or degree.
    Length,
    /// No route score: every goal scores 0 before the evidence.
    Off,
}

/// The feature names, in the order of the weights.
pub fn feature_names() -> Vec<String> {
    let mut f: Vec<String> = ["r2", "r", "logd"].map(String::from).to_vec();
    f.extend((1..=HOPS).map(|h| format!("hop{h}")));
    for c in DIRECTIONS {
        f.push(format!("{c}_cos"));
        f.push(format!("{c}_sin"));
    }
    f.extend(["turn_edit", "dL", "dR"].map(String::from));
    for s in STAIRS {
        for c in CHANGES {
            f.push(format!("st_{s}_{c}"));
        }
    }
    f.extend(["straight", "logdeg"].map(String::from));
    f
}

#[derive(Debug, Deserialize)]
struct LengthFile {
    w: Vec<f64>,
    sigma: f64,
    mu0: f64,
    sigma0: f64,
}

#[derive(Debug, Deserialize)]
struct WeightsFile {
    features: Vec<String>,
    w: Vec<f64>,
    length: LengthFile,
}

/// The fitted route model.
#[derive(Debug, Clone)]
pub struct RouteModel {
    weights: Vec<f64>,
    length: [f64; 8],
    sigma: f64,
    mu0: f64,
    sigma0: f64,
}

/// The shape of a path: its first move relative to the start heading and its turns.
#[derive(Debug, Clone, PartialEq)]
pub struct PathShape {
    /// The first move's heading relative to the start heading, in `[−π, π)`.
    pub first: f64,
    /// The turns (`L`, `R`, `A` for a first move back).
    pub turns: Vec<char>,
}

impl PathShape {
    /// The shape of a path of positions walked from `heading` (0 = +y, clockwise positive).
    pub fn of(positions: &[[f64; 3]], heading: f64) -> Self {
        let headings: Vec<f64> = positions
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).atan2(w[1][1] - w[0][1]))
            .collect();
        let first = headings.first().map_or(0.0, |h| wrap(h - heading));
        let mut turns = Vec::new();
        if first.abs() > 135f64.to_radians() {
            turns.push('A');
        } else if first.abs() > 45f64.to_radians() {
            turns.push(if first > 0.0 { 'R' } else { 'L' });
        }
        for w in headings.windows(2) {
            let t = wrap(w[1] - w[0]);
            if t.abs() > TURN {
                turns.push(if t > 0.0 { 'R' } else { 'L' });
            }
        }
        Self { first, turns }
    }
}

/// The edit distance between two turn sequences.
fn edit_distance(a: &[char], b: &[char]) -> usize {
    let mut d: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut prev = d[0];
        d[0] = i;
        for j in 1..=b.len() {
            let cur = d[j];
            d[j] = (d[j] + 1)
                .min(d[j - 1] + 1)
                .min(prev + usize::from(a[i - 1] != b[j - 1]));
            prev = cur;
        }
    }
    d[b.len()]
}

/// One candidate goal as the model sees it.
#[derive(Debug, Clone, Copy)]
pub struct RouteFacts<'a> {
    /// The positions along the shortest path, start first.
    pub positions: &'a [[f64; 3]],
    /// The path's length (m).
    pub length: f64,
    /// The goal's number of edges.
    pub degree: usize,
}

impl RouteModel {
    /// The embedded model (parsed once).
    pub fn embedded() -> &'static RouteModel {
        static MODEL: std::sync::OnceLock<RouteModel> = std::sync::OnceLock::new();
        MODEL.get_or_init(|| {
            RouteModel::parse(WEIGHTS_JSON).expect("the embedded route weights are valid")
        })
    }

    /// A model from its JSON form; the feature names must be [`feature_names`].
    pub fn parse(text: &str) -> Result<Self> {
        let bad = |m: String| PolicyError::Setting(format!("grounding weights: {m}"));
        let file: WeightsFile = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        let names = feature_names();
        if file.features != names || file.w.len() != names.len() {
            return Err(bad(format!(
                "the file's features ({}) are not the model's ({})",
                file.features.join(", "),
                names.join(", ")
            )));
        }
        let length: [f64; 8] =
            file.length.w.try_into().map_err(|w: Vec<f64>| {
                bad(format!("length.w has {} weights, expected 8", w.len()))
            })?;
        Ok(Self {
            weights: file.w,
            length,
            sigma: file.length.sigma,
            mu0: file.length.mu0,
            sigma0: file.length.sigma0,
        })
    }

    /// The length prior of a plan: the mean and spread of ln(path length). R2R instructions
    /// predict their own length; other tasks use the prior of all R2R train paths.
    pub fn length_prior(&self, plan: Option<&Plan>) -> (f64, f64) {
        match plan {
            Some(p) => (
                p.length_features()
                    .iter()
                    .zip(&self.length)
                    .map(|(x, w)| x * w)
                    .sum(),
                self.sigma,
            ),
            None => (self.mu0, self.sigma0),
        }
    }

    /// The score of one candidate route under `plan` (`None`: an instruction-free prior; the
    /// plan's length prior is given separately, see [`RouteModel::length_prior`]), with the
    /// features `kind` keeps.
    pub fn score(
        &self,
        route: &RouteFacts,
        heading: f64,
        plan: Option<&Plan>,
        prior: (f64, f64),
        kind: RouteScore,
    ) -> f64 {
        let names_len = self.weights.len();
        let used = match kind {
            RouteScore::Fitted => names_len,
            RouteScore::Length => LENGTH_FEATURES,
            RouteScore::Off => return 0.0,
        };
        let mut x = vec![0.0; names_len];
        let d = route.length.max(1e-6);
        let r = (d.ln() - prior.0) / prior.1;
        x[0] = r * r;
        x[1] = r;
        x[2] = d.ln();
        let hops = (route.positions.len().saturating_sub(1)).clamp(1, HOPS);
        x[3 + hops - 1] = 1.0;
        let shape = PathShape::of(route.positions, heading);
        let first = plan.map_or('N', |p| p.first_direction);
        let slot = DIRECTIONS.iter().position(|&c| c == first).unwrap_or(4);
        x[3 + HOPS + 2 * slot] = shape.first.cos();
        x[3 + HOPS + 2 * slot + 1] = shape.first.sin();
        let base = 3 + HOPS + 2 * DIRECTIONS.len();
        let empty = Vec::new();
        let asked = plan.map_or(&empty, |p| &p.turns);
        x[base] = edit_distance(&shape.turns, asked) as f64;
        let count = |c: char| shape.turns.iter().filter(|&&t| t == c).count() as f64;
        x[base + 1] = (count('L') - plan.map_or(0, |p| p.lefts) as f64).abs();
        x[base + 2] = (count('R') - plan.map_or(0, |p| p.rights) as f64).abs();
        let stairs = match plan.map_or(Stairs::None, |p| p.stairs) {
            Stairs::Up => 0,
            Stairs::Down => 1,
            Stairs::Any => 2,
            Stairs::None => 3,
        };
        let (start, goal) = (
            route.positions[0],
            route.positions[route.positions.len() - 1],
        );
        let dz = goal[2] - start[2];
        let change = if dz > FLOOR_CHANGE {
            0
        } else if dz < -FLOOR_CHANGE {
            1
        } else {
            2
        };
        x[base + 3 + 3 * stairs + change] = 1.0;
        let straight = spatialnav_scenes::distance(&start, &goal) / d;
        x[names_len - 2] = straight;
        x[names_len - 1] = (route.degree as f64 + 1.0).ln();
        // The same products summed in the same order, so `Fitted` scores as it always did.
        x.iter()
            .zip(&self.weights)
            .take(used)
            .map(|(a, b)| a * b)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_weights_match_the_features() {
        let m = RouteModel::embedded();
        assert_eq!(m.weights.len(), feature_names().len());
        assert_eq!(edit_distance(&['L', 'R'], &['L']), 1);
        let shape = PathShape::of(&[[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]], 0.0);
        assert_eq!(shape.turns, ['R']);
        assert!(RouteModel::parse(r#"{"features": ["x"], "w": [1.0], "length": {"w": [], "sigma": 1, "mu0": 0, "sigma0": 1}}"#).is_err());
    }

    #[test]
    fn the_variants_keep_the_length_features_or_nothing() {
        let m = RouteModel::embedded();
        let positions = [[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [2.0, 2.0, 0.0]];
        let route = RouteFacts {
            positions: &positions,
            length: 4.0,
            degree: 3,
        };
        let prior = m.length_prior(None);
        let score = |kind| m.score(&route, 0.0, None, prior, kind);
        assert_eq!(score(RouteScore::Off), 0.0);
        let r = (4f64.ln() - prior.0) / prior.1;
        let length = r * r * m.weights[0] + r * m.weights[1] + 4f64.ln() * m.weights[2];
        assert!((score(RouteScore::Length) - length).abs() < 1e-12);
        // The hops, the turn and the degree count in the fitted score only.
        assert!((score(RouteScore::Fitted) - length).abs() > 1e-6);
    }
}
