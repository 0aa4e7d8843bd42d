//! Matterport3D region and object annotations in the project's derived JSON form
//! (`mp3d/annotations/house_regions_8scans.json` of the data directory: Matterport3D `.house`
//! files parsed by the 360-visualization project), turned into [`GroundTruth`].
//!
//! The file is `{"_source": …, "scans": {<scan>: {"regions": {"<region_index>": {level,
//! label, center, bbox_lo, bbox_hi, height}}, "viewpoints": {<id>: {region_index, position}},
//! "objects": [{object_index, region_index, category_raw, mpcat40, center, axis0, axis1,
//! radii}]}}}`, in the Matterport3D frame (z up, metres).
//!
//! A scan becomes a [`House`] and then ground truth by the `.house` rules of
//! [`mp3d_house`](super::mp3d_house), so both sources agree. What the JSON lacks is filled in
//! so:
//! - a level is the box around its regions: a floor's `z_min` is the lowest region floor of
//!   its level, `z_max` the next floor's `z_min` (the top of the highest region for the top
//!   floor), `ceiling` the median region height;
//! - rooms are the region boxes as rectangles (the JSON has no floor polygons), numbered
//!   densely in region-index order ([`Mp3dGroundTruth::region_rooms`]);
//! - an object keeps its box; its id is `object_index + 1`, its name `category_raw` (`#`
//!   read as a blank), its category the mpcat40 name, where `?` (the parser's mark for an
//!   object without a category) is [`Category::UNLABELED`] and any other name that is not
//!   mpcat40 is an error naming the scan and the object;
//! - an object or viewpoint of region `-1` goes to the room whose region box holds it (the
//!   smallest such); an object that no box holds is dropped and listed in
//!   [`Mp3dGroundTruth::dropped_objects`]; a region index that the scan does not have is an
//!   error.
//!
//! [`Category::UNLABELED`]: crate::category::Category::UNLABELED

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::Value;

use super::mp3d_house::{House, Level, Mp3dGroundTruth, Object, ObjectCategory, Panorama, Region};
use crate::category::Category;
use crate::error::{Result, SceneError};
use crate::geometry::Obb;
use crate::scene::GroundTruth;

/// Where the file lives in the data directory.
pub const ANNOTATIONS_FILE: &str = "mp3d/annotations/house_regions_8scans.json";

/// One region of a scan.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RegionAnnotation {
    /// The level (storey) index.
    pub level: usize,
    /// The one-letter Matterport3D region label (`-`: none).
    pub label: String,
    /// A representative position.
    pub center: [f64; 3],
    /// The low corner of the region's box (its z is the region's floor).
    pub bbox_lo: [f64; 3],
    /// The high corner of the region's box.
    pub bbox_hi: [f64; 3],
    /// The height of the region above its floor.
    pub height: f64,
}

/// One viewpoint (panorama) of a scan.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ViewpointAnnotation {
    /// The region it stands in (`-1`: none).
    pub region_index: i64,
    /// Its position.
    pub position: [f64; 3],
}

/// One object of a scan.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ObjectAnnotation {
    /// The object index.
    pub object_index: usize,
    /// The region it stands in (`-1`: none).
    pub region_index: i64,
    /// The raw category name, blanks written as `#` (`kitchen#cabinet`; `?`: none).
    pub category_raw: String,
    /// The mpcat40 category name (`?`: none).
    pub mpcat40: String,
    /// The centre of its box.
    pub center: [f64; 3],
    /// The box's first axis.
    pub axis0: [f64; 3],
    /// The box's second axis.
    pub axis1: [f64; 3],
    /// The box's half-extents.
    pub radii: [f64; 3],
}

/// The annotations of one scan.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanAnnotations {
    /// Region index → region.
    pub regions: BTreeMap<usize, RegionAnnotation>,
    /// Viewpoint id → viewpoint.
    pub viewpoints: BTreeMap<String, ViewpointAnnotation>,
    /// The objects, in file order.
    pub objects: Vec<ObjectAnnotation>,
}

/// The annotations file: every scan it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Mp3dAnnotations {
    /// The file, named in errors.
    pub path: PathBuf,
    /// The file's provenance note (`_source`).
    pub source: String,
    /// Scan id → its annotations.
    pub scans: BTreeMap<String, ScanAnnotations>,
}

impl Mp3dAnnotations {
    /// Reads the file at [`ANNOTATIONS_FILE`] of a data directory.
    pub fn in_data_dir(data_dir: &Path) -> Result<Self> {
        Self::read(&data_dir.join(ANNOTATIONS_FILE))
    }

    /// Reads an annotations file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses the text of an annotations file; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let err = |record: &str, message: String| SceneError::Format {
            path: path.to_path_buf(),
            record: record.to_string(),
            message,
        };
        let value: Value = serde_json::from_str(text).map_err(|source| SceneError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        let source = match value.get("_source") {
            None => String::new(),
            Some(Value::String(s)) => s.clone(),
            Some(_) => return Err(err("_source", "expected a string".into())),
        };
        let scans = object(path, &value, "scans", "top level")?;
        let mut out = BTreeMap::new();
        for (scan, v) in scans {
            let at = format!("scans.{scan}");
            let mut regions = BTreeMap::new();
            for (key, r) in object(path, v, "regions", &at)? {
                let record = format!("{at}.regions.{key}");
                let index = key.parse().map_err(|_| {
                    err(
                        &record,
                        "expected the key to be a region index (an integer ≥ 0)".into(),
                    )
                })?;
                regions.insert(index, record_of(path, &record, r)?);
            }
            let mut viewpoints = BTreeMap::new();
            for (id, p) in object(path, v, "viewpoints", &at)? {
                let record = format!("{at}.viewpoints.{id}");
                viewpoints.insert(id.clone(), record_of(path, &record, p)?);
            }
            let objects = match v.get("objects") {
                Some(Value::Array(items)) => items
                    .iter()
                    .enumerate()
                    .map(|(i, o)| record_of(path, &format!("{at}.objects[{i}]"), o))
                    .collect::<Result<Vec<_>>>()?,
                _ => return Err(err(&at, "expected an array `objects`".into())),
            };
            out.insert(
                scan.clone(),
                ScanAnnotations {
                    regions,
                    viewpoints,
                    objects,
                },
            );
        }
        Ok(Self {
            path: path.to_path_buf(),
            source,
            scans: out,
        })
    }

    /// The scan ids, sorted.
    pub fn scan_ids(&self) -> Vec<&str> {
        self.scans.keys().map(String::as_str).collect()
    }

    /// The annotations of one scan.
    pub fn scan(&self, scan: &str) -> Result<&ScanAnnotations> {
        self.scans.get(scan).ok_or_else(|| SceneError::Format {
            path: self.path.clone(),
            record: "scans".into(),
            message: format!(
                "no scan {scan:?} (the file holds {})",
                self.scan_ids().join(", ")
            ),
        })
    }

    /// One scan as `.house` records (see the module documentation for what is filled in).
    pub fn house(&self, scan: &str) -> Result<House> {
        let s = self.scan(scan)?;
        let at = format!("scans.{scan}");
        let mut levels: BTreeMap<usize, Level> = BTreeMap::new();
        for r in s.regions.values() {
            let level = levels.entry(r.level).or_insert_with(|| Level {
                record: format!("{at}.regions (level {})", r.level),
                index: r.level,
                label: "-".into(),
                position: r.center,
                lo: r.bbox_lo,
                hi: r.bbox_hi,
            });
            for d in 0..3 {
                level.lo[d] = level.lo[d].min(r.bbox_lo[d]);
                level.hi[d] = level.hi[d].max(r.bbox_hi[d]);
            }
        }
        let regions = s
            .regions
            .iter()
            .map(|(&index, r)| Region {
                record: format!("{at}.regions.{index}"),
                index,
                level: r.level as i64,
                label: r.label.clone(),
                position: r.center,
                lo: r.bbox_lo,
                hi: r.bbox_hi,
                height: r.height,
            })
            .collect();
        let panoramas = s
            .viewpoints
            .iter()
            .enumerate()
            .map(|(index, (id, v))| Panorama {
                record: format!("{at}.viewpoints.{id}"),
                name: id.clone(),
                index,
                region: v.region_index,
                position: v.position,
            })
            .collect();
        // One category per distinct (raw name, mpcat40 name), as C lines are.
        let mut categories: Vec<ObjectCategory> = Vec::new();
        let mut objects = Vec::new();
        for (i, o) in s.objects.iter().enumerate() {
            let record = format!("{at}.objects[{i}] (object_index {})", o.object_index);
            let raw = o.category_raw.replace('#', " ");
            let mpcat40 = match o.mpcat40.as_str() {
                "?" => Category::UNLABELED,
                name => Category::from_name(name).ok_or_else(|| SceneError::Format {
                    path: self.path.clone(),
                    record: record.clone(),
                    message: format!(
                        "`mpcat40` {name:?} is not an mpcat40 category name (or `?` for none)"
                    ),
                })?,
            };
            let category = match categories
                .iter()
                .position(|c| c.mapping_name == raw && c.mpcat40_index == mpcat40.index() as i64)
            {
                Some(c) => c,
                None => {
                    categories.push(ObjectCategory {
                        record: record.clone(),
                        index: categories.len(),
                        mapping_index: -1,
                        mapping_name: raw,
                        mpcat40_index: mpcat40.index() as i64,
                        mpcat40_name: mpcat40.name().to_string(),
                    });
                    categories.len() - 1
                }
            };
            objects.push(Object {
                record,
                index: o.object_index,
                region: o.region_index,
                category: category as i64,
                obb: Obb {
                    center: o.center,
                    axis0: o.axis0,
                    axis1: o.axis1,
                    radii: o.radii,
                },
            });
        }
        Ok(House {
            path: self.path.clone(),
            scene: scan.to_string(),
            name: scan.to_string(),
            label: "-".into(),
            levels: levels.into_values().collect(),
            regions,
            portals: Vec::new(),
            surfaces: Vec::new(),
            vertices: Vec::new(),
            panoramas,
            categories,
            objects,
        })
    }

    /// One scan's ground truth with the region → room and viewpoint → room maps and the
    /// objects left out.
    pub fn convert(&self, scan: &str) -> Result<Mp3dGroundTruth> {
        self.house(scan)?.ground_truth()
    }

    /// One scan's ground truth.
    pub fn ground_truth(&self, scan: &str) -> Result<GroundTruth> {
        Ok(self.convert(scan)?.ground_truth)
    }

    /// One scan's viewpoint id → room id map (rooms as [`Mp3dAnnotations::ground_truth`]
    /// numbers them).
    pub fn viewpoint_rooms(&self, scan: &str) -> Result<BTreeMap<String, usize>> {
        Ok(self.convert(scan)?.viewpoint_rooms)
    }
}

/// The JSON object under `key` of `value` (itself at `at`).
fn object<'a>(
    path: &Path,
    value: &'a Value,
    key: &str,
    at: &str,
) -> Result<&'a serde_json::Map<String, Value>> {
    value
        .get(key)
        .and_then(Value::as_object)
        .ok_or_else(|| SceneError::Format {
            path: path.to_path_buf(),
            record: at.to_string(),
            message: format!("expected an object `{key}`"),
        })
}

/// One record, its shape errors naming it.
fn record_of<T: DeserializeOwned>(path: &Path, record: &str, value: &Value) -> Result<T> {
    T::deserialize(value).map_err(|e| SceneError::Format {
        path: path.to_path_buf(),
        record: record.to_string(),
        message: e.to_string(),
    })
}
