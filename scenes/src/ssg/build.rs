//! The construction pipeline: point cloud → fused voxels → floors → objects → rooms (geometric
//! regions, then functional parts) → room types → containment and connections.
//!
//! Every stage is a trait object, so a user swaps in their own (a learned room segmenter,
//! SpatialLM's boxes, an MLLM room classifier) and keeps the rest.

use std::collections::HashMap;
use std::time::Instant;

use crate::category::Category;
use crate::error::{Result, SceneError};
use crate::geometry::polygon_contains;
use crate::pointcloud::PointCloud;
use crate::scene::Floor;

use super::floors::{FloorSegmenter, HistogramFloors};
use super::objects::{LabelClusters, ObjectDetector};
use super::open_plan::{FunctionalSplit, RegionSplitter};
use super::room_types::{NaiveBayesRooms, RoomClassifier, RoomEvidence};
use super::rooms::{FloorPlan, RoomSegmenter, WatershedRooms};
use super::scene_graph::{Connection, ConnectionKind, Ssg, SsgObject, SsgRoom};
use super::voxels::VoxelCloud;

/// The pipeline and its stages.
pub struct SsgBuilder {
    /// The voxel side of the fused cloud (0.05 m, as HOV-SG downsamples).
    pub voxel: f32,
    /// Floors.
    pub floors: Box<dyn FloorSegmenter>,
    /// Objects.
    pub objects: Box<dyn ObjectDetector>,
    /// Geometric regions per floor.
    pub rooms: Box<dyn RoomSegmenter>,
    /// Functional parts of large regions.
    pub splitter: Box<dyn RegionSplitter>,
    /// Room types.
    pub classifier: Box<dyn RoomClassifier>,
    /// Outline simplification tolerance in metres (0.08).
    pub outline_tolerance: f64,
    /// The least number of stairs voxels in two rooms on consecutive floors, one above the
    /// other, for a stairs connection between them (30).
    pub stairs_voxels: usize,
}

impl Default for SsgBuilder {
    fn default() -> Self {
        let model = NaiveBayesRooms::default_model().clone();
        Self {
            voxel: 0.05,
            floors: Box::new(HistogramFloors::default()),
            objects: Box::new(LabelClusters::default()),
            rooms: Box::new(WatershedRooms::default()),
            splitter: Box::new(FunctionalSplit::new(model.clone())),
            classifier: Box::new(model),
            outline_tolerance: 0.08,
            stairs_voxels: 30,
        }
    }
}

/// Seconds spent in each stage of one build.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BuildTiming {
    /// Voxel fusion.
    pub fuse_s: f64,
    /// Floors.
    pub floors_s: f64,
    /// Objects.
    pub objects_s: f64,
    /// Regions, outlines and splits.
    pub rooms_s: f64,
    /// Room types, containment and connections.
    pub types_s: f64,
    /// The whole build.
    pub total_s: f64,
}

impl SsgBuilder {
    /// Builds the scene graph of a cloud; `viewpoints` are camera positions (used to show a
    /// room classifier where images of each room can be taken; may be empty).
    pub fn build(&self, scene: &str, cloud: &PointCloud, viewpoints: &[[f64; 3]]) -> Result<Ssg> {
        self.build_timed(scene, cloud, viewpoints).map(|(s, _)| s)
    }

    /// [`SsgBuilder::build`] with the time of each stage.
    pub fn build_timed(
        &self,
        scene: &str,
        cloud: &PointCloud,
        viewpoints: &[[f64; 3]],
    ) -> Result<(Ssg, BuildTiming)> {
        let t0 = Instant::now();
        let mut timing = BuildTiming::default();
        let lap = |slot: &mut f64, since: &mut Instant| {
            let now = Instant::now();
            *slot = (now - *since).as_secs_f64();
            *since = now;
        };
        let mut t = t0;
        let voxels = VoxelCloud::fuse(cloud, self.voxel)?;
        lap(&mut timing.fuse_s, &mut t);
        let floors = self.floors.floors(&voxels)?;
        if floors.is_empty() {
            return Err(SceneError::Config(
                "floors: the floor stage found no floor".into(),
            ));
        }
        lap(&mut timing.floors_s, &mut t);
        let mut objects = self.objects.detect(&voxels)?;
        lap(&mut timing.objects_s, &mut t);

        // Surfaces up to the next walking surface belong to the storey below (its ceiling,
        // its ceiling lights); `Ssg::locate` is more lenient below a floor, for query points.
        let floor_of = |z: f64| -> usize {
            floors
                .iter()
                .position(|f| z < f.z_max)
                .unwrap_or(floors.len() - 1)
        };
        let object_floor: Vec<usize> = objects.iter().map(|o| floor_of(o.obb.center[2])).collect();
        let mut rooms: Vec<SsgRoom> = Vec::new();
        let mut connections: Vec<Connection> = Vec::new();
        // Per floor: the plan and, per region, the rooms it became.
        let mut plans: Vec<(FloorPlan, Vec<Vec<usize>>)> = Vec::new();
        for floor in &floors {
            let plan = self.rooms.segment(&voxels, floor)?;
            let mut parts_of_region = Vec::with_capacity(plan.regions);
            for r in 0..plan.regions {
                let Some(outline) = plan.outline(r, self.outline_tolerance) else {
                    parts_of_region.push(Vec::new());
                    continue;
                };
                let inside: Vec<&SsgObject> = objects
                    .iter()
                    .zip(&object_floor)
                    .filter(|(o, &f)| {
                        f == floor.index
                            && polygon_contains(&outline, [o.obb.center[0], o.obb.center[1]])
                    })
                    .map(|(o, _)| o)
                    .collect();
                let parts = self.splitter.split(&outline, &inside);
                let first = rooms.len();
                for part in parts {
                    if part.len() >= 3 {
                        rooms.push(SsgRoom::new(
                            rooms.len(),
                            floor.index,
                            crate::category::RoomType::OtherRoom,
                            0.0,
                            part,
                        ));
                    }
                }
                let ids: Vec<usize> = (first..rooms.len()).collect();
                for (x, &a) in ids.iter().enumerate() {
                    for &b in &ids[x + 1..] {
                        if shares_edge(&rooms[a].polygon, &rooms[b].polygon) {
                            let (ca, cb) = (rooms[a].centroid, rooms[b].centroid);
                            connections.push(Connection {
                                rooms: [a, b],
                                kind: ConnectionKind::Open,
                                position: [(ca[0] + cb[0]) / 2.0, (ca[1] + cb[1]) / 2.0],
                            });
                        }
                    }
                }
                parts_of_region.push(ids);
            }
            plans.push((plan, parts_of_region));
        }
        lap(&mut timing.rooms_s, &mut t);

        // Containment: objects into rooms.
        let room_at = |floor: usize, p: [f64; 2]| -> Option<usize> {
            rooms
                .iter()
                .find(|r| r.floor == floor && polygon_contains(&r.polygon, p))
                .map(|r| r.id)
        };
        for (o, &f) in objects.iter_mut().zip(&object_floor) {
            o.room = room_at(f, [o.obb.center[0], o.obb.center[1]]);
        }
        // Voxels into rooms, through each floor's raster.
        let mut room_voxels: Vec<Vec<usize>> = vec![Vec::new(); rooms.len()];
        let mut stairs_count = vec![0usize; rooms.len()];
        for (i, p) in voxels.positions.iter().enumerate() {
            let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
            let f = floor_of(z);
            let (plan, parts) = &plans[f];
            let Some(k) = plan.grid.cell_of(x, y) else {
                continue;
            };
            let l = plan.labels[k];
            if l == 0 {
                continue;
            }
            let ids = &parts[l as usize - 1];
            let room = match ids.len() {
                0 => continue,
                1 => ids[0],
                _ => match ids
                    .iter()
                    .copied()
                    .find(|&r| polygon_contains(&rooms[r].polygon, [x, y]))
                {
                    Some(r) => r,
                    None => continue,
                },
            };
            room_voxels[room].push(i);
            if voxels.labels[i] == Category::STAIRS {
                stairs_count[room] += 1;
            }
        }
        // Doors: doorway cells touching two rooms of a floor.
        for (plan, parts) in &plans {
            connections.extend(doors(plan, parts, &rooms));
        }
        // Stairs: stairs voxels in rooms stacked on consecutive floors.
        for a in 0..rooms.len() {
            for b in 0..rooms.len() {
                let (ra, rb) = (&rooms[a], &rooms[b]);
                if rb.floor == ra.floor + 1
                    && stairs_count[a] >= self.stairs_voxels
                    && stairs_count[b] >= self.stairs_voxels
                    && (polygon_contains(&ra.polygon, rb.centroid)
                        || polygon_contains(&rb.polygon, ra.centroid))
                {
                    connections.push(Connection {
                        rooms: [a, b],
                        kind: ConnectionKind::Stairs,
                        position: ra.centroid,
                    });
                }
            }
        }
        // Room types.
        let mut objects_of: Vec<Vec<usize>> = vec![Vec::new(); rooms.len()];
        for (i, o) in objects.iter().enumerate() {
            if let Some(r) = o.room {
                objects_of[r].push(i);
            }
        }
        let mut typed = Vec::with_capacity(rooms.len());
        for (r, room) in rooms.iter().enumerate() {
            let floor: &Floor = &floors[room.floor];
            let evidence = RoomEvidence {
                floor,
                polygon: &room.polygon,
                area: room.area,
                objects: objects_of[r].iter().map(|&i| &objects[i]).collect(),
                cloud: &voxels,
                points: std::mem::take(&mut room_voxels[r]),
                viewpoints: viewpoints
                    .iter()
                    .copied()
                    .filter(|v| {
                        floor_of(v[2]) == room.floor
                            && polygon_contains(&room.polygon, [v[0], v[1]])
                    })
                    .collect(),
            };
            typed.push(self.classifier.classify(&evidence)?);
        }
        for (room, (t, p)) in rooms.iter_mut().zip(typed) {
            room.room_type = t;
            room.type_confidence = p;
        }
        connections.sort_by(|a, b| {
            a.rooms
                .cmp(&b.rooms)
                .then((a.kind as u8).cmp(&(b.kind as u8)))
        });
        connections.dedup_by(|a, b| a.rooms == b.rooms && a.kind == b.kind);
        lap(&mut timing.types_s, &mut t);
        timing.total_s = t0.elapsed().as_secs_f64();
        let ssg = Ssg::new(scene, floors, rooms, objects, connections);
        Ok((ssg, timing))
    }
}

/// Whether two outlines share a stretch of boundary (some edge of one lies along an edge of
/// the other, within 1 cm, for at least 0.3 m).
fn shares_edge(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    let n = a.len();
    (0..n).any(|i| {
        let (p, q) = (a[i], a[(i + 1) % n]);
        let len = (q[0] - p[0]).hypot(q[1] - p[1]);
        let samples = (len / 0.05).ceil().max(1.0) as usize;
        let on = (0..=samples)
            .filter(|&s| {
                let t = s as f64 / samples as f64;
                let x = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
                let m = b.len();
                (0..m).any(|j| {
                    crate::geometry::point_segment_distance(x, b[j], b[(j + 1) % m]) < 0.01
                })
            })
            .count();
        on as f64 * len / samples as f64 >= 0.3
    })
}

/// Door connections of one floor: each 8-connected group of doorway cells that lies within
/// two cells of two different rooms joins the rooms nearest its middle.
fn doors(plan: &FloorPlan, parts: &[Vec<usize>], rooms: &[SsgRoom]) -> Vec<Connection> {
    let g = &plan.grid;
    let (w, h) = (g.width, g.height);
    let mut seen = vec![false; plan.doorways.len()];
    let mut out = Vec::new();
    for s in 0..plan.doorways.len() {
        if !plan.doorways[s] || seen[s] {
            continue;
        }
        seen[s] = true;
        let mut stack = vec![s];
        let mut cells = Vec::new();
        while let Some(k) = stack.pop() {
            cells.push(k);
            let (i, j) = ((k % w) as isize, (k / w) as isize);
            for dj in -1..=1 {
                for di in -1..=1 {
                    let (ni, nj) = (i + di, j + dj);
                    if ni >= 0 && nj >= 0 && (ni as usize) < w && (nj as usize) < h {
                        let nk = nj as usize * w + ni as usize;
                        if plan.doorways[nk] && !seen[nk] {
                            seen[nk] = true;
                            stack.push(nk);
                        }
                    }
                }
            }
        }
        if cells.len() < 4 {
            continue;
        }
        let mut touching: HashMap<u32, usize> = HashMap::new();
        for &k in &cells {
            let (i, j) = ((k % w) as isize, (k / w) as isize);
            for dj in -2..=2isize {
                for di in -2..=2isize {
                    let (ni, nj) = (i + di, j + dj);
                    if ni >= 0 && nj >= 0 && (ni as usize) < w && (nj as usize) < h {
                        let l = plan.labels[nj as usize * w + ni as usize];
                        if l != 0 {
                            *touching.entry(l).or_default() += 1;
                        }
                    }
                }
            }
        }
        let mut regions: Vec<(u32, usize)> = touching.into_iter().collect();
        regions.sort_by_key(|&(l, c)| (std::cmp::Reverse(c), l));
        if regions.len() < 2 {
            continue;
        }
        let centre = {
            let pts: Vec<[f64; 2]> = cells.iter().map(|&k| g.center(k)).collect();
            let n = pts.len() as f64;
            [
                pts.iter().map(|p| p[0]).sum::<f64>() / n,
                pts.iter().map(|p| p[1]).sum::<f64>() / n,
            ]
        };
        let nearest = |l: u32| -> Option<usize> {
            parts[l as usize - 1].iter().copied().min_by(|&a, &b| {
                rooms[a]
                    .distance_xy(centre)
                    .total_cmp(&rooms[b].distance_xy(centre))
            })
        };
        if let (Some(a), Some(b)) = (nearest(regions[0].0), nearest(regions[1].0)) {
            if a != b {
                out.push(Connection {
                    rooms: [a.min(b), a.max(b)],
                    kind: ConnectionKind::Door,
                    position: centre,
                });
            }
        }
    }
    out
}
