//! Chat requests: messages made of text and image parts, and their OpenAI wire form.

use base64::Engine as _;
use serde_json::{json, Value};

/// Who speaks a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Instructions to the model.
    System,
    /// The agent's side: the observation.
    User,
    /// The model's earlier replies.
    Assistant,
}

impl Role {
    /// The role as the chat-completions API spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::System => "system",
            Role::User => "user",
            Role::Assistant => "assistant",
        }
    }
}

/// How closely the model should look at an image (OpenAI's `detail`: `low` costs a fixed, small
/// number of tokens, `high` tiles the image).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ImageDetail {
    /// A fixed low-resolution view (the paper's default).
    #[default]
    Low,
    /// Tiled high-resolution views.
    High,
    /// Let the server choose.
    Auto,
}

impl ImageDetail {
    /// The setting as the API spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            ImageDetail::Low => "low",
            ImageDetail::High => "high",
            ImageDetail::Auto => "auto",
        }
    }

    /// The visual tokens an image of `width` × `height` pixels costs at this detail, by
    /// OpenAI's published rule: 85 at `low`; else 85 plus 170 per 512-pixel tile after fitting
    /// the image in 2048² and its short side in 768 (`auto` counts as `high`, the dearer).
    pub fn visual_tokens(self, width: u32, height: u32) -> u64 {
        if self == ImageDetail::Low {
            return 85;
        }
        let (mut w, mut h) = (f64::from(width.max(1)), f64::from(height.max(1)));
        let fit = (2048.0 / w.max(h)).min(1.0);
        (w, h) = (w * fit, h * fit);
        let short = (768.0 / w.min(h)).min(1.0);
        (w, h) = (w * short, h * short);
        85 + 170 * ((w / 512.0).ceil() as u64) * ((h / 512.0).ceil() as u64)
    }

    /// The setting a prompt folder's `template.json` names (`low` when it names none); an
    /// unknown name is an error that lists the three.
    pub fn from_setting(name: Option<&str>) -> Result<Self, String> {
        match name {
            None | Some("low") => Ok(ImageDetail::Low),
            Some("high") => Ok(ImageDetail::High),
            Some("auto") => Ok(ImageDetail::Auto),
            Some(other) => Err(format!("detail {other:?}: expected low, high or auto")),
        }
    }
}

/// One part of a message's content.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum ContentPart {
    /// Text.
    Text(String),
    /// A PNG image, sent as a base64 `data:image/png` URL.
    Image {
        /// The PNG file's bytes.
        png: Vec<u8>,
        /// How closely the model should look.
        detail: ImageDetail,
    },
}

/// One chat message: a role and its content parts.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Message {
    /// Who speaks.
    pub role: Role,
    /// What is said, in order.
    pub content: Vec<ContentPart>,
}

impl Message {
    /// A message of one text part.
    pub fn text(role: Role, text: impl Into<String>) -> Self {
        Self {
            role,
            content: vec![ContentPart::Text(text.into())],
        }
    }

    /// A system message of one text part.
    pub fn system(text: impl Into<String>) -> Self {
        Self::text(Role::System, text)
    }

    /// A user message of one text part.
    pub fn user(text: impl Into<String>) -> Self {
        Self::text(Role::User, text)
    }

    /// The message in the chat-completions wire form. A message of a single text part is sent
    /// with a plain string as its content, which text-only servers (llama.cpp's chat formats)
    /// accept more readily than a list of parts.
    pub fn to_wire(&self) -> Value {
        let content = match self.content.as_slice() {
            [ContentPart::Text(t)] => Value::String(t.clone()),
            parts => Value::Array(parts.iter().map(part_to_wire).collect()),
        };
        json!({ "role": self.role.as_str(), "content": content })
    }
}

fn part_to_wire(part: &ContentPart) -> Value {
    match part {
        ContentPart::Text(t) => json!({ "type": "text", "text": t }),
        ContentPart::Image { png, detail } => {
            let b64 = base64::engine::general_purpose::STANDARD.encode(png);
            json!({
                "type": "image_url",
                "image_url": { "url": format!("data:image/png;base64,{b64}"), "detail": detail.as_str() },
            })
        }
    }
}

/// What a policy asks: the messages and, for structured output, a `response_format`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChatRequest {
    /// The conversation, oldest first.
    pub messages: Vec<Message>,
    /// The `response_format` value sent as is (for example `{"type": "json_schema", …}`).
    pub response_format: Option<Value>,
    /// The completion cap this request asks for (a prompt template's), sent as both
    /// `max_completion_tokens` and `max_tokens` unless the client's settings set a cap,
    /// which then overrides it.
    pub default_max_tokens: Option<u32>,
}

impl ChatRequest {
    /// A request of these messages with no `response_format` and no cap of its own.
    pub fn new(messages: Vec<Message>) -> Self {
        Self {
            messages,
            response_format: None,
            default_max_tokens: None,
        }
    }

    /// The same request with a `response_format`.
    pub fn with_response_format(mut self, format: Value) -> Self {
        self.response_format = Some(format);
        self
    }

    /// The same request with a completion cap of its own (see [`Self::default_max_tokens`]).
    pub fn with_default_max_tokens(mut self, cap: Option<u32>) -> Self {
        self.default_max_tokens = cap;
        self
    }

    /// A rough count of the prompt's tokens: the characters of its text parts / 4, plus
    /// [`ImageDetail::visual_tokens`] of each image (its size read from the PNG header; 85 when
    /// that cannot be read). What a server reports should not be far below it: when it is,
    /// the server dropped part of the prompt.
    pub fn estimated_prompt_tokens(&self) -> u64 {
        self.estimated_text_tokens() + self.estimated_image_tokens()
    }

    /// The text part of [`Self::estimated_prompt_tokens`]: characters / 4.
    pub fn estimated_text_tokens(&self) -> u64 {
        let chars: usize = self
            .messages
            .iter()
            .flat_map(|m| &m.content)
            .map(|part| match part {
                ContentPart::Text(t) => t.chars().count(),
                ContentPart::Image { .. } => 0,
            })
            .sum();
        chars as u64 / 4
    }

    /// The image part of [`Self::estimated_prompt_tokens`], by the provider's tile rule.
    pub fn estimated_image_tokens(&self) -> u64 {
        let mut images = 0u64;
        for part in self.messages.iter().flat_map(|m| &m.content) {
            match part {
                ContentPart::Text(_) => {}
                ContentPart::Image { png, detail } => {
                    images += match png_size(png) {
                        Some((w, h)) => detail.visual_tokens(w, h),
                        None => 85,
                    }
                }
            }
        }
        images
    }
}

/// The width and height in a PNG's header (its `IHDR` chunk), `None` for anything else.
fn png_size(png: &[u8]) -> Option<(u32, u32)> {
    const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    if png.len() < 24 || &png[..8] != SIGNATURE || &png[12..16] != b"IHDR" {
        return None;
    }
    let word = |at: usize| u32::from_be_bytes([png[at], png[at + 1], png[at + 2], png[at + 3]]);
    Some((word(16), word(20)))
}

/// Writes `value` as JSON with every object's keys sorted, whatever order the map type keeps, so
/// equal values always give equal bytes (and equal cache keys).
pub(crate) fn canonical_json(value: &Value) -> String {
    let mut out = String::new();
    write_canonical(value, &mut out);
    out
}

fn write_canonical(value: &Value, out: &mut String) {
    match value {
        Value::Object(map) => {
            let mut keys: Vec<&String> = map.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&Value::String(k.clone()).to_string());
                out.push(':');
                write_canonical(&map[k], out);
            }
            out.push('}');
        }
        Value::Array(items) => {
            out.push('[');
            for (i, v) in items.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_canonical(v, out);
            }
            out.push(']');
        }
        scalar => out.push_str(&scalar.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_json_sorts_keys_at_every_depth() {
        let a = json!({"b": 1, "a": {"d": [1, {"z": 0, "y": 1}], "c": "x"}});
        assert_eq!(
            canonical_json(&a),
            r#"{"a":{"c":"x","d":[1,{"y":1,"z":0}]},"b":1}"#
        );
    }

    #[test]
    fn images_become_png_data_urls_with_their_detail() {
        let m = Message {
            role: Role::User,
            content: vec![
                ContentPart::Text("look".into()),
                ContentPart::Image {
                    png: vec![1, 2, 3],
                    detail: ImageDetail::High,
                },
            ],
        };
        let w = m.to_wire();
        assert_eq!(w["role"], "user");
        assert_eq!(w["content"][0]["text"], "look");
        assert_eq!(
            w["content"][1]["image_url"]["url"],
            "data:image/png;base64,AQID"
        );
        assert_eq!(w["content"][1]["image_url"]["detail"], "high");
        assert_eq!(Message::system("hi").to_wire()["content"], "hi");
    }

    #[test]
    fn visual_tokens_follow_the_published_rule() {
        assert_eq!(ImageDetail::Low.visual_tokens(768, 768), 85);
        // 768² stays 768², 2×2 tiles.
        assert_eq!(ImageDetail::High.visual_tokens(768, 768), 85 + 170 * 4);
        // 1024² → 768², 2×2 tiles; 256² is one tile.
        assert_eq!(ImageDetail::High.visual_tokens(1024, 1024), 765);
        assert_eq!(ImageDetail::High.visual_tokens(256, 256), 255);
        // 2048×4096 → 1024×2048 → 768×1536: 2×3 tiles (OpenAI's own example).
        assert_eq!(ImageDetail::High.visual_tokens(2048, 4096), 1105);
    }

    #[test]
    fn the_prompt_estimate_counts_text_and_images_by_their_header() {
        // A 1024 × 1024 PNG header (the chunk's length and CRC do not matter here).
        let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
        png.extend(1024u32.to_be_bytes());
        png.extend(1024u32.to_be_bytes());
        let image = |png: Vec<u8>, detail| ContentPart::Image { png, detail };
        let r = ChatRequest::new(vec![
            Message::system("x".repeat(400)),
            Message {
                role: Role::User,
                content: vec![
                    ContentPart::Text("y".repeat(40)),
                    image(png.clone(), ImageDetail::High),
                    image(vec![1, 2, 3], ImageDetail::High),
                ],
            },
        ]);
        assert_eq!(r.estimated_prompt_tokens(), 110 + 765 + 85);
    }
}
