//! The LLM policies: one engine, driven by a prompt template and an observation setting.
//!
//! Design: each step renders the template over the observation ([`context`]), asks the
//! model through the run's one [`LlmClient`] for a reply in the fixed contract ([`reply`]),
//! and turns the reply into a decision. The stages are separate so that each can be replaced:
//! a new baseline is a template folder ([`catalogue`]), a new prompt language would be a new
//! [`template`]. A reply that cannot be used is answered once with the legal actions
//! (`correction.txt`); after that the configured [`Fallback`] is taken and recorded as a
//! fault, so that a run never crashes on a model's answer and never turns one silently into
//! STOP. A reply cut by the template's completion cap is such an unusable reply (`truncated`),
//! corrected once like the others: the correction asks for the short answer the format
//! needs. A reply to a prompt the server partly dropped is used, and recorded as the fault
//! `prompt_dropped` (the client warns once). A server that refuses `json_schema` moves the whole run to the next looser
//! [`ReplyFormat`], once.

pub mod catalogue;
pub mod context;
pub mod estimate;
pub mod preview;
pub mod reply;
pub mod template;

use std::sync::Arc;

use sha2::{Digest, Sha256};
use spatialnav_env::observe::observation::Observation;
use spatialnav_env::Action;

use crate::error::{PolicyError, Result};
use crate::llm::canonical_json;
use crate::llm::{ChatReply, ChatRequest, LlmClient, LlmError, Message, PriceTable, Role};
use crate::policy::{Agent, Decision, Needs, Policy, PolicySetup, Telemetry};

pub use catalogue::PromptTemplate;
pub use context::{StepContext, NO_OBJECT, STOP};
pub use reply::{
    cached_reply, decision_schema, read_chat_reply, read_reply, Choice, FormatLadder, Problem,
    ReplyFormat,
};

/// What an LLM policy does when a reply stays unusable after its correction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Fallback {
    /// Move to the candidate nearest the current heading (STOP when there is none): the
    /// episode goes on, as a forward-walking agent would.
    #[default]
    NearestHeading,
    /// End the episode.
    Stop,
}

impl Fallback {
    /// `"nearest-heading"` or `"stop"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "nearest-heading" | "nearest_heading" => Ok(Self::NearestHeading),
            "stop" | "STOP" => Ok(Self::Stop),
            other => Err(PolicyError::Setting(format!(
                "fallback {other:?}: expected nearest-heading or stop"
            ))),
        }
    }

    /// The name [`Self::parse`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Self::NearestHeading => "nearest-heading",
            Self::Stop => "stop",
        }
    }

    fn action(self, obs: &Observation) -> Action {
        match (self, obs.nearest_heading()) {
            (Self::NearestHeading, Some(k)) => Action::Move(k),
            _ => Action::Stop { object: None },
        }
    }
}

/// What every episode of one run shares: the client, the template, the fallback, the price
/// table and the reply format the endpoint accepts.
#[derive(Debug)]
struct Shared {
    client: Arc<LlmClient>,
    template: Arc<PromptTemplate>,
    fallback: Fallback,
    prices: PriceTable,
    /// The reply format the endpoint accepts.
    format: FormatLadder,
}

/// An LLM policy: one episode's instance, with its memory of its own thoughts.
#[derive(Debug)]
pub struct LlmPolicy {
    shared: Arc<Shared>,
    thoughts: Vec<Option<String>>,
}

/// A failed request: a fault of this step, or an error that ends the run.
enum AskError {
    Fault(String),
    Fatal(PolicyError),
}

/// The SHA-256 hex of a conversation in its wire form (images included).
pub fn prompt_sha256(messages: &[Message]) -> String {
    let wire = serde_json::Value::Array(messages.iter().map(Message::to_wire).collect());
    Sha256::digest(canonical_json(&wire).as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The first round of a step: `template` rendered over `obs` and the thoughts of the earlier
/// decisions, and the JSON schema its reply must follow.
pub fn step_prompt(
    template: &PromptTemplate,
    obs: &Observation,
    thoughts: &[Option<String>],
) -> Result<(Vec<Message>, serde_json::Value)> {
    let ctx = template.context(obs, thoughts);
    let messages = template.messages(&ctx)?;
    let schema = decision_schema(&ctx.legal_actions(), ctx.legal_objects().as_deref());
    Ok((messages, schema))
}

/// The first request of a step ([`step_prompt`]), asking for a reply in `format`.
pub fn first_request(
    template: &PromptTemplate,
    obs: &Observation,
    thoughts: &[Option<String>],
    format: ReplyFormat,
) -> Result<ChatRequest> {
    let (messages, schema) = step_prompt(template, obs, thoughts)?;
    Ok(format.request(&messages, &schema, Some(template.max_completion_tokens)))
}

impl LlmPolicy {
    /// The agent of `template`: it needs the template's observation setting (or the setup's,
    /// when it sets one and the template shows all of it) and the setup's LLM client.
    pub fn agent(template: Arc<PromptTemplate>, setup: &PolicySetup) -> Result<Agent> {
        let template = match setup.observation {
            Some(config) => Arc::new(template.with_observation(config)?),
            None => template,
        };
        let client = setup.llm.clone().ok_or_else(|| PolicyError::NeedsLlm {
            policy: template.policy.clone(),
        })?;
        let needs = Needs {
            observation: template.observation,
            privileged: false,
        };
        let shared = Arc::new(Shared {
            client,
            template: template.clone(),
            fallback: setup.fallback,
            prices: setup.prices.clone(),
            format: FormatLadder::new(),
        });
        Ok(Agent::new(template.policy.clone(), needs, move |_| {
            Ok(Box::new(LlmPolicy {
                shared: shared.clone(),
                thoughts: Vec::new(),
            }))
        }))
    }

    /// The request this policy sends at `obs` (as the first round of a step), without
    /// sending it: what `spatialnav prompt` writes.
    pub fn request(&self, obs: &Observation) -> Result<ChatRequest> {
        first_request(
            &self.shared.template,
            obs,
            &self.thoughts,
            self.shared.format.current(),
        )
    }

    /// One reply to `conversation`, in the loosest format the endpoint needs; a looser
    /// format's cached reply counts as the answer (a run that fell back, read again).
    fn ask(
        &self,
        conversation: &[Message],
        schema: &serde_json::Value,
        obs: &Observation,
        tele: &mut Telemetry,
    ) -> std::result::Result<ChatReply, AskError> {
        let shared = &self.shared;
        let client = &shared.client;
        let fatal = |e: LlmError| -> AskError {
            AskError::Fatal(match e {
                LlmError::Cancelled => PolicyError::Interrupted,
                LlmError::ReplayMiss { key } => PolicyError::ReplayMiss {
                    instr_id: obs.instr_id.clone(),
                    step: obs.step,
                    key,
                },
                other => PolicyError::Llm {
                    instr_id: obs.instr_id.clone(),
                    step: obs.step,
                    source: other,
                },
            })
        };
        let refused = |format: ReplyFormat| {
            tele.requests += 1;
            tele.faults.push(format!("format_refused:{format:?}"));
        };
        let cap = Some(shared.template.max_completion_tokens);
        match shared
            .format
            .chat(client, conversation, schema, cap, refused)
        {
            Ok(reply) => {
                if reply.prompt_dropped {
                    tele.faults.push("prompt_dropped".into());
                }
                if reply.from_cache {
                    tele.cache_hits += 1;
                } else {
                    tele.requests += 1 + reply.retries;
                }
                tele.retries += reply.retries;
                tele.prompt_tokens += reply.usage.prompt_tokens;
                tele.completion_tokens += reply.usage.completion_tokens;
                tele.latency_s += reply.latency_s;
                tele.cost_usd += shared
                    .prices
                    .cost_usd(&client.config().model, reply.usage)
                    .unwrap_or(0.0);
                Ok(reply)
            }
            // A server that answers but keeps failing costs this step a fallback; one
            // that no longer answers, or a spent retry budget, would fail every later
            // step the same way, so the run stops there (and resumes later).
            Err(
                e @ LlmError::RetriesExhausted {
                    unreachable: false, ..
                },
            ) => {
                if let LlmError::RetriesExhausted { attempts, .. } = &e {
                    tele.requests += attempts;
                    tele.retries += attempts.saturating_sub(1);
                }
                Err(AskError::Fault(e.to_string()))
            }
            Err(e) => Err(fatal(e)),
        }
    }
}

impl Policy for LlmPolicy {
    fn reset(&mut self, _observation: &Observation) -> Result<()> {
        self.thoughts.clear();
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Result<Decision> {
        let template = self.shared.template.clone();
        let mut ctx = template.context(obs, &self.thoughts);
        let mut conversation = template.messages(&ctx)?;
        let actions = ctx.legal_actions();
        let objects = ctx.legal_objects();
        let schema = decision_schema(&actions, objects.as_deref());
        let cost = ctx.image_cost();
        let mut tele = Telemetry {
            template: Some(template.id()),
            image_bytes: cost.bytes,
            visual_tokens: cost.tokens,
            ..Telemetry::default()
        };
        let mut choice = None;
        for round in 0..2 {
            tele.prompt_sha256.push(prompt_sha256(&conversation));
            let reply = match self.ask(&conversation, &schema, obs, &mut tele) {
                Ok(r) => r,
                Err(AskError::Fatal(e)) => return Err(e),
                Err(AskError::Fault(what)) => {
                    // The kind, then what happened (never the key: the client redacts it).
                    tele.faults.push(format!("request_failed:{what}"));
                    break;
                }
            };
            match read_chat_reply(&reply, &actions, objects.as_deref()) {
                Ok(c) => {
                    choice = Some(c);
                    break;
                }
                Err(problem) => {
                    tele.faults.push(problem.fault().into());
                    if round == 0 {
                        ctx.set("problem", problem.explain());
                        conversation.push(Message::text(Role::Assistant, reply.content));
                        conversation.push(Message::user(template.correction.render_text(&ctx)));
                    }
                }
            }
        }
        let (action, thought) = match choice {
            Some(c) if c.action == STOP => (Action::Stop { object: c.object }, c.thought),
            Some(c) => (
                obs.move_to(&c.action).expect("a legal id is a candidate"),
                c.thought,
            ),
            None => {
                let fallback = self.shared.fallback;
                tele.faults.push(format!("fallback:{}", fallback.name()));
                (fallback.action(obs), None)
            }
        };
        drop(ctx);
        self.thoughts.push(thought.clone());
        Ok(Decision {
            action,
            thought,
            telemetry: tele,
        })
    }
}
