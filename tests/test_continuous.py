"""The continuous env (VLN-CE's low-level actions) on the built-in houses: Gymnasium's checker,
the oracle's rollout and its metrics, baselines, vectorisation and bad input."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import spatialnav  # noqa: F401 - registers the ids
from gymnasium.utils.env_checker import check_env
from spatialnav.cli import main

IDS = ["SpatialNav/Synthetic-R2R-CE-v0", "SpatialNav/Synthetic-RxR-CE-v0"]
KEYS = ["TL", "NE", "OSR", "SR", "SPL", "nDTW", "SDTW", "collisions", "steps"]


@pytest.mark.parametrize("env_id", IDS)
def test_the_checker_passes_and_the_oracle_walks_to_the_goal(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=4)
    assert env.observation_space.contains(obs)
    for _ in range(600):
        obs, reward, terminated, truncated, info = env.step(env.unwrapped._sim.oracle_action())
        if terminated or truncated:
            break
    assert terminated and info["success"] and info["distance_to_goal"] < 3.0
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync")
    vec.reset(seed=1)
    vec.step(vec.action_space.sample())


@pytest.mark.parametrize(
    "env_id", [*IDS, "SpatialNav/Synthetic-R2R-CE-Waypoint-v0", "SpatialNav/Synthetic-RxR-CE-Waypoint-v0"]
)
def test_make_vec_steps_the_sub_envs_in_rust_as_the_single_env_does(env_id):
    import numpy as np

    vec = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", oracle=True)
    assert type(vec.unwrapped).__name__ == "ContinuousNavVectorEnv"
    obs, info = vec.reset(seed=5)
    assert vec.observation_space.contains(obs) and len(obs["instruction"]) == 3
    waypoints = "Waypoint" in env_id
    first = int(info["episode_index"][0])
    positions, ended, rewards = [obs["position"][0].copy()], np.zeros(3, dtype=bool), []
    for _ in range(60 if waypoints else 400):
        if waypoints:
            # The first waypoint, and STOP once within 1 m.
            actions = np.where(info["distance_to_goal"] < 1.0, 0, 1)
        else:
            actions = info["oracle_action"]
        obs, reward, terminated, truncated, info = vec.step(actions)
        assert vec.observation_space.contains(obs)
        if not ended[0]:
            positions.append(obs["position"][0].copy())
            rewards.append(float(reward[0]))
        ended |= terminated | truncated
        if ended.all():
            break
    assert ended.all(), "every sub-env's episode ends"
    # Sub-env 0 walked exactly what the single env walks on its episode.
    env = gym.make(env_id)
    obs, single = env.reset(options={"episode": first})
    mirrored, single_rewards = [obs["position"].copy()], []
    for _ in range(len(positions) - 1):
        if waypoints:
            action = 0 if env.unwrapped._sim.distance_to_goal() < 1.0 else 1
        else:
            action = env.unwrapped._sim.oracle_action()
        obs, r, *_ = env.step(action)
        mirrored.append(obs["position"].copy())
        single_rewards.append(r)
    assert np.allclose(positions, mirrored) and np.allclose(rewards, single_rewards)
    # The same seed gives the same episodes, with any number of threads.
    one = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", threads=1)
    assert (one.reset(seed=5)[1]["episode_index"] == vec.reset(seed=5)[1]["episode_index"]).all()
    with pytest.raises(spatialnav.InvalidActionError, match="outside the action space"):
        vec.step(np.array([0, 99, 0]))
    if waypoints:
        # Within the space but not offered here: the sub-env stays put for one action, as a
        # padded slot of the discrete envs does (Gymnasium envs accept every action).
        vec.reset(seed=5)
        before = vec.unwrapped._core.arrays()
        obs, *_ = vec.step(np.array([1, 5, 1]))
        after = vec.unwrapped._core.arrays()
        if before["candidate_mask"][1].sum() < 5:
            assert np.array_equal(obs["position"][1], before["position"][1])
            assert after["steps"][1] == before["steps"][1] + 1
    with pytest.raises(spatialnav.SpatialNavError, match="vectorization_mode"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", depth=True)


ALL_IDS = [*IDS, "SpatialNav/Synthetic-R2R-CE-Waypoint-v0", "SpatialNav/Synthetic-RxR-CE-Waypoint-v0"]


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_the_single_env_steps_as_a_sub_env_of_the_vector_env_over_random_actions(env_id):
    rng = np.random.default_rng(7)
    vec = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point")
    _, info = vec.reset(seed=3)
    env = gym.make(env_id)
    obs, _ = env.reset(options={"episode": int(info["episode_index"][0])})
    # Mostly moves, so that episodes last; STOP now and then, so that some end by it.
    n = env.action_space.n
    weights = np.array([0.03] + [0.97 / (n - 1)] * (n - 1))
    steps = 0
    for _ in range(120):
        action = int(rng.choice(n, p=weights))
        vobs, vreward, vterm, vtrunc, _ = vec.step(np.array([action]))
        obs, reward, term, trunc, info = env.step(action)
        steps += 1
        assert np.array_equal(vobs["position"][0], obs["position"]), steps
        assert np.array_equal(vobs["heading"][0], obs["heading"])
        assert vreward[0] == reward and bool(vterm[0]) == term and bool(vtrunc[0]) == trunc
        if "candidates" in obs:
            assert np.array_equal(vobs["candidate_mask"][0], obs["candidate_mask"])
        if term or trunc:
            break
    assert steps > 3


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_every_continuous_env_refuses_an_action_outside_its_space(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    n = env.action_space.n
    # R2R-CE has no LOOK_UP or LOOK_DOWN: its space stops at TURN_RIGHT; a waypoint id offers
    # STOP and up to MAX_WAYPOINTS waypoints.
    low_level = {"SpatialNav/Synthetic-R2R-CE-v0": 4, "SpatialNav/Synthetic-RxR-CE-v0": 6}
    assert n == low_level.get(env_id, spatialnav._core.MAX_WAYPOINTS + 1)
    for bad in (1.7, -1, n, "1", np.float64(1.0)):
        with pytest.raises(spatialnav.InvalidActionError):
            env.step(bad)
        with pytest.raises(spatialnav.InvalidActionError):
            vec.step(np.array([0, bad], dtype=object))
    # The env was not moved by any of them, and still takes a good action.
    env.step(np.int64(n - 1))


def test_oracle_rollout_metrics(tmp_path):
    out = tmp_path / "oracle"
    assert main(["rollout", "--env", IDS[0], "--policy", "oracle", "--out", str(out), "--json"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert all(k in m for k in KEYS)
    assert m["SR"] >= 0.95 and m["nDTW"] >= 0.9, m
    predictions = json.loads((out / "predictions.json").read_text())
    assert len(predictions) == m["episodes"]
    first = next(iter(predictions.values()))
    assert first[-1]["stop"] and len(first[0]["position"]) == 3
    random = tmp_path / "random"
    argv = ["rollout", "--env", IDS[0], "--policy", "random", "--episodes", "30", "--out", str(random)]
    assert main([*argv, "--json"]) == 0
    r = json.loads((random / "metrics.json").read_text())
    assert r["episodes"] == 30 and r["SR"] == 0.0 and r["steps"] == pytest.approx(500) and r["collisions"] > 0


def test_bad_input_fails_clearly(tmp_path, capsys):
    argv = ["rollout", "--env", IDS[0], "--out", str(tmp_path / "x")]
    assert main([*argv, "--policy", "no-such-policy"]) == 2
    assert "no-such-policy" in capsys.readouterr().err
    assert main([*argv, "--policy", "oracle", "--split", "val_unseen"]) == 2
    assert "runs the built-in houses only" in capsys.readouterr().err
    env = gym.make(IDS[0])
    env.reset(seed=0)
    with pytest.raises(spatialnav.InvalidActionError, match="action 9"):
        env.step(9)


def test_waypoint_agents_run_offline_and_through_an_llm(tmp_path, capsys):
    from spatialnav.testing.openai_server import OpenAIServer

    waypoint = "SpatialNav/Synthetic-R2R-CE-Waypoint-v0"
    env = gym.make(waypoint)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=2)
    assert obs["candidate_mask"].sum() >= 1
    # Every action of the space is accepted: a slot not offered stays put for one action.
    for seed in range(40):
        obs, _ = env.reset(seed=seed)
        if obs["candidate_mask"].sum() < 5:
            steps = env.unwrapped._sim.state()["steps"]
            after, *_ = env.step(5)
            assert np.array_equal(after["position"], obs["position"])
            assert env.unwrapped._sim.state()["steps"] == steps + 1
            break
    obs, _ = env.reset(seed=2)
    obs, *_ = env.step(1 + int(obs["candidate_mask"].argmax()))
    base = ["rollout", "--env", waypoint, "--episodes", "20", "--json"]
    oracle = tmp_path / "oracle"
    assert main([*base, "--policy", "oracle", "--out", str(oracle)]) == 0
    assert json.loads((oracle / "metrics.json").read_text())["SR"] >= 0.9
    grounding = tmp_path / "grounding"
    assert main([*base, "--policy", "grounding", "--out", str(grounding)]) == 0
    random = tmp_path / "random"
    assert main([*base, "--policy", "random", "--out", str(random)]) == 0
    capsys.readouterr()
    with OpenAIServer() as server:
        llm = ["--llm-base-url", server.base_url, "--llm-model", "loopback-model"]
        out = tmp_path / "spatialnav"
        argv = ["rollout", "--env", waypoint, "--episodes", "2", "--json", "--policy", "spatialnav"]
        assert main([*argv, *llm, "--out", str(out)]) == 0
        requests = server.chat_requests
    m = json.loads((out / "metrics.json").read_text())
    assert m["episodes"] == 2 and len(requests) >= 2
    # Every request carries the map and the compass image rendered at the agent's pose, and
    # the waypoint ids as the legal actions.
    body = json.dumps(requests[0])
    assert body.count("image_url") >= 2 and '"w1"' in body


def test_a_waypoint_run_records_every_low_level_step_and_evaluates_to_its_metrics(tmp_path, capsys):
    waypoint = "SpatialNav/Synthetic-R2R-CE-Waypoint-v0"
    out = tmp_path / "random"
    assert main(["rollout", "--env", waypoint, "--policy", "random", "--out", str(out), "--json"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    capsys.readouterr()
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    predictions = json.loads((out / "predictions.json").read_text())
    for r in records[:20]:
        # The decisions are waypoint ids; the actions, the turns and steps they expanded into.
        ids = {"STOP", *(f"w{k}" for k in range(1, 6))}
        decisions = [s["action"] for s in r["steps"]]
        assert decisions and set(decisions) <= ids
        assert {"TURN_LEFT", "TURN_RIGHT"} & set(r["actions"]) and "MOVE_FORWARD" in r["actions"]
        assert len(predictions[r["instr_id"]]) == len(r["trajectory"]) == len(r["actions"]) + 1
    ev = ["evaluate", "--env", waypoint, "--predictions", str(out / "predictions.json"), "--json"]
    assert main(ev) == 0
    got = json.loads(capsys.readouterr().out)
    for key in ("TL", "NE", "OSR", "SR", "SPL", "nDTW", "SDTW", "steps"):
        assert got[key] == pytest.approx(m[key], abs=1e-9), key


def test_any_policy_runs_on_the_low_level_ids_through_its_waypoints(tmp_path, capsys):
    # VLN-CE's high-to-low: a waypoint agent scored on the low-level task, its record the
    # low-level actions its waypoints expanded into; the same walk as on the -Waypoint id.
    runs = {}
    for env_id in (IDS[0], "SpatialNav/Synthetic-R2R-CE-Waypoint-v0"):
        out = tmp_path / env_id.split("/")[1]
        argv = ["rollout", "--env", env_id, "--policy", "grounding", "--episodes", "15", "--out", str(out)]
        assert main([*argv, "--json"]) == 0
        runs[env_id] = json.loads((out / "metrics.json").read_text())
        records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
        assert set(records[0]["actions"]) <= {"STOP", "MOVE_FORWARD", "TURN_LEFT", "TURN_RIGHT"}
    low, high = runs.values()
    for key in KEYS:
        assert low[key] == pytest.approx(high[key], abs=1e-12), key


def test_the_ssg_observations_are_rendered_at_the_agents_pose():
    env = gym.make("SpatialNav/Synthetic-R2R-CE-Waypoint-v0", observations="spatialnav")
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs["spatial_map"].shape == (1024, 1024, 3) and obs["compass"].shape == (768, 768, 3)
    # One remote-objects line per waypoint offered.
    assert len(obs["remote_objects"].splitlines()) == int(obs["candidate_mask"].sum())
    before = obs["compass"].copy()
    for _ in range(3):
        obs, *_ = env.step(env.unwrapped._sim.oracle_action() and 1)
    assert env.observation_space.contains(obs)
    assert (obs["compass"] != before).any(), "the views follow the agent"


def test_generate_writes_vlnce_files_that_the_data_ids_read(tmp_path, data_dir, capsys):
    houses = tmp_path / "houses"
    assert (
        main(
            [
                "generate",
                "--houses",
                "4",
                "--seed",
                "77",
                "--points",
                "20000",
                "--out",
                str(houses),
                "--quiet",
            ]
        )
        == 0
    )
    capsys.readouterr()
    episodes = houses / "r2r_ce" / "R2R_VLNCE_v1-3" / "val_unseen" / "val_unseen.json.gz"
    truth = houses / "r2r_ce" / "R2R_VLNCE_v1-3_preprocessed" / "val_unseen" / "val_unseen_gt.json.gz"
    assert episodes.exists() and truth.exists()
    out = tmp_path / "oracle"
    argv = ["rollout", "--env", "SpatialNav/R2R-CE-v0", "--data-dir", str(houses), "--split", "val_unseen"]
    assert main([*argv, "--policy", "oracle", "--out", str(out), "--json"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["episodes"] > 0 and m["SR"] >= 0.95 and m["nDTW"] >= 0.9
    env = gym.make("SpatialNav/R2R-CE-Waypoint-v0", data_dir=str(houses), split="val_unseen", source="data")
    check_env(env.unwrapped, skip_render_check=True)
    # The RxR guide records become RxR-CE files, read back with their languages.
    rxr = houses / "rxr_ce" / "RxR_VLNCE_v0" / "val_unseen"
    assert (rxr / "val_unseen_guide.json.gz").exists() and (rxr / "val_unseen_guide_gt.json.gz").exists()
    argv = ["rollout", "--env", "SpatialNav/RxR-CE-v0", "--data-dir", str(houses), "--split", "val_unseen"]
    out = tmp_path / "rxr-oracle"
    assert main([*argv, "--policy", "oracle", "--out", str(out), "--json"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["episodes"] > 0 and m["SR"] >= 0.95 and m["nDTW"] >= 0.9
    env = gym.make("SpatialNav/RxR-CE-v0", data_dir=str(houses), split="val_unseen", source="data")
    check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.n == 6, "RxR-CE has LOOK_UP and LOOK_DOWN"
    env = gym.make("SpatialNav/RxR-CE-Waypoint-v0", data_dir=str(houses), split="val_unseen", source="data")
    check_env(env.unwrapped, skip_render_check=True)
    for env_id in ("SpatialNav/R2R-CE-Waypoint-v0", "SpatialNav/RxR-CE-v0"):
        vec = gym.make_vec(env_id, num_envs=2, data_dir=str(houses), split="val_unseen", source="data")
        obs, _ = vec.reset(seed=0)
        obs, *_ = vec.step(vec.action_space.sample())
        assert vec.observation_space.contains(obs)
    # Depth renders the data directory's scene meshes too.
    data = {"data_dir": str(houses), "split": "val_unseen", "source": "data"}
    env = gym.make("SpatialNav/R2R-CE-v0", depth=True, **data)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.reset(seed=0)[0]["depth"].shape == (256, 256, 1)
    # The real R2R-CE files name Matterport3D scans whose meshes are not in the data here.
    real = ["rollout", "--env", "SpatialNav/R2R-CE-v0", "--data-dir", str(data_dir), "--policy", "oracle"]
    assert main([*real, "--out", str(tmp_path / "real")]) == 2
    assert "continuous space needs the scene's mesh" in capsys.readouterr().err


def test_evaluate_gives_the_low_level_runs_metrics(tmp_path, capsys):
    out = tmp_path / "oracle"
    argv = ["rollout", "--env", IDS[0], "--policy", "oracle", "--episodes", "40", "--out", str(out), "--json"]
    assert main(argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    capsys.readouterr()
    ev = ["evaluate", "--env", IDS[0], "--predictions", str(out / "predictions.json"), "--json"]
    # A sample's predictions miss the other episodes: an error that names one.
    assert main(ev) == 2
    assert "missing" in capsys.readouterr().err
    full = tmp_path / "full"
    assert main(["rollout", "--env", IDS[0], "--policy", "forward", "--out", str(full), "--json"]) == 0
    m = json.loads((full / "metrics.json").read_text())
    capsys.readouterr()
    assert main(["evaluate", "--env", IDS[0], "--predictions", str(full / "predictions.json"), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    for key in ("TL", "NE", "OSR", "SR", "SPL", "nDTW", "SDTW", "steps"):
        assert got[key] == pytest.approx(m[key], abs=1e-9), key


def test_generate_carries_the_procthor_houses_into_continuous_space(tmp_path, data_dir, capsys):
    out = tmp_path / "procthor"
    argv = ["generate", "--procthor", "--data-dir", str(data_dir), "--points", "0", "--out", str(out)]
    assert main([*argv, "--quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["train_scenes"]) + len(summary["val_unseen_scenes"]) >= 10
    for env_id in ("SpatialNav/R2R-CE-v0", "SpatialNav/RxR-CE-v0"):
        run = tmp_path / env_id.split("/")[1]
        rollout = ["rollout", "--env", env_id, "--data-dir", str(out), "--split", "val_unseen"]
        assert main([*rollout, "--policy", "oracle", "--out", str(run), "--json"]) == 0
        m = json.loads((run / "metrics.json").read_text())
        assert m["episodes"] > 0 and m["SR"] >= 0.95, (env_id, m)
    # Grounding reads the explored scene graph only: no point cloud needed (--points 0).
    waypoint = "SpatialNav/R2R-CE-Waypoint-v0"
    rollout = ["rollout", "--env", waypoint, "--data-dir", str(out), "--split", "val_unseen"]
    argv = [*rollout, "--episodes", "10", "--policy", "grounding", "--out", str(tmp_path / "g"), "--json"]
    assert main(argv) == 0
    capsys.readouterr()
    # --data-dir names where ProcTHOR houses are; without --procthor it is a mistake.
    assert main(["generate", "--houses", "2", "--data-dir", str(data_dir), "--out", str(tmp_path / "x")]) == 2
    assert "--data-dir goes with --procthor" in capsys.readouterr().err


DEPTH_IDS = [*IDS, "SpatialNav/Synthetic-R2R-CE-Waypoint-v0", "SpatialNav/Synthetic-RxR-CE-Waypoint-v0"]


@pytest.mark.parametrize("env_id", DEPTH_IDS)
def test_depth_is_an_optional_observation_the_checker_accepts(env_id):
    import numpy as np

    assert "depth" not in gym.make(env_id).observation_space.spaces
    env = gym.make(env_id, depth=True)
    check_env(env.unwrapped, skip_render_check=True)
    space = env.observation_space["depth"]
    # VLN-CE's sensors: R2R-CE 256×256, RxR-CE 640 wide and 480 high, normalised.
    shape = (480, 640, 1) if "RxR" in env_id else (256, 256, 1)
    assert space.shape == shape and space.dtype == np.float32
    assert space.low.min() == 0.0 and space.high.max() == 1.0
    obs, _ = env.reset(seed=3)
    assert obs["depth"].shape == shape and obs["depth"].dtype == np.float32
    assert env.observation_space.contains(obs)
    assert np.isfinite(obs["depth"]).all() and (obs["depth"] < 1.0).any()


def test_depth_settings_are_overridden_and_moving_toward_a_wall_brings_it_nearer():
    import numpy as np

    settings = {"width": 64, "height": 48, "max_depth": 8.0, "normalize": False}
    env = gym.make(IDS[0], depth=settings)
    space = env.observation_space["depth"]
    assert space.shape == (48, 64, 1) and space.high.max() == 8.0
    env.reset(seed=1)
    sim = env.unwrapped._sim

    def centre():
        # Pixel (32, 24) looks within a pixel of the optical axis.
        return float(env.unwrapped._obs()["depth"][24, 32, 0])

    # Turn until a surface 1–4 m ahead is in the middle of the view.
    for _ in range(24):
        if 1.0 < centre() < 4.0:
            break
        env.step(3)
    before, start = centre(), np.asarray(sim.state()["position"])
    assert 1.0 < before < 4.0, before
    obs, _, _, _, info = env.step(1)
    assert not info["collided"]
    moved = np.linalg.norm((np.asarray(sim.state()["position"]) - start)[:2])
    after = float(obs["depth"][24, 32, 0])
    # z depth along a level axis falls by exactly the distance walked along it.
    assert after < before and after == pytest.approx(before - moved, abs=0.03), (before, after, moved)


def test_bad_depth_settings_fail_naming_the_setting():
    for depth, message in [
        ({"hfov": 90}, "hfov"),
        ({"width": 0}, "width"),
        ({"max_depth": -1.0}, "max_depth"),
        ({"fov": 1.5}, 'unknown setting "fov"'),
        ("yes", "depth='yes'"),
    ]:
        with pytest.raises(spatialnav.SpatialNavError, match=message):
            gym.make(IDS[0], depth=depth)
