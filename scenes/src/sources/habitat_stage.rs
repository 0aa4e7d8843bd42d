//! Habitat stages: a `.glb` placed by its `<name>.stage_config.json` (habitat-sim's stage
//! attributes), read into the world frame.
//!
//! [`read_glb`](crate::gltf::read_glb) turns glTF's y up into our z up, which is right for a
//! stage whose config says `"up": [0, 1, 0]` (habitat's default). A stage authored z up
//! (`"up": [0, 0, 1]`, as `simple_room.glb`) is already in our frame, so that turn is undone.
//! The config's `scale` is along the stage's own axes and is applied after; `render_asset`
//! names the mesh, relative to the config. Other keys (lighting, physics, receptacles) do not
//! change geometry and are ignored. Any other `up` is refused, naming the file and the field.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{json_kind, Result, SceneError};
use crate::gltf::{read_glb, world_to_gltf};
use crate::mesh::TriMesh;

/// The stage config beside a `.glb` (`<stem>.stage_config.json`).
pub fn stage_config_of(glb: &Path) -> PathBuf {
    let stem = glb.file_stem().map(|s| s.to_string_lossy().into_owned());
    glb.with_file_name(format!("{}.stage_config.json", stem.unwrap_or_default()))
}

/// Reads a habitat stage from its `.stage_config.json` or its `.glb` (whose config beside it,
/// if any, places it; without one the `.glb` is read as habitat reads it by default, y up).
pub fn read_stage(path: &Path) -> Result<TriMesh> {
    let is_config = path.to_string_lossy().ends_with(".stage_config.json");
    let config_path = if is_config {
        path.to_path_buf()
    } else {
        stage_config_of(path)
    };
    if !config_path.exists() {
        return read_glb(path);
    }
    let bad = |field: &str, message: String| SceneError::Format {
        path: config_path.clone(),
        record: field.to_string(),
        message,
    };
    let text = std::fs::read_to_string(&config_path).map_err(|source| SceneError::Io {
        path: config_path.clone(),
        source,
    })?;
    let json: Value =
        serde_json::from_str(&text).map_err(|e| bad("top level", format!("not JSON: {e}")))?;
    let vector = |field: &str| -> Result<Option<[f32; 3]>> {
        match json.get(field) {
            None | Some(Value::Null) => Ok(None),
            Some(v) => {
                let xs: Option<Vec<f32>> = v
                    .as_array()
                    .filter(|a| a.len() == 3)
                    .and_then(|a| a.iter().map(|x| x.as_f64().map(|x| x as f32)).collect());
                match xs {
                    Some(x) if x.iter().all(|c| c.is_finite()) => Ok(Some([x[0], x[1], x[2]])),
                    _ => Err(bad(
                        field,
                        format!("expected three finite numbers, found {}", json_kind(v)),
                    )),
                }
            }
        }
    };
    let z_up = match vector("up")? {
        None | Some([0.0, 1.0, 0.0]) => false,
        Some([0.0, 0.0, 1.0]) => true,
        Some(u) => {
            return Err(bad(
                "up",
                format!("{u:?}: only [0, 1, 0] (y up) and [0, 0, 1] (z up) are supported"),
            ))
        }
    };
    let glb = if is_config {
        let asset = json
            .get("render_asset")
            .and_then(Value::as_str)
            .ok_or_else(|| bad("render_asset", "expected the stage's mesh file name".into()))?;
        config_path.with_file_name(asset)
    } else {
        path.to_path_buf()
    };
    let mut mesh = read_glb(&glb)?;
    let scale = vector("scale")?;
    if let Some(s) = scale {
        if s.iter().any(|&c| c <= 0.0) {
            return Err(bad(
                "scale",
                format!("{s:?}: every factor must be positive"),
            ));
        }
    }
    for p in &mut mesh.positions {
        if z_up {
            *p = world_to_gltf(*p);
        }
        if let Some(s) = scale {
            // Along the stage's axes: (x, y, z) there is (x, y, z) here when z up, else
            // (x, −z, y).
            let (sx, sy, sz) = if z_up {
                (s[0], s[1], s[2])
            } else {
                (s[0], s[2], s[1])
            };
            *p = [p[0] * sx, p[1] * sy, p[2] * sz];
        }
    }
    Ok(mesh)
}
