//! Path-similarity metrics of google-research `r4r/` (`dtw.py`, `cls.py`): DTW, nDTW, SDTW and
//! CLS, over viewpoint indices of one navigation graph.
//!
//! The costs are graph shortest-path distances, as in `r4r`, which builds its distance table
//! with `nx.all_pairs_dijkstra_path_length` over the same graph the R2R evaluator uses.

use spatialnav_scenes::NavGraph;

/// The success radius of the discrete tasks, in metres (`error_margin` / `threshold` 3.0 in the
/// official evaluators).
pub const SUCCESS_DISTANCE: f64 = 3.0;

/// Dynamic time warping between a predicted and a reference path, with graph shortest-path
/// distance as the cost of matching two nodes (`r4r` `DTW(..., metric='dtw')`).
///
/// Both paths are used as given, repeats included: a prediction that turns in place lists the
/// same viewpoint several times, and each copy is matched. Infinite when either path is empty.
pub fn dtw(graph: &NavGraph, prediction: &[usize], reference: &[usize]) -> f64 {
    if prediction.is_empty() || reference.is_empty() {
        return f64::INFINITY;
    }
    // One row of the (|prediction| + 1) × (|reference| + 1) table at a time; `prev[j]` is
    // row i − 1, `row[j]` row i, column 0 is the infinite border of the r4r table.
    let m = reference.len();
    let mut prev = vec![f64::INFINITY; m + 1];
    prev[0] = 0.0;
    let mut row = vec![f64::INFINITY; m + 1];
    for &p in prediction {
        row[0] = f64::INFINITY;
        for (j, &r) in reference.iter().enumerate() {
            let best_previous = prev[j + 1].min(row[j]).min(prev[j]);
            row[j + 1] = graph.shortest_distance(p, r) + best_previous;
        }
        std::mem::swap(&mut prev, &mut row);
    }
    prev[m]
}

/// Normalised DTW: `exp(−DTW / (3.0 · |reference|))`, in 0–1 (`r4r` `metric='ndtw'`).
pub fn ndtw(graph: &NavGraph, prediction: &[usize], reference: &[usize]) -> f64 {
    let d = dtw(graph, prediction, reference);
    (-d / (SUCCESS_DISTANCE * reference.len() as f64)).exp()
}

/// Success-weighted DTW (`r4r` `metric='sdtw'`): nDTW when the prediction ends within 3.0 m of
/// the reference's end, else 0.
///
/// The test is `<=`, as in `r4r/dtw.py`, while R2R success is `< 3.0`; the two differ only for
/// an end exactly 3.0 m from the goal.
pub fn sdtw(graph: &NavGraph, prediction: &[usize], reference: &[usize]) -> f64 {
    let (Some(&last), Some(&goal)) = (prediction.last(), reference.last()) else {
        return 0.0;
    };
    if graph.shortest_distance(last, goal) <= SUCCESS_DISTANCE {
        ndtw(graph, prediction, reference)
    } else {
        0.0
    }
}

/// The length of a path as `r4r` `CLS` measures it: the sum of the edge weights of consecutive
/// nodes (the 3-D distance between the two viewpoints, not the shortest-path distance).
///
/// A repeated consecutive viewpoint (turning in place) counts 0. `r4r` looks the pair up as a
/// graph edge and raises a `KeyError` on it, so this is our definition for a case the official
/// code cannot score; it equals the official CLS of the path with such repeats removed.
/// `None` when two consecutive viewpoints are distinct and not joined by an edge.
pub fn edge_length(graph: &NavGraph, nodes: &[usize]) -> Option<f64> {
    let mut total = 0.0;
    for w in nodes.windows(2) {
        if w[0] == w[1] {
            continue;
        }
        total += graph.neighbours(w[0]).iter().find(|e| e.to == w[1])?.length;
    }
    Some(total)
}

/// Coverage weighted by Length Score (`r4r/cls.py`, Jain et al. 2019), in 0–1.
///
/// `coverage` = mean over reference nodes `u` of `exp(−min_v d(u, v) / 3.0)` over prediction
/// nodes `v`; `expected` = coverage · length(reference); `score` = expected / (expected +
/// |expected − length(prediction)|); CLS = coverage · score. Lengths are [`edge_length`]s, so a
/// repeated consecutive viewpoint adds 0 (our definition; the official code raises on it).
/// `None` when a consecutive pair of either path is neither a repeat nor an edge.
pub fn cls(graph: &NavGraph, prediction: &[usize], reference: &[usize]) -> Option<f64> {
    if prediction.is_empty() || reference.is_empty() {
        return Some(0.0);
    }
    let coverage = reference
        .iter()
        .map(|&u| {
            let nearest = prediction
                .iter()
                .map(|&v| graph.shortest_distance(u, v))
                .fold(f64::INFINITY, f64::min);
            (-nearest / SUCCESS_DISTANCE).exp()
        })
        .sum::<f64>()
        / reference.len() as f64;
    let expected = coverage * edge_length(graph, reference)?;
    let predicted = edge_length(graph, prediction)?;
    let score = expected / (expected + (expected - predicted).abs());
    Some(coverage * score)
}

#[cfg(test)]
mod tests {
    use super::*;
    use spatialnav_scenes::Viewpoint;

    /// The 4 × 3 grid with unit edges of the r4r doctests (`nx.grid_graph([3, 4])`), node
    /// `(x, y)` at index `3x + y`.
    fn grid() -> NavGraph {
        let mut vps = Vec::new();
        let mut edges = Vec::new();
        for x in 0..4 {
            for y in 0..3 {
                vps.push(Viewpoint {
                    id: format!("{x},{y}"),
                    position: [x as f64, y as f64, 0.0],
                    height: None,
                });
                let i = 3 * x + y;
                if x < 3 {
                    edges.push((i, i + 3));
                }
                if y < 2 {
                    edges.push((i, i + 1));
                }
            }
        }
        NavGraph::new("grid", vps, &edges)
    }

    fn nodes(xy: &[(usize, usize)]) -> Vec<usize> {
        xy.iter().map(|&(x, y)| 3 * x + y).collect()
    }

    #[test]
    fn dtw_matches_the_r4r_doctest() {
        let g = grid();
        let prediction = nodes(&[(0, 0), (1, 0), (2, 0), (3, 0)]);
        let reference = nodes(&[(0, 0), (1, 0), (2, 1), (3, 2)]);
        assert!((dtw(&g, &prediction, &reference) - 3.0).abs() < 1e-12);
        assert!((ndtw(&g, &prediction, &reference) - 0.778_800_783_071_404_9).abs() < 1e-12);
        assert!((sdtw(&g, &prediction, &reference) - 0.778_800_783_071_404_9).abs() < 1e-12);
        assert_eq!(sdtw(&g, &prediction[..2], &reference), 0.0);
    }

    #[test]
    fn cls_matches_the_r4r_doctest() {
        let g = grid();
        let reference = nodes(&[(0, 0), (1, 0), (1, 1), (2, 1), (2, 2), (3, 2)]);
        assert!((cls(&g, &reference, &reference).unwrap() - 1.0).abs() < 1e-12);
        // The doctest calls cls(reference, prediction): the first argument is the prediction.
        let other = nodes(&[(0, 0), (0, 1), (1, 1), (2, 1), (3, 1), (3, 2)]);
        assert!((cls(&g, &reference, &other).unwrap() - 0.819_949_151_258_638_6).abs() < 1e-12);
        let short = nodes(&[(0, 1), (1, 1), (2, 1), (3, 1)]);
        assert!((cls(&g, &reference, &short).unwrap() - 0.441_971_961_027_025_6).abs() < 1e-12);
    }

    #[test]
    fn repeats_add_no_length_and_jumps_have_none() {
        let g = grid();
        let path = nodes(&[(0, 0), (0, 0), (1, 0), (1, 0), (1, 1)]);
        assert_eq!(edge_length(&g, &path), Some(2.0));
        let dedup = nodes(&[(0, 0), (1, 0), (1, 1)]);
        let reference = nodes(&[(0, 0), (1, 0), (2, 0)]);
        assert_eq!(cls(&g, &path, &reference), cls(&g, &dedup, &reference));
        assert_eq!(edge_length(&g, &nodes(&[(0, 0), (2, 0)])), None);
        assert_eq!(cls(&g, &nodes(&[(0, 0), (2, 0)]), &reference), None);
    }
}
