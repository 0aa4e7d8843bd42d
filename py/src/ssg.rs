//! The spatial scene graph from Python: build, render, evaluate, benchmark.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use spatialnav_env::observe::ssg_quality::{
    evaluate_dataset_with, evaluate_scenes_with, time_ssg, BuildInput, QualityConfig,
    SceneClassifier,
};
use spatialnav_policies::room_classifier::{
    LlmRoomClassifier, RoomClassifierConfig, RoomClassifierStats,
};
use spatialnav_policies::PriceTable;
use spatialnav_scenes::exploration::ExplorationConfig;
use spatialnav_scenes::sources::mp3d_annotations::{Mp3dAnnotations, ANNOTATIONS_FILE};
use spatialnav_scenes::ssg::eval::{MatchCounts, QualitySummary};
use spatialnav_scenes::ssg::mp3d_scan::{ScanGraph, ScanGraphConfig};
use spatialnav_scenes::ssg::render::{write_comparison_pngs, write_floor_pngs, SsgStyle};
use spatialnav_scenes::ssg::room_types::NaiveBayesRooms;
use spatialnav_scenes::ssg::spatiallm::{SpatialLmDetector, SpatialLmLayout};
use spatialnav_scenes::ssg::triangulate::Confidence;
use spatialnav_scenes::ssg::viewpoint_rooms::ObjectRoomClassifier;
use spatialnav_scenes::ssg::{eval, Ssg, SsgBuilder};
use spatialnav_scenes::GroundTruth;

use crate::errors::to_py;
use crate::llm::LlmClient;

/// The room classifiers `ssg_eval` takes.
const ROOM_CLASSIFIERS: [&str; 2] = ["naive-bayes", "llm"];

/// The LLM line of a run, with the keys `rollout` reports (`requests`, `cache_hits`,
/// `retries`, tokens, `cost_usd`, `faults_by_kind`), plus the classifier's own counts.
fn room_llm_dict<'py>(
    py: Python<'py>,
    s: &RoomClassifierStats,
    model: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("model", model)?;
    d.set_item("requests", s.requests)?;
    d.set_item("cache_hits", s.cache_hits)?;
    d.set_item("retries", s.retries)?;
    d.set_item("prompt_tokens", s.prompt_tokens)?;
    d.set_item("completion_tokens", s.completion_tokens)?;
    let usage = spatialnav_policies::Usage {
        prompt_tokens: s.prompt_tokens,
        completion_tokens: s.completion_tokens,
    };
    d.set_item(
        "cost_usd",
        PriceTable::default().cost_usd(model, usage).unwrap_or(0.0),
    )?;
    let faults = PyDict::new(py);
    for (k, v) in &s.faults {
        faults.set_item(k, v)?;
    }
    d.set_item("faults_by_kind", faults)?;
    d.set_item("rooms", s.rooms)?;
    d.set_item("rooms_with_images", s.with_images)?;
    d.set_item("answered", s.answered)?;
    d.set_item("corrected", s.corrected)?;
    d.set_item("fallbacks", s.fallbacks)?;
    Ok(d)
}

fn counts<'py>(py: Python<'py>, c: &MatchCounts) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("matched", c.matched)?;
    d.set_item("predicted", c.predicted)?;
    d.set_item("truth", c.truth)?;
    d.set_item("precision", c.precision())?;
    d.set_item("recall", c.recall())?;
    d.set_item("f1", c.f1())?;
    Ok(d)
}

fn summary_dict<'py>(py: Python<'py>, s: &QualitySummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in s.metrics() {
        d.set_item(k, v)?;
    }
    d.set_item("houses", s.houses)?;
    d.set_item("max_floor_height_error", s.max_floor_height_error)?;
    d.set_item("rooms", counts(py, &s.rooms)?)?;
    d.set_item("open_plan_rooms", counts(py, &s.open_plan_rooms)?)?;
    d.set_item("objects", counts(py, &s.objects)?)?;
    let per = PyDict::new(py);
    for (k, v) in &s.objects_per_category {
        per.set_item(k, counts(py, v)?)?;
    }
    d.set_item("objects_per_category", per)?;
    Ok(d)
}

/// Builds the scene graph of `input` (a `.ply` cloud, a dataset scene folder or a procedural
/// house id) and writes it to `out`; with `objects` (a SpatialLM layout file) its boxes are the
/// objects. Returns what was built and how long it took.
#[pyfunction]
#[pyo3(signature = (input, out, points=200_000, noise=0.01, label_noise=0.0, seed=0, objects=None))]
#[allow(clippy::too_many_arguments)]
pub fn ssg_build<'py>(
    py: Python<'py>,
    input: String,
    out: PathBuf,
    points: usize,
    noise: f32,
    label_noise: f32,
    seed: u64,
    objects: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let exploration = ExplorationConfig {
        points,
        position_noise: noise,
        label_noise,
        seed,
        ..ExplorationConfig::default()
    };
    let (ssg, t, n) = py
        .detach(|| -> spatialnav_env::Result<_> {
            let input = BuildInput::resolve(&input, &exploration)?;
            let mut builder = SsgBuilder::default();
            if let Some(layout) = &objects {
                builder.objects = Box::new(SpatialLmDetector {
                    layout: SpatialLmLayout::read(layout)?,
                });
            }
            let (ssg, t) = builder.build_timed(&input.scene, &input.cloud, &input.viewpoints)?;
            ssg.write_json(&out)?;
            Ok((ssg, t, input.cloud.len()))
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("scene", &ssg.scene)?;
    d.set_item("out", out.to_string_lossy().into_owned())?;
    d.set_item("points", n)?;
    d.set_item("floors", ssg.floors.len())?;
    d.set_item("rooms", ssg.rooms.len())?;
    d.set_item("objects", ssg.objects.len())?;
    d.set_item("connections", ssg.connections.len())?;
    d.set_item("build_s", t.total_s)?;
    Ok(d)
}

/// The LLM room classifier of `room_classifier` (`None` for the offline naive-bayes).
fn room_llm(
    room_classifier: &str,
    llm: Option<PyRef<'_, LlmClient>>,
) -> PyResult<Option<LlmRoomClassifier>> {
    match (room_classifier, llm) {
        ("naive-bayes", _) => Ok(None),
        ("llm", Some(client)) => Ok(Some(
            LlmRoomClassifier::new(client.inner.clone(), RoomClassifierConfig::default())
                .map_err(to_py)?,
        )),
        ("llm", None) => Err(to_py(
            "room_classifier=\"llm\" asks an LLM: give llm=LlmClient(...) (on the command line: --llm-base-url and --llm-model)",
        )),
        (other, _) => Err(to_py(format!(
            "room_classifier {other:?}: expected one of {}",
            ROOM_CLASSIFIERS.join(", ")
        ))),
    }
}

/// Builds the scene graph of a real Matterport3D scan from its navigation graph and the
/// object boxes of `split` ([`ScanGraph`]) and writes it; the summary holds its quality
/// against the Matterport3D annotations when the data directory has them for the scan.
#[pyfunction]
#[pyo3(signature = (scan, split, out, data_dir=None, room_classifier="naive-bayes".to_string(), llm=None))]
pub fn ssg_build_scan<'py>(
    py: Python<'py>,
    scan: String,
    split: String,
    out: PathBuf,
    data_dir: Option<PathBuf>,
    room_classifier: String,
    llm: Option<PyRef<'py, LlmClient>>,
) -> PyResult<Bound<'py, PyDict>> {
    let data_dir = crate::discrete::resolve_data_dir(data_dir)?;
    let classifier = room_llm(&room_classifier, llm)?;
    let (built, quality, seconds) = py
        .detach(|| -> spatialnav_scenes::Result<_> {
            let start = std::time::Instant::now();
            let model: &dyn ObjectRoomClassifier = match &classifier {
                Some(c) => c,
                None => NaiveBayesRooms::default_model(),
            };
            let built = ScanGraph::in_data_dir(
                &data_dir,
                &scan,
                &split,
                model,
                &ScanGraphConfig::default(),
            )?;
            let seconds = start.elapsed().as_secs_f64();
            built.ssg.write_json(&out)?;
            let annotations = data_dir.join(ANNOTATIONS_FILE);
            let quality = if annotations.exists() {
                let a = Mp3dAnnotations::read(&annotations)?;
                a.scans
                    .contains_key(&scan)
                    .then(|| built.quality(&a))
                    .transpose()?
            } else {
                None
            };
            Ok((built, quality, seconds))
        })
        .map_err(to_py)?;
    let ssg = &built.ssg;
    let d = PyDict::new(py);
    d.set_item("scene", &ssg.scene)?;
    d.set_item("out", out.to_string_lossy().into_owned())?;
    d.set_item("viewpoints", built.viewpoint_room.len())?;
    d.set_item("floors", ssg.floors.len())?;
    d.set_item("rooms", ssg.rooms.len())?;
    d.set_item("objects", ssg.objects.len())?;
    d.set_item(
        "objects_triangulated",
        built
            .placed
            .iter()
            .filter(|p| p.confidence == Confidence::High)
            .count(),
    )?;
    d.set_item("connections", ssg.connections.len())?;
    d.set_item("build_s", seconds)?;
    d.set_item("room_classifier", &room_classifier)?;
    if let Some(c) = &classifier {
        let model = c.client().config().model.clone();
        d.set_item("llm", room_llm_dict(py, &c.stats(), &model)?)?;
    }
    match quality {
        Some(q) => {
            let q = serde_json::to_string(&q).map_err(to_py)?;
            d.set_item("quality", py.import("json")?.call_method1("loads", (q,))?)?;
        }
        None => d.set_item("quality", py.None())?,
    }
    Ok(d)
}

/// Draws every floor of a scene-graph file into `out_dir`; with `truth` (a ground-truth file
/// or another scene graph) draws the comparison instead. Returns the paths written.
#[pyfunction]
#[pyo3(signature = (ssg, out_dir, truth=None))]
pub fn ssg_render(ssg: PathBuf, out_dir: PathBuf, truth: Option<PathBuf>) -> PyResult<Vec<String>> {
    let graph = Ssg::read_json(&ssg).map_err(to_py)?;
    let style = SsgStyle::default();
    let paths = match truth {
        None => write_floor_pngs(&graph, &out_dir, &graph.scene, &style),
        Some(t) => {
            let truth = GroundTruth::read_json(&t)
                .map(|gt| Ssg::from_ground_truth(&gt))
                .or_else(|_| Ssg::read_json(&t))
                .map_err(to_py)?;
            let report = eval::evaluate(&graph, &truth, &eval::EvalConfig::default());
            write_comparison_pngs(
                &graph,
                &truth,
                &report.room_matches,
                &out_dir,
                &graph.scene,
                &style,
            )
        }
    }
    .map_err(to_py)?;
    Ok(paths
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect())
}

/// The scene-graph quality report: builds the SSG of every house of a split of a generated
/// dataset (or, with `procthor`, of the ProcTHOR houses of the data directory `data_dir`)
/// and compares it with the ground truth. Room types come from `room_classifier`:
/// `naive-bayes` (offline, the default) or `llm` (the MLLM classifier asking through `llm`,
/// shown pictures of each room rendered from the house's mesh). Returns the summary dict plus
/// per-house reports, and with `llm` the requests, cache hits and faults under `"llm"`.
#[pyfunction]
#[pyo3(signature = (data_dir, split="val_unseen".to_string(), noise=None, label_noise=None, points=None, seed=0, report_dir=None, procthor=false, progress=true, room_classifier="naive-bayes".to_string(), llm=None))]
#[allow(clippy::too_many_arguments)]
pub fn ssg_eval<'py>(
    py: Python<'py>,
    data_dir: PathBuf,
    split: String,
    noise: Option<f32>,
    label_noise: Option<f32>,
    points: Option<usize>,
    seed: u64,
    report_dir: Option<PathBuf>,
    procthor: bool,
    progress: bool,
    room_classifier: String,
    llm: Option<PyRef<'py, LlmClient>>,
) -> PyResult<Bound<'py, PyDict>> {
    let classifier = room_llm(&room_classifier, llm)?;
    let per_scene = classifier.as_ref().map(|c| {
        move |mesh: Option<&spatialnav_scenes::TriMesh>| {
            c.scene_classifier(mesh).map_err(|e| match e {
                spatialnav_policies::PolicyError::Env(e) => e,
                other => spatialnav_env::EnvError::Config(other.to_string()),
            })
        }
    });
    let per_scene: Option<&SceneClassifier<'_>> =
        per_scene.as_ref().map(|f| f as &SceneClassifier<'_>);
    let mut config = QualityConfig {
        noise,
        label_noise,
        points,
        seed,
        report_dir,
    };
    if procthor && config.points.is_none() {
        config.points = Some(ExplorationConfig::default().points);
    }
    let bar = if progress {
        indicatif::ProgressBar::new(0)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "scene graphs {bar:30} {pos}/{len} {elapsed} (eta {eta})",
        )
        .expect("a valid template"),
    );
    let tick = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let (summary, reports) = py
        .detach(|| {
            if procthor {
                evaluate_scenes_with(
                    spatialnav_scenes::sources::procthor::read_data_dir(&data_dir)?,
                    &config,
                    per_scene,
                    tick,
                )
            } else {
                evaluate_dataset_with(&data_dir, &split, &config, per_scene, tick)
            }
        })
        .map_err(to_py)?;
    bar.finish_and_clear();
    let d = summary_dict(py, &summary)?;
    let houses = pyo3::types::PyList::empty(py);
    for r in &reports {
        let h = PyDict::new(py);
        h.set_item("scene", &r.scene)?;
        h.set_item("floors", r.floors)?;
        h.set_item("floors_correct", r.floors_correct)?;
        h.set_item("rooms", counts(py, &r.rooms)?)?;
        h.set_item("open_plan_rooms", counts(py, &r.open_plan_rooms)?)?;
        h.set_item("room_types", r.room_types)?;
        h.set_item("objects", counts(py, &r.objects)?)?;
        houses.append(h)?;
    }
    d.set_item("reports", houses)?;
    d.set_item("room_classifier", &room_classifier)?;
    if let Some(c) = &classifier {
        let model = c.client().config().model.clone();
        d.set_item("llm", room_llm_dict(py, &c.stats(), &model)?)?;
    }
    Ok(d)
}

/// Times one SSG build of a procedural house on one thread.
#[pyfunction]
#[pyo3(signature = (seed=0, floors=3, rooms=12, points=1_000_000, repeats=3))]
pub fn bench_ssg<'py>(
    py: Python<'py>,
    seed: u64,
    floors: usize,
    rooms: usize,
    points: usize,
    repeats: usize,
) -> PyResult<Bound<'py, PyDict>> {
    // Trained once per process, outside the clock.
    spatialnav_scenes::ssg::room_types::NaiveBayesRooms::default_model();
    let pool = crate::bench::bench_pool(1)?;
    let t = py
        .detach(|| pool.install(|| time_ssg(seed, floors, rooms, points, repeats)))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    for (k, v) in [
        ("fuse_s", t.stages.fuse_s),
        ("floors_s", t.stages.floors_s),
        ("objects_s", t.stages.objects_s),
        ("rooms_s", t.stages.rooms_s),
        ("types_s", t.stages.types_s),
        ("ssg_build_s", t.stages.total_s),
        ("locate_us", t.locate_s * 1e6),
        ("objects_within_us", t.objects_within_s * 1e6),
    ] {
        d.set_item(k, v)?;
    }
    d.set_item("points", t.points)?;
    d.set_item("floors", t.built.0)?;
    d.set_item("rooms", t.built.1)?;
    d.set_item("objects", t.built.2)?;
    Ok(d)
}

/// A spatial scene graph loaded from JSON, with its queries.
#[pyclass(name = "SceneGraph", module = "spatialnav._core", frozen)]
pub struct SceneGraph {
    inner: Ssg,
}

fn location<'py>(
    py: Python<'py>,
    l: Option<spatialnav_scenes::ssg::Location>,
) -> PyResult<Bound<'py, PyAny>> {
    match l {
        None => Ok(py.None().into_bound(py)),
        Some(l) => Ok((l.floor, l.room).into_pyobject(py)?.into_any()),
    }
}

#[pymethods]
impl SceneGraph {
    /// Reads a scene-graph file (`spatialnav ssg build` writes them).
    #[staticmethod]
    fn read(path: PathBuf) -> PyResult<Self> {
        Ok(Self {
            inner: Ssg::read_json(&path).map_err(to_py)?,
        })
    }

    /// The graph of a ground-truth file.
    #[staticmethod]
    fn from_ground_truth(path: PathBuf) -> PyResult<Self> {
        let gt = GroundTruth::read_json(&path).map_err(to_py)?;
        Ok(Self {
            inner: Ssg::from_ground_truth(&gt),
        })
    }

    /// The scene id.
    #[getter]
    fn scene(&self) -> &str {
        &self.inner.scene
    }

    /// The graph as a dict (the JSON file's content).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = py.import("json")?;
        json.call_method1("loads", (self.inner.to_json(),))
    }

    /// `(floor, room or None)` of a point, or None when the graph has no floor.
    fn locate<'py>(&self, py: Python<'py>, point: [f64; 3]) -> PyResult<Bound<'py, PyAny>> {
        location(py, self.inner.locate(point))
    }

    /// `[(room, distance)]` on the point's floor within `radius` m, nearest first.
    fn rooms_within(&self, point: [f64; 3], radius: f64) -> Vec<(usize, f64)> {
        self.inner.rooms_within(point, radius)
    }

    /// `[(object index, distance)]` of objects whose centre is within `radius` m, nearest first.
    fn objects_within(&self, point: [f64; 3], radius: f64) -> Vec<(usize, f64)> {
        self.inner.objects_within(point, radius)
    }

    /// The object indices a room contains.
    fn objects_in(&self, room: usize) -> Vec<usize> {
        self.inner.objects_in(room).to_vec()
    }

    fn __len__(&self) -> usize {
        self.inner.rooms.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "SceneGraph({:?}: {} floors, {} rooms, {} objects)",
            self.inner.scene,
            self.inner.floors.len(),
            self.inner.rooms.len(),
            self.inner.objects.len()
        )
    }
}
