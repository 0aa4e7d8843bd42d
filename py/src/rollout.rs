//! Rollouts of registered Rust policies or Python policy classes through the Rust runner.
//!
//! Every policy runs on the runner's worker threads, `concurrency` episodes at once, while the
//! main thread polls for signals: Ctrl-C asks the runner to stop, the episodes in flight are
//! abandoned, what finished is written (marked partial) and the call raises
//! KeyboardInterrupt. A Python policy takes the GIL only while its own `act` runs; our LLM
//! client releases it while it waits on the network, so Python LLM policies overlap too.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};
use spatialnav_env::observe::observation::Observation;
use spatialnav_env::observe::observer::{ObservationConfig, SceneSource};
use spatialnav_env::Action;
use spatialnav_policies::{
    Agent, ContinuousEpisodes, Decision, Fallback, Needs, Policy, PolicyError, PolicyRegistry,
    PolicySetup, PriceTable, RolloutConfig, RolloutResult, RolloutWorld, SettingKind, Settings,
    StopSignal, Telemetry,
};

use spatialnav_policies::llm::tally;

use crate::continuous::ContinuousWorld;
use crate::discrete::World;
use crate::errors::to_py;
use crate::llm::{json_from_py, LlmClient};
use crate::observe::components_dict;

/// How often the main thread looks for Ctrl-C while the workers run.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// The observation a Python policy gets: a dict of the observation's fields, the candidates
/// and history as lists of dicts, the scene-graph components as in `Observer.observe`, and
/// `privileged` only for a policy that declared it.
pub fn observation_dict<'py>(py: Python<'py>, obs: &Observation) -> PyResult<Bound<'py, PyDict>> {
    let d = components_dict(py, obs.components.clone())?;
    d.set_item("task", obs.task.name())?;
    d.set_item("instr_id", &obs.instr_id)?;
    d.set_item("scan", &obs.scan)?;
    d.set_item("instruction", &obs.instruction)?;
    d.set_item("step", obs.step)?;
    d.set_item("max_steps", obs.max_steps)?;
    d.set_item("place", &obs.place)?;
    d.set_item("position", obs.position.to_vec())?;
    d.set_item("heading", obs.heading)?;
    d.set_item("elevation", obs.elevation)?;
    let history = PyList::empty(py);
    for h in &obs.history {
        let e = PyDict::new(py);
        e.set_item("place", &h.place)?;
        e.set_item("chosen", &h.chosen)?;
        history.append(e)?;
    }
    d.set_item("history", history)?;
    let candidates = PyList::empty(py);
    for c in &obs.candidates {
        let e = PyDict::new(py);
        e.set_item("slot", c.slot)?;
        e.set_item("id", &c.id)?;
        e.set_item("rel_heading", c.rel_heading)?;
        e.set_item("rel_elevation", c.rel_elevation)?;
        e.set_item("distance", c.distance)?;
        e.set_item("position", c.position.to_vec())?;
        candidates.append(e)?;
    }
    d.set_item("candidates", candidates)?;
    let objects = PyList::empty(py);
    for o in &obs.visible_objects {
        let e = PyDict::new(py);
        e.set_item("id", &o.id)?;
        e.set_item("name", &o.name)?;
        objects.append(e)?;
    }
    d.set_item("visible_objects", objects)?;
    if let Some(p) = &obs.privileged {
        let e = PyDict::new(py);
        e.set_item("oracle_action", action_dict(py, obs, &p.oracle_action)?)?;
        e.set_item("goal_distance", p.goal_distance)?;
        d.set_item("privileged", e)?;
    }
    Ok(d)
}

/// An action as `{"action": "STOP" | candidate id, "slot": 0 | k, "object": id | None}`:
/// a form `act` may return as it is.
fn action_dict<'py>(
    py: Python<'py>,
    obs: &Observation,
    a: &Action,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match a {
        Action::Move(k) => {
            d.set_item("action", &obs.candidates[*k].id)?;
            d.set_item("slot", k + 1)?;
            d.set_item("object", py.None())?;
        }
        Action::Stop { object } => {
            d.set_item("action", "STOP")?;
            d.set_item("slot", 0)?;
            d.set_item("object", object.clone())?;
        }
        Action::Stay => {
            d.set_item("action", "STAY")?;
            d.set_item("slot", -1)?;
            d.set_item("object", py.None())?;
        }
    }
    Ok(d)
}

/// The world of a rollout, by env family.
pub(crate) enum Family {
    /// The navigation graph.
    Graph {
        world: std::sync::Arc<spatialnav_env::DiscreteWorld>,
        scenes: SceneSource,
        source: String,
        episodes_file: String,
    },
    /// Continuous space, in the waypoint action space or (`waypoints` false) a low-level id.
    Continuous {
        world: std::sync::Arc<spatialnav_env::continuous::ContinuousWorld>,
        waypoints: bool,
    },
}

impl Family {
    /// The family of a Python `World` or `ContinuousWorld` (`waypoints`: a `-Waypoint` id).
    pub(crate) fn of(world: &Bound<'_, PyAny>, waypoints: bool) -> PyResult<Self> {
        if let Ok(w) = world.cast::<World>() {
            let w = w.get();
            Ok(Family::Graph {
                scenes: w.scene_source(),
                source: w.data_source(),
                episodes_file: w.episodes_file(),
                world: w.inner.clone(),
            })
        } else if let Ok(w) = world.cast::<ContinuousWorld>() {
            Ok(Family::Continuous {
                world: w.get().inner.clone(),
                waypoints,
            })
        } else {
            Err(to_py(format!(
                "world: expected a World or a ContinuousWorld, not {}",
                world.get_type().name()?
            )))
        }
    }

    /// Calls `f` with the world as the runner walks it for `policy` (in continuous space, a
    /// low-level baseline's name walks low-level actions) and the scenes it is observed in
    /// (a continuous world knows its own).
    pub(crate) fn with_runner<R>(
        &self,
        policy: &str,
        f: impl FnOnce(&dyn RolloutWorld, Option<SceneSource>) -> R,
    ) -> R {
        match self {
            Family::Graph { world, scenes, .. } => f(world.as_ref(), Some(scenes.clone())),
            Family::Continuous { world, waypoints } => {
                f(&ContinuousEpisodes::new(world, policy, *waypoints), None)
            }
        }
    }
}

/// A Python policy instance, seen as a Rust policy.
struct PyPolicy {
    object: Py<PyAny>,
    has_reset: bool,
}

fn fail(obs: &Observation, py: Python<'_>, e: PyErr) -> PolicyError {
    if e.is_instance_of::<PyKeyboardInterrupt>(py) {
        return PolicyError::Interrupted;
    }
    let message = match e.traceback(py).and_then(|t| t.format().ok()) {
        Some(tb) => format!("{e}\n{tb}"),
        None => e.to_string(),
    };
    PolicyError::Act {
        instr_id: obs.instr_id.clone(),
        message,
    }
}

/// An action from what `act` returned: an action number (0 = STOP, k = candidate k, as in
/// the Gymnasium env), a candidate id or `"STOP"`, a `(action, object)` pair (the object an
/// id, or its 1-based number in `visible_objects`), or a dict `{"action", "object",
/// "thought", "telemetry"}`.
fn decision_from_py(
    py: Python<'_>,
    obs: &Observation,
    out: &Bound<'_, PyAny>,
) -> Result<Decision, String> {
    let mut thought = None;
    let mut telemetry = Telemetry::default();
    let (action, object) = if let Ok(d) = out.cast::<PyDict>() {
        let action = d
            .get_item("action")
            .map_err(|e| e.to_string())?
            .ok_or("the returned dict has no \"action\"")?;
        let object = d.get_item("object").map_err(|e| e.to_string())?;
        thought = d
            .get_item("thought")
            .ok()
            .flatten()
            .and_then(|t| t.extract::<Option<String>>().ok().flatten());
        if let Some(t) = d.get_item("telemetry").ok().flatten() {
            let value = json_from_py(py, &t).map_err(|e| format!("telemetry: {e}"))?;
            telemetry = serde_json::from_value(value).map_err(|e| format!("telemetry: {e}"))?;
        }
        (action, object.filter(|o| !o.is_none()))
    } else if let Ok(t) = out
        .cast::<PyTuple>()
        .map(|t| t.as_any().clone())
        .or_else(|_| out.cast::<PyList>().map(|l| l.as_any().clone()))
    {
        let items: Vec<Bound<'_, PyAny>> = t
            .try_iter()
            .map_err(|e| e.to_string())?
            .collect::<PyResult<_>>()
            .map_err(|e| e.to_string())?;
        match items.as_slice() {
            [a] => (a.clone(), None),
            [a, o] => (a.clone(), Some(o.clone())),
            _ => {
                return Err(format!(
                    "a pair (action, object), not {} items",
                    items.len()
                ))
            }
        }
    } else if out.hasattr("tolist").unwrap_or(false) && !out.is_instance_of::<pyo3::types::PyInt>()
    {
        // A numpy pair, as the env's info["oracle_action"] is for REVERIE.
        let list = out.call_method0("tolist").map_err(|e| e.to_string())?;
        return decision_from_py(py, obs, &list);
    } else {
        (out.clone(), None)
    };
    let action = if let Ok(id) = action.cast::<PyString>() {
        let id = id.to_string();
        if id == "STOP" {
            Action::Stop { object: None }
        } else {
            obs.move_to(&id).ok_or_else(|| {
                format!("{id:?} is not a candidate here (candidates: {})", ids(obs))
            })?
        }
    } else {
        let k: i64 = action.extract().map_err(|_| {
            format!("expected an action number, a candidate id or a dict, not {action}")
        })?;
        match k {
            0 => Action::Stop { object: None },
            k if k >= 1 && (k as usize) <= obs.candidates.len() => Action::Move(k as usize - 1),
            k => {
                return Err(format!(
                    "action {k} is out of range: 0 = STOP, 1..={} = the candidates",
                    obs.candidates.len()
                ))
            }
        }
    };
    let action = match (action, object) {
        (Action::Stop { .. }, Some(o)) => {
            let object = if let Ok(n) = o.extract::<i64>() {
                match n {
                    0 => None,
                    n if n >= 1 && (n as usize) <= obs.visible_objects.len() => {
                        Some(obs.visible_objects[n as usize - 1].id.clone())
                    }
                    n => {
                        return Err(format!(
                            "object {n} is out of range: 0 = none, 1..={} = visible_objects",
                            obs.visible_objects.len()
                        ))
                    }
                }
            } else {
                Some(
                    o.extract::<String>()
                        .map_err(|_| format!("object {o}: expected an id or a number"))?,
                )
            };
            Action::Stop { object }
        }
        (a, _) => a,
    };
    Ok(Decision {
        action,
        thought,
        telemetry,
    })
}

fn ids(obs: &Observation) -> String {
    let ids: Vec<&str> = obs.candidates.iter().map(|c| c.id.as_str()).collect();
    if ids.is_empty() {
        "none".into()
    } else {
        ids.join(", ")
    }
}

impl Policy for PyPolicy {
    fn reset(&mut self, obs: &Observation) -> spatialnav_policies::Result<()> {
        if !self.has_reset {
            return Ok(());
        }
        Python::attach(|py| {
            let d = observation_dict(py, obs).map_err(|e| fail(obs, py, e))?;
            self.object
                .call_method1(py, "reset", (d,))
                .map_err(|e| fail(obs, py, e))?;
            Ok(())
        })
    }

    fn act(&mut self, obs: &Observation) -> spatialnav_policies::Result<Decision> {
        // A plugin's own `spatialnav.LlmClient` runs on this thread: what it spent here is
        // this decision's, when the plugin reports nothing itself.
        let before = tally::thread();
        let mut decision = Python::attach(|py| {
            let d = observation_dict(py, obs).map_err(|e| fail(obs, py, e))?;
            let out = self
                .object
                .call_method1(py, "act", (d,))
                .map_err(|e| fail(obs, py, e))?;
            decision_from_py(py, obs, out.bind(py)).map_err(|message| PolicyError::Act {
                instr_id: obs.instr_id.clone(),
                message: format!("act() returned {}: {message}", out.bind(py)),
            })
        })?;
        let spent = tally::thread().since(&before);
        let t = &mut decision.telemetry;
        if t.requests == 0 && t.cache_hits == 0 && !spent.is_empty() {
            t.requests = spent.requests as u32;
            t.cache_hits = spent.cache_hits as u32;
            t.retries = spent.retries as u32;
            t.prompt_tokens = spent.prompt_tokens;
            t.completion_tokens = spent.completion_tokens;
            t.cost_usd = spent.cost_usd;
        }
        Ok(decision)
    }
}

/// What a Python policy declares: `observation` (a preset name or a dict of observation
/// settings; none when absent) and `privileged` (whether it reads the goal).
fn python_needs(py: Python<'_>, object: &Bound<'_, PyAny>) -> PyResult<Needs> {
    let observation = match object.getattr("observation") {
        Ok(v) if !v.is_none() => ObservationConfig::from_settings(&json_from_py(py, &v)?)
            .map_err(|e| to_py(format!("the policy's `observation`: {e}")))?,
        _ => ObservationConfig::default(),
    };
    let privileged = match object.getattr("privileged") {
        Ok(v) => v.is_truthy()?,
        Err(_) => false,
    };
    Ok(Needs {
        observation,
        privileged,
    })
}

/// The agent of a Python policy: a class (or any callable making a policy), called once per
/// episode; an instance only when episodes run one at a time (it is reused, reset each time).
fn python_agent(py: Python<'_>, policy: &Bound<'_, PyAny>, concurrency: usize) -> PyResult<Agent> {
    let is_class = policy.is_instance_of::<pyo3::types::PyType>();
    let name = if is_class {
        policy.getattr("__name__")?.extract::<String>()?
    } else {
        policy.get_type().name()?.to_string()
    };
    let needs = python_needs(py, policy)?;
    if is_class || (!policy.hasattr("act")? && policy.is_callable()) {
        let make = policy.clone().unbind();
        Ok(Agent::new(name.clone(), needs, move |_seed| {
            Python::attach(|py| {
                let object = make.call0(py).map_err(|e| PolicyError::Act {
                    instr_id: "-".into(),
                    message: format!("making a {name}: {e}"),
                })?;
                let has_reset = object.bind(py).hasattr("reset").unwrap_or(false);
                Ok(Box::new(PyPolicy { object, has_reset }) as Box<dyn Policy>)
            })
        }))
    } else if policy.hasattr("act")? {
        if concurrency > 1 {
            return Err(to_py(format!(
                "concurrency {concurrency} needs one policy per episode in flight: pass the class {name} (or a function that makes one), not an instance"
            )));
        }
        let object = std::sync::Arc::new(policy.clone().unbind());
        let has_reset = policy.hasattr("reset")?;
        Ok(Agent::new(name, needs, move |_seed| {
            let object = Python::attach(|py| object.clone_ref(py));
            Ok(Box::new(PyPolicy { object, has_reset }) as Box<dyn Policy>)
        }))
    } else {
        Err(to_py(
            "policy must be a registered name, or a class (or instance) with act(obs)",
        ))
    }
}

/// The registered Rust policies: `[(name, description, needs_llm)]`.
#[pyfunction]
pub fn policy_names() -> Vec<(String, String, bool)> {
    let r = PolicyRegistry::default();
    r.names()
        .into_iter()
        .map(|(a, b)| {
            (
                a.to_string(),
                b.to_string(),
                r.needs_llm(a).unwrap_or(false),
            )
        })
        .collect()
}

/// A registered policy's own settings (`--policy-config`), as the registry declares them:
/// `[{"key", "values" (a choice) or "type" ("bool"), "default", "help"}]`, in order.
#[pyfunction]
pub fn policy_settings<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for spec in PolicyRegistry::default().settings(name).map_err(to_py)? {
        let d = PyDict::new(py);
        d.set_item("key", spec.key)?;
        match spec.kind {
            SettingKind::Choice { values, default } => {
                d.set_item("values", values.to_vec())?;
                d.set_item("default", default)?;
            }
            SettingKind::Bool { default } => {
                d.set_item("type", "bool")?;
                d.set_item("default", default)?;
            }
        }
        d.set_item("help", spec.help)?;
        out.append(d)?;
    }
    Ok(out)
}

/// A registered policy's settings from `settings` (a dict), checked against its declaration
/// and with every default filled in; an unknown key or a bad value raises, naming the policy,
/// the key and what was expected.
#[pyfunction]
#[pyo3(signature = (name, settings=None))]
pub fn resolve_policy_settings<'py>(
    py: Python<'py>,
    name: &str,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let given = settings_from_py(py, settings)?;
    let resolved = PolicyRegistry::default()
        .resolve_settings(name, &given)
        .map_err(to_py)?;
    py.import("json")?
        .call_method1("loads", (serde_json::Value::Object(resolved).to_string(),))?
        .cast_into::<PyDict>()
        .map_err(Into::into)
}

/// A policy's settings from Python (a dict of JSON-able values; none: empty).
fn settings_from_py(py: Python<'_>, settings: Option<&Bound<'_, PyDict>>) -> PyResult<Settings> {
    match settings {
        None => Ok(Settings::new()),
        Some(d) => match json_from_py(py, d.as_any())? {
            serde_json::Value::Object(map) => Ok(map),
            other => Err(to_py(format!("settings: expected a dict, not {other}"))),
        },
    }
}

/// The observation settings a policy declares, as `{key: value}` (for a registered name or
/// a Python policy class; `template_dir`, an LLM policy's replacement template folder, declares
/// its own; `settings`, a registered policy's own settings, may change what it sees).
#[pyfunction]
#[pyo3(signature = (policy, template_dir=None, settings=None))]
pub fn policy_observation<'py>(
    py: Python<'py>,
    policy: &Bound<'py, PyAny>,
    template_dir: Option<PathBuf>,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let config = match policy.extract::<String>() {
        Ok(_) if template_dir.is_some() => {
            let dir = template_dir.as_deref().expect("checked");
            spatialnav_policies::PromptTemplate::load(dir)
                .map_err(to_py)?
                .observation
        }
        Ok(name) => PolicyRegistry::default()
            .observation_with(&name, &settings_from_py(py, settings)?)
            .map_err(to_py)?,
        Err(_) => python_needs(py, policy)?.observation,
    };
    crate::observe::settings_dict(py, &config)
}

/// Runs `policy` (a registered name, or a Python policy class with `act(obs)` and optionally
/// `reset(obs)`) over the episodes of `world`, `concurrency` at once: a discrete `World`, or a
/// `ContinuousWorld` (then `waypoints` says whether the env id is a `-Waypoint` one; on a
/// low-level id the low-level baselines walk with low-level actions and every other policy
/// through waypoints). LLM policies ask through `llm` (an `LlmClient`). With `out_dir`,
/// streams `episodes.jsonl` there with a progress bar, resumes a run that stopped there before
/// (`identity` must match), and writes `predictions.json` and `metrics.json` (plus `extra`).
/// `template_dir` replaces an LLM policy's prompt template with a folder of the same layout.
/// `subset` runs exactly the episodes of these ids (then `episodes` must be `None`);
/// `progress=False` hides the progress bar (a sweep draws its own). `stop` (a `RunStop`) lets
/// another thread stop the run as Ctrl-C would: signals reach only the main thread, and a
/// sweep runs its cells on others.
/// `settings` (a dict) are a registered policy's own settings (see `policy_settings`); the
/// resolved settings are part of the run's identity.
/// Returns `{"summary", "episodes", "planned", "resumed", "decisions", "elapsed_s", "llm"}`.
/// Ctrl-C stops the run: the finished episodes are written, marked partial, and
/// KeyboardInterrupt is raised.
#[pyfunction]
#[pyo3(signature = (world, policy, out_dir=None, episodes=None, seed=0, concurrency=1, llm=None, fallback="nearest-heading", identity=None, extra=None, template_dir=None, waypoints=false, observation=None, subset=None, progress=true, stop=None, settings=None))]
#[allow(clippy::too_many_arguments)]
pub fn rollout<'py>(
    py: Python<'py>,
    world: &Bound<'py, PyAny>,
    policy: &Bound<'py, PyAny>,
    out_dir: Option<PathBuf>,
    episodes: Option<usize>,
    seed: u64,
    concurrency: usize,
    llm: Option<&LlmClient>,
    fallback: &str,
    identity: Option<&Bound<'py, PyDict>>,
    extra: Option<&Bound<'py, PyDict>>,
    template_dir: Option<PathBuf>,
    waypoints: bool,
    observation: Option<&Bound<'py, PyAny>>,
    subset: Option<Vec<String>>,
    progress: bool,
    stop: Option<PyRef<'py, RunStop>>,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    if concurrency == 0 {
        return Err(to_py("concurrency 0: at least 1 episode must be in flight"));
    }
    let family = Family::of(world, waypoints)?;
    // Only a registered name can be a low-level baseline: a Python class named `random` is
    // the user's own policy.
    let registered = policy.extract::<String>().ok();
    let observation = observation
        .map(|o| crate::observe::parse_config(py, o))
        .transpose()?;
    let mut agent = match policy.extract::<String>() {
        Ok(name) => {
            let setup = PolicySetup {
                llm: llm.map(|c| c.inner.clone()),
                fallback: Fallback::parse(fallback).map_err(to_py)?,
                prices: PriceTable::default(),
                template_dir,
                observation,
                settings: settings_from_py(py, settings)?,
            };
            PolicyRegistry::default()
                .build(&name, &setup)
                .map_err(to_py)?
        }
        Err(_) if settings.is_some_and(|s| !s.is_empty()) => {
            return Err(to_py(
                "settings are a registered policy's own: a Python policy class takes its keyword arguments",
            ))
        }
        Err(_) => python_agent(py, policy, concurrency)?,
    };
    if let Some(c) = observation {
        // What the run was told to show replaces what the policy declared.
        agent.needs.observation = c;
    }
    let to_json =
        |d: Option<&Bound<'py, PyDict>>| -> PyResult<BTreeMap<String, serde_json::Value>> {
            let mut out = BTreeMap::new();
            for (k, v) in d.map(|d| d.iter()).into_iter().flatten() {
                out.insert(k.extract::<String>()?, json_from_py(py, &v)?);
            }
            Ok(out)
        };
    let mut identity = to_json(identity)?;
    identity
        .entry("policy".into())
        .or_insert(agent.name.clone().into());
    identity.insert("seed".into(), seed.into());
    identity.insert(
        "episodes_requested".into(),
        episodes.map_or(serde_json::Value::Null, Into::into),
    );
    let mut extra_json = to_json(extra)?;
    extra_json.insert("concurrency".into(), concurrency.into());
    // What the policy saw is part of what the run is: a resume must see the same, and
    // metrics.json says it.
    let seen = serde_json::Value::Object(agent.needs.observation.settings());
    identity.insert("observation".into(), seen.clone());
    extra_json.insert("observation".into(), seen);
    if !agent.settings.is_empty() {
        // So are the policy's own settings, defaults included.
        let own = serde_json::Value::Object(agent.settings.clone());
        identity.insert("policy_settings".into(), own.clone());
        extra_json.insert("policy_settings".into(), own);
    }
    let continuous;
    let (run_world, scenes): (&dyn RolloutWorld, Option<SceneSource>) = match &family {
        Family::Graph {
            world,
            scenes,
            source,
            episodes_file,
        } => {
            identity.insert("task".into(), world.task().name().into());
            identity.insert("split".into(), world.episode_set().split.clone().into());
            identity.insert("data_source".into(), source.clone().into());
            identity.insert("episodes_file".into(), episodes_file.clone().into());
            (world.as_ref(), Some(scenes.clone()))
        }
        Family::Continuous { world, waypoints } => {
            continuous =
                ContinuousEpisodes::new(world, registered.as_deref().unwrap_or(""), *waypoints);
            identity.insert("task".into(), world.dataset().name().into());
            identity.insert("split".into(), world.name().into());
            identity.insert("waypoints".into(), (*waypoints).into());
            (&continuous, None)
        }
    };
    let config = RolloutConfig {
        episodes,
        subset,
        seed,
        concurrency,
        scenes,
        progress,
    };
    let stop = stop.map(|s| s.0.clone()).unwrap_or_default();
    let run = || match &out_dir {
        Some(dir) => spatialnav_policies::rollout_to_dir(
            run_world,
            &agent,
            &config,
            dir,
            &identity,
            &extra_json,
            &stop,
        ),
        None => spatialnav_policies::rollout(run_world, &agent, &config, &|_| {}, &stop),
    };
    let client = llm.map(|c| c.inner.clone());
    let on_signal = || {
        // No backoff or queued request keeps a stopping run waiting.
        if let Some(c) = &client {
            c.cancel();
        }
    };
    let (result, signal_error) = run_polling_signals(py, &stop, on_signal, run);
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
                "; partial predictions.json and metrics.json in {} (run the same command again to resume)",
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
    d.set_item("resumed", result.resumed)?;
    d.set_item("decisions", result.decisions)?;
    d.set_item("elapsed_s", result.elapsed_s)?;
    let llm_totals = result.llm_totals().to_string();
    d.set_item(
        "llm",
        py.import("json")?.call_method1("loads", (llm_totals,))?,
    )?;
    Ok(d)
}

/// A request to stop rollouts early, shared with the runs it is given to (`rollout(stop=…)`):
/// after `request()` every such run abandons its episodes in flight, writes what finished and
/// raises KeyboardInterrupt.
#[pyclass(frozen)]
#[derive(Default)]
pub struct RunStop(StopSignal);

#[pymethods]
impl RunStop {
    /// A signal nobody has requested yet.
    #[new]
    fn new() -> Self {
        Self::default()
    }

    /// Asks every run given this signal to stop after its current decisions.
    fn request(&self) {
        self.0.request();
    }

    /// Whether a stop was requested.
    fn is_requested(&self) -> bool {
        self.0.is_requested()
    }
}

/// A seeded sample of the episode ids of `world` (a `World` or a `ContinuousWorld`), in the
/// split's order: all of them, or those of `scans` scans drawn first, then `n` of those. What
/// a sweep writes down so that anyone can run exactly the same episodes.
#[pyfunction]
#[pyo3(signature = (world, n=None, scans=None, seed=0))]
pub fn sample_episodes(
    world: &Bound<'_, PyAny>,
    n: Option<usize>,
    scans: Option<usize>,
    seed: u64,
) -> PyResult<Vec<String>> {
    Family::of(world, false)?
        .with_runner("", |w, _| {
            spatialnav_policies::sample_episodes(w, n, scans, seed)
        })
        .map_err(to_py)
}

/// Runs `work` on a worker thread while this (main) thread looks for signals. A signal
/// handler's exception (KeyboardInterrupt for Ctrl-C) asks `stop` to end the work early, calls
/// `on_signal`, and is returned beside the work's result, so that the caller raises it after
/// writing what finished. A second signal exits the process at once.
fn run_polling_signals<T: Send>(
    py: Python<'_>,
    stop: &StopSignal,
    on_signal: impl Fn(),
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
                if raised.is_some() {
                    // A second Ctrl-C: the finished episodes are on disk already (each line
                    // is flushed as it is written) and the same command resumes the run.
                    eprintln!("spatialnav: stopped at once; the same command resumes the run");
                    std::process::exit(130);
                }
                stop.request();
                on_signal();
                raised = Some(e);
            }
        }
        match handle.join() {
            Ok(out) => (out, raised),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}

/// The prompt template of LLM policy `policy` (or the folder `template_dir`), showing
/// `observation` when given: fails when the policy has no prompt or the template cannot show
/// those settings.
pub(crate) fn llm_template(
    py: Python<'_>,
    policy: &str,
    template_dir: Option<PathBuf>,
    observation: Option<&Bound<'_, PyAny>>,
) -> PyResult<spatialnav_policies::PromptTemplate> {
    let mut template = match template_dir {
        Some(dir) => spatialnav_policies::PromptTemplate::load(&dir).map_err(to_py)?,
        None => spatialnav_policies::PromptTemplate::embedded(policy).ok_or_else(|| {
            let names: Vec<String> = spatialnav_policies::PromptTemplate::catalogue()
                .into_iter()
                .map(|t| t.policy)
                .collect();
            to_py(format!(
                "policy {policy:?} has no prompt: the LLM policies are {}",
                names.join(", ")
            ))
        })?,
    };
    if let Some(o) = observation {
        template = template
            .with_observation(crate::observe::parse_config(py, o)?)
            .map_err(to_py)?;
    }
    Ok(template)
}

/// Writes into `out` the exact request LLM policy `policy` sends at decision `step` of
/// episode `index` (see `spatialnav prompt`), calling no endpoint; `llm` gives the model and
/// parameters; `observation` (settings, as `resolve_observation` gives them) replaces the
/// template's own. Returns `{"files", "prompt_sha256", "legal_actions", "template"}`.
#[pyfunction]
#[pyo3(signature = (world, policy, index, step, out, llm, template_dir=None, observation=None))]
#[allow(clippy::too_many_arguments)]
pub fn write_prompt<'py>(
    py: Python<'py>,
    world: &World,
    policy: &str,
    index: usize,
    step: usize,
    out: PathBuf,
    llm: &LlmClient,
    template_dir: Option<PathBuf>,
    observation: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let template = llm_template(py, policy, template_dir, observation)?;
    let scenes = world.scene_source();
    let inner = world.inner.clone();
    let client = llm.inner.clone();
    let preview = py
        .detach(|| {
            spatialnav_policies::llm_policy::preview::write_prompt(
                &inner,
                std::sync::Arc::new(template),
                scenes,
                index,
                step,
                client,
                &out,
            )
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    let files: Vec<String> = preview
        .files
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    d.set_item("files", files)?;
    d.set_item("prompt_sha256", preview.prompt_sha256)?;
    d.set_item("legal_actions", preview.legal_actions)?;
    d.set_item("template", preview.template)?;
    Ok(d)
}

/// What a run of LLM policy `policy` over the episodes `instr_ids` of `world` (a `World` or a
/// `ContinuousWorld`) is expected to send, before anything is sent (see `RunEstimate`: the
/// oracle's decisions, real rendered first prompts): `{"episodes", "decisions", "requests",
/// "prompt_tokens_per_request", "visual_tokens_per_request", "image_bytes_per_request",
/// "prompt_tokens", "completion_tokens", "cost_usd"}` (`cost_usd` None for a model with no
/// price).
#[pyfunction]
#[pyo3(signature = (world, policy, instr_ids, llm, template_dir=None, observation=None))]
pub fn estimate_run<'py>(
    py: Python<'py>,
    world: &Bound<'py, PyAny>,
    policy: &str,
    instr_ids: Vec<String>,
    llm: &LlmClient,
    template_dir: Option<PathBuf>,
    observation: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let template = std::sync::Arc::new(llm_template(py, policy, template_dir, observation)?);
    let client = llm.inner.clone();
    let config = RolloutConfig {
        // The oracle's walk is CPU work: one episode per core.
        concurrency: std::thread::available_parallelism().map_or(1, |n| n.get()),
        ..RolloutConfig::default()
    };
    // An LLM policy walks waypoints on every continuous id, and so does its estimate.
    let family = Family::of(world, true)?;
    let e = py
        .detach(|| {
            family.with_runner(policy, |world, scenes| {
                spatialnav_policies::llm_policy::estimate::estimate_run(
                    world,
                    template,
                    &instr_ids,
                    client,
                    &PriceTable::default(),
                    &RolloutConfig { scenes, ..config },
                )
            })
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("episodes", e.episodes)?;
    d.set_item("decisions", e.decisions)?;
    d.set_item("requests", e.requests)?;
    d.set_item("prompt_tokens_per_request", e.prompt_tokens_per_request)?;
    d.set_item("visual_tokens_per_request", e.visual_tokens_per_request)?;
    d.set_item("image_bytes_per_request", e.image_bytes_per_request)?;
    d.set_item("prompt_tokens", e.prompt_tokens)?;
    d.set_item("completion_tokens", e.completion_tokens)?;
    d.set_item("cost_usd", e.cost_usd)?;
    Ok(d)
}
