//! Depth images of the continuous simulator: what VLN-CE's depth sensor gives, rendered by
//! the CPU rasteriser at the agent's exact pose.
//!
//! Design:
//! - [`DepthConfig`] is the sensor: image size, horizontal field of view, the depth range and
//!   whether values are normalised. Its presets are VLN-CE's, read from its configuration
//!   files (jacobkrantz/VLN-CE): `habitat_extensions/config/vlnce_task.yaml` sets R2R-CE's
//!   `DEPTH_SENSOR` to `WIDTH: 256, HEIGHT: 256` and inherits the rest from habitat-lab's
//!   `habitat/config/default.py` (`HFOV 90`, `MIN_DEPTH 0.0`, `MAX_DEPTH 10.0`,
//!   `NORMALIZE_DEPTH True`); `rxr_vlnce_english_task.yaml` (and its Hindi and Telugu twins)
//!   sets RxR-CE's to `WIDTH: 640, HEIGHT: 480, HFOV: 79, MIN_DEPTH: 0.5, MAX_DEPTH: 5.0`.
//! - Values are what habitat-lab's `HabitatSimDepthSensor` returns: the z distance along the
//!   optical axis (not the ray's length; the rasteriser's `Frame::depth` already is that),
//!   clipped to `[min_depth, max_depth]`, then `(d − min) / (max − min)` when normalised. A
//!   pixel that sees nothing within `max_depth` reads `max_depth` (1.0 normalised): the
//!   camera's far plane is `max_depth`, so farther surfaces and empty space look alike.
//!   (habitat-sim gives 0 where a ray meets no mesh at all, which habitat then clips to
//!   `min_depth`; here open space reads as far, not as touching the lens.)
//! - The camera stands [`CAMERA_HEIGHT`] above the agent's feet, where the compass image and
//!   the panorama of the continuous envs are rendered (`ContinuousSim::agent_place`), facing
//!   the state's heading and tilted by its elevation (LOOK_UP / LOOK_DOWN). VLN-CE mounts its
//!   sensors at 1.25 m (R2R-CE) and 0.88 m (RxR-CE); one height here keeps depth and the SSG
//!   views of a step at one pose.
//! - A scene's rasteriser is built once, on its first depth image, and shared by every
//!   simulator of the scene ([`ContinuousScene::rasteriser`]); a scene that never renders
//!   depth only keeps a copy of its mesh. A [`DepthCamera`] keeps its buffers between images.

use std::sync::OnceLock;

use spatialnav_scenes::TriMesh;

use super::sim::{ContinuousScene, ContinuousSim};
use super::CAMERA_HEIGHT;
use crate::error::{EnvError, Result};
use crate::render::raster::{Camera, Frame, Rasteriser, RenderOptions, MAX_IMAGE_SIDE};

/// The camera's near clipping plane (m): nearer than the agent's radius, so that nothing the
/// capsule can stand next to is clipped away.
const NEAR: f64 = 0.01;

/// The depth sensor: image size, field of view and the range of its values.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthConfig {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Horizontal field of view (radians, in (0, π)); the vertical one follows from the
    /// aspect ratio (square pixels), as in habitat-sim.
    pub hfov: f64,
    /// Depths below this are reported as it (m), ≥ 0.
    pub min_depth: f64,
    /// Depths above this, and pixels that see nothing, are reported as it (m).
    pub max_depth: f64,
    /// Whether values are mapped from `[min_depth, max_depth]` to `[0, 1]`.
    pub normalize: bool,
}

impl Default for DepthConfig {
    /// R2R-CE's sensor ([`DepthConfig::r2r_ce`]).
    fn default() -> Self {
        Self::r2r_ce()
    }
}

impl DepthConfig {
    /// The names [`DepthConfig::preset`] knows, the continuous tasks'.
    pub const PRESETS: [&'static str; 2] = ["r2r-ce", "rxr-ce"];

    /// The fields [`DepthConfig::with_overrides`] sets.
    pub const FIELDS: [&'static str; 6] = [
        "width",
        "height",
        "hfov",
        "min_depth",
        "max_depth",
        "normalize",
    ];

    /// R2R-CE's depth sensor: 256×256, 90° horizontal field of view, 0 to 10 m, normalised.
    pub fn r2r_ce() -> Self {
        Self {
            width: 256,
            height: 256,
            hfov: 90f64.to_radians(),
            min_depth: 0.0,
            max_depth: 10.0,
            normalize: true,
        }
    }

    /// RxR-CE's depth sensor: 640 wide × 480 high, 79° horizontal field of view, 0.5 to
    /// 5 m, normalised.
    pub fn rxr_ce() -> Self {
        Self {
            width: 640,
            height: 480,
            hfov: 79f64.to_radians(),
            min_depth: 0.5,
            max_depth: 5.0,
            normalize: true,
        }
    }

    /// The preset of a continuous task: `"r2r-ce"` or `"rxr-ce"`.
    pub fn preset(task: &str) -> Result<Self> {
        match task {
            "r2r-ce" => Ok(Self::r2r_ce()),
            "rxr-ce" => Ok(Self::rxr_ce()),
            other => Err(EnvError::Config(format!(
                "depth: no preset {other:?}; the presets are {}",
                Self::PRESETS.join(", ")
            ))),
        }
    }

    /// This configuration with some fields replaced, from a JSON object whose keys are
    /// [`DepthConfig::FIELDS`] (`hfov` in radians); checked. Fails naming an unknown key, a
    /// value of the wrong type or the first field out of range.
    pub fn with_overrides(mut self, overrides: &serde_json::Value) -> Result<Self> {
        let bad = |m: String| Err(EnvError::Config(format!("depth: {m}")));
        let Some(fields) = overrides.as_object() else {
            return bad(format!(
                "the settings must be an object with keys among {}, not {overrides}",
                Self::FIELDS.join(", ")
            ));
        };
        for (key, value) in fields {
            let pixels = || -> Result<u32> {
                value
                    .as_u64()
                    .and_then(|v| u32::try_from(v).ok())
                    .ok_or_else(|| {
                        EnvError::Config(format!(
                            "depth: {key} must be a whole number of pixels, not {value}"
                        ))
                    })
            };
            let number = || -> Result<f64> {
                value.as_f64().ok_or_else(|| {
                    EnvError::Config(format!("depth: {key} must be a number, not {value}"))
                })
            };
            match key.as_str() {
                "width" => self.width = pixels()?,
                "height" => self.height = pixels()?,
                "hfov" => self.hfov = number()?,
                "min_depth" => self.min_depth = number()?,
                "max_depth" => self.max_depth = number()?,
                "normalize" => {
                    self.normalize = value.as_bool().ok_or_else(|| {
                        EnvError::Config(format!(
                            "depth: normalize must be true or false, not {value}"
                        ))
                    })?
                }
                other => {
                    return bad(format!(
                        "unknown setting {other:?}; the settings are {}",
                        Self::FIELDS.join(", ")
                    ))
                }
            }
        }
        self.validate()?;
        Ok(self)
    }

    /// Checks every field, naming the first that is out of range: width and height between 1
    /// and [`MAX_IMAGE_SIDE`], `hfov` in (0, π) radians, `0 ≤ min_depth < max_depth`, both
    /// finite, and `max_depth` beyond the near plane (1 cm).
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(EnvError::Config(format!("depth: {m}")));
        for (name, side) in [("width", self.width), ("height", self.height)] {
            if side == 0 || side > MAX_IMAGE_SIDE {
                return bad(format!(
                    "{name} {side} must be between 1 and {MAX_IMAGE_SIDE} pixels"
                ));
            }
        }
        if !(self.hfov > 0.0 && self.hfov < std::f64::consts::PI) {
            return bad(format!(
                "hfov {} must be in (0, π) radians (90° is {:.4})",
                self.hfov,
                90f64.to_radians()
            ));
        }
        if !(self.min_depth >= 0.0 && self.min_depth.is_finite()) {
            return bad(format!(
                "min_depth {} must be finite and at least 0 m",
                self.min_depth
            ));
        }
        if !(self.max_depth.is_finite() && self.max_depth > self.min_depth.max(NEAR)) {
            return bad(format!(
                "max_depth {} must be finite and greater than min_depth {} and {NEAR} m",
                self.max_depth, self.min_depth
            ));
        }
        Ok(())
    }

    /// The bounds of the values: `(0, 1)` normalised, else `(min_depth, max_depth)`.
    pub fn range(&self) -> (f64, f64) {
        if self.normalize {
            (0.0, 1.0)
        } else {
            (self.min_depth, self.max_depth)
        }
    }
}

/// A depth sensor on the continuous agent: renders [`DepthConfig`] images of its simulator's
/// scene at the agent's pose, reusing its buffers.
#[derive(Debug)]
pub struct DepthCamera {
    config: DepthConfig,
    frame: Frame,
    image: Vec<f32>,
}

impl DepthCamera {
    /// A camera with a checked configuration.
    pub fn new(config: DepthConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            frame: Frame::default(),
            image: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DepthConfig {
        &self.config
    }

    /// The pinhole camera of a view from `eye` (the centre of projection) along `heading`
    /// and `elevation`.
    pub fn camera(&self, eye: [f64; 3], heading: f64, elevation: f64) -> Camera {
        Camera {
            position: eye,
            heading,
            elevation,
            hfov: self.config.hfov,
            width: self.config.width,
            height: self.config.height,
            near: NEAR,
            far: self.config.max_depth,
        }
    }

    /// The depth image at the agent's pose: [`CAMERA_HEIGHT`] above its feet, along its
    /// heading and elevation; row-major, top row first, `width × height` values. Fails before
    /// the simulator's first `reset`.
    pub fn render(&mut self, sim: &ContinuousSim) -> Result<&[f32]> {
        let s = sim.state();
        if s.trail.is_empty() {
            return Err(EnvError::Config(
                "depth: the simulator has no episode yet (call reset first)".into(),
            ));
        }
        // The same eye as `ContinuousSim::agent_place` gives the other observers.
        let p = s.position;
        let eye = [p[0], p[1], p[2] + CAMERA_HEIGHT];
        self.render_view(sim.scene(), eye, s.heading, s.elevation)
    }

    /// The depth image of `scene` from `eye` along `heading` and `elevation` (see
    /// [`DepthCamera::render`]).
    pub fn render_view(
        &mut self,
        scene: &ContinuousScene,
        eye: [f64; 3],
        heading: f64,
        elevation: f64,
    ) -> Result<&[f32]> {
        let camera = self.camera(eye, heading, elevation);
        // Only the z buffer is wanted: no shading, fog or labels to resolve.
        let options = RenderOptions {
            shading: false,
            fog_start: f64::INFINITY,
            fog_end: f64::INFINITY,
            depth: true,
            semantics: false,
            // A scene mesh of unknown orientation (a scan, a file) is seen from both sides.
            cull_back_faces: false,
            ..RenderOptions::default()
        };
        scene
            .rasteriser()?
            .render_into(&camera, &options, &mut self.frame)?;
        let z = self.frame.depth.as_deref().unwrap_or(&[]);
        let (lo, hi) = (self.config.min_depth as f32, self.config.max_depth as f32);
        // Normalising maps `[lo, hi]` onto `[0, 1]`; otherwise metres pass through.
        let (offset, scale) = if self.config.normalize {
            (lo, 1.0 / (hi - lo))
        } else {
            (0.0, 1.0)
        };
        self.image.clear();
        // Nothing seen is infinite, which the clamp turns into the far end as well.
        self.image
            .extend(z.iter().map(|&d| (d.clamp(lo, hi) - offset) * scale));
        Ok(&self.image)
    }
}

/// A scene's mesh and, once a depth image asks for it, its rasteriser.
pub(crate) struct SceneViews {
    mesh: TriMesh,
    rasteriser: OnceLock<std::result::Result<Rasteriser, String>>,
}

impl SceneViews {
    /// Keeps a copy of the mesh; builds nothing yet.
    pub(crate) fn new(mesh: &TriMesh) -> Self {
        Self {
            mesh: mesh.clone(),
            rasteriser: OnceLock::new(),
        }
    }

    /// The rasteriser, built on the first call (by one thread; others wait for it).
    pub(crate) fn rasteriser(&self) -> Result<&Rasteriser> {
        self.rasteriser
            .get_or_init(|| Rasteriser::new(&self.mesh).map_err(|e| e.to_string()))
            .as_ref()
            .map_err(|m| EnvError::Config(format!("depth: {m}")))
    }
}

impl std::fmt::Debug for SceneViews {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The mesh itself would print every vertex.
        f.debug_struct("SceneViews")
            .field("triangles", &self.mesh.len())
            .field("built", &self.rasteriser.get().is_some())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_overrides_name_what_is_wrong() {
        for name in DepthConfig::PRESETS {
            DepthConfig::preset(name).unwrap().validate().unwrap();
        }
        let c = DepthConfig::r2r_ce()
            .with_overrides(&serde_json::json!({"width": 64, "max_depth": 5.0}))
            .unwrap();
        assert_eq!((c.width, c.height, c.max_depth), (64, 256, 5.0));
        for (bad, field) in [
            (serde_json::json!({"width": 0}), "width"),
            (serde_json::json!({"width": -3}), "width"),
            (serde_json::json!({"hfov": 90}), "hfov"),
            (serde_json::json!({"min_depth": -1.0}), "min_depth"),
            (serde_json::json!({"max_depth": 0.0}), "max_depth"),
            (serde_json::json!({"normalize": 1}), "normalize"),
            (serde_json::json!({"fov": 1.0}), "fov"),
        ] {
            let e = DepthConfig::r2r_ce().with_overrides(&bad).unwrap_err();
            assert!(e.to_string().contains(field), "{bad}: {e}");
        }
        assert!(DepthConfig::preset("r2r")
            .unwrap_err()
            .to_string()
            .contains("r2r-ce, rxr-ce"));
    }
}
