//! Generated datasets read back through the loaders, and the oracle reaches every goal on them.

use spatialnav_env::synthetic::house_dataset::{
    builtin_world, write_dataset, DatasetConfig, SceneFiles,
};
use spatialnav_env::synthetic::EpisodeCounts;
use spatialnav_env::{DiscreteConfig, DiscreteWorld, Task};
use spatialnav_scenes::exploration::ExplorationConfig;

fn oracle_success(world: &DiscreteWorld) -> (usize, usize) {
    let mut ok = 0;
    for i in 0..world.len() {
        let mut sim = world.start(i).unwrap();
        loop {
            let action = sim.oracle_action();
            let r = sim.step(&action).unwrap();
            let done = r.terminated || r.truncated;
            if done {
                break;
            }
        }
        if sim.goal_distance() < 3.0 {
            ok += 1;
        }
    }
    (ok, world.len())
}

#[test]
fn a_generated_dataset_loads_like_r2r_and_reverie_and_the_oracle_succeeds() {
    let dir = std::env::temp_dir().join(format!("spatialnav-dataset-{}", std::process::id()));
    let config = DatasetConfig {
        houses: 3,
        seed: 7,
        train: EpisodeCounts {
            r2r: 4,
            reverie: 2,
            rxr: 1,
        },
        val_seen: EpisodeCounts {
            r2r: 2,
            reverie: 1,
            rxr: 1,
        },
        val_unseen: EpisodeCounts {
            r2r: 5,
            reverie: 3,
            rxr: 1,
        },
        point_cloud: Some(ExplorationConfig {
            points: 20_000,
            ..Default::default()
        }),
        ..Default::default()
    };
    let mut calls = 0;
    let summary = write_dataset(&dir, &config, |_, _| calls += 1).unwrap();
    assert_eq!(calls, 3);
    assert_eq!(summary.unseen_scenes.len(), 1);
    assert!(summary
        .unseen_scenes
        .iter()
        .all(|s| !summary.train_scenes.contains(s)));
    let dc = DiscreteConfig {
        max_steps: 30,
        ..Default::default()
    };
    for split in ["train", "val_seen", "val_unseen"] {
        for task in [Task::R2r, Task::Reverie] {
            let world = DiscreteWorld::open(&dir, task, split, dc).unwrap();
            let (ok, n) = oracle_success(&world);
            assert!(n > 0, "{split} {task:?} is empty");
            assert_eq!(ok, n, "{split} {task:?}");
        }
    }
    for scene in summary.train_scenes.iter().chain(&summary.unseen_scenes) {
        let folder = dir.join("scenes").join(scene);
        for f in [
            "ground_truth.json",
            "mesh.glb",
            "mesh.ply",
            "pointcloud.ply",
            "floor_0.png",
        ] {
            assert!(folder.join(f).exists(), "{scene}: no {f}");
        }
        // The layout the loaders read is the one written.
        let files = SceneFiles::of(&dir, scene);
        assert_eq!(files.folder, folder);
        let beside = SceneFiles::in_folder(&folder, scene);
        assert_eq!(beside.point_cloud, files.point_cloud);
        assert_eq!(
            beside.connectivity.canonicalize().unwrap(),
            files.connectivity.canonicalize().unwrap()
        );
        for f in [
            &files.ground_truth,
            &files.mesh,
            &files.mesh_ply,
            &files.point_cloud,
            &files.connectivity,
        ] {
            assert!(f.is_file(), "{scene}: no {}", f.display());
        }
        let mesh = spatialnav_scenes::gltf::read_glb(&folder.join("mesh.glb")).unwrap();
        let ply = spatialnav_scenes::ply::read_mesh(&folder.join("mesh.ply")).unwrap();
        assert_eq!(mesh.len(), ply.len());
        let cloud =
            spatialnav_scenes::ply::read_point_cloud(&folder.join("pointcloud.ply")).unwrap();
        assert_eq!(cloud.len(), 20_000);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_builtin_world_needs_no_file_and_the_oracle_succeeds() {
    let dc = DiscreteConfig {
        max_steps: 30,
        ..Default::default()
    };
    for task in [Task::R2r, Task::Reverie] {
        let world = builtin_world(task, dc).unwrap();
        let (ok, n) = oracle_success(&world);
        assert!(n >= 30, "{task:?}: only {n} episodes");
        assert_eq!(ok, n, "{task:?}");
    }
}

#[test]
fn a_dataset_of_one_house_is_refused() {
    let dir = std::env::temp_dir().join("spatialnav-dataset-one");
    let err = write_dataset(
        &dir,
        &DatasetConfig {
            houses: 1,
            ..Default::default()
        },
        |_, _| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("at least 2 houses"), "{err}");
}
