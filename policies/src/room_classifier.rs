//! The MLLM room classifier, the SpatialNav paper's stage 3: a room's type asked of a
//! (multimodal) LLM, shown pictures taken inside the room or, where there is no mesh to
//! render, the list of its objects.
//!
//! # Design note
//!
//! - **What it owns.** [`RoomClassifier::classify`] sees only a [`RoomEvidence`] (a room's
//!   outline, objects, voxels and the camera positions inside it), never the scene's mesh. So
//!   an [`LlmRoomClassifier`] is made once per run ([`LlmRoomClassifier::new`]: the client,
//!   the prompt, the vocabulary, the fallback) and then bound to each scene's mesh
//!   ([`LlmRoomClassifier::for_scene`], which builds the scene's [`Rasteriser`]); the bound
//!   copies share the run's state (the reply format the endpoint accepts, the counts), so a
//!   quality run over many houses reports one set of numbers. A classifier bound to no mesh
//!   describes rooms by their objects; so does a bound one for a room with no viewpoint in
//!   it. [`LlmRoomClassifier::scene_classifier`] is the per-scene factory a pipeline calls.
//! - **What it shows.** From up to [`RoomClassifierConfig::max_viewpoints`] camera positions
//!   inside the room (the one nearest the outline's centre first, then each next the farthest
//!   from those chosen), four level views a quarter turn apart, tiled 2 × 2 into one PNG per
//!   position (one low-detail image each, not four). The objects (mpcat40 categories, or the
//!   raw names of a scan's object lists through [`LlmRoomClassifier::classify_objects`]) are
//!   listed with their counts; the floor area is given when known.
//! - **The answer contract.** The same as the agents': structured output whose one field,
//!   `room_type`, is an `enum` of the vocabulary's names ([`room_schema`]), asked through
//!   [`FormatLadder`], so a server that refuses `json_schema` moves the run to `json_object`
//!   and then to text, once. Text replies are read leniently (a JSON object anywhere in them,
//!   else the one room type they name). Every request goes through the run's [`LlmClient`]
//!   (cache, retries, replay, the key never written).
//! - **Faults.** A reply that cannot be used (a type outside the vocabulary, no type, a
//!   refusal, a reply cut by the prompt's completion cap) is answered once with `correction.txt`; if the second reply cannot be used
//!   either, or the endpoint keeps failing transiently, the room gets the offline
//!   [`NaiveBayesRooms`] guess (with that model's own confidence) and the fault is counted
//!   ([`RoomClassifierStats`]). An error no retry mends (the endpoint unreachable, a replay
//!   miss, a refused key) ends the build with the client's message.
//! - **Confidence.** 1.0 for an answer in the vocabulary: the endpoint's logprobs are not
//!   asked for, as many OpenAI-compatible servers do not return them.
//! - **The prompt** is the folder `policies/prompts/room-classifier/v1/` (compiled in, or
//!   read at run time with [`RoomPrompt::load`]), in the template language of the LLM
//!   policies ([`crate::llm_policy::template`]).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};

use serde::Deserialize;
use serde_json::{json, Value};
use spatialnav_env::observe::observer::Image;
use spatialnav_env::render::raster::{Frame, Rasteriser, RenderOptions};
use spatialnav_scenes::ssg::room_types::{NaiveBayesRooms, RoomClassifier, RoomEvidence};
use spatialnav_scenes::{Category, RoomType, SceneError, TriMesh};

use crate::error::{PolicyError, Result};
use crate::llm::{ChatReply, ContentPart, ImageDetail, LlmClient, LlmError, Message, Role};
use crate::llm_policy::catalogue::checked_cap;
use crate::llm_policy::reply::json_object_in;
use crate::llm_policy::template::{Template, Variables};
use crate::llm_policy::{FormatLadder, ReplyFormat};

/// The schema of the room prompt's `template.json`.
pub const ROOM_PROMPT_SCHEMA: &str = "spatialnav.room-prompt/1";

/// The JSON field of the answer.
pub const ROOM_TYPE_FIELD: &str = "room_type";

/// The name of the fallback in the fault counts.
pub const FALLBACK_NAME: &str = "naive-bayes";

/// The room types a model may answer by default: every Matterport3D type but `junk` and
/// `unlabeled`, which are no rooms.
pub fn default_vocabulary() -> Vec<RoomType> {
    RoomType::ALL
        .into_iter()
        .filter(|t| !matches!(t, RoomType::Junk | RoomType::Unlabeled))
        .collect()
}

/// The JSON schema of an answer: one field, [`ROOM_TYPE_FIELD`], an `enum` of the
/// vocabulary's names ([`RoomType::name`]).
pub fn room_schema(vocabulary: &[RoomType]) -> Value {
    let names: Vec<&str> = vocabulary.iter().map(|t| t.name()).collect();
    json!({
        "type": "object",
        "properties": {ROOM_TYPE_FIELD: {"type": "string", "enum": names}},
        "required": [ROOM_TYPE_FIELD],
        "additionalProperties": false,
    })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    schema: String,
    classifier: String,
    version: String,
    description: String,
    #[serde(default)]
    detail: Option<String>,
    #[serde(default)]
    max_completion_tokens: Option<Value>,
    system: String,
    user: String,
    correction: String,
}

/// The room classifier's prompt: a folder like `policies/prompts/room-classifier/v1/`
/// (`template.json`, `system.txt`, `user.txt`, `correction.txt`).
///
/// Variables: `vocabulary` (the room types, comma separated), `objects` (the room's objects
/// with their counts, unset when none was found), `area` (its floor area, unset for an object
/// list), `views` (the pictures, set when there are some), and in `correction.txt` also
/// `problem` (what was wrong with the answer).
#[derive(Debug, Clone, PartialEq)]
pub struct RoomPrompt {
    /// The classifier's name (`room-classifier`).
    pub classifier: String,
    /// The version (`v1`).
    pub version: String,
    /// One line on what it does.
    pub description: String,
    /// How closely the model looks at the pictures.
    pub detail: ImageDetail,
    /// The completion cap of its requests, unless the client's settings set one.
    pub max_completion_tokens: u32,
    /// The system message.
    pub system: Template,
    /// The message asking for one room's type.
    pub user: Template,
    /// The answer to an unusable reply.
    pub correction: Template,
}

const EMBEDDED_PATH: &str = "room-classifier/v1";
const EMBEDDED_MANIFEST: &str = include_str!("../prompts/room-classifier/v1/template.json");
const EMBEDDED_SYSTEM: &str = include_str!("../prompts/room-classifier/v1/system.txt");
const EMBEDDED_USER: &str = include_str!("../prompts/room-classifier/v1/user.txt");
const EMBEDDED_CORRECTION: &str = include_str!("../prompts/room-classifier/v1/correction.txt");

impl RoomPrompt {
    /// The prompt compiled into the package (`room-classifier/v1`).
    pub fn embedded() -> Self {
        Self::from_texts(
            EMBEDDED_PATH,
            EMBEDDED_MANIFEST,
            EMBEDDED_SYSTEM,
            EMBEDDED_USER,
            EMBEDDED_CORRECTION,
        )
        .expect("the embedded room prompt is checked by the tests")
    }

    /// Reads a prompt folder (`template.json` and the files it names).
    pub fn load(dir: &Path) -> Result<Self> {
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read_to_string(&path).map_err(|e| PolicyError::Template {
                origin: path.display().to_string(),
                message: e.to_string(),
            })
        };
        let manifest_text = read("template.json")?;
        let origin = dir.display().to_string();
        let m = parse_manifest(&origin, &manifest_text)?;
        Self::from_texts(
            &origin,
            &manifest_text,
            &read(&m.system)?,
            &read(&m.user)?,
            &read(&m.correction)?,
        )
    }

    /// `<classifier>/<version>`.
    pub fn id(&self) -> String {
        format!("{}/{}", self.classifier, self.version)
    }

    fn from_texts(
        origin: &str,
        manifest: &str,
        system: &str,
        user: &str,
        correction: &str,
    ) -> Result<Self> {
        let m = parse_manifest(origin, manifest)?;
        let err = |message: String| PolicyError::Template {
            origin: format!("{origin}/template.json"),
            message,
        };
        if m.schema != ROOM_PROMPT_SCHEMA {
            return Err(err(format!(
                "schema {:?}: expected {ROOM_PROMPT_SCHEMA:?}",
                m.schema
            )));
        }
        let detail = ImageDetail::from_setting(m.detail.as_deref()).map_err(err)?;
        let max_completion_tokens = checked_cap(m.max_completion_tokens.as_ref()).map_err(err)?;
        Ok(Self {
            system: Template::parse(system, &format!("{origin}/{}", m.system))?,
            user: Template::parse(user, &format!("{origin}/{}", m.user))?,
            correction: Template::parse(correction, &format!("{origin}/{}", m.correction))?,
            classifier: m.classifier,
            version: m.version,
            description: m.description,
            detail,
            max_completion_tokens,
        })
    }
}

fn parse_manifest(origin: &str, text: &str) -> Result<Manifest> {
    serde_json::from_str(text).map_err(|e| PolicyError::Template {
        origin: format!("{origin}/template.json"),
        message: e.to_string(),
    })
}

/// The settings of an [`LlmRoomClassifier`].
#[derive(Debug, Clone)]
pub struct RoomClassifierConfig {
    /// The prompt.
    pub prompt: RoomPrompt,
    /// The types the model may answer (the `enum`), in the order offered.
    pub vocabulary: Vec<RoomType>,
    /// The side, in pixels, of each of the four views of a picture (the picture is twice
    /// that a side); 256 by default.
    pub view_side: u32,
    /// Camera positions a room is pictured from, at most (2); 0 describes every room by its
    /// objects.
    pub max_viewpoints: usize,
    /// The offline model whose guess a room gets when the replies stay unusable; `None` is
    /// [`NaiveBayesRooms::default_model`], trained at the first fallback.
    pub fallback: Option<NaiveBayesRooms>,
}

impl Default for RoomClassifierConfig {
    fn default() -> Self {
        Self {
            prompt: RoomPrompt::embedded(),
            vocabulary: default_vocabulary(),
            view_side: 256,
            max_viewpoints: 2,
            fallback: None,
        }
    }
}

/// What a classifier (and the copies bound to scenes from it) has done so far.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RoomClassifierStats {
    /// Rooms classified.
    pub rooms: u64,
    /// Of those, the rooms shown as pictures (the rest by their objects).
    pub with_images: u64,
    /// Rooms whose type the model gave (at once or after the correction).
    pub answered: u64,
    /// Rooms whose first reply needed the correction.
    pub corrected: u64,
    /// Rooms that got the fallback's guess.
    pub fallbacks: u64,
    /// Requests sent for the rooms (every attempt counts).
    pub requests: u64,
    /// Replies read from the cache.
    pub cache_hits: u64,
    /// Retries the requests needed.
    pub retries: u64,
    /// Prompt tokens of the replies, cached ones included.
    pub prompt_tokens: u64,
    /// Completion tokens of the replies, cached ones included.
    pub completion_tokens: u64,
    /// Faults by kind: `invalid_room_type`, `parse`, `refusal`, `truncated`,
    /// `prompt_dropped`, `request_failed`, `format_refused:<format>`, `fallback:naive-bayes`.
    pub faults: BTreeMap<String, u64>,
}

/// What every copy of one classifier shares.
#[derive(Debug)]
struct Shared {
    client: Arc<LlmClient>,
    config: RoomClassifierConfig,
    schema: Value,
    vocabulary_text: String,
    format: FormatLadder,
    stats: Mutex<RoomClassifierStats>,
}

impl Shared {
    fn count(&self, f: impl FnOnce(&mut RoomClassifierStats)) {
        let mut s = self.stats.lock().unwrap_or_else(|p| p.into_inner());
        f(&mut s);
    }

    fn fault(&self, kind: &str) {
        self.count(|s| *s.faults.entry(kind.to_string()).or_default() += 1);
    }

    fn fallback(&self) -> &NaiveBayesRooms {
        self.config
            .fallback
            .as_ref()
            .unwrap_or_else(|| NaiveBayesRooms::default_model())
    }
}

/// The MLLM room classifier (see the [module note](self)): cheap to clone, every clone and
/// every copy bound to a scene shares the run's reply format and counts.
#[derive(Debug, Clone)]
pub struct LlmRoomClassifier {
    shared: Arc<Shared>,
    /// The scene's mesh, prepared for rendering; `None` describes rooms by their objects.
    views: Option<Arc<Rasteriser>>,
}

/// Why a reply cannot be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RoomProblem {
    /// The model refused.
    Refusal,
    /// No room type could be read from it.
    Parse(String),
    /// It named a type outside the vocabulary.
    NotInVocabulary(String),
    /// The completion cap cut it after this many tokens.
    Truncated(u64),
}

impl RoomProblem {
    /// The fault's name in [`RoomClassifierStats::faults`].
    pub fn fault(&self) -> &'static str {
        match self {
            Self::Refusal => "refusal",
            Self::Parse(_) => "parse",
            Self::NotInVocabulary(_) => "invalid_room_type",
            Self::Truncated(_) => "truncated",
        }
    }

    /// What the correction prompt tells the model.
    pub fn explain(&self) -> String {
        match self {
            Self::Refusal => "you declined to answer; this is a room of a simulated house".into(),
            Self::Parse(what) => format!("no room type could be read from it ({what})"),
            Self::NotInVocabulary(t) => format!("{t:?} is not one of the room types"),
            Self::Truncated(n) => format!(
                "it was cut off after {n} tokens, the most a reply may have; answer with the JSON object alone"
            ),
        }
    }
}

/// Reads a reply's content (`refused`: the model refused) against the vocabulary: the
/// `room_type` of a JSON object anywhere in it (case and `_` for spaces forgiven), else the one
/// type the text names as whole words.
pub fn read_room_type(
    content: &str,
    refused: bool,
    vocabulary: &[RoomType],
) -> std::result::Result<RoomType, RoomProblem> {
    if refused {
        return Err(RoomProblem::Refusal);
    }
    let normal = |s: &str| {
        s.trim()
            .trim_matches(['"', '\'', '`', '.'])
            .trim()
            .to_lowercase()
            .replace('_', " ")
    };
    if let Some(v) = json_object_in(content) {
        return match v.get(ROOM_TYPE_FIELD) {
            Some(Value::String(t)) => {
                let n = normal(t);
                vocabulary
                    .iter()
                    .copied()
                    .find(|v| v.name() == n)
                    .ok_or(RoomProblem::NotInVocabulary(t.clone()))
            }
            Some(other) => Err(RoomProblem::NotInVocabulary(other.to_string())),
            None => Err(RoomProblem::Parse(format!(
                "the JSON has no \"{ROOM_TYPE_FIELD}\""
            ))),
        };
    }
    let text = content.to_lowercase().replace('_', " ");
    let named: Vec<RoomType> = vocabulary
        .iter()
        .copied()
        .filter(|t| names_word(&text, t.name()))
        .collect();
    match named.as_slice() {
        [one] => Ok(*one),
        [] => Err(RoomProblem::Parse(
            "it is neither JSON nor names a room type".into(),
        )),
        _ => Err(RoomProblem::Parse("it names several room types".into())),
    }
}

/// Whether `text` holds `name` with no letter or digit right before or after it.
fn names_word(text: &str, name: &str) -> bool {
    text.match_indices(name).any(|(i, m)| {
        let before = text[..i].chars().next_back();
        let after = text[i + m.len()..].chars().next();
        !before.is_some_and(char::is_alphanumeric) && !after.is_some_and(char::is_alphanumeric)
    })
}

/// `bed, chair (3), lamp`: names by count (most first), then alphabetically.
fn count_names<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for n in names {
        *counts.entry(n).or_default() += 1;
    }
    let mut list: Vec<(&str, usize)> = counts.into_iter().collect();
    list.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    list.iter()
        .map(|&(n, c)| {
            if c == 1 {
                n.to_string()
            } else {
                format!("{n} ({c})")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Whether an object category says something of a room: not part of the building (stairs
/// excepted, which make a stairs room) and not a catch-all.
fn telling(c: Category) -> bool {
    (c == Category::STAIRS || !c.is_structural()) && !matches!(c.name(), "objects" | "misc")
}

/// The variables of one request.
struct RoomVars<'a> {
    vocabulary: &'a str,
    objects: String,
    area: Option<String>,
    views: Vec<ContentPart>,
    problem: Option<String>,
}

impl Variables for RoomVars<'_> {
    fn text(&self, name: &str) -> Option<String> {
        match name {
            "vocabulary" => Some(self.vocabulary.to_string()),
            "objects" => Some(self.objects.clone()).filter(|o| !o.is_empty()),
            "area" => self.area.clone(),
            "problem" => self.problem.clone(),
            _ => None,
        }
    }

    fn image(&self, name: &str) -> Option<Vec<ContentPart>> {
        (name == "views" && !self.views.is_empty()).then(|| self.views.clone())
    }
}

/// How one request ended.
enum Asked {
    Type(RoomType),
    Fallback,
}

impl LlmRoomClassifier {
    /// A classifier asking through `client`, bound to no scene (rooms are described by their
    /// objects until [`Self::for_scene`]). Errors when the vocabulary is empty or repeats a
    /// type.
    pub fn new(client: Arc<LlmClient>, config: RoomClassifierConfig) -> Result<Self> {
        let v = &config.vocabulary;
        if v.is_empty() {
            return Err(PolicyError::Setting(
                "room classifier: the vocabulary is empty".into(),
            ));
        }
        if let Some(t) = v
            .iter()
            .enumerate()
            .find_map(|(i, t)| v[..i].contains(t).then_some(t))
        {
            return Err(PolicyError::Setting(format!(
                "room classifier: the vocabulary names {:?} twice",
                t.name()
            )));
        }
        let shared = Shared {
            schema: room_schema(v),
            vocabulary_text: v.iter().map(|t| t.name()).collect::<Vec<_>>().join(", "),
            client,
            config,
            format: FormatLadder::new(),
            stats: Mutex::new(RoomClassifierStats::default()),
        };
        Ok(Self {
            shared: Arc::new(shared),
            views: None,
        })
    }

    /// A copy that pictures rooms in `mesh` (it builds the scene's rasteriser), sharing this
    /// classifier's reply format and counts.
    pub fn for_scene(&self, mesh: &TriMesh) -> Result<Self> {
        Ok(Self {
            shared: self.shared.clone(),
            views: Some(Arc::new(Rasteriser::new(mesh)?)),
        })
    }

    /// The classifier of one scene of a pipeline: [`Self::for_scene`] when the scene has a
    /// mesh, else a copy that describes rooms by their objects.
    pub fn scene_classifier(&self, mesh: Option<&TriMesh>) -> Result<Box<dyn RoomClassifier>> {
        Ok(Box::new(match mesh {
            Some(m) => self.for_scene(m)?,
            None => Self {
                shared: self.shared.clone(),
                views: None,
            },
        }))
    }

    /// The client it asks through.
    pub fn client(&self) -> &Arc<LlmClient> {
        &self.shared.client
    }

    /// Its settings.
    pub fn config(&self) -> &RoomClassifierConfig {
        &self.shared.config
    }

    /// What it (and every copy) has done so far.
    pub fn stats(&self) -> RoomClassifierStats {
        self.shared
            .stats
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// The reply format requests are sent in now.
    pub fn reply_format(&self) -> ReplyFormat {
        self.shared.format.current()
    }

    /// The type of a room known only by the (raw) names of its objects, as the real scans'
    /// viewpoint object lists give them (`coffee#table`: `#` reads as a space).
    pub fn classify_objects(&self, names: &[String]) -> spatialnav_scenes::Result<(RoomType, f64)> {
        let cleaned: Vec<String> = names
            .iter()
            .map(|n| n.replace('#', " ").trim().to_lowercase())
            .filter(|n| !n.is_empty())
            .collect();
        let vars = self.vars(
            count_names(cleaned.iter().map(String::as_str)),
            None,
            Vec::new(),
        );
        self.decide(vars, false, || {
            let categories: Vec<Category> = cleaned
                .iter()
                .map(|n| Category::from_raw_name(n))
                .filter(|c| !c.is_structural())
                .collect();
            let (t, p, _) = self.shared.fallback().best(&categories, None);
            (t, p)
        })
    }

    /// The messages the first request for `room` sends (the pictures rendered), without
    /// sending them.
    pub fn messages(&self, room: &RoomEvidence) -> spatialnav_scenes::Result<Vec<Message>> {
        let vars = self.room_vars(room)?;
        Ok(self.conversation(&vars))
    }

    fn room_vars(&self, room: &RoomEvidence) -> spatialnav_scenes::Result<RoomVars<'_>> {
        let objects = count_names(
            room.objects
                .iter()
                .map(|o| o.category)
                .filter(|&c| telling(c))
                .map(Category::name),
        );
        let area = (room.area > 0.0).then(|| format!("{:.0} m²", room.area));
        let views = self.pictures(room).map_err(|e| {
            SceneError::Config(format!(
                "room classifier: rendering the views of a room: {e}"
            ))
        })?;
        Ok(self.vars(objects, area, views))
    }

    fn vars(&self, objects: String, area: Option<String>, views: Vec<ContentPart>) -> RoomVars<'_> {
        RoomVars {
            vocabulary: &self.shared.vocabulary_text,
            objects,
            area,
            views,
            problem: None,
        }
    }

    /// The pictures of a room: one 2 × 2 mosaic of level views per chosen camera position.
    fn pictures(&self, room: &RoomEvidence) -> spatialnav_env::Result<Vec<ContentPart>> {
        let Some(rasteriser) = &self.views else {
            return Ok(Vec::new());
        };
        let c = &self.shared.config;
        let spots = spread_viewpoints(room.polygon, &room.viewpoints, c.max_viewpoints);
        let options = RenderOptions {
            depth: false,
            semantics: false,
            ..RenderOptions::default()
        };
        let mut parts = Vec::with_capacity(spots.len() * 2);
        for (k, p) in spots.iter().enumerate() {
            let views = rasteriser.render_views(*p, 0.0, 0.0, 4, c.view_side, &options)?;
            let png = mosaic(&views).png()?;
            if spots.len() > 1 {
                parts.push(ContentPart::Text(format!("Spot {}:\n", k + 1)));
            }
            parts.push(ContentPart::Image {
                png,
                detail: c.prompt.detail,
            });
        }
        Ok(parts)
    }

    fn conversation(&self, vars: &RoomVars<'_>) -> Vec<Message> {
        let prompt = &self.shared.config.prompt;
        let mut messages = Vec::with_capacity(2);
        let system = prompt.system.render_text(vars);
        if !system.trim().is_empty() {
            messages.push(Message::system(system));
        }
        messages.push(Message {
            role: Role::User,
            content: prompt.user.render(vars),
        });
        messages
    }

    /// Asks, corrects once, falls back: see the module note.
    fn decide(
        &self,
        mut vars: RoomVars<'_>,
        pictured: bool,
        fallback: impl FnOnce() -> (RoomType, f64),
    ) -> spatialnav_scenes::Result<(RoomType, f64)> {
        let shared = &self.shared;
        shared.count(|s| {
            s.rooms += 1;
            s.with_images += u64::from(pictured);
        });
        let mut conversation = self.conversation(&vars);
        let mut outcome = Asked::Fallback;
        for round in 0..2 {
            let reply = match self.ask(&conversation)? {
                Some(r) => r,
                None => break,
            };
            let read = if reply.truncated() {
                Err(RoomProblem::Truncated(reply.usage.completion_tokens))
            } else {
                read_room_type(&reply.content, reply.refused, &shared.config.vocabulary)
            };
            match read {
                Ok(t) => {
                    outcome = Asked::Type(t);
                    break;
                }
                Err(problem) => {
                    shared.fault(problem.fault());
                    if round == 0 {
                        shared.count(|s| s.corrected += 1);
                        vars.problem = Some(problem.explain());
                        conversation.push(Message::text(Role::Assistant, reply.content));
                        conversation.push(Message::user(
                            shared.config.prompt.correction.render_text(&vars),
                        ));
                    }
                }
            }
        }
        match outcome {
            Asked::Type(t) => {
                shared.count(|s| s.answered += 1);
                Ok((t, 1.0))
            }
            Asked::Fallback => {
                shared.count(|s| s.fallbacks += 1);
                shared.fault(&format!("fallback:{FALLBACK_NAME}"));
                Ok(fallback())
            }
        }
    }

    /// One reply; `None` when the endpoint answers but keeps failing (a counted fault).
    fn ask(&self, conversation: &[Message]) -> spatialnav_scenes::Result<Option<ChatReply>> {
        let shared = &self.shared;
        let refused = |format: ReplyFormat| {
            shared.count(|s| s.requests += 1);
            shared.fault(&format!("format_refused:{format:?}"));
        };
        let cap = Some(shared.config.prompt.max_completion_tokens);
        match shared
            .format
            .chat(&shared.client, conversation, &shared.schema, cap, refused)
        {
            Ok(reply) => {
                if reply.prompt_dropped {
                    shared.fault("prompt_dropped");
                }
                shared.count(|s| {
                    if reply.from_cache {
                        s.cache_hits += 1;
                    } else {
                        s.requests += 1 + u64::from(reply.retries);
                    }
                    s.retries += u64::from(reply.retries);
                    s.prompt_tokens += reply.usage.prompt_tokens;
                    s.completion_tokens += reply.usage.completion_tokens;
                });
                Ok(Some(reply))
            }
            Err(LlmError::RetriesExhausted {
                unreachable: false,
                attempts,
                ..
            }) => {
                shared.count(|s| {
                    s.requests += u64::from(attempts);
                    s.retries += u64::from(attempts.saturating_sub(1));
                });
                shared.fault("request_failed");
                Ok(None)
            }
            Err(e) => Err(SceneError::Config(format!("room classifier (LLM): {e}"))),
        }
    }
}

impl spatialnav_scenes::ssg::viewpoint_rooms::ObjectRoomClassifier for LlmRoomClassifier {
    fn classify_names(&self, names: &[String]) -> spatialnav_scenes::Result<(RoomType, f64)> {
        self.classify_objects(names)
    }
}

impl RoomClassifier for LlmRoomClassifier {
    fn classify(&self, room: &RoomEvidence) -> spatialnav_scenes::Result<(RoomType, f64)> {
        let vars = self.room_vars(room)?;
        let pictured = !vars.views.is_empty();
        self.decide(vars, pictured, || {
            self.shared
                .fallback()
                .classify(room)
                .unwrap_or((RoomType::OtherRoom, 0.0))
        })
    }
}

/// Up to `n` of `viewpoints`: the one nearest the outline's vertex mean first, then each
/// next the farthest (in the plane) from those chosen.
fn spread_viewpoints(polygon: &[[f64; 2]], viewpoints: &[[f64; 3]], n: usize) -> Vec<[f64; 3]> {
    if viewpoints.is_empty() || n == 0 {
        return Vec::new();
    }
    let k = polygon.len().max(1) as f64;
    let centre = [
        polygon.iter().map(|p| p[0]).sum::<f64>() / k,
        polygon.iter().map(|p| p[1]).sum::<f64>() / k,
    ];
    let d2 = |a: [f64; 3], b: [f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let first = viewpoints
        .iter()
        .copied()
        .min_by(|a, b| d2(*a, centre).total_cmp(&d2(*b, centre)))
        .expect("not empty");
    let mut chosen = vec![first];
    while chosen.len() < n.min(viewpoints.len()) {
        let far = viewpoints
            .iter()
            .copied()
            .map(|v| {
                let near = chosen
                    .iter()
                    .map(|c| d2(v, [c[0], c[1]]))
                    .fold(f64::INFINITY, f64::min);
                (v, near)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .expect("not empty");
        if far.1 <= 0.0 {
            break;
        }
        chosen.push(far.0);
    }
    chosen
}

/// Four square views tiled clockwise from the top left: view 0 top left, 1 top right, 2
/// bottom right, 3 bottom left.
fn mosaic(views: &[Frame]) -> Image {
    let s = views[0].width as usize;
    let w = 2 * s;
    let mut rgb = vec![0u8; w * w * 3];
    for (k, v) in views.iter().take(4).enumerate() {
        let (ox, oy) = [(0, 0), (s, 0), (s, s), (0, s)][k];
        for y in 0..s {
            let src = &v.rgb[y * s * 3..(y + 1) * s * 3];
            let at = ((oy + y) * w + ox) * 3;
            rgb[at..at + s * 3].copy_from_slice(src);
        }
    }
    Image {
        width: w as u32,
        height: w as u32,
        rgb,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_prompt_loads_and_reads_only_known_variables() {
        let p = RoomPrompt::embedded();
        assert_eq!(p.id(), "room-classifier/v1");
        let known = ["area", "objects", "problem", "views", "vocabulary"];
        for t in [&p.system, &p.user, &p.correction] {
            for name in t.names() {
                assert!(known.contains(&name.as_str()), "unknown variable {name}");
            }
        }
        assert!(p.user.names().contains(&"vocabulary".to_string()));
        assert!(p.correction.names().contains(&"problem".to_string()));
    }

    #[test]
    fn the_schema_is_an_enum_of_the_vocabulary() {
        let v = default_vocabulary();
        assert_eq!(v.len(), 29);
        let s = room_schema(&v);
        let names = s["properties"]["room_type"]["enum"].as_array().unwrap();
        assert_eq!(names.len(), 29);
        assert_eq!(names[0], "bathroom");
        assert!(!names.contains(&json!("junk")));
        assert_eq!(s["required"], json!(["room_type"]));
    }

    #[test]
    fn replies_are_read_or_rejected_with_a_reason() {
        let v = default_vocabulary();
        let read = |c: &str| read_room_type(c, false, &v);
        assert_eq!(read(r#"{"room_type": "kitchen"}"#), Ok(RoomType::Kitchen));
        assert_eq!(
            read("```json\n{\"room_type\": \"Living_Room\"}\n```"),
            Ok(RoomType::LivingRoom)
        );
        assert_eq!(read("It is a dining room."), Ok(RoomType::DiningRoom));
        assert_eq!(
            read(r#"{"room_type": "spaceship"}"#),
            Err(RoomProblem::NotInVocabulary("spaceship".into()))
        );
        assert_eq!(read(r#"{"type": "kitchen"}"#).unwrap_err().fault(), "parse");
        assert_eq!(read("a kitchen or a bedroom").unwrap_err().fault(), "parse");
        assert_eq!(read("no idea").unwrap_err().fault(), "parse");
        // Whole words only: "barbecue" names no bar.
        assert_eq!(
            read("the barbecue is out here on the porch"),
            Ok(RoomType::Porch)
        );
        assert_eq!(read_room_type("no", true, &v), Err(RoomProblem::Refusal));
        // Outside a smaller vocabulary.
        assert_eq!(
            read_room_type(r#"{"room_type": "kitchen"}"#, false, &[RoomType::Bedroom]),
            Err(RoomProblem::NotInVocabulary("kitchen".into()))
        );
    }

    #[test]
    fn objects_are_counted_and_viewpoints_spread() {
        assert_eq!(
            count_names(["chair", "bed", "chair", "lamp", "chair"].into_iter()),
            "chair (3), bed, lamp"
        );
        let square = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
        let vps = [
            [0.1, 0.1, 1.5],
            [2.1, 2.0, 1.5],
            [3.9, 3.9, 1.5],
            [0.2, 0.3, 1.5],
        ];
        let got = spread_viewpoints(&square, &vps, 2);
        assert_eq!(got, vec![[2.1, 2.0, 1.5], [0.1, 0.1, 1.5]]);
        assert!(spread_viewpoints(&square, &[], 2).is_empty());
        assert_eq!(spread_viewpoints(&square, &vps, 9).len(), 4);
    }
}
