//! habitat-sim region annotations (`*.semantic_config.json`), turned into [`GroundTruth`]
//! rooms and floors.
//!
//! The file holds `region_annotations: [{name, label, poly_loop: [[x, y, z], …],
//! floor_height, extrusion_height, min_bounds, max_bounds}]` in habitat's y-up frame: a
//! region is the prism of `extrusion_height` over the polygon `poly_loop`, which lies at
//! `floor_height`. Everything is converted once, here, to the world frame:
//! `(x, y, z)_habitat → (x, −z, y)_world`, and polygons are made counter-clockwise in world
//! x-y (the turn mirrors nothing, but files list loops either way round).
//!
//! Labels are room names: [`RoomType::from_name`] names, one-letter Matterport3D labels,
//! Matterport3D's own long names (`entryway/foyer/lobby`) and common synonyms, case,
//! `_` and `-` aside (see [`room_type_of_label`]). A label none of these knows is
//! [`RoomType::OtherRoom`] ("clearly a room, but the function is not clear"); the raw label is
//! kept in [`HabitatRegion::label`].
//!
//! Floors are the distinct floor heights, lowest first (heights within 5 cm are one floor):
//! `z_min` is the lowest floor height of the group, `z_max` the next floor's `z_min` (for the
//! highest, its tallest region's top), `ceiling` the median extrusion height.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::Value;

use super::mp3d_house::{ccw, median};
use crate::category::RoomType;
use crate::error::{Result, SceneError};
use crate::geometry::polygon_area;
use crate::scene::{Floor, GroundTruth, Room, GROUND_TRUTH_SCHEMA};

/// Floor heights closer than this are one floor, in metres.
pub const FLOOR_TOLERANCE: f64 = 0.05;

/// One region, in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct HabitatRegion {
    /// The region's name.
    pub name: String,
    /// The label as written.
    pub label: String,
    /// The room type of the label.
    pub room_type: RoomType,
    /// The outline, counter-clockwise in world x-y.
    pub polygon: Vec<[f64; 2]>,
    /// The height of its floor (world z).
    pub floor_z: f64,
    /// The height of the prism above the floor.
    pub height: f64,
    /// The low corner of its box.
    pub lo: [f64; 3],
    /// The high corner of its box.
    pub hi: [f64; 3],
}

/// A region annotations file.
#[derive(Debug, Clone, PartialEq)]
pub struct HabitatRegions {
    /// The file, named in errors.
    pub path: PathBuf,
    /// The regions, in file order.
    pub regions: Vec<HabitatRegion>,
}

/// A region as the file writes it.
#[derive(Deserialize)]
struct RawRegion {
    name: String,
    label: String,
    poly_loop: Vec<[f64; 3]>,
    floor_height: f64,
    extrusion_height: f64,
    min_bounds: [f64; 3],
    max_bounds: [f64; 3],
}

/// A habitat point (y up) in the world frame (z up).
pub fn habitat_to_world(p: [f64; 3]) -> [f64; 3] {
    [p[0], -p[2], p[1]]
}

/// The room type of a region label (see the module documentation), `None` when no rule
/// knows it.
pub fn room_type_of_label(label: &str) -> Option<RoomType> {
    let name = label
        .trim()
        .to_lowercase()
        .replace(['_', '-'], " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    // A one-letter label is case-sensitive (`b` bedroom, `B` bar).
    if label.trim().chars().count() == 1 {
        return RoomType::from_name(label.trim());
    }
    if let Some(t) = RoomType::from_name(&name) {
        return Some(t);
    }
    let synonym = match name.as_str() {
        "bath" | "restroom" | "washroom" | "shower room" => RoomType::Bathroom,
        "master bedroom" | "guest room" | "guest bedroom" | "nursery" => RoomType::Bedroom,
        "wardrobe" | "walk in closet" | "pantry" => RoomType::Closet,
        "dining" | "breakfast room" => RoomType::DiningRoom,
        "entryway/foyer/lobby" | "entrance" | "entry" | "foyer" | "lobby" => RoomType::Entryway,
        "familyroom" | "familyroom/lounge" | "family" => RoomType::FamilyRoom,
        "hall" | "corridor" | "hallway/corridor" => RoomType::Hallway,
        "laundryroom/mudroom" | "laundry" | "laundryroom" | "mudroom" => RoomType::LaundryRoom,
        "livingroom" | "living" | "sitting room" => RoomType::LivingRoom,
        "meetingroom/conferenceroom" | "meetingroom" | "conference room" => RoomType::MeetingRoom,
        "study" | "home office" => RoomType::Office,
        "porch/terrace/deck/driveway"
        | "porch/terrace/deck"
        | "terrace"
        | "deck"
        | "patio"
        | "driveway" => RoomType::Porch,
        "rec/game" | "game room" | "recreation room" | "playroom" => RoomType::RecRoom,
        "stair" | "staircase" | "stairway" | "stairwell" => RoomType::Stairs,
        "wc" | "lavatory" | "powder room" | "half bath" => RoomType::Toilet,
        "utilityroom/toolroom" | "utility" | "tool room" | "workshop" => RoomType::UtilityRoom,
        "tv" | "media room" | "home theater" | "home theatre" => RoomType::TvRoom,
        "workout/gym/exercise" | "workout" | "exercise room" | "fitness room" => RoomType::Gym,
        "outdoor" | "outdoors" | "garden" | "yard" => RoomType::Outdoor,
        "other" | "room" => RoomType::OtherRoom,
        "spa/sauna" | "sauna" => RoomType::Spa,
        "no label" | "none" | "unknown" => RoomType::Unlabeled,
        _ => return None,
    };
    Some(synonym)
}

impl HabitatRegions {
    /// Reads a `*.semantic_config.json` file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses the text of a `*.semantic_config.json` file; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let err = |record: String, message: String| SceneError::Format {
            path: path.to_path_buf(),
            record,
            message,
        };
        let value: Value = serde_json::from_str(text).map_err(|source| SceneError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        let Some(items) = value.get("region_annotations").and_then(Value::as_array) else {
            return Err(err(
                "top level".into(),
                "expected an array `region_annotations`".into(),
            ));
        };
        let regions = items
            .iter()
            .enumerate()
            .map(|(i, item)| {
                let name = item.get("name").and_then(Value::as_str).unwrap_or("");
                let record = format!("region_annotations[{i}] ({name:?})");
                let r = RawRegion::deserialize(item);
                let r = r.map_err(|e| err(record.clone(), e.to_string()))?;
                let polygon = ccw(r
                    .poly_loop
                    .iter()
                    .map(|&p| {
                        let w = habitat_to_world(p);
                        [w[0], w[1]]
                    })
                    .collect());
                let area = polygon_area(&polygon);
                if polygon.len() < 3 || area < 1e-9 {
                    return Err(err(
                        record,
                        format!(
                            "`poly_loop` must enclose an area ({} distinct points, {area:.3} m²)",
                            polygon.len()
                        ),
                    ));
                }
                // The corners swap ends on the axis that changes sign (habitat z → world −y).
                let (lo, hi) = (
                    habitat_to_world(r.min_bounds),
                    habitat_to_world(r.max_bounds),
                );
                Ok(HabitatRegion {
                    room_type: room_type_of_label(&r.label).unwrap_or(RoomType::OtherRoom),
                    name: r.name,
                    label: r.label,
                    polygon,
                    floor_z: r.floor_height,
                    height: r.extrusion_height,
                    lo: std::array::from_fn(|d| lo[d].min(hi[d])),
                    hi: std::array::from_fn(|d| lo[d].max(hi[d])),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            path: path.to_path_buf(),
            regions,
        })
    }

    /// Floors and rooms (in file order; no doors or objects: the file has none) as ground
    /// truth of scene `scene`.
    pub fn ground_truth(&self, scene: &str) -> GroundTruth {
        let mut heights: Vec<f64> = self.regions.iter().map(|r| r.floor_z).collect();
        heights.sort_by(f64::total_cmp);
        // The lowest height of each group of heights within the tolerance of its neighbour.
        let mut levels: Vec<f64> = Vec::new();
        let mut last = f64::NEG_INFINITY;
        for h in heights {
            if h - last > FLOOR_TOLERANCE {
                levels.push(h);
            }
            last = h;
        }
        let floor_of = |z: f64| levels.iter().rposition(|&l| l <= z + 1e-12).unwrap_or(0);
        let floors = levels
            .iter()
            .enumerate()
            .map(|(f, &z_min)| {
                let on: Vec<&HabitatRegion> = self
                    .regions
                    .iter()
                    .filter(|r| floor_of(r.floor_z) == f)
                    .collect();
                let mut extrusions: Vec<f64> = on.iter().map(|r| r.height).collect();
                let ceiling = median(&mut extrusions).unwrap_or_default();
                let top = on
                    .iter()
                    .map(|r| r.floor_z + r.height)
                    .fold(z_min, f64::max);
                Floor {
                    index: f,
                    z_min,
                    z_max: levels.get(f + 1).copied().unwrap_or(top),
                    ceiling,
                }
            })
            .collect();
        let rooms = self
            .regions
            .iter()
            .enumerate()
            .map(|(id, r)| Room {
                id,
                floor: floor_of(r.floor_z),
                room_type: r.room_type,
                polygon: r.polygon.clone(),
                open_to: Vec::new(),
            })
            .collect();
        GroundTruth {
            schema: GROUND_TRUTH_SCHEMA.to_string(),
            scene: scene.to_string(),
            floors,
            rooms,
            doors: Vec::new(),
            objects: Vec::new(),
        }
    }
}
