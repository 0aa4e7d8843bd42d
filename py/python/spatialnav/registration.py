"""The Gymnasium ids of spatialnav (Gymnasium 1.x: registered with ``gym.register`` on import).

Each id names a task and where its episodes come from, and the two must agree with what runs:
``SpatialNav/Synthetic-*`` are the built-in procedural houses (split ``builtin`` only, no data
directory); ``SpatialNav/R2R-v0`` and ``SpatialNav/REVERIE-v0`` read files from a data
directory (the Matterport3D releases, or a dataset written by ``spatialnav generate``).
"""

from __future__ import annotations

import gymnasium as gym

from spatialnav import _core

#: The source of the built-in procedural houses, made in memory (no download).
BUILTIN = "builtin"
#: The source of episode files in a data directory.
DATA = "data"

#: The split name of the built-in procedural houses (the Rust core's).
BUILTIN_SPLIT = _core.BUILTIN_SPLIT

#: The split a data-directory env runs when none is given.
DEFAULT_DATA_SPLIT = "val_unseen"

#: id → keyword arguments of the env classes.
ENV_IDS = {
    "SpatialNav/R2R-v0": {"task": "r2r", "source": DATA},
    "SpatialNav/REVERIE-v0": {"task": "reverie", "source": DATA},
    # The embedded default: procedural houses generated in memory, no download.
    "SpatialNav/Synthetic-R2R-v0": {"task": "r2r", "source": BUILTIN},
    "SpatialNav/Synthetic-REVERIE-v0": {"task": "reverie", "source": BUILTIN},
}


#: The continuous ids (VLN-CE's actions) → keyword arguments of the continuous env.
CONTINUOUS_ENV_IDS = {
    "SpatialNav/Synthetic-R2R-CE-v0": {"task": "r2r-ce", "waypoints": False},
    "SpatialNav/Synthetic-RxR-CE-v0": {"task": "rxr-ce", "waypoints": False},
    # The high-level space of zero-shot continuous agents: choose one of up to 5 waypoints.
    "SpatialNav/Synthetic-R2R-CE-Waypoint-v0": {"task": "r2r-ce", "waypoints": True},
    "SpatialNav/Synthetic-RxR-CE-Waypoint-v0": {"task": "rxr-ce", "waypoints": True},
    # VLN-CE files in a data directory: datasets from `spatialnav generate` (the real R2R-CE
    # files name Matterport3D scans whose meshes are not in the data here).
    "SpatialNav/R2R-CE-v0": {"task": "r2r-ce", "waypoints": False, "source": "data"},
    "SpatialNav/R2R-CE-Waypoint-v0": {"task": "r2r-ce", "waypoints": True, "source": "data"},
    "SpatialNav/RxR-CE-v0": {"task": "rxr-ce", "waypoints": False, "source": "data"},
    "SpatialNav/RxR-CE-Waypoint-v0": {"task": "rxr-ce", "waypoints": True, "source": "data"},
}


def env_id(task: str, source: str) -> str:
    """The id that runs ``task`` from ``source``."""
    for name, kwargs in ENV_IDS.items():
        if kwargs == {"task": task, "source": source}:
            return name
    raise _core.SpatialNavError(f"no env id runs task {task!r} from {source!r}")


def env_kwargs(name: str) -> dict:
    """The keyword arguments of a discrete id; an unknown id is an error that lists the known
    ones (a continuous id says so)."""
    if name in CONTINUOUS_ENV_IDS:
        raise _core.SpatialNavError(f"{name} is a continuous env: this command runs the discrete ones")
    if name not in ENV_IDS:
        known = ", ".join([*ENV_IDS, *CONTINUOUS_ENV_IDS])
        raise _core.SpatialNavError(f"unknown env {name!r}: expected one of {known}")
    return dict(ENV_IDS[name])


def register_envs() -> None:
    """Registers every id (again, if already registered: re-importing must not fail)."""
    families = [
        (ENV_IDS, "spatialnav.discrete_env:DiscreteNavEnv", "spatialnav.vector_env:DiscreteNavVectorEnv"),
        (
            CONTINUOUS_ENV_IDS,
            "spatialnav.continuous_env:ContinuousNavEnv",
            "spatialnav.vector_env:ContinuousNavVectorEnv",
        ),
    ]
    for ids, entry_point, vector_entry_point in families:
        for name, kwargs in ids.items():
            gym.register(
                id=name,
                entry_point=entry_point,
                vector_entry_point=vector_entry_point,
                kwargs=dict(kwargs),
                disable_env_checker=False,
            )
