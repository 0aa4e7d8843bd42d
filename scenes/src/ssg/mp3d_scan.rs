//! The scene graph of a real Matterport3D scan, which has no mesh here: built from its
//! navigation graph (camera poses and edges) and REVERIE's object sightings
//! ([`Sightings`](crate::sources::reverie_bbox::Sightings)).
//!
//! The stages follow the geometric pipeline's order, each on what a scan without geometry has:
//! - **floors**: the viewpoints' walking surfaces (camera height minus its `height` above the
//!   floor) clustered along z, split levels less than a storey apart merged; a cluster of fewer
//!   than [`ScanGraphConfig::floor_min_viewpoints`]
//!   (a landing on the stairs) is no floor of its own, and each viewpoint goes to the storey
//!   that holds its camera, as every query of the graph places it;
//! - **objects**: placed by [`super::triangulate`]; each keeps its Matterport3D id, its raw
//!   name and the viewpoints that see it;
//! - **room types**: per viewpoint, from the objects it sees ([`super::viewpoint_rooms`]);
//! - **rooms**: viewpoints joined by a short graph edge on one floor with the same type form a
//!   room, outlined by the convex hull of discs around them (there are no walls to follow, so
//!   outlines may overlap; [`ScanGraph::viewpoint_room`] is the exact membership); a viewpoint
//!   that sees nothing joins its nearest typed neighbour;
//! - **connections**: where an edge joins two rooms (stairs when their floors differ).

use std::collections::BTreeMap;

use crate::category::RoomType;
use crate::error::{Result, SceneError};
use crate::geometry::{convex_hull, Obb};
use crate::navgraph::NavGraph;
use crate::navgraph::NavGraphSet;
use crate::scene::Floor;
use crate::sources::mp3d_annotations::Mp3dAnnotations;
use crate::sources::reverie_bbox::{SightedObject, Sightings};

use super::scene_graph::{Connection, ConnectionKind, Ssg, SsgObject, SsgRoom};
use super::triangulate::{place_all, Confidence, PlacedObject, TriangulationConfig};
use super::viewpoint_rooms::{viewpoint_room_types, ObjectRoomClassifier, ViewpointRoom};

/// The camera height above the floor assumed when the connectivity file gives none (MatterSim's
/// tripod stands at about this height).
const DEFAULT_CAMERA_HEIGHT: f64 = 1.5;

/// The parameters of the construction.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanGraphConfig {
    /// Object placement.
    pub triangulation: TriangulationConfig,
    /// Walking surfaces within this along z of their neighbours form one level (0.3 m).
    pub floor_gap: f64,
    /// Levels closer than this are split levels of one storey (1.8 m).
    pub storey_height: f64,
    /// A height cluster with fewer viewpoints is a landing, not a floor (3).
    pub floor_min_viewpoints: usize,
    /// The radius of the disc around each viewpoint a room's outline covers (1.5 m).
    pub room_radius: f64,
    /// The longest edge inside one room (5 m).
    pub room_edge: f64,
    /// The half-size of an object's box (0.25 m): sightings give a position, not an extent.
    pub object_radius: f64,
    /// The confidence of an object placed from two or more viewpoints (0.9) and of one placed
    /// at the default range along a lone bearing (0.4).
    pub object_confidence: (f64, f64),
}

impl Default for ScanGraphConfig {
    fn default() -> Self {
        Self {
            triangulation: TriangulationConfig::default(),
            floor_gap: 0.3,
            storey_height: 1.8,
            floor_min_viewpoints: 3,
            room_radius: 1.5,
            room_edge: 5.0,
            object_radius: 0.25,
            object_confidence: (0.9, 0.4),
        }
    }
}

/// A scan's scene graph and how its viewpoints map into it.
#[derive(Debug, Clone)]
pub struct ScanGraph {
    /// The graph (object ids are the Matterport3D object ids).
    pub ssg: Ssg,
    /// The floor of each viewpoint of the navigation graph, by graph index.
    pub viewpoint_floor: Vec<usize>,
    /// The room of each viewpoint, by graph index.
    pub viewpoint_room: Vec<usize>,
    /// The room type guessed at each viewpoint that sees a non-structural object, by id.
    pub viewpoint_types: BTreeMap<String, ViewpointRoom>,
    /// The placed objects, in the order of [`Ssg::objects`].
    pub placed: Vec<PlacedObject>,
}

impl ScanGraph {
    /// Builds the graph of `graph`'s scan from the objects its viewpoints see.
    pub fn build(
        graph: &NavGraph,
        objects: &BTreeMap<String, SightedObject>,
        model: &dyn ObjectRoomClassifier,
        config: &ScanGraphConfig,
    ) -> Result<Self> {
        let scan = graph.scan();
        if graph.is_empty() {
            return Err(SceneError::Invalid(format!(
                "scan {scan}: the navigation graph has no viewpoint"
            )));
        }
        let (floors, viewpoint_floor) = floors_of(graph, config);
        let viewpoint_types = viewpoint_room_types(objects, model)?;
        let (rooms, viewpoint_room) =
            rooms_of(graph, &floors, &viewpoint_floor, &viewpoint_types, config);
        let connections = connections_of(graph, &rooms, &viewpoint_room);
        let placed = place_all(objects, graph, &config.triangulation)?;
        let ssg_objects = placed
            .iter()
            .map(|p| object_of(p, &objects[&p.id], graph, &viewpoint_room, config))
            .collect::<Result<Vec<_>>>()?;
        let ssg = Ssg::new(scan, floors, rooms, ssg_objects, connections);
        ssg.validate()
            .map_err(|e| SceneError::Invalid(format!("scan {scan}: {e}")))?;
        Ok(Self {
            ssg,
            viewpoint_floor,
            viewpoint_room,
            viewpoint_types,
            placed,
        })
    }
}

/// How a scan's graph compares with the Matterport3D annotations (the only ground truth the
/// real scans have: region labels and object boxes, for a few scans).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ScanGraphQuality {
    /// The scan.
    pub scan: String,
    /// Viewpoints with both a guessed type and an annotated region.
    pub viewpoints_compared: usize,
    /// Of those, the ones whose type is the region's.
    pub room_type_right: usize,
    /// Objects triangulated from two viewpoints or more that have an annotated box.
    pub objects_fixed: usize,
    /// Their median distance to the annotated box centre, m (`None` with none).
    pub median_error_fixed: Option<f64>,
    /// Objects placed along a lone bearing that have an annotated box.
    pub objects_bearing: usize,
    /// Their median distance to the annotated box centre, m.
    pub median_error_bearing: Option<f64>,
}

impl ScanGraphQuality {
    /// The fraction of compared viewpoints whose type is right (`None` with none).
    pub fn room_type_accuracy(&self) -> Option<f64> {
        (self.viewpoints_compared > 0)
            .then(|| self.room_type_right as f64 / self.viewpoints_compared as f64)
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied()
}

impl ScanGraph {
    /// The graph of `scan` from a data directory: its connectivity file and the object boxes
    /// of `split` ([`Sightings::in_data_dir`]).
    pub fn in_data_dir(
        data_dir: &std::path::Path,
        scan: &str,
        split: &str,
        model: &dyn ObjectRoomClassifier,
        config: &ScanGraphConfig,
    ) -> Result<Self> {
        let sightings = Sightings::in_data_dir(data_dir, split)?;
        let graph = NavGraphSet::in_data_dir(data_dir).get(scan)?;
        Self::build(&graph, sightings.scan(scan)?, model, config)
    }

    /// Compares the graph with the scan's annotations.
    pub fn quality(&self, annotations: &Mp3dAnnotations) -> Result<ScanGraphQuality> {
        let scan = self.ssg.scene.as_str();
        let converted = annotations.convert(scan)?;
        let mut out = ScanGraphQuality {
            scan: scan.to_string(),
            viewpoints_compared: 0,
            room_type_right: 0,
            objects_fixed: 0,
            median_error_fixed: None,
            objects_bearing: 0,
            median_error_bearing: None,
        };
        for (vp, guess) in &self.viewpoint_types {
            let Some(&room) = converted.viewpoint_rooms.get(vp) else {
                continue;
            };
            out.viewpoints_compared += 1;
            out.room_type_right +=
                usize::from(converted.ground_truth.rooms[room].room_type == guess.room_type);
        }
        let truth = &annotations.scan(scan)?.objects;
        let (mut fixed, mut bearing) = (Vec::new(), Vec::new());
        for (o, p) in self.ssg.objects.iter().zip(&self.placed) {
            let Some(t) = truth.iter().find(|t| t.object_index == o.id as usize) else {
                continue;
            };
            let d = crate::navgraph::distance(&t.center, &o.obb.center);
            match p.confidence {
                Confidence::High => fixed.push(d),
                Confidence::Low => bearing.push(d),
            }
        }
        out.objects_fixed = fixed.len();
        out.median_error_fixed = median(fixed);
        out.objects_bearing = bearing.len();
        out.median_error_bearing = median(bearing);
        Ok(out)
    }
}

/// The walking surface under a viewpoint's camera.
fn surface(graph: &NavGraph, v: usize) -> f64 {
    let vp = graph.viewpoint(v);
    vp.position[2] - vp.height.unwrap_or(DEFAULT_CAMERA_HEIGHT)
}

/// The floors, lowest first, and each viewpoint's floor.
fn floors_of(graph: &NavGraph, config: &ScanGraphConfig) -> (Vec<Floor>, Vec<usize>) {
    let mut order: Vec<usize> = (0..graph.len()).collect();
    order.sort_by(|&a, &b| surface(graph, a).total_cmp(&surface(graph, b)));
    // Dense clusters of surfaces (no gap wider than `floor_gap` between neighbours); steps
    // of a staircase are clusters of one or two.
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    for &v in &order {
        match clusters.last_mut() {
            Some(c)
                if surface(graph, v) - surface(graph, *c.last().unwrap()) <= config.floor_gap =>
            {
                c.push(v)
            }
            _ => clusters.push(vec![v]),
        }
    }
    let median = |c: &[usize]| surface(graph, c[c.len() / 2]);
    // Clusters big enough for a floor; split levels closer than `storey_height` are one
    // storey, at the level of its biggest cluster.
    let mut levels: Vec<(f64, usize)> = Vec::new();
    for c in clusters
        .iter()
        .filter(|c| c.len() >= config.floor_min_viewpoints)
    {
        let (z, n) = (median(c), c.len());
        match levels.last_mut() {
            Some(last) if z - last.0 < config.storey_height => {
                if n > last.1 {
                    *last = (z, n);
                }
            }
            _ => levels.push((z, n)),
        }
    }
    let mut levels: Vec<f64> = levels.into_iter().map(|(z, _)| z).collect();
    if levels.is_empty() {
        levels.push(median(&order));
    }
    // A floor starts a little under its level; the storey below ends there, so its cameras
    // (about 1.5 m up) stay inside it as long as storeys are more than 2 m apart.
    let lowest_surface = (0..graph.len())
        .map(|v| surface(graph, v))
        .fold(f64::INFINITY, f64::min);
    let highest_camera = graph
        .viewpoints()
        .iter()
        .map(|v| v.position[2])
        .fold(f64::NEG_INFINITY, f64::max);
    let starts: Vec<f64> = levels
        .iter()
        .enumerate()
        .map(|(k, z)| {
            if k == 0 {
                z.min(lowest_surface) - 0.2
            } else {
                z - 0.2
            }
        })
        .collect();
    let floors: Vec<Floor> = (0..levels.len())
        .map(|k| {
            let z_max = starts.get(k + 1).copied().unwrap_or(highest_camera + 1.0);
            Floor {
                index: k,
                z_min: starts[k],
                z_max,
                ceiling: (z_max - starts[k]).clamp(2.2, 3.0),
            }
        })
        .collect();
    // Each viewpoint on the floor its camera height falls in, as every query of the graph
    // places it (a viewpoint on the stairs goes with the storey its camera is in).
    let probe = Ssg::new(
        graph.scan(),
        floors.clone(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    let viewpoint_floor = graph
        .viewpoints()
        .iter()
        .map(|v| probe.floor_at(v.position[2]).unwrap_or(0))
        .collect();
    (floors, viewpoint_floor)
}

/// The rooms and each viewpoint's room.
fn rooms_of(
    graph: &NavGraph,
    floors: &[Floor],
    viewpoint_floor: &[usize],
    types: &BTreeMap<String, ViewpointRoom>,
    config: &ScanGraphConfig,
) -> (Vec<SsgRoom>, Vec<usize>) {
    let n = graph.len();
    let type_of = |v: usize| types.get(&graph.viewpoint(v).id);
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut v: usize) -> usize {
        while parent[v] != v {
            parent[v] = parent[parent[v]];
            v = parent[v];
        }
        v
    }
    let same_room = |a: usize, length: f64, b: usize| {
        viewpoint_floor[a] == viewpoint_floor[b]
            && length <= config.room_edge
            && matches!((type_of(a), type_of(b)), (Some(x), Some(y)) if x.room_type == y.room_type)
    };
    for a in 0..n {
        for e in graph.neighbours(a) {
            if same_room(a, e.length, e.to) {
                let (ra, rb) = (root(&mut parent, a), root(&mut parent, e.to));
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    // A viewpoint that sees nothing joins its nearest typed neighbour on its floor.
    for a in (0..n).filter(|&a| type_of(a).is_none()) {
        let near = graph
            .neighbours(a)
            .iter()
            .filter(|e| viewpoint_floor[e.to] == viewpoint_floor[a] && type_of(e.to).is_some())
            .min_by(|x, y| x.length.total_cmp(&y.length));
        if let Some(e) = near {
            let r = root(&mut parent, e.to);
            parent[a] = r;
        }
    }
    let mut room_of_root: BTreeMap<usize, usize> = BTreeMap::new();
    let mut members: Vec<Vec<usize>> = Vec::new();
    let mut viewpoint_room = vec![0; n];
    for (v, room) in viewpoint_room.iter_mut().enumerate() {
        let r = root(&mut parent, v);
        let id = *room_of_root.entry(r).or_insert_with(|| {
            members.push(Vec::new());
            members.len() - 1
        });
        members[id].push(v);
        *room = id;
    }
    let rooms = members
        .iter()
        .enumerate()
        .map(|(id, vs)| {
            let typed: Vec<&ViewpointRoom> = vs.iter().filter_map(|&v| type_of(v)).collect();
            let (room_type, confidence) = match typed.first() {
                Some(t) => (
                    t.room_type,
                    typed.iter().map(|t| t.confidence).sum::<f64>() / typed.len() as f64,
                ),
                None => (RoomType::OtherRoom, 0.0),
            };
            let mut discs = Vec::with_capacity(vs.len() * 8);
            for &v in vs {
                let p = graph.viewpoint(v).position;
                for k in 0..8 {
                    let a = k as f64 * std::f64::consts::FRAC_PI_4;
                    discs.push([
                        p[0] + config.room_radius * a.cos(),
                        p[1] + config.room_radius * a.sin(),
                    ]);
                }
            }
            let floor = viewpoint_floor[vs[0]].min(floors.len() - 1);
            SsgRoom::new(id, floor, room_type, confidence, convex_hull(&discs))
        })
        .collect();
    (rooms, viewpoint_room)
}

/// One connection per pair of rooms an edge joins, at the middle of its shortest such edge.
fn connections_of(
    graph: &NavGraph,
    rooms: &[SsgRoom],
    viewpoint_room: &[usize],
) -> Vec<Connection> {
    let mut best: BTreeMap<[usize; 2], (f64, [f64; 2])> = BTreeMap::new();
    for a in 0..graph.len() {
        for e in graph.neighbours(a) {
            let (ra, rb) = (viewpoint_room[a], viewpoint_room[e.to]);
            if ra == rb {
                continue;
            }
            let (p, q) = (graph.viewpoint(a).position, graph.viewpoint(e.to).position);
            let mid = [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0];
            let key = [ra.min(rb), ra.max(rb)];
            let slot = best.entry(key).or_insert((f64::INFINITY, mid));
            if e.length < slot.0 {
                *slot = (e.length, mid);
            }
        }
    }
    best.into_iter()
        .map(|(pair, (_, position))| Connection {
            rooms: pair,
            kind: if rooms[pair[0]].floor == rooms[pair[1]].floor {
                ConnectionKind::Door
            } else {
                ConnectionKind::Stairs
            },
            position,
        })
        .collect()
}

/// A placed object as a graph object: in the room of the viewpoint that sees it in the most
/// views (the nearest on a tie).
fn object_of(
    placed: &PlacedObject,
    sighted: &SightedObject,
    graph: &NavGraph,
    viewpoint_room: &[usize],
    config: &ScanGraphConfig,
) -> Result<SsgObject> {
    let id: u32 = placed.id.parse().map_err(|_| {
        SceneError::Invalid(format!(
            "scan {}: object id {:?} is not a Matterport3D object index (a whole number)",
            graph.scan(),
            placed.id
        ))
    })?;
    let seen: Vec<(usize, usize)> = sighted
        .sightings
        .iter()
        .filter(|s| !s.views.is_empty())
        .filter_map(|s| Some((graph.index_of(&s.viewpoint)?, s.views.len())))
        .collect();
    let distance =
        |v: usize| crate::navgraph::distance(&graph.viewpoint(v).position, &placed.position);
    let room = seen
        .iter()
        .max_by(|a, b| a.1.cmp(&b.1).then(distance(b.0).total_cmp(&distance(a.0))))
        .map(|&(v, _)| viewpoint_room[v]);
    let r = config.object_radius;
    Ok(SsgObject {
        id,
        category: placed.category,
        confidence: match placed.confidence {
            Confidence::High => config.object_confidence.0,
            Confidence::Low => config.object_confidence.1,
        },
        room,
        obb: Obb::upright(placed.position, 0.0, [r, r, r]),
        name: Some(placed.name.clone()),
        seen_from: seen
            .iter()
            .map(|&(v, _)| graph.viewpoint(v).id.clone())
            .collect(),
    })
}
