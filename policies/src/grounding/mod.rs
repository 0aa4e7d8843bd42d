//! The offline language-grounding policy (`grounding`): zero-shot navigation from the
//! instruction and the pre-explored scene, with no LLM and no key.
//!
//! SpatialNav's premise is that the scene was explored before the episode, so the policy plans
//! over the whole scene at the start instead of guessing step by step:
//! 1. [`plan`] reads the instruction into landmarks, turns, stairs, a level and a target
//!    through the [`lexicon`] (data: `policies/data/grounding/lexicon.json`);
//! 2. every viewpoint within [`MAX_GOAL_DISTANCE`] of the start is a candidate goal, reached by
//!    its shortest path, and scored by the [`route_model`] (how the path's length, hops, turns
//!    and floor change fit the instruction; fitted on R2R train) plus the [`evidence`] of the
//!    explored scene (the stopping target seen at the goal, the goal's room, the landmarks met
//!    in order along the path, counted landmarks passed often enough, the level named; for REVERIE, the object to find, its room and
//!    level, and the other objects named beside it);
//! 3. the scores become a distribution over goals, and the policy walks to the goal most likely
//!    to succeed: for R2R the viewpoint with the most probability within 3 m of it (success is
//!    stopping within 3 m); for REVERIE the viewpoint most likely to see the target object,
//!    which it then names at STOP.
//!
//! It re-plans from where it stands if a move it planned is not offered. On a scan without
//! object knowledge it plans from the graph and the instruction alone.
//!
//! Its parts can be switched off one by one for ablations ([`settings`]): the instruction
//! (then it plans with the route model's instruction-free prior and no evidence), the route
//! model (its length features alone, or none), each evidence term, and which scene graph it
//! plans over.

pub mod evidence;
pub mod lexicon;
pub mod plan;
pub mod route_model;
pub mod settings;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use spatialnav_env::observe::explored::ExploredScene;
use spatialnav_env::observe::observation::Observation;
use spatialnav_env::observe::observer::{Annotation, ObservationConfig};
use spatialnav_env::{Action, Task};

use crate::error::{PolicyError, Result};
use crate::policy::{Agent, Decision, Needs, Policy, Settings};

use evidence::{monotone_alignment, term, HitRates, SceneIndex};
use lexicon::{Label, Lexicon};
use plan::Plan;
use route_model::{RouteFacts, RouteModel};
use settings::GroundingSettings;

/// Candidate goals lie within this path length of the start (m).
pub const MAX_GOAL_DISTANCE: f64 = 40.0;

/// Success radius of R2R: stopping within this graph distance of the goal (m).
pub const SUCCESS_RADIUS: f64 = 3.0;

/// REVERIE's object posterior gives every seen object at least this match, so a goal whose
/// objects all miss still spreads its probability.
const OBJECT_FLOOR: f64 = 0.05;

/// What the policy observes: the explored scene alone, from the ground-truth annotations or
/// from the graph the SSG pipeline builds out of the pre-exploration point cloud.
pub fn needs(scene_graph: Annotation) -> Needs {
    Needs {
        observation: ObservationConfig {
            scene_graph,
            ..ObservationConfig::default()
        },
        privileged: false,
    }
}

/// The agent of grounding policy `name` under its resolved `settings` (see
/// [`settings::SETTINGS`]): it sees the scene graph the settings name, and every episode
/// shares one model.
pub fn agent(name: &str, settings: &Settings) -> Result<Agent> {
    let settings = GroundingSettings::read(name, settings)?;
    let model = Arc::new(GroundingModel::new(settings));
    Ok(Agent::new(name, needs(settings.scene_graph), move |_| {
        Ok(Box::new(GroundingPolicy::new(model.clone())) as Box<dyn Policy>)
    }))
}

/// The model shared by every episode: the lexicon, the route weights, the hit rates, the
/// switches of its settings and the scans read so far.
#[derive(Debug)]
pub struct GroundingModel {
    lexicon: &'static Lexicon,
    routes: &'static RouteModel,
    rates: HitRates,
    settings: GroundingSettings,
    scenes: Mutex<HashMap<usize, Arc<SceneIndex>>>,
}

impl Default for GroundingModel {
    /// The model with its default settings (the policy as it always ran).
    fn default() -> Self {
        Self::new(GroundingSettings::default())
    }
}

/// The chosen goal of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// The viewpoints to walk, start first, goal last.
    pub route: Vec<usize>,
    /// The object to name at STOP (REVERIE): an index into the explored scene's objects,
    /// named in the env's terms at STOP ([`ExploredScene::answer`]).
    pub object: Option<usize>,
    /// The concept of the object to find (REVERIE), which names a visible object at STOP
    /// when the chosen one is not among them.
    pub concept: Option<String>,
    /// The probability the model gives the goal.
    pub probability: f64,
}

impl GroundingModel {
    /// The embedded model with the switches of `settings`.
    pub fn new(settings: GroundingSettings) -> Self {
        Self {
            lexicon: Lexicon::embedded(),
            routes: RouteModel::embedded(),
            rates: HitRates::default(),
            settings,
            scenes: Mutex::default(),
        }
    }

    /// The switches it plans with.
    pub fn settings(&self) -> &GroundingSettings {
        &self.settings
    }

    fn scene(&self, explored: &Arc<ExploredScene>) -> Arc<SceneIndex> {
        let key = Arc::as_ptr(explored) as usize;
        let mut scenes = self.scenes.lock().unwrap_or_else(|e| e.into_inner());
        scenes
            .entry(key)
            .or_insert_with(|| Arc::new(SceneIndex::new(self.lexicon, explored.clone())))
            .clone()
    }

    /// Plans an episode from viewpoint `start` facing `heading`.
    pub fn choose(
        &self,
        explored: &Arc<ExploredScene>,
        task: Task,
        instruction: &str,
        start: usize,
        heading: f64,
    ) -> Option<Choice> {
        let scene = self.scene(explored);
        let graph = &explored.graph;
        let lx = self.lexicon;
        let reads = self.settings.instruction;
        // Without the instruction the plan is empty: no landmark, target, room or level, so no
        // evidence term fires, and the route model scores with its instruction-free prior.
        let plan = Plan::read(lx, if reads { instruction } else { "" });
        let read = reads.then_some(&plan);
        let goals: Vec<usize> = (0..graph.len())
            .filter(|&v| v != start && graph.shortest_distance(start, v) <= MAX_GOAL_DISTANCE)
            .collect();
        if goals.is_empty() {
            return None;
        }
        let paths: Vec<Vec<usize>> = goals
            .iter()
            .map(|&v| {
                graph
                    .shortest_path(start, v)
                    .unwrap_or_else(|| vec![start, v])
            })
            .collect();
        let prior = self.routes.length_prior(read.filter(|_| task == Task::R2r));
        let mut score: Vec<f64> = goals
            .iter()
            .zip(&paths)
            .map(|(&v, p)| {
                let positions: Vec<[f64; 3]> =
                    p.iter().map(|&u| graph.viewpoint(u).position).collect();
                self.routes.score(
                    &RouteFacts {
                        positions: &positions,
                        length: graph.shortest_distance(start, v),
                        degree: graph.neighbours(v).len(),
                    },
                    heading,
                    read,
                    prior,
                    self.settings.route_model,
                )
            })
            .collect();
        let objects = explored.has_objects;
        if objects && reads {
            let terms = match task {
                Task::R2r => self.r2r_terms(&scene, &plan, &goals, &paths),
                Task::Reverie => self.reverie_terms(&scene, &plan, &goals),
            };
            for t in terms {
                for (s, x) in score.iter_mut().zip(t) {
                    *s += x;
                }
            }
        }
        let top = score.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut p: Vec<f64> = score.iter().map(|s| (s - top).exp()).collect();
        let total: f64 = p.iter().sum();
        p.iter_mut().for_each(|x| *x /= total);
        let d = |v: usize| graph.shortest_distance(start, v);
        let pick = |values: &[f64], tie: f64| {
            (0..goals.len())
                .max_by(|&a, &b| {
                    (values[a] - tie * d(goals[a])).total_cmp(&(values[b] - tie * d(goals[b])))
                })
                .unwrap_or(0)
        };
        if task == Task::Reverie && objects {
            if let Some(choice) = self.reverie_choice(&scene, &plan, &goals, &paths, &p, pick) {
                return Some(choice);
            }
        }
        // The Bayes choice for "success = within 3 m": the most probability mass nearby.
        let mass: Vec<f64> = goals
            .iter()
            .map(|&v| {
                goals
                    .iter()
                    .zip(&p)
                    .filter(|(&u, _)| graph.shortest_distance(v, u) < SUCCESS_RADIUS)
                    .map(|(_, q)| q)
                    .sum()
            })
            .collect();
        let best = pick(&mass, 1e-9);
        Some(Choice {
            route: paths[best].clone(),
            object: None,
            concept: None,
            probability: p[best],
        })
    }

    fn r2r_terms(
        &self,
        scene: &SceneIndex,
        plan: &Plan,
        goals: &[usize],
        paths: &[Vec<usize>],
    ) -> Vec<Vec<f64>> {
        let lx = self.lexicon;
        let rates = &self.rates;
        let on = self.settings.terms;
        let mut out = Vec::new();
        let target = plan.target_label();
        if let Some(Label::Object(c)) = target.filter(|_| on.target) {
            let xs: Vec<f64> = goals
                .iter()
                .map(|&v| scene.object_match(lx, v, c))
                .collect();
            out.push(term(&xs, rates.target));
        }
        let room = plan.goal_room.clone().or_else(|| match target {
            Some(Label::Room(r)) => Some(r.clone()),
            _ => None,
        });
        if let Some(r) = room
            .filter(|_| on.goal_room)
            .and_then(|r| lx.room_index(&r))
        {
            let xs: Vec<f64> = goals
                .iter()
                .map(|&v| scene.room_match(v, r, false))
                .collect();
            out.push(term(&xs, rates.room));
        }
        let target_start = plan.target.map(|k| plan.landmarks[k].start);
        let landmarks: Vec<&Label> = plan
            .landmarks
            .iter()
            .filter(|m| Some(m.start) != target_start)
            .map(|m| &m.label)
            .collect();
        if on.landmarks && !landmarks.is_empty() {
            let mut memo: HashMap<(usize, usize), f64> = HashMap::new();
            let mut at = |m: usize, node: usize| -> f64 {
                *memo.entry((m, node)).or_insert_with(|| match landmarks[m] {
                    Label::Object(c) => scene.object_match(lx, node, c),
                    Label::Room(r) => lx
                        .room_index(r)
                        .map_or(0.0, |r| scene.room_match(node, r, true)),
                })
            };
            let xs: Vec<f64> = paths
                .iter()
                .map(|p| {
                    let scores: Vec<Vec<f64>> = (0..landmarks.len())
                        .map(|m| p[1..].iter().map(|&u| at(m, u)).collect())
                        .collect();
                    monotone_alignment(&scores) / landmarks.len() as f64
                })
                .collect();
            out.push(term(&xs, rates.landmarks));
        }
        // Counted landmarks ("past the second door"): at least that many along the way.
        for m in plan
            .landmarks
            .iter()
            .filter(|m| on.counts && m.count.is_some())
        {
            let (Label::Object(c), Some(k)) = (&m.label, m.count) else {
                continue;
            };
            let xs: Vec<f64> = paths
                .iter()
                .map(|p| f64::from(u8::from(scene.count_along(lx, &p[1..], c) >= k)))
                .collect();
            out.push(term(&xs, rates.counts));
        }
        out.extend(self.level_term(scene, plan, goals));
        out
    }

    /// The goal is on the level the instruction names ("to the first floor", "level 2").
    fn level_term(&self, scene: &SceneIndex, plan: &Plan, goals: &[usize]) -> Option<Vec<f64>> {
        let level = plan
            .level
            .filter(|_| self.settings.terms.level && scene.floors > 1)?;
        let want = if level < 0 {
            scene.floors - 1
        } else {
            (level - 1).max(0) as usize
        };
        let xs: Vec<f64> = goals
            .iter()
            .map(|&v| f64::from(u8::from(scene.explored.floor[v] == want)))
            .collect();
        Some(term(&xs, self.rates.level))
    }

    fn reverie_terms(&self, scene: &SceneIndex, plan: &Plan, goals: &[usize]) -> Vec<Vec<f64>> {
        let lx = self.lexicon;
        let rates = &self.rates;
        let on = self.settings.terms;
        let mut out = Vec::new();
        if let Some(c) = plan.object_concept().filter(|_| on.object) {
            let xs: Vec<f64> = goals
                .iter()
                .map(|&v| scene.object_match(lx, v, c))
                .collect();
            out.push(term(&xs, rates.object));
        }
        if let Some(r) = plan
            .object_room
            .as_deref()
            .filter(|_| on.object_room)
            .and_then(|r| lx.room_index(r))
        {
            let xs: Vec<f64> = goals
                .iter()
                .map(|&v| scene.room_match(v, r, false))
                .collect();
            out.push(term(&xs, rates.object_room));
        }
        out.extend(self.level_term(scene, plan, goals));
        // The other objects named ("the picture above the bed") are seen from the goal too.
        let target = plan.object_concept();
        let anchors: Vec<&str> = plan
            .landmarks
            .iter()
            .enumerate()
            .filter(|(k, _)| Some(*k) != plan.object)
            .filter_map(|(_, m)| match &m.label {
                Label::Object(c) if Some(c.as_str()) != target => Some(c.as_str()),
                _ => None,
            })
            .collect();
        if on.anchors && !anchors.is_empty() {
            let xs: Vec<f64> = goals
                .iter()
                .map(|&v| {
                    anchors
                        .iter()
                        .map(|c| scene.object_match(lx, v, c))
                        .sum::<f64>()
                        / anchors.len() as f64
                })
                .collect();
            out.push(term(&xs, rates.anchors));
        }
        out
    }

    /// REVERIE: the posterior of each seen object being the target, then the goal most likely
    /// to see it, naming its likeliest object.
    fn reverie_choice(
        &self,
        scene: &SceneIndex,
        plan: &Plan,
        goals: &[usize],
        paths: &[Vec<usize>],
        p: &[f64],
        pick: impl Fn(&[f64], f64) -> usize,
    ) -> Option<Choice> {
        let lx = self.lexicon;
        let concept = plan.object_concept();
        let mut posterior: HashMap<&str, f64> = HashMap::new();
        for (k, &u) in goals.iter().enumerate() {
            let seen = &scene.seen[u];
            let matches: Vec<f64> = seen
                .iter()
                .map(|o| concept.map_or(0.0, |c| o.matches(lx, c)).max(OBJECT_FLOOR))
                .collect();
            let total: f64 = matches.iter().sum();
            for (o, m) in seen.iter().zip(matches) {
                *posterior.entry(o.id.as_str()).or_default() += p[k] * m / total;
            }
        }
        if posterior.is_empty() {
            return None;
        }
        let value: Vec<f64> = goals
            .iter()
            .map(|&u| scene.seen[u].iter().map(|o| posterior[o.id.as_str()]).sum())
            .collect();
        let best = pick(&value, 1e-6);
        let object = scene.seen[goals[best]]
            .iter()
            .max_by(|a, b| posterior[a.id.as_str()].total_cmp(&posterior[b.id.as_str()]))
            .map(|o| o.index);
        Some(Choice {
            route: paths[best].clone(),
            object,
            concept: concept.map(str::to_string),
            probability: p[best],
        })
    }
}

/// The policy of one episode: plans at the start, walks the route, stops at its end.
#[derive(Debug)]
pub struct GroundingPolicy {
    model: Arc<GroundingModel>,
    choice: Option<Choice>,
    /// In continuous space, the last route viewpoint reached (it only moves on).
    progress: usize,
}

impl GroundingPolicy {
    /// A policy over a shared model.
    pub fn new(model: Arc<GroundingModel>) -> Self {
        Self {
            model,
            choice: None,
            progress: 0,
        }
    }

    fn plan_from(&mut self, obs: &Observation) -> Result<()> {
        let explored = obs.components.scene.as_ref().ok_or_else(|| PolicyError::Act {
            instr_id: obs.instr_id.clone(),
            message: "the grounding policy plans over the explored scene, but the observation has none (it needs scene_graph = gt or predicted)".into(),
        })?;
        // On a graph the agent stands on a viewpoint; in continuous space it plans from the
        // nearest viewpoint of its storey.
        let start = explored
            .graph
            .index_of(&obs.place)
            .or_else(|| nearest_viewpoint(&explored.graph, obs.position))
            .ok_or_else(|| PolicyError::Act {
                instr_id: obs.instr_id.clone(),
                message: format!(
                    "place {} is neither a viewpoint of {} nor near one",
                    obs.place,
                    explored.scan()
                ),
            })?;
        self.choice = self
            .model
            .choose(explored, obs.task, &obs.instruction, start, obs.heading);
        Ok(())
    }
}

/// STOP at the planned goal, naming an object visible from here by the env's id (REVERIE):
/// the chosen object of the graph as the visible object it is ([`ExploredScene::answer`]: on a
/// predicted graph, the visible object where the detection is) when that object's name
/// matches the object to find; else the visible object whose name matches it best (the
/// detection may have been missed, merged or labelled coarsely, while the env names what is
/// in view); else the chosen object as it is, if it is in view. The thought says which.
fn stop_at_goal(
    lx: &Lexicon,
    explored: &ExploredScene,
    choice: &Choice,
    obs: &Observation,
) -> Decision {
    let mut thought = format!("at the planned goal (p {:.2}): STOP", choice.probability);
    let visible = &obs.visible_objects;
    let fit = |name: &str| {
        choice
            .concept
            .as_deref()
            .map_or(0.0, |c| lx.concept_match(c, &lx.name_concepts(name).0))
    };
    let chosen = choice.object.and_then(|i| {
        let id = explored.answer(i, visible.iter().map(|v| v.id.as_str()))?;
        let name = visible.iter().find(|v| v.id == id).map(|v| v.name.as_str());
        Some((i, id, name))
    });
    let best = visible
        .iter()
        .map(|v| (fit(&v.name), v))
        .filter(|(m, _)| *m >= evidence::MATCH_MIN)
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let object = match (&chosen, best) {
        (Some((i, id, name)), best)
            if best.is_none() || name.is_some_and(|n| fit(n) >= best.map_or(0.0, |b| b.0)) =>
        {
            let o = &explored.ssg.objects[*i];
            thought.push_str(&if *id == o.id.to_string() {
                format!(", naming the {} {id}", o.display_name())
            } else {
                format!(
                    ", naming the {} {} of the graph as object {id}",
                    o.display_name(),
                    o.id
                )
            });
            Some(id.clone())
        }
        (_, Some((_, v))) => {
            thought.push_str(&format!(", naming the {} {} in view", v.name, v.id));
            Some(v.id.clone())
        }
        _ => {
            if let Some(o) = choice.object.map(|i| &explored.ssg.objects[i]) {
                thought.push_str(&format!(
                    ", naming nothing: no object in view is the {} {} of the graph or what the instruction names",
                    o.display_name(),
                    o.id
                ));
            }
            None
        }
    };
    Decision {
        thought: Some(thought),
        ..Decision::from(Action::Stop { object })
    }
}

/// Within this horizontal distance (and on the same storey) a route viewpoint is reached in
/// continuous space (m).
const REACHED: f64 = 1.0;

/// The viewpoint nearest a position on its storey (within 1 m of height).
fn nearest_viewpoint(graph: &spatialnav_scenes::NavGraph, p: [f64; 3]) -> Option<usize> {
    (0..graph.len())
        .filter(|&v| (graph.viewpoint(v).position[2] - p[2]).abs() < 1.0)
        .min_by(|&a, &b| {
            let d = |v: usize| {
                let q = graph.viewpoint(v).position;
                (q[0] - p[0]).hypot(q[1] - p[1])
            };
            d(a).total_cmp(&d(b))
        })
}

impl GroundingPolicy {
    /// In continuous space the candidates are waypoints: head for the first viewpoint of the
    /// planned route not reached yet, by the waypoint landing nearest it, and STOP once the
    /// route's goal is reached.
    fn follow_in_continuous_space(
        &mut self,
        obs: &Observation,
        explored: &ExploredScene,
    ) -> Decision {
        let graph = &explored.graph;
        let p = obs.position;
        let near = |v: usize, within: f64| {
            let q = graph.viewpoint(v).position;
            (q[0] - p[0]).hypot(q[1] - p[1]) < within && (q[2] - p[2]).abs() < 1.0
        };
        let Some(choice) = self.choice.as_ref() else {
            return Decision::from(Action::Stop { object: None });
        };
        let route = &choice.route;
        let goal = *route.last().unwrap_or(&0);
        // The last route viewpoint reached so far; the next one is the target. Progress only
        // moves on, so a viewpoint passed at a little more than `REACHED` is not gone back to
        // once a later one is reached.
        let reached = route
            .iter()
            .rposition(|&v| near(v, REACHED))
            .unwrap_or(0)
            .max(self.progress);
        self.progress = reached;
        if near(goal, REACHED) || obs.candidates.is_empty() {
            return stop_at_goal(self.model.lexicon, explored, choice, obs);
        }
        let target = graph
            .viewpoint(route[(reached + 1).min(route.len() - 1)])
            .position;
        let gap = |c: &spatialnav_env::observe::observation::CandidateView| {
            (c.position[0] - target[0]).hypot(c.position[1] - target[1])
                + (c.position[2] - target[2]).abs()
        };
        let best = (0..obs.candidates.len())
            .min_by(|&a, &b| gap(&obs.candidates[a]).total_cmp(&gap(&obs.candidates[b])))
            .unwrap_or(0);
        Decision {
            thought: Some(format!(
                "toward route point {} of {}",
                reached + 2,
                route.len()
            )),
            ..Decision::from(Action::Move(best))
        }
    }
}

impl Policy for GroundingPolicy {
    fn reset(&mut self, obs: &Observation) -> Result<()> {
        self.progress = 0;
        self.plan_from(obs)
    }

    fn act(&mut self, obs: &Observation) -> Result<Decision> {
        if let Some(explored) = obs.components.scene.clone() {
            if explored.graph.index_of(&obs.place).is_none() {
                return Ok(self.follow_in_continuous_space(obs, &explored));
            }
        }
        let next = |choice: &Option<Choice>,
                    graph: &spatialnav_scenes::NavGraph|
         -> Option<Option<String>> {
            let c = choice.as_ref()?;
            let here = c
                .route
                .iter()
                .position(|&v| graph.viewpoint(v).id == obs.place)?;
            Some(
                c.route
                    .get(here + 1)
                    .map(|&v| graph.viewpoint(v).id.clone()),
            )
        };
        let Some(explored) = obs.components.scene.clone() else {
            return self
                .plan_from(obs)
                .map(|_| Action::Stop { object: None }.into());
        };
        let mut step = next(&self.choice, &explored.graph);
        if step
            .as_ref()
            .is_some_and(|s| s.as_ref().is_some_and(|id| obs.move_to(id).is_none()))
            || step.is_none()
        {
            // Off the route, or the route's next move is not offered: plan again from here.
            self.plan_from(obs)?;
            step = next(&self.choice, &explored.graph);
        }
        let (action, thought) = match step.flatten() {
            Some(id) => match obs.move_to(&id) {
                Some(a) => (a, format!("walking the planned route, next {id}")),
                None => (
                    Action::Stop { object: None },
                    "no planned move is offered: STOP".to_string(),
                ),
            },
            None => match &self.choice {
                Some(c) => return Ok(stop_at_goal(self.model.lexicon, &explored, c, obs)),
                None => (
                    Action::Stop { object: None },
                    "no goal to plan for: STOP".to_string(),
                ),
            },
        };
        Ok(Decision {
            thought: Some(thought),
            ..Decision::from(action)
        })
    }
}
