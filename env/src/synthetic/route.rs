//! A path seen as a route through a house: the turns at its viewpoints (MatterSim headings:
//! 0 = +y, clockwise positive), the sides objects lie on, the legs it spends in each room, the
//! passages between rooms, and the names of rooms and floors as instructions say them.

use std::collections::BTreeSet;
use std::f64::consts::{PI, TAU};

use serde::Serialize;
use spatialnav_scenes::{direction, RoomType, Scene, SceneObject};

use super::visibility::{box_distance, room_by_id, sees, viewpoint_floor, viewpoint_room};

/// Objects within this distance (camera to box) of a path viewpoint can be landmarks.
pub const LANDMARK_RANGE: f64 = 3.0;
/// Objects within this distance of the last viewpoint can describe where to stop.
pub const STOP_RANGE: f64 = 2.0;

/// The turn an agent makes at a viewpoint before taking the next edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TurnDirection {
    /// Less than 40° either way.
    Straight,
    /// 40° to 140° to the left (anticlockwise).
    Left,
    /// 40° to 140° to the right (clockwise).
    Right,
    /// More than 140° either way.
    Around,
}

impl TurnDirection {
    /// The words of which the text must contain one when it mentions this turn.
    pub fn keywords(self) -> &'static [&'static str] {
        match self {
            Self::Straight => &["straight", "forward", "ahead"],
            Self::Left => &["left"],
            Self::Right => &["right"],
            Self::Around => &["around"],
        }
    }
}

/// Where an object lies relative to the direction of travel at a viewpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// Within 35° of straight ahead.
    Ahead,
    /// 35° to 145° to the left.
    Left,
    /// 35° to 145° to the right.
    Right,
    /// More than 145° away from ahead.
    Behind,
}

/// How two adjacent rooms are joined, as an instruction may describe it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Passage {
    /// A doorway in a wall.
    Door,
    /// A wide opening in a wall.
    Opening,
    /// One open-plan space, no wall between the rooms.
    Open,
    /// A flight of stairs (or any change of floor).
    Stairs,
    /// No annotated passage.
    Unmarked,
}

/// An angle wrapped into `(−π, π]`.
fn wrap(a: f64) -> f64 {
    let x = a.rem_euclid(TAU);
    if x > PI {
        x - TAU
    } else {
        x
    }
}

/// The heading of travel at a step: of the edge leaving it, or for the last step of the edge
/// arriving there (the start heading for a one-viewpoint path).
pub fn travel_heading(scene: &Scene, path: &[usize], heading: f64, step: usize) -> f64 {
    let pos = |k: usize| scene.graph.viewpoint(path[k]).position;
    if step + 1 < path.len() {
        direction(&pos(step), &pos(step + 1)).0
    } else if step > 0 {
        direction(&pos(step - 1), &pos(step)).0
    } else {
        heading
    }
}

/// The heading change at a step, in `(−π, π]` (positive = to the right): from the start
/// heading (step 0) or the previous edge to the edge leaving the step.
pub fn relative_turn(scene: &Scene, path: &[usize], heading: f64, step: usize) -> f64 {
    let before = if step == 0 {
        heading
    } else {
        travel_heading(scene, path, heading, step - 1)
    };
    wrap(travel_heading(scene, path, heading, step) - before)
}

/// The turn of a heading change (see [`TurnDirection`] for the thresholds).
pub fn classify_turn(change: f64) -> TurnDirection {
    let deg = change.to_degrees();
    if deg.abs() <= 40.0 {
        TurnDirection::Straight
    } else if deg.abs() >= 140.0 {
        TurnDirection::Around
    } else if deg > 0.0 {
        TurnDirection::Right
    } else {
        TurnDirection::Left
    }
}

/// The turn made at a step (`step + 1 < path.len()`).
pub fn turn_at(scene: &Scene, path: &[usize], heading: f64, step: usize) -> TurnDirection {
    classify_turn(relative_turn(scene, path, heading, step))
}

/// The bearing of an object's centre from a step's viewpoint relative to the direction of
/// travel there, in `(−π, π]`, positive to the right.
fn bearing(scene: &Scene, path: &[usize], heading: f64, step: usize, object: &SceneObject) -> f64 {
    let p = scene.graph.viewpoint(path[step]).position;
    let c = object.obb.center;
    wrap((c[0] - p[0]).atan2(c[1] - p[1]) - travel_heading(scene, path, heading, step))
}

/// The side of an object at a step (see [`Side`] for the thresholds).
pub fn side_of(
    scene: &Scene,
    path: &[usize],
    heading: f64,
    step: usize,
    object: &SceneObject,
) -> Side {
    let deg = bearing(scene, path, heading, step, object).to_degrees();
    if deg.abs() <= 35.0 {
        Side::Ahead
    } else if deg.abs() >= 145.0 {
        Side::Behind
    } else if deg > 0.0 {
        Side::Right
    } else {
        Side::Left
    }
}

/// The side to tell: only when the object is clearly on it (away from the thresholds) and at
/// least 0.8 m away horizontally.
pub(super) fn clear_side(
    scene: &Scene,
    path: &[usize],
    heading: f64,
    step: usize,
    object: &SceneObject,
) -> Option<Side> {
    let p = scene.graph.viewpoint(path[step]).position;
    let c = object.obb.center;
    if (c[0] - p[0]).hypot(c[1] - p[1]) < 0.8 {
        return None;
    }
    let deg = bearing(scene, path, heading, step, object).to_degrees();
    if deg.abs() <= 20.0 {
        Some(Side::Ahead)
    } else if (50.0..=130.0).contains(&deg.abs()) {
        Some(if deg > 0.0 { Side::Right } else { Side::Left })
    } else {
        None
    }
}

/// How two rooms are joined: open plan when either lists the other in `open_to`, else the
/// kind of a door between them, else stairs when they are on different floors.
pub fn passage_between(scene: &Scene, a: usize, b: usize) -> Passage {
    let (Some(ra), Some(rb)) = (room_by_id(scene, a), room_by_id(scene, b)) else {
        return Passage::Unmarked;
    };
    if ra.open_to.contains(&b) || rb.open_to.contains(&a) {
        return Passage::Open;
    }
    let door = scene
        .ground_truth
        .doors
        .iter()
        .find(|d| d.rooms == [a, b] || d.rooms == [b, a]);
    match door.map(|d| d.kind) {
        Some(spatialnav_scenes::DoorKind::Door) => Passage::Door,
        Some(spatialnav_scenes::DoorKind::Opening) => Passage::Opening,
        Some(spatialnav_scenes::DoorKind::Stairs) => Passage::Stairs,
        None if ra.floor != rb.floor => Passage::Stairs,
        None => Passage::Unmarked,
    }
}

const ORDINALS: [&str; 10] = [
    "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth", "tenth",
];

/// The name of a floor: "first floor" for floor 0, "second floor", ….
pub fn floor_name(floor: usize) -> String {
    match ORDINALS.get(floor) {
        Some(o) => format!("{o} floor"),
        None => format!("floor {}", floor + 1),
    }
}

/// The phrases that name a floor: its [`floor_name`], "level N" (N = floor + 1), and
/// "ground floor" for floor 0.
pub fn floor_phrases(floor: usize) -> Vec<String> {
    let mut p = vec![floor_name(floor), format!("level {}", floor + 1)];
    if floor == 0 {
        p.push("ground floor".into());
    }
    p
}

/// The name of a room to use in text; `None` for rooms without a speakable type (other room,
/// junk, unlabeled) or unknown ids.
pub fn room_name(scene: &Scene, room: usize) -> Option<&'static str> {
    let r = room_by_id(scene, room)?;
    match r.room_type {
        RoomType::OtherRoom | RoomType::Junk | RoomType::Unlabeled => None,
        t => Some(t.name()),
    }
}

/// "in the kitchen", "on the stairs".
pub(super) fn at_room(scene: &Scene, room: usize) -> Option<String> {
    let name = room_name(scene, room)?;
    let prep = match room_by_id(scene, room).map(|r| r.room_type) {
        Some(RoomType::Stairs | RoomType::Balcony | RoomType::Porch) => "on",
        _ => "in",
    };
    Some(format!("{prep} the {name}"))
}

pub(super) fn is_stairs_room(scene: &Scene, room: usize) -> bool {
    room_by_id(scene, room).is_some_and(|r| r.room_type == RoomType::Stairs)
}

/// Whether an object's name is shared by no other object of its room.
pub(super) fn unique_in_room(scene: &Scene, object: &SceneObject) -> bool {
    scene
        .ground_truth
        .objects
        .iter()
        .filter(|o| o.room == object.room && o.name == object.name)
        .count()
        == 1
}

/// The viewpoints of a path spent in one room: `start..end`, where `end` is the step where the
/// next room is entered (or the last step for the last leg).
#[derive(Debug, Clone, Copy)]
pub(super) struct Leg {
    pub(super) room: usize,
    pub(super) start: usize,
    pub(super) end: usize,
    pub(super) last: bool,
}

pub(super) struct Route<'a> {
    pub(super) scene: &'a Scene,
    pub(super) visible: &'a [Vec<(u32, usize)>],
    pub(super) path: &'a [usize],
    pub(super) heading: f64,
    pub(super) rooms: Vec<usize>,
    pub(super) floors: Vec<Option<usize>>,
    pub(super) multi_floor: bool,
    pub(super) legs: Vec<Leg>,
}

impl<'a> Route<'a> {
    pub(super) fn new(
        scene: &'a Scene,
        visible: &'a [Vec<(u32, usize)>],
        path: &'a [usize],
        heading: f64,
    ) -> Self {
        let rooms: Vec<usize> = path.iter().map(|&v| viewpoint_room(scene, v)).collect();
        let floors = path.iter().map(|&v| viewpoint_floor(scene, v)).collect();
        let mut legs = Vec::new();
        let mut start = 0;
        for i in 1..path.len() {
            if rooms[i] != rooms[i - 1] {
                legs.push(Leg {
                    room: rooms[i - 1],
                    start,
                    end: i,
                    last: false,
                });
                start = i;
            }
        }
        if let Some(&room) = rooms.last() {
            legs.push(Leg {
                room,
                start,
                end: path.len() - 1,
                last: true,
            });
        }
        let house_floors: BTreeSet<usize> =
            scene.ground_truth.rooms.iter().map(|r| r.floor).collect();
        Self {
            scene,
            visible,
            path,
            heading,
            rooms,
            floors,
            multi_floor: house_floors.len() > 1 || scene.ground_truth.floors.len() > 1,
            legs,
        }
    }

    pub(super) fn n(&self) -> usize {
        self.path.len()
    }

    pub(super) fn position(&self, step: usize) -> [f64; 3] {
        self.scene.graph.viewpoint(self.path[step]).position
    }

    pub(super) fn turn(&self, step: usize) -> TurnDirection {
        turn_at(self.scene, self.path, self.heading, step)
    }

    /// Whether the turns of leg `k` are told: not on a flight of stairs (its landings turn as
    /// the stairs do), unless the path starts there.
    pub(super) fn tells_turns(&self, k: usize) -> bool {
        k == 0 || !is_stairs_room(self.scene, self.legs[k].room)
    }

    pub(super) fn object(&self, id: u32) -> Option<&'a SceneObject> {
        self.scene.ground_truth.object(id)
    }

    /// Landmark candidates of a leg: objects of the leg's room seen within range from one of
    /// its viewpoints (before it leaves the room), with the step where they are closest;
    /// names unique in the room first.
    pub(super) fn landmarks(&self, leg: &Leg, exclude: &BTreeSet<String>) -> Vec<(u32, usize)> {
        let steps = if leg.last {
            leg.start..leg.end + 1
        } else {
            leg.start..leg.end
        };
        let mut unique = Vec::new();
        let mut other = Vec::new();
        for o in &self.scene.ground_truth.objects {
            if o.room != leg.room || o.category.is_structural() || exclude.contains(&o.name) {
                continue;
            }
            let best = steps
                .clone()
                .filter(|&j| sees(self.visible, self.path[j], o.id))
                .map(|j| (box_distance(&o.obb, self.position(j)), j))
                .filter(|(d, _)| *d <= LANDMARK_RANGE)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, j)) = best {
                if unique_in_room(self.scene, o) {
                    unique.push((o.id, j));
                } else {
                    other.push((o.id, j));
                }
            }
        }
        if unique.is_empty() {
            other
        } else {
            unique
        }
    }

    /// Objects near the last viewpoint that can say where to stop, nearest first (names
    /// unique in the room first).
    pub(super) fn stop_objects(&self) -> Vec<u32> {
        let last = self.n() - 1;
        let room = self.rooms[last];
        let p = self.position(last);
        let mut c: Vec<(bool, f64, u32)> = self
            .scene
            .ground_truth
            .objects
            .iter()
            .filter(|o| o.room == room && !o.category.is_structural())
            .filter(|o| sees(self.visible, self.path[last], o.id))
            .map(|o| {
                (
                    !unique_in_room(self.scene, o),
                    box_distance(&o.obb, p),
                    o.id,
                )
            })
            .filter(|x| x.1 <= STOP_RANGE)
            .collect();
        c.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        c.into_iter().map(|x| x.2).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixture;
    use super::*;

    fn path_of(scene: &Scene, steps: &[usize]) -> Vec<usize> {
        assert!(super::super::paths::follows_edges(&scene.graph, steps));
        steps.to_vec()
    }

    #[test]
    fn turns_follow_mattersim_headings() {
        let scene = fixture::house();
        // 0 (1,1) → 1 (1,3.5): heading 0 (+y). Then 1 → 4 (3.5, 2.5): to +x, a right turn.
        let p = path_of(&scene, &[0, 1, 4]);
        assert_eq!(turn_at(&scene, &p, 0.0, 0), TurnDirection::Straight);
        assert_eq!(turn_at(&scene, &p, 0.0, 1), TurnDirection::Right);
        assert_eq!(turn_at(&scene, &p, PI, 0), TurnDirection::Around);
        assert_eq!(
            turn_at(&scene, &p, std::f64::consts::FRAC_PI_2, 0),
            TurnDirection::Left
        );
        // 1 → 10 (−1.5, 2.5): to −x, a left turn after heading +y.
        let p = path_of(&scene, &[0, 1, 10]);
        assert_eq!(turn_at(&scene, &p, 0.0, 1), TurnDirection::Left);
    }
    #[test]
    fn passages() {
        let scene = fixture::house();
        assert_eq!(passage_between(&scene, 1, 2), Passage::Open);
        assert_eq!(passage_between(&scene, 0, 1), Passage::Door);
        assert_eq!(passage_between(&scene, 0, 2), Passage::Opening);
        assert_eq!(passage_between(&scene, 4, 5), Passage::Stairs);
        assert_eq!(passage_between(&scene, 3, 6), Passage::Stairs);
        assert_eq!(passage_between(&scene, 3, 1), Passage::Unmarked);
    }
}
