//! Remote object localization, as SpatialNav describes it: for every candidate viewpoint the
//! agent could move to, the objects around it, read from the spatial scene graph, so that the
//! agent can tell where a move would take it before making it.
//!
//! For each candidate:
//!
//! 1. the candidate is located in the graph ([`Ssg::locate`]); when it stands in a room, the
//!    objects are those the room contains ([`Ssg::objects_in`]); when it stands in no room,
//!    they are the objects of its floor whose centres lie within
//!    [`RemoteObjectsConfig::no_room_radius`] of it (horizontally);
//! 2. structural categories ([`Category::is_structural`]: walls, doors, windows, stairs, …)
//!    and objects less confident than [`RemoteObjectsConfig::min_confidence`] are dropped;
//! 3. objects are taken nearest first, and one is dropped when an object of the same category
//!    and display name already kept lies closer to it than
//!    [`RemoteObjectsConfig::merge_distance`] (3-D, centre to centre): the nearer of two
//!    duplicates is the one kept;
//! 4. the rest are grouped by display name ([`ObjectNamer::label`]: the category, or under
//!    [`ObjectNames::Name`](super::object_names::ObjectNames::Name) the scene's name); each
//!    group keeps its [`RemoteObjectsConfig::max_per_category`] nearest distances, and the
//!    groups are ordered by their nearest distance (ties by category index, then name).
//!
//! Distances are horizontal (x-y), from the candidate's position to the object's box centre,
//! kept exact in [`CandidateObjects`] and rounded to 0.1 m only in the text:
//!
//! ```text
//! 3: bedroom — bed (1.2 m), lamps (1.5 m, 2.9 m)
//! 4: no room — chair (0.8 m)
//! 5: hallway — nothing nearby
//! ```

use std::collections::BTreeMap;

use spatialnav_scenes::ssg::Ssg;
use spatialnav_scenes::{Category, RoomType};

use super::object_names::ObjectNamer;

/// The parameters of remote object localization.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RemoteObjectsConfig {
    /// How far (m, horizontally) objects are gathered around a candidate that stands in no
    /// room.
    pub no_room_radius: f64,
    /// Objects of the same category and display name whose centres are closer than this (m)
    /// count as one object.
    pub merge_distance: f64,
    /// How many distances each group (one display name) lists at most (its nearest ones).
    pub max_per_category: usize,
    /// Objects whose confidence is below this are left out.
    pub min_confidence: f64,
}

impl Default for RemoteObjectsConfig {
    /// The paper's settings: 3 m around a candidate in no room, duplicates within 0.4 m
    /// merged, at most 3 distances per category, every confidence accepted.
    fn default() -> Self {
        Self {
            no_room_radius: 3.0,
            merge_distance: 0.4,
            max_per_category: 3,
            min_confidence: 0.0,
        }
    }
}

/// The objects found around one candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateObjects {
    /// The candidate's number in the action space.
    pub candidate: usize,
    /// The room it stands in (index into [`Ssg::rooms`] and its type), if any.
    pub room: Option<(usize, RoomType)>,
    /// One entry per display name, nearest group first: the name ([`ObjectNamer::label`],
    /// plural when more than one object of it remains after merging) and the horizontal
    /// distances (m) to its nearest objects, ascending.
    pub groups: Vec<(String, Vec<f64>)>,
}

/// The horizontal distance between two points.
fn horizontal(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The 3-D distance between two points.
fn spatial(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The floor an object is on: its room's, else the one its centre's height falls in.
fn object_floor(ssg: &Ssg, object: usize) -> Option<usize> {
    let o = ssg.objects.get(object)?;
    o.room
        .and_then(|r| ssg.rooms.get(r))
        .map(|r| r.floor)
        .or_else(|| ssg.floor_at(o.obb.center[2]))
}

/// The objects around one candidate (see the module documentation for the steps).
fn candidate_objects(
    ssg: &Ssg,
    names: &ObjectNamer,
    candidate: usize,
    position: [f64; 3],
    config: &RemoteObjectsConfig,
) -> CandidateObjects {
    let location = ssg.locate(position);
    let room = location
        .and_then(|l| l.room)
        .and_then(|r| ssg.rooms.get(r).map(|room| (r, room.room_type)));
    let pool: Vec<usize> = match room {
        Some((r, _)) => ssg.objects_in(r).to_vec(),
        None => {
            let floor = location.map(|l| l.floor);
            (0..ssg.objects.len())
                .filter(|&i| {
                    horizontal(position, ssg.objects[i].obb.center) <= config.no_room_radius
                        && (floor.is_none() || object_floor(ssg, i) == floor)
                })
                .collect()
        }
    };
    let mut near: Vec<(usize, f64)> = pool
        .into_iter()
        .filter_map(|i| {
            let o = ssg.objects.get(i)?;
            (!o.category.is_structural() && o.confidence >= config.min_confidence)
                .then(|| (i, horizontal(position, o.obb.center)))
        })
        .collect();
    near.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));

    // Merge duplicates, nearest first, and group by display name. Under category naming the
    // name follows from the category, so the groups order as the category indices do.
    let mut kept: BTreeMap<(Category, String), Vec<(usize, f64)>> = BTreeMap::new();
    for (i, d) in near {
        let o = &ssg.objects[i];
        let same = kept
            .entry((o.category, names.label(o.id, o.category, 1)))
            .or_default();
        let duplicate = same.iter().any(|&(j, _)| {
            spatial(ssg.objects[j].obb.center, o.obb.center) < config.merge_distance
        });
        if !duplicate {
            same.push((i, d));
        }
    }
    // A group with no distance to list is no group: with max_per_category 0 there is none.
    let mut groups: Vec<_> = if config.max_per_category == 0 {
        Vec::new()
    } else {
        kept.into_iter().collect()
    };
    groups.sort_by(|a, b| a.1[0].1.total_cmp(&b.1[0].1).then(a.0.cmp(&b.0)));
    CandidateObjects {
        candidate,
        room,
        groups: groups
            .into_iter()
            .map(|(_, objects)| {
                let o = &ssg.objects[objects[0].0];
                let label = names.label(o.id, o.category, objects.len());
                let distances = objects
                    .into_iter()
                    .take(config.max_per_category)
                    .map(|(_, d)| d)
                    .collect();
                (label, distances)
            })
            .collect(),
    }
}

/// Remote object localization for a list of candidates, each given as its number in the
/// action space and its position (z up, metres): one [`CandidateObjects`] per candidate, in
/// the order given, its objects named by `names`.
pub fn remote_objects(
    ssg: &Ssg,
    names: &ObjectNamer,
    candidates: &[(usize, [f64; 3])],
    config: &RemoteObjectsConfig,
) -> Vec<CandidateObjects> {
    candidates
        .iter()
        .map(|&(candidate, position)| candidate_objects(ssg, names, candidate, position, config))
        .collect()
}

/// One candidate as a line of text: `3: bedroom — bed (1.2 m), lamps (1.5 m, 2.9 m)`, with
/// `no room` for a candidate in no room and `nothing nearby` when no object is left.
pub fn format_line(c: &CandidateObjects) -> String {
    let room = c.room.map_or("no room", |(_, t)| t.name());
    let objects = if c.groups.is_empty() {
        "nothing nearby".to_string()
    } else {
        c.groups
            .iter()
            .map(|(name, distances)| {
                let ds: Vec<String> = distances.iter().map(|d| format!("{d:.1} m")).collect();
                format!("{name} ({})", ds.join(", "))
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!("{}: {room} — {objects}", c.candidate)
}

/// [`remote_objects`] as text: one [`format_line`] per candidate, joined by newlines (empty
/// for no candidate).
pub fn remote_objects_text(
    ssg: &Ssg,
    names: &ObjectNamer,
    candidates: &[(usize, [f64; 3])],
    config: &RemoteObjectsConfig,
) -> String {
    remote_objects(ssg, names, candidates, config)
        .iter()
        .map(format_line)
        .collect::<Vec<_>>()
        .join("\n")
}
