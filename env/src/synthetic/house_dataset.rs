//! Datasets of procedural houses: splits of generated houses with their episodes, written in
//! the real formats the loaders read, or built in memory as the embedded default.
//!
//! A dataset folder holds `connectivity/<scan>_connectivity.json`, `R2R_<split>.json`,
//! `REVERIE_<split>.json`, `BBox_<split>_scans.json`, `rxr_<split>_guide.jsonl`, one folder per
//! house under `scenes/<scan>/` (`ground_truth.json`, `mesh.glb`, `mesh.ply`, `pointcloud.ply`,
//! `floor_<k>.png`) and `dataset.json`; with [`DatasetConfig::skyboxes`], also each
//! viewpoint's skybox as Matterport3D distributes it, under
//! `mp3d/v1/scans/<scan>/matterport_skybox_images/` (see [`crate::observe::skybox`]). Train
//! and val_seen episodes come from the train houses; val_unseen houses are disjoint from them.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde_json::json;
use spatialnav_scenes::exploration::{self, ExplorationConfig};
use spatialnav_scenes::house::{self, topdown, HouseConfig};
use spatialnav_scenes::navgraph::connectivity_file;
use spatialnav_scenes::ply::{self, PlyEncoding};
use spatialnav_scenes::{gltf, NavGraphSet, Scene};

use crate::discrete::sim::DiscreteConfig;
use crate::discrete::world::DiscreteWorld;
use crate::error::{EnvError, Result};
use crate::observe::skybox;
use crate::render::raster::{Rasteriser, MAX_IMAGE_SIDE};
use crate::synthetic::{self, EpisodeCounts, HouseEpisodes, RxrRecord};
use crate::task::episode::{EpisodeSet, Task, VisibleObjects};

/// The schema tag of `dataset.json`.
pub const DATASET_SCHEMA: &str = "spatialnav.house_dataset/1";

/// Rays cast per viewpoint to find the objects it sees.
pub const VISIBILITY_RAYS: usize = 2000;

/// Where a dataset folder keeps the files of one house: the layout [`write_dataset`] writes
/// and the loaders (observations, the SSG quality report) read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SceneFiles {
    /// `scenes/<scan>/`.
    pub folder: PathBuf,
    /// `scenes/<scan>/ground_truth.json`.
    pub ground_truth: PathBuf,
    /// `scenes/<scan>/mesh.glb`.
    pub mesh: PathBuf,
    /// `scenes/<scan>/mesh.ply`, the same mesh as PLY.
    pub mesh_ply: PathBuf,
    /// `scenes/<scan>/pointcloud.ply`, the cloud of the pre-exploration.
    pub point_cloud: PathBuf,
    /// `connectivity/<scan>_connectivity.json`.
    pub connectivity: PathBuf,
}

impl SceneFiles {
    /// The files of house `scan` in the dataset folder `dir`.
    pub fn of(dir: &Path, scan: &str) -> Self {
        Self::with(
            dir.join("scenes").join(scan),
            &dir.join("connectivity"),
            scan,
        )
    }

    /// The files of house `scan` in its own `folder`, which a dataset names
    /// `<dir>/scenes/<scan>/`: its connectivity file is then `<dir>/connectivity/…`.
    pub fn in_folder(folder: &Path, scan: &str) -> Self {
        Self::with(
            folder.to_path_buf(),
            &folder.join("../../connectivity"),
            scan,
        )
    }

    fn with(folder: PathBuf, connectivity_dir: &Path, scan: &str) -> Self {
        Self {
            ground_truth: folder.join("ground_truth.json"),
            mesh: folder.join("mesh.glb"),
            mesh_ply: folder.join("mesh.ply"),
            point_cloud: folder.join("pointcloud.ply"),
            connectivity: connectivity_file(connectivity_dir, scan),
            folder,
        }
    }
}

/// A generated house with what its episodes need: the scene and the objects each viewpoint
/// sees.
#[derive(Debug)]
pub struct GeneratedHouse {
    /// The house's seed.
    pub seed: u64,
    /// The scene.
    pub scene: Scene,
    /// For each viewpoint, the object ids its rays hit and how often.
    pub visible: Vec<Vec<(u32, usize)>>,
}

/// Generates a house and its per-viewpoint object sightings.
pub fn generate_house(seed: u64, config: &HouseConfig) -> Result<GeneratedHouse> {
    let scene = house::generate(seed, config)?;
    let visible = sightings(&scene)?;
    Ok(GeneratedHouse {
        seed,
        scene,
        visible,
    })
}

/// For each viewpoint of a scene, the objects its rays hit ([`VISIBILITY_RAYS`] rays within
/// 10 m) at least [`MIN_HITS`](synthetic::visibility::MIN_HITS) times, with their hit counts.
pub fn sightings(scene: &Scene) -> Result<Vec<Vec<(u32, usize)>>> {
    sightings_in(&scene.mesh, &viewpoint_positions(scene))
}

/// [`sightings`] from a mesh and camera positions (a scene read back from its files).
pub fn sightings_in(
    mesh: &spatialnav_scenes::TriMesh,
    cameras: &[[f64; 3]],
) -> Result<Vec<Vec<(u32, usize)>>> {
    Ok(exploration::visible_objects(
        mesh,
        cameras,
        VISIBILITY_RAYS,
        synthetic::visibility::MIN_HITS,
        10.0,
    )?)
}

/// The camera positions of a scene's viewpoints.
pub fn viewpoint_positions(scene: &Scene) -> Vec<[f64; 3]> {
    scene.graph.positions()
}

/// What to generate.
#[derive(Debug, Clone)]
pub struct DatasetConfig {
    /// Number of houses (at least 2: one for training, one unseen).
    pub houses: usize,
    /// The dataset seed; house `i` has seed `seed · 10000 + i`.
    pub seed: u64,
    /// The kind of house.
    pub house: HouseConfig,
    /// Episodes per train house for the train split.
    pub train: EpisodeCounts,
    /// Episodes per train house for val_seen.
    pub val_seen: EpisodeCounts,
    /// Episodes per val_unseen house.
    pub val_unseen: EpisodeCounts,
    /// The share of houses held out as val_unseen (at least one house).
    pub unseen_fraction: f64,
    /// The pre-exploration point cloud of each house (`None`: no point cloud).
    pub point_cloud: Option<ExplorationConfig>,
    /// Whether to write meshes (`.glb`, `.ply`) and top-down pictures.
    pub write_scene_files: bool,
    /// The face side (pixels) of the skyboxes to write, rendered from each house's mesh at
    /// every viewpoint's camera (`None`: no skyboxes).
    pub skyboxes: Option<u32>,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            houses: 10,
            seed: 0,
            house: HouseConfig::default(),
            train: EpisodeCounts {
                r2r: 20,
                reverie: 10,
                rxr: 5,
            },
            val_seen: EpisodeCounts {
                r2r: 5,
                reverie: 3,
                rxr: 2,
            },
            val_unseen: EpisodeCounts {
                r2r: 10,
                reverie: 5,
                rxr: 3,
            },
            unseen_fraction: 0.3,
            point_cloud: Some(ExplorationConfig::default()),
            write_scene_files: true,
            skyboxes: None,
        }
    }
}

/// The seed of house `index` of a dataset.
pub fn house_seed(dataset_seed: u64, index: usize) -> u64 {
    dataset_seed.wrapping_mul(10_000).wrapping_add(index as u64)
}

/// How many of `houses` are held out as val_unseen.
pub fn unseen_count(houses: usize, fraction: f64) -> usize {
    ((houses as f64 * fraction).round() as usize).clamp(1, houses.saturating_sub(1).max(1))
}

/// What [`write_dataset`] wrote.
#[derive(Debug, Clone)]
pub struct DatasetSummary {
    /// The folder.
    pub dir: PathBuf,
    /// The scene ids per split (`train` and `val_seen` share theirs).
    pub train_scenes: Vec<String>,
    /// The val_unseen scene ids.
    pub unseen_scenes: Vec<String>,
    /// `(split, R2R, REVERIE, RxR)` record counts.
    pub records: Vec<(String, usize, usize, usize)>,
}

fn io_err(path: &Path, source: std::io::Error) -> EnvError {
    EnvError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Where a dataset's houses come from.
#[derive(Debug)]
pub enum DatasetHouses {
    /// [`DatasetConfig::houses`] procedural houses from [`DatasetConfig::seed`].
    Procedural,
    /// Given scenes, in order (ProcTHOR's, say); `DatasetConfig::houses` and `house` are not
    /// used, and each scene's episodes draw from the seed house `i` would have.
    Scenes(Vec<Scene>),
}

/// Generates a dataset of procedural houses into `dir`. `progress` is called after each
/// house with `(houses done, houses in all)`.
pub fn write_dataset(
    dir: &Path,
    config: &DatasetConfig,
    progress: impl FnMut(usize, usize),
) -> Result<DatasetSummary> {
    write_dataset_of(dir, DatasetHouses::Procedural, config, progress)
}

/// [`write_dataset`] of the houses `houses`.
pub fn write_dataset_of(
    dir: &Path,
    houses: DatasetHouses,
    config: &DatasetConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<DatasetSummary> {
    let count = match &houses {
        DatasetHouses::Procedural => config.houses,
        DatasetHouses::Scenes(scenes) => scenes.len(),
    };
    if count < 2 {
        return Err(EnvError::Config(format!(
            "a dataset needs at least 2 houses (train and val_unseen houses are disjoint), not {count}"
        )));
    }
    if !(0.0..1.0).contains(&config.unseen_fraction) {
        return Err(EnvError::Config(format!(
            "unseen_fraction must lie in [0, 1), not {}",
            config.unseen_fraction
        )));
    }
    config.house.validate()?;
    if let Some(pc) = &config.point_cloud {
        pc.validate()?;
    }
    if let Some(side) = config.skyboxes {
        if side == 0 || side > MAX_IMAGE_SIDE {
            return Err(EnvError::Config(format!(
                "skybox faces of {side} pixels: expected 1 to {MAX_IMAGE_SIDE}"
            )));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let connectivity = dir.join("connectivity");
    let unseen = unseen_count(count, config.unseen_fraction);
    let mut given = match houses {
        DatasetHouses::Procedural => None,
        DatasetHouses::Scenes(scenes) => Some(scenes.into_iter()),
    };
    let mut splits = [
        ("train", HouseEpisodes::default()),
        ("val_seen", HouseEpisodes::default()),
        ("val_unseen", HouseEpisodes::default()),
    ];
    let mut next_path_id = 0;
    let mut train_scenes = Vec::new();
    let mut unseen_scenes = Vec::new();
    for i in 0..count {
        let seed = house_seed(config.seed, i);
        let mut house = match given.as_mut() {
            Some(scenes) => {
                let scene = scenes.next().expect("count is the number of given scenes");
                GeneratedHouse {
                    seed,
                    visible: sightings(&scene)?,
                    scene,
                }
            }
            None => generate_house(seed, &config.house)?,
        };
        if let Some(side) = config.skyboxes {
            write_skyboxes(dir, &mut house.scene, side)?;
        }
        let scene = &house.scene;
        scene.graph.write_connectivity_file(&connectivity)?;
        write_scene_files(dir, &house, config)?;
        let is_unseen = i >= count - unseen;
        let jobs: Vec<(usize, EpisodeCounts)> = if is_unseen {
            unseen_scenes.push(scene.id().to_string());
            vec![(2, config.val_unseen)]
        } else {
            train_scenes.push(scene.id().to_string());
            vec![(0, config.train), (1, config.val_seen)]
        };
        for (split, counts) in jobs {
            // Each split of a house draws from its own seed so that splits differ.
            let episodes = synthetic::house_episodes(
                scene,
                &house.visible,
                counts,
                seed.wrapping_mul(3).wrapping_add(split as u64),
                next_path_id,
            );
            next_path_id = episodes.next_path_id;
            splits[split].1.extend(episodes);
        }
        progress(i + 1, count);
    }
    let mut records = Vec::new();
    for (name, episodes) in &splits {
        episodes.write(dir, name)?;
        records.push((
            name.to_string(),
            episodes.r2r.len(),
            episodes.reverie.len(),
            episodes.rxr.len(),
        ));
    }
    let meta = json!({
        "schema": DATASET_SCHEMA,
        "seed": config.seed,
        "houses": count,
        "train_scenes": train_scenes,
        "val_unseen_scenes": unseen_scenes,
        "records": records.iter().map(|(s, a, b, c)| json!({"split": s, "r2r": a, "reverie": b, "rxr": c})).collect::<Vec<_>>(),
        "generator": concat!("spatialnav ", env!("CARGO_PKG_VERSION")),
    });
    let meta_path = dir.join("dataset.json");
    std::fs::write(
        &meta_path,
        serde_json::to_string_pretty(&meta).expect("plain JSON"),
    )
    .map_err(|e| io_err(&meta_path, e))?;
    Ok(DatasetSummary {
        dir: dir.to_path_buf(),
        train_scenes,
        unseen_scenes,
        records,
    })
}

/// Writes a house's ground truth, meshes, point cloud and pictures under `scenes/<scan>/`.
fn write_scene_files(dir: &Path, house: &GeneratedHouse, config: &DatasetConfig) -> Result<()> {
    let scene = &house.scene;
    let files = SceneFiles::of(dir, scene.id());
    std::fs::create_dir_all(&files.folder).map_err(|e| io_err(&files.folder, e))?;
    scene.ground_truth.write_json(&files.ground_truth)?;
    if config.write_scene_files {
        gltf::write_glb(&files.mesh, &scene.mesh)?;
        ply::write_mesh(
            &files.mesh_ply,
            &scene.mesh,
            PlyEncoding::BinaryLittleEndian,
        )?;
        topdown::write_floor_pngs(scene, &files.folder, &topdown::TopDownStyle::default())?;
    }
    if let Some(pc) = &config.point_cloud {
        let pc = ExplorationConfig {
            seed: pc.seed ^ house.seed,
            ..*pc
        };
        let cloud = exploration::explore(&scene.mesh, &viewpoint_positions(scene), &pc)?;
        ply::write_point_cloud(&files.point_cloud, &cloud, PlyEncoding::BinaryLittleEndian)?;
    }
    Ok(())
}

/// The yaw of viewpoint `index`'s camera in a generated skybox: steps of the golden angle, so
/// that the faces of neighbouring viewpoints face different ways, as the real scans' do.
fn skybox_yaw(index: usize) -> f64 {
    index as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt())
}

/// Renders each viewpoint's skybox (faces of `side` pixels) from the scene's mesh and writes it
/// as Matterport3D lays it out; gives the graph the camera rotations the faces were rendered
/// with, which its connectivity file then records as the poses.
fn write_skyboxes(dir: &Path, scene: &mut Scene, side: u32) -> Result<()> {
    use rayon::prelude::*;
    let rotations: Vec<[f64; 9]> = (0..scene.graph.len())
        .map(|i| skybox::level_camera_rotation(skybox_yaw(i)))
        .collect();
    let folder = skybox::scan_folder(dir, scene.id());
    let rasteriser = Rasteriser::new(&scene.mesh)?;
    let graph = &scene.graph;
    spatialnav_scenes::worker_pool::install(|| {
        (0..graph.len()).into_par_iter().try_for_each(|i| {
            let v = graph.viewpoint(i);
            let faces = skybox::render_faces(&rasteriser, v.position, rotations[i], side)?;
            skybox::write_faces(&folder, &v.id, &faces).map(|_| ())
        })
    })?;
    scene.graph.set_camera_rotations(rotations);
    Ok(())
}

/// The seeds of the built-in houses behind `SpatialNav/Synthetic-*` (default houses of one to
/// three floors, generated on the fly).
pub const BUILTIN_SEEDS: [u64; 4] = [1, 2, 3, 4];

/// The split name of the built-in episodes.
pub const BUILTIN_SPLIT: &str = "builtin";

/// The built-in houses' episodes of `counts` and their graphs.
fn builtin_episodes(counts: EpisodeCounts) -> Result<(HouseEpisodes, NavGraphSet)> {
    let house_config = HouseConfig::default();
    let graphs = NavGraphSet::new("<builtin>");
    let mut episodes = HouseEpisodes::default();
    let mut next = 0;
    for seed in BUILTIN_SEEDS {
        let house = generate_house(seed, &house_config)?;
        let e = synthetic::house_episodes(&house.scene, &house.visible, counts, seed, next);
        next = e.next_path_id;
        episodes.extend(e);
        graphs.insert(house.scene.graph);
    }
    Ok((episodes, graphs))
}

/// The built-in houses' RxR guide records (12 per house; their R2R and REVERIE episodes are
/// drawn from streams of their own, so they stay as [`builtin_world`] gives them) and their
/// graphs.
pub fn builtin_rxr() -> Result<(Vec<RxrRecord>, NavGraphSet)> {
    let counts = EpisodeCounts {
        r2r: 0,
        reverie: 0,
        rxr: 12,
    };
    let (episodes, graphs) = builtin_episodes(counts)?;
    let rxr = episodes
        .rxr
        .into_iter()
        .map(|r| RxrRecord {
            split: BUILTIN_SPLIT.to_string(),
            ..r
        })
        .collect();
    Ok((rxr, graphs))
}

/// The embedded default: a few houses generated in memory, with R2R- or REVERIE-style
/// episodes, ready to simulate. Needs no file.
pub fn builtin_world(task: Task, config: DiscreteConfig) -> Result<DiscreteWorld> {
    let counts = EpisodeCounts {
        r2r: 25,
        reverie: 15,
        rxr: 0,
    };
    let (episodes, graphs) = builtin_episodes(counts)?;
    let source = Path::new("<builtin>");
    let set = match task {
        Task::R2r => {
            let value = serde_json::to_value(&episodes.r2r).expect("records serialise");
            EpisodeSet::from_r2r_json(source, &value, BUILTIN_SPLIT)?
        }
        Task::Reverie => {
            let visible = serde_json::to_value(&episodes.reverie_visible).expect("serialises");
            let visible = Arc::new(VisibleObjects::from_json(source, &visible)?);
            let value = serde_json::to_value(&episodes.reverie).expect("records serialise");
            EpisodeSet::from_reverie_json(source, &value, BUILTIN_SPLIT, visible)?
        }
    };
    DiscreteWorld::new(set, &graphs, config)
}

/// Seconds spent in each stage of making one house, as `spatialnav bench houses` reports them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HouseTiming {
    /// Floor plan, furniture, mesh and navigation graph.
    pub generate_s: f64,
    /// Per-viewpoint object sightings.
    pub visibility_s: f64,
    /// The pre-exploration point cloud.
    pub point_cloud_s: f64,
    /// Episodes and their instructions.
    pub episodes_s: f64,
    /// All of it.
    pub house_s: f64,
    /// Points in the cloud.
    pub points: usize,
    /// Episodes made.
    pub episodes: usize,
    /// Triangles of the mesh.
    pub triangles: usize,
    /// Viewpoints of the graph.
    pub viewpoints: usize,
}

/// Times the whole making of one house of `floors` floors and `rooms` rooms: mesh, graph, a
/// point cloud of `points` points and `episodes` episodes (two thirds R2R, a third REVERIE),
/// on the current rayon pool.
pub fn time_house(
    seed: u64,
    floors: usize,
    rooms: usize,
    points: usize,
    episodes: usize,
) -> Result<HouseTiming> {
    use std::time::Instant;
    let config = HouseConfig {
        floors: Some(floors),
        rooms: Some(rooms),
        ..HouseConfig::default()
    };
    let t0 = Instant::now();
    let scene = house::generate(seed, &config)?;
    let t1 = Instant::now();
    let visible = sightings(&scene)?;
    let t2 = Instant::now();
    let positions = viewpoint_positions(&scene);
    let cloud = exploration::explore(
        &scene.mesh,
        &positions,
        &ExplorationConfig {
            points,
            seed,
            ..ExplorationConfig::default()
        },
    )?;
    let t3 = Instant::now();
    let counts = EpisodeCounts {
        r2r: episodes - episodes / 3,
        reverie: episodes / 3,
        rxr: 0,
    };
    let made = synthetic::house_episodes(&scene, &visible, counts, seed, 0);
    let t4 = Instant::now();
    let s = |a: Instant, b: Instant| (b - a).as_secs_f64();
    Ok(HouseTiming {
        generate_s: s(t0, t1),
        visibility_s: s(t1, t2),
        point_cloud_s: s(t2, t3),
        episodes_s: s(t3, t4),
        house_s: s(t0, t4),
        points: cloud.len(),
        episodes: made.r2r.len() + made.reverie.len(),
        triangles: scene.mesh.len(),
        viewpoints: scene.graph.len(),
    })
}
