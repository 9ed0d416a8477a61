"""The update cycle shared by the Kalman-type estimators (kinds "kalman" and "ukf").

Each observation: validate it, start the filter on the first one (which must carry
both the vehicle position and the swing angle), otherwise predict over the time since
the previous observation and update with the channels present (a NaN channel is
missing: predict only).
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from slungload.estimation.base import Estimate, EstimatorBase, check_state
from slungload.plant.params import PlantParams
from slungload.plant.sensors import Observation, SensorNoise

__all__ = [
    "channel_present",
    "present",
    "RecursiveFilterEstimator",
]


def channel_present(reading: np.ndarray) -> bool:
    """Whether a channel arrived.

    Parameters
    ----------
    reading : numpy.ndarray
        One channel of an observation.

    Returns
    -------
    bool
        False when the channel is dropped (any NaN).
    """
    return not np.isnan(reading).any()


def present(reading: np.ndarray) -> np.ndarray | None:
    """A channel's reading, or None when it is dropped (`channel_present`).

    Parameters
    ----------
    reading : numpy.ndarray
        One channel of an observation.

    Returns
    -------
    numpy.ndarray or None
        `reading`, or None when any entry is NaN.
    """
    return reading if channel_present(reading) else None


class RecursiveFilterEstimator(EstimatorBase):
    """An estimator that predicts between observations and updates with what arrived.

    Subclasses call this ``__init__`` first (`EstimatorBase`'s skeleton), then implement
    `_start` (initialise from the first observation), `_advance` (predict over ``dt_s``
    with the command, update with the present channels), `_estimate` (the `Estimate` of
    the current filter state) and `_filters` (the filterpy filters whose mean ``x`` and
    covariance ``P`` are the state).

    The state vector (`state_names`) is ``started`` (1 after the first observation, else
    0), ``t_prev_s`` (the previous observation's time, s), then for each filter of
    `_filters` its mean and its covariance row by row: everything the next `update` reads.
    """

    def __init__(self, model: PlantParams, control_dt_s: float, noise: SensorNoise, options: Any) -> None:
        super().__init__(model, control_dt_s, noise, options)
        self._t_s: float | None = None

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the filter state; the next `update` starts a new episode.

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused: nothing is drawn.
        """
        self._t_s = None

    @property
    def state_names(self) -> tuple[str, ...]:
        """``started``, ``t_prev_s``, then ``<filter>_x<i>`` and ``<filter>_P<i>_<j>`` per filter."""
        names = ["started", "t_prev_s"]
        for label, kf in self._filters():
            n = np.size(kf.x)
            names += [f"{label}_x{i}" for i in range(n)]
            names += [f"{label}_P{i}_{j}" for i in range(n) for j in range(n)]
        return tuple(names)

    def get_state(self) -> np.ndarray:
        """The filter state laid out as `state_names` (see the class docstring)."""
        head = [0.0, 0.0] if self._t_s is None else [1.0, self._t_s]
        parts = [np.array(head)]
        for _, kf in self._filters():
            parts += [np.ravel(kf.x), np.ravel(kf.P)]
        return np.concatenate(parts)

    def set_state(self, state: np.ndarray) -> None:
        """Replace the filter state by `state`, laid out as `get_state` returns it."""
        values = check_state(self, state)
        self._t_s = float(values[1]) if values[0] else None
        offset = 2
        for _, kf in self._filters():
            n = np.size(kf.x)
            kf.x = values[offset:offset + n].reshape(np.shape(kf.x)).copy()
            kf.P = values[offset + n:offset + n + n * n].reshape(n, n).copy()
            offset += n + n * n

    def update_checked(self, observation: Observation, command: np.ndarray) -> Estimate:
        """Predict to the observation's time, update with the channels present
        (`EstimatorBase.update_checked`)."""
        pos, swing = observation.quad_position_m, observation.swing_rad
        has_pos, has_swing = channel_present(pos), channel_present(swing)
        if self._t_s is None:
            if not (has_pos and has_swing):
                missing = "quad_position_m" if not has_pos else "swing_rad"
                raise ValueError(f"observation.{missing} is missing and no earlier reading exists")
            self._start(observation)
        else:
            dt_s = observation.t_s - self._t_s
            if not dt_s > 0:
                raise ValueError(f"observation t_s must increase, got {observation.t_s} after {self._t_s}")
            self._advance(dt_s, command, observation)
        self._t_s = observation.t_s
        return self._estimate(observation.t_s)

    @abc.abstractmethod
    def _start(self, observation: Observation) -> None:
        """Initialise the filter state from the first observation (all channels present)."""

    @abc.abstractmethod
    def _advance(self, dt_s: float, command: np.ndarray, observation: Observation) -> None:
        """Predict over `dt_s` (s) with `command` (3,) m/s^2, then update with the channels
        of `observation` that arrived (`present`)."""

    @abc.abstractmethod
    def _estimate(self, t_s: float) -> Estimate:
        """The estimate of the current filter state, stamped `t_s`."""

    @abc.abstractmethod
    def _filters(self) -> tuple:
        """``(label, filter)`` pairs: the filterpy filters whose ``x`` and ``P`` are the state."""
