"""`kind = "none"`: measurements passed through, rates by finite difference.

This is what a controller sees without a filter. A missing channel holds its last
valid reading; a rate is the difference over the time since the previous valid
reading of its channel, and holds its last value while the channel is missing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from slungload.errors import ConfigError
from slungload.estimation.base import Estimate, Estimator, check_inputs
from slungload.estimation.registry import EstimatorContext, register_estimator
from slungload.plant.params import HUMMINGBIRD, PlantParams
from slungload.plant.sensors import Observation, SensorNoise

_CHANNELS = ("quad_position_m", "quad_velocity_mps", "load_position_m", "swing_rad")


@dataclass(frozen=True)
class PassThroughOptions:
    """Options of `PassThroughEstimator`: it has none (kind "none" takes no keys); the
    class keeps its constructor the one every estimator has."""


class PassThroughEstimator(Estimator):
    """Last valid measurement of each channel; load velocity and swing rate by finite difference.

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

    name = "none"

    def __init__(self, model: PlantParams = HUMMINGBIRD, control_dt_s: float = 0.02,
                 noise: SensorNoise = SensorNoise(), options: PassThroughOptions = PassThroughOptions()) -> None:
        if not control_dt_s > 0:
            raise ValueError(f"control_dt_s must be positive, got {control_dt_s!r}")
        self.model, self.noise, self.options = model, noise, options
        self.dt_s = float(control_dt_s)
        self.reset()

    def reset(self) -> None:
        """Forget every reading; the next `update` starts a new episode."""
        self._value: dict[str, np.ndarray] = {}
        self._t_valid: dict[str, float] = {}
        self._rate = {"load_position_m": np.zeros(3), "swing_rad": np.zeros(2)}

    def update(self, observation: Observation, command: np.ndarray) -> Estimate:
        """The latest readings and their finite-difference rates.

        Parameters
        ----------
        observation : Observation
            This step's sensor readings (NaN: missing).
        command : numpy.ndarray
            The command (3,) m/s^2 applied since the previous observation (checked, unused).

        Returns
        -------
        Estimate
            The estimate; its swing covariance is NaN (unknown).
        """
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
    return PassThroughEstimator(context.model, context.control_dt_s, context.noise)


register_estimator("none", _make_none)
