//! What the explored scene says of each viewpoint in the lexicon's terms, and the evidence
//! terms that score candidate goals with it.
//!
//! [`SceneIndex`] reads an [`ExploredScene`] once per scan: the concepts of the objects each
//! viewpoint saw, and how strongly each room is suggested there (by its objects — a toilet
//! says bathroom — by room words in object names, by the room the scene graph puts the
//! viewpoint in when the graph has rooms of its own, and at half strength by neighbours
//! closer than [`NEIGHBOUR_ROOM`]).
//!
//! A term turns a soft feature `x(v) ∈ [0, 1]` over the candidates into a naive-Bayes
//! log-likelihood ratio `x·ln(p1/p0) + (1−x)·ln((1−p1)/(1−p0))`, where `p0` is the feature's
//! rate among the episode's candidates and `p1` its rate at the true goal, set by principle
//! (never fitted on evaluation splits; see [`HitRates`]). A feature no candidate has says
//! nothing.

use std::sync::Arc;

use spatialnav_env::observe::explored::ExploredScene;
use spatialnav_scenes::Category;

use super::lexicon::Lexicon;

/// Neighbours closer than this lend half their room evidence (m).
pub const NEIGHBOUR_ROOM: f64 = 3.5;

/// A soft match below this counts as none (so siblings under one parent never count).
pub const MATCH_MIN: f64 = 0.55;

/// How often a feature fires at the true goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HitRates {
    /// R2R: an object seen at the goal matches the stopping target (0.6).
    pub target: f64,
    /// R2R: the goal is in the instruction's last room (0.6).
    pub room: f64,
    /// R2R: the landmarks are met in order along the path (0.5).
    pub landmarks: f64,
    /// R2R: a counted landmark ("the second door") is passed at least that many times (0.6).
    pub counts: f64,
    /// REVERIE: the goal sees the object to find (0.9).
    pub object: f64,
    /// REVERIE: the goal is in the room named (0.7).
    pub object_room: f64,
    /// R2R and REVERIE: the goal is on the level named (0.85).
    pub level: f64,
    /// REVERIE: the goal also sees the other objects named ("the picture above the bed", 0.7).
    pub anchors: f64,
}

impl Default for HitRates {
    fn default() -> Self {
        Self {
            target: 0.6,
            room: 0.6,
            landmarks: 0.5,
            counts: 0.6,
            object: 0.9,
            object_room: 0.7,
            level: 0.85,
            anchors: 0.7,
        }
    }
}

/// One object a viewpoint saw.
#[derive(Debug, Clone, PartialEq)]
pub struct SeenObject {
    /// Its id in the explored scene's graph (a predicted graph's ids are its own: a REVERIE
    /// STOP names the object through [`ExploredScene::answer`]).
    pub id: String,
    /// Its index in the explored scene's objects.
    pub index: usize,
    /// Its concepts, head first.
    pub concepts: Vec<String>,
    /// Its mpcat40 category when that is all that is known of it (no name of its own: a
    /// detection of a graph built from geometry, whose coarse category, `appliances`, may be
    /// the stove or the refrigerator an instruction names).
    pub category: Option<Category>,
}

impl SeenObject {
    /// How well it matches the instruction's `concept`: by its concepts, or, when only its
    /// category is known, by the concepts that category holds.
    pub fn matches(&self, lx: &Lexicon, concept: &str) -> f64 {
        let by_category = self.category.map_or(0.0, |c| lx.category_match(concept, c));
        lx.concept_match(concept, &self.concepts).max(by_category)
    }
}

/// One scan in the lexicon's terms.
#[derive(Debug)]
pub struct SceneIndex {
    /// The explored scene.
    pub explored: Arc<ExploredScene>,
    /// Per viewpoint, the objects it saw.
    pub seen: Vec<Vec<SeenObject>>,
    /// Per viewpoint, the evidence of each lexicon room, in `[0, 1]`.
    pub rooms: Vec<Vec<f64>>,
    /// The number of floors.
    pub floors: usize,
    /// Per viewpoint, whether it stands on a flight of stairs: its camera is more than
    /// [`STAIR_OFFSET`] off the median camera height of its floor (box lists rarely name the
    /// stairs one stands on, yet instructions stop "on the stairs").
    pub stairs: Vec<bool>,
}

/// A viewpoint this far (m) above or below its floor's median camera height is on the stairs.
pub const STAIR_OFFSET: f64 = 0.5;

/// The concept of a flight of stairs.
const STAIRS: &str = "stairs";

impl SceneIndex {
    /// Reads an explored scene.
    pub fn new(lx: &Lexicon, explored: Arc<ExploredScene>) -> Self {
        let graph = &explored.graph;
        let n = graph.len();
        let mut names: std::collections::HashMap<String, (Vec<String>, Vec<String>)> =
            Default::default();
        let mut seen = Vec::with_capacity(n);
        let mut direct = vec![vec![0.0; lx.rooms.len()]; n];
        for (v, evidence) in direct.iter_mut().enumerate() {
            let mut here = Vec::new();
            for (&index, o) in explored.seen[v].iter().zip(explored.seen_at(v)) {
                let name = o.display_name().to_string();
                let (concepts, room_words) = names
                    .entry(name.clone())
                    .or_insert_with(|| lx.name_concepts(&name))
                    .clone();
                for c in &concepts {
                    for &(r, w) in lx.room_evidence(c) {
                        evidence[r] = f64::max(evidence[r], w);
                    }
                }
                for r in room_words.iter().filter_map(|r| lx.room_index(r)) {
                    evidence[r] = evidence[r].max(0.8);
                }
                here.push(SeenObject {
                    id: o.id.to_string(),
                    index,
                    concepts,
                    category: o.name.is_none().then_some(o.category),
                });
            }
            if !explored.rooms_from_objects {
                if let Some(room) = explored.room[v].map(|r| &explored.ssg.rooms[r]) {
                    if let Some(r) = lx.room_named(room.room_type.name()) {
                        evidence[r] = evidence[r].max(room.type_confidence.clamp(0.0, 1.0));
                    }
                }
            }
            seen.push(here);
        }
        let mut rooms = direct.clone();
        for (v, row) in rooms.iter_mut().enumerate() {
            for e in graph
                .neighbours(v)
                .iter()
                .filter(|e| e.length < NEIGHBOUR_ROOM)
            {
                for (x, y) in row.iter_mut().zip(&direct[e.to]) {
                    *x = x.max(0.5 * y);
                }
            }
        }
        let floors = explored.floor.iter().copied().max().map_or(1, |f| f + 1);
        let mut heights: Vec<Vec<f64>> = vec![Vec::new(); floors];
        for (v, &f) in explored.floor.iter().enumerate() {
            heights[f].push(graph.viewpoint(v).position[2]);
        }
        let medians: Vec<f64> = heights
            .iter_mut()
            .map(|h| {
                h.sort_by(f64::total_cmp);
                h.get(h.len() / 2).copied().unwrap_or(0.0)
            })
            .collect();
        let stairs = (0..n)
            .map(|v| {
                (graph.viewpoint(v).position[2] - medians[explored.floor[v]]).abs() > STAIR_OFFSET
            })
            .collect();
        Self {
            explored,
            seen,
            rooms,
            floors,
            stairs,
        }
    }

    /// How well the objects viewpoint `v` saw match `concept` (below [`MATCH_MIN`]: 0); the
    /// stairs match where the viewpoint stands on them.
    pub fn object_match(&self, lx: &Lexicon, v: usize, concept: &str) -> f64 {
        let on_stairs = f64::from(u8::from(concept == STAIRS && self.stairs[v]));
        let best = self.seen[v]
            .iter()
            .map(|o| o.matches(lx, concept))
            .fold(on_stairs, f64::max);
        if best >= MATCH_MIN {
            best
        } else {
            0.0
        }
    }

    /// How many distinct objects matching `concept` the viewpoints of `path` saw.
    pub fn count_along(&self, lx: &Lexicon, path: &[usize], concept: &str) -> usize {
        let mut ids: Vec<&str> = path
            .iter()
            .flat_map(|&v| &self.seen[v])
            .filter(|o| o.matches(lx, concept) >= MATCH_MIN)
            .map(|o| o.id.as_str())
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    }

    /// The evidence of room `room` (a lexicon index) at viewpoint `v` (below [`MATCH_MIN`]: 0
    /// when `floored`).
    pub fn room_match(&self, v: usize, room: usize, floored: bool) -> f64 {
        let x = self.rooms[v][room];
        if floored && x < MATCH_MIN {
            0.0
        } else {
            x
        }
    }
}

/// The naive-Bayes term of a soft feature over the candidates.
pub fn term(xs: &[f64], p1: f64) -> Vec<f64> {
    let max = xs.iter().copied().fold(0.0, f64::max);
    if max <= 0.0 || xs.is_empty() {
        return vec![0.0; xs.len()];
    }
    let p0 = (xs.iter().sum::<f64>() / xs.len() as f64).clamp(0.02, 0.98);
    let (hit, miss) = ((p1 / p0).ln(), ((1.0 - p1) / (1.0 - p0)).ln());
    xs.iter().map(|x| x * hit + (1.0 - x) * miss).collect()
}

/// The best monotone alignment of landmarks to path nodes: `scores[m][k]` is landmark `m` at
/// node `k`; landmarks keep their order, may share a node, and may be skipped. Returns the
/// total.
pub fn monotone_alignment(scores: &[Vec<f64>]) -> f64 {
    let Some(k) = scores.first().map(Vec::len).filter(|&k| k > 0) else {
        return 0.0;
    };
    let mut prev = vec![0.0; k];
    for row in scores {
        let mut cur = vec![0.0; k];
        for j in 0..k {
            let take = prev[j] + row[j];
            cur[j] = if j > 0 { take.max(cur[j - 1]) } else { take };
        }
        prev = cur;
    }
    prev[k - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms_and_alignment() {
        assert_eq!(term(&[0.0, 0.0], 0.6), vec![0.0, 0.0]);
        let t = term(&[1.0, 0.0, 0.0, 0.0], 0.6);
        assert!(t[0] > 0.0 && t[1] < 0.0);
        // Two landmarks, in order on a three-node path.
        assert_eq!(
            monotone_alignment(&[vec![1.0, 0.0, 0.0], vec![0.0, 0.0, 1.0]]),
            2.0
        );
        // Out of order: only one can count.
        assert_eq!(
            monotone_alignment(&[vec![0.0, 0.0, 1.0], vec![1.0, 0.0, 0.0]]),
            1.0
        );
    }
}
