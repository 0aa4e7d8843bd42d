//! SSG-derived observations from Python: the observation builder over a discrete env, and
//! its benchmark.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use spatialnav_env::observe::observer::{
    Components, Image, ObservationConfig, Observer as RustObserver, SceneSource,
};
use spatialnav_env::observe::timing::time_observations;

use crate::discrete::DiscreteEnv;
use crate::errors::to_py;

/// An observation config from keyword-style entries: a preset name or a dict of settings
/// (see `ObservationConfig::from_settings`).
pub fn parse_config(py: Python<'_>, entries: &Bound<'_, PyAny>) -> PyResult<ObservationConfig> {
    ObservationConfig::from_settings(&crate::llm::json_from_py(py, entries)?).map_err(to_py)
}

/// A configuration's settings as a dict (every key, defaults filled in).
pub fn settings_dict<'py>(py: Python<'py>, c: &ObservationConfig) -> PyResult<Bound<'py, PyDict>> {
    let text = serde_json::Value::Object(c.settings()).to_string();
    py.import("json")?
        .call_method1("loads", (text,))?
        .cast_into::<PyDict>()
        .map_err(Into::into)
}

/// The settings of an observation config, with the defaults filled in: `observations` is a
/// preset name (`"spatialnav"`, …) or a dict of settings, optionally with `"preset"`.
/// Unknown keys and bad values raise, naming them.
#[pyfunction]
pub fn observation_settings<'py>(
    py: Python<'py>,
    observations: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    settings_dict(py, &parse_config(py, observations)?)
}

/// The components of an observation config and their spaces' shapes:
/// `{"images": {name: shape}, "texts": [name]}`.
#[pyfunction]
pub fn observation_shapes<'py>(
    py: Python<'py>,
    observations: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let c = parse_config(py, observations)?;
    let images = PyDict::new(py);
    for (name, shape) in c.image_shapes() {
        images.set_item(name, shape)?;
    }
    let d = PyDict::new(py);
    d.set_item("images", images)?;
    d.set_item("texts", c.text_components())?;
    Ok(d)
}

/// The settings of a run: `base` (the settings a policy declares), replaced by the preset
/// `preset` when one is named, then each `"KEY=VALUE"` of `overrides` set over it (see
/// `ObservationConfig::resolve`); every key filled in.
#[pyfunction]
#[pyo3(signature = (base, preset=None, overrides=Vec::new()))]
pub fn resolve_observation<'py>(
    py: Python<'py>,
    base: &Bound<'py, PyAny>,
    preset: Option<&str>,
    overrides: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let base = parse_config(py, base)?;
    let c = ObservationConfig::resolve(base, preset, &overrides).map_err(to_py)?;
    settings_dict(py, &c)
}

/// One line per observation setting: its key, the values it takes and its default.
#[pyfunction]
pub fn observation_help() -> Vec<String> {
    ObservationConfig::settings_help()
}

/// The observation presets: `[(name, description)]`.
#[pyfunction]
pub fn observation_presets() -> Vec<(String, String)> {
    spatialnav_env::observe::settings::PRESETS
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

fn image<'py>(py: Python<'py>, im: Image) -> PyResult<Bound<'py, PyAny>> {
    let shape = [im.height as usize, im.width as usize, 3];
    Ok(PyArray1::from_vec(py, im.rgb).reshape(shape)?.into_any())
}

/// Builds the SSG observations (spatial map, panorama, remote objects) of discrete envs over
/// the built-in houses or a generated dataset.
#[pyclass(module = "spatialnav._core", frozen)]
pub struct Observer {
    inner: RustObserver,
}

#[pymethods]
impl Observer {
    /// An observer with `config` (a preset name, or a dict: spatial_map / remote_objects in
    /// {"off", "gt", "predicted"}, panorama in {"off", "text", "compass", "seq"},
    /// object_names in {"category", "name"}, radius, map_size, heading_up, compass_size,
    /// cache_mb, preset) over the built-in houses (`data_dir=None`) or the dataset in
    /// `data_dir`.
    #[new]
    #[pyo3(signature = (config, data_dir=None))]
    fn new(py: Python<'_>, config: &Bound<'_, PyAny>, data_dir: Option<PathBuf>) -> PyResult<Self> {
        let source = data_dir.map_or(SceneSource::Builtin, SceneSource::Dataset);
        let inner = RustObserver::new(parse_config(py, config)?, source).map_err(to_py)?;
        Ok(Self { inner })
    }

    /// Checks that every scan of `world` can give this observer's components (see the Rust
    /// `Observer::check`); raises with the reason otherwise.
    fn check(&self, py: Python<'_>, world: PyRef<'_, crate::discrete::World>) -> PyResult<()> {
        let scans = world.inner.episode_set().scans();
        py.detach(|| self.inner.check(&scans)).map_err(to_py)
    }

    /// The observation of an env's current state: a dict with the components that are on
    /// (`spatial_map` and `compass` as (H, W, 3) uint8 arrays, `views` a list of them,
    /// `map_text`, `panorama_text`, `remote_objects` strings).
    fn observe<'py>(
        &self,
        py: Python<'py>,
        env: PyRef<'_, DiscreteEnv>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let place = env.sim.place();
        let obs = py.detach(|| self.inner.observe(&place)).map_err(to_py)?;
        components_dict(py, obs)
    }

    /// The observation of a continuous env at the agent's exact pose (the waypoints as the
    /// candidates): the same dict as [`Observer::observe`].
    fn observe_continuous<'py>(
        &self,
        py: Python<'py>,
        mut env: PyRefMut<'_, crate::continuous::ContinuousEnv>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let place = env.agent_place()?;
        let obs = py.detach(|| self.inner.observe(&place)).map_err(to_py)?;
        components_dict(py, obs)
    }

    /// The observations of every sub-env of a vector env, batched: images stacked into
    /// `(num_envs, …)` uint8 arrays, texts as tuples of strings.
    fn observe_vec<'py>(
        &self,
        py: Python<'py>,
        env: PyRef<'_, crate::vector::VecEnv>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let places: Vec<_> = env.inner.sims().iter().map(|s| s.place()).collect();
        let all = py
            .detach(|| self.inner.observe_all(&places))
            .map_err(to_py)?;
        let d = PyDict::new(py);
        let n = all.len();
        let stack = |images: Vec<&Image>| -> PyResult<Bound<'py, PyAny>> {
            let (w, h) = (images[0].width as usize, images[0].height as usize);
            let mut data = Vec::with_capacity(images.len() * w * h * 3);
            for im in &images {
                data.extend_from_slice(&im.rgb);
            }
            Ok(PyArray1::from_vec(py, data)
                .reshape([images.len(), h, w, 3])?
                .into_any())
        };
        if n == 0 {
            return Ok(d);
        }
        if all[0].spatial_map.is_some() {
            d.set_item(
                "spatial_map",
                stack(all.iter().filter_map(|o| o.spatial_map.as_ref()).collect())?,
            )?;
        }
        if all[0].compass.is_some() {
            d.set_item(
                "compass",
                stack(all.iter().filter_map(|o| o.compass.as_ref()).collect())?,
            )?;
        }
        if all[0].views.is_some() {
            let views: Vec<&Image> = all.iter().flat_map(|o| o.views.iter().flatten()).collect();
            let (w, h) = (views[0].width as usize, views[0].height as usize);
            d.set_item(
                "views",
                stack(views)?.call_method1("reshape", ((n, 8, h, w, 3),))?,
            )?;
        }
        for (key, get) in [
            (
                "map_text",
                (|o: &spatialnav_env::observe::observer::Components| o.map_text.clone())
                    as fn(&_) -> Option<String>,
            ),
            ("panorama_text", |o| o.panorama_text.clone()),
            ("remote_objects", |o| o.remote_objects.clone()),
        ] {
            if get(&all[0]).is_some() {
                let texts: Vec<String> = all.iter().map(|o| get(o).unwrap_or_default()).collect();
                d.set_item(key, pyo3::types::PyTuple::new(py, texts)?)?;
            }
        }
        Ok(d)
    }

    /// How many viewpoint panoramas were rendered so far (the rest came from the cache).
    #[getter]
    fn panorama_renders(&self) -> usize {
        self.inner.panorama_renders()
    }
}

/// Times the observation components: the map and the compass image (on a mesh subdivided to at
/// least `min_triangles`, a real scan's size) on one thread, and observed env steps on
/// `threads` threads.
#[pyfunction]
#[pyo3(signature = (seed=3, min_triangles=50_000, repeats=20, steps=200, threads=2))]
pub fn bench_observations<'py>(
    py: Python<'py>,
    seed: u64,
    min_triangles: usize,
    repeats: usize,
    steps: usize,
    threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let pool = |n: usize| crate::bench::bench_pool(n);
    let (one, many) = (pool(1)?, pool(threads)?);
    let single = py
        .detach(|| one.install(|| time_observations(seed, min_triangles, repeats, 0)))
        .map_err(to_py)?;
    let parallel = py
        .detach(|| many.install(|| time_observations(seed, 0, 1, steps)))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("map_ms", single.map_ms)?;
    d.set_item("compass_ms", single.compass_ms)?;
    d.set_item("compose_ms", single.compose_ms)?;
    d.set_item("triangles", single.triangles)?;
    d.set_item("full_obs_steps_per_s", parallel.full_obs_steps_per_s)?;
    d.set_item("steps", parallel.steps)?;
    d.set_item("threads", threads)?;
    Ok(d)
}

/// Walks episode `index` of `world` with the shortest-path expert and writes the map, the
/// compass image and the text observations of every step into `out`; `config` as for
/// `Observer`, scenes from the built-in houses (`data_dir=None`) or a dataset. Returns the
/// paths written.
#[pyfunction]
#[pyo3(signature = (world, index, out, config, data_dir=None))]
pub fn render_episode(
    py: Python<'_>,
    world: PyRef<'_, crate::discrete::World>,
    index: usize,
    out: PathBuf,
    config: &Bound<'_, PyAny>,
    data_dir: Option<PathBuf>,
) -> PyResult<Vec<String>> {
    let config = parse_config(py, config)?;
    let source = data_dir.map_or(SceneSource::Builtin, SceneSource::Dataset);
    let world = world.inner.clone();
    let paths = py
        .detach(|| {
            spatialnav_env::observe::observer::render_episode(&world, source, index, config, &out)
        })
        .map_err(to_py)?;
    Ok(paths
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect())
}

/// The components that are on, as a dict: `spatial_map` and `compass` as (H, W, 3) uint8
/// arrays, `views` a list of them, `map_text`, `panorama_text`, `remote_objects` strings.
pub fn components_dict(py: Python<'_>, obs: Components) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    if let Some(m) = obs.spatial_map {
        d.set_item("spatial_map", image(py, m)?)?;
    }
    if let Some(t) = obs.map_text {
        d.set_item("map_text", t)?;
    }
    if let Some(c) = obs.compass {
        d.set_item("compass", image(py, c)?)?;
    }
    if let Some(views) = obs.views {
        let list = PyList::empty(py);
        for v in views {
            list.append(image(py, v)?)?;
        }
        d.set_item("views", list)?;
    }
    if let Some(t) = obs.panorama_text {
        d.set_item("panorama_text", t)?;
    }
    if let Some(t) = obs.remote_objects {
        d.set_item("remote_objects", t)?;
    }
    Ok(d)
}
