"""The controller interface every controller (PD, LSPI, LQR, MPC) implements."""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np

from slungload.estimate import Estimate
from slungload.reference import Reference


class Controller(abc.ABC):
    """Maps ``(t, Estimate, Reference)`` to a commanded world-frame acceleration.

    The command is a ``(3,)`` array in m/s^2, each entry within
    ``[-command_limit_mps2, command_limit_mps2]``; the plant's flight controller turns it
    into thrust and moments. A non-finite estimate is refused with `ValueError`.
    """

    name: str = "controller"
    command_limit_mps2: float = 15.0

    @abc.abstractmethod
    def reset(self, rng: np.random.Generator) -> None:
        """Start a new episode.

        Parameters
        ----------
        rng : numpy.random.Generator
            Every random draw of the episode comes from it.
        """

    @abc.abstractmethod
    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The command at time `t`.

        Parameters
        ----------
        t : float
            Time (s).
        estimate : Estimate
            The estimator's output.
        reference : Reference
            The load trajectory (sampled ahead by controllers with preview).

        Returns
        -------
        numpy.ndarray
            Commanded acceleration (3,) m/s^2 within ``command_limit_mps2`` per axis.
        """

    def stats(self) -> dict[str, Any]:
        """Extra per-episode metrics.

        Returns
        -------
        dict
            JSON-serialisable values, e.g. ``solver_failures``; empty by default.
        """
        return {}


_ESTIMATE_FIELDS = ("quad_position_m", "quad_velocity_mps", "load_position_m",
                    "load_velocity_mps", "swing_rad", "swing_rate_radps")


def check_estimate(estimate: Estimate) -> None:
    """Raise `ValueError` naming the first non-finite field of `estimate`.

    Parameters
    ----------
    estimate : Estimate
        The estimate a controller is about to act on.
    """
    # The sum of finite values is finite (unless it overflows: then the loop below
    # finds nothing to refuse); one non-finite value makes it non-finite.
    if math.isfinite(np.concatenate([getattr(estimate, name) for name in _ESTIMATE_FIELDS]).sum()):
        return
    for name in _ESTIMATE_FIELDS:
        if not np.all(np.isfinite(getattr(estimate, name))):
            raise ValueError(f"estimate.{name} is not finite: {np.asarray(getattr(estimate, name)).tolist()}")
