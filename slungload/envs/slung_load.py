"""`SlungLoadEnv`: a scenario as a Gymnasium environment (docs/conventions.md, "Policies and
the Gymnasium environment").

Each step is one control step of the scenario's closed loop (`slungload.closed_loop.ClosedLoop`,
the loop `slungload.simulate` and `slungload run` fly): the agent's action goes through a
`slungload.controllers.PolicyController` (the acceleration command, or a residual on a base
controller), the plant holds the command for ``control_dt_s``, and the scenario's estimator
turns the sensors' reading into the next observation, so sensor noise, latency, dropouts
and filters all apply.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from slungload.closed_loop import ClosedLoop
from slungload.config import from_mapping
from slungload.constraints import Checked, nonnegative
from slungload.controllers.lspi import LSPITrackerOptions, tracking_reward
from slungload.controllers.observation import ObservationOptions, check_identification
from slungload.controllers.policy import PolicyController, policy_options
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.studies.scenario import Scenario, load_scenario, scenario_from_dict

__all__ = ["RewardOptions", "SlungLoadEnv"]


@dataclass(frozen=True)
class RewardOptions(Checked):
    """Weights of the reward, the LSPI tracker's per axis summed over x, y and z
    (`slungload.controllers.lspi.tracking_reward`, defaults those of `LSPITrackerOptions`)::

        r = -sum_i (c_e e_i^2 + c_a swing_i^2 + c_u u_i^2)

    with ``e = p_ref - p_L`` and the swing from the estimate after the action was held, and
    ``u`` the action in m/s^2 (the residual with a base, else the command).
    ``error_weight`` c_e (1/m^2), ``swing_weight`` c_a (1/rad^2), ``action_weight`` c_u
    (s^4/m^2). ``divergence_penalty`` is subtracted on the step the plant diverges:
    every reward is at most zero, so without it ending the episode early would pay; 100
    is above what a whole episode of tracking 10 cm off costs (c_e 0.01 per step, 2,000
    steps in 40 s at 50 Hz: 20).
    """

    error_weight: Annotated[float, nonnegative()] = LSPITrackerOptions.error_weight
    swing_weight: Annotated[float, nonnegative()] = LSPITrackerOptions.swing_weight
    action_weight: Annotated[float, nonnegative()] = LSPITrackerOptions.action_weight
    divergence_penalty: Annotated[float, nonnegative()] = 100.0


class SlungLoadEnv(gym.Env[np.ndarray, np.ndarray]):
    """A scenario's episode as a Gymnasium environment (``"slungload/SlungLoad-v0"``).

    Parameters
    ----------
    scenario : str, pathlib.Path or Scenario
        A shipped scenario's name, a scenario file, or a `Scenario`.
    render_mode : None
        No rendering (the trace row in ``info`` holds every step).
    base : str
        ``"none"``: the action is the world-frame acceleration command. A controller kind
        (``"pd"``, ``"lqr"``, ...): the action is a residual added to that controller's
        command (`slungload.controllers.PolicyOptions`).
    base_options : dict, optional
        The base's options; default: the scenario's ``[controller]`` options when it is of
        the base's kind, else the kind's defaults.
    max_accel_mps2, residual_limit_mps2 : float
        Bound of each axis of the command without a base, of the residual with one (m/s^2).
    normalize_action : bool
        True: the action space is ``[-1, 1]^3``, scaled by the bound; false: the bound in m/s^2.
    error_weight, swing_weight, action_weight, divergence_penalty : float
        The reward (`RewardOptions`).
    randomize : bool or dict
        True: draw the ``[plant]`` values of the scenario's ``[randomize]`` table (if any)
        per episode; false: fly ``[plant]`` as given; a table ``{key: [low, high]}`` in
        place of the scenario's.
    observation : dict or ObservationOptions, optional
        What the agent observes (`slungload.controllers.observation.ObservationOptions`,
        the keys of a policy's ``observation`` table); default the 25 entries.

    Notes
    -----
    Observation: the vector of the controller's `PolicyObservation` (``names``; by default
    the (25,) `slungload.controllers.observation.OBSERVATION_NAMES`, the estimate and the
    reference at the same time), in a float64 Box of its ``bounds``: the one a
    ``kind = "policy"`` controller with the same observation options builds in a study.
    ``terminated`` when the plant diverges (the observation then repeats the last one), ``truncated`` after
    ``duration_s``. ``info`` at `reset`: ``seed`` (the episode's) and ``plant`` (the values
    drawn); at `step`: ``trace`` (the step's trace row, `slungload.closed_loop.TRACE_COLUMNS`)
    and ``reward_axes`` (x, y, z), and on the last step ``metrics`` (``metrics.json``).

    ``reset(seed=s)`` flies the episode `slungload run` flies with ``--seed s`` (the same
    streams of `slungload.closed_loop.episode_seeds`); the ``[randomize]`` draws come from
    the environment's generator ``np_random``, seeded by it. ``reset()`` without a seed
    draws the episode's seed from ``np_random``.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012  # typed as in gymnasium.Env, so not a ClassVar

    def __init__(self, scenario: str | Path | Scenario = "line", *, render_mode: str | None = None,
                 base: str = "none", base_options: Mapping[str, Any] | None = None, max_accel_mps2: float = 15.0,
                 residual_limit_mps2: float = 1.0, normalize_action: bool = True,
                 error_weight: float = RewardOptions.error_weight, swing_weight: float = RewardOptions.swing_weight,
                 action_weight: float = RewardOptions.action_weight,
                 divergence_penalty: float = RewardOptions.divergence_penalty,
                 randomize: bool | Mapping[str, Any] = True,
                 observation: Mapping[str, Any] | ObservationOptions | None = None) -> None:
        if render_mode is not None:
            raise ConfigError(f"[env] render_mode: SlungLoadEnv does not render, got {render_mode!r}")
        self.render_mode = render_mode
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if isinstance(randomize, Mapping):
            self.scenario = scenario_from_dict({**self.scenario.to_dict(), "randomize": dict(randomize)})
        elif not isinstance(randomize, bool):
            raise ConfigError(f"[env] randomize must be true, false or a table of [low, high], got {randomize!r}")
        elif not randomize:
            self.scenario = self.scenario.replace(randomize={})
        if base_options is None:
            base_options = self.scenario.controller_table() if base == self.scenario.controller_kind else {}
        self.options = policy_options({"base": base, "base_options": dict(base_options) if base != "none" else {},
                                       "max_accel_mps2": max_accel_mps2, "residual_limit_mps2": residual_limit_mps2,
                                       "normalize_action": normalize_action,
                                       "observation": ObservationOptions() if observation is None else observation},
                                      "env")
        self.reward_options = from_mapping(RewardOptions, {
            "error_weight": error_weight, "swing_weight": swing_weight, "action_weight": action_weight,
            "divergence_penalty": divergence_penalty}, "env")
        s = self.scenario
        self.reference = s.reference()
        self.estimator = s.build_estimator()
        check_identification(self.options.observation, tuple(self.estimator.identifies), "env", s.estimator_kind)
        self.controller = PolicyController(s.model, s.control_dt_s, self.options, policy=self._agent_action)
        limit = self.controller.action_limit
        self.action_space = spaces.Box(-limit, limit, shape=(3,), dtype=np.float64)
        bounds = self.controller.observation.bounds
        self.observation_space = spaces.Box(-bounds, bounds, dtype=np.float64)
        self.loop: ClosedLoop | None = None
        """The episode's closed loop (None before the first `reset`)."""
        self._action = np.zeros(3)
        self._estimate: Estimate | None = None
        self._observation = np.zeros(len(bounds))

    def _agent_action(self, observation: np.ndarray) -> np.ndarray:
        return self._action

    def _observe(self) -> np.ndarray:
        assert self.loop is not None and self._estimate is not None
        self._observation = self.controller.observation.vector(self.loop.plant.t, self._estimate, self.reference)
        return self._observation.copy()

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode.

        Parameters
        ----------
        seed : int, optional
            Seeds the episode (as ``slungload run --seed``) and the environment's generator.
        options : dict, optional
            Not used (Gymnasium's signature).

        Returns
        -------
        tuple
            The first observation and ``info`` (``seed``, ``plant``).
        """
        super().reset(seed=seed)
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31))
        s = self.scenario
        params = s.draw_plant(self.np_random)
        plant = s.replace(plant=params).build_plant()
        self.loop = ClosedLoop(plant, self.estimator, self.controller, self.reference, duration_s=s.duration_s,
                               seed=episode_seed, settle_s=s.settle_s)
        self.loop.reset()
        self._estimate = self.loop.estimate()
        drawn = {key: getattr(params, key) for key in sorted(s.randomize)}
        return self._observe(), {"seed": episode_seed, "plant": drawn}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold an action for one control step.

        Parameters
        ----------
        action : numpy.ndarray
            3 numbers in the action space.

        Returns
        -------
        tuple
            ``(observation, reward, terminated, truncated, info)`` (class docstring).
        """
        loop = self.loop
        if loop is None or self._estimate is None:
            raise RuntimeError("SlungLoadEnv.step called before reset")
        if loop.done:
            raise RuntimeError("SlungLoadEnv.step called after the episode ended; call reset")
        self._action = action
        loop.advance(self._estimate)
        info: dict[str, Any] = {"trace": loop.last_row()}
        terminated = bool(loop.plant.diverged)
        truncated = not terminated and loop.done
        if terminated:
            observation = self._observation.copy()
        else:
            self._estimate = loop.estimate()
            observation = self._observe()
        estimate = self._estimate
        w = self.reward_options
        error = self.reference.sample(loop.plant.t).pos - estimate.load_position_m
        axes = tracking_reward(error, estimate.swing_rad, self.controller.action_mps2, error_weight=w.error_weight,
                               swing_weight=w.swing_weight, action_weight=w.action_weight)
        reward = float(np.sum(axes)) - (w.divergence_penalty if terminated else 0.0)
        info["reward_axes"] = axes
        if loop.done:
            info["metrics"] = loop.result().metrics
        return observation, reward, terminated, truncated, info
