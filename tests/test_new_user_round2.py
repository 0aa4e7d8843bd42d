"""A new user's second round (issue 22, §2.1, §4 and §5): generate over an existing dataset,
Gymnasium rendering on the continuous ids, max_steps, and the errors and output of the command
line. Built-in houses only, except where a test says otherwise."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import spatialnav
from spatialnav import _core
from spatialnav.cli import main

REPO = Path(__file__).resolve().parent.parent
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


# -- errors and output of the command line ----------------------------------------------------


def test_a_closed_stdout_ends_the_command_quietly(tmp_path):
    # `spatialnav prompt … | head -3`: the reader is gone before the command writes.
    argv = ["prompt", "--env", "SpatialNav/Synthetic-R2R-v0", "--episode", "0", "--policy", "spatialnav"]
    for command in ([*argv, "--out", str(tmp_path / "p")], ["policies"]):
        p = subprocess.Popen(
            [sys.executable, "-m", "spatialnav.cli", *command],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        p.stdout.close()
        err = p.stderr.read().decode()
        assert p.wait(timeout=120) == 1, err
        assert "Traceback" not in err and "BrokenPipeError" not in err and "Exception ignored" not in err


def test_a_missing_template_dir_names_the_option(tmp_path, capsys):
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / "any.json").write_text("{}")  # a filled cache: no endpoint is checked
    missing = tmp_path / "nonexistent"
    argv = ["rollout", "--env", "SpatialNav/Synthetic-R2R-v0", "--policy", "spatialnav"]
    argv += ["--policy-config", f"template_dir={missing}", "--llm-model", "fake", "--cache", str(cache)]
    assert main([*argv, "--replay", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "--policy-config template_dir" in err and str(missing) in err and "Errno" not in err
    argv = ["prompt", "--env", "SpatialNav/Synthetic-R2R-v0", "--episode", "0", "--policy", "spatialnav"]
    assert main([*argv, "--template-dir", str(missing), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "--template-dir" in err and str(missing) in err and "Errno" not in err


DATA_DIR_COMMANDS = [
    ["evaluate", "--env", "SpatialNav/R2R-v0", "--predictions", "p.json"],
    ["rollout", "--env", "SpatialNav/R2R-v0", "--policy", "oracle", "--out", "run"],
    ["rollout", "--env", "SpatialNav/R2R-CE-v0", "--policy", "oracle", "--out", "run"],
    ["generate", "--procthor", "--out", "houses"],
    ["ssg", "build", "mp3d:QUCTc6BB5sX", "--split", "val_unseen", "--out", "ssg.json"],
    ["ssg", "eval"],
    ["render", "--env", "SpatialNav/R2R-v0", "--episode", "0", "--out", "frames"],
    ["prompt", "--env", "SpatialNav/R2R-v0", "--episode", "0", "--policy", "spatialnav", "--out", "p"],
]


@pytest.mark.parametrize("argv", DATA_DIR_COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_a_missing_data_dir_says_the_folder_does_not_exist(argv, tmp_path, capsys):
    missing = tmp_path / "nonexistent"
    with pytest.raises(SystemExit) as e:
        main([*argv, "--data-dir", str(missing)])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert f"the folder {missing} does not exist" in err and "splits there" not in err


@pytest.mark.parametrize("command", [["ssg", "build", "house00001", "--out", "ssg.json"], ["ssg", "eval"]])
@pytest.mark.parametrize(
    "option, value, expected",
    [
        ("--noise", "-1", "expected a number >= 0"),
        ("--noise", "nan", "expected a number >= 0"),
        ("--label-noise", "1.5", "expected a number from 0 to 1"),
        ("--label-noise", "-0.1", "expected a number from 0 to 1"),
        ("--points", "0", "expected a number >= 1"),
    ],
)
def test_ssg_refuses_bad_noise_and_points(command, option, value, expected, capsys):
    with pytest.raises(SystemExit) as e:
        main([*command, option, value])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}: {expected}" in err


def test_the_ppo_example_names_the_extra_to_install():
    # As if Stable-Baselines3 were not installed: a None entry makes its import fail.
    code = (
        "import runpy, sys; sys.modules['stable_baselines3'] = None; "
        f"sys.argv = ['ppo_r2r.py']; runpy.run_path({str(REPO / 'examples' / 'ppo_r2r.py')!r}, "
        "run_name='__main__')"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1
    assert 'pip install "spatialnav[rl]"' in p.stderr and "Traceback" not in p.stderr


def test_policies_prints_aligned_columns(capsys):
    assert main(["policies"]) == 0
    lines = capsys.readouterr().out.splitlines()
    policies = _core.policy_names()
    assert len(lines) == len(policies)
    rows = list(zip(lines, policies, strict=True))
    starts = {line.index(description) for line, (_, description, _) in rows}
    assert len(starts) == 1, lines
    marks = {line[: min(starts)].split()[-1] for line, (_, _, llm) in rows if llm}
    assert marks == {"LLM"}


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


def test_counts_of_one_are_singular(tmp_path, capsys):
    out = tmp_path / "houses"
    assert main(["generate", "--houses", "2", "--points", "5000", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "2 procedural houses" in printed
    # A 2-house dataset holds out one house: its val_unseen split is one house.
    assert main(["ssg", "eval", "--data-dir", str(out), "--split", "val_unseen", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "over 1 house\n" in printed and "1 houses" not in printed
    meta = json.loads((out / "dataset.json").read_text())
    for scene in meta["train_scenes"] + meta["val_unseen_scenes"]:
        argv = ["ssg", "build", str(out / "scenes" / scene), "--out", str(tmp_path / f"{scene}.json")]
        assert main(argv) == 0
        printed = capsys.readouterr().out
        assert not re.search(r"\b1 (floors|rooms|objects|connections)\b", printed), printed
        floors = len(json.loads((tmp_path / f"{scene}.json").read_text())["floors"])
        assert (f" {floors} floor," if floors == 1 else f" {floors} floors,") in printed


def test_the_continuous_vector_env_names_a_bad_max_steps():
    with pytest.raises(spatialnav.SpatialNavError, match="max_steps=-1"):
        gym.make_vec("SpatialNav/Synthetic-R2R-CE-v0", 2, max_steps=-1)


@pytest.mark.parametrize("env_id", ["SpatialNav/R2R-v0", "SpatialNav/R2R-CE-v0"])
def test_gym_make_with_a_missing_data_dir_says_the_folder_does_not_exist(env_id, tmp_path):
    missing = tmp_path / "nowhere"
    with pytest.raises(spatialnav.SpatialNavError, match="does not exist") as e:
        gym.make(env_id, data_dir=str(missing))
    assert str(missing) in str(e.value) and "splits there are" not in str(e.value)
