//! Entry points of the benchmarks that must run without Python in the loop.

use std::path::PathBuf;

use pyo3::prelude::*;
use spatialnav_scenes::NavGraphSet;

use crate::discrete::{resolve_data_dir, World};
use crate::errors::to_py;

/// Agent-steps per second of the Rust vector env with a Rust random mover (see
/// `spatialnav_env::discrete::vector::measure_steps_per_second`).
#[pyfunction]
#[pyo3(signature = (world, num_envs, threads, seconds=1.0))]
pub fn bench_vec_steps(
    py: Python<'_>,
    world: &World,
    num_envs: usize,
    threads: usize,
    seconds: f64,
) -> PyResult<f64> {
    let world = world.inner.clone();
    py.detach(|| {
        spatialnav_env::discrete::vector::measure_steps_per_second(
            world, num_envs, threads, seconds,
        )
    })
    .map_err(to_py)
}

/// Reads every connectivity graph of the data directory with its all-pairs shortest paths;
/// returns the number of graphs.
#[pyfunction]
#[pyo3(signature = (data_dir=None))]
pub fn load_all_graphs(py: Python<'_>, data_dir: Option<PathBuf>) -> PyResult<usize> {
    let dir = resolve_data_dir(data_dir)?;
    py.detach(|| NavGraphSet::in_data_dir(&dir).load_all().map(|g| g.len()))
        .map_err(to_py)
}

/// A pool of `threads` workers for a benchmark's timed section (1: the one-core figures).
pub(crate) fn bench_pool(threads: usize) -> PyResult<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
}
