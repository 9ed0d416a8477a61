"""Gymnasium environments (the optional extra ``gym``: ``pip install "slungload[gym]"``).

Importing this subpackage registers ``"slungload/SlungLoad-v0"``: ``gymnasium.make`` builds a
`SlungLoadEnv` (``gymnasium.make("slungload/SlungLoad-v0", scenario="line", base="pd")``),
``gymnasium.make_vec`` a `SlungLoadVectorEnv`, its ``vector_entry_point``, which steps all
its sub-environments in one call (``gymnasium.make_vec("slungload/SlungLoad-v0", num_envs=64)``).
"""

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover -- depends on the installation
    raise ImportError('slungload.envs needs Gymnasium: pip install "slungload[gym]"') from exc

from slungload.envs.episodes import EpisodeBatch, RewardOptions, StepResult
from slungload.envs.slung_load import SlungLoadEnv
from slungload.envs.vector import SlungLoadVectorEnv

__all__ = ["ENV_ID", "EpisodeBatch", "RewardOptions", "SlungLoadEnv", "SlungLoadVectorEnv", "StepResult"]

ENV_ID = "slungload/SlungLoad-v0"
"""The Gymnasium id of `SlungLoadEnv` (and, vectorised, of `SlungLoadVectorEnv`)."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="slungload.envs.slung_load:SlungLoadEnv",
                       vector_entry_point="slungload.envs.vector:SlungLoadVectorEnv")
