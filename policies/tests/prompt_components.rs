//! Every LLM policy's prompt template under every observation preset and every panorama, on
//! real observations of a built-in house: a component that is on appears exactly once in the
//! request, one that is off does not, and the system message names only what is on. A
//! template that cannot show a component it is given does not load.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde_json::json;
use spatialnav_env::observe::observation::Observation;
use spatialnav_env::observe::observer::{ObservationConfig, Observer, SceneSource};
use spatialnav_env::observe::settings::PRESETS;
use spatialnav_env::synthetic::house_dataset::builtin_world;
use spatialnav_env::{DiscreteConfig, Task};
use spatialnav_policies::llm::{ContentPart, Message, Role};
use spatialnav_policies::llm_policy::context::{components_on, COMPONENTS};
use spatialnav_policies::llm_policy::prompt_sha256;
use spatialnav_policies::{LlmClient, LlmConfig, PolicyRegistry, PolicySetup, PromptTemplate};

/// The panorama settings, each tried on top of every template's own setting.
const PANORAMAS: [&str; 4] = ["off", "text", "compass", "seq"];

/// The line that opens each component's section in the user prompt (any one of them).
const USER_MARKERS: [(&str, &[&str]); 6] = [
    ("spatial_map", &["The spatial map around you ("]),
    ("map_text", &["The map in words:"]),
    (
        "compass",
        &["What you see around you (front at the top, your left on the left):"],
    ),
    (
        "views",
        &[
            "What you see around you, one view per direction (front first, turning right):",
            "What each candidate looks like:",
        ],
    ),
    ("panorama_text", &["What you see around you, by direction:"]),
    (
        "remote_objects",
        &["What is near each candidate (by its number):"],
    ),
];

/// What the system message says of each component when it is on (any one of them).
const SYSTEM_MARKERS: [(&str, &[&str]); 6] = [
    ("spatial_map", &["spatial map of the rooms around you"]),
    ("map_text", &["in words"]),
    ("compass", &["compass image"]),
    (
        "views",
        &[
            "the eight views around you",
            "with the view that faces each of them",
        ],
    ),
    ("panorama_text", &["a description of what you see"]),
    ("remote_objects", &["the objects near each candidate"]),
];

const HISTORY_MARKERS: [&str; 2] = [
    "The way so far (oldest first):",
    "The places you visited, in order:",
];
const VISIBLE_MARKER: &str = "Objects you can see from here, by id:";
const VISIBLE_SYSTEM: &str = "the objects you can see from here";

/// How many lines open with one of `markers`.
fn lines_opening(text: &str, markers: &[&str]) -> usize {
    text.lines()
        .filter(|l| markers.iter().any(|m| l.starts_with(m)))
        .count()
}

/// How often `text` holds one of `phrases`.
fn mentions(text: &str, phrases: &[&str]) -> usize {
    phrases.iter().map(|p| text.matches(p).count()).sum()
}

fn text_of(m: &Message) -> String {
    m.content
        .iter()
        .filter_map(|p| match p {
            ContentPart::Text(t) => Some(t.as_str()),
            ContentPart::Image { .. } => None,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn images_in(m: &Message) -> Vec<&[u8]> {
    m.content
        .iter()
        .filter_map(|p| match p {
            ContentPart::Image { png, .. } => Some(png.as_slice()),
            ContentPart::Text(_) => None,
        })
        .collect()
}

/// Observations at the second decision of the first episode of a built-in house, one per
/// configuration, built once each.
struct Observations {
    task: Task,
    built: Vec<(ObservationConfig, Observation)>,
}

impl Observations {
    fn new(task: Task) -> Self {
        Self {
            task,
            built: Vec::new(),
        }
    }

    fn at(&mut self, config: ObservationConfig) -> &Observation {
        if let Some(k) = self.built.iter().position(|(c, _)| *c == config) {
            return &self.built[k].1;
        }
        let world = builtin_world(self.task, DiscreteConfig::default()).unwrap();
        let observer = Observer::new(config, SceneSource::Builtin).unwrap();
        let mut sim = world.start(0).unwrap();
        let first = sim.oracle_action();
        sim.step(&first).unwrap();
        assert!(!sim.is_done(), "the expert's path is longer than one step");
        let obs = sim.observation(observer.observe(&sim.place()).unwrap(), false);
        assert_eq!(obs.history.len(), 1);
        self.built.push((config, obs));
        &self.built.last().unwrap().1
    }
}

fn with_panorama(config: ObservationConfig, panorama: &str) -> ObservationConfig {
    let mut c = config;
    c.set("panorama", &json!(panorama)).unwrap();
    c
}

/// The configurations each template is rendered under: every preset, and its own setting
/// with every panorama.
fn configurations(template: &PromptTemplate) -> Vec<(String, ObservationConfig)> {
    let mut out: Vec<(String, ObservationConfig)> = PRESETS
        .iter()
        .map(|(name, _)| {
            (
                format!("preset {name}"),
                ObservationConfig::preset(name).unwrap(),
            )
        })
        .collect();
    for p in PANORAMAS {
        out.push((
            format!("own setting, panorama={p}"),
            with_panorama(template.observation, p),
        ));
    }
    out
}

/// Renders `template` under `config` at `obs` and checks every component against the switches.
fn check_request(
    template: &PromptTemplate,
    config: ObservationConfig,
    obs: &Observation,
    what: &str,
) -> String {
    let t = template.with_observation(config).unwrap();
    let thoughts = vec![Some("the hall leads on".to_string())];
    let ctx = t.context(obs, &thoughts);
    let messages = t.messages(&ctx).unwrap();
    assert_eq!(messages.len(), 2, "{what}: a system and a user message");
    assert_eq!(messages[0].role, Role::System);
    let system = text_of(&messages[0]);
    let user = text_of(&messages[1]);
    let images = images_in(&messages[1]);
    assert!(images_in(&messages[0]).is_empty(), "{what}");
    let on = components_on(&config);
    let is_on = |name: &str| on.contains(&name);
    let c = &obs.components;
    // The images, in the order the sections stand: map, compass, views.
    let candidate_views = t.user.images().contains(&"candidate_views".to_string());
    let mut expected: Vec<Vec<u8>> = Vec::new();
    if is_on("spatial_map") {
        expected.push(c.spatial_map.as_ref().unwrap().png().unwrap());
    }
    if is_on("compass") {
        expected.push(c.compass.as_ref().unwrap().png().unwrap());
    }
    if is_on("views") {
        let views = c.views.as_ref().unwrap();
        assert_eq!(views.len(), 8, "{what}");
        if candidate_views {
            for cand in &obs.candidates {
                let k = spatialnav_policies::llm_policy::context::view_index(cand.rel_heading);
                expected.push(views[k].png().unwrap());
            }
        } else {
            expected.extend(views.iter().map(|v| v.png().unwrap()));
        }
    }
    let mut got: Vec<&[u8]> = images.clone();
    let mut want: Vec<&[u8]> = expected.iter().map(Vec::as_slice).collect();
    got.sort();
    want.sort();
    assert_eq!(
        got.len(),
        want.len(),
        "{what}: {} images for {on:?}",
        images.len()
    );
    assert!(got == want, "{what}: the images are the components' own");
    for (name, markers) in USER_MARKERS {
        let n = lines_opening(&user, markers);
        assert_eq!(
            n,
            usize::from(is_on(name)),
            "{what}: the section of {name} in the user message:\n{user}"
        );
    }
    for (name, phrases) in SYSTEM_MARKERS {
        assert_eq!(
            mentions(&system, phrases),
            usize::from(is_on(name)),
            "{what}: the system message on {name}:\n{system}"
        );
    }
    // A text component appears with its own words.
    for (name, value) in [
        ("map_text", &c.map_text),
        ("panorama_text", &c.panorama_text),
        ("remote_objects", &c.remote_objects),
    ] {
        match value {
            Some(text) => {
                assert!(is_on(name), "{what}: {name} built while off");
                let first = text.lines().find(|l| !l.trim().is_empty()).unwrap();
                assert_eq!(
                    user.matches(first.trim_end()).count(),
                    1,
                    "{what}: {name}'s text once"
                );
            }
            None => assert!(!is_on(name), "{what}: {name} on but not built"),
        }
    }
    // The views are named by direction (front first), or by candidate.
    if is_on("views") {
        let named = if candidate_views {
            lines_opening(&user, &["Candidate "])
        } else {
            lines_opening(
                &user,
                &[
                    "front:",
                    "front-right:",
                    "right:",
                    "rear-right:",
                    "rear:",
                    "rear-left:",
                    "left:",
                    "front-left:",
                ],
            )
        };
        let expected = if candidate_views {
            obs.candidates.len()
        } else {
            8
        };
        assert_eq!(named, expected, "{what}: a line before each view:\n{user}");
    }
    assert_eq!(
        lines_opening(&user, &HISTORY_MARKERS),
        1,
        "{what}: the history"
    );
    let reverie = usize::from(obs.task == Task::Reverie);
    assert_eq!(lines_opening(&user, &[VISIBLE_MARKER]), reverie, "{what}");
    assert_eq!(mentions(&system, &[VISIBLE_SYSTEM]), reverie, "{what}");
    prompt_sha256(&messages)
}

#[test]
fn every_template_shows_exactly_the_components_it_is_given() {
    let mut observations = Observations::new(Task::R2r);
    let catalogue = PromptTemplate::catalogue();
    assert_eq!(catalogue.len(), 5);
    for template in &catalogue {
        for (setting, config) in configurations(template) {
            let what = format!("{} under {setting}", template.id());
            let obs = observations.at(config).clone();
            check_request(template, config, &obs, &what);
        }
        // Each panorama gives another request.
        let mut shas: Vec<String> = PANORAMAS
            .iter()
            .map(|p| {
                let config = with_panorama(template.observation, p);
                let obs = observations.at(config).clone();
                check_request(
                    template,
                    config,
                    &obs,
                    &format!("{} panorama={p}", template.id()),
                )
            })
            .collect();
        shas.sort();
        shas.dedup();
        assert_eq!(
            shas.len(),
            PANORAMAS.len(),
            "{}: the panorama changes the prompt",
            template.id()
        );
    }
}

#[test]
fn reverie_shows_the_visible_objects_once() {
    let mut observations = Observations::new(Task::Reverie);
    for template in PromptTemplate::catalogue() {
        let config = template.observation;
        let obs = observations.at(config).clone();
        assert_eq!(obs.task, Task::Reverie);
        check_request(
            &template,
            config,
            &obs,
            &format!("{} on REVERIE", template.id()),
        );
    }
}

#[test]
fn the_scene_graph_is_no_prompt_component() {
    // A planner's setting: turning it on gives a prompt nothing to show.
    let mut c = ObservationConfig::spatialnav();
    c.set("scene_graph", &json!("gt")).unwrap();
    assert_eq!(
        components_on(&c),
        components_on(&ObservationConfig::spatialnav())
    );
    for template in PromptTemplate::catalogue() {
        assert!(template.with_observation(c).is_ok(), "{}", template.id());
    }
    // Every component any preset or panorama gives is one a template knows how to show.
    for (name, _) in PRESETS {
        for p in PANORAMAS {
            let config = with_panorama(ObservationConfig::preset(name).unwrap(), p);
            for component in components_on(&config) {
                assert!(
                    COMPONENTS.iter().any(|k| k.name == component),
                    "{component}"
                );
            }
        }
    }
}

#[test]
fn a_north_up_map_is_described_as_north_up() {
    let mut observations = Observations::new(Task::R2r);
    let thoughts = vec![None];
    let mut checked = 0;
    for template in PromptTemplate::catalogue() {
        let mut config = template.observation;
        config.set("spatial_map", &json!("gt")).unwrap();
        config.set("map_image", &json!(true)).unwrap();
        let text = |heading_up: bool, obs: &mut Observations| {
            let mut c = config;
            c.set("heading_up", &json!(heading_up)).unwrap();
            let Ok(t) = template.with_observation(c) else {
                return None; // a template that cannot show a map (the room classifier)
            };
            let messages = t.messages(&t.context(obs.at(c), &thoughts)).unwrap();
            Some(messages.iter().map(text_of).collect::<Vec<_>>().join("\n"))
        };
        let (Some(up), Some(north)) = (
            text(true, &mut observations),
            text(false, &mut observations),
        ) else {
            continue;
        };
        let id = template.id();
        // Both the system and the user message say how to read the map, each its own way.
        assert_eq!(mentions(&up, &["facing up"]), 2, "{id}: {up}");
        assert_eq!(mentions(&up, &["north is up"]), 0, "{id}");
        assert_eq!(mentions(&north, &["north is up"]), 2, "{id}: {north}");
        assert_eq!(mentions(&north, &["facing up"]), 0, "{id}");
        checked += 1;
    }
    assert_eq!(checked, 5, "the five navigation templates draw a map");
}

/// A copy of an embedded template folder in a fresh temporary folder.
fn copy_folder(from: &str, name: &str) -> PathBuf {
    let source = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("prompts")
        .join(from);
    let dir = std::env::temp_dir().join(format!("spatialnav-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["template.json", "system.txt", "user.txt", "correction.txt"] {
        std::fs::copy(source.join(f), dir.join(f)).unwrap();
    }
    dir
}

/// `user.txt` without the block of `name` (`{{#name}}` to `{{/name}}`).
fn without_section(user: &str, name: &str) -> String {
    let open = format!("{{{{#{name}}}}}");
    let close = format!("{{{{/{name}}}}}\n");
    let start = user.find(&open).unwrap();
    let end = user[start..].find(&close).unwrap() + start + close.len();
    format!("{}{}", &user[..start], &user[end..])
}

#[test]
fn a_template_that_cannot_show_a_component_is_an_error() {
    let dir = copy_folder("navgpt/v2", "no-compass");
    let user = std::fs::read_to_string(dir.join("user.txt")).unwrap();
    std::fs::write(dir.join("user.txt"), without_section(&user, "compass")).unwrap();
    // Its own setting (the text panorama) it can show.
    let t = PromptTemplate::load(&dir).unwrap();
    assert_eq!(t.source, dir.display().to_string());
    // Given the compass, it names the folder and the component.
    let folder = dir.display().to_string();
    let e = t
        .with_observation(ObservationConfig::spatialnav())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&folder) && e.contains("component compass") && e.contains("{{image:compass}}"),
        "{e}"
    );
    assert!(t
        .with_observation(ObservationConfig::preset("navgpt-smap").unwrap())
        .is_ok());
    // The registry builds no agent with it under a setting it cannot show.
    let client = Arc::new(
        LlmClient::new(LlmConfig {
            base_url: "http://127.0.0.1:9/v1".into(),
            model: "never-called".into(),
            ..LlmConfig::default()
        })
        .unwrap(),
    );
    let setup = |observation| PolicySetup {
        llm: Some(client.clone()),
        template_dir: Some(dir.clone()),
        observation,
        ..PolicySetup::default()
    };
    let e = PolicyRegistry::default()
        .build("navgpt", &setup(Some(ObservationConfig::spatialnav())))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&folder) && e.contains("component compass"),
        "{e}"
    );
    let seq = with_panorama(ObservationConfig::default(), "seq");
    let agent = PolicyRegistry::default()
        .build("navgpt", &setup(Some(seq)))
        .unwrap();
    assert_eq!(
        agent.needs.observation, seq,
        "the setup's setting is the agent's"
    );
    let agent = PolicyRegistry::default()
        .build("navgpt", &setup(None))
        .unwrap();
    assert_eq!(agent.needs.observation, t.observation);
    // Loading under its own setting checks the same.
    std::fs::write(
        dir.join("template.json"),
        std::fs::read_to_string(dir.join("template.json"))
            .unwrap()
            .replace(
                "\"observation\": \"navgpt\"",
                "\"observation\": \"spatialnav\"",
            ),
    )
    .unwrap();
    let e = PromptTemplate::load(&dir).unwrap_err().to_string();
    assert!(
        e.contains(&folder) && e.contains("component compass"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_switch_of_no_component_is_an_error() {
    let dir = copy_folder("spatialnav/v2", "bad-switch");
    let system = std::fs::read_to_string(dir.join("system.txt")).unwrap();
    std::fs::write(
        dir.join("system.txt"),
        system
            .replace("{{#on_compass}}", "{{#on_compas}}")
            .replace("{{/on_compass}}", "{{/on_compas}}"),
    )
    .unwrap();
    let e = PromptTemplate::load(&dir).unwrap_err().to_string();
    assert!(
        e.contains("system.txt") && e.contains("on_compas,") && e.contains("on_compass"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
