//! ProcTHOR houses (AI2-THOR's procedural house JSON) as complete [`Scene`]s.
//!
//! [`read_houses`] reads a house file (one house, or a JSON list of houses) with the asset
//! database ([`ProcthorAssets`]) that gives every object's size, and builds for each house the
//! ground truth, a labelled mesh and a Matterport3D-like navigation graph, so that the scene
//! graph pipeline runs on it exactly as on our procedural houses.
//!
//! # Frame and conventions (checked on the real files)
//!
//! - ProcTHOR is Unity's y-up frame. Every point converts once, `(x, y, z) → (x, −z, y)`; room
//!   polygons are then made counter-clockwise.
//! - An object's `position` is the centre of its box: every object standing on the floor has
//!   `position.y` equal to half its asset height, and floor objects against a wall sit exactly
//!   2.5 cm (paintings 5 mm) off the wall plane with their half-depth.
//! - `rotation` is Unity's Euler angles in degrees (z, then x, then y). Unity's yaw turns the
//!   asset's +z towards +x; after the axis flip that is a counter-clockwise turn seen from
//!   above, so the world yaw is **+`rotation.y`** with the box's first axis along the asset's
//!   x. (With this sign, all 159 axis-aligned floor objects that back onto a wall face away
//!   from it with their +z side; the opposite sign would flip every 90°/270° one.) The few
//!   tilted props (baseball bats lying down) become the nearest upright box: the asset axis
//!   closest to vertical is the box height.
//! - A door's `holePolygon` is in the frame of its `wall0`: x along the wall from the wall
//!   polygon's first corner, y up from the floor. (With this frame no object stands in any
//!   doorway; measured from the other end, 13 doorways would be blocked.)
//! - Walls are zero-thickness planes in ProcTHOR, listed once per side (the rooms' walls and
//!   the `exterior` ones). Each plane becomes one 5 mm box centred on it (thin enough that
//!   paintings 5 mm off the wall stay in front of it), with door holes cut out. Walls marked
//!   `empty` are open boundaries: no box, and the rooms on both sides are `open_to` each other.
//!   Windows are ignored (the wall stays solid).
//! - A door whose other side is not a room of the house (the front door: `room0 == room1`,
//!   `wall1` is an `exterior` wall) is not a [`Door`] of the ground truth; its hole holds a
//!   closed door leaf in the mesh instead, so rays and walks stay inside.
//! - Objects include nested `children`, depth first, ids 1, 2, … in that order; small
//!   hand-held props (apples, pens, …) are kept as mpcat40 `objects`. An assetId the database
//!   does not hold is an error (the real files have none), since a silently missing object
//!   would skew every scene-graph measurement.

use std::collections::{BTreeSet, HashMap};
use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::Value;

use crate::category::{Category, RoomType};
use crate::error::{Result, SceneError};
use crate::free_grid::{components, FreeGrid, CELL};
use crate::geometry::{point_segment_distance, polygon_area, polygon_contains, Obb};
use crate::house::building::vary;
use crate::mesh::{Surface, TriMesh};
use crate::navgraph::{NavGraph, Viewpoint};
use crate::scene::{
    Door, DoorKind, Floor, GroundTruth, Room, Scene, SceneObject, GROUND_TRUTH_SCHEMA,
};

/// The camera height of viewpoints above the floor (m), as in Matterport3D.
pub const CAMERA_HEIGHT: f64 = 1.5;
/// The target distance between neighbouring viewpoints of a room's grid (m).
pub const VIEWPOINT_SPACING: f64 = 1.25;
/// The longest edge of the navigation graph (m).
pub const MAX_EDGE: f64 = 2.0;
/// How far a viewpoint keeps from walls, furniture and its room's outline (m).
pub const VIEWPOINT_CLEARANCE: f64 = 0.3;
/// How far an edge's straight line keeps from walls and furniture (m).
pub const EDGE_CLEARANCE: f64 = 0.1;
/// Half the thickness of a wall box (m).
pub const WALL_HALF_THICKNESS: f64 = 0.0025;
/// How much higher than the ceiling the storey reaches (a roof slab), so that points on the
/// ceiling still belong to the floor.
const SLAB: f64 = 0.3;
/// The largest coordinate accepted (m): far larger numbers are typos, and would overflow the
/// mesh's `f32` vertices.
const MAX_COORDINATE: f64 = 1000.0;
/// The widest house accepted (m); ProcTHOR's span tens of metres, and the viewpoint layout
/// grows with the area.
const MAX_EXTENT: f64 = 100.0;
/// Objects whose bottom is above this height (m) do not block a walking agent.
const HEAD_HEIGHT: f64 = 1.6;

/// The mpcat40 category of every ProcTHOR objectType (all 109 types of the asset database and
/// a few of AI2-THOR's hand-built scenes). Types not listed are `misc`.
pub const OBJECT_CATEGORIES: &[(&str, &str)] = &[
    ("AlarmClock", "objects"),
    ("AluminumFoil", "objects"),
    ("Apple", "objects"),
    ("ArmChair", "chair"),
    ("BaseballBat", "objects"),
    ("BasketBall", "objects"),
    ("Bathtub", "bathtub"),
    ("BathtubBasin", "bathtub"),
    ("Bed", "bed"),
    ("Blinds", "blinds"),
    ("Book", "objects"),
    ("Boots", "clothes"),
    ("Bottle", "objects"),
    ("Bowl", "objects"),
    ("Box", "objects"),
    ("Bread", "objects"),
    ("ButterKnife", "objects"),
    ("CD", "objects"),
    ("Cabinet", "cabinet"),
    ("Candle", "objects"),
    ("Cart", "furniture"),
    ("CellPhone", "objects"),
    ("Chair", "chair"),
    ("Cloth", "objects"),
    ("ClothesDryer", "appliances"),
    ("CoffeeMachine", "appliances"),
    ("CoffeeTable", "table"),
    ("CounterTop", "counter"),
    ("CreditCard", "objects"),
    ("Cup", "objects"),
    ("Curtains", "curtain"),
    ("Desk", "table"),
    ("DeskLamp", "lighting"),
    ("Desktop", "tv_monitor"),
    ("DiningTable", "table"),
    ("DishSponge", "objects"),
    ("DogBed", "furniture"),
    ("Doorframe", "door"),
    ("Doorway", "door"),
    ("Drawer", "chest_of_drawers"),
    ("Dresser", "chest_of_drawers"),
    ("Dumbbell", "gym_equipment"),
    ("Egg", "objects"),
    ("Faucet", "objects"),
    ("FloorLamp", "lighting"),
    ("Footstool", "stool"),
    ("Fork", "objects"),
    ("Fridge", "appliances"),
    ("GarbageBag", "objects"),
    ("GarbageCan", "objects"),
    ("HandTowel", "towel"),
    ("HandTowelHolder", "objects"),
    ("HousePlant", "plant"),
    ("Kettle", "objects"),
    ("KeyChain", "objects"),
    ("Knife", "objects"),
    ("Ladle", "objects"),
    ("Laptop", "objects"),
    ("LaundryHamper", "objects"),
    ("Lettuce", "objects"),
    ("LightSwitch", "objects"),
    ("Microwave", "appliances"),
    ("Mirror", "mirror"),
    ("Mug", "objects"),
    ("Newspaper", "objects"),
    ("Ottoman", "seating"),
    ("Painting", "picture"),
    ("Pan", "objects"),
    ("PaperTowelRoll", "objects"),
    ("Pen", "objects"),
    ("Pencil", "objects"),
    ("PepperShaker", "objects"),
    ("Pillow", "cushion"),
    ("Plate", "objects"),
    ("Plunger", "objects"),
    ("Pot", "objects"),
    ("Potato", "objects"),
    ("RemoteControl", "objects"),
    ("RoomDecor", "objects"),
    ("Safe", "furniture"),
    ("SaltShaker", "objects"),
    ("ScrubBrush", "objects"),
    ("Shelf", "shelving"),
    ("ShelvingUnit", "shelving"),
    ("ShowerCurtain", "curtain"),
    ("ShowerDoor", "shower"),
    ("ShowerGlass", "shower"),
    ("ShowerHead", "shower"),
    ("SideTable", "table"),
    ("Sink", "sink"),
    ("SinkBasin", "sink"),
    ("SoapBar", "objects"),
    ("SoapBottle", "objects"),
    ("Sofa", "sofa"),
    ("Spatula", "objects"),
    ("Spoon", "objects"),
    ("SprayBottle", "objects"),
    ("Statue", "objects"),
    ("Stool", "stool"),
    ("StoveBurner", "appliances"),
    ("TVStand", "furniture"),
    ("TableTopDecor", "objects"),
    ("TeddyBear", "objects"),
    ("Television", "tv_monitor"),
    ("TennisRacket", "objects"),
    ("TissueBox", "objects"),
    ("Toaster", "appliances"),
    ("Toilet", "toilet"),
    ("ToiletPaper", "objects"),
    ("ToiletPaperHanger", "objects"),
    ("Tomato", "objects"),
    ("Towel", "towel"),
    ("TowelHolder", "objects"),
    ("VacuumCleaner", "appliances"),
    ("Vase", "objects"),
    ("WashingMachine", "appliances"),
    ("Watch", "objects"),
    ("WateringCan", "objects"),
    ("Window", "window"),
    ("WineBottle", "objects"),
];

/// The mpcat40 category of a ProcTHOR objectType ([`OBJECT_CATEGORIES`]; `misc` when the type
/// is not listed).
pub fn object_category(object_type: &str) -> Category {
    OBJECT_CATEGORIES
        .iter()
        .find(|(t, _)| *t == object_type)
        .and_then(|(_, c)| Category::from_name(c))
        .or_else(|| Category::from_name("misc"))
        .unwrap_or(Category::UNLABELED)
}

/// The room type of a ProcTHOR `roomType`: its CamelCase words as a Matterport3D region name
/// (`LivingRoom` → living room; ProcTHOR itself uses Kitchen, LivingRoom, Bedroom, Bathroom).
pub fn room_type(procthor: &str) -> Option<RoomType> {
    RoomType::from_name(&words(procthor, " "))
}

/// CamelCase as lower-case words joined by `sep` (`TVStand` → `tv<sep>stand`).
fn words(camel: &str, sep: &str) -> String {
    let c: Vec<char> = camel.chars().collect();
    let mut out = String::new();
    for (i, &ch) in c.iter().enumerate() {
        let next_lower = c.get(i + 1).is_some_and(|n| n.is_lowercase());
        if i > 0 && ch.is_uppercase() && (!c[i - 1].is_uppercase() || next_lower) {
            out.push_str(sep);
        }
        out.extend(ch.to_lowercase());
    }
    out
}

/// One asset of the database: its objectType and the size of its box in its own (ProcTHOR,
/// y-up) frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcthorAsset {
    /// The objectType it is listed under (`Sofa`, `CounterTop`, …).
    pub object_type: String,
    /// The box size along the asset's x, y (up) and z, in metres.
    pub size: [f64; 3],
}

/// ProcTHOR's asset database: every assetId with its objectType and box size.
#[derive(Debug, Clone, Default)]
pub struct ProcthorAssets {
    assets: HashMap<String, ProcthorAsset>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct AssetJson {
    asset_id: String,
    bounding_box: P3,
}

impl ProcthorAssets {
    /// Reads `asset-database.json` (objectType → list of assets with `assetId` and
    /// `boundingBox {x, y, z}`).
    pub fn read(path: &Path) -> Result<Self> {
        Self::from_json(&read_text(path)?, path)
    }

    /// Parses the database from its text (`path` names it in errors).
    pub fn from_json(text: &str, path: &Path) -> Result<Self> {
        let json = parse(text, path)?;
        let format = |record: String, message: String| SceneError::Format {
            path: path.to_path_buf(),
            record,
            message,
        };
        let types = json.as_object().ok_or_else(|| {
            format(
                "top level".into(),
                "expected an object of objectType → list of assets".into(),
            )
        })?;
        let mut assets = HashMap::new();
        for (object_type, list) in types {
            let list: Vec<AssetJson> = Deserialize::deserialize(list)
                .map_err(|e| format(object_type.clone(), e.to_string()))?;
            for a in list {
                let b = a.bounding_box;
                let size = [b.x, b.y, b.z];
                if !size.iter().all(|v| *v > 0.0 && *v <= MAX_EXTENT) {
                    return Err(format(
                        format!("{object_type}: {}", a.asset_id),
                        format!(
                            "boundingBox {size:?} must be three positive sizes in metres \
                             (at most {MAX_EXTENT})"
                        ),
                    ));
                }
                let asset = ProcthorAsset {
                    object_type: object_type.clone(),
                    size,
                };
                if let Some(old) = assets.insert(a.asset_id.clone(), asset) {
                    return Err(format(
                        format!("{object_type}: {}", a.asset_id),
                        format!("assetId listed twice (also under {})", old.object_type),
                    ));
                }
            }
        }
        Ok(Self { assets })
    }

    /// The asset with an id.
    pub fn get(&self, asset_id: &str) -> Option<&ProcthorAsset> {
        self.assets.get(asset_id)
    }

    /// The number of assets.
    pub fn len(&self) -> usize {
        self.assets.len()
    }

    /// Whether the database holds no asset.
    pub fn is_empty(&self) -> bool {
        self.assets.is_empty()
    }

    /// Every objectType of the database, sorted.
    pub fn object_types(&self) -> BTreeSet<&str> {
        self.assets
            .values()
            .map(|a| a.object_type.as_str())
            .collect()
    }
}

/// The ProcTHOR houses of a data directory (every `procthor/*.json` but the asset database,
/// in name order), read with its asset database `procthor/asset-database.json`.
pub fn read_data_dir(data_dir: &Path) -> Result<Vec<Scene>> {
    let folder = data_dir.join("procthor");
    let assets = ProcthorAssets::read(&folder.join("asset-database.json"))?;
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(&folder)
        .map_err(|source| SceneError::Io {
            path: folder.clone(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "json")
                && p.file_name().is_some_and(|n| n != "asset-database.json")
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(SceneError::Invalid(format!(
            "{}: no ProcTHOR house file (*.json)",
            folder.display()
        )));
    }
    let mut scenes = Vec::new();
    for f in files {
        scenes.extend(read_houses(&f, &assets)?);
    }
    Ok(scenes)
}

/// Reads a ProcTHOR house file: one house (scene id = the file stem) or a JSON list of houses
/// (scene ids `<stem>_<i>`, from 0).
pub fn read_houses(path: &Path, assets: &ProcthorAssets) -> Result<Vec<Scene>> {
    let json = parse(&read_text(path)?, path)?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    match &json {
        Value::Array(houses) => houses
            .iter()
            .enumerate()
            .map(|(i, h)| house_to_scene(h, &format!("{stem}_{i}"), assets, path))
            .collect(),
        house => Ok(vec![house_to_scene(house, &stem, assets, path)?]),
    }
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn parse(text: &str, path: &Path) -> Result<Value> {
    serde_json::from_str(text).map_err(|source| SceneError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// A ProcTHOR point (y up).
#[derive(Debug, Clone, Copy, Deserialize)]
struct P3 {
    x: f64,
    y: f64,
    z: f64,
}

impl P3 {
    /// The point on the world floor plane.
    fn plan(self) -> [f64; 2] {
        [self.x, -self.z]
    }

    fn world(self) -> [f64; 3] {
        [self.x, -self.z, self.y]
    }
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct RoomJson {
    id: String,
    room_type: String,
    floor_polygon: Vec<P3>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct WallJson {
    id: String,
    room_id: String,
    polygon: Vec<P3>,
    #[serde(default)]
    empty: bool,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct DoorJson {
    id: String,
    room0: String,
    room1: String,
    wall0: String,
    #[serde(default)]
    wall1: String,
    hole_polygon: Vec<P3>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct ObjectJson {
    id: String,
    asset_id: String,
    position: P3,
    rotation: P3,
    #[serde(default)]
    children: Option<Vec<ObjectJson>>,
}

/// Names the file and house in errors.
struct Context<'a> {
    path: &'a Path,
    house: &'a str,
}

impl Context<'_> {
    fn err(&self, record: impl std::fmt::Display, message: impl Into<String>) -> SceneError {
        SceneError::Format {
            path: self.path.to_path_buf(),
            record: format!("house {}: {record}", self.house),
            message: message.into(),
        }
    }

    /// Fails unless every coordinate of `points` is within [`MAX_COORDINATE`].
    fn check(&self, record: impl std::fmt::Display, points: &[P3]) -> Result<()> {
        let ok = points
            .iter()
            .all(|p| [p.x, p.y, p.z].iter().all(|v| v.abs() <= MAX_COORDINATE));
        if ok {
            Ok(())
        } else {
            Err(self.err(
                record,
                format!("coordinates beyond ±{MAX_COORDINATE} m (expected metres)"),
            ))
        }
    }

    fn list<T: DeserializeOwned>(&self, house: &Value, key: &str) -> Result<Vec<T>> {
        let items = house
            .get(key)
            .ok_or_else(|| self.err(key, format!("missing field `{key}` (expected a list)")))?
            .as_array()
            .ok_or_else(|| self.err(key, "expected a list"))?;
        items
            .iter()
            .enumerate()
            .map(|(i, v)| {
                T::deserialize(v).map_err(|e| self.err(format!("{key}[{i}]"), e.to_string()))
            })
            .collect()
    }
}

/// Builds the scene of one ProcTHOR house (a JSON object with `rooms`, `walls`, `doors` and
/// `objects`); `id` becomes the scene id and `source` names the file in errors.
pub fn house_to_scene(
    house: &Value,
    id: &str,
    assets: &ProcthorAssets,
    source: &Path,
) -> Result<Scene> {
    let cx = Context {
        path: source,
        house: id,
    };
    if !house.is_object() {
        return Err(cx.err("top level", "expected a house object"));
    }
    let rooms_json: Vec<RoomJson> = cx.list(house, "rooms")?;
    let walls_json: Vec<WallJson> = cx.list(house, "walls")?;
    let doors_json: Vec<DoorJson> = cx.list(house, "doors")?;
    let objects_json: Vec<ObjectJson> = cx.list(house, "objects")?;

    let (mut rooms, floor_triangles) = read_rooms(&cx, &rooms_json)?;
    let room_index: HashMap<&str, usize> = rooms_json
        .iter()
        .enumerate()
        .map(|(i, r)| (r.id.as_str(), i))
        .collect();
    let sides: Vec<[[f64; 2]; 2]> = walls_json
        .iter()
        .enumerate()
        .map(|(i, w)| wall_side(&cx, i, w))
        .collect::<Result<_>>()?;
    let ceiling = walls_json
        .iter()
        .flat_map(|w| &w.polygon)
        .map(|p| p.y)
        .fold(f64::NAN, f64::max);
    if !(ceiling.is_finite() && ceiling > 0.0) {
        return Err(cx.err(
            "walls",
            "no wall with a height (expected the walls that give the ceiling height)",
        ));
    }
    let walls = merge_walls(&walls_json, &sides, &room_index);
    for w in walls.iter().filter(|w| w.empty) {
        for &a in &w.rooms {
            let others = w.rooms.iter().filter(|&&b| b != a);
            rooms[a].open_to.extend(others);
        }
    }
    for r in &mut rooms {
        r.open_to.sort_unstable();
        r.open_to.dedup();
    }
    let (doors, holes) = read_doors(&cx, &doors_json, &walls_json, &sides, &room_index)?;
    let objects = read_objects(&cx, &objects_json, assets, &rooms)?;
    let (mesh, blockers) = build_mesh(&rooms, &floor_triangles, &walls, &holes, &objects, ceiling);
    let (graph, viewpoint_rooms) =
        lay_out_viewpoints(id, &rooms, &doors, &blockers).map_err(|m| cx.err("viewpoints", m))?;
    Ok(Scene {
        ground_truth: GroundTruth {
            schema: GROUND_TRUTH_SCHEMA.to_string(),
            scene: id.to_string(),
            floors: vec![Floor {
                index: 0,
                z_min: 0.0,
                z_max: ceiling + SLAB,
                ceiling,
            }],
            rooms,
            doors,
            objects,
        },
        mesh,
        graph,
        viewpoint_rooms,
    })
}

/// A triangulation: triangles as indices of a polygon's corners.
type Triangles = Vec<[usize; 3]>;

/// The rooms, counter-clockwise, with the triangles of each floor polygon.
fn read_rooms(cx: &Context, json: &[RoomJson]) -> Result<(Vec<Room>, Vec<Triangles>)> {
    if json.is_empty() {
        return Err(cx.err("rooms", "no room (expected at least one)"));
    }
    let mut rooms = Vec::new();
    let mut triangles = Vec::new();
    for (i, r) in json.iter().enumerate() {
        let record = || format!("rooms[{i}] ({})", r.id);
        cx.check(record(), &r.floor_polygon)?;
        let room_type = room_type(&r.room_type).ok_or_else(|| {
            cx.err(
                record(),
                format!(
                    "roomType {:?} is not a known room type (expected Kitchen, LivingRoom, \
                     Bedroom, Bathroom or another Matterport3D region in CamelCase)",
                    r.room_type
                ),
            )
        })?;
        let mut polygon: Vec<[f64; 2]> = r.floor_polygon.iter().map(|p| p.plan()).collect();
        polygon.dedup_by(|a, b| dist(*a, *b) < 1e-9);
        if polygon.len() > 1 && dist(polygon[0], polygon[polygon.len() - 1]) < 1e-9 {
            polygon.pop();
        }
        if polygon.len() < 3 {
            return Err(cx.err(
                record(),
                format!(
                    "floorPolygon has {} distinct points (expected at least 3)",
                    polygon.len()
                ),
            ));
        }
        if polygon_area(&polygon) < 0.0 {
            polygon.reverse();
        }
        let t = triangulate(&polygon)
            .filter(|_| polygon_area(&polygon) > 1e-6)
            .ok_or_else(|| {
                cx.err(
                    record(),
                    "floorPolygon is not a simple polygon with an area",
                )
            })?;
        triangles.push(t);
        rooms.push(Room {
            id: i,
            floor: 0,
            room_type,
            polygon,
            open_to: Vec::new(),
        });
    }
    let (lo, hi) = bounds(rooms.iter().flat_map(|r| r.polygon.iter().copied()));
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    if extent > MAX_EXTENT {
        return Err(cx.err(
            "rooms",
            format!(
                "the rooms span {extent:.0} m (expected a house at most {MAX_EXTENT} m across)"
            ),
        ));
    }
    Ok((rooms, triangles))
}

/// A wall's line on the floor plane, from its polygon's first corner (the frame of door holes)
/// to the other end.
fn wall_side(cx: &Context, i: usize, w: &WallJson) -> Result<[[f64; 2]; 2]> {
    cx.check(format!("walls[{i}] ({})", w.id), &w.polygon)?;
    let a = w.polygon.first().map(|p| p.plan());
    let b = w
        .polygon
        .iter()
        .map(|p| p.plan())
        .find(|&p| a.is_some_and(|a| dist(a, p) > 1e-6));
    match (a, b) {
        (Some(a), Some(b)) => Ok([a, b]),
        _ => Err(cx.err(
            format!("walls[{i}] ({})", w.id),
            "polygon has no two distinct corners on the floor",
        )),
    }
}

/// One wall of the house: the sides of rooms (and the `exterior`) that coincide on one line.
struct Wall {
    ends: [[f64; 2]; 2],
    rooms: BTreeSet<usize>,
    /// Every side is `empty`: an open boundary, no wall.
    empty: bool,
}

/// The walls of the house: the sides in `json` (with their lines `sides`) merged where they
/// coincide.
fn merge_walls(
    json: &[WallJson],
    sides: &[[[f64; 2]; 2]],
    rooms: &HashMap<&str, usize>,
) -> Vec<Wall> {
    // Ends in whole millimetres, in order, so both sides of a wall get one key.
    let key = |e: [[f64; 2]; 2]| {
        let mm = |p: [f64; 2]| p.map(|v| (v * 1000.0).round() as i64);
        let (a, b) = (mm(e[0]), mm(e[1]));
        if a <= b {
            [a, b]
        } else {
            [b, a]
        }
    };
    let mut index: HashMap<[[i64; 2]; 2], usize> = HashMap::new();
    let mut walls: Vec<Wall> = Vec::new();
    for (w, &ends) in json.iter().zip(sides) {
        let room = rooms.get(w.room_id.as_str()).copied();
        match index.get(&key(ends)) {
            Some(&i) => {
                walls[i].rooms.extend(room);
                walls[i].empty &= w.empty;
            }
            None => {
                index.insert(key(ends), walls.len());
                walls.push(Wall {
                    ends,
                    rooms: room.into_iter().collect(),
                    empty: w.empty,
                });
            }
        }
    }
    walls
}

/// A door hole: its ends on the floor plane and its vertical range.
struct Hole {
    ends: [[f64; 2]; 2],
    y: [f64; 2],
    /// A front door: it holds a closed leaf in the mesh.
    exterior: bool,
}

/// The doors between two rooms of the house, and the holes of every door.
fn read_doors(
    cx: &Context,
    json: &[DoorJson],
    walls: &[WallJson],
    sides: &[[[f64; 2]; 2]],
    rooms: &HashMap<&str, usize>,
) -> Result<(Vec<Door>, Vec<Hole>)> {
    let mut doors = Vec::new();
    let mut holes = Vec::new();
    for (i, d) in json.iter().enumerate() {
        let record = || format!("doors[{i}] ({})", d.id);
        cx.check(record(), &d.hole_polygon)?;
        let w = walls.iter().position(|w| w.id == d.wall0).ok_or_else(|| {
            cx.err(
                record(),
                format!("wall0 {:?} is not a wall of the house", d.wall0),
            )
        })?;
        let [a, b] = sides[w];
        let length = dist(a, b);
        let range = |v: &mut dyn Iterator<Item = f64>| {
            v.fold([f64::INFINITY, f64::NEG_INFINITY], |r, v| {
                [r[0].min(v), r[1].max(v)]
            })
        };
        let x = range(&mut d.hole_polygon.iter().map(|p| p.x.clamp(0.0, length)));
        let y = range(&mut d.hole_polygon.iter().map(|p| p.y));
        if !(x[1] - x[0] > 0.0 && y[1] - y[0] > 0.0) {
            return Err(cx.err(
                record(),
                "holePolygon must give two corners of a hole with a width and a height on wall0",
            ));
        }
        let at = |t: f64| {
            [
                a[0] + (b[0] - a[0]) * t / length,
                a[1] + (b[1] - a[1]) * t / length,
            ]
        };
        let ends = [at(x[0]), at(x[1])];
        let pair = (rooms.get(d.room0.as_str()), rooms.get(d.room1.as_str()));
        let exterior = match pair {
            (Some(&r0), Some(&r1)) if r0 != r1 && !d.wall1.contains("exterior") => {
                doors.push(Door {
                    kind: DoorKind::Door,
                    rooms: [r0, r1],
                    segment: ends,
                    z: 0.0,
                    height: y[1],
                });
                false
            }
            _ => true,
        };
        holes.push(Hole { ends, y, exterior });
    }
    Ok((doors, holes))
}

/// The objects, children after their parent (depth first), ids from 1.
fn read_objects(
    cx: &Context,
    json: &[ObjectJson],
    assets: &ProcthorAssets,
    rooms: &[Room],
) -> Result<Vec<SceneObject>> {
    let mut objects = Vec::new();
    let mut stack: Vec<(String, &ObjectJson)> = json
        .iter()
        .enumerate()
        .rev()
        .map(|(i, o)| (format!("objects[{i}]"), o))
        .collect();
    while let Some((record, o)) = stack.pop() {
        let record = format!("{record} ({})", o.id);
        cx.check(&record, &[o.position])?;
        let asset = assets.get(&o.asset_id).ok_or_else(|| {
            cx.err(
                &record,
                format!("assetId {:?} is not in the asset database", o.asset_id),
            )
        })?;
        let obb = upright_box(o.position.world(), o.rotation, asset.size);
        let c = [obb.center[0], obb.center[1]];
        // Outside every outline (no object of the real files is): the nearest room.
        let room = (0..rooms.len())
            .find(|&k| rooms[k].contains_xy(c))
            .or_else(|| {
                (0..rooms.len()).min_by(|&a, &b| {
                    outline_distance(&rooms[a].polygon, c)
                        .total_cmp(&outline_distance(&rooms[b].polygon, c))
                })
            })
            .unwrap_or(0);
        objects.push(SceneObject {
            id: objects.len() as u32 + 1,
            category: object_category(&asset.object_type),
            name: words(&asset.object_type, "_"),
            room,
            obb,
        });
        let children = o.children.as_deref().unwrap_or_default();
        for (k, child) in children.iter().enumerate().rev() {
            stack.push((format!("{record}.children[{k}]"), child));
        }
    }
    Ok(objects)
}

/// The upright box of an asset of `size` (its own x, y-up, z) placed at `center` with Unity
/// Euler angles `rotation` (degrees): the asset axis nearest to vertical gives the height, the
/// first of the other two the yaw.
fn upright_box(center: [f64; 3], rotation: P3, size: [f64; 3]) -> Obb {
    let rot = |axis: usize, deg: f64| {
        let (s, c) = deg.to_radians().sin_cos();
        let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
        let mut m = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        (m[i][i], m[j][j], m[i][j], m[j][i]) = (c, c, -s, s);
        m
    };
    let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| -> [[f64; 3]; 3] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
    };
    // Unity applies z, then x, then y.
    let m = mul(
        rot(1, rotation.y),
        mul(rot(0, rotation.x), rot(2, rotation.z)),
    );
    // Column i of m is asset axis i in ProcTHOR's frame; in the world (x, −z, y).
    let world = |i: usize| [m[0][i], -m[2][i], m[1][i]];
    let up = (0..3)
        .max_by(|&a, &b| world(a)[2].abs().total_cmp(&world(b)[2].abs()))
        .unwrap_or(1);
    let (first, second) = match up {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let w = world(first);
    Obb::upright(
        center,
        w[1].atan2(w[0]),
        [size[first] / 2.0, size[second] / 2.0, size[up] / 2.0],
    )
}

/// The labelled mesh, and the footprints of everything that blocks a walking agent.
fn build_mesh(
    rooms: &[Room],
    floor_triangles: &[Triangles],
    walls: &[Wall],
    holes: &[Hole],
    objects: &[SceneObject],
    ceiling: f64,
) -> (TriMesh, Vec<[[f64; 2]; 4]>) {
    let surface = |category: Category, instance: u32, key: u64| Surface {
        category,
        instance,
        colour: vary(category.colour(), key),
    };
    let mut mesh = TriMesh::new();
    for (i, (room, triangles)) in rooms.iter().zip(floor_triangles).enumerate() {
        let floor = surface(Category::FLOOR, 0, i as u64);
        let top = surface(Category::CEILING, 0, 1000 + i as u64);
        for t in triangles {
            let at = |k: usize, z: f64| {
                let p = room.polygon[t[k]];
                [p[0] as f32, p[1] as f32, z as f32]
            };
            mesh.push_triangle([at(0, 0.0), at(1, 0.0), at(2, 0.0)], floor);
            // Seen from below.
            mesh.push_triangle([at(0, ceiling), at(2, ceiling), at(1, ceiling)], top);
        }
    }
    let mut blockers = Vec::new();
    for (k, w) in walls.iter().enumerate().filter(|(_, w)| !w.empty) {
        for (lo, hi, z0, z1, category) in wall_pieces(w.ends, holes, ceiling) {
            let (half, key) = if category == Category::DOOR {
                (0.02, 6000)
            } else {
                (WALL_HALF_THICKNESS, 5000)
            };
            let obb = along(w.ends, lo, hi, z0, z1, half);
            mesh.push_box(&obb, surface(category, 0, key + k as u64));
            if z0 < HEAD_HEIGHT {
                blockers.push(obb.footprint());
            }
        }
    }
    for o in objects {
        mesh.push_box(&o.obb, surface(o.category, o.id, o.id as u64));
        if o.obb.aabb().0[2] < HEAD_HEIGHT {
            blockers.push(o.obb.footprint());
        }
    }
    (mesh, blockers)
}

/// The pieces of a wall around the door holes on its line, as `(from, to)` along it (m from
/// its first end), bottom, top and category: solid wall beside the holes, wall above (and
/// below) each hole, and a closed leaf in a front door's hole.
fn wall_pieces(
    ends: [[f64; 2]; 2],
    holes: &[Hole],
    ceiling: f64,
) -> Vec<(f64, f64, f64, f64, Category)> {
    let [a, b] = ends;
    let length = dist(a, b);
    let u = [(b[0] - a[0]) / length, (b[1] - a[1]) / length];
    let along = |p: [f64; 2]| (p[0] - a[0]) * u[0] + (p[1] - a[1]) * u[1];
    let off = |p: [f64; 2]| ((p[0] - a[0]) * u[1] - (p[1] - a[1]) * u[0]).abs();
    let mut cuts: Vec<(f64, f64, &Hole)> = holes
        .iter()
        .filter(|h| h.ends.iter().all(|&p| off(p) < 0.01))
        .map(|h| {
            let (s, t) = (along(h.ends[0]), along(h.ends[1]));
            (s.min(t).max(0.0), s.max(t).min(length), h)
        })
        .filter(|(s, t, _)| t - s > 1e-6)
        .collect();
    cuts.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut pieces = Vec::new();
    let mut at = 0.0;
    for (s, t, h) in cuts {
        if s > at {
            pieces.push((at, s, 0.0, ceiling, Category::WALL));
        }
        let s = s.max(at);
        if t > s {
            if h.y[0] > 0.0 {
                pieces.push((s, t, 0.0, h.y[0], Category::WALL));
            }
            if h.y[1] < ceiling {
                pieces.push((s, t, h.y[1], ceiling, Category::WALL));
            }
            if h.exterior {
                pieces.push((s, t, h.y[0], h.y[1].min(ceiling), Category::DOOR));
            }
            at = t;
        }
    }
    if length > at {
        pieces.push((at, length, 0.0, ceiling, Category::WALL));
    }
    pieces
}

/// The box of the stretch `lo..hi` of a wall line, from height `z0` to `z1`, `half` thick on
/// either side.
fn along(ends: [[f64; 2]; 2], lo: f64, hi: f64, z0: f64, z1: f64, half: f64) -> Obb {
    let [a, b] = ends;
    let length = dist(a, b);
    let u = [(b[0] - a[0]) / length, (b[1] - a[1]) / length];
    let mid = (lo + hi) / 2.0;
    Obb::upright(
        [a[0] + u[0] * mid, a[1] + u[1] * mid, (z0 + z1) / 2.0],
        u[1].atan2(u[0]),
        [(hi - lo) / 2.0, half, (z1 - z0) / 2.0],
    )
}

fn cross(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Ear clipping of a counter-clockwise simple polygon (`None` when it is not simple).
fn triangulate(polygon: &[[f64; 2]]) -> Option<Vec<[usize; 3]>> {
    let mut left: Vec<usize> = (0..polygon.len()).collect();
    let mut out = Vec::new();
    while left.len() >= 3 {
        let n = left.len();
        let corner = |i: usize| [left[(i + n - 1) % n], left[i], left[(i + 1) % n]];
        let points = |i: usize| corner(i).map(|k| polygon[k]);
        // A straight corner adds no area: drop it.
        if let Some(i) = (0..n).find(|&i| {
            let [a, b, c] = points(i);
            cross(a, b, c).abs() < 1e-12
        }) {
            left.remove(i);
            continue;
        }
        let ear = (0..n).find(|&i| {
            let [a, b, c] = points(i);
            cross(a, b, c) > 0.0
                && left.iter().map(|&k| polygon[k]).all(|p| {
                    [a, b, c].contains(&p)
                        || cross(a, b, p) < 0.0
                        || cross(b, c, p) < 0.0
                        || cross(c, a, p) < 0.0
                })
        })?;
        out.push(corner(ear));
        left.remove(ear);
    }
    Some(out)
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The distance from a point to a polygon's outline.
fn outline_distance(polygon: &[[f64; 2]], p: [f64; 2]) -> f64 {
    (0..polygon.len())
        .map(|i| point_segment_distance(p, polygon[i], polygon[(i + 1) % polygon.len()]))
        .fold(f64::INFINITY, f64::min)
}

/// The footprints (convex quads) of everything a walking agent cannot pass.
struct Blockers(Vec<[[f64; 2]; 4]>);

impl Blockers {
    /// The distance from a point to the nearest blocker (0 inside one).
    fn clearance(&self, p: [f64; 2]) -> f64 {
        self.0
            .iter()
            .map(|q| {
                if polygon_contains(q, p) {
                    0.0
                } else {
                    outline_distance(q, p)
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether the segment `a b` keeps `margin` from every blocker.
    fn clear_line(&self, a: [f64; 2], b: [f64; 2], margin: f64) -> bool {
        let meets = |p: [f64; 2], r: [f64; 2]| {
            cross(a, b, p) * cross(a, b, r) <= 0.0 && cross(p, r, a) * cross(p, r, b) <= 0.0
        };
        self.0.iter().all(|q| {
            !polygon_contains(q, a)
                && !(0..4).any(|i| meets(q[i], q[(i + 1) % 4]))
                && outline_distance(q, a).min(outline_distance(q, b)) >= margin
                && q.iter().all(|&c| point_segment_distance(c, a, b) >= margin)
        })
    }
}

/// A viewpoint being laid out: its position on the floor plane and its room.
type Spot = ([f64; 2], usize);

/// Lays out the viewpoints and edges: one on each side of every door, then a grid over each
/// room's free floor; edges join viewpoints up to [`MAX_EDGE`] apart whose straight line keeps
/// clear of walls and furniture, and groups still cut off are walked to the rest. Returns the
/// graph and each viewpoint's room.
fn lay_out_viewpoints(
    scan: &str,
    rooms: &[Room],
    doors: &[Door],
    blockers: &[[[f64; 2]; 4]],
) -> std::result::Result<(NavGraph, Vec<usize>), String> {
    let blockers = Blockers(blockers.to_vec());
    // How free a point of a room is: its distance to the room's outline and every blocker.
    let free = |r: &Room, p: [f64; 2]| {
        if r.contains_xy(p) {
            outline_distance(&r.polygon, p).min(blockers.clearance(p))
        } else {
            -1.0
        }
    };
    let mut spots: Vec<Spot> = Vec::new();
    let mut edges = Vec::new();
    // Doorways: a viewpoint on each side, so that the walk through is one straight edge.
    for d in doors {
        let [a, b] = d.segment;
        let (c, w) = (d.center(), d.width());
        let n = [-(b[1] - a[1]) / w, (b[0] - a[0]) / w];
        let ends: Vec<usize> = [1.0, -1.0]
            .iter()
            .filter_map(|s| {
                let p = [c[0] + s * 0.45 * n[0], c[1] + s * 0.45 * n[1]];
                let room = *d.rooms.iter().find(|&&r| rooms[r].contains_xy(p))?;
                (blockers.clearance(p) >= VIEWPOINT_CLEARANCE - 0.1).then(|| {
                    spots.push((p, room));
                    spots.len() - 1
                })
            })
            .collect();
        if let [a, b] = ends[..] {
            if blockers.clear_line(spots[a].0, spots[b].0, EDGE_CLEARANCE / 2.0) {
                edges.push((a, b));
            }
        }
    }
    // Room grids: the free point nearest each cell centre.
    for (k, r) in rooms.iter().enumerate() {
        let (lo, hi) = bounds(r.polygon.iter().copied());
        let cells = |d: f64| (d / VIEWPOINT_SPACING).round().max(1.0) as usize;
        let (nx, ny) = (cells(hi[0] - lo[0]), cells(hi[1] - lo[1]));
        for i in 0..nx {
            for j in 0..ny {
                let c = [
                    lo[0] + (i as f64 + 0.5) * (hi[0] - lo[0]) / nx as f64,
                    lo[1] + (j as f64 + 0.5) * (hi[1] - lo[1]) / ny as f64,
                ];
                let found = rings(c, VIEWPOINT_SPACING * 0.45)
                    .find(|&p| free(r, p) >= VIEWPOINT_CLEARANCE)
                    .filter(|&p| {
                        spots
                            .iter()
                            .all(|s| dist(s.0, p) >= VIEWPOINT_SPACING * 0.55)
                    });
                spots.extend(found.map(|p| (p, k)));
            }
        }
        if !spots.iter().any(|s| s.1 == k) {
            // A cramped room: its clearest point on a 10 cm grid.
            let best = grid(lo, hi)
                .map(|p| (free(r, p), p))
                .max_by(|a, b| a.0.total_cmp(&b.0))
                .filter(|(f, _)| *f >= EDGE_CLEARANCE);
            match best {
                Some((_, p)) => spots.push((p, k)),
                None => {
                    return Err(format!(
                        "room {k} ({}) has no free floor for a viewpoint",
                        r.room_type
                    ))
                }
            }
        }
    }
    for i in 0..spots.len() {
        for j in i + 1..spots.len() {
            let (a, b) = (spots[i].0, spots[j].0);
            if dist(a, b) <= MAX_EDGE && blockers.clear_line(a, b, EDGE_CLEARANCE) {
                edges.push((i, j));
            }
        }
    }
    join_stranded(&mut spots, &mut edges, rooms, &blockers)?;
    let seed = scan.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    let viewpoints = spots
        .iter()
        .enumerate()
        .map(|(i, s)| Viewpoint {
            // Matterport3D-like 32-digit ids, fixed by the scene id and the index.
            id: format!(
                "{:016x}{:016x}",
                splitmix(seed ^ (2 * i as u64)),
                splitmix(seed ^ (2 * i as u64 + 1))
            ),
            position: [s.0[0], s.0[1], CAMERA_HEIGHT],
            height: Some(CAMERA_HEIGHT),
        })
        .collect();
    let rooms_of = spots.iter().map(|s| s.1).collect();
    Ok((NavGraph::new(scan, viewpoints, &edges), rooms_of))
}

/// Joins what is still apart, as a capture crew would: walks the free floor (a 10 cm grid) from
/// a cut-off group of viewpoints to the nearest other one, with viewpoints along the way. A
/// group that no walk reaches (boxed in by furniture) is left out; every room must keep a
/// viewpoint.
fn join_stranded(
    spots: &mut Vec<Spot>,
    edges: &mut Vec<(usize, usize)>,
    rooms: &[Room],
    blockers: &Blockers,
) -> std::result::Result<(), String> {
    let mut walk: Option<FreeGrid> = None;
    let mut dropped = vec![false; spots.len()];
    loop {
        let comp = components(spots.len(), edges);
        let mut size = vec![0; spots.len()];
        for i in (0..spots.len()).filter(|&i| !dropped[i]) {
            size[comp[i]] += 1;
        }
        let main = (0..size.len()).max_by_key(|&c| size[c]).unwrap_or(0);
        let Some(stray) = (0..spots.len()).find(|&i| comp[i] != main && !dropped[i]) else {
            break;
        };
        let group: Vec<usize> = (0..spots.len())
            .filter(|&i| comp[i] == comp[stray])
            .collect();
        let targets: Vec<usize> = (0..spots.len())
            .filter(|&i| comp[i] != comp[stray] && !dropped[i])
            .collect();
        let grid = walk.get_or_insert_with(|| {
            let (lo, hi) = bounds(rooms.iter().flat_map(|r| r.polygon.iter().copied()));
            FreeGrid::from_fn(lo, hi, |p| {
                rooms.iter().any(|r| r.contains_xy(p)) && blockers.clearance(p) >= EDGE_CLEARANCE
            })
        });
        let sources: Vec<[f64; 2]> = group.iter().map(|&i| spots[i].0).collect();
        let Some((path, target)) = grid.path(
            &sources,
            &targets
                .iter()
                .enumerate()
                .map(|(k, &i)| (k, spots[i].0))
                .collect::<Vec<_>>(),
        ) else {
            for &i in &group {
                dropped[i] = true;
            }
            continue;
        };
        let target = targets[target];
        let mut prev = *group
            .iter()
            .min_by(|&&a, &&b| dist(spots[a].0, path[0]).total_cmp(&dist(spots[b].0, path[0])))
            .unwrap_or(&stray);
        let mut at = 0;
        while at + 1 < path.len() {
            // The farthest point of the path a straight clear step reaches.
            let next = (at + 1..path.len())
                .rev()
                .find(|&k| {
                    dist(path[at], path[k]) <= VIEWPOINT_SPACING
                        && blockers.clear_line(spots[prev].0, path[k], EDGE_CLEARANCE / 2.0)
                })
                .unwrap_or(at + 1);
            if next + 1 == path.len() {
                edges.push((prev, target));
                break;
            }
            let p = path[next];
            let room = (0..rooms.len())
                .find(|&r| rooms[r].contains_xy(p))
                .unwrap_or(spots[prev].1);
            spots.push((p, room));
            dropped.push(false);
            edges.push((prev, spots.len() - 1));
            prev = spots.len() - 1;
            at = next;
        }
    }
    let mut index = vec![usize::MAX; spots.len()];
    let mut kept = Vec::new();
    for (i, &s) in spots.iter().enumerate().filter(|(i, _)| !dropped[*i]) {
        index[i] = kept.len();
        kept.push(s);
    }
    *spots = kept;
    edges.retain(|&(a, b)| !dropped[a] && !dropped[b]);
    for e in edges.iter_mut() {
        *e = (index[e.0], index[e.1]);
    }
    if let Some(r) = rooms.iter().find(|r| !spots.iter().any(|s| s.1 == r.id)) {
        return Err(format!(
            "room {} ({}) has no viewpoint reachable from the rest of the house",
            r.id, r.room_type
        ));
    }
    Ok(())
}

/// The bounding box of points.
fn bounds(points: impl IntoIterator<Item = [f64; 2]>) -> ([f64; 2], [f64; 2]) {
    points.into_iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    )
}

/// The centres of a 10 cm grid over a box.
fn grid(lo: [f64; 2], hi: [f64; 2]) -> impl Iterator<Item = [f64; 2]> {
    let n = |d: f64| (d / CELL).floor().max(0.0) as usize;
    let (nx, ny) = (n(hi[0] - lo[0]), n(hi[1] - lo[1]));
    (0..nx * ny).map(move |c| {
        [
            lo[0] + ((c % nx) as f64 + 0.5) * CELL,
            lo[1] + ((c / nx) as f64 + 0.5) * CELL,
        ]
    })
}

/// `c`, then points on rings of 10 cm steps around it out to `reach`.
fn rings(c: [f64; 2], reach: f64) -> impl Iterator<Item = [f64; 2]> {
    let n = (reach / CELL).ceil() as usize;
    std::iter::once(c).chain((1..=n).flat_map(move |ring| {
        let r = ring as f64 * CELL;
        (0..8 * ring).map(move |s| {
            let a = s as f64 / (8 * ring) as f64 * std::f64::consts::TAU;
            [c[0] + r * a.cos(), c[1] + r * a.sin()]
        })
    }))
}

/// SplitMix64: a well-mixed 64-bit value of a key.
fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_category_is_mpcat40() {
        for (t, c) in OBJECT_CATEGORIES {
            assert!(Category::from_name(c).is_some(), "{t} → {c}");
        }
        assert_eq!(object_category("Sofa").name(), "sofa");
        assert_eq!(object_category("NoSuchThing").name(), "misc");
    }

    #[test]
    fn names_and_room_types() {
        assert_eq!(words("TVStand", "_"), "tv_stand");
        assert_eq!(words("CounterTop", "_"), "counter_top");
        assert_eq!(words("CD", "_"), "cd");
        assert_eq!(room_type("LivingRoom"), Some(RoomType::LivingRoom));
        assert_eq!(room_type("Bathroom"), Some(RoomType::Bathroom));
        assert_eq!(room_type("Ballroom"), None);
    }

    #[test]
    fn ear_clipping_covers_an_l_shape() {
        let l = [
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.5, 2.0],
            [0.0, 2.0],
        ];
        let t = triangulate(&l).unwrap();
        let areas: Vec<f64> = t
            .iter()
            .map(|t| polygon_area(&[l[t[0]], l[t[1]], l[t[2]]]))
            .collect();
        assert!((areas.iter().sum::<f64>() - 3.0).abs() < 1e-12, "{areas:?}");
        assert!(areas.iter().all(|&a| a > 0.0));
        // A bow tie is not simple.
        assert!(triangulate(&[[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]).is_none());
    }

    #[test]
    fn yaw_follows_unity_rotation() {
        let at = |x: f64, y: f64, z: f64| P3 { x, y, z };
        // 90° in Unity turns the asset's x to ProcTHOR −z, i.e. world +y.
        let b = upright_box([0.0; 3], at(0.0, 90.0, 0.0), [2.0, 1.0, 0.5]);
        assert!(b.axis0[1] > 0.999 && b.radii == [1.0, 0.25, 0.5], "{b:?}");
        // Lying on its side (x 270°): the asset's z is the height.
        let b = upright_box([0.0; 3], at(270.0, 0.0, 0.0), [0.1, 1.0, 0.2]);
        assert_eq!(b.radii, [0.05, 0.5, 0.1]);
    }

    #[test]
    fn door_holes_are_cut_out_of_walls() {
        let hole = Hole {
            ends: [[1.0, 0.0], [2.0, 0.0]],
            y: [0.0, 2.0],
            exterior: false,
        };
        let pieces = wall_pieces([[0.0, 0.0], [4.0, 0.0]], &[hole], 2.5);
        let spans: Vec<[f64; 4]> = pieces.iter().map(|p| [p.0, p.1, p.2, p.3]).collect();
        assert_eq!(
            spans,
            [
                [0.0, 1.0, 0.0, 2.5],
                [1.0, 2.0, 2.0, 2.5],
                [2.0, 4.0, 0.0, 2.5]
            ]
        );
    }
}
