//! A scene: its ground-truth annotations (floors, rooms, doors, objects), its labelled mesh and
//! its navigation graph.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::category::{Category, RoomType};
use crate::error::{Result, SceneError};
use crate::geometry::{polygon_area, polygon_centroid, polygon_contains, Obb};
use crate::mesh::TriMesh;
use crate::navgraph::NavGraph;

/// The schema tag of ground-truth JSON files.
pub const GROUND_TRUTH_SCHEMA: &str = "spatialnav.ground_truth/1";

/// One storey of a building.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Floor {
    /// The floor's index, 0 = lowest.
    pub index: usize,
    /// The height of the walking surface.
    pub z_min: f64,
    /// The height where the next floor's walking surface begins (or the roof).
    pub z_max: f64,
    /// The height of the ceiling above the walking surface.
    pub ceiling: f64,
}

impl Floor {
    /// Whether a height lies within this storey (`z_min ≤ z < z_max`).
    pub fn contains_z(&self, z: f64) -> bool {
        z >= self.z_min && z < self.z_max
    }
}

/// One room (a Matterport3D region).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Room {
    /// The room's index in the scene.
    pub id: usize,
    /// The floor it is on.
    pub floor: usize,
    /// Its type.
    #[serde(rename = "type")]
    pub room_type: RoomType,
    /// Its outline on the floor plane, counter-clockwise, in metres.
    pub polygon: Vec<[f64; 2]>,
    /// The rooms it shares one open space with, no wall between them (empty for a walled
    /// room).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub open_to: Vec<usize>,
}

impl Room {
    /// Whether a point of the floor plane lies inside the room.
    pub fn contains_xy(&self, p: [f64; 2]) -> bool {
        polygon_contains(&self.polygon, p)
    }

    /// The floor area in m².
    pub fn area(&self) -> f64 {
        polygon_area(&self.polygon).abs()
    }

    /// The centroid of the floor area.
    pub fn centroid(&self) -> [f64; 2] {
        polygon_centroid(&self.polygon)
    }
}

/// What kind of gap joins two rooms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DoorKind {
    /// A doorway in a wall (no leaf), door height.
    Door,
    /// A wide opening in a wall, door height.
    Opening,
    /// The head or foot of a flight of stairs.
    Stairs,
}

/// A passage between two rooms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Door {
    /// The kind of passage.
    pub kind: DoorKind,
    /// The two rooms it joins.
    pub rooms: [usize; 2],
    /// The passage's width as a segment on the floor plane (its two ends).
    pub segment: [[f64; 2]; 2],
    /// The height of the floor at the passage.
    pub z: f64,
    /// The clear height of the passage.
    pub height: f64,
}

impl Door {
    /// The midpoint of the passage.
    pub fn center(&self) -> [f64; 2] {
        [
            (self.segment[0][0] + self.segment[1][0]) / 2.0,
            (self.segment[0][1] + self.segment[1][1]) / 2.0,
        ]
    }

    /// The clear width.
    pub fn width(&self) -> f64 {
        let [a, b] = self.segment;
        (b[0] - a[0]).hypot(b[1] - a[1])
    }
}

/// An annotated object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneObject {
    /// The object id: its instance id in the mesh and point cloud (never 0).
    pub id: u32,
    /// The mpcat40 category.
    pub category: Category,
    /// The everyday name ("refrigerator", "nightstand"); mpcat40 lumps many names together.
    pub name: String,
    /// The room it stands in.
    pub room: usize,
    /// Its oriented bounding box.
    pub obb: Obb,
}

/// The ground truth a scene graph is measured against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// [`GROUND_TRUTH_SCHEMA`].
    pub schema: String,
    /// The scene (scan) id.
    pub scene: String,
    /// The floors, lowest first.
    pub floors: Vec<Floor>,
    /// The rooms.
    pub rooms: Vec<Room>,
    /// The passages between rooms.
    pub doors: Vec<Door>,
    /// The objects.
    pub objects: Vec<SceneObject>,
}

impl GroundTruth {
    /// The floor whose height range holds `z`, if any.
    pub fn floor_at(&self, z: f64) -> Option<usize> {
        self.floors.iter().position(|f| f.contains_z(z))
    }

    /// The room that holds a point (floor chosen by its height), if any.
    pub fn room_at(&self, p: [f64; 3]) -> Option<usize> {
        let floor = self.floor_at(p[2])?;
        self.rooms
            .iter()
            .find(|r| r.floor == floor && r.contains_xy([p[0], p[1]]))
            .map(|r| r.id)
    }

    /// The object with an id.
    pub fn object(&self, id: u32) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// Writes the ground truth as JSON.
    pub fn write_json(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(|source| SceneError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        std::fs::write(path, text).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads ground truth written by [`GroundTruth::write_json`].
    pub fn read_json(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let gt: GroundTruth = serde_json::from_str(&text).map_err(|source| SceneError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        if gt.schema != GROUND_TRUTH_SCHEMA {
            return Err(SceneError::Format {
                path: path.to_path_buf(),
                record: "schema".into(),
                message: format!("expected {GROUND_TRUTH_SCHEMA:?}, found {:?}", gt.schema),
            });
        }
        Ok(gt)
    }
}

/// A complete scene: ground truth, mesh and navigation graph.
#[derive(Debug)]
pub struct Scene {
    /// The annotations.
    pub ground_truth: GroundTruth,
    /// The labelled mesh.
    pub mesh: TriMesh,
    /// The navigation graph (its scan id is the scene id).
    pub graph: NavGraph,
    /// For each viewpoint of the graph, the room it stands in.
    pub viewpoint_rooms: Vec<usize>,
}

impl Scene {
    /// The scene id.
    pub fn id(&self) -> &str {
        &self.ground_truth.scene
    }
}
