"""The reference a controller tracks: the load's desired position, velocity and acceleration."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["Reference", "ReferenceSample"]


@dataclass(frozen=True)
class ReferenceSample:
    """Load reference at one time, world frame: position (m), velocity (m/s), acceleration (m/s^2).

    Attributes
    ----------
    pos : numpy.ndarray
        (3,) position, m.
    vel : numpy.ndarray
        (3,) velocity, m/s.
    acc : numpy.ndarray
        (3,) acceleration, m/s^2.
    """

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray


class Reference(Protocol):
    """A load trajectory known for all t >= 0 (controllers with preview sample it ahead)."""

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
        ...
