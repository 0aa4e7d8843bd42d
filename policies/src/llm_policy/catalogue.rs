//! The prompt templates: the files under `policies/prompts/<policy>/<version>/`, compiled in,
//! or a folder of the same layout read at run time.
//!
//! Design: a policy is a template plus an observation setting. `template.json` names the
//! policy, its version, its description, the observation setting and the completion cap
//! (what a reply in the template's format needs, so that a model that does not stop cannot
//! generate to the end of its context); the three prompt files hold the text. Adding a baseline is adding a folder to [`EMBEDDED`], not writing code.
//!
//! A template shows exactly what it is given. Its user prompt has a section for every
//! component ([`COMPONENTS`]) that its observation setting gives, or it does not load; a run
//! that gives it other settings (`--observe`) goes through [`PromptTemplate::with_observation`],
//! which checks the same. Its prompts read the switches `on_<component>` (`on_spatial_map`,
//! `on_map_text`, `on_compass`, `on_views`, `on_panorama_text`, `on_remote_objects`), set by
//! the observation setting, so the system prompt describes only what is on; a switch of no
//! component is an error, not a block that never shows.

use std::path::Path;

use serde::Deserialize;
use sha2::Digest;
use spatialnav_env::observe::observation::Observation;
use spatialnav_env::observe::observer::ObservationConfig;

use crate::error::{PolicyError, Result};
use crate::llm::{ImageDetail, Message, Role};

use super::context::{components_on, StepContext, COMPONENTS, SWITCH_PREFIX};
use super::template::Template;

/// The schema of `template.json`.
pub const PROMPT_SCHEMA: &str = "spatialnav.prompt/1";

/// One embedded template folder: its path under `policies/prompts/` and its four files.
struct EmbeddedFolder {
    path: &'static str,
    manifest: &'static str,
    system: &'static str,
    user: &'static str,
    correction: &'static str,
}

macro_rules! folder {
    ($path:literal) => {
        EmbeddedFolder {
            path: $path,
            manifest: include_str!(concat!("../../prompts/", $path, "/template.json")),
            system: include_str!(concat!("../../prompts/", $path, "/system.txt")),
            user: include_str!(concat!("../../prompts/", $path, "/user.txt")),
            correction: include_str!(concat!("../../prompts/", $path, "/correction.txt")),
        }
    };
}

/// The templates compiled into the package: the newest version of each LLM policy.
const EMBEDDED: [EmbeddedFolder; 5] = [
    folder!("spatialnav/v2"),
    folder!("navgpt/v2"),
    folder!("mapgpt/v2"),
    folder!("smap-only/v2"),
    folder!("navgpt-smap/v2"),
];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    schema: String,
    policy: String,
    version: String,
    description: String,
    observation: serde_json::Value,
    #[serde(default)]
    detail: Option<String>,
    /// Read by [`checked_cap`], which names the field when it is missing or wrong.
    #[serde(default)]
    max_completion_tokens: Option<serde_json::Value>,
    system: String,
    user: String,
    correction: String,
}

/// A loaded prompt template: what an LLM policy renders and how its env observes.
#[derive(Debug, Clone, PartialEq)]
pub struct PromptTemplate {
    /// The policy's name (`spatialnav`, `navgpt`, …).
    pub policy: String,
    /// The template's version (`v2`).
    pub version: String,
    /// Where it was read from: `<policy>/<version>` for an embedded template, the folder for
    /// one read from disk. Errors about the template name it.
    pub source: String,
    /// One line on what the policy sees.
    pub description: String,
    /// The components the env builds for it.
    pub observation: ObservationConfig,
    /// How closely the model looks at the images.
    pub detail: ImageDetail,
    /// The completion cap its requests are sent with (as `max_completion_tokens` and
    /// `max_tokens`), unless the client's settings set one.
    pub max_completion_tokens: u32,
    /// The system message.
    pub system: Template,
    /// The message of each step.
    pub user: Template,
    /// The answer to an unusable reply.
    pub correction: Template,
    /// The SHA-256 of its four files (`template.json`, then the system, user and correction
    /// texts, each followed by a NUL): what a sweep records, so an edited prompt is seen.
    pub sha256: String,
}

impl PromptTemplate {
    /// The embedded templates, one per LLM policy.
    pub fn catalogue() -> Vec<PromptTemplate> {
        EMBEDDED
            .iter()
            .map(|f| {
                Self::from_texts(f.path, f.manifest, f.system, f.user, f.correction)
                    .expect("the embedded prompt templates are checked by the tests")
            })
            .collect()
    }

    /// The embedded template of a policy.
    pub fn embedded(policy: &str) -> Option<PromptTemplate> {
        Self::catalogue().into_iter().find(|t| t.policy == policy)
    }

    /// `<policy>/<version>`, as recorded with every step.
    pub fn id(&self) -> String {
        format!("{}/{}", self.policy, self.version)
    }

    /// A copy that observes with `config` instead of its own setting, after checking that
    /// its prompts show every component `config` gives.
    pub fn with_observation(&self, config: ObservationConfig) -> Result<PromptTemplate> {
        let t = PromptTemplate {
            observation: config,
            ..self.clone()
        };
        t.check_components()?;
        Ok(t)
    }

    /// The variables of a step at `obs`, with the thoughts given at the earlier steps and the
    /// switches of this template's observation setting.
    pub fn context<'a>(
        &self,
        obs: &'a Observation,
        thoughts: &'a [Option<String>],
    ) -> StepContext<'a> {
        StepContext::new(obs, thoughts, self.detail).switches(&self.observation)
    }

    /// The first round of a step: the system message (when it is not empty) and the user
    /// message, rendered over `ctx`. An image that could not be encoded is the error.
    pub fn messages(&self, ctx: &StepContext<'_>) -> Result<Vec<Message>> {
        let user = self.user.render(ctx);
        if let Some(e) = ctx.take_failure() {
            return Err(e);
        }
        let system = self.system.render_text(ctx);
        let mut messages = Vec::with_capacity(2);
        if !system.trim().is_empty() {
            messages.push(Message::system(system));
        }
        messages.push(Message {
            role: Role::User,
            content: user,
        });
        Ok(messages)
    }

    /// Every component the observation gives has a section in the user prompt, and every
    /// switch the prompts read is a component's.
    fn check_components(&self) -> Result<()> {
        let err = |message: String| PolicyError::Template {
            origin: self.source.clone(),
            message,
        };
        for prompt in [&self.system, &self.user, &self.correction] {
            for name in prompt.names() {
                let Some(component) = name.strip_prefix(SWITCH_PREFIX) else {
                    continue;
                };
                if !COMPONENTS.iter().any(|c| c.name == component) {
                    let known: Vec<String> = COMPONENTS
                        .iter()
                        .map(|c| format!("{SWITCH_PREFIX}{}", c.name))
                        .collect();
                    return Err(err(format!(
                        "{} reads the switch {name}, which is no component's: expected one of {}",
                        prompt.origin(),
                        known.join(", ")
                    )));
                }
            }
        }
        let (variables, images) = (self.user.variables(), self.user.images());
        for name in components_on(&self.observation) {
            let Some(component) = COMPONENTS.iter().find(|c| c.name == name) else {
                return Err(err(format!(
                    "the observation gives the component {name}, which no prompt can show yet"
                )));
            };
            let shown = if component.image { &images } else { &variables };
            if !component
                .shown_by
                .iter()
                .any(|s| shown.iter().any(|n| n.as_str() == *s))
            {
                let tags: Vec<String> = component
                    .shown_by
                    .iter()
                    .map(|s| {
                        if component.image {
                            format!("{{{{image:{s}}}}}")
                        } else {
                            format!("{{{{{s}}}}}")
                        }
                    })
                    .collect();
                return Err(err(format!(
                    "the observation gives the component {name}, but {} does not show it (no {}): add a section for it or turn it off",
                    self.user.origin(),
                    tags.join(" or ")
                )));
            }
        }
        Ok(())
    }

    /// Reads a template folder (`template.json` and the prompt files it names).
    pub fn load(dir: &Path) -> Result<Self> {
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read_to_string(&path).map_err(|e| PolicyError::Template {
                origin: path.display().to_string(),
                message: e.to_string(),
            })
        };
        let manifest_text = read("template.json")?;
        let manifest: Manifest = parse_manifest(
            &dir.join("template.json").display().to_string(),
            &manifest_text,
        )?;
        let origin = dir.display().to_string();
        Self::from_texts(
            &origin,
            &manifest_text,
            &read(&manifest.system)?,
            &read(&manifest.user)?,
            &read(&manifest.correction)?,
        )
    }

    fn from_texts(
        origin: &str,
        manifest: &str,
        system: &str,
        user: &str,
        correction: &str,
    ) -> Result<Self> {
        let m = parse_manifest(&format!("{origin}/template.json"), manifest)?;
        let err = |message: String| PolicyError::Template {
            origin: format!("{origin}/template.json"),
            message,
        };
        if m.schema != PROMPT_SCHEMA {
            return Err(err(format!(
                "schema {:?}: expected {PROMPT_SCHEMA:?}",
                m.schema
            )));
        }
        let observation = ObservationConfig::from_settings(&m.observation)
            .map_err(|e| err(format!("observation: {e}")))?;
        let detail = ImageDetail::from_setting(m.detail.as_deref()).map_err(err)?;
        let max_completion_tokens = checked_cap(m.max_completion_tokens.as_ref()).map_err(err)?;
        let mut digest = sha2::Sha256::new();
        for text in [manifest, system, user, correction] {
            digest.update(text.as_bytes());
            digest.update([0u8]);
        }
        let template = Self {
            sha256: format!("{:x}", digest.finalize()),
            system: Template::parse(system, &format!("{origin}/{}", m.system))?,
            user: Template::parse(user, &format!("{origin}/{}", m.user))?,
            correction: Template::parse(correction, &format!("{origin}/{}", m.correction))?,
            policy: m.policy,
            version: m.version,
            source: origin.to_string(),
            description: m.description,
            observation,
            detail,
            max_completion_tokens,
        };
        template.check_components()?;
        Ok(template)
    }
}

/// A template's `max_completion_tokens`: a whole number of at least 1.
pub(crate) fn checked_cap(cap: Option<&serde_json::Value>) -> std::result::Result<u32, String> {
    let expected = "expected the completion cap, a whole number of tokens of at least 1 (e.g. 256)";
    match cap {
        None => Err(format!("max_completion_tokens is missing: {expected}")),
        Some(v) => v
            .as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .filter(|&n| n >= 1)
            .ok_or_else(|| format!("max_completion_tokens {v}: {expected}")),
    }
}

fn parse_manifest(origin: &str, text: &str) -> Result<Manifest> {
    serde_json::from_str(text).map_err(|e| PolicyError::Template {
        origin: origin.to_string(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_catalogue_loads_and_its_folders_match_their_manifests() {
        let all = PromptTemplate::catalogue();
        let names: Vec<&str> = all.iter().map(|t| t.policy.as_str()).collect();
        assert_eq!(
            names,
            ["spatialnav", "navgpt", "mapgpt", "smap-only", "navgpt-smap"]
        );
        for (t, f) in all.iter().zip(EMBEDDED.iter()) {
            assert_eq!(f.path, t.id(), "the folder is <policy>/<version>");
            assert_eq!(t.source, t.id(), "an embedded template is named by its id");
            assert!(
                t.user.names().contains(&"legal_actions".to_string()),
                "{}",
                t.id()
            );
        }
        let full = PromptTemplate::embedded("spatialnav").unwrap();
        assert_eq!(full.observation, ObservationConfig::spatialnav());
        // A reply is a thought of one or two sentences and an id: a few hundred tokens.
        assert!(all
            .iter()
            .all(|t| (64..=512).contains(&t.max_completion_tokens)));
    }

    #[test]
    fn a_folder_on_disk_and_its_errors() {
        let dir = std::env::temp_dir().join(format!("spatialnav-prompt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = &EMBEDDED[0];
        std::fs::write(
            dir.join("template.json"),
            f.manifest.replace("\"v2\"", "\"v9\""),
        )
        .unwrap();
        std::fs::write(dir.join("system.txt"), f.system).unwrap();
        std::fs::write(dir.join("user.txt"), "{{#candidates}} unclosed").unwrap();
        std::fs::write(dir.join("correction.txt"), f.correction).unwrap();
        let e = PromptTemplate::load(&dir).unwrap_err().to_string();
        assert!(e.contains("user.txt") && e.contains("never closed"), "{e}");
        std::fs::write(dir.join("user.txt"), f.user).unwrap();
        let loaded = PromptTemplate::load(&dir).unwrap();
        assert_eq!(loaded.id(), "spatialnav/v9");
        assert_eq!(
            loaded.source,
            dir.display().to_string(),
            "named by its folder"
        );
        std::fs::write(
            dir.join("template.json"),
            f.manifest.replace(
                "\"spatialnav\",\n  \"detail\"",
                "\"everything\",\n  \"detail\"",
            ),
        )
        .unwrap();
        let e = PromptTemplate::load(&dir).unwrap_err().to_string();
        assert!(
            e.contains("template.json") && e.contains("observation"),
            "{e}"
        );
        for (cap, expected) in [
            ("0", "max_completion_tokens 0: expected the completion cap"),
            ("\"many\"", "max_completion_tokens \"many\""),
        ] {
            std::fs::write(
                dir.join("template.json"),
                f.manifest.replace(
                    "\"max_completion_tokens\": 256",
                    &format!("\"max_completion_tokens\": {cap}"),
                ),
            )
            .unwrap();
            let e = PromptTemplate::load(&dir).unwrap_err().to_string();
            assert!(e.contains("template.json") && e.contains(expected), "{e}");
        }
        std::fs::remove_file(dir.join("system.txt")).unwrap();
        std::fs::write(dir.join("template.json"), f.manifest).unwrap();
        let e = PromptTemplate::load(&dir).unwrap_err().to_string();
        assert!(e.contains("system.txt"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
