//! Scoring leaderboard prediction files.

use std::io::Write;
use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use spatialnav_env::{EpisodeSet, EvalOptions, PredictionSet, Task};
use spatialnav_scenes::NavGraphSet;

use crate::discrete::resolve_data_dir;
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
            if let Some(path) = &per_episode {
                let mut out = std::io::BufWriter::new(
                    std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?,
                );
                for s in &report.per_episode {
                    let line = serde_json::to_string(s).expect("scores serialise");
                    writeln!(out, "{line}").map_err(|e| format!("{}: {e}", path.display()))?;
                }
                out.flush()
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            Ok(report)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("task", &report.task)?;
    d.set_item("split", &report.split)?;
    d.set_item("summary", &report.summary)?;
    d.set_item("episodes", report.episodes)?;
    d.set_item("warnings", &report.warnings)?;
    Ok(d)
}
