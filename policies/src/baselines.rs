//! Baseline policies: random, forward, oracle and stop.

use std::f64::consts::FRAC_PI_2;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spatialnav_env::{Action, DiscreteSim};

use crate::error::Result;
use crate::policy::Policy;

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
    fn act(&mut self, sim: &DiscreteSim) -> Result<Action> {
        let n = sim.candidates().len();
        Ok(if n == 0 {
            Action::Stop { object: None }
        } else {
            Action::Move(self.rng.random_range(0..n))
        })
    }
}

/// Walks straight on: the candidate with the smallest absolute relative heading, as long as it
/// lies within 90° of the current heading; STOP otherwise (a dead end ahead).
#[derive(Debug, Clone, Copy, Default)]
pub struct ForwardPolicy;

impl Policy for ForwardPolicy {
    fn act(&mut self, sim: &DiscreteSim) -> Result<Action> {
        let best = sim
            .candidates()
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.rel_heading.abs().total_cmp(&b.1.rel_heading.abs()));
        Ok(match best {
            Some((k, c)) if c.rel_heading.abs() <= FRAC_PI_2 => Action::Move(k),
            _ => Action::Stop { object: None },
        })
    }
}

/// The shortest-path expert: walks a shortest path to the nearest goal viewpoint and stops
/// there, naming the target object (REVERIE).
#[derive(Debug, Clone, Copy, Default)]
pub struct OraclePolicy;

impl Policy for OraclePolicy {
    fn act(&mut self, sim: &DiscreteSim) -> Result<Action> {
        Ok(sim.oracle_action())
    }
}

/// Stops at the start.
#[derive(Debug, Clone, Copy, Default)]
pub struct StopPolicy;

impl Policy for StopPolicy {
    fn act(&mut self, _sim: &DiscreteSim) -> Result<Action> {
        Ok(Action::Stop { object: None })
    }
}
