//! Procedural houses from Python: dataset generation and the house benchmark.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use spatialnav_env::observe::skybox::GENERATED_SKYBOX_SIDE;
use spatialnav_env::synthetic::house_dataset::{
    time_house, write_dataset_of, DatasetConfig, DatasetHouses,
};
use spatialnav_scenes::exploration::ExplorationConfig;

use crate::errors::to_py;

/// Generates `houses` houses from `seed` into `out` (train / val_seen / val_unseen splits in
/// the R2R, REVERIE and RxR formats, meshes, point clouds of `points` points or none when 0,
/// floor plans); returns a summary dict. With `procthor_dir`, the houses are the ProcTHOR
/// houses of that data directory instead (`houses` is not used). With `skyboxes`, every
/// viewpoint's skybox too, in Matterport3D's layout, faces of `skybox_size` pixels (default
/// `GENERATED_SKYBOX_SIDE`).
#[pyfunction]
#[pyo3(signature = (out, houses, seed=0, points=200_000, scene_files=true, progress=true, procthor_dir=None, skyboxes=false, skybox_size=None))]
#[allow(clippy::too_many_arguments)]
pub fn generate_dataset<'py>(
    py: Python<'py>,
    out: PathBuf,
    houses: usize,
    seed: u64,
    points: usize,
    scene_files: bool,
    progress: bool,
    procthor_dir: Option<PathBuf>,
    skyboxes: bool,
    skybox_size: Option<u32>,
) -> PyResult<Bound<'py, PyDict>> {
    let source = match &procthor_dir {
        Some(dir) => DatasetHouses::Scenes(
            spatialnav_scenes::sources::procthor::read_data_dir(dir).map_err(to_py)?,
        ),
        None => DatasetHouses::Procedural,
    };
    let total = match &source {
        DatasetHouses::Scenes(scenes) => scenes.len(),
        DatasetHouses::Procedural => houses,
    };
    let config = DatasetConfig {
        houses,
        seed,
        point_cloud: (points > 0).then(|| ExplorationConfig {
            points,
            ..ExplorationConfig::default()
        }),
        write_scene_files: scene_files,
        skyboxes: skyboxes.then(|| skybox_size.unwrap_or(GENERATED_SKYBOX_SIDE)),
        ..DatasetConfig::default()
    };
    let bar = if progress {
        indicatif::ProgressBar::new(total as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "houses {bar:30} {pos}/{len} {elapsed} (eta {eta})",
        )
        .expect("a valid template"),
    );
    let summary = py
        .detach(|| {
            write_dataset_of(&out, source, &config, |done, _| {
                bar.set_position(done as u64)
            })
        })
        .map_err(to_py)?;
    bar.finish_and_clear();
    let d = PyDict::new(py);
    d.set_item("dir", summary.dir.to_string_lossy().into_owned())?;
    d.set_item("train_scenes", summary.train_scenes)?;
    d.set_item("val_unseen_scenes", summary.unseen_scenes)?;
    d.set_item("records", summary.records)?;
    Ok(d)
}

/// Times the making of one house (mesh, graph, point cloud, episodes) on one thread; returns
/// the seconds per stage.
#[pyfunction]
#[pyo3(signature = (seed=0, floors=3, rooms=12, points=1_000_000, episodes=30))]
pub fn bench_house<'py>(
    py: Python<'py>,
    seed: u64,
    floors: usize,
    rooms: usize,
    points: usize,
    episodes: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let pool = crate::bench::bench_pool(1)?;
    let t = py
        .detach(|| pool.install(|| time_house(seed, floors, rooms, points, episodes)))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    for (k, v) in [
        ("generate_s", t.generate_s),
        ("visibility_s", t.visibility_s),
        ("point_cloud_s", t.point_cloud_s),
        ("episodes_s", t.episodes_s),
        ("house_s", t.house_s),
    ] {
        d.set_item(k, v)?;
    }
    for (k, v) in [
        ("points", t.points),
        ("episodes", t.episodes),
        ("triangles", t.triangles),
        ("viewpoints", t.viewpoints),
    ] {
        d.set_item(k, v)?;
    }
    Ok(d)
}
