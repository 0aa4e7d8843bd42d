"""The continuous env (VLN-CE's low-level action space) as a Gymnasium env.

``SpatialNav/Synthetic-R2R-CE-v0`` and ``SpatialNav/Synthetic-RxR-CE-v0`` put the agent's
capsule in the built-in procedural houses, moved by rapier's character controller against
their meshes (the Rust core, ``env::continuous``). Actions are VLN-CE's numbers: 0 STOP,
1 MOVE_FORWARD (0.25 m), 2 TURN_LEFT, 3 TURN_RIGHT (15° for R2R-CE, 30° for RxR-CE), and for
RxR-CE 4 LOOK_UP, 5 LOOK_DOWN. The ``-Waypoint`` ids offer the high-level space instead:
``Discrete(6)``, 0 STOP and ``k`` the waypoint ``k`` of ``candidates`` (turn toward it, then
⌊d / 0.25⌋ forward steps), with ``candidates`` (relative heading, distance) and
``candidate_mask``. An episode ends at STOP (terminated) or after 500 low-level actions
(truncated). The reward is the decrease of the geodesic distance to the goal, plus 1 for a
STOP within 3 m. ``info`` holds the distance, the collisions and, at the end, ``success``.

``observations=`` takes the discrete envs' settings (a preset name or a dict): the spatial map,
the compass image and the panorama are rendered at the agent's exact pose, and the remote
objects are listed per waypoint.

``depth=True`` adds ``obs["depth"]``, VLN-CE's depth sensor rendered at the agent's exact pose
(the task's preset: 256×256 for R2R-CE, 640×480 for RxR-CE), ``(H, W, 1)`` float32 in [0, 1];
a dict replaces some of its settings (``width``, ``height``, ``hfov`` in radians,
``min_depth``, ``max_depth``, ``normalize``; unnormalised values are metres).

``render_mode="rgb_array"`` makes ``render()`` return an ``(H, W, 3)`` uint8 frame at the
agent's exact pose, the first of: the spatial map when the observations have one, the compass
image when they have it, the depth image as grey (near dark, far light) when ``depth`` is on,
else a ground-truth spatial map of its own (a 2-D drawing, cheap), so that the default settings
give a frame too (``RecordVideo``, Gymnasium's checker).

``max_steps`` is the task's (500 low-level actions, VLN-CE's): it may be given only as that
value; ``gym.make(id, max_episode_steps=N)`` (Gymnasium's ``TimeLimit``) ends episodes sooner.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from spatialnav import _core
from spatialnav.spaces import (
    check_action,
    check_render_mode,
    component_spaces,
    instruction_space,
    observation_config,
    render_source,
)

#: The most waypoints offered at once (VLN-CE's waypoint predictor), the Rust core's.
MAX_WAYPOINTS = _core.MAX_WAYPOINTS

_WORLDS: dict[str, Any] = {}


def check_task_max_steps(max_steps, task_max_steps: int) -> None:
    """Accepts ``max_steps`` only as the task's own limit, with an error that names it and
    says what is expected otherwise (the limit is the world's agent setting, not the env's)."""
    if isinstance(max_steps, bool) or max_steps != task_max_steps:
        raise _core.SpatialNavError(
            f"max_steps={max_steps!r}: a continuous episode ends after {task_max_steps} low-level "
            f"actions, the task's limit (VLN-CE's), which is not a setting: expected {task_max_steps} "
            "or no max_steps; to end episodes sooner use gym.make(id, max_episode_steps=N), "
            "Gymnasium's TimeLimit"
        )


def depth_frame(depth: np.ndarray, config: dict) -> np.ndarray:
    """A depth image ``(H, W, 1)`` in ``[config["low"], config["high"]]`` as an ``(H, W, 3)``
    uint8 grey picture: near dark, far light."""
    low, high = config["low"], config["high"]
    grey = np.clip((depth[..., 0] - low) / max(high - low, 1e-9), 0.0, 1.0)
    return np.repeat(np.round(grey * 255).astype(np.uint8)[..., None], 3, axis=2)


def continuous_world(task: str):
    """The built-in continuous world of ``task`` (``r2r-ce`` or ``rxr-ce``), built once per
    process and shared by every env and rollout."""
    if task not in _WORLDS:
        _WORLDS[task] = _core.ContinuousWorld.builtin(task)
    return _WORLDS[task]


class ContinuousNavEnv(gym.Env):
    """One continuous episode at a time over a :class:`spatialnav._core.ContinuousWorld`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        task: str = "r2r-ce",
        waypoints: bool = False,
        observations=None,
        world=None,
        source: str = "builtin",
        data_dir: str | None = None,
        split: str = "val_unseen",
        depth: bool | dict | None = None,
        render_mode: str | None = None,
        max_steps: int | None = None,
    ):
        if world is None and source == "data":
            data_dir = data_dir or _core.default_data_dir()
            if data_dir is None:
                raise _core.SpatialNavError("a data-directory continuous env needs data_dir=")
            world = _core.ContinuousWorld.open(data_dir, split, task)
        self.world = world if world is not None else continuous_world(task)
        # Observers find the scenes where the episodes came from.
        self._scene_dir = data_dir if source == "data" else None
        self._sim = _core.ContinuousEnv(self.world, waypoints)
        self.waypoints = waypoints
        agent = self.world.agent()
        if max_steps is not None:
            check_task_max_steps(max_steps, agent["max_steps"])
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        # The space is Rust's, the one its step checks actions against.
        self.action_space = spaces.Discrete(self._sim.action_count)
        entries = {
            "position": spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float64),
            "heading": spaces.Box(-np.pi, np.pi, shape=(1,), dtype=np.float64),
            "elevation": spaces.Box(-np.pi / 2, np.pi / 2, shape=(1,), dtype=np.float64),
            "instruction": instruction_space(self.world),
        }
        if waypoints:
            low = np.array([[-np.pi, 0.0]] * MAX_WAYPOINTS)
            high = np.array([[np.pi, 3.0]] * MAX_WAYPOINTS)
            entries["candidates"] = spaces.Box(low, high, dtype=np.float64)
            entries["candidate_mask"] = spaces.MultiBinary(MAX_WAYPOINTS)
        self.observation_config = observation_config(observations)
        self._observer = None
        if self.observation_config is not None:
            self._observer = _core.Observer(self.observation_config, self._scene_dir)
            entries.update(component_spaces(self.observation_config))
        self._depth = None
        if depth is not None and depth is not False:
            if depth is not True and not isinstance(depth, dict):
                raise _core.SpatialNavError(
                    f"depth={depth!r}: expected True, False or a dict of depth settings"
                )
            self._depth = _core.DepthCamera(self.world.task, depth if isinstance(depth, dict) else None)
            c = self._depth.config()
            shape = (c["height"], c["width"], 1)
            entries["depth"] = spaces.Box(c["low"], c["high"], shape=shape, dtype=np.float32)
        self.observation_space = spaces.Dict(entries)
        self._index = 0
        self._last_obs: dict | None = None
        self._frame_key, self._render_observer = None, None
        if self.render_mode is not None:
            self._frame_key, render_config = render_source(self.observation_config)
            if render_config is not None and self._depth is not None:
                self._frame_key, render_config = "depth", None
            if render_config is not None:
                self._render_observer = _core.Observer(render_config, self._scene_dir)

    def render(self):
        """The current frame as an ``(H, W, 3)`` uint8 array (``render_mode="rgb_array"``): the
        spatial map, the compass image or the depth as grey, as the settings have them, else a
        ground-truth spatial map of its own (see the module's notes)."""
        if self.render_mode is None:
            raise gym.error.Error(
                "render() needs render_mode='rgb_array' at construction, e.g. "
                "gym.make('SpatialNav/Synthetic-R2R-CE-v0', render_mode='rgb_array')"
            )
        if self._last_obs is None:
            raise gym.error.ResetNeeded("render() before reset(): call reset() first")
        if self._render_observer is not None:
            return self._render_observer.observe_continuous(self._sim)[self._frame_key]
        frame = self._last_obs[self._frame_key]
        if self._frame_key == "depth":
            return depth_frame(frame, self._depth.config())
        return frame

    def _obs(self) -> dict[str, Any]:
        s = self._sim.state()
        obs = {
            "position": np.asarray(s["position"], dtype=np.float64),
            "heading": np.asarray([s["heading"]], dtype=np.float64),
            "elevation": np.asarray([s["elevation"]], dtype=np.float64),
            "instruction": self.world.episode(self._index)["instruction"],
        }
        if self.waypoints:
            candidates = np.zeros((MAX_WAYPOINTS, 2))
            mask = np.zeros(MAX_WAYPOINTS, dtype=np.int8)
            if not s["done"]:
                for k, (heading, distance, _position) in enumerate(self._sim.waypoints()[:MAX_WAYPOINTS]):
                    candidates[k] = (np.clip(heading, -np.pi, np.pi), np.clip(distance, 0.0, 3.0))
                    mask[k] = 1
            obs["candidates"], obs["candidate_mask"] = candidates, mask
        if self._observer is not None:
            obs.update(self._observer.observe_continuous(self._sim))
        if self._depth is not None:
            obs["depth"] = self._depth.render(self._sim)
        self._last_obs = obs
        return obs

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options and "episode" in options:
            self._index = int(options["episode"])
        else:
            self._index = int(self.np_random.integers(len(self.world)))
        self._sim.reset(self._index)
        episode = self.world.episode(self._index)
        distance = self._sim.distance_to_goal()
        return self._obs(), {"episode_id": episode["episode_id"], "distance_to_goal": distance}

    def step(self, action):
        """Takes an action of ``action_space``; anything outside it raises
        ``spatialnav.InvalidActionError``. The step, its reward and its end are Rust's, the
        code a sub-env of the vector env steps through."""
        check_action(self.action_space, action)
        reward, terminated, truncated, collided, success = self._sim.act(int(action))
        s = self._sim.state()
        distance = self._sim.distance_to_goal()
        info = {"distance_to_goal": distance, "collided": collided, "collisions": s["collisions"]}
        if terminated or truncated:
            info["success"] = success
        return self._obs(), reward, terminated, truncated, info
