"""The MLLM room classifier in ``spatialnav ssg eval --room-classifier llm``, offline: the real
command line and HTTP client against the loopback OpenAI-compatible server, scripted to answer.

The answers here are scripted, so the accuracies below test the plumbing (the answer is the
room type, and accuracy counts what it got right); they measure no model."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from spatialnav import _core
from spatialnav.cli import main
from spatialnav.testing.openai_server import OpenAIServer

SPLIT = "val_unseen"  # one house of four: one build at a time, so the request order is fixed


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("houses")
    _core.generate_dataset(str(out), 4, 5, 100_000, True, False)
    return out


def eval_argv(dataset: Path, *extra: str) -> list[str]:
    return ["ssg", "eval", "--data-dir", str(dataset), "--split", SPLIT, "--json", "--per-house", *extra]


def llm_argv(dataset: Path, server: OpenAIServer, *extra: str) -> list[str]:
    endpoint = ["--llm-base-url", server.base_url, "--llm-model", "loopback-model"]
    return eval_argv(dataset, "--room-classifier", "llm", *endpoint, *extra)


def run_json(capsys, argv: list[str]) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def answering(room_type: str):
    return lambda _body: json.dumps({"room_type": room_type})


def true_types(dataset: Path) -> list[str]:
    scenes = json.loads((dataset / "dataset.json").read_text())[f"{SPLIT}_scenes"]
    return [
        room["type"]
        for scan in scenes
        for room in json.loads((dataset / "scenes" / scan / "ground_truth.json").read_text())["rooms"]
    ]


def typed(result: dict) -> tuple[int, int]:
    """(matched rooms whose type is right, matched rooms) over the houses."""
    pairs = [h["room_types"] for h in result["reports"]]
    return sum(p[0] for p in pairs), sum(p[1] for p in pairs)


def test_the_answer_is_the_room_type_and_accuracy_counts_what_it_got_right(capsys, dataset):
    offline = run_json(capsys, eval_argv(dataset))
    assert offline["room_classifier"] == "naive-bayes" and "llm" not in offline
    _, matched = typed(offline)
    assert matched > 0
    # One run per true type, the server answering that type for every room: each run gets
    # right exactly the matched rooms of that type, so the runs' right answers add up to the
    # matched rooms (the rooms themselves do not depend on the classifier).
    right = 0
    for room_type in sorted(set(true_types(dataset))):
        with OpenAIServer(reply=answering(room_type)) as server:
            got = run_json(capsys, llm_argv(dataset, server))
            requests = server.chat_requests
        llm = got["llm"]
        assert llm["rooms"] == llm["answered"] == llm["requests"] == len(requests) > 0
        assert llm["fallbacks"] == 0 and llm["faults_by_kind"] == {}
        assert llm["rooms_with_images"] > 0
        correct, n = typed(got)
        assert n == matched and got["room_type_acc"] == pytest.approx(correct / n)
        right += correct
        for r in requests:
            schema = r["body"]["response_format"]["json_schema"]["schema"]
            assert room_type in schema["properties"]["room_type"]["enum"]
    assert right == matched


def test_a_rerun_is_served_from_the_cache(capsys, dataset, tmp_path):
    cache = tmp_path / "cache"
    with OpenAIServer(reply=answering("bedroom")) as server:
        first = run_json(capsys, llm_argv(dataset, server, "--cache", str(cache)))
        made = len(server.chat_requests)
        server.reset_log()
        again = run_json(capsys, llm_argv(dataset, server, "--cache", str(cache)))
        # Not one request, not even the endpoint check.
        assert server.requests == []
        # The table names the counts too.
        assert main([a for a in llm_argv(dataset, server, "--cache", str(cache)) if a != "--json"]) == 0
        table = capsys.readouterr().out
    assert made == first["llm"]["requests"] > 0
    assert again["llm"]["requests"] == 0 and again["llm"]["cache_hits"] == made
    assert again["llm"]["prompt_tokens"] == first["llm"]["prompt_tokens"] > 0
    assert again["room_type_acc"] == first["room_type_acc"]
    assert "room type accuracy" in table and "LLM: 0 requests sent by this run" in table
    assert f"; {made} cache hits;" in table


def test_a_reply_outside_the_vocabulary_is_corrected_then_falls_back(capsys, dataset):
    offline = run_json(capsys, eval_argv(dataset))
    with OpenAIServer(reply=answering("spaceship")) as server:
        got = run_json(capsys, llm_argv(dataset, server))
        requests = server.chat_requests
    llm = got["llm"]
    rooms = llm["rooms"]
    assert len(requests) == llm["requests"] == 2 * rooms, "each room: the question and one correction"
    assert llm["corrected"] == llm["fallbacks"] == rooms and llm["answered"] == 0
    assert llm["faults_by_kind"] == {"invalid_room_type": 2 * rooms, "fallback:naive-bayes": rooms}
    correction = requests[1]["body"]["messages"]
    assert [m["role"] for m in correction][-2:] == ["assistant", "user"]
    assert '"spaceship" is not one of the room types' in correction[-1]["content"]
    # The fallback is the offline classifier's guess, room for room.
    assert got["room_type_acc"] == offline["room_type_acc"]
    assert typed(got) == typed(offline)


def test_a_refused_json_schema_downgrades_to_json_object(capsys, dataset):
    with OpenAIServer(refuse_json_schema=True, reply=answering("kitchen")) as server:
        got = run_json(capsys, llm_argv(dataset, server))
        requests = server.chat_requests
    kinds = [r["body"]["response_format"]["type"] for r in requests]
    assert kinds[0] == "json_schema" and requests[0]["status"] == 500
    assert kinds[1:] == ["json_object"] * (len(kinds) - 1) and len(kinds) > 1
    llm = got["llm"]
    assert llm["faults_by_kind"] == {"format_refused:JsonSchema": 1}
    assert llm["answered"] == llm["rooms"] and llm["fallbacks"] == 0
    assert llm["requests"] == len(requests)


def test_a_missing_endpoint_or_model_fails_clearly(capsys, dataset, monkeypatch):
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    monkeypatch.delenv("SPATIALNAV_LLM_MODEL", raising=False)
    argv = eval_argv(dataset, "--room-classifier", "llm")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--llm-base-url" in err and "Traceback" not in err
    assert main([*argv, "--llm-base-url", "http://127.0.0.1:9/v1"]) == 2
    assert "--llm-model" in capsys.readouterr().err
    # The LLM options without the LLM classifier are a mistake, not ignored.
    assert main(eval_argv(dataset, "--llm-model", "m")) == 2
    assert "--room-classifier llm" in capsys.readouterr().err
    with pytest.raises(_core.SpatialNavError, match="room_classifier"):
        _core.ssg_eval(str(dataset), SPLIT, progress=False, room_classifier="llm")
    with pytest.raises(_core.SpatialNavError, match="expected one of naive-bayes, llm"):
        _core.ssg_eval(str(dataset), SPLIT, progress=False, room_classifier="oracle")


def test_an_endpoint_that_is_not_there_is_named(capsys, dataset):
    with OpenAIServer() as server:
        url = server.base_url
    # Stopped: nothing listens there now.
    argv = eval_argv(dataset, "--room-classifier", "llm", "--llm-base-url", url, "--llm-model", "m")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert url in err and "Traceback" not in err
