"""The Gymnasium ids of spatialnav (Gymnasium 1.x: registered with ``gym.register`` on import)."""

from __future__ import annotations

import gymnasium as gym

#: id → keyword arguments of the env classes.
ENV_IDS = {
    "SpatialNav/R2R-v0": {"task": "r2r"},
    "SpatialNav/REVERIE-v0": {"task": "reverie"},
    # The embedded default: procedural houses generated in memory, no download.
    "SpatialNav/Synthetic-R2R-v0": {"task": "r2r", "split": "builtin"},
    "SpatialNav/Synthetic-REVERIE-v0": {"task": "reverie", "split": "builtin"},
}

#: The split name that selects the built-in procedural houses instead of files.
BUILTIN_SPLIT = "builtin"


def register_envs() -> None:
    """Registers every id (again, if already registered: re-importing must not fail)."""
    for env_id, kwargs in ENV_IDS.items():
        gym.register(
            id=env_id,
            entry_point="spatialnav.discrete_env:DiscreteNavEnv",
            vector_entry_point="spatialnav.vector_env:DiscreteNavVectorEnv",
            kwargs=dict(kwargs),
            disable_env_checker=False,
        )
