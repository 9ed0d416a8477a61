"""The estimator interface and what it produces."""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from slungload.plant.sensors import Observation


@dataclass(frozen=True)
class Estimate:
    """State estimate at ``t_s`` that controllers act on (world frame, SI).

    Attributes: ``quad_position_m``, ``quad_velocity_mps``, ``load_position_m``,
    ``load_velocity_mps`` (3,) each; ``swing_rad`` and ``swing_rate_radps`` (2,), the
    swing angles about x and y and their rates; ``swing_cov`` (2, 2), covariance of the
    swing-angle estimate in rad^2 (NaN where the estimator has none).
    """

    t_s: float
    quad_position_m: np.ndarray
    quad_velocity_mps: np.ndarray
    load_position_m: np.ndarray
    load_velocity_mps: np.ndarray
    swing_rad: np.ndarray
    swing_rate_radps: np.ndarray
    swing_cov: np.ndarray


class Estimator(abc.ABC):
    """Turns each `Observation` (and the command applied before it) into an `Estimate`.

    A NaN channel in an observation means "missing" (predict only); an infinite value,
    or a non-finite command, is refused with `ValueError`.
    """

    name: str = "estimator"

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget everything; the next `update` starts a new episode."""

    @abc.abstractmethod
    def update(self, observation: Observation, command: np.ndarray) -> Estimate:
        """The estimate after `observation`; `command` (3,) m/s^2 is the acceleration
        command applied since the previous observation (zeros at the first one)."""


def check_inputs(observation: Observation, command: np.ndarray) -> np.ndarray:
    """Validate an estimator's inputs; returns the command as a float (3,) array."""
    cmd = np.asarray(command, dtype=float)
    if cmd.shape != (3,):
        raise ValueError(f"command must have shape (3,), got {cmd.shape}")
    if not np.all(np.isfinite(cmd)):
        raise ValueError(f"command must be finite, got {cmd.tolist()}")
    channels = ("quad_position_m", "quad_velocity_mps", "load_position_m", "swing_rad")
    if np.isinf(np.concatenate([getattr(observation, name) for name in channels])).any():
        bad = next(name for name in channels if np.any(np.isinf(getattr(observation, name))))
        raise ValueError(f"observation.{bad} is infinite")
    return cmd
