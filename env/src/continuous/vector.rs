//! Many continuous simulators stepped together, in parallel, their results in flat arrays.
//!
//! A continuous step costs tens of microseconds (a rapier sweep), so every batch of two or
//! more sub-envs is worth spreading over the private pool. Episodes come from one seeded
//! [`EpisodeSchedule`] drawn in sub-env order before the parallel part, so results do not
//! depend on the number of threads. Autoreset is Gymnasium's `NEXT_STEP` mode, as in the
//! discrete vector env: the step after an episode ended ignores that sub-env's action and
//! returns the first observation of a new episode, with reward 0.
//!
//! The reward is [`reward`]'s, the one the single env gives: the decrease of the geodesic
//! distance to the goal, plus 1 for a STOP within the success distance.

use std::sync::Arc;

use rayon::prelude::*;
use spatialnav_scenes::WorkerPool;

use super::sim::{ContinuousSim, LowLevelAction};
use super::world::ContinuousWorld;
use crate::discrete::vector::EpisodeSchedule;
use crate::error::{EnvError, Result};
use crate::task::metrics::continuous::SUCCESS_DISTANCE;

/// Features per waypoint in [`ContinuousVecObs::candidates`]: relative heading, distance.
pub const WAYPOINT_FEATURES: usize = 2;

/// The reward of a step that took the geodesic distance to the goal from `before` to `after`
/// (m) and ended with STOP or not: the decrease, plus 1 for a STOP within
/// [`SUCCESS_DISTANCE`]. A distance that is not finite (off the grid) counts as no change.
pub fn reward(before: f64, after: f64, stopped: bool) -> f64 {
    let gain = if before.is_finite() && after.is_finite() {
        before - after
    } else {
        0.0
    };
    gain + if stopped && after < SUCCESS_DISTANCE {
        1.0
    } else {
        0.0
    }
}

/// The batched observation and step outcome of all sub-envs, as flat row-major arrays.
#[derive(Debug, Clone, Default)]
pub struct ContinuousVecObs {
    /// `(num_envs, 3)`: the feet, world frame.
    pub position: Vec<f64>,
    /// `(num_envs,)`: heading (radians, 0 = +y, clockwise positive).
    pub heading: Vec<f64>,
    /// `(num_envs,)`: elevation of the view (radians, up positive).
    pub elevation: Vec<f64>,
    /// `(num_envs, max_waypoints, WAYPOINT_FEATURES)`, zero-padded (waypoint envs only).
    pub candidates: Vec<f64>,
    /// `(num_envs, max_waypoints)`: 1 where a waypoint is offered (waypoint envs only).
    pub candidate_mask: Vec<i8>,
    /// `(num_envs,)`: the episode index in the world.
    pub episode: Vec<i64>,
    /// `(num_envs,)`: low-level actions taken in the episode.
    pub steps: Vec<i64>,
    /// `(num_envs,)`: collisions in the episode.
    pub collisions: Vec<i64>,
    /// `(num_envs,)`: the geodesic distance to the goal (m).
    pub goal_distance: Vec<f64>,
    /// `(num_envs,)`: the last step's reward.
    pub reward: Vec<f64>,
    /// `(num_envs,)`: whether the last step ended the episode with STOP.
    pub terminated: Vec<bool>,
    /// `(num_envs,)`: whether it ended the episode at the step limit.
    pub truncated: Vec<bool>,
}

/// The actions an env offers: VLN-CE's low-level actions of its agent, or waypoint choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActionSpace {
    /// Whether actions choose waypoints (0 = STOP, `k` = waypoint `k − 1`).
    pub waypoints: bool,
    /// How many actions there are (Gymnasium's `Discrete(count)`).
    pub count: usize,
}

impl ActionSpace {
    /// The space of an env over a world whose agent is `agent`: `max_waypoints + 1` choices,
    /// or the low-level actions (4, and LOOK_UP and LOOK_DOWN for an agent that tilts).
    pub fn of(agent: &super::motion::AgentConfig, waypoints: bool, max_waypoints: usize) -> Self {
        let count = match (waypoints, agent.tilt_angle.is_some()) {
            (true, _) => max_waypoints + 1,
            (false, true) => LowLevelAction::ALL.len(),
            (false, false) => 4,
        };
        Self { waypoints, count }
    }

    /// `action` if it is in the space, else an [`EnvError::InvalidAction`] saying what is.
    pub fn check(&self, action: i64) -> Result<i64> {
        if (0..self.count as i64).contains(&action) {
            return Ok(action);
        }
        let names = if self.waypoints {
            format!("0 STOP or k = waypoint k - 1, up to {}", self.count - 1)
        } else {
            LowLevelAction::ALL[..self.count]
                .iter()
                .map(|a| format!("{} {}", a.number(), a.name()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        Err(EnvError::InvalidAction(format!(
            "action {action} is not in 0..={}: expected {names}",
            self.count - 1
        )))
    }
}

/// One continuous episode stepped as an env: its simulator, the last step's reward and how
/// the episode ended. A sub-env of [`ContinuousVecEnv`] is one, and so is the single
/// Gymnasium env, so both step through the same code.
#[derive(Debug)]
pub struct SubEnv {
    sim: ContinuousSim,
    episode: usize,
    distance: f64,
    reward: f64,
    terminated: bool,
    truncated: bool,
}

impl SubEnv {
    /// A sub-env at the start of `episode`.
    pub fn start(world: &ContinuousWorld, episode: usize) -> Result<Self> {
        let sim = world.start(episode)?;
        Ok(Self {
            distance: sim.distance_to_goal(),
            sim,
            episode,
            reward: 0.0,
            terminated: false,
            truncated: false,
        })
    }

    /// Takes `action` of `space` (checked first) and scores the step; returns whether the move
    /// collided.
    pub fn act(&mut self, action: i64, space: ActionSpace) -> Result<bool> {
        take_action(self, space.check(action)?, space.waypoints)
    }

    /// The simulator.
    pub fn sim(&self) -> &ContinuousSim {
        &self.sim
    }

    /// The simulator, to propose waypoints or build observations.
    pub fn sim_mut(&mut self) -> &mut ContinuousSim {
        &mut self.sim
    }

    /// The episode's index in the world.
    pub fn episode(&self) -> usize {
        self.episode
    }

    /// The geodesic distance to the goal after the last step (m).
    pub fn distance(&self) -> f64 {
        self.distance
    }

    /// The last step's reward ([`reward`]).
    pub fn reward(&self) -> f64 {
        self.reward
    }

    /// Whether the episode ended with STOP.
    pub fn terminated(&self) -> bool {
        self.terminated
    }

    /// Whether it ended at the step limit.
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// Whether it ended with STOP within [`SUCCESS_DISTANCE`] of the goal.
    pub fn success(&self) -> bool {
        self.terminated && self.distance < SUCCESS_DISTANCE
    }
}

/// `num_envs` continuous simulators over one world.
#[derive(Debug)]
pub struct ContinuousVecEnv {
    world: Arc<ContinuousWorld>,
    slots: Vec<SubEnv>,
    schedule: EpisodeSchedule,
    space: ActionSpace,
    max_waypoints: usize,
    pool: Option<WorkerPool>,
    obs: ContinuousVecObs,
}

impl ContinuousVecEnv {
    /// `num_envs` sub-envs over `world`, taking low-level actions or (with `waypoints`)
    /// waypoint choices, on `threads` threads (1 = the calling thread); episodes in file
    /// order or a seeded shuffle. Starts every sub-env.
    pub fn new(
        world: Arc<ContinuousWorld>,
        num_envs: usize,
        waypoints: bool,
        threads: usize,
        shuffle: bool,
        seed: u64,
    ) -> Result<Self> {
        if num_envs == 0 {
            return Err(EnvError::Config("num_envs must be at least 1".into()));
        }
        if world.episodes().is_empty() {
            return Err(EnvError::Config(format!(
                "continuous split {}: no episode to run",
                world.name()
            )));
        }
        let pool = (threads > 1).then(|| WorkerPool::new(threads));
        let mut schedule = EpisodeSchedule::new(world.episodes().len(), shuffle, seed);
        let slots = (0..num_envs)
            .map(|_| SubEnv::start(&world, schedule.next_index()))
            .collect::<Result<Vec<_>>>()?;
        let max_waypoints = super::waypoints::WaypointConfig::default().max_waypoints;
        let mut env = Self {
            space: ActionSpace::of(world.agent(), waypoints, max_waypoints),
            world,
            slots,
            schedule,
            max_waypoints,
            pool,
            obs: ContinuousVecObs::default(),
        };
        env.collect();
        Ok(env)
    }

    /// The number of sub-envs.
    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// The most waypoints a sub-env is offered (the width of the candidate arrays).
    pub fn max_waypoints(&self) -> usize {
        self.max_waypoints
    }

    /// The world.
    pub fn world(&self) -> &Arc<ContinuousWorld> {
        &self.world
    }

    /// The episode index of every sub-env.
    pub fn episodes(&self) -> Vec<usize> {
        self.slots.iter().map(|s| s.episode).collect()
    }

    /// The simulator of sub-env `i`.
    pub fn sim(&self, i: usize) -> Option<&ContinuousSim> {
        self.slots.get(i).map(|s| &s.sim)
    }

    /// The latest observation and step outcome.
    pub fn obs(&self) -> &ContinuousVecObs {
        &self.obs
    }

    /// The oracle's low-level action (VLN-CE's number) of every sub-env, computed on demand
    /// in parallel: it simulates a few forward moves per sub-env, more than a step costs.
    pub fn oracle_actions(&self) -> Vec<i64> {
        let one = |slot: &SubEnv| i64::from(slot.sim.oracle_action().number());
        match &self.pool {
            Some(pool) if self.slots.len() > 1 => {
                pool.install(|| self.slots.par_iter().map(one).collect())
            }
            _ => self.slots.iter().map(one).collect(),
        }
    }

    /// Restarts every sub-env on fresh episodes (the schedule re-seeded when `seed` is given).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        if let Some(seed) = seed {
            self.schedule.reseed(seed);
        }
        for slot in &mut self.slots {
            *slot = SubEnv::start(&self.world, self.schedule.next_index())?;
        }
        self.collect();
        Ok(())
    }

    /// Steps every sub-env with its action: a low-level action's number (0 STOP, 1 FORWARD,
    /// 2 LEFT, 3 RIGHT, 4 UP, 5 DOWN) or, in the waypoint space, 0 = STOP and `k` = waypoint
    /// `k − 1` (a slot not offered stays put for one action). A sub-env whose episode ended at the previous step starts its next one instead.
    /// A bad action fails naming the sub-env, before any sub-env moves.
    pub fn step(&mut self, actions: &[i64]) -> Result<()> {
        if actions.len() != self.slots.len() {
            return Err(EnvError::InvalidAction(format!(
                "{} actions for {} sub-envs",
                actions.len(),
                self.slots.len()
            )));
        }
        for (i, &a) in actions.iter().enumerate() {
            self.space.check(a).map_err(|e| match e {
                EnvError::InvalidAction(m) => EnvError::InvalidAction(format!("sub-env {i}: {m}")),
                other => other,
            })?;
        }
        // The schedule is drawn here, in sub-env order, so threads cannot change it.
        let mut next: Vec<Option<usize>> = vec![None; self.slots.len()];
        for (slot, n) in self.slots.iter().zip(next.iter_mut()) {
            if slot.terminated || slot.truncated {
                *n = Some(self.schedule.next_index());
            }
        }
        let world = &self.world;
        let waypoints = self.space.waypoints;
        let work = |i: usize, slot: &mut SubEnv, action: i64, next: Option<usize>| {
            step_slot(world, slot, action, next, waypoints)
                .map_err(|e| EnvError::InvalidAction(format!("sub-env {i}: {e}")))
        };
        let slots = &mut self.slots;
        match &self.pool {
            Some(pool) if slots.len() > 1 => pool.install(|| {
                slots
                    .par_iter_mut()
                    .zip(actions.par_iter().zip(next.par_iter()))
                    .enumerate()
                    .try_for_each(|(i, (slot, (&a, &n)))| work(i, slot, a, n))
            })?,
            _ => slots
                .iter_mut()
                .zip(actions.iter().zip(next.iter()))
                .enumerate()
                .try_for_each(|(i, (slot, (&a, &n)))| work(i, slot, a, n))?,
        }
        self.collect();
        Ok(())
    }

    fn collect(&mut self) {
        let n = self.slots.len();
        let k = self.max_waypoints;
        let mut o = ContinuousVecObs {
            position: Vec::with_capacity(3 * n),
            candidates: vec![
                0.0;
                if self.space.waypoints {
                    n * k * WAYPOINT_FEATURES
                } else {
                    0
                }
            ],
            candidate_mask: vec![0; if self.space.waypoints { n * k } else { 0 }],
            ..Default::default()
        };
        for (i, slot) in self.slots.iter_mut().enumerate() {
            let s = slot.sim.state();
            o.position.extend_from_slice(&s.position);
            o.heading.push(s.heading);
            o.elevation.push(s.elevation);
            o.episode.push(slot.episode as i64);
            o.steps.push(s.steps as i64);
            o.collisions.push(s.collisions as i64);
            o.goal_distance.push(slot.distance);
            o.reward.push(slot.reward);
            o.terminated.push(slot.terminated);
            o.truncated.push(slot.truncated);
            if self.space.waypoints && !s.done {
                for (j, w) in slot.sim.waypoints().iter().take(k).enumerate() {
                    let at = (i * k + j) * WAYPOINT_FEATURES;
                    o.candidates[at] = w.relative_heading;
                    o.candidates[at + 1] = w.distance;
                    o.candidate_mask[i * k + j] = 1;
                }
            }
        }
        self.obs = o;
    }
}

/// Steps one sub-env (or starts its `next` episode), and proposes its next waypoints.
fn step_slot(
    world: &ContinuousWorld,
    slot: &mut SubEnv,
    action: i64,
    next: Option<usize>,
    waypoints: bool,
) -> Result<()> {
    if let Some(episode) = next {
        *slot = SubEnv::start(world, episode)?;
    } else {
        take_action(slot, action, waypoints)?;
    }
    // The next proposals, here on the pool rather than in the sequential collect.
    if waypoints && !slot.sim.state().done {
        slot.sim.waypoints();
    }
    Ok(())
}

/// Steps one sub-env with its action (checked) and scores the step; returns whether the move
/// collided.
fn take_action(slot: &mut SubEnv, action: i64, waypoints: bool) -> Result<bool> {
    let outcome = match (waypoints, action) {
        (true, 0) | (false, 0) => slot.sim.step(LowLevelAction::Stop)?,
        // A slot not offered here stays put for one action ([`ContinuousSim::stay`]).
        (true, k) if k as usize > slot.sim.waypoints().len() => slot.sim.stay()?,
        (true, k) => slot.sim.step_waypoint(k as usize - 1)?,
        (false, a) => slot.sim.step(LowLevelAction::ALL[a as usize])?,
    };
    let after = slot.sim.distance_to_goal();
    let s = slot.sim.state();
    slot.reward = reward(slot.distance, after, s.stopped);
    slot.distance = after;
    slot.terminated = s.stopped;
    slot.truncated = s.done && !s.stopped;
    Ok(outcome.collided)
}
