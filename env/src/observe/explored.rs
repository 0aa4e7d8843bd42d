//! The pre-explored scene: SpatialNav's premise is that the agent explored the environment
//! before the episode, so a policy may plan over the whole scene graph and navigation graph,
//! not only the next step. [`ExploredScene`] is that knowledge for one scan, built once per
//! scan and shared by every observation in it (the `scene_graph` setting).
//!
//! It holds the navigation graph, the scene graph, and for every viewpoint its floor, its
//! room and the objects it saw:
//! - on a real Matterport3D scan, the objects whose boxes list the viewpoint
//!   ([`SsgObject::seen_from`](spatialnav_scenes::ssg::SsgObject::seen_from)), and rooms that
//!   were themselves guessed from those objects ([`ExploredScene::rooms_from_objects`]);
//! - on a scene with a mesh and its ground truth (procedural houses, datasets), the objects
//!   its rays hit within [`SEEN_RANGE`] ([`ExploredScene::with_sightings`]: REVERIE's rule, by
//!   which the synthetic episodes' goals are made), and rooms with outlines;
//! - on a predicted graph, whose objects are detections with ids of their own, the objects
//!   the graph places in the viewpoint's room within [`SEEN_RANGE`] (the room's walls stand
//!   for the line of sight).
//!
//! A predicted graph's object ids are its own, not the env's, so a REVERIE answer cannot be
//! one of them: [`ExploredScene::answer`] names a detection as the env's visible object it
//! is, the way a REVERIE agent points at a box and the env says which object is there. Only
//! the objects visible from where the agent stands can be named, and only through that call
//! does the ground truth reach a predicted scene.
//!
//! Nothing in it depends on the episode: no goal, no reference path.

use std::sync::Arc;

use spatialnav_scenes::ssg::Ssg;
use spatialnav_scenes::NavGraph;

/// On a scene with geometry, a viewpoint sees the objects of its room whose box lies within
/// this distance of its camera (REVERIE's visibility range).
pub const SEEN_RANGE: f64 = 3.0;

/// A detection names a visible object whose box lies within this distance (m) of the
/// detection's box centre: about a box's half width, so that a detection of the object beside
/// (the lamp on the nightstand) is not taken for it, while the centre of a box fitted to an
/// object's visible points still falls within reach of its true box.
pub const ANSWER_RANGE: f64 = 0.5;

/// One scan as explored before the episode.
#[derive(Debug, Clone)]
pub struct ExploredScene {
    /// The navigation graph (the simulator's).
    pub graph: Arc<NavGraph>,
    /// The scene graph (ground truth or predicted, as the setting says).
    pub ssg: Arc<Ssg>,
    /// For every viewpoint (graph index), the objects it saw: indices into `ssg.objects`,
    /// sorted.
    pub seen: Vec<Vec<usize>>,
    /// For every viewpoint, its floor in `ssg`.
    pub floor: Vec<usize>,
    /// For every viewpoint, its room in `ssg`, if it stands in one.
    pub room: Vec<Option<usize>>,
    /// Whether the rooms' types were guessed from the very objects in `seen` (a real scan's
    /// graph), so a policy should not count them as evidence of their own.
    pub rooms_from_objects: bool,
    /// Whether objects are known at all: false for a real scan without object boxes here,
    /// whose explored scene is its navigation graph alone.
    pub has_objects: bool,
    /// For a predicted graph, the ground truth whose objects the env's ids name (`None`: the
    /// graph's own ids are the env's). Private: it is read only by [`ExploredScene::answer`].
    truth: Option<Arc<Ssg>>,
}

impl PartialEq for ExploredScene {
    fn eq(&self, o: &Self) -> bool {
        self.graph.scan() == o.graph.scan()
            && self.ssg == o.ssg
            && self.seen == o.seen
            && self.floor == o.floor
            && self.room == o.room
            && self.rooms_from_objects == o.rooms_from_objects
            && self.has_objects == o.has_objects
            && self.truth == o.truth
    }
}

impl ExploredScene {
    /// The explored scene of a graph with rooms from geometry: each viewpoint sees the objects
    /// of its room within [`SEEN_RANGE`], or those that list it when the graph records
    /// sightings.
    pub fn new(graph: Arc<NavGraph>, ssg: Arc<Ssg>) -> Self {
        let sighted = ssg.objects.iter().any(|o| !o.seen_from.is_empty());
        let mut seen = vec![Vec::new(); graph.len()];
        let mut floor = Vec::with_capacity(graph.len());
        let mut room = Vec::with_capacity(graph.len());
        for (v, vp) in graph.viewpoints().iter().enumerate() {
            let at = ssg.locate(vp.position);
            floor.push(at.map_or(0, |l| l.floor));
            room.push(at.and_then(|l| l.room));
            if sighted {
                continue;
            }
            if let Some(r) = at.and_then(|l| l.room) {
                seen[v] = ssg
                    .objects_in(r)
                    .iter()
                    .copied()
                    .filter(|&i| ssg.objects[i].obb.distance_to(vp.position) <= SEEN_RANGE)
                    .collect();
            }
        }
        if sighted {
            for (i, o) in ssg.objects.iter().enumerate() {
                for id in &o.seen_from {
                    if let Some(v) = graph.index_of(id) {
                        seen[v].push(i);
                    }
                }
            }
        }
        for s in &mut seen {
            s.sort_unstable();
            s.dedup();
        }
        Self {
            graph,
            ssg,
            seen,
            floor,
            room,
            rooms_from_objects: false,
            has_objects: true,
            truth: None,
        }
    }

    /// The explored scene of a predicted graph whose detections are named, at STOP, as the
    /// objects of the ground truth `truth` (whose ids are the env's; see
    /// [`ExploredScene::answer`]).
    pub fn answered_by(mut self, truth: Arc<Ssg>) -> Self {
        self.truth = Some(truth);
        self
    }

    /// The env's id of object `i` of the graph (an index into `ssg.objects`), for a STOP that
    /// names it from where the env says the objects `visible` (ids) are visible.
    ///
    /// On a graph whose ids are the env's (ground truth), that is the object's own id. On a
    /// predicted graph, it is the visible object the detection is: among the visible objects
    /// whose box lies within [`ANSWER_RANGE`] of the detection's box centre, one of the
    /// detection's category if there is one, else any (the label may be wrong where the box
    /// is right), nearest first; `None` when no visible object is there, or `i` is no object.
    pub fn answer<'a>(
        &self,
        i: usize,
        visible: impl IntoIterator<Item = &'a str>,
    ) -> Option<String> {
        let detection = self.ssg.objects.get(i)?;
        let Some(truth) = &self.truth else {
            return Some(detection.id.to_string());
        };
        let at = detection.obb.center;
        visible
            .into_iter()
            .filter_map(|id| {
                let n = id.parse::<u32>().ok()?;
                let o = truth.objects.iter().find(|o| o.id == n)?;
                let d = o.obb.distance_to(at);
                (d <= ANSWER_RANGE).then_some((o.category != detection.category, d, n, id))
            })
            .min_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)))
            .map(|(_, _, _, id)| id.to_string())
    }

    /// The explored scene of a ground-truth graph whose viewpoints saw objects by line of
    /// sight during pre-exploration: `sightings[v]` holds the instance ids viewpoint `v`'s rays
    /// hit; those within [`SEEN_RANGE`] of its camera are what it saw (REVERIE's rule).
    pub fn with_sightings(mut self, sightings: &[Vec<(u32, usize)>]) -> Self {
        let index: std::collections::HashMap<u32, usize> = self
            .ssg
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| (o.id, i))
            .collect();
        for (v, hits) in sightings.iter().enumerate().take(self.seen.len()) {
            let camera = self.graph.viewpoint(v).position;
            let mut seen: Vec<usize> = hits
                .iter()
                .filter_map(|(id, _)| index.get(id).copied())
                .filter(|&i| self.ssg.objects[i].obb.distance_to(camera) <= SEEN_RANGE)
                .collect();
            seen.sort_unstable();
            seen.dedup();
            self.seen[v] = seen;
        }
        self
    }

    /// The explored scene of a real scan's graph, whose floors and rooms are known for every
    /// viewpoint and whose room types come from the objects seen; `has_objects` is false when
    /// the scan had no object boxes.
    pub fn of_scan(
        graph: Arc<NavGraph>,
        scan: &spatialnav_scenes::ssg::mp3d_scan::ScanGraph,
        has_objects: bool,
    ) -> Self {
        let mut out = Self::new(graph, Arc::new(scan.ssg.clone()));
        out.floor = scan.viewpoint_floor.clone();
        out.room = scan.viewpoint_room.iter().map(|&r| Some(r)).collect();
        out.rooms_from_objects = true;
        out.has_objects = has_objects;
        out
    }

    /// The scan.
    pub fn scan(&self) -> &str {
        self.graph.scan()
    }

    /// The objects viewpoint `v` saw.
    pub fn seen_at(&self, v: usize) -> impl Iterator<Item = &spatialnav_scenes::ssg::SsgObject> {
        self.seen
            .get(v)
            .into_iter()
            .flatten()
            .map(|&i| &self.ssg.objects[i])
    }
}
