"""Gymnasium environments (the optional extra ``gym``: ``pip install "slungload[gym]"``).

Importing this subpackage registers ``"slungload/SlungLoad-v0"`` (`SlungLoadEnv`), so that
``gymnasium.make("slungload/SlungLoad-v0", scenario="line", base="pd")`` builds one.
"""

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover -- depends on the installation
    raise ImportError('slungload.envs needs Gymnasium: pip install "slungload[gym]"') from exc

from slungload.envs.slung_load import RewardOptions, SlungLoadEnv

__all__ = ["ENV_ID", "RewardOptions", "SlungLoadEnv"]

ENV_ID = "slungload/SlungLoad-v0"
"""The Gymnasium id of `SlungLoadEnv`."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="slungload.envs.slung_load:SlungLoadEnv")
