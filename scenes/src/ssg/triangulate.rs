//! Object positions from bearings: the stage that places the real scans' objects, which have
//! no mesh or point cloud here, from the viewpoints that see them
//! ([`Sightings`](crate::sources::reverie_bbox::Sightings)).
//!
//! Each view in which a viewpoint sees an object gives a ray from the viewpoint's camera
//! through the centre of the object's box. The object is the point nearest to all its rays in
//! the least-squares sense, `Σ (I − d dᵀ) p = Σ (I − d dᵀ) o`, once at least two viewpoints see
//! it from directions at least [`TriangulationConfig::min_angle_deg`] apart and the point lies
//! in front of every camera. Otherwise the bearing is all there is: the object goes
//! [`TriangulationConfig::default_range`] along the mean ray of its nearest sighting, marked
//! [`Confidence::Low`].

use std::collections::BTreeMap;

use crate::category::Category;
use crate::error::Result;
use crate::navgraph::NavGraph;
use crate::sources::reverie_bbox::SightedObject;

/// How a position was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Confidence {
    /// Rays from two or more viewpoints meet there.
    High,
    /// One bearing only: placed at the default range.
    Low,
}

/// The triangulation's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangulationConfig {
    /// Where along a lone bearing an object is put, metres (default 2.0: about the median
    /// distance of the objects a Matterport3D panorama sees well enough to box).
    pub default_range: f64,
    /// The least angle between two viewpoints' bearings for them to fix a point (default 5°).
    pub min_angle_deg: f64,
    /// The farthest a triangulated point may be from the nearest camera, metres (default 15);
    /// beyond it the rays are taken to be nearly parallel and the bearing is used alone.
    pub max_range: f64,
}

impl Default for TriangulationConfig {
    fn default() -> Self {
        Self {
            default_range: 2.0,
            min_angle_deg: 5.0,
            max_range: 15.0,
        }
    }
}

/// One placed object.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedObject {
    /// The Matterport3D object id.
    pub id: String,
    /// Its raw name.
    pub name: String,
    /// Its mpcat40 category, from the raw name ([`Category::from_raw_name`]).
    pub category: Category,
    /// Its estimated position (metres, z up).
    pub position: [f64; 3],
    /// How it was found.
    pub confidence: Confidence,
    /// The viewpoints whose rays it uses.
    pub viewpoints: usize,
    /// The root-mean-square distance of the position from its rays, metres (0 for a lone
    /// bearing).
    pub rms_ray_distance: f64,
}

type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// Distance of `p` from the ray `o + t d` (the line, `d` a unit vector).
fn line_distance(p: V3, o: V3, d: V3) -> f64 {
    let v = sub(p, o);
    let t = dot(v, d);
    norm(sub(v, d.map(|x| x * t)))
}

/// Solves the 3×3 system `a x = b` by Cramer's rule; `None` when it is (nearly) singular.
fn solve3(a: [[f64; 3]; 3], b: V3) -> Option<V3> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    let scale: f64 = a.iter().flatten().map(|x| x.abs()).sum::<f64>().max(1e-12);
    if d.abs() < 1e-9 * scale.powi(3) {
        return None;
    }
    Some(std::array::from_fn(|k| {
        let mut m = a;
        for (row, bi) in m.iter_mut().zip(b) {
            row[k] = bi;
        }
        det(m) / d
    }))
}

/// Places one object from its sightings in `graph` (sightings of viewpoints the graph lacks
/// are skipped); `None` when no sighting has a view.
pub fn place(
    object: &SightedObject,
    graph: &NavGraph,
    config: &TriangulationConfig,
) -> Option<PlacedObject> {
    // One ray per view; the mean bearing per viewpoint for the lone-bearing fallback.
    let mut rays: Vec<(usize, V3, V3)> = Vec::new();
    let mut per_viewpoint: BTreeMap<usize, (V3, V3)> = BTreeMap::new();
    for s in &object.sightings {
        let Some(v) = graph.index_of(&s.viewpoint) else {
            continue;
        };
        let o = graph.viewpoint(v).position;
        for view in &s.views {
            let d = view.ray();
            rays.push((v, o, d));
            let e = per_viewpoint.entry(v).or_insert((o, [0.0; 3]));
            e.1 = [e.1[0] + d[0], e.1[1] + d[1], e.1[2] + d[2]];
        }
    }
    if rays.is_empty() {
        return None;
    }
    let bearings: Vec<(V3, V3)> = per_viewpoint
        .values()
        .map(|&(o, d)| {
            let n = norm(d).max(1e-12);
            (o, d.map(|x| x / n))
        })
        .collect();
    let min_cos = config.min_angle_deg.to_radians().cos();
    let spread = bearings
        .iter()
        .enumerate()
        .any(|(i, a)| bearings[i + 1..].iter().any(|b| dot(a.1, b.1) < min_cos));
    let fixed = spread.then(|| {
        let mut a = [[0.0; 3]; 3];
        let mut b = [0.0; 3];
        for &(_, o, d) in &rays {
            for i in 0..3 {
                for j in 0..3 {
                    let m = f64::from(u8::from(i == j)) - d[i] * d[j];
                    a[i][j] += m;
                    b[i] += m * o[j];
                }
            }
        }
        solve3(a, b)
    });
    let in_front = |p: V3| {
        rays.iter().all(|&(_, o, d)| dot(sub(p, o), d) > 0.0)
            && bearings
                .iter()
                .map(|&(o, _)| norm(sub(p, o)))
                .fold(f64::INFINITY, f64::min)
                <= config.max_range
    };
    let (position, confidence) = match fixed.flatten().filter(|&p| in_front(p)) {
        Some(p) => (p, Confidence::High),
        None => {
            // The viewpoint that sees it in the most views, then the first by id.
            let (o, d) = bearings[0];
            (
                [
                    o[0] + d[0] * config.default_range,
                    o[1] + d[1] * config.default_range,
                    o[2] + d[2] * config.default_range,
                ],
                Confidence::Low,
            )
        }
    };
    let rms = match confidence {
        Confidence::High => (rays
            .iter()
            .map(|&(_, o, d)| line_distance(position, o, d).powi(2))
            .sum::<f64>()
            / rays.len() as f64)
            .sqrt(),
        Confidence::Low => 0.0,
    };
    Some(PlacedObject {
        id: object.id.clone(),
        name: object.name.clone(),
        category: Category::from_raw_name(&object.name),
        position,
        confidence,
        viewpoints: per_viewpoint.len(),
        rms_ray_distance: rms,
    })
}

/// Places every object of a scan seen in at least one view, in id order.
pub fn place_all(
    objects: &BTreeMap<String, SightedObject>,
    graph: &NavGraph,
    config: &TriangulationConfig,
) -> Result<Vec<PlacedObject>> {
    Ok(objects
        .values()
        .filter_map(|o| place(o, graph, config))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::navgraph::Viewpoint;
    use crate::sources::reverie_bbox::{Sighting, ViewBox};

    /// The view index and box through which a camera at `o` sees `p` (level views only).
    fn sighting(id: &str, o: V3, p: V3) -> Sighting {
        let d = sub(p, o);
        let heading = d[0].atan2(d[1]).to_degrees().rem_euclid(360.0);
        let view = 12 + ((heading / 30.0).round() as usize % 12);
        let h0 = ((view % 12) as f64 * 30.0).to_radians();
        let f = 240.0 / 30f64.to_radians().tan();
        // Camera coordinates of p in the view.
        let forward = [h0.sin(), h0.cos(), 0.0];
        let right = [h0.cos(), -h0.sin(), 0.0];
        let (z, x, y) = (dot(d, forward), dot(d, right), d[2]);
        let (u, v) = (320.0 + f * x / z, 240.0 - f * y / z);
        Sighting {
            viewpoint: id.into(),
            views: vec![ViewBox {
                view,
                bbox: [u - 5.0, v - 5.0, 10.0, 10.0],
            }],
        }
    }

    fn graph() -> NavGraph {
        let vp = |id: &str, x: f64, y: f64| Viewpoint {
            id: id.into(),
            position: [x, y, 1.5],
            height: None,
        };
        NavGraph::new(
            "t",
            vec![vp("a", 0.0, 0.0), vp("b", 3.0, 0.0), vp("c", 0.0, 4.0)],
            &[(0, 1), (0, 2)],
        )
    }

    #[test]
    fn rays_from_three_viewpoints_meet_at_the_object() {
        let g = graph();
        let p = [1.2, 2.1, 0.9];
        let object = SightedObject {
            id: "7".into(),
            name: "chair".into(),
            raw_name: "chair".into(),
            sightings: ["a", "b", "c"]
                .iter()
                .map(|v| sighting(v, g.viewpoint(g.index_of(v).unwrap()).position, p))
                .collect(),
        };
        let placed = place(&object, &g, &TriangulationConfig::default()).unwrap();
        assert_eq!(
            (placed.confidence, placed.viewpoints),
            (Confidence::High, 3)
        );
        assert!(
            norm(sub(placed.position, p)) < 1e-6,
            "{:?}",
            placed.position
        );
        assert!(placed.rms_ray_distance < 1e-6);
    }

    #[test]
    fn one_viewpoint_gives_a_bearing_at_the_default_range() {
        let g = graph();
        let p = [0.0, 3.0, 1.5];
        let object = SightedObject {
            id: "9".into(),
            name: "lamp".into(),
            raw_name: "lamp".into(),
            sightings: vec![sighting("a", [0.0, 0.0, 1.5], p)],
        };
        let placed = place(&object, &g, &TriangulationConfig::default()).unwrap();
        assert_eq!(placed.confidence, Confidence::Low);
        assert!(
            norm(sub(placed.position, [0.0, 2.0, 1.5])) < 1e-6,
            "{:?}",
            placed.position
        );
        // Listed without a view: not placed at all.
        let unseen = SightedObject {
            sightings: vec![Sighting {
                viewpoint: "a".into(),
                views: vec![],
            }],
            ..object
        };
        assert!(place(&unseen, &g, &TriangulationConfig::default()).is_none());
    }

    #[test]
    fn nearly_parallel_bearings_are_not_trusted() {
        let g = graph();
        // Far along +y from a and b 3 m apart: the rays cross at about 80 m, 2° apart.
        let p = [1.5, 80.0, 1.5];
        let object = SightedObject {
            id: "3".into(),
            name: "window".into(),
            raw_name: "window".into(),
            sightings: vec![
                sighting("a", [0.0, 0.0, 1.5], p),
                sighting("b", [3.0, 0.0, 1.5], p),
            ],
        };
        let placed = place(&object, &g, &TriangulationConfig::default()).unwrap();
        assert_eq!(placed.confidence, Confidence::Low);
    }
}
