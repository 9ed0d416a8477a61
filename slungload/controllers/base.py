"""The controller interface every controller (PD, LSPI, LQR, MPC) implements."""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np

from slungload.estimate import Estimate
from slungload.reference import Reference

__all__ = [
    "Controller",
    "check_estimate",
]


class Controller(abc.ABC):
    """Maps ``(t, Estimate, Reference)`` to a commanded world-frame acceleration.

    The command is a ``(3,)`` array in m/s^2, each entry within
    ``[-command_limit_mps2, command_limit_mps2]``; the plant's flight controller turns it
    into thrust and moments. A non-finite estimate is refused with `ValueError`.
    """

    name: str = "controller"
    command_limit_mps2: float = 15.0
    state_names: tuple[str, ...] | None = None
    """Names of the controller's internal state as a vector of numbers, read and written
    by `get_state` and `set_state`; ``()`` for a controller whose command depends on
    ``(t, estimate, reference)`` alone; None (the default) when the state is not declared
    or is not a fixed vector (a learner's statistics, a solver's warm start). A state
    space form of the controller (`slungload.interop`) exists only when it is not None."""
    reference_preview_steps: int = 0
    """How many control steps ahead of ``t`` `act` samples the reference: 0 when it reads
    the reference at ``t`` only, 1 when also at ``t + control_dt_s`` (a jerk by forward
    difference), and so on."""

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

    def get_state(self) -> np.ndarray:
        """The internal state, one float per entry of `state_names`.

        Returns
        -------
        numpy.ndarray
            ``(len(state_names),)``; empty for a controller without state.

        Raises
        ------
        NotImplementedError
            When `state_names` is None (the state is not a declared vector).
        """
        if self.state_names != ():
            raise _undeclared_state(self)
        return np.zeros(0)

    def set_state(self, state: np.ndarray) -> None:
        """Replace the internal state by `state`, laid out as `get_state` returns it.

        Parameters
        ----------
        state : numpy.ndarray
            ``(len(state_names),)``.

        Raises
        ------
        NotImplementedError
            When `state_names` is None (the state is not a declared vector).
        """
        if self.state_names != ():
            raise _undeclared_state(self)
        if np.size(state) != 0:
            raise ValueError(f"controller {self.name!r} has no state, got {np.size(state)} numbers")

    def stats(self) -> dict[str, Any]:
        """Extra per-episode metrics.

        Returns
        -------
        dict
            JSON-serialisable values, e.g. ``solver_failures``; empty by default.
        """
        return {}


def _undeclared_state(controller: Controller) -> NotImplementedError:
    return NotImplementedError(f"controller {controller.name!r} ({type(controller).__name__}) does not declare its "
                               "internal state as a vector (state_names is None)")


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
