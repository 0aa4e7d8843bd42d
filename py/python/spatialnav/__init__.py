"""spatialnav: fast, offline vision-and-language navigation environments.

Importing the package registers the Gymnasium ids ``SpatialNav/R2R-v0`` and
``SpatialNav/REVERIE-v0``::

    import gymnasium as gym
    import spatialnav  # noqa: F401

    env = gym.make("SpatialNav/R2R-v0", split="val_unseen")
    venv = gym.make_vec("SpatialNav/R2R-v0", num_envs=64, vectorization_mode="vector_entry_point")
"""

from spatialnav import _core
from spatialnav._core import (
    InvalidActionError,
    LlmClient,
    SceneGraph,
    SpatialNavError,
    World,
    default_data_dir,
)
from spatialnav.discrete_env import DiscreteNavEnv
from spatialnav.registration import register_envs
from spatialnav.vector_env import DiscreteNavVectorEnv
from spatialnav.wrappers import NumericObservation, Vocabulary

__version__ = _core.__version__

__all__ = [
    "DiscreteNavEnv",
    "DiscreteNavVectorEnv",
    "InvalidActionError",
    "LlmClient",
    "NumericObservation",
    "SceneGraph",
    "SpatialNavError",
    "Vocabulary",
    "World",
    "default_data_dir",
    "register_envs",
]

register_envs()
