//! The spatial scene graph itself: floors → rooms → objects, with the passages between rooms,
//! its JSON form and the queries every observation uses.

use std::path::Path;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::category::{Category, RoomType};
use crate::error::{Result, SceneError};
use crate::geometry::{
    point_segment_distance, polygon_area, polygon_centroid, polygon_contains, Obb,
};
use crate::scene::{DoorKind, Floor, GroundTruth};

/// The schema tag of scene-graph JSON files.
pub const SSG_SCHEMA: &str = "spatialnav.ssg/1";

/// How far below a floor's walking surface a point still counts as on that floor: a camera
/// pose or a noisy point a little under the slab belongs to the storey above it.
const FLOOR_SLACK: f64 = 0.3;

/// One room (a region of the floor plan).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SsgRoom {
    /// The room's index in the graph.
    pub id: usize,
    /// The floor it is on (containment edge floor → room).
    pub floor: usize,
    /// Its type.
    #[serde(rename = "type")]
    pub room_type: RoomType,
    /// How sure the classifier is of the type, in `[0, 1]` (1 for ground truth).
    pub type_confidence: f64,
    /// Its outline on the floor plane, counter-clockwise, in metres.
    pub polygon: Vec<[f64; 2]>,
    /// Its floor area in m².
    pub area: f64,
    /// The centroid of its floor area.
    pub centroid: [f64; 2],
}

impl SsgRoom {
    /// A room from its outline; the area and centroid are computed, the outline made
    /// counter-clockwise.
    pub fn new(
        id: usize,
        floor: usize,
        room_type: RoomType,
        type_confidence: f64,
        mut polygon: Vec<[f64; 2]>,
    ) -> Self {
        if polygon_area(&polygon) < 0.0 {
            polygon.reverse();
        }
        Self {
            id,
            floor,
            room_type,
            type_confidence,
            area: polygon_area(&polygon),
            centroid: polygon_centroid(&polygon),
            polygon,
        }
    }

    /// Whether a point of the floor plane lies inside the room.
    pub fn contains_xy(&self, p: [f64; 2]) -> bool {
        polygon_contains(&self.polygon, p)
    }

    /// The distance from a point of the floor plane to the room: 0 inside, else to its outline.
    pub fn distance_xy(&self, p: [f64; 2]) -> f64 {
        if self.contains_xy(p) {
            return 0.0;
        }
        let n = self.polygon.len();
        (0..n)
            .map(|i| point_segment_distance(p, self.polygon[i], self.polygon[(i + 1) % n]))
            .fold(f64::INFINITY, f64::min)
    }
}

/// One object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SsgObject {
    /// The object's id (unique in the graph; for ground truth, its instance id).
    pub id: u32,
    /// Its mpcat40 category.
    pub category: Category,
    /// How sure the detector is, in `[0, 1]` (1 for ground truth).
    pub confidence: f64,
    /// The room that contains it (containment edge room → object), if any.
    pub room: Option<usize>,
    /// Its oriented bounding box.
    pub obb: Obb,
    /// Its own name, when the source has one finer than the category (a Matterport3D raw
    /// name such as `kitchen counter`); absent in graphs built from geometry.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The viewpoints it was seen from during pre-exploration, sorted, when the source
    /// records sightings (the real scans' object boxes); empty otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub seen_from: Vec<String>,
}

impl SsgObject {
    /// Its name: [`SsgObject::name`] when there is one, else the category's.
    pub fn display_name(&self) -> &str {
        self.name.as_deref().unwrap_or(self.category.name())
    }
}

/// What joins two rooms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConnectionKind {
    /// A doorway or an opening in a wall.
    Door,
    /// No wall at all: two functional areas of one open space.
    Open,
    /// A flight of stairs (between floors, or within a stairs room).
    Stairs,
}

/// A passage between two rooms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Connection {
    /// The two rooms, lower id first.
    pub rooms: [usize; 2],
    /// What joins them.
    pub kind: ConnectionKind,
    /// Where, on the floor plane (the middle of the passage).
    pub position: [f64; 2],
}

/// Where a point is: its floor and, when it stands inside one, its room.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Location {
    /// The floor.
    pub floor: usize,
    /// The room, if the point lies inside one.
    pub room: Option<usize>,
}

/// The spatial scene graph of one scene.
///
/// Containment is stored on the children (`SsgRoom::floor`, `SsgObject::room`); the reverse
/// lists are built on first query and cached.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Ssg {
    /// [`SSG_SCHEMA`].
    pub schema: String,
    /// The scene (scan) id.
    pub scene: String,
    /// The floors, lowest first; `z_min`/`z_max` bound each storey.
    pub floors: Vec<Floor>,
    /// The rooms.
    pub rooms: Vec<SsgRoom>,
    /// The objects.
    pub objects: Vec<SsgObject>,
    /// Doors, openings and stairs between rooms.
    pub connections: Vec<Connection>,
    #[serde(skip)]
    index: OnceLock<Index>,
}

/// The reverse containment lists.
#[derive(Debug, Clone, Default)]
struct Index {
    rooms_of_floor: Vec<Vec<usize>>,
    objects_of_room: Vec<Vec<usize>>,
    /// Axis-aligned bounds of each room's outline, to skip most polygon tests.
    room_bounds: Vec<[f64; 4]>,
}

impl PartialEq for Ssg {
    fn eq(&self, o: &Self) -> bool {
        self.schema == o.schema
            && self.scene == o.scene
            && self.floors == o.floors
            && self.rooms == o.rooms
            && self.objects == o.objects
            && self.connections == o.connections
    }
}

impl Ssg {
    /// A graph from its parts; room and object ids are their indices' business, not checked
    /// here (see [`Ssg::validate`]).
    pub fn new(
        scene: impl Into<String>,
        floors: Vec<Floor>,
        rooms: Vec<SsgRoom>,
        objects: Vec<SsgObject>,
        connections: Vec<Connection>,
    ) -> Self {
        Self {
            schema: SSG_SCHEMA.to_string(),
            scene: scene.into(),
            floors,
            rooms,
            objects,
            connections,
            index: OnceLock::new(),
        }
    }

    /// The graph of a scene's ground truth: every annotated floor, room, object and passage,
    /// all with confidence 1.
    pub fn from_ground_truth(gt: &GroundTruth) -> Self {
        let rooms = gt
            .rooms
            .iter()
            .enumerate()
            .map(|(i, r)| SsgRoom::new(i, r.floor, r.room_type, 1.0, r.polygon.clone()))
            .collect();
        let room_index = |id: usize| gt.rooms.iter().position(|r| r.id == id);
        let objects = gt
            .objects
            .iter()
            .map(|o| SsgObject {
                id: o.id,
                category: o.category,
                confidence: 1.0,
                room: room_index(o.room),
                obb: o.obb,
                name: (!o.name.trim().is_empty()).then(|| o.name.clone()),
                seen_from: Vec::new(),
            })
            .collect();
        let mut connections: Vec<Connection> = gt
            .doors
            .iter()
            .filter_map(|d| {
                let (a, b) = (room_index(d.rooms[0])?, room_index(d.rooms[1])?);
                Some(Connection {
                    rooms: [a.min(b), a.max(b)],
                    kind: match d.kind {
                        DoorKind::Door | DoorKind::Opening => ConnectionKind::Door,
                        DoorKind::Stairs => ConnectionKind::Stairs,
                    },
                    position: d.center(),
                })
            })
            .collect();
        for (i, r) in gt.rooms.iter().enumerate() {
            for &other in &r.open_to {
                let Some(j) = room_index(other) else { continue };
                if i < j {
                    let (ci, cj) = (r.centroid(), gt.rooms[j].centroid());
                    connections.push(Connection {
                        rooms: [i, j],
                        kind: ConnectionKind::Open,
                        position: [(ci[0] + cj[0]) / 2.0, (ci[1] + cj[1]) / 2.0],
                    });
                }
            }
        }
        Self::new(
            gt.scene.clone(),
            gt.floors.clone(),
            rooms,
            objects,
            connections,
        )
    }

    fn index(&self) -> &Index {
        self.index.get_or_init(|| {
            let mut ix = Index {
                rooms_of_floor: vec![Vec::new(); self.floors.len()],
                objects_of_room: vec![Vec::new(); self.rooms.len()],
                room_bounds: Vec::with_capacity(self.rooms.len()),
            };
            for (i, r) in self.rooms.iter().enumerate() {
                if let Some(list) = ix.rooms_of_floor.get_mut(r.floor) {
                    list.push(i);
                }
                let mut b = [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ];
                for p in &r.polygon {
                    b = [
                        b[0].min(p[0]),
                        b[1].min(p[1]),
                        b[2].max(p[0]),
                        b[3].max(p[1]),
                    ];
                }
                ix.room_bounds.push(b);
            }
            for (i, o) in self.objects.iter().enumerate() {
                if let Some(list) = o.room.and_then(|r| ix.objects_of_room.get_mut(r)) {
                    list.push(i);
                }
            }
            ix
        })
    }

    /// The floor of a height: the storey whose `[z_min − 0.3, z_max − 0.3)` holds it, the
    /// lowest floor below the building and the highest above it; `None` with no floor.
    pub fn floor_at(&self, z: f64) -> Option<usize> {
        let last = self.floors.len().checked_sub(1)?;
        Some(
            self.floors
                .iter()
                .position(|f| z < f.z_max - FLOOR_SLACK)
                .unwrap_or(last),
        )
    }

    /// Where a point is: its floor by height, then the room of that floor whose outline holds
    /// it in x-y. `None` when the graph has no floor.
    pub fn locate(&self, p: [f64; 3]) -> Option<Location> {
        let floor = self.floor_at(p[2])?;
        let ix = self.index();
        let q = [p[0], p[1]];
        let room = ix.rooms_of_floor[floor].iter().copied().find(|&r| {
            let b = ix.room_bounds[r];
            q[0] >= b[0]
                && q[0] <= b[2]
                && q[1] >= b[1]
                && q[1] <= b[3]
                && self.rooms[r].contains_xy(q)
        });
        Some(Location { floor, room })
    }

    /// The rooms of a floor.
    pub fn rooms_on(&self, floor: usize) -> &[usize] {
        self.index()
            .rooms_of_floor
            .get(floor)
            .map_or(&[], Vec::as_slice)
    }

    /// The objects a room contains (indices into [`Ssg::objects`]).
    pub fn objects_in(&self, room: usize) -> &[usize] {
        self.index()
            .objects_of_room
            .get(room)
            .map_or(&[], Vec::as_slice)
    }

    /// The rooms on the point's floor within `radius` metres of it in x-y (0 for the room it
    /// stands in), nearest first, with their distances.
    pub fn rooms_within(&self, p: [f64; 3], radius: f64) -> Vec<(usize, f64)> {
        let Some(floor) = self.floor_at(p[2]) else {
            return Vec::new();
        };
        let ix = self.index();
        let q = [p[0], p[1]];
        let mut out: Vec<(usize, f64)> = ix.rooms_of_floor[floor]
            .iter()
            .filter(|&&r| {
                let b = ix.room_bounds[r];
                q[0] >= b[0] - radius
                    && q[0] <= b[2] + radius
                    && q[1] >= b[1] - radius
                    && q[1] <= b[3] + radius
            })
            .map(|&r| (r, self.rooms[r].distance_xy(q)))
            .filter(|&(_, d)| d <= radius)
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        out
    }

    /// The objects whose centres lie within `radius` metres (3-D) of a point, nearest first,
    /// with their distances.
    pub fn objects_within(&self, p: [f64; 3], radius: f64) -> Vec<(usize, f64)> {
        let r2 = radius * radius;
        let mut out: Vec<(usize, f64)> = self
            .objects
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                let c = o.obb.center;
                let d2 = (c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2);
                (d2 <= r2).then(|| (i, d2.sqrt()))
            })
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        out
    }

    /// The passages that touch a room.
    pub fn connections_of(&self, room: usize) -> impl Iterator<Item = &Connection> {
        self.connections
            .iter()
            .filter(move |c| c.rooms.contains(&room))
    }

    /// Checks that every reference points at something that exists and every number is finite.
    pub fn validate(&self) -> std::result::Result<(), String> {
        for (i, f) in self.floors.iter().enumerate() {
            if f.index != i || !(f.z_min.is_finite() && f.z_max.is_finite() && f.z_min < f.z_max) {
                return Err(format!("floor {i}: index {} and z range [{}, {}) (expected index {i} and a finite, increasing range)", f.index, f.z_min, f.z_max));
            }
        }
        for (i, r) in self.rooms.iter().enumerate() {
            if r.id != i {
                return Err(format!("room {i}: id {} (expected its index)", r.id));
            }
            if r.floor >= self.floors.len() {
                return Err(format!(
                    "room {i}: floor {} of {}",
                    r.floor,
                    self.floors.len()
                ));
            }
            if r.polygon.len() < 3 || r.polygon.iter().flatten().any(|v| !v.is_finite()) {
                return Err(format!(
                    "room {i}: an outline needs at least 3 finite points"
                ));
            }
        }
        for o in &self.objects {
            if o.room.is_some_and(|r| r >= self.rooms.len()) {
                return Err(format!(
                    "object {}: room {:?} of {}",
                    o.id,
                    o.room,
                    self.rooms.len()
                ));
            }
            let finite = o
                .obb
                .center
                .iter()
                .chain(&o.obb.radii)
                .all(|v| v.is_finite());
            if !finite {
                return Err(format!("object {}: box is not finite", o.id));
            }
        }
        for c in &self.connections {
            if c.rooms.iter().any(|&r| r >= self.rooms.len()) {
                return Err(format!(
                    "connection {:?}: room of {}",
                    c.rooms,
                    self.rooms.len()
                ));
            }
        }
        Ok(())
    }

    /// The graph as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("an Ssg always serialises")
    }

    /// Writes the graph as JSON; refuses a graph that [`Ssg::validate`] rejects (JSON has no
    /// NaN: it would be written as `null`, a file [`Ssg::read_json`] cannot read).
    pub fn write_json(&self, path: &Path) -> Result<()> {
        self.validate().map_err(|message| SceneError::Format {
            path: path.to_path_buf(),
            record: "graph".into(),
            message,
        })?;
        std::fs::write(path, self.to_json()).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a graph written by [`Ssg::write_json`], checking its schema and references.
    pub fn read_json(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json_str(&text, path)
    }

    /// Parses a graph (`source` names the input in errors).
    pub fn from_json_str(text: &str, source: &Path) -> Result<Self> {
        let ssg: Ssg = serde_json::from_str(text).map_err(|e| SceneError::Json {
            path: source.to_path_buf(),
            source: e,
        })?;
        let format = |record: &str, message: String| SceneError::Format {
            path: source.to_path_buf(),
            record: record.into(),
            message,
        };
        if ssg.schema != SSG_SCHEMA {
            return Err(format(
                "schema",
                format!("expected {SSG_SCHEMA:?}, found {:?}", ssg.schema),
            ));
        }
        ssg.validate().map_err(|m| format("graph", m))?;
        Ok(ssg)
    }
}
