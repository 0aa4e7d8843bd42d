//! The continuous simulator's motion: a capsule moved by rapier's character controller never
//! ends a step inside geometry or below a floor, and the collision world reports bad meshes.

mod continuous_common;

use continuous_common::{floor_of, Referee};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spatialnav_env::continuous::{AgentConfig, CollisionWorld, Mover};
use spatialnav_env::EnvError;
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::{Category, Surface, TriMesh};

#[test]
fn random_actions_never_end_inside_geometry() {
    let mut total = 0;
    for (seed, config) in [
        (1u64, AgentConfig::r2r_ce()),
        (2, AgentConfig::rxr_ce()),
        (3, AgentConfig::r2r_ce()),
    ] {
        let scene = generate(seed, &HouseConfig::default()).unwrap();
        let world = CollisionWorld::from_mesh(&scene.mesh).unwrap();
        let referee = Referee::new(&scene.mesh);
        let mover = Mover::new(&config).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let viewpoints = scene.graph.viewpoints();
        let mut collisions = 0;
        for episode in 0..10 {
            let v = &viewpoints[rng.random_range(0..viewpoints.len())];
            let f = floor_of(v);
            let start = [f[0], f[1], f[2] + 0.05];
            let Some(mut feet) = mover.settle(&world, start, 0.5) else {
                panic!(
                    "seed {seed}: viewpoint {} ({start:?}) has no room for the agent",
                    v.id
                );
            };
            let mut heading: f64 = rng.random_range(-3.1..3.1);
            for step in 0..340 {
                let a: f64 = rng.random();
                if a < 0.6 {
                    let out = mover.forward(&world, feet, heading);
                    collisions += out.collided as usize;
                    feet = out.position;
                } else if a < 0.8 {
                    heading += config.turn_angle;
                } else {
                    heading -= config.turn_angle;
                }
                total += 1;
                if let Some(fault) = referee.fault(feet, config.radius, config.height) {
                    panic!(
                        "seed {seed}, episode {episode}, step {step} ({}): {fault}",
                        config.name
                    );
                }
            }
        }
        eprintln!("seed {seed} ({}): {collisions} collisions", config.name);
    }
    assert!(total >= 10_000);
}

#[test]
fn the_agent_slides_along_a_wall_and_stops_at_one() {
    let scene = generate(4, &HouseConfig::default()).unwrap();
    let world = CollisionWorld::from_mesh(&scene.mesh).unwrap();
    let mover = Mover::new(&AgentConfig::r2r_ce()).unwrap();
    let v = &scene.graph.viewpoints()[0];
    let f = floor_of(v);
    let mut feet = mover
        .settle(&world, [f[0], f[1], f[2] + 0.05], 0.5)
        .unwrap();
    // Walk straight in one direction: the agent must end against a wall, blocked.
    let mut blocked = false;
    for _ in 0..200 {
        let out = mover.forward(&world, feet, 0.3);
        feet = out.position;
        if out.collided {
            blocked = true;
        }
    }
    assert!(blocked, "200 steps in one direction never met a wall");
    assert!(
        (feet[2] - f[2]).abs() < 0.25,
        "stayed on its floor: {feet:?} from {f:?}"
    );
}

fn surface() -> Surface {
    Surface {
        category: Category::FLOOR,
        instance: 0,
        colour: [1, 2, 3],
    }
}

#[test]
fn bad_meshes_are_refused_or_cleaned_with_a_report() {
    let empty = CollisionWorld::from_mesh(&TriMesh::new()).unwrap_err();
    assert!(
        empty.to_string().contains("nothing to collide with"),
        "{empty}"
    );

    let mut nan = TriMesh::new();
    nan.push_triangle(
        [[0.0, 0.0, 0.0], [1.0, 0.0, f32::NAN], [0.0, 1.0, 0.0]],
        surface(),
    );
    let e = CollisionWorld::from_mesh(&nan).unwrap_err();
    assert!(matches!(e, EnvError::Scene(_)));
    assert!(
        e.to_string().contains("vertex 1") && e.to_string().contains("non-finite"),
        "{e}"
    );

    let mut out_of_range = TriMesh::new();
    out_of_range.push_triangle(
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        surface(),
    );
    out_of_range.triangles[0][2] = 7;
    let e = CollisionWorld::from_mesh(&out_of_range).unwrap_err();
    assert!(e.to_string().contains("triangle 0 names vertex 7"), "{e}");

    let mut messy = TriMesh::new();
    let quad = [
        [0.0, 0.0, 0.0],
        [4.0, 0.0, 0.0],
        [4.0, 4.0, 0.0],
        [0.0, 4.0, 0.0],
    ];
    messy.push_quad(quad, surface());
    messy.push_quad(quad, surface()); // duplicates
    messy.push_triangle(
        [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 2.0, 0.0]],
        surface(),
    ); // collinear
    messy.push_triangle(
        [[5.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 1.0, 0.0]],
        surface(),
    ); // repeated corner
       // A fin on the diagonal edge shared by the quad's two triangles: a non-manifold edge.
    messy.push_triangle(
        [[0.0, 0.0, 0.0], [4.0, 4.0, 0.0], [2.0, 2.0, 1.0]],
        surface(),
    );
    let world = CollisionWorld::from_mesh(&messy).unwrap();
    let r = world.report();
    assert_eq!(
        (r.triangles, r.kept, r.degenerate, r.duplicates),
        (7, 3, 2, 2),
        "{r:?}"
    );
    assert_eq!(r.non_manifold_edges, 1, "{r:?}");
    // What was dropped is said, in a sentence a run prints as a warning.
    let note = r.note().expect("drops are reported");
    assert!(
        note.contains("2 degenerate and 2 duplicate") && note.contains("1 non-manifold"),
        "{note}"
    );
    let clean = CollisionWorld::from_mesh(&{
        let mut m = TriMesh::new();
        m.push_quad(quad, surface());
        m
    })
    .unwrap();
    assert_eq!(clean.report().note(), None);
}

#[test]
fn configs_are_checked() {
    let mut c = AgentConfig::r2r_ce();
    c.radius = f64::NAN;
    assert!(Mover::new(&c).unwrap_err().to_string().contains("radius"));
    let mut c = AgentConfig::rxr_ce();
    c.height = 0.3;
    assert!(Mover::new(&c).unwrap_err().to_string().contains("diameter"));
}
