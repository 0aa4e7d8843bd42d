//! Room types: the [`RoomClassifier`] trait, what a classifier is shown of a room
//! ([`RoomEvidence`]), and the offline classifier [`NaiveBayesRooms`], trained on the ground
//! truth of procedural training houses.
//!
//! The evidence is deliberately rich (the room's points, its objects, the viewpoints inside it)
//! so that an image-based classifier — the paper's MLLM, shown renders from those viewpoints
//! and the category list — plugs into the same trait.

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::category::{Category, RoomType, MPCAT40};
use crate::error::{Result, SceneError};
use crate::house::{self, HouseConfig};
use crate::scene::{Floor, GroundTruth, Scene};

use super::scene_graph::SsgObject;
use super::voxels::VoxelCloud;

/// Everything known of one room when its type is decided.
#[derive(Debug, Clone)]
pub struct RoomEvidence<'a> {
    /// The floor it is on.
    pub floor: &'a Floor,
    /// Its outline (counter-clockwise, metres).
    pub polygon: &'a [[f64; 2]],
    /// Its floor area in m².
    pub area: f64,
    /// The objects inside it.
    pub objects: Vec<&'a SsgObject>,
    /// The fused cloud and the indices of the voxels inside the room (on its floor).
    pub cloud: &'a VoxelCloud,
    /// Indices into `cloud` of the room's voxels.
    pub points: Vec<usize>,
    /// Camera positions inside the room, from which images of it can be rendered.
    pub viewpoints: Vec<[f64; 3]>,
}

/// Decides the type of a room.
pub trait RoomClassifier: Send + Sync {
    /// The type and a confidence in `[0, 1]`.
    fn classify(&self, room: &RoomEvidence) -> Result<(RoomType, f64)>;
}

/// One training example: a room's type, the categories of its objects and its shape.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomExample {
    /// The room's type.
    pub room_type: RoomType,
    /// The categories of its (non-structural) objects, with repeats.
    pub categories: Vec<Category>,
    /// Floor area in m².
    pub area: f64,
    /// The longer side of its bounding rectangle over the shorter (≥ 1).
    pub elongation: f64,
    /// Whether a flight of stairs is in it (going up from it, or seen down a stairwell).
    pub stairs: bool,
}

impl RoomExample {
    /// The examples of a scene: one per room of its ground truth, stairs taken from the mesh.
    pub fn from_scene(scene: &Scene) -> Vec<Self> {
        let gt = &scene.ground_truth;
        let mut examples = Self::from_ground_truth(gt);
        for (e, r) in examples.iter_mut().zip(&gt.rooms) {
            let Some(floor) = gt.floors.get(r.floor) else {
                continue;
            };
            let (z0, z1) = (floor.z_min - STAIRS_BELOW, floor.z_min + floor.ceiling);
            e.stairs = (0..scene.mesh.len()).any(|t| {
                scene.mesh.categories[t] == Category::STAIRS && {
                    let c = scene.mesh.triangle(t);
                    let m = [0, 1, 2].map(|d| (c[0][d] + c[1][d] + c[2][d]) as f64 / 3.0);
                    m[2] >= z0 && m[2] <= z1 && r.contains_xy([m[0], m[1]])
                }
            });
        }
        examples
    }

    /// The examples of a ground truth: one per room (no stairs known).
    pub fn from_ground_truth(gt: &GroundTruth) -> Vec<Self> {
        gt.rooms
            .iter()
            .map(|r| Self {
                room_type: r.room_type,
                categories: gt
                    .objects
                    .iter()
                    .filter(|o| o.room == r.id && !o.category.is_structural())
                    .map(|o| o.category)
                    .collect(),
                area: r.area(),
                elongation: elongation(&r.polygon),
                stairs: false,
            })
            .collect()
    }
}

/// The longer side of a polygon's axis-aligned bounding rectangle over the shorter (≥ 1).
pub fn elongation(polygon: &[[f64; 2]]) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in polygon {
        for d in 0..2 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    let (a, b) = (hi[0] - lo[0], hi[1] - lo[1]);
    if a.min(b) <= 0.0 {
        return 1.0;
    }
    a.max(b) / a.min(b)
}

/// Stairs seen this far below a room's floor (down its stairwell) count as in the room.
const STAIRS_BELOW: f64 = 1.5;

/// The least number of stairs voxels that make a room one with stairs (a tenth of the labels
/// being wrong scatters a few stairs voxels everywhere).
const STAIRS_VOXELS: usize = 25;

/// The least variance of a log-shape Gaussian (σ ≈ 0.14). Procedural rooms of one type vary
/// little in size; a floor of 0.25 (σ 0.5) suits ProcTHOR's larger rooms better but costs the
/// open-plan split on procedural houses (measured: open-plan recall 0.81 → 0.67).
const MIN_LOG_VARIANCE: f64 = 0.02;

/// mpcat40's catch-all categories say nothing of a room's type: every room has small props.
const CATCH_ALL: [&str; 2] = ["objects", "misc"];

/// A Gaussian over a log feature.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct LogGaussian {
    mean: f64,
    var: f64,
}

impl LogGaussian {
    fn fit(values: &[f64], min_var: f64) -> Self {
        let logs: Vec<f64> = values.iter().map(|v| v.max(1e-6).ln()).collect();
        let n = logs.len().max(1) as f64;
        let mean = logs.iter().sum::<f64>() / n;
        let var = logs.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n;
        Self {
            mean,
            var: var.max(min_var),
        }
    }

    fn log_pdf(&self, v: f64) -> f64 {
        let l = v.max(1e-6).ln();
        -0.5 * ((l - self.mean).powi(2) / self.var + (std::f64::consts::TAU * self.var).ln())
    }
}

/// The per-type model of [`NaiveBayesRooms`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct TypeModel {
    room_type: RoomType,
    log_prior: f64,
    /// `ln P(category | type)` per mpcat40 index, Laplace-smoothed.
    log_category: Vec<f64>,
    area: LogGaussian,
    elongation: LogGaussian,
    /// `ln P(stairs | type)` and `ln P(no stairs | type)`.
    log_stairs: [f64; 2],
}

/// Naive Bayes over the categories of a room's objects (a multinomial, each object one draw)
/// plus Gaussians over its log area and log elongation, so that an empty hallway is still
/// recognised by its shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NaiveBayesRooms {
    types: Vec<TypeModel>,
    /// Whether each mpcat40 category occurs in the training rooms at all: an unseen category
    /// carries no evidence, and scoring it through the smoothing alone would favour the types
    /// with the fewest training rooms.
    known: Vec<bool>,
    /// The Laplace smoothing count (default 0.5).
    smoothing: f64,
}

/// The seeds of the procedural houses [`NaiveBayesRooms::procedural`] trains on start here, far
/// from any dataset's houses (`spatialnav generate` uses `seed · 10000 + i`).
pub const TRAINING_SEED_BASE: u64 = 1 << 40;

impl NaiveBayesRooms {
    /// Fits the model to examples (types that never occur are never predicted).
    pub fn train(examples: &[RoomExample], smoothing: f64) -> Result<Self> {
        if examples.is_empty() {
            return Err(SceneError::Config(
                "room classifier: no training example".into(),
            ));
        }
        let mut seen: Vec<RoomType> = examples.iter().map(|e| e.room_type).collect();
        seen.sort();
        seen.dedup();
        let mut known = vec![false; MPCAT40.len()];
        for e in examples {
            for c in &e.categories {
                known[c.index() as usize] = !CATCH_ALL.contains(&c.name());
            }
        }
        let types = seen
            .into_iter()
            .map(|t| {
                let of_type: Vec<&RoomExample> =
                    examples.iter().filter(|e| e.room_type == t).collect();
                let mut counts = vec![0.0; MPCAT40.len()];
                for e in &of_type {
                    for c in &e.categories {
                        counts[c.index() as usize] += 1.0;
                    }
                }
                let total: f64 = counts.iter().sum();
                let denom = total + smoothing * counts.len() as f64;
                let areas: Vec<f64> = of_type.iter().map(|e| e.area).collect();
                let elong: Vec<f64> = of_type.iter().map(|e| e.elongation).collect();
                TypeModel {
                    room_type: t,
                    log_prior: (of_type.len() as f64 / examples.len() as f64).ln(),
                    log_category: counts
                        .iter()
                        .map(|c| ((c + smoothing) / denom).ln())
                        .collect(),
                    area: LogGaussian::fit(&areas, MIN_LOG_VARIANCE),
                    elongation: LogGaussian::fit(&elong, MIN_LOG_VARIANCE),
                    log_stairs: {
                        let k = of_type.iter().filter(|e| e.stairs).count() as f64;
                        let p = (k + smoothing) / (of_type.len() as f64 + 2.0 * smoothing);
                        [p.ln(), (1.0 - p).ln()]
                    },
                }
            })
            .collect();
        Ok(Self {
            types,
            known,
            smoothing,
        })
    }

    /// The model trained on the ground truth of `houses` default procedural houses (seeds
    /// from [`TRAINING_SEED_BASE`]).
    pub fn procedural(houses: usize) -> Result<Self> {
        let config = HouseConfig::default();
        let mut examples = Vec::new();
        for i in 0..houses as u64 {
            let scene = house::generate(TRAINING_SEED_BASE + i, &config)?;
            examples.extend(RoomExample::from_scene(&scene));
        }
        Self::train(&examples, 0.5)
    }

    /// [`NaiveBayesRooms::procedural`] over 300 houses, trained once per process.
    pub fn default_model() -> &'static Self {
        static MODEL: OnceLock<NaiveBayesRooms> = OnceLock::new();
        MODEL.get_or_init(|| Self::procedural(300).expect("default houses generate"))
    }

    /// The types the model knows.
    pub fn room_types(&self) -> Vec<RoomType> {
        self.types.iter().map(|t| t.room_type).collect()
    }

    /// `ln P(type) + Σ ln P(category | type)` (+ the shape terms when `shape` is given), per type.
    pub fn log_scores(
        &self,
        categories: &[Category],
        shape: Option<(f64, f64, bool)>,
    ) -> Vec<(RoomType, f64)> {
        self.types
            .iter()
            .map(|m| {
                let mut s = m.log_prior
                    + categories
                        .iter()
                        .filter(|c| self.known[c.index() as usize])
                        .map(|c| m.log_category[c.index() as usize])
                        .sum::<f64>();
                if let Some((area, elong, stairs)) = shape {
                    s += m.area.log_pdf(area)
                        + m.elongation.log_pdf(elong)
                        + m.log_stairs[usize::from(!stairs)];
                }
                (m.room_type, s)
            })
            .collect()
    }

    /// The most likely type of a bag of categories and a shape, its posterior probability and
    /// its log score.
    pub fn best(
        &self,
        categories: &[Category],
        shape: Option<(f64, f64, bool)>,
    ) -> (RoomType, f64, f64) {
        let scores = self.log_scores(categories, shape);
        let (t, top) =
            scores
                .iter()
                .copied()
                .fold((RoomType::ALL[0], f64::NEG_INFINITY), |a, b| {
                    if b.1 > a.1 {
                        b
                    } else {
                        a
                    }
                });
        let z: f64 = scores.iter().map(|(_, s)| (s - top).exp()).sum();
        (t, 1.0 / z, top)
    }
}

impl RoomClassifier for NaiveBayesRooms {
    fn classify(&self, room: &RoomEvidence) -> Result<(RoomType, f64)> {
        let categories: Vec<Category> = room
            .objects
            .iter()
            .filter(|o| !o.category.is_structural())
            .map(|o| o.category)
            .collect();
        let (t, p, _) = self.best(
            &categories,
            Some((room.area, elongation(room.polygon), stairs_in(room))),
        );
        Ok((t, p))
    }
}

/// Whether a room holds a flight of stairs: enough stairs voxels inside its outline, from
/// 1.5 m below its floor (a stairwell) to its ceiling.
pub fn stairs_in(room: &RoomEvidence) -> bool {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in room.polygon {
        for d in 0..2 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    let (z0, z1) = (
        room.floor.z_min - STAIRS_BELOW,
        room.floor.z_min + room.floor.ceiling,
    );
    let cloud = room.cloud;
    let n = (0..cloud.len())
        .filter(|&i| {
            let p = cloud.positions[i].map(f64::from);
            cloud.labels[i] == Category::STAIRS
                && p[2] >= z0
                && p[2] <= z1
                && p[0] >= lo[0]
                && p[0] <= hi[0]
                && p[1] >= lo[1]
                && p[1] <= hi[1]
                && crate::geometry::polygon_contains(room.polygon, [p[0], p[1]])
        })
        .count();
    n >= STAIRS_VOXELS
}
