"""A new user's second round (issue 22, §2.1, §4 and §5): generate over an existing dataset,
Gymnasium rendering on the continuous ids, max_steps, and the errors and output of the command
line. Built-in houses only, except where a test says otherwise."""

from __future__ import annotations

import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import spatialnav
from spatialnav.cli import main

CONTINUOUS = ["SpatialNav/Synthetic-R2R-CE-v0", "SpatialNav/Synthetic-RxR-CE-Waypoint-v0"]


# -- generate over an existing folder ---------------------------------------------------------


def generate(out: Path, houses: int, *extra: str) -> int:
    argv = ["generate", "--houses", str(houses), "--points", "0", "--no-scene-files", "--quiet"]
    return main([*argv, "--out", str(out), *extra])


def test_generate_refuses_a_non_empty_folder_unless_forced(tmp_path, capsys):
    out = tmp_path / "houses"
    assert generate(out, 4) == 0
    before = (out / "dataset.json").read_text()
    capsys.readouterr()
    assert generate(out, 2) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "--force" in err and "not empty" in err
    assert (out / "dataset.json").read_text() == before
    # --force replaces it whole: no house of the old dataset stays beside the new one.
    assert generate(out, 2, "--force") == 0
    meta = json.loads((out / "dataset.json").read_text())
    assert meta["houses"] == 2
    scenes = {p.name for p in (out / "scenes").iterdir()}
    assert scenes == set(meta["train_scenes"] + meta["val_unseen_scenes"])
    assert not list(tmp_path.glob(".houses.generating-*"))
    capsys.readouterr()
    run = ["rollout", "--env", "SpatialNav/R2R-v0", "--data-dir", str(out), "--split", "val_unseen"]
    assert main([*run, "--policy", "oracle", "--out", str(tmp_path / "run"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["SR"] == 1.0


def test_a_failed_forced_generate_keeps_the_old_dataset(tmp_path, capsys):
    out = tmp_path / "houses"
    assert generate(out, 3) == 0
    before = (out / "dataset.json").read_text()
    # The core refuses one house only after the folder was checked: the old dataset stays.
    assert generate(out, 1, "--force") == 2
    assert "at least 2 houses" in capsys.readouterr().err
    assert (out / "dataset.json").read_text() == before
    assert not list(tmp_path.glob(".houses.generating-*"))


def test_generate_force_clears_only_a_dataset(tmp_path, capsys, monkeypatch):
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "thesis.tex").write_text("keep me")
    assert generate(notes, 2, "--force") == 2
    err = capsys.readouterr().err
    assert "no dataset.json" in err and str(notes) in err
    assert (notes / "thesis.tex").read_text() == "keep me"
    # Not the current directory, nor one that holds it.
    out = tmp_path / "houses"
    assert generate(out, 2) == 0
    (out / "work").mkdir()
    monkeypatch.chdir(out / "work")
    assert generate(out, 2, "--force") == 2
    assert "current directory" in capsys.readouterr().err
    assert (out / "dataset.json").exists() and (out / "work").is_dir()
    # An empty folder needs no --force.
    empty = tmp_path / "empty"
    empty.mkdir()
    assert generate(empty, 2) == 0


def test_generate_procthor_refuses_a_non_empty_folder_too(tmp_path, capsys):
    out = tmp_path / "houses"
    out.mkdir()
    (out / "dataset.json").write_text("{}")
    argv = ["generate", "--procthor", "--data-dir", str(tmp_path), "--out", str(out), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "--force" in err
    assert (out / "dataset.json").read_text() == "{}"


# -- Gymnasium: rendering on the continuous ids, max_steps ------------------------------------


@pytest.mark.parametrize("env_id", CONTINUOUS)
def test_continuous_rgb_array_renders_a_frame_with_the_default_settings(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with pytest.raises(gym.error.ResetNeeded):
        env.unwrapped.render()
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8 and frame.std() > 0
    env.step(1)
    assert env.render().shape == frame.shape


def test_continuous_rendering_shows_what_the_settings_observe():
    env_id = CONTINUOUS[0]
    compass = gym.make(env_id, render_mode="rgb_array", observations={"panorama": "compass"})
    obs, _ = compass.reset(seed=0)
    assert np.array_equal(compass.render(), obs["compass"])
    both = gym.make(env_id, render_mode="rgb_array", observations="spatialnav", depth=True)
    obs, _ = both.reset(seed=0)
    assert np.array_equal(both.render(), obs["spatial_map"])
    depth = gym.make(env_id, render_mode="rgb_array", depth=True)
    obs, _ = depth.reset(seed=0)
    frame = depth.render()
    h, w, _ = obs["depth"].shape
    assert frame.shape == (h, w, 3) and frame.dtype == np.uint8
    # Grey: the three channels agree, and nearer is darker.
    assert (frame[..., 0] == frame[..., 2]).all()
    d = obs["depth"][..., 0]
    assert frame[..., 0][d == d.min()].mean() < frame[..., 0][d == d.max()].mean()
    with pytest.raises(ValueError, match="render_mode='ansi'"):
        gym.make(env_id, render_mode="ansi")


@pytest.mark.parametrize("env_id", CONTINUOUS)
def test_continuous_rendering_passes_the_gymnasium_checker(env_id):
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make(env_id, render_mode="rgb_array").unwrapped)
    # Without a render mode, the checker makes one of each declared mode through the spec.
    check_env(gym.make(env_id).unwrapped)


def test_record_video_writes_a_continuous_episode(tmp_path):
    pytest.importorskip("moviepy", reason="RecordVideo needs moviepy (pip install spatialnav[video])")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gym.make("SpatialNav/Synthetic-R2R-CE-Waypoint-v0", render_mode="rgb_array"),
        str(tmp_path),
        episode_trigger=lambda _: True,
    )
    env.reset(seed=0)
    for _ in range(8):
        *_, terminated, truncated, _ = env.step(1)
        if terminated or truncated:
            break
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1_000


@pytest.mark.parametrize(
    "env_id", ["SpatialNav/Synthetic-R2R-v0", "SpatialNav/Synthetic-REVERIE-v0", *CONTINUOUS]
)
@pytest.mark.parametrize("max_steps", [-1, 0, 2.5])
def test_a_bad_max_steps_is_named(env_id, max_steps):
    with pytest.raises(spatialnav.SpatialNavError, match=r"max_steps=.*expected"):
        gym.make(env_id, max_steps=max_steps)


def test_max_steps_on_the_vector_env_and_the_continuous_limit():
    with pytest.raises(spatialnav.SpatialNavError, match="max_steps=-1"):
        gym.make_vec("SpatialNav/Synthetic-R2R-v0", 2, vectorization_mode="vector_entry_point", max_steps=-1)
    env = gym.make(CONTINUOUS[0])
    limit = env.unwrapped.world.agent()["max_steps"]
    gym.make(CONTINUOUS[0], max_steps=limit)  # the task's own limit is accepted
    with pytest.raises(spatialnav.SpatialNavError, match="max_episode_steps"):
        gym.make(CONTINUOUS[0], max_steps=limit - 1)
    assert gym.make("SpatialNav/Synthetic-R2R-v0", max_steps=3).unwrapped.world.max_steps == 3


# -- observation text -----------------------------------------------------------------------


def test_visible_objects_read_with_spaces_not_hashes(tmp_path):
    env = gym.make("SpatialNav/Synthetic-REVERIE-v0")
    names, episode = set(), None
    for seed in range(20):
        _, info = env.reset(seed=seed)
        here = {name for _, name in info["visible_objects"]}
        if episode is None and any(" " in n for n in here):
            episode = info["episode_index"]
        names |= here
    assert not [n for n in names if "#" in n]
    assert episode is not None, "no multi-word object name to check"
    # The text the LLM reads at the start of that episode.
    argv = ["prompt", "--env", "SpatialNav/Synthetic-REVERIE-v0", "--episode", str(episode)]
    assert main([*argv, "--policy", "navgpt", "--out", str(tmp_path / "p")]) == 0
    request = json.loads((tmp_path / "p" / "request.json").read_text())
    texts = [
        part["text"] if isinstance(part, dict) else part
        for m in request["messages"]
        for part in (m["content"] if isinstance(m["content"], list) else [m["content"]])
        if not isinstance(part, dict) or part.get("type") == "text"
    ]
    assert not re.search(r"\w#\w", "\n".join(texts))
