//! Rollouts of registered Rust policies or Python policy objects through the Rust runner.

use std::collections::BTreeMap;
use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use spatialnav_env::{Action, DiscreteSim};
use spatialnav_policies::{Policy, PolicyError, PolicyRegistry, RolloutConfig, RolloutResult};

use crate::discrete::{observation_dict, sim_info, World};
use crate::errors::to_py;

/// A Python object with `reset(info)` and `act(obs)` (returning an action as the Gymnasium env
/// takes it: an int, or `(move, object)` for REVERIE), seen as a Rust policy.
struct PyPolicy {
    object: Py<PyAny>,
    max_candidates: usize,
    max_objects: usize,
}

impl PyPolicy {
    fn fail(sim: &DiscreteSim, py: Python<'_>, e: PyErr) -> PolicyError {
        let message = match e.traceback(py).and_then(|t| t.format().ok()) {
            Some(tb) => format!("{e}\n{tb}"),
            None => e.to_string(),
        };
        PolicyError::Act {
            instr_id: sim.episode().instr_id.clone(),
            message,
        }
    }
}

impl Policy for PyPolicy {
    fn reset(&mut self, sim: &DiscreteSim) {
        // `reset` cannot fail in the trait; a failing Python reset surfaces at the next `act`.
        Python::attach(|py| {
            if let Ok(info) = sim_info(py, sim, None) {
                if let Err(e) = self.object.call_method1(py, "reset", (info,)) {
                    e.restore(py);
                }
            }
        });
    }

    fn act(&mut self, sim: &DiscreteSim) -> spatialnav_policies::Result<Action> {
        Python::attach(|py| {
            if let Some(e) = PyErr::take(py) {
                return Err(Self::fail(sim, py, e));
            }
            let obs = observation_dict(py, sim, self.max_candidates, self.max_objects)
                .map_err(|e| Self::fail(sim, py, e))?;
            let out = self
                .object
                .call_method1(py, "act", (obs,))
                .map_err(|e| Self::fail(sim, py, e))?;
            let out = out.bind(py);
            let (action, object): (i64, i64) = match out.extract::<i64>() {
                Ok(a) => (a, 0),
                Err(_) => out.extract::<(i64, i64)>().map_err(|_| PolicyError::Act {
                    instr_id: sim.episode().instr_id.clone(),
                    message: format!("act() must return an int or (move, object) ints, not {out}"),
                })?,
            };
            Ok(spatialnav_env::vector::decode(
                sim,
                action,
                Some(object),
                self.max_objects,
            ))
        })
    }
}

/// The registered Rust policies: `[(name, description)]`.
#[pyfunction]
pub fn policy_names() -> Vec<(String, String)> {
    PolicyRegistry::default()
        .names()
        .into_iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

/// Runs `policy` (a registered name, or an object with `reset(info)` and `act(obs)`) over the
/// episodes of `world`. With `out_dir`, streams `episodes.jsonl` there with a progress bar and
/// writes `predictions.json` and `metrics.json` (plus `extra`). Returns `{"summary",
/// "episodes", "decisions", "elapsed_s", "records"}` where `records` are JSON lines.
#[pyfunction]
#[pyo3(signature = (world, policy, out_dir=None, episodes=None, seed=0, threads=1, max_candidates=spatialnav_env::vector::DEFAULT_MAX_CANDIDATES, extra=None))]
#[allow(clippy::too_many_arguments)]
pub fn rollout<'py>(
    py: Python<'py>,
    world: &World,
    policy: &Bound<'py, PyAny>,
    out_dir: Option<PathBuf>,
    episodes: Option<usize>,
    seed: u64,
    threads: usize,
    max_candidates: usize,
    extra: Option<BTreeMap<String, String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let world = world.inner.clone();
    let registry = PolicyRegistry::default();
    let python_policy: Option<Py<PyAny>> = if policy.extract::<String>().is_ok() {
        None
    } else if policy.hasattr("act")? {
        Some(policy.clone().unbind())
    } else {
        return Err(to_py(
            "policy must be a registered name or an object with reset(info) and act(obs)",
        ));
    };
    let name: String = match &python_policy {
        None => policy.extract()?,
        Some(_) => policy.get_type().name()?.to_string(),
    };
    let max_candidates = max_candidates.max(world.max_degree());
    let max_objects = world.max_visible_objects();
    let factory: Box<dyn Fn(u64) -> Box<dyn Policy> + Sync> = match python_policy {
        None => {
            let f = registry.factory(&name).map_err(to_py)?;
            Box::new(move |seed| f(seed))
        }
        Some(object) => {
            let object = std::sync::Mutex::new(object);
            Box::new(move |_| {
                let object = Python::attach(|py| object.lock().expect("policy lock").clone_ref(py));
                Box::new(PyPolicy {
                    object,
                    max_candidates,
                    max_objects,
                })
            })
        }
    };
    let config = RolloutConfig {
        episodes,
        seed,
        threads: threads.max(1),
    };
    let mut extra_json: BTreeMap<String, serde_json::Value> = extra
        .unwrap_or_default()
        .into_iter()
        .map(|(k, v)| (k, v.into()))
        .collect();
    extra_json.insert("policy".into(), name.into());
    extra_json.insert("task".into(), world.task().name().into());
    extra_json.insert("split".into(), world.episode_set().split.clone().into());
    extra_json.insert("seed".into(), seed.into());
    let result: RolloutResult = py
        .detach(|| match &out_dir {
            Some(dir) => spatialnav_policies::rollout_to_dir(
                &world,
                factory.as_ref(),
                &config,
                dir,
                &extra_json,
            ),
            None => spatialnav_policies::rollout(&world, factory.as_ref(), &config, &|_| {}),
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("summary", &result.summary)?;
    d.set_item("episodes", result.records.len())?;
    d.set_item("decisions", result.decisions)?;
    d.set_item("elapsed_s", result.elapsed_s)?;
    let records: Vec<String> = result
        .records
        .iter()
        .map(|r| serde_json::to_string(r).expect("records serialise"))
        .collect();
    d.set_item("records", records)?;
    Ok(d)
}
