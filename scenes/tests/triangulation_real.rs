//! Object positions triangulated from REVERIE's boxes on the real Matterport3D scans, checked
//! against the annotated object centres of the one scan that has both (`pLe4wQe7qrG`).
//!
//! Reads `SPATIALNAV_DATA` (or `../shared/data`); without it the test prints why it skips (or
//! fails, with `SPATIALNAV_REQUIRE_DATA=1`).

use spatialnav_scenes::sources::mp3d_annotations::Mp3dAnnotations;
use spatialnav_scenes::sources::reverie_bbox::Sightings;
use spatialnav_scenes::ssg::room_types::NaiveBayesRooms;
use spatialnav_scenes::ssg::triangulate::{place_all, Confidence, TriangulationConfig};
use spatialnav_scenes::ssg::viewpoint_rooms::viewpoint_room_types;
use spatialnav_scenes::{data_dir_for_test, Category, NavGraphSet};

const BBOX: &str = "reverie/BBox_val_unseen_scans.json";
const SCAN: &str = "pLe4wQe7qrG";

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn triangulated_objects_lie_near_their_annotated_centres() {
    let Some(dir) = data_dir_for_test(
        "triangulation against the Matterport3D annotations",
        &[BBOX, "mp3d/annotations/house_regions_8scans.json"],
    ) else {
        return;
    };
    let sightings = Sightings::read(&dir.join(BBOX)).unwrap();
    assert_eq!(sightings.scans.len(), 11, "the 11 val_unseen scans");
    let graph = NavGraphSet::in_data_dir(&dir).get(SCAN).unwrap();
    let placed = place_all(
        sightings.scan(SCAN).unwrap(),
        &graph,
        &TriangulationConfig::default(),
    )
    .unwrap();
    let annotations = Mp3dAnnotations::in_data_dir(&dir).unwrap();
    let truth = &annotations.scan(SCAN).unwrap().objects;
    let mut high = Vec::new();
    let mut low = Vec::new();
    let mut names_agree = 0;
    for p in &placed {
        let Some(t) = truth.iter().find(|t| t.object_index.to_string() == p.id) else {
            continue;
        };
        names_agree += usize::from(t.category_raw.replace('#', " ") == p.name);
        let d = t
            .center
            .iter()
            .zip(p.position)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        match p.confidence {
            Confidence::High => high.push(d),
            Confidence::Low => low.push(d),
        }
    }
    let matched = high.len() + low.len();
    println!(
        "{SCAN}: {} objects placed, {matched} with an annotation ({names_agree} same raw name); \
         {} triangulated, median error {:.2} m; {} from one bearing, median error {:.2} m",
        placed.len(),
        high.len(),
        median(high.clone()),
        low.len(),
        median(low.clone()),
    );
    // The file boxes few objects of this scan (31 viewpoints, 7 objects seen in a view), but
    // each is the annotated object of the same index and name.
    assert!(
        matched >= 5 && names_agree == matched,
        "ids are .house object indices"
    );
    assert!(high.len() >= 3);
    assert!(median(high) < 0.6);
    // Over every scan of the file: 779 of 1,868 objects seen in a view are fixed by two
    // viewpoints or more (measured); the rest have a bearing only.
    let graphs = NavGraphSet::in_data_dir(&dir);
    let (mut all, mut fixed) = (0, 0);
    for (scan, objects) in &sightings.scans {
        let placed = place_all(
            objects,
            &graphs.get(scan).unwrap(),
            &TriangulationConfig::default(),
        )
        .unwrap();
        all += placed.len();
        fixed += placed
            .iter()
            .filter(|p| p.confidence == Confidence::High)
            .count();
    }
    println!(
        "all 11 scans: {all} objects placed, {fixed} triangulated from two viewpoints or more"
    );
    assert!(all > 1500 && fixed * 3 > all, "{fixed} of {all}");
}

#[test]
fn raw_names_map_to_the_annotated_categories() {
    let Some(dir) = data_dir_for_test(
        "raw names against the Matterport3D annotations",
        &["mp3d/annotations/house_regions_8scans.json"],
    ) else {
        return;
    };
    let annotations = Mp3dAnnotations::in_data_dir(&dir).unwrap();
    let (mut total, mut right) = (0, 0);
    let mut wrong = std::collections::BTreeMap::new();
    for scan in annotations.scans.values() {
        for o in &scan.objects {
            // `?` has no category and `remove` (void) marks scanning debris.
            if o.mpcat40 == "?" || o.mpcat40 == "void" {
                continue;
            }
            total += 1;
            let got = Category::from_raw_name(&o.category_raw);
            if got.name() == o.mpcat40 {
                right += 1;
            } else {
                *wrong
                    .entry((o.category_raw.clone(), o.mpcat40.clone(), got.name()))
                    .or_insert(0) += 1;
            }
        }
    }
    let accuracy = right as f64 / total as f64;
    println!("raw names: {right} of {total} objects of the 8 annotated scans ({:.1} %) get the annotated category", 100.0 * accuracy);
    for ((raw, truth, got), n) in &wrong {
        println!("  {n:>3} {raw} -> {got} (annotated {truth})");
    }
    assert!(accuracy > 0.85, "{accuracy}");
}

#[test]
fn viewpoint_room_types_against_the_annotated_regions() {
    let Some(dir) = data_dir_for_test(
        "viewpoint room types against the Matterport3D regions",
        &[BBOX, "mp3d/annotations/house_regions_8scans.json"],
    ) else {
        return;
    };
    let sightings = Sightings::read(&dir.join(BBOX)).unwrap();
    let guessed = viewpoint_room_types(
        sightings.scan(SCAN).unwrap(),
        NaiveBayesRooms::default_model(),
    )
    .unwrap();
    let truth = Mp3dAnnotations::in_data_dir(&dir)
        .unwrap()
        .convert(SCAN)
        .unwrap();
    let (mut total, mut right) = (0, 0);
    for (vp, g) in &guessed {
        let Some(&room) = truth.viewpoint_rooms.get(vp) else {
            continue;
        };
        let annotated = truth.ground_truth.rooms[room].room_type;
        total += 1;
        right += usize::from(annotated == g.room_type);
        println!(
            "  {vp}: {} ({} objects, p {:.2}), annotated {}",
            g.room_type.name(),
            g.objects,
            g.confidence,
            annotated.name()
        );
    }
    println!("{SCAN}: room type right at {right} of {total} viewpoints that see an object");
    // Measured, not tuned: 0 of 17 at the time of writing. The scan is a church whose regions
    // are all annotated "other room", a type the procedural model does not have, so this is
    // a measurement to report, not yet a target.
    assert!(total >= 10, "{total} viewpoints compared");
    let known = NaiveBayesRooms::default_model().room_types();
    assert!(guessed.values().all(|g| known.contains(&g.room_type)
        && g.confidence > 0.0
        && g.confidence <= 1.0
        && g.objects > 0));
}
