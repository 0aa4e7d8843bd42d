//! Procedural multi-floor houses: the embedded default scene source.
//!
//! [`generate`] turns a seed into a [`Scene`]: a floor plan (1–3 floors joined by stairs,
//! rooms typed with Matterport3D's region labels, door openings, often an open-plan
//! kitchen/dining/living area), furniture from mpcat40 categories, one labelled mesh, the ground
//! truth and a Matterport3D-like navigation graph. The same seed and configuration always give
//! the same house.

pub mod building;
pub mod furnish;
pub mod layout;
pub mod topdown;
pub mod viewpoints;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Result, SceneError};
use crate::geometry::polygon_area;
use crate::scene::{Door, Floor, GroundTruth, Room, Scene, GROUND_TRUTH_SCHEMA};

use building::Storeys;
use layout::STEP_COUNT;

/// The most floors a house can have.
pub const MAX_FLOORS: usize = 3;
/// The tallest step a walking agent is asked to climb (m).
pub const MAX_RISER: f64 = 0.2;

/// What kind of house to generate. `None` fields are drawn from the seed.
#[derive(Debug, Clone, PartialEq)]
pub struct HouseConfig {
    /// Number of floors, 1–3 (drawn when `None`).
    pub floors: Option<usize>,
    /// Number of rooms in the whole house, hallways and stairs included (drawn between the
    /// fewest the floors allow and 14 when `None`).
    pub rooms: Option<usize>,
    /// The chance that a ground floor with a kitchen, a dining room and a living room puts them
    /// in one open-plan space.
    pub open_plan_probability: f64,
    /// Floor-to-floor height (m); stairs have 16 risers, so at most 3.2 m.
    pub storey_height: f64,
    /// Ceiling height above each floor (m).
    pub ceiling_height: f64,
    /// Clear height of doors (m).
    pub door_height: f64,
    /// Camera height of viewpoints above the floor (m).
    pub camera_height: f64,
    /// Target distance between neighbouring viewpoints (m).
    pub viewpoint_spacing: f64,
}

impl Default for HouseConfig {
    fn default() -> Self {
        Self {
            floors: None,
            rooms: None,
            open_plan_probability: 0.75,
            storey_height: 3.0,
            ceiling_height: 2.7,
            door_height: 2.1,
            camera_height: 1.5,
            viewpoint_spacing: 2.0,
        }
    }
}

impl HouseConfig {
    /// Checks the configuration, saying what is impossible and why.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(SceneError::Config(m));
        if let Some(f) = self.floors {
            if f == 0 {
                return bad("a house needs at least 1 floor".into());
            }
            if f > MAX_FLOORS {
                return bad(format!("too many floors: {f} (at most {MAX_FLOORS})"));
            }
        }
        if let Some(r) = self.rooms {
            if r == 0 {
                return bad("a house needs at least one room (0 rooms asked for)".into());
            }
            let floors: Vec<usize> = match self.floors {
                Some(f) => vec![f],
                None => (1..=MAX_FLOORS).collect(),
            };
            if !floors
                .iter()
                .any(|&f| r >= layout::min_rooms(f) && r <= layout::max_rooms(f))
            {
                let ranges: Vec<String> = floors
                    .iter()
                    .map(|&f| {
                        format!(
                            "{}–{} rooms on {f} floor{}",
                            layout::min_rooms(f),
                            layout::max_rooms(f),
                            if f == 1 { "" } else { "s" }
                        )
                    })
                    .collect();
                return bad(format!(
                    "{r} rooms do not fit: a house holds {} (hallways and stairs count as rooms)",
                    ranges.join(", ")
                ));
            }
        }
        let positive = [
            ("storey_height", self.storey_height),
            ("ceiling_height", self.ceiling_height),
            ("door_height", self.door_height),
            ("camera_height", self.camera_height),
            ("viewpoint_spacing", self.viewpoint_spacing),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!(
                    "{name} must be a positive number of metres, not {v}"
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.open_plan_probability) {
            return bad(format!(
                "open_plan_probability must lie in [0, 1], not {}",
                self.open_plan_probability
            ));
        }
        let riser = self.storey_height / STEP_COUNT as f64;
        if riser > MAX_RISER + 1e-9 {
            return bad(format!(
                "storey_height {} m gives {riser:.3} m risers over {STEP_COUNT} steps; at most {MAX_RISER} m is climbable",
                self.storey_height
            ));
        }
        if self.ceiling_height + 0.1 > self.storey_height {
            return bad(format!(
                "ceiling_height {} m leaves no floor slab below the next storey at {} m",
                self.ceiling_height, self.storey_height
            ));
        }
        if self.ceiling_height < 2.2 {
            return bad(format!(
                "ceiling_height {} m is below the 2.2 m a person stands in",
                self.ceiling_height
            ));
        }
        if self.door_height >= self.ceiling_height {
            return bad(format!(
                "door_height {} m must be below the ceiling ({} m)",
                self.door_height, self.ceiling_height
            ));
        }
        if self.camera_height >= self.door_height {
            return bad(format!(
                "camera_height {} m must be below the door height ({} m)",
                self.camera_height, self.door_height
            ));
        }
        if !(1.0..=4.0).contains(&self.viewpoint_spacing) {
            return bad(format!(
                "viewpoint_spacing {} m is outside 1–4 m",
                self.viewpoint_spacing
            ));
        }
        Ok(())
    }
}

/// The scene id of the house of a seed: `house<seed>` (no underscore, so REVERIE's
/// `<scan>_<viewpoint>` keys split cleanly).
pub fn scene_id(seed: u64) -> String {
    format!("house{seed:05}")
}

/// Generates the house of a seed.
pub fn generate(seed: u64, config: &HouseConfig) -> Result<Scene> {
    config.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let floors = match config.floors {
        Some(f) => f,
        None => match config.rooms {
            Some(r) => {
                let fits: Vec<usize> = (1..=MAX_FLOORS)
                    .filter(|&f| r >= layout::min_rooms(f) && r <= layout::max_rooms(f))
                    .collect();
                fits[rng.random_range(0..fits.len())]
            }
            None => [1, 2, 2, 3][rng.random_range(0..4)],
        },
    };
    let rooms = match config.rooms {
        Some(r) => r,
        None => {
            let lo = layout::min_rooms(floors);
            let hi = 14.max(lo + 2).min(layout::max_rooms(floors));
            rng.random_range(lo..=hi)
        }
    };
    let storeys = Storeys {
        storey: config.storey_height,
        ceiling: config.ceiling_height,
        door: config.door_height,
    };
    let plan = layout::plan(&mut rng, config, floors, rooms)?;
    let objects = furnish::furnish(&plan, &mut rng, config.storey_height, config.ceiling_height);
    let mesh = building::build(&plan, &objects, storeys);
    let id = scene_id(seed);
    let (graph, viewpoint_rooms) = viewpoints::build(
        &plan,
        &objects,
        storeys,
        config.camera_height,
        config.viewpoint_spacing,
        &mut rng,
        &id,
    )?;
    let m = |p: [i32; 2]| [p[0] as f64 / 100.0, p[1] as f64 / 100.0];
    let ground_truth = GroundTruth {
        schema: GROUND_TRUTH_SCHEMA.to_string(),
        scene: id,
        floors: (0..floors)
            .map(|f| Floor {
                index: f,
                z_min: f as f64 * config.storey_height,
                z_max: (f + 1) as f64 * config.storey_height,
                ceiling: config.ceiling_height,
            })
            .collect(),
        rooms: plan
            .rooms
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let mut polygon: Vec<[f64; 2]> = r.polygon.iter().map(|&p| m(p)).collect();
                if polygon_area(&polygon) < 0.0 {
                    polygon.reverse();
                }
                Room {
                    id: i,
                    floor: r.floor,
                    room_type: r.room_type,
                    polygon,
                    open_to: (0..plan.rooms.len())
                        .filter(|&j| j != i && plan.open_between(i, j))
                        .collect(),
                }
            })
            .collect(),
        doors: plan
            .doors
            .iter()
            .map(|d| {
                let [a, b] = d.segment.ends();
                Door {
                    kind: d.kind,
                    rooms: d.rooms,
                    segment: [m(a), m(b)],
                    z: d.floor as f64 * config.storey_height,
                    height: if d.kind == crate::scene::DoorKind::Stairs {
                        config.storey_height
                    } else {
                        config.door_height
                    },
                }
            })
            .collect(),
        objects,
    };
    Ok(Scene {
        ground_truth,
        mesh,
        graph,
        viewpoint_rooms,
    })
}
