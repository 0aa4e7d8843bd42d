//! Seeing a prompt without spending anything: the exact request an LLM policy would send at
//! one step of one episode, written to a folder, with no endpoint called.
//!
//! The way to the step is the shortest-path expert's (a preview has no model to choose it),
//! so the history holds places but no thoughts.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use spatialnav_env::observe::observer::{Observer, SceneSource};
use spatialnav_env::DiscreteWorld;

use crate::error::{PolicyError, Result};
use crate::llm::{ContentPart, LlmClient};

use super::{prompt_sha256, LlmPolicy, PromptTemplate, Shared};

/// The policy whose requests a preview renders: no thoughts yet, default fallback and prices.
pub(super) fn previewing(client: &Arc<LlmClient>, template: &Arc<PromptTemplate>) -> LlmPolicy {
    LlmPolicy {
        shared: Arc::new(Shared {
            client: client.clone(),
            template: template.clone(),
            fallback: Default::default(),
            prices: Default::default(),
            format: Default::default(),
        }),
        thoughts: Vec::new(),
    }
}

/// What [`write_prompt`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct PromptPreview {
    /// Every file written.
    pub files: Vec<PathBuf>,
    /// The SHA-256 of the rendered prompt, as the run records it.
    pub prompt_sha256: String,
    /// The legal actions of the step.
    pub legal_actions: Vec<String>,
    /// The template, `<policy>/<version>`.
    pub template: String,
}

/// Writes into `dir` the request `template`'s policy sends at decision `step` (0 = the
/// first) of episode `index`: `request.json` (the body exactly as sent, images as data URLs),
/// `response_format.json`, `prompt.md` (the messages as text, images as links) and
/// `image_<k>.png`. `client` gives the model and parameters; it is never called.
pub fn write_prompt(
    world: &DiscreteWorld,
    template: Arc<PromptTemplate>,
    scenes: SceneSource,
    index: usize,
    step: usize,
    client: Arc<LlmClient>,
    dir: &Path,
) -> Result<PromptPreview> {
    if index >= world.len() {
        return Err(PolicyError::Setting(format!(
            "episode {index}: the split has {} episodes (0..{})",
            world.len(),
            world.len().saturating_sub(1)
        )));
    }
    let observer = Observer::new(template.observation, scenes)?;
    let mut sim = world.start(index)?;
    for k in 0..step {
        if sim.is_done() {
            return Err(PolicyError::Setting(format!(
                "episode {index} ({}) ends after {k} decisions on the expert's path; ask for a step below {k}",
                sim.episode().instr_id
            )));
        }
        let a = sim.oracle_action();
        sim.step(&a)?;
    }
    if sim.is_done() {
        return Err(PolicyError::Setting(format!(
            "episode {index} ({}) has ended by decision {step} on the expert's path",
            sim.episode().instr_id
        )));
    }
    let obs = sim.observation(observer.observe(&sim.place())?, false);
    let policy = previewing(&client, &template);
    let request = policy.request(&obs)?;
    let io = |path: &Path, e: std::io::Error| PolicyError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let mut files = Vec::new();
    let mut write = |name: &str, bytes: &[u8]| -> Result<()> {
        let path = dir.join(name);
        std::fs::write(&path, bytes).map_err(|e| io(&path, e))?;
        files.push(path);
        Ok(())
    };
    let body = client.request_body(&request);
    write(
        "request.json",
        (serde_json::to_string_pretty(&body).expect("json") + "\n").as_bytes(),
    )?;
    let format = request.response_format.clone().unwrap_or_default();
    write(
        "response_format.json",
        (serde_json::to_string_pretty(&format).expect("json") + "\n").as_bytes(),
    )?;
    let sha = prompt_sha256(&request.messages);
    let mut text = format!(
        "# {} at decision {step} of episode {} ({})\n\ntemplate {}, prompt sha256 {sha}\n",
        template.policy,
        index,
        obs.instr_id,
        template.id()
    );
    let mut n = 0;
    for m in &request.messages {
        text.push_str(&format!("\n## {}\n\n", m.role.as_str()));
        for part in &m.content {
            match part {
                ContentPart::Text(t) => text.push_str(t),
                ContentPart::Image { png, detail } => {
                    n += 1;
                    let name = format!("image_{n}.png");
                    write(&name, png)?;
                    text.push_str(&format!(
                        "\n![image {n} ({} bytes, detail {})]({name})\n",
                        png.len(),
                        detail.as_str()
                    ));
                }
            }
        }
        text.push('\n');
    }
    write("prompt.md", text.as_bytes())?;
    let legal_actions = std::iter::once(super::STOP.to_string())
        .chain(obs.candidates.iter().map(|c| c.id.clone()))
        .collect();
    Ok(PromptPreview {
        files,
        prompt_sha256: sha,
        legal_actions,
        template: template.id(),
    })
}
