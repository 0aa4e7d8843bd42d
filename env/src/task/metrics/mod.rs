//! The official discrete VLN metrics, computed as the official evaluators compute them.
//!
//! - R2R (Matterport3DSimulator `tasks/R2R/eval.py`, google-research `r4r/dtw.py` and
//!   `r4r/cls.py`): TL, NE, OE, OSR, SR, SPL, nDTW, SDTW, CLS; see [`R2rMetrics`].
//! - REVERIE (YuankaiQi/REVERIE `tasks/REVERIE/eval_release.py`): TL, OSR, SR, SPL, RGS,
//!   RGSPL; see [`ReverieMetrics`] and the [`reverie`] module for what the official evaluator
//!   weighs SPL by.
//!
//! Distances are [`NavGraph::shortest_distance`]s over the included viewpoints, as the official
//! `load_nav_graphs` and `nx.all_pairs_dijkstra_path_length` give them. Summaries are means over
//! instructions; rates are in 0–1.
//!
//! Where the official scripts crash, this module returns an error or defines the case, always
//! saying so:
//! - a trajectory that moves between two viewpoints not joined by an edge: an error naming the
//!   instruction and both viewpoints (R2R `eval.py` re-raises a `KeyError`; REVERIE's evaluator
//!   does not check, and its TL would silently count the shortest distance);
//! - a trajectory that does not start at the episode's start, or names a viewpoint that is not
//!   in the scan's graph: an error (the official `assert` / `KeyError`);
//! - a repeated consecutive viewpoint in CLS: a step of length 0 (`r4r` raises `KeyError`);
//! - SPL when both the trajectory and the shortest path have length 0: the weight is 1
//!   (the official division by zero).

pub mod continuous;
pub mod dtw;
pub mod r2r;
pub mod reverie;

use std::collections::{BTreeMap, BTreeSet, HashMap};

use rayon::prelude::*;
use serde::Serialize;
use spatialnav_scenes::{NavGraph, NavGraphSet};

pub use dtw::SUCCESS_DISTANCE;
pub use r2r::R2rMetrics;
pub use reverie::ReverieMetrics;

use crate::error::{EnvError, Result};
use crate::task::episode::{Episode, EpisodeSet, Task};
use crate::task::predictions::PredictionSet;

/// The summary keys of R2R, in report order.
pub const R2R_METRICS: [&str; 9] = ["TL", "NE", "OE", "OSR", "SR", "SPL", "nDTW", "SDTW", "CLS"];

/// The summary keys of REVERIE, in report order.
pub const REVERIE_METRICS: [&str; 6] = ["TL", "OSR", "SR", "SPL", "RGS", "RGSPL"];

/// The summary keys of a task, in report order.
pub fn metric_names(task: Task) -> &'static [&'static str] {
    match task {
        Task::R2r => &R2R_METRICS,
        Task::Reverie => &REVERIE_METRICS,
    }
}

/// How metric `name` is reported: `"m"` for lengths, `""` for counts, `"%"` for ratios
/// (stored in 0–1, shown in percent).
pub fn metric_unit(name: &str) -> &'static str {
    match name {
        "TL" | "NE" | "OE" => "m",
        "collisions" | "steps" => "",
        _ => "%",
    }
}

/// The metrics of one episode, by task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Metrics {
    /// R2R's metrics.
    R2r(R2rMetrics),
    /// REVERIE's metrics.
    Reverie(ReverieMetrics),
}

/// The score of one episode; serialises flat, as `{"instr_id": …, "TL": …, …}` (one line of a
/// per-episode JSONL file).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeScore {
    /// The instruction id.
    pub instr_id: String,
    /// The number of trajectory entries after the start (`len(trajectory) − 1`, turns in place
    /// included).
    pub steps: usize,
    /// The metrics.
    #[serde(flatten)]
    pub metrics: Metrics,
}

impl EpisodeScore {
    /// The metrics by their summary names, in [`metric_names`] order.
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        match &self.metrics {
            Metrics::R2r(m) => m.values().to_vec(),
            Metrics::Reverie(m) => m.values().to_vec(),
        }
    }

    /// One metric by its summary name (`"SPL"`, `"nDTW"`, …).
    pub fn get(&self, name: &str) -> Option<f64> {
        self.values()
            .into_iter()
            .find(|(k, _)| *k == name)
            .map(|(_, v)| v)
    }
}

/// How predictions are matched with episodes.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct EvalOptions {
    /// Score only the episodes that have a prediction, instead of failing when some lack one.
    pub subset: bool,
}

/// The result of scoring a prediction set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// The task name (`r2r`, `reverie`).
    pub task: String,
    /// The split name.
    pub split: String,
    /// The mean of each metric over the scored episodes, keyed by [`metric_names`].
    pub summary: BTreeMap<String, f64>,
    /// The number of episodes scored.
    pub episodes: usize,
    /// Each scored episode, in the split's order.
    pub per_episode: Vec<EpisodeScore>,
    /// Predictions that were ignored, naming their ids.
    pub warnings: Vec<String>,
}

/// Scores one trajectory of an episode (viewpoint ids, start first, repeats for turns in place)
/// on the episode scan's graph; `pred_obj_id` is REVERIE's predicted object.
///
/// Errors, naming the instruction: an empty trajectory, a viewpoint not in the graph, a first
/// viewpoint other than the episode's start, a move between viewpoints not joined by an edge,
/// a graph of another scan, an episode whose reference path is not a walk on the graph.
pub fn score_episode<S: AsRef<str>>(
    episode: &Episode,
    graph: &NavGraph,
    trajectory: &[S],
    pred_obj_id: Option<&str>,
) -> Result<EpisodeScore> {
    let id = &episode.instr_id;
    let fail = |message: String| EnvError::Predictions(format!("instr_id {id}: {message}"));
    if graph.scan() != episode.scan {
        return Err(EnvError::Config(format!(
            "instr_id {id}: the episode is in scan {} but was given the graph of scan {}",
            episode.scan,
            graph.scan()
        )));
    }
    let viewpoints: Vec<&str> = trajectory.iter().map(AsRef::as_ref).collect();
    let Some(&first) = viewpoints.first() else {
        return Err(fail(
            "the trajectory is empty; it must start at the episode's start viewpoint".into(),
        ));
    };
    let mut nodes = Vec::with_capacity(viewpoints.len());
    for (k, &v) in viewpoints.iter().enumerate() {
        let node = graph.index_of(v).ok_or_else(|| {
            fail(format!(
                "trajectory[{k}]: viewpoint {v} is not a viewpoint of scan {}'s navigation graph",
                episode.scan
            ))
        })?;
        nodes.push(node);
    }
    if first != episode.start() {
        return Err(fail(format!(
            "the trajectory must start at the episode's start viewpoint {}, but starts at {first}",
            episode.start()
        )));
    }
    for (k, w) in nodes.windows(2).enumerate() {
        if w[0] != w[1] && !graph.is_edge(w[0], w[1]) {
            return Err(fail(format!(
                "trajectory[{k}] → trajectory[{}] moves from viewpoint {} to viewpoint {}, which no edge of scan {}'s navigation graph joins",
                k + 1,
                viewpoints[k],
                viewpoints[k + 1],
                episode.scan
            )));
        }
    }
    let reference = episode
        .path
        .iter()
        .map(|v| graph.index_of(v))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| {
            fail(format!(
                "a reference viewpoint is not in scan {}'s graph",
                episode.scan
            ))
        })?;
    let bad_reference = || fail("the reference path is not a walk along edges of the graph".into());
    let metrics = match (episode.task, &episode.target) {
        (Task::R2r, _) => {
            Metrics::R2r(r2r::score(graph, &nodes, &reference).ok_or_else(bad_reference)?)
        }
        (Task::Reverie, Some(target)) => {
            let goals: Vec<&str> = target.viewpoints.iter().map(String::as_str).collect();
            Metrics::Reverie(
                reverie::score(
                    graph,
                    &viewpoints,
                    &nodes,
                    &reference,
                    &goals,
                    &target.obj_id,
                    pred_obj_id,
                )
                .ok_or_else(bad_reference)?,
            )
        }
        (Task::Reverie, None) => {
            return Err(fail("a REVERIE episode without a target object".into()))
        }
    };
    Ok(EpisodeScore {
        instr_id: id.clone(),
        steps: viewpoints.len() - 1,
        metrics,
    })
}

/// The mean of each metric of a task over episode scores (episodes of another task are left
/// out; a metric with no episode is left out of the summary).
pub fn summarize(task: Task, scores: &[EpisodeScore]) -> BTreeMap<String, f64> {
    let mut sums: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for s in scores {
        let same_task = matches!(
            (&s.metrics, task),
            (Metrics::R2r(_), Task::R2r) | (Metrics::Reverie(_), Task::Reverie)
        );
        if !same_task {
            continue;
        }
        for (k, v) in s.values() {
            let e = sums.entry(k.to_string()).or_insert((0.0, 0));
            e.0 += v;
            e.1 += 1;
        }
    }
    sums.into_iter()
        .map(|(k, (sum, n))| (k, sum / n as f64))
        .collect()
}

/// Scores a prediction set against the episodes of a split, in parallel over episodes.
///
/// Matching follows [`PredictionSet::match_episodes`]: unknown and repeated ids are warnings,
/// missing episodes an error unless `options.subset`. The first failing episode (in the split's
/// order) fails the whole evaluation, so the error does not depend on the thread count.
pub fn evaluate(
    episodes: &EpisodeSet,
    graphs: &NavGraphSet,
    predictions: &PredictionSet,
    options: &EvalOptions,
) -> Result<EvalReport> {
    let matched = predictions.match_episodes(episodes, options.subset)?;
    let scans: Vec<String> = matched
        .pairs
        .iter()
        .map(|(e, _)| e.scan.clone())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let loaded: HashMap<&str, _> = scans
        .iter()
        .map(String::as_str)
        .zip(graphs.load(&scans)?)
        .collect();
    let source = predictions.source().display().to_string();
    let results: Vec<Result<EpisodeScore>> = spatialnav_scenes::worker_pool::install(|| {
        matched
            .pairs
            .par_iter()
            .map(|(episode, prediction)| {
                let graph = &loaded[episode.scan.as_str()];
                let viewpoints = prediction.viewpoints();
                score_episode(
                    episode,
                    graph,
                    &viewpoints,
                    prediction.pred_obj_id.as_deref(),
                )
                .map_err(|e| match e {
                    EnvError::Predictions(m) => EnvError::Predictions(format!("{source}: {m}")),
                    other => other,
                })
            })
            .collect()
    });
    let per_episode = results.into_iter().collect::<Result<Vec<_>>>()?;
    Ok(EvalReport {
        task: episodes.task.name().to_string(),
        split: episodes.split.clone(),
        summary: summarize(episodes.task, &per_episode),
        episodes: per_episode.len(),
        per_episode,
        warnings: matched.warnings,
    })
}

/// TL: the sum of shortest distances between consecutive viewpoints, accumulated in order as
/// the official loop does (a repeated viewpoint adds d(v, v) = 0).
fn path_length(graph: &NavGraph, nodes: &[usize]) -> f64 {
    let mut total = 0.0;
    for w in nodes.windows(2) {
        total += graph.shortest_distance(w[0], w[1]);
    }
    total
}

/// The SPL weight `shortest / max(taken, shortest)`; 1 when both are 0, where the official
/// scripts divide by zero (an agent that is at the goal and stays there took the best path).
fn spl_weight(shortest: f64, taken: f64) -> f64 {
    let longest = taken.max(shortest);
    if longest > 0.0 {
        shortest / longest
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::episode::ObjectGoal;
    use spatialnav_scenes::Viewpoint;

    /// v0 – v1 – v2 – v3 – v4 on a line, 2 m apart, plus v5 off v1 (1 m) and an isolated v6.
    fn graph() -> NavGraph {
        let mut vps: Vec<Viewpoint> = (0..5)
            .map(|i| Viewpoint {
                id: format!("v{i}"),
                position: [2.0 * i as f64, 0.0, 0.0],
                height: None,
            })
            .collect();
        vps.push(Viewpoint {
            id: "v5".into(),
            position: [2.0, 1.0, 0.0],
            height: None,
        });
        vps.push(Viewpoint {
            id: "v6".into(),
            position: [9.0, 9.0, 0.0],
            height: None,
        });
        NavGraph::new("line", vps, &[(0, 1), (1, 2), (2, 3), (3, 4), (1, 5)])
    }

    fn episode(task: Task, path: &[&str]) -> Episode {
        Episode {
            task,
            instr_id: "7_0".into(),
            path_id: "7".into(),
            scan: "line".into(),
            path: path.iter().map(|s| s.to_string()).collect(),
            heading: 0.0,
            instruction: String::new(),
            distance: 0.0,
            target: (task == Task::Reverie).then(|| ObjectGoal {
                obj_id: "42".into(),
                viewpoints: vec!["v3".into(), "v4".into()],
            }),
        }
    }

    fn r2r(trajectory: &[&str]) -> R2rMetrics {
        let e = episode(Task::R2r, &["v0", "v1", "v2", "v3"]);
        match score_episode(&e, &graph(), trajectory, None)
            .unwrap()
            .metrics
        {
            Metrics::R2r(m) => m,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn r2r_success_is_strict_and_oracle_counts_every_visit() {
        // Ends at v2, exactly 2 m from the goal v3: a success.
        let m = r2r(&["v0", "v1", "v2"]);
        assert_eq!(
            (m.trajectory_length, m.nav_error, m.success),
            (4.0, 2.0, 1.0)
        );
        assert_eq!(m.spl, 1.0);
        // Ends at v1, 4 m away and never closer: neither success nor oracle success.
        let m = r2r(&["v0", "v1"]);
        assert_eq!(
            (m.success, m.oracle_error, m.oracle_success),
            (0.0, 4.0, 0.0)
        );
        // Goes to the goal and back to v1: oracle success, no success.
        let m = r2r(&["v0", "v1", "v2", "v3", "v2", "v1"]);
        assert_eq!(
            (m.success, m.oracle_success, m.oracle_error),
            (0.0, 1.0, 0.0)
        );
        assert_eq!(m.trajectory_length, 10.0);
        assert_eq!(m.sdtw, 0.0);
    }

    #[test]
    fn r2r_spl_uses_the_shortest_distance_and_turns_cost_nothing() {
        // A detour v1 → v5 → v1 (1 m each way) and turns in place: TL 8, shortest 6.
        let g = graph();
        let m = r2r(&["v0", "v0", "v1", "v5", "v1", "v1", "v2", "v3"]);
        let detour = 2.0 + 1.0 + 1.0 + 2.0 + 2.0;
        assert!((m.trajectory_length - detour).abs() < 1e-12);
        assert!((m.spl - 6.0 / detour).abs() < 1e-12);
        assert_eq!(m.nav_error, 0.0);
        let nodes = [0, 0, 1, 5, 1, 1, 2, 3];
        let reference = [0, 1, 2, 3];
        assert_eq!(m.ndtw, dtw::ndtw(&g, &nodes, &reference));
        assert_eq!(Some(m.cls), dtw::cls(&g, &[0, 1, 5, 1, 2, 3], &reference));
    }

    #[test]
    fn sdtw_counts_an_end_exactly_at_the_threshold_as_success() {
        // v0 – v1 – v2 (2 m each) with the goal 3 m beyond v2: NE = 3.0 fails SR, passes SDTW.
        let vps = [0.0, 2.0, 4.0, 7.0]
            .iter()
            .enumerate()
            .map(|(i, &x)| Viewpoint {
                id: format!("v{i}"),
                position: [x, 0.0, 0.0],
                height: None,
            })
            .collect();
        let g = NavGraph::new("line", vps, &[(0, 1), (1, 2), (2, 3)]);
        let e = episode(Task::R2r, &["v0", "v1", "v2", "v3"]);
        let Metrics::R2r(m) = score_episode(&e, &g, &["v0", "v1", "v2"], None)
            .unwrap()
            .metrics
        else {
            panic!()
        };
        assert_eq!((m.nav_error, m.success), (3.0, 0.0));
        assert!(m.sdtw > 0.0 && m.sdtw == m.ndtw);
    }

    #[test]
    fn reverie_grounding_is_not_gated_on_navigation() {
        let g = graph();
        let e = episode(Task::Reverie, &["v0", "v1", "v2", "v3"]);
        let score =
            |t: &[&str], obj: Option<&str>| match score_episode(&e, &g, t, obj).unwrap().metrics {
                Metrics::Reverie(m) => m,
                other => panic!("{other:?}"),
            };
        let m = score(&["v0"], Some("42"));
        assert_eq!((m.success, m.spl, m.rgs, m.rgspl), (0.0, 0.0, 1.0, 1.0));
        // Past v3 to v4 (a goal viewpoint too): L = d(v0, v3) = 6 and TL = 8.
        let m = score(&["v0", "v1", "v2", "v3", "v4"], Some("41"));
        assert_eq!(
            (m.success, m.oracle_success, m.rgs, m.rgspl),
            (1.0, 1.0, 0.0, 0.0)
        );
        assert_eq!(m.spl, 6.0 / 8.0);
        // Through v3 and back: oracle success only.
        let m = score(&["v0", "v1", "v2", "v3", "v2"], None);
        assert_eq!((m.success, m.oracle_success, m.rgs), (0.0, 1.0, 0.0));
    }

    #[test]
    fn spl_weight_of_zero_lengths_is_one() {
        assert_eq!(spl_weight(0.0, 0.0), 1.0);
        assert_eq!(spl_weight(2.0, 4.0), 0.5);
        assert_eq!(spl_weight(4.0, 2.0), 1.0);
    }

    #[test]
    fn invalid_trajectories_are_errors_naming_the_instruction() {
        let g = graph();
        let e = episode(Task::R2r, &["v0", "v1", "v2", "v3"]);
        let err = |t: &[&str]| score_episode(&e, &g, t, None).unwrap_err().to_string();
        let m = err(&["v1", "v2"]);
        assert!(
            m.contains("7_0") && m.contains("start viewpoint v0") && m.contains("starts at v1"),
            "{m}"
        );
        let m = err(&["v0", "v2"]);
        assert!(m.contains("7_0") && m.contains("v0 to viewpoint v2"), "{m}");
        let m = err(&["v0", "vX"]);
        assert!(m.contains("7_0") && m.contains("vX"), "{m}");
        let m = err(&["v0", "v6"]);
        assert!(m.contains("v6") && m.contains("no edge"), "{m}");
        assert!(err(&[]).contains("empty"));
    }

    #[test]
    fn summaries_are_means_with_the_task_keys() {
        let g = graph();
        let e = episode(Task::R2r, &["v0", "v1", "v2", "v3"]);
        let scores = vec![
            score_episode(&e, &g, &["v0", "v1", "v2", "v3"], None).unwrap(),
            score_episode(&e, &g, &["v0"], None).unwrap(),
        ];
        let s = summarize(Task::R2r, &scores);
        assert_eq!(
            s.keys().map(String::as_str).collect::<BTreeSet<_>>(),
            R2R_METRICS.into_iter().collect()
        );
        assert_eq!((s["SR"], s["TL"], s["NE"]), (0.5, 3.0, 3.0));
        assert!(summarize(Task::Reverie, &scores).is_empty());
        let line = serde_json::to_string(&scores[1]).unwrap();
        assert!(
            line.starts_with(r#"{"instr_id":"7_0","steps":0,"TL":0.0,"NE":6.0"#),
            "{line}"
        );
        assert_eq!(scores[1].get("NE"), Some(6.0));
    }
}
