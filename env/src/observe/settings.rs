//! Observation settings by name: the one place that knows the keys, their defaults, the named
//! presets and the shapes of the images they give.
//!
//! Design: the Python spaces, the command line and the prompt templates' observation settings
//! all go through here (`{"spatial_map": "gt", "map_size": 512}`), so a default or a preset
//! is written once, in Rust, and every caller reads it.

use serde_json::{json, Map, Value};

use crate::error::{EnvError, Result};

use super::compass::CompassSize;
use super::object_names::ObjectNames;
use super::observer::{Annotation, ObservationConfig, PanoramaKind, ViewSource};

/// The settings, in the order [`ObservationConfig::settings`] lists them, each with the
/// values it takes (what `--help` shows beside the defaults, which come from
/// [`ObservationConfig::default`]).
pub const SETTINGS: [(&str, &str); 12] = [
    ("spatial_map", "off, gt or predicted"),
    ("map_image", "true or false (false: the map in words only)"),
    ("panorama", "off, text, compass or seq"),
    ("remote_objects", "off, gt or predicted"),
    (
        "scene_graph",
        "off, gt or predicted (the explored scene, for planners)",
    ),
    ("object_names", "category or name"),
    ("radius", "metres the map shows around the agent"),
    ("map_size", "pixels of the map's side"),
    ("heading_up", "true or false"),
    ("compass_size", "512, 768, 1024 or 1536 pixels"),
    (
        "views",
        "auto, mesh or skybox (where the compass and seq views come from; auto: the mesh, else Matterport3D skyboxes)",
    ),
    ("cache_mb", "MiB the cached panoramas may take"),
];

/// The setting keys, in the order [`ObservationConfig::settings`] lists them.
pub fn setting_keys() -> impl Iterator<Item = &'static str> {
    SETTINGS.iter().map(|(k, _)| *k)
}

/// The named presets: the components of the paper's agents and baselines.
pub const PRESETS: [(&str, &str); 7] = [
    ("off", "no scene-graph component"),
    (
        "spatialnav",
        "the full SpatialNav agent: ground-truth map, compass image, remote objects",
    ),
    ("navgpt", "the text panorama (NavGPT)"),
    (
        "mapgpt",
        "the map in words (no picture) and the eight views (MapGPT's candidate views)",
    ),
    ("smap-only", "the spatial map alone"),
    ("navgpt-smap", "the text panorama and the spatial map"),
    (
        "spatialnav-text",
        "SpatialNav with the text panorama instead of the compass image (the paper's Table 4 \"text\" rows; runs on the real scans, objects by their names)",
    ),
];

impl Annotation {
    /// The name [`Annotation::parse`] reads.
    pub fn as_str(self) -> &'static str {
        match self {
            Annotation::Off => "off",
            Annotation::GroundTruth => "gt",
            Annotation::Predicted => "predicted",
        }
    }
}

impl PanoramaKind {
    /// The name [`PanoramaKind::parse`] reads.
    pub fn as_str(self) -> &'static str {
        match self {
            PanoramaKind::Off => "off",
            PanoramaKind::Text => "text",
            PanoramaKind::Compass => "compass",
            PanoramaKind::Seq => "seq",
        }
    }
}

fn bad(key: &str, value: &Value, expected: &str) -> EnvError {
    EnvError::Config(format!(
        "observation setting {key}={value}: expected {expected}"
    ))
}

impl ObservationConfig {
    /// A named preset (see [`PRESETS`]).
    pub fn preset(name: &str) -> Result<Self> {
        let gt = Annotation::GroundTruth;
        let base = Self::default();
        Ok(match name {
            "off" => base,
            "spatialnav" => Self::spatialnav(),
            "navgpt" => Self {
                panorama: PanoramaKind::Text,
                ..base
            },
            "mapgpt" => Self {
                spatial_map: gt,
                map_image: false,
                panorama: PanoramaKind::Seq,
                ..base
            },
            "smap-only" => Self {
                spatial_map: gt,
                ..base
            },
            "navgpt-smap" => Self {
                spatial_map: gt,
                panorama: PanoramaKind::Text,
                ..base
            },
            // A real scan's objects are REVERIE's annotated ones: their own names say more
            // than a category (a `picture`, not `misc`).
            "spatialnav-text" => Self {
                panorama: PanoramaKind::Text,
                object_names: ObjectNames::Name,
                ..Self::spatialnav()
            },
            other => {
                let names: Vec<&str> = PRESETS.iter().map(|p| p.0).collect();
                return Err(EnvError::Config(format!(
                    "unknown observation preset {other:?}: expected one of {}",
                    names.join(", ")
                )));
            }
        })
    }

    /// Sets one setting by key; an unknown key or a value of the wrong kind is an error that
    /// names both.
    pub fn set(&mut self, key: &str, value: &Value) -> Result<()> {
        let text = || value.as_str().ok_or_else(|| bad(key, value, "a string"));
        let number = || value.as_f64().ok_or_else(|| bad(key, value, "a number"));
        let whole = || {
            value
                .as_u64()
                .and_then(|v| u32::try_from(v).ok())
                .ok_or_else(|| bad(key, value, "a whole number"))
        };
        match key {
            "spatial_map" => self.spatial_map = Annotation::parse(text()?)?,
            "map_image" => {
                self.map_image = value
                    .as_bool()
                    .ok_or_else(|| bad(key, value, "true or false"))?
            }
            "panorama" => self.panorama = PanoramaKind::parse(text()?)?,
            "remote_objects" => self.remote_objects = Annotation::parse(text()?)?,
            "scene_graph" => self.scene_graph = Annotation::parse(text()?)?,
            "object_names" => self.object_names = ObjectNames::parse(text()?)?,
            "radius" => self.map.radius = number()?,
            "map_size" => self.map.size_px = whole()?,
            "heading_up" => {
                self.map.heading_up = value
                    .as_bool()
                    .ok_or_else(|| bad(key, value, "true or false"))?
            }
            "compass_size" => self.compass_size = CompassSize::from_pixels(whole()?)?,
            "views" => self.views = ViewSource::parse(text()?)?,
            "cache_mb" => self.cache_bytes = (whole()? as usize) << 20,
            other => {
                return Err(EnvError::Config(format!(
                    "unknown observation setting {other:?}: expected one of {}",
                    setting_keys().collect::<Vec<_>>().join(", ")
                )))
            }
        }
        self.map.validate()
    }

    /// Sets one setting from its text form (`radius=3.84` on a command line): `true` and
    /// `false`, numbers, and otherwise the text itself, then checked as [`Self::set`] checks.
    pub fn set_text(&mut self, key: &str, text: &str) -> Result<()> {
        let value = match text.trim() {
            "true" => Value::Bool(true),
            "false" => Value::Bool(false),
            t => t
                .parse::<u64>()
                .map(Value::from)
                .ok()
                .or_else(|| {
                    t.parse::<f64>()
                        .ok()
                        .and_then(|f| serde_json::Number::from_f64(f).map(Value::Number))
                })
                .unwrap_or_else(|| Value::String(t.to_string())),
        };
        self.set(key, &value)
    }

    /// The configuration of a run: `base` (what the policy declares), replaced by the preset
    /// `preset` when one is named, then each `KEY=VALUE` of `overrides` set over it; an
    /// entry without `=` is an error that names it.
    pub fn resolve(base: Self, preset: Option<&str>, overrides: &[String]) -> Result<Self> {
        let mut c = match preset {
            Some(name) => Self::preset(name)?,
            None => base,
        };
        for entry in overrides {
            let (key, text) = entry.split_once('=').ok_or_else(|| {
                EnvError::Config(format!(
                    "observation setting {entry:?}: expected KEY=VALUE (keys: {})",
                    setting_keys().collect::<Vec<_>>().join(", ")
                ))
            })?;
            c.set_text(key.trim(), text)?;
        }
        Ok(c)
    }

    /// One line per setting: its key, the values it takes and its default.
    pub fn settings_help() -> Vec<String> {
        let defaults = Self::default().settings();
        SETTINGS
            .iter()
            .map(|(k, values)| {
                let default = match &defaults[*k] {
                    Value::String(s) => s.clone(),
                    other => other.to_string(),
                };
                format!("{k}: {values} (default {default})")
            })
            .collect()
    }

    /// A configuration from settings: a preset name (a string), or an object of settings
    /// over the defaults, optionally starting from `{"preset": NAME}`.
    pub fn from_settings(settings: &Value) -> Result<Self> {
        match settings {
            Value::Null => Ok(Self::default()),
            Value::String(name) => Self::preset(name),
            Value::Object(entries) => {
                let mut c = match entries.get("preset") {
                    Some(Value::String(name)) => Self::preset(name)?,
                    Some(other) => return Err(bad("preset", other, "a preset name")),
                    None => Self::default(),
                };
                for (k, v) in entries.iter().filter(|(k, _)| *k != "preset") {
                    c.set(k, v)?;
                }
                Ok(c)
            }
            other => Err(EnvError::Config(format!(
                "observation settings {other}: expected a preset name or an object of settings"
            ))),
        }
    }

    /// Every setting by key (what [`Self::from_settings`] reads back to this configuration).
    pub fn settings(&self) -> Map<String, Value> {
        let mut m = Map::new();
        for (k, v) in [
            ("spatial_map", json!(self.spatial_map.as_str())),
            ("map_image", json!(self.map_image)),
            ("panorama", json!(self.panorama.as_str())),
            ("remote_objects", json!(self.remote_objects.as_str())),
            ("scene_graph", json!(self.scene_graph.as_str())),
            ("object_names", json!(self.object_names.as_str())),
            ("radius", json!(self.map.radius)),
            ("map_size", json!(self.map.size_px)),
            ("heading_up", json!(self.map.heading_up)),
            ("compass_size", json!(self.compass_size.pixels())),
            ("views", json!(self.views.as_str())),
            ("cache_mb", json!(self.cache_bytes >> 20)),
        ] {
            m.insert(k.to_string(), v);
        }
        m
    }

    /// Whether any component is on (else the observer builds nothing).
    pub fn any(&self) -> bool {
        self.spatial_map != Annotation::Off
            || self.panorama != PanoramaKind::Off
            || self.remote_objects != Annotation::Off
            || self.scene_graph != Annotation::Off
    }

    /// Whether the explored scene is the only component on (it can do with the navigation
    /// graph alone where a scan has no object boxes).
    pub fn only_scene_graph(&self) -> bool {
        self.scene_graph != Annotation::Off
            && self.spatial_map == Annotation::Off
            && self.panorama == PanoramaKind::Off
            && self.remote_objects == Annotation::Off
    }

    /// The image components this configuration gives and their shapes (rows, columns, 3;
    /// `views` has a leading 8): what the Gymnasium spaces declare.
    pub fn image_shapes(&self) -> Vec<(&'static str, Vec<usize>)> {
        let mut out = Vec::new();
        if self.spatial_map != Annotation::Off && self.map_image {
            let s = self.map.size_px as usize;
            out.push(("spatial_map", vec![s, s, 3]));
        }
        let side = self.compass_size.pixels() as usize;
        let view = self.compass_size.view_side() as usize;
        match self.panorama {
            PanoramaKind::Compass => out.push(("compass", vec![side, side, 3])),
            PanoramaKind::Seq => out.push(("views", vec![8, view, view, 3])),
            PanoramaKind::Text | PanoramaKind::Off => {}
        }
        out
    }

    /// The text components this configuration gives.
    pub fn text_components(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        if self.spatial_map != Annotation::Off {
            out.push("map_text");
        }
        if self.panorama == PanoramaKind::Text {
            out.push("panorama_text");
        }
        if self.remote_objects != Annotation::Off {
            out.push("remote_objects");
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_read_back_to_the_same_configuration() {
        for (name, _) in PRESETS {
            let c = ObservationConfig::preset(name).unwrap();
            let back = ObservationConfig::from_settings(&Value::Object(c.settings())).unwrap();
            assert_eq!(back, c, "{name}");
        }
        assert_eq!(
            ObservationConfig::settings(&ObservationConfig::default()).len(),
            SETTINGS.len()
        );
    }

    #[test]
    fn a_preset_with_overrides_and_the_errors() {
        let c = ObservationConfig::from_settings(
            &json!({"preset": "spatialnav", "map_size": 512, "cache_mb": 64}),
        )
        .unwrap();
        assert_eq!(c.panorama, PanoramaKind::Compass);
        assert_eq!(c.map.size_px, 512);
        assert_eq!(c.cache_bytes, 64 << 20);
        let err = |v: Value| {
            ObservationConfig::from_settings(&v)
                .unwrap_err()
                .to_string()
        };
        assert!(
            err(json!({"spatal_map": "gt"})).contains("unknown observation setting \"spatal_map\"")
        );
        assert!(
            err(json!({"map_size": "big"})).contains("map_size=\"big\": expected a whole number")
        );
        assert!(err(json!("everything")).contains("unknown observation preset"));
        assert!(err(json!({"panorama": "fisheye"})).contains("fisheye"));
    }

    #[test]
    fn a_run_resolves_its_preset_and_overrides_from_text() {
        let base = ObservationConfig::spatialnav();
        let c = ObservationConfig::resolve(
            base,
            Some("spatialnav-text"),
            &[
                "radius=3.84".into(),
                "heading_up=false".into(),
                "map_size=512".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.panorama, PanoramaKind::Text);
        assert_eq!(c.spatial_map, Annotation::GroundTruth);
        assert_eq!(c.remote_objects, Annotation::GroundTruth);
        assert_eq!(c.object_names, ObjectNames::Name);
        assert_eq!(c.map.radius, 3.84);
        assert!(!c.map.heading_up);
        assert_eq!(c.map.size_px, 512);
        // No preset keeps what the policy declares.
        let kept = ObservationConfig::resolve(base, None, &["panorama=seq".into()]).unwrap();
        assert_eq!(kept.panorama, PanoramaKind::Seq);
        assert_eq!(kept.spatial_map, Annotation::GroundTruth);
        let err = |o: &str| {
            ObservationConfig::resolve(base, None, &[o.to_string()])
                .unwrap_err()
                .to_string()
        };
        assert!(
            err("radius").contains("expected KEY=VALUE"),
            "{}",
            err("radius")
        );
        assert!(err("radius=far").contains("radius=\"far\": expected a number"));
        assert!(err("panorama=3").contains("panorama=3: expected a string"));
        assert!(err("colour=red").contains("unknown observation setting \"colour\""));
    }

    #[test]
    fn the_help_lists_every_setting_with_its_default() {
        let help = ObservationConfig::settings_help();
        assert_eq!(help.len(), SETTINGS.len());
        assert!(help.contains(&"map_size: pixels of the map's side (default 1024)".to_string()));
        assert!(help[2].starts_with("panorama: off, text, compass or seq (default off)"));
    }

    #[test]
    fn shapes_follow_the_sizes() {
        let c = ObservationConfig::from_settings(
            &json!({"preset": "spatialnav", "map_size": 256, "compass_size": 512}),
        )
        .unwrap();
        assert_eq!(
            c.image_shapes(),
            vec![
                ("spatial_map", vec![256, 256, 3]),
                ("compass", vec![512, 512, 3])
            ]
        );
        assert_eq!(c.text_components(), vec!["map_text", "remote_objects"]);
    }
}
