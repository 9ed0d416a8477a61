"""Load reference trajectories with analytic position, velocity and acceleration.

Positions in m, world frame, z up; every trajectory is defined for all t >= 0.
Scenario ``[trajectory]`` tables name one by ``kind`` with the keys of its constructor.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Annotated, Any

import numpy as np

from slungload.config import from_mapping
from slungload.constraints import Checked, nonnegative, positive
from slungload.errors import ConfigError
from slungload.reference import Reference, ReferenceSample
from slungload.registry import Registry

__all__ = [
    "Circle", "Figure8", "Hover", "Line", "Lissajous", "Reference", "ReferenceSample", "Step",
    "TRAJECTORIES", "make_trajectory",
]




@dataclass(frozen=True)
class Line(Checked):
    """Back and forth between `start` and `end`: ``p = start + s(t) (end - start)`` with
    ``s = (1 - cos(2 pi t / period_s)) / 2``, at `end` at half period, back at a period.
    Position, velocity and acceleration are smooth for all t >= 0; the velocity is zero at
    both ends, the acceleration is ``w^2 (end - start) / 2`` at `start` and its negative at
    `end` (``w = 2 pi / period_s``, the turn-around), so from rest at t = 0 the reference
    acceleration steps from 0 to that value.

    Attributes
    ----------
    start : tuple of 3 float
        Position at t = 0, m.
    end : tuple of 3 float
        Position at half a period, m.
    period_s : float
        Time of one there-and-back, s.
    """

    start: tuple[float, float, float] = (0.0, 0.0, 1.0)
    end: tuple[float, float, float] = (1.0, 1.0, 1.0)
    period_s: Annotated[float, positive()] = 40.0

    # Arrays `sample` needs at every step, made once, beside the fields (cached_property
    # writes the instance's __dict__, which a frozen dataclass allows; they take no part in
    # comparison, repr or replace).
    @cached_property
    def _start(self) -> np.ndarray:
        return np.asarray(self.start)

    @cached_property
    def _delta(self) -> np.ndarray:
        return np.subtract(self.end, self.start)

    def sample(self, t: float) -> ReferenceSample:
        """The reference at one time.

        Parameters
        ----------
        t : float
            Time since the episode began, s.

        Returns
        -------
        ReferenceSample
            Position (m), velocity (m/s) and acceleration (m/s^2), world frame.
        """
        w = 2.0 * math.pi / self.period_s
        d = self._delta
        return ReferenceSample(
            pos=self._start + 0.5 * (1.0 - math.cos(w * t)) * d,
            vel=0.5 * w * math.sin(w * t) * d,
            acc=0.5 * w * w * math.cos(w * t) * d,
        )


@dataclass(frozen=True)
class Circle(Checked):
    """Horizontal circle of `radius_m` about `center`, one lap per `period_s`, counter-clockwise.

    Attributes
    ----------
    center : tuple of 3 float
        Centre, m.
    radius_m : float
        Radius, m.
    period_s : float
        Time of one lap, s.
    """

    center: tuple[float, float, float] = (0.0, 0.0, 1.0)
    radius_m: Annotated[float, positive()] = 0.5
    period_s: Annotated[float, positive()] = 10.0

    @cached_property
    def _center(self) -> np.ndarray:
        # Made once, as Line's arrays.
        return np.asarray(self.center)

    def sample(self, t: float) -> ReferenceSample:
        """The reference at one time.

        Parameters
        ----------
        t : float
            Time since the episode began, s.

        Returns
        -------
        ReferenceSample
            Position (m), velocity (m/s) and acceleration (m/s^2), world frame.
        """
        w = 2.0 * math.pi / self.period_s
        c, s, r = math.cos(w * t), math.sin(w * t), self.radius_m
        return ReferenceSample(
            pos=self._center + np.array([r * c, r * s, 0.0]),
            vel=np.array([-r * w * s, r * w * c, 0.0]),
            acc=np.array([-r * w * w * c, -r * w * w * s, 0.0]),
        )


@dataclass(frozen=True)
class Lissajous(Checked):
    """``p_i = center_i + amplitude_m_i sin(2 pi frequency_hz_i t + phase_rad_i)`` per axis.

    Attributes
    ----------
    center : tuple of 3 float
        Centre, m.
    amplitude_m : tuple of 3 float
        Amplitude per axis, m.
    frequency_hz : tuple of 3 float
        Frequency per axis, Hz.
    phase_rad : tuple of 3 float
        Phase per axis, rad.
    """

    center: tuple[float, float, float] = (0.0, 0.0, 1.0)
    amplitude_m: Annotated[tuple[float, float, float], nonnegative()] = (1.0, 0.5, 0.0)
    frequency_hz: Annotated[tuple[float, float, float], nonnegative()] = (0.025, 0.05, 0.0)
    phase_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def sample(self, t: float) -> ReferenceSample:
        """The reference at one time.

        Parameters
        ----------
        t : float
            Time since the episode began, s.

        Returns
        -------
        ReferenceSample
            Position (m), velocity (m/s) and acceleration (m/s^2), world frame.
        """
        w = 2.0 * math.pi * np.asarray(self.frequency_hz)
        a = np.asarray(self.amplitude_m)
        arg = w * t + np.asarray(self.phase_rad)
        return ReferenceSample(
            pos=np.asarray(self.center) + a * np.sin(arg),
            vel=a * w * np.cos(arg),
            acc=-a * w * w * np.sin(arg),
        )


@dataclass(frozen=True)
class Figure8(Checked):
    """Horizontal figure eight (Gerono lemniscate): ``x = A sin(w t)``, ``y = A sin(2 w t) / 2``,
    ``w = 2 pi / period_s``, about `center`.

    Attributes
    ----------
    center : tuple of 3 float
        Centre, m.
    amplitude_m : float
        Half-width ``A`` along x, m.
    period_s : float
        Time of one figure eight, s.
    """

    center: tuple[float, float, float] = (0.0, 0.0, 1.0)
    amplitude_m: Annotated[float, positive()] = 1.0
    period_s: Annotated[float, positive()] = 20.0

    @cached_property
    def _center(self) -> np.ndarray:
        # Made once, as Line's arrays.
        return np.asarray(self.center)

    def sample(self, t: float) -> ReferenceSample:
        """The reference at one time.

        Parameters
        ----------
        t : float
            Time since the episode began, s.

        Returns
        -------
        ReferenceSample
            Position (m), velocity (m/s) and acceleration (m/s^2), world frame.
        """
        w, a = 2.0 * math.pi / self.period_s, self.amplitude_m
        return ReferenceSample(
            pos=self._center + np.array([a * math.sin(w * t), 0.5 * a * math.sin(2 * w * t), 0.0]),
            vel=np.array([a * w * math.cos(w * t), a * w * math.cos(2 * w * t), 0.0]),
            acc=np.array([-a * w * w * math.sin(w * t), -2.0 * a * w * w * math.sin(2 * w * t), 0.0]),
        )


@dataclass(frozen=True)
class Hover(Checked):
    """Stay at `position`.

    Attributes
    ----------
    position : tuple of 3 float
        The position held, m.
    """

    position: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def sample(self, t: float) -> ReferenceSample:
        """The reference at one time.

        Parameters
        ----------
        t : float
            Time since the episode began, s.

        Returns
        -------
        ReferenceSample
            Position (m), velocity (m/s) and acceleration (m/s^2), world frame.
        """
        return ReferenceSample(np.asarray(self.position, dtype=float), np.zeros(3), np.zeros(3))


@dataclass(frozen=True)
class Step(Checked):
    """At `start` until `t_step_s`, then at `end` (a discontinuous reference; zero velocity).

    Attributes
    ----------
    start : tuple of 3 float
        Position before the step, m.
    end : tuple of 3 float
        Position from `t_step_s` on, m.
    t_step_s : float
        Time of the step, s.
    """

    start: tuple[float, float, float] = (0.0, 0.0, 1.0)
    end: tuple[float, float, float] = (0.5, 0.0, 1.0)
    t_step_s: Annotated[float, nonnegative()] = 1.0

    def sample(self, t: float) -> ReferenceSample:
        """The reference at one time.

        Parameters
        ----------
        t : float
            Time since the episode began, s.

        Returns
        -------
        ReferenceSample
            Position (m), velocity (m/s) and acceleration (m/s^2), world frame.
        """
        pos = self.end if t >= self.t_step_s else self.start
        return ReferenceSample(np.asarray(pos, dtype=float), np.zeros(3), np.zeros(3))


TRAJECTORIES: Registry[Reference, None] = Registry("trajectory", lambda: None)
"""Every trajectory kind (the shipped ones, and any a user registers); a factory takes the
``[trajectory]`` keys other than ``kind`` and no context (None)."""


def _factory(cls: type[Reference]) -> Callable[[Mapping[str, Any], None], Reference]:
    def factory(options: Mapping[str, Any], _context: None) -> Reference:
        return from_mapping(cls, options, "trajectory")
    return factory


for _kind, _cls in (("line", Line), ("circle", Circle), ("figure8", Figure8), ("lissajous", Lissajous),
                    ("hover", Hover), ("step", Step)):
    TRAJECTORIES.register(_kind, _factory(_cls))


def make_trajectory(table: Mapping[str, Any]) -> Reference:
    """A trajectory from a scenario ``[trajectory]`` table.

    Parameters
    ----------
    table : mapping
        ``kind`` (a kind of `TRAJECTORIES`) plus that kind's keys.

    Returns
    -------
    Reference
        The trajectory; a missing or unknown kind or key raises `ConfigError`.
    """
    options = dict(table)
    kind = options.pop("kind", None)
    if kind is None:
        raise ConfigError("[trajectory] missing key 'kind'")
    return TRAJECTORIES.make(kind, options)
