//! Synthetic episodes: path constraints, faithful and distinct instructions, determinism and a
//! round trip through the R2R and REVERIE loaders, on a hand-made house and on 50 procedural
//! houses.

#[path = "../src/synthetic/fixture.rs"]
mod fixture;

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::Arc;

use spatialnav_env::synthetic::instructions::normalise;
use spatialnav_env::synthetic::paths::{
    changes_floor, follows_edges, path_length, rooms_visited, R2R_EDGES, R2R_LENGTH, REVERIE_EDGES,
    RXR_MIN_LENGTH,
};
use spatialnav_env::synthetic::visibility::{is_reverie_goal, viewpoint_floor};
use spatialnav_env::synthetic::{
    check_faithful, house_episodes, EpisodeCounts, HouseEpisodes, Mention, RxrRecord,
};
use spatialnav_env::{EpisodeSet, Task, VisibleObjects};
use spatialnav_scenes::exploration::visible_objects;
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::{NavGraph, NavGraphSet, Scene};

const COUNTS: EpisodeCounts = EpisodeCounts {
    r2r: 6,
    reverie: 4,
    rxr: 3,
};

/// A fresh folder under the system's temporary directory.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "spatialnav-synthetic-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A procedural house with its sightings (1500 rays per viewpoint, 12 m range).
fn generated(seed: u64) -> (Scene, Vec<Vec<(u32, usize)>>) {
    let scene = generate(seed, &HouseConfig::default()).unwrap();
    let positions: Vec<[f64; 3]> = scene
        .graph
        .viewpoints()
        .iter()
        .map(|v| v.position)
        .collect();
    let visible = visible_objects(&scene.mesh, &positions, 1500, 1, 12.0).unwrap();
    (scene, visible)
}

/// Checks every path constraint and every instruction of a house's episodes.
fn check_house(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    eps: &HouseEpisodes,
) -> Result<(), String> {
    let g = &scene.graph;
    let ctx = |kind: &str, k: usize, e: String| format!("{} {kind} {k}: {e}", scene.id());
    // R2R.
    let mut seen = BTreeSet::new();
    for (k, (rec, src)) in eps.r2r.iter().zip(&eps.r2r_sources).enumerate() {
        let p = &src.path;
        if !follows_edges(g, p) || !R2R_EDGES.contains(&(p.len() - 1)) {
            return Err(ctx("r2r", k, format!("bad path {p:?}")));
        }
        let l = path_length(g, p);
        if !(R2R_LENGTH.0..=R2R_LENGTH.1).contains(&l) || (rec.distance - l).abs() > 0.006 {
            return Err(ctx(
                "r2r",
                k,
                format!("length {l}, distance {}", rec.distance),
            ));
        }
        if !seen.insert(p.clone()) {
            return Err(ctx("r2r", k, "duplicate path".into()));
        }
        if rec.instructions.len() != 3 || src.instructions.len() != 3 {
            return Err(ctx("r2r", k, "not 3 instructions".into()));
        }
        for i in &src.instructions {
            check_faithful(scene, p, i, visible).map_err(|e| ctx("r2r", k, e))?;
        }
        let norm: BTreeSet<String> = rec.instructions.iter().map(|t| normalise(t)).collect();
        if norm.len() != 3 {
            return Err(ctx(
                "r2r",
                k,
                format!("instructions read alike: {:#?}", rec.instructions),
            ));
        }
    }
    // REVERIE.
    let mut seen = BTreeSet::new();
    for (k, (rec, src)) in eps.reverie.iter().zip(&eps.reverie_sources).enumerate() {
        let p = &src.path;
        if !follows_edges(g, p) || !REVERIE_EDGES.contains(&(p.len() - 1)) {
            return Err(ctx("reverie", k, format!("bad path {p:?}")));
        }
        if !seen.insert(p.clone()) {
            return Err(ctx("reverie", k, "duplicate path".into()));
        }
        let o = scene
            .ground_truth
            .object(rec.obj_id)
            .ok_or_else(|| ctx("reverie", k, "no target".into()))?;
        if o.category.is_structural() {
            return Err(ctx("reverie", k, format!("structural target {}", o.name)));
        }
        let goal = *p.last().unwrap();
        if !is_reverie_goal(scene, visible, goal, o) {
            return Err(ctx("reverie", k, "the goal does not see the target".into()));
        }
        let entry = &eps.reverie_visible[&format!("{}_{}", scene.id(), rec.path.last().unwrap())];
        let listed = &entry[rec.path.last().unwrap()];
        if listed
            .get(&rec.obj_id.to_string())
            .is_none_or(|b| b.visible_pos.is_empty())
        {
            return Err(ctx(
                "reverie",
                k,
                "the goal's visible list lacks the target".into(),
            ));
        }
        for i in src.instructions.iter().chain(&src.long_instructions) {
            check_faithful(scene, p, i, visible).map_err(|e| ctx("reverie", k, e))?;
            if !i.text.contains(&o.name) {
                return Err(ctx(
                    "reverie",
                    k,
                    format!("the target {} is not named: {}", o.name, i.text),
                ));
            }
        }
        let room_named = src.instructions.iter().all(|i| {
            i.mentions
                .iter()
                .any(|m| matches!(m, Mention::Room { room, .. } if *room == o.room))
        });
        let speakable = spatialnav_env::synthetic::route::room_name(scene, o.room).is_some();
        if speakable && !room_named {
            return Err(ctx(
                "reverie",
                k,
                "an instruction does not name the target's room".into(),
            ));
        }
        let norm: BTreeSet<String> = rec.instructions.iter().map(|t| normalise(t)).collect();
        if norm.len() != rec.instructions.len() {
            return Err(ctx(
                "reverie",
                k,
                format!("instructions read alike: {:#?}", rec.instructions),
            ));
        }
    }
    // RxR.
    for (k, (rec, src)) in eps.rxr.iter().zip(&eps.rxr_sources).enumerate() {
        let p = &src.path;
        if !follows_edges(g, p) || path_length(g, p) < RXR_MIN_LENGTH || rooms_visited(scene, p) < 2
        {
            return Err(ctx("rxr", k, format!("bad path {p:?}")));
        }
        check_faithful(scene, p, &src.instructions[0], visible).map_err(|e| ctx("rxr", k, e))?;
        if rec.instruction.matches(". ").count() < 2 {
            return Err(ctx("rxr", k, format!("too short: {}", rec.instruction)));
        }
    }
    Ok(())
}

/// The scene's graph again, for a [`NavGraphSet`] (which owns its graphs).
fn graph_copy(scene: &Scene) -> NavGraph {
    let g = &scene.graph;
    let edges: Vec<(usize, usize)> = (0..g.len())
        .flat_map(|a| g.neighbours(a).iter().map(move |e| (a, e.to)))
        .collect();
    NavGraph::new(scene.id(), g.viewpoints().to_vec(), &edges)
}

/// Writes the episodes, reads them back with the crate's loaders and compares.
fn round_trip(scene: &Scene, eps: &HouseEpisodes, name: &str) {
    let dir = temp_dir(name);
    let files = eps.write(&dir, "synthetic").unwrap();
    let graphs = NavGraphSet::new(&dir);
    graphs.insert(graph_copy(scene));

    let r2r = EpisodeSet::read_r2r(&files.r2r, "synthetic").unwrap();
    assert_eq!(r2r.len(), 3 * eps.r2r.len());
    r2r.validate(&graphs).unwrap();
    for rec in &eps.r2r {
        for (k, text) in rec.instructions.iter().enumerate() {
            let e = r2r.get(&format!("{}_{k}", rec.path_id)).unwrap();
            assert_eq!(
                (&e.path, &e.instruction, e.heading, e.distance),
                (&rec.path, text, rec.heading, rec.distance)
            );
            assert_eq!(e.scan, scene.id());
        }
    }

    let visible = Arc::new(VisibleObjects::read(&files.reverie_visible).unwrap());
    let reverie = EpisodeSet::read_reverie(&files.reverie, "synthetic", visible).unwrap();
    assert_eq!(
        reverie.len(),
        eps.reverie
            .iter()
            .map(|r| r.instructions.len())
            .sum::<usize>()
    );
    reverie.validate(&graphs).unwrap();
    for rec in &eps.reverie {
        let e = reverie.get(&format!("{}_0", rec.id)).unwrap();
        let target = e.target.as_ref().unwrap();
        assert_eq!(target.obj_id, rec.obj_id.to_string());
        assert!(target.viewpoints.contains(rec.path.last().unwrap()));
        assert_eq!(e.instruction, rec.instructions[0]);
    }
    // The folder is laid out as EpisodeSet::open expects.
    assert_eq!(
        EpisodeSet::open(&dir, Task::R2r, "synthetic")
            .unwrap()
            .len(),
        r2r.len()
    );
    assert_eq!(
        EpisodeSet::open(&dir, Task::Reverie, "synthetic")
            .unwrap()
            .len(),
        reverie.len()
    );

    let text = std::fs::read_to_string(&files.rxr).unwrap();
    let rxr: Vec<RxrRecord> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rxr.len(), eps.rxr.len());
    for (a, b) in rxr.iter().zip(&eps.rxr) {
        assert_eq!(a.split, "synthetic");
        assert_eq!(
            (&a.path, &a.instruction, a.path_id, &a.language),
            (&b.path, &b.instruction, b.path_id, &b.language)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fixture_house_episodes_are_valid_and_round_trip() {
    let scene = fixture::house();
    let visible = fixture::visible(&scene);
    let eps = house_episodes(
        &scene,
        &visible,
        EpisodeCounts {
            r2r: 20,
            reverie: 12,
            rxr: 8,
        },
        3,
        1000,
    );
    assert_eq!(
        (eps.r2r.len(), eps.reverie.len(), eps.rxr.len()),
        (20, 12, 8)
    );
    check_house(&scene, &visible, &eps).unwrap();
    round_trip(&scene, &eps, "fixture");
}

#[test]
fn same_inputs_give_byte_identical_files() {
    let (scene, visible) = generated(7);
    let a = house_episodes(&scene, &visible, COUNTS, 42, 0);
    let b = house_episodes(&scene, &visible, COUNTS, 42, 0);
    let (da, db) = (temp_dir("det-a"), temp_dir("det-b"));
    let (fa, fb) = (a.write(&da, "x").unwrap(), b.write(&db, "x").unwrap());
    for (x, y) in [
        (fa.r2r, fb.r2r),
        (fa.reverie, fb.reverie),
        (fa.reverie_visible, fb.reverie_visible),
        (fa.rxr, fb.rxr),
    ] {
        assert_eq!(
            std::fs::read(&x).unwrap(),
            std::fs::read(&y).unwrap(),
            "{}",
            x.display()
        );
    }
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    // A generated house rebuilt from its seed gives the same episodes again.
    let (scene2, visible2) = generated(7);
    let c = house_episodes(&scene2, &visible2, COUNTS, 42, 0);
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&c).unwrap()
    );
    let other = house_episodes(&scene, &visible, COUNTS, 43, 0);
    assert_ne!(a.r2r, other.r2r);
    let _ = std::fs::remove_dir_all(&da);
    let _ = std::fs::remove_dir_all(&db);
}

#[test]
fn generated_houses_give_valid_faithful_episodes() {
    let mut all = HouseEpisodes::default();
    let mut path_id = 0;
    let (mut short, mut floor_changes, mut multi_floor_rxr) = (Vec::new(), 0, 0);
    for seed in 0..50 {
        let (scene, visible) = generated(seed);
        let eps = house_episodes(&scene, &visible, COUNTS, seed, path_id);
        check_house(&scene, &visible, &eps).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        if (eps.r2r.len(), eps.reverie.len(), eps.rxr.len())
            != (COUNTS.r2r, COUNTS.reverie, COUNTS.rxr)
        {
            short.push((seed, eps.r2r.len(), eps.reverie.len(), eps.rxr.len()));
        }
        let floors: BTreeSet<_> = (0..scene.graph.len())
            .map(|v| viewpoint_floor(&scene, v))
            .collect();
        if floors.len() > 1 {
            for s in &eps.rxr_sources {
                multi_floor_rxr += 1;
                floor_changes += usize::from(changes_floor(&scene, &s.path));
            }
        }
        path_id = eps.next_path_id;
        if seed < 3 {
            round_trip(&scene, &eps, &format!("house{seed}"));
        }
        all.extend(eps);
    }
    // Houses are big enough for these counts nearly always.
    assert!(
        short.len() <= 5,
        "houses that gave fewer episodes: {short:?}"
    );
    assert!(all.r2r.len() >= 45 * COUNTS.r2r, "{}", all.r2r.len());
    // RxR paths change floor in most multi-floor houses.
    assert!(
        floor_changes * 2 >= multi_floor_rxr,
        "{floor_changes} of {multi_floor_rxr}"
    );
    // Ids are unique over all houses.
    let ids: BTreeSet<u64> = all
        .r2r
        .iter()
        .map(|r| r.path_id)
        .chain(all.reverie.iter().map(|r| r.path_id))
        .chain(all.rxr.iter().map(|r| r.path_id))
        .collect();
    assert_eq!(ids.len(), all.r2r.len() + all.reverie.len() + all.rxr.len());
    assert_eq!(all.next_path_id as usize, ids.len());
}

/// Prints a few instructions of a generated house (`cargo test -- --nocapture examples`).
#[test]
fn examples() {
    let (scene, visible) = generated(4);
    let eps = house_episodes(
        &scene,
        &visible,
        EpisodeCounts {
            r2r: 1,
            reverie: 1,
            rxr: 1,
        },
        1,
        0,
    );
    for r in &eps.r2r {
        println!("R2R {} ({} m):", r.path_id, r.distance);
        for i in &r.instructions {
            println!("  - {i}");
        }
    }
    for r in &eps.reverie {
        println!(
            "REVERIE {}:\n  - {}\n  long: {}",
            r.id,
            r.instructions.join("\n  - "),
            r.instructions_l[0]
        );
    }
    for r in &eps.rxr {
        println!("RxR {}:\n  {}", r.path_id, r.instruction);
    }
    assert!(!eps.r2r.is_empty() && !eps.reverie.is_empty() && !eps.rxr.is_empty());
}
