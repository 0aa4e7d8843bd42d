//! REVERIE's per-viewpoint object boxes (`BBox_<split>_scans.json`, merged, or the folder of
//! `<scan>_<viewpoint>.json` files of `BBoxes_v2/`) as sightings: which object each viewpoint
//! sees, in which of MatterSim's 36 discretised views, and where in the view.
//!
//! A file maps `<scan>_<viewpoint>` → `{viewpoint: {objId: {name, visible_pos, bbox2d}}}`.
//! `visible_pos[k]` is a view index: heading `(ix mod 12)·30°`, elevation `(ix div 12 − 1)·30°`
//! (views 0–11 look 30° down); `bbox2d[k]` is that view's box `[x, y, w, h]` in pixels of a
//! 640×480 image with a vertical field of view of 60°. Names are raw Matterport3D names with `#`
//! for blanks. This is the only source of 3-D object knowledge the real scans have here.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{json_kind as kind, Result, SceneError};

/// The image size of a MatterSim view, pixels.
pub const VIEW_SIZE: (f64, f64) = (640.0, 480.0);

/// The vertical field of view of a MatterSim view, degrees.
pub const VIEW_VFOV_DEG: f64 = 60.0;

fn read_json(file: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(file).map_err(|source| SceneError::Io {
        path: file.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| SceneError::Json {
        path: file.to_path_buf(),
        source,
    })
}

/// Where a data directory keeps the object boxes of a split, in the order they are looked
/// for: REVERIE's merged file, its per-viewpoint folders, a merged file at the top.
pub fn box_file_candidates(split: &str) -> [String; 4] {
    [
        format!("reverie/BBox_{split}_scans.json"),
        "reverie/BBoxes_v2".into(),
        "reverie/BBoxes".into(),
        format!("BBox_{split}_scans.json"),
    ]
}

/// The object boxes of a split in a data directory; an error naming every place looked at.
pub fn box_file(data_dir: &Path, split: &str) -> Result<PathBuf> {
    let candidates = box_file_candidates(split);
    let path = crate::data_dir::first_existing(data_dir, &candidates);
    if path.exists() {
        return Ok(path);
    }
    Err(SceneError::Format {
        path: data_dir.to_path_buf(),
        record: format!("split {split}"),
        message: format!(
            "no object boxes (looked for {}; REVERIE's bbox release gives a merged BBox_<split>_scans.json or the BBoxes_v2 folder)",
            candidates.join(", ")
        ),
    })
}

/// One view in which a viewpoint sees an object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewBox {
    /// The view index, 0–35.
    pub view: usize,
    /// The box `[x, y, w, h]`, pixels.
    pub bbox: [f64; 4],
}

impl ViewBox {
    /// The view's heading and elevation, radians (MatterSim's: heading clockwise from +y,
    /// elevation up).
    pub fn heading_elevation(&self) -> (f64, f64) {
        let heading = ((self.view % 12) as f64 * 30.0).to_radians();
        let elevation = ((self.view / 12) as f64 * 30.0 - 30.0).to_radians();
        (heading, elevation)
    }

    /// The unit direction, world frame (z up), from the camera through the box's centre.
    pub fn ray(&self) -> [f64; 3] {
        let (h, e) = self.heading_elevation();
        let f = VIEW_SIZE.1 / 2.0 / (VIEW_VFOV_DEG / 2.0).to_radians().tan();
        let u = (self.bbox[0] + self.bbox[2] / 2.0 - VIEW_SIZE.0 / 2.0) / f;
        let v = (self.bbox[1] + self.bbox[3] / 2.0 - VIEW_SIZE.1 / 2.0) / f;
        let forward = [h.sin() * e.cos(), h.cos() * e.cos(), e.sin()];
        let right = [h.cos(), -h.sin(), 0.0];
        let up = [-h.sin() * e.sin(), -h.cos() * e.sin(), e.cos()];
        let d: [f64; 3] = std::array::from_fn(|i| forward[i] + u * right[i] - v * up[i]);
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        d.map(|x| x / n)
    }
}

/// What one viewpoint sees of one object.
#[derive(Debug, Clone, PartialEq)]
pub struct Sighting {
    /// The viewpoint id.
    pub viewpoint: String,
    /// The views it appears in (empty: listed, but seen in no view).
    pub views: Vec<ViewBox>,
}

/// One object of a scan with every sighting of it.
#[derive(Debug, Clone, PartialEq)]
pub struct SightedObject {
    /// The Matterport3D object id (its index in the scan's `.house` file).
    pub id: String,
    /// The name, `#` read as a blank (`coffee table`).
    pub name: String,
    /// The name as the file writes it (`coffee#table`).
    pub raw_name: String,
    /// The viewpoints that list it, sorted by id.
    pub sightings: Vec<Sighting>,
}

/// Every object sighting of the scans a file covers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sightings {
    /// The file or folder read.
    pub path: PathBuf,
    /// Scan → object id → the object.
    pub scans: BTreeMap<String, BTreeMap<String, SightedObject>>,
}

impl Sightings {
    /// Reads the object boxes of a split from a data directory ([`box_file`]).
    pub fn in_data_dir(data_dir: &Path, split: &str) -> Result<Self> {
        Self::read(&box_file(data_dir, split)?)
    }

    /// The object boxes of one scan, from whichever box file or folder of a data directory
    /// covers it: every split's merged file (`reverie/BBox_<split>_scans.json`, also at the
    /// top), then the per-viewpoint folders. The error names every place looked at.
    pub fn covering(data_dir: &Path, scan: &str) -> Result<Self> {
        let mut looked = Vec::new();
        for folder in [data_dir.join("reverie"), data_dir.to_path_buf()] {
            let mut merged: Vec<PathBuf> = std::fs::read_dir(&folder)
                .into_iter()
                .flatten()
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("BBox_") && n.ends_with("_scans.json"))
                })
                .collect();
            merged.sort();
            for file in merged {
                let found = Self::read(&file)?;
                if found.scans.contains_key(scan) {
                    return Ok(found);
                }
                looked.push(file.display().to_string());
            }
        }
        for folder in ["reverie/BBoxes_v2", "reverie/BBoxes"].map(|f| data_dir.join(f)) {
            if folder.is_dir() {
                let found = Self::read_scan_folder(&folder, Some(scan))?;
                if found.scans.contains_key(scan) {
                    return Ok(found);
                }
                looked.push(folder.display().to_string());
            }
        }
        Err(SceneError::Format {
            path: data_dir.to_path_buf(),
            record: format!("scan {scan}"),
            message: if looked.is_empty() {
                "no object boxes: the data directory has no reverie/BBox_<split>_scans.json and no reverie/BBoxes_v2 folder".into()
            } else {
                format!("no object boxes for this scan in {}", looked.join(", "))
            },
        })
    }

    /// Reads a merged file or a folder of per-viewpoint files.
    pub fn read(path: &Path) -> Result<Self> {
        if path.is_dir() {
            return Self::read_scan_folder(path, None);
        }
        Self::from_value(path, &read_json(path)?)
    }

    /// Reads a folder of per-viewpoint files (`<scan>_<viewpoint>.json`), only those of `scan`
    /// when given.
    fn read_scan_folder(path: &Path, scan: Option<&str>) -> Result<Self> {
        let mut out = Self {
            path: path.to_path_buf(),
            ..Self::default()
        };
        let prefix = scan.map(|s| format!("{s}_"));
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(|source| SceneError::Io {
                path: path.to_path_buf(),
                source,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .filter(|p| {
                prefix.as_deref().is_none_or(|pre| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with(pre))
                })
            })
            .collect();
        files.sort();
        for file in files {
            let key = file
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or_default()
                .to_string();
            out.add_entry(&file, &key, &read_json(&file)?)?;
        }
        out.sort();
        Ok(out)
    }

    /// The sightings of one merged file already parsed (`path` names it in errors).
    pub fn from_value(path: &Path, value: &Value) -> Result<Self> {
        let mut out = Self {
            path: path.to_path_buf(),
            ..Self::default()
        };
        let entries = value.as_object().ok_or_else(|| SceneError::Format {
            path: path.to_path_buf(),
            record: "top level".into(),
            message: format!(
                "expected an object keyed by <scan>_<viewpoint>, found {}",
                kind(value)
            ),
        })?;
        for (key, entry) in entries {
            out.add_entry(path, key, entry)?;
        }
        out.sort();
        Ok(out)
    }

    fn sort(&mut self) {
        for objects in self.scans.values_mut() {
            for o in objects.values_mut() {
                o.sightings.sort_by(|a, b| a.viewpoint.cmp(&b.viewpoint));
            }
        }
    }

    /// The objects of a scan; an error naming the file when it has none.
    pub fn scan(&self, scan: &str) -> Result<&BTreeMap<String, SightedObject>> {
        self.scans.get(scan).ok_or_else(|| SceneError::Format {
            path: self.path.clone(),
            record: format!("scan {scan}"),
            message: format!(
                "no object boxes for this scan (the file covers {} scans: {})",
                self.scans.len(),
                self.scans.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        })
    }

    fn add_entry(&mut self, path: &Path, key: &str, entry: &Value) -> Result<()> {
        let err = |message: String| SceneError::Format {
            path: path.to_path_buf(),
            record: format!("entry {key:?}"),
            message,
        };
        let (scan, _) = key
            .split_once('_')
            .ok_or_else(|| err("expected a key of the form <scan>_<viewpoint>".into()))?;
        let per_vp = entry.as_object().ok_or_else(|| {
            err(format!(
                "expected {{viewpoint: {{objId: {{name, visible_pos, bbox2d}}}}}}, found {}",
                kind(entry)
            ))
        })?;
        for (vp, objects) in per_vp {
            let objects = objects
                .as_object()
                .ok_or_else(|| err(format!("viewpoint {vp}: expected an object keyed by objId")))?;
            for (obj_id, info) in objects {
                let at = |field: &str, message: String| {
                    err(format!(
                        "viewpoint {vp}, object {obj_id}, {field}: {message}"
                    ))
                };
                let raw_name = info
                    .get("name")
                    .and_then(Value::as_str)
                    .ok_or_else(|| at("name", "expected a string".into()))?
                    .to_string();
                let views = parse_views(info).map_err(|(field, m)| at(field, m))?;
                let object = self
                    .scans
                    .entry(scan.to_string())
                    .or_default()
                    .entry(obj_id.clone())
                    .or_insert_with(|| SightedObject {
                        id: obj_id.clone(),
                        name: raw_name.replace('#', " "),
                        raw_name,
                        sightings: Vec::new(),
                    });
                object.sightings.push(Sighting {
                    viewpoint: vp.clone(),
                    views,
                });
            }
        }
        Ok(())
    }
}

/// The views of one entry: `visible_pos` with its `bbox2d`, pairwise.
fn parse_views(info: &Value) -> std::result::Result<Vec<ViewBox>, (&'static str, String)> {
    let positions = match info.get("visible_pos") {
        None | Some(Value::Null) => return Ok(Vec::new()),
        Some(Value::Array(a)) => a,
        Some(other) => {
            return Err((
                "visible_pos",
                format!("expected an array, found {}", kind(other)),
            ))
        }
    };
    let boxes = match info.get("bbox2d") {
        Some(Value::Array(a)) => a.as_slice(),
        None | Some(Value::Null) if positions.is_empty() => &[],
        Some(other) => {
            return Err((
                "bbox2d",
                format!("expected an array, found {}", kind(other)),
            ))
        }
        None => return Err(("bbox2d", "missing, but visible_pos lists views".into())),
    };
    if boxes.len() != positions.len() {
        return Err((
            "bbox2d",
            format!(
                "{} boxes for {} views in visible_pos",
                boxes.len(),
                positions.len()
            ),
        ));
    }
    positions
        .iter()
        .zip(boxes)
        .map(|(p, b)| {
            let view = p
                .as_u64()
                .filter(|&v| v < 36)
                .ok_or(("visible_pos", format!("{p}: expected a view index 0-35")))?
                as usize;
            let nums: Vec<f64> = b
                .as_array()
                .map(|a| a.iter().filter_map(Value::as_f64).collect())
                .unwrap_or_default();
            let bbox: [f64; 4] = nums
                .try_into()
                .map_err(|_| ("bbox2d", format!("{b}: expected [x, y, w, h]")))?;
            Ok(ViewBox { view, bbox })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_centre_of_a_level_view_looks_along_its_heading() {
        let centre = |view| ViewBox {
            view,
            bbox: [310.0, 230.0, 20.0, 20.0],
        };
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
        // View 12: heading 0 (+y), level.
        assert!(close(centre(12).ray(), [0.0, 1.0, 0.0]));
        // View 15: heading 90°, turned right: +x.
        assert!(close(centre(15).ray(), [1.0, 0.0, 0.0]));
        // View 0 looks 30° down.
        let d = centre(0).ray();
        assert!((d[2] + 0.5).abs() < 1e-9 && d[1] > 0.0);
        // A box at the right edge of view 12 is 45.2° (atan(320/f)) to the right of it.
        let right = ViewBox {
            view: 12,
            bbox: [630.0, 230.0, 20.0, 20.0],
        }
        .ray();
        let f = 240.0 / 30f64.to_radians().tan();
        assert!((right[0] / right[1] - 320.0 / f).abs() < 1e-9);
    }

    #[test]
    fn malformed_entries_name_the_file_and_the_key() {
        let dir = std::env::temp_dir().join(format!("spatialnav-bbox-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("BBox.json");
        for (text, expected) in [
            (r#"[]"#, "top level"),
            (r#"{"scanvp": {}}"#, "<scan>_<viewpoint>"),
            (
                r#"{"s_v": {"v": {"7": {"name": "chair", "visible_pos": [40], "bbox2d": [[1,2,3,4]]}}}}"#,
                "view index 0-35",
            ),
            (
                r#"{"s_v": {"v": {"7": {"name": "chair", "visible_pos": [4, 5], "bbox2d": [[1,2,3,4]]}}}}"#,
                "1 boxes for 2 views",
            ),
            (
                r#"{"s_v": {"v": {"7": {"visible_pos": []}}}}"#,
                "name: expected a string",
            ),
        ] {
            std::fs::write(&file, text).unwrap();
            let e = Sightings::read(&file).unwrap_err().to_string();
            assert!(
                e.contains("BBox.json") && e.contains(expected),
                "{text}: {e}"
            );
        }
        std::fs::write(
            &file,
            r#"{"s_v": {"v": {"7": {"name": "coffee#table", "visible_pos": [13], "bbox2d": [[1,2,3,4]]}}}}"#,
        )
        .unwrap();
        let s = Sightings::read(&file).unwrap();
        assert_eq!(s.scan("s").unwrap()["7"].name, "coffee table");
        assert!(s
            .scan("other")
            .unwrap_err()
            .to_string()
            .contains("no object boxes"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
