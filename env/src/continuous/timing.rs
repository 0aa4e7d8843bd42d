//! What `spatialnav bench continuous` measures, with its reference timed in the same run:
//! low-level steps per second on one core without images (VLN-CE's random mix of
//! MOVE_FORWARD, TURN_LEFT and TURN_RIGHT), against the naive reference (the controller's
//! default settings and a fresh physics world and query pipeline per forward move); steps per
//! second with the compass image rendered at the agent's exact pose; an episode reset (the
//! goal's distance field included); the waypoint predictor.
//!
//! The comparison, made fair:
//! - Both walk the same actions from the same starts: the agent is put back at a viewpoint,
//!   facing heading 0, every 400 steps (before the 500-step limit), in the same order.
//! - Ours is [`ContinuousSim::step`] as a user calls it: the open-floor fast path where it
//!   applies, else the controller with this crate's settings and the query pipeline of the
//!   scene's collision world, plus the support check, the retry at risers and the safety net;
//!   and the memo of its last moves, which this random walk seldom meets again (about 1 % of
//!   its forward moves; the oracle's walks find most of theirs there).
//!   Its resets (the goal's distance field) are not timed in `steps_per_s`: they are not
//!   low-level steps, and `reset_s` reports them.
//! - The naive reference is "the controller with default settings and a fresh query per
//!   step": [`naive_forward`] (the same support check, retry and safety net, no fast path)
//!   for each forward move; turns only change the heading; putting the agent back costs it
//!   nothing.
//! - `fast_path_share` is the share of ours' forward moves that took the fast path.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spatialnav_scenes::house::{self, HouseConfig};

use super::motion::{naive_forward, AgentConfig};
use super::sim::{ContinuousScene, ContinuousSim, LowLevelAction};
use crate::error::Result;
use crate::observe::observation::AgentPlace;
use crate::observe::observer::{ObservationConfig, Observer, SceneSource};

/// The measurements.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ContinuousTiming {
    /// Low-level steps per second, no images, one core.
    pub steps_per_s: f64,
    /// The naive reference's steps per second, same actions.
    pub naive_steps_per_s: f64,
    /// Steps per second with the compass image at every step.
    pub compass_steps_per_s: f64,
    /// One episode reset, the distance field included (s).
    pub reset_s: f64,
    /// One waypoint proposal (ms).
    pub waypoints_ms: f64,
    /// Building the scene: collision world and navigable grid (s).
    pub scene_s: f64,
    /// The share of ours' forward moves that took the open-floor fast path.
    pub fast_path_share: f64,
}

/// Times the continuous simulator in built-in house `seed` over `steps` low-level steps (the
/// compass over `compass_steps`); run it inside a one-thread pool for the one-core figures.
pub fn time_continuous(seed: u64, steps: usize, compass_steps: usize) -> Result<ContinuousTiming> {
    let scene = house::generate(seed, &HouseConfig::default())?;
    let t = Instant::now();
    let built = std::sync::Arc::new(ContinuousScene::new(&scene.mesh, &AgentConfig::r2r_ce())?);
    let scene_s = t.elapsed().as_secs_f64();
    let floor = |v: &spatialnav_scenes::Viewpoint| {
        [
            v.position[0],
            v.position[1],
            v.position[2] - v.height.unwrap_or(1.5),
        ]
    };
    let points: Vec<[f64; 3]> = scene.graph.viewpoints().iter().map(floor).collect();
    let (start, goal) = (points[0], points[points.len() - 1]);
    let mut sim = ContinuousSim::new(built.clone());
    let t = Instant::now();
    let resets = 20;
    for _ in 0..resets {
        sim.reset(start, 0.0, goal)?;
    }
    let reset_s = t.elapsed().as_secs_f64() / resets as f64;
    // Only the proposals are timed: subtracting a mean reset from reset-and-propose left
    // noise, often below zero.
    let proposals = 200;
    let mut proposing = 0.0;
    for k in 0..proposals {
        sim.reset(points[k % points.len()], 0.0, goal)?;
        let t = Instant::now();
        std::hint::black_box(sim.waypoints().len());
        proposing += t.elapsed().as_secs_f64();
    }
    let waypoints_ms = proposing / proposals as f64 * 1e3;
    let mix = [
        LowLevelAction::MoveForward,
        LowLevelAction::TurnLeft,
        LowLevelAction::TurnRight,
    ];
    let actions: Vec<LowLevelAction> = {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..steps).map(|_| mix[rng.random_range(0..3)]).collect()
    };
    // The starts, as the simulator settles them: episode `k` starts at `starts[k]`.
    let segment = 400;
    let mut starts = Vec::new();
    for k in 0..steps.div_ceil(segment) {
        sim.reset(points[k % points.len()], 0.0, goal)?;
        starts.push(sim.state().position);
    }
    // Ours: the simulator's own steps; only the steps are timed, not the resets.
    let mut sim = ContinuousSim::new(built.clone());
    let mut elapsed = 0.0;
    for (k, chunk) in actions.chunks(segment).enumerate() {
        sim.reset(points[k % points.len()], 0.0, goal)?;
        let t = Instant::now();
        for &a in chunk {
            sim.step(a)?;
        }
        elapsed += t.elapsed().as_secs_f64();
    }
    let steps_per_s = steps as f64 / elapsed;
    let fast_path_share = sim.fast_path_share().unwrap_or(0.0);
    // The naive reference: the same actions from the same starts, a fresh world per forward
    // move.
    let (mover, world) = (built.mover(), built.world());
    let turn = mover.config().turn_angle;
    let t = Instant::now();
    for (k, chunk) in actions.chunks(segment).enumerate() {
        let (mut feet, mut heading) = (starts[k], 0.0);
        for &a in chunk {
            match a {
                LowLevelAction::MoveForward => {
                    feet = naive_forward(mover, world, feet, heading).position
                }
                LowLevelAction::TurnLeft => heading -= turn,
                _ => heading += turn,
            }
        }
    }
    let naive_steps_per_s = steps as f64 / t.elapsed().as_secs_f64();
    // With the compass image rendered where the agent stands.
    let compass = ObservationConfig {
        panorama: crate::observe::observer::PanoramaKind::Compass,
        ..ObservationConfig::default()
    };
    let observer = Observer::new(compass, SceneSource::Builtin)?;
    sim.reset(start, 0.0, goal)?;
    let camera = |p: [f64; 3]| [p[0], p[1], p[2] + HouseConfig::default().camera_height];
    let place = |s: &ContinuousSim| AgentPlace {
        scan: scene.id().to_string(),
        place: None,
        position: camera(s.state().position),
        heading: s.state().heading,
        candidates: Vec::new(),
        trail: Vec::new(),
    };
    observer.observe(&place(&sim))?;
    let t = Instant::now();
    for &a in actions.iter().take(compass_steps) {
        if sim.state().done {
            sim.reset(start, 0.0, goal)?;
        }
        sim.step(a)?;
        std::hint::black_box(observer.observe(&place(&sim))?);
    }
    let compass_steps_per_s = compass_steps as f64 / t.elapsed().as_secs_f64();
    Ok(ContinuousTiming {
        steps_per_s,
        naive_steps_per_s,
        compass_steps_per_s,
        reset_s,
        waypoints_ms,
        scene_s,
        fast_path_share,
    })
}
