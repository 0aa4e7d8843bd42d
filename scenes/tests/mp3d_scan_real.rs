//! The scene graphs of the real Matterport3D scans built from REVERIE's object boxes
//! ([`ScanGraph`]): every scan of the box file builds, every viewpoint gets a floor and a
//! room, multi-storey scans get their storeys, and on the one scan that also has the
//! Matterport3D annotations the objects lie near their annotated centres.
//!
//! Reads `SPATIALNAV_DATA` (or `../shared/data`); without it the tests print why they skip (or
//! fail, with `SPATIALNAV_REQUIRE_DATA=1`).

use spatialnav_scenes::sources::mp3d_annotations::Mp3dAnnotations;
use spatialnav_scenes::sources::reverie_bbox::Sightings;
use spatialnav_scenes::ssg::mp3d_scan::{ScanGraph, ScanGraphConfig};
use spatialnav_scenes::ssg::room_types::NaiveBayesRooms;
use spatialnav_scenes::ssg::Ssg;
use spatialnav_scenes::{data_dir_for_test, NavGraphSet};

const BBOX: &str = "reverie/BBox_val_unseen_scans.json";

#[test]
fn every_val_unseen_scan_builds_a_scene_graph() {
    let Some(dir) = data_dir_for_test("scene graphs of the real scans", &[BBOX]) else {
        return;
    };
    let sightings = Sightings::read(&dir.join(BBOX)).unwrap();
    let graphs = NavGraphSet::in_data_dir(&dir);
    let model = NaiveBayesRooms::default_model();
    let mut multi_storey = 0;
    for (scan, objects) in &sightings.scans {
        let graph = graphs.get(scan).unwrap();
        let built = ScanGraph::build(&graph, objects, model, &ScanGraphConfig::default()).unwrap();
        let ssg = &built.ssg;
        println!(
            "{scan}: {} viewpoints, {} floors, {} rooms, {} objects ({} connections)",
            graph.len(),
            ssg.floors.len(),
            ssg.rooms.len(),
            ssg.objects.len(),
            ssg.connections.len()
        );
        assert_eq!(built.viewpoint_room.len(), graph.len());
        assert_eq!(built.viewpoint_floor.len(), graph.len());
        for (v, &room) in built.viewpoint_room.iter().enumerate() {
            let r = &ssg.rooms[room];
            assert_eq!(r.floor, built.viewpoint_floor[v], "{scan} viewpoint {v}");
            let p = graph.viewpoint(v).position;
            assert!(
                r.contains_xy([p[0], p[1]]),
                "{scan}: a room's outline holds its viewpoints"
            );
            assert_eq!(
                ssg.floor_at(p[2]),
                Some(r.floor),
                "{scan} viewpoint {v}: camera height on its floor"
            );
        }
        assert!(ssg
            .objects
            .iter()
            .all(|o| o.name.is_some() && !o.seen_from.is_empty()));
        multi_storey += usize::from(ssg.floors.len() > 1);
        // The JSON form keeps the names and the sightings.
        let back = Ssg::from_json_str(&ssg.to_json(), std::path::Path::new("mem")).unwrap();
        assert_eq!(&back, ssg);
    }
    assert!(
        multi_storey >= 3,
        "{multi_storey} scans with more than one floor"
    );
}

#[test]
fn scan_graph_objects_against_the_annotations() {
    let scan = "pLe4wQe7qrG";
    let Some(dir) = data_dir_for_test(
        "scan graph against the Matterport3D annotations",
        &[BBOX, "mp3d/annotations/house_regions_8scans.json"],
    ) else {
        return;
    };
    let sightings = Sightings::read(&dir.join(BBOX)).unwrap();
    let graph = NavGraphSet::in_data_dir(&dir).get(scan).unwrap();
    let built = ScanGraph::build(
        &graph,
        sightings.scan(scan).unwrap(),
        NaiveBayesRooms::default_model(),
        &ScanGraphConfig::default(),
    )
    .unwrap();
    let truth = Mp3dAnnotations::in_data_dir(&dir).unwrap();
    let converted = truth.convert(scan).unwrap();
    assert_eq!(
        built.ssg.floors.len(),
        converted.ground_truth.floors.len(),
        "storeys"
    );
    let annotated = &truth.scan(scan).unwrap().objects;
    let mut errors: Vec<f64> = built
        .ssg
        .objects
        .iter()
        .filter(|o| o.confidence > 0.5)
        .filter_map(|o| {
            let t = annotated.iter().find(|t| t.object_index == o.id as usize)?;
            Some(spatialnav_scenes::distance(&t.center, &o.obb.center))
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    println!("{scan}: triangulated object errors {errors:.2?}");
    assert!(errors.len() >= 3 && errors[errors.len() / 2] < 0.6);
}
