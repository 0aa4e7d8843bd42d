"""The vectorised envs, discrete and continuous: every sub-env stepped in Rust, in parallel,
with the GIL released; each call returns one set of numpy arrays for all sub-envs."""

from __future__ import annotations

import os

import numpy as np
from gymnasium import spaces as gym_spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from spatialnav import _core
from spatialnav.continuous_env import ContinuousNavEnv
from spatialnav.spaces import (
    action_space,
    capacity,
    check_action,
    check_scenes,
    component_spaces,
    observation_config,
    observation_space,
    open_world,
    scene_dir,
)


class RustVectorEnv(VectorEnv):
    """What the vector envs stepped in Rust share: Gymnasium's ``NEXT_STEP`` autoreset, and a
    reset that re-seeds the core's one episode schedule (``_core``) before ``_collect``."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and not isinstance(seed, int):
            seed = int(np.asarray(seed).reshape(-1)[0])
        self._core.reset(seed)
        obs, _, _, _, info = self._collect()
        return obs, info

    def _collect(self):
        raise NotImplementedError


class DiscreteNavVectorEnv(RustVectorEnv):
    """``num_envs`` copies of :class:`spatialnav.discrete_env.DiscreteNavEnv` stepped together.

    Episodes come from one seeded schedule (a shuffle of the split, reshuffled every pass),
    handed out in sub-env order, so the same seed gives the same episodes and results with any
    number of threads. Autoreset is Gymnasium's ``NEXT_STEP`` mode. ``instruction`` is a tuple
    of strings (as Gymnasium batches ``Text``); everything else is an array with a leading
    ``num_envs`` axis; ``observations`` adds the SSG components as the single env does
    (images stacked, texts as tuples). ``info`` holds arrays: ``episode_index``, ``steps``,
    ``oracle_action`` (the expert's action, a valid batch of actions: ``(num_envs, 2)`` for
    REVERIE) and ``goal_distance``.
    """

    def __init__(
        self,
        num_envs: int = 8,
        task: str = "r2r",
        split: str | None = None,
        data_dir: str | None = None,
        max_steps: int = _core.DEFAULT_MAX_STEPS,
        max_candidates: int | None = None,
        max_objects: int | None = None,
        threads: int | None = None,
        shuffle: bool = True,
        seed: int = 0,
        world=None,
        observations: dict | str | None = None,
        source: str | None = None,
    ):
        self.world = open_world(world, task, split, data_dir, max_steps, source)
        self.num_envs = num_envs
        self.max_candidates, self.max_objects = capacity(self.world, max_candidates, max_objects)
        # First, so that too few slots get the core's message before a space is built.
        threads = threads if threads is not None else min(os.cpu_count() or 1, 2)
        self._core = _core.VecEnv(
            self.world, num_envs, self.max_candidates, self.max_objects, threads, shuffle, seed
        )
        self.single_observation_space = observation_space(self.world, self.max_candidates, self.max_objects)
        self.observation_config = observation_config(observations)
        self._observer = None
        if self.observation_config is not None:
            check_scenes(self.world, "observations", self.observation_config)
            self._observer = _core.Observer(self.observation_config, scene_dir(self.world))
            extra = component_spaces(self.observation_config)
            self.single_observation_space = gym_spaces.Dict({**self.single_observation_space.spaces, **extra})
        self.single_action_space = action_space(self.world, self.max_candidates, self.max_objects)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._reverie = self.world.task == "reverie"

    def step(self, actions):
        """Steps every sub-env with its action of ``single_action_space``; an array that is
        not an action of ``action_space`` raises ``spatialnav.InvalidActionError``."""
        check_action(self.action_space, actions)
        actions = np.asarray(actions, dtype=np.int64)
        if self._reverie:
            actions = actions.reshape(self.num_envs, 2)
            self._core.step(np.ascontiguousarray(actions[:, 0]), np.ascontiguousarray(actions[:, 1]))
        else:
            self._core.step(actions.reshape(self.num_envs))
        return self._collect()

    def _collect(self):
        (
            cand,
            mask,
            _count,
            pose,
            objects,
            episode,
            steps,
            oracle,
            goal_distance,
            reward,
            terminated,
            truncated,
            oracle_object,
        ) = self._core.arrays()
        obs = {
            "instruction": self._core.instructions(),
            "candidates": cand,
            "candidate_mask": mask,
            "pose": pose,
        }
        if self._reverie:
            obs["objects"] = objects
            obs["object_mask"] = (objects >= 0).astype(np.int8)
        if self._observer is not None:
            obs.update(self._observer.observe_vec(self._core))
        info = {
            "episode_index": episode,
            "steps": steps,
            # The whole expert action, shaped as the actions: (N,) or, for REVERIE, (N, 2).
            "oracle_action": np.stack([oracle, oracle_object], axis=1) if self._reverie else oracle,
            "goal_distance": goal_distance,
        }
        return obs, reward, terminated, truncated, info

    def sub_env_info(self, i: int) -> dict:
        """The full info dict of sub-env ``i`` (ids, candidate viewpoints, trajectory when over)."""
        return self._core.info(i)


class ContinuousNavVectorEnv(RustVectorEnv):
    """``num_envs`` copies of :class:`spatialnav.continuous_env.ContinuousNavEnv` stepped
    together in Rust, in parallel on ``threads`` threads with the GIL released
    (``gym.make_vec(id, n)``).

    Episodes come from one seeded schedule (a shuffle of the split, reshuffled every pass),
    handed out in sub-env order, so the same seed gives the same episodes with any number of
    threads. Autoreset is Gymnasium's ``NEXT_STEP`` mode. The observation is the single env's
    base one batched (``instruction`` a tuple of strings); the SSG components and depth are
    rendered per sub-env by the single env, so ask for them with
    ``vectorization_mode="sync"``. ``info`` holds arrays: ``episode_index``, ``steps``,
    ``collisions``, ``distance_to_goal`` and, with ``oracle=True``, ``oracle_action`` (the
    geodesic follower's low-level action, which costs more than a step to compute).
    """

    def __init__(
        self,
        num_envs: int = 4,
        task: str = "r2r-ce",
        waypoints: bool = False,
        world=None,
        source: str = "builtin",
        data_dir: str | None = None,
        split: str = "val_unseen",
        threads: int | None = None,
        shuffle: bool = True,
        seed: int = 0,
        observations=None,
        depth=None,
        oracle: bool = False,
        max_steps: int | None = None,
    ):
        if observations is not None or depth not in (None, False):
            raise _core.SpatialNavError(
                "the Rust vector env gives the base observation only: for observations= or depth= "
                'use gym.make_vec(id, n, vectorization_mode="sync")'
            )
        single = ContinuousNavEnv(
            task, waypoints, world=world, source=source, data_dir=data_dir, split=split, max_steps=max_steps
        )
        self.world = single.world
        self.num_envs = num_envs
        self.waypoints = waypoints
        self.oracle = oracle
        threads = threads if threads is not None else min(os.cpu_count() or 1, 2)
        self._core = _core.ContinuousVecEnv(self.world, num_envs, waypoints, threads, shuffle, seed)
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def step(self, actions):
        """Steps every sub-env with its action of ``single_action_space``; an array that is
        not an action of ``action_space`` raises ``spatialnav.InvalidActionError``."""
        check_action(self.action_space, actions)
        actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)
        self._core.step(np.ascontiguousarray(actions))
        return self._collect()

    def _collect(self):
        a = self._core.arrays()
        obs = {
            "position": a["position"],
            "heading": a["heading"].reshape(self.num_envs, 1),
            "elevation": a["elevation"].reshape(self.num_envs, 1),
            "instruction": tuple(self._core.instructions()),
        }
        if self.waypoints:
            candidates = a["candidates"].copy()
            candidates[..., 0] = np.clip(candidates[..., 0], -np.pi, np.pi)
            candidates[..., 1] = np.clip(candidates[..., 1], 0.0, 3.0)
            obs["candidates"], obs["candidate_mask"] = candidates, a["candidate_mask"]
        info = {
            "episode_index": a["episode"],
            "steps": a["steps"],
            "collisions": a["collisions"],
            "distance_to_goal": a["goal_distance"],
        }
        if self.oracle:
            info["oracle_action"] = self._core.oracle_actions()
        return obs, a["reward"], a["terminated"], a["truncated"], info
