"""The estimator interface and its skeleton; what it produces, `Estimate`, lives in `slungload.estimate`."""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING, Any

import numpy as np

from slungload.estimate import Estimate
from slungload.state_interface import DeclaredState

if TYPE_CHECKING:
    from slungload.plant.params import PlantParams
    from slungload.plant.sensors import Observation, SensorNoise

__all__ = ["Estimate", "Estimator", "EstimatorBase", "check_inputs", "check_state"]


class Estimator(DeclaredState, abc.ABC):
    """Turns each `Observation` (and the command applied before it) into an `Estimate`.

    A NaN channel in an observation means "missing" (predict only); an infinite value,
    or a non-finite command, is refused with `ValueError`. The interface alone: every
    shipped kind is built on its skeleton, `EstimatorBase`.
    """

    name: str = "estimator"
    _PART = "estimator"
    identifies: tuple[str, ...] = ()
    """What the estimator identifies of the model and reports in ``Estimate.identified``
    (names of `slungload.estimate.IdentifiedModel` fields, e.g. ``("cable_length_m",
    "load_mass_kg")``); empty for an estimator that identifies nothing."""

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


class EstimatorBase(Estimator):
    """The skeleton of an estimator kind (docs/conventions.md, "The part skeleton"):
    ``__init__(model, control_dt_s, noise, options)`` checks the step and keeps the four;
    `update` checks its inputs (`check_inputs`) and calls the kind's `update_checked`. The
    kind implements `reset` and `update_checked` and declares its state.

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (``[model]``; never the true plant).
    control_dt_s : float
        The control period (s), > 0: the expected time between observations.
    noise : SensorNoise
        The sensor noise the estimator is tuned for.
    options : object
        The kind's frozen options.

    Attributes
    ----------
    model, control_dt_s, noise, options
        As given.
    """

    def __init__(self, model: PlantParams, control_dt_s: float, noise: SensorNoise, options: Any) -> None:
        if not control_dt_s > 0:
            raise ValueError(f"control_dt_s must be positive, got {control_dt_s!r}")
        self.model, self.noise, self.options = model, noise, options
        self.control_dt_s = float(control_dt_s)

    def update(self, observation: Observation, command: np.ndarray) -> Estimate:
        """`check_inputs`, then the kind's `update_checked` (`Estimator.update`)."""
        return self.update_checked(observation, check_inputs(observation, command))

    @abc.abstractmethod
    def update_checked(self, observation: Observation, command: np.ndarray) -> Estimate:
        """The kind's update: the estimate after `observation`.

        Parameters
        ----------
        observation : Observation
            This step's sensor readings, none infinite (NaN: missing).
        command : numpy.ndarray
            The finite float command (3,) m/s^2 applied since the previous observation.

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
