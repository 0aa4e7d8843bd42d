//! Scoring leaderboard prediction files.

use std::io::Write;
use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::PyDict;
use spatialnav_env::{EpisodeSet, EvalOptions, EvalReport, PredictionSet, Task};
use spatialnav_scenes::NavGraphSet;

use crate::discrete::{resolve_data_dir, World};
use crate::errors::to_py;

/// Scores a leaderboard prediction file (`[{"instr_id", "trajectory", "predObjId"?}]`) on
/// `task`'s `split`. Returns `{"task", "split", "summary": {metric: mean}, "episodes": N,
/// "warnings": [...]}`; writes one JSON line per episode to `per_episode` when given.
#[pyfunction]
#[pyo3(signature = (task, split, predictions, data_dir=None, subset=false, per_episode=None))]
pub fn evaluate<'py>(
    py: Python<'py>,
    task: &str,
    split: &str,
    predictions: PathBuf,
    data_dir: Option<PathBuf>,
    subset: bool,
    per_episode: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let task = Task::parse(task).map_err(to_py)?;
    let dir = resolve_data_dir(data_dir)?;
    let split = split.to_string();
    let report = py
        .detach(|| -> Result<_, String> {
            let episodes = EpisodeSet::open(&dir, task, &split).map_err(|e| e.to_string())?;
            let graphs = NavGraphSet::in_data_dir(&dir);
            let predictions = PredictionSet::read(&predictions).map_err(|e| e.to_string())?;
            let report =
                spatialnav_env::evaluate(&episodes, &graphs, &predictions, &EvalOptions { subset })
                    .map_err(|e| e.to_string())?;
            write_per_episode(per_episode.as_deref(), &report)?;
            Ok(report)
        })
        .map_err(to_py)?;
    report_dict(py, &report)
}

/// Scores a leaderboard prediction file against the episodes of a loaded `world` (any split a
/// rollout runs, the built-in houses included); otherwise as `evaluate`.
#[pyfunction]
#[pyo3(signature = (world, predictions, subset=false, per_episode=None))]
pub fn evaluate_world<'py>(
    py: Python<'py>,
    world: &World,
    predictions: PathBuf,
    subset: bool,
    per_episode: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let world = world.inner.clone();
    let report = py
        .detach(|| -> Result<_, String> {
            let predictions = PredictionSet::read(&predictions).map_err(|e| e.to_string())?;
            let report = world
                .evaluate(&predictions, &EvalOptions { subset })
                .map_err(|e| e.to_string())?;
            write_per_episode(per_episode.as_deref(), &report)?;
            Ok(report)
        })
        .map_err(to_py)?;
    report_dict(py, &report)
}

/// Writes one JSON line per scored episode to `path`, when given.
fn write_per_episode(path: Option<&Path>, report: &EvalReport) -> Result<(), String> {
    let Some(path) = path else { return Ok(()) };
    let fail = |e: std::io::Error| format!("{}: {e}", path.display());
    let mut out = std::io::BufWriter::new(std::fs::File::create(path).map_err(fail)?);
    for s in &report.per_episode {
        let line = serde_json::to_string(s).expect("scores serialise");
        writeln!(out, "{line}").map_err(fail)?;
    }
    out.flush().map_err(fail)
}

fn report_dict<'py>(py: Python<'py>, report: &EvalReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("task", &report.task)?;
    d.set_item("split", &report.split)?;
    d.set_item("summary", &report.summary)?;
    d.set_item("episodes", report.episodes)?;
    d.set_item("warnings", &report.warnings)?;
    Ok(d)
}

/// The summary metrics of a task in report order, each with how it is shown (`"m"` lengths,
/// `""` counts, `"%"` ratios): `"r2r"`, `"reverie"`, or a continuous task (`"r2r-ce"`,
/// `"rxr-ce"`).
#[pyfunction]
pub fn metric_names(task: &str) -> PyResult<Vec<(&'static str, &'static str)>> {
    use spatialnav_env::task::metrics::{continuous::CONTINUOUS_METRICS, metric_unit};
    let names: &[&str] = match task {
        "r2r-ce" | "rxr-ce" => &CONTINUOUS_METRICS,
        other => spatialnav_env::task::metrics::metric_names(Task::parse(other).map_err(to_py)?),
    };
    Ok(names.iter().map(|n| (*n, metric_unit(n))).collect())
}
