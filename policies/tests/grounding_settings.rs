//! The grounding policy's settings on real R2R and REVERIE val_unseen episodes: each switch
//! off changes the plan exactly where its part has something to say and nowhere else, the
//! instruction off makes the plan blind to the instruction, and the registry's defaults are
//! the model as it always ran.

use std::sync::{Arc, Mutex};

use serde_json::json;
use spatialnav_env::observe::explored::ExploredScene;
use spatialnav_env::observe::observation::Observation;
use spatialnav_env::observe::observer::{Annotation, SceneSource};
use spatialnav_env::{Action, DiscreteConfig, DiscreteWorld, Task};
use spatialnav_policies::grounding::lexicon::{Label, Lexicon};
use spatialnav_policies::grounding::plan::Plan;
use spatialnav_policies::grounding::route_model::RouteScore;
use spatialnav_policies::grounding::settings::{declared, GroundingSettings};
use spatialnav_policies::grounding::{needs, Choice};
use spatialnav_policies::{
    resolve_settings, rollout, Agent, Decision, GroundingModel, Policy, PolicyRegistry,
    PolicySetup, RolloutConfig, Settings, StopSignal,
};
use spatialnav_scenes::data_dir_for_test;

/// Episodes read per task: the workspace crates are not optimised in `cargo test`.
const EPISODES: usize = 250;

/// One episode's start as the policy sees it.
struct Start {
    explored: Arc<ExploredScene>,
    task: Task,
    instruction: String,
    start: usize,
    heading: f64,
}

/// Keeps every episode's first observation, then stops.
struct Capture(Arc<Mutex<Vec<Start>>>);

impl Policy for Capture {
    fn reset(&mut self, obs: &Observation) -> spatialnav_policies::Result<()> {
        let explored = obs.components.scene.clone().expect("the explored scene");
        let start = explored.graph.index_of(&obs.place).expect("a viewpoint");
        self.0.lock().unwrap().push(Start {
            explored,
            task: obs.task,
            instruction: obs.instruction.clone(),
            start,
            heading: obs.heading,
        });
        Ok(())
    }

    fn act(&mut self, _obs: &Observation) -> spatialnav_policies::Result<Decision> {
        Ok(Action::Stop { object: None }.into())
    }
}

/// The first [`EPISODES`] starts of a task's real val_unseen split, in episode order.
fn starts(task: Task) -> Option<Vec<Start>> {
    let dir = data_dir_for_test(&format!("grounding settings on {}", task.name()), &[])?;
    let world = DiscreteWorld::open(&dir, task, "val_unseen", DiscreteConfig::default()).unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let keep = seen.clone();
    let agent = Agent::new("capture", needs(Annotation::GroundTruth), move |_| {
        Ok(Box::new(Capture(keep.clone())) as Box<dyn Policy>)
    });
    let config = RolloutConfig {
        episodes: Some(EPISODES),
        seed: 0,
        concurrency: 1,
        scenes: Some(SceneSource::Dataset(dir)),
        ..RolloutConfig::default()
    };
    rollout(&world, &agent, &config, &|_| {}, &StopSignal::default()).unwrap();
    let out = std::mem::take(&mut *seen.lock().unwrap());
    assert_eq!(out.len(), EPISODES);
    Some(out)
}

fn settings(given: serde_json::Value) -> GroundingSettings {
    let given: Settings = given.as_object().unwrap().clone();
    let resolved =
        resolve_settings("grounding", &declared(Annotation::GroundTruth), &given).unwrap();
    GroundingSettings::read("grounding", &resolved).unwrap()
}

/// Where a choice walks and what it names (its probability aside).
fn walk(c: &Option<Choice>) -> Option<(&[usize], Option<usize>)> {
    c.as_ref().map(|c| (c.route.as_slice(), c.object))
}

fn choices(model: &GroundingModel, starts: &[Start]) -> Vec<Option<Choice>> {
    starts
        .iter()
        .map(|s| model.choose(&s.explored, s.task, &s.instruction, s.start, s.heading))
        .collect()
}

/// Whether a term can fire on an episode, by what the instruction names (a term whose
/// feature is absent from the plan adds nothing).
type Fires = fn(&Lexicon, &Plan) -> bool;

fn names_target_object(_: &Lexicon, p: &Plan) -> bool {
    matches!(p.target_label(), Some(Label::Object(_)))
}

fn names_goal_room(lx: &Lexicon, p: &Plan) -> bool {
    let room = p.goal_room.clone().or_else(|| match p.target_label() {
        Some(Label::Room(r)) => Some(r.clone()),
        _ => None,
    });
    room.and_then(|r| lx.room_index(&r)).is_some()
}

fn names_landmarks(_: &Lexicon, p: &Plan) -> bool {
    let target = p.target.map(|k| p.landmarks[k].start);
    p.landmarks.iter().any(|m| Some(m.start) != target)
}

fn counts_a_landmark(_: &Lexicon, p: &Plan) -> bool {
    p.landmarks
        .iter()
        .any(|m| m.count.is_some() && matches!(m.label, Label::Object(_)))
}

fn names_a_level(_: &Lexicon, p: &Plan) -> bool {
    p.level.is_some()
}

fn names_an_object(_: &Lexicon, p: &Plan) -> bool {
    p.object_concept().is_some()
}

fn names_an_object_room(lx: &Lexicon, p: &Plan) -> bool {
    p.object_room
        .as_deref()
        .and_then(|r| lx.room_index(r))
        .is_some()
}

fn names_other_objects(_: &Lexicon, p: &Plan) -> bool {
    let target = p.object_concept();
    p.landmarks.iter().enumerate().any(|(k, m)| {
        Some(k) != p.object && matches!(&m.label, Label::Object(c) if Some(c.as_str()) != target)
    })
}

#[test]
fn each_evidence_term_off_changes_the_plan_only_where_it_fires() {
    let lx = Lexicon::embedded();
    let terms: [(Task, &str, Fires); 9] = [
        (Task::R2r, "target", names_target_object),
        (Task::R2r, "goal_room", names_goal_room),
        (Task::R2r, "landmarks", names_landmarks),
        (Task::R2r, "counts", counts_a_landmark),
        (Task::R2r, "level", names_a_level),
        (Task::Reverie, "object", names_an_object),
        (Task::Reverie, "object_room", names_an_object_room),
        (Task::Reverie, "anchors", names_other_objects),
        (Task::Reverie, "level", names_a_level),
    ];
    for task in [Task::R2r, Task::Reverie] {
        let Some(starts) = starts(task) else { return };
        let plans: Vec<Plan> = starts
            .iter()
            .map(|s| Plan::read(lx, &s.instruction))
            .collect();
        let defaults = choices(&GroundingModel::default(), &starts);
        for (_, key, fires) in terms.iter().filter(|t| t.0 == task) {
            let off = choices(
                &GroundingModel::new(settings(json!({ *key: false }))),
                &starts,
            );
            let (mut changed, mut rerouted) = (0, 0);
            for ((plan, a), b) in plans.iter().zip(&defaults).zip(&off) {
                if fires(lx, plan) {
                    changed += usize::from(a != b);
                    rerouted += usize::from(walk(a) != walk(b));
                } else {
                    assert_eq!(
                        a, b,
                        "{key}=false changed a plan whose instruction it has nothing on"
                    );
                }
            }
            // A rare term (R2R's level) moves the goal's probability more often than its route;
            // the Python suite sees every term change routes over the whole split.
            println!(
                "{} {key}=false: {changed} of {EPISODES} plans changed, {rerouted} routes",
                task.name()
            );
            assert!(changed > 0, "{} {key}=false changed no plan", task.name());
        }
    }
}

#[test]
fn without_the_instruction_the_plan_ignores_it() {
    for task in [Task::R2r, Task::Reverie] {
        let Some(starts) = starts(task) else { return };
        let blind = GroundingModel::new(settings(json!({"instruction": "off"})));
        let reading = GroundingModel::default();
        let mut differ = 0;
        for (s, other) in starts.iter().zip(starts.iter().rev()) {
            let own = blind.choose(&s.explored, s.task, &s.instruction, s.start, s.heading);
            // Another episode's instruction from the same start: the same plan.
            let swapped = blind.choose(&s.explored, s.task, &other.instruction, s.start, s.heading);
            assert_eq!(
                own,
                swapped,
                "{}: {:?} vs {:?}",
                task.name(),
                s.instruction,
                other.instruction
            );
            assert!(own.as_ref().is_none_or(|c| c.concept.is_none()));
            let read = reading.choose(&s.explored, s.task, &s.instruction, s.start, s.heading);
            differ += usize::from(walk(&own) != walk(&read));
        }
        println!(
            "{}: the instruction changes {differ} of {EPISODES} routes",
            task.name()
        );
        assert!(differ > EPISODES / 4, "{}: {differ}", task.name());
    }
}

#[test]
fn route_model_variants_score_less_of_the_route() {
    let Some(starts) = starts(Task::R2r) else {
        return;
    };
    let defaults = choices(&GroundingModel::default(), &starts);
    for variant in ["length", "off"] {
        let s = settings(json!({ "route_model": variant }));
        assert_ne!(s.route_model, RouteScore::Fitted);
        let other = choices(&GroundingModel::new(s), &starts);
        let changed = defaults
            .iter()
            .zip(&other)
            .filter(|(a, b)| walk(a) != walk(b))
            .count();
        println!("route_model={variant}: {changed} of {EPISODES} routes changed");
        assert!(changed > EPISODES / 10, "route_model={variant}: {changed}");
    }
}

#[test]
fn the_registry_defaults_are_the_model_as_it_always_ran() {
    let Some(starts) = starts(Task::R2r) else {
        return;
    };
    let registry = PolicyRegistry::default();
    let agent = registry
        .build("grounding", &PolicySetup::default())
        .unwrap();
    assert_eq!(agent.settings.len(), 11);
    assert_eq!(agent.settings["instruction"], "on");
    assert_eq!(agent.needs, needs(Annotation::GroundTruth));
    let resolved = registry
        .resolve_settings("grounding", &Settings::new())
        .unwrap();
    assert_eq!(
        GroundingSettings::read("grounding", &resolved).unwrap(),
        GroundingSettings::default()
    );
    let given = settings(json!({"instruction": "on", "route_model": "fitted", "target": true}));
    assert_eq!(
        choices(&GroundingModel::new(given), &starts),
        choices(&GroundingModel::default(), &starts)
    );
    // grounding-predicted is grounding with scene_graph = predicted.
    let predicted = registry
        .build("grounding-predicted", &PolicySetup::default())
        .unwrap();
    let setup = PolicySetup {
        settings: json!({"scene_graph": "predicted"})
            .as_object()
            .unwrap()
            .clone(),
        ..PolicySetup::default()
    };
    let asked = registry.build("grounding", &setup).unwrap();
    assert_eq!(predicted.needs, asked.needs);
    assert_eq!(predicted.settings, asked.settings);
    assert_eq!(
        registry
            .observation_with("grounding", &setup.settings)
            .unwrap(),
        needs(Annotation::Predicted).observation
    );
    let e = registry.build("oracle", &setup).unwrap_err().to_string();
    assert_eq!(
        e,
        "oracle: unknown setting scene_graph: it takes no settings"
    );
}
