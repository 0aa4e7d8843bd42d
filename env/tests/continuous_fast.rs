//! The open-floor fast path of MOVE_FORWARD ([`ContinuousScene::forward`]) against the
//! controller ([`ContinuousScene::forward_exact`]) from the same state, over random walks in
//! procedural houses: wherever it applies it gives the controller's place within 1e-6 m and
//! its collision flag, every other move is the controller's own, and the agent walking with
//! it never ends inside geometry or below a floor.

mod continuous_common;

use continuous_common::{floor_of, Referee};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spatialnav_env::continuous::{AgentConfig, ContinuousScene};
use spatialnav_scenes::house::{generate, HouseConfig};

/// The largest difference on the floor plane and the difference in height.
fn distance(a: [f64; 3], b: [f64; 3]) -> (f64, f64) {
    (
        (a[0] - b[0]).abs().max((a[1] - b[1]).abs()),
        (a[2] - b[2]).abs(),
    )
}

#[test]
fn the_fast_path_gives_the_controllers_result() {
    let (mut fast, mut total) = (0usize, 0usize);
    let (mut worst, mut own) = ((0f64, 0f64), (0f64, 0f64));
    let max2 = |a: (f64, f64), b: (f64, f64)| (a.0.max(b.0), a.1.max(b.1));
    for (seed, floors, agent) in [
        (1u64, None, AgentConfig::r2r_ce()),
        (2, None, AgentConfig::rxr_ce()),
        (5, None, AgentConfig::r2r_ce()),
        (11, Some(3), AgentConfig::r2r_ce()),
        (12, Some(2), AgentConfig::rxr_ce()),
    ] {
        let config = HouseConfig {
            floors,
            ..HouseConfig::default()
        };
        let scene = generate(seed, &config).unwrap();
        let cs = ContinuousScene::new(&scene.mesh, &agent).unwrap();
        let referee = Referee::new(&scene.mesh);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let viewpoints = scene.graph.viewpoints();
        let (mut scene_fast, mut scene_total) = (0, 0);
        for episode in 0..12 {
            let v = &viewpoints[rng.random_range(0..viewpoints.len())];
            let f = floor_of(v);
            // (A viewpoint may have no room for the larger RxR-CE capsule.)
            let Some(mut feet) = cs
                .mover()
                .settle(cs.world(), [f[0], f[1], f[2] + 0.05], 0.5)
            else {
                continue;
            };
            let mut heading: f64 = rng.random_range(-3.1..3.1);
            for step in 0..300 {
                let a: f64 = rng.random();
                if a < 0.6 {
                    let out = cs.forward(feet, heading);
                    scene_total += 1;
                    if !out.fast_path {
                        assert_eq!(out, cs.forward_exact(feet, heading));
                    }
                    if out.fast_path {
                        scene_fast += 1;
                        let exact = cs.forward_exact(feet, heading);
                        let d = distance(out.position, exact.position);
                        worst = max2(worst, d);
                        // The controller's own noise: the same move from 1e-7 m aside.
                        let nudged = cs.forward_exact([feet[0] + 1e-7, feet[1], feet[2]], heading);
                        let shifted = [
                            exact.position[0] + 1e-7,
                            exact.position[1],
                            exact.position[2],
                        ];
                        own = max2(own, distance(nudged.position, shifted));
                        assert!(
                            d.0 <= 1e-6
                                && d.1 <= 1e-6
                                && out.collided == exact.collided
                                && !exact.undone,
                            "seed {seed} ({}), episode {episode}, step {step}: from {feet:?} heading {heading}: fast {out:?}, controller {exact:?}",
                            agent.name
                        );
                    }
                    feet = out.position;
                } else if a < 0.8 {
                    heading += agent.turn_angle;
                } else {
                    heading -= agent.turn_angle;
                }
                if let Some(fault) = referee.fault(feet, agent.radius, agent.height) {
                    panic!(
                        "seed {seed} ({}), episode {episode}, step {step}: {fault}",
                        agent.name
                    );
                }
            }
        }
        eprintln!(
            "seed {seed} ({}): {scene_fast} of {scene_total} forward moves on the fast path",
            agent.name
        );
        fast += scene_fast;
        total += scene_total;
    }
    let share = fast as f64 / total as f64;
    eprintln!(
        "fast path: {fast} of {total} forward moves ({:.0} %), largest difference from the controller: {:.1e} m on the floor plane, {:.1e} m in height (the controller's own noise, the same move from 1e-7 m aside: {:.1e} m, {:.1e} m)",
        share * 100.0,
        worst.0,
        worst.1,
        own.0,
        own.1
    );
    assert!(total >= 10_000, "{total} forward moves");
    // The walks start at viewpoints, in open rooms: a fast path that never applies is broken.
    assert!(share > 0.1, "only {:.1} % on the fast path", share * 100.0);
}

#[test]
fn the_fast_path_refuses_what_it_cannot_vouch_for() {
    let scene = generate(1, &HouseConfig::default()).unwrap();
    let cs = ContinuousScene::new(&scene.mesh, &AgentConfig::r2r_ce()).unwrap();
    let v = &scene.graph.viewpoints()[0];
    let f = floor_of(v);
    let feet = cs
        .mover()
        .settle(cs.world(), [f[0], f[1], f[2] + 0.05], 0.5)
        .unwrap();
    // Not resting on the floor (lifted 1 cm): the controller would settle it.
    assert!(cs
        .fast_forward([feet[0], feet[1], feet[2] + 0.01], 0.0)
        .is_none());
    // Non-finite input and places off the grid.
    assert!(cs.fast_forward([f64::NAN, feet[1], feet[2]], 0.0).is_none());
    assert!(cs.fast_forward(feet, f64::INFINITY).is_none());
    assert!(cs.fast_forward([1e6, 1e6, feet[2]], 0.0).is_none());
    // Walking one way, the fast path stops applying before the wall.
    let mut p = feet;
    for _ in 0..200 {
        let out = cs.forward(p, 0.3);
        if out.collided {
            assert!(!out.fast_path, "a fast move collided at {p:?}");
        }
        p = out.position;
    }
}
