//! Property tests of procedural houses over many seeds.

use spatialnav_scenes::house::{generate, HouseConfig};

#[test]
fn quick_survey() {
    let mut fails = 0;
    for seed in 0..200u64 {
        match generate(seed, &HouseConfig::default()) {
            Ok(s) => {
                if seed < 5 {
                    eprintln!(
                        "{seed}: floors {} rooms {} objects {} vps {} edges {} tris {}",
                        s.ground_truth.floors.len(),
                        s.ground_truth.rooms.len(),
                        s.ground_truth.objects.len(),
                        s.graph.len(),
                        s.graph.edge_count(),
                        s.mesh.len()
                    );
                }
            }
            Err(e) => {
                fails += 1;
                eprintln!("{seed}: {e}");
            }
        }
    }
    assert_eq!(fails, 0);
}

#[test]
#[ignore]
fn debug_seed() {
    use spatialnav_scenes::house::{furnish, layout};
    let seed: u64 = std::env::var("SEED").unwrap().parse().unwrap();
    let room: usize = std::env::var("ROOM").unwrap().parse().unwrap();
    let config = HouseConfig::default();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
    let floors = [1, 2, 2, 3][rand::Rng::random_range(&mut rng, 0..4)];
    let lo = layout::min_rooms(floors);
    let hi = 14.max(lo + 2).min(layout::max_rooms(floors));
    let rooms = rand::Rng::random_range(&mut rng, lo..=hi);
    let plan = layout::plan(&mut rng, &config, floors, rooms).unwrap();
    let objects = furnish::furnish(&plan, &mut rng, 3.0, 2.7);
    eprintln!("room {room}: {:?}", plan.rooms[room]);
    for d in plan.doors.iter().filter(|d| d.rooms.contains(&room)) {
        eprintln!("door {:?}", d);
    }
    for o in objects.iter().filter(|o| o.room == room) {
        let (lo, hi) = o.obb.aabb();
        eprintln!("{} {:.2?} {:.2?}", o.name, lo, hi);
    }
    eprintln!("{:?}", generate(seed, &config).err());
}
