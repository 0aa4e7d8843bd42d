"""What a new user runs first, on the built-in houses (no data needed): env ids that say what
they run, the expert action, bad actions and inputs, rendering, Ctrl-C, Python plugins and
scoring a rollout's own predictions."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import spatialnav
from spatialnav.cli import main

SYNTHETIC = ["SpatialNav/Synthetic-R2R-v0", "SpatialNav/Synthetic-REVERIE-v0"]


def spatialnav_command() -> str:
    exe = shutil.which("spatialnav")
    if exe is None:
        pytest.skip("the spatialnav command is not on PATH (pip install .)")
    return exe


# -- ids and data sources ---------------------------------------------------------------------


@pytest.mark.parametrize("env_id", SYNTHETIC)
def test_synthetic_ids_refuse_a_split_the_built_in_houses_do_not_have(env_id, capsys, tmp_path):
    with pytest.raises(spatialnav.SpatialNavError, match="only split is 'builtin'"):
        gym.make(env_id, split="val_unseen")
    with pytest.raises(spatialnav.SpatialNavError, match="reads no data directory"):
        gym.make(env_id, data_dir=str(tmp_path))
    argv = ["rollout", "--env", env_id, "--split", "val_unseen", "--policy", "oracle"]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "only split is 'builtin'" in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_real_data_ids_refuse_the_builtin_split():
    with pytest.raises(spatialnav.SpatialNavError, match="Synthetic-R2R-v0"):
        gym.make("SpatialNav/R2R-v0", split="builtin")


def test_metrics_record_the_data_source_and_split(tmp_path):
    out = tmp_path / "run"
    argv = ["rollout", "--env", "SpatialNav/Synthetic-R2R-v0", "--policy", "random", "--episodes", "5"]
    assert main([*argv, "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["env"] == "SpatialNav/Synthetic-R2R-v0"
    assert (metrics["data_source"], metrics["split"]) == ("builtin", "builtin")
    assert (metrics["partial"], metrics["episodes"], metrics["episodes_planned"]) == (False, 5, 5)


def test_evaluate_scores_a_builtin_rollout(capsys, tmp_path):
    out = tmp_path / "run"
    argv = ["rollout", "--env", "SpatialNav/Synthetic-REVERIE-v0", "--policy", "oracle", "--json"]
    assert main([*argv, "--out", str(out)]) == 0
    rolled = json.loads(capsys.readouterr().out)
    argv = ["evaluate", "--env", "SpatialNav/Synthetic-REVERIE-v0", "--json"]
    assert main([*argv, "--predictions", str(out / "predictions.json")]) == 0
    scored = json.loads(capsys.readouterr().out)
    assert scored["episodes"] == rolled["episodes"] == 180
    assert scored["SR"] == scored["RGS"] == 1.0
    assert scored["TL"] == pytest.approx(rolled["TL"], abs=1e-9)
    # The split name alone, as the issue tried it, finds the built-in houses too.
    argv = ["evaluate", "--task", "reverie", "--split", "builtin", "--json"]
    assert main([*argv, "--predictions", str(out / "predictions.json")]) == 0
    assert json.loads(capsys.readouterr().out) == scored


# -- the expert action ------------------------------------------------------------------------


def test_reverie_oracle_action_fits_the_action_space_and_succeeds():
    env = gym.make("SpatialNav/Synthetic-REVERIE-v0")
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        done = False
        while not done:
            action = info["oracle_action"]
            assert env.action_space.contains(action)
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        assert terminated and reward > 0
        assert info["predicted_object"] == env.unwrapped.world.episode(info["episode_index"])["obj_id"]


def test_reverie_oracle_action_steps_the_vector_env_to_success():
    venv = gym.make_vec(
        "SpatialNav/Synthetic-REVERIE-v0", num_envs=4, vectorization_mode="vector_entry_point"
    )
    obs, info = venv.reset(seed=0)
    finished, rewards = 0, []
    for _ in range(60):
        assert info["oracle_action"].shape == (4, 2)
        obs, reward, terminated, truncated, info = venv.step(info["oracle_action"])
        rewards += list(reward[terminated])
        finished += int(terminated.sum())
    assert finished >= 8 and all(r > 0 for r in rewards)


# -- actions outside the space ----------------------------------------------------------------


@pytest.mark.parametrize("action", [999, -1, 3.7, 17])
def test_actions_outside_the_space_raise(action):
    env = gym.make("SpatialNav/Synthetic-R2R-v0")
    env.reset(seed=0)
    assert env.action_space.n == 17
    with pytest.raises(spatialnav.InvalidActionError, match="outside the action space"):
        env.step(action)


def test_padded_slots_inside_the_space_still_stay():
    env = gym.make("SpatialNav/Synthetic-R2R-v0")
    obs, info = env.reset(seed=0)
    padded = int(np.flatnonzero(obs["candidate_mask"] == 0)[0]) + 1
    obs2, *_ = env.step(padded)
    assert np.array_equal(obs2["pose"], obs["pose"])


def test_vector_actions_outside_the_space_raise():
    venv = gym.make_vec("SpatialNav/Synthetic-R2R-v0", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    for bad in ([0, 999], [0, -1], np.array([0.0, 3.7]), [0]):
        with pytest.raises(spatialnav.InvalidActionError):
            venv.step(bad)
    rev = gym.make_vec("SpatialNav/Synthetic-REVERIE-v0", num_envs=2, vectorization_mode="vector_entry_point")
    rev.reset(seed=0)
    with pytest.raises(spatialnav.InvalidActionError):
        rev.step(np.array([[0, 999], [0, 0]]))


# -- rendering --------------------------------------------------------------------------------


def test_rgb_array_rendering_shows_the_map_or_the_compass():
    env = gym.make("SpatialNav/Synthetic-R2R-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (1024, 1024, 3) and frame.dtype == np.uint8 and frame.std() > 0
    compass = gym.make(
        "SpatialNav/Synthetic-R2R-v0", render_mode="rgb_array", observations={"panorama": "compass"}
    )
    obs, _ = compass.reset(seed=0)
    assert np.array_equal(compass.render(), obs["compass"])
    with pytest.raises(ValueError, match="render_mode='ansi'"):
        spatialnav.DiscreteNavEnv(source="builtin", render_mode="ansi")


def test_rendering_passes_the_gymnasium_checker():
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make("SpatialNav/Synthetic-R2R-v0", render_mode="rgb_array").unwrapped)


def test_record_video_writes_an_episode(tmp_path):
    pytest.importorskip("moviepy", reason="RecordVideo needs moviepy (pip install spatialnav[video])")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gym.make("SpatialNav/Synthetic-R2R-v0", render_mode="rgb_array"),
        str(tmp_path),
        episode_trigger=lambda _: True,
    )
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(int(info["oracle_action"]))
        done = terminated or truncated
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 10_000


# -- Python plugins ---------------------------------------------------------------------------

PLUGIN = """
import time


class Follower:
    \"\"\"Follows the expert through the privileged channel, after a delay.\"\"\"

    privileged = True

    def __init__(self, delay=0.0, note="none"):
        self.delay, self.note = delay, note

    def act(self, obs):
        time.sleep(self.delay)
        return obs["privileged"]["oracle_action"]
"""


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    (tmp_path / "myagent.py").write_text(PLUGIN)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("PYTHONPATH", raising=False)
    return tmp_path


def test_a_plugin_in_the_current_directory_runs_with_its_settings(plugin_dir):
    exe = spatialnav_command()
    argv = [exe, "rollout", "--env", "SpatialNav/Synthetic-R2R-v0", "--policy", "myagent:Follower"]
    for n, config in enumerate((["delay=0", "note=hello"], ['{"delay": 0.0, "note": "hello"}'])):
        done = subprocess.run(
            [*argv, "--policy-config", *config, "--episodes", "6", "--out", f"out{n}", "--json"],
            capture_output=True,
            text=True,
            cwd=plugin_dir,
        )
        assert done.returncode == 0, done.stderr
        got = json.loads(done.stdout)
        # The policy only sees the expert's action through the privileged channel it declared.
        assert (got["episodes"], got["SR"]) == (6, 1.0)


def test_plugin_errors_are_messages(plugin_dir, capsys):
    argv = ["rollout", "--env", "SpatialNav/Synthetic-R2R-v0", "--out", str(plugin_dir / "o")]
    cases = [
        (["--policy", "nosuchmodule:X"], "no such module in the current directory"),
        (["--policy", "myagent:Nope"], "has no 'Nope'"),
        (["--policy", "myagent:Follower", "--policy-config", "speed=3"], "cannot construct it"),
        (["--policy", "myagent:Follower", "--policy-config", "=3"], "expected key=value"),
        (["--policy", "oracle", "--policy-config", "a=1"], "for module:Class policies"),
    ]
    for extra, message in cases:
        assert main([*argv, *extra]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, err


# -- Ctrl-C -----------------------------------------------------------------------------------


def interrupt_after_first_episode(argv: list[str], out: Path, cwd: Path) -> tuple[int, float]:
    """Starts a rollout, sends SIGINT once an episode is written; the exit code and how long
    the run took to stop."""
    proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    episodes = out / "episodes.jsonl"
    deadline = time.monotonic() + 120
    while not (episodes.exists() and episodes.read_text().count("\n") >= 1):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the rollout wrote no episode"
        time.sleep(0.02)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("SIGINT did not stop the rollout within 30 s")
    assert "Traceback" not in err, err
    return proc.returncode, time.monotonic() - sent


def check_partial(out: Path) -> None:
    metrics = json.loads((out / "metrics.json").read_text())
    predictions = json.loads((out / "predictions.json").read_text())
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert metrics["partial"] is True
    assert 1 <= metrics["episodes"] == len(predictions) == len(lines) < metrics["episodes_planned"]


def test_ctrl_c_stops_a_python_policy_rollout_and_leaves_partial_results(plugin_dir):
    exe = spatialnav_command()
    out = plugin_dir / "slow"
    argv = [exe, "rollout", "--env", "SpatialNav/Synthetic-R2R-v0", "--policy", "myagent:Follower"]
    argv += ["--policy-config", "delay=0.05", "--out", str(out)]
    code, took = interrupt_after_first_episode(argv, out, plugin_dir)
    assert code == 130
    assert took < 5, f"took {took:.1f} s to stop"
    check_partial(out)


def test_ctrl_c_stops_a_rust_policy_rollout_and_leaves_partial_results(tmp_path):
    exe = spatialnav_command()
    out = tmp_path / "long"
    # The random walker never stops: each episode runs 100,000 decisions (about 30 s in all).
    argv = [exe, "rollout", "--env", "SpatialNav/Synthetic-R2R-v0", "--policy", "random"]
    argv += ["--max-steps", "100000", "--concurrency", "2", "--out", str(out)]
    code, took = interrupt_after_first_episode(argv, out, tmp_path)
    assert code == 130
    assert took < 5, f"took {took:.1f} s to stop"
    check_partial(out)


# -- messages instead of tracebacks -----------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["generate", "--houses", "-3", "--out", "x"],
        ["generate", "--houses", "4", "--seed", "-1", "--out", "x"],
        [
            "rollout",
            "--env",
            "SpatialNav/Synthetic-R2R-v0",
            "--policy",
            "oracle",
            "--episodes",
            "-5",
            "--out",
            "x",
        ],
        [
            "rollout",
            "--env",
            "SpatialNav/Synthetic-R2R-v0",
            "--policy",
            "oracle",
            "--seed",
            "-2",
            "--out",
            "x",
        ],
    ],
)
def test_negative_numbers_are_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "expected a number" in err and "OverflowError" not in err


def test_version_and_help(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"spatialnav {spatialnav.__version__}"
    with pytest.raises(SystemExit):
        main(["--help"])
    top = capsys.readouterr().out
    assert "``" not in top and "examples:" in top
    for command in ["evaluate", "rollout", "generate", "render", "bench", "policies", "prompt"]:
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        assert "example:" in text and f"spatialnav {command}" in text, command
    with pytest.raises(SystemExit):
        main(["rollout", "--help"])
    text = capsys.readouterr().out
    for flag in ["--seed", "--concurrency", "--out", "--llm-base-url", "--cache", "--replay"]:
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(flag))
        assert len(line.split()) > 2, f"{flag} has no help text"


def test_a_wrong_split_names_the_valid_ones(data_dir, capsys, tmp_path):
    argv = ["rollout", "--env", "SpatialNav/R2R-v0", "--split", "val_unsen", "--policy", "oracle"]
    assert main([*argv, "--data-dir", str(data_dir), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "val_unsen" in err and "the splits there are train, val_seen, val_unseen" in err


def test_rendered_views_on_the_real_scans_say_there_are_no_meshes(data_dir, capsys, tmp_path):
    argv = ["render", "--env", "SpatialNav/R2R-v0", "--episode", "0", "--out", str(tmp_path)]
    assert main([*argv, "--data-dir", str(data_dir)]) == 2
    err = capsys.readouterr().err
    assert "needs views of the scene" in err and "no skybox images" in err and "Traceback" not in err
    with pytest.raises(spatialnav.SpatialNavError, match="has no mesh here"):
        gym.make("SpatialNav/R2R-v0", data_dir=str(data_dir), observations="spatialnav")
    with pytest.raises(spatialnav.SpatialNavError, match="no predicted scene graph"):
        gym.make("SpatialNav/R2R-v0", data_dir=str(data_dir), observations={"spatial_map": "predicted"})
    # val_seen's scans have no object boxes here at all.
    with pytest.raises(spatialnav.SpatialNavError, match="REVERIE's object boxes for the scan"):
        gym.make(
            "SpatialNav/R2R-v0", data_dir=str(data_dir), split="val_seen", observations={"panorama": "text"}
        )


@pytest.mark.parametrize("env_id", ["SpatialNav/R2R-v0", "SpatialNav/REVERIE-v0"])
def test_the_real_scans_observe_their_scene_graph_from_the_object_boxes(data_dir, env_id):
    config = {"spatial_map": "gt", "panorama": "text", "remote_objects": "gt"}
    env = gym.make(
        env_id, data_dir=str(data_dir), split="val_unseen", observations=config, render_mode="rgb_array"
    )
    seen = 0
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        lines = obs["panorama_text"].splitlines()
        assert [line.split(":")[0] for line in lines] == [
            "front", "front-right", "right", "rear-right", "rear", "rear-left", "left", "front-left",
        ]  # fmt: skip
        seen += any("nothing" not in line for line in lines)
    assert seen >= 2, "start viewpoints see objects in their boxes"
    assert len(obs["remote_objects"].splitlines()) == int(obs["candidate_mask"].sum())
    assert obs["map_text"].startswith("Spatial map of floor")
    assert obs["spatial_map"].ndim == 3 and obs["spatial_map"].std() > 0
    frame = env.render()
    assert frame.shape == obs["spatial_map"].shape
    obs, *_ = env.step(1 if env_id == "SpatialNav/R2R-v0" else [1, 0])
    assert "panorama_text" in obs


class ReverieExpert:
    """Returns the expert's REVERIE action as (move, object number), as the env numbers them."""

    privileged = True

    def act(self, obs):
        expert = obs["privileged"]["oracle_action"]
        if expert["action"] != "STOP":
            return expert["slot"]
        ids = [o["id"] for o in obs["visible_objects"]]
        return (0, ids.index(expert["object"]) + 1)


class Blind:
    """Declares no privileged channel: the goal is not in its observations."""

    def act(self, obs):
        assert "privileged" not in obs, sorted(obs)
        return 0


def test_python_policies_read_the_goal_only_when_they_declare_it():
    world = spatialnav.World.builtin("reverie")
    result = spatialnav._core.rollout(world, ReverieExpert, episodes=12, concurrency=4)
    assert result["summary"]["SR"] == result["summary"]["RGS"] == 1.0
    r2r = spatialnav.World.builtin("r2r")
    assert spatialnav._core.rollout(r2r, Blind, episodes=3)["episodes"] == 3


def test_too_few_slots_get_the_cores_message():
    with pytest.raises(spatialnav.SpatialNavError, match="max_objects is 0 but a viewpoint"):
        gym.make("SpatialNav/Synthetic-REVERIE-v0", max_objects=0)
    with pytest.raises(spatialnav.SpatialNavError, match="max_candidates is 1 but a viewpoint"):
        spatialnav.DiscreteNavVectorEnv(num_envs=2, source="builtin", max_candidates=1)


def test_a_benchmark_without_its_reference_says_which_extra_to_install(capsys, monkeypatch):
    for name in ("spatialnav.bench.discrete", "spatialnav.bench.networkx_reference"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    monkeypatch.setitem(sys.modules, "networkx", None)  # as if it were not installed
    assert main(["bench", "discrete"]) == 2
    err = capsys.readouterr().err
    assert "needs networkx" in err and "pip install 'spatialnav[bench]'" in err
