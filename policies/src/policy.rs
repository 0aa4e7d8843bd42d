//! The `Policy` trait, the decision it returns, and the registry of policies by name.
//!
//! Design: a policy sees an [`Observation`], never the simulator, and says what it needs
//! ([`Needs`]): which scene-graph components the runner's observer builds for it, and whether
//! it reads the goal (only the oracle does). The registry maps a name to a builder that turns
//! a [`PolicySetup`] (the shared LLM client, the fallback rule) into an [`Agent`]: the needs
//! plus a factory that makes one policy instance per episode, so that concurrent episodes
//! never share one.
//!
//! A policy's own settings (the ablation switches of `grounding`) are declared as data beside
//! its builder ([`SettingSpec`]: key, allowed values or type, default, help). The registry
//! checks what a run gives against the declaration and fills in the defaults before the
//! builder reads them, so an unknown key or a bad value fails in one place, naming the policy,
//! the key and what was expected; the resolved settings travel with the [`Agent`] into the
//! run's identity.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use spatialnav_env::observe::observation::Observation;
use spatialnav_env::observe::observer::{Annotation, ObservationConfig};
use spatialnav_env::Action;

use crate::baselines::{ForwardPolicy, OraclePolicy, RandomPolicy, StopPolicy};
use crate::error::{PolicyError, Result};
use crate::llm::{LlmClient, PriceTable};
use crate::llm_policy::{Fallback, LlmPolicy, PromptTemplate};

/// What one decision cost and what went wrong on the way (all zero for a policy that asks no
/// model).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Requests sent to the endpoint (cache hits not counted).
    #[serde(default)]
    pub requests: u32,
    /// Replies read from the response cache.
    #[serde(default)]
    pub cache_hits: u32,
    /// Retries after timeouts, 429 and 5xx.
    #[serde(default)]
    pub retries: u32,
    /// Prompt tokens, as the endpoint counted them (a cached reply keeps its original count).
    #[serde(default)]
    pub prompt_tokens: u64,
    /// Completion tokens.
    #[serde(default)]
    pub completion_tokens: u64,
    /// The cost in US dollars by the price table (0 for a model the table does not know).
    #[serde(default)]
    pub cost_usd: f64,
    /// Seconds spent waiting for replies.
    #[serde(default)]
    pub latency_s: f64,
    /// What went wrong and how it was handled (`"parse"`, `"invalid_id"`, `"refusal"`,
    /// `"request_failed"`, `"fallback:stop"`, …).
    #[serde(default)]
    pub faults: Vec<String>,
    /// The SHA-256 of every prompt rendered for this decision (a corrected reply adds one).
    #[serde(default)]
    pub prompt_sha256: Vec<String>,
    /// The prompt template, `<policy>/<version>`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub template: Option<String>,
    /// PNG bytes of the images sent.
    #[serde(default)]
    pub image_bytes: u64,
    /// An estimate of the visual tokens those images cost.
    #[serde(default)]
    pub visual_tokens: u64,
}

impl Telemetry {
    /// Adds another decision's telemetry to this one (the template is kept).
    pub fn add(&mut self, other: &Telemetry) {
        self.requests += other.requests;
        self.cache_hits += other.cache_hits;
        self.retries += other.retries;
        self.prompt_tokens += other.prompt_tokens;
        self.completion_tokens += other.completion_tokens;
        self.cost_usd += other.cost_usd;
        self.latency_s += other.latency_s;
        self.faults.extend(other.faults.iter().cloned());
        self.prompt_sha256
            .extend(other.prompt_sha256.iter().cloned());
        self.image_bytes += other.image_bytes;
        self.visual_tokens += other.visual_tokens;
        if self.template.is_none() {
            self.template.clone_from(&other.template);
        }
    }
}

/// What a policy decided at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The action (for REVERIE, STOP names the object).
    pub action: Action,
    /// The policy's reasoning, when it gave one.
    pub thought: Option<String>,
    /// Tokens, latency and faults.
    pub telemetry: Telemetry,
}

impl From<Action> for Decision {
    fn from(action: Action) -> Self {
        Self {
            action,
            thought: None,
            telemetry: Telemetry::default(),
        }
    }
}

/// A navigation agent: told when an episode starts, then asked for one decision per step.
pub trait Policy: Send {
    /// A new episode starts; `observation` is its first step.
    fn reset(&mut self, observation: &Observation) -> Result<()> {
        let _ = observation;
        Ok(())
    }

    /// The decision at this step.
    fn act(&mut self, observation: &Observation) -> Result<Decision>;
}

/// What a policy needs the runner to put in its observations.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Needs {
    /// The scene-graph components to build (all off: none are built).
    pub observation: ObservationConfig,
    /// Whether the policy reads the goal ([`Observation::privileged`]); only the oracle does.
    pub privileged: bool,
}

/// Makes the policy of one episode from a seed (derived from the rollout seed and the
/// episode, so that results do not depend on which worker runs which episode).
pub type PolicyFactory = Arc<dyn Fn(u64) -> Result<Box<dyn Policy>> + Send + Sync>;

/// A policy ready to run: its name, its needs and its per-episode factory.
#[derive(Clone)]
pub struct Agent {
    /// The policy's name.
    pub name: String,
    /// What its observations must hold.
    pub needs: Needs,
    /// Its settings, every declared key resolved (empty for a policy that declares none).
    pub settings: Settings,
    /// Makes one instance per episode.
    pub factory: PolicyFactory,
}

impl std::fmt::Debug for Agent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Agent")
            .field("name", &self.name)
            .field("needs", &self.needs)
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

impl Agent {
    /// An agent from a name, its needs and a factory.
    pub fn new(
        name: impl Into<String>,
        needs: Needs,
        factory: impl Fn(u64) -> Result<Box<dyn Policy>> + Send + Sync + 'static,
    ) -> Self {
        Self {
            name: name.into(),
            needs,
            settings: Settings::new(),
            factory: Arc::new(factory),
        }
    }

    /// Makes the policy of one episode.
    pub fn make(&self, seed: u64) -> Result<Box<dyn Policy>> {
        (self.factory)(seed)
    }
}

/// What the builders share: the LLM client (one per run, so that its bound on requests in
/// flight, its cache and its counters cover every episode) and what an LLM policy does when a
/// reply stays unusable.
#[derive(Debug, Clone, Default)]
pub struct PolicySetup {
    /// The client of the LLM policies; they refuse to build without one.
    pub llm: Option<Arc<LlmClient>>,
    /// The action taken when a reply stays unusable after its correction.
    pub fallback: Fallback,
    /// What the models' tokens cost.
    pub prices: PriceTable,
    /// A prompt template folder that replaces an LLM policy's embedded template (a
    /// researcher's edited prompt); its `template.json` gives the version recorded.
    pub template_dir: Option<std::path::PathBuf>,
    /// The observation setting that replaces what a policy declares (a run's `--observe`);
    /// an LLM policy's template must show every component it gives, or the policy does not
    /// build.
    pub observation: Option<ObservationConfig>,
    /// The policy's own settings (`--policy-config`); the registry checks them against what
    /// the policy declares and fills in the defaults before its builder reads them.
    pub settings: Settings,
}

/// A policy's settings by key, as JSON values.
pub type Settings = serde_json::Map<String, serde_json::Value>;

/// What values a declared setting takes, with its default.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SettingKind {
    /// One of these words.
    Choice {
        /// The allowed values.
        values: &'static [&'static str],
        /// The default, one of `values`.
        default: &'static str,
    },
    /// `true` or `false`.
    Bool {
        /// The default.
        default: bool,
    },
}

/// One setting a policy declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SettingSpec {
    /// The key (`--policy-config KEY=VALUE`).
    pub key: &'static str,
    /// What it takes, and its default.
    pub kind: SettingKind,
    /// One line on what it does.
    pub help: &'static str,
}

impl SettingSpec {
    /// The default as a JSON value.
    pub fn default_value(&self) -> serde_json::Value {
        match self.kind {
            SettingKind::Choice { default, .. } => default.into(),
            SettingKind::Bool { default } => default.into(),
        }
    }

    /// What the setting expects, in words (`"on" or "off"`, `true or false`).
    pub fn expected(&self) -> String {
        match self.kind {
            SettingKind::Choice { values, .. } => {
                let quoted: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
                match quoted.split_last() {
                    Some((last, [])) => last.clone(),
                    Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
                    None => "nothing".into(),
                }
            }
            SettingKind::Bool { .. } => "true or false".into(),
        }
    }

    /// Whether `value` is one this setting takes.
    pub fn accepts(&self, value: &serde_json::Value) -> bool {
        match self.kind {
            SettingKind::Choice { values, .. } => {
                value.as_str().is_some_and(|v| values.contains(&v))
            }
            SettingKind::Bool { .. } => value.is_boolean(),
        }
    }
}

/// The settings of `policy` from what a run gave: every declared key, `given`'s value where it
/// gave one, else the default. An undeclared key or a value the declaration does not allow
/// fails, naming the policy, the key and what was expected.
pub fn resolve_settings(
    policy: &str,
    declared: &[SettingSpec],
    given: &Settings,
) -> Result<Settings> {
    for (key, value) in given {
        let Some(spec) = declared.iter().find(|s| s.key == key) else {
            let takes = if declared.is_empty() {
                "it takes no settings".to_string()
            } else {
                let keys: Vec<&str> = declared.iter().map(|s| s.key).collect();
                format!("its settings are {}", keys.join(", "))
            };
            return Err(PolicyError::Setting(format!(
                "{policy}: unknown setting {key}: {takes}"
            )));
        };
        if !spec.accepts(value) {
            return Err(PolicyError::Setting(format!(
                "{policy}: setting {key}={value}: expected {}",
                spec.expected()
            )));
        }
    }
    Ok(declared
        .iter()
        .map(|s| {
            let value = given
                .get(s.key)
                .cloned()
                .unwrap_or_else(|| s.default_value());
            (s.key.to_string(), value)
        })
        .collect())
}

type Builder = Box<dyn Fn(&PolicySetup) -> Result<Agent> + Send + Sync>;

/// One registered policy.
struct Entry {
    description: String,
    needs_llm: bool,
    /// The settings it declares (none for most).
    settings: Vec<SettingSpec>,
    /// The observation it sees unless a run says otherwise.
    observation: ObservationConfig,
    build: Builder,
}

/// Policies by name.
pub struct PolicyRegistry {
    entries: BTreeMap<String, Entry>,
}

impl Default for PolicyRegistry {
    /// The baselines and the LLM policies of the prompt catalogue.
    fn default() -> Self {
        let mut r = Self {
            entries: BTreeMap::new(),
        };
        let plain = Needs::default();
        r.register_simple(
            "random",
            "a uniformly random candidate, never STOP before the step limit",
            plain,
            |seed| Box::new(RandomPolicy::new(seed)),
        );
        r.register_simple(
            "forward",
            "the candidate closest to the current heading; STOP when none is within 90°",
            plain,
            |_| Box::new(ForwardPolicy),
        );
        r.register_simple(
            "oracle",
            "the shortest path to the nearest goal, grounding the target object (reads the goal)",
            Needs {
                privileged: true,
                ..plain
            },
            |_| Box::new(OraclePolicy),
        );
        r.register_simple("stop", "STOP at the start", plain, |_| Box::new(StopPolicy));
        for (name, description, scene_graph) in [
            (
                "grounding",
                "offline language grounding: plans the route over the explored scene graph (no LLM)",
                Annotation::GroundTruth,
            ),
            (
                "grounding-predicted",
                "grounding over the scene graph built from the pre-exploration point cloud",
                Annotation::Predicted,
            ),
        ] {
            let owned = name.to_string();
            r.entries.insert(
                name.to_string(),
                Entry {
                    description: description.to_string(),
                    needs_llm: false,
                    settings: crate::grounding::settings::declared(scene_graph),
                    observation: crate::grounding::needs(scene_graph).observation,
                    build: Box::new(move |setup: &PolicySetup| {
                        crate::grounding::agent(&owned, &setup.settings)
                    }),
                },
            );
        }
        for template in PromptTemplate::catalogue() {
            let template = Arc::new(template);
            let name = template.policy.clone();
            let name_for_agent = name.clone();
            let description = template.description.clone();
            r.entries.insert(
                name.clone(),
                Entry {
                    description,
                    needs_llm: true,
                    settings: Vec::new(),
                    observation: template.observation,
                    build: Box::new(move |setup: &PolicySetup| {
                        let template = match &setup.template_dir {
                            Some(dir) => Arc::new(PromptTemplate::load(dir)?),
                            None => template.clone(),
                        };
                        let mut agent = LlmPolicy::agent(template, setup)?;
                        // The run keeps the registered name, whatever the folder calls itself.
                        agent.name.clone_from(&name_for_agent);
                        Ok(agent)
                    }),
                },
            );
        }
        r
    }
}

impl std::fmt::Debug for PolicyRegistry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.entries.keys()).finish()
    }
}

impl PolicyRegistry {
    /// Adds (or replaces) a policy that needs nothing but a seed.
    pub fn register_simple(
        &mut self,
        name: &str,
        description: &str,
        needs: Needs,
        make: impl Fn(u64) -> Box<dyn Policy> + Send + Sync + 'static,
    ) {
        let make = Arc::new(make);
        let owned = name.to_string();
        self.entries.insert(
            name.to_string(),
            Entry {
                description: description.to_string(),
                needs_llm: false,
                settings: Vec::new(),
                observation: needs.observation,
                build: Box::new(move |_| {
                    let make = make.clone();
                    Ok(Agent::new(owned.clone(), needs, move |seed| Ok(make(seed))))
                }),
            },
        );
    }

    /// The registered names with their descriptions, sorted by name.
    pub fn names(&self) -> Vec<(&str, &str)> {
        self.entries
            .iter()
            .map(|(k, e)| (k.as_str(), e.description.as_str()))
            .collect()
    }

    /// Whether a policy talks to an LLM endpoint.
    pub fn needs_llm(&self, name: &str) -> Result<bool> {
        Ok(self.entry(name)?.needs_llm)
    }

    /// The observation a policy declares (its template's setting for an LLM policy): what it
    /// sees unless a run's settings replace it.
    pub fn observation(&self, name: &str) -> Result<ObservationConfig> {
        Ok(self.entry(name)?.observation)
    }

    /// The observation a policy declares under its `settings` (`grounding`'s `scene_graph`
    /// decides which graph it sees); the settings are checked as [`PolicyRegistry::build`]
    /// checks them.
    pub fn observation_with(&self, name: &str, settings: &Settings) -> Result<ObservationConfig> {
        let entry = self.entry(name)?;
        if entry.needs_llm || settings.is_empty() {
            resolve_settings(name, &entry.settings, settings)?;
            return Ok(entry.observation);
        }
        // What the builder makes of the settings is the one answer: ask it.
        let setup = PolicySetup {
            settings: settings.clone(),
            ..PolicySetup::default()
        };
        Ok(self.build(name, &setup)?.needs.observation)
    }

    /// The settings a policy declares, in order (empty for most policies).
    pub fn settings(&self, name: &str) -> Result<&[SettingSpec]> {
        Ok(&self.entry(name)?.settings)
    }

    /// A policy's settings from what a run gave, every declared key resolved (see
    /// [`resolve_settings`]).
    pub fn resolve_settings(&self, name: &str, given: &Settings) -> Result<Settings> {
        resolve_settings(name, &self.entry(name)?.settings, given)
    }

    fn entry(&self, name: &str) -> Result<&Entry> {
        self.entries
            .get(name)
            .ok_or_else(|| PolicyError::UnknownPolicy {
                name: name.to_string(),
                known: self.entries.keys().cloned().collect::<Vec<_>>().join(", "),
            })
    }

    /// The agent of a policy, built with `setup` (its settings checked and resolved first).
    pub fn build(&self, name: &str, setup: &PolicySetup) -> Result<Agent> {
        let entry = self.entry(name)?;
        let settings = resolve_settings(name, &entry.settings, &setup.settings)?;
        let setup = PolicySetup {
            settings: settings.clone(),
            ..setup.clone()
        };
        let mut agent = (entry.build)(&setup)?;
        agent.settings = settings;
        Ok(agent)
    }
}
