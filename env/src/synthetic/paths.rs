//! Path sampling on a scene's navigation graph, deterministic for a given random generator.
//!
//! - R2R: shortest paths of [`R2R_EDGES`] edges and [`R2R_LENGTH`] metres between two
//!   viewpoints, drawn without replacement from every pair that qualifies.
//! - REVERIE: a target object (never structural; objects whose name is unique in their room
//!   first, generic categories last) and a shortest path of [`REVERIE_EDGES`] edges to one of
//!   its goal viewpoints (in the object's room, seeing it within
//!   [`REVERIE_RANGE`](super::visibility::REVERIE_RANGE)); the path does not start at a goal.
//! - RxR: simple paths (no viewpoint twice) of at least [`RXR_MIN_LENGTH`] metres through at
//!   least two rooms, either a shortest path or two shortest paths joined at a random waypoint;
//!   a floor change and three rooms are preferred when the house allows them.
//!
//! Every path is a sequence of graph edges, no path appears twice in one set, and a house
//! that cannot supply as many paths as asked for gives fewer: each sampler stops after a
//! bounded amount of work.

use std::collections::BTreeSet;
use std::ops::RangeInclusive;

use rand::seq::SliceRandom;
use rand::Rng;
use spatialnav_scenes::{distance, NavGraph, Scene};

use super::visibility::{is_reverie_goal, viewpoint_floor, viewpoint_room};

/// The number of edges of an R2R path.
pub const R2R_EDGES: RangeInclusive<usize> = 4..=7;
/// The length of an R2R path in metres (inclusive bounds).
pub const R2R_LENGTH: (f64, f64) = (5.0, 20.0);
/// The number of edges of a REVERIE path.
pub const REVERIE_EDGES: RangeInclusive<usize> = 4..=7;
/// The shortest RxR path in metres.
pub const RXR_MIN_LENGTH: f64 = 15.0;
/// The longest RxR path in metres.
pub const RXR_MAX_LENGTH: f64 = 45.0;
/// Random draws an RxR sampler makes per path asked for before it gives up on that path.
pub const RXR_ATTEMPTS_PER_PATH: usize = 150;

/// A sampled path and its start heading.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledPath {
    /// Viewpoint indices, start first; consecutive ones are joined by an edge.
    pub viewpoints: Vec<usize>,
    /// The start heading in radians, in `[0, 2π)`, rounded to 3 decimals as R2R writes it.
    pub heading: f64,
}

impl SampledPath {
    /// The number of edges.
    pub fn edges(&self) -> usize {
        self.viewpoints.len().saturating_sub(1)
    }

    /// The path length in metres.
    pub fn length(&self, graph: &NavGraph) -> f64 {
        path_length(graph, &self.viewpoints)
    }
}

/// A REVERIE path: a path ending where a target object is seen.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectPath {
    /// The path.
    pub path: SampledPath,
    /// The target object's id.
    pub object: u32,
}

/// The length of a path: the sum of the 3-D distances between consecutive viewpoints.
pub fn path_length(graph: &NavGraph, path: &[usize]) -> f64 {
    path.windows(2)
        .map(|w| {
            distance(
                &graph.viewpoint(w[0]).position,
                &graph.viewpoint(w[1]).position,
            )
        })
        .sum()
}

/// Whether every consecutive pair of a path is an edge of the graph (and the path is not
/// empty).
pub fn follows_edges(graph: &NavGraph, path: &[usize]) -> bool {
    !path.is_empty()
        && path.iter().all(|&v| v < graph.len())
        && path.windows(2).all(|w| graph.is_edge(w[0], w[1]))
}

/// A random start heading in `[0, 2π)`, rounded to 3 decimals.
pub fn random_heading(rng: &mut impl Rng) -> f64 {
    let h = (rng.random_range(0.0..std::f64::consts::TAU) * 1000.0).round() / 1000.0;
    if h >= std::f64::consts::TAU {
        0.0
    } else {
        h
    }
}

/// Up to `count` R2R paths: shortest paths of [`R2R_EDGES`] edges and [`R2R_LENGTH`] metres,
/// drawn without replacement from all viewpoint pairs that qualify (so fewer when the house
/// has fewer such pairs).
pub fn sample_r2r(scene: &Scene, count: usize, rng: &mut impl Rng) -> Vec<SampledPath> {
    let graph = &scene.graph;
    let n = graph.len();
    let mut candidates = Vec::new();
    if count == 0 {
        return Vec::new();
    }
    for a in 0..n {
        for b in 0..n {
            if a == b {
                continue;
            }
            let d = graph.shortest_distance(a, b);
            if !(R2R_LENGTH.0..=R2R_LENGTH.1).contains(&d) {
                continue;
            }
            if let Some(path) = graph.shortest_path(a, b) {
                if R2R_EDGES.contains(&(path.len() - 1)) {
                    candidates.push(path);
                }
            }
        }
    }
    let mut out = Vec::new();
    while out.len() < count && !candidates.is_empty() {
        let path = candidates.swap_remove(rng.random_range(0..candidates.len()));
        out.push(SampledPath {
            viewpoints: path,
            heading: random_heading(rng),
        });
    }
    out
}

/// How good a REVERIE target an object makes: 0 when its name is unique in its room, 1 when
/// not, 2 when its name or category is a generic one (`objects`, `misc`, `unlabeled`).
fn target_tier(scene: &Scene, object: &spatialnav_scenes::SceneObject) -> usize {
    let generic = ["objects", "misc", "unlabeled", "void"];
    if generic.contains(&object.name.as_str()) || generic.contains(&object.category.name()) {
        return 2;
    }
    let same = scene
        .ground_truth
        .objects
        .iter()
        .filter(|o| o.room == object.room && o.name == object.name)
        .count();
    usize::from(same > 1)
}

/// The REVERIE goal viewpoints of an object: viewpoints of its room from which it is seen
/// within range, sorted.
pub fn reverie_goals(scene: &Scene, visible: &[Vec<(u32, usize)>], object: u32) -> Vec<usize> {
    let Some(o) = scene.ground_truth.object(object) else {
        return Vec::new();
    };
    (0..scene.graph.len())
        .filter(|&v| is_reverie_goal(scene, visible, v, o))
        .collect()
}

/// Up to `count` REVERIE paths. Targets are visited best first (name unique in its room,
/// then shared, then generic; random within a tier), one path per target per round, so that the set names as many different
/// objects as it can; paths are shortest paths of [`REVERIE_EDGES`] edges from a viewpoint
/// that is not a goal to a goal, drawn at random among those not yet used.
pub fn sample_reverie(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    count: usize,
    rng: &mut impl Rng,
) -> Vec<ObjectPath> {
    let graph = &scene.graph;
    let mut targets: Vec<(usize, u32)> = scene
        .ground_truth
        .objects
        .iter()
        .filter(|o| !o.category.is_structural())
        .map(|o| (target_tier(scene, o), o.id))
        .collect();
    targets.shuffle(rng);
    targets.sort_by_key(|t| t.0);
    // Candidate paths of each target, computed when the target is first visited.
    let mut pools: Vec<Option<Vec<Vec<usize>>>> = vec![None; targets.len()];
    let mut used: BTreeSet<Vec<usize>> = BTreeSet::new();
    let mut out = Vec::new();
    while out.len() < count {
        let mut progressed = false;
        for (k, &(_, object)) in targets.iter().enumerate() {
            if out.len() >= count {
                break;
            }
            let pool = pools[k].get_or_insert_with(|| {
                let goals = reverie_goals(scene, visible, object);
                let mut paths = Vec::new();
                for &g in &goals {
                    for s in 0..graph.len() {
                        if goals.contains(&s) {
                            continue;
                        }
                        if let Some(p) = graph.shortest_path(s, g) {
                            if REVERIE_EDGES.contains(&(p.len() - 1)) {
                                paths.push(p);
                            }
                        }
                    }
                }
                paths
            });
            pool.retain(|p| !used.contains(p));
            if pool.is_empty() {
                continue;
            }
            let path = pool.swap_remove(rng.random_range(0..pool.len()));
            used.insert(path.clone());
            out.push(ObjectPath {
                path: SampledPath {
                    viewpoints: path,
                    heading: random_heading(rng),
                },
                object,
            });
            progressed = true;
        }
        if !progressed {
            break;
        }
    }
    out
}

/// The distinct rooms a path passes through.
pub fn rooms_visited(scene: &Scene, path: &[usize]) -> usize {
    path.iter()
        .map(|&v| viewpoint_room(scene, v))
        .collect::<BTreeSet<_>>()
        .len()
}

/// Whether a path changes floor somewhere.
pub fn changes_floor(scene: &Scene, path: &[usize]) -> bool {
    path.windows(2)
        .any(|w| viewpoint_floor(scene, w[0]) != viewpoint_floor(scene, w[1]))
}

/// Up to `count` RxR paths (see the module documentation). Each path gets at most
/// [`RXR_ATTEMPTS_PER_PATH`] random draws, the first half only accepting preferred paths
/// (three rooms or more, and a floor change when the house has several floors); sampling
/// stops after two paths in a row could not be found.
pub fn sample_rxr(scene: &Scene, count: usize, rng: &mut impl Rng) -> Vec<SampledPath> {
    let graph = &scene.graph;
    let n = graph.len();
    let mut out = Vec::new();
    if n < 2 {
        return out;
    }
    let floors: BTreeSet<Option<usize>> = (0..n).map(|v| viewpoint_floor(scene, v)).collect();
    let multi_floor = floors.len() > 1;
    let mut used: BTreeSet<Vec<usize>> = BTreeSet::new();
    let mut misses = 0;
    while out.len() < count && misses < 2 {
        let mut found = None;
        for attempt in 0..RXR_ATTEMPTS_PER_PATH {
            let strict = attempt < RXR_ATTEMPTS_PER_PATH / 2;
            let a = rng.random_range(0..n);
            let b = rng.random_range(0..n);
            let via = rng.random_bool(0.5).then(|| rng.random_range(0..n));
            if a == b || via.is_some_and(|w| w == a || w == b) {
                continue;
            }
            let Some(path) = joined_path(graph, a, via, b) else {
                continue;
            };
            let length = path_length(graph, &path);
            if !(RXR_MIN_LENGTH..=RXR_MAX_LENGTH).contains(&length) || used.contains(&path) {
                continue;
            }
            let rooms = rooms_visited(scene, &path);
            if rooms < 2 {
                continue;
            }
            if strict && (rooms < 3 || (multi_floor && !changes_floor(scene, &path))) {
                continue;
            }
            found = Some(path);
            break;
        }
        match found {
            Some(path) => {
                misses = 0;
                used.insert(path.clone());
                out.push(SampledPath {
                    viewpoints: path,
                    heading: random_heading(rng),
                });
            }
            None => misses += 1,
        }
    }
    out
}

/// The shortest path from `a` to `b`, or through `via`; `None` when unreachable or when the
/// joined path would visit a viewpoint twice.
fn joined_path(graph: &NavGraph, a: usize, via: Option<usize>, b: usize) -> Option<Vec<usize>> {
    let path = match via {
        None => graph.shortest_path(a, b)?,
        Some(w) => {
            let mut p = graph.shortest_path(a, w)?;
            p.extend_from_slice(&graph.shortest_path(w, b)?[1..]);
            p
        }
    };
    let distinct: BTreeSet<usize> = path.iter().copied().collect();
    (distinct.len() == path.len()).then_some(path)
}

#[cfg(test)]
mod tests {
    use super::super::fixture;
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn r2r_paths_meet_the_constraints_and_are_distinct() {
        let scene = fixture::house();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let paths = sample_r2r(&scene, 40, &mut rng);
        assert_eq!(paths.len(), 40);
        let distinct: BTreeSet<_> = paths.iter().map(|p| p.viewpoints.clone()).collect();
        assert_eq!(distinct.len(), paths.len());
        for p in &paths {
            assert!(follows_edges(&scene.graph, &p.viewpoints));
            assert!(R2R_EDGES.contains(&p.edges()), "{p:?}");
            let l = p.length(&scene.graph);
            assert!((5.0..=20.0).contains(&l), "{l}");
            assert!((0.0..std::f64::consts::TAU).contains(&p.heading));
        }
    }

    #[test]
    fn a_house_too_small_gives_fewer_paths() {
        let scene = fixture::house();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let all = sample_r2r(&scene, 100_000, &mut rng);
        assert!(!all.is_empty() && all.len() < 100_000);
        let rxr = sample_rxr(&scene, 10_000, &mut rng);
        assert!(rxr.len() < 10_000);
        let rev = sample_reverie(&scene, &fixture::visible(&scene), 100_000, &mut rng);
        assert!(!rev.is_empty() && rev.len() < 100_000);
    }

    #[test]
    fn reverie_paths_end_where_the_target_is_seen() {
        let scene = fixture::house();
        let visible = fixture::visible(&scene);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let paths = sample_reverie(&scene, &visible, 30, &mut rng);
        assert_eq!(paths.len(), 30);
        let distinct: BTreeSet<_> = paths.iter().map(|p| p.path.viewpoints.clone()).collect();
        assert_eq!(distinct.len(), paths.len());
        // One path per target in the first round: many different objects.
        let objects: BTreeSet<_> = paths.iter().map(|p| p.object).collect();
        assert!(objects.len() >= 10, "{objects:?}");
        for p in &paths {
            let o = scene.ground_truth.object(p.object).unwrap();
            assert!(!o.category.is_structural());
            let vp = &p.path.viewpoints;
            assert!(follows_edges(&scene.graph, vp));
            assert!(REVERIE_EDGES.contains(&(vp.len() - 1)));
            let goal = *vp.last().unwrap();
            assert_eq!(scene.viewpoint_rooms[goal], o.room);
            assert!(reverie_goals(&scene, &visible, o.id).contains(&goal));
            assert!(!reverie_goals(&scene, &visible, o.id).contains(&vp[0]));
        }
    }

    #[test]
    fn rxr_paths_are_long_and_cross_rooms() {
        let scene = fixture::house();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let paths = sample_rxr(&scene, 12, &mut rng);
        assert_eq!(paths.len(), 12);
        let mut floor_changes = 0;
        for p in &paths {
            let vp = &p.viewpoints;
            assert!(follows_edges(&scene.graph, vp));
            assert!(p.length(&scene.graph) >= RXR_MIN_LENGTH);
            assert!(rooms_visited(&scene, vp) >= 2);
            floor_changes += usize::from(changes_floor(&scene, vp));
        }
        assert!(floor_changes >= 6, "{floor_changes}");
    }

    #[test]
    fn sampling_is_deterministic() {
        let scene = fixture::house();
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (
                sample_r2r(&scene, 10, &mut rng),
                sample_rxr(&scene, 5, &mut rng),
            )
        };
        assert_eq!(run(9), run(9));
        assert_ne!(run(9).0, run(10).0);
    }
}
