//! The LLM client against a loopback OpenAI-compatible server written here: deterministic
//! replies, and faults injected from a per-request script.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use spatialnav_policies::llm::{
    CacheMode, ChatRequest, ContentPart, ImageDetail, LlmClient, LlmConfig, LlmError, Message,
    ResponseCache, Role,
};

/// What the server does with one request.
#[derive(Debug, Clone)]
enum Reply {
    /// 200 with a reply derived from the request.
    Ok,
    /// 429 with `Retry-After: <secs>`.
    TooMany(u64),
    /// 503 with `Retry-After: <secs>` (a decimal here).
    Unavailable(&'static str),
    /// 500 with an error body.
    ServerError,
    /// A good reply, but only after this long.
    Slow(Duration),
    /// 200 whose JSON body is cut in half (the framing is right, the JSON is not).
    TornJson,
    /// 200 that announces a full body and closes the connection half-way through it.
    CutOff,
    /// 400 with this error message.
    BadRequest(&'static str),
    /// 404 with a plain-text body, as a server that is not OpenAI-compatible answers.
    NotFound,
    /// 401 whose message echoes the request's `Authorization` header back.
    EchoAuth,
}

/// One request as the server saw it.
#[derive(Debug, Clone)]
struct Seen {
    at: Instant,
    authorization: Option<String>,
    body: Value,
}

#[derive(Default)]
struct State {
    script: Mutex<VecDeque<Reply>>,
    seen: Mutex<Vec<Seen>>,
    active: AtomicUsize,
    max_active: AtomicUsize,
    /// Latency added to every reply.
    delay: Mutex<Duration>,
}

struct Server {
    url: String,
    state: Arc<State>,
}

impl Server {
    fn start(script: Vec<Reply>) -> Server {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let url = format!("http://{}/v1", listener.local_addr().unwrap());
        let state = Arc::new(State::default());
        *state.script.lock().unwrap() = script.into();
        let shared = Arc::clone(&state);
        thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                let state = Arc::clone(&shared);
                thread::spawn(move || serve(stream, &state));
            }
        });
        Server { url, state }
    }

    fn with_delay(self, delay: Duration) -> Server {
        *self.state.delay.lock().unwrap() = delay;
        self
    }

    fn requests(&self) -> Vec<Seen> {
        self.state.seen.lock().unwrap().clone()
    }

    fn max_active(&self) -> usize {
        self.state.max_active.load(Ordering::SeqCst)
    }
}

fn serve(stream: TcpStream, state: &State) {
    let now = state.active.fetch_add(1, Ordering::SeqCst) + 1;
    state.max_active.fetch_max(now, Ordering::SeqCst);
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut length = 0usize;
    let mut authorization = None;
    let mut line = String::new();
    loop {
        line.clear();
        if reader.read_line(&mut line).unwrap_or(0) == 0 {
            state.active.fetch_sub(1, Ordering::SeqCst);
            return;
        }
        let l = line.trim_end();
        if l.is_empty() {
            break;
        }
        if let Some((name, value)) = l.split_once(':') {
            match name.to_ascii_lowercase().as_str() {
                "content-length" => length = value.trim().parse().unwrap(),
                "authorization" => authorization = Some(value.trim().to_string()),
                _ => {}
            }
        }
    }
    let mut body = vec![0; length];
    reader.read_exact(&mut body).unwrap();
    let body: Value = serde_json::from_slice(&body).unwrap();
    let reply = state
        .script
        .lock()
        .unwrap()
        .pop_front()
        .unwrap_or(Reply::Ok);
    state.seen.lock().unwrap().push(Seen {
        at: Instant::now(),
        authorization: authorization.clone(),
        body: body.clone(),
    });
    let delay = *state.delay.lock().unwrap(); // not held while sleeping: replies overlap
    thread::sleep(delay);
    let good = good_reply(&body).to_string();
    let error = |m: &str| json!({"error": {"message": m, "type": "test"}}).to_string();
    let (status, extra, text, cut) = match reply {
        Reply::Ok => (200, "", good, None),
        Reply::TooMany(s) => (
            429,
            "",
            error("slow down"),
            Some(format!("Retry-After: {s}\r\n")),
        ),
        Reply::Unavailable(s) => (
            503,
            "",
            error("loading"),
            Some(format!("Retry-After: {s}\r\n")),
        ),
        Reply::ServerError => (500, "", error("internal"), None),
        Reply::Slow(d) => {
            thread::sleep(d);
            (200, "", good, None)
        }
        Reply::TornJson => {
            let half = good[..good.len() / 2].to_string();
            (200, "", half, None)
        }
        Reply::CutOff => (200, "cut", good, None),
        Reply::BadRequest(m) => (400, "", error(m), None),
        Reply::NotFound => (404, "", "Not Found".to_string(), None),
        Reply::EchoAuth => {
            let m = format!("invalid key in {authorization:?}");
            (401, "", error(&m), None)
        }
    };
    // The request is over once the reply starts: the client still holds its slot until it has
    // read the reply, so counting down here never undercounts what is in flight.
    state.active.fetch_sub(1, Ordering::SeqCst);
    let mut out = stream;
    let head = format!(
        "HTTP/1.1 {status} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\n{}Connection: close\r\n\r\n",
        text.len(),
        cut.unwrap_or_default()
    );
    let _ = out.write_all(head.as_bytes());
    let sent = if extra == "cut" {
        &text.as_bytes()[..text.len() / 2]
    } else {
        text.as_bytes()
    };
    let _ = out.write_all(sent);
    let _ = out.flush();
}

/// A reply derived from the request: it echoes the last message's text, and counts the body's
/// messages as prompt tokens.
fn good_reply(body: &Value) -> Value {
    let messages = body["messages"].as_array().unwrap();
    let last = &messages.last().unwrap()["content"];
    let text = last
        .as_str()
        .map_or_else(|| last.to_string(), str::to_string);
    json!({
        "id": "x", "object": "chat.completion", "model": body["model"],
        "choices": [{"index": 0, "message": {"role": "assistant", "content": format!("echo: {text}")}, "finish_reason": "stop"}],
        "usage": {"prompt_tokens": 10 * messages.len(), "completion_tokens": 7, "total_tokens": 10 * messages.len() + 7},
    })
}

fn config(url: &str) -> LlmConfig {
    LlmConfig {
        base_url: url.to_string(),
        model: "test-model".to_string(),
        api_key_env: "SPATIALNAV_TEST_UNSET_KEY".to_string(),
        timeout: Duration::from_secs(3),
        max_retries: 3,
        backoff_base: Duration::from_millis(1),
        backoff_cap: Duration::from_millis(5),
        ..LlmConfig::default()
    }
}

fn request(text: &str) -> ChatRequest {
    ChatRequest::new(vec![Message::system("You navigate."), Message::user(text)])
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spatialnav-llm-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Every file under `dir`, read as text.
fn files_text(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(std::fs::read_to_string(&p).unwrap());
            }
        }
    }
    out
}

#[test]
fn a_chat_parses_content_and_usage_and_sends_the_settings() {
    let server = Server::start(vec![]);
    let client = LlmClient::new(LlmConfig {
        seed: Some(7),
        max_completion_tokens: Some(64),
        reasoning_effort: Some("low".into()),
        ..config(&server.url)
    })
    .unwrap();
    let req = ChatRequest::new(vec![Message {
        role: Role::User,
        content: vec![
            ContentPart::Text("where now?".into()),
            ContentPart::Image {
                png: vec![0x89, b'P', b'N', b'G'],
                detail: ImageDetail::Low,
            },
        ],
    }])
    .with_response_format(json!({"type": "json_object"}));
    let reply = client.chat(&req).unwrap();
    assert!(reply.content.starts_with("echo: "), "{}", reply.content);
    assert!(reply.content.contains("where now?"));
    assert_eq!(
        (reply.usage.prompt_tokens, reply.usage.completion_tokens),
        (10, 7)
    );
    assert!(!reply.from_cache);
    assert_eq!(reply.retries, 0);
    let seen = server.requests();
    assert_eq!(seen.len(), 1);
    let b = &seen[0].body;
    assert_eq!(b["model"], "test-model");
    assert_eq!(b["temperature"], 0.0);
    assert_eq!(b["seed"], 7);
    assert_eq!(b["max_completion_tokens"], 64);
    assert_eq!(b["reasoning_effort"], "low");
    assert_eq!(b["response_format"]["type"], "json_object");
    let image = &b["messages"][0]["content"][1]["image_url"];
    assert_eq!(image["url"], "data:image/png;base64,iVBORw==");
    assert_eq!(image["detail"], "low");
    assert_eq!(
        seen[0].authorization, None,
        "no key set, no Authorization header"
    );
    let stats = client.stats();
    assert_eq!((stats.requests, stats.usage.total()), (1, 17));
}

#[test]
fn the_key_is_sent_as_a_bearer_token_when_its_variable_is_set() {
    std::env::set_var("SPATIALNAV_TEST_BEARER_KEY", "FAKE-TEST-KEY-bearer");
    let server = Server::start(vec![]);
    let client = LlmClient::new(LlmConfig {
        api_key_env: "SPATIALNAV_TEST_BEARER_KEY".into(),
        ..config(&server.url)
    })
    .unwrap();
    client.chat(&request("hi")).unwrap();
    assert_eq!(
        server.requests()[0].authorization.as_deref(),
        Some("Bearer FAKE-TEST-KEY-bearer")
    );
}

#[test]
fn a_429_is_retried_no_sooner_than_its_retry_after() {
    let server = Server::start(vec![Reply::TooMany(1), Reply::Ok]);
    let client = LlmClient::new(config(&server.url)).unwrap();
    let reply = client.chat(&request("hi")).unwrap();
    assert_eq!(reply.retries, 1);
    let seen = server.requests();
    assert_eq!(seen.len(), 2);
    let gap = seen[1].at - seen[0].at;
    assert!(gap >= Duration::from_secs(1), "retried after {gap:?}");
    assert_eq!(client.stats().retries, 1);
}

#[test]
fn a_503_is_retried_no_sooner_than_its_retry_after() {
    let server = Server::start(vec![Reply::Unavailable("0.3"), Reply::Ok]);
    let client = LlmClient::new(config(&server.url)).unwrap();
    assert_eq!(client.chat(&request("hi")).unwrap().retries, 1);
    let seen = server.requests();
    let gap = seen[1].at - seen[0].at;
    assert!(gap >= Duration::from_millis(300), "retried after {gap:?}");
}

#[test]
fn server_errors_are_retried_up_to_the_limit_then_fail_clearly() {
    let server = Server::start(vec![Reply::ServerError; 10]);
    let client = LlmClient::new(config(&server.url)).unwrap();
    let err = client.chat(&request("hi")).unwrap_err();
    assert!(
        matches!(
            err,
            LlmError::RetriesExhausted {
                attempts: 4,
                unreachable: false,
                ..
            }
        ),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.contains("HTTP 500") && text.contains("internal"),
        "{text}"
    );
    assert!(text.contains(&server.url), "{text}");
    assert_eq!(server.requests().len(), 4);
    let stats = client.stats();
    assert_eq!((stats.requests, stats.retries, stats.failures), (4, 3, 1));
}

#[test]
fn a_slow_reply_times_out_and_is_retried() {
    let server = Server::start(vec![Reply::Slow(Duration::from_millis(1500)), Reply::Ok]);
    let client = LlmClient::new(LlmConfig {
        timeout: Duration::from_millis(400),
        ..config(&server.url)
    })
    .unwrap();
    let start = Instant::now();
    let reply = client.chat(&request("hi")).unwrap();
    assert_eq!(reply.retries, 1);
    assert!(
        start.elapsed() < Duration::from_millis(1400),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(server.requests().len(), 2);
}

#[test]
fn a_slow_reply_past_every_attempt_fails_naming_the_timeout() {
    let slow = Reply::Slow(Duration::from_millis(800));
    let server = Server::start(vec![slow.clone(), slow]);
    let client = LlmClient::new(LlmConfig {
        timeout: Duration::from_millis(200),
        max_retries: 1,
        ..config(&server.url)
    })
    .unwrap();
    let err = client.chat(&request("hi")).unwrap_err().to_string();
    assert!(
        err.contains("timed out") && err.contains("2 attempts"),
        "{err}"
    );
}

#[test]
fn a_truncated_body_is_an_error_that_is_retried_and_counted() {
    let server = Server::start(vec![Reply::TornJson, Reply::CutOff, Reply::Ok]);
    let client = LlmClient::new(config(&server.url)).unwrap();
    let reply = client.chat(&request("hi")).unwrap();
    assert_eq!(reply.retries, 2);
    assert_eq!(reply.content, "echo: hi");
    assert_eq!(client.stats().retries, 2);

    let server = Server::start(vec![Reply::TornJson; 3]);
    let client = LlmClient::new(LlmConfig {
        max_retries: 2,
        ..config(&server.url)
    })
    .unwrap();
    let err = client.chat(&request("hi")).unwrap_err().to_string();
    assert!(err.contains("malformed reply"), "{err}");
}

#[test]
fn a_400_fails_at_once_with_the_servers_message() {
    let server = Server::start(vec![Reply::BadRequest("temperature must be at most 2")]);
    let client = LlmClient::new(config(&server.url)).unwrap();
    let err = client.chat(&request("hi")).unwrap_err();
    assert!(
        matches!(err, LlmError::Status { status: 400, .. }),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.contains("HTTP 400") && text.contains("temperature must be at most 2"),
        "{text}"
    );
    assert_eq!(server.requests().len(), 1, "a 400 is not retried");
    // A 400 that says the model does not exist is the model-not-found error, with the
    // server's own words.
    let server = Server::start(vec![Reply::BadRequest("model 'nope' does not exist")]);
    let client = LlmClient::new(config(&server.url)).unwrap();
    let err = client.chat(&request("hi")).unwrap_err();
    assert!(matches!(err, LlmError::ModelNotFound { .. }), "{err:?}");
    assert!(
        err.to_string().contains("model 'nope' does not exist"),
        "{err}"
    );
    assert_eq!(server.requests().len(), 1, "a 400 is not retried");
    assert_eq!(client.stats().retries, 0);
}

#[test]
fn an_endpoint_that_is_not_openai_compatible_fails_at_once_naming_the_url() {
    let server = Server::start(vec![Reply::NotFound]);
    let client = LlmClient::new(config(&server.url)).unwrap();
    let err = client.chat(&request("hi")).unwrap_err().to_string();
    let url = format!("{}/chat/completions", server.url);
    assert!(
        err.contains(&url) && err.contains("HTTP 404") && err.contains("Not Found"),
        "{err}"
    );
    assert_eq!(server.requests().len(), 1);
}

#[test]
fn a_401_without_a_key_says_which_variable_is_unset() {
    let server = Server::start(vec![Reply::EchoAuth]);
    let client = LlmClient::new(config(&server.url)).unwrap();
    let err = client.chat(&request("hi")).unwrap_err().to_string();
    assert!(
        err.contains("HTTP 401") && err.contains("SPATIALNAV_TEST_UNSET_KEY is not set"),
        "{err}"
    );
}

#[test]
fn an_unreachable_endpoint_is_retried_then_named() {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("http://127.0.0.1:{port}/v1");
    let client = LlmClient::new(LlmConfig {
        max_retries: 2,
        ..config(&url)
    })
    .unwrap();
    let err = client.chat(&request("hi")).unwrap_err();
    assert!(
        matches!(
            err,
            LlmError::RetriesExhausted {
                attempts: 3,
                unreachable: true,
                ..
            }
        ),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.contains(&url) && text.contains("connection failed"),
        "{text}"
    );
}

#[test]
fn https_endpoints_speak_tls_through_rings_provider() {
    // A TCP peer that records what the client sends first, then hangs up: a TLS client opens
    // with a handshake record (0x16), which needs the crypto provider the client is built with.
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("https://{}/v1", listener.local_addr().unwrap());
    let first = thread::spawn(move || {
        let (mut stream, _) = listener.accept().unwrap();
        let mut byte = [0u8; 1];
        std::io::Read::read_exact(&mut stream, &mut byte).unwrap();
        byte[0]
    });
    let client = LlmClient::new(LlmConfig {
        max_retries: 0,
        ..config(&url)
    })
    .unwrap();
    let err = client.chat(&request("hi")).unwrap_err();
    assert_eq!(first.join().unwrap(), 0x16, "not a TLS handshake");
    assert!(err.to_string().contains(&url), "{err}");
}

#[test]
fn the_retry_budget_is_shared_by_all_calls() {
    let server = Server::start(vec![Reply::ServerError; 20]);
    let client = LlmClient::new(LlmConfig {
        max_retries: 5,
        retry_budget: 3,
        ..config(&server.url)
    })
    .unwrap();
    let first = client.chat(&request("a")).unwrap_err();
    assert!(
        matches!(first, LlmError::RetryBudgetSpent { budget: 3, .. }),
        "{first:?}"
    );
    assert_eq!(server.requests().len(), 4);
    let second = client.chat(&request("b")).unwrap_err();
    assert!(
        matches!(second, LlmError::RetryBudgetSpent { .. }),
        "{second:?}"
    );
    assert_eq!(
        server.requests().len(),
        5,
        "no retries left for the second call"
    );
}

#[test]
fn requests_in_flight_never_exceed_the_bound() {
    let server = Server::start(vec![]).with_delay(Duration::from_millis(80));
    let client = LlmClient::new(LlmConfig {
        max_in_flight: 3,
        ..config(&server.url)
    })
    .unwrap();
    thread::scope(|s| {
        for i in 0..12 {
            let client = &client;
            s.spawn(move || client.chat(&request(&format!("q{i}"))).unwrap());
        }
    });
    assert_eq!(server.requests().len(), 12);
    let max = server.max_active();
    assert!(max <= 3, "{max} requests in flight with a bound of 3");
    assert!(
        max >= 2,
        "the bound should still let requests overlap (saw {max})"
    );
}

#[test]
fn the_bound_is_the_only_limit_on_parallel_requests() {
    // An LLM-bound run is latency-bound: 16 calls at bound 16 take about one latency, not 16.
    let latency = Duration::from_millis(400);
    let server = Server::start(vec![]).with_delay(latency);
    let client = LlmClient::new(LlmConfig {
        max_in_flight: 16,
        ..config(&server.url)
    })
    .unwrap();
    let start = Instant::now();
    thread::scope(|s| {
        for i in 0..16 {
            let client = &client;
            s.spawn(move || client.chat(&request(&format!("p{i}"))).unwrap());
        }
    });
    let wall = start.elapsed();
    assert!(wall < latency * 2, "16 parallel calls took {wall:?}");
    assert!(
        server.max_active() >= 12,
        "only {} at once",
        server.max_active()
    );
}

#[test]
fn a_cached_reply_makes_no_request_even_from_another_base_url() {
    let dir = temp_dir("cache-hit");
    let server = Server::start(vec![]);
    let client = LlmClient::new(config(&server.url))
        .unwrap()
        .with_cache(ResponseCache::new(&dir, CacheMode::ReadWrite));
    let first = client.chat(&request("hi")).unwrap();
    let second = client.chat(&request("hi")).unwrap();
    assert_eq!(
        server.requests().len(),
        1,
        "the second call is answered from the cache"
    );
    assert!(!first.from_cache && second.from_cache);
    assert_eq!(
        (first.content.as_str(), first.usage),
        (second.content.as_str(), second.usage)
    );
    assert_eq!(client.stats().cache_hits, 1);
    assert_eq!(client.stats().usage.total(), 2 * first.usage.total());

    let mirror = Server::start(vec![]);
    let other = LlmClient::new(config(&mirror.url))
        .unwrap()
        .with_cache(ResponseCache::new(&dir, CacheMode::ReadWrite));
    let third = other.chat(&request("hi")).unwrap();
    assert!(third.from_cache);
    assert_eq!(third.content, first.content);
    assert_eq!(mirror.requests().len(), 0);
    other.chat(&request("something else")).unwrap();
    assert_eq!(mirror.requests().len(), 1, "a different request misses");

    let replay = LlmClient::new(config(&mirror.url))
        .unwrap()
        .with_cache(ResponseCache::new(&dir, CacheMode::Replay));
    assert_eq!(replay.chat(&request("hi")).unwrap().usage, first.usage);
    assert_eq!(mirror.requests().len(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn concurrent_writers_of_one_entry_leave_a_whole_entry() {
    let dir = temp_dir("cache-concurrent");
    let server = Server::start(vec![]).with_delay(Duration::from_millis(20));
    let client = LlmClient::new(config(&server.url))
        .unwrap()
        .with_cache(ResponseCache::new(&dir, CacheMode::ReadWrite));
    thread::scope(|s| {
        for _ in 0..8 {
            s.spawn(|| client.chat(&request("same")).unwrap());
        }
    });
    let files = files_text(&dir);
    assert_eq!(files.len(), 1, "one entry, no temporary files left");
    let entry: Value = serde_json::from_str(&files[0]).unwrap();
    assert_eq!(entry["content"], "echo: same");
    assert_eq!(entry["key"], client.request_key(&request("same")));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn replay_with_an_empty_cache_fails_and_makes_no_request() {
    let dir = temp_dir("replay-miss");
    let server = Server::start(vec![]);
    let client = LlmClient::new(config(&server.url))
        .unwrap()
        .with_cache(ResponseCache::new(&dir, CacheMode::Replay));
    let err = client.chat(&request("hi")).unwrap_err();
    assert_eq!(
        err,
        LlmError::ReplayMiss {
            key: client.request_key(&request("hi"))
        }
    );
    assert_eq!(server.requests().len(), 0);
    assert!(!dir.exists(), "replay never writes");
}

#[test]
fn the_key_appears_in_no_error_debug_output_or_cache_file() {
    const KEY: &str = "FAKE-TEST-KEY-NEVER-WRITE-ME-not-a-real-key";
    std::env::set_var("SPATIALNAV_TEST_SECRET_KEY", KEY);
    let dir = temp_dir("key");
    let server = Server::start(vec![
        Reply::EchoAuth,
        Reply::ServerError,
        Reply::ServerError,
        Reply::Ok,
    ]);
    let cfg = LlmConfig {
        api_key_env: "SPATIALNAV_TEST_SECRET_KEY".into(),
        max_retries: 1,
        ..config(&server.url)
    };
    let client = LlmClient::new(cfg.clone())
        .unwrap()
        .with_cache(ResponseCache::new(&dir, CacheMode::ReadWrite));

    // The server echoes the Authorization header in its error message: it must be redacted.
    let echoed = client.chat(&request("a")).unwrap_err();
    assert!(server.requests()[0]
        .authorization
        .as_deref()
        .is_some_and(|a| a.contains(KEY)));
    assert!(matches!(echoed, LlmError::Status { status: 401, .. }));
    let gave_up = client.chat(&request("b")).unwrap_err();
    client.chat(&request("c")).unwrap();

    let mut texts = vec![
        echoed.to_string(),
        format!("{echoed:?}"),
        gave_up.to_string(),
        format!("{gave_up:?}"),
        format!("{client:?}"),
        format!("{cfg:?}"),
    ];
    assert!(texts[0].contains("[redacted]"), "{}", texts[0]);
    let files = files_text(&dir);
    assert_eq!(files.len(), 1);
    texts.extend(files);
    for t in &texts {
        assert!(!t.contains(KEY), "the key leaked into: {t}");
        assert!(
            !t.contains("NEVER-WRITE-ME"),
            "part of the key leaked into: {t}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
