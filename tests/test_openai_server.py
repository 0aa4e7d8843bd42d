"""The loopback OpenAI-compatible server (``spatialnav.testing.openai_server``), over urllib."""

from __future__ import annotations

import importlib.util
import json
import sys
import time
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from http.client import IncompleteRead
from pathlib import Path

import pytest

try:
    from spatialnav.testing import openai_server
except ImportError:  # the compiled extension is missing: load the pure-Python module by path
    _PATH = Path(__file__).resolve().parent.parent / "py/python/spatialnav/testing/openai_server.py"
    _SPEC = importlib.util.spec_from_file_location("_spatialnav_openai_server", _PATH)
    openai_server = importlib.util.module_from_spec(_SPEC)
    sys.modules[_SPEC.name] = openai_server
    _SPEC.loader.exec_module(openai_server)

OpenAIServer = openai_server.OpenAIServer

ACTIONS = ["STOP", "n0", "n1", "n2", "n3"]
OBJECTS = ["none", "o7", "o9"]
SCHEMA = {
    "type": "object",
    "properties": {
        "thought": {"type": "string"},
        "action": {"type": "string", "enum": ACTIONS},
        "object": {"type": "string", "enum": OBJECTS},
    },
    "required": ["thought", "action"],
}


def call(url, body=None, headers=None, timeout=5.0):
    """(status, headers, raw bytes) of one request; POST when there is a body."""
    data = None if body is None else (body if isinstance(body, bytes) else json.dumps(body).encode())
    request = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"})
    for name, value in (headers or {}).items():
        request.add_header(name, value)
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            return response.status, response.headers, response.read()
    except urllib.error.HTTPError as err:
        with err:
            return err.code, err.headers, err.read()


def chat(server, messages, response_format=None, headers=None):
    body = {"model": "m", "messages": messages}
    if response_format is not None:
        body["response_format"] = response_format
    return call(f"{server.base_url}/chat/completions", body, headers)


def content_of(raw):
    return json.loads(raw)["choices"][0]["message"]["content"]


def user(text):
    return [{"role": "system", "content": "You navigate."}, {"role": "user", "content": text}]


def test_models_route_and_unknown_routes():
    with OpenAIServer(model="tiny") as server:
        assert server.base_url == f"http://127.0.0.1:{server.port}/v1"
        status, _, raw = call(f"{server.base_url}/models")
        assert status == 200
        assert json.loads(raw) == {"object": "list", "data": [{"id": "tiny", "object": "model"}]}
        status, _, raw = call(f"{server.base_url}/embeddings", {"input": "x"})
        assert status == 404 and json.loads(raw)["error"]["type"] == "not_found"
        status, _, raw = call(f"{server.base_url}/chat/completions", b"{not json")
        assert status == 400 and "error" in json.loads(raw)
        assert [r["status"] for r in server.requests] == [200, 404, 400]


def test_json_schema_choice_is_legal_deterministic_and_counted():
    fmt = {"type": "json_schema", "json_schema": {"name": "step", "strict": True, "schema": SCHEMA}}
    image = {"type": "image_url", "image_url": {"url": "data:image/png;base64,AAAA"}}
    messages = [{"role": "user", "content": [{"type": "text", "text": "x" * 400}, image]}]
    with OpenAIServer() as server:
        replies = [chat(server, messages, fmt)[2] for _ in range(3)]
        other = [content_of(chat(server, user(f"episode {i}"), fmt)[2]) for i in range(20)]
    assert len({content_of(r) for r in replies}) == 1
    envelope = json.loads(replies[0])
    assert envelope["object"] == "chat.completion"
    assert envelope["choices"][0]["finish_reason"] == "stop"
    answer = json.loads(content_of(replies[0]))
    h = openai_server.message_hash(messages)
    assert answer == {"thought": "loopback reply", "action": ACTIONS[h % 5], "object": OBJECTS[h % 3]}
    usage = envelope["usage"]
    assert usage["prompt_tokens"] == 400 // 4 + 85
    assert usage["completion_tokens"] == len(content_of(replies[0])) // 4 + 1
    assert usage["total_tokens"] == usage["prompt_tokens"] + usage["completion_tokens"]
    picks = [json.loads(c) for c in other]
    assert all(p["action"] in ACTIONS and p["object"] in OBJECTS for p in picks)
    assert len({p["action"] for p in picks}) > 1  # the choice depends on the messages


def test_plain_text_mode_reads_legal_actions():
    prompt = "Go to the kitchen.\nLegal actions: STOP, a1, b2, c3\nAnswer with Thought/Action."
    with OpenAIServer() as server:
        reply = content_of(chat(server, user(prompt))[2])
        assert reply == content_of(chat(server, user(prompt))[2])
        thought, action = reply.split("\n")
        assert thought == "Thought: loopback reply"
        assert action.removeprefix("Action: ") in ["STOP", "a1", "b2", "c3"]
        assert content_of(chat(server, user("no ids here"))[2]) == "Action: STOP"


def test_api_key_is_required_when_set():
    with OpenAIServer(api_key="sk-test") as server:
        assert call(f"{server.base_url}/models")[0] == 401
        status, _, raw = chat(server, user("hi"), headers={"Authorization": "Bearer wrong"})
        assert status == 401
        assert json.loads(raw)["error"] == {"message": "invalid api key", "type": "invalid_request_error"}
        status, _, _ = chat(server, user("hi"), headers={"Authorization": "Bearer sk-test"})
        assert status == 200
        assert server.chat_requests[-1]["headers"]["Authorization"] == "Bearer sk-test"
        assert server.chat_requests[-1]["index"] == 0  # rejected requests take no fault index


def test_fault_list_429_carries_retry_after_then_recovers():
    with OpenAIServer(
        faults=["429", None, "503", "500", "404", "prose", "wrong_id"], retry_after_s=3
    ) as server:
        status, headers, raw = chat(server, user("hi"))
        assert status == 429 and headers["Retry-After"] == "3"
        assert json.loads(raw)["error"]["type"] == "rate_limit_error"
        assert [chat(server, user("hi"))[0] for _ in range(4)] == [200, 503, 500, 404]
        assert content_of(chat(server, user("hi"))[2]) == openai_server.PROSE_REPLY
        assert json.loads(content_of(chat(server, user("hi"))[2]))["action"] == "not-a-candidate"
        assert chat(server, user("hi"))[0] == 200  # past the end of the list: no fault
        log = server.chat_requests
        assert [r["fault"] for r in log] == ["429", None, "503", "500", "404", "prose", "wrong_id", None]
        assert [r["index"] for r in log] == list(range(8))
        assert all(r["t_start"] <= r["t_end"] for r in log)
        server.reset_log()
        assert server.requests == []


def test_refuse_json_schema_but_json_object_schema_works():
    with OpenAIServer(refuse_json_schema=True) as server:
        strict = {"type": "json_schema", "json_schema": {"name": "step", "schema": SCHEMA}}
        status, _, raw = chat(server, user("hi"), strict)
        assert status == 500
        assert json.loads(raw) == {
            "error": {"message": "json_schema response_format is not supported", "type": "server_error"}
        }
        status, _, raw = chat(server, user("hi"), {"type": "json_object", "schema": SCHEMA})
        assert status == 200
        answer = json.loads(content_of(raw))
        assert answer["action"] in ACTIONS and answer["object"] in OBJECTS


def test_torn_body_cannot_be_parsed():
    with OpenAIServer(faults=["torn"]) as server:
        request = urllib.request.Request(
            f"{server.base_url}/chat/completions", data=json.dumps({"messages": user("hi")}).encode()
        )
        with urllib.request.urlopen(request, timeout=5) as response:
            assert response.status == 200
            with pytest.raises(IncompleteRead) as torn:
                response.read()
        partial = torn.value.partial
        assert 0 < len(partial) < int(response.headers["Content-Length"])
        with pytest.raises(json.JSONDecodeError):
            json.loads(partial)
        assert chat(server, user("hi"))[0] == 200  # the server keeps serving after the hang-up


def test_concurrent_requests_overlap():
    with OpenAIServer(latency_s=0.5) as server:
        start = time.monotonic()
        with ThreadPoolExecutor(max_workers=16) as pool:
            statuses = list(pool.map(lambda i: chat(server, user(f"agent {i}"))[0], range(16)))
        wall = time.monotonic() - start
        assert statuses == [200] * 16
        assert wall < 1.5, f"16 requests of 0.5 s took {wall:.2f} s: they did not overlap"
        assert sorted(r["index"] for r in server.chat_requests) == list(range(16))


def test_faults_callable_and_reply_override():
    def faults(index, body):
        return "refusal" if "refuse me" in body["messages"][-1]["content"] else None

    with OpenAIServer(faults=faults, reply=lambda body: f"echo {len(body['messages'])}") as server:
        assert content_of(chat(server, user("hello"))[2]) == "echo 2"
        status, _, raw = chat(server, user("please refuse me"))
        message = json.loads(raw)["choices"][0]["message"]
        assert status == 200
        assert message == {"role": "assistant", "content": None, "refusal": "I can't help with that."}
        assert [r["fault"] for r in server.chat_requests] == [None, "refusal"]
    with pytest.raises(ValueError, match="unknown faults"):
        OpenAIServer(faults=["teapot"])
