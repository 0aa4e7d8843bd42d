//! A loaded task split (`World`) and the single discrete env over it.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use spatialnav_env::discrete::vector::{
    check_action, decode, encode, encode_object, write_observation, CANDIDATE_FEATURES,
    POSE_FEATURES,
};
use spatialnav_env::{DiscreteConfig, DiscreteSim, DiscreteWorld, Task};

use crate::errors::{to_py, InvalidActionError};

/// Resolves the data directory given from Python, or the default one.
pub fn resolve_data_dir(data_dir: Option<PathBuf>) -> PyResult<PathBuf> {
    data_dir
        .or_else(spatialnav_scenes::default_data_dir)
        .ok_or_else(|| to_py(spatialnav_scenes::SceneError::NoDataDir))
}

/// The episodes of one task split with their navigation graphs, loaded and validated once.
#[pyclass(module = "spatialnav._core", frozen)]
pub struct World {
    pub(crate) inner: Arc<DiscreteWorld>,
    /// The data directory it was read from; `None` for the built-in houses.
    pub(crate) data_dir: Option<PathBuf>,
}

impl World {
    /// Where the scenes of this world's observations are: the built-in houses, or its data
    /// directory.
    pub(crate) fn scene_source(&self) -> spatialnav_env::observe::observer::SceneSource {
        use spatialnav_env::observe::observer::SceneSource;
        self.data_dir
            .clone()
            .map_or(SceneSource::Builtin, SceneSource::Dataset)
    }
}

#[pymethods]
impl World {
    /// Loads `task` (`"r2r"` or `"reverie"`) split `split` from `data_dir`.
    #[new]
    #[pyo3(signature = (task, split, data_dir=None, max_steps=spatialnav_env::discrete::sim::DEFAULT_MAX_STEPS))]
    fn new(
        py: Python<'_>,
        task: &str,
        split: &str,
        data_dir: Option<PathBuf>,
        max_steps: usize,
    ) -> PyResult<Self> {
        let task = Task::parse(task).map_err(to_py)?;
        let dir = resolve_data_dir(data_dir)?;
        let config = DiscreteConfig {
            max_steps,
            ..Default::default()
        };
        let split = split.to_string();
        let world = py
            .detach(|| DiscreteWorld::open(&dir, task, &split, config))
            .map_err(to_py)?;
        Ok(Self {
            inner: Arc::new(world),
            data_dir: Some(std::path::absolute(&dir).unwrap_or(dir)),
        })
    }

    /// The built-in synthetic split: a few procedural houses generated in memory, with
    /// R2R- or REVERIE-style episodes (no file needed).
    #[staticmethod]
    #[pyo3(signature = (task, max_steps=spatialnav_env::discrete::sim::DEFAULT_MAX_STEPS))]
    fn builtin(py: Python<'_>, task: &str, max_steps: usize) -> PyResult<Self> {
        let task = Task::parse(task).map_err(to_py)?;
        let config = DiscreteConfig {
            max_steps,
            ..Default::default()
        };
        let world = py
            .detach(|| spatialnav_env::synthetic::house_dataset::builtin_world(task, config))
            .map_err(to_py)?;
        Ok(Self {
            inner: Arc::new(world),
            data_dir: None,
        })
    }

    /// The number of episodes.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The task name.
    #[getter]
    fn task(&self) -> &'static str {
        self.inner.task().name()
    }

    /// The split name.
    #[getter]
    fn split(&self) -> String {
        self.inner.episode_set().split.clone()
    }

    /// Where the episodes come from: `"builtin"` (the procedural houses made in memory) or
    /// the data directory they were read from.
    #[getter]
    pub(crate) fn data_source(&self) -> String {
        match &self.data_dir {
            Some(dir) => dir.to_string_lossy().into_owned(),
            None => spatialnav_env::synthetic::house_dataset::BUILTIN_SPLIT.to_string(),
        }
    }

    /// Whether the episodes are the built-in houses (no data directory).
    #[getter]
    fn is_builtin(&self) -> bool {
        self.data_dir.is_none()
    }

    /// The episode file read (`<builtin>` for the built-in houses).
    #[getter]
    pub(crate) fn episodes_file(&self) -> String {
        self.inner
            .episode_set()
            .source
            .to_string_lossy()
            .into_owned()
    }

    /// The scans of the split that have no scene files (mesh, ground truth) for observations
    /// and rendering, each with the folder that would hold them: none for the built-in houses
    /// and datasets from `spatialnav generate`, every scan for the Matterport3D releases.
    fn scans_without_scenes(&self) -> Vec<(String, String)> {
        let Some(dir) = &self.data_dir else {
            return Vec::new();
        };
        self.inner
            .episode_set()
            .scans()
            .into_iter()
            .filter_map(|scan| {
                let folder =
                    spatialnav_env::synthetic::house_dataset::SceneFiles::of(dir, &scan).folder;
                (!folder.is_dir()).then(|| (scan, folder.to_string_lossy().into_owned()))
            })
            .collect()
    }

    /// The largest number of candidates at any viewpoint of the split's scans.
    #[getter]
    fn max_degree(&self) -> usize {
        self.inner.max_degree()
    }

    /// The candidate slots when the caller gives none: `DEFAULT_MAX_CANDIDATES`, or
    /// `max_degree` when larger.
    #[getter]
    fn default_candidate_slots(&self) -> usize {
        spatialnav_env::discrete::vector::default_candidate_slots(&self.inner)
    }

    /// The largest number of objects visible from one viewpoint (0 for R2R).
    #[getter]
    fn max_visible_objects(&self) -> usize {
        self.inner.max_visible_objects()
    }

    /// The step limit.
    #[getter]
    fn max_steps(&self) -> usize {
        self.inner.config().max_steps
    }

    /// Every instruction, in episode order.
    fn instructions(&self) -> Vec<String> {
        self.inner
            .episodes()
            .iter()
            .map(|e| e.instruction.clone())
            .collect()
    }

    /// Every instr_id, in episode order.
    fn instr_ids(&self) -> Vec<String> {
        self.inner
            .episodes()
            .iter()
            .map(|e| e.instr_id.clone())
            .collect()
    }

    /// The episode index of an instr_id.
    fn index_of(&self, instr_id: &str) -> PyResult<usize> {
        self.inner
            .index_of(instr_id)
            .ok_or_else(|| to_py(format!("unknown instr_id {instr_id:?} in this split")))
    }

    /// The record of episode `index` as a dict (instr_id, scan, path, heading, instruction, …).
    fn episode<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        let e = self.inner.episodes().get(index).ok_or_else(|| {
            to_py(format!(
                "episode index {index} out of range ({} episodes)",
                self.inner.len()
            ))
        })?;
        let d = PyDict::new(py);
        d.set_item("instr_id", &e.instr_id)?;
        d.set_item("path_id", &e.path_id)?;
        d.set_item("scan", &e.scan)?;
        d.set_item("path", &e.path)?;
        d.set_item("heading", e.heading)?;
        d.set_item("instruction", &e.instruction)?;
        d.set_item("distance", e.distance)?;
        if let Some(t) = &e.target {
            d.set_item("obj_id", &t.obj_id)?;
            d.set_item("goal_viewpoints", &t.viewpoints)?;
        }
        Ok(d)
    }
}

/// One agent on one episode at a time.
#[pyclass(module = "spatialnav._core")]
pub struct DiscreteEnv {
    world: Arc<DiscreteWorld>,
    pub(crate) sim: DiscreteSim,
    index: usize,
    max_candidates: usize,
    max_objects: usize,
}

#[pymethods]
impl DiscreteEnv {
    /// An env over `world` with fixed candidate and object slots.
    #[new]
    fn new(world: &World, max_candidates: usize, max_objects: usize) -> PyResult<Self> {
        let world = world.inner.clone();
        spatialnav_env::discrete::vector::check_capacity(&world, max_candidates, max_objects)
            .map_err(to_py)?;
        let sim = world.start(0).map_err(to_py)?;
        Ok(Self {
            world,
            sim,
            index: 0,
            max_candidates,
            max_objects,
        })
    }

    /// Starts episode `index`.
    fn reset(&mut self, index: usize) -> PyResult<()> {
        self.sim = self.world.start(index).map_err(to_py)?;
        self.index = index;
        Ok(())
    }

    /// Takes an action (0 = STOP, k = candidate k − 1, a padded slot = stay for one decision;
    /// `object` 0 = none, o = visible object slot o − 1). Returns `(reward, terminated,
    /// truncated)`. An action outside the slots raises `InvalidActionError`.
    #[pyo3(signature = (action, object=0))]
    fn step(&mut self, action: i64, object: i64) -> PyResult<(f64, bool, bool)> {
        check_action(action, object, self.max_candidates, self.max_objects)
            .map_err(InvalidActionError::new_err)?;
        let a = decode(&self.sim, action, Some(object), self.max_objects);
        let r = self.sim.step(&a).map_err(to_py)?;
        Ok((r.reward, r.terminated, r.truncated))
    }

    /// The observation arrays: `(candidates (K, 3) float32, candidate_mask (K,) int8,
    /// pose (5,) float32, objects (O,) int64)`.
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<ObservationArrays<'py>> {
        observation_arrays(py, &self.sim, self.max_candidates, self.max_objects)
    }

    /// The instruction of the current episode.
    #[getter]
    fn instruction(&self) -> String {
        self.sim.episode().instruction.clone()
    }

    /// The current episode index.
    #[getter]
    fn index(&self) -> usize {
        self.index
    }

    /// Whether the episode has ended.
    #[getter]
    fn done(&self) -> bool {
        self.sim.is_done()
    }

    /// What a researcher wants to know about the current state: ids, candidate viewpoints,
    /// goal distance, the oracle's action and, once the episode is over, the trajectory.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        sim_info(py, &self.sim, Some(self.index), self.max_objects)
    }
}

/// The arrays of one observation: candidates, candidate mask, pose, visible object ids.
pub type ObservationArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<i8>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<i64>>,
);

/// The observation arrays of a simulator's state, with `k` candidate and `m` object slots.
pub fn observation_arrays<'py>(
    py: Python<'py>,
    sim: &DiscreteSim,
    k: usize,
    m: usize,
) -> PyResult<ObservationArrays<'py>> {
    let mut cand = vec![0f32; k * CANDIDATE_FEATURES];
    let mut mask = vec![0i8; k];
    let mut pose = [0f32; POSE_FEATURES];
    let mut objects = vec![-1i64; m];
    write_observation(sim, &mut cand, &mut mask, &mut pose, &mut objects);
    Ok((
        PyArray1::from_vec(py, cand).reshape([k, CANDIDATE_FEATURES])?,
        PyArray1::from_vec(py, mask),
        PyArray1::from_slice(py, &pose),
        PyArray1::from_vec(py, objects),
    ))
}

/// The info dict of a simulator's state (`max_objects`: the env's object slots, which the
/// expert's REVERIE action indexes).
pub fn sim_info<'py>(
    py: Python<'py>,
    sim: &DiscreteSim,
    index: Option<usize>,
    max_objects: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let e = sim.episode();
    let g = sim.graph();
    d.set_item("instr_id", &e.instr_id)?;
    d.set_item("scan", &e.scan)?;
    if let Some(index) = index {
        d.set_item("episode_index", index)?;
    }
    d.set_item("viewpoint", sim.viewpoint_id())?;
    let ids: Vec<&str> = sim
        .candidates()
        .iter()
        .map(|c| g.viewpoint(c.viewpoint).id.as_str())
        .collect();
    d.set_item("candidate_viewpoints", PyList::new(py, ids)?)?;
    let objects: Vec<(&str, &str)> = sim
        .visible_objects()
        .iter()
        .map(|o| (o.obj_id.as_str(), o.name.as_str()))
        .collect();
    d.set_item("visible_objects", objects)?;
    d.set_item("goal_distance", sim.goal_distance())?;
    // The whole expert action, as the action space takes it: REVERIE's is (move, object).
    let oracle = sim.oracle_action();
    if e.target.is_some() {
        let pair = vec![encode(&oracle), encode_object(sim, &oracle, max_objects)];
        d.set_item("oracle_action", PyArray1::from_vec(py, pair))?;
    } else {
        d.set_item("oracle_action", encode(&oracle))?;
    }
    d.set_item("steps", sim.steps())?;
    if sim.is_done() {
        let traj: Vec<(String, f64, f64)> = sim
            .trajectory()
            .iter()
            .map(|s| (g.viewpoint(s.viewpoint).id.clone(), s.heading, s.elevation))
            .collect();
        d.set_item("trajectory", traj)?;
        d.set_item("predicted_object", sim.predicted_object())?;
    }
    Ok(d)
}
