"""One runner for every env family: what a rollout promises on the graph it keeps in
continuous space (low-level and waypoint ids): Ctrl-C within a second, resume after SIGKILL,
LLM accounting of what was sent and what was kept, plugins, ``evaluate --subset``, and the
same printed and ``--json`` output."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from spatialnav.cli import main
from spatialnav.testing.openai_server import OpenAIServer

WAYPOINTS = "SpatialNav/Synthetic-R2R-CE-Waypoint-v0"
LOW_LEVEL = "SpatialNav/Synthetic-R2R-CE-v0"
GRAPH = "SpatialNav/Synthetic-R2R-v0"


def cli(*argv: str) -> list[str]:
    return [sys.executable, "-m", "spatialnav.cli", *argv]


def llm_argv(server: OpenAIServer, env: str, out: Path, *extra: str, policy: str = "navgpt") -> list[str]:
    return [
        "rollout", "--env", env, "--policy", policy, "--out", str(out),
        "--llm-base-url", server.base_url, "--llm-model", "loopback-model", *extra,
    ]  # fmt: skip


def records(out: Path) -> list[dict]:
    path = out / "episodes.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def wait_for(condition, proc: subprocess.Popen, what: str, seconds: float = 120) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"the run ended before {what}: {proc.communicate()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.02)


def test_sigint_stops_a_continuous_llm_rollout_within_a_second(tmp_path):
    out = tmp_path / "run"
    with OpenAIServer(latency_s=0.5) as server:
        argv = cli(*llm_argv(server, WAYPOINTS, out, "--episodes", "40", "--concurrency", "4"))
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wait_for(lambda: len(server.chat_requests) >= 8, proc, "eight requests")
        sent_at_signal = len(server.requests)
        signalled = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
        took = time.monotonic() - signalled
        err = proc.stderr.read()
        total = len(server.chat_requests)
    assert code == 130, err
    assert "Traceback" not in err, err
    # The requests already on the wire are answered (0.5 s); nothing else waits.
    assert took < 1.5, f"took {took:.2f} s to stop"
    # At most the 4 in flight were sent after the signal (they may have left just before it).
    assert total - sent_at_signal <= 4, (sent_at_signal, total)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["partial"] is True and metrics["episodes_planned"] == 40
    # Every request sent is accounted, those of the abandoned episodes included.
    assert metrics["llm"]["sent"]["requests"] == total
    assert metrics["llm"]["requests"] == sum(s["requests"] for r in records(out) for s in r["steps"])


@pytest.mark.parametrize("env", [WAYPOINTS, LOW_LEVEL])
def test_a_killed_continuous_run_resumes_with_every_episode_once(tmp_path, env):
    out = tmp_path / "run"
    with OpenAIServer(latency_s=0.2) as server:
        argv = cli(*llm_argv(server, env, out, "--episodes", "8", "--concurrency", "2"))
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_for(lambda: len(records(out)) >= 2, proc, "two episodes")
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kept = records(out)
        assert 2 <= len(kept) < 8 and not (out / "metrics.json").exists()
        before = len(server.chat_requests)
        done = subprocess.run([*argv, "--json"], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        sent_now = len(server.chat_requests) - before
    ids = [r["instr_id"] for r in records(out)]
    assert len(ids) == len(set(ids)) == 8
    metrics = json.loads((out / "metrics.json").read_text())
    assert (metrics["episodes"], metrics["episodes_resumed"], metrics["partial"]) == (8, len(kept), False)
    llm = metrics["llm"]
    # Sent and kept apart: the rerun counts only what it sent.
    assert llm["sent"]["requests"] == sent_now
    assert llm["kept"]["requests"] == sum(s["requests"] for r in kept for s in r["steps"])
    assert llm["requests"] == llm["kept"]["requests"] + sum(
        s["requests"]
        for r in records(out)
        if r["instr_id"] not in {k["instr_id"] for k in kept}
        for s in r["steps"]
    )
    assert json.loads(done.stdout)["llm"]["sent"]["requests"] == sent_now


def test_a_continuous_llm_run_records_every_decision(tmp_path, capsys):
    with OpenAIServer() as server:
        assert main(llm_argv(server, WAYPOINTS, tmp_path / "run", "--episodes", "3")) == 0
        requests = server.chat_requests
    shown = capsys.readouterr().out
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["llm"]["requests"] == metrics["llm"]["sent"]["requests"] == len(requests) > 0
    assert f"LLM: {len(requests)} requests sent by this run" in shown
    steps = [s for r in records(tmp_path / "run") for s in r["steps"]]
    assert len(steps) == len(requests)
    for s in steps:
        assert s["action"] == "STOP" or s["action"].startswith("w")
        assert s["thought"] and len(s["prompt_sha256"]) == 1 and s["prompt_tokens"] > 0
        assert s["template"] == "navgpt/v2"


PLUGIN = """
import spatialnav


class Follower:
    privileged = True

    def act(self, obs):
        return obs["privileged"]["oracle_action"]


class AsksItsOwnClient:
    \"\"\"The README's plugin: its own client, no telemetry returned.\"\"\"

    def __init__(self):
        self.client = spatialnav.LlmClient()

    def act(self, obs):
        ids = [c["id"] for c in obs["candidates"]]
        legal = "Legal actions: " + ", ".join(["STOP", *ids])
        reply = self.client.chat([{"role": "user", "content": obs["instruction"] + "\\n" + legal}])
        return next((i for i in ids if i in reply["content"]), "STOP")
"""


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    (tmp_path / "agents.py").write_text(PLUGIN)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("env", [WAYPOINTS, LOW_LEVEL])
def test_a_python_plugin_runs_in_continuous_space(plugin_dir, capsys, env):
    argv = ["rollout", "--env", env, "--policy", "agents:Follower", "--episodes", "5", "--json"]
    assert main([*argv, "--out", str(plugin_dir / "run")]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["episodes"] == 5 and got["SR"] >= 0.6
    assert all(r["steps"] and r["actions"] for r in records(plugin_dir / "run"))


@pytest.mark.parametrize("env", [GRAPH, WAYPOINTS])
def test_a_plugin_with_its_own_client_is_accounted(plugin_dir, monkeypatch, capsys, env):
    with OpenAIServer() as server:
        monkeypatch.setenv("OPENAI_BASE_URL", server.base_url)
        monkeypatch.setenv("SPATIALNAV_LLM_MODEL", "loopback-model")
        argv = ["rollout", "--env", env, "--policy", "agents:AsksItsOwnClient", "--episodes", "3", "--json"]
        assert main([*argv, "--out", str(plugin_dir / "run")]) == 0
        sent = len(server.chat_requests)
    llm = json.loads(capsys.readouterr().out)["llm"]
    assert sent > 0 and llm["requests"] == llm["sent"]["requests"] == sent
    steps = [s for r in records(plugin_dir / "run") for s in r["steps"]]
    assert sum(s["requests"] for s in steps) == sent and all(s["prompt_tokens"] > 0 for s in steps)


@pytest.mark.parametrize("env", [LOW_LEVEL, WAYPOINTS])
def test_evaluate_subset_scores_a_continuous_sample_to_its_metrics(tmp_path, capsys, env):
    out = tmp_path / "run"
    assert main(["rollout", "--env", env, "--policy", "oracle", "--episodes", "7", "--out", str(out)]) == 0
    capsys.readouterr()
    predictions = str(out / "predictions.json")
    # Without --subset every episode of the split must be predicted, and the error says so.
    assert main(["evaluate", "--env", env, "--predictions", predictions]) == 2
    assert "ask for a subset" in capsys.readouterr().err
    assert main(["evaluate", "--env", env, "--predictions", predictions, "--subset", "--json"]) == 0
    scored = json.loads(capsys.readouterr().out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert scored["episodes"] == metrics["episodes"] == 7
    for key in ("TL", "NE", "OSR", "SR", "SPL", "nDTW", "SDTW"):
        assert scored[key] == pytest.approx(metrics[key], abs=1e-9), key
    # The printed table is rollout's: percentages in the report order, episodes as a count.
    assert main(["evaluate", "--env", env, "--predictions", predictions, "--subset"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in table[2:]] == [
        "TL",
        "NE",
        "OSR",
        "SR",
        "SPL",
        "nDTW",
        "SDTW",
        "nDTW_exact",
        "steps",
        "episodes",
    ]
    assert table[-1].split() == ["episodes", "7"]


def test_continuous_json_has_the_discrete_types(tmp_path, capsys):
    argv = ["rollout", "--env", LOW_LEVEL, "--policy", "oracle", "--episodes", "6", "--json"]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 0
    got = json.loads(capsys.readouterr().out)
    assert isinstance(got["episodes"], int) and got["episodes"] == 6
    # Means of equal values are those values exactly (no 0.9999999999999999).
    assert got["SR"] == 1.0 and got["OSR"] == 1.0
    assert list(got)[:5] == ["TL", "NE", "OSR", "SR", "SPL"]


@pytest.mark.parametrize("env", [GRAPH, LOW_LEVEL])
def test_more_episodes_than_the_split_has_are_refused(tmp_path, capsys, env):
    argv = ["rollout", "--env", env, "--policy", "random", "--episodes", "100000"]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "100000 episodes were asked for, but the split has only" in err and "Traceback" not in err
