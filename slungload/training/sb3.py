"""What `slungload train` needs of stable-baselines3 (the optional extra ``rl``): the
algorithm's class, its keywords checked against the class's signature, and the batched
environment as the library's ``VecEnv``.

Nothing here imports stable-baselines3 or torch until called, so that ``import
slungload.training`` and the test suite need neither.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

__all__ = ["INSTALL_HINT", "NOT_SETTABLE", "algorithm_class", "algorithm_keywords", "require_library",
           "sb3_vec_env"]

INSTALL_HINT = ('slungload train needs the optional extra "rl" (stable-baselines3 and torch): pip install torch '
                '--index-url https://download.pytorch.org/whl/cpu && pip install "slungload[rl]"')
"""The one line `slungload train` prints without the extra (the CPU build of torch first,
so that pip does not fetch the CUDA one)."""

NOT_SETTABLE = ("self", "policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model",
                "rollout_buffer_class", "rollout_buffer_kwargs", "replay_buffer_class", "replay_buffer_kwargs",
                "action_noise")
"""Keywords of the algorithm's class a train file may not set: the train file sets the
environment, seed and device itself, and the rest take Python objects."""

_ACTIVATIONS = ("tanh", "relu")


def require_library() -> None:
    """Import stable-baselines3 and torch, or raise the one-line `INSTALL_HINT`.

    Raises
    ------
    ValueError
        `INSTALL_HINT`, when either does not import.
    """
    try:
        import stable_baselines3  # noqa: F401  # only whether it imports
        import torch  # noqa: F401  # only whether it imports
    except ImportError:
        raise ValueError(INSTALL_HINT) from None


def algorithm_class(algorithm: str) -> Any:
    """stable-baselines3's class of `algorithm` (``"ppo"``, ``"sac"``)."""
    import stable_baselines3

    classes = {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC}
    if algorithm not in classes:
        raise ValueError(f"[train] algorithm must be one of {', '.join(classes)}, got {algorithm!r}")
    return classes[algorithm]


def algorithm_keywords(algorithm: str, hyperparameters: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The keywords of the train file's ``[hyperparameters]``, checked against the class's
    signature: a known name (not one of `NOT_SETTABLE`), a value of the default's type
    (a whole number where the default is one, a number where it is a float, true or false
    where it is a bool). ``policy_kwargs.activation_fn`` names ``"tanh"`` or ``"relu"``.

    Parameters
    ----------
    algorithm : str
        ``"ppo"`` or ``"sac"``.
    hyperparameters : Mapping
        The ``[hyperparameters]`` table.
    where : str
        The train file's name, first in messages.

    Returns
    -------
    dict
        Keywords for the class.

    Raises
    ------
    ValueError
        One line naming the keyword and the value.
    """
    cls = algorithm_class(algorithm)
    parameters = {name: p for name, p in inspect.signature(cls).parameters.items() if name not in NOT_SETTABLE}
    out: dict[str, Any] = {}
    for name, value in hyperparameters.items():
        if name not in parameters:
            raise ValueError(f"{where} [hyperparameters] {name!r} is not a keyword of stable-baselines3's "
                             f"{cls.__name__} (known: {', '.join(sorted(parameters))})")
        default = parameters[name].default
        ok = {bool: lambda v: isinstance(v, bool), int: lambda v: isinstance(v, int) and not isinstance(v, bool),
              float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)}.get(type(default))
        if ok is not None and not ok(value):
            raise ValueError(f"{where} [hyperparameters] {name} must be {type(default).__name__} as "
                             f"{cls.__name__}'s default {default!r}, got {value!r}")
        out[name] = float(value) if isinstance(default, float) else value
    if "policy_kwargs" in out:
        kwargs = out["policy_kwargs"]
        if not isinstance(kwargs, Mapping):
            raise ValueError(f"{where} [hyperparameters] policy_kwargs must be a table, got {kwargs!r}")
        kwargs = dict(kwargs)
        if "activation_fn" in kwargs:
            import torch

            name = kwargs["activation_fn"]
            if name not in _ACTIVATIONS:
                raise ValueError(f"{where} [hyperparameters.policy_kwargs] activation_fn must be one of "
                                 f"{', '.join(_ACTIVATIONS)}, got {name!r}")
            kwargs["activation_fn"] = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[name]
        out["policy_kwargs"] = kwargs
    return out


def sb3_vec_env(env: Any, next_seed: Callable[[], int]) -> Any:
    """`env` (a `slungload.envs.SlungLoadVectorEnv` with ``autoreset_mode = "Disabled"``) as
    stable-baselines3's ``VecEnv``.

    An ended episode is reset in the step that ends it, with the seed `next_seed` gives
    (so every training episode's seed is known: `slungload.training.train_file.episode_seed`),
    its last observation in ``info["terminal_observation"]``, ``info["episode"]`` its
    return and length, ``info["metrics"]`` its ``metrics.json``. The library's own
    ``seed()`` is not used: the seeds come from `next_seed`.

    Parameters
    ----------
    env : SlungLoadVectorEnv
        The environments.
    next_seed : callable
        ``next_seed() -> int``, the next episode's seed.

    Returns
    -------
    stable_baselines3.common.vec_env.VecEnv
    """
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    class SlungLoadSB3VecEnv(VecEnv):
        def __init__(self) -> None:
            super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
            self.returns = np.zeros(env.num_envs)
            self.lengths = np.zeros(env.num_envs, dtype=int)
            self.actions = np.zeros((env.num_envs, 3))

        def reset(self) -> np.ndarray:
            observations, _ = env.reset(seed=[next_seed() for _ in range(env.num_envs)])
            self.returns[:], self.lengths[:] = 0.0, 0
            self.reset_infos: list[dict[str, Any]] = [{} for _ in range(env.num_envs)]
            return observations

        def step_async(self, actions: np.ndarray) -> None:
            self.actions = np.asarray(actions, dtype=float)

        def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
            observations, rewards, terminated, truncated, _ = env.step(self.actions)
            self.returns += rewards
            self.lengths += 1
            done = terminated | truncated
            out: list[dict[str, Any]] = [{} for _ in range(env.num_envs)]
            if done.any():
                for i in np.flatnonzero(done).tolist():
                    out[i] = {"terminal_observation": observations[i].copy(),
                              "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                              "episode": {"r": float(self.returns[i]), "l": int(self.lengths[i]), "t": 0.0},
                              "metrics": env.episodes.metrics(i)}
                seeds = [next_seed() if d else None for d in done.tolist()]
                observations, _ = env.reset(seed=seeds, options={"reset_mask": done})
                self.returns[done], self.lengths[done] = 0.0, 0
            return observations, rewards.astype(np.float32), done, out

        def close(self) -> None:
            env.close()

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            return [getattr(env, attr_name, None) for _ in self._get_indices(indices)]

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            raise AttributeError(f"SlungLoadSB3VecEnv: attribute {attr_name!r} is not settable")

        def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
            raise AttributeError(f"SlungLoadSB3VecEnv: no per-environment method {method_name!r}")

        def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
            return [False for _ in self._get_indices(indices)]

    return SlungLoadSB3VecEnv()
