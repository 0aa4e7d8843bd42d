//! The vectorised discrete env: all sub-envs stepped in Rust with the GIL released, results
//! handed to Python as one set of numpy arrays per call.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyString, PyTuple};
use spatialnav_env::discrete::vector::{CANDIDATE_FEATURES, POSE_FEATURES};
use spatialnav_env::{DiscreteVecEnv, EnvError};

use crate::discrete::{sim_info, World};
use crate::errors::{to_py, InvalidActionError};

/// `num_envs` discrete simulators stepped together.
#[pyclass(module = "spatialnav._core")]
pub struct VecEnv {
    pub(crate) inner: DiscreteVecEnv,
    /// Python strings of instructions, made once per episode: handing out a cached string is a
    /// reference count, building one is an allocation and a UTF-8 decode.
    instructions: Vec<Option<Py<PyString>>>,
}

#[pymethods]
impl VecEnv {
    /// Sub-envs over `world`; `threads` > 1 steps them on a private pool.
    #[new]
    #[pyo3(signature = (world, num_envs, max_candidates, max_objects, threads=1, shuffle=true, seed=0))]
    fn new(
        world: &World,
        num_envs: usize,
        max_candidates: usize,
        max_objects: usize,
        threads: usize,
        shuffle: bool,
        seed: u64,
    ) -> PyResult<Self> {
        let n = world.inner.len();
        let inner = DiscreteVecEnv::new(
            world.inner.clone(),
            num_envs,
            max_candidates,
            max_objects,
            threads,
            shuffle,
            seed,
        )
        .map_err(to_py)?;
        Ok(Self {
            inner,
            instructions: (0..n).map(|_| None).collect(),
        })
    }

    /// The number of sub-envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }

    /// Restarts all sub-envs (re-seeding the episode schedule when `seed` is given).
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        let inner = &mut self.inner;
        py.detach(|| inner.reset(seed)).map_err(to_py)
    }

    /// Steps all sub-envs; `actions[i]` 0 = STOP, k = candidate k − 1; `objects[i]` 0 = none,
    /// o = visible-object slot o − 1 (REVERIE).
    #[pyo3(signature = (actions, objects=None))]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray1<'_, i64>,
        objects: Option<PyReadonlyArray1<'_, i64>>,
    ) -> PyResult<()> {
        let actions = actions.as_slice().map_err(to_py)?;
        let objects = match &objects {
            Some(o) => Some(o.as_slice().map_err(to_py)?),
            None => None,
        };
        let inner = &mut self.inner;
        py.detach(|| inner.step(actions, objects))
            .map_err(|e| match e {
                EnvError::InvalidAction(m) => InvalidActionError::new_err(m),
                other => to_py(other),
            })
    }

    /// The latest results as a tuple of arrays: `(candidates (N, K, 3) f32, candidate_mask
    /// (N, K) i8, candidate_count (N,), pose (N, 5) f32, objects (N, O) i64, episode (N,),
    /// step (N,), oracle_action (N,), goal_distance (N,) f64, reward (N,) f64, terminated (N,)
    /// bool, truncated (N,) bool, oracle_object (N,))`; the last is the object half of the
    /// expert's REVERIE action (0 = none, o = object slot o − 1).
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let o = self.inner.obs();
        let n = self.inner.num_envs();
        let k = self.inner.max_candidates();
        let m = self.inner.max_objects();
        let items: Vec<Bound<'py, PyAny>> = vec![
            PyArray1::from_slice(py, &o.candidates)
                .reshape([n, k, CANDIDATE_FEATURES])?
                .into_any(),
            PyArray1::from_slice(py, &o.candidate_mask)
                .reshape([n, k])?
                .into_any(),
            PyArray1::from_slice(py, &o.candidate_count).into_any(),
            PyArray1::from_slice(py, &o.pose)
                .reshape([n, POSE_FEATURES])?
                .into_any(),
            PyArray1::from_slice(py, &o.objects)
                .reshape([n, m])?
                .into_any(),
            PyArray1::from_slice(py, &o.episode).into_any(),
            PyArray1::from_slice(py, &o.step).into_any(),
            PyArray1::from_slice(py, &o.oracle_action).into_any(),
            PyArray1::from_slice(py, &o.goal_distance).into_any(),
            PyArray1::from_slice(py, &o.reward).into_any(),
            PyArray1::from_slice(py, &o.terminated).into_any(),
            PyArray1::from_slice(py, &o.truncated).into_any(),
            PyArray1::from_slice(py, &o.oracle_object).into_any(),
        ];
        PyTuple::new(py, items)
    }

    /// The instructions the sub-envs are following, as a tuple of strings.
    fn instructions<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let world = self.inner.world().clone();
        let episodes = &self.inner.obs().episode;
        let cache = &mut self.instructions;
        let items: Vec<Py<PyString>> = episodes
            .iter()
            .map(|&i| {
                let i = i as usize;
                cache[i]
                    .get_or_insert_with(|| {
                        PyString::new(py, &world.episodes()[i].instruction).unbind()
                    })
                    .clone_ref(py)
            })
            .collect();
        PyTuple::new(py, items)
    }

    /// The info dict of sub-env `i` (ids, candidate viewpoints, goal distance, oracle action;
    /// the trajectory once its episode is over).
    fn info<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let sim = self.inner.sims().get(i).ok_or_else(|| {
            to_py(format!(
                "sub-env {i} out of range ({} sub-envs)",
                self.inner.num_envs()
            ))
        })?;
        sim_info(
            py,
            sim,
            Some(self.inner.obs().episode[i] as usize),
            self.inner.max_objects(),
        )
    }
}
