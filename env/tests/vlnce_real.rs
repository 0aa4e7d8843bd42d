//! VLN-CE's real R2R-CE files against the Matterport3D graphs: the habitat frame converted once
//! at load puts the reference paths on their R2R paths' viewpoints (99 % within 2 cm; the rest
//! were moved onto habitat's navmesh, by up to 1.3 m) and every start facing its R2R heading
//! rounded to MatterSim's 30° (measured: all 1,839); the dense ground truth starts at the start
//! and ends near the goal. Bad files
//! fail naming the file, the episode and the field.
//!
//! Reads `SPATIALNAV_DATA` (or `../shared/data`); without it the tests print why they skip (or
//! fail, with `SPATIALNAV_REQUIRE_DATA=1`).

use spatialnav_env::task::metrics::continuous::wrap_angle;
use spatialnav_env::task::vlnce::{read_episodes, ContinuousEpisodeSet, VlnceDataset};
use spatialnav_env::{EpisodeSet, Task};
use spatialnav_scenes::{data_dir_for_test, NavGraphSet};

#[test]
fn r2r_ce_episodes_lie_on_their_r2r_paths() {
    let Some(dir) = data_dir_for_test(
        "R2R-CE against the Matterport3D graphs",
        &["r2r_ce/R2R_VLNCE_v1-3/val_unseen/val_unseen.json.gz"],
    ) else {
        return;
    };
    let set = ContinuousEpisodeSet::open(&dir, VlnceDataset::R2rCe, "val_unseen").unwrap();
    assert_eq!(set.episodes.len(), 1839);
    assert_eq!(set.truth.len(), 1839);
    let r2r = EpisodeSet::open(&dir, Task::R2r, "val_unseen").unwrap();
    let graphs = NavGraphSet::in_data_dir(&dir);
    let (mut offsets, mut worst_heading, mut compared) = (Vec::new(), 0.0f64, 0);
    let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
    for e in &set.episodes {
        let path_id = e.trajectory_id.unwrap();
        let Some(r) = r2r
            .episodes
            .iter()
            .find(|r| r.path_id == path_id.to_string())
        else {
            continue;
        };
        let graph = graphs.get(&e.scan).unwrap();
        assert_eq!(
            e.reference_path.len(),
            r.path.len(),
            "episode {}",
            e.episode_id
        );
        for (p, vp) in e.reference_path.iter().zip(&r.path) {
            let c = graph.viewpoint(graph.index_of(vp).unwrap()).position;
            offsets.push((p[0] - c[0]).hypot(p[1] - c[1]));
            low = low.min(c[2] - p[2]);
            high = high.max(c[2] - p[2]);
        }
        let step = std::f64::consts::PI / 6.0;
        let discretised = (r.heading / step).round() * step;
        worst_heading = worst_heading.max(wrap_angle(e.heading - discretised).abs());
        compared += 1;
        let truth = &set.truth[&e.episode_id];
        assert_eq!(truth.locations[0], e.start);
        let end = truth.locations.last().unwrap();
        assert!(
            spatialnav_scenes::distance(end, &e.goal) < 3.0,
            "episode {}",
            e.episode_id
        );
    }
    offsets.sort_by(f64::total_cmp);
    let near = offsets.iter().filter(|&&o| o < 0.02).count() as f64 / offsets.len() as f64;
    let worst = offsets[offsets.len() - 1];
    println!(
        "{compared} R2R-CE episodes on their R2R paths: {:.1} % of {} points within 2 cm, the largest offset {worst:.3} m, camera {low:.2}–{high:.2} m above the path, largest heading difference to the 30° R2R heading {worst_heading:.2e} rad",
        100.0 * near,
        offsets.len()
    );
    assert!(compared > 1800);
    assert!(near > 0.99 && worst < 1.5, "{near} {worst}");
    assert!(low > 0.5 && high < 2.5, "{low} {high}");
    assert!(worst_heading < 1e-3, "{worst_heading}");
}

#[test]
fn bad_vlnce_files_name_the_episode_and_the_field() {
    let dir = std::env::temp_dir().join(format!("spatialnav-vlnce-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let episode = |start: &str| {
        format!(
            r#"{{"episodes": [{{"episode_id": 7, "scene_id": "mp3d/abc/abc.glb", "start_position": {start}, "start_rotation": [0, 0, 0, 1], "goals": [{{"position": [1, 0, 1], "radius": 3.0}}], "instruction": {{"instruction_text": "go"}}}}]}}"#
        )
    };
    for (name, text, expected) in [
        ("nan.json", episode("[NaN, 0, 0]"), "not valid JSON"),
        (
            "string.json",
            episode(r#"["a", 0, 0]"#),
            "episode 0 (episode_id 7): `start_position[0]`: expected a number",
        ),
        (
            "short.json",
            episode("[0, 0]"),
            "`start_position`: expected [x, y, z]",
        ),
        (
            "none.json",
            r#"{"episodes": {}}"#.to_string(),
            "`episodes`: expected a list",
        ),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let e = read_episodes(&path).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(expected), "{e}");
    }
    let good = dir.join("good.json");
    std::fs::write(&good, episode("[1, 2, 3]")).unwrap();
    let e = &read_episodes(&good).unwrap()[0];
    assert_eq!((e.scan.as_str(), e.start), ("abc", [1.0, -3.0, 2.0]));
    assert_eq!(e.heading, 0.0);
}

/// Our FastDTW against the `fastdtw` package that VLN-CE's nDTW calls: the same distances on
/// random paths (values the package computed, `env/tests/data/fastdtw_cases.json`).
#[test]
fn fastdtw_matches_the_package_vlnce_uses() {
    use spatialnav_env::task::metrics::continuous::{dtw, fastdtw};
    let text = include_str!("data/fastdtw_cases.json");
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    let points = |p: &serde_json::Value| -> Vec<[f64; 3]> {
        p.as_array()
            .unwrap()
            .iter()
            .map(|q| std::array::from_fn(|k| q[k].as_f64().unwrap()))
            .collect()
    };
    for case in v["cases"].as_array().unwrap() {
        let (x, y) = (points(&case["x"]), points(&case["y"]));
        let want = case["distance"].as_f64().unwrap();
        let got = fastdtw(&x, &y, 1);
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        assert!(dtw(&x, &y) <= got + 1e-9);
    }
}
