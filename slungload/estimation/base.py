"""The estimator interface; what it produces, `Estimate`, lives in `slungload.estimate`."""

from __future__ import annotations

import abc

import numpy as np

from slungload.estimate import Estimate
from slungload.plant.sensors import Observation

__all__ = ["Estimate", "Estimator", "check_inputs"]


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
        """The estimate after `observation`.

        Parameters
        ----------
        observation : Observation
            This step's sensor readings (NaN: missing).
        command : numpy.ndarray
            The acceleration command (3,) m/s^2 applied since the previous observation
            (zeros at the first one).

        Returns
        -------
        Estimate
            The estimate at ``observation.t_s``.
        """


def check_inputs(observation: Observation, command: np.ndarray) -> np.ndarray:
    """Validate an estimator's inputs (`ValueError` naming the problem).

    Parameters
    ----------
    observation : Observation
        Sensor readings; an infinite value is refused.
    command : numpy.ndarray
        The command (3,) m/s^2; a non-finite one is refused.

    Returns
    -------
    numpy.ndarray
        The command as a float (3,) array.
    """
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
