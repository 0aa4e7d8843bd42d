//! One vocabulary for objects across the text observations, on the built-in procedural houses:
//! at the same step the text panorama and the remote objects name objects the same way, by
//! category or by the scene's names as `ObservationConfig::object_names` says.

use std::collections::{BTreeMap, BTreeSet};

use spatialnav_env::observe::object_names::{plural_name, ObjectNames};
use spatialnav_env::observe::observer::{
    Annotation, Components, ObservationConfig, Observer, PanoramaKind, SceneSource,
};
use spatialnav_env::synthetic::house_dataset::builtin_world;
use spatialnav_env::{DiscreteConfig, Task};
use spatialnav_scenes::house::{generate, HouseConfig};
use spatialnav_scenes::{Category, GroundTruth};

/// Episodes walked, each in another house of the built-in world.
const WALKS: usize = 2;

/// The ground truth of a built-in house `houseNNNNN`.
fn truth(scan: &str) -> GroundTruth {
    let seed: u64 = scan.strip_prefix("house").unwrap().parse().unwrap();
    generate(seed, &HouseConfig::default())
        .unwrap()
        .ground_truth
}

/// The object names of a text panorama (`front: sofa (2.1 m), table (3.0 m)`), line by line.
fn panorama_names(text: &str) -> Vec<Vec<(String, String)>> {
    text.lines()
        .map(|line| {
            let (_, rest) = line.split_once(": ").unwrap();
            if rest == "nothing" {
                return Vec::new();
            }
            rest.split(", ")
                .map(|item| {
                    let (name, distance) = item.rsplit_once(" (").unwrap();
                    (name.to_string(), distance.to_string())
                })
                .collect()
        })
        .collect()
}

/// The object names of a remote-objects text
/// (`3: bedroom — bed (1.2 m), lamps (1.5 m, 2.9 m)`).
fn remote_names(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let (_, mut rest) = line.split_once(" — ").unwrap();
        if rest == "nothing nearby" {
            continue;
        }
        while let Some((name, after)) = rest.split_once(" (") {
            out.push(name.to_string());
            let (_, after) = after.split_once(')').unwrap();
            rest = after.strip_prefix(", ").unwrap_or(after);
        }
    }
    out
}

/// The display names the non-structural objects of `truth` may have, by category or by the
/// scene's names: each plural form with its singular.
fn vocabulary(truth: &GroundTruth, by_name: bool) -> BTreeMap<String, String> {
    let mut words = BTreeMap::new();
    for o in truth.objects.iter().filter(|o| !o.category.is_structural()) {
        let word = if by_name { &o.name } else { o.category.name() };
        let one = plural_name(word, 1);
        words.insert(plural_name(word, 2), one.clone());
        words.insert(one.clone(), one);
    }
    words
}

/// Every step of `WALKS` expert walks in different houses, observed with `config`: the scan
/// and the observation.
fn walk(config: ObservationConfig) -> Vec<(String, Components)> {
    let world = builtin_world(Task::R2r, DiscreteConfig::default()).unwrap();
    let observer = Observer::new(config, SceneSource::Builtin).unwrap();
    let mut scans = BTreeSet::new();
    let mut out = Vec::new();
    for index in 0..world.len() {
        let mut sim = world.start(index).unwrap();
        let scan = sim.graph().scan().to_string();
        if scans.len() == WALKS || !scans.insert(scan.clone()) {
            continue;
        }
        loop {
            out.push((scan.clone(), observer.observe(&sim.place()).unwrap()));
            if sim.is_done() {
                break;
            }
            let action = sim.oracle_action();
            sim.step(&action).unwrap();
        }
    }
    assert_eq!(scans.len(), WALKS);
    out
}

/// The panorama, remote objects and map (for its text) from the ground truth, named by
/// `names` (`None`: the default).
fn texts(names: Option<ObjectNames>) -> ObservationConfig {
    let mut c = ObservationConfig {
        spatial_map: Annotation::GroundTruth,
        panorama: PanoramaKind::Text,
        remote_objects: Annotation::GroundTruth,
        ..ObservationConfig::default()
    };
    c.map.size_px = 128;
    if let Some(n) = names {
        c.object_names = n;
    }
    c
}

/// Checks that at every step both texts use only the words of one vocabulary (`by_name`: the
/// scene's names, else the categories), and returns the words the panorama used and those
/// (singular) that the panorama and the remote objects used at the same step.
fn one_vocabulary(
    steps: &[(String, Components)],
    by_name: bool,
) -> (BTreeSet<String>, BTreeSet<String>) {
    let (mut used, mut shared) = (BTreeSet::new(), BTreeSet::new());
    for (scan, obs) in steps {
        let words = vocabulary(&truth(scan), by_name);
        let panorama = obs.panorama_text.as_deref().unwrap();
        let mut here = BTreeSet::new();
        for (name, _) in panorama_names(panorama).into_iter().flatten() {
            assert!(
                words.get(&name) == Some(&name),
                "{scan}: the panorama says {name:?}, not a word of {words:?}:\n{panorama}"
            );
            here.insert(name);
        }
        let remote = obs.remote_objects.as_deref().unwrap();
        for name in remote_names(remote) {
            let one = words.get(&name).unwrap_or_else(|| {
                panic!(
                    "{scan}: the remote objects say {name:?}, not a word of {words:?}:\n{remote}"
                )
            });
            if here.contains(one) {
                shared.insert(one.clone());
            }
        }
        used.extend(here);
    }
    (used, shared)
}

#[test]
fn by_default_the_panorama_and_the_remote_objects_speak_of_categories() {
    let steps = walk(texts(None));
    assert!(steps.len() > WALKS);
    let (_, shared) = one_vocabulary(&steps, false);
    assert!(!shared.is_empty());
}

#[test]
fn the_name_setting_names_the_same_objects_by_the_scene_names() {
    assert_eq!(
        ObservationConfig::default().object_names,
        ObjectNames::Category
    );
    let by_category = walk(texts(Some(ObjectNames::Category)));
    let by_name = walk(texts(Some(ObjectNames::Name)));
    let (categories, _) = one_vocabulary(&by_category, false);
    let (names, shared) = one_vocabulary(&by_name, true);
    // The scene's names are not the categories: "dresser" is a chest of drawers, "pillow" a
    // cushion (words such as "bed" are both); both texts use them at the same step.
    let scene_only: Vec<&String> = shared.difference(&categories).collect();
    assert!(!scene_only.is_empty(), "{names:?} vs {categories:?}");
    for ((scan, a), (_, b)) in by_category.iter().zip(&by_name) {
        let truth = truth(scan);
        // The same objects at the same distances, only named differently: each scene name
        // is that of an object of the category the other text gives.
        let (pa, pb) = (
            panorama_names(a.panorama_text.as_deref().unwrap()),
            panorama_names(b.panorama_text.as_deref().unwrap()),
        );
        assert_eq!(pa.len(), pb.len());
        for (la, lb) in pa.iter().zip(&pb) {
            assert_eq!(la.len(), lb.len(), "{la:?} vs {lb:?}");
            for ((category, da), (name, db)) in la.iter().zip(lb) {
                assert_eq!(da, db);
                assert!(
                    truth
                        .objects
                        .iter()
                        .any(|o| plural_name(&o.name, 1) == *name
                            && plural_name(o.category.name(), 1) == *category),
                    "{scan}: no {category} is called {name:?}"
                );
            }
        }
        // The map names rooms, never objects: it reads the same whatever the setting.
        assert_eq!(a.map_text, b.map_text);
        assert!(a.map_text.is_some());
    }
}

#[test]
fn a_predicted_graph_names_its_detections_by_category_under_either_setting() {
    let world = builtin_world(Task::R2r, DiscreteConfig::default()).unwrap();
    let sim = world.start(3).unwrap();
    let categories: BTreeSet<String> = (0..=u8::MAX)
        .map_while(Category::from_index)
        .flat_map(|c| [plural_name(c.name(), 1), plural_name(c.name(), 2)])
        .collect();
    let config = ObservationConfig {
        remote_objects: Annotation::Predicted,
        object_names: ObjectNames::Name,
        ..ObservationConfig::default()
    };
    let obs = Observer::new(config, SceneSource::Builtin)
        .unwrap()
        .observe(&sim.place())
        .unwrap();
    let remote = obs.remote_objects.unwrap();
    let names = remote_names(&remote);
    assert!(!names.is_empty(), "{remote}");
    for name in names {
        assert!(categories.contains(&name), "{name:?}:\n{remote}");
    }
}
