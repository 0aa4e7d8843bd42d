//! The grounding policy's own settings, the switches a researcher ablates it with
//! (`--policy-config instruction=off target=false`).
//!
//! They are declared here once, as data ([`SETTINGS`]); the registry checks a run's values
//! against the declaration and fills in the defaults, and [`GroundingSettings::read`] turns the
//! resolved values into the typed switches the model reads. The defaults are the policy as it
//! always ran: every switch on, the fitted route model, the ground-truth scene graph
//! (`grounding-predicted` is the same policy with `scene_graph = "predicted"` by default).

use spatialnav_env::observe::observer::Annotation;

use crate::error::{PolicyError, Result};
use crate::policy::{SettingKind, SettingSpec, Settings};

use super::route_model::RouteScore;

const ON_OFF: &[&str] = &["on", "off"];

const fn term(key: &'static str, help: &'static str) -> SettingSpec {
    SettingSpec {
        key,
        kind: SettingKind::Bool { default: true },
        help,
    }
}

/// Every setting, in the order `spatialnav policies` lists them; `scene_graph`'s default is
/// the registered policy's own (see [`declared`]).
pub const SETTINGS: [SettingSpec; 11] = [
    SettingSpec {
        key: "scene_graph",
        kind: SettingKind::Choice {
            values: &["gt", "predicted"],
            default: "gt",
        },
        help: "the scene graph planned over: the ground-truth annotations, or the graph built from the pre-exploration point cloud",
    },
    SettingSpec {
        key: "instruction",
        kind: SettingKind::Choice {
            values: ON_OFF,
            default: "on",
        },
        help: "off: plan without reading the instruction (the route model's instruction-free prior over the explored graph, no evidence terms)",
    },
    SettingSpec {
        key: "route_model",
        kind: SettingKind::Choice {
            values: &["fitted", "length", "off"],
            default: "fitted",
        },
        help: "fitted: every route feature; length: only the path length against the length prior; off: no route score (all goals equal before the evidence)",
    },
    term(
        "target",
        "R2R evidence: an object seen at the goal matches where the instruction stops",
    ),
    term(
        "goal_room",
        "R2R evidence: the goal is in the room of the instruction's last sentence (or the room it stops in)",
    ),
    term(
        "landmarks",
        "R2R evidence: the landmarks named are met in order along the path",
    ),
    term(
        "counts",
        "R2R evidence: a counted landmark (\"the second door\") is passed at least that many times",
    ),
    term(
        "level",
        "R2R and REVERIE evidence: the goal is on the level named (\"the second floor\")",
    ),
    term("object", "REVERIE evidence: the goal sees the object to find"),
    term(
        "object_room",
        "REVERIE evidence: the goal is in the room the instruction names",
    ),
    term(
        "anchors",
        "REVERIE evidence: the goal also sees the other objects named (\"the picture above the bed\")",
    ),
];

/// The settings of a grounding policy whose scene graph is `scene_graph` unless a run says
/// otherwise.
pub fn declared(scene_graph: Annotation) -> Vec<SettingSpec> {
    let default = match scene_graph {
        Annotation::Predicted => "predicted",
        _ => "gt",
    };
    SETTINGS
        .iter()
        .map(|s| match s.kind {
            SettingKind::Choice { values, .. } if s.key == "scene_graph" => SettingSpec {
                kind: SettingKind::Choice { values, default },
                ..*s
            },
            _ => *s,
        })
        .collect()
}

/// Which evidence terms score the goals (each off removes exactly that term).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvidenceTerms {
    /// R2R: the stopping target seen at the goal.
    pub target: bool,
    /// R2R: the goal's room.
    pub goal_room: bool,
    /// R2R: the landmarks met in order along the path.
    pub landmarks: bool,
    /// R2R: counted landmarks passed often enough.
    pub counts: bool,
    /// R2R and REVERIE: the level named.
    pub level: bool,
    /// REVERIE: the object to find seen at the goal.
    pub object: bool,
    /// REVERIE: the room named.
    pub object_room: bool,
    /// REVERIE: the other objects named seen at the goal.
    pub anchors: bool,
}

impl Default for EvidenceTerms {
    fn default() -> Self {
        Self {
            target: true,
            goal_room: true,
            landmarks: true,
            counts: true,
            level: true,
            object: true,
            object_room: true,
            anchors: true,
        }
    }
}

/// The typed settings of one grounding agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GroundingSettings {
    /// The scene graph planned over.
    pub scene_graph: Annotation,
    /// Whether the instruction is read (false: the instruction-free prior).
    pub instruction: bool,
    /// How routes are scored.
    pub route_model: RouteScore,
    /// The evidence terms used.
    pub terms: EvidenceTerms,
}

impl Default for GroundingSettings {
    /// The policy as it always ran.
    fn default() -> Self {
        Self {
            scene_graph: Annotation::GroundTruth,
            instruction: true,
            route_model: RouteScore::Fitted,
            terms: EvidenceTerms::default(),
        }
    }
}

impl GroundingSettings {
    /// The switches from settings the registry resolved against [`SETTINGS`] (`policy` names
    /// the policy in an error, which only a map that skipped the registry can raise).
    pub fn read(policy: &str, settings: &Settings) -> Result<Self> {
        let missing = |key: &str, expected: &str| {
            PolicyError::Setting(format!(
                "{policy}: setting {key}: expected {expected}, got {}",
                settings
                    .get(key)
                    .map_or_else(|| "nothing".to_string(), ToString::to_string)
            ))
        };
        let word = |key: &str| -> Result<&str> {
            let spec = SETTINGS.iter().find(|s| s.key == key).expect("declared");
            settings
                .get(key)
                .filter(|v| spec.accepts(v))
                .and_then(|v| v.as_str())
                .ok_or_else(|| missing(key, &spec.expected()))
        };
        let flag = |key: &str| -> Result<bool> {
            settings
                .get(key)
                .and_then(serde_json::Value::as_bool)
                .ok_or_else(|| missing(key, "true or false"))
        };
        let scene_graph = match word("scene_graph")? {
            "predicted" => Annotation::Predicted,
            _ => Annotation::GroundTruth,
        };
        let route_model = match word("route_model")? {
            "length" => RouteScore::Length,
            "off" => RouteScore::Off,
            _ => RouteScore::Fitted,
        };
        Ok(Self {
            scene_graph,
            instruction: word("instruction")? == "on",
            route_model,
            terms: EvidenceTerms {
                target: flag("target")?,
                goal_room: flag("goal_room")?,
                landmarks: flag("landmarks")?,
                counts: flag("counts")?,
                level: flag("level")?,
                object: flag("object")?,
                object_room: flag("object_room")?,
                anchors: flag("anchors")?,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::resolve_settings;
    use serde_json::json;

    fn given(v: serde_json::Value) -> Settings {
        v.as_object().expect("an object").clone()
    }

    #[test]
    fn the_defaults_are_the_policy_as_it_always_ran() {
        let resolved = resolve_settings(
            "grounding",
            &declared(Annotation::GroundTruth),
            &Settings::new(),
        )
        .unwrap();
        assert_eq!(resolved.len(), SETTINGS.len());
        assert_eq!(
            GroundingSettings::read("grounding", &resolved).unwrap(),
            GroundingSettings::default()
        );
        let predicted = resolve_settings(
            "grounding-predicted",
            &declared(Annotation::Predicted),
            &Settings::new(),
        )
        .unwrap();
        assert_eq!(predicted["scene_graph"], "predicted");
    }

    #[test]
    fn each_switch_reads_as_itself() {
        let d = declared(Annotation::GroundTruth);
        let s = |v| {
            GroundingSettings::read(
                "grounding",
                &resolve_settings("grounding", &d, &given(v)).unwrap(),
            )
            .unwrap()
        };
        assert!(!s(json!({"instruction": "off"})).instruction);
        assert_eq!(
            s(json!({"route_model": "length"})).route_model,
            RouteScore::Length
        );
        assert_eq!(
            s(json!({"route_model": "off"})).route_model,
            RouteScore::Off
        );
        assert_eq!(
            s(json!({"scene_graph": "predicted"})).scene_graph,
            Annotation::Predicted
        );
        let off = s(json!({"landmarks": false, "object_room": false}));
        assert!(!off.terms.landmarks && !off.terms.object_room);
        assert!(off.terms.target && off.terms.counts && off.terms.anchors);
    }

    #[test]
    fn bad_keys_and_values_name_the_policy_the_key_and_what_was_expected() {
        let d = declared(Annotation::GroundTruth);
        let err = |v| {
            resolve_settings("grounding", &d, &given(v))
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            err(json!({"instruction": "maybe"})),
            r#"grounding: setting instruction="maybe": expected "on" or "off""#
        );
        assert_eq!(
            err(json!({"route_model": 3})),
            r#"grounding: setting route_model=3: expected "fitted", "length" or "off""#
        );
        assert_eq!(
            err(json!({"target": "no"})),
            r#"grounding: setting target="no": expected true or false"#
        );
        let unknown = err(json!({"speed": 2}));
        assert!(
            unknown.starts_with("grounding: unknown setting speed: its settings are scene_graph, instruction, route_model, target"),
            "{unknown}"
        );
        assert_eq!(
            resolve_settings("oracle", &[], &given(json!({"a": 1})))
                .unwrap_err()
                .to_string(),
            "oracle: unknown setting a: it takes no settings"
        );
    }
}
