//! The LLM client from Python: the same client, cache and replay the Rust policies use, so a
//! Python policy asks a model with retries, the bound on requests in flight and the cache,
//! and with the GIL released while it waits.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyString};
use spatialnav_env::observe::observer::Image;
use spatialnav_policies::llm::{ContentPart, ImageDetail, Role};
use spatialnav_policies::{
    CacheMode, ChatRequest, LlmClient as RustClient, LlmConfig, Message, ResponseCache,
};

use crate::errors::to_py;

/// A client of one OpenAI-compatible chat-completions endpoint.
#[pyclass(name = "LlmClient", frozen, module = "spatialnav._core")]
pub struct LlmClient {
    pub(crate) inner: Arc<RustClient>,
}

#[pymethods]
impl LlmClient {
    /// A client: `base_url` defaults to `OPENAI_BASE_URL` (else OpenAI's), `model` to
    /// `SPATIALNAV_LLM_MODEL`, the key is read from the variable `api_key_env` names at each
    /// request and never stored. `cache` is a folder of cached replies; `replay` only reads
    /// it and fails on a miss. `in_flight_of` is another client whose bound on requests in
    /// flight this one shares (a sweep's cells on one endpoint).
    #[new]
    #[pyo3(signature = (model=None, base_url=None, api_key_env=None, timeout=None, max_in_flight=None, max_retries=None, retry_budget=None, temperature=None, seed=None, max_completion_tokens=None, max_tokens=None, reasoning_effort=None, cache=None, replay=false, backoff_base=None, backoff_cap=None, in_flight_of=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        model: Option<String>,
        base_url: Option<String>,
        api_key_env: Option<String>,
        timeout: Option<f64>,
        max_in_flight: Option<usize>,
        max_retries: Option<u32>,
        retry_budget: Option<u64>,
        temperature: Option<f64>,
        seed: Option<u64>,
        max_completion_tokens: Option<u32>,
        max_tokens: Option<u32>,
        reasoning_effort: Option<String>,
        cache: Option<PathBuf>,
        replay: bool,
        backoff_base: Option<f64>,
        backoff_cap: Option<f64>,
        in_flight_of: Option<PyRef<'_, LlmClient>>,
    ) -> PyResult<Self> {
        let mut c = LlmConfig::from_env();
        let seconds = |name: &str, s: f64| {
            if s.is_finite() && s > 0.0 {
                Ok(Duration::from_secs_f64(s))
            } else {
                Err(to_py(format!("{name}={s}: expected more than 0 seconds")))
            }
        };
        if let Some(v) = model {
            c.model = v;
        }
        if let Some(v) = base_url {
            c.base_url = v;
        }
        if let Some(v) = api_key_env {
            c.api_key_env = v;
        }
        if let Some(v) = timeout {
            c.timeout = seconds("timeout", v)?;
        }
        if let Some(v) = max_in_flight {
            c.max_in_flight = v;
        }
        if let Some(v) = max_retries {
            c.max_retries = v;
        }
        if let Some(v) = retry_budget {
            c.retry_budget = v;
        }
        if let Some(v) = temperature {
            c.temperature = v;
        }
        if let Some(v) = backoff_base {
            c.backoff_base = seconds("backoff_base", v)?;
        }
        if let Some(v) = backoff_cap {
            c.backoff_cap = seconds("backoff_cap", v)?;
        }
        c.seed = seed.or(c.seed);
        c.max_completion_tokens = max_completion_tokens.or(c.max_completion_tokens);
        c.max_tokens = max_tokens.or(c.max_tokens);
        c.reasoning_effort = reasoning_effort.or(c.reasoning_effort);
        let mut client = RustClient::new(c).map_err(to_py)?;
        match (cache, replay) {
            (Some(dir), replay) => {
                let mode = if replay {
                    CacheMode::Replay
                } else {
                    CacheMode::ReadWrite
                };
                client = client.with_cache(ResponseCache::new(dir, mode));
            }
            (None, true) => return Err(to_py("replay reads a cache: give the cache folder too")),
            (None, false) => {}
        }
        if let Some(other) = in_flight_of {
            client = client.sharing_bound_with(&other.inner);
        }
        Ok(Self {
            inner: Arc::new(client),
        })
    }

    /// The model asked.
    #[getter]
    fn model(&self) -> String {
        self.inner.config().model.clone()
    }

    /// The base URL.
    #[getter]
    fn base_url(&self) -> String {
        self.inner.config().base_url.clone()
    }

    /// The environment variable the key is read from.
    #[getter]
    fn api_key_env(&self) -> String {
        self.inner.config().api_key_env.clone()
    }

    /// Whether the client only replays its cache.
    #[getter]
    fn is_replay(&self) -> bool {
        self.inner.is_replay()
    }

    /// Checks that an OpenAI-compatible server answers, takes the key and serves the model:
    /// `GET <base>/models`, or where it has none, one chat request of at most 1 token; raises
    /// with the URL otherwise ("model not found" names the models it serves).
    fn check(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| self.inner.check_endpoint()).map_err(to_py)
    }

    /// Asks the model. `messages` are `{"role", "content"}` dicts; a content is a string or a
    /// list of parts: strings, `{"type": "text", "text"}`, PNG `bytes`, `(H, W, 3)` uint8
    /// arrays, or `{"type": "image", "png": bytes, "detail": "low"|"high"|"auto"}`.
    /// `response_format` is sent as given (a dict). Returns `{"content", "refused",
    /// "prompt_tokens", "completion_tokens", "from_cache", "retries", "latency_s",
    /// "finish_reason", "prompt_dropped"}` (`finish_reason` is `"length"` when the cap cut
    /// the reply, `None` when the server did not say; `prompt_dropped`: the server reported
    /// far fewer prompt tokens than the prompt has).
    #[pyo3(signature = (messages, response_format=None))]
    fn chat<'py>(
        &self,
        py: Python<'py>,
        messages: &Bound<'py, PyList>,
        response_format: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut request = ChatRequest::new(
            messages
                .iter()
                .map(|m| message_from_py(&m))
                .collect::<PyResult<Vec<_>>>()?,
        );
        if let Some(f) = response_format {
            request.response_format = Some(json_from_py(py, f)?);
        }
        let reply = py.detach(|| self.inner.chat(&request)).map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item("content", reply.content)?;
        d.set_item("refused", reply.refused)?;
        d.set_item("prompt_tokens", reply.usage.prompt_tokens)?;
        d.set_item("completion_tokens", reply.usage.completion_tokens)?;
        d.set_item("from_cache", reply.from_cache)?;
        d.set_item("retries", reply.retries)?;
        d.set_item("latency_s", reply.latency_s)?;
        d.set_item("finish_reason", reply.finish_reason)?;
        d.set_item("prompt_dropped", reply.prompt_dropped)?;
        Ok(d)
    }

    /// What the client has done: `{"requests", "cache_hits", "retries", "failures",
    /// "prompt_tokens", "completion_tokens"}`.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.stats();
        let d = PyDict::new(py);
        d.set_item("requests", s.requests)?;
        d.set_item("cache_hits", s.cache_hits)?;
        d.set_item("retries", s.retries)?;
        d.set_item("failures", s.failures)?;
        d.set_item("prompt_tokens", s.usage.prompt_tokens)?;
        d.set_item("completion_tokens", s.usage.completion_tokens)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let c = self.inner.config();
        format!("LlmClient(model={:?}, base_url={:?})", c.model, c.base_url)
    }
}

/// A Python value as JSON (through `json.dumps`, so any JSON-able value works).
pub fn json_from_py(py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    let text: String = py
        .import("json")?
        .call_method1("dumps", (value,))?
        .extract()?;
    serde_json::from_str(&text).map_err(to_py)
}

fn message_from_py(m: &Bound<'_, PyAny>) -> PyResult<Message> {
    let role: String = m.get_item("role")?.extract()?;
    let role = match role.as_str() {
        "system" => Role::System,
        "user" => Role::User,
        "assistant" => Role::Assistant,
        other => {
            return Err(to_py(format!(
                "message role {other:?}: expected system, user or assistant"
            )))
        }
    };
    let content = m.get_item("content")?;
    let parts = if let Ok(text) = content.cast::<PyString>() {
        vec![ContentPart::Text(text.to_string())]
    } else {
        content
            .try_iter()?
            .map(|p| part_from_py(&p?))
            .collect::<PyResult<Vec<_>>>()?
    };
    Ok(Message {
        role,
        content: parts,
    })
}

fn part_from_py(p: &Bound<'_, PyAny>) -> PyResult<ContentPart> {
    if let Ok(text) = p.cast::<PyString>() {
        return Ok(ContentPart::Text(text.to_string()));
    }
    if let Ok(bytes) = p.cast::<PyBytes>() {
        return Ok(ContentPart::Image {
            png: bytes.as_bytes().to_vec(),
            detail: ImageDetail::Low,
        });
    }
    if let Ok(array) = p.extract::<PyReadonlyArray3<'_, u8>>() {
        let shape = array.shape();
        if shape[2] != 3 {
            return Err(to_py(format!(
                "an image part must be (H, W, 3) uint8, not {shape:?}"
            )));
        }
        let image = Image {
            width: shape[1] as u32,
            height: shape[0] as u32,
            rgb: array.as_array().iter().copied().collect(),
        };
        return Ok(ContentPart::Image {
            png: image.png().map_err(to_py)?,
            detail: ImageDetail::Low,
        });
    }
    let kind: String = p.get_item("type")?.extract()?;
    match kind.as_str() {
        "text" => Ok(ContentPart::Text(p.get_item("text")?.extract()?)),
        "image" => {
            let detail = match p.get_item("detail").ok() {
                None => ImageDetail::Low,
                Some(d) => match d.extract::<String>()?.as_str() {
                    "low" => ImageDetail::Low,
                    "high" => ImageDetail::High,
                    "auto" => ImageDetail::Auto,
                    other => {
                        return Err(to_py(format!(
                            "image detail {other:?}: expected low, high or auto"
                        )))
                    }
                },
            };
            Ok(ContentPart::Image {
                png: p.get_item("png")?.extract()?,
                detail,
            })
        }
        other => Err(to_py(format!(
            "message part type {other:?}: expected text or image"
        ))),
    }
}

/// The completion cap a run of `policy` sends: `None` for a registered policy that asks no
/// LLM; for an LLM policy `override_cap` (what `--llm-max-tokens` sets) when given, else its
/// prompt template's `max_completion_tokens` (the folder `template_dir` when given); for a
/// Python policy class, `override_cap`.
#[pyfunction]
#[pyo3(signature = (policy, override_cap=None, template_dir=None))]
pub fn policy_max_tokens(
    policy: &Bound<'_, PyAny>,
    override_cap: Option<u32>,
    template_dir: Option<PathBuf>,
) -> PyResult<Option<u32>> {
    let Ok(name) = policy.extract::<String>() else {
        return Ok(override_cap);
    };
    let Some(embedded) = spatialnav_policies::PromptTemplate::embedded(&name) else {
        spatialnav_policies::PolicyRegistry::default()
            .needs_llm(&name)
            .map_err(to_py)?;
        return Ok(None);
    };
    if override_cap.is_some() {
        return Ok(override_cap);
    }
    let template = match template_dir {
        Some(dir) => spatialnav_policies::PromptTemplate::load(&dir).map_err(to_py)?,
        None => embedded,
    };
    Ok(Some(template.max_completion_tokens))
}

/// The prompt template an LLM policy runs with (the folder `template_dir` when given, else its
/// embedded one) as a run records it: `{"template": "<policy>/<version>", "sha256": …}`;
/// `None` for a policy that has no prompt. With `observation` (settings), fails unless the
/// template shows every component those settings give, as the run would fail when it starts.
#[pyfunction]
#[pyo3(signature = (policy, template_dir=None, observation=None))]
pub fn prompt_template(
    py: Python<'_>,
    policy: &str,
    template_dir: Option<PathBuf>,
    observation: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<Py<PyDict>>> {
    if template_dir.is_none() && spatialnav_policies::PromptTemplate::embedded(policy).is_none() {
        return Ok(None);
    }
    let template = crate::rollout::llm_template(py, policy, template_dir, observation)?;
    let d = PyDict::new(py);
    d.set_item("template", template.id())?;
    d.set_item("sha256", &template.sha256)?;
    Ok(Some(d.unbind()))
}
