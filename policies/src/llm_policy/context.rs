//! The variables a prompt template reads, made from one [`Observation`] and the policy's own
//! memory of the episode (its earlier thoughts).
//!
//! Design: every text an LLM policy shows is written here once, whichever template shows it,
//! so the baselines differ only in what their templates include. Images are encoded as PNG
//! once per step and counted (bytes, and visual tokens as OpenAI's vision pricing estimates
//! them), which is what the paper's study of visual formats compares.
//!
//! The observation's components ([`COMPONENTS`]) are also switches: `on_<component>` is set
//! when the observation setting gives that component, whatever a step's data, so that a
//! system prompt says only what the run shows (`{{#on_compass}}a compass image{{/on_compass}}`).
//! Which setting gives which component is the env's ([`ObservationConfig::image_shapes`],
//! [`ObservationConfig::text_components`]); how a template shows each is written here.

use std::cell::RefCell;
use std::collections::HashMap;
use std::f64::consts::PI;

use spatialnav_env::observe::compass::DIRECTIONS;
use spatialnav_env::observe::observation::Observation;
use spatialnav_env::observe::observer::{Image, ObservationConfig};
use spatialnav_env::Task;

use crate::error::PolicyError;
use crate::llm::{ContentPart, ImageDetail};

use super::template::Variables;

/// The action string that ends an episode.
pub const STOP: &str = "STOP";

/// The object string of a STOP that names no object (REVERIE).
pub const NO_OBJECT: &str = "none";

/// One component of an observation as a prompt shows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Component {
    /// Its name: the variable or image that holds it, and its switch `on_<name>`.
    pub name: &'static str,
    /// Whether it is an image (shown by `{{image:…}}`) or a text (shown by `{{…}}`).
    pub image: bool,
    /// The names that show it: itself, and for the eight views also the candidates' views.
    pub shown_by: &'static [&'static str],
}

/// Every component an observation setting can give a prompt. The explored scene
/// (`scene_graph`) is not one: planners read it, a prompt has no words or picture for it.
pub const COMPONENTS: [Component; 6] = [
    Component {
        name: "spatial_map",
        image: true,
        shown_by: &["spatial_map"],
    },
    Component {
        name: "map_text",
        image: false,
        shown_by: &["map_text"],
    },
    Component {
        name: "compass",
        image: true,
        shown_by: &["compass"],
    },
    Component {
        name: "views",
        image: true,
        shown_by: &["views", "candidate_views"],
    },
    Component {
        name: "panorama_text",
        image: false,
        shown_by: &["panorama_text"],
    },
    Component {
        name: "remote_objects",
        image: false,
        shown_by: &["remote_objects"],
    },
];

/// The prefix of a component's switch (`on_compass`).
pub const SWITCH_PREFIX: &str = "on_";

/// The names of the components `config` gives, images first, as the env lists them.
pub fn components_on(config: &ObservationConfig) -> Vec<&'static str> {
    config
        .image_shapes()
        .into_iter()
        .map(|(name, _)| name)
        .chain(config.text_components())
        .collect()
}

/// The sector of a relative heading (radians, positive to the right): the name of the view
/// that faces it, as the compass image and the text panorama name them.
pub fn sector(rel_heading: f64) -> &'static str {
    DIRECTIONS[view_index(rel_heading)]
}

/// The index of the view (0 = front, turning right, 45° apart) that faces `rel_heading`.
pub fn view_index(rel_heading: f64) -> usize {
    ((rel_heading / (PI / 4.0)).round() as i64).rem_euclid(8) as usize
}

/// The visual tokens an image costs by OpenAI's published rule (see
/// [`ImageDetail::visual_tokens`], where the client's estimate of a prompt reads it too).
pub fn visual_tokens(width: u32, height: u32, detail: ImageDetail) -> u64 {
    detail.visual_tokens(width, height)
}

/// What the images of one step cost.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImageCost {
    /// PNG bytes.
    pub bytes: u64,
    /// Estimated visual tokens.
    pub tokens: u64,
}

/// The variables of one step.
pub struct StepContext<'a> {
    obs: &'a Observation,
    thoughts: &'a [Option<String>],
    detail: ImageDetail,
    /// The components the observation setting gives (their switches are on).
    on: Vec<&'static str>,
    /// Whether the map is drawn north up (`heading_up=false`), so that the prompt says how
    /// to read it.
    north_up: bool,
    /// Extra text variables (the correction's `problem`).
    extra: HashMap<&'static str, String>,
    /// Images encoded so far, by component and view, so that a correction re-sends the
    /// same bytes without encoding them again.
    encoded: RefCell<HashMap<(String, usize), Vec<u8>>>,
    failure: RefCell<Option<PolicyError>>,
    cost: RefCell<HashMap<(String, usize), ImageCost>>,
}

impl<'a> StepContext<'a> {
    /// The context of `obs`, with the thoughts the policy gave at the earlier steps.
    pub fn new(obs: &'a Observation, thoughts: &'a [Option<String>], detail: ImageDetail) -> Self {
        Self {
            obs,
            thoughts,
            detail,
            on: Vec::new(),
            north_up: false,
            extra: HashMap::new(),
            encoded: RefCell::new(HashMap::new()),
            failure: RefCell::new(None),
            cost: RefCell::new(HashMap::new()),
        }
    }

    /// Turns on the switch of every component `config` gives (none are on before), and sets
    /// `map_north_up` when its map is drawn north up.
    pub fn switches(mut self, config: &ObservationConfig) -> Self {
        self.on = components_on(config);
        self.north_up = !config.map.heading_up;
        self
    }

    /// Sets an extra text variable.
    pub fn set(&mut self, name: &'static str, value: String) {
        self.extra.insert(name, value);
    }

    /// The legal action strings: STOP, then the candidate ids.
    pub fn legal_actions(&self) -> Vec<String> {
        std::iter::once(STOP.to_string())
            .chain(self.obs.candidates.iter().map(|c| c.id.clone()))
            .collect()
    }

    /// The legal object strings of a REVERIE step (`none` first), else `None`.
    pub fn legal_objects(&self) -> Option<Vec<String>> {
        (self.obs.task == Task::Reverie).then(|| {
            std::iter::once(NO_OBJECT.to_string())
                .chain(self.obs.visible_objects.iter().map(|o| o.id.clone()))
                .collect()
        })
    }

    /// What the images rendered so far cost (each image once).
    pub fn image_cost(&self) -> ImageCost {
        self.cost
            .borrow()
            .values()
            .fold(ImageCost::default(), |a, c| ImageCost {
                bytes: a.bytes + c.bytes,
                tokens: a.tokens + c.tokens,
            })
    }

    /// The first image that could not be encoded, if any.
    pub fn take_failure(&self) -> Option<PolicyError> {
        self.failure.borrow_mut().take()
    }

    fn png(&self, component: &str, k: usize, image: &Image) -> Option<ContentPart> {
        let key = (component.to_string(), k);
        let mut encoded = self.encoded.borrow_mut();
        if !encoded.contains_key(&key) {
            match image.png() {
                Ok(bytes) => {
                    self.cost.borrow_mut().insert(
                        key.clone(),
                        ImageCost {
                            bytes: bytes.len() as u64,
                            tokens: visual_tokens(image.width, image.height, self.detail),
                        },
                    );
                    encoded.insert(key.clone(), bytes);
                }
                Err(e) => {
                    self.failure.borrow_mut().get_or_insert(PolicyError::Act {
                        instr_id: self.obs.instr_id.clone(),
                        message: format!("{component} image: {e}"),
                    });
                    return None;
                }
            }
        }
        Some(ContentPart::Image {
            png: encoded[&key].clone(),
            detail: self.detail,
        })
    }

    fn candidates(&self) -> String {
        self.obs
            .candidates
            .iter()
            .map(|c| {
                let deg = c.rel_heading.to_degrees();
                let turn = if deg.abs() < 0.5 {
                    "straight ahead".to_string()
                } else {
                    format!(
                        "{:.0}° {}",
                        deg.abs(),
                        if deg > 0.0 { "right" } else { "left" }
                    )
                };
                let elevation = c.rel_elevation.to_degrees();
                let level = if elevation.abs() < 10.0 {
                    String::new()
                } else {
                    format!(
                        ", {:.0}° {}",
                        elevation.abs(),
                        if elevation > 0.0 { "up" } else { "down" }
                    )
                };
                format!(
                    "{}. {}: {} ({turn}), {:.1} m away{level}",
                    c.slot,
                    c.id,
                    sector(c.rel_heading),
                    c.distance
                )
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn history(&self) -> String {
        self.obs
            .history
            .iter()
            .enumerate()
            .map(|(k, h)| {
                let thought = match self.thoughts.get(k).cloned().flatten() {
                    Some(t) => format!(" (you thought: {})", t.trim()),
                    None => String::new(),
                };
                format!("{}. from {} to {}{thought}", k + 1, h.place, h.chosen)
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn places(&self) -> String {
        let mut chain: Vec<&str> = self.obs.history.iter().map(|h| h.place.as_str()).collect();
        if chain.is_empty() {
            return String::new();
        }
        chain.push(&self.obs.place);
        let last = chain.len() - 1;
        chain
            .iter()
            .enumerate()
            .map(|(k, p)| match k {
                0 => format!("{p} (start)"),
                _ if k == last => format!("{p} (here)"),
                _ => p.to_string(),
            })
            .collect::<Vec<_>>()
            .join(" -> ")
    }
}

impl Variables for StepContext<'_> {
    fn text(&self, name: &str) -> Option<String> {
        let o = self.obs;
        let c = &o.components;
        Some(match name {
            "instruction" => o.instruction.clone(),
            "step" => (o.step + 1).to_string(),
            "max_steps" => o.max_steps.to_string(),
            "history" => self.history(),
            "places" => self.places(),
            "candidates" => self.candidates(),
            "legal_actions" => self.legal_actions().join(", "),
            "map_north_up" => self.north_up.then(|| "true".to_string())?,
            "map_text" => c.map_text.clone()?,
            "panorama_text" => c.panorama_text.clone()?,
            "remote_objects" => c.remote_objects.clone()?,
            "visible_objects" => o
                .visible_objects
                .iter()
                .map(|v| format!("{}: {}", v.id, v.name))
                .collect::<Vec<_>>()
                .join("\n"),
            "reverie" => (o.task == Task::Reverie).then(|| "yes".to_string())?,
            other => match other.strip_prefix(SWITCH_PREFIX) {
                Some(component) => self.on.contains(&component).then(|| "yes".to_string())?,
                None => self.extra.get(other)?.clone(),
            },
        })
    }

    fn image(&self, name: &str) -> Option<Vec<ContentPart>> {
        let c = &self.obs.components;
        match name {
            "spatial_map" => Some(vec![self.png(name, 0, c.spatial_map.as_ref()?)?]),
            "compass" => Some(vec![self.png(name, 0, c.compass.as_ref()?)?]),
            "views" => {
                // Each view after a line naming its direction, as the text panorama names them.
                let mut parts = Vec::new();
                for (k, view) in c.views.as_ref()?.iter().enumerate() {
                    parts.push(ContentPart::Text(format!("\n{}:\n", DIRECTIONS.get(k)?)));
                    parts.push(self.png("views", k, view)?);
                }
                (!parts.is_empty()).then_some(parts)
            }
            "candidate_views" => {
                let views = c.views.as_ref()?;
                let mut parts = Vec::new();
                for cand in &self.obs.candidates {
                    let k = view_index(cand.rel_heading);
                    parts.push(ContentPart::Text(format!(
                        "\nCandidate {} ({}), {}:\n",
                        cand.slot,
                        cand.id,
                        sector(cand.rel_heading)
                    )));
                    parts.push(self.png("views", k, views.get(k)?)?);
                }
                (!parts.is_empty()).then_some(parts)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sectors_turn_right_from_the_front() {
        assert_eq!(sector(0.0), "front");
        assert_eq!(sector(0.3), "front");
        assert_eq!(sector(PI / 4.0), "front-right");
        assert_eq!(sector(PI / 2.0), "right");
        assert_eq!(sector(PI), "rear");
        assert_eq!(sector(-PI / 2.0), "left");
        assert_eq!(sector(-PI / 4.0 - 0.1), "front-left");
    }
}
