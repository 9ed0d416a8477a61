"""`kind = "none"`: measurements passed through, rates by finite difference.

This is what a controller sees without a filter. A missing channel holds its last
valid reading; a rate is the difference over the time since the previous valid
reading of its channel, and holds its last value while the channel is missing.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from slungload.errors import ConfigError
from slungload.estimation.base import Estimate, Estimator, check_inputs
from slungload.estimation.registry import EstimatorContext, register_estimator
from slungload.plant.sensors import Observation

_CHANNELS = ("quad_position_m", "quad_velocity_mps", "load_position_m", "swing_rad")


class PassThroughEstimator(Estimator):
    """Last valid measurement of each channel; load velocity and swing rate by finite difference."""

    name = "none"

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._value: dict[str, np.ndarray] = {}
        self._t_valid: dict[str, float] = {}
        self._rate = {"load_position_m": np.zeros(3), "swing_rad": np.zeros(2)}

    def update(self, observation: Observation, command: np.ndarray) -> Estimate:
        check_inputs(observation, command)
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


def _make_none(options: Mapping[str, Any], context: EstimatorContext) -> PassThroughEstimator:
    if options:
        raise ConfigError(f"[estimator] kind 'none' takes no options, got {sorted(options)[0]!r}")
    return PassThroughEstimator()


register_estimator("none", _make_none)
