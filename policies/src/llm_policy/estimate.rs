//! What an LLM run is expected to send, estimated before it runs (a sweep's `--dry-run`), on
//! any env family.
//!
//! Design: both parts run through the one runner, so the graph and continuous space are
//! estimated alike. The decisions are the oracle's: it walks every episode (the graph's
//! shortest path, or the waypoints nearest the goal), and an agent that follows the
//! instruction takes about as many. The prompt is real: a policy that renders its first request
//! (the template, the observation it shows, images counted by the provider's tile rule) and then
//! stops walks a few of the episodes. One request per decision; a correction or a wandering
//! agent costs more, and later prompts carry a longer history, so the estimate leans low there.
//! Completion tokens are counted at the request's cap, an upper bound.

use std::sync::{Arc, Mutex};

use spatialnav_env::observe::observation::Observation;
use spatialnav_env::Action;

use crate::error::Result;
use crate::llm::{ContentPart, LlmClient, PriceTable, Usage};
use crate::policy::{Agent, Decision, Needs, Policy, PolicyRegistry, PolicySetup};
use crate::runner::{rollout, RolloutConfig, RolloutWorld, StopSignal};

use super::preview::previewing;
use super::{LlmPolicy, PromptTemplate};

/// At most this many episodes have their first prompt rendered: spread over the sample, they
/// tell the prompt's size as well as all of them would.
pub const ESTIMATE_RENDERS: usize = 8;

/// What a run of an LLM policy over some episodes is expected to send (see the module note).
#[derive(Debug, Clone, PartialEq)]
pub struct RunEstimate {
    /// Episodes in the run.
    pub episodes: usize,
    /// Expected decisions over all episodes: the oracle's.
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

/// One rendered first prompt: tokens, of which visual, image bytes and the completion cap.
type Rendered = (u64, u64, u64, u64);

/// Renders its first request, then stops the episode.
struct FirstPrompt {
    policy: LlmPolicy,
    rendered: Arc<Mutex<Vec<Rendered>>>,
}

impl Policy for FirstPrompt {
    fn act(&mut self, obs: &Observation) -> Result<Decision> {
        let request = self.policy.request(obs)?;
        let bytes = request
            .messages
            .iter()
            .flat_map(|m| &m.content)
            .map(|part| match part {
                ContentPart::Image { png, .. } => png.len() as u64,
                ContentPart::Text(_) => 0,
            })
            .sum();
        let (completion, legacy) = self.policy.shared.client.config().caps(&request);
        let cap = u64::from(completion.or(legacy).unwrap_or(0));
        self.rendered
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((
                request.estimated_prompt_tokens(),
                request.estimated_image_tokens(),
                bytes,
                cap,
            ));
        Ok(Action::Stop { object: None }.into())
    }
}

/// [`RunEstimate`] of `template`'s policy over the episodes `ids` of `world` (nothing is sent);
/// `config` gives the scenes and how many episodes the oracle walks at once.
pub fn estimate_run(
    world: &dyn RolloutWorld,
    template: Arc<PromptTemplate>,
    ids: &[String],
    client: Arc<LlmClient>,
    prices: &PriceTable,
    config: &RolloutConfig,
) -> Result<RunEstimate> {
    let all = RolloutConfig {
        subset: Some(ids.to_vec()),
        episodes: None,
        progress: false,
        ..config.clone()
    };
    let oracle = PolicyRegistry::default().build("oracle", &PolicySetup::default())?;
    let walked = rollout(world, &oracle, &all, &|_| {}, &StopSignal::default())?;
    let decisions: usize = walked.records.iter().map(|r| r.steps.len().max(1)).sum();
    let renders = ids.len().min(ESTIMATE_RENDERS);
    let chosen: Vec<String> = (0..renders)
        .map(|k| ids[k * ids.len() / renders].clone())
        .collect();
    let model = client.config().model.clone();
    let rendered: Arc<Mutex<Vec<Rendered>>> = Arc::default();
    let (sink, shown) = (rendered.clone(), template.clone());
    let renderer = Agent::new(
        "estimate",
        Needs {
            observation: template.observation,
            privileged: false,
        },
        move |_| {
            Ok(Box::new(FirstPrompt {
                policy: previewing(&client, &shown),
                rendered: sink.clone(),
            }))
        },
    );
    let first = RolloutConfig {
        subset: Some(chosen),
        ..all
    };
    rollout(world, &renderer, &first, &|_| {}, &StopSignal::default())?;
    let rendered = rendered.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let n = rendered.len();
    let mean = |pick: fn(&Rendered) -> u64| {
        if n == 0 {
            0.0
        } else {
            rendered.iter().map(pick).sum::<u64>() as f64 / n as f64
        }
    };
    let usage = Usage {
        prompt_tokens: (mean(|r| r.0) * decisions as f64).round() as u64,
        completion_tokens: (mean(|r| r.3) * decisions as f64).round() as u64,
    };
    Ok(RunEstimate {
        episodes: ids.len(),
        decisions,
        requests: decisions,
        prompt_tokens_per_request: mean(|r| r.0),
        visual_tokens_per_request: mean(|r| r.1),
        image_bytes_per_request: mean(|r| r.2),
        prompt_tokens: usage.prompt_tokens,
        completion_tokens: usage.completion_tokens,
        cost_usd: prices.cost_usd(&model, usage),
    })
}
