//! The continuous envs' depth sensor from Python: a [`DepthCamera`] of a task's preset (with
//! overrides) renders a [`ContinuousEnv`]'s depth image at its agent's pose. The settings,
//! their presets and checks live in the Rust `continuous::depth`; this only converts types.

use numpy::{PyArray1, PyArray3, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spatialnav_env::continuous::{DepthCamera as RustCamera, DepthConfig};

use crate::continuous::ContinuousEnv;
use crate::errors::to_py;

/// A depth sensor for continuous envs.
#[pyclass(module = "spatialnav._core")]
pub struct DepthCamera {
    inner: RustCamera,
}

#[pymethods]
impl DepthCamera {
    /// The depth sensor of `task` (`"r2r-ce"` or `"rxr-ce"`, VLN-CE's presets), with the
    /// settings in `overrides` replaced (keys `width`, `height`, `hfov` in radians,
    /// `min_depth`, `max_depth`, `normalize`).
    #[new]
    #[pyo3(signature = (task="r2r-ce", overrides=None))]
    fn new(py: Python<'_>, task: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut config = DepthConfig::preset(task).map_err(to_py)?;
        if let Some(d) = overrides {
            let value = crate::llm::json_from_py(py, d.as_any())?;
            config = config.with_overrides(&value).map_err(to_py)?;
        }
        Ok(Self {
            inner: RustCamera::new(config).map_err(to_py)?,
        })
    }

    /// The settings, with `low` and `high`, the bounds of the values.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.inner.config();
        let (low, high) = c.range();
        let d = PyDict::new(py);
        d.set_item("width", c.width)?;
        d.set_item("height", c.height)?;
        d.set_item("hfov", c.hfov)?;
        d.set_item("min_depth", c.min_depth)?;
        d.set_item("max_depth", c.max_depth)?;
        d.set_item("normalize", c.normalize)?;
        d.set_item("low", low)?;
        d.set_item("high", high)?;
        Ok(d)
    }

    /// The depth image at `env`'s agent pose: float32 of shape `(height, width, 1)`.
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        env: PyRef<'_, ContinuousEnv>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let sim = env.sim()?;
        let camera = &mut self.inner;
        let image = py
            .detach(|| camera.render(sim).map(<[f32]>::to_vec))
            .map_err(to_py)?;
        let (w, h) = (
            camera.config().width as usize,
            camera.config().height as usize,
        );
        PyArray1::from_vec(py, image).reshape([h, w, 1])
    }
}
