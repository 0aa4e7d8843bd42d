//! Baseline policies: random, forward, oracle and stop.

use std::f64::consts::FRAC_PI_2;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spatialnav_env::observe::observation::Observation;
use spatialnav_env::Action;

use crate::error::{PolicyError, Result};
use crate::policy::{Decision, Policy};

/// Picks a candidate uniformly at random at every step and never stops on its own, so its
/// episodes end at the step limit (the usual random-walk baseline of VLN papers).
#[derive(Debug, Clone)]
pub struct RandomPolicy {
    rng: ChaCha8Rng,
}

impl RandomPolicy {
    /// A random policy with its own seeded generator.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl Policy for RandomPolicy {
    fn act(&mut self, obs: &Observation) -> Result<Decision> {
        let n = obs.candidates.len();
        Ok(if n == 0 {
            Action::Stop { object: None }
        } else {
            Action::Move(self.rng.random_range(0..n))
        }
        .into())
    }
}

/// Walks straight on: the candidate with the smallest absolute relative heading, as long as it
/// lies within 90° of the current heading; STOP otherwise (a dead end ahead).
#[derive(Debug, Clone, Copy, Default)]
pub struct ForwardPolicy;

impl Policy for ForwardPolicy {
    fn act(&mut self, obs: &Observation) -> Result<Decision> {
        Ok(match obs.nearest_heading() {
            Some(k) if obs.candidates[k].rel_heading.abs() <= FRAC_PI_2 => Action::Move(k),
            _ => Action::Stop { object: None },
        }
        .into())
    }
}

/// The shortest-path expert: walks a shortest path to the nearest goal viewpoint and stops
/// there, naming the target object (REVERIE). It reads the goal through the privileged
/// channel, so it is a baseline, not an agent.
#[derive(Debug, Clone, Copy, Default)]
pub struct OraclePolicy;

impl Policy for OraclePolicy {
    fn act(&mut self, obs: &Observation) -> Result<Decision> {
        let privileged = obs.privileged.as_ref().ok_or_else(|| PolicyError::Act {
            instr_id: obs.instr_id.clone(),
            message: "the oracle reads the goal, but the observation has no privileged channel (declare Needs::privileged)".into(),
        })?;
        Ok(privileged.oracle_action.clone().into())
    }
}

/// Stops at the start.
#[derive(Debug, Clone, Copy, Default)]
pub struct StopPolicy;

impl Policy for StopPolicy {
    fn act(&mut self, _obs: &Observation) -> Result<Decision> {
        Ok(Action::Stop { object: None }.into())
    }
}
