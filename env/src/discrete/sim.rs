//! The discrete navigation-graph simulator, with Matterport3D simulator (MatterSim) semantics.
//!
//! The state is a scan, a viewpoint, a heading and an elevation. The candidates are the
//! neighbouring viewpoints of the navigation graph, each with its heading and elevation
//! relative to the agent's view and its distance, sorted as MatterSim sorts
//! `navigableLocations`: by angular distance `sqrt(rel_heading² + rel_elevation²)` from the view
//! centre, ties broken by viewpoint id. Unlike MatterSim's restricted navigation, every
//! neighbour is offered (the panoramic action space that VLN agents use). Moving to a candidate
//! turns the agent to face the direction it travelled; STOP ends the episode; a step limit
//! (15 decisions by default) truncates it.

use std::f64::consts::PI;
use std::sync::Arc;

use spatialnav_scenes::NavGraph;

use crate::error::{EnvError, Result};
use crate::observe::observation::{
    AgentPlace, CandidateView, HistoryStep, ObjectView, Observation, Privileged,
};
use crate::observe::observer::Components;
use crate::task::episode::{Episode, VisibleObject, VisibleObjects};

/// How a discrete episode runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteConfig {
    /// Decisions (moves) after which the episode is truncated if the agent has not stopped.
    pub max_steps: usize,
    /// Reward added when STOP is called within the success radius.
    pub success_reward: f64,
    /// Reward added (negated) when STOP is called outside it.
    pub failure_penalty: f64,
}

/// The decisions an episode may take before it truncates, unless configured: R2R's usual 15.
pub const DEFAULT_MAX_STEPS: usize = 15;

impl Default for DiscreteConfig {
    fn default() -> Self {
        Self {
            max_steps: DEFAULT_MAX_STEPS,
            success_reward: 3.0,
            failure_penalty: 3.0,
        }
    }
}

/// The success radius of R2R, in metres of shortest-path distance.
pub const SUCCESS_DISTANCE: f64 = 3.0;

/// The pose of the agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentState {
    /// The index of the current viewpoint in the scan's graph.
    pub viewpoint: usize,
    /// Heading in radians in `[0, 2π)` (0 = +y, clockwise positive).
    pub heading: f64,
    /// Elevation in radians (positive up).
    pub elevation: f64,
}

/// A neighbouring viewpoint the agent can move to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Its index in the scan's graph.
    pub viewpoint: usize,
    /// Heading relative to the agent's heading, in `(-π, π]`; positive = to the right.
    pub rel_heading: f64,
    /// Elevation relative to the agent's elevation, in radians; positive = up.
    pub rel_elevation: f64,
    /// The distance to it, in metres.
    pub distance: f64,
}

/// What the agent decides.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// End the episode here, optionally naming the object it found (REVERIE).
    Stop {
        /// The predicted object id.
        object: Option<String>,
    },
    /// Move to the candidate at this index of the current candidate list.
    Move(usize),
    /// Stay where it is for one decision: what an action outside the candidate list does in the
    /// Gymnasium envs (learners sample padded slots; raising there would end their runs).
    Stay,
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// The reward: progress towards the goal (metres of shortest-path distance) for a move;
    /// plus the success reward or minus the failure penalty for STOP.
    pub reward: f64,
    /// The agent called STOP.
    pub terminated: bool,
    /// The step limit was reached.
    pub truncated: bool,
}

/// Wraps an angle to `(-π, π]`.
pub fn wrap_angle(a: f64) -> f64 {
    let mut x = a % (2.0 * PI);
    if x <= -PI {
        x += 2.0 * PI;
    } else if x > PI {
        x -= 2.0 * PI;
    }
    x
}

/// Wraps a heading to `[0, 2π)`.
pub fn wrap_heading(a: f64) -> f64 {
    let x = a.rem_euclid(2.0 * PI);
    if x >= 2.0 * PI {
        0.0
    } else {
        x
    }
}

/// One agent in one episode on a navigation graph.
#[derive(Debug, Clone)]
pub struct DiscreteSim {
    graph: Arc<NavGraph>,
    episode: Arc<Episode>,
    visible: Arc<VisibleObjects>,
    config: DiscreteConfig,
    goals: Vec<usize>,
    state: AgentState,
    candidates: Vec<Candidate>,
    trajectory: Vec<AgentState>,
    steps: usize,
    done: bool,
    predicted_object: Option<String>,
}

impl DiscreteSim {
    /// Starts an episode: at `path[0]` with the episode's heading and elevation 0.
    pub fn new(
        graph: Arc<NavGraph>,
        episode: Arc<Episode>,
        visible: Arc<VisibleObjects>,
        config: DiscreteConfig,
    ) -> Result<Self> {
        if graph.scan() != episode.scan {
            return Err(EnvError::Config(format!(
                "episode {} is in scan {} but the graph is of scan {}",
                episode.instr_id,
                episode.scan,
                graph.scan()
            )));
        }
        let start = graph.require(episode.start()).map_err(|e| {
            EnvError::Config(format!(
                "episode {}: start viewpoint: {e}",
                episode.instr_id
            ))
        })?;
        let goals = episode
            .goal_viewpoints()
            .into_iter()
            .map(|g| graph.require(g))
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| {
                EnvError::Config(format!("episode {}: goal viewpoint: {e}", episode.instr_id))
            })?;
        let state = AgentState {
            viewpoint: start,
            heading: wrap_heading(episode.heading),
            elevation: 0.0,
        };
        let mut sim = Self {
            graph,
            episode,
            visible,
            config,
            goals,
            state,
            candidates: Vec::new(),
            trajectory: vec![state],
            steps: 0,
            done: false,
            predicted_object: None,
        };
        sim.update_candidates();
        Ok(sim)
    }

    fn update_candidates(&mut self) {
        let s = self.state;
        self.candidates.clear();
        self.candidates.extend(
            self.graph
                .neighbours(s.viewpoint)
                .iter()
                .map(|e| Candidate {
                    viewpoint: e.to,
                    rel_heading: wrap_angle(e.heading - s.heading),
                    rel_elevation: e.elevation - s.elevation,
                    distance: e.length,
                }),
        );
        let graph = &self.graph;
        self.candidates.sort_by(|a, b| {
            let da = a.rel_heading.hypot(a.rel_elevation);
            let db = b.rel_heading.hypot(b.rel_elevation);
            da.total_cmp(&db).then_with(|| {
                graph
                    .viewpoint(a.viewpoint)
                    .id
                    .cmp(&graph.viewpoint(b.viewpoint).id)
            })
        });
    }

    /// Takes one action.
    ///
    /// Errors (without changing the state) when the episode is over or the candidate index is
    /// out of range.
    pub fn step(&mut self, action: &Action) -> Result<StepResult> {
        if self.done {
            return Err(EnvError::InvalidAction(format!(
                "episode {} is over: reset before stepping again",
                self.episode.instr_id
            )));
        }
        match action {
            Action::Stop { object } => {
                self.done = true;
                self.predicted_object = object.clone();
                let bonus = if self.goal_distance() < SUCCESS_DISTANCE {
                    self.config.success_reward
                } else {
                    -self.config.failure_penalty
                };
                Ok(StepResult {
                    reward: bonus,
                    terminated: true,
                    truncated: false,
                })
            }
            Action::Stay => {
                self.steps += 1;
                let truncated = self.steps >= self.config.max_steps;
                self.done = truncated;
                Ok(StepResult {
                    reward: 0.0,
                    terminated: false,
                    truncated,
                })
            }
            Action::Move(k) => {
                let Some(c) = self.candidates.get(*k).copied() else {
                    return Err(EnvError::InvalidAction(format!(
                        "episode {}: candidate {k} does not exist at viewpoint {} ({} candidates)",
                        self.episode.instr_id,
                        self.graph.viewpoint(self.state.viewpoint).id,
                        self.candidates.len()
                    )));
                };
                let before = self.goal_distance();
                self.state = AgentState {
                    viewpoint: c.viewpoint,
                    heading: wrap_heading(self.state.heading + c.rel_heading),
                    elevation: self.state.elevation,
                };
                self.trajectory.push(self.state);
                self.steps += 1;
                self.update_candidates();
                let truncated = self.steps >= self.config.max_steps;
                self.done = truncated;
                Ok(StepResult {
                    reward: before - self.goal_distance(),
                    terminated: false,
                    truncated,
                })
            }
        }
    }

    /// The graph of the scan.
    pub fn graph(&self) -> &Arc<NavGraph> {
        &self.graph
    }

    /// The episode.
    pub fn episode(&self) -> &Arc<Episode> {
        &self.episode
    }

    /// The current pose.
    pub fn state(&self) -> AgentState {
        self.state
    }

    /// The id of the current viewpoint.
    pub fn viewpoint_id(&self) -> &str {
        &self.graph.viewpoint(self.state.viewpoint).id
    }

    /// The camera position of the current viewpoint.
    pub fn position(&self) -> [f64; 3] {
        self.graph.viewpoint(self.state.viewpoint).position
    }

    /// The current candidates, in action order.
    pub fn candidates(&self) -> &[Candidate] {
        &self.candidates
    }

    /// The objects visible from the current viewpoint (REVERIE; empty otherwise).
    pub fn visible_objects(&self) -> &[VisibleObject] {
        self.visible.at(&self.episode.scan, self.viewpoint_id())
    }

    /// Every pose so far, the start first.
    pub fn trajectory(&self) -> &[AgentState] {
        &self.trajectory
    }

    /// The trajectory as viewpoint ids.
    pub fn trajectory_ids(&self) -> Vec<String> {
        self.trajectory
            .iter()
            .map(|s| self.graph.viewpoint(s.viewpoint).id.clone())
            .collect()
    }

    /// The object named at STOP, if any.
    pub fn predicted_object(&self) -> Option<&str> {
        self.predicted_object.as_deref()
    }

    /// Moves taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Whether the episode has ended (STOP or the step limit).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The configuration.
    pub fn config(&self) -> &DiscreteConfig {
        &self.config
    }

    /// The goal viewpoints' indices.
    pub fn goals(&self) -> &[usize] {
        &self.goals
    }

    /// The shortest-path distance from the current viewpoint to the nearest goal viewpoint.
    pub fn goal_distance(&self) -> f64 {
        self.goals
            .iter()
            .map(|&g| self.graph.shortest_distance(self.state.viewpoint, g))
            .fold(f64::INFINITY, f64::min)
    }

    /// The history entry of the last move, when the trajectory has at least two poses: the
    /// place left and the place reached.
    pub fn history_step(&self) -> Option<HistoryStep> {
        let n = self.trajectory.len();
        (n >= 2).then(|| HistoryStep {
            place: self
                .graph
                .viewpoint(self.trajectory[n - 2].viewpoint)
                .id
                .clone(),
            chosen: self
                .graph
                .viewpoint(self.trajectory[n - 1].viewpoint)
                .id
                .clone(),
        })
    }

    /// Where the agent is, as the [`Observer`](crate::observe::observer::Observer) reads it.
    pub fn place(&self) -> AgentPlace {
        let graph = &self.graph;
        AgentPlace {
            scan: graph.scan().to_string(),
            place: Some(self.state.viewpoint),
            position: self.position(),
            heading: self.state.heading,
            candidates: self
                .candidates
                .iter()
                .map(|c| graph.viewpoint(c.viewpoint).position)
                .collect(),
            trail: self
                .trajectory
                .iter()
                .map(|s| graph.viewpoint(s.viewpoint).position)
                .collect(),
        }
    }

    /// What a policy sees now, with the scene-graph `components` built for [`Self::place`];
    /// the goal goes in only when `privileged` (the oracle's channel).
    pub fn observation(&self, components: Components, privileged: bool) -> Observation {
        let graph = &self.graph;
        let id = |v: usize| graph.viewpoint(v).id.clone();
        let history = self
            .trajectory
            .windows(2)
            .map(|w| HistoryStep {
                place: id(w[0].viewpoint),
                chosen: id(w[1].viewpoint),
            })
            .collect();
        self.observation_with_history(components, privileged, history)
    }

    /// [`Self::observation`] with the history given: a runner that keeps it across steps
    /// (see [`Self::history_step`]) builds each observation in time independent of the
    /// episode's length.
    pub fn observation_with_history(
        &self,
        components: Components,
        privileged: bool,
        history: Vec<HistoryStep>,
    ) -> Observation {
        let graph = &self.graph;
        let id = |v: usize| graph.viewpoint(v).id.clone();
        Observation {
            task: self.episode.task,
            instr_id: self.episode.instr_id.clone(),
            scan: self.episode.scan.clone(),
            instruction: self.episode.instruction.clone(),
            step: self.steps,
            max_steps: self.config.max_steps,
            place: id(self.state.viewpoint),
            position: self.position(),
            heading: self.state.heading,
            elevation: self.state.elevation,
            history,
            candidates: self
                .candidates
                .iter()
                .enumerate()
                .map(|(k, c)| CandidateView {
                    slot: k + 1,
                    id: id(c.viewpoint),
                    rel_heading: c.rel_heading,
                    rel_elevation: c.rel_elevation,
                    distance: c.distance,
                    position: graph.viewpoint(c.viewpoint).position,
                })
                .collect(),
            visible_objects: self
                .visible_objects()
                .iter()
                .map(|o| ObjectView {
                    id: o.obj_id.clone(),
                    name: o.name.clone(),
                })
                .collect(),
            components,
            privileged: privileged.then(|| Privileged {
                oracle_action: self.oracle_action(),
                goal_distance: self.goal_distance(),
            }),
        }
    }

    /// The action a shortest-path expert takes here: STOP at a goal (naming the target object,
    /// if any), else the move to the first viewpoint of a shortest path to the nearest goal.
    /// STOP as well when no goal can be reached.
    pub fn oracle_action(&self) -> Action {
        let here = self.state.viewpoint;
        let nearest = self.goals.iter().copied().min_by(|&a, &b| {
            self.graph
                .shortest_distance(here, a)
                .total_cmp(&self.graph.shortest_distance(here, b))
        });
        let stop = Action::Stop {
            object: self.episode.target.as_ref().map(|t| t.obj_id.clone()),
        };
        match nearest.and_then(|g| self.graph.next_hop(here, g)) {
            Some(next) => self
                .candidates
                .iter()
                .position(|c| c.viewpoint == next)
                .map(Action::Move)
                .unwrap_or(stop),
            None => stop,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::episode::Task;
    use spatialnav_scenes::Viewpoint;

    /// A plus-shaped graph: centre c at the origin, n (+y), e (+x), s (−y), w (−x), 2 m away.
    fn plus() -> Arc<NavGraph> {
        let at = |id: &str, x: f64, y: f64| Viewpoint {
            id: id.into(),
            position: [x, y, 1.5],
            height: None,
        };
        let vps = vec![
            at("c", 0.0, 0.0),
            at("n", 0.0, 2.0),
            at("e", 2.0, 0.0),
            at("s", 0.0, -2.0),
            at("w", -2.0, 0.0),
        ];
        Arc::new(NavGraph::new(
            "plus",
            vps,
            &[(0, 1), (0, 2), (0, 3), (0, 4)],
        ))
    }

    fn episode(heading: f64, goal: &str) -> Arc<Episode> {
        Arc::new(Episode {
            task: Task::R2r,
            instr_id: "1_0".into(),
            path_id: "1".into(),
            scan: "plus".into(),
            path: vec!["c".into(), goal.into()],
            heading,
            instruction: "go".into(),
            distance: 2.0,
            target: None,
        })
    }

    fn sim(heading: f64, goal: &str) -> DiscreteSim {
        DiscreteSim::new(
            plus(),
            episode(heading, goal),
            Arc::default(),
            DiscreteConfig::default(),
        )
        .unwrap()
    }

    #[test]
    fn candidates_follow_mattersim_headings_and_order() {
        let s = sim(0.0, "e");
        let ids: Vec<&str> = s
            .candidates()
            .iter()
            .map(|c| s.graph().viewpoint(c.viewpoint).id.as_str())
            .collect();
        // Facing +y: n straight ahead, e and w a quarter turn (ties by id), s behind.
        assert_eq!(ids, vec!["n", "e", "w", "s"]);
        let e = s.candidates()[1];
        assert!(
            (e.rel_heading - PI / 2.0).abs() < 1e-12,
            "east is to the right: {}",
            e.rel_heading
        );
        assert!((s.candidates()[2].rel_heading + PI / 2.0).abs() < 1e-12);
        assert!((s.candidates()[3].rel_heading.abs() - PI).abs() < 1e-12);
        assert!((e.distance - 2.0).abs() < 1e-12);
    }

    #[test]
    fn moving_faces_the_direction_travelled_and_stop_ends() {
        let mut s = sim(0.0, "e");
        let r = s.step(&Action::Move(1)).unwrap();
        assert_eq!(s.viewpoint_id(), "e");
        assert!((s.state().heading - PI / 2.0).abs() < 1e-12);
        assert!((r.reward - 2.0).abs() < 1e-12, "2 m of progress");
        // From e, facing +x, the only candidate (c) is behind.
        assert!((s.candidates()[0].rel_heading.abs() - PI).abs() < 1e-12);
        let r = s.step(&Action::Stop { object: None }).unwrap();
        assert!(r.terminated && r.reward > 0.0);
        assert!(s.step(&Action::Move(0)).is_err());
        assert_eq!(s.trajectory_ids(), vec!["c", "e"]);
    }

    #[test]
    fn oracle_walks_the_shortest_path() {
        let mut s = sim(1.0, "w");
        let a = s.oracle_action();
        s.step(&a).unwrap();
        assert_eq!(s.viewpoint_id(), "w");
        assert_eq!(s.oracle_action(), Action::Stop { object: None });
    }

    #[test]
    fn step_limit_truncates_and_bad_index_errors() {
        let mut s = DiscreteSim::new(
            plus(),
            episode(0.0, "n"),
            Arc::default(),
            DiscreteConfig {
                max_steps: 2,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(s.step(&Action::Move(9)).is_err());
        assert!(!s.step(&Action::Move(0)).unwrap().truncated);
        assert!(s.step(&Action::Move(0)).unwrap().truncated);
        assert!(s.is_done());
    }

    #[test]
    fn angles_wrap() {
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_heading(-0.5) - (2.0 * PI - 0.5)).abs() < 1e-12);
    }
}
