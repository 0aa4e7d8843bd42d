"""The loaded world of the discrete envs, and their observation and action spaces declared from it."""

from __future__ import annotations

import operator
import string

import numpy as np
from gymnasium import spaces

from spatialnav import _core
from spatialnav.registration import BUILTIN, BUILTIN_SPLIT, DATA, DEFAULT_DATA_SPLIT, env_id

_BUILTIN_WORLDS: dict = {}


def check_max_steps(max_steps) -> int:
    """``max_steps`` as a whole number of at least 1, or a ``SpatialNavError`` that names it
    (the core takes an unsigned count: a negative one would be a bare ``OverflowError``)."""
    try:
        steps = None if isinstance(max_steps, bool) else operator.index(max_steps)
    except TypeError:
        steps = None
    if steps is None or steps < 1:
        raise _core.SpatialNavError(
            f"max_steps={max_steps!r}: expected a whole number of at least 1, the decisions an "
            f"episode may take before it truncates (default {_core.DEFAULT_MAX_STEPS})"
        )
    return steps


def open_world(
    world,
    task: str,
    split: str | None,
    data_dir: str | None,
    max_steps: int,
    source: str | None = None,
):
    """``world`` if given (a loaded ``spatialnav.World`` shared between envs), else a new one
    from ``source``: ``"builtin"``, the embedded procedural houses (generated once per
    process; their only split is ``"builtin"``), or ``"data"``, the episode files of ``split``
    in ``data_dir`` (default ``val_unseen``). Without ``source``, split ``"builtin"`` and no
    data directory mean the built-in houses. A split or directory that the source does not
    have is an error that says which id runs it.
    """
    max_steps = check_max_steps(max_steps)
    if world is not None:
        if world.max_steps != max_steps:
            raise ValueError(f"max_steps={max_steps} but the given world was loaded with {world.max_steps}")
        return world
    if source is None:
        source = BUILTIN if split == BUILTIN_SPLIT and data_dir is None else DATA
    if source == BUILTIN:
        if data_dir is not None:
            raise _core.SpatialNavError(
                f"{env_id(task, BUILTIN)} runs the built-in houses and reads no data directory "
                f"(got data_dir={data_dir!r}); the Matterport3D data or a dataset from "
                f"`spatialnav generate` runs under {env_id(task, DATA)}"
            )
        if split not in (None, BUILTIN_SPLIT):
            raise _core.SpatialNavError(
                f"the built-in houses have no split {split!r}: their only split is "
                f"{BUILTIN_SPLIT!r}. The Matterport3D splits, or those of a dataset from "
                f"`spatialnav generate`, run under {env_id(task, DATA)} with a data directory"
            )
        key = (task, max_steps)
        if key not in _BUILTIN_WORLDS:
            _BUILTIN_WORLDS[key] = _core.World.builtin(task, max_steps)
        return _BUILTIN_WORLDS[key]
    if source != DATA:
        raise _core.SpatialNavError(f"unknown source {source!r}: expected {BUILTIN!r} or {DATA!r}")
    split = split or DEFAULT_DATA_SPLIT
    if split == BUILTIN_SPLIT:
        raise _core.SpatialNavError(
            f"split {BUILTIN_SPLIT!r} is the built-in houses, which run under {env_id(task, BUILTIN)}"
        )
    return _core.World(task, split, data_dir, max_steps)


def scene_dir(world) -> str | None:
    """Where the observers find a world's scenes: ``None`` for the built-in houses, else the
    data directory the episodes were read from."""
    return None if world.is_builtin else world.data_source


#: Candidate slots when the caller gives none, at the least (the Rust core's value).
DEFAULT_MAX_CANDIDATES = _core.DEFAULT_MAX_CANDIDATES


def capacity(world, max_candidates: int | None, max_objects: int | None) -> tuple[int, int]:
    """The candidate and object slots: the caller's, or enough for every viewpoint of the split."""
    k = max_candidates if max_candidates is not None else world.default_candidate_slots
    if max_objects is None:
        max_objects = world.max_visible_objects if world.task == "reverie" else 0
    return k, max_objects


def instruction_space(world) -> spaces.Text:
    """A `Text` space that holds every instruction of the split."""
    instructions = world.instructions()
    charset = set(string.printable)
    for text in instructions:
        charset.update(text)
    return spaces.Text(
        max_length=max(len(t) for t in instructions),
        min_length=0,
        charset=frozenset(charset),
    )


def observation_space(world, max_candidates: int, max_objects: int) -> spaces.Dict:
    """The single-env observation space.

    - ``instruction``: the instruction text.
    - ``candidates``: ``(K, 3)`` float32 rows of relative heading (radians, right positive),
      relative elevation (radians, up positive) and distance (metres), zero-padded.
    - ``candidate_mask``: ``(K,)`` 1 where a candidate exists; action ``k`` moves to row ``k - 1``.
    - ``pose``: x, y, z (metres, z up), heading and elevation (radians).
    - REVERIE adds ``objects`` (ids of the objects visible here, -1-padded) and ``object_mask``.
    """
    k = max_candidates
    low = np.tile(np.array([-np.pi, -np.pi / 2, 0.0], dtype=np.float32), (k, 1))
    high = np.tile(np.array([np.pi, np.pi / 2, np.inf], dtype=np.float32), (k, 1))
    entries = {
        "instruction": instruction_space(world),
        "candidates": spaces.Box(low=low, high=high, dtype=np.float32),
        "candidate_mask": spaces.MultiBinary(k),
        "pose": spaces.Box(low=-np.inf, high=np.inf, shape=(5,), dtype=np.float32),
    }
    if world.task == "reverie":
        entries["objects"] = spaces.Box(
            low=-1, high=np.iinfo(np.int64).max, shape=(max_objects,), dtype=np.int64
        )
        entries["object_mask"] = spaces.MultiBinary(max_objects)
    return spaces.Dict(entries)


def check_action(space: spaces.Space, action) -> None:
    """Raises ``InvalidActionError`` unless ``action`` is an integer action of ``space`` (a
    float such as 3.7 is not, even where it would round into the space)."""
    array = np.asarray(action)
    if not np.issubdtype(array.dtype, np.integer):
        raise _core.InvalidActionError(
            f"action {action!r} is outside the action space {space}: actions are integers, not {array.dtype}"
        )
    if space.contains(action if array.ndim == 0 else array):
        return
    if isinstance(space, spaces.Discrete):
        expected = f"an integer in [0, {space.n - 1}] (0 = STOP, k = candidate slot k - 1)"
    else:
        expected = f"integers of shape {space.shape} within {space}"
    raise _core.InvalidActionError(
        f"action {action!r} is outside the action space {space}: expected {expected}"
    )


def action_space(world, max_candidates: int, max_objects: int) -> spaces.Space:
    """R2R: ``Discrete(K + 1)``, 0 = STOP, k = candidate k - 1. REVERIE: ``MultiDiscrete([K + 1,
    O + 1])``, the second entry naming the object at STOP (0 = none, o = ``objects[o - 1]``)."""
    if world.task == "reverie":
        return spaces.MultiDiscrete([max_candidates + 1, max_objects + 1])
    return spaces.Discrete(max_candidates + 1)


#: Characters the observation texts (maps, panoramas, remote objects) are written with.
OBSERVATION_CHARSET = frozenset(string.printable) | frozenset("—–°·²")

#: The longest observation text a `Text` space admits.
OBSERVATION_TEXT_LENGTH = 16_384


def observation_config(observations: dict | str | None) -> dict | None:
    """The settings asked for, with the defaults filled in, as the Rust core reads them (the
    one place that knows the keys, defaults and presets): a preset name (``"spatialnav"``, the
    paper's full agent, or ``_core.observation_presets()``), or a dict of settings, optionally
    with ``"preset"``; ``None`` or ``{}`` for none. An unknown key or a bad value raises
    ``SpatialNavError`` naming it."""
    if observations is None or observations == {}:
        return None
    if not isinstance(observations, (dict, str)):
        raise _core.SpatialNavError(
            f"observations={observations!r}: expected a dict of settings or a preset name"
        )
    return _core.observation_settings(observations)


def component_spaces(config: dict) -> dict:
    """The spaces of the SSG-derived components that ``config`` switches on, with the shapes
    the Rust core gives them: ``spatial_map`` (and its text form ``map_text``), ``compass``,
    ``views`` (8 views, front first, turning right), ``panorama_text``, ``remote_objects`` (one
    line per candidate, numbered as the actions)."""
    shapes = _core.observation_shapes(config)
    text = spaces.Text(max_length=OBSERVATION_TEXT_LENGTH, min_length=0, charset=OBSERVATION_CHARSET)
    out: dict = {
        name: spaces.Box(0, 255, shape=tuple(shape), dtype=np.uint8)
        for name, shape in shapes["images"].items()
    }
    out.update({name: text for name in shapes["texts"]})
    return out


def check_render_mode(render_mode: str | None, modes: list[str]) -> str | None:
    """``render_mode`` when the env supports it (``None``: no rendering)."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode={render_mode!r} is not supported: expected None or one of {modes}")
    return render_mode


def render_source(config: dict | None) -> tuple[str, dict | None]:
    """What ``render()`` shows for an observation config: the key of the frame, and the config
    of an extra observer when the observations do not already hold it. The spatial map when the
    observations have one, else their compass image, else a ground-truth map of its own."""
    if config is not None and config["spatial_map"] != "off":
        return "spatial_map", None
    if config is not None and config["panorama"] == "compass":
        return "compass", None
    return "spatial_map", observation_config({"spatial_map": "gt"})


def check_scenes(world, what: str, config: dict) -> None:
    """Fails with a clear message when ``what`` (observations, rendering) asks ``config`` of
    scans that cannot give it: a real Matterport3D scan has no mesh here, so no rendered views
    and no predicted graph, and its scene graph needs REVERIE's object boxes."""
    try:
        _core.Observer(config, scene_dir(world)).check(world)
    except _core.SpatialNavError as e:
        raise _core.SpatialNavError(f"{what}: {e}") from None
