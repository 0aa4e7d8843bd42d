//! The MLLM room classifier against a loopback OpenAI-compatible server written here, whose
//! answer is a function of the request: the enum contract, the correction and the fallback,
//! the json_schema downgrade, the cache, and pictures of a procedural house's rooms.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::Duration;

use serde_json::{json, Value};
use spatialnav_policies::llm::{CacheMode, LlmClient, LlmConfig, ResponseCache};
use spatialnav_policies::llm_policy::ReplyFormat;
use spatialnav_policies::{LlmRoomClassifier, RoomClassifierConfig};
use spatialnav_scenes::exploration::{explore, ExplorationConfig};
use spatialnav_scenes::ssg::floors::HistogramFloors;
use spatialnav_scenes::ssg::objects::LabelClusters;
use spatialnav_scenes::ssg::open_plan::FunctionalSplit;
use spatialnav_scenes::ssg::room_types::NaiveBayesRooms;
use spatialnav_scenes::ssg::rooms::WatershedRooms;
use spatialnav_scenes::ssg::SsgBuilder;
use spatialnav_scenes::{Category, RoomType};

/// The content the server answers to a request body (`None`: HTTP 500 naming json_schema, as
/// llama.cpp's server refuses it).
type Answer = dyn Fn(&Value) -> Option<String> + Send + Sync;

struct Server {
    url: String,
    seen: Arc<Mutex<Vec<Value>>>,
}

impl Server {
    fn start(answer: impl Fn(&Value) -> Option<String> + Send + Sync + 'static) -> Server {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let url = format!("http://{}/v1", listener.local_addr().unwrap());
        let seen = Arc::new(Mutex::new(Vec::new()));
        let answer: Arc<Answer> = Arc::new(answer);
        let log = seen.clone();
        thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                let (answer, log) = (answer.clone(), log.clone());
                thread::spawn(move || serve(stream, &*answer, &log));
            }
        });
        Server { url, seen }
    }

    fn requests(&self) -> Vec<Value> {
        self.seen.lock().unwrap().clone()
    }
}

fn serve(stream: TcpStream, answer: &Answer, log: &Mutex<Vec<Value>>) {
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut length = 0usize;
    let mut line = String::new();
    loop {
        line.clear();
        if reader.read_line(&mut line).unwrap_or(0) == 0 {
            return;
        }
        let l = line.trim_end();
        if l.is_empty() {
            break;
        }
        if let Some((name, value)) = l.split_once(':') {
            if name.eq_ignore_ascii_case("content-length") {
                length = value.trim().parse().unwrap();
            }
        }
    }
    let mut body = vec![0; length];
    reader.read_exact(&mut body).unwrap();
    let body: Value = serde_json::from_slice(&body).unwrap();
    log.lock().unwrap().push(body.clone());
    let (status, text) = match answer(&body) {
        Some(content) => (
            200,
            json!({
                "id": "x", "object": "chat.completion", "model": body["model"],
                "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
                "usage": {"prompt_tokens": 100, "completion_tokens": 5, "total_tokens": 105},
            })
            .to_string(),
        ),
        None => (
            500,
            json!({"error": {"message": "json_schema response_format is not supported", "type": "server_error"}})
                .to_string(),
        ),
    };
    let mut out = stream;
    let head = format!(
        "HTTP/1.1 {status} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        text.len()
    );
    let _ = out.write_all(head.as_bytes());
    let _ = out.write_all(text.as_bytes());
}

fn client(url: &str, cache: Option<PathBuf>) -> Arc<LlmClient> {
    let c = LlmClient::new(LlmConfig {
        base_url: url.to_string(),
        model: "test-model".to_string(),
        api_key_env: "SPATIALNAV_TEST_UNSET_KEY".to_string(),
        timeout: Duration::from_secs(5),
        max_retries: 1,
        backoff_base: Duration::from_millis(1),
        backoff_cap: Duration::from_millis(5),
        ..LlmConfig::default()
    })
    .unwrap();
    Arc::new(match cache {
        Some(dir) => c.with_cache(ResponseCache::new(dir, CacheMode::ReadWrite)),
        None => c,
    })
}

/// A small fallback model, so the tests need not train the default one.
fn small_model() -> NaiveBayesRooms {
    NaiveBayesRooms::procedural(4).unwrap()
}

fn classifier(client: Arc<LlmClient>) -> LlmRoomClassifier {
    LlmRoomClassifier::new(
        client,
        RoomClassifierConfig {
            fallback: Some(small_model()),
            ..RoomClassifierConfig::default()
        },
    )
    .unwrap()
}

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// The text of the last user message of a request body.
fn last_user_text(body: &Value) -> String {
    let m = body["messages"].as_array().unwrap().last().unwrap();
    match &m["content"] {
        Value::String(s) => s.clone(),
        Value::Array(parts) => parts
            .iter()
            .filter_map(|p| p["text"].as_str())
            .collect::<Vec<_>>()
            .join("\n"),
        other => other.to_string(),
    }
}

#[test]
fn an_answer_in_the_vocabulary_is_the_type_with_full_confidence() {
    let server = Server::start(|_| Some(r#"{"room_type": "kitchen"}"#.into()));
    let c = classifier(client(&server.url, None));
    let got = c
        .classify_objects(&names(&["coffee#table", "sofa", "sofa", "tv"]))
        .unwrap();
    assert_eq!(got, (RoomType::Kitchen, 1.0));
    let seen = server.requests();
    assert_eq!(seen.len(), 1);
    let format = &seen[0]["response_format"];
    assert_eq!(format["type"], "json_schema");
    let schema = &format["json_schema"]["schema"];
    let vocabulary = schema["properties"]["room_type"]["enum"]
        .as_array()
        .unwrap();
    assert_eq!(vocabulary.len(), 29);
    assert!(vocabulary.contains(&json!("living room")));
    let text = last_user_text(&seen[0]);
    assert!(text.contains("sofa (2), coffee table, tv"), "{text}");
    assert!(text.contains("Room types: bathroom, bedroom"), "{text}");
    let s = c.stats();
    assert_eq!((s.rooms, s.answered, s.fallbacks, s.requests), (1, 1, 0, 1));
    assert!(s.faults.is_empty(), "{:?}", s.faults);
}

#[test]
fn a_type_outside_the_vocabulary_is_corrected_once_then_the_fallback_is_taken() {
    let server = Server::start(|_| Some(r#"{"room_type": "spaceship"}"#.into()));
    let c = classifier(client(&server.url, None));
    let objects = names(&["bed", "nightstand", "lamp"]);
    let got = c.classify_objects(&objects).unwrap();
    let cats: Vec<Category> = objects.iter().map(|n| Category::from_raw_name(n)).collect();
    let (t, p, _) = small_model().best(&cats, None);
    assert_eq!(got, (t, p), "the naive Bayes guess");
    let seen = server.requests();
    assert_eq!(seen.len(), 2, "the question and one correction");
    let correction = &seen[1]["messages"].as_array().unwrap();
    assert_eq!(correction.len(), 4);
    assert_eq!(correction[2]["role"], "assistant");
    let text = last_user_text(&seen[1]);
    assert!(
        text.contains("\"spaceship\" is not one of the room types"),
        "{text}"
    );
    let s = c.stats();
    assert_eq!((s.answered, s.corrected, s.fallbacks), (0, 1, 1));
    assert_eq!(s.faults["invalid_room_type"], 2);
    assert_eq!(s.faults["fallback:naive-bayes"], 1);
}

#[test]
fn a_corrected_answer_is_taken() {
    let server = Server::start(|body| {
        let n = body["messages"].as_array().unwrap().len();
        Some(
            if n > 2 {
                r#"{"room_type": "bedroom"}"#
            } else {
                "I cannot tell."
            }
            .into(),
        )
    });
    let c = classifier(client(&server.url, None));
    assert_eq!(
        c.classify_objects(&names(&["bed"])).unwrap(),
        (RoomType::Bedroom, 1.0)
    );
    let s = c.stats();
    assert_eq!((s.answered, s.corrected, s.fallbacks), (1, 1, 0));
    assert_eq!(s.faults["parse"], 1);
}

#[test]
fn a_refused_json_schema_moves_the_run_to_json_object_once() {
    let server = Server::start(|body| {
        (body["response_format"]["type"] != "json_schema")
            .then(|| r#"{"room_type": "office"}"#.into())
    });
    let c = classifier(client(&server.url, None));
    assert_eq!(
        c.classify_objects(&names(&["desk"])).unwrap().0,
        RoomType::Office
    );
    // A copy for another scene shares the format the endpoint takes.
    let other = c.for_scene(&spatialnav_scenes::TriMesh::new());
    assert!(other.is_err() || other.unwrap().reply_format() == ReplyFormat::JsonObject);
    assert_eq!(
        c.classify_objects(&names(&["chair"])).unwrap().0,
        RoomType::Office
    );
    assert_eq!(c.reply_format(), ReplyFormat::JsonObject);
    let kinds: Vec<String> = server
        .requests()
        .iter()
        .map(|b| b["response_format"]["type"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(kinds, ["json_schema", "json_object", "json_object"]);
    let s = c.stats();
    assert_eq!(s.faults["format_refused:JsonSchema"], 1);
    assert_eq!(s.requests, 3);
}

#[test]
fn a_rerun_is_served_from_the_cache() {
    let dir = std::env::temp_dir().join(format!("spatialnav-room-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let server = Server::start(|_| Some(r#"{"room_type": "bathroom"}"#.into()));
    let objects = names(&["toilet", "sink"]);
    let first = classifier(client(&server.url, Some(dir.clone())));
    assert_eq!(
        first.classify_objects(&objects).unwrap().0,
        RoomType::Bathroom
    );
    let again = classifier(client(&server.url, Some(dir.clone())));
    assert_eq!(
        again.classify_objects(&objects).unwrap().0,
        RoomType::Bathroom
    );
    assert_eq!(server.requests().len(), 1);
    let s = again.stats();
    assert_eq!((s.requests, s.cache_hits, s.prompt_tokens), (0, 1, 100));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_unreachable_endpoint_ends_the_build_with_its_url() {
    // A port nothing listens on: bind one, then let it go.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let c = classifier(client(&format!("http://127.0.0.1:{port}/v1"), None));
    let e = c
        .classify_objects(&names(&["bed"]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("room classifier") && e.contains(&format!("127.0.0.1:{port}")),
        "{e}"
    );
}

#[test]
fn rooms_of_a_procedural_house_are_shown_as_pictures_and_typed_by_the_answer() {
    let server = Server::start(|_| Some(r#"{"room_type": "library"}"#.into()));
    let scene = spatialnav_scenes::house::generate(7, &Default::default()).unwrap();
    let viewpoints = scene.graph.positions();
    let cloud = explore(
        &scene.mesh,
        &viewpoints,
        &ExplorationConfig {
            points: 60_000,
            ..ExplorationConfig::default()
        },
    )
    .unwrap();
    let model = small_model();
    let llm = classifier(client(&server.url, None));
    let builder = SsgBuilder {
        voxel: 0.05,
        floors: Box::new(HistogramFloors::default()),
        objects: Box::new(LabelClusters::default()),
        rooms: Box::new(WatershedRooms::default()),
        splitter: Box::new(FunctionalSplit::new(model)),
        classifier: llm.scene_classifier(Some(&scene.mesh)).unwrap(),
        outline_tolerance: 0.08,
        stairs_voxels: 30,
    };
    let ssg = builder.build(scene.id(), &cloud, &viewpoints).unwrap();
    assert!(!ssg.rooms.is_empty());
    assert!(ssg
        .rooms
        .iter()
        .all(|r| r.room_type == RoomType::Library && r.type_confidence == 1.0));
    let s = llm.stats();
    assert_eq!(s.rooms as usize, ssg.rooms.len());
    assert!(s.with_images > 0, "{s:?}");
    let seen = server.requests();
    assert_eq!(seen.len(), ssg.rooms.len());
    let images: Vec<usize> = seen
        .iter()
        .map(|b| {
            b["messages"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|m| m["content"].as_array())
                .flatten()
                .filter(|p| p["type"] == "image_url")
                .count()
        })
        .collect();
    assert_eq!(
        images.iter().filter(|&&n| n > 0).count() as u64,
        s.with_images
    );
    assert!(images.iter().all(|&n| n <= 2), "{images:?}");
    let url = seen
        .iter()
        .flat_map(|b| b["messages"].as_array().unwrap().clone())
        .filter_map(|m| m["content"].as_array().cloned())
        .flatten()
        .find(|p| p["type"] == "image_url")
        .unwrap();
    assert!(url["image_url"]["url"]
        .as_str()
        .unwrap()
        .starts_with("data:image/png;base64,"));
    assert_eq!(url["image_url"]["detail"], "low");
}
