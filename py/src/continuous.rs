//! The continuous simulator from Python: a split ([`ContinuousWorld`]), one episode stepped by
//! low-level actions or waypoints ([`ContinuousEnv`]), many stepped together
//! ([`ContinuousVecEnv`]). Rollouts go through the one runner (`rollout.rs`).

use std::path::PathBuf;
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use spatialnav_env::continuous::{
    ActionSpace, AgentConfig, ContinuousSim, ContinuousWorld as RustWorld, SubEnv,
};
use spatialnav_env::task::vlnce::VlnceDataset;

use crate::errors::{to_py, InvalidActionError};

/// The dataset and agent of a task name: `"r2r-ce"` or `"rxr-ce"`.
fn agent_of(task: &str) -> PyResult<(VlnceDataset, AgentConfig)> {
    match task {
        "r2r-ce" => Ok((VlnceDataset::R2rCe, AgentConfig::r2r_ce())),
        "rxr-ce" => Ok((VlnceDataset::RxrCe, AgentConfig::rxr_ce())),
        other => Err(to_py(format!(
            "continuous task {other:?}: expected r2r-ce or rxr-ce"
        ))),
    }
}

/// A continuous split: episodes, dense ground truth and scenes.
#[pyclass(module = "spatialnav._core", frozen)]
pub struct ContinuousWorld {
    pub(crate) inner: Arc<RustWorld>,
    task: String,
}

impl ContinuousWorld {
    /// The world `make` builds for the dataset and agent of `task`, the GIL released.
    fn build(
        py: Python<'_>,
        task: &str,
        make: impl FnOnce(VlnceDataset, AgentConfig) -> spatialnav_env::Result<RustWorld> + Send,
    ) -> PyResult<Self> {
        let (dataset, agent) = agent_of(task)?;
        let inner = py.detach(|| make(dataset, agent)).map_err(to_py)?;
        Ok(Self {
            inner: Arc::new(inner),
            task: task.to_string(),
        })
    }
}

#[pymethods]
impl ContinuousWorld {
    /// The built-in houses' episodes in continuous space: R2R's with the R2R-CE agent for
    /// `"r2r-ce"`, RxR's with the RxR-CE agent for `"rxr-ce"`.
    #[staticmethod]
    #[pyo3(signature = (task="r2r-ce"))]
    fn builtin(py: Python<'_>, task: &str) -> PyResult<Self> {
        Self::build(py, task, RustWorld::builtin)
    }

    /// A VLN-CE split of a data directory (`r2r_ce/…` files for `"r2r-ce"`, `rxr_ce/…` for
    /// `"rxr-ce"`, and the scenes' meshes).
    #[staticmethod]
    #[pyo3(signature = (data_dir, split, task="r2r-ce"))]
    fn open(py: Python<'_>, data_dir: PathBuf, split: &str, task: &str) -> PyResult<Self> {
        Self::build(py, task, |dataset, agent| {
            RustWorld::open(&data_dir, dataset, split, agent)
        })
    }

    /// A split of a dataset from `spatialnav generate` carried into continuous space (its R2R
    /// episodes for `"r2r-ce"`, its RxR ones for `"rxr-ce"`; the dense ground truth walked by
    /// the oracle).
    #[staticmethod]
    #[pyo3(signature = (data_dir, split, task="r2r-ce"))]
    fn from_dataset(py: Python<'_>, data_dir: PathBuf, split: &str, task: &str) -> PyResult<Self> {
        Self::build(py, task, |dataset, agent| {
            RustWorld::from_dataset(&data_dir, dataset, split, agent)
        })
    }

    /// Scores VLN-CE leaderboard predictions (a run's `predictions.json`) against this split:
    /// `{"summary": {metric: mean}, "episodes": N, "warnings": []}`, the summary's keys those
    /// of `metrics.json` without collisions. With `subset`, only the episodes predicted are
    /// scored (a run of `--episodes N`); otherwise every episode must be predicted.
    #[pyo3(signature = (predictions, subset=false))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        predictions: PathBuf,
        subset: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (summary, episodes) = py
            .detach(|| self.inner.evaluate(&predictions, subset))
            .map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item("summary", summary)?;
        d.set_item("episodes", episodes)?;
        d.set_item("warnings", pyo3::types::PyList::empty(py))?;
        Ok(d)
    }

    /// The split's name (`builtin` for the built-in houses).
    #[getter]
    fn split(&self) -> &str {
        self.inner.name()
    }

    /// Where the scenes come from: `"builtin"` or the data directory.
    #[getter]
    fn data_source(&self) -> String {
        match self.inner.scene_source() {
            spatialnav_env::observe::observer::SceneSource::Dataset(dir) => {
                dir.to_string_lossy().into_owned()
            }
            _ => spatialnav_env::synthetic::house_dataset::BUILTIN_SPLIT.into(),
        }
    }

    /// Writes the split as VLN-CE's files under `data_dir` (`r2r_ce/…` or `rxr_ce/…`); returns
    /// their paths.
    fn write_vlnce(&self, py: Python<'_>, data_dir: PathBuf, split: &str) -> PyResult<Vec<String>> {
        let paths = py
            .detach(|| self.inner.write_vlnce(&data_dir, split))
            .map_err(to_py)?;
        Ok(paths
            .iter()
            .map(|p| p.to_string_lossy().into_owned())
            .collect())
    }

    /// What cleaning the scenes' meshes for collision dropped, one line per scene that had
    /// degenerate triangles.
    fn mesh_notes(&self) -> Vec<String> {
        self.inner.mesh_notes()
    }

    /// The number of episodes.
    fn __len__(&self) -> usize {
        self.inner.episodes().len()
    }

    /// Every episode's instruction, in order.
    fn instructions(&self) -> Vec<String> {
        self.inner
            .episodes()
            .iter()
            .map(|e| e.instruction.clone())
            .collect()
    }

    /// The task name (`r2r-ce` or `rxr-ce`).
    #[getter]
    fn task(&self) -> &str {
        &self.task
    }

    /// How many built-in episodes were left out because the oracle could not walk them.
    #[getter]
    fn dropped(&self) -> usize {
        self.inner.dropped()
    }

    /// The agent's settings: radius, height, forward step, turn angle, tilt angle, max steps.
    fn agent<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let a = self.inner.agent();
        let d = PyDict::new(py);
        d.set_item("radius", a.radius)?;
        d.set_item("height", a.height)?;
        d.set_item("forward_step", a.forward_step)?;
        d.set_item("turn_angle", a.turn_angle)?;
        d.set_item("tilt_angle", a.tilt_angle)?;
        d.set_item("max_steps", a.max_steps)?;
        Ok(d)
    }

    /// Episode `index`: id, scan, instruction, start, goal (world frame, z up), heading.
    fn episode<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        let e = self
            .inner
            .episodes()
            .get(index)
            .ok_or_else(|| to_py(format!("episode index {index} out of range")))?;
        let d = PyDict::new(py);
        d.set_item("episode_id", &e.episode_id)?;
        d.set_item("scan", &e.scan)?;
        d.set_item("instruction", &e.instruction)?;
        d.set_item("start", e.start.to_vec())?;
        d.set_item("goal", e.goal.to_vec())?;
        d.set_item("heading", e.heading)?;
        d.set_item("geodesic_distance", e.geodesic_distance)?;
        Ok(d)
    }
}

/// One continuous episode at a time, stepped by the same code as a sub-env of the vector
/// env ([`SubEnv`]).
#[pyclass(module = "spatialnav._core")]
pub struct ContinuousEnv {
    world: Arc<RustWorld>,
    env: Option<SubEnv>,
    space: ActionSpace,
    index: usize,
}

impl ContinuousEnv {
    /// The simulator, once `reset` started an episode.
    pub(crate) fn sim(&self) -> PyResult<&ContinuousSim> {
        Ok(self
            .env
            .as_ref()
            .ok_or_else(|| to_py("call reset first"))?
            .sim())
    }

    fn sim_mut(&mut self) -> PyResult<&mut ContinuousSim> {
        Ok(self
            .env
            .as_mut()
            .ok_or_else(|| to_py("call reset first"))?
            .sim_mut())
    }

    /// Where the agent's camera stands now, for an observer.
    pub(crate) fn agent_place(
        &mut self,
    ) -> PyResult<spatialnav_env::observe::observation::AgentPlace> {
        let scan = self.world.episodes()[self.index].scan.clone();
        Ok(self
            .sim_mut()?
            .agent_place(&scan, spatialnav_policies::continuous::CAMERA_HEIGHT))
    }
}

#[pymethods]
impl ContinuousEnv {
    /// An env over `world`, in the low-level action space or (`waypoints`) the waypoint
    /// space; call `reset` first.
    #[new]
    #[pyo3(signature = (world, waypoints=false))]
    fn new(world: PyRef<'_, ContinuousWorld>, waypoints: bool) -> Self {
        let max_waypoints = spatialnav_env::continuous::WaypointConfig::default().max_waypoints;
        Self {
            space: ActionSpace::of(world.inner.agent(), waypoints, max_waypoints),
            world: world.inner.clone(),
            env: None,
            index: 0,
        }
    }

    /// How many actions the env's space has (Gymnasium's `Discrete(action_count)`).
    #[getter]
    fn action_count(&self) -> usize {
        self.space.count
    }

    /// Starts episode `index`.
    fn reset(&mut self, py: Python<'_>, index: usize) -> PyResult<()> {
        let world = self.world.clone();
        self.env = Some(py.detach(|| SubEnv::start(&world, index)).map_err(to_py)?);
        self.index = index;
        Ok(())
    }

    /// Takes an action of the env's space (a low-level number, or 0 = STOP and k = waypoint
    /// k − 1, a k not offered staying put for one action) and scores it, as a sub-env of the
    /// vector env does: `(reward, terminated, truncated, collided, success)`. An action outside
    /// the space raises `InvalidActionError`.
    fn act(&mut self, action: i64) -> PyResult<(f64, bool, bool, bool, bool)> {
        let space = self.space;
        let env = self.env.as_mut().ok_or_else(|| to_py("call reset first"))?;
        let collided = env.act(action, space).map_err(|e| match e {
            spatialnav_env::EnvError::InvalidAction(m) => InvalidActionError::new_err(m),
            other => to_py(other),
        })?;
        Ok((
            env.reward(),
            env.terminated(),
            env.truncated(),
            collided,
            env.success(),
        ))
    }

    /// The waypoint candidates here: (relative heading, distance, position) each.
    fn waypoints(&mut self) -> PyResult<Vec<(f64, f64, [f64; 3])>> {
        let sim = self.sim_mut()?;
        Ok(sim
            .waypoints()
            .iter()
            .map(|w| (w.relative_heading, w.distance, w.position))
            .collect())
    }

    /// The state: position, heading, elevation, steps, collisions, done, stopped.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let sim = self.sim()?;
        let s = sim.state();
        let d = PyDict::new(py);
        d.set_item("position", s.position.to_vec())?;
        d.set_item("heading", s.heading)?;
        d.set_item("elevation", s.elevation)?;
        d.set_item("steps", s.steps)?;
        d.set_item("collisions", s.collisions)?;
        d.set_item("done", s.done)?;
        d.set_item("stopped", s.stopped)?;
        Ok(d)
    }

    /// The geodesic distance to the goal (privileged: for rewards and metrics).
    fn distance_to_goal(&self) -> PyResult<f64> {
        Ok(self.sim()?.distance_to_goal())
    }

    /// The oracle's next low-level action number (privileged).
    fn oracle_action(&self) -> PyResult<usize> {
        let sim = self.sim()?;
        Ok(usize::from(sim.oracle_action().number()))
    }
}

/// Times the continuous simulator on one core in built-in house `seed` (see the Rust
/// `continuous::timing`): steps/s with and without the compass image, the naive reference's
/// steps/s in the same run, a reset, a waypoint proposal.
#[pyfunction]
#[pyo3(signature = (seed=1, steps=20_000, compass_steps=60))]
pub fn bench_continuous<'py>(
    py: Python<'py>,
    seed: u64,
    steps: usize,
    compass_steps: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let pool = crate::bench::bench_pool(1)?;
    let t = py
        .detach(|| {
            pool.install(|| {
                spatialnav_env::continuous::timing::time_continuous(seed, steps, compass_steps)
            })
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    for (k, v) in [
        ("steps_per_s", t.steps_per_s),
        ("naive_steps_per_s", t.naive_steps_per_s),
        ("compass_steps_per_s", t.compass_steps_per_s),
        ("reset_s", t.reset_s),
        ("fast_path_share", t.fast_path_share),
        ("waypoints_ms", t.waypoints_ms),
        ("scene_s", t.scene_s),
    ] {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// `num_envs` continuous simulators stepped together in Rust, in parallel, with the GIL
/// released.
#[pyclass(module = "spatialnav._core")]
pub struct ContinuousVecEnv {
    inner: spatialnav_env::continuous::ContinuousVecEnv,
}

#[pymethods]
impl ContinuousVecEnv {
    /// Sub-envs over `world`, low-level or (`waypoints`) in the waypoint space, on `threads`
    /// threads, episodes in a seeded shuffle (or file order).
    #[new]
    #[pyo3(signature = (world, num_envs, waypoints=false, threads=2, shuffle=true, seed=0))]
    fn new(
        py: Python<'_>,
        world: PyRef<'_, ContinuousWorld>,
        num_envs: usize,
        waypoints: bool,
        threads: usize,
        shuffle: bool,
        seed: u64,
    ) -> PyResult<Self> {
        let world = world.inner.clone();
        let inner = py
            .detach(|| {
                spatialnav_env::continuous::ContinuousVecEnv::new(
                    world, num_envs, waypoints, threads, shuffle, seed,
                )
            })
            .map_err(to_py)?;
        Ok(Self { inner })
    }

    /// The number of sub-envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }

    /// Restarts every sub-env (re-seeding the episode schedule when `seed` is given).
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        let inner = &mut self.inner;
        py.detach(|| inner.reset(seed)).map_err(to_py)
    }

    /// Steps every sub-env with its action (low-level number, or 0 = STOP and k = waypoint
    /// k − 1).
    fn step(&mut self, py: Python<'_>, actions: numpy::PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let actions = actions.as_slice().map_err(to_py)?;
        let inner = &mut self.inner;
        py.detach(|| inner.step(actions)).map_err(|e| match e {
            spatialnav_env::EnvError::InvalidAction(m) => {
                crate::errors::InvalidActionError::new_err(m)
            }
            other => to_py(other),
        })
    }

    /// The latest results: a dict of arrays with a leading `num_envs` axis (`position`
    /// (N, 3), `heading`, `elevation`, `candidates` (N, 5, 2) and `candidate_mask` (N, 5) in
    /// the waypoint space, `episode`, `steps`, `collisions`, `goal_distance`,
    /// `reward`, `terminated`, `truncated`).
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        use numpy::{PyArray1, PyArrayMethods};
        let o = self.inner.obs();
        let n = self.inner.num_envs();
        let k = self.inner.max_waypoints();
        let d = PyDict::new(py);
        d.set_item(
            "position",
            PyArray1::from_slice(py, &o.position).reshape([n, 3])?,
        )?;
        d.set_item("heading", PyArray1::from_slice(py, &o.heading))?;
        d.set_item("elevation", PyArray1::from_slice(py, &o.elevation))?;
        if !o.candidate_mask.is_empty() {
            let features = spatialnav_env::continuous::vector::WAYPOINT_FEATURES;
            d.set_item(
                "candidates",
                PyArray1::from_slice(py, &o.candidates).reshape([n, k, features])?,
            )?;
            d.set_item(
                "candidate_mask",
                PyArray1::from_slice(py, &o.candidate_mask).reshape([n, k])?,
            )?;
        }
        d.set_item("episode", PyArray1::from_slice(py, &o.episode))?;
        d.set_item("steps", PyArray1::from_slice(py, &o.steps))?;
        d.set_item("collisions", PyArray1::from_slice(py, &o.collisions))?;
        d.set_item("goal_distance", PyArray1::from_slice(py, &o.goal_distance))?;
        d.set_item("reward", PyArray1::from_slice(py, &o.reward))?;
        d.set_item("terminated", PyArray1::from_slice(py, &o.terminated))?;
        d.set_item("truncated", PyArray1::from_slice(py, &o.truncated))?;
        Ok(d)
    }

    /// The oracle's low-level action of every sub-env (computed now, in parallel).
    fn oracle_actions<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<i64>> {
        let inner = &self.inner;
        let actions = py.detach(|| inner.oracle_actions());
        numpy::PyArray1::from_vec(py, actions)
    }

    /// The instruction of every sub-env's episode, in sub-env order.
    fn instructions(&self) -> Vec<String> {
        let world = self.inner.world();
        self.inner
            .episodes()
            .into_iter()
            .map(|e| world.episodes()[e].instruction.clone())
            .collect()
    }
}
