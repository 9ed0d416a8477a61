"""The controller interface every controller (PD, LSPI, LQR, MPC) implements, and its skeleton."""

from __future__ import annotations

import abc
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from slungload.estimate import Estimate
from slungload.reference import Reference
from slungload.state_interface import DeclaredState

if TYPE_CHECKING:
    from slungload.plant.params import PlantParams

__all__ = [
    "Controller",
    "ControllerBase",
    "check_estimate",
]


class Controller(DeclaredState, abc.ABC):
    """Maps ``(t, Estimate, Reference)`` to a commanded world-frame acceleration.

    The command is a ``(3,)`` array in m/s^2, each entry within
    ``[-command_limit_mps2, command_limit_mps2]``; the plant's flight controller turns it
    into thrust and moments. A non-finite estimate is refused with `ValueError`. The
    interface alone: every shipped kind is built on its skeleton, `ControllerBase`.
    """

    name: str = "controller"
    _PART = "controller"
    command_limit_mps2: float = 15.0
    """The bound (m/s^2) on each command entry."""
    learns_across_episodes: bool = False
    """Whether what the controller learns survives `reset`, so that flying it again goes on
    learning (LSPI's statistics, ILC's feedforward): the study protocol ``repeat = N``
    keeps such a controller across the N flights of a run (when its ``learning`` is on)."""
    reference_preview_steps: int = 0
    """How many control steps ahead of ``t`` `act` samples the reference: 0 when it reads
    the reference at ``t`` only, 1 when also at ``t + control_dt_s`` (a jerk by forward
    difference), and so on."""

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

    def bounded(self, command: np.ndarray) -> np.ndarray:
        """`command` clipped to ``[-command_limit_mps2, command_limit_mps2]`` per entry.

        Parameters
        ----------
        command : numpy.ndarray
            Command (3,) m/s^2.

        Returns
        -------
        numpy.ndarray
            A new array; NaN stays NaN.
        """
        # np.minimum/np.maximum are np.clip's arithmetic without its dispatch (a few us a step).
        return np.minimum(np.maximum(command, -self.command_limit_mps2), self.command_limit_mps2)

    def stats(self) -> dict[str, Any]:
        """Extra per-episode metrics.

        Returns
        -------
        dict
            JSON-serialisable values, e.g. ``solver_failures``; empty by default.
        """
        return {}


class ControllerBase(Controller):
    """The skeleton of a controller kind (docs/conventions.md, "The part skeleton").

    ``__init__(model, control_dt_s, options)`` checks the step, keeps the three and takes
    the command bound from ``options.command_limit_mps2``; `act` checks the estimate
    (`check_estimate`), calls the kind's law `unclipped_command` and bounds its result
    (`bounded`); `reset` does nothing. A kind implements `unclipped_command` and, when it
    has state or draws, `reset` and the state interface.

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (``[model]``; never the true plant).
    control_dt_s : float
        The control period (s), > 0.
    options : object
        The kind's frozen options; ``options.command_limit_mps2`` (m/s^2) bounds each
        command entry.

    Attributes
    ----------
    model, control_dt_s, options
        As given.
    """

    def __init__(self, model: PlantParams, control_dt_s: float, options: Any) -> None:
        if not control_dt_s > 0:
            raise ValueError(f"control_dt_s must be positive, got {control_dt_s!r}")
        if not hasattr(options, "command_limit_mps2"):
            raise TypeError(f"{type(options).__name__} has no command_limit_mps2 (the bound of controller "
                            f"{self.name!r} on each command entry, m/s^2)")
        self.model = model
        self.control_dt_s = float(control_dt_s)
        self.options = options
        self.command_limit_mps2 = float(options.command_limit_mps2)

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new episode: nothing to forget or draw (a kind with state overrides it).

        Parameters
        ----------
        rng : numpy.random.Generator
            Every random draw of the episode comes from it.
        """

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """`check_estimate`, then the kind's `unclipped_command`, `bounded` (`Controller.act`)."""
        check_estimate(estimate)
        return self.bounded(self.unclipped_command(t, estimate, reference))

    @abc.abstractmethod
    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The kind's law: the command at `t` before the bound. A kind with state advances
        it here, from the unbounded command (an integral's anti-windup needs it).

        Parameters
        ----------
        t : float
            Time (s).
        estimate : Estimate
            The estimator's output, finite (`act` checked it).
        reference : Reference
            The load trajectory.

        Returns
        -------
        numpy.ndarray
            Command (3,) m/s^2, not yet bounded.
        """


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
    # finds nothing to refuse); one non-finite value makes it non-finite. Python's sum of
    # the listed values costs a third of NumPy's concatenate and sum of six small arrays.
    try:
        total = sum(estimate.quad_position_m.tolist() + estimate.quad_velocity_mps.tolist()
                    + estimate.load_position_m.tolist() + estimate.load_velocity_mps.tolist()
                    + estimate.swing_rad.tolist() + estimate.swing_rate_radps.tolist())
    except (AttributeError, TypeError):  # not 1-d arrays: NumPy's general path
        total = np.concatenate([np.ravel(getattr(estimate, name)) for name in _ESTIMATE_FIELDS]).sum()
    if math.isfinite(total):
        return
    for name in _ESTIMATE_FIELDS:
        if not np.all(np.isfinite(getattr(estimate, name))):
            raise ValueError(f"estimate.{name} is not finite: {np.asarray(getattr(estimate, name)).tolist()}")
