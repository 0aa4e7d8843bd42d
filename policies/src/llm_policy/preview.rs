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
use crate::llm::{ContentPart, LlmClient, PriceTable, Usage};

use super::{prompt_sha256, LlmPolicy, PromptTemplate, Shared};

/// The policy whose requests a preview renders: no thoughts yet, default fallback and prices.
fn previewing(client: &Arc<LlmClient>, template: &Arc<PromptTemplate>) -> LlmPolicy {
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

/// At most this many episodes have their first prompt rendered for an estimate: spread over
/// the sample, they tell the prompt's size as well as all of them would.
const ESTIMATE_RENDERS: usize = 8;

/// What a run of an LLM policy over some episodes is expected to send, estimated before it
/// runs (a sweep's `--dry-run`).
///
/// An episode is expected to take as many decisions as its reference path has viewpoints (each
/// move of the path, then STOP), capped by the step limit: what an agent that follows the
/// instruction takes. One request per decision; a correction or a wandering agent costs
/// more. The prompt tokens of a decision are those of real rendered first prompts
/// ([`ChatRequest::estimated_prompt_tokens`](crate::llm::ChatRequest::estimated_prompt_tokens):
/// text characters / 4, images by the provider's tile rule); later prompts carry a longer
/// history, so the estimate leans low there. Completion tokens are counted at the request's cap,
/// an upper bound.
#[derive(Debug, Clone, PartialEq)]
pub struct RunEstimate {
    /// Episodes in the run.
    pub episodes: usize,
    /// Expected decisions over all episodes.
    pub decisions: usize,
    /// Expected requests.
    pub requests: usize,
    /// The mean prompt tokens of the rendered first prompts.
    pub prompt_tokens_per_request: f64,
    /// Of which the images' tokens.
    pub visual_tokens_per_request: f64,
    /// The mean image bytes of a rendered first prompt.
    pub image_bytes_per_request: f64,
    /// Expected prompt tokens over the run.
    pub prompt_tokens: u64,
    /// Completion tokens at the cap, over the run.
    pub completion_tokens: u64,
    /// What those tokens cost at the client's model's price, when the model has one.
    pub cost_usd: Option<f64>,
}

/// [`RunEstimate`] of `template`'s policy over episodes `indices` of `world`, rendering the
/// first prompt of up to [`ESTIMATE_RENDERS`] of them (nothing is sent).
pub fn estimate_run(
    world: &DiscreteWorld,
    template: Arc<PromptTemplate>,
    scenes: SceneSource,
    indices: &[usize],
    client: Arc<LlmClient>,
    prices: &PriceTable,
) -> Result<RunEstimate> {
    let max_steps = world.config().max_steps;
    let episodes = world.episodes();
    let mut decisions = 0;
    for &i in indices {
        let e = episodes.get(i).ok_or_else(|| {
            PolicyError::Setting(format!("episode {i}: the split has {}", episodes.len()))
        })?;
        decisions += e.path.len().clamp(1, max_steps);
    }
    let observer = Observer::new(template.observation, scenes)?;
    let policy = previewing(&client, &template);
    let renders = indices.len().min(ESTIMATE_RENDERS);
    let (mut tokens, mut visual, mut bytes, mut cap) = (0u64, 0u64, 0u64, 0u64);
    for k in 0..renders {
        let index = indices[k * indices.len() / renders];
        let sim = world.start(index)?;
        let obs = sim.observation(observer.observe(&sim.place())?, false);
        let request = policy.request(&obs)?;
        tokens += request.estimated_prompt_tokens();
        for part in request.messages.iter().flat_map(|m| &m.content) {
            if let ContentPart::Image { png, .. } = part {
                bytes += png.len() as u64;
            }
        }
        visual += request.estimated_image_tokens();
        let (completion, legacy) = client.config().caps(&request);
        cap += u64::from(completion.or(legacy).unwrap_or(0));
    }
    let per = |x: u64| {
        if renders == 0 {
            0.0
        } else {
            x as f64 / renders as f64
        }
    };
    let usage = Usage {
        prompt_tokens: (per(tokens) * decisions as f64).round() as u64,
        completion_tokens: (per(cap) * decisions as f64).round() as u64,
    };
    Ok(RunEstimate {
        episodes: indices.len(),
        decisions,
        requests: decisions,
        prompt_tokens_per_request: per(tokens),
        visual_tokens_per_request: per(visual),
        image_bytes_per_request: per(bytes),
        prompt_tokens: usage.prompt_tokens,
        completion_tokens: usage.completion_tokens,
        cost_usd: prices.cost_usd(&client.config().model, usage),
    })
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
