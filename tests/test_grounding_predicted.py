"""``grounding-predicted``: the grounding policy over the scene graph built from the point
cloud. On the real scans, which have no point cloud here, it is refused before any episode
runs (and so is a predicted ``scene_graph`` observation), instead of silently reading the
graph of the object boxes. On the built-in REVERIE houses it names, at STOP, one of the
objects the env says are visible from the final viewpoint (the predicted graph's own ids are
not the env's), and grounds objects nearly as well as ``grounding`` on the ground truth."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest
import spatialnav
from spatialnav import _core
from spatialnav.cli import main


def test_the_real_scans_refuse_a_predicted_graph(data_dir, tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["rollout", "--env", "SpatialNav/R2R-v0", "--split", "val_unseen", "--data-dir", str(data_dir)]
    assert main([*argv, "--policy", "grounding-predicted", "--episodes", "20", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "grounding-predicted" in err and "no point cloud or mesh here" in err, err
    assert "Traceback" not in err
    # Refused before anything ran or was written: the same folder then takes the gt run.
    assert not (out / "episodes.jsonl").exists()
    assert main([*argv, "--policy", "grounding", "--episodes", "20", "--out", str(out)]) == 0
    # The Gymnasium observation is refused at construction, as the predicted map is.
    with pytest.raises(spatialnav.SpatialNavError, match="no predicted scene graph"):
        gym.make("SpatialNav/R2R-v0", data_dir=str(data_dir), observations={"scene_graph": "predicted"})


def final_visible_ids(world, record) -> set[str]:
    """The ids of the objects the env lists as visible from the record's last viewpoint,
    found by walking its trajectory in a core env."""
    env = _core.DiscreteEnv(world, world.max_degree, world.max_visible_objects)
    env.reset(world.index_of(record["instr_id"]))
    for viewpoint, *_ in record["trajectory"][1:]:
        info = env.info()
        if viewpoint != info["viewpoint"]:
            env.step(info["candidate_viewpoints"].index(viewpoint) + 1)
    return {obj_id for obj_id, _ in env.info()["visible_objects"]}


def test_predicted_grounding_names_visible_objects_on_the_builtin_houses(tmp_path):
    world = spatialnav.World.builtin("reverie")
    policies = ("grounding", "grounding-predicted")
    runs = {p: _core.rollout(world, p, str(tmp_path / p), seed=1) for p in policies}
    truth, predicted = (runs[p]["summary"] for p in policies)
    # Measured: RGS 0.889 on the ground truth, 0.800 on the predicted graph (SR 0.800); it
    # was 0.017 when the detections' own ids were named.
    assert predicted["RGS"] >= 0.8 * truth["RGS"], (predicted, truth)
    assert predicted["RGS"] >= 0.9 * predicted["SR"], predicted
    lines = (tmp_path / "grounding-predicted" / "episodes.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    named = [r for r in records if r.get("predObjId") is not None]
    assert len(named) >= 0.9 * len(records)
    for r in named:
        assert str(r["predObjId"]) in final_visible_ids(world, r), r["instr_id"]
