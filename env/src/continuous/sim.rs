//! The continuous simulator: an agent in one scene, stepped by low-level actions or by
//! waypoints, with its geodesic distance to the goal and an oracle.
//!
//! Design:
//! - [`ContinuousScene`] is what is built once per scene and agent: the collision world, the
//!   mover and the navigable grid. It is shared (`Arc`) by every simulator of that scene.
//! - [`ContinuousSim`] is one episode at a time: `reset` computes the goal's distance field
//!   once and checks the start; `step` moves or turns; `distance_to_goal` is a lookup.
//! - Turns and tilts only change angles; MOVE_FORWARD goes through
//!   [`ContinuousScene::forward`]: on open level floor, where the grid vouches for the whole
//!   corridor, the fast path moves the feet one step without the controller (its result to
//!   within 1e-8 m); elsewhere the controller. [`ContinuousSim::set_fast_path`] turns the
//!   fast path off ([`ContinuousScene::forward_exact`]). The oracle judges its moves with the
//!   same function as the steps.
//! - The last 8 forward moves are kept by their exact start and heading (a move depends on
//!   nothing else): the oracle judges the very moves it then takes, so each of its forward
//!   steps is found there.
//! - Every action, STOP included, counts a step, and the episode ends at STOP or after
//!   `max_steps`. The trail appends a position only when it changes (as VLN-CE's nDTW does).
//! - The oracle (a geodesic follower) reads the goal through the distance field: it aims at
//!   the farthest point down the field's descent that it can walk to straight (up to 1.5 m);
//!   it turns toward it when it is off by more than a turn (unless moving on gains half a
//!   step and moving after the turn would gain less); within a turn it moves forward
//!   when that gains at least 30 % of a step, else turns when off by more than half a turn,
//!   else moves forward if that gains at all; and when nothing ahead gains it takes whichever
//!   of forward, left or right (judged by the move after the turn) gains most. It stops within
//!   one forward step of the goal.

use std::sync::Arc;

use super::frame::{finite3, heading_direction, heading_of, wrap_angle};
use super::geodesic::{DistanceField, SNAP_RADIUS};
use super::motion::{AgentConfig, CollisionWorld, MoveOutcome, Mover, OFFSET};
use super::navgrid::{NavGrid, NavGridConfig, NONE};
use super::waypoints::{propose, Waypoint, WaypointConfig};
use crate::error::{EnvError, Result};
use spatialnav_scenes::{SceneError, TriMesh};

/// VLN-CE's low-level actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LowLevelAction {
    /// End the episode.
    Stop,
    /// Move one forward step.
    MoveForward,
    /// Turn left (counter-clockwise) by the turn angle.
    TurnLeft,
    /// Turn right (clockwise) by the turn angle.
    TurnRight,
    /// Tilt the view up by the tilt angle (RxR-CE).
    LookUp,
    /// Tilt the view down by the tilt angle (RxR-CE).
    LookDown,
}

impl LowLevelAction {
    /// Every action, in VLN-CE's numbering: 0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT,
    /// 3 TURN_RIGHT, 4 LOOK_UP, 5 LOOK_DOWN.
    pub const ALL: [LowLevelAction; 6] = [
        Self::Stop,
        Self::MoveForward,
        Self::TurnLeft,
        Self::TurnRight,
        Self::LookUp,
        Self::LookDown,
    ];

    /// VLN-CE's number of the action (its index in [`Self::ALL`]).
    pub fn number(self) -> u8 {
        Self::ALL.iter().position(|&a| a == self).unwrap_or(0) as u8
    }

    /// VLN-CE's name of the action (`"MOVE_FORWARD"`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Stop => "STOP",
            Self::MoveForward => "MOVE_FORWARD",
            Self::TurnLeft => "TURN_LEFT",
            Self::TurnRight => "TURN_RIGHT",
            Self::LookUp => "LOOK_UP",
            Self::LookDown => "LOOK_DOWN",
        }
    }
}

/// What is built once per scene and agent.
#[derive(Debug)]
pub struct ContinuousScene {
    world: CollisionWorld,
    mover: Mover,
    grid: NavGrid,
    /// The mesh, rasterised on the first depth image.
    views: super::depth::SceneViews,
}

impl ContinuousScene {
    /// The collision world, mover and navigable grid of a mesh for an agent.
    pub fn new(mesh: &TriMesh, agent: &AgentConfig) -> Result<Self> {
        let mover = Mover::new(agent)?;
        let world = CollisionWorld::from_mesh(mesh)?;
        let grid = NavGrid::build(mesh, &NavGridConfig::for_agent(agent))?;
        let views = super::depth::SceneViews::new(mesh);
        Ok(Self {
            world,
            mover,
            grid,
            views,
        })
    }

    /// Where the agent can stand at a floor-level point given by a dataset: the point itself,
    /// or, when the capsule standing there overlaps the mesh (a viewpoint on a tread narrower
    /// than the capsule, which then rests on the nosing of the step above), the point lifted
    /// by the least whole centimetre up to one step (`max_climb`) that frees it; `None` when
    /// none does. [`ContinuousSim::reset`] itself refuses a start inside geometry.
    pub fn standing_point(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        let climb = (self.mover.config().max_climb * 100.0).floor() as usize;
        (0..=climb)
            .map(|cm| [p[0], p[1], p[2] + cm as f64 / 100.0])
            .find(|q| {
                let feet = [q[0], q[1], q[2] + OFFSET + 0.02];
                !self.mover.intersects(&self.world, feet)
            })
    }

    /// The collision world.
    pub fn world(&self) -> &CollisionWorld {
        &self.world
    }

    /// The mover (and through it the agent's configuration).
    pub fn mover(&self) -> &Mover {
        &self.mover
    }

    /// The navigable grid.
    pub fn grid(&self) -> &NavGrid {
        &self.grid
    }

    /// The mesh's rasteriser, built on the first call and kept.
    pub fn rasteriser(&self) -> Result<&crate::render::raster::Rasteriser> {
        self.views.rasteriser()
    }

    /// One MOVE_FORWARD from `feet` facing `heading`: the open-floor fast path when it applies
    /// ([`Self::fast_forward`]), else the controller ([`Self::forward_exact`]). Both give the
    /// same place (within 1e-6 m) and collision flag wherever the fast path applies.
    pub fn forward(&self, feet: [f64; 3], heading: f64) -> MoveOutcome {
        self.fast_forward(feet, heading)
            .unwrap_or_else(|| self.forward_exact(feet, heading))
    }

    /// One MOVE_FORWARD always through the controller ([`Mover::forward`]), never the fast
    /// path: the reference the fast path is tested against.
    pub fn forward_exact(&self, feet: [f64; 3], heading: f64) -> MoveOutcome {
        self.mover.forward(&self.world, feet, heading)
    }

    /// The open-floor fast path of a MOVE_FORWARD, when it applies: the agent rests on open
    /// floor (its feet `offset` above it) and the move's whole corridor, the capsule's
    /// radius, the controller's gap and [`FAST_PATH_MARGIN`] around the step, is open floor
    /// at that height ([`NavGrid::corridor_open`]). The controller would meet nothing there
    /// but the floor it glides over, so the feet go exactly one step along the heading,
    /// `offset` above that floor (where the controller puts them on level floor), without a
    /// collision. `None` where it does not apply.
    pub fn fast_forward(&self, feet: [f64; 3], heading: f64) -> Option<MoveOutcome> {
        if !finite3(feet) || !heading.is_finite() {
            return None;
        }
        let agent = self.mover.config();
        let [dx, dy] = heading_direction(heading);
        let to = [
            feet[0] + dx * agent.forward_step,
            feet[1] + dy * agent.forward_step,
        ];
        let reach = agent.radius + OFFSET + FAST_PATH_MARGIN;
        let floor = self.grid.corridor_open(feet, to, reach, REST_TOLERANCE)?;
        Some(MoveOutcome {
            position: [to[0], to[1], floor + OFFSET],
            collided: false,
            wall_contacts: 0,
            undone: false,
            fast_path: true,
        })
    }
}

/// Room (m) the fast path keeps beyond the capsule's radius and the controller's gap. (The
/// controller's ground detection looks 6 cm around, but a wall found there cannot change a
/// move that touches nothing: the floor already grounds the capsule.)
pub const FAST_PATH_MARGIN: f64 = 0.02;

/// How far (m) the feet may be from `offset` above an open floor for the fast path to apply
/// (it puts them exactly there, as the controller does on level floor): a start settled by a
/// shape cast ([`Mover::settle`]) is only within about 1.5e-3 m of that gap.
pub const REST_TOLERANCE: f64 = 1.5e-3;

/// The agent's state in an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentState {
    /// The feet: the bottom of the capsule, `offset` above the floor.
    pub position: [f64; 3],
    /// Heading (radians, 0 = +y, clockwise positive), in `(−π, π]`.
    pub heading: f64,
    /// Elevation of the view (radians, positive up).
    pub elevation: f64,
    /// Actions taken, STOP included.
    pub steps: usize,
    /// Forward moves that counted as collisions.
    pub collisions: usize,
    /// Actions since the position last changed (turns, looks and blocked moves).
    pub still: usize,
    /// Positions visited, appended only when the position changes.
    pub trail: Vec<[f64; 3]>,
    /// Whether the episode is over (STOP, or `max_steps` reached).
    pub done: bool,
    /// Whether the episode ended with STOP.
    pub stopped: bool,
}

/// The result of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// Whether a forward move collided (for a waypoint: any of its moves).
    pub collided: bool,
    /// Whether the episode is over.
    pub done: bool,
    /// Low-level actions taken (1, or the waypoint's turns and moves).
    pub actions: usize,
}

/// The continuous simulator of one scene, one episode at a time.
#[derive(Debug)]
pub struct ContinuousSim {
    scene: Arc<ContinuousScene>,
    waypoint_config: WaypointConfig,
    state: AgentState,
    field: Option<DistanceField>,
    candidates: Option<Vec<Waypoint>>,
    /// Forward moves stepped since the simulator was made, and how many of them took the
    /// fast path.
    forward_moves: usize,
    fast_moves: usize,
    /// Whether forward moves go through [`ContinuousScene::forward`] (with the fast path) or
    /// [`ContinuousScene::forward_exact`].
    fast_path: bool,
    /// The last few forward moves, by exact start and heading.
    memo: std::sync::Mutex<MoveMemo>,
}

/// The results of the last [`MoveMemo::CAPACITY`] forward moves made, by the exact bits of
/// their start and heading. A move is a function of those alone (the scene never changes),
/// so a hit changes nothing but the time: the oracle judges the very move it then takes, and
/// an agent at a wall turning back and forth may meet the same move again.
#[derive(Debug, Default)]
struct MoveMemo {
    entries: Vec<([u64; 4], MoveOutcome)>,
    next: usize,
}

impl MoveMemo {
    const CAPACITY: usize = 8;

    fn key(feet: [f64; 3], heading: f64) -> [u64; 4] {
        [
            feet[0].to_bits(),
            feet[1].to_bits(),
            feet[2].to_bits(),
            heading.to_bits(),
        ]
    }

    fn get(&self, key: &[u64; 4]) -> Option<MoveOutcome> {
        self.entries.iter().find(|e| &e.0 == key).map(|e| e.1)
    }

    fn put(&mut self, key: [u64; 4], out: MoveOutcome) {
        if self.entries.len() < Self::CAPACITY {
            self.entries.push((key, out));
        } else {
            self.entries[self.next] = (key, out);
            self.next = (self.next + 1) % Self::CAPACITY;
        }
    }
}

/// The oracle's lookahead along the field's descent (m).
const LOOKAHEAD: f64 = 1.5;

impl ContinuousSim {
    /// A simulator of a scene, with VLN-CE's waypoint space; call [`Self::reset`] first.
    pub fn new(scene: Arc<ContinuousScene>) -> Self {
        Self::with_waypoints(scene, WaypointConfig::default()).expect("the default is valid")
    }

    /// A simulator with another waypoint configuration (checked).
    pub fn with_waypoints(scene: Arc<ContinuousScene>, waypoints: WaypointConfig) -> Result<Self> {
        waypoints.validate()?;
        Ok(Self {
            scene,
            waypoint_config: waypoints,
            state: AgentState {
                position: [0.0; 3],
                heading: 0.0,
                elevation: 0.0,
                steps: 0,
                collisions: 0,
                still: 0,
                trail: Vec::new(),
                done: true,
                stopped: false,
            },
            field: None,
            candidates: None,
            forward_moves: 0,
            fast_moves: 0,
            fast_path: true,
            memo: Default::default(),
        })
    }

    /// The scene.
    pub fn scene(&self) -> &ContinuousScene {
        &self.scene
    }

    /// The agent's configuration.
    pub fn agent(&self) -> &AgentConfig {
        self.scene.mover.config()
    }

    /// The agent's state.
    pub fn state(&self) -> &AgentState {
        &self.state
    }

    /// Whether forward moves (the steps and the oracle's look-ahead) may take the open-floor
    /// fast path, [`ContinuousScene::forward`] (the default), or always go through the
    /// controller, [`ContinuousScene::forward_exact`] (for checking the fast path, or timing
    /// without it).
    pub fn set_fast_path(&mut self, on: bool) {
        self.fast_path = on;
        *self.memo.lock().unwrap_or_else(|e| e.into_inner()) = MoveMemo::default();
    }

    fn forward(&self, feet: [f64; 3], heading: f64) -> MoveOutcome {
        let key = MoveMemo::key(feet, heading);
        // A poisoned memo still holds only finished results.
        let mut memo = self.memo.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(out) = memo.get(&key) {
            return out;
        }
        let out = if self.fast_path {
            self.scene.forward(feet, heading)
        } else {
            self.scene.forward_exact(feet, heading)
        };
        memo.put(key, out);
        out
    }

    /// The share of the forward moves stepped since the simulator was made (over every
    /// episode) that took the open-floor fast path; `None` before the first.
    pub fn fast_path_share(&self) -> Option<f64> {
        (self.forward_moves > 0).then(|| self.fast_moves as f64 / self.forward_moves as f64)
    }

    /// Starts an episode: the agent stands at `start` (a floor-level point) facing `heading`;
    /// the goal is `goal` (a floor-level point). Computes the goal's distance field. Fails,
    /// naming the point, for non-finite input, a goal on no floor, a start inside geometry,
    /// not above a floor, off the navigable grid, or that cannot reach the goal.
    pub fn reset(&mut self, start: [f64; 3], heading: f64, goal: [f64; 3]) -> Result<()> {
        let invalid = |m: String| EnvError::Scene(SceneError::Invalid(m));
        if !finite3(start) || !heading.is_finite() {
            return Err(invalid(format!(
                "start {start:?} with heading {heading} is not a finite pose"
            )));
        }
        let field = DistanceField::new(&self.scene.grid, goal)?;
        let s = &self.scene;
        let lifted = [start[0], start[1], start[2] + OFFSET + 0.02];
        if s.mover.intersects(&s.world, lifted) {
            return Err(invalid(format!(
                "start ({:.3}, {:.3}, {:.3}) is inside geometry: the agent's capsule (radius {} m, height {} m) standing there overlaps the mesh",
                start[0], start[1], start[2], self.agent().radius, self.agent().height
            )));
        }
        let feet = s.mover.settle(&s.world, lifted, 0.3).ok_or_else(|| {
            invalid(format!(
                "start ({:.3}, {:.3}, {:.3}) is not above a floor: nothing to stand on within 0.3 m below it",
                start[0], start[1], start[2]
            ))
        })?;
        if s.grid
            .nearby_nodes([feet[0], feet[1], feet[2] - OFFSET], SNAP_RADIUS)
            .is_empty()
        {
            return Err(invalid(format!(
                "start ({:.3}, {:.3}, {:.3}) is off the navigable grid: no place to stand within {SNAP_RADIUS} m at that height",
                start[0], start[1], start[2]
            )));
        }
        if field.distance(&s.grid, feet).is_none() {
            return Err(invalid(format!(
                "start ({:.3}, {:.3}, {:.3}) cannot reach the goal ({:.3}, {:.3}, {:.3}) over the navigable grid",
                start[0], start[1], start[2], goal[0], goal[1], goal[2]
            )));
        }
        self.state = AgentState {
            position: feet,
            heading: wrap_angle(heading),
            elevation: 0.0,
            steps: 0,
            collisions: 0,
            still: 0,
            trail: vec![feet],
            done: false,
            stopped: false,
        };
        self.field = Some(field);
        self.candidates = None;
        Ok(())
    }

    /// Where the agent's camera is, for the observers: `camera_height` above its feet, facing
    /// its heading, with the current waypoints as the candidates (their landing places at the
    /// same height) and the trail walked.
    pub fn agent_place(
        &mut self,
        scan: &str,
        camera_height: f64,
    ) -> crate::observe::observation::AgentPlace {
        let up = |p: [f64; 3]| [p[0], p[1], p[2] + camera_height];
        let candidates = self.waypoints().iter().map(|w| up(w.position)).collect();
        crate::observe::observation::AgentPlace {
            scan: scan.to_string(),
            place: None,
            position: up(self.state.position),
            heading: self.state.heading,
            candidates,
            trail: self.state.trail.iter().map(|&p| up(p)).collect(),
        }
    }

    /// Takes one low-level action. Fails when the episode is over (or not started) and for
    /// LOOK_UP / LOOK_DOWN when the agent has no tilt.
    pub fn step(&mut self, action: LowLevelAction) -> Result<StepOutcome> {
        if self.state.done {
            return Err(EnvError::InvalidAction(format!(
                "{}: the episode is over (or was never started with reset)",
                action.name()
            )));
        }
        let agent = self.scene.mover.config();
        let mut collided = false;
        let trail_before = self.state.trail.len();
        match action {
            LowLevelAction::Stop => self.state.stopped = true,
            LowLevelAction::MoveForward => {
                let out = self.forward(self.state.position, self.state.heading);
                self.forward_moves += 1;
                self.fast_moves += out.fast_path as usize;
                collided = out.collided;
                self.state.collisions += out.collided as usize;
                if out.position != self.state.position {
                    self.state.position = out.position;
                    self.state.trail.push(out.position);
                }
            }
            LowLevelAction::TurnLeft => {
                self.state.heading = wrap_angle(self.state.heading - agent.turn_angle)
            }
            LowLevelAction::TurnRight => {
                self.state.heading = wrap_angle(self.state.heading + agent.turn_angle)
            }
            LowLevelAction::LookUp | LowLevelAction::LookDown => {
                let Some(tilt) = agent.tilt_angle else {
                    return Err(EnvError::InvalidAction(format!(
                        "{}: agent {:?} has no tilt actions (only STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT)",
                        action.name(),
                        agent.name
                    )));
                };
                let sign = if action == LowLevelAction::LookUp {
                    1.0
                } else {
                    -1.0
                };
                self.state.elevation = (self.state.elevation + sign * tilt)
                    .clamp(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
            }
        }
        self.state.steps += 1;
        let moved = self.state.trail.len() > trail_before;
        self.state.still = if moved { 0 } else { self.state.still + 1 };
        if self.state.stopped || self.state.steps >= agent.max_steps {
            self.state.done = true;
        }
        if action != LowLevelAction::LookUp && action != LowLevelAction::LookDown {
            self.candidates = None;
        }
        Ok(StepOutcome {
            collided,
            done: self.state.done,
            actions: 1,
        })
    }

    /// Stays where it is for one action: what a Gymnasium env does with a waypoint slot that
    /// is not offered here (as the discrete env's padded candidate slots stay put). It counts
    /// as an action, so the step limit still ends the episode. Fails when the episode is over.
    pub fn stay(&mut self) -> Result<StepOutcome> {
        if self.state.done {
            return Err(EnvError::InvalidAction(
                "stay: the episode is over (or was never started with reset)".into(),
            ));
        }
        self.state.steps += 1;
        self.state.still += 1;
        if self.state.steps >= self.scene.mover.config().max_steps {
            self.state.done = true;
        }
        Ok(StepOutcome {
            collided: false,
            done: self.state.done,
            actions: 1,
        })
    }

    /// The waypoint candidates around the agent (computed once per pose).
    pub fn waypoints(&mut self) -> &[Waypoint] {
        if self.candidates.is_none() {
            let s = &self.scene;
            self.candidates = Some(propose(
                &s.grid,
                self.state.position,
                self.state.heading,
                s.mover.config(),
                &self.waypoint_config,
            ));
        }
        self.candidates.as_deref().unwrap_or(&[])
    }

    /// Goes to waypoint `k` of [`Self::waypoints`]: its turns, then its forward steps, as
    /// low-level actions (stopping early if the episode ends).
    pub fn step_waypoint(&mut self, k: usize) -> Result<StepOutcome> {
        self.step_waypoint_observed(k, |_, _| {})
    }

    /// [`Self::step_waypoint`], calling `on_step` after each low-level action with the action
    /// and the state it left (what a run records: every low-level pose, as VLN-CE's
    /// high-to-low actions produce them).
    pub fn step_waypoint_observed(
        &mut self,
        k: usize,
        mut on_step: impl FnMut(LowLevelAction, &AgentState),
    ) -> Result<StepOutcome> {
        let count = self.waypoints().len();
        let Some(w) = self.waypoints().get(k).copied() else {
            return Err(EnvError::InvalidAction(format!(
                "waypoint {k}: there are {count} candidates here (0..{count})"
            )));
        };
        let turn = if w.turns > 0 {
            LowLevelAction::TurnRight
        } else {
            LowLevelAction::TurnLeft
        };
        let plan = std::iter::repeat_n(turn, w.turns.unsigned_abs() as usize).chain(
            std::iter::repeat_n(LowLevelAction::MoveForward, w.forward_steps),
        );
        let mut total = StepOutcome {
            collided: false,
            done: self.state.done,
            actions: 0,
        };
        for a in plan {
            let out = self.step(a)?;
            on_step(a, &self.state);
            total.collided |= out.collided;
            total.done = out.done;
            total.actions += 1;
            if out.done {
                break;
            }
        }
        Ok(total)
    }

    /// The geodesic distance from the agent to the goal (m); infinite before `reset` or when
    /// the agent has left the grid.
    pub fn distance_to_goal(&self) -> f64 {
        self.distance_from(self.state.position)
    }

    fn distance_from(&self, p: [f64; 3]) -> f64 {
        self.field
            .as_ref()
            .and_then(|f| f.distance(&self.scene.grid, p))
            .unwrap_or(f64::INFINITY)
    }

    /// The oracle's action: the geodesic follower's (see the module notes). STOP before
    /// `reset`, when off the grid, or within one forward step of the goal.
    pub fn oracle_action(&self) -> LowLevelAction {
        let agent = self.scene.mover.config();
        let d = self.distance_to_goal();
        let Some(field) = &self.field else {
            return LowLevelAction::Stop;
        };
        if !d.is_finite() || d < agent.forward_step {
            return LowLevelAction::Stop;
        }
        let grid = &self.scene.grid;
        let p = self.state.position;
        let target = self.lookahead(field, grid).unwrap_or(field.goal());
        let want = heading_of(target[0] - p[0], target[1] - p[1]);
        let off = wrap_angle(want - self.state.heading);
        let toward = if off > 0.0 {
            LowLevelAction::TurnRight
        } else {
            LowLevelAction::TurnLeft
        };
        // Wrapped as a turn would wrap it, so that the move judged is the move stepped (and
        // found in the memo).
        let forward = |h: f64| {
            let out = self.forward(p, wrap_angle(h));
            self.distance_from(out.position)
        };
        let ahead = forward(self.state.heading);
        // Turned more than half round without moving (a wall the non-sliding agent cannot
        // slide along, the rules below undoing each other): the heading of the whole circle
        // whose move ends nearest the goal, turned to and taken. While the agent stands still
        // that heading stays the same, so this cannot oscillate.
        let circle = (std::f64::consts::TAU / agent.turn_angle).round().max(1.0) as usize;
        if self.state.still > circle / 2 {
            let best = (0..circle)
                .map(|k| (k, forward(self.state.heading + k as f64 * agent.turn_angle)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((k, _)) = best.filter(|b| b.1 < d - 1e-3) {
                return match k {
                    0 => LowLevelAction::MoveForward,
                    k if k <= circle / 2 => LowLevelAction::TurnRight,
                    _ => LowLevelAction::TurnLeft,
                };
            }
        }
        if off.abs() > agent.turn_angle + 1e-9 {
            // Far off: turn, unless moving on gains half a step and moving after the turn
            // would gain less (a riser or a corner in the way there).
            let turned = self.state.heading + off.signum() * agent.turn_angle;
            if ahead < d - 0.5 * agent.forward_step && forward(turned) >= ahead {
                return LowLevelAction::MoveForward;
            }
            return toward;
        }
        // Within a turn of the target, a forward move that gains is taken (turning by a whole
        // turn would leave it as far off on the other side).
        if ahead < d - 0.3 * agent.forward_step {
            return LowLevelAction::MoveForward;
        }
        if off.abs() > agent.turn_angle / 2.0 + 1e-9 {
            return toward;
        }
        if ahead < d - 0.02 * agent.forward_step {
            return LowLevelAction::MoveForward;
        }
        // Forward gains nothing: the best of turning either way and then moving.
        let left = forward(self.state.heading - agent.turn_angle);
        let right = forward(self.state.heading + agent.turn_angle);
        if ahead <= left && ahead <= right && ahead < d {
            LowLevelAction::MoveForward
        } else if left < right {
            LowLevelAction::TurnLeft
        } else if right < left {
            LowLevelAction::TurnRight
        } else {
            toward
        }
    }

    /// The farthest node down the field's descent from the agent's node that the agent can
    /// walk to straight, within [`LOOKAHEAD`].
    fn lookahead(&self, field: &DistanceField, grid: &NavGrid) -> Option<[f64; 3]> {
        let p = self.state.position;
        let z = p[2] - OFFSET;
        let start = grid
            .nearby_nodes([p[0], p[1], z], SNAP_RADIUS)
            .into_iter()
            .min_by(|&a, &b| {
                let (qa, qb) = (grid.position(a), grid.position(b));
                let da =
                    field.at_node(a) + ((qa[0] - p[0]).powi(2) + (qa[1] - p[1]).powi(2)).sqrt();
                let db =
                    field.at_node(b) + ((qb[0] - p[0]).powi(2) + (qb[1] - p[1]).powi(2)).sqrt();
                da.total_cmp(&db)
            })?;
        let mut cur = start;
        let mut best = grid.position(start);
        let max_hops = (LOOKAHEAD / grid.cell()).ceil() as usize;
        for _ in 0..max_hops {
            let next = grid
                .links(cur)
                .iter()
                .copied()
                .filter(|&n| n != NONE)
                .min_by(|&a, &b| field.at_node(a).total_cmp(&field.at_node(b)));
            let Some(next) = next.filter(|&n| field.at_node(n) < field.at_node(cur)) else {
                break;
            };
            cur = next;
            let q = grid.position(cur);
            if grid.walk_straight(start, q) != Some(cur) {
                break;
            }
            best = q;
        }
        let [dx, dy] = [best[0] - p[0], best[1] - p[1]];
        if dx * dx + dy * dy < 1e-6 {
            // At the end of the descent: the goal itself.
            let g = field.goal();
            let [hx, hy] = heading_direction(heading_of(g[0] - p[0], g[1] - p[1]));
            return Some([p[0] + hx, p[1] + hy, p[2]]);
        }
        Some(best)
    }
}
