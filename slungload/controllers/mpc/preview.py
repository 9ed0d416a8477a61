"""Reference preview: the load reference sampled at ``t + k dt``, k = 0..K-1.

Consecutive control steps share all but one sample, so the window is shifted and only
the newest sample is taken when ``t`` advanced by exactly one step (sampling a Python
trajectory costs several microseconds a call; 22 calls would dominate the MPC step).
"""

from __future__ import annotations

import numpy as np

from slungload.reference import Reference

__all__ = [
    "PreviewWindow",
]


class PreviewWindow:
    """Reference samples at ``t + k dt``, shifted by one sample a step when it can be.

    Parameters
    ----------
    samples : int
        K, the samples kept.
    dt_s : float
        The step between samples (s).

    Attributes
    ----------
    data : numpy.ndarray
        (K, 9): position (m), velocity (m/s), acceleration (m/s^2), world frame.
    pos, vel, acc : numpy.ndarray
        (K, 3) views of `data`.
    """

    def __init__(self, samples: int, dt_s: float) -> None:
        self.samples = samples
        self.dt_s = dt_s
        self.data = np.zeros((samples, 9))
        self.pos, self.vel, self.acc = self.data[:, 0:3], self.data[:, 3:6], self.data[:, 6:9]
        self.clear()

    def clear(self) -> None:
        """Forget the window (a new episode or reference)."""
        self._t: float | None = None
        self._reference: Reference | None = None

    def update(self, t: float, reference: Reference) -> None:
        """Make the window start at `t` for `reference`.

        Parameters
        ----------
        t : float
            Time of the first sample (s).
        reference : Reference
            The load trajectory.
        """
        shifted = (self._reference is reference and self._t is not None
                   and abs(t - (self._t + self.dt_s)) <= 1e-9 * max(1.0, abs(t)))
        if shifted:
            self.data[:-1] = self.data[1:]
            first = self.samples - 1
        else:
            first = 0
        for k in range(first, self.samples):
            sample = reference.sample(t + k * self.dt_s)
            row = self.data[k]
            row[0:3] = sample.pos
            row[3:6] = sample.vel
            row[6:9] = sample.acc
        self._t = t
        self._reference = reference
