//! Episode records in the real formats, written as their own tools write them:
//!
//! - R2R: `{distance, scan, path_id, path, heading, instructions[3]}`, a JSON array;
//! - REVERIE v1: `{distance, ix, scan, heading, instructions_l, path_id, objId, path, id,
//!   instructions}`, a JSON array, and the merged per-viewpoint visible-object file (REVERIE's
//!   `BBox` folder merged): `"<scan>_<viewpoint>"` → `{viewpoint: {objId: {name, visible_pos,
//!   bbox2d}}}`, names with `#` for spaces as REVERIE writes them;
//! - RxR guide: `{instruction_id, path_id, split, scan, path, heading, instruction, language,
//!   annotator_id, edit_distance}`, one JSON object a line.
//!
//! Every map is a `BTreeMap`, so the same records serialise to the same bytes.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use spatialnav_scenes::Scene;

use super::visibility::{in_reverie_range, object_views};
use crate::error::{EnvError, Result};

/// An R2R path record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct R2rRecord {
    /// The path length in metres, rounded to 2 decimals.
    pub distance: f64,
    /// The scan id.
    pub scan: String,
    /// The path id.
    pub path_id: u64,
    /// The viewpoint ids, start first.
    pub path: Vec<String>,
    /// The start heading in radians (0 = +y, clockwise positive), 3 decimals.
    pub heading: f64,
    /// The instructions (three).
    pub instructions: Vec<String>,
}

/// A REVERIE v1 record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReverieRecord {
    /// The path length in metres, rounded to 2 decimals.
    pub distance: f64,
    /// The record's index (here: its position among the house's REVERIE records).
    pub ix: u64,
    /// The scan id.
    pub scan: String,
    /// The start heading in radians, 3 decimals.
    pub heading: f64,
    /// Long, R2R-style instructions of the path to the object.
    pub instructions_l: Vec<String>,
    /// The path id.
    pub path_id: u64,
    /// The target object's id.
    #[serde(rename = "objId")]
    pub obj_id: u32,
    /// The viewpoint ids, start first.
    pub path: Vec<String>,
    /// `"<path_id>_<objId>"`.
    pub id: String,
    /// The short, high-level instructions.
    pub instructions: Vec<String>,
}

/// An RxR guide record (one instruction of one path).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RxrRecord {
    /// The instruction id.
    pub instruction_id: u64,
    /// The path id.
    pub path_id: u64,
    /// The split name.
    pub split: String,
    /// The scan id.
    pub scan: String,
    /// The viewpoint ids, start first.
    pub path: Vec<String>,
    /// The start heading in radians, 3 decimals.
    pub heading: f64,
    /// The instruction.
    pub instruction: String,
    /// The language tag, `en-US`.
    pub language: String,
    /// The annotator id (0: generated).
    pub annotator_id: u64,
    /// The guide's edit distance (0 for generated instructions).
    pub edit_distance: f64,
}

/// One object of a REVERIE visible-object entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BBoxObject {
    /// The object's name, spaces written as `#`.
    pub name: String,
    /// The discretised views (0..36, 12 headings × 3 elevations) that see it.
    pub visible_pos: Vec<u8>,
    /// Its 2-D box `[x, y, w, h]` in each of those views (640×480 images).
    pub bbox2d: Vec<[i32; 4]>,
}

/// REVERIE's merged visible-object file: `"<scan>_<viewpoint>"` → viewpoint → objId → object.
pub type ReverieVisible = BTreeMap<String, BTreeMap<String, BTreeMap<String, BBoxObject>>>;

/// A value rounded to a number of decimals.
pub fn round_to(x: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (x * scale).round() / scale
}

/// The visible-object entries of every viewpoint of a scene: the objects seen from it within
/// [`REVERIE_RANGE`](super::visibility::REVERIE_RANGE), whatever their room or category, with
/// the views that see them. Viewpoints that see nothing get an empty entry, as REVERIE's
/// per-viewpoint files do.
pub fn reverie_visible(scene: &Scene, visible: &[Vec<(u32, usize)>]) -> ReverieVisible {
    let scan = scene.id();
    let mut out = ReverieVisible::new();
    for v in 0..scene.graph.len() {
        let vp = scene.graph.viewpoint(v);
        let mut objects = BTreeMap::new();
        for o in &scene.ground_truth.objects {
            if !in_reverie_range(scene, visible, v, o) {
                continue;
            }
            let views = object_views(vp.position, &o.obb);
            objects.insert(
                o.id.to_string(),
                BBoxObject {
                    name: o.name.replace(' ', "#"),
                    visible_pos: views.iter().map(|x| x.0).collect(),
                    bbox2d: views.iter().map(|x| x.1).collect(),
                },
            );
        }
        out.insert(
            format!("{scan}_{}", vp.id),
            BTreeMap::from([(vp.id.clone(), objects)]),
        );
    }
    out
}

fn write_text(path: &Path, text: String) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| EnvError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    std::fs::write(path, text).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a value as indented JSON (R2R and REVERIE files are JSON arrays, the visible-object
/// file an object).
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|source| EnvError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    write_text(path, text)
}

/// Writes records one JSON object a line (RxR's guide files).
pub fn write_jsonl<T: Serialize>(path: &Path, records: &[T]) -> Result<()> {
    let mut text = String::new();
    for r in records {
        let line = serde_json::to_string(r).map_err(|source| EnvError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        text.push_str(&line);
        text.push('\n');
    }
    write_text(path, text)
}

#[cfg(test)]
mod tests {
    use super::super::fixture;
    use super::*;

    #[test]
    fn field_names_are_the_real_ones() {
        let r = ReverieRecord {
            distance: 1.0,
            ix: 0,
            scan: "s".into(),
            heading: 0.5,
            instructions_l: vec!["a".into()],
            path_id: 3,
            obj_id: 7,
            path: vec!["v".into()],
            id: "3_7".into(),
            instructions: vec!["b".into()],
        };
        let text = serde_json::to_string(&r).unwrap();
        assert_eq!(
            text,
            r#"{"distance":1.0,"ix":0,"scan":"s","heading":0.5,"instructions_l":["a"],"path_id":3,"objId":7,"path":["v"],"id":"3_7","instructions":["b"]}"#
        );
        assert_eq!(round_to(12.3456, 2), 12.35);
    }

    #[test]
    fn visible_entries_cover_every_viewpoint_with_non_empty_views() {
        let scene = fixture::house();
        let vis = reverie_visible(&scene, &fixture::visible(&scene));
        assert_eq!(vis.len(), scene.graph.len());
        let mut listed = 0;
        for (key, entry) in &vis {
            let (scan, vp) = key.split_once('_').unwrap();
            assert_eq!(scan, scene.id());
            let objects = &entry[vp];
            for o in objects.values() {
                listed += 1;
                assert!(!o.visible_pos.is_empty() && o.visible_pos.len() == o.bbox2d.len());
                assert!(o.visible_pos.iter().all(|&v| v < 36));
                assert!(o.bbox2d.iter().all(|b| b[0] >= 0
                    && b[1] >= 0
                    && b[0] + b[2] <= 640
                    && b[1] + b[3] <= 480
                    && b[2] > 0
                    && b[3] > 0));
                assert!(!o.name.contains(' '));
            }
        }
        assert!(listed > 30, "{listed}");
    }
}
