//! Rollouts of registered Rust policies or Python policy objects through the Rust runner.
//!
//! Ctrl-C: Python runs signal handlers on the main thread only, between bytecodes. A Python
//! policy runs on the main thread, so a KeyboardInterrupt raised inside its `act` (even in a
//! blocking request) stops the run at once. A Rust policy runs on worker threads while the main
//! thread polls for signals; either way the runner abandons the episodes in flight, writes what
//! finished (marked partial) and the call raises KeyboardInterrupt.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spatialnav_env::{Action, DiscreteSim};
use spatialnav_policies::{
    Policy, PolicyError, PolicyRegistry, RolloutConfig, RolloutResult, StopSignal,
};

use crate::discrete::{observation_dict, sim_info, World};
use crate::errors::to_py;

/// How often the main thread looks for Ctrl-C while Rust workers run.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// A Python object with `reset(info)` and `act(obs)` or `act(obs, info)` (returning an action
/// as the Gymnasium env takes it: an int, or `(move, object)` for REVERIE), seen as a Rust
/// policy.
struct PyPolicy {
    object: Py<PyAny>,
    /// Whether `act` takes the step's info as a second argument.
    takes_info: bool,
    max_candidates: usize,
    max_objects: usize,
}

impl PyPolicy {
    fn fail(sim: &DiscreteSim, py: Python<'_>, e: PyErr) -> PolicyError {
        if e.is_instance_of::<PyKeyboardInterrupt>(py) {
            return PolicyError::Interrupted;
        }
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

/// Whether a policy's `act` wants the step's info: a second positional parameter without a
/// default (`act(self, obs, info)`), or one named `info`. `act(self, obs, greedy=True)` does
/// not, and neither does an `act` whose signature Python cannot read.
fn act_takes_info(py: Python<'_>, object: &Bound<'_, PyAny>) -> PyResult<bool> {
    let inspect = py.import("inspect")?;
    let Ok(signature) = inspect.call_method1("signature", (object.getattr("act")?,)) else {
        return Ok(false);
    };
    let empty = inspect.getattr("Parameter")?.getattr("empty")?;
    let positional = ["POSITIONAL_ONLY", "POSITIONAL_OR_KEYWORD"];
    let mut required = 0;
    for p in signature
        .getattr("parameters")?
        .call_method0("values")?
        .try_iter()?
    {
        let p = p?;
        let kind: String = p.getattr("kind")?.getattr("name")?.extract()?;
        let name: String = p.getattr("name")?.extract()?;
        if name == "info" && kind != "KEYWORD_ONLY" {
            return Ok(true);
        }
        let has_default = !p.getattr("default")?.is(&empty);
        required += usize::from(positional.contains(&kind.as_str()) && !has_default);
    }
    Ok(required >= 2)
}

/// An action as `act()` returns it: an int, or a (move, object) pair as a tuple, a list or a
/// numpy array (what `info["oracle_action"]` is for REVERIE).
fn extract_action(out: &Bound<'_, PyAny>) -> Option<(i64, i64)> {
    if let Ok(a) = out.extract::<i64>() {
        return Some((a, 0));
    }
    match out.extract::<Vec<i64>>().ok()?.as_slice() {
        [a] => Some((*a, 0)),
        [a, o] => Some((*a, *o)),
        _ => None,
    }
}

impl Policy for PyPolicy {
    fn reset(&mut self, sim: &DiscreteSim) {
        // `reset` cannot fail in the trait; a failing Python reset surfaces at the next `act`.
        Python::attach(|py| {
            if let Ok(info) = sim_info(py, sim, None, self.max_objects) {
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
            // A Ctrl-C that came while Rust code ran between two calls.
            py.check_signals().map_err(|e| Self::fail(sim, py, e))?;
            let obs = observation_dict(py, sim, self.max_candidates, self.max_objects)
                .map_err(|e| Self::fail(sim, py, e))?;
            let out = if self.takes_info {
                let info = sim_info(py, sim, None, self.max_objects)
                    .map_err(|e| Self::fail(sim, py, e))?;
                self.object.call_method1(py, "act", (obs, info))
            } else {
                self.object.call_method1(py, "act", (obs,))
            }
            .map_err(|e| Self::fail(sim, py, e))?;
            let out = out.bind(py);
            let (action, object) = extract_action(out).ok_or_else(|| PolicyError::Act {
                instr_id: sim.episode().instr_id.clone(),
                message: format!("act() must return an int or (move, object) ints, not {out}"),
            })?;
            spatialnav_env::vector::check_action(
                action,
                object,
                self.max_candidates,
                self.max_objects,
            )
            .map_err(|message| PolicyError::Act {
                instr_id: sim.episode().instr_id.clone(),
                message: format!("act() returned {out}: {message}"),
            })?;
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

/// Runs `policy` (a registered name, or an object with `reset(info)` and `act(obs)` or
/// `act(obs, info)`) over the episodes of `world`. With `out_dir`, streams `episodes.jsonl`
/// there with a progress bar and writes `predictions.json` and `metrics.json` (plus `extra`,
/// and where the episodes came from). Returns `{"summary", "episodes", "planned", "decisions",
/// "elapsed_s", "records"}` where `records` are JSON lines. Ctrl-C stops the run: the finished
/// episodes are written, marked partial, and KeyboardInterrupt is raised.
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
    let source = world.data_source();
    let episodes_file = world.episodes_file();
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
    let is_python = python_policy.is_some();
    let factory: Box<dyn Fn(u64) -> Box<dyn Policy> + Sync> = match python_policy {
        None => {
            let f = registry.factory(&name).map_err(to_py)?;
            Box::new(move |seed| f(seed))
        }
        Some(object) => {
            let takes_info = act_takes_info(py, object.bind(py))?;
            let object = std::sync::Mutex::new(object);
            Box::new(move |_| {
                let object = Python::attach(|py| object.lock().expect("policy lock").clone_ref(py));
                Box::new(PyPolicy {
                    object,
                    takes_info,
                    max_candidates,
                    max_objects,
                })
            })
        }
    };
    let config = RolloutConfig {
        episodes,
        seed,
        // A Python policy runs on the calling (main) thread, where Ctrl-C reaches it.
        threads: if is_python { 1 } else { threads.max(1) },
    };
    let mut extra_json: BTreeMap<String, serde_json::Value> = extra
        .unwrap_or_default()
        .into_iter()
        .map(|(k, v)| (k, v.into()))
        .collect();
    extra_json.insert("policy".into(), name.into());
    extra_json.insert("task".into(), world.task().name().into());
    extra_json.insert("split".into(), world.episode_set().split.clone().into());
    extra_json.insert("data_source".into(), source.into());
    extra_json.insert("episodes_file".into(), episodes_file.into());
    extra_json.insert("seed".into(), seed.into());
    let stop = StopSignal::default();
    let run = || match &out_dir {
        Some(dir) => spatialnav_policies::rollout_to_dir(
            &world,
            factory.as_ref(),
            &config,
            dir,
            &extra_json,
            &stop,
        ),
        None => spatialnav_policies::rollout(&world, factory.as_ref(), &config, &|_| {}, &stop),
    };
    let (result, signal_error) = if is_python {
        (py.detach(run), None)
    } else {
        run_polling_signals(py, &stop, run)
    };
    let result: RolloutResult = result.map_err(to_py)?;
    if let Some(e) = signal_error {
        // A handler's own exception (SystemExit, a test timeout) goes on as it was raised.
        if !e.is_instance_of::<PyKeyboardInterrupt>(py) {
            return Err(e);
        }
    }
    if result.interrupted {
        let place = match &out_dir {
            Some(dir) => format!(
                "; partial predictions.json and metrics.json in {}",
                dir.display()
            ),
            None => String::new(),
        };
        return Err(PyKeyboardInterrupt::new_err(format!(
            "interrupted: {} of {} episodes finished{place}",
            result.records.len(),
            result.planned
        )));
    }
    let d = PyDict::new(py);
    d.set_item("summary", &result.summary)?;
    d.set_item("episodes", result.records.len())?;
    d.set_item("planned", result.planned)?;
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

/// Runs `work` on a worker thread while this (main) thread looks for signals. A signal
/// handler's exception (KeyboardInterrupt for Ctrl-C) asks `stop` to end the work early and is
/// returned beside the work's result, so that the caller raises it after writing what
/// finished.
fn run_polling_signals<T: Send>(
    py: Python<'_>,
    stop: &StopSignal,
    work: impl FnOnce() -> T + Send,
) -> (T, Option<PyErr>) {
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    // Only this thread receives; the lock makes the receiver shareable with `detach`.
    let done_rx = std::sync::Mutex::new(done_rx);
    std::thread::scope(|scope| {
        let handle = scope.spawn(move || {
            let out = work();
            // Wakes the poll at once instead of at its next tick.
            let _ = done_tx.send(());
            out
        });
        let mut raised = None;
        loop {
            let finished = py.detach(|| {
                match done_rx
                    .lock()
                    .expect("one receiver")
                    .recv_timeout(SIGNAL_POLL)
                {
                    Ok(()) | Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => true,
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => false,
                }
            });
            if finished {
                break;
            }
            if let Err(e) = py.check_signals() {
                stop.request();
                raised.get_or_insert(e);
            }
        }
        match handle.join() {
            Ok(out) => (out, raised),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}
