//! Natural-language instructions generated from a path and the scene's ground truth, each
//! with the structured list of what it mentions (which
//! [`check_faithful`](super::faithfulness::check_faithful) verifies).
//!
//! A path is cut into legs at room changes ([`route`](super::route)). Each leg is described by the turn at its first
//! viewpoint (relative to the start heading or to the previous edge, MatterSim convention:
//! heading 0 = +y, clockwise positive), turns inside it, a landmark seen from it and the
//! passage into the next room: a door or an opening ("go through the door into the kitchen"),
//! an open-plan neighbour (no door words: "continue into the dining room") or the stairs to
//! another floor ("go up the stairs to the second floor"). The last viewpoint is described by
//! its room and a nearby object ("stop next to the bed in the bedroom").
//!
//! Every element has several templates, drawn with the caller's random generator, and the
//! instructions of one path use different levels of detail, so that they do not read alike.
//! REVERIE instructions name the target's room, floor and the object with a spatial relation
//! to a nearby object ("Go to the bathroom on the second floor and clean the mirror above the
//! sink"); RxR instructions are several sentences long with more landmarks and their sides.

use std::collections::BTreeSet;

use rand::seq::{IndexedRandom, SliceRandom};
use rand::Rng;
use serde::Serialize;
use spatialnav_scenes::{Scene, SceneObject};

use super::relations::{relation_holds, Relation};
use super::route::{
    at_room, clear_side, floor_name, is_stairs_room, passage_between, room_name, unique_in_room,
    Leg, Passage, Route, Side, TurnDirection, STOP_RANGE,
};
use super::visibility::{box_distance, perceivable, sees};

/// Attempts at drawing an instruction that differs from the path's earlier ones.
const DISTINCT_ATTEMPTS: usize = 40;

/// One fact an instruction states, tied to a step (an index into the path).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Mention {
    /// The agent is in (or enters) `room` at `step`; the room's name is in the text.
    Room {
        /// The room id.
        room: usize,
        /// The path index.
        step: usize,
    },
    /// `object` is seen from (or near) the viewpoint at `step`; its name is in the text.
    Object {
        /// The object id.
        object: u32,
        /// The path index.
        step: usize,
        /// The room the text places it in, if it does.
        room: Option<usize>,
        /// The side the text places it on, relative to the direction of travel at `step`.
        side: Option<Side>,
    },
    /// The text relates `object` to `anchor` (both also mentioned as objects).
    Relation {
        /// The object described.
        object: u32,
        /// The object it is described by.
        anchor: u32,
        /// How they are related.
        relation: Relation,
    },
    /// The agent is on `floor` at `step` (the step where it arrives there, for a change).
    Floor {
        /// The floor index (0 = lowest), named "first floor", "second floor", ….
        floor: usize,
        /// The path index.
        step: usize,
    },
    /// The agent turns this way at `step` before taking the edge to `step + 1`.
    Turn {
        /// The path index.
        step: usize,
        /// The turn.
        direction: TurnDirection,
    },
    /// The agent passes from the room of `step − 1` to the room of `step` this way.
    Passage {
        /// The path index of the first viewpoint in the new room.
        step: usize,
        /// How the rooms are joined.
        passage: Passage,
    },
    /// Where the agent stops: the last step.
    Stop {
        /// The path index.
        step: usize,
    },
}

/// A generated instruction with what it mentions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GeneratedInstruction {
    /// The instruction.
    pub text: String,
    /// The start heading the turns at step 0 are relative to.
    pub heading: f64,
    /// What the text states, in the order it states it.
    pub mentions: Vec<Mention>,
}

/// The text lower-cased with punctuation removed and spaces collapsed: two instructions that
/// are equal this way read alike.
pub fn normalise(text: &str) -> String {
    text.to_lowercase()
        .chars()
        .map(|c| if c.is_alphanumeric() { c } else { ' ' })
        .collect::<String>()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// A piece of a sentence with what it states, placed at a step.
struct Clause {
    step: usize,
    order: u8,
    text: String,
    mentions: Vec<Mention>,
    /// Words put before the clause when it begins a sentence ("after a few steps, ").
    lead: &'static str,
}

impl Clause {
    fn new(step: usize, order: u8, text: String, mentions: Vec<Mention>) -> Self {
        Self {
            step,
            order,
            text,
            mentions,
            lead: "",
        }
    }
}

/// The texts of clauses for one sentence: the first one with its lead.
fn clause_texts(clauses: &[Clause]) -> Vec<String> {
    clauses
        .iter()
        .enumerate()
        .map(|(k, c)| {
            if k == 0 {
                format!("{}{}", c.lead, c.text)
            } else {
                c.text.clone()
            }
        })
        .collect()
}

/// The phrasing state of one instruction: the templates used so far (not used again while
/// others remain) and the last turn told (the same turn again is told as "again").
#[derive(Default)]
struct Voice {
    used: BTreeSet<&'static str>,
    last_turn: Option<TurnDirection>,
}

impl Voice {
    fn pick(&mut self, rng: &mut impl Rng, options: &[&'static str]) -> &'static str {
        let fresh: Vec<&'static str> = options
            .iter()
            .copied()
            .filter(|o| !self.used.contains(o))
            .collect();
        let choice = if fresh.is_empty() {
            pick(rng, options)
        } else {
            pick(rng, &fresh)
        };
        self.used.insert(choice);
        choice
    }
}

fn pick<'t>(rng: &mut impl Rng, options: &[&'t str]) -> &'t str {
    options.choose(rng).copied().unwrap_or("")
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

fn sentence(parts: &[String], rng: &mut impl Rng) -> String {
    let body = match parts.len() {
        0 => String::new(),
        1 => parts[0].clone(),
        n => {
            let head = parts[..n - 1].join(", ");
            let glue = pick(rng, &[" and ", ", then ", " and then "]);
            format!("{head}{glue}{}", parts[n - 1])
        }
    };
    format!("{}.", capitalise(&body))
}

fn side_word(side: Side) -> &'static str {
    match side {
        Side::Left => "left",
        Side::Right => "right",
        Side::Ahead => "ahead",
        Side::Behind => "behind",
    }
}

fn turn_text(direction: TurnDirection, voice: &mut Voice, rng: &mut impl Rng) -> String {
    let again = voice.last_turn == Some(direction);
    voice.last_turn = Some(direction);
    match direction {
        TurnDirection::Left | TurnDirection::Right if again => {
            let d = if direction == TurnDirection::Left {
                "left"
            } else {
                "right"
            };
            voice
                .pick(
                    rng,
                    &[
                        "turn {d} again",
                        "take another {d}",
                        "make another {d} turn",
                    ],
                )
                .replace("{d}", d)
        }
        TurnDirection::Straight if again => voice
            .pick(
                rng,
                &[
                    "keep going straight",
                    "continue straight ahead",
                    "carry on forward",
                ],
            )
            .to_string(),
        TurnDirection::Left | TurnDirection::Right => {
            let d = if direction == TurnDirection::Left {
                "left"
            } else {
                "right"
            };
            voice
                .pick(
                    rng,
                    &[
                        "turn {d}",
                        "make a {d} turn",
                        "take a {d}",
                        "go {d}",
                        "turn to your {d}",
                    ],
                )
                .replace("{d}", d)
        }
        TurnDirection::Around => voice
            .pick(
                rng,
                &[
                    "turn around",
                    "turn all the way around",
                    "spin around",
                    "turn around to face the other way",
                ],
            )
            .to_string(),
        TurnDirection::Straight => voice
            .pick(
                rng,
                &[
                    "walk straight ahead",
                    "go forward",
                    "head straight",
                    "move forward",
                    "walk forward",
                ],
            )
            .to_string(),
    }
}

/// A landmark clause: "walk past the sofa on your left", "head for the fridge".
fn landmark_clause(
    route: &Route,
    object: u32,
    step: usize,
    voice: &mut Voice,
    rng: &mut impl Rng,
) -> Clause {
    let o = route
        .object(object)
        .expect("landmarks are objects of the scene");
    let side = clear_side(route.scene, route.path, route.heading, step, o);
    let text = match side {
        Some(Side::Left | Side::Right) => voice
            .pick(
                rng,
                &[
                    "walk past the {o} on your {s}",
                    "pass the {o} on your {s}",
                    "go by the {o} on your {s}",
                    "keep the {o} on your {s}",
                ],
            )
            .replace("{s}", side_word(side.unwrap_or(Side::Left))),
        Some(Side::Ahead) => voice
            .pick(
                rng,
                &[
                    "walk towards the {o}",
                    "head for the {o}",
                    "go toward the {o}",
                ],
            )
            .to_string(),
        _ => voice
            .pick(
                rng,
                &["walk past the {o}", "go past the {o}", "pass the {o}"],
            )
            .to_string(),
    }
    .replace("{o}", &o.name);
    Clause::new(
        step,
        1,
        text,
        vec![Mention::Object {
            object,
            step,
            room: None,
            side,
        }],
    )
}

/// The clause taking the agent from a leg's room into the next one (at `leg.end`).
fn transition_clause(
    route: &Route,
    leg: &Leg,
    name_room: bool,
    verbose: bool,
    voice: &mut Voice,
    rng: &mut impl Rng,
) -> Clause {
    let scene = route.scene;
    let e = leg.end;
    let (from, to) = (leg.room, route.rooms[e]);
    let passage = passage_between(scene, from, to);
    let mut mentions = Vec::new();
    let to_name = room_name(scene, to).filter(|_| name_room || is_stairs_room(scene, to));
    let from_name = room_name(scene, from);
    let text;
    match (route.floors[e - 1], route.floors[e]) {
        (Some(f0), Some(f1)) if f0 != f1 => {
            let up = f1 > f0;
            let named = rng.random_bool(0.85);
            let base = match (up, named, verbose) {
                (true, true, false) => voice.pick(
                    rng,
                    &[
                        "go up the stairs to the {f}",
                        "climb the stairs to the {f}",
                        "take the stairs up to the {f}",
                        "walk up the stairs to the {f}",
                    ],
                ),
                (false, true, false) => voice.pick(
                    rng,
                    &[
                        "go down the stairs to the {f}",
                        "walk down the stairs to the {f}",
                        "take the stairs down to the {f}",
                        "head down the stairs to the {f}",
                    ],
                ),
                (true, true, true) => voice.pick(
                    rng,
                    &[
                        "go up the stairs until you reach the {f}",
                        "climb the staircase all the way up to the {f}",
                        "take the stairs up; you are now on the {f}",
                    ],
                ),
                (false, true, true) => voice.pick(
                    rng,
                    &[
                        "go down the stairs until you reach the {f}",
                        "walk all the way down the stairs to the {f}",
                        "take the stairs down; you are now on the {f}",
                    ],
                ),
                (true, false, _) => voice.pick(
                    rng,
                    &["go upstairs", "head up the stairs", "walk up the stairs"],
                ),
                (false, false, _) => voice.pick(
                    rng,
                    &[
                        "go downstairs",
                        "head down the stairs",
                        "walk down the stairs",
                    ],
                ),
            };
            let mut t = base.replace("{f}", &floor_name(f1));
            if named {
                mentions.push(Mention::Floor { floor: f1, step: e });
            }
            if passage != Passage::Unmarked {
                mentions.push(Mention::Passage { step: e, passage });
            }
            if let Some(name) =
                to_name.filter(|_| !is_stairs_room(scene, to) && rng.random_bool(0.7))
            {
                t.push_str(
                    &voice
                        .pick(
                            rng,
                            &[
                                " and enter the {r}",
                                " and step into the {r}",
                                ", into the {r}",
                            ],
                        )
                        .replace("{r}", name),
                );
                mentions.push(Mention::Room { room: to, step: e });
            }
            text = t;
        }
        _ if is_stairs_room(scene, to) => {
            text = voice
                .pick(
                    rng,
                    &[
                        "walk to the stairs",
                        "head for the stairs",
                        "go over to the stairs",
                        "make your way to the stairs",
                    ],
                )
                .to_string();
            mentions.push(Mention::Room { room: to, step: e });
        }
        _ => {
            let named: &[&str] = match passage {
                Passage::Door => &[
                    "go through the door into the {r}",
                    "walk through the doorway into the {r}",
                    "exit the {p} through the door into the {r}",
                    "take the door into the {r}",
                ],
                Passage::Opening => &[
                    "go through the opening into the {r}",
                    "pass through the archway into the {r}",
                    "walk through the wide opening into the {r}",
                ],
                Passage::Open => &[
                    "continue into the {r}",
                    "walk on into the {r} area",
                    "carry on into the {r}",
                    "keep going into the open {r}",
                ],
                _ => &[
                    "enter the {r}",
                    "walk into the {r}",
                    "go into the {r}",
                    "leave the {p} and enter the {r}",
                ],
            };
            let unnamed: &[&str] = match passage {
                Passage::Door => &[
                    "go through the door",
                    "walk through the doorway",
                    "pass through the door",
                    "exit the {p} through the door",
                ],
                Passage::Opening => &[
                    "go through the opening",
                    "walk through the archway",
                    "pass through the opening",
                ],
                Passage::Open => &[
                    "continue into the next area",
                    "keep going into the open area beyond",
                    "walk on into the adjoining area",
                ],
                _ => &[
                    "go into the next room",
                    "walk into the next room",
                    "leave the {p}",
                ],
            };
            let mut template = match to_name {
                Some(_) => voice.pick(rng, named),
                None => voice.pick(rng, unnamed),
            };
            if template.contains("{p}") && from_name.is_none() {
                template = match to_name {
                    Some(_) => named[0],
                    None => unnamed[0],
                };
            }
            let mut t = template.to_string();
            if t.contains("{p}") {
                if let Some(p) = from_name {
                    t = t.replace("{p}", p);
                    mentions.push(Mention::Room {
                        room: from,
                        step: e - 1,
                    });
                }
            }
            if let Some(r) = to_name.filter(|_| t.contains("{r}")) {
                t = t.replace("{r}", r);
                mentions.push(Mention::Room { room: to, step: e });
            }
            if passage != Passage::Unmarked {
                mentions.push(Mention::Passage { step: e, passage });
            }
            text = t;
        }
    }
    Clause::new(e, 3, text, mentions)
}

/// Stop templates: with an object (`{o}`, maybe `{at}`), without one (`{at}`).
const STOP_WITH_OBJECT: [&str; 7] = [
    "stop next to the {o} {at}",
    "wait by the {o}",
    "stop beside the {o} {at}",
    "stop when you reach the {o}",
    "wait {at} near the {o}",
    "come to a stop by the {o}",
    "stop close to the {o}",
];
const STOP_WITHOUT_OBJECT: [&str; 5] = [
    "stop {at}",
    "wait {at}",
    "stop once you are {at}",
    "come to a halt {at}",
    "wait there, {at}",
];
const STOP_NOWHERE: [&str; 4] = ["stop there", "wait there", "stop", "come to a halt"];

fn stop_clause(route: &Route, object: Option<u32>, variant: usize) -> Clause {
    let last = route.n() - 1;
    let room = route.rooms[last];
    let at = at_room(route.scene, room);
    let mut mentions = vec![Mention::Stop { step: last }];
    let template = match (object, &at) {
        (Some(_), Some(_)) => STOP_WITH_OBJECT[variant % STOP_WITH_OBJECT.len()],
        (Some(_), None) => {
            let plain: Vec<&str> = STOP_WITH_OBJECT
                .iter()
                .copied()
                .filter(|t| !t.contains("{at}"))
                .collect();
            plain[variant % plain.len()]
        }
        (None, Some(_)) => STOP_WITHOUT_OBJECT[variant % STOP_WITHOUT_OBJECT.len()],
        (None, None) => STOP_NOWHERE[variant % STOP_NOWHERE.len()],
    };
    let mut text = template.to_string();
    if let (Some(at), true) = (&at, text.contains("{at}")) {
        text = text.replace("{at}", at);
        mentions.push(Mention::Room { room, step: last });
    }
    if let Some(id) = object {
        let o = route
            .object(id)
            .expect("stop objects are objects of the scene");
        text = text.replace("{o}", &o.name);
        mentions.push(Mention::Object {
            object: id,
            step: last,
            room: Some(room).filter(|_| template.contains("{at}")),
            side: None,
        });
    }
    Clause::new(last, 4, text, mentions)
}

/// How much an R2R-style instruction says.
#[derive(Debug, Clone, Copy)]
struct Detail {
    landmark: f64,
    mid_turn: f64,
    straight: f64,
    opener: f64,
    name_room: f64,
    merge_stop: f64,
    stop_object: f64,
}

/// Three levels of detail: terse, turn by turn, and landmark by landmark.
const DETAILS: [Detail; 3] = [
    Detail {
        landmark: 0.2,
        mid_turn: 0.0,
        straight: 0.3,
        opener: 0.0,
        name_room: 0.95,
        merge_stop: 0.7,
        stop_object: 0.5,
    },
    Detail {
        landmark: 0.35,
        mid_turn: 0.9,
        straight: 0.8,
        opener: 0.15,
        name_room: 0.5,
        merge_stop: 0.4,
        stop_object: 0.6,
    },
    Detail {
        landmark: 0.95,
        mid_turn: 0.3,
        straight: 0.5,
        opener: 0.5,
        name_room: 0.85,
        merge_stop: 0.3,
        stop_object: 0.9,
    },
];

/// One R2R-style instruction. `stop_object`: `Some(Some(id))` forces the stop to name an
/// object (REVERIE's target), `None` lets the generator choose.
fn r2r_one(
    route: &Route,
    detail: Detail,
    stop_variant: usize,
    stop_object: Option<u32>,
    rng: &mut impl Rng,
) -> GeneratedInstruction {
    let scene = route.scene;
    let n = route.n();
    let mut sentences = Vec::new();
    let mut mentions = Vec::new();
    let stop_obj = stop_object.or_else(|| {
        let c = route.stop_objects();
        (!c.is_empty() && rng.random_bool(detail.stop_object))
            .then(|| c[rng.random_range(0..c.len().min(3))])
    });
    // Names already said: one name never stands for two objects in an instruction.
    let mut used: BTreeSet<String> = stop_obj
        .and_then(|o| route.object(o))
        .map(|o| o.name.clone())
        .into_iter()
        .collect();
    let mut voice = Voice::default();
    if rng.random_bool(detail.opener) {
        if let Some(name) = room_name(scene, route.rooms[0]) {
            let at = at_room(scene, route.rooms[0]).unwrap_or_else(|| format!("in the {name}"));
            let t =
                pick(rng, &["you start {at}", "you are {at}", "begin {at}"]).replace("{at}", &at);
            sentences.push(format!("{}.", capitalise(&t)));
            mentions.push(Mention::Room {
                room: route.rooms[0],
                step: 0,
            });
        }
    }
    let mut stop_merged = false;
    for (k, leg) in route.legs.iter().enumerate() {
        let mut clauses: Vec<Clause> = Vec::new();
        let turns = route.tells_turns(k);
        voice.last_turn = None;
        if turns && leg.start + 1 < n {
            let d = route.turn(leg.start);
            let say = d != TurnDirection::Straight
                || (k == 0 && rng.random_bool(detail.straight))
                || rng.random_bool(detail.straight / 2.0);
            if say {
                clauses.push(Clause::new(
                    leg.start,
                    0,
                    turn_text(d, &mut voice, rng),
                    vec![Mention::Turn {
                        step: leg.start,
                        direction: d,
                    }],
                ));
            }
        }
        let mid_end = if leg.last {
            n.saturating_sub(1)
        } else {
            leg.end
        };
        if let Some(j) = (leg.start + 1..mid_end)
            .filter(|_| turns)
            .find(|&j| route.turn(j) != TurnDirection::Straight)
        {
            if rng.random_bool(detail.mid_turn) {
                let d = route.turn(j);
                clauses.push(Clause::new(
                    j,
                    2,
                    turn_text(d, &mut voice, rng),
                    vec![Mention::Turn {
                        step: j,
                        direction: d,
                    }],
                ));
            }
        }
        if rng.random_bool(detail.landmark) {
            let candidates = route.landmarks(leg, &used);
            if let Some(&(object, step)) = candidates.choose(rng) {
                used.insert(
                    route
                        .object(object)
                        .map(|o| o.name.clone())
                        .unwrap_or_default(),
                );
                clauses.push(landmark_clause(route, object, step, &mut voice, rng));
            }
        }
        if !leg.last {
            let name_room = rng.random_bool(detail.name_room);
            clauses.push(transition_clause(
                route, leg, name_room, false, &mut voice, rng,
            ));
        }
        if leg.last && rng.random_bool(detail.merge_stop) {
            clauses.push(stop_clause(route, stop_obj, stop_variant));
            stop_merged = true;
        }
        if clauses.is_empty() {
            continue;
        }
        clauses.sort_by_key(|c| (c.step, c.order));
        let parts = clause_texts(&clauses);
        sentences.push(sentence(&parts, rng));
        mentions.extend(clauses.into_iter().flat_map(|c| c.mentions));
    }
    if !stop_merged {
        let c = stop_clause(route, stop_obj, stop_variant);
        sentences.push(sentence(&[c.text], rng));
        mentions.extend(c.mentions);
    }
    GeneratedInstruction {
        text: sentences.join(" "),
        heading: route.heading,
        mentions,
    }
}

/// `count` R2R instructions of a path (3 for an R2R record): different levels of detail and
/// different stop phrasings, pairwise distinct after [`normalise`] whenever the templates
/// allow.
pub fn r2r_instructions(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    path: &[usize],
    heading: f64,
    count: usize,
    rng: &mut impl Rng,
) -> Vec<GeneratedInstruction> {
    path_instructions(scene, visible, path, heading, None, count, rng)
}

/// `count` R2R-style instructions that end at REVERIE's target (`instructions_l`).
pub fn reverie_long_instructions(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    path: &[usize],
    heading: f64,
    target: u32,
    count: usize,
    rng: &mut impl Rng,
) -> Vec<GeneratedInstruction> {
    path_instructions(scene, visible, path, heading, Some(target), count, rng)
}

fn path_instructions(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    path: &[usize],
    heading: f64,
    target: Option<u32>,
    count: usize,
    rng: &mut impl Rng,
) -> Vec<GeneratedInstruction> {
    if path.is_empty() {
        return Vec::new();
    }
    let route = Route::new(scene, visible, path, heading);
    let mut details: Vec<usize> = (0..DETAILS.len()).collect();
    details.shuffle(rng);
    let mut stops: Vec<usize> = (0..STOP_WITH_OBJECT.len()).collect();
    stops.shuffle(rng);
    let mut out: Vec<GeneratedInstruction> = Vec::new();
    let mut seen = BTreeSet::new();
    for k in 0..count {
        for attempt in 0..DISTINCT_ATTEMPTS {
            let detail = DETAILS[details[(k + attempt) % details.len()]];
            let g = r2r_one(
                &route,
                detail,
                stops[(k + attempt) % stops.len()],
                target,
                rng,
            );
            if seen.insert(normalise(&g.text)) || attempt + 1 == DISTINCT_ATTEMPTS {
                out.push(g);
                break;
            }
        }
    }
    out
}

/// What can be done to an object, by category: (`verb the X`, `verb it`).
fn actions(object: &SceneObject) -> &'static [(&'static str, &'static str)] {
    match object.category.name() {
        "lighting" => &[
            ("turn on {x}", "turn it on"),
            ("switch off {x}", "switch it off"),
            ("dust {x}", "dust it"),
        ],
        "plant" => &[
            ("water {x}", "water it"),
            ("bring me {x}", "bring it to me"),
            ("move {x} to the window", "move it to the window"),
        ],
        "cushion" | "towel" | "clothes" | "objects" => &[
            ("bring me {x}", "bring it to me"),
            ("pick up {x}", "pick it up"),
            ("fold {x}", "fold it"),
        ],
        "picture" | "mirror" | "board_panel" => &[
            ("clean {x}", "clean it"),
            ("straighten {x}", "straighten it"),
            ("dust {x}", "dust it"),
            ("wipe {x}", "wipe it"),
        ],
        "sink" | "toilet" | "bathtub" | "shower" | "counter" => &[
            ("clean {x}", "clean it"),
            ("scrub {x}", "scrub it"),
            ("wipe down {x}", "wipe it down"),
        ],
        "tv_monitor" => &[
            ("turn off {x}", "turn it off"),
            ("turn on {x}", "turn it on"),
            ("dust {x}", "dust it"),
        ],
        "bed" => &[
            ("make {x}", "make it"),
            ("tidy up {x}", "tidy it up"),
            ("change the sheets on {x}", "change its sheets"),
        ],
        "sofa" | "seating" | "chair" | "stool" => &[
            ("vacuum {x}", "vacuum it"),
            ("wipe {x}", "wipe it"),
            ("sit on {x}", "sit on it"),
            ("move {x}", "move it"),
        ],
        "curtain" | "blinds" => &[
            ("open {x}", "open them"),
            ("close {x}", "close them"),
            ("dust {x}", "dust them"),
        ],
        _ => &[
            ("clean {x}", "clean it"),
            ("wipe {x}", "wipe it"),
            ("check {x}", "check it"),
            ("touch {x}", "touch it"),
            ("dust {x}", "dust it"),
        ],
    }
}

/// The anchors a target can be described by from the goal: other objects of its room with a
/// different name, perceivable from the goal, and the relation that holds (the first of on,
/// above, below, next to).
fn anchors(route: &Route, target: &SceneObject) -> Vec<(Relation, u32)> {
    let goal = route.path[route.n() - 1];
    let mut out = Vec::new();
    for a in &route.scene.ground_truth.objects {
        if a.id == target.id
            || a.room != target.room
            || a.name == target.name
            || a.category.is_structural()
        {
            continue;
        }
        if !unique_in_room(route.scene, a) || !perceivable(route.scene, route.visible, goal, a) {
            continue;
        }
        let rel = [
            Relation::On,
            Relation::Above,
            Relation::Below,
            Relation::NextTo,
        ]
        .into_iter()
        .find(|&r| relation_holds(target, a, r));
        if let Some(r) = rel {
            out.push((r, a.id));
        }
    }
    out
}

fn relation_text(relation: Relation, rng: &mut impl Rng) -> &'static str {
    match relation {
        Relation::On => "on",
        Relation::Above => pick(rng, &["above", "over"]),
        Relation::Below => pick(rng, &["below", "under", "beneath"]),
        Relation::NextTo => pick(rng, &["next to", "beside", "by"]),
    }
}

/// `count` short REVERIE instructions for a target seen from the path's last viewpoint: its
/// room, its floor (in houses of several floors), an action and the object, related to a
/// nearby object when one exists. Pairwise distinct whenever the templates allow.
pub fn reverie_instructions(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    path: &[usize],
    heading: f64,
    target: u32,
    count: usize,
    rng: &mut impl Rng,
) -> Vec<GeneratedInstruction> {
    let Some(object) = scene.ground_truth.object(target) else {
        return Vec::new();
    };
    if path.is_empty() {
        return Vec::new();
    }
    let route = Route::new(scene, visible, path, heading);
    let last = path.len() - 1;
    let room = route.rooms[last];
    let anchors = anchors(&route, object);
    let mut out = Vec::new();
    let mut seen = BTreeSet::new();
    for _ in 0..count {
        for attempt in 0..DISTINCT_ATTEMPTS {
            let g = reverie_one(&route, object, room, &anchors, rng);
            if seen.insert(normalise(&g.text)) || attempt + 1 == DISTINCT_ATTEMPTS {
                out.push(g);
                break;
            }
        }
    }
    out
}

fn reverie_one(
    route: &Route,
    object: &SceneObject,
    room: usize,
    anchors: &[(Relation, u32)],
    rng: &mut impl Rng,
) -> GeneratedInstruction {
    let scene = route.scene;
    let last = route.n() - 1;
    let mut mentions = vec![Mention::Stop { step: last }];
    let mut x = format!("the {}", object.name);
    let mut relation_mentions = Vec::new();
    if let Some(&(relation, anchor)) = anchors.choose(rng).filter(|_| rng.random_bool(0.85)) {
        let a = scene
            .ground_truth
            .object(anchor)
            .expect("anchors are objects of the scene");
        x = format!("{x} {} the {}", relation_text(relation, rng), a.name);
        relation_mentions.push(Mention::Object {
            object: anchor,
            step: last,
            room: Some(room),
            side: None,
        });
        relation_mentions.push(Mention::Relation {
            object: object.id,
            anchor,
            relation,
        });
    }
    let floor = route.floors[last].filter(|_| route.multi_floor && rng.random_bool(0.9));
    let f = match floor {
        Some(fl) => {
            mentions.push(Mention::Floor {
                floor: fl,
                step: last,
            });
            if rng.random_bool(0.75) {
                format!(" on the {}", floor_name(fl))
            } else {
                format!(" on level {}", fl + 1)
            }
        }
        None => String::new(),
    };
    let (verb, verb_it) = *actions(object)
        .choose(rng)
        .expect("every category has actions");
    let verb = verb.replace("{x}", &x);
    let at = at_room(scene, room);
    let text = match (&at, room_name(scene, room)) {
        (Some(at), Some(name)) => {
            mentions.push(Mention::Room { room, step: last });
            match rng.random_range(0..5) {
                0 => format!("Go to the {name}{f} and {verb}."),
                1 => format!("{} {at}{f}.", capitalise(&verb)),
                2 => format!("{}{f}, {verb}.", capitalise(at)),
                3 => format!("Find {x} {at}{f} and {verb_it}."),
                _ => format!("Please {verb} {at}{f}."),
            }
        }
        _ => match rng.random_range(0..3) {
            0 => format!("{}{f}.", capitalise(&verb)),
            1 => format!("Find {x}{f} and {verb_it}."),
            _ => format!("Please {verb}{f}."),
        },
    };
    mentions.push(Mention::Object {
        object: object.id,
        step: last,
        room: at.as_ref().map(|_| room),
        side: None,
    });
    mentions.extend(relation_mentions);
    GeneratedInstruction {
        text,
        heading: route.heading,
        mentions,
    }
}

/// One RxR-style instruction: several sentences, a description of the start, every turn,
/// up to two landmarks per room with their sides, each passage and floor change, and where
/// to stop.
pub fn rxr_instruction(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    path: &[usize],
    heading: f64,
    rng: &mut impl Rng,
) -> GeneratedInstruction {
    if path.is_empty() {
        return GeneratedInstruction {
            text: String::new(),
            heading,
            mentions: Vec::new(),
        };
    }
    let route = Route::new(scene, visible, path, heading);
    let n = route.n();
    let mut sentences: Vec<String> = Vec::new();
    let mut mentions = Vec::new();
    let stop_candidates = route.stop_objects();
    let stop_obj = stop_candidates
        .first()
        .copied()
        .filter(|_| rng.random_bool(0.9));
    // Names already said: one name never stands for two objects in an instruction.
    let mut used: BTreeSet<String> = stop_obj
        .and_then(|o| route.object(o))
        .map(|o| o.name.clone())
        .into_iter()
        .collect();
    let mut voice = Voice::default();
    // The start.
    let r0 = route.rooms[0];
    if let Some(name) = room_name(scene, r0) {
        let at = at_room(scene, r0).unwrap_or_else(|| format!("in the {name}"));
        let mut t = pick(
            rng,
            &[
                "you are starting {at}",
                "you begin {at}",
                "your starting point is {at}",
            ],
        )
        .replace("{at}", &at);
        mentions.push(Mention::Room { room: r0, step: 0 });
        let near: Vec<u32> = scene
            .ground_truth
            .objects
            .iter()
            .filter(|o| o.room == r0 && !o.category.is_structural() && !used.contains(&o.name))
            .filter(|o| {
                sees(visible, path[0], o.id)
                    && box_distance(&o.obb, route.position(0)) <= STOP_RANGE
            })
            .filter(|o| unique_in_room(scene, o))
            .map(|o| o.id)
            .collect();
        if let Some(&o) = near.choose(rng) {
            let name = &route.object(o).expect("an object of the scene").name;
            t.push_str(
                &pick(
                    rng,
                    &[", next to the {o}", ", near the {o}", ", close to the {o}"],
                )
                .replace("{o}", name),
            );
            mentions.push(Mention::Object {
                object: o,
                step: 0,
                room: Some(r0),
                side: None,
            });
            used.insert(name.clone());
        }
        sentences.push(format!("{}.", capitalise(&t)));
    }
    for (k, leg) in route.legs.iter().enumerate() {
        let mut clauses: Vec<Clause> = Vec::new();
        let turns = route.tells_turns(k);
        voice.last_turn = None;
        if turns && leg.start + 1 < n {
            let d = route.turn(leg.start);
            let t = match d {
                TurnDirection::Straight if voice.last_turn != Some(d) => voice
                    .pick(
                        rng,
                        &[
                            "walk straight ahead",
                            "go forward",
                            "head straight on",
                            "keep walking forward",
                        ],
                    )
                    .to_string(),
                _ => turn_text(d, &mut voice, rng),
            };
            voice.last_turn = Some(d);
            clauses.push(Clause::new(
                leg.start,
                0,
                t,
                vec![Mention::Turn {
                    step: leg.start,
                    direction: d,
                }],
            ));
        }
        let mid_end = if leg.last {
            n.saturating_sub(1)
        } else {
            leg.end
        };
        for j in (leg.start + 1..mid_end)
            .filter(|_| turns)
            .filter(|&j| route.turn(j) != TurnDirection::Straight)
            .take(2)
        {
            let d = route.turn(j);
            let mut c = Clause::new(
                j,
                2,
                turn_text(d, &mut voice, rng),
                vec![Mention::Turn {
                    step: j,
                    direction: d,
                }],
            );
            c.lead = voice.pick(
                rng,
                &["then ", "after a few steps, ", "a little further on, ", ""],
            );
            clauses.push(c);
        }
        for _ in 0..2 {
            let candidates = route.landmarks(leg, &used);
            if let Some(&(object, step)) = candidates.choose(rng) {
                used.insert(
                    route
                        .object(object)
                        .map(|o| o.name.clone())
                        .unwrap_or_default(),
                );
                let mut c = landmark_clause(&route, object, step, &mut voice, rng);
                c.lead = voice.pick(rng, &["you will ", "you should ", "you'll ", ""]);
                clauses.push(c);
            }
        }
        if !leg.last {
            let mut c = transition_clause(&route, leg, true, true, &mut voice, rng);
            c.lead = voice.pick(
                rng,
                &["", "after that, ", "next, ", "from there, ", "then "],
            );
            clauses.push(c);
        }
        clauses.sort_by_key(|c| (c.step, c.order));
        // Two clauses a sentence at most: RxR guides speak in short sentences.
        for pair in clauses.chunks(2) {
            let parts = clause_texts(pair);
            sentences.push(sentence(&parts, rng));
        }
        mentions.extend(clauses.into_iter().flat_map(|c| c.mentions));
    }
    // The stop.
    let last = n - 1;
    let room = route.rooms[last];
    mentions.push(Mention::Stop { step: last });
    let at = at_room(scene, room);
    let t = match (stop_obj.and_then(|o| route.object(o)), &at) {
        (Some(o), Some(at)) => {
            mentions.push(Mention::Room { room, step: last });
            mentions.push(Mention::Object {
                object: o.id,
                step: last,
                room: Some(room),
                side: None,
            });
            pick(
                rng,
                &[
                    "You have reached the end when you are standing next to the {o} {at}.",
                    "Stop there, right beside the {o} {at}; that is your destination.",
                    "Your destination is next to the {o} {at}. Stop there.",
                    "Come to a stop by the {o} {at}. You are done.",
                ],
            )
            .replace("{o}", &o.name)
            .replace("{at}", at)
        }
        (Some(o), None) => {
            mentions.push(Mention::Object {
                object: o.id,
                step: last,
                room: None,
                side: None,
            });
            pick(
                rng,
                &[
                    "Stop next to the {o}. That is the end.",
                    "You are done when you are beside the {o}.",
                ],
            )
            .replace("{o}", &o.name)
        }
        (None, Some(at)) => {
            mentions.push(Mention::Room { room, step: last });
            pick(
                rng,
                &[
                    "Stop once you are {at}. That is the end of your path.",
                    "You have reached your destination {at}.",
                    "Wait there, {at}; you are done.",
                ],
            )
            .replace("{at}", at)
        }
        (None, None) => pick(
            rng,
            &["Stop there; you are done.", "That is the end of your path."],
        )
        .to_string(),
    };
    sentences.push(t);
    GeneratedInstruction {
        text: sentences.join(" "),
        heading,
        mentions,
    }
}

#[cfg(test)]
mod tests {
    use super::super::faithfulness::check_faithful;
    use super::super::fixture;
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn path_of(scene: &Scene, steps: &[usize]) -> Vec<usize> {
        assert!(super::super::paths::follows_edges(&scene.graph, steps));
        steps.to_vec()
    }

    #[test]
    fn r2r_instructions_are_faithful_and_distinct() {
        let scene = fixture::house();
        let visible = fixture::visible(&scene);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let paths = super::super::paths::sample_r2r(&scene, 60, &mut rng);
        for p in &paths {
            let ins = r2r_instructions(&scene, &visible, &p.viewpoints, p.heading, 3, &mut rng);
            assert_eq!(ins.len(), 3);
            for i in &ins {
                check_faithful(&scene, &p.viewpoints, i, &visible)
                    .unwrap_or_else(|e| panic!("{e}\n{i:#?}"));
            }
            for a in 0..3 {
                for b in a + 1..3 {
                    assert_ne!(normalise(&ins[a].text), normalise(&ins[b].text), "{ins:#?}");
                }
            }
        }
    }

    #[test]
    fn open_plan_transitions_never_mention_a_door() {
        let scene = fixture::house();
        let visible = fixture::visible(&scene);
        // Kitchen 5 → 6 → 23 (dining room, open plan) → 8 → 9.
        let p = path_of(&scene, &[5, 6, 23, 8, 9]);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..30 {
            for i in r2r_instructions(&scene, &visible, &p, 1.0, 3, &mut rng) {
                check_faithful(&scene, &p, &i, &visible).unwrap();
                assert!(!i.text.to_lowercase().contains("door"), "{}", i.text);
            }
            let i = rxr_instruction(&scene, &visible, &p, 1.0, &mut rng);
            check_faithful(&scene, &p, &i, &visible).unwrap();
            assert!(!i.text.to_lowercase().contains("door"), "{}", i.text);
        }
    }

    #[test]
    fn floor_changes_are_named() {
        let scene = fixture::house();
        let visible = fixture::visible(&scene);
        // Hallway 1 → 2 → 3 → stairs 13 → upstairs 14 → 15 → bathroom 17.
        let p = path_of(&scene, &[1, 2, 3, 13, 14, 15, 17]);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut named = 0;
        for _ in 0..20 {
            for i in r2r_instructions(&scene, &visible, &p, 0.0, 3, &mut rng) {
                check_faithful(&scene, &p, &i, &visible).unwrap();
                assert!(i.text.contains("stairs"), "{}", i.text);
                named += usize::from(
                    i.mentions
                        .iter()
                        .any(|m| matches!(m, Mention::Floor { floor: 1, step: 4 })),
                );
            }
        }
        assert!(named > 30, "{named}");
    }

    #[test]
    fn reverie_instructions_name_room_floor_and_relation() {
        let scene = fixture::house();
        let visible = fixture::visible(&scene);
        let mirror = scene
            .ground_truth
            .objects
            .iter()
            .find(|o| o.name == "mirror")
            .unwrap()
            .id;
        // Upstairs hallway 14 → 15 → bathroom 17 → 25 → 18, which sees the mirror.
        let p = path_of(&scene, &[14, 15, 17, 25, 18]);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let ins = reverie_instructions(&scene, &visible, &p, 0.0, mirror, 20, &mut rng);
        let mut related = 0;
        for i in &ins {
            check_faithful(&scene, &p, i, &visible).unwrap_or_else(|e| panic!("{e}\n{i:#?}"));
            assert!(
                i.text.contains("mirror") && i.text.contains("bathroom"),
                "{}",
                i.text
            );
            related +=
                usize::from(i.text.contains("above the sink") || i.text.contains("over the sink"));
        }
        assert!(related > 5, "{ins:#?}");
        for i in reverie_long_instructions(&scene, &visible, &p, 0.0, mirror, 3, &mut rng) {
            check_faithful(&scene, &p, &i, &visible).unwrap();
            assert!(i.text.contains("mirror"), "{}", i.text);
        }
    }

    #[test]
    fn rxr_instructions_are_long_and_faithful() {
        let scene = fixture::house();
        let visible = fixture::visible(&scene);
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let paths = super::super::paths::sample_rxr(&scene, 10, &mut rng);
        for p in &paths {
            let i = rxr_instruction(&scene, &visible, &p.viewpoints, p.heading, &mut rng);
            check_faithful(&scene, &p.viewpoints, &i, &visible)
                .unwrap_or_else(|e| panic!("{e}\n{i:#?}"));
            assert!(i.text.matches(". ").count() >= 3, "{}", i.text);
        }
    }
}
