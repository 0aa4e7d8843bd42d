//! The answer contract: the `response_format` a step asks for, and the reading of a reply
//! into a choice, or into the fault that makes it unusable.
//!
//! The contract is fixed: the reply is an object whose `action` is one of the step's legal
//! action strings (a JSON-schema `enum`: `"STOP"` and the candidate ids), with a `thought`,
//! and for REVERIE an `object` from the enum of visible object ids (or `"none"`). Servers that
//! refuse `json_schema` get the same schema as `json_object` (llama.cpp's form), then plain
//! text, which is read leniently: a JSON object anywhere in it, an `Action:` line (the ReAct
//! format), or the one legal id the text names.

use std::sync::atomic::{AtomicUsize, Ordering};

use serde_json::{json, Value};

use super::context::{NO_OBJECT, STOP};
use crate::llm::{ChatReply, ChatRequest, LlmClient, LlmError, LlmResult, Message};

/// How a reply is constrained, strictest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ReplyFormat {
    /// `response_format: {"type": "json_schema", "strict": true, …}`.
    JsonSchema,
    /// `response_format: {"type": "json_object", "schema": …}`.
    JsonObject,
    /// No `response_format`: the prompt alone asks for the format.
    Text,
}

impl ReplyFormat {
    /// The formats in the order they are tried.
    pub const ALL: [ReplyFormat; 3] = [Self::JsonSchema, Self::JsonObject, Self::Text];

    /// The request of `messages` in this format: the reply constrained to `schema` as the
    /// format constrains it, with the completion cap `cap`.
    pub fn request(self, messages: &[Message], schema: &Value, cap: Option<u32>) -> ChatRequest {
        ChatRequest {
            messages: messages.to_vec(),
            response_format: self.response_format(schema),
            default_max_tokens: cap,
        }
    }

    /// The next, looser format.
    pub fn looser(self) -> Option<Self> {
        match self {
            Self::JsonSchema => Some(Self::JsonObject),
            Self::JsonObject => Some(Self::Text),
            Self::Text => None,
        }
    }

    /// Its index in [`Self::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The `response_format` value of this format for `schema`.
    pub fn response_format(self, schema: &Value) -> Option<Value> {
        match self {
            Self::JsonSchema => Some(json!({
                "type": "json_schema",
                "json_schema": {"name": "decision", "strict": true, "schema": schema},
            })),
            Self::JsonObject => Some(json!({"type": "json_object", "schema": schema})),
            Self::Text => None,
        }
    }
}

/// The reply format a run has settled on, shared by all its requests: it starts at
/// [`ReplyFormat::JsonSchema`] and only ever loosens, so a server that refuses `json_schema`
/// is asked in it once per run, not once per request. Every user of structured output (the
/// LLM policies, the room classifier) asks through [`FormatLadder::chat`].
#[derive(Debug, Default)]
pub struct FormatLadder {
    /// An index into [`ReplyFormat::ALL`]; only ever grows.
    index: AtomicUsize,
}

impl FormatLadder {
    /// A ladder at [`ReplyFormat::JsonSchema`].
    pub fn new() -> Self {
        Self::default()
    }

    /// The format requests are sent in now.
    pub fn current(&self) -> ReplyFormat {
        ReplyFormat::ALL[self.index.load(Ordering::Relaxed).min(2)]
    }

    /// Moves to `format` unless the ladder is already looser.
    pub fn loosen_to(&self, format: ReplyFormat) {
        self.index.fetch_max(format.index(), Ordering::Relaxed);
    }

    /// One reply to `messages` under `schema`, with the completion cap `cap` (the
    /// template's, unless the client's settings set one), in the loosest format the endpoint
    /// needs. A looser format's cached reply counts as the answer (a run that fell back, read
    /// again); a [`LlmError::FormatRefused`] moves the ladder one step looser and asks again,
    /// after `refused` is told the format that was refused. Other errors are the caller's.
    pub fn chat(
        &self,
        client: &LlmClient,
        messages: &[Message],
        schema: &Value,
        cap: Option<u32>,
        mut refused: impl FnMut(ReplyFormat),
    ) -> LlmResult<ChatReply> {
        let request_in = |f: ReplyFormat| f.request(messages, schema, cap);
        let current = self.current();
        if let Some((f, _)) = cached_reply(client, messages, schema, cap, current)? {
            if f != current {
                self.loosen_to(f);
            }
        }
        loop {
            let format = self.current();
            match client.chat(&request_in(format)) {
                Err(LlmError::FormatRefused { .. }) if format.looser().is_some() => {
                    refused(format);
                    self.loosen_to(format.looser().expect("checked"));
                }
                other => return other,
            }
        }
    }
}

/// The reply the client's cache holds for `messages` in format `from` or, failing that, the
/// first looser one, with its format; the endpoint is never called.
pub fn cached_reply(
    client: &LlmClient,
    messages: &[Message],
    schema: &Value,
    cap: Option<u32>,
    from: ReplyFormat,
) -> LlmResult<Option<(ReplyFormat, ChatReply)>> {
    let mut format = Some(from);
    while let Some(f) = format {
        if let Some(reply) = client.lookup(&f.request(messages, schema, cap))? {
            return Ok(Some((f, reply)));
        }
        format = f.looser();
    }
    Ok(None)
}

/// The JSON schema of a decision: `thought`, `action` from `actions`, and `object` from
/// `objects` when the task names objects.
pub fn decision_schema(actions: &[String], objects: Option<&[String]>) -> Value {
    let mut properties = json!({
        "thought": {"type": "string"},
        "action": {"type": "string", "enum": actions},
    });
    let mut required = vec!["thought", "action"];
    if let Some(objects) = objects {
        properties["object"] = json!({"type": "string", "enum": objects});
        required.push("object");
    }
    json!({
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": false,
    })
}

/// What a usable reply chose.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// A legal action string.
    pub action: String,
    /// The object named (REVERIE; `None` for none).
    pub object: Option<String>,
    /// The thought, if the reply had one.
    pub thought: Option<String>,
}

/// Why a reply cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    /// The model refused.
    Refusal,
    /// No action could be read from it.
    Parse(String),
    /// It named an action that is not legal here.
    InvalidAction(String),
    /// It named an object that is not visible here.
    InvalidObject(String),
    /// The completion cap cut it (`finish_reason: "length"`) after this many tokens: even
    /// when a part of it could be read, the model did not finish its answer.
    Truncated(u64),
}

impl Problem {
    /// The fault's name in the records.
    pub fn fault(&self) -> &'static str {
        match self {
            Problem::Refusal => "refusal",
            Problem::Parse(_) => "parse",
            Problem::InvalidAction(_) => "invalid_id",
            Problem::InvalidObject(_) => "invalid_object",
            Problem::Truncated(_) => "truncated",
        }
    }

    /// What the correction prompt tells the model.
    pub fn explain(&self) -> String {
        match self {
            Problem::Refusal => {
                "you declined to answer; this is a navigation game in a simulated house".into()
            }
            Problem::Parse(what) => format!("no action could be read from it ({what})"),
            Problem::InvalidAction(a) => format!("{a:?} is not one of the legal actions"),
            Problem::InvalidObject(o) => format!("{o:?} is not one of the visible objects"),
            Problem::Truncated(n) => format!(
                "it was cut off after {n} tokens, the most a reply may have; keep the thought to one sentence"
            ),
        }
    }
}

/// Reads a reply against the legal actions and, for REVERIE, objects: a reply the cap cut
/// is [`Problem::Truncated`], else its content is read by [`read_reply`].
pub fn read_chat_reply(
    reply: &ChatReply,
    actions: &[String],
    objects: Option<&[String]>,
) -> Result<Choice, Problem> {
    if reply.truncated() {
        return Err(Problem::Truncated(reply.usage.completion_tokens));
    }
    read_reply(&reply.content, reply.refused, actions, objects)
}

/// Reads a reply's content (`refused`: the model refused) against the legal actions and,
/// for REVERIE, objects.
pub fn read_reply(
    content: &str,
    refused: bool,
    actions: &[String],
    objects: Option<&[String]>,
) -> Result<Choice, Problem> {
    if refused {
        return Err(Problem::Refusal);
    }
    match json_object_in(content) {
        Some(v) => from_json(&v, actions, objects),
        None => from_text(content, actions),
    }
}

fn legal(s: &str, options: &[String]) -> Option<String> {
    let s = s
        .trim()
        .trim_matches(|c| c == '"' || c == '\'' || c == '`')
        .trim();
    options
        .iter()
        .find(|o| o.as_str() == s || (o.as_str() == STOP && s.eq_ignore_ascii_case(STOP)))
        .cloned()
}

fn from_json(v: &Value, actions: &[String], objects: Option<&[String]>) -> Result<Choice, Problem> {
    let action = match v.get("action") {
        Some(Value::String(a)) => a.clone(),
        Some(other) => return Err(Problem::InvalidAction(other.to_string())),
        None => return Err(Problem::Parse("the JSON has no \"action\"".into())),
    };
    let action = legal(&action, actions).ok_or(Problem::InvalidAction(action))?;
    let thought = v
        .get("thought")
        .and_then(Value::as_str)
        .map(str::to_string)
        .filter(|t| !t.trim().is_empty());
    let object = match (objects, v.get("object")) {
        (Some(objects), named) if action == STOP => {
            // Object ids are numbers in REVERIE's files: a model may write them as numbers.
            let o = match named {
                Some(Value::String(o)) => o.clone(),
                Some(Value::Number(n)) => n.to_string(),
                Some(other) => return Err(Problem::InvalidObject(other.to_string())),
                None => return Err(Problem::InvalidObject("(no \"object\")".into())),
            };
            let o = legal(&o, objects).ok_or(Problem::InvalidObject(o))?;
            (o != NO_OBJECT).then_some(o)
        }
        _ => None,
    };
    Ok(Choice {
        action,
        object,
        thought,
    })
}

fn from_text(content: &str, actions: &[String]) -> Result<Choice, Problem> {
    let mut thought = None;
    let mut named = None;
    for line in content.lines() {
        let t = line.trim();
        let lower = t.to_ascii_lowercase();
        if let Some(rest) = strip_label(t, &lower, "thought:") {
            thought = Some(rest.to_string()).filter(|s| !s.is_empty());
        } else if lower.starts_with("final answer") {
            named = Some(STOP.to_string());
        } else if let Some(rest) =
            strip_label(t, &lower, "action input:").or_else(|| strip_label(t, &lower, "action:"))
        {
            named = Some(rest.to_string());
        }
    }
    if let Some(n) = named {
        return legal(&n, actions)
            .map(|action| Choice {
                action,
                object: None,
                thought: thought.clone(),
            })
            .ok_or(Problem::InvalidAction(n));
    }
    // No label: the one legal id the text names (STOP only as a whole word).
    let ids: Vec<&String> = actions
        .iter()
        .filter(|a| {
            if a.as_str() == STOP {
                content
                    .split(|c: char| !c.is_ascii_alphabetic())
                    .any(|w| w == STOP)
            } else {
                content.contains(a.as_str())
            }
        })
        .collect();
    match ids.as_slice() {
        [one] => Ok(Choice {
            action: (*one).clone(),
            object: None,
            thought,
        }),
        [] => Err(Problem::Parse(
            "it is neither JSON nor names a legal action".into(),
        )),
        _ => Err(Problem::Parse("it names several actions".into())),
    }
}

fn strip_label<'a>(t: &'a str, lower: &str, label: &str) -> Option<&'a str> {
    lower.starts_with(label).then(|| t[label.len()..].trim())
}

/// The first JSON object in `text` (in a code fence or after prose).
pub(crate) fn json_object_in(text: &str) -> Option<Value> {
    let t = text.trim();
    if let Ok(v @ Value::Object(_)) = serde_json::from_str::<Value>(t) {
        return Some(v);
    }
    let start = t.find('{')?;
    let end = t.rfind('}')?;
    (end > start)
        .then(|| serde_json::from_str::<Value>(&t[start..=end]).ok())
        .flatten()
        .filter(Value::is_object)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn actions() -> Vec<String> {
        ["STOP", "a1b2", "c3d4"].map(String::from).to_vec()
    }

    #[test]
    fn the_schema_holds_the_enums() {
        let objects = ["none", "7"].map(String::from);
        let s = decision_schema(&actions(), Some(&objects));
        assert_eq!(
            s["properties"]["action"]["enum"],
            json!(["STOP", "a1b2", "c3d4"])
        );
        assert_eq!(s["properties"]["object"]["enum"], json!(["none", "7"]));
        assert_eq!(s["required"], json!(["thought", "action", "object"]));
        let f = ReplyFormat::JsonSchema.response_format(&s).unwrap();
        assert_eq!(f["json_schema"]["schema"], s);
        assert_eq!(f["json_schema"]["strict"], json!(true));
        assert_eq!(
            ReplyFormat::JsonObject.response_format(&s).unwrap()["schema"],
            s
        );
        assert!(ReplyFormat::Text.response_format(&s).is_none());
    }

    #[test]
    fn replies_are_read_or_rejected_with_a_reason() {
        let a = actions();
        let read = |c: &str| read_reply(c, false, &a, None);
        let ok = read(r#"{"thought": "the door", "action": "c3d4"}"#).unwrap();
        assert_eq!(
            (ok.action.as_str(), ok.thought.as_deref()),
            ("c3d4", Some("the door"))
        );
        assert_eq!(
            read("```json\n{\"action\": \"stop\"}\n```").unwrap().action,
            "STOP"
        );
        assert_eq!(read("Thought: go on\nAction: a1b2").unwrap().action, "a1b2");
        assert_eq!(
            read("Thought: x\nAction: move\nAction Input: \"a1b2\"")
                .unwrap()
                .action,
            "a1b2"
        );
        assert_eq!(read("Final Answer: I am there").unwrap().action, "STOP");
        assert_eq!(read("I would go to c3d4 next.").unwrap().action, "c3d4");
        assert_eq!(
            read(r#"{"action": "zzz"}"#),
            Err(Problem::InvalidAction("zzz".into()))
        );
        assert_eq!(read("Action: 12").unwrap_err().fault(), "invalid_id");
        assert_eq!(
            read("Let us go to the kitchen.").unwrap_err().fault(),
            "parse"
        );
        assert_eq!(read("a1b2 or c3d4?").unwrap_err().fault(), "parse");
        assert_eq!(read(r#"{"thought": "x"}"#).unwrap_err().fault(), "parse");
        assert_eq!(read_reply("no", true, &a, None), Err(Problem::Refusal));
    }

    #[test]
    fn a_reply_cut_by_the_cap_is_truncated_even_when_it_reads() {
        let a = actions();
        let reply = |finish_reason: Option<&str>| ChatReply {
            content: r#"{"thought": "x", "action": "a1b2"}"#.into(),
            usage: crate::llm::Usage {
                prompt_tokens: 9,
                completion_tokens: 256,
            },
            refused: false,
            from_cache: false,
            retries: 0,
            latency_s: 0.0,
            finish_reason: finish_reason.map(str::to_string),
            prompt_dropped: false,
        };
        let cut = read_chat_reply(&reply(Some("length")), &a, None).unwrap_err();
        assert_eq!(
            (cut.fault(), cut.clone()),
            ("truncated", Problem::Truncated(256))
        );
        assert!(cut.explain().contains("256 tokens"));
        for finished in [Some("stop"), None] {
            assert_eq!(
                read_chat_reply(&reply(finished), &a, None).unwrap().action,
                "a1b2"
            );
        }
    }

    #[test]
    fn reverie_objects_only_at_stop() {
        let a = actions();
        let objects = ["none", "7", "12"].map(String::from);
        let read = |c: &str| read_reply(c, false, &a, Some(&objects));
        let stop = read(r#"{"thought": "", "action": "STOP", "object": "12"}"#).unwrap();
        assert_eq!((stop.object.as_deref(), stop.thought), (Some("12"), None));
        assert_eq!(
            read(r#"{"action": "STOP", "object": "none"}"#)
                .unwrap()
                .object,
            None
        );
        assert_eq!(
            read(r#"{"action": "a1b2", "object": "12"}"#)
                .unwrap()
                .object,
            None
        );
        assert_eq!(
            read(r#"{"action": "STOP", "object": "99"}"#),
            Err(Problem::InvalidObject("99".into()))
        );
        assert_eq!(
            read(r#"{"action": "STOP", "object": 7}"#)
                .unwrap()
                .object
                .as_deref(),
            Some("7")
        );
        assert_eq!(
            read(r#"{"action": "STOP"}"#).unwrap_err().fault(),
            "invalid_object"
        );
    }
}
