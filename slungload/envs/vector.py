"""`SlungLoadVectorEnv`: `n` episodes of a scenario stepped in one call, the
``vector_entry_point`` of ``"slungload/SlungLoad-v0"`` (docs/conventions.md, "Policies and
the Gymnasium environment").

Its slots are those of an `slungload.envs.EpisodeBatch`: with the compiled closed loop
(`slungload.compiled_loop.LoopBatch`) one call of the compiled step flies every plant, and
with no base or a ``pd`` base one set of NumPy operations computes every command, so that
a step of 64 environments costs far less than 64 steps of `SlungLoadEnv`. Sub-environment
``i`` flies the numbers a `SlungLoadEnv` with the same keywords flies when reset with the
same seed (tests/test_envs.py).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from slungload.controllers.observation import ObservationOptions
from slungload.envs.episodes import EpisodeBatch, RewardOptions
from slungload.envs.slung_load import env_setup, spaces_of
from slungload.errors import ConfigError
from slungload.studies.scenario import Scenario

__all__ = ["SlungLoadVectorEnv"]


class SlungLoadVectorEnv(VectorEnv):
    """`num_envs` `SlungLoadEnv` episodes stepped together (module docstring).

    Parameters
    ----------
    num_envs : int
        Sub-environments, >= 1.
    scenario, base, base_options, max_accel_mps2, residual_limit_mps2, normalize_action,
    error_weight, swing_weight, action_weight, divergence_penalty, randomize, compiled_loop, observation
        As for `SlungLoadEnv`, the same for every sub-environment.
    autoreset_mode : str or gymnasium.vector.AutoresetMode
        Gymnasium's autoreset modes (``metadata["autoreset_mode"]``): ``"NextStep"``
        (default, as `gymnasium.vector.SyncVectorEnv`): the step after a sub-environment's
        episode ended resets it (its observation the first one, reward 0, neither flag);
        ``"SameStep"``: the step that ends it resets it, the last observation and ``info``
        in ``info["final_obs"]`` and ``info["final_info"]``; ``"Disabled"``: the caller
        resets ended ones with ``reset(options={"reset_mask": mask})``.
    render_mode : None
        No frames (render a `SlungLoadEnv`).

    Notes
    -----
    ``reset(seed=s)`` seeds sub-environment ``i`` with ``s + i`` (a list gives each its
    own); a reset without a seed continues each one's generator. ``infos`` follow
    Gymnasium's vector convention (a key's array, and ``_key`` marking the
    sub-environments that have it): at a reset ``seed`` and ``plant``, and ``metrics``
    (``metrics.json``) on the step an episode ends; the per-step trace row of
    `SlungLoadEnv` is left out (it would cost a Python dict per sub-environment and step).
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012  # typed as in gymnasium.vector.VectorEnv

    def __init__(self, num_envs: int, scenario: str | Path | Scenario = "line", *, base: str = "none",
                 base_options: Mapping[str, Any] | None = None, max_accel_mps2: float = 15.0,
                 residual_limit_mps2: float = 1.0, normalize_action: bool = True,
                 error_weight: float = RewardOptions.error_weight, swing_weight: float = RewardOptions.swing_weight,
                 action_weight: float = RewardOptions.action_weight,
                 divergence_penalty: float = RewardOptions.divergence_penalty,
                 randomize: bool | Mapping[str, Any] = True, compiled_loop: bool = True,
                 observation: Mapping[str, Any] | ObservationOptions | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 render_mode: str | None = None) -> None:
        if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
            raise ConfigError(f"[env] num_envs must be a whole number >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ConfigError(f"[env] render_mode: SlungLoadVectorEnv does not render (render a SlungLoadEnv), "
                              f"got {render_mode!r}")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ConfigError(f"[env] autoreset_mode must be one of "
                              f"{', '.join(repr(m.value) for m in AutoresetMode)}, got {autoreset_mode!r}") from None
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        self.num_envs = num_envs
        self.scenario, self.options, self.reward_options = env_setup(
            scenario, base=base, base_options=base_options, max_accel_mps2=max_accel_mps2,
            residual_limit_mps2=residual_limit_mps2, normalize_action=normalize_action, error_weight=error_weight,
            swing_weight=swing_weight, action_weight=action_weight, divergence_penalty=divergence_penalty,
            randomize=randomize, observation=observation)
        self.episodes = EpisodeBatch(self.scenario, self.options, self.reward_options, num_envs,
                                     compiled=compiled_loop)
        """The sub-environments' slots (`EpisodeBatch`)."""
        controller = self.episodes.controllers[0]
        self.single_action_space, self.single_observation_space = spaces_of(controller.action_limit,
                                                                            controller.observation.bounds)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._generators: list[np.random.Generator | None] = [None] * num_envs
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._observations = np.zeros((num_envs, self.episodes.observation_size), dtype=np.float32)

    def _reset_slot(self, slot: int, seed: int | None) -> tuple[np.ndarray, dict[str, Any]]:
        # The generator as gymnasium.Env.reset keeps it: replaced when seeded, made once otherwise.
        if seed is not None or self._generators[slot] is None:
            self._generators[slot], _ = seeding.np_random(seed)
        generator = self._generators[slot]
        assert generator is not None
        return self.episodes.reset(slot, generator, seed)

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode in every sub-environment (or those of ``options["reset_mask"]``).

        Parameters
        ----------
        seed : int, list or None
            ``s``: sub-environment ``i`` gets ``s + i``; a list: one seed (or None) each.
        options : dict, optional
            ``reset_mask``: (num_envs,) bool, the sub-environments to reset.

        Returns
        -------
        tuple
            The observations (num_envs, 25) float32 and the ``infos``.
        """
        n = self.num_envs
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"reset needs {n} seeds (one a sub-environment), got {len(seeds)}")
        mask = np.ones(n, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (n,):
                raise ValueError(f"reset_mask must have shape ({n},), got {mask.shape}")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask).tolist():
            self._observations[i], info = self._reset_slot(i, seeds[i])
            infos = self._add_info(infos, info, i)
        self._autoreset[mask] = False
        return self._observations.copy(), infos

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Hold each sub-environment's action for one control step.

        Parameters
        ----------
        actions : numpy.ndarray
            (num_envs, 3) in the action space.

        Returns
        -------
        tuple
            ``(observations, rewards, terminations, truncations, infos)``, batched (class docstring).
        """
        n = self.num_envs
        a = np.asarray(actions, dtype=float)
        if a.shape != (n, 3):
            raise ValueError(f"actions must have shape ({n}, 3), got {a.shape}")
        rewards = np.zeros(n)
        terminations = np.zeros(n, dtype=bool)
        truncations = np.zeros(n, dtype=bool)
        infos: dict[str, Any] = {}
        resetting = self._autoreset if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(n, dtype=bool)
        stepping: np.ndarray | slice = slice(None) if not resetting.any() else np.flatnonzero(~resetting)
        result = self.episodes.step(stepping, a[stepping])
        self._observations[stepping] = result.observation
        rewards[stepping] = result.reward
        terminations[stepping] = result.terminated
        truncations[stepping] = result.truncated
        stepped = np.arange(n)[stepping]
        for j in np.flatnonzero(result.terminated | result.truncated).tolist():
            i = int(stepped[j])
            info = {"metrics": self.episodes.metrics(i)}
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
                infos = self._add_info(infos, {"final_obs": self._observations[i].copy(), "final_info": info}, i)
                self._observations[i], info = self._reset_slot(i, None)
            infos = self._add_info(infos, info, i)
        for i in np.flatnonzero(resetting).tolist():
            self._observations[i], info = self._reset_slot(i, None)
            infos = self._add_info(infos, info, i)
        self._autoreset = terminations | truncations
        return self._observations.copy(), rewards, terminations, truncations, infos
