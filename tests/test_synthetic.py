"""The embedded default (procedural houses, no download) and generated datasets, end to end."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import spatialnav  # noqa: F401  (registers the ids)
from gymnasium.utils.env_checker import check_env
from spatialnav import _core
from spatialnav.cli import main


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("env_id", ["SpatialNav/Synthetic-R2R-v0", "SpatialNav/Synthetic-REVERIE-v0"])
def test_synthetic_ids_need_no_data_and_pass_the_gymnasium_checker(env_id, monkeypatch):
    monkeypatch.setenv("SPATIALNAV_DATA", "/nonexistent")
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert isinstance(obs["instruction"], str) and obs["instruction"]
    # The shortest-path expert reaches the goal.
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(info["oracle_action"])
        done = terminated or truncated
    assert terminated and reward > 0
    env.close()


def test_synthetic_vector_env_steps_batches():
    envs = gym.make_vec("SpatialNav/Synthetic-R2R-v0", num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    for _ in range(5):
        obs, rewards, terminated, truncated, _ = envs.step(np.zeros(4, dtype=np.int64) + 1)
        assert rewards.shape == (4,)
    envs.close()


@pytest.mark.parametrize(
    ("env_id", "metric"),
    [("SpatialNav/Synthetic-R2R-v0", "SR"), ("SpatialNav/Synthetic-REVERIE-v0", "RGS")],
)
def test_oracle_rollout_on_the_builtin_houses_succeeds_everywhere(capsys, tmp_path, env_id, metric):
    result = run_json(
        capsys, ["rollout", "--env", env_id, "--policy", "oracle", "--out", str(tmp_path), "--json"]
    )
    assert result["episodes"] >= 60
    assert result["SR"] == 1.0
    if metric == "RGS":
        # The oracle names the target object when it stops.
        assert result["RGS"] == 1.0


def test_generate_writes_a_dataset_the_loaders_and_gym_read_unchanged(capsys, tmp_path):
    out = tmp_path / "houses"
    summary = run_json(
        capsys,
        [
            "generate",
            "--houses",
            "3",
            "--seed",
            "5",
            "--out",
            str(out),
            "--points",
            "5000",
            "--quiet",
            "--json",
        ],
    )
    assert len(summary["val_unseen_scenes"]) == 1
    assert not set(summary["val_unseen_scenes"]) & set(summary["train_scenes"])
    for scene in summary["train_scenes"] + summary["val_unseen_scenes"]:
        folder = out / "scenes" / scene
        assert (folder / "mesh.glb").read_bytes()[:4] == b"glTF"
        assert (folder / "floor_0.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (folder / "pointcloud.ply").read_bytes().startswith(b"ply\n")
        gt = json.loads((folder / "ground_truth.json").read_text())
        assert gt["schema"] == "spatialnav.ground_truth/1" and gt["rooms"] and gt["objects"]
    result = run_json(
        capsys,
        ["rollout", "--env", "SpatialNav/R2R-v0", "--data-dir", str(out), "--split", "val_unseen",
         "--policy", "oracle", "--out", str(tmp_path / "run"), "--json"],
    )  # fmt: skip
    assert result["SR"] == 1.0
    env = gym.make("SpatialNav/REVERIE-v0", data_dir=str(out), split="train")
    obs, info = env.reset(seed=0)
    assert obs["instruction"]
    env.close()
    rxr = [json.loads(line) for line in (out / "rxr_train_guide.jsonl").read_text().splitlines()]
    assert rxr and all(r["split"] == "train" and r["language"] == "en-US" for r in rxr)


def test_generate_refuses_a_single_house(capsys, tmp_path):
    assert main(["generate", "--houses", "1", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "at least 2 houses" in capsys.readouterr().err


def test_builtin_world_is_deterministic():
    a = _core.World.builtin("r2r")
    b = _core.World.builtin("r2r")
    assert a.instructions() == b.instructions()
    assert a.instr_ids() == b.instr_ids()


def test_bench_houses_prints_house_s(capsys):
    result = run_json(
        capsys, ["bench", "houses", "--json", "--repeat", "1", "--points", "20000", "--episodes", "6"]
    )
    assert result["house_s"] > 0
    assert result["points"] == 20000 and result["viewpoints"] > 0
