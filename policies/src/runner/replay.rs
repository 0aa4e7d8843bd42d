//! Walking a recorded episode again, to see what its agent saw: the observations of chosen
//! decisions and, for an LLM policy, the prompt it was sent.
//!
//! Design: a replay is a run of the one runner ([`RolloutWorld::run_episode`]) with a policy
//! that reads its decisions off the record ([`ReplayPolicy`]), so every family replays through
//! the very code that walked it, and the observations come from the same observer. The walk
//! is checked against the record: a decision that names no candidate, or a walk that ends
//! elsewhere, is an error (the record is not from this world). The observer may build more
//! components than the run's policy asked for (a report shows the map to a person even when
//! the policy read text); the prompt is rendered from the template, which shows only its own.
//!
//! The prompt at decision `k` is the template rendered over the observation and the thoughts
//! of decisions `0..k`, as [`crate::llm_policy::LlmPolicy`] renders it; its SHA-256 is
//! compared with the one the record holds, so a prompt shown is known to be the one sent.
//!
//! The model's reply is read from the run's response cache, when the replay is given a client
//! over it: the prompt is rendered once, and its request in each reply format from the
//! strictest (a run that fell back to a looser one asked in that) is looked up as the policy's
//! own format ladder looks it up ([`cached_reply`]), without calling the endpoint. Without the cache, the record's thought and action are what is known.
//!
//! Low-level continuous baselines walk without observations or decisions; their replay has
//! no steps.

use std::collections::BTreeSet;
use std::sync::Arc;

use spatialnav_env::observe::observation::Observation;
use spatialnav_env::observe::observer::{
    Annotation, ObservationConfig, Observer, PanoramaKind, SceneSource,
};
use spatialnav_env::Action;

use crate::error::{PolicyError, Result};
use crate::llm::{LlmClient, Message};
use crate::llm_policy::{cached_reply, prompt_sha256, step_prompt, PromptTemplate, ReplyFormat};
use crate::policy::{Decision, Needs, Policy};
use crate::runner::{RolloutWorld, StepRecord, StoredEpisode};

/// One decision seen again.
#[derive(Debug, Clone)]
pub struct ReplayedStep {
    /// The decision's index (0 = the first).
    pub step: usize,
    /// What the agent observed (with the components the replay's observer builds).
    pub observation: Observation,
    /// The prompt sent, for an LLM policy's run.
    pub prompt: Option<Vec<Message>>,
    /// The prompt's SHA-256.
    pub prompt_sha256: Option<String>,
    /// Whether that SHA-256 is the first the record holds for this decision.
    pub prompt_matches: Option<bool>,
    /// The model's reply to that prompt, from the response cache.
    pub reply: Option<String>,
}

/// A policy that takes the recorded decisions, keeping the observations of the chosen ones.
struct ReplayPolicy<'a> {
    instr_id: &'a str,
    steps: &'a [StepRecord],
    wanted: &'a BTreeSet<usize>,
    template: Option<&'a PromptTemplate>,
    cache: Option<&'a LlmClient>,
    thoughts: Vec<Option<String>>,
    seen: Vec<ReplayedStep>,
}

impl ReplayPolicy<'_> {
    fn fail(&self, step: usize, message: String) -> PolicyError {
        PolicyError::Act {
            instr_id: self.instr_id.to_string(),
            message: format!("replay, decision {step}: {message}"),
        }
    }
}

impl ReplayPolicy<'_> {
    /// The cached reply to this decision's first request, in the strictest format the cache
    /// holds one for (a run that fell back to a looser format asked in that).
    fn reply(
        &self,
        template: &PromptTemplate,
        messages: &[Message],
        schema: &serde_json::Value,
        obs: &Observation,
        client: &LlmClient,
    ) -> Result<Option<String>> {
        let cap = Some(template.max_completion_tokens);
        let found = cached_reply(client, messages, schema, cap, ReplyFormat::JsonSchema).map_err(
            |source| PolicyError::Llm {
                instr_id: self.instr_id.to_string(),
                step: obs.step,
                source,
            },
        )?;
        Ok(found.map(|(_, reply)| reply.content))
    }
}

impl Policy for ReplayPolicy<'_> {
    fn act(&mut self, obs: &Observation) -> Result<Decision> {
        let k = self.thoughts.len();
        let record = self.steps.get(k).ok_or_else(|| {
            self.fail(
                k,
                format!(
                    "the record ends after {} decisions but the episode goes on",
                    self.steps.len()
                ),
            )
        })?;
        if self.wanted.contains(&k) {
            let (prompt, sha, reply) = match self.template {
                Some(t) => {
                    let (messages, schema) = step_prompt(t, obs, &self.thoughts)?;
                    let sha = prompt_sha256(&messages);
                    let reply = match self.cache {
                        Some(client) => self.reply(t, &messages, &schema, obs, client)?,
                        None => None,
                    };
                    (Some(messages), Some(sha), reply)
                }
                None => (None, None, None),
            };
            let matches = sha
                .as_ref()
                .map(|s| record.telemetry.prompt_sha256.first() == Some(s));
            self.seen.push(ReplayedStep {
                step: k,
                observation: obs.clone(),
                prompt,
                prompt_sha256: sha,
                prompt_matches: matches,
                reply,
            });
        }
        let action = match record.action.as_str() {
            "STOP" => Action::Stop {
                object: record.object.clone(),
            },
            "STAY" => Action::Stay,
            id => obs.move_to(id).ok_or_else(|| {
                self.fail(
                    k,
                    format!(
                        "the record moves to {id}, which is not a candidate here (the record is not from this world)"
                    ),
                )
            })?,
        };
        self.thoughts.push(record.thought.clone());
        Ok(action.into())
    }
}

/// What a replay shows a person of a run observed with `run` in `scan`: the run's
/// components, plus a ground-truth spatial map and a compass image where the run had none (a
/// text panorama where the scan has no scene to draw views from: a real Matterport3D scan).
pub fn viewing_observation(
    run: ObservationConfig,
    scenes: &SceneSource,
    scan: &str,
) -> ObservationConfig {
    let mut config = run;
    if config.spatial_map == Annotation::Off {
        config.spatial_map = Annotation::GroundTruth;
    }
    if config.panorama == PanoramaKind::Off {
        config.panorama = match scenes.has_scene(scan) {
            true => PanoramaKind::Compass,
            false => PanoramaKind::Text,
        };
    }
    config
}

/// Replays episode `index` of `world` from its record, with `observer` building
/// `needs.observation`, and returns the decisions in `wanted` (indices past the record's end
/// are left out). `template` renders each one's prompt (an LLM policy's run), and `cache`,
/// a client over the run's response cache, finds the model's replies.
#[allow(clippy::too_many_arguments)]
pub fn replay_episode(
    world: &dyn RolloutWorld,
    index: usize,
    record: &StoredEpisode,
    wanted: &BTreeSet<usize>,
    observer: &Observer,
    needs: &Needs,
    template: Option<Arc<PromptTemplate>>,
    cache: Option<&LlmClient>,
) -> Result<Vec<ReplayedStep>> {
    let mut policy = ReplayPolicy {
        instr_id: &record.instr_id,
        steps: &record.steps,
        wanted,
        template: template.as_deref(),
        cache,
        thoughts: Vec::new(),
        seen: Vec::new(),
    };
    let walked = world.run_episode(index, 0, &mut policy, needs, Some(observer), &|| false)?;
    let Some((walked, _)) = walked else {
        return Ok(policy.seen);
    };
    let taken = walked.steps.len();
    // A low-level baseline walks by itself (no decisions): nothing to compare.
    if taken > 0 && taken != record.steps.len() {
        return Err(PolicyError::Act {
            instr_id: record.instr_id.clone(),
            message: format!(
                "replay: the walk took {taken} decisions, the record {} (the record is not from this world)",
                record.steps.len()
            ),
        });
    }
    Ok(policy.seen)
}
