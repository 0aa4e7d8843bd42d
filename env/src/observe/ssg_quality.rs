//! The scene-graph quality report over a generated dataset (or ProcTHOR houses): build the
//! SSG of every house from its point cloud and compare it with the house's ground truth.
//!
//! The per-scene comparison lives in `spatialnav_scenes::ssg::eval`; this module knows the
//! dataset's folder layout (`dataset.json`, `scenes/<scan>/`, `connectivity/`).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use spatialnav_scenes::exploration::{self, ExplorationConfig};
use spatialnav_scenes::ssg::eval::{evaluate, EvalConfig, QualitySummary, SsgReport};
use spatialnav_scenes::ssg::render::{write_comparison_pngs, SsgStyle};
use spatialnav_scenes::ssg::room_types::RoomClassifier;
use spatialnav_scenes::ssg::{Ssg, SsgBuilder};
use spatialnav_scenes::{gltf, ply, GroundTruth, NavGraph, Scene, TriMesh};

use crate::error::{EnvError, Result};
use crate::synthetic::house_dataset::SceneFiles;

/// How the clouds are obtained and what is written besides the numbers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QualityConfig {
    /// Re-explore every house with this position noise (m) instead of reading its
    /// `pointcloud.ply`.
    pub noise: Option<f32>,
    /// Re-explore with this fraction of wrong labels.
    pub label_noise: Option<f32>,
    /// Points per re-explored house (default 200 000, as `spatialnav generate` writes).
    pub points: Option<usize>,
    /// The seed of the re-exploration.
    pub seed: u64,
    /// Write a comparison PNG per floor of every house here.
    pub report_dir: Option<PathBuf>,
}

impl QualityConfig {
    /// Whether the clouds are made anew rather than read.
    pub fn reexplores(&self) -> bool {
        self.noise.is_some() || self.label_noise.is_some() || self.points.is_some()
    }

    fn exploration(&self, house: usize) -> ExplorationConfig {
        let d = ExplorationConfig::default();
        ExplorationConfig {
            points: self.points.unwrap_or(d.points),
            position_noise: self.noise.unwrap_or(d.position_noise),
            label_noise: self.label_noise.unwrap_or(d.label_noise),
            seed: self.seed.wrapping_mul(1_000_003).wrapping_add(house as u64),
            ..d
        }
    }
}

/// The scenes of a split of a generated dataset: `val_unseen` → its unseen houses, `train` and
/// `val_seen` → the training houses.
pub fn split_scenes(dir: &Path, split: &str) -> Result<Vec<String>> {
    let path = dir.join("dataset.json");
    let text = std::fs::read_to_string(&path).map_err(|source| EnvError::Io {
        path: path.clone(),
        source,
    })?;
    let meta: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| EnvError::Config(format!("{}: not valid JSON: {e}", path.display())))?;
    let key = match split {
        "val_unseen" => "val_unseen_scenes",
        "train" | "val_seen" => "train_scenes",
        other => {
            return Err(EnvError::Config(format!(
                "split {other:?}: expected train, val_seen or val_unseen"
            )))
        }
    };
    let scenes = meta[key].as_array().ok_or_else(|| {
        EnvError::Config(format!(
            "{}: no list {key:?} (expected a dataset written by spatialnav generate)",
            path.display()
        ))
    })?;
    Ok(scenes
        .iter()
        .filter_map(|s| s.as_str().map(String::from))
        .collect())
}

/// The room classifier of one scene of a quality run, made from the scene's mesh (`None` when
/// it has none): for classifiers that picture rooms, such as the MLLM one of
/// `spatialnav_policies::room_classifier`, which this crate cannot name.
pub type SceneClassifier<'a> =
    dyn Fn(Option<&TriMesh>) -> Result<Box<dyn RoomClassifier>> + Sync + 'a;

/// One house to measure: its ground truth, its viewpoints, its cloud (a file, or its mesh
/// explored) and its mesh when it is explored or a classifier pictures it.
struct Job {
    truth: GroundTruth,
    viewpoints: Vec<[f64; 3]>,
    cloud: CloudSource,
    mesh: Option<TriMesh>,
}

enum CloudSource {
    File(PathBuf),
    /// Explore the job's mesh.
    Explore,
}

/// Builds and scores the SSG of every house of a split of a generated dataset; `progress`
/// is called with (done, total) as houses finish.
pub fn evaluate_dataset(
    dir: &Path,
    split: &str,
    config: &QualityConfig,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(QualitySummary, Vec<SsgReport>)> {
    evaluate_dataset_with(dir, split, config, None, progress)
}

/// [`evaluate_dataset`] with each house's room types from `classifier` (given the house's
/// `mesh.glb` when the dataset has it) instead of the builder's default.
pub fn evaluate_dataset_with(
    dir: &Path,
    split: &str,
    config: &QualityConfig,
    classifier: Option<&SceneClassifier<'_>>,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(QualitySummary, Vec<SsgReport>)> {
    let scenes = split_scenes(dir, split)?;
    if scenes.is_empty() {
        return Err(EnvError::Config(format!(
            "{}: split {split} has no house",
            dir.display()
        )));
    }
    let jobs = scenes
        .iter()
        .map(|scan| {
            let files = SceneFiles::of(dir, scan);
            let truth = GroundTruth::read_json(&files.ground_truth)?;
            let graph = NavGraph::from_connectivity_file(scan.clone(), &files.connectivity)?;
            let viewpoints = graph.positions();
            let (cloud, mesh) = if config.reexplores() {
                (CloudSource::Explore, Some(gltf::read_glb(&files.mesh)?))
            } else {
                let pictured = classifier.is_some() && files.mesh.is_file();
                let mesh = pictured.then(|| gltf::read_glb(&files.mesh)).transpose()?;
                (CloudSource::File(files.point_cloud), mesh)
            };
            Ok(Job {
                truth,
                viewpoints,
                cloud,
                mesh,
            })
        })
        .collect::<Result<Vec<Job>>>()?;
    run(jobs, config, classifier, progress)
}

/// Builds and scores the SSG of in-memory scenes (ProcTHOR houses, procedural houses), each
/// explored with the configuration's noise.
pub fn evaluate_scenes(
    scenes: Vec<Scene>,
    config: &QualityConfig,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(QualitySummary, Vec<SsgReport>)> {
    evaluate_scenes_with(scenes, config, None, progress)
}

/// [`evaluate_scenes`] with each scene's room types from `classifier` (given its mesh).
pub fn evaluate_scenes_with(
    scenes: Vec<Scene>,
    config: &QualityConfig,
    classifier: Option<&SceneClassifier<'_>>,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(QualitySummary, Vec<SsgReport>)> {
    let jobs = scenes
        .into_iter()
        .map(|s| Job {
            viewpoints: s.graph.positions(),
            truth: s.ground_truth,
            cloud: CloudSource::Explore,
            mesh: Some(s.mesh),
        })
        .collect();
    run(jobs, config, classifier, progress)
}

fn run(
    jobs: Vec<Job>,
    config: &QualityConfig,
    classifier: Option<&SceneClassifier<'_>>,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(QualitySummary, Vec<SsgReport>)> {
    let default_builder = SsgBuilder::default();
    let done = AtomicUsize::new(0);
    let total = jobs.len();
    if let Some(d) = &config.report_dir {
        std::fs::create_dir_all(d).map_err(|source| EnvError::Io {
            path: d.clone(),
            source,
        })?;
    }
    let reports = spatialnav_scenes::worker_pool::install(|| {
        jobs.par_iter()
            .enumerate()
            .map(|(i, job)| {
                let cloud = match (&job.cloud, &job.mesh) {
                    (CloudSource::File(path), _) => ply::read_point_cloud(path)?,
                    (CloudSource::Explore, Some(mesh)) => {
                        exploration::explore(mesh, &job.viewpoints, &config.exploration(i))?
                    }
                    (CloudSource::Explore, None) => unreachable!("an explored job has its mesh"),
                };
                let own_builder;
                let builder = match classifier {
                    None => &default_builder,
                    Some(make) => {
                        own_builder = SsgBuilder {
                            classifier: make(job.mesh.as_ref())?,
                            ..SsgBuilder::default()
                        };
                        &own_builder
                    }
                };
                let predicted = builder.build(&job.truth.scene, &cloud, &job.viewpoints)?;
                let truth = Ssg::from_ground_truth(&job.truth);
                let report = evaluate(&predicted, &truth, &EvalConfig::default());
                if let Some(d) = &config.report_dir {
                    write_comparison_pngs(
                        &predicted,
                        &truth,
                        &report.room_matches,
                        d,
                        &job.truth.scene,
                        &SsgStyle::default(),
                    )?;
                }
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                Ok(report)
            })
            .collect::<Result<Vec<SsgReport>>>()
    })?;
    let mut summary = QualitySummary::default();
    for r in &reports {
        summary.add(r);
    }
    Ok((summary, reports))
}

/// What `spatialnav ssg build` builds from: a cloud, the viewpoints it was taken from (maybe
/// none) and a scene id.
#[derive(Debug)]
pub struct BuildInput {
    /// The scene id.
    pub scene: String,
    /// The point cloud.
    pub cloud: spatialnav_scenes::PointCloud,
    /// Camera positions.
    pub viewpoints: Vec<[f64; 3]>,
}

impl BuildInput {
    /// Resolves what a user names: a `.ply` point cloud; a scene folder of a generated
    /// dataset (its `pointcloud.ply`, and the viewpoints of `../../connectivity/`); or a
    /// procedural house id `houseNNNNN`, generated and explored in memory with `exploration`.
    pub fn resolve(input: &str, exploration: &ExplorationConfig) -> Result<Self> {
        let path = Path::new(input);
        if path.is_file() {
            let cloud = ply::read_point_cloud(path)?;
            let scene = path
                .file_stem()
                .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
            return Ok(Self {
                scene,
                cloud,
                viewpoints: Vec::new(),
            });
        }
        if path.is_dir() {
            let scene = path
                .file_name()
                .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
            let files = SceneFiles::in_folder(path, &scene);
            let cloud = ply::read_point_cloud(&files.point_cloud)?;
            let viewpoints = if files.connectivity.is_file() {
                NavGraph::from_connectivity_file(scene.clone(), &files.connectivity)?.positions()
            } else {
                Vec::new()
            };
            return Ok(Self {
                scene,
                cloud,
                viewpoints,
            });
        }
        if let Some(seed) = input
            .strip_prefix("house")
            .and_then(|s| s.parse::<u64>().ok())
        {
            let scene = spatialnav_scenes::house::generate(seed, &Default::default())?;
            let viewpoints: Vec<[f64; 3]> = scene.graph.positions();
            let cloud = exploration::explore(&scene.mesh, &viewpoints, exploration)?;
            return Ok(Self {
                scene: scene.id().to_string(),
                cloud,
                viewpoints,
            });
        }
        Err(EnvError::Config(format!(
            "{input:?}: not a .ply point cloud, a scene folder with pointcloud.ply, or a procedural house id like house00001"
        )))
    }
}

/// The time of one SSG build, by stage, on the calling thread pool.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SsgTiming {
    /// Points in the cloud.
    pub points: usize,
    /// Floors, rooms and objects built.
    pub built: (usize, usize, usize),
    /// The stages.
    pub stages: spatialnav_scenes::ssg::BuildTiming,
    /// Mean time of one `locate` query (s).
    pub locate_s: f64,
    /// Mean time of one `objects_within(·, 3 m)` query (s).
    pub objects_within_s: f64,
}

/// Times the SSG construction of a procedural house (`floors`, `rooms`) explored with `points`
/// points (2 cm noise, 10 % wrong labels); the room-type model is trained before the clock
/// starts, the best of `repeats` builds is kept.
pub fn time_ssg(
    seed: u64,
    floors: usize,
    rooms: usize,
    points: usize,
    repeats: usize,
) -> Result<SsgTiming> {
    use std::time::Instant;
    let config = spatialnav_scenes::house::HouseConfig {
        floors: Some(floors),
        rooms: Some(rooms),
        ..Default::default()
    };
    let scene = spatialnav_scenes::house::generate(seed, &config)?;
    let viewpoints: Vec<[f64; 3]> = scene.graph.positions();
    let cloud = exploration::explore(
        &scene.mesh,
        &viewpoints,
        &ExplorationConfig {
            points,
            position_noise: 0.02,
            label_noise: 0.1,
            seed,
            ..ExplorationConfig::default()
        },
    )?;
    let builder = SsgBuilder::default();
    let mut best: Option<(Ssg, spatialnav_scenes::ssg::BuildTiming)> = None;
    for _ in 0..repeats.max(1) {
        let (ssg, t) = builder.build_timed(scene.id(), &cloud, &viewpoints)?;
        if best.as_ref().is_none_or(|b| t.total_s < b.1.total_s) {
            best = Some((ssg, t));
        }
    }
    let (ssg, stages) = best.expect("at least one build");
    let queries: Vec<[f64; 3]> = viewpoints.iter().cycle().take(10_000).copied().collect();
    let t = Instant::now();
    let found = queries
        .iter()
        .filter(|q| ssg.locate(**q).is_some_and(|l| l.room.is_some()))
        .count();
    let locate_s = t.elapsed().as_secs_f64() / queries.len() as f64;
    let t = Instant::now();
    let near: usize = queries
        .iter()
        .map(|q| ssg.objects_within(*q, 3.0).len())
        .sum();
    let objects_within_s = t.elapsed().as_secs_f64() / queries.len() as f64;
    std::hint::black_box((found, near));
    Ok(SsgTiming {
        points: cloud.len(),
        built: (ssg.floors.len(), ssg.rooms.len(), ssg.objects.len()),
        stages,
        locate_s,
        objects_within_s,
    })
}
