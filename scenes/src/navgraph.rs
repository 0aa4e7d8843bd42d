//! Navigation graphs in the Matterport3D connectivity format.
//!
//! A graph is read exactly as the official R2R evaluator (`load_nav_graphs`) reads it: the nodes
//! are the `included` viewpoints, the edges are the `unobstructed` pairs between included
//! viewpoints, and an edge weighs the 3-D distance between the two pose translations (indices
//! 3, 7 and 11 of the row-major 4×4 camera-to-world pose). Included viewpoints without any edge
//! stay in the graph as isolated nodes (the official evaluator drops them and then fails with a
//! `KeyError` on any query that names them; here their distance to every other node is
//! infinite).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use rayon::prelude::*;
use serde_json::Value;

use crate::data_dir::first_existing;
use crate::error::{Result, SceneError};

/// One navigable place of a graph: a Matterport3D panorama location.
#[derive(Debug, Clone, PartialEq)]
pub struct Viewpoint {
    /// The viewpoint id (`image_id` in the connectivity file).
    pub id: String,
    /// The camera position in the world frame (z up, metres).
    pub position: [f64; 3],
    /// The camera height above the floor, when the file gives it.
    pub height: Option<f64>,
}

/// An edge leaving a viewpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// The index of the viewpoint it leads to.
    pub to: usize,
    /// Its length: the 3-D distance between the two camera positions.
    pub length: f64,
    /// The absolute heading of the direction travelled, in radians in `[-π, π]` (0 = +y,
    /// clockwise seen from above positive, as MatterSim measures it).
    pub heading: f64,
    /// The elevation of the direction travelled, in radians (positive up).
    pub elevation: f64,
}

/// The heading (0 = +y, clockwise positive) and elevation (up positive) of the direction from
/// `a` to `b`.
pub fn direction(a: &[f64; 3], b: &[f64; 3]) -> (f64, f64) {
    let (dx, dy, dz) = (b[0] - a[0], b[1] - a[1], b[2] - a[2]);
    (dx.atan2(dy), dz.atan2(dx.hypot(dy)))
}

/// All-pairs shortest paths over a graph, computed once.
#[derive(Debug, Clone)]
struct ShortestPaths {
    n: usize,
    /// `dist[s * n + t]`: shortest distance from s to t (infinite when unreachable).
    dist: Vec<f64>,
    /// `prev[s * n + t]`: the node before t on the shortest path from s (`u32::MAX` when none).
    prev: Vec<u32>,
}

/// The navigation graph of one scan.
#[derive(Debug)]
pub struct NavGraph {
    scan: String,
    viewpoints: Vec<Viewpoint>,
    index: HashMap<String, usize>,
    neighbours: Vec<Vec<Edge>>,
    /// Per viewpoint, the rotation of its camera-to-world pose, row-major (what MatterSim
    /// turns a viewpoint's skybox by); the identity unless the file or the caller gives one.
    rotations: Vec<[f64; 9]>,
    paths: OnceLock<ShortestPaths>,
}

/// The identity rotation, row-major.
pub const IDENTITY_ROTATION: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

/// 3-D Euclidean distance, written as the official evaluator writes it.
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl NavGraph {
    /// Builds a graph from viewpoints and undirected edges given as index pairs.
    ///
    /// Edge lengths are the distances between the viewpoints' positions. Duplicate edges are
    /// merged; self-loops are dropped.
    pub fn new(
        scan: impl Into<String>,
        viewpoints: Vec<Viewpoint>,
        edges: &[(usize, usize)],
    ) -> Self {
        let index = viewpoints
            .iter()
            .enumerate()
            .map(|(i, v)| (v.id.clone(), i))
            .collect();
        let mut neighbours: Vec<Vec<Edge>> = vec![Vec::new(); viewpoints.len()];
        for &(a, b) in edges {
            if a == b || neighbours[a].iter().any(|e| e.to == b) {
                continue;
            }
            let (pa, pb) = (&viewpoints[a].position, &viewpoints[b].position);
            let length = distance(pa, pb);
            let (heading, elevation) = direction(pa, pb);
            neighbours[a].push(Edge {
                to: b,
                length,
                heading,
                elevation,
            });
            let (heading, elevation) = direction(pb, pa);
            neighbours[b].push(Edge {
                to: a,
                length,
                heading,
                elevation,
            });
        }
        Self {
            scan: scan.into(),
            rotations: vec![IDENTITY_ROTATION; viewpoints.len()],
            viewpoints,
            index,
            neighbours,
            paths: OnceLock::new(),
        }
    }

    /// The graph in the Matterport3D connectivity format: one record per viewpoint with
    /// `image_id`, a camera-to-world `pose` ([`Self::camera_rotation`], the position as
    /// translation),
    /// `included`, `visible` and `unobstructed` (both the edges) and `height`.
    pub fn to_connectivity_json(&self) -> Value {
        let n = self.viewpoints.len();
        let records: Vec<Value> = self
            .viewpoints
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let mut adjacent = vec![false; n];
                for e in &self.neighbours[i] {
                    adjacent[e.to] = true;
                }
                let [x, y, z] = v.position;
                let r = &self.rotations[i];
                let pose = [
                    r[0], r[1], r[2], x, r[3], r[4], r[5], y, r[6], r[7], r[8], z, 0.0, 0.0, 0.0,
                    1.0,
                ];
                serde_json::json!({
                    "image_id": v.id,
                    "pose": pose,
                    "included": true,
                    "visible": adjacent,
                    "unobstructed": adjacent,
                    "height": v.height.unwrap_or(1.5),
                })
            })
            .collect();
        Value::Array(records)
    }

    /// Writes the graph as `<dir>/<scan>_connectivity.json`.
    pub fn write_connectivity_file(&self, dir: &Path) -> Result<PathBuf> {
        std::fs::create_dir_all(dir).map_err(|source| SceneError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let path = connectivity_file(dir, &self.scan);
        let text = serde_json::to_string(&self.to_connectivity_json()).map_err(|source| {
            SceneError::Json {
                path: path.clone(),
                source,
            }
        })?;
        std::fs::write(&path, text).map_err(|source| SceneError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(path)
    }

    /// Reads a Matterport3D `<scan>_connectivity.json` file.
    pub fn from_connectivity_file(scan: impl Into<String>, path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_connectivity_json(scan, &text, path)
    }

    /// Parses the text of a connectivity file; `path` is only used in error messages.
    pub fn from_connectivity_json(
        scan: impl Into<String>,
        text: &str,
        path: &Path,
    ) -> Result<Self> {
        let value: Value = serde_json::from_str(text).map_err(|source| SceneError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        let records = parse_connectivity(&value, path)?;
        let n = records.len();
        let mut old_to_new = vec![usize::MAX; n];
        let mut viewpoints = Vec::new();
        let mut rotations = Vec::new();
        for (i, r) in records.iter().enumerate() {
            if r.included {
                old_to_new[i] = viewpoints.len();
                viewpoints.push(Viewpoint {
                    id: r.id.clone(),
                    position: r.position,
                    height: r.height,
                });
                rotations.push(r.rotation);
            }
        }
        let mut edges = Vec::new();
        for (i, r) in records.iter().enumerate() {
            for (j, &open) in r.unobstructed.iter().enumerate() {
                if !open {
                    continue;
                }
                if !records[j].unobstructed[i] {
                    return Err(format_error(
                        path,
                        i,
                        &r.id,
                        format!(
                            "unobstructed[{j}] is true but record {j} ({}) has unobstructed[{i}] false: the graph must be undirected",
                            records[j].id
                        ),
                    ));
                }
                if r.included && records[j].included && i < j {
                    edges.push((old_to_new[i], old_to_new[j]));
                }
            }
        }
        let mut seen = HashMap::new();
        for (i, v) in viewpoints.iter().enumerate() {
            if let Some(first) = seen.insert(v.id.clone(), i) {
                return Err(format_error(
                    path,
                    i,
                    &v.id,
                    format!("image_id is repeated (first at included viewpoint {first})"),
                ));
            }
        }
        let mut graph = Self::new(scan, viewpoints, &edges);
        graph.set_camera_rotations(rotations);
        Ok(graph)
    }

    /// Sets the camera rotations (row-major, one per viewpoint in index order); a list of
    /// another length leaves them as they were.
    pub fn set_camera_rotations(&mut self, rotations: Vec<[f64; 9]>) {
        if rotations.len() == self.viewpoints.len() {
            self.rotations = rotations;
        }
    }

    /// The rotation of viewpoint `index`'s camera-to-world pose, row-major: the upper-left
    /// 3×3 of the connectivity file's `pose`.
    pub fn camera_rotation(&self, index: usize) -> [f64; 9] {
        self.rotations[index]
    }

    /// The scan id.
    pub fn scan(&self) -> &str {
        &self.scan
    }

    /// The number of viewpoints.
    pub fn len(&self) -> usize {
        self.viewpoints.len()
    }

    /// Whether the graph has no viewpoint.
    pub fn is_empty(&self) -> bool {
        self.viewpoints.is_empty()
    }

    /// All viewpoints, in file order.
    pub fn viewpoints(&self) -> &[Viewpoint] {
        &self.viewpoints
    }

    /// The camera positions of all viewpoints, in index order.
    pub fn positions(&self) -> Vec<[f64; 3]> {
        self.viewpoints.iter().map(|v| v.position).collect()
    }

    /// The viewpoint at an index.
    pub fn viewpoint(&self, index: usize) -> &Viewpoint {
        &self.viewpoints[index]
    }

    /// The index of a viewpoint id, if it is an included viewpoint of this graph.
    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.index.get(id).copied()
    }

    /// The index of a viewpoint id, or an error that names the scan and the id.
    pub fn require(&self, id: &str) -> Result<usize> {
        self.index_of(id)
            .ok_or_else(|| SceneError::UnknownViewpoint {
                scan: self.scan.clone(),
                viewpoint: id.to_string(),
            })
    }

    /// The edges leaving a viewpoint, in file order.
    pub fn neighbours(&self, index: usize) -> &[Edge] {
        &self.neighbours[index]
    }

    /// Whether two viewpoints are joined by an edge.
    pub fn is_edge(&self, a: usize, b: usize) -> bool {
        self.neighbours[a].iter().any(|e| e.to == b)
    }

    /// The number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.neighbours.iter().map(Vec::len).sum::<usize>() / 2
    }

    /// The largest number of edges at one viewpoint.
    pub fn max_degree(&self) -> usize {
        self.neighbours.iter().map(Vec::len).max().unwrap_or(0)
    }

    fn paths(&self) -> &ShortestPaths {
        self.paths.get_or_init(|| self.all_pairs())
    }

    /// Forces the all-pairs shortest paths to be computed now (they are otherwise computed on
    /// the first distance query).
    pub fn precompute(&self) {
        self.paths();
    }

    /// The shortest-path distance between two viewpoints (infinite when unreachable).
    pub fn shortest_distance(&self, from: usize, to: usize) -> f64 {
        let p = self.paths();
        p.dist[from * p.n + to]
    }

    /// The viewpoints of a shortest path from `from` to `to`, both included; `None` when `to`
    /// cannot be reached.
    pub fn shortest_path(&self, from: usize, to: usize) -> Option<Vec<usize>> {
        let p = self.paths();
        if !p.dist[from * p.n + to].is_finite() {
            return None;
        }
        let mut path = vec![to];
        let mut cur = to;
        while cur != from {
            cur = p.prev[from * p.n + cur] as usize;
            path.push(cur);
        }
        path.reverse();
        Some(path)
    }

    /// The first step of a shortest path from `from` to `to`: `None` when already there or
    /// when `to` cannot be reached.
    pub fn next_hop(&self, from: usize, to: usize) -> Option<usize> {
        if from == to {
            return None;
        }
        let p = self.paths();
        if !p.dist[to * p.n + from].is_finite() {
            return None;
        }
        // The graph is undirected: the node before `from` on the path from `to` is the first
        // step of a shortest path from `from` to `to`.
        Some(p.prev[to * p.n + from] as usize)
    }

    /// Dijkstra from every node, summing lengths in path order as networkx does so that the
    /// distances agree with the official evaluator's to the last bits.
    fn all_pairs(&self) -> ShortestPaths {
        let n = self.viewpoints.len();
        let mut dist = vec![f64::INFINITY; n * n];
        let mut prev = vec![u32::MAX; n * n];
        crate::worker_pool::install(|| {
            dist.par_chunks_mut(n.max(1))
                .zip(prev.par_chunks_mut(n.max(1)))
                .enumerate()
                .for_each(|(s, (d, p))| self.dijkstra(s, d, p))
        });
        ShortestPaths { n, dist, prev }
    }

    fn dijkstra(&self, source: usize, dist: &mut [f64], prev: &mut [u32]) {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        /// A distance ordered by `total_cmp`, so it can key the heap.
        #[derive(PartialEq)]
        struct Key(f64);
        impl Eq for Key {}
        impl PartialOrd for Key {
            fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
                Some(self.cmp(other))
            }
        }
        impl Ord for Key {
            fn cmp(&self, other: &Self) -> std::cmp::Ordering {
                self.0.total_cmp(&other.0)
            }
        }
        let mut done = vec![false; dist.len()];
        let mut heap = BinaryHeap::new();
        dist[source] = 0.0;
        heap.push(Reverse((Key(0.0), source)));
        while let Some(Reverse((Key(d), u))) = heap.pop() {
            if done[u] {
                continue;
            }
            done[u] = true;
            for e in &self.neighbours[u] {
                let nd = d + e.length;
                if nd < dist[e.to] {
                    dist[e.to] = nd;
                    prev[e.to] = u as u32;
                    heap.push(Reverse((Key(nd), e.to)));
                }
            }
        }
    }
}

struct ConnectivityRecord {
    id: String,
    position: [f64; 3],
    rotation: [f64; 9],
    height: Option<f64>,
    included: bool,
    unobstructed: Vec<bool>,
}

fn format_error(path: &Path, i: usize, id: &str, message: String) -> SceneError {
    SceneError::Format {
        path: path.to_path_buf(),
        record: if id.is_empty() {
            format!("record {i}")
        } else {
            format!("record {i} (image_id {id})")
        },
        message,
    }
}

fn parse_connectivity(value: &Value, path: &Path) -> Result<Vec<ConnectivityRecord>> {
    let items = value.as_array().ok_or_else(|| SceneError::Format {
        path: path.to_path_buf(),
        record: "top level".into(),
        message: "expected a JSON array of viewpoint records".into(),
    })?;
    let n = items.len();
    let mut records = Vec::with_capacity(n);
    for (i, item) in items.iter().enumerate() {
        let err = |id: &str, message: String| format_error(path, i, id, message);
        let obj = item.as_object().ok_or_else(|| {
            err(
                "",
                "expected an object with image_id, pose, included, unobstructed".into(),
            )
        })?;
        let id = match obj.get("image_id") {
            Some(Value::String(s)) => s.clone(),
            Some(_) => return Err(err("", "field image_id: expected a string".into())),
            None => return Err(err("", "missing field image_id".into())),
        };
        let pose = match obj.get("pose") {
            Some(Value::Array(p)) => p,
            Some(_) => {
                return Err(err(
                    &id,
                    "field pose: expected an array of 16 numbers".into(),
                ))
            }
            None => return Err(err(&id, "missing field pose".into())),
        };
        if pose.len() != 16 {
            return Err(err(
                &id,
                format!(
                    "field pose: expected 16 numbers (a row-major 4x4 matrix), found {}",
                    pose.len()
                ),
            ));
        }
        let mut m = [0.0; 16];
        for (k, v) in pose.iter().enumerate() {
            m[k] = v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                err(
                    &id,
                    format!("field pose[{k}]: expected a finite number, found {v}"),
                )
            })?;
        }
        let included = match obj.get("included") {
            Some(Value::Bool(b)) => *b,
            Some(_) => return Err(err(&id, "field included: expected true or false".into())),
            None => return Err(err(&id, "missing field included".into())),
        };
        let bools = |field: &str| -> Result<Option<Vec<bool>>> {
            match obj.get(field) {
                None => Ok(None),
                Some(Value::Array(a)) => {
                    if a.len() != n {
                        return Err(err(
                            &id,
                            format!("field {field}: expected {n} entries (one per record of the file), found {}", a.len()),
                        ));
                    }
                    a.iter()
                        .enumerate()
                        .map(|(k, v)| {
                            v.as_bool().ok_or_else(|| {
                                err(
                                    &id,
                                    format!(
                                        "field {field}[{k}]: expected true or false, found {v}"
                                    ),
                                )
                            })
                        })
                        .collect::<Result<Vec<_>>>()
                        .map(Some)
                }
                Some(_) => Err(err(
                    &id,
                    format!("field {field}: expected an array of booleans"),
                )),
            }
        };
        let unobstructed =
            bools("unobstructed")?.ok_or_else(|| err(&id, "missing field unobstructed".into()))?;
        bools("visible")?;
        let height =
            match obj.get("height") {
                None | Some(Value::Null) => None,
                Some(v) => Some(v.as_f64().ok_or_else(|| {
                    err(&id, format!("field height: expected a number, found {v}"))
                })?),
            };
        records.push(ConnectivityRecord {
            id,
            position: [m[3], m[7], m[11]],
            rotation: [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]],
            height,
            included,
            unobstructed,
        });
    }
    Ok(records)
}

/// The navigation graphs of a dataset's scans, read lazily from a connectivity folder and kept.
#[derive(Debug)]
pub struct NavGraphSet {
    dir: PathBuf,
    graphs: Mutex<HashMap<String, Arc<NavGraph>>>,
}

/// The suffix of a connectivity file's name after the scan id, as Matterport3DSimulator names
/// them.
pub const CONNECTIVITY_SUFFIX: &str = "_connectivity.json";

/// The connectivity file of `scan` in the folder `dir`: `<dir>/<scan>_connectivity.json`.
pub fn connectivity_file(dir: &Path, scan: &str) -> PathBuf {
    dir.join(format!("{scan}{CONNECTIVITY_SUFFIX}"))
}

impl NavGraphSet {
    /// Graphs read from a folder of `<scan>_connectivity.json` files.
    pub fn new(connectivity_dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: connectivity_dir.into(),
            graphs: Mutex::new(HashMap::new()),
        }
    }

    /// Graphs of a data directory: its `mp3d/connectivity` (or `connectivity`) folder.
    pub fn in_data_dir(data_dir: &Path) -> Self {
        Self::new(first_existing(
            data_dir,
            &["mp3d/connectivity".into(), "connectivity".into()],
        ))
    }

    /// The connectivity folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path of a scan's connectivity file.
    pub fn file_of(&self, scan: &str) -> PathBuf {
        connectivity_file(&self.dir, scan)
    }

    /// The graph of a scan, read on first use.
    pub fn get(&self, scan: &str) -> Result<Arc<NavGraph>> {
        if let Some(g) = self.graphs.lock().expect("graph cache poisoned").get(scan) {
            return Ok(g.clone());
        }
        let path = self.file_of(scan);
        if !path.exists() {
            return Err(SceneError::UnknownScan {
                scan: scan.to_string(),
                path,
            });
        }
        let graph = Arc::new(NavGraph::from_connectivity_file(scan, &path)?);
        let mut cache = self.graphs.lock().expect("graph cache poisoned");
        Ok(cache.entry(scan.to_string()).or_insert(graph).clone())
    }

    /// Adds a graph built elsewhere (for example a procedural house) under its scan id.
    pub fn insert(&self, graph: impl Into<Arc<NavGraph>>) -> Arc<NavGraph> {
        let graph = graph.into();
        self.graphs
            .lock()
            .expect("graph cache poisoned")
            .insert(graph.scan().to_string(), graph.clone());
        graph
    }

    /// The scan ids that have a connectivity file in the folder, sorted.
    pub fn available_scans(&self) -> Result<Vec<String>> {
        let entries = std::fs::read_dir(&self.dir).map_err(|source| SceneError::Io {
            path: self.dir.clone(),
            source,
        })?;
        let mut scans: Vec<String> = entries
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                e.file_name()
                    .to_str()
                    .and_then(|n| n.strip_suffix(CONNECTIVITY_SUFFIX))
                    .map(str::to_string)
            })
            .collect();
        scans.sort();
        Ok(scans)
    }

    /// Reads the given scans in parallel, with their shortest paths, and keeps them.
    pub fn load(&self, scans: &[String]) -> Result<Vec<Arc<NavGraph>>> {
        crate::worker_pool::install(|| {
            scans
                .par_iter()
                .map(|s| {
                    let g = self.get(s)?;
                    g.precompute();
                    Ok(g)
                })
                .collect()
        })
    }

    /// Reads every scan of the folder, with its shortest paths.
    pub fn load_all(&self) -> Result<Vec<Arc<NavGraph>>> {
        self.load(&self.available_scans()?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_graph() -> NavGraph {
        let vps = (0..4)
            .map(|i| Viewpoint {
                id: format!("v{i}"),
                position: [i as f64, 0.0, 0.0],
                height: None,
            })
            .collect();
        NavGraph::new("line", vps, &[(0, 1), (1, 2), (2, 3), (0, 1)])
    }

    #[test]
    fn shortest_paths_on_a_line() {
        let g = line_graph();
        assert_eq!(g.edge_count(), 3);
        assert_eq!(g.shortest_distance(0, 3), 3.0);
        assert_eq!(g.shortest_path(0, 3), Some(vec![0, 1, 2, 3]));
        assert_eq!(g.next_hop(3, 0), Some(2));
        assert_eq!(g.next_hop(2, 2), None);
    }

    #[test]
    fn isolated_viewpoints_are_unreachable() {
        let vps = (0..3)
            .map(|i| Viewpoint {
                id: format!("v{i}"),
                position: [i as f64, 0.0, 0.0],
                height: None,
            })
            .collect();
        let g = NavGraph::new("iso", vps, &[(0, 1)]);
        assert!(g.shortest_distance(0, 2).is_infinite());
        assert_eq!(g.shortest_path(0, 2), None);
        assert_eq!(g.next_hop(0, 2), None);
    }
    #[test]
    fn camera_rotations_survive_a_connectivity_round_trip() {
        // A Matterport3D-like pose: camera y down, camera z along −y.
        let turned = [-1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, -1.0, 0.0];
        let mut g = line_graph();
        g.set_camera_rotations(vec![turned; 4]);
        let text = g.to_connectivity_json().to_string();
        let back = NavGraph::from_connectivity_json("line", &text, Path::new("line.json")).unwrap();
        assert_eq!(back.camera_rotation(2), turned);
        assert_eq!(back.viewpoint(2).position, [2.0, 0.0, 0.0]);
        assert_eq!(line_graph().camera_rotation(0), IDENTITY_ROTATION);
    }

    #[test]
    fn malformed_connectivity_names_the_record_and_field() {
        let p = Path::new("x_connectivity.json");
        let short_pose =
            r#"[{"image_id":"a","pose":[1,2,3],"included":true,"unobstructed":[false]}]"#;
        let e = NavGraph::from_connectivity_json("x", short_pose, p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("record 0 (image_id a)") && e.contains("16 numbers"),
            "{e}"
        );
        let bad_adj = r#"[{"image_id":"a","pose":[1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1],"included":true,"unobstructed":[false,true]}]"#;
        let e = NavGraph::from_connectivity_json("x", bad_adj, p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unobstructed") && e.contains("expected 1 entries"),
            "{e}"
        );
        let e = NavGraph::from_connectivity_json("x", "{", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not valid JSON"), "{e}");
        let e = NavGraph::from_connectivity_json("x", r#"[{"pose":[]}]"#, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing field image_id"), "{e}");
    }
}
