"""A trained stable-baselines3 actor as a ``.npz`` weights file
(`slungload.controllers.mlp`), which ``kind = "policy"`` flies with NumPy alone.

The arrays copied are those of the actor's deterministic action (what ``predict(...,
deterministic=True)`` computes): PPO's ``mlp_extractor.policy_net`` then ``action_net``,
clipped to the action box; SAC's ``latent_pi`` then ``mu``, squashed by tanh onto the box;
with ``VecNormalize``'s observation mean and variance when the training normalised them.
torch is imported only when called.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slungload.controllers.mlp import save_mlp_policy

__all__ = ["actor_layers", "export_policy"]


def actor_layers(model: Any) -> tuple[list[tuple[np.ndarray, np.ndarray]], str, str]:
    """The deterministic actor of a PPO or SAC model as arrays (module docstring).

    Parameters
    ----------
    model : stable_baselines3.PPO or stable_baselines3.SAC
        With an ``MlpPolicy`` on a flat observation.

    Returns
    -------
    tuple
        ``(layers, activation, output)`` as `slungload.controllers.mlp.MLPPolicy` takes them.

    Raises
    ------
    ValueError
        A policy this format cannot hold (another activation, a non-flat feature extractor,
        state-dependent exploration).
    """
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = model.policy
    if isinstance(model, PPO):
        modules, output = [*policy.mlp_extractor.policy_net, policy.action_net], "clip"
        extractor = policy.pi_features_extractor
    elif isinstance(model, SAC):
        modules, output = [*policy.actor.latent_pi, policy.actor.mu], "tanh"
        extractor = policy.actor.features_extractor
    else:
        raise ValueError(f"export takes a PPO or SAC model, got {type(model).__name__}")
    if not isinstance(extractor, FlattenExtractor):
        raise ValueError(f"export needs the flat observation's FlattenExtractor, got {type(extractor).__name__}")
    if getattr(model, "use_sde", False):
        raise ValueError("export: a policy with state-dependent exploration (use_sde) is not a plain MLP")
    kinds = {type(m) for m in modules if not isinstance(m, torch.nn.Linear)}
    names = {torch.nn.Tanh: "tanh", torch.nn.ReLU: "relu"}
    if len(kinds) > 1 or not kinds <= set(names):
        raise ValueError(f"export: the hidden layers' activation must be one of Tanh, ReLU, got "
                         f"{sorted(k.__name__ for k in kinds)}")
    activation = names[next(iter(kinds))] if kinds else "tanh"
    layers = [(m.weight.detach().cpu().numpy().astype(float), m.bias.detach().cpu().numpy().astype(float))
              for m in modules if isinstance(m, torch.nn.Linear)]
    return layers, activation, output


def export_policy(model: Any, path: str | Path, observation_names: Sequence[str], normalize: Any = None) -> Path:
    """Write `model`'s actor as a weights file (module docstring).

    Parameters
    ----------
    model : stable_baselines3.PPO or stable_baselines3.SAC
        The trained model; its action space is the policy's action box.
    path : str or pathlib.Path
        The ``.npz`` file.
    observation_names : sequence of str
        The observation layout it was trained on (`slungload.controllers.observation.PolicyObservation.names`).
    normalize : stable_baselines3.common.vec_env.VecNormalize, optional
        The training's normalisation, whose observation statistics the file holds (when it
        normalised observations).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    layers, activation, output = actor_layers(model)
    stats: dict[str, Any] = {}
    if normalize is not None and normalize.norm_obs:
        stats = {"obs_mean": normalize.obs_rms.mean, "obs_var": normalize.obs_rms.var,
                 "obs_epsilon": float(normalize.epsilon), "obs_clip": float(normalize.clip_obs)}
    space = model.action_space
    return save_mlp_policy(path, layers, activation=activation, observation_names=observation_names,
                           action_low=space.low, action_high=space.high, output=output, **stats)
