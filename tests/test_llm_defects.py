"""Defects of the LLM path found against real servers (issue 22, §2.5, §2.6 and §3): a policy
that asks no LLM touched the network, a wrong model name surfaced late with a wrong hint, no
completion cap was sent, replies cut by the cap were not faults, and a server that dropped
most of the prompt went unnoticed. Everything runs against loopback servers started here."""

from __future__ import annotations

import json
import socket
import threading
from pathlib import Path

import pytest
from spatialnav import _core
from spatialnav.cli import main
from spatialnav.testing.openai_server import OpenAIServer

ENV = "SpatialNav/Synthetic-R2R-v0"


def rollout_argv(out: Path, *extra: str, policy: str = "spatialnav") -> list[str]:
    return ["rollout", "--env", ENV, "--policy", policy, "--out", str(out), *extra]


def llm_argv(server: OpenAIServer, model: str = "loopback-model") -> list[str]:
    return ["--llm-base-url", server.base_url, "--llm-model", model]


class Listener:
    """A socket on a loopback port that counts the connections made to it (and closes each)."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.sock.settimeout(0.1)
        self.accepted = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.sock.getsockname()[1]}/v1"

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            self.accepted += 1
            conn.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()


def test_a_policy_that_asks_no_llm_touches_no_network(tmp_path, capsys, monkeypatch):
    listener = Listener()
    try:
        monkeypatch.setenv("OPENAI_BASE_URL", listener.base_url)
        argv = rollout_argv(tmp_path / "run", "--episodes", "3", "--llm-model", "fake", policy="oracle")
        assert main(argv) == 0
        err = capsys.readouterr().err
        # The --llm-* options given with a policy that asks no LLM: named once, ignored.
        argv = rollout_argv(
            tmp_path / "again", "--episodes", "2", "--llm-base-url", listener.base_url,
            "--llm-model", "fake", "--cache", str(tmp_path / "cache"), "--llm-max-tokens", "9",
            policy="random",
        )  # fmt: skip
        assert main(argv) == 0
        again = capsys.readouterr().err
    finally:
        listener.close()
    assert listener.accepted == 0
    assert err.count("asks no LLM") == 1 and "--policy oracle asks no LLM: --llm-model ignored" in err, err
    assert "--llm-base-url, --llm-model, --llm-max-tokens, --cache ignored" in again, again
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["llm_model"] is None and metrics["llm_max_tokens"] is None


def test_a_wrong_model_is_caught_by_the_check_and_names_what_is_served(tmp_path, capsys):
    served = [f"model-{k:02d}" for k in range(12)]
    with OpenAIServer(models=served, strict_models=True) as server:
        assert main(rollout_argv(tmp_path / "run", *llm_argv(server, "fake"))) == 2
        chats, url = server.chat_requests, server.base_url
    err = capsys.readouterr().err
    assert "model not found" in err and '"fake"' in err and url in err, err
    # Ten of the twelve are named, and the rest counted.
    assert "model-09" in err and "model-10" not in err and "(and 2 more)" in err, err
    assert chats == [] and not (tmp_path / "run" / "episodes.jsonl").exists()
    assert "Traceback" not in err


def test_a_server_without_a_model_list_gets_one_tiny_request(tmp_path, capsys):
    with OpenAIServer(models=["served"], strict_models=True, list_models=False) as server:
        assert main(rollout_argv(tmp_path / "run", *llm_argv(server, "fake"))) == 2
        probe = server.chat_requests
        err = capsys.readouterr().err
        assert "model not found" in err and '"fake"' in err and server.base_url in err, err
        # The base URL ends in /v1 already: no hint that it should.
        assert "usually ends in /v1" not in err, err
        assert len(probe) == 1 and probe[0]["body"]["max_tokens"] == 1
        server.reset_log()
        argv = rollout_argv(tmp_path / "ok", *llm_argv(server, "served"), "--episodes", "1")
        assert main(argv) == 0
        bodies = [r["body"] for r in server.chat_requests]
    assert bodies[0]["max_tokens"] == 1 and all(b["model"] == "served" for b in bodies)
    assert len(bodies) > 1


def test_a_wrong_model_met_at_a_request_says_model_not_found_without_the_v1_hint(tmp_path, capsys):
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / "README").write_text("a cache that may hold every reply: the check is skipped\n")
    with OpenAIServer(models=["served"], strict_models=True) as server:
        argv = rollout_argv(tmp_path / "run", *llm_argv(server, "fake"), "--episodes", "1")
        argv += ["--cache", str(cache)]
        assert main(argv) == 2
    err = capsys.readouterr().err
    assert "model not found" in err and "does not exist" in err and '"fake"' in err, err
    assert "usually ends in /v1" not in err, err


def test_the_default_cap_is_sent_and_replies_it_cuts_are_faults(tmp_path, capsys):
    cap = _core.policy_max_tokens("spatialnav")
    assert isinstance(cap, int) and 0 < cap <= 512
    with OpenAIServer(cut_replies=True) as server:
        argv = rollout_argv(tmp_path / "run", *llm_argv(server), "--episodes", "2", "--max-steps", "3")
        assert main(argv) == 0
        bodies = [r["body"] for r in server.chat_requests]
    assert bodies and all(b["max_completion_tokens"] == b["max_tokens"] == cap for b in bodies)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["llm_max_tokens"] == cap
    kinds = metrics["llm"]["faults_by_kind"]
    # Each cut reply is a fault of its own kind; it is corrected once, then falls back.
    assert kinds["truncated"] == len(bodies) and kinds["fallback"] == len(bodies) // 2, kinds
    steps = [s for line in (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()
             for s in json.loads(line)["steps"]]  # fmt: skip
    assert all(s["faults"] == ["truncated", "truncated", "fallback:nearest-heading"] for s in steps)
    assert all(s["completion_tokens"] == 2 * cap for s in steps)
    capsys.readouterr()
    # --llm-max-tokens overrides the template's cap, and the record says so.
    with OpenAIServer() as server:
        argv = rollout_argv(tmp_path / "mine", *llm_argv(server), "--episodes", "1", "--llm-max-tokens", "40")
        assert main(argv) == 0
        bodies = [r["body"] for r in server.chat_requests]
    assert all(b["max_completion_tokens"] == b["max_tokens"] == 40 for b in bodies)
    assert json.loads((tmp_path / "mine" / "metrics.json").read_text())["llm_max_tokens"] == 40


def test_the_client_reports_why_a_reply_stopped(tmp_path):
    with OpenAIServer(cut_replies=True) as server:
        client = _core.LlmClient(model="loopback-model", base_url=server.base_url, cache=str(tmp_path))
        reply = client.chat([{"role": "user", "content": "Legal actions: STOP, a1"}])
        again = client.chat([{"role": "user", "content": "Legal actions: STOP, a1"}])
    assert reply["finish_reason"] == "length" and not reply["from_cache"]
    assert server.chat_requests[0]["body"].get("max_tokens") is None
    # The cache keeps it.
    assert again["from_cache"] and again["finish_reason"] == "length"


def test_a_prompt_the_server_dropped_is_named_once_loudly(tmp_path, capfd):
    with OpenAIServer(reported_prompt_tokens=7) as server:
        argv = rollout_argv(tmp_path / "run", *llm_argv(server), "--episodes", "2", "--json")
        assert main(argv) == 0
        requests, url = len(server.chat_requests), server.base_url
    err = capfd.readouterr().err
    assert err.count("dropped part of the prompt") == 1, err
    assert f"the endpoint at {url} reported 7 prompt tokens for a prompt of about" in err
    # The presets whose observation has no image, read from the presets themselves.
    text_only = [
        name for name, _ in _core.observation_presets()
        if _core.observation_shapes(name)["texts"] and not _core.observation_shapes(name)["images"]
    ]  # fmt: skip
    assert text_only and all(name in err.split("try a text-only preset:")[1] for name in text_only)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["llm"]["faults_by_kind"]["prompt_dropped"] == requests


@pytest.mark.parametrize("policy", ["navgpt"])
def test_a_server_that_keeps_the_prompt_gets_no_warning(policy, tmp_path, capfd):
    with OpenAIServer() as server:
        argv = rollout_argv(tmp_path / "run", *llm_argv(server), "--episodes", "2", "--json", policy=policy)
        assert main(argv) == 0
    assert "dropped part of the prompt" not in capfd.readouterr().err
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert "prompt_dropped" not in metrics["llm"]["faults_by_kind"]


def test_the_room_classifier_sends_its_templates_cap_and_counts_cut_replies(capsys, data_dir, tmp_path):
    manifest = Path(__file__).resolve().parent.parent / "policies/prompts/room-classifier/v1/template.json"
    cap = json.loads(manifest.read_text())["max_completion_tokens"]
    argv = ["ssg", "build", "mp3d:pLe4wQe7qrG", "--split", "val_unseen", "--data-dir", str(data_dir)]
    with OpenAIServer(cut_replies=True) as server:
        llm = ["--room-classifier", "llm", *llm_argv(server), "--out", str(tmp_path / "ssg.json"), "--json"]
        assert main([*argv, *llm]) == 0
        bodies = [r["body"] for r in server.chat_requests]
    got = json.loads(capsys.readouterr().out)["llm"]
    assert bodies and all(b["max_completion_tokens"] == b["max_tokens"] == cap for b in bodies)
    # Cut replies are corrected once, then the room gets the offline model's guess.
    assert got["faults_by_kind"]["truncated"] == len(bodies) and got["fallbacks"] == len(bodies) // 2
