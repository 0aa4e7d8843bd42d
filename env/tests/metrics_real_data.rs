//! The official metrics on real R2R and REVERIE val_unseen episodes, and malformed predictions.
//!
//! Reads `SPATIALNAV_DATA` (or `../shared/data`); without it every test prints why it skips
//! (or fails, with `SPATIALNAV_REQUIRE_DATA=1`).

use std::path::{Path, PathBuf};

use spatialnav_env::task::metrics::{evaluate, score_episode, EvalOptions, EvalReport};
use spatialnav_env::{EpisodeSet, Prediction, PredictionSet, Task};
use spatialnav_scenes::{data_dir_for_test, NavGraphSet};

struct Data {
    dir: PathBuf,
    graphs: NavGraphSet,
}

/// The data directory, holding `r2r/` and every path of `needs`, or `None` after a note.
fn data_with(what: &str, needs: &[&str]) -> Option<Data> {
    let needs: Vec<&str> = ["r2r"].iter().chain(needs).copied().collect();
    let dir = data_dir_for_test(what, &needs)?;
    Some(Data {
        graphs: NavGraphSet::in_data_dir(&dir),
        dir,
    })
}

fn data() -> Option<Data> {
    data_with("R2R val_unseen metrics", &[])
}

fn r2r(d: &Data) -> EpisodeSet {
    EpisodeSet::open(&d.dir, Task::R2r, "val_unseen").expect("R2R val_unseen")
}

fn ids(d: &Data, scan: &str, nodes: &[usize]) -> Vec<String> {
    let g = d.graphs.get(scan).unwrap();
    nodes.iter().map(|&i| g.viewpoint(i).id.clone()).collect()
}

/// The shortest path from the start to the R2R goal, as viewpoint ids.
fn shortest_to_goal(d: &Data, e: &spatialnav_env::Episode) -> Vec<String> {
    let g = d.graphs.get(&e.scan).unwrap();
    let (s, t) = (
        g.require(e.start()).unwrap(),
        g.require(e.path.last().unwrap()).unwrap(),
    );
    ids(d, &e.scan, &g.shortest_path(s, t).unwrap())
}

fn score(
    d: &Data,
    set: &EpisodeSet,
    preds: Vec<Prediction>,
    subset: bool,
) -> spatialnav_env::Result<EvalReport> {
    let preds = PredictionSet::new("test-predictions", preds);
    evaluate(set, &d.graphs, &preds, &EvalOptions { subset })
}

fn close(report: &EvalReport, key: &str, expected: f64) {
    let v = report.summary[key];
    assert!((v - expected).abs() < 1e-9, "{key}: {v} != {expected}");
}

/// Whether `v` printed with enough digits starts with `prefix`.
fn starts(v: f64, prefix: &str) -> bool {
    format!("{v:.12}").starts_with(prefix)
}

#[test]
fn r2r_shortest_path_agent() {
    let Some(d) = data() else { return };
    let set = r2r(&d);
    let preds = set
        .episodes
        .iter()
        .map(|e| Prediction::from_viewpoints(&e.instr_id, shortest_to_goal(&d, e)))
        .collect();
    let r = score(&d, &set, preds, false).unwrap();
    println!("shortest-path agent: {:?}", r.summary);
    assert_eq!(r.episodes, 2349);
    assert_eq!(r.summary.len(), 9);
    assert!(r.warnings.is_empty());
    close(&r, "TL", 9.479686302659548);
    close(&r, "NE", 0.0);
    close(&r, "OE", 0.0);
    close(&r, "SR", 1.0);
    close(&r, "OSR", 1.0);
    close(&r, "SPL", 1.0);
    close(&r, "nDTW", 0.9985834258375851);
    close(&r, "SDTW", 0.9985834258375851);
    assert_eq!(r.per_episode[0].instr_id, set.episodes[0].instr_id);
}

#[test]
fn r2r_stop_at_start_agent() {
    let Some(d) = data() else { return };
    let set = r2r(&d);
    let preds = set
        .episodes
        .iter()
        .map(|e| Prediction::from_viewpoints(&e.instr_id, [e.start()]))
        .collect();
    let r = score(&d, &set, preds, false).unwrap();
    println!("stop agent: {:?}", r.summary);
    close(&r, "TL", 0.0);
    close(&r, "NE", 9.479686302659548);
    close(&r, "SR", 0.0);
    close(&r, "SPL", 0.0);
    assert!(starts(r.summary["nDTW"], "0.2254"), "{}", r.summary["nDTW"]);
}

#[test]
fn r2r_reference_path_agent() {
    let Some(d) = data() else { return };
    let set = r2r(&d);
    let preds = set
        .episodes
        .iter()
        .map(|e| Prediction::from_viewpoints(&e.instr_id, e.path.clone()))
        .collect();
    let r = score(&d, &set, preds, false).unwrap();
    println!("reference agent: {:?}", r.summary);
    assert!(starts(r.summary["SPL"], "0.9984"), "{}", r.summary["SPL"]);
    close(&r, "SR", 1.0);
    close(&r, "nDTW", 1.0);
    close(&r, "CLS", 1.0);
    // Turning in place (repeating viewpoints) changes neither TL nor SPL.
    let turning = set
        .episodes
        .iter()
        .map(|e| {
            let mut vps = Vec::new();
            for v in &e.path {
                vps.push(v.clone());
                vps.push(v.clone());
            }
            Prediction::from_viewpoints(&e.instr_id, vps)
        })
        .collect();
    let t = score(&d, &set, turning, false).unwrap();
    close(&t, "TL", r.summary["TL"]);
    close(&t, "SPL", r.summary["SPL"]);
    close(&t, "CLS", 1.0);
    // Each repeat is matched with its own reference node at cost 0.
    close(&t, "nDTW", 1.0);
}

#[test]
fn reverie_oracle_agent() {
    let Some(d) = data_with("REVERIE val_unseen metrics", &["reverie"]) else {
        return;
    };
    // With `reverie/` present the episodes must load: a broken release is a failure, not a skip.
    let set = EpisodeSet::open(&d.dir, Task::Reverie, "val_unseen").expect("REVERIE val_unseen");
    let preds: Vec<Prediction> = set
        .episodes
        .iter()
        .map(|e| {
            let g = d.graphs.get(&e.scan).unwrap();
            let s = g.require(e.start()).unwrap();
            let target = e.target.as_ref().unwrap();
            let nearest = target
                .viewpoints
                .iter()
                .filter_map(|v| g.index_of(v))
                .min_by(|&a, &b| {
                    g.shortest_distance(s, a)
                        .total_cmp(&g.shortest_distance(s, b))
                })
                .unwrap();
            let path = ids(&d, &e.scan, &g.shortest_path(s, nearest).unwrap());
            Prediction::from_viewpoints(&e.instr_id, path).with_object(target.obj_id.clone())
        })
        .collect();
    let r = score(&d, &set, preds.clone(), false).unwrap();
    println!(
        "REVERIE oracle agent ({} episodes): {:?}",
        r.episodes, r.summary
    );
    assert_eq!(r.summary.len(), 6);
    close(&r, "SR", 1.0);
    close(&r, "OSR", 1.0);
    close(&r, "RGS", 1.0);
    close(&r, "RGSPL", r.summary["SPL"]);
    assert!(r.summary["SPL"] > 0.9 && r.summary["SPL"] <= 1.0);
    // A wrong object keeps navigation success and loses grounding.
    let wrong = preds
        .into_iter()
        .map(|p| {
            let id = format!("{}x", p.pred_obj_id.clone().unwrap());
            p.with_object(id)
        })
        .collect();
    let w = score(&d, &set, wrong, false).unwrap();
    close(&w, "SR", 1.0);
    close(&w, "RGS", 0.0);
    close(&w, "RGSPL", 0.0);
}

#[test]
fn missing_unknown_and_repeated_ids() {
    let Some(d) = data() else { return };
    let set = r2r(&d);
    let mut preds: Vec<Prediction> = set.episodes[..5]
        .iter()
        .map(|e| Prediction::from_viewpoints(&e.instr_id, [e.start()]))
        .collect();
    let e = score(&d, &set, preds.clone(), false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2344 of 2349 episodes") && e.contains(&set.episodes[5].instr_id),
        "{e}"
    );
    assert!(e.contains("subset"), "{e}");

    preds.push(Prediction::from_viewpoints("999999_0", ["x"]));
    let mut again = preds[1].clone();
    again.trajectory.push(("nowhere".into(), 0.0, 0.0));
    preds.push(again);
    let r = score(&d, &set, preds, true).unwrap();
    assert_eq!(r.episodes, 5);
    assert_eq!(r.warnings.len(), 2, "{:?}", r.warnings);
    assert!(r.warnings[0].contains("999999_0"), "{:?}", r.warnings);
    let dup = &r.warnings[1];
    assert!(
        dup.contains(&set.episodes[1].instr_id) && dup.contains("first"),
        "{dup}"
    );

    let e = score(
        &d,
        &set,
        vec![Prediction::from_viewpoints("999999_0", ["x"])],
        true,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("none of its 1 predictions"), "{e}");
}

#[test]
fn invalid_trajectories_name_the_instruction() {
    let Some(d) = data() else { return };
    let set = r2r(&d);
    let e0 = &set.episodes[0];
    let g = d.graphs.get(&e0.scan).unwrap();

    let wrong_start = score_episode(e0, &g, &e0.path[1..], None)
        .unwrap_err()
        .to_string();
    assert!(
        wrong_start.contains(&e0.instr_id)
            && wrong_start.contains(e0.start())
            && wrong_start.contains(&e0.path[1]),
        "{wrong_start}"
    );

    let unknown = score_episode(e0, &g, &[e0.start(), "not-a-viewpoint"], None)
        .unwrap_err()
        .to_string();
    assert!(
        unknown.contains(&e0.instr_id) && unknown.contains("not-a-viewpoint"),
        "{unknown}"
    );

    let s = g.require(e0.start()).unwrap();
    let far = (0..g.len())
        .find(|&v| v != s && !g.is_edge(s, v) && g.shortest_distance(s, v).is_finite())
        .unwrap();
    let far_id = g.viewpoint(far).id.as_str();
    let jump = score_episode(e0, &g, &[e0.start(), far_id], None)
        .unwrap_err()
        .to_string();
    assert!(
        jump.contains(&e0.instr_id) && jump.contains(e0.start()) && jump.contains(far_id),
        "{jump}"
    );

    let empty: [&str; 0] = [];
    let e = score_episode(e0, &g, &empty, None).unwrap_err().to_string();
    assert!(e.contains(&e0.instr_id) && e.contains("empty"), "{e}");

    // Through evaluate the error also names the prediction set.
    let mut preds: Vec<Prediction> = set
        .episodes
        .iter()
        .map(|e| Prediction::from_viewpoints(&e.instr_id, [e.start()]))
        .collect();
    preds[3] = Prediction::from_viewpoints(
        &set.episodes[3].instr_id,
        set.episodes[3].path[1..].to_vec(),
    );
    let e = score(&d, &set, preds, false).unwrap_err().to_string();
    assert!(
        e.contains("test-predictions") && e.contains(&set.episodes[3].instr_id),
        "{e}"
    );
}

#[test]
fn malformed_prediction_files() {
    let Some(d) = data() else { return };
    let set = r2r(&d);
    let dir = std::env::temp_dir().join(format!("spatialnav-metrics-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, text: &str| -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let read_err = |p: &Path| PredictionSet::read(p).unwrap_err().to_string();

    let p = write("not_json.json", "[{\"instr_id\": ");
    let e = read_err(&p);
    assert!(
        e.contains("not_json.json") && e.contains("not valid JSON"),
        "{e}"
    );

    let id = &set.episodes[0].instr_id;
    let p = write(
        "bad_heading.json",
        &format!(
            r#"[{{"instr_id":"{id}","trajectory":[["{}",0,0]]}},{{"instr_id":"{id}","trajectory":[["a","north",0]]}}]"#,
            set.episodes[0].start()
        ),
    );
    let e = read_err(&p);
    assert!(
        e.contains("bad_heading.json")
            && e.contains("record 1")
            && e.contains("\"trajectory\"[0][1]"),
        "{e}"
    );

    let p = write(
        "bad_traj.json",
        r#"[{"instr_id":"1_0","trajectory":{"a":1}}]"#,
    );
    let e = read_err(&p);
    assert!(
        e.contains("record 0 (instr_id 1_0)") && e.contains("field \"trajectory\""),
        "{e}"
    );

    let p = write("no_file.json", "");
    std::fs::remove_file(&p).unwrap();
    assert!(read_err(&p).contains("no_file.json"));

    // A well-formed file round-trips through evaluate.
    let body: Vec<String> = set
        .episodes
        .iter()
        .map(|e| {
            format!(
                r#"{{"instr_id":"{}","trajectory":[["{}",0.0,0.0]]}}"#,
                e.instr_id,
                e.start()
            )
        })
        .collect();
    let p = write("stop.json", &format!("[{}]", body.join(",")));
    let preds = PredictionSet::read(&p).unwrap();
    let r = evaluate(&set, &d.graphs, &preds, &EvalOptions::default()).unwrap();
    assert_eq!(r.episodes, set.len());
    let line = serde_json::to_string(&r.per_episode[0]).unwrap();
    assert!(
        line.starts_with(r#"{"instr_id":"#) && line.contains(r#""nDTW":"#),
        "{line}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
