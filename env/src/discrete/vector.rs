//! Many discrete simulators stepped together, with observations written into flat arrays.
//!
//! The arrays are what a Python binding hands to numpy in one piece: per-call object churn,
//! not the simulator core, is what makes VLN simulators slow from Python. Sub-envs are stepped
//! in parallel on a private thread pool; episodes are drawn from one seeded schedule in sub-env
//! order after each step, so results do not depend on the number of threads.
//!
//! Autoreset follows Gymnasium's `NEXT_STEP` mode: the step that ends an episode returns its
//! last observation with `terminated` or `truncated` set; the next step ignores that sub-env's
//! action and returns the first observation of a new episode with reward 0.

use std::sync::Arc;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use spatialnav_scenes::WorkerPool;

use crate::discrete::sim::{Action, DiscreteSim};
use crate::discrete::world::DiscreteWorld;
use crate::error::{EnvError, Result};

/// Features per candidate in [`VecObs::candidates`]: relative heading, relative elevation,
/// distance.
pub const CANDIDATE_FEATURES: usize = 3;
/// Features in [`VecObs::pose`]: x, y, z, heading, elevation.
pub const POSE_FEATURES: usize = 5;

/// Batches smaller than this are stepped on the calling thread even when a pool exists: a
/// graph step costs about 0.4 µs, so below a few hundred sub-envs handing work to another
/// thread and waiting for it costs more than it saves (measured on a 2-core VM: 64 sub-envs
/// step in 25 µs on one thread and 38–57 µs on two; about even at 1024).
pub const PARALLEL_MIN_ENVS: usize = 1024;

/// The order in which episodes are handed out.
#[derive(Debug, Clone)]
pub struct EpisodeSchedule {
    order: Vec<usize>,
    pos: usize,
    shuffle: bool,
    rng: ChaCha8Rng,
}

impl EpisodeSchedule {
    /// A schedule over `n` episodes: file order, or a seeded shuffle reshuffled every pass.
    pub fn new(n: usize, shuffle: bool, seed: u64) -> Self {
        let mut s = Self {
            order: (0..n).collect(),
            pos: 0,
            shuffle,
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        s.reseed(seed);
        s
    }

    /// Starts the schedule again from a seed.
    pub fn reseed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.order.sort_unstable();
        if self.shuffle {
            self.order.shuffle(&mut self.rng);
        }
        self.pos = 0;
    }

    /// The next episode index; after the last one the schedule starts a new pass.
    pub fn next_index(&mut self) -> usize {
        if self.pos == self.order.len() {
            if self.shuffle {
                self.order.shuffle(&mut self.rng);
            }
            self.pos = 0;
        }
        self.pos += 1;
        self.order[self.pos - 1]
    }
}

/// The batched observation and step outcome of all sub-envs, as flat row-major arrays.
#[derive(Debug, Clone, Default)]
pub struct VecObs {
    /// `(num_envs, max_candidates, CANDIDATE_FEATURES)`, zero-padded.
    pub candidates: Vec<f32>,
    /// `(num_envs, max_candidates)`: 1 where a candidate exists.
    pub candidate_mask: Vec<i8>,
    /// `(num_envs,)`: the number of candidates.
    pub candidate_count: Vec<i64>,
    /// `(num_envs, POSE_FEATURES)`.
    pub pose: Vec<f32>,
    /// `(num_envs, max_objects)`: visible object ids (REVERIE), −1-padded.
    pub objects: Vec<i64>,
    /// `(num_envs,)`: the episode index each sub-env is running.
    pub episode: Vec<i64>,
    /// `(num_envs,)`: the decisions taken so far in the episode.
    pub step: Vec<i64>,
    /// `(num_envs,)`: the oracle's action (0 = STOP, k = candidate k − 1).
    pub oracle_action: Vec<i64>,
    /// `(num_envs,)`: the object the oracle names with it (0 = none, o = object slot o − 1;
    /// REVERIE's target at STOP), so that the pair is a whole expert action.
    pub oracle_object: Vec<i64>,
    /// `(num_envs,)`: the shortest-path distance to the nearest goal.
    pub goal_distance: Vec<f64>,
    /// `(num_envs,)`.
    pub reward: Vec<f64>,
    /// `(num_envs,)`.
    pub terminated: Vec<bool>,
    /// `(num_envs,)`.
    pub truncated: Vec<bool>,
}

/// Discrete simulators stepped as one batch.
pub struct DiscreteVecEnv {
    world: Arc<DiscreteWorld>,
    sims: Vec<DiscreteSim>,
    pending_reset: Vec<bool>,
    schedule: EpisodeSchedule,
    max_candidates: usize,
    max_objects: usize,
    /// Rebuilt in a forked child (the vector env of an async Gymnasium worker).
    pool: Option<WorkerPool>,
    obs: VecObs,
}

impl std::fmt::Debug for DiscreteVecEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DiscreteVecEnv")
            .field("num_envs", &self.sims.len())
            .field("max_candidates", &self.max_candidates)
            .finish()
    }
}

impl DiscreteVecEnv {
    /// `num_envs` sub-envs over a world, on `threads` threads (1 = no pool).
    pub fn new(
        world: Arc<DiscreteWorld>,
        num_envs: usize,
        max_candidates: usize,
        max_objects: usize,
        threads: usize,
        shuffle: bool,
        seed: u64,
    ) -> Result<Self> {
        if num_envs == 0 {
            return Err(EnvError::Config("num_envs must be at least 1".into()));
        }
        check_capacity(&world, max_candidates, max_objects)?;
        let pool = (threads > 1).then(|| WorkerPool::new(threads));
        if let Some(pool) = &pool {
            pool.start()
                .map_err(|e| EnvError::Config(format!("cannot start {threads} threads: {e}")))?;
        }
        let mut schedule = EpisodeSchedule::new(world.len(), shuffle, seed);
        let mut episode = Vec::with_capacity(num_envs);
        let mut sims = Vec::with_capacity(num_envs);
        for _ in 0..num_envs {
            let index = schedule.next_index();
            sims.push(world.start(index)?);
            episode.push(index as i64);
        }
        let n = num_envs;
        let obs = VecObs {
            candidates: vec![0.0; n * max_candidates * CANDIDATE_FEATURES],
            candidate_mask: vec![0; n * max_candidates],
            candidate_count: vec![0; n],
            pose: vec![0.0; n * POSE_FEATURES],
            objects: vec![-1; n * max_objects],
            episode,
            step: vec![0; n],
            oracle_action: vec![0; n],
            oracle_object: vec![0; n],
            goal_distance: vec![0.0; n],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
        };
        let mut env = Self {
            world,
            sims,
            pending_reset: vec![false; n],
            schedule,
            max_candidates,
            max_objects,
            pool,
            obs,
        };
        env.write_all();
        Ok(env)
    }

    /// The number of sub-envs.
    pub fn num_envs(&self) -> usize {
        self.sims.len()
    }

    /// The candidate slots per sub-env.
    pub fn max_candidates(&self) -> usize {
        self.max_candidates
    }

    /// The object slots per sub-env.
    pub fn max_objects(&self) -> usize {
        self.max_objects
    }

    /// The world.
    pub fn world(&self) -> &Arc<DiscreteWorld> {
        &self.world
    }

    /// The sub-envs' simulators.
    pub fn sims(&self) -> &[DiscreteSim] {
        &self.sims
    }

    /// The latest observation and outcome.
    pub fn obs(&self) -> &VecObs {
        &self.obs
    }

    /// Restarts every sub-env on new episodes, re-seeding the schedule when a seed is given.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        if let Some(seed) = seed {
            self.schedule.reseed(seed);
        }
        for i in 0..self.sims.len() {
            self.start(i)?;
            self.pending_reset[i] = false;
        }
        self.obs.reward.fill(0.0);
        self.obs.terminated.fill(false);
        self.obs.truncated.fill(false);
        self.write_all();
        Ok(())
    }

    /// Steps every sub-env. `actions[i]`: 0 = STOP, k = move to candidate k − 1; a padded slot
    /// (k beyond the candidates, up to `max_candidates`) stays for one decision (see
    /// [`decode`]). `objects[i]` (REVERIE, optional): 0 = none, o = the visible object in slot
    /// o − 1, read at STOP. An action outside those ranges is an error and steps nothing.
    pub fn step(&mut self, actions: &[i64], objects: Option<&[i64]>) -> Result<()> {
        let n = self.sims.len();
        if actions.len() != n || objects.is_some_and(|o| o.len() != n) {
            return Err(EnvError::InvalidAction(format!(
                "expected {n} actions (one per sub-env), got {}",
                actions.len()
            )));
        }
        for i in 0..n {
            let object = objects.map_or(0, |o| o[i]);
            check_action(actions[i], object, self.max_candidates, self.max_objects)
                .map_err(|e| EnvError::InvalidAction(format!("sub-env {i}: {e}")))?;
        }
        for i in 0..n {
            if self.pending_reset[i] {
                self.start(i)?;
            }
        }
        let pending = &self.pending_reset;
        let (mc, mo) = (self.max_candidates, self.max_objects);
        let run = |(i, (sim, rows)): (usize, (&mut DiscreteSim, ObsRows))| {
            let outcome = if pending[i] {
                (0.0, false, false)
            } else {
                let action = decode(sim, actions[i], objects.map(|o| o[i]), mo);
                match sim.step(&action) {
                    Ok(r) => (r.reward, r.terminated, r.truncated),
                    // `decode` only makes actions that are valid in the sim's state.
                    Err(_) => (0.0, false, false),
                }
            };
            rows.write(sim, outcome);
        };
        let rows = split_rows(&mut self.obs, n, mc, mo);
        match &self.pool {
            Some(pool) if n >= PARALLEL_MIN_ENVS => {
                // One contiguous chunk per thread: waking a worker costs more than stepping a
                // few sub-envs, so finer tasks only add hand-offs.
                let chunk = n.div_ceil(pool.threads());
                pool.install(|| {
                    self.sims
                        .par_iter_mut()
                        .zip(rows)
                        .enumerate()
                        .with_min_len(chunk)
                        .for_each(run)
                })
            }
            _ => self.sims.iter_mut().zip(rows).enumerate().for_each(run),
        }
        for i in 0..n {
            self.pending_reset[i] = self.obs.terminated[i] || self.obs.truncated[i];
        }
        Ok(())
    }

    fn write_all(&mut self) {
        let (n, mc, mo) = (self.sims.len(), self.max_candidates, self.max_objects);
        let rows = split_rows(&mut self.obs, n, mc, mo);
        for (sim, row) in self.sims.iter().zip(rows) {
            let outcome = (*row.reward, *row.terminated, *row.truncated);
            row.write(sim, outcome);
        }
    }

    /// Puts sub-env `i` at the start of the schedule's next episode.
    fn start(&mut self, i: usize) -> Result<()> {
        let index = self.schedule.next_index();
        self.sims[i] = self.world.start(index)?;
        self.obs.episode[i] = index as i64;
        Ok(())
    }
}

/// Candidate slots when the caller gives none, at the least: Matterport3D viewpoints have at
/// most 13 neighbours.
pub const DEFAULT_MAX_CANDIDATES: usize = 16;

/// The candidate slots of a world when the caller gives none: [`DEFAULT_MAX_CANDIDATES`], or
/// more when a viewpoint of the split has more neighbours.
pub fn default_candidate_slots(world: &DiscreteWorld) -> usize {
    world.max_degree().max(DEFAULT_MAX_CANDIDATES)
}

/// Fails when a world's graphs or object lists need more slots than given.
pub fn check_capacity(
    world: &DiscreteWorld,
    max_candidates: usize,
    max_objects: usize,
) -> Result<()> {
    if world.max_degree() > max_candidates {
        return Err(EnvError::Config(format!(
            "max_candidates is {max_candidates} but a viewpoint of this split has {} neighbours",
            world.max_degree()
        )));
    }
    if world.max_visible_objects() > max_objects {
        return Err(EnvError::Config(format!(
            "max_objects is {max_objects} but a viewpoint of this split sees {} objects",
            world.max_visible_objects()
        )));
    }
    Ok(())
}

/// Fails unless `action` is in the action space of an env with these slots: a move in
/// `0..=max_candidates` (0 = STOP) and an object in `0..=max_objects` (0 = none). Padded slots
/// are inside the space: learners sample the whole space, and a padded slot stays put.
pub fn check_action(
    action: i64,
    object: i64,
    max_candidates: usize,
    max_objects: usize,
) -> std::result::Result<(), String> {
    if !(0..=max_candidates as i64).contains(&action) {
        return Err(format!(
            "action {action} is outside the action space: 0 = STOP, 1..={max_candidates} = candidate slots"
        ));
    }
    if !(0..=max_objects as i64).contains(&object) {
        return Err(format!(
            "object {object} is outside the action space: 0 = none, 1..={max_objects} = visible-object slots"
        ));
    }
    Ok(())
}

/// The object half of an encoded action: 0 = none, o = the visible object in slot o − 1 (0 when
/// the object named is not among the first `max_objects` visible ones).
pub fn encode_object(sim: &DiscreteSim, action: &Action, max_objects: usize) -> i64 {
    match action {
        Action::Stop { object: Some(id) } => sim
            .visible_objects()
            .iter()
            .take(max_objects)
            .position(|o| &o.obj_id == id)
            .map_or(0, |slot| slot as i64 + 1),
        _ => 0,
    }
}

/// Turns an encoded action into a simulator action: 0 = STOP, k = candidate k − 1, anything
/// else (a padded slot, a negative number) = stay for one decision.
pub fn decode(sim: &DiscreteSim, action: i64, object: Option<i64>, max_objects: usize) -> Action {
    if action < 0 || action as usize > sim.candidates().len() {
        Action::Stay
    } else if action == 0 {
        let object = object
            .filter(|&o| o > 0 && (o as usize) <= max_objects)
            .and_then(|o| sim.visible_objects().get(o as usize - 1))
            .map(|o| o.obj_id.clone());
        Action::Stop { object }
    } else {
        Action::Move(action as usize - 1)
    }
}

/// Encodes a simulator action as the env's integer action.
pub fn encode(action: &Action) -> i64 {
    match action {
        Action::Stop { .. } => 0,
        Action::Move(k) => *k as i64 + 1,
        Action::Stay => -1,
    }
}

/// One sub-env's rows of every output array.
struct ObsRows<'a> {
    candidates: &'a mut [f32],
    mask: &'a mut [i8],
    count: &'a mut i64,
    pose: &'a mut [f32],
    objects: &'a mut [i64],
    step: &'a mut i64,
    oracle: &'a mut i64,
    oracle_object: &'a mut i64,
    goal_distance: &'a mut f64,
    reward: &'a mut f64,
    terminated: &'a mut bool,
    truncated: &'a mut bool,
}

impl ObsRows<'_> {
    fn write(self, sim: &DiscreteSim, (reward, terminated, truncated): (f64, bool, bool)) {
        write_observation(sim, self.candidates, self.mask, self.pose, self.objects);
        *self.count = sim.candidates().len() as i64;
        *self.step = sim.steps() as i64;
        let oracle = sim.oracle_action();
        *self.oracle = encode(&oracle);
        *self.oracle_object = encode_object(sim, &oracle, self.objects.len());
        *self.goal_distance = sim.goal_distance();
        *self.reward = reward;
        *self.terminated = terminated;
        *self.truncated = truncated;
    }
}

/// Writes one observation into its arrays: `candidates` (`mask.len()` rows of
/// [`CANDIDATE_FEATURES`], zero-padded), `mask` (1 per existing candidate), `pose`
/// ([`POSE_FEATURES`]) and `objects` (visible object ids, −1-padded). Candidates or objects
/// beyond the slots are left out.
pub fn write_observation(
    sim: &DiscreteSim,
    candidates: &mut [f32],
    mask: &mut [i8],
    pose: &mut [f32],
    objects: &mut [i64],
) {
    candidates.fill(0.0);
    mask.fill(0);
    for (k, c) in sim.candidates().iter().take(mask.len()).enumerate() {
        let row = &mut candidates[k * CANDIDATE_FEATURES..(k + 1) * CANDIDATE_FEATURES];
        row[0] = c.rel_heading as f32;
        row[1] = c.rel_elevation as f32;
        row[2] = c.distance as f32;
        mask[k] = 1;
    }
    let p = sim.position();
    let s = sim.state();
    pose.copy_from_slice(&[
        p[0] as f32,
        p[1] as f32,
        p[2] as f32,
        s.heading as f32,
        s.elevation as f32,
    ]);
    objects.fill(-1);
    for (slot, o) in objects.iter_mut().zip(sim.visible_objects()) {
        // REVERIE object ids are integers; a non-numeric id cannot be put in the array.
        *slot = o.obj_id.parse().unwrap_or(-1);
    }
}

/// Splits `v` into `n` consecutive rows of `width` (which may be 0).
fn rows<T>(v: &mut [T], n: usize, width: usize) -> Vec<&mut [T]> {
    let mut out = Vec::with_capacity(n);
    let mut rest = v;
    for _ in 0..n {
        let (row, tail) = rest.split_at_mut(width);
        out.push(row);
        rest = tail;
    }
    out
}

fn split_rows(obs: &mut VecObs, n: usize, mc: usize, mo: usize) -> Vec<ObsRows<'_>> {
    let mut candidates = rows(&mut obs.candidates, n, mc * CANDIDATE_FEATURES).into_iter();
    let mut mask = rows(&mut obs.candidate_mask, n, mc).into_iter();
    let mut pose = rows(&mut obs.pose, n, POSE_FEATURES).into_iter();
    let mut objects = rows(&mut obs.objects, n, mo).into_iter();
    let mut count = obs.candidate_count.iter_mut();
    let mut step = obs.step.iter_mut();
    let mut oracle = obs.oracle_action.iter_mut();
    let mut oracle_object = obs.oracle_object.iter_mut();
    let mut goal_distance = obs.goal_distance.iter_mut();
    let mut reward = obs.reward.iter_mut();
    let mut terminated = obs.terminated.iter_mut();
    let mut truncated = obs.truncated.iter_mut();
    (0..n)
        .map(|_| ObsRows {
            candidates: candidates.next().expect("sized rows"),
            mask: mask.next().expect("sized rows"),
            count: count.next().expect("sized rows"),
            pose: pose.next().expect("sized rows"),
            objects: objects.next().expect("sized rows"),
            step: step.next().expect("sized rows"),
            oracle: oracle.next().expect("sized rows"),
            oracle_object: oracle_object.next().expect("sized rows"),
            goal_distance: goal_distance.next().expect("sized rows"),
            reward: reward.next().expect("sized rows"),
            terminated: terminated.next().expect("sized rows"),
            truncated: truncated.next().expect("sized rows"),
        })
        .collect()
}

/// Agent-steps per second of a vector env over `world` driven by a uniformly random mover
/// (never STOP, so episodes end at the step limit and autoreset), for about `seconds`.
/// This is the Rust-only figure of the discrete benchmark.
pub fn measure_steps_per_second(
    world: Arc<DiscreteWorld>,
    num_envs: usize,
    threads: usize,
    seconds: f64,
) -> Result<f64> {
    // The slots the Gymnasium envs use, so the arrays written are the same size.
    let (mc, mo) = (default_candidate_slots(&world), world.max_visible_objects());
    let mut env = DiscreteVecEnv::new(world, num_envs, mc, mo, threads, true, 0)?;
    let mut state: u64 = 0x853c_49e6_748f_ea9b;
    let mut actions = vec![0i64; num_envs];
    let start = std::time::Instant::now();
    let mut steps = 0usize;
    while start.elapsed().as_secs_f64() < seconds {
        for _ in 0..16 {
            for (a, &k) in actions.iter_mut().zip(&env.obs().candidate_count) {
                // PCG-style step: cheap enough not to dominate what is measured.
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                *a = 1 + ((state >> 33) % k.max(1) as u64) as i64;
            }
            // Sub-envs that finished last step only reset in this one: not an agent-step.
            let resetting = env.pending_reset.iter().filter(|&&p| p).count();
            env.step(&actions, None)?;
            steps += num_envs - resetting;
        }
    }
    Ok(steps as f64 / start.elapsed().as_secs_f64())
}
