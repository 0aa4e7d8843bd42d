//! Labels and legends of the plans: on a built-in house's floor plans and scene-graph
//! pictures (and, when the real data is there, on a real scan's scene-graph picture) no label
//! covers another, none covers a stroke it was kept off (stair arrows, door bars, open
//! connections), every label lies inside the picture, and a legend is drawn: its box holds
//! the colours of the marks it explains.
//!
//! Reads `SPATIALNAV_DATA` (or `../shared/data`) for the real scan; without it that test
//! prints why it skips.

use spatialnav_scenes::draw::labels::{LabelKind, LabelPlacer, PxBox};
use spatialnav_scenes::draw::palette::room_marker_colour;
use spatialnav_scenes::house::topdown::{render_floor_labelled, TopDownStyle};
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::ssg::render::{render_floor_framed, SsgStyle};
use spatialnav_scenes::ssg::Ssg;
use tiny_skia::Pixmap;

/// Checks the placed boxes; returns the legend's box and the number of labels of each kind.
fn check(placer: &LabelPlacer, size: (u32, u32), what: &str) -> (PxBox, usize, usize) {
    let placed = placer.placed();
    for (i, (ka, a)) in placed.iter().enumerate() {
        assert!(
            a.within(size.0, size.1),
            "{what}: {ka:?} {a:?} outside {size:?}"
        );
        for (kb, b) in &placed[i + 1..] {
            assert!(!a.overlaps(b), "{what}: {ka:?} {a:?} overlaps {kb:?} {b:?}");
        }
        for s in placer.strokes() {
            // The soft strokes may be covered when nothing else is free; the plans have none.
            assert!(
                *ka == LabelKind::Legend || !a.crosses(s),
                "{what}: {ka:?} {a:?} crosses {s:?}"
            );
        }
        for b in placer.blocked() {
            assert!(
                *ka == LabelKind::Legend || !a.overlaps(b),
                "{what}: {ka:?} {a:?} covers the mark {b:?}"
            );
        }
    }
    let count = |k: LabelKind| placed.iter().filter(|(kind, _)| *kind == k).count();
    let legend = placed
        .iter()
        .find(|(k, _)| *k == LabelKind::Legend)
        .map(|(_, b)| *b)
        .unwrap_or_else(|| panic!("{what}: no legend"));
    (legend, count(LabelKind::Room), count(LabelKind::Object))
}

/// The opaque colours inside a box.
fn colours(p: &Pixmap, b: PxBox) -> Vec<[u8; 3]> {
    (b.y0..b.y1)
        .flat_map(|y| (b.x0..b.x1).map(move |x| (x, y)))
        .filter_map(|(x, y)| p.pixel(x as u32, y as u32))
        .map(|c| [c.red(), c.green(), c.blue()])
        .collect()
}

#[test]
fn floor_plans_place_labels_apart_and_explain_their_marks() {
    let (mut rooms, mut objects) = (0, 0);
    for seed in [1, 2, 3] {
        let scene = generate(seed, &HouseConfig::default()).unwrap();
        for f in &scene.ground_truth.floors {
            let what = format!("house {seed} floor {}", f.index);
            let (p, placer) =
                render_floor_labelled(&scene, f.index, &TopDownStyle::default()).unwrap();
            let (legend, r, o) = check(&placer, (p.width(), p.height()), &what);
            // For a person to look at.
            let name = format!("floor_plan_house{seed}_{}.png", f.index);
            p.save_png(std::env::temp_dir().join(name)).unwrap();
            rooms += r;
            objects += o;
            // The legend sits below the plan and shows the walls' colour, a viewpoint dot's
            // colour and its text.
            let c = colours(&p, legend);
            assert!(c.contains(&[58, 58, 62]), "{what}: no wall key");
            assert!(
                c.contains(&room_marker_colour(0)),
                "{what}: no viewpoint key"
            );
            let ink = c.iter().filter(|q| q.iter().all(|&v| v < 60)).count();
            assert!(ink > 300, "{what}: {ink} ink pixels in the legend");
        }
    }
    assert!(
        rooms >= 10 && objects >= 10,
        "{rooms} room and {objects} object labels"
    );
}

#[test]
fn scene_graph_pictures_place_labels_apart_and_explain_confidences() {
    for seed in [1, 2] {
        let scene = generate(seed, &HouseConfig::default()).unwrap();
        let ssg = Ssg::from_ground_truth(&scene.ground_truth);
        for floor in 0..ssg.floors.len() {
            let what = format!("scene graph of house {seed} floor {floor}");
            let (p, frame) = render_floor_framed(&ssg, floor, &SsgStyle::default()).unwrap();
            let (legend, rooms, _) = check(frame.labels(), frame.size(), &what);
            let name = format!("ssg_house{seed}_floor{floor}.png");
            p.save_png(std::env::temp_dir().join(name)).unwrap();
            assert!(rooms > 0, "{what}: no room label");
            // The key of the "#id (confidence)" sample: the id's ink on its light box.
            let c = colours(&p, legend);
            assert!(c.contains(&[236, 236, 240]), "{what}: no id sample");
            // Below the plan: under every room's outline.
            for r in ssg.rooms.iter().filter(|r| r.floor == floor) {
                for q in &r.polygon {
                    assert!(frame.to_pixel(*q).1 < legend.y0 as f32, "{what}");
                }
            }
        }
    }
}

#[test]
fn a_real_scans_scene_graph_picture_keeps_its_labels_apart() {
    use spatialnav_scenes::sources::reverie_bbox::Sightings;
    use spatialnav_scenes::ssg::mp3d_scan::{ScanGraph, ScanGraphConfig};
    use spatialnav_scenes::ssg::room_types::NaiveBayesRooms;
    const BBOX: &str = "reverie/BBox_val_unseen_scans.json";
    let Some(dir) = spatialnav_scenes::data_dir_for_test("real-scan scene-graph pictures", &[BBOX])
    else {
        return;
    };
    let sightings = Sightings::read(&dir.join(BBOX)).unwrap();
    let graphs = spatialnav_scenes::NavGraphSet::in_data_dir(&dir);
    for (scan, objects) in sightings.scans.iter().take(3) {
        let graph = graphs.get(scan).unwrap();
        let built = ScanGraph::build(
            &graph,
            objects,
            NaiveBayesRooms::default_model(),
            &ScanGraphConfig::default(),
        )
        .unwrap();
        for floor in 0..built.ssg.floors.len() {
            let what = format!("{scan} floor {floor}");
            let (p, frame) = render_floor_framed(&built.ssg, floor, &SsgStyle::default()).unwrap();
            check(frame.labels(), frame.size(), &what);
            if floor == 0 {
                p.save_png(std::env::temp_dir().join(format!("ssg_{scan}_floor0.png")))
                    .unwrap();
            }
        }
    }
}
