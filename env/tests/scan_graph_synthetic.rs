//! The real scans' scene-graph pipeline ([`ScanGraph`]: floors from camera heights, objects
//! triangulated from object boxes, rooms from what viewpoints see) run on procedural houses,
//! whose ground truth is known: the houses write the same box files as REVERIE's, so the
//! pipeline's errors can be measured where the real scans cannot measure them.

use spatialnav_env::synthetic::house_dataset::generate_house;
use spatialnav_env::synthetic::records::reverie_visible;
use spatialnav_env::synthetic::visibility::viewpoint_room;
use spatialnav_scenes::house::HouseConfig;
use spatialnav_scenes::sources::reverie_bbox::Sightings;
use spatialnav_scenes::ssg::mp3d_scan::{ScanGraph, ScanGraphConfig};
use spatialnav_scenes::ssg::room_types::NaiveBayesRooms;

#[test]
fn scan_graph_of_procedural_houses_against_their_ground_truth() {
    let (mut errors, mut fixed, mut placed) = (Vec::new(), 0, 0);
    let (mut typed, mut right, mut floors_right) = (0, 0, 0);
    let houses = [101_u64, 202, 303, 404];
    for seed in houses {
        let house = generate_house(seed, &HouseConfig::default()).unwrap();
        let scene = &house.scene;
        let boxes = serde_json::to_value(reverie_visible(scene, &house.visible)).unwrap();
        let sightings = Sightings::from_value(std::path::Path::new("mem.json"), &boxes).unwrap();
        let built = ScanGraph::build(
            &scene.graph,
            sightings.scan(scene.id()).unwrap(),
            NaiveBayesRooms::default_model(),
            &ScanGraphConfig::default(),
        )
        .unwrap();
        floors_right += usize::from(built.ssg.floors.len() == scene.ground_truth.floors.len());
        for o in &built.ssg.objects {
            let truth = scene
                .ground_truth
                .objects
                .iter()
                .find(|t| t.id == o.id)
                .unwrap();
            placed += 1;
            if o.confidence > 0.5 {
                fixed += 1;
                errors.push(spatialnav_scenes::distance(
                    &truth.obb.center,
                    &o.obb.center,
                ));
            }
            assert_eq!(o.name.as_deref(), Some(truth.name.as_str()));
        }
        for (v, vp) in scene.graph.viewpoints().iter().enumerate() {
            let Some(guess) = built.viewpoint_types.get(&vp.id) else {
                continue;
            };
            let Some(room) = scene
                .ground_truth
                .rooms
                .iter()
                .find(|r| r.id == viewpoint_room(scene, v))
            else {
                continue;
            };
            typed += 1;
            right += usize::from(guess.room_type == room.room_type);
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let accuracy = right as f64 / typed as f64;
    println!(
        "{} houses: {floors_right} with the right number of floors; {placed} objects, {fixed} \
         triangulated, median error {median:.2} m; room type right at {right} of {typed} \
         viewpoints ({:.1} %)",
        houses.len(),
        100.0 * accuracy
    );
    assert_eq!(floors_right, houses.len());
    assert!(
        fixed * 2 > placed && median < 0.5,
        "{fixed}/{placed}, {median}"
    );
    assert!(accuracy > 0.5, "{accuracy}");
}
