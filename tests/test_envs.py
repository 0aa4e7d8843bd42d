"""The Gymnasium envs on real R2R and REVERIE val_unseen episodes."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import spatialnav
from gymnasium.utils.env_checker import check_env
from spatialnav import DiscreteNavEnv, DiscreteNavVectorEnv, NumericObservation


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("env_id", ["SpatialNav/R2R-v0", "SpatialNav/REVERIE-v0"])
def test_check_env_passes(env_id, data_dir):
    env = gym.make(env_id, split="val_unseen", data_dir=str(data_dir))
    check_env(env.unwrapped, skip_render_check=True)
    assert isinstance(env.observation_space, gym.spaces.Dict)
    assert isinstance(env.observation_space["instruction"], gym.spaces.Text)


def test_r2r_spaces_and_reset_options(r2r_world):
    env = DiscreteNavEnv(world=r2r_world)
    # The default slots: 16 (Matterport3D viewpoints have at most 13 neighbours), or the
    # split's largest degree when larger.
    assert spatialnav._core.DEFAULT_MAX_CANDIDATES == 16
    assert env.max_candidates == max(16, r2r_world.max_degree) == r2r_world.default_candidate_slots
    assert env.action_space == gym.spaces.Discrete(env.max_candidates + 1)
    obs, info = env.reset(options={"instr_id": "4332_0"})
    assert info["instr_id"] == "4332_0"
    assert info["viewpoint"] == "c9e8dc09263e4d0da77d16de0ecddd39"
    assert obs["instruction"].startswith("Walk to the other end of the lobby")
    count = int(obs["candidate_mask"].sum())
    assert count == len(info["candidate_viewpoints"]) > 0
    assert np.all(obs["candidates"][count:] == 0)
    assert obs["pose"][3] == pytest.approx(4.055, abs=1e-5), "start heading from the episode"
    assert obs in env.observation_space


def test_oracle_actions_reach_the_goal_with_the_reference_metrics(r2r_world):
    env = DiscreteNavEnv(world=r2r_world)
    obs, info = env.reset(options={"instr_id": "4332_0"})
    total = 0.0
    for _ in range(20):
        obs, reward, terminated, truncated, info = env.step(info["oracle_action"])
        total += reward
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["goal_distance"] == 0.0
    assert [t[0] for t in info["trajectory"]] == r2r_world.episode(r2r_world.index_of("4332_0"))["path"]
    # Progress rewards telescope to the start distance, plus the success bonus.
    assert total == pytest.approx(10.857857155187645 + 3.0, abs=1e-9)


def test_padded_slots_stay_and_the_step_limit_truncates(data_dir):
    env = DiscreteNavEnv(split="val_unseen", data_dir=str(data_dir), max_steps=3)
    _, info = env.reset(options={"episode": 0})
    start = info["viewpoint"]
    _, reward, terminated, truncated, info = env.step(env.max_candidates)  # a padded slot
    assert (info["viewpoint"], reward, terminated, truncated) == (start, 0.0, False, False)
    env.step(1)
    *_, terminated, truncated, info = env.step(1)
    assert truncated and not terminated
    assert len(info["trajectory"]) == 3, "start, then the two moves"


def test_same_seed_same_episode(r2r_world):
    env = DiscreteNavEnv(world=r2r_world)
    a = env.reset(seed=5)[1]["instr_id"]
    b = env.reset(seed=5)[1]["instr_id"]
    c = env.reset(seed=6)[1]["instr_id"]
    assert a == b and a != c


def test_reverie_grounding_at_stop(reverie_world):
    env = DiscreteNavEnv(world=reverie_world)
    assert isinstance(env.action_space, gym.spaces.MultiDiscrete)
    obs, info = env.reset(options={"episode": 0})
    target = reverie_world.episode(0)["obj_id"]
    for _ in range(20):
        move, obj = info["oracle_action"]
        if move == 0:
            # At STOP the expert names the target by its slot among the visible objects.
            ids = [str(o) for o in obs["objects"][obs["object_mask"] == 1]]
            assert obj == ids.index(target) + 1
            obs, _, terminated, _, info = env.step(info["oracle_action"])
            break
        assert obj == 0
        obs, _, terminated, _, info = env.step(info["oracle_action"])
    assert terminated
    assert info["predicted_object"] == target


def _random_vec_run(world, threads, steps=60, seed=3):
    venv = DiscreteNavVectorEnv(num_envs=8, world=world, threads=threads, seed=seed)
    obs, info = venv.reset(seed=seed)
    rng = np.random.default_rng(0)
    trace = []
    for _ in range(steps):
        count = obs["candidate_mask"].sum(axis=1)
        actions = rng.integers(0, count + 1)
        obs, reward, terminated, truncated, info = venv.step(actions)
        trace.append((obs["pose"].copy(), reward.copy(), terminated.copy(), info["episode_index"].copy()))
    return trace


def test_vector_env_same_seed_same_results_on_one_or_two_threads(r2r_world):
    one = _random_vec_run(r2r_world, threads=1)
    two = _random_vec_run(r2r_world, threads=2)
    for a, b in zip(one, two, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    other = _random_vec_run(r2r_world, threads=2, seed=4)
    assert not all(np.array_equal(a[3], b[3]) for a, b in zip(one, other, strict=True))


def test_make_vec_with_next_step_autoreset(data_dir):
    venv = gym.make_vec(
        "SpatialNav/R2R-v0", num_envs=4, vectorization_mode="vector_entry_point", data_dir=str(data_dir)
    )
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=0)
    assert obs["candidates"].shape == (4, venv.unwrapped.max_candidates, 3)
    assert len(obs["instruction"]) == 4 and all(isinstance(s, str) for s in obs["instruction"])
    first = info["episode_index"].copy()
    obs, reward, terminated, truncated, info = venv.step(np.zeros(4, dtype=np.int64))  # all STOP
    assert terminated.all() and not truncated.any()
    np.testing.assert_array_equal(info["episode_index"], first)
    obs, reward, terminated, truncated, info = venv.step(np.zeros(4, dtype=np.int64))  # reset step
    assert not terminated.any() and (reward == 0).all()
    assert not np.array_equal(info["episode_index"], first)
    assert obs["candidates"].dtype == np.float32


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_numeric_observation_wrapper(r2r_world):
    env = NumericObservation(DiscreteNavEnv(world=r2r_world), max_tokens=40)
    obs, _ = env.reset(options={"instr_id": "4332_0"})
    assert obs["instruction"].dtype == np.int64 and obs["instruction"].shape == (40,)
    assert env.vocabulary.decode(obs["instruction"]).startswith("walk to the other end of the lobby")
    assert all(isinstance(s, gym.spaces.Box | gym.spaces.MultiBinary) for s in env.observation_space.values())
    assert obs in env.observation_space
    check_env(env, skip_render_check=True)


class FirstCandidate:
    """Moves to the first candidate (by its id) while there is one; counts its resets."""

    made = 0

    def __init__(self):
        FirstCandidate.made += 1
        self.resets = 0

    def reset(self, obs):
        self.resets += 1
        assert obs["step"] == 0 and obs["history"] == []

    def act(self, obs):
        assert [c["slot"] for c in obs["candidates"]] == list(range(1, len(obs["candidates"]) + 1))
        return obs["candidates"][0]["id"] if obs["candidates"] else "STOP"


def test_python_policy_runs_through_the_rust_runner(r2r_world, tmp_path):
    FirstCandidate.made = 0
    result = spatialnav._core.rollout(r2r_world, FirstCandidate, str(tmp_path), 20, 0, 2)
    # One instance per episode, also with two in flight.
    assert result["episodes"] == 20 and FirstCandidate.made == 20
    assert (tmp_path / "predictions.json").exists() and (tmp_path / "episodes.jsonl").exists()
    steps = [json.loads(line)["steps"] for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert all(s and s[0]["action"] != "STOP" for s in steps)

    class Broken:
        def act(self, obs):
            raise RuntimeError("boom")

    with pytest.raises(spatialnav.SpatialNavError, match="boom"):
        spatialnav._core.rollout(r2r_world, Broken, None, 2, 0, 1)
    # An instance is one object: it may only run one episode at a time.
    assert spatialnav._core.rollout(r2r_world, FirstCandidate(), None, 3, 0, 1)["episodes"] == 3
    with pytest.raises(spatialnav.SpatialNavError, match="pass the class FirstCandidate"):
        spatialnav._core.rollout(r2r_world, FirstCandidate(), None, 3, 0, 2)


def test_bad_inputs_raise_clear_errors(data_dir, tmp_path):
    with pytest.raises(spatialnav.SpatialNavError, match="unknown task"):
        spatialnav.World("r3r", "val_unseen", str(data_dir))
    with pytest.raises(spatialnav.SpatialNavError, match="R2R_nope.json"):
        spatialnav.World("r2r", "nope", str(data_dir))
    bad = tmp_path / "data"
    (bad / "r2r").mkdir(parents=True)
    (bad / "mp3d" / "connectivity").mkdir(parents=True)
    (bad / "r2r" / "R2R_x.json").write_text(
        '[{"distance": 1, "scan": "nosuchscan", "path_id": 1, "path": ["a", "b"], "heading": 0,'
        ' "instructions": ["go"]}]'
    )
    with pytest.raises(spatialnav.SpatialNavError, match='unknown scan "nosuchscan"'):
        spatialnav.World("r2r", "x", str(bad))
    (bad / "mp3d" / "connectivity" / "nosuchscan_connectivity.json").write_text(
        '[{"image_id": "a", "pose": [1, 2], "included": true, "unobstructed": [false]}]'
    )
    with pytest.raises(spatialnav.SpatialNavError, match=r"record 0 \(image_id a\).*16 numbers"):
        spatialnav.World("r2r", "x", str(bad))
