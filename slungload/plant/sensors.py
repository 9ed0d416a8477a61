"""Sensors sampled at the control rate: motion capture of vehicle and load, and a downward camera.

Each channel (quad position, quad velocity, load position, swing angles) gets additive
zero-mean Gaussian noise of its configured std, may report a reading that is
``latency_steps`` control steps old, and may drop out with probability ``dropout_prob``
(the whole channel reads NaN for that step). Every draw comes from the Generator the
plant seeds in `Plant.reset`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from slungload.constraints import Checked, at_least, between

__all__ = [
    "SensorNoise",
    "Observation",
    "Sensors",
]


@dataclass(frozen=True)
class SensorNoise(Checked):
    """Noise of each sensor channel (scenario table ``[noise]``).

    Parameters
    ----------
    quad_position_std_m, load_position_std_m : float
        Std of the vehicle and load position readings (m), in [0, 100] (the default
        divergence box's half width: a noisier reading says nothing).
    quad_velocity_std_mps : float
        Std of the vehicle velocity reading (m/s), in [0, 100].
    swing_angle_std_rad : float
        Std of each swing angle reading (rad), in [0, pi].
    latency_steps : int
        Control steps by which every reading is late, >= 0.
    dropout_prob : float
        Probability that a channel is missing in an observation, in [0, 1).
    load_position_sensor : bool
        Whether the load's position is measured at all; without the sensor that channel
        reads NaN in every observation (its noise is still drawn, so the other channels'
        draws stay those of the episode with the sensor).
    """

    quad_position_std_m: Annotated[float, between(0.0, 100.0, low_open=False, high_open=False)] = 0.0
    quad_velocity_std_mps: Annotated[float, between(0.0, 100.0, low_open=False, high_open=False)] = 0.0
    load_position_std_m: Annotated[float, between(0.0, 100.0, low_open=False, high_open=False)] = 0.0
    swing_angle_std_rad: Annotated[float, between(0.0, math.pi, low_open=False, high_open=False)] = 0.0
    latency_steps: Annotated[int, at_least(0)] = 0
    dropout_prob: Annotated[float, between(0.0, 1.0, low_open=False)] = 0.0
    load_position_sensor: bool = True


@dataclass(frozen=True)
class Observation:
    """What the sensors report at time `t_s`; a dropped channel is all NaN.

    Attributes
    ----------
    t_s : float
        Time the readings are taken (s).
    quad_position_m : numpy.ndarray
        (3,) vehicle position, world frame (m).
    quad_velocity_mps : numpy.ndarray
        (3,) vehicle velocity, world frame (m/s).
    load_position_m : numpy.ndarray
        (3,) load position, world frame (m).
    swing_rad : numpy.ndarray
        (2,) the swing angles of docs/conventions.md, "Frames and units" (rad).
    """

    t_s: float
    quad_position_m: np.ndarray
    quad_velocity_mps: np.ndarray
    load_position_m: np.ndarray
    swing_rad: np.ndarray


class Sensors:
    """Turns true readings into noisy, delayed, possibly missing observations.

    Parameters
    ----------
    noise : SensorNoise
        The noise, latency and dropouts.
    """

    def __init__(self, noise: SensorNoise) -> None:
        self.noise = noise
        self._std = (noise.quad_position_std_m, noise.quad_velocity_std_mps,
                     noise.load_position_std_m, noise.swing_angle_std_rad)
        self._rng = np.random.default_rng(0)
        self._history: deque[tuple[np.ndarray, ...]] = deque(maxlen=noise.latency_steps + 1)

    # -- state ---------------------------------------------------------------------
    @property
    def rng(self) -> np.random.Generator:
        """The Generator every draw comes from: the one given to `reset`."""
        return self._rng

    @property
    def channel_std(self) -> tuple[float, float, float, float]:
        """The noise std of each channel, in `Observation`'s order: quad position (m), quad
        velocity (m/s), load position (m), swing angles (rad)."""
        return self._std

    @property
    def history(self) -> tuple[tuple[np.ndarray, ...], ...]:
        """The true readings held for the latency, oldest first (``latency_steps + 1`` of them
        after `reset`): the next `measure` drops the oldest and reports the one after it.
        Each is a tuple like `reset`'s ``truth``."""
        return tuple(self._history)

    def set_history(self, readings: Sequence[tuple[np.ndarray, ...]]) -> None:
        """Hold `readings` as the history, as `measure` calls would have left it.

        Parameters
        ----------
        readings : sequence of tuple of numpy.ndarray
            ``latency_steps + 1`` true readings, oldest first, each like `reset`'s ``truth``.
        """
        if len(readings) != self.noise.latency_steps + 1:
            raise ValueError(f"the sensors hold latency_steps + 1 = {self.noise.latency_steps + 1} readings, "
                             f"got {len(readings)}")
        self._history = deque(readings, maxlen=self.noise.latency_steps + 1)

    # -- episode -------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, truth: tuple[np.ndarray, ...]) -> Observation:
        """Start over and return the observation at t = 0.

        It is noisy but never dropped (the vehicle takes off with a valid fix); until
        the latency has passed, this first reading repeats.

        Parameters
        ----------
        rng : numpy.random.Generator
            Every draw from now on comes from it.
        truth : tuple of numpy.ndarray
            The true quad position (3,) m, quad velocity (3,) m/s, load position (3,) m
            and swing angles (2,) rad.

        Returns
        -------
        Observation
            The first observation.
        """
        self._rng = rng
        self._history.clear()
        for _ in range(self.noise.latency_steps + 1):
            self._history.append(truth)
        return self._observe(0.0, truth, allow_dropout=False)

    def measure(self, t_s: float, truth: tuple[np.ndarray, ...]) -> Observation:
        """An observation of the true readings.

        Parameters
        ----------
        t_s : float
            Time (s).
        truth : tuple of numpy.ndarray
            The true quad position, quad velocity, load position and swing (as in `reset`).

        Returns
        -------
        Observation
            Noisy, delayed by the latency, channels possibly missing (NaN).
        """
        self._history.append(truth)
        return self._observe(t_s, self._history[0], allow_dropout=True)

    def _observe(self, t_s: float, truth: tuple[np.ndarray, ...], allow_dropout: bool) -> Observation:
        values = []
        for true_value, std in zip(truth, self._std, strict=True):
            value = true_value + std * self._rng.standard_normal(true_value.shape) if std > 0 else true_value.copy()
            if allow_dropout and self.noise.dropout_prob > 0 and self._rng.random() < self.noise.dropout_prob:
                value = np.full(true_value.shape, np.nan)
            values.append(value)
        if not self.noise.load_position_sensor:
            values[2] = np.full(3, np.nan)
        return Observation(t_s, *values)
