"""The offline grounding policy: its success on the real val_unseen splits and on a freshly
generated procedural dataset, against random in the same run; ``spatialnav evaluate`` gives
the numbers of its ``metrics.json``; it runs from Python too; and a split whose scans have no
object boxes still runs, from the graph and the instruction alone."""

from __future__ import annotations

import json

import pytest
import spatialnav
from spatialnav import _core
from spatialnav.cli import main


def rollout(env, policy, out, *extra):
    """Runs ``spatialnav rollout`` and returns its metrics.json."""
    assert main(["rollout", "--env", env, "--policy", policy, "--out", str(out), "--json", *extra]) == 0
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """A procedural dataset from a seed no part of the policy was tuned on."""
    out = tmp_path_factory.mktemp("houses")
    assert main(["generate", "--houses", "24", "--seed", "31337", "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.parametrize(("env", "least"), [("SpatialNav/R2R-v0", 0.35), ("SpatialNav/REVERIE-v0", 0.45)])
def test_grounding_on_the_real_val_unseen_split(data_dir, tmp_path, capsys, env, least):
    args = ["--split", "val_unseen", "--data-dir", str(data_dir)]
    m = rollout(env, "grounding", tmp_path / "g", *args)
    assert m["SR"] >= least, m
    random = rollout(env, "random", tmp_path / "r", *args)
    assert m["SR"] > 3 * random["SR"], (m["SR"], random["SR"])
    if env == "SpatialNav/REVERIE-v0":
        assert m["RGS"] > 0.3, m
    # The official evaluator on the written predictions gives the run's numbers.
    task = "r2r" if "R2R" in env else "reverie"
    argv = ["evaluate", "--task", task, "--split", "val_unseen", "--data-dir", str(data_dir)]
    capsys.readouterr()
    assert main([*argv, "--predictions", str(tmp_path / "g" / "predictions.json"), "--json"]) == 0
    evaluated = json.loads(capsys.readouterr().out)
    for key in ("SR", "SPL", "nDTW", "OSR") if task == "r2r" else ("SR", "SPL", "RGS"):
        assert evaluated[key] == pytest.approx(m[key], abs=1e-9), key


@pytest.mark.parametrize("env", ["SpatialNav/R2R-v0", "SpatialNav/REVERIE-v0"])
def test_grounding_on_a_generated_dataset(generated, tmp_path, env):
    args = ["--split", "val_unseen", "--data-dir", str(generated)]
    m = rollout(env, "grounding", tmp_path / "g", *args)
    random = rollout(env, "random", tmp_path / "r", *args)
    assert m["SR"] >= 0.7 and m["SR"] > random["SR"] + 0.4, (m["SR"], random["SR"])


def test_grounding_without_object_boxes_plans_from_the_graph(data_dir, tmp_path):
    # R2R val_seen's scans have no boxes here: the explored scene is the graph alone.
    args = ["--split", "val_seen", "--data-dir", str(data_dir), "--episodes", "300"]
    m = rollout("SpatialNav/R2R-v0", "grounding", tmp_path / "g", *args)
    random = rollout("SpatialNav/R2R-v0", "random", tmp_path / "r", *args)
    assert m["SR"] > 0.4 and m["SR"] > 3 * random["SR"], (m["SR"], random["SR"])


def test_grounding_from_python_and_on_a_predicted_graph(tmp_path):
    world = spatialnav.World.builtin("r2r")
    names = [p[0] for p in _core.policy_names()]
    assert "grounding" in names and "grounding-predicted" in names
    truth = _core.rollout(world, "grounding", str(tmp_path / "gt"), episodes=60, seed=1)
    predicted = _core.rollout(world, "grounding-predicted", str(tmp_path / "pred"), episodes=60, seed=1)
    for m in (truth, predicted):
        assert m["summary"]["SR"] > 0.4, m
    steps = [json.loads(line) for line in (tmp_path / "gt" / "episodes.jsonl").read_text().splitlines()]
    assert all(s["steps"][-1]["action"] == "STOP" for s in steps)
    assert "planned goal" in steps[0]["steps"][-1]["thought"]
