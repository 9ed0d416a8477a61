"""`SlungLoadEnv`: a scenario as a Gymnasium environment (docs/conventions.md, "Policies and
the Gymnasium environment").

Each step is one control step of the scenario's closed loop (the loop `slungload.simulate`
and `slungload run` fly): the agent's action is mapped as by a
`slungload.controllers.PolicyController` (the acceleration command, or a residual on a base
controller), the plant holds the command for ``control_dt_s``, and the scenario's estimator
turns the sensors' reading into the next observation, so sensor noise, latency, dropouts
and filters all apply. The episode runs in an `slungload.envs.EpisodeBatch` of one slot:
through the compiled closed loop where it applies, else the per-step
`slungload.closed_loop.ClosedLoop`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from slungload.config import from_mapping
from slungload.controllers.observation import ObservationOptions
from slungload.controllers.policy import policy_options
from slungload.envs.episodes import EpisodeBatch, RewardOptions
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant.simulator import Plant
from slungload.studies.scenario import Scenario, load_scenario, scenario_from_dict

__all__ = ["RENDER_FPS", "RewardOptions", "SlungLoadEnv", "env_setup", "spaces_of"]

RENDER_FPS = 50
"""Frames a second of ``render_mode = "human"``: one frame a control step of the shipped
scenarios (50 Hz), so the window plays the flight in real time."""


def env_setup(scenario: str | Path | Scenario, *, base: str, base_options: Mapping[str, Any] | None,
              max_accel_mps2: float, residual_limit_mps2: float, normalize_action: bool, error_weight: float,
              swing_weight: float, action_weight: float, divergence_penalty: float,
              randomize: bool | Mapping[str, Any],
              observation: Mapping[str, Any] | ObservationOptions | None = None) -> tuple[Scenario, Any, RewardOptions]:
    """The scenario, `PolicyOptions` and `RewardOptions` of the environment's keywords
    (`SlungLoadEnv`'s parameters; `ConfigError` naming ``[env] key`` for a bad one).

    Returns
    -------
    tuple
        ``(scenario, policy_options, reward_options)``.
    """
    resolved = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if isinstance(randomize, Mapping):
        resolved = scenario_from_dict({**resolved.to_dict(), "randomize": dict(randomize)})
    elif not isinstance(randomize, bool):
        raise ConfigError(f"[env] randomize must be true, false or a table of [low, high], got {randomize!r}")
    elif not randomize:
        resolved = resolved.replace(randomize={})
    if base_options is None:
        base_options = resolved.controller_table() if base == resolved.controller_kind else {}
    options = policy_options({"base": base, "base_options": dict(base_options) if base != "none" else {},
                              "max_accel_mps2": max_accel_mps2, "residual_limit_mps2": residual_limit_mps2,
                              "normalize_action": normalize_action,
                              "observation": ObservationOptions() if observation is None else observation}, "env")
    reward = from_mapping(RewardOptions, {
        "error_weight": error_weight, "swing_weight": swing_weight, "action_weight": action_weight,
        "divergence_penalty": divergence_penalty}, "env")
    return resolved, options, reward


class SlungLoadEnv(gym.Env[np.ndarray, np.ndarray]):
    """A scenario's episode as a Gymnasium environment (``"slungload/SlungLoad-v0"``).

    Parameters
    ----------
    scenario : str, pathlib.Path or Scenario
        A shipped scenario's name, a scenario file, or a `Scenario`.
    render_mode : None, "rgb_array" or "human"
        ``"rgb_array"``: `render` returns a frame (`slungload.envs.render.SceneRenderer`: the
        vehicle, cable, load, load reference and the load's trail, side and top views);
        ``"human"``: every `reset` and `step` shows it in a window at `RENDER_FPS`. None:
        no frames (the trace row in ``info`` holds every step).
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
    compiled_loop : bool
        True (default): step through the compiled closed loop where it applies (the
        pass-through estimator and the stock sensors and wind, `slungload.compiled_loop.applies`;
        with no base or a ``pd`` base the command is computed without a Python controller
        call); elsewhere, and with false, the per-step `slungload.closed_loop.ClosedLoop`.
        Both fly the same numbers to rounding (tests/test_compiled_loop.py).

    Notes
    -----
    Observation: the vector of the controller's `PolicyObservation` (``names``; by default
    the (25,) `slungload.controllers.observation.OBSERVATION_NAMES`, the estimate and the
    reference at the same time), as float32 in a float32 Box of its ``bounds``: the one a
    ``kind = "policy"`` controller with the same observation options builds in a study.
    The action space is a float32 Box.
    ``terminated`` when the plant diverges (the observation then repeats the last one),
    ``truncated`` after ``duration_s``. ``info`` at `reset`: ``seed`` (the episode's) and
    ``plant`` (the values drawn); at `step`: ``trace`` (the step's trace row,
    `slungload.closed_loop.TRACE_COLUMNS`) and ``reward_axes`` (x, y, z), and on the last
    step ``metrics`` (``metrics.json``).

    ``reset(seed=s)`` flies the episode `slungload run` flies with ``--seed s`` (the same
    streams of `slungload.closed_loop.episode_seeds`); the ``[randomize]`` draws come from
    the environment's generator ``np_random``, seeded by it. ``reset()`` without a seed
    draws the episode's seed from ``np_random``.

    For many environments at once, `slungload.envs.SlungLoadVectorEnv` steps them in one
    call (``gymnasium.make_vec("slungload/SlungLoad-v0", num_envs=n)``).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": RENDER_FPS}  # noqa: RUF012  # typed as in gymnasium.Env, so not a ClassVar

    def __init__(self, scenario: str | Path | Scenario = "line", *, render_mode: str | None = None,
                 base: str = "none", base_options: Mapping[str, Any] | None = None, max_accel_mps2: float = 15.0,
                 residual_limit_mps2: float = 1.0, normalize_action: bool = True,
                 error_weight: float = RewardOptions.error_weight, swing_weight: float = RewardOptions.swing_weight,
                 action_weight: float = RewardOptions.action_weight,
                 divergence_penalty: float = RewardOptions.divergence_penalty,
                 randomize: bool | Mapping[str, Any] = True, compiled_loop: bool = True,
                 observation: Mapping[str, Any] | ObservationOptions | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"[env] render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        self.render_mode = render_mode
        self.scenario, self.options, self.reward_options = env_setup(
            scenario, base=base, base_options=base_options, max_accel_mps2=max_accel_mps2,
            residual_limit_mps2=residual_limit_mps2, normalize_action=normalize_action, error_weight=error_weight,
            swing_weight=swing_weight, action_weight=action_weight, divergence_penalty=divergence_penalty,
            randomize=randomize, observation=observation)
        self.episodes = EpisodeBatch(self.scenario, self.options, self.reward_options, 1, compiled=compiled_loop)
        """The episode's slot (`EpisodeBatch`)."""
        self.reference = self.episodes.reference
        self.controller = self.episodes.controllers[0]
        self.estimator = self.episodes.estimators[0]
        self.action_space, self.observation_space = spaces_of(self.controller.action_limit,
                                                              self.controller.observation.bounds)
        self._renderer: Any = None
        self._window: Any = None

    @property
    def plant(self) -> Plant:
        """The episode's plant, up to date (`EpisodeBatch.plant`)."""
        if not self.episodes.started[0]:
            raise RuntimeError("SlungLoadEnv.plant read before reset")
        return self.episodes.plant(0)

    @property
    def estimate(self) -> Estimate:
        """The float64 estimate the last observation was made from (`EpisodeBatch.estimate`)."""
        if not self.episodes.started[0]:
            raise RuntimeError("SlungLoadEnv.estimate read before reset")
        return self.episodes.estimate(0)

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
            The first observation (25,) float32 and ``info`` (``seed``, ``plant``).
        """
        super().reset(seed=seed)
        observation, info = self.episodes.reset(0, self.np_random, seed)
        if self.render_mode == "human":
            self.render()
        return observation, info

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
        episodes = self.episodes
        if not episodes.started[0]:
            raise RuntimeError("SlungLoadEnv.step called before reset")
        if episodes.over[0]:
            raise RuntimeError("SlungLoadEnv.step called after the episode ended; call reset")
        observation, reward, terminated, truncated, axes = episodes.step_one(0, action)
        info: dict[str, Any] = {"trace": episodes.row(0), "reward_axes": axes}
        if terminated or truncated:
            info["metrics"] = episodes.metrics(0)
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The current frame (``render_mode = "rgb_array"``), or show it (``"human"``).

        Returns
        -------
        numpy.ndarray or None
            (320, 640, 3) uint8 RGB with ``"rgb_array"``; None otherwise.
        """
        if self.render_mode is None:
            gym.logger.warn("SlungLoadEnv.render called without a render_mode (None); pass render_mode='rgb_array'")
            return None
        if not self.episodes.started[0]:
            raise RuntimeError("SlungLoadEnv.render called before reset")
        from slungload.envs import render  # matplotlib loads when a frame is first drawn

        episodes = self.episodes
        if self._renderer is None:
            self._renderer = render.SceneRenderer(episodes.reference_pos_m)
        k = int(episodes.steps[0])
        vehicle, load = episodes.true_positions(0)
        trail = episodes.trace(0)
        path = np.column_stack([trail["load_x"], trail["load_y"], trail["load_z"]]) if k else np.zeros((0, 3))
        frame = self._renderer.frame(k * episodes.dt_s, vehicle, load, episodes.reference_pos_m[k],
                                     np.vstack([path, load]))
        if self.render_mode == "human":
            self._window = render.show_frame(self._window, frame, self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        """Close the window of ``render_mode = "human"``, if one is open."""
        if self._window is not None:
            self._window.close()
            self._window = None


def spaces_of(action_limit: float, observation_bounds: np.ndarray) -> tuple[spaces.Box, spaces.Box]:
    """The environment's float32 action and observation spaces.

    Parameters
    ----------
    action_limit : float
        Each action entry lies in ``[-action_limit, action_limit]`` (`PolicyController.action_limit`).
    observation_bounds : numpy.ndarray
        Each observation entry lies in ``[-b, b]`` (`PolicyObservation.bounds`).

    Returns
    -------
    tuple of gymnasium.spaces.Box
        The action space (3,) and the observation space, float32.
    """
    bounds = np.asarray(observation_bounds, dtype=np.float32)
    return (spaces.Box(-action_limit, action_limit, shape=(3,), dtype=np.float32),
            spaces.Box(-bounds, bounds, dtype=np.float32))
