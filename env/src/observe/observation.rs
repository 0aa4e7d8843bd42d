//! What a policy decides from: the [`Observation`] of one step, and the [`AgentPlace`] the
//! [`Observer`](super::observer::Observer) builds its scene-graph components from.
//!
//! Design: both types describe an agent by what it could know, not by the simulator that
//! moves it. A candidate is a place with an id, a direction and a position; whether it is a
//! graph viewpoint (the discrete env) or a predicted waypoint (the continuous env) is the
//! simulator's business, so one observation type and one observer serve both. The goal is not
//! in an observation: it reaches only a policy that declared it needs it, through
//! [`Observation::privileged`].

use crate::discrete::sim::Action;
use crate::task::episode::Task;

use super::observer::Components;

/// Where an agent is, as the observer needs it: the scene, the pose, the candidates'
/// positions (numbered from 1 in order, as the actions that move there) and the trail walked.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentPlace {
    /// The scene (scan) the agent is in.
    pub scan: String,
    /// A fixed place the agent stands on whose panorama may be cached and reused (a graph
    /// viewpoint's index); `None` renders the panorama for this position alone.
    pub place: Option<usize>,
    /// The agent's position (metres, z up).
    pub position: [f64; 3],
    /// The heading (radians, 0 = +y, clockwise positive).
    pub heading: f64,
    /// The candidates' positions, in the order of the candidate list.
    pub candidates: Vec<[f64; 3]>,
    /// The positions walked so far, start first, ending here.
    pub trail: Vec<[f64; 3]>,
}

/// A place the agent can move to.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateView {
    /// The action number that moves there (1-based; 0 is STOP).
    pub slot: usize,
    /// The place's id (a viewpoint id on a graph, a waypoint id in continuous space).
    pub id: String,
    /// Heading relative to the agent's, radians in `(-π, π]`, positive to the right.
    pub rel_heading: f64,
    /// Elevation relative to the agent's, radians, positive up.
    pub rel_elevation: f64,
    /// The distance to it, metres.
    pub distance: f64,
    /// Its position (metres, z up).
    pub position: [f64; 3],
}

/// One step of the way walked so far.
#[derive(Debug, Clone, PartialEq)]
pub struct HistoryStep {
    /// The place the agent stood on.
    pub place: String,
    /// The candidate it moved to from there.
    pub chosen: String,
}

/// An object the agent sees from where it stands (REVERIE).
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectView {
    /// The object id, as a STOP decision names it.
    pub id: String,
    /// Its annotated name.
    pub name: String,
}

/// What only the oracle may read: the goal, through the expert's next action.
#[derive(Debug, Clone, PartialEq)]
pub struct Privileged {
    /// The shortest-path expert's action here.
    pub oracle_action: Action,
    /// The distance to the nearest goal, metres.
    pub goal_distance: f64,
}

/// Everything a policy sees at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// The task.
    pub task: Task,
    /// The episode's instruction id.
    pub instr_id: String,
    /// The scene.
    pub scan: String,
    /// The instruction.
    pub instruction: String,
    /// Decisions taken so far in this episode (0 at the start).
    pub step: usize,
    /// The step limit of the episode.
    pub max_steps: usize,
    /// The id of the place the agent stands on.
    pub place: String,
    /// The agent's position (metres, z up).
    pub position: [f64; 3],
    /// The heading (radians, 0 = +y, clockwise positive).
    pub heading: f64,
    /// The elevation (radians, positive up).
    pub elevation: f64,
    /// The way walked so far, oldest first: each place left and the candidate taken there.
    pub history: Vec<HistoryStep>,
    /// The places the agent can move to; `Action::Move(k)` moves to `candidates[k]`.
    pub candidates: Vec<CandidateView>,
    /// The objects visible from here (REVERIE; empty for R2R).
    pub visible_objects: Vec<ObjectView>,
    /// The scene-graph components the policy asked for.
    pub components: Components,
    /// The goal, for a policy that declared it needs it (the oracle); `None` otherwise.
    pub privileged: Option<Privileged>,
}

impl Observation {
    /// The candidate with this id.
    pub fn candidate(&self, id: &str) -> Option<&CandidateView> {
        self.candidates.iter().find(|c| c.id == id)
    }

    /// The action that moves to the candidate with this id.
    pub fn move_to(&self, id: &str) -> Option<Action> {
        self.candidates
            .iter()
            .position(|c| c.id == id)
            .map(Action::Move)
    }

    /// The candidate whose direction is nearest the agent's heading, if any.
    pub fn nearest_heading(&self) -> Option<usize> {
        self.candidates
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.rel_heading.abs().total_cmp(&b.1.rel_heading.abs()))
            .map(|(k, _)| k)
    }
}
