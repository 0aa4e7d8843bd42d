"""SSG-derived observations in the Gymnasium envs and the ``spatialnav render`` command."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import spatialnav  # noqa: F401
from gymnasium.utils.env_checker import check_env
from spatialnav import _core
from spatialnav.cli import main

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def spatialnav_env():
    env = gym.make("SpatialNav/Synthetic-R2R-v0", observations={"spatial_map": "gt", "panorama": "compass",
                   "remote_objects": "gt", "map_size": 256})  # fmt: skip
    yield env
    env.close()


def test_the_full_agent_observation_passes_the_checker(spatialnav_env):
    check_env(spatialnav_env.unwrapped, skip_render_check=True)
    obs, _ = spatialnav_env.reset(seed=1)
    assert spatialnav_env.observation_space.contains(obs)
    assert obs["spatial_map"].shape == (256, 256, 3) and obs["spatial_map"].dtype == np.uint8
    assert obs["compass"].shape == (768, 768, 3)
    lines = obs["remote_objects"].splitlines()
    assert len(lines) == int(obs["candidate_mask"].sum())
    assert all(line.startswith(f"{k + 1}: ") for k, line in enumerate(lines))
    assert "you are in" in obs["map_text"]


def test_observations_follow_the_agent_and_repeat_exactly(spatialnav_env):
    obs, _ = spatialnav_env.reset(options={"episode": 0})
    again, _ = spatialnav_env.reset(options={"episode": 0})
    assert np.array_equal(obs["compass"], again["compass"])
    assert obs["remote_objects"] == again["remote_objects"]
    moved, *_ = spatialnav_env.step(1)
    assert not np.array_equal(moved["spatial_map"], obs["spatial_map"])


@pytest.mark.parametrize(
    ("panorama", "key", "shape"),
    [("seq", "views", (8, 256, 256, 3)), ("text", "panorama_text", None)],
)
def test_panorama_forms_and_predicted_annotations(panorama, key, shape):
    config = {"panorama": panorama, "remote_objects": "predicted"}
    env = gym.make("SpatialNav/Synthetic-R2R-v0", observations=config)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    if shape is None:
        assert len(obs[key].splitlines()) == 8 and obs[key].startswith("front: ")
    else:
        assert obs[key].shape == shape
    assert "spatial_map" not in obs and "compass" not in obs
    assert obs["remote_objects"].startswith("1: ")


def test_bad_observation_settings_are_refused():
    with pytest.raises(_core.SpatialNavError, match='unknown observation setting "map"'):
        gym.make("SpatialNav/Synthetic-R2R-v0", observations={"map": "gt"})
    with pytest.raises(_core.SpatialNavError, match="unknown observation preset"):
        gym.make("SpatialNav/Synthetic-R2R-v0", observations="everything")
    with pytest.raises(_core.SpatialNavError, match="expected off, gt or predicted"):
        gym.make("SpatialNav/Synthetic-R2R-v0", observations={"spatial_map": "truth"})
    with pytest.raises(_core.SpatialNavError, match="compass"):
        gym.make("SpatialNav/Synthetic-R2R-v0", observations={"panorama": "compass", "compass_size": 500})


def test_render_writes_every_step(capsys, tmp_path):
    argv = ["render", "--env", "SpatialNav/Synthetic-R2R-v0", "--episode", "0", "--out", str(tmp_path)]
    assert main(argv) == 0
    texts = sorted(tmp_path.glob("step*.txt"))
    assert len(texts) >= 2
    for t in texts:
        stem = t.stem
        assert (tmp_path / f"{stem}_map.png").read_bytes()[:8] == PNG
        assert (tmp_path / f"{stem}_compass.png").read_bytes()[:8] == PNG
        body = t.read_text()
        for section in ("## spatial map", "## panorama", "## remote objects"):
            assert section in body
    assert "steps ->" in capsys.readouterr().out


def test_the_vector_env_batches_the_components():
    config = {"spatial_map": "gt", "panorama": "seq", "remote_objects": "predicted", "map_size": 128}
    venv = gym.make_vec(
        "SpatialNav/Synthetic-R2R-v0",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        observations=config,
    )
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    assert obs["spatial_map"].shape == (3, 128, 128, 3)
    assert obs["views"].shape == (3, 8, 256, 256, 3)
    assert len(obs["remote_objects"]) == 3
    # Each sub-env's observation is the single env's on the same state.
    single = gym.make("SpatialNav/Synthetic-R2R-v0", observations=config)
    first = venv.unwrapped.sub_env_info(0)["instr_id"]
    alone, _ = single.reset(options={"instr_id": first})
    assert np.array_equal(alone["spatial_map"], obs["spatial_map"][0])
    assert alone["remote_objects"] == obs["remote_objects"][0]
    obs, *_ = venv.step(np.ones(3, dtype=np.int64))
    assert venv.observation_space.contains(obs)
    venv.close()


def test_settings_defaults_and_presets_come_from_the_core():
    # Every setting the Rust observer takes is taken by the envs too (cache_mb once drifted).
    env = gym.make("SpatialNav/Synthetic-R2R-v0", observations={"preset": "navgpt", "cache_mb": 64})
    assert env.unwrapped.observation_config["cache_mb"] == 64
    assert env.unwrapped.observation_config["panorama"] == "text"
    assert "panorama_text" in env.observation_space.spaces
    names = [name for name, _ in _core.observation_presets()]
    assert {"spatialnav", "navgpt", "mapgpt", "smap-only", "navgpt-smap"} <= set(names)
    shapes = _core.observation_shapes({"preset": "spatialnav", "map_size": 256, "compass_size": 512})
    assert shapes["images"] == {"spatial_map": [256, 256, 3], "compass": [512, 512, 3]}
    # The LLM policies declare their observations through the same settings.
    assert _core.policy_observation("mapgpt")["panorama"] == "seq"
    assert _core.policy_observation("random")["spatial_map"] == "off"


def test_many_sub_envs_in_few_houses_load_each_house_without_deadlock():
    """More pool threads than cores, and many sub-envs in the same houses: a pool thread that
    loads a house runs the load's parallel jobs, and must never wait for a load in progress
    (it once hung here on its first reset)."""
    import os
    import subprocess
    import sys

    code = (
        "import spatialnav\n"
        "from spatialnav.vector_env import DiscreteNavVectorEnv\n"
        "env = DiscreteNavVectorEnv(num_envs=32, observations='spatialnav', shuffle=True,\n"
        "                           world=spatialnav.World.builtin('r2r'))\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(obs['compass'].shape)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "RAYON_NUM_THREADS": "12"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "(32, 768, 768, 3)"
