"""The LLM path end to end, offline: the real command line and HTTP client against the
loopback OpenAI-compatible server of :mod:`spatialnav.testing.openai_server`: concurrency,
the cache and replay, the key, injected faults, resume after SIGKILL, bad inputs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from spatialnav.cli import main
from spatialnav.testing.openai_server import OpenAIServer

ENV = "SpatialNav/Synthetic-R2R-v0"
#: The one runner serves every env family: the rollout tests run on the graph and on waypoints.
FAMILIES = [ENV, "SpatialNav/Synthetic-R2R-CE-Waypoint-v0"]
KEY = "FAKE-TEST-KEY-0123456789abcdef"


def rollout_argv(
    server: OpenAIServer, out: Path, *extra: str, policy: str = "spatialnav", env: str = ENV
) -> list[str]:
    return [
        "rollout", "--env", env, "--policy", policy, "--out", str(out),
        "--llm-base-url", server.base_url, "--llm-model", "loopback-model", *extra,
    ]  # fmt: skip


def records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]


def max_in_flight(requests: list[dict]) -> int:
    events = sorted([(r["t_start"], 1) for r in requests] + [(r["t_end"], -1) for r in requests])
    best = now = 0
    for _, d in events:
        now += d
        best = max(best, now)
    return best


def test_policies_lists_the_baselines_and_the_llm_policies(capsys):
    assert main(["policies"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    expected = [
        "spatialnav",
        "navgpt",
        "mapgpt",
        "smap-only",
        "navgpt-smap",
        "random",
        "forward",
        "oracle",
        "stop",
        "grounding",
        "grounding-predicted",
    ]
    assert sorted(names) == sorted(expected)


def test_episodes_run_concurrently_and_every_request_carries_images_and_the_enum(tmp_path, capsys):
    with OpenAIServer(latency_s=0.4) as server:
        argv = rollout_argv(server, tmp_path / "run", "--episodes", "24", "--concurrency", "16", "--json")
        assert main(argv) == 0
        requests = server.chat_requests
    got = json.loads(capsys.readouterr().out)
    assert got["episodes"] == 24 and got["llm"]["requests"] == len(requests) > 24
    # Up to 16 episodes were in flight at once (the bound), far more than one per core. Not
    # asserted as exactly 16: on a loaded machine the episodes' observations take long enough
    # that one of them can still be rendering when the others' requests are out (seen: 15).
    assert 12 <= max_in_flight(requests) <= 16
    for r in requests:
        body = r["body"]
        images = [p for m in body["messages"] if isinstance(m["content"], list) for p in m["content"]]
        assert sum(p["type"] == "image_url" for p in images) == 2  # the map and the compass
        schema = body["response_format"]["json_schema"]["schema"]
        assert schema["properties"]["action"]["enum"][0] == "STOP"
    steps = [s for rec in records(tmp_path / "run") for s in rec["steps"]]
    assert len(steps) == len(requests)
    for s in steps:
        assert set(s) >= {"action", "thought", "prompt_sha256", "prompt_tokens", "completion_tokens"}
        assert s["template"] == "spatialnav/v2" and s["faults"] == [] and s["image_bytes"] > 0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["llm"]["prompt_tokens"] == sum(s["prompt_tokens"] for s in steps)


@pytest.mark.parametrize("env", FAMILIES)
def test_a_rerun_reads_the_cache_and_replay_names_what_is_missing(tmp_path, capsys, env):
    cache = tmp_path / "cache"
    with OpenAIServer() as server:
        first = rollout_argv(
            server, tmp_path / "a", "--episodes", "6", "--cache", str(cache), "--json", env=env
        )
        assert main(first) == 0
        made = len(server.chat_requests)
        server.reset_log()
        again = rollout_argv(
            server, tmp_path / "b", "--episodes", "6", "--cache", str(cache), "--json", env=env
        )
        assert main(again) == 0
        # Not one request, not even the endpoint check.
        assert server.requests == []
    a, b = (json.loads(line) for line in capsys.readouterr().out.splitlines())
    assert made > 0 and b["llm"]["requests"] == 0 and b["llm"]["cache_hits"] == made
    # Cached replies keep the usage they stand for.
    assert b["llm"]["prompt_tokens"] == a["llm"]["prompt_tokens"] > 0
    assert (tmp_path / "a" / "predictions.json").read_text() == (
        tmp_path / "b" / "predictions.json"
    ).read_text()
    # Replay with an empty cache: no call, and the first miss named.
    with OpenAIServer() as server:
        argv = rollout_argv(
            server, tmp_path / "c", "--episodes", "2", "--cache", str(tmp_path / "empty"), "--replay", env=env
        )
        assert main(argv) == 2
        assert server.requests == []
    err = capsys.readouterr().err
    assert "replay: the cache has no reply for episode" in err and "step 0" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("env", FAMILIES)
def test_the_key_is_sent_but_written_nowhere(tmp_path, env):
    environ = {**os.environ, "OPENAI_API_KEY": KEY}
    with OpenAIServer(api_key=KEY) as server:
        argv = rollout_argv(
            server, tmp_path / "run", "--episodes", "3", "--cache", str(tmp_path / "cache"), env=env
        )
        done = subprocess.run(
            [sys.executable, "-m", "spatialnav.cli", *argv], env=environ, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stderr
        sent = [{k.lower(): v for k, v in r["headers"].items()} for r in server.chat_requests]
        assert sent and all(h.get("authorization") == f"Bearer {KEY}" for h in sent)
    assert KEY not in done.stdout + done.stderr
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(written) > 5
    for path in written:
        assert KEY.encode() not in path.read_bytes(), path


@pytest.mark.parametrize("env", FAMILIES)
def test_injected_faults_are_recorded_and_retry_after_is_honoured(tmp_path, capsys, env):
    pattern = [
        "429",
        None,
        "500",
        None,
        "slow",
        None,
        "torn",
        None,
        "prose",
        None,
        "wrong_id",
        None,
        "refusal",
    ]
    faults = lambda index, body: pattern[index % len(pattern)] if index < 3 * len(pattern) else None  # noqa: E731
    with OpenAIServer(faults=faults, retry_after_s=1, slow_s=3.0) as server:
        argv = rollout_argv(
            server, tmp_path / "run", "--episodes", "8", "--concurrency", "4", "--llm-timeout", "1", env=env
        )
        assert main([*argv, "--json"]) == 0
        log = server.chat_requests
    got = json.loads(capsys.readouterr().out)
    recs = records(tmp_path / "run")
    assert sorted(r["instr_id"] for r in recs) == sorted({r["instr_id"] for r in recs}) and len(recs) == 8
    kinds = got["llm"]["faults_by_kind"]
    # Prose, wrong ids and refusals reach the policy as faults (each answered once with the
    # legal ids); 429, 500, timeouts and torn bodies are retried by the client.
    assert kinds.get("parse", 0) >= 1 and kinds.get("invalid_id", 0) >= 1 and kinds.get("refusal", 0) >= 1
    assert got["llm"]["retries"] >= 4
    assert got["llm"]["faults"] == sum(len(s["faults"]) for r in recs for s in r["steps"])
    # No retry after a 429 came before its Retry-After.
    for r in log:
        if r["fault"] == "429":
            key = json.dumps(r["body"]["messages"], sort_keys=True)
            later = [
                x
                for x in log
                if x["t_start"] > r["t_start"] and json.dumps(x["body"]["messages"], sort_keys=True) == key
            ]
            assert later and min(x["t_start"] for x in later) >= r["t_end"] + 1.0 - 0.01


@pytest.mark.parametrize("env", FAMILIES)
def test_a_killed_run_resumes_with_every_episode_once(tmp_path, env):
    out = tmp_path / "run"
    with OpenAIServer(latency_s=0.3) as server:
        argv = [
            sys.executable,
            "-m",
            "spatialnav.cli",
            *rollout_argv(server, out, "--episodes", "20", "--concurrency", "4", env=env),
        ]
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 60
        while not (out / "episodes.jsonl").exists() or len(records(out)) < 3:
            assert time.monotonic() < deadline and proc.poll() is None, "the run wrote too little"
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        killed_with = len(records(out))
        assert killed_with < 20 and not (out / "metrics.json").exists()
        done = subprocess.run(argv, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    ids = [r["instr_id"] for r in records(out)]
    assert len(ids) == len(set(ids)) == 20
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["episodes"] == 20 and metrics["episodes_resumed"] >= killed_with and not metrics["partial"]


class AsksTheModel:
    """A Python LLM policy through our client: moves to the candidate the model names."""

    observation = {"spatial_map": "gt"}

    def __init__(self):
        self.client = _client

    def act(self, obs):
        ids = [c["id"] for c in obs["candidates"]]
        schema = {"type": "object", "properties": {"action": {"type": "string", "enum": ["STOP", *ids]}}}
        reply = self.client.chat(
            [{"role": "user", "content": [obs["instruction"], obs["spatial_map"]]}],
            {"type": "json_schema", "json_schema": {"name": "d", "schema": schema}},
        )
        action = json.loads(reply["content"])["action"]
        return {
            "action": action,
            "thought": "asked",
            "telemetry": {"requests": 1, "prompt_tokens": reply["prompt_tokens"]},
        }


_client = None


def test_a_python_llm_policy_uses_our_client_concurrently(tmp_path):
    global _client
    import spatialnav

    world = spatialnav.World.builtin("r2r")
    with OpenAIServer(latency_s=0.3) as server:
        _client = spatialnav.LlmClient(model="loopback-model", base_url=server.base_url)
        result = spatialnav._core.rollout(world, AsksTheModel, str(tmp_path), 8, 0, 8)
        requests = server.chat_requests
    assert result["episodes"] == 8
    # The GIL is released while the client waits: requests of several episodes overlap.
    assert max_in_flight(requests) >= 4
    assert all(p["type"] == "image_url" for r in requests for p in r["body"]["messages"][0]["content"][1:])
    assert result["llm"]["requests"] == len(requests)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--policy", "gpt"], "unknown policy 'gpt'"),
        (["--policy", "spatialnav", "--llm-base-url", "http://127.0.0.1:9/v1", "--llm-model", "m"],
         "http://127.0.0.1:9/v1/models cannot be reached"),
        (["--policy", "spatialnav", "--llm-model", "m", "--llm-api-key-env", "SPATIALNAV_NO_SUCH_KEY"],
         "SPATIALNAV_NO_SUCH_KEY is not set"),
        (["--policy", "spatialnav", "--llm-base-url", "http://127.0.0.1:9/v1"], "--llm-model"),
        (["--policy", "spatialnav", "--llm-model", "m", "--llm-api-key-env", "sk-FAKE-TEST-KEY-123"],
         "takes the NAME of the environment variable"),
        (["--policy", "spatialnav", "--llm-model", "m", "--replay"], "--cache"),
    ],
)  # fmt: skip
def test_bad_llm_settings_fail_before_any_episode(extra, message, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("SPATIALNAV_LLM_MODEL", raising=False)
    argv = ["rollout", "--env", ENV, "--out", str(tmp_path / "run"), *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err
    assert "sk-FAKE-TEST-KEY-123" not in err
    assert not (tmp_path / "run" / "episodes.jsonl").exists()


def test_endpoints_that_are_not_openai_compatible_or_want_a_key(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with OpenAIServer(api_key=KEY) as server:
        assert main(rollout_argv(server, tmp_path / "a")) == 2
        err = capsys.readouterr().err
        assert "401" in err and "set the environment variable OPENAI_API_KEY" in err
    with OpenAIServer() as server:
        wrong = server.base_url.replace("/v1", "/nothing")
        argv = ["rollout", "--env", ENV, "--policy", "spatialnav", "--out", str(tmp_path / "b")]
        assert main([*argv, "--llm-base-url", wrong, "--llm-model", "m"]) == 2
        err = capsys.readouterr().err
        assert "is not an OpenAI-compatible endpoint" in err and wrong in err
    with pytest.raises(SystemExit):
        main(["rollout", "--env", ENV, "--policy", "random", "--out", str(tmp_path), "--concurrency", "0"])
    assert "expected a number >= 1" in capsys.readouterr().err


def test_an_unknown_observation_component_is_named(tmp_path, capsys, monkeypatch):
    (tmp_path / "badplugin.py").write_text(
        "class Bad:\n    observation = {'compas': 'on'}\n    def act(self, obs):\n        return 0\n"
    )
    monkeypatch.chdir(tmp_path)
    assert main(["rollout", "--env", ENV, "--policy", "badplugin:Bad", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert 'unknown observation setting "compas"' in err and "Traceback" not in err


def test_a_server_that_refuses_json_schema_gets_json_object(tmp_path, capsys):
    with OpenAIServer(refuse_json_schema=True) as server:
        argv = rollout_argv(server, tmp_path / "run", "--episodes", "4", "--concurrency", "1")
        assert main([*argv, "--json"]) == 0
        formats = [r["body"]["response_format"]["type"] for r in server.chat_requests]
    got = json.loads(capsys.readouterr().out)
    # The first request learns the refusal; every later one asks json_object straight away.
    assert formats[0] == "json_schema" and set(formats[1:]) == {"json_object"}
    assert got["llm"]["faults_by_kind"] == {"format_refused": 1} and got["episodes"] == 4


def test_prompt_writes_the_exact_request_without_calling_anything(tmp_path, capsys):
    out = tmp_path / "prompt"
    argv = [
        "prompt",
        "--env",
        ENV,
        "--episode",
        "0",
        "--step",
        "1",
        "--policy",
        "spatialnav",
        "--out",
        str(out),
    ]
    assert main([*argv, "--llm-base-url", "http://127.0.0.1:9/v1"]) == 0
    body = json.loads((out / "request.json").read_text())
    assert body["response_format"]["json_schema"]["schema"]["properties"]["action"]["enum"][0] == "STOP"
    assert sorted(p.name for p in out.glob("image_*.png")) == ["image_1.png", "image_2.png"]
    text = (out / "prompt.md").read_text()
    assert "The way so far" in text and "Legal actions: STOP, " in text
    printed = capsys.readouterr().out
    assert "spatialnav/v2" in printed and "prompt sha256" in printed


def test_unusable_replies_are_corrected_once_then_fall_back(tmp_path, capsys):
    with OpenAIServer(faults=lambda index, body: "prose") as server:
        argv = rollout_argv(server, tmp_path / "run", "--episodes", "3", "--fallback", "stop", "--json")
        assert main(argv) == 0
        log = server.chat_requests
    got = json.loads(capsys.readouterr().out)
    recs = records(tmp_path / "run")
    assert [len(r["steps"]) for r in recs] == [1, 1, 1]
    for r in recs:
        (step,) = r["steps"]
        assert step["action"] == "STOP" and step["faults"] == ["parse", "parse", "fallback:stop"]
        assert len(step["prompt_sha256"]) == 2 and step["requests"] == 2
    # The correction carries the model's answer and the legal ids.
    corrections = [r["body"]["messages"] for r in log if len(r["body"]["messages"]) == 4]
    assert len(corrections) == 3
    correction = corrections[0]
    assert (
        correction[-2]["role"] == "assistant" and "The legal actions are: STOP" in correction[-1]["content"]
    )
    assert got["llm"]["faults_by_kind"] == {"parse": 6, "fallback": 3}


def test_an_edited_prompt_folder_replaces_the_template(tmp_path, capsys):
    import shutil

    source = Path(__file__).resolve().parent.parent / "policies" / "prompts" / "spatialnav" / "v2"
    folder = tmp_path / "mine"
    shutil.copytree(source, folder)
    manifest = json.loads((folder / "template.json").read_text())
    (folder / "template.json").write_text(json.dumps({**manifest, "version": "v2-mine"}))
    (folder / "user.txt").write_text("MARKER-42\n" + (folder / "user.txt").read_text())
    with OpenAIServer() as server:
        argv = rollout_argv(
            server, tmp_path / "run", "--episodes", "2", "--policy-config", f"template_dir={folder}"
        )
        assert main(argv) == 0
        texts = [json.dumps(r["body"]["messages"]) for r in server.chat_requests]
    assert texts and all("MARKER-42" in t for t in texts)
    assert {s["template"] for r in records(tmp_path / "run") for s in r["steps"]} == {"spatialnav/v2-mine"}
    assert (
        main(["rollout", "--env", ENV, "--policy", "spatialnav", "--policy-config", "speed=2", "--out", "x"])
        == 2
    )
    assert "takes only template_dir=DIR" in capsys.readouterr().err


@pytest.mark.parametrize("env", FAMILIES)
def test_ctrl_c_does_not_wait_through_retry_backoffs(tmp_path, env):
    out = tmp_path / "run"
    # Every request fails: the client backs off for up to a minute between retries.
    with OpenAIServer(faults=lambda index, body: "500") as server:
        argv = [
            sys.executable,
            "-m",
            "spatialnav.cli",
            *rollout_argv(server, out, "--episodes", "4", env=env),
        ]
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while len(server.chat_requests) < 3:
            assert time.monotonic() < deadline and proc.poll() is None, "no request was made"
            time.sleep(0.05)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
        took = time.monotonic() - sent
    assert code == 130, proc.stderr.read()
    assert took < 5, f"took {took:.1f} s to stop"
