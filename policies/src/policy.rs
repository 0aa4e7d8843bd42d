//! The `Policy` trait and the registry of policies by name.

use std::collections::BTreeMap;

use spatialnav_env::{Action, DiscreteSim};

use crate::baselines::{ForwardPolicy, OraclePolicy, RandomPolicy, StopPolicy};
use crate::error::{PolicyError, Result};

/// A navigation agent: told when an episode starts, then asked for one action per step.
///
/// A policy reads the simulator's observable state (instruction, pose, candidates, visible
/// objects). Only the oracle reads privileged state (the goal); it is a baseline, not an agent.
pub trait Policy: Send {
    /// A new episode starts in `sim`.
    fn reset(&mut self, sim: &DiscreteSim) {
        let _ = sim;
    }

    /// The action to take in `sim`'s current state.
    fn act(&mut self, sim: &DiscreteSim) -> Result<Action>;
}

/// Makes a policy for one episode from a seed (derived from the rollout seed and the episode,
/// so that results do not depend on which thread runs which episode).
pub type PolicyFactory = Box<dyn Fn(u64) -> Box<dyn Policy> + Send + Sync>;

/// Policies by name.
pub struct PolicyRegistry {
    factories: BTreeMap<String, (String, PolicyFactory)>,
}

impl Default for PolicyRegistry {
    fn default() -> Self {
        let mut r = Self {
            factories: BTreeMap::new(),
        };
        r.register(
            "random",
            "a uniformly random candidate, never STOP before the step limit",
            |seed| Box::new(RandomPolicy::new(seed)),
        );
        r.register(
            "forward",
            "the candidate closest to the current heading; STOP when none is within 90°",
            |_| Box::new(ForwardPolicy),
        );
        r.register(
            "oracle",
            "the shortest path to the nearest goal, grounding the target object",
            |_| Box::new(OraclePolicy),
        );
        r.register("stop", "STOP at the start", |_| Box::new(StopPolicy));
        r
    }
}

impl std::fmt::Debug for PolicyRegistry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.factories.keys()).finish()
    }
}

impl PolicyRegistry {
    /// Adds (or replaces) a policy under a name.
    pub fn register(
        &mut self,
        name: &str,
        description: &str,
        factory: impl Fn(u64) -> Box<dyn Policy> + Send + Sync + 'static,
    ) {
        self.factories.insert(
            name.to_string(),
            (description.to_string(), Box::new(factory)),
        );
    }

    /// The registered names with their descriptions, sorted by name.
    pub fn names(&self) -> Vec<(&str, &str)> {
        self.factories
            .iter()
            .map(|(k, (d, _))| (k.as_str(), d.as_str()))
            .collect()
    }

    /// The factory of a policy.
    pub fn factory(&self, name: &str) -> Result<&PolicyFactory> {
        self.factories
            .get(name)
            .map(|(_, f)| f)
            .ok_or_else(|| PolicyError::UnknownPolicy {
                name: name.to_string(),
                known: self
                    .factories
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// Makes a policy by name.
    pub fn make(&self, name: &str, seed: u64) -> Result<Box<dyn Policy>> {
        Ok(self.factory(name)?(seed))
    }
}
