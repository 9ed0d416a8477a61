"""The estimator interface; what it produces, `Estimate`, lives in `slungload.estimate`."""

from __future__ import annotations

import abc

import numpy as np

from slungload.estimate import Estimate
from slungload.plant.sensors import Observation

__all__ = ["Estimate", "Estimator", "check_inputs", "check_state"]


class Estimator(abc.ABC):
    """Turns each `Observation` (and the command applied before it) into an `Estimate`.

    A NaN channel in an observation means "missing" (predict only); an infinite value,
    or a non-finite command, is refused with `ValueError`.
    """

    name: str = "estimator"

    @property
    def state_names(self) -> tuple[str, ...] | None:
        """Names of the estimator's internal state as a vector of numbers (read and written
        by `get_state` and `set_state`), or None (the default) when it is not declared. A
        state space form of the estimator (`slungload.interop`) exists only when it is not None."""
        return None

    def get_state(self) -> np.ndarray:
        """The internal state, one float per entry of `state_names`.

        Returns
        -------
        numpy.ndarray
            ``(len(state_names),)``.

        Raises
        ------
        NotImplementedError
            When `state_names` is None.
        """
        raise _undeclared_state(self)

    def set_state(self, state: np.ndarray) -> None:
        """Replace the internal state by `state`, laid out as `get_state` returns it.

        Parameters
        ----------
        state : numpy.ndarray
            ``(len(state_names),)``.

        Raises
        ------
        NotImplementedError
            When `state_names` is None.
        """
        raise _undeclared_state(self)


def _undeclared_state(estimator: Estimator) -> NotImplementedError:
    return NotImplementedError(f"estimator {estimator.name!r} ({type(estimator).__name__}) does not declare its "
                               "internal state as a vector (state_names is None)")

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


def check_state(estimator: Estimator, state: np.ndarray) -> np.ndarray:
    """`state` as a float vector of ``len(estimator.state_names)`` entries, or `ValueError`."""
    names = estimator.state_names or ()
    values = np.asarray(state, dtype=float).reshape(-1)
    if values.size != len(names):
        raise ValueError(f"estimator {estimator.name!r} has {len(names)} states, got {values.size} numbers")
    return values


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
