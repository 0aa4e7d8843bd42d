"""Sweeps end to end: specs resolved into cells, the tables they write, resume after SIGKILL, the
cost estimate against a loopback server, one bound on requests in flight across cells, Ray, the
shipped specs, and bad specs that must fail before anything runs, naming their key."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from spatialnav import _core
from spatialnav.cli import main
from spatialnav.testing.openai_server import OpenAIServer

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "sweeps"


def write_spec(folder: Path, text: str, name: str = "spec.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def sweep(*args) -> int:
    return main(["sweep", *map(str, args)])


def read_csv(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(path.read_text(encoding="utf-8"))))


def cell_dirs(out: Path) -> dict[str, dict]:
    record = json.loads((out / "sweep.json").read_text())
    return {c["name"]: c for c in record["cells"]}


def records_of(cell: dict) -> list[dict]:
    out = []
    for shard in cell["shards"]:
        path = Path(shard) / "episodes.jsonl"
        out += [json.loads(line) for line in path.read_text().splitlines()]
    return out


def shard_bytes(out: Path) -> dict[str, list[bytes]]:
    return {
        name: [Path(s, "episodes.jsonl").read_bytes() for s in c["shards"]]
        for name, c in cell_dirs(out).items()
    }


GRID = """
    title = "two policies"
    layout = "cells"
    reference = "policy=grounding"

    [base]
    env = "SpatialNav/Synthetic-R2R-v0"
    sample = { n = 24, seed = 2 }

    [grid]
    policy = ["grounding", "random"]
"""


def test_a_grid_writes_its_sample_tables_and_plots_and_matches_rollout(tmp_path):
    spec = write_spec(tmp_path, GRID)
    out = tmp_path / "out"
    assert sweep(spec, "--out", out) == 0
    cells = cell_dirs(out)
    assert sorted(cells) == ["policy=grounding", "policy=random"]
    world = _core.World.builtin("r2r", _core.DEFAULT_MAX_STEPS)
    sample = _core.sample_episodes(world, 24, None, 2)
    # Without scans, the draw is rollout's own: `rollout --episodes 24 --seed 2` runs these.
    _core.rollout(world, "stop", str(tmp_path / "drawn"), 24, 2, 1, progress=False)
    drawn = [
        json.loads(line)["instr_id"]
        for line in (tmp_path / "drawn" / "episodes.jsonl").read_text().splitlines()
    ]
    assert sorted(drawn) == sorted(sample)
    for cell in cells.values():
        assert Path(cell["instr_ids"]).read_text().split() == sample
        assert sorted(r["instr_id"] for r in records_of(cell)) == sorted(sample)
        assert cell["prompt"] is None and cell["observation"]["panorama"] == "off"
    rows = {r["cell"]: r for r in read_csv(out / "tables" / "cells.csv")}
    assert list(next(iter(rows.values())))[:4] == ["cell", "policy", "n", "TL"]
    assert rows["policy=grounding"]["n"] == "24"
    assert rows["policy=grounding"]["delta_SR"] in ("0.00", "+0.00", "-0.00")
    # The same episodes through rollout give the same numbers.
    direct = _core.rollout(world, "grounding", None, None, 0, 1, subset=sample)
    assert float(rows["policy=grounding"]["SR"]) == pytest.approx(100 * direct["summary"]["SR"], abs=0.005)
    assert float(rows["policy=grounding"]["SPL"]) == pytest.approx(100 * direct["summary"]["SPL"], abs=0.005)
    assert float(rows["policy=random"]["SR"]) < float(rows["policy=grounding"]["SR"])
    assert float(rows["policy=random"]["p_SR"]) < 0.05
    assert (out / "tables" / "cells.md").read_text().startswith("# two policies")
    assert (out / "plots" / "cells-bars.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    record = json.loads((out / "sweep.json").read_text())
    assert record["status"] == "done" and record["spec"]["grid"]["policy"] == ["grounding", "random"]
    assert record["version"]


def test_a_rerun_reuses_finished_cells_and_a_changed_setting_makes_a_new_cell(tmp_path, capsys):
    spec = write_spec(tmp_path, GRID)
    out = tmp_path / "out"
    assert sweep(spec, "--out", out) == 0
    first = {
        name: [Path(s, "episodes.jsonl").read_bytes() for s in c["shards"]]
        for name, c in cell_dirs(out).items()
    }
    table = (out / "tables" / "cells.csv").read_bytes()
    assert sweep(spec, "--out", out) == 0
    again = {
        name: [Path(s, "episodes.jsonl").read_bytes() for s in c["shards"]]
        for name, c in cell_dirs(out).items()
    }
    assert again == first and (out / "tables" / "cells.csv").read_bytes() == table
    before = {c["dir"] for c in cell_dirs(out).values()}
    assert sweep(spec, "--out", out, "--set", "max_steps=12") == 0
    after = {c["dir"] for c in cell_dirs(out).values()}
    assert not before & after, "a changed setting is a new cell"


def test_a_sample_of_scans_and_a_sample_file_give_the_same_episodes_again(tmp_path):
    spec = write_spec(
        tmp_path,
        """
        [base]
        env = "SpatialNav/Synthetic-REVERIE-v0"
        policy = "grounding"
        sample = { n = 10, scans = 2, seed = 5 }
        """,
    )
    out = tmp_path / "out"
    assert sweep(spec, "--out", out) == 0
    (cell,) = cell_dirs(out).values()
    ids = Path(cell["instr_ids"]).read_text().split()
    world = _core.World.builtin("reverie", _core.DEFAULT_MAX_STEPS)
    scans = {r["scan"] for r in records_of(cell)}
    assert len(ids) == 10 and len(scans) <= 2
    again = write_spec(
        tmp_path,
        f"""
        [base]
        env = "SpatialNav/Synthetic-REVERIE-v0"
        policy = "grounding"
        sample = {{ file = "{cell["instr_ids"]}" }}
        """,
        "again.toml",
    )
    assert sweep(again, "--out", tmp_path / "again") == 0
    (rerun,) = cell_dirs(tmp_path / "again").values()
    assert Path(rerun["instr_ids"]).read_text().split() == ids
    assert sorted(r["instr_id"] for r in records_of(rerun)) == sorted(ids)
    assert ids == _core.sample_episodes(world, 10, 2, 5)


R2R = "[base]\nenv = 'SpatialNav/Synthetic-R2R-v0'\n"
BAD_SPECS = {
    "top-level key": (
        "layuot = 'cells'\n{R2R}policy = 'random'",
        "layuot",
    ),
    "base key": ("{R2R}policy = 'random'\nmax_step = 3", "max_step"),
    "group key": (
        "{R2R}policy = 'random'\nsample = { m = 3 }",
        "sample.m",
    ),
    "observation key": (
        "{R2R}policy = 'grounding'\nobserve = { radiuss = 3 }",
        "radiuss",
    ),
    "empty grid": (
        "{R2R}[grid]\npolicy = []",
        "[grid] policy is empty",
    ),
    "grid not a list": (
        "{R2R}[grid]\npolicy = 'random'",
        "expected a list",
    ),
    "reference": (
        "reference = 'nope'\n{R2R}[grid]\npolicy = ['random']",
        "reference = 'nope'",
    ),
    "llm without endpoint": (
        "{R2R}policy = 'navgpt'",
        "llm.base_url",
    ),
    "sample too large": (
        "{R2R}policy = 'random'\nsample = { n = 100000 }",
        "100000 episodes were asked for",
    ),
    "too many scans": (
        "{R2R}policy = 'random'\nsample = { scans = 9 }",
        "9 scans were asked for",
    ),
    "unknown policy": (
        "{R2R}policy = 'nope'",
        "unknown policy 'nope'",
    ),
    "unknown env": ("[base]\nenv = 'SpatialNav/Nope-v0'\npolicy = 'random'", "env 'SpatialNav/Nope-v0'"),
    "not toml": ("[base\nenv = 1", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_a_bad_spec_fails_before_anything_runs_naming_its_key(case, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    text, expected = BAD_SPECS[case]
    spec = write_spec(tmp_path, text.replace("{R2R}", R2R))
    out = tmp_path / "out"
    assert sweep(spec, "--out", out) == 2
    err = capsys.readouterr().err
    assert "spatialnav: error:" in err and str(spec) in err and expected in err, err
    assert not out.exists(), "nothing runs and nothing is written"


def test_a_bad_sample_file_names_the_file_and_entry(tmp_path, capsys):
    ids = tmp_path / "ids.txt"
    ids.write_text("9_0\nno-such-episode\n")
    spec = write_spec(
        tmp_path,
        f"{R2R}policy = 'random'\nsample = {{ file = '{ids}' }}\n",
    )
    assert sweep(spec, "--out", tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert str(ids) in err and "'no-such-episode' (entry 2)" in err, err


def test_set_overrides_a_key_and_names_an_unknown_one(tmp_path, capsys):
    spec = write_spec(tmp_path, GRID)
    assert (
        sweep(spec, "--out", tmp_path / "o", "--set", "grid.policy=['forward']", "reference=policy=forward")
        == 0
    )
    assert sorted(cell_dirs(tmp_path / "o")) == ["policy=forward"]
    assert sweep(spec, "--out", tmp_path / "x", "--set", "observe.nope=1") == 2
    assert "nope" in capsys.readouterr().err


def test_conflicting_settings_on_the_real_scans_fail_up_front(data_dir, tmp_path, capsys):
    predicted = write_spec(
        tmp_path,
        f"[base]\nenv = 'SpatialNav/R2R-v0'\ndata_dir = '{data_dir}'\npolicy = 'grounding-predicted'\n",
        "predicted.toml",
    )
    assert sweep(predicted, "--out", tmp_path / "p") == 2
    err = capsys.readouterr().err
    assert "point cloud" in err and str(predicted) in err, err
    compass = write_spec(
        tmp_path,
        f"""
        [base]
        env = "SpatialNav/R2R-v0"
        data_dir = "{data_dir}"
        policy = "spatialnav"
        observe = {{ panorama = "compass" }}
        llm = {{ base_url = "http://127.0.0.1:9/v1", model = "m" }}
        """,
        "compass.toml",
    )
    assert sweep(compass, "--out", tmp_path / "c") == 2
    err = capsys.readouterr().err
    assert ("mesh" in err or "skybox" in err) and str(compass) in err, err
    assert not (tmp_path / "p").exists() and not (tmp_path / "c").exists()


SLOW_POLICY = '''
import os, time

class Slow:
    """forward's rule, slowly, logging each episode it starts."""

    def reset(self, obs):
        with open(os.environ["SLOW_LOG"], "a") as f:
            f.write(obs["instr_id"] + "\\n")

    def act(self, obs):
        time.sleep(0.02)
        if obs["step"] >= 3 or not obs["candidates"]:
            return "STOP"
        return min(obs["candidates"], key=lambda c: abs(c["rel_heading"]))["id"]
'''


def test_a_sweep_killed_with_sigkill_runs_each_episode_once_and_gives_the_same_tables(tmp_path):
    (tmp_path / "slow_policy.py").write_text(SLOW_POLICY)
    spec = write_spec(
        tmp_path,
        """
        layout = "cells"
        [base]
        policy = "slow_policy:Slow"
        sample = { n = 30, seed = 1 }
        [grid]
        env = ["SpatialNav/Synthetic-R2R-v0", "SpatialNav/Synthetic-REVERIE-v0"]
        """,
    )
    env = {**os.environ, "SLOW_LOG": str(tmp_path / "first.log"), "PYTHONPATH": str(tmp_path)}
    command = [sys.executable, "-m", "spatialnav.cli", "sweep", str(spec), "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    written = lambda: sum(  # noqa: E731
        len(p.read_text().splitlines()) for p in (tmp_path / "out").glob("cells/*/shards/*/episodes.jsonl")
    )
    while time.monotonic() < deadline and written() < 10:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = {
        json.loads(line)["instr_id"] + p.parent.parent.parent.name
        for p in (tmp_path / "out").glob("cells/*/shards/*/episodes.jsonl")
        for line in p.read_text().splitlines()
    }
    assert 10 <= len(done_before) < 60, "killed mid-sweep"
    env["SLOW_LOG"] = str(tmp_path / "second.log")
    rerun = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    cells = cell_dirs(tmp_path / "out")
    for cell in cells.values():
        ids = [r["instr_id"] for r in records_of(cell)]
        assert len(ids) == len(set(ids)) == 30, "every episode recorded exactly once"
    finished_then = {i for i in done_before}
    started_again = set((tmp_path / "second.log").read_text().split())
    for cell in cells.values():
        name = Path(cell["dir"]).name
        again = {i for i in started_again if i + name in finished_then}
        assert not again, f"episodes finished before the kill ran again: {sorted(again)[:3]}"
    env["SLOW_LOG"] = str(tmp_path / "third.log")
    whole = [*command[:-1], str(tmp_path / "whole")]
    subprocess.run(whole, cwd=tmp_path, env=env, capture_output=True, check=True, timeout=120)
    for name in ("cells.csv", "cells.md"):
        assert (tmp_path / "out" / "tables" / name).read_bytes() == (
            tmp_path / "whole" / "tables" / name
        ).read_bytes()


@pytest.mark.parametrize("env", ["SpatialNav/Synthetic-R2R-v0", "SpatialNav/Synthetic-R2R-CE-Waypoint-v0"])
def test_the_dry_run_estimate_is_within_a_quarter_of_the_requests_made(env, tmp_path):
    continuous = "-CE-" in env
    if continuous:
        world = _core.ContinuousWorld.builtin("r2r-ce")
    else:
        world = _core.World.builtin("r2r", _core.DEFAULT_MAX_STEPS)
    instructions = world.instructions()
    counts: dict[str, int] = {}
    for text in instructions:
        counts[text] = counts.get(text, 0) + 1
    every = _core.sample_episodes(world)
    ids = [i for i, text in zip(every, instructions, strict=True) if counts[text] == 1][:12]
    by_instruction = {instructions[every.index(i)]: i for i in ids}
    oracle_dir = tmp_path / "oracle"
    oracle = _core.rollout(world, "oracle", str(oracle_dir), None, 0, 1, waypoints=continuous, subset=ids)
    assert oracle["episodes"] == len(ids)
    decisions = {
        # The oracle's moves, then its STOP.
        json.loads(line)["instr_id"]: len(json.loads(line)["steps"])
        for line in (oracle_dir / "episodes.jsonl").read_text().splitlines()
    }
    asked: dict[tuple[str, str], int] = {}
    lock = threading.Lock()

    def reply(body):
        text = json.dumps(body["messages"])
        instr_id = next(i for t, i in by_instruction.items() if json.dumps(t)[1:-1] in text)
        # Each cell's episode counts apart: the cells' system prompts differ.
        key = (instr_id, json.dumps(body["messages"][0]))
        with lock:
            asked[key] = asked.get(key, 0) + 1
            k = asked[key]
        schema = body["response_format"]["json_schema"]["schema"]
        actions = schema["properties"]["action"]["enum"]
        moves = [a for a in actions if a != "STOP"]
        action = "STOP" if k >= decisions[instr_id] or not moves else moves[0]
        return json.dumps({"thought": "loopback", "action": action})

    sample = tmp_path / "ids.txt"
    sample.write_text("\n".join(ids) + "\n")
    spec = write_spec(
        tmp_path,
        f"""
        [base]
        env = "{env}"
        sample = {{ file = "{sample}" }}
        [grid]
        policy = ["navgpt", "spatialnav"]
        """,
    )
    with OpenAIServer(reply=reply) as server:
        llm = ["--llm-base-url", server.base_url, "--llm-model", "loopback-model"]
        command = [sys.executable, "-m", "spatialnav.cli", "sweep", str(spec), "--out", str(tmp_path / "o")]
        dry = subprocess.run(
            [*command, "--dry-run", "--json", *llm], capture_output=True, text=True, check=True
        )
        estimate = json.loads(dry.stdout)
        assert not (tmp_path / "o").exists(), "a dry run runs nothing"
        assert not server.chat_requests, "a dry run sends nothing"
        assert sweep(spec, "--out", tmp_path / "o", *llm) == 0
        made = len(server.chat_requests)
        reported = sum(
            step["prompt_tokens"]
            for cell in cell_dirs(tmp_path / "o").values()
            for record in records_of(cell)
            for step in record["steps"]
        )
    assert set(estimate) == {"cells", "totals"}
    for row in estimate["cells"]:
        assert {"cell", "episodes", "requests", "prompt_tokens", "cost_usd"} <= set(row)
        assert row["episodes"] == len(ids)
    planned = estimate["totals"]["requests"]
    assert abs(planned - made) <= 0.25 * made, (planned, made)
    assert abs(estimate["totals"]["prompt_tokens"] - reported) <= 0.25 * reported, (
        estimate["totals"],
        reported,
    )


def test_one_bound_on_requests_in_flight_holds_across_cells(tmp_path):
    spec = write_spec(
        tmp_path,
        """
        [base]
        env = "SpatialNav/Synthetic-R2R-v0"
        sample = { n = 8, seed = 4 }
        [grid]
        policy = ["navgpt", "smap-only"]
        """,
    )
    with OpenAIServer(latency_s=0.05) as server:
        args = ["--llm-base-url", server.base_url, "--llm-model", "loopback-model", "--concurrency", "3"]
        assert sweep(spec, "--out", tmp_path / "o", *args) == 0
        spans = [(r["t_start"], r["t_end"]) for r in server.requests if r.get("index") is not None]
    events = sorted([(t0, 1) for t0, _ in spans] + [(t1, -1) for _, t1 in spans])
    level = peak = 0
    for _, step in events:
        level += step
        peak = max(peak, level)
    assert peak == 3, f"at most 3 requests in flight across both cells, and the bound is used: {peak}"


def test_ray_gives_the_same_tables_as_a_local_run(tmp_path):
    ray = pytest.importorskip("ray", reason="the ray extra is not installed (tests/run.sh installs it)")
    spec = write_spec(tmp_path, GRID)
    assert sweep(spec, "--out", tmp_path / "local") == 0
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert sweep(spec, "--out", tmp_path / "ray", "--ray", "auto", "--set", "shard_episodes=7") == 0
    finally:
        ray.shutdown()
    shards = [s for c in cell_dirs(tmp_path / "ray").values() for s in c["shards"]]
    assert len(shards) == 8, "each cell cut into shards of at most 7 episodes"
    for name in ("cells.csv", "cells.md"):
        assert (tmp_path / "ray" / "tables" / name).read_bytes() == (
            tmp_path / "local" / "tables" / name
        ).read_bytes()


@pytest.mark.parametrize("name", ["main-results", "smap-baselines", "components"])
def test_the_shipped_specs_run_offline_on_the_built_in_houses(name, tmp_path):
    out = tmp_path / name
    assert sweep(EXAMPLES / f"{name}.toml", "--out", out, "--offline", "--set", "sample.n=8") == 0
    rows = read_csv(out / "tables" / f"{name}.csv")
    assert rows and all(r["n"] == "8" for r in rows)
    assert (out / "tables" / f"{name}.md").read_text().strip()
    assert (out / "plots" / f"{name}-bars.png").stat().st_size > 10_000


@pytest.mark.parametrize("name", ["radius", "visual-format"])
def test_the_llm_only_specs_run_through_a_loopback_endpoint(name, tmp_path):
    out = tmp_path / name
    with OpenAIServer() as server:
        llm = ["--llm-base-url", server.base_url, "--llm-model", "loopback-model"]
        assert sweep(EXAMPLES / f"{name}.toml", "--out", out, "--set", "sample.n=4", *llm) == 0
    rows = {r["cell"]: r for r in read_csv(out / "tables" / f"{name}.csv")}
    assert (out / "plots" / f"{name}-bars.png").exists()
    if name == "radius":
        assert [r["radius"] for r in rows.values()] == ["3.84", "7.68", "11.52"]
        assert (out / "plots" / "radius-SR-vs-radius.png").stat().st_size > 10_000
    else:
        sizes = [float(rows[f"compass {s}"]["image_bytes"]) for s in (512, 1024, 1536)]
        assert sizes == sorted(sizes) and sizes[0] > 0
        assert float(rows["8 views of 256 px"]["visual_tokens"]) > float(
            rows["compass 1024"]["visual_tokens"]
        )


def test_the_real_data_component_spec_matches_rollout(data_dir, r2r_world, tmp_path):
    out = tmp_path / "gc"
    spec = EXAMPLES / "grounding-components-r2r.toml"
    assert sweep(spec, "--out", out, "--data-dir", data_dir) == 0
    rows = {r["cell"]: r for r in read_csv(out / "tables" / "components.csv")}
    full, prior = rows["grounding"], rows["prior (instruction off)"]
    assert full["n"] == prior["n"] == "2349"
    assert prior["instruction"] == "off" and full["instruction"] == "on"
    for row in (full, prior):
        assert float(row["SR_lo"]) < float(row["SR"]) < float(row["SR_hi"])
    assert float(prior["SR_hi"]) < float(full["SR_lo"]), "the instruction adds more than noise"
    assert float(prior["p_SR"]) < 0.001 and float(prior["delta_SR"]) < 0
    for row, settings in ((full, None), (prior, {"instruction": "off"})):
        direct = _core.rollout(r2r_world, "grounding", None, None, 0, 2, settings=settings)
        assert float(row["SR"]) == pytest.approx(100 * direct["summary"]["SR"], abs=0.005)
        assert float(row["NE"]) == pytest.approx(direct["summary"]["NE"], abs=0.005)
