"""`kind = "finite-difference"` (alias ``"none"``): measurements passed through, rates by finite difference.

This is what a controller sees without a filter; the alias ``"none"`` (no filter) is
the name scenarios used first and the default of ``[estimator] kind``. A missing channel holds its last
valid reading; a rate is the difference over the time since the previous valid
reading of its channel, and holds its last value while the channel is missing.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from slungload.constraints import Checked
from slungload.errors import ConfigError
from slungload.estimation.base import Estimate, EstimatorBase, check_state
from slungload.estimation.registry import EstimatorKind, register_estimator
from slungload.plant.params import HUMMINGBIRD, PlantParams
from slungload.plant.sensors import Observation, SensorNoise

__all__ = [
    "PassThroughOptions",
    "PassThroughEstimator",
]

_CHANNELS = ("quad_position_m", "quad_velocity_mps", "load_position_m", "swing_rad")
_SIZES = {"quad_position_m": 3, "quad_velocity_mps": 3, "load_position_m": 3, "swing_rad": 2}


@dataclass(frozen=True)
class PassThroughOptions(Checked):
    """Options of `PassThroughEstimator`: it has none (kind "finite-difference" takes no
    keys); the class keeps its constructor the one every estimator has."""


class PassThroughEstimator(EstimatorBase):
    """Last valid measurement of each channel; load velocity and swing rate by finite difference.

    The state vector (`state_names`): per channel of the `Observation` (vehicle position,
    vehicle velocity, load position, swing) ``has_<channel>`` (1 once a valid reading
    arrived, else 0), its last valid reading ``last_<channel>_<i>`` and that reading's
    time ``t_<channel>`` (s); then the finite-difference rates ``rate_load_position_m_<i>``
    (m/s) and ``rate_swing_rad_<i>`` (rad/s).

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (unused: nothing is modelled).
    control_dt_s : float
        The control period (s), > 0 (unused: rates use the observations' time stamps).
    noise : SensorNoise
        The sensor noise (unused: nothing is filtered).
    options : PassThroughOptions
        None to give.
    """

    name = "finite-difference"

    def __init__(self, model: PlantParams = HUMMINGBIRD, control_dt_s: float = 0.02,
                 noise: SensorNoise = SensorNoise(), options: PassThroughOptions = PassThroughOptions()) -> None:
        super().__init__(model, control_dt_s, noise, options)
        self._forget()

    def reset(self, rng: np.random.Generator) -> None:
        """Forget every reading; the next `update` starts a new episode.

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused: nothing is drawn.
        """
        self._forget()

    def _forget(self) -> None:
        self._value: dict[str, np.ndarray] = {}
        self._t_valid: dict[str, float] = {}
        self._rate = {"load_position_m": np.zeros(3), "swing_rad": np.zeros(2)}

    @property
    def state_names(self) -> tuple[str, ...]:
        """The names of the state vector (see the class docstring)."""
        names = []
        for name in _CHANNELS:
            names += [f"has_{name}"] + [f"last_{name}_{i}" for i in range(_SIZES[name])] + [f"t_{name}"]
        for name in self._rate:
            names += [f"rate_{name}_{i}" for i in range(_SIZES[name])]
        return tuple(names)

    def get_state(self) -> np.ndarray:
        """The state laid out as `state_names` (zeros for a channel never read)."""
        parts = []
        for name in _CHANNELS:
            known = name in self._value
            parts += [[float(known)], self._value[name] if known else np.zeros(_SIZES[name]),
                      [self._t_valid[name] if known else 0.0]]
        parts += [self._rate[name] for name in self._rate]
        return np.concatenate([np.asarray(part, dtype=float) for part in parts])

    def set_state(self, state: np.ndarray) -> None:
        """Replace the state by `state`, laid out as `get_state` returns it."""
        values = check_state(self, state)
        self._forget()
        offset = 0
        for name in _CHANNELS:
            size = _SIZES[name]
            if values[offset]:
                self._value[name] = values[offset + 1:offset + 1 + size].copy()
                self._t_valid[name] = float(values[offset + 1 + size])
            offset += size + 2
        for name in self._rate:
            self._rate[name] = values[offset:offset + _SIZES[name]].copy()
            offset += _SIZES[name]

    def update_checked(self, observation: Observation, command: np.ndarray) -> Estimate:
        """The latest readings and their finite-difference rates; the command is unused and
        the swing covariance NaN (unknown) (`EstimatorBase.update_checked`)."""
        for name in _CHANNELS:
            reading = np.asarray(getattr(observation, name), dtype=float)
            if np.any(np.isnan(reading)):
                if name not in self._value:
                    raise ValueError(f"observation.{name} is missing and no earlier reading exists")
                continue
            if name in self._rate and name in self._value:
                self._rate[name] = (reading - self._value[name]) / (observation.t_s - self._t_valid[name])
            self._value[name] = reading
            self._t_valid[name] = observation.t_s
        return Estimate(
            t_s=observation.t_s,
            quad_position_m=self._value["quad_position_m"],
            quad_velocity_mps=self._value["quad_velocity_mps"],
            load_position_m=self._value["load_position_m"],
            load_velocity_mps=self._rate["load_position_m"],
            swing_rad=self._value["swing_rad"],
            swing_rate_radps=self._rate["swing_rad"],
            swing_cov=np.full((2, 2), np.nan),
        )


def _options(table: Mapping[str, Any], where: str) -> PassThroughOptions:
    if table:
        raise ConfigError(f"[{where}] kind 'finite-difference' (or 'none') takes no options, got {sorted(table)[0]!r}")
    return PassThroughOptions()


register_estimator("finite-difference", EstimatorKind(PassThroughEstimator, PassThroughOptions, _options),
                   aliases=("none",))
