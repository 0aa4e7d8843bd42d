//! A continuous split ready to simulate: its episodes (VLN-CE's form, world frame), their
//! dense ground truth, and each scene's collision world and navigable grid, built once.
//!
//! The built-in split (`SpatialNav/Synthetic-R2R-CE-v0`, `-RxR-CE-v0`) is the built-in
//! procedural houses' R2R (or RxR) episodes carried into continuous space, and so are a
//! generated dataset's: the start and the goal are the floor under the first and last
//! viewpoints of the discrete path, the reference path the floor under each of its
//! viewpoints, the heading the same. The dense ground truth is what VLN-CE's comes from, a
//! shortest-path follower: the oracle walked from the start, its positions as they change. A
//! start where the capsule does not fit (on a stair tread narrower than it) is lifted onto the
//! step's nosing, as a navmesh's ramp over the steps would place it; an episode the oracle
//! cannot bring within the success distance is left out, and counted.

use std::collections::BTreeMap;
use std::sync::Arc;

use rayon::prelude::*;
use spatialnav_scenes::house::{self, HouseConfig};

use super::motion::AgentConfig;
use super::sim::{ContinuousScene, ContinuousSim};
use crate::error::{EnvError, Result};
use crate::synthetic::RxrRecord;
use crate::task::metrics::continuous::{
    score, ContinuousOutcome, ContinuousScore, SUCCESS_DISTANCE,
};
use crate::task::vlnce::{ContinuousEpisode, DenseTruth, VlnceDataset};
use crate::{DiscreteConfig, Task};
use spatialnav_scenes::{NavGraph, NavGraphSet};

/// The actions the dense ground truth's oracle may take before it gives up.
const ORACLE_LIMIT: usize = 1000;

/// The collision world and grid of each scan's mesh in a dataset's scene folders, built in
/// parallel.
fn scene_meshes(
    dir: &std::path::Path,
    scans: &[String],
    agent: &AgentConfig,
) -> Result<BTreeMap<String, Arc<ContinuousScene>>> {
    spatialnav_scenes::worker_pool::install(|| {
        scans
            .par_iter()
            .map(|scan| -> Result<(String, Arc<ContinuousScene>)> {
                let mesh = crate::synthetic::house_dataset::SceneFiles::of(dir, scan).mesh;
                if !mesh.exists() {
                    return Err(EnvError::Config(format!(
                        "scan {scan}: continuous space needs the scene's mesh, and there is none at {} (the Matterport3D meshes are not in the data here; datasets from spatialnav generate have them unless written with --no-scene-files)",
                        mesh.display()
                    )));
                }
                let mesh = spatialnav_scenes::gltf::read_glb(&mesh)?;
                Ok((scan.clone(), Arc::new(ContinuousScene::new(&mesh, agent)?)))
            })
            .collect()
    })
}

/// Episodes and scenes of one continuous split.
#[derive(Debug)]
pub struct ContinuousWorld {
    name: String,
    dataset: VlnceDataset,
    /// The data directory its scenes came from (`None`: the built-in houses).
    scene_dir: Option<std::path::PathBuf>,
    agent: AgentConfig,
    episodes: Vec<ContinuousEpisode>,
    truth: BTreeMap<String, DenseTruth>,
    scenes: BTreeMap<String, Arc<ContinuousScene>>,
    dropped: usize,
}

/// Each scan once, in order.
fn distinct_scans<'a>(scans: impl Iterator<Item = &'a str>) -> Vec<String> {
    let set: std::collections::BTreeSet<&str> = scans.collect();
    set.into_iter().map(str::to_string).collect()
}

/// A viewpoint path of a navigation graph to carry into continuous space (an R2R or RxR
/// record).
struct PathEpisode {
    id: String,
    path_id: Option<u64>,
    scan: String,
    path: Vec<String>,
    heading: f64,
    instruction: String,
    language: Option<String>,
}

impl From<RxrRecord> for PathEpisode {
    fn from(r: RxrRecord) -> Self {
        Self {
            id: r.instruction_id.to_string(),
            path_id: Some(r.path_id),
            scan: r.scan,
            path: r.path,
            heading: r.heading,
            instruction: r.instruction,
            language: Some(r.language),
        }
    }
}

/// The RxR guide records of `rxr_<split>_guide.jsonl` in a dataset written by
/// `spatialnav generate`.
fn rxr_paths(dir: &std::path::Path, split: &str) -> Result<Vec<PathEpisode>> {
    let path = dir.join(format!("rxr_{split}_guide.jsonl"));
    let text = std::fs::read_to_string(&path).map_err(|source| EnvError::Io {
        path: path.clone(),
        source,
    })?;
    text.lines()
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(i, line)| {
            let r: RxrRecord = serde_json::from_str(line).map_err(|e| EnvError::Format {
                path: path.clone(),
                record: format!("line {}", i + 1),
                message: e.to_string(),
            })?;
            Ok(PathEpisode::from(r))
        })
        .collect()
}

/// The R2R episodes of a discrete world as paths.
fn r2r_paths(discrete: &crate::DiscreteWorld) -> Vec<PathEpisode> {
    discrete
        .episodes()
        .iter()
        .map(|e| PathEpisode {
            id: e.instr_id.clone(),
            path_id: e.path_id.parse().ok(),
            scan: e.scan.clone(),
            path: e.path.clone(),
            heading: e.heading,
            instruction: e.instruction.clone(),
            language: None,
        })
        .collect()
}

impl ContinuousWorld {
    /// The built-in houses' episodes in continuous space: their R2R episodes for
    /// [`VlnceDataset::R2rCe`], their RxR ones for [`VlnceDataset::RxrCe`], for `agent`.
    pub fn builtin(dataset: VlnceDataset, agent: AgentConfig) -> Result<Self> {
        agent.validate()?;
        let config = HouseConfig::default();
        let seeds = crate::synthetic::house_dataset::BUILTIN_SEEDS;
        let built: Vec<(String, Arc<ContinuousScene>)> =
            spatialnav_scenes::worker_pool::install(|| {
                seeds
                    .par_iter()
                    .map(|&seed| -> Result<(String, Arc<ContinuousScene>)> {
                        let scene = house::generate(seed, &config)?;
                        Ok((
                            scene.id().to_string(),
                            Arc::new(ContinuousScene::new(&scene.mesh, &agent)?),
                        ))
                    })
                    .collect::<Result<Vec<_>>>()
            })?;
        let scenes = built.into_iter().collect();
        match dataset {
            VlnceDataset::R2rCe => {
                let discrete = crate::synthetic::house_dataset::builtin_world(
                    Task::R2r,
                    DiscreteConfig::default(),
                )?;
                let graph = |scan: &str| discrete.graph(scan).cloned();
                Self::from_paths(
                    dataset,
                    r2r_paths(&discrete),
                    &graph,
                    scenes,
                    agent,
                    "builtin",
                )
            }
            VlnceDataset::RxrCe => {
                let (records, graphs) = crate::synthetic::house_dataset::builtin_rxr()?;
                let paths = records.into_iter().map(PathEpisode::from).collect();
                let graph = |scan: &str| graphs.get(scan).ok();
                Self::from_paths(dataset, paths, &graph, scenes, agent, "builtin")
            }
        }
    }

    /// Split `split` of a dataset written by `spatialnav generate` (scene folders with their
    /// meshes) carried into continuous space: its R2R episodes for [`VlnceDataset::R2rCe`],
    /// its RxR guide records for [`VlnceDataset::RxrCe`].
    pub fn from_dataset(
        dir: &std::path::Path,
        dataset: VlnceDataset,
        split: &str,
        agent: AgentConfig,
    ) -> Result<Self> {
        agent.validate()?;
        let (paths, graphs): (Vec<PathEpisode>, BTreeMap<String, Arc<NavGraph>>) = match dataset {
            VlnceDataset::R2rCe => {
                let discrete =
                    crate::DiscreteWorld::open(dir, Task::R2r, split, DiscreteConfig::default())?;
                let scans: Vec<String> = discrete.episode_set().scans().into_iter().collect();
                let graphs = scans
                    .iter()
                    .filter_map(|s| Some((s.clone(), discrete.graph(s)?.clone())))
                    .collect();
                (r2r_paths(&discrete), graphs)
            }
            VlnceDataset::RxrCe => {
                let paths = rxr_paths(dir, split)?;
                let scans = distinct_scans(paths.iter().map(|p| p.scan.as_str()));
                let loaded = NavGraphSet::in_data_dir(dir).load(&scans)?;
                (paths, scans.into_iter().zip(loaded).collect())
            }
        };
        let scans: Vec<String> = graphs.keys().cloned().collect();
        let scenes = scene_meshes(dir, &scans, &agent)?;
        let graph = |scan: &str| graphs.get(scan).cloned();
        let mut world = Self::from_paths(dataset, paths, &graph, scenes, agent, split)?;
        world.scene_dir = Some(dir.to_path_buf());
        Ok(world)
    }

    /// A VLN-CE split read back from a data directory (`dataset`'s files, with the dense
    /// ground truth when there is one), its scenes' meshes from the directory's scene
    /// folders. The real R2R-CE files name Matterport3D scans whose meshes are not in the
    /// data here: that is an error naming the mesh.
    pub fn open(
        dir: &std::path::Path,
        dataset: VlnceDataset,
        split: &str,
        agent: AgentConfig,
    ) -> Result<Self> {
        agent.validate()?;
        if !dir.is_dir() {
            return Err(EnvError::Config(format!(
                "the data directory {} does not exist (or is not a folder)",
                dir.display()
            )));
        }
        let set = crate::task::vlnce::ContinuousEpisodeSet::open(dir, dataset, split)?;
        let scans = distinct_scans(set.episodes.iter().map(|e| e.scan.as_str()));
        let scenes = scene_meshes(dir, &scans, &agent)?;
        Ok(Self {
            name: split.to_string(),
            dataset,
            scene_dir: Some(dir.to_path_buf()),
            agent,
            episodes: set.episodes,
            truth: set.truth,
            scenes,
            dropped: 0,
        })
    }

    /// Viewpoint paths in continuous space over `scenes`: the start and goal are the floor
    /// under the path's first and last viewpoints, the reference path the floor under each.
    fn from_paths(
        dataset: VlnceDataset,
        paths: Vec<PathEpisode>,
        graph: &dyn Fn(&str) -> Option<Arc<NavGraph>>,
        scenes: BTreeMap<String, Arc<ContinuousScene>>,
        agent: AgentConfig,
        name: &str,
    ) -> Result<Self> {
        let config = HouseConfig::default();
        let floor_of = |scan: &str, id: &str| -> Option<[f64; 3]> {
            let g = graph(scan)?;
            let vp = g.viewpoint(g.index_of(id)?);
            let h = vp.height.unwrap_or(config.camera_height);
            Some([vp.position[0], vp.position[1], vp.position[2] - h])
        };
        let candidates: Vec<ContinuousEpisode> = paths
            .into_iter()
            .filter_map(|e| {
                let reference: Vec<[f64; 3]> = e
                    .path
                    .iter()
                    .map(|id| floor_of(&e.scan, id))
                    .collect::<Option<_>>()?;
                Some(ContinuousEpisode {
                    episode_id: e.id,
                    trajectory_id: e.path_id,
                    scan: e.scan,
                    start: reference[0],
                    heading: e.heading,
                    goal: *reference.last()?,
                    goal_radius: SUCCESS_DISTANCE,
                    instruction: e.instruction,
                    language: e.language,
                    reference_path: reference,
                    geodesic_distance: None,
                })
            })
            .collect();
        let walked: Vec<Option<(ContinuousEpisode, DenseTruth)>> =
            spatialnav_scenes::worker_pool::install(|| {
                candidates
                    .into_par_iter()
                    .map(|mut e| {
                        let scene = scenes.get(&e.scan)?.clone();
                        e.start = scene.standing_point(e.start)?;
                        let mut sim = ContinuousSim::new(scene);
                        sim.reset(e.start, e.heading, e.goal).ok()?;
                        e.geodesic_distance = Some(sim.distance_to_goal());
                        let mut actions = Vec::new();
                        while !sim.state().done && actions.len() < ORACLE_LIMIT {
                            let a = sim.oracle_action();
                            sim.step(a).ok()?;
                            actions.push(a.number());
                        }
                        (sim.state().stopped && sim.distance_to_goal() < SUCCESS_DISTANCE).then(
                            || {
                                let locations = sim.state().trail.clone();
                                let forward_steps = actions.iter().filter(|&&a| a == 1).count();
                                (
                                    e,
                                    DenseTruth {
                                        locations,
                                        actions,
                                        forward_steps,
                                    },
                                )
                            },
                        )
                    })
                    .collect()
            });
        let total = walked.len();
        let kept: Vec<(ContinuousEpisode, DenseTruth)> = walked.into_iter().flatten().collect();
        let dropped = total - kept.len();
        let truth = kept
            .iter()
            .map(|(e, t)| (e.episode_id.clone(), t.clone()))
            .collect();
        let episodes = kept.into_iter().map(|(e, _)| e).collect();
        Ok(Self {
            name: name.to_string(),
            dataset,
            scene_dir: None,
            agent,
            episodes,
            truth,
            scenes,
            dropped,
        })
    }

    /// Writes the split as VLN-CE writes it, in `dir`: its dataset's episode and dense
    /// ground-truth files ([`VlnceDataset`], habitat frame).
    pub fn write_vlnce(
        &self,
        dir: &std::path::Path,
        split: &str,
    ) -> Result<Vec<std::path::PathBuf>> {
        crate::task::vlnce::write_split(dir, self.dataset, split, &self.episodes, &self.truth)
    }

    /// The VLN-CE dataset its episodes are (R2R-CE or RxR-CE), hence the files it writes.
    pub fn dataset(&self) -> VlnceDataset {
        self.dataset
    }

    /// Where observers find its scenes: the built-in houses, or the data directory's scene
    /// folders.
    pub fn scene_source(&self) -> crate::observe::observer::SceneSource {
        use crate::observe::observer::SceneSource;
        self.scene_dir
            .clone()
            .map_or(SceneSource::Builtin, SceneSource::Dataset)
    }

    /// The split's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The agent.
    pub fn agent(&self) -> &AgentConfig {
        &self.agent
    }

    /// The episodes.
    pub fn episodes(&self) -> &[ContinuousEpisode] {
        &self.episodes
    }

    /// An episode's dense ground truth.
    pub fn truth(&self, episode_id: &str) -> Option<&DenseTruth> {
        self.truth.get(episode_id)
    }

    /// How many episodes were left out because the oracle could not walk them.
    pub fn dropped(&self) -> usize {
        self.dropped
    }

    /// For each scene whose mesh had degenerate triangles, which were dropped from its
    /// collision mesh: `scan: what was dropped` (see [`MeshReport::note`]).
    ///
    /// [`MeshReport::note`]: super::motion::MeshReport::note
    pub fn mesh_notes(&self) -> Vec<String> {
        self.scenes
            .iter()
            .filter_map(|(scan, s)| Some(format!("scan {scan}: {}", s.world().report().note()?)))
            .collect()
    }

    /// The scene of a scan.
    pub fn scene(&self, scan: &str) -> Option<&Arc<ContinuousScene>> {
        self.scenes.get(scan)
    }

    /// A simulator at the start of episode `index`.
    pub fn start(&self, index: usize) -> Result<ContinuousSim> {
        let e = self.episodes.get(index).ok_or_else(|| {
            EnvError::Config(format!(
                "episode index {index} out of range ({} episodes)",
                self.episodes.len()
            ))
        })?;
        let scene = self.scenes.get(&e.scan).ok_or_else(|| {
            EnvError::Config(format!("episode {}: no scene {}", e.episode_id, e.scan))
        })?;
        let mut sim = ContinuousSim::new(scene.clone());
        sim.reset(e.start, e.heading, e.goal)?;
        Ok(sim)
    }

    /// Scores a finished walk of episode `index`: `poses` after every action, start first.
    pub fn score(
        &self,
        index: usize,
        sim: &ContinuousSim,
        poses: &[([f64; 3], f64)],
    ) -> Result<ContinuousScore> {
        let positions: Vec<[f64; 3]> = poses.iter().map(|p| p.0).collect();
        let state = sim.state();
        self.score_walk(
            index,
            &positions,
            state.stopped,
            state.collisions,
            state.steps,
        )
    }

    /// Scores VLN-CE leaderboard predictions (`{episode_id: [{"position": [x, y, z] (habitat
    /// frame), "heading", "stop"}]}`) against this split: every prediction must name one of
    /// its episodes, and every episode must be predicted unless `subset` asks to score only
    /// the episodes given (as a run of `--episodes N` predicts). Collisions are not in the
    /// format, so they are not reported; steps are the positions given. Returns the mean of
    /// each metric and the number of episodes scored.
    pub fn evaluate(
        &self,
        path: &std::path::Path,
        subset: bool,
    ) -> Result<(BTreeMap<String, f64>, usize)> {
        use serde_json::Value;
        let value = crate::task::vlnce::read_json_maybe_gz(path)?;
        let bad = |record: String, message: &str| EnvError::Format {
            path: path.to_path_buf(),
            record,
            message: message.to_string(),
        };
        let map = value
            .as_object()
            .ok_or_else(|| bad("top level".into(), "expected an object keyed by episode id"))?;
        if let Some(id) = map
            .keys()
            .find(|id| !self.episodes.iter().any(|e| &e.episode_id == *id))
        {
            return Err(bad(
                format!("episode {id}"),
                &format!("not an episode of split {}", self.name),
            ));
        }
        let mut scores = Vec::new();
        for (index, e) in self.episodes.iter().enumerate() {
            let record = || format!("episode {}", e.episode_id);
            if subset && !map.contains_key(&e.episode_id) {
                continue;
            }
            let steps = map
                .get(&e.episode_id)
                .and_then(Value::as_array)
                .filter(|s| !s.is_empty())
                .ok_or_else(|| {
                    bad(
                        record(),
                        "missing, or not a non-empty list of steps (to score only the episodes given, as a run of --episodes N predicts, ask for a subset)",
                    )
                })?;
            let mut positions = Vec::with_capacity(steps.len());
            for (k, step) in steps.iter().enumerate() {
                let p: Vec<f64> = step
                    .get("position")
                    .and_then(Value::as_array)
                    .filter(|p| p.len() == 3)
                    .and_then(|p| p.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
                    .filter(|p| p.iter().all(|x| x.is_finite()))
                    .ok_or_else(|| {
                        bad(
                            format!("{} step {k}", record()),
                            "`position`: expected three finite numbers",
                        )
                    })?;
                positions.push(crate::task::vlnce::habitat_to_world([p[0], p[1], p[2]]));
            }
            let stopped = steps
                .last()
                .and_then(|s| s.get("stop"))
                .and_then(Value::as_bool)
                .unwrap_or(false);
            scores.push(self.score_walk(index, &positions, stopped, 0, positions.len() - 1)?);
        }
        let mut out = mean_scores(&scores);
        out.remove("collisions");
        Ok((out, scores.len()))
    }

    /// Scores a walk of episode `index` given by its positions, start first, with the
    /// collisions and low-level steps the simulator counted.
    pub fn score_walk(
        &self,
        index: usize,
        positions: &[[f64; 3]],
        stopped: bool,
        collisions: usize,
        steps: usize,
    ) -> Result<ContinuousScore> {
        let e = &self.episodes[index];
        let scene = &self.scenes[&e.scan];
        let field = crate::continuous::geodesic::DistanceField::new(scene.grid(), e.goal)?;
        let distances: Vec<f64> = positions
            .iter()
            .map(|&p| field.distance(scene.grid(), p).unwrap_or(f64::INFINITY))
            .collect();
        let reference = self
            .truth
            .get(&e.episode_id)
            .map_or(&e.reference_path, |t| &t.locations);
        let start_distance = e.geodesic_distance.unwrap_or(distances[0]);
        Ok(score(&ContinuousOutcome {
            trajectory: positions,
            goal_distances: &distances,
            stopped,
            start_distance,
            reference,
            collisions,
            steps,
        }))
    }
}

/// The mean of each metric over `scores` (sums divided once, so that equal scores give their
/// value exactly).
pub fn mean_scores(scores: &[ContinuousScore]) -> BTreeMap<String, f64> {
    let mut sums: BTreeMap<String, f64> = BTreeMap::new();
    for s in scores {
        let v = serde_json::to_value(s).expect("scores serialise");
        for (k, x) in v.as_object().into_iter().flatten() {
            *sums.entry(k.clone()).or_insert(0.0) += x.as_f64().unwrap_or(0.0);
        }
    }
    let n = scores.len().max(1) as f64;
    sums.into_iter().map(|(k, v)| (k, v / n)).collect()
}
