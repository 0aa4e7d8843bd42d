//! The observation builder on the built-in houses: every component, both annotation sources.

use spatialnav_env::observe::observer::{
    Annotation, ObservationConfig, Observer, PanoramaKind, SceneSource,
};
use spatialnav_env::synthetic::house_dataset::builtin_world;
use spatialnav_env::{Action, DiscreteConfig, Task};

#[test]
fn every_component_for_a_walk_and_the_cache_renders_each_viewpoint_once() {
    let world = builtin_world(Task::R2r, DiscreteConfig::default()).unwrap();
    let mut config = ObservationConfig::spatialnav();
    config.map.size_px = 256;
    let observer = Observer::new(config, SceneSource::Builtin).unwrap();
    let mut sim = world.start(0).unwrap();
    let mut seen = Vec::new();
    for _ in 0..4 {
        let obs = observer.observe(&sim.place()).unwrap();
        let map = obs.spatial_map.as_ref().unwrap();
        assert_eq!(
            (map.width, map.height, map.rgb.len()),
            (256, 256, 256 * 256 * 3)
        );
        let compass = obs.compass.as_ref().unwrap();
        assert_eq!((compass.width, compass.height), (768, 768));
        let lines: Vec<&str> = obs.remote_objects.as_deref().unwrap().lines().collect();
        assert_eq!(lines.len(), sim.candidates().len());
        for (k, line) in lines.iter().enumerate() {
            assert!(line.starts_with(&format!("{}: ", k + 1)), "{line}");
        }
        assert!(
            obs.map_text.as_deref().unwrap().contains("you are in"),
            "{:?}",
            obs.map_text
        );
        // The same state observes the same bytes.
        assert_eq!(observer.observe(&sim.place()).unwrap(), obs);
        seen.push(sim.state().viewpoint);
        if sim.candidates().is_empty() {
            break;
        }
        sim.step(&Action::Move(0)).unwrap();
    }
    seen.sort_unstable();
    seen.dedup();
    assert_eq!(observer.panorama_renders(), seen.len());
}

#[test]
fn text_and_seq_panoramas_and_the_predicted_graph() {
    let world = builtin_world(Task::R2r, DiscreteConfig::default()).unwrap();
    let sim = world.start(3).unwrap();
    let text = Observer::new(
        ObservationConfig {
            panorama: PanoramaKind::Text,
            remote_objects: Annotation::Predicted,
            spatial_map: Annotation::Predicted,
            ..ObservationConfig::default()
        },
        SceneSource::Builtin,
    )
    .unwrap();
    let obs = text.observe(&sim.place()).unwrap();
    let panorama = obs.panorama_text.unwrap();
    assert_eq!(panorama.lines().count(), 8, "{panorama}");
    assert!(panorama.starts_with("front: "), "{panorama}");
    assert!(obs.compass.is_none() && obs.views.is_none());
    assert_eq!(
        obs.remote_objects.unwrap().lines().count(),
        sim.candidates().len()
    );
    let seq = Observer::new(
        ObservationConfig {
            panorama: PanoramaKind::Seq,
            ..ObservationConfig::default()
        },
        SceneSource::Builtin,
    )
    .unwrap();
    let views = seq.observe(&sim.place()).unwrap().views.unwrap();
    assert_eq!(views.len(), 8);
    assert!(views.iter().all(|v| v.width == 256 && v.height == 256));
    // Everything off: nothing is built.
    let off = Observer::new(ObservationConfig::default(), SceneSource::Builtin).unwrap();
    assert_eq!(off.observe(&sim.place()).unwrap(), Default::default());
}

#[test]
fn bad_configurations_and_missing_scenes_are_errors() {
    assert!(Annotation::parse("truth").is_err());
    assert!(PanoramaKind::parse("video").is_err());
    let mut c = ObservationConfig::spatialnav();
    c.map.radius = -1.0;
    assert!(Observer::new(c, SceneSource::Builtin).is_err());
    let world = builtin_world(Task::R2r, DiscreteConfig::default()).unwrap();
    let sim = world.start(0).unwrap();
    let missing = Observer::new(
        ObservationConfig::spatialnav(),
        SceneSource::Dataset("/nonexistent".into()),
    )
    .unwrap();
    let e = missing.observe(&sim.place()).unwrap_err().to_string();
    assert!(
        e.contains("observations need either the scene folder /nonexistent/scenes/house")
            && e.contains("or REVERIE's object boxes for the scan"),
        "{e}"
    );
}

#[test]
fn a_kept_picture_is_smaller_and_reads_back_as_the_same_pixels() {
    use spatialnav_env::observe::observer::Image;
    // A map-like picture: flat regions with edges, as the spatial map and compass are.
    let (width, height) = (256u32, 192u32);
    let rgb: Vec<u8> = (0..width * height)
        .flat_map(|i| {
            let (x, y) = (i % width, i / width);
            let room = ((x / 40) + (y / 30) * 7) as u8;
            [
                room.wrapping_mul(37),
                200 - room,
                if x % 40 == 0 { 0 } else { 230 },
            ]
        })
        .collect();
    let image = Image { width, height, rgb };
    let (fast, kept) = (image.png().unwrap(), image.png_compact().unwrap());
    assert!(kept.len() < fast.len(), "{} vs {}", kept.len(), fast.len());
    assert_eq!(Image::from_png(&fast, "fast").unwrap(), image);
    assert_eq!(Image::from_png(&kept, "kept").unwrap(), image);
    assert_eq!(
        image.png_compact().unwrap(),
        kept,
        "the same picture gives the same bytes"
    );
    let e = Image::from_png(b"not a png", "step 3's map")
        .unwrap_err()
        .to_string();
    assert!(e.contains("step 3's map"), "{e}");
}
