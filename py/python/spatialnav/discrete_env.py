"""The discrete navigation-graph env: one agent, one episode at a time."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from spatialnav import _core
from spatialnav.spaces import (
    action_space,
    capacity,
    check_action,
    check_render_mode,
    check_scenes,
    component_spaces,
    observation_config,
    observation_space,
    open_world,
    render_source,
    scene_dir,
)


class DiscreteNavEnv(gym.Env):
    """Vision-and-language navigation on a Matterport3D-style navigation graph (MatterSim
    semantics), for R2R and REVERIE.

    Each episode starts at the first viewpoint of a reference path, facing the episode's
    heading. Action 0 is STOP; action ``k`` moves to candidate ``k - 1`` (see
    ``observation["candidates"]``) and turns the agent to face the way it went; an action on a
    padded slot (``candidate_mask == 0``) stays put for one decision. The episode
    truncates after ``max_steps`` moves. The reward is the progress made towards the goal
    (metres of shortest-path distance), plus 3 for stopping within 3 m of it and minus 3 for
    stopping elsewhere.

    ``observations`` adds the SpatialNav paper's SSG-derived components (built-in houses or a
    dataset from ``spatialnav generate``): a dict with ``spatial_map`` and ``remote_objects`` in
    {"off", "gt", "predicted"}, ``panorama`` in {"off", "text", "compass", "seq"},
    ``object_names`` in {"category", "name"} (how every text names objects: by mpcat40 category,
    the default, or by the scene's own names), ``radius``, ``map_size``, ``heading_up``,
    ``compass_size``; or ``"spatialnav"`` for the full agent
    (ground-truth map, compass image, ground-truth remote objects). See ``component_spaces``.

    ``info`` carries the ids (``instr_id``, ``scan``, ``viewpoint``, ``candidate_viewpoints``),
    ``goal_distance``, the shortest-path expert's ``oracle_action`` (a whole action of
    ``action_space``: for REVERIE ``[move, object]``) and, when the episode is over, its
    ``trajectory``. An action outside ``action_space`` raises ``InvalidActionError``.

    ``source`` says where the episodes come from: ``"builtin"`` (the built-in houses, split
    ``builtin`` only) or ``"data"`` (the files of ``split`` in ``data_dir``); the registered ids
    set it. ``render_mode="rgb_array"`` makes ``render()`` return the spatial map (or the
    compass image when only that is observed).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        task: str = "r2r",
        split: str | None = None,
        data_dir: str | None = None,
        max_steps: int = _core.DEFAULT_MAX_STEPS,
        max_candidates: int | None = None,
        max_objects: int | None = None,
        world: Any | None = None,
        observations: dict | str | None = None,
        source: str | None = None,
        render_mode: str | None = None,
    ):
        self.world = open_world(world, task, split, data_dir, max_steps, source)
        self.max_candidates, self.max_objects = capacity(self.world, max_candidates, max_objects)
        # First, so that too few slots get the core's message before a space is built.
        self._sim = _core.DiscreteEnv(self.world, self.max_candidates, self.max_objects)
        self.observation_space = observation_space(self.world, self.max_candidates, self.max_objects)
        self.observation_config = observation_config(observations)
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self._observer = None
        if self.observation_config is not None:
            check_scenes(self.world, "observations", self.observation_config)
            self._observer = _core.Observer(self.observation_config, scene_dir(self.world))
            extra = component_spaces(self.observation_config)
            self.observation_space = gym.spaces.Dict({**self.observation_space.spaces, **extra})
        self._frame_key, self._render_observer = None, None
        if self.render_mode is not None:
            self._frame_key, render_config = render_source(self.observation_config)
            if render_config is not None:
                check_scenes(self.world, "render_mode='rgb_array'", render_config)
                self._render_observer = _core.Observer(render_config, scene_dir(self.world))
        self.action_space = action_space(self.world, self.max_candidates, self.max_objects)
        self._reverie = self.world.task == "reverie"
        self._last_obs: dict | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Starts an episode: ``options["instr_id"]`` or ``options["episode"]`` (an index) picks
        one; otherwise it is drawn with the env's seeded generator."""
        super().reset(seed=seed)
        options = options or {}
        if "instr_id" in options:
            index = self.world.index_of(options["instr_id"])
        elif "episode" in options:
            index = int(options["episode"])
        else:
            index = int(self.np_random.integers(len(self.world)))
        self._sim.reset(index)
        return self._observation(), self._sim.info()

    def step(self, action):
        """Takes an action of ``action_space``; anything outside it raises
        ``spatialnav.InvalidActionError``."""
        check_action(self.action_space, action)
        if self._reverie:
            move, obj = (int(a) for a in np.asarray(action).reshape(2))
        else:
            move, obj = int(action), 0
        reward, terminated, truncated = self._sim.step(move, obj)
        return self._observation(), reward, terminated, truncated, self._sim.info()

    def render(self):
        """The current frame as an ``(H, W, 3)`` uint8 array (``render_mode="rgb_array"``): the
        spatial map, or the compass image when the observations have a compass and no map."""
        if self.render_mode is None:
            raise gym.error.Error(
                "render() needs render_mode='rgb_array' at construction, e.g. "
                "gym.make('SpatialNav/Synthetic-R2R-v0', render_mode='rgb_array')"
            )
        if self._last_obs is None:
            raise gym.error.ResetNeeded("render() before reset(): call reset() first")
        if self._render_observer is not None:
            return self._render_observer.observe(self._sim)[self._frame_key]
        return self._last_obs[self._frame_key]

    def _observation(self) -> dict:
        candidates, mask, pose, objects = self._sim.arrays()
        obs = {
            "instruction": self._sim.instruction,
            "candidates": candidates,
            "candidate_mask": mask,
            "pose": pose,
        }
        if self._reverie:
            obs["objects"] = objects
            obs["object_mask"] = (objects >= 0).astype(np.int8)
        if self._observer is not None:
            extra = self._observer.observe(self._sim)
            if "views" in extra:
                extra["views"] = np.stack(extra["views"])
            obs.update(extra)
        self._last_obs = obs
        return obs
