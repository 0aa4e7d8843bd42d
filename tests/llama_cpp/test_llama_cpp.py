"""The navgpt policy against a real OpenAI-compatible server: llama.cpp's (llama-cpp-python) with
Gemma 3 270M, a text-only base model. tests/llama_cpp/run.sh starts the server and runs this file
with SPATIALNAV_LLAMA_URL set; without it the whole module skips at collection, so `pytest tests`
shows it as one skip with that reason (-rs) and runs nothing. (No conftest.py here: the suite's
`from conftest import ...` would then find this folder's conftest instead of tests/conftest.py.)

What it checks, through the installed CLI (`python -m spatialnav.cli rollout`):
  - the run completes: every planned episode recorded once, every action STOP or a candidate of
    its step (replayed in the env), the json_schema refusal met once and handled by the
    json_object fallback, every fault accounted for;
  - the same command with the same --cache makes no request and predicts the same;
  - --replay on an empty cache fails with exit code 2, naming the episode and step.
The model's choices are essentially random: nothing asserts on what it picks or says.

Sizing: each decision is one ~300-700-token request (the system message is dropped by the
server) whose reply (thought plus a 32-hex id under a grammar) is ~35-40 tokens: about 10 s on 2
quiet cores, 25-80 s while other builds load them. At most 12 decisions by default: ~2 minutes
quiet. SPATIALNAV_LLAMA_EPISODES
(default 4) and SPATIALNAV_LLAMA_MAX_STEPS (default 3) size the run; SPATIALNAV_LLAMA_MODEL
names the model (the server ignores it); SPATIALNAV_LLAMA_RUN_TIMEOUT caps the first run (s).
"""

from __future__ import annotations

import collections
import json
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

URL = os.environ.get("SPATIALNAV_LLAMA_URL")
if not URL:
    pytest.skip(
        "SPATIALNAV_LLAMA_URL is not set: this test needs a running llama.cpp server; "
        "run `bash tests/llama_cpp/run.sh`, which starts one and sets it",
        allow_module_level=True,
    )

ENV_ID = "SpatialNav/Synthetic-R2R-v0"
EPISODES = int(os.environ.get("SPATIALNAV_LLAMA_EPISODES", "4"))
MAX_STEPS = int(os.environ.get("SPATIALNAV_LLAMA_MAX_STEPS", "3"))
MODEL = os.environ.get("SPATIALNAV_LLAMA_MODEL", "gemma-3-270m-q4_k_m")
RUN_TIMEOUT = float(os.environ.get("SPATIALNAV_LLAMA_RUN_TIMEOUT", "1500"))
STOP = "STOP"
# The fault kinds the LLM policies record ("kind:detail" strings in each step's "faults").
PROBLEM_KINDS = {"parse", "invalid_id", "invalid_object", "refusal"}
FAULT_KINDS = PROBLEM_KINDS | {"format_refused", "request_failed", "fallback"}


@dataclass
class Run:
    cmd: list[str]
    out: Path
    returncode: int
    stdout: str
    stderr: str
    wall_s: float

    def describe(self) -> str:
        return (
            f"$ {' '.join(self.cmd)}\nexit {self.returncode} after {self.wall_s:.1f} s\n"
            f"--- stdout\n{self.stdout[-3000:]}\n--- stderr\n{self.stderr[-3000:]}"
        )

    def summary(self) -> dict:
        assert self.returncode == 0, self.describe()
        return json.loads(self.stdout)

    def metrics(self) -> dict:
        return json.loads((self.out / "metrics.json").read_text())

    def records(self) -> list[dict]:
        lines = (self.out / "episodes.jsonl").read_text().splitlines()
        return [json.loads(line) for line in lines if line.strip()]

    def predictions(self) -> list[dict]:
        return json.loads((self.out / "predictions.json").read_text())


# The runs made, for the report at the end of the module.
RUNS: dict[str, Run] = {}


def rollout(out: Path, cache: Path, *extra: str, policy: str = "navgpt", timeout: float = RUN_TIMEOUT) -> Run:
    cmd = [sys.executable, "-m", "spatialnav.cli", "rollout", "--env", ENV_ID, "--policy", policy]
    cmd += ["--out", str(out), "--episodes", str(EPISODES), "--max-steps", str(MAX_STEPS)]
    cmd += ["--concurrency", "1", "--json"]
    if policy == "navgpt":
        cmd += ["--llm-base-url", URL, "--llm-model", MODEL, "--llm-timeout", "180"]
        cmd += ["--llm-max-tokens", "96", "--cache", str(cache)]
    cmd += list(extra)
    start = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=out.parent)
    return Run(cmd, out, proc.returncode, proc.stdout, proc.stderr, time.monotonic() - start)


def kind(fault: str) -> str:
    return fault.split(":", 1)[0]


@pytest.fixture(scope="module")
def planned(tmp_path_factory) -> list[str]:
    """The instr_ids the run should cover: the same --episodes/--seed with a policy that needs
    no endpoint (the selection depends only on the split, --episodes and --seed)."""
    base = tmp_path_factory.mktemp("plan")
    run = rollout(base / "out", base / "cache", policy="random", timeout=120)
    run.summary()
    ids = [r["instr_id"] for r in run.records()]
    assert len(ids) == len(set(ids)) == EPISODES, ids
    return sorted(ids)


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def first(tmp_path_factory, cache) -> Run:
    RUNS["first"] = rollout(tmp_path_factory.mktemp("first") / "out", cache)
    return RUNS["first"]


@pytest.fixture(scope="module")
def rerun(tmp_path_factory, cache, first) -> Run:
    first.summary()  # the first run filled the cache
    RUNS["rerun"] = rollout(tmp_path_factory.mktemp("rerun") / "out", cache)
    return RUNS["rerun"]


@pytest.fixture(scope="module", autouse=True)
def report():
    """Prints what was measured after the module's tests (run with -s to see it)."""
    yield
    run = RUNS.get("first")
    if run is None:
        return
    if run.returncode != 0:
        print(f"\n== llama.cpp run FAILED\n{run.describe()}")
        return
    metrics, records = run.metrics(), run.records()
    llm = metrics["llm"]
    steps = [s for r in records for s in r["steps"]]
    decisions = metrics.get("decisions", len(steps))
    faults_by_kind = llm["faults_by_kind"]
    per_step = collections.Counter(len(s["faults"]) for s in steps)
    latencies = [s["latency_s"] for s in steps if s["latency_s"] > 0]
    lines = [
        "",
        "== llama.cpp integration run (navgpt, Gemma 3 270M Q4_K_M)",
        f"command: {' '.join(run.cmd)}",
        f"wall time: {run.wall_s:.1f} s (metrics elapsed_s {metrics.get('elapsed_s', float('nan')):.1f})",
        f"episodes: {metrics['episodes']}  decisions: {decisions}  SR: {metrics['SR']:.3f}  "
        f"SPL: {metrics['SPL']:.3f}  NE: {metrics['NE']:.2f} m",
        f"requests: {llm['requests']}  retries: {llm['retries']}  cache_hits: {llm['cache_hits']}",
        f"tokens: prompt {llm['prompt_tokens']}  completion {llm['completion_tokens']}  "
        f"(per decision {llm['prompt_tokens'] / max(decisions, 1):.0f} / "
        f"{llm['completion_tokens'] / max(decisions, 1):.0f})",
        f"latency per decision: mean {sum(latencies) / max(len(latencies), 1):.1f} s, "
        f"max {max(latencies, default=0):.1f} s",
        f"faults: {llm['faults']}  by kind: {json.dumps(faults_by_kind, sort_keys=True)}",
        f"faults per step: {llm['faults'] / max(decisions, 1):.2f}  "
        f"parse faults per step: {faults_by_kind.get('parse', 0) / max(decisions, 1):.2f}  "
        f"steps by fault count: {dict(sorted(per_step.items()))}",
        f"actions: STOP {sum(s['action'] == STOP for s in steps)} of {len(steps)}",
    ]
    for r in records:
        cells = [f"{s['action'][:8]}{'!' + ','.join(s['faults']) if s['faults'] else ''}" for s in r["steps"]]
        lines.append(f"  {r['instr_id']}: SR {r['score']['SR']:.0f}  " + " -> ".join(cells))
    again = RUNS.get("rerun")
    if again is not None:
        lines.append(f"rerun from the cache: {again.wall_s:.1f} s, exit {again.returncode}")
    print("\n".join(lines))


def test_the_run_completes(first, planned):
    summary = first.summary()
    assert "Traceback" not in first.stderr, first.describe()
    metrics = first.metrics()
    assert metrics["partial"] is False, first.describe()
    assert metrics["episodes"] == metrics["episodes_planned"] == EPISODES, metrics
    assert metrics["llm_model"] == MODEL
    assert summary["llm"] == metrics["llm"], "--json and metrics.json disagree on the LLM totals"
    for key in ("SR", "SPL", "NE", "nDTW"):
        assert summary[key] == metrics[key], key


def test_every_planned_episode_recorded_once(first, planned):
    first.summary()
    counts = collections.Counter(r["instr_id"] for r in first.records())
    assert sorted(counts) == planned, f"recorded {sorted(counts)}, planned {planned}"
    assert all(n == 1 for n in counts.values()), counts
    assert sorted(p["instr_id"] for p in first.predictions()) == planned


def test_every_action_is_stop_or_a_candidate(first):
    """Replays each recorded episode in the env: each step's action must be STOP or one of the
    candidates at that step, and the recorded trajectory must be where those actions lead."""
    import spatialnav

    first.summary()
    env = spatialnav.DiscreteNavEnv(task="r2r", source="builtin", max_steps=MAX_STEPS)
    predicted = {p["instr_id"]: p["trajectory"] for p in first.predictions()}
    for record in first.records():
        iid, steps, trajectory = record["instr_id"], record["steps"], record["trajectory"]
        assert predicted[iid] == trajectory, iid
        _, info = env.reset(options={"instr_id": iid})
        assert trajectory[0][0] == info["viewpoint"], iid
        assert 1 <= len(steps) <= MAX_STEPS, (iid, len(steps))
        moves = 0
        for i, step in enumerate(steps):
            action, candidates = step["action"], info["candidate_viewpoints"]
            where = f"{iid} step {i}: {action!r} with candidates {candidates}"
            assert action == STOP or action in candidates, f"illegal action at {where}"
            if action == STOP:
                assert i == len(steps) - 1, f"steps after STOP at {where}"
                break
            _, _, terminated, truncated, info = env.step(candidates.index(action) + 1)
            moves += 1
            assert info["viewpoint"] == action == trajectory[moves][0], where
        assert record["stopped"] == (steps[-1]["action"] == STOP), iid
        assert len(trajectory) == moves + 1, iid
        if not record["stopped"]:
            assert len(steps) == MAX_STEPS, f"{iid} ended after {len(steps)} moves without STOP"


def test_faults_are_recorded_and_add_up(first):
    first.summary()
    llm, records = first.metrics()["llm"], first.records()
    steps = [(r["instr_id"], i, s) for r in records for i, s in enumerate(r["steps"])]
    faults = [f for _, _, s in steps for f in s["faults"]]
    assert llm["faults"] == len(faults)
    assert llm["faults_by_kind"] == dict(collections.Counter(kind(f) for f in faults))
    assert set(llm["faults_by_kind"]) <= FAULT_KINDS, llm["faults_by_kind"]
    assert llm["requests"] == sum(s["requests"] for _, _, s in steps)
    assert llm["retries"] == sum(s["retries"] for _, _, s in steps)
    assert llm["prompt_tokens"] == sum(s["prompt_tokens"] for _, _, s in steps)
    assert llm["completion_tokens"] == sum(s["completion_tokens"] for _, _, s in steps)
    assert llm["cache_hits"] == 0, "a fresh cache answered"
    assert llm["cost_usd"] == 0.0

    # The json_schema refusal: met once (concurrency 1: the first request of the run), then the
    # json_object fallback for the rest of the run.
    refused = [(iid, i, f) for iid, i, s in steps for f in s["faults"] if kind(f) == "format_refused"]
    assert len(refused) == 1, refused
    assert refused[0][1:] == (0, "format_refused:JsonSchema"), refused
    assert refused[0][0] == records[0]["instr_id"], (refused, records[0]["instr_id"])
    assert records[0]["steps"][0]["requests"] >= 2, "the refused request and the one that answered"

    for iid, i, s in steps:
        where = f"{iid} step {i}: {s}"
        kinds = [kind(f) for f in s["faults"]]
        problems = sum(k in PROBLEM_KINDS for k in kinds)
        assert problems <= 2, where
        assert s["template"] == "navgpt/v2", where
        assert ("fallback" in kinds) == (problems == 2 or "request_failed" in kinds), where
        if "request_failed" not in kinds:
            # One prompt per round: the question, and the correction after a bad reply.
            assert len(s["prompt_sha256"]) == min(2, 1 + problems), where
            assert s["prompt_tokens"] > 0 and s["completion_tokens"] > 0, where
            assert s["latency_s"] > 0, where
        assert s["thought"] is None or isinstance(s["thought"], str), where


def test_the_rerun_is_answered_from_the_cache(first, rerun):
    first_steps = [s for r in first.records() for s in r["steps"]]
    summary = rerun.summary()
    llm = summary["llm"]
    assert llm["requests"] == 0, f"the rerun asked the endpoint\n{rerun.describe()}"
    # One cached reply per round that got an answer (a failed request leaves its prompt hash).
    answered = sum(len(s["prompt_sha256"]) for s in first_steps)
    failed = sum(1 for s in first_steps for f in s["faults"] if kind(f) == "request_failed")
    assert llm["cache_hits"] == answered - failed, llm
    assert (rerun.out / "predictions.json").read_bytes() == (first.out / "predictions.json").read_bytes()
    again = [s["action"] for r in rerun.records() for s in r["steps"]]
    assert again == [s["action"] for s in first_steps]
    for key in ("SR", "SPL", "NE", "nDTW", "decisions"):
        assert rerun.metrics()[key] == first.metrics()[key], key


def test_replay_without_the_reply_fails_naming_episode_and_step(first, tmp_path_factory):
    first.summary()
    base = tmp_path_factory.mktemp("replay")
    empty = base / "empty-cache"
    empty.mkdir()
    run = rollout(base / "out", empty, "--replay", timeout=120)
    assert run.returncode == 2, run.describe()
    assert "Traceback" not in run.stderr, run.describe()
    found = re.search(r"episode (\S+) step (\d+)", run.stderr)
    assert found, run.describe()
    # Concurrency 1: the first episode the run takes up, at its first decision.
    assert found.groups() == (first.records()[0]["instr_id"], "0"), run.describe()
    assert run.wall_s < 60, f"--replay took {run.wall_s:.0f} s: did it call the endpoint?"
