"""Integral of the load position error with anti-windup, shared by `pid` and `lqi`.

The state is ``xi`` (3,) in m s, the discrete integral ``xi_{k+1} = xi_k + dt e_k`` of the
load error ``e_L = p_ref - p_L`` (docs/conventions.md "Frames and units"), world frame,
per axis. Its contribution to the command is ``gain * xi`` (m/s^2, per axis).

Anti-windup is *clamping* (conditional integration) plus a hard bound:

1. an axis does not integrate while its command is saturated and the error would push
   the command further into the limit (the sign of ``gain * e`` equals the sign of the
   saturated command);
2. after each step ``xi`` is clamped so that ``|gain * xi| <= max_integral_mps2``.

Clamping is chosen over back-calculation because the saturation is a known per-axis
clip of the controller's own output, so "is this axis saturated" is exact, and clamping
needs no tracking time constant to tune; the bound (2) additionally caps what a wrong
integral can ever do, e.g. after a cable-length change or a long saturated transient.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "STATE_NAMES",
    "ClampedIntegral",
    "IntegralState",
]


STATE_NAMES = ("integral_x_ms", "integral_y_ms", "integral_z_ms")
"""Names of ``xi`` (m s) per axis, the state `pid` and `lqi` expose (`Controller.state_names`)."""


class ClampedIntegral:
    """Per-axis integral of the load error with clamping anti-windup (module docstring).

    Parameters
    ----------
    gain : (3,) gain of each axis on ``xi`` (m/s^2 per m s, i.e. 1/s^3); 0 disables an axis.
    max_integral_mps2 : bound on ``|gain * xi|`` per axis (m/s^2), > 0.
    dt_s : integration step (the control period, s), > 0.
    """

    def __init__(self, gain: np.ndarray, max_integral_mps2: float, dt_s: float) -> None:
        gain = np.asarray(gain, dtype=float)
        if gain.shape != (3,) or not np.all(np.isfinite(gain)):
            raise ValueError(f"gain must be 3 finite numbers, got {gain.tolist()}")
        if not max_integral_mps2 > 0:
            raise ValueError(f"max_integral_mps2 must be positive, got {max_integral_mps2!r}")
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")
        self.gain = gain
        self.max_integral_mps2 = float(max_integral_mps2)
        self.dt_s = float(dt_s)
        active = gain != 0.0
        # The largest |xi| per axis that keeps |gain * xi| within the bound (0 where inactive).
        # A gain so small that the quotient overflows bounds nothing: the largest float stands
        # for it, and gain * xi stays within the bound for every finite xi.
        with np.errstate(over="ignore"):
            quotient = self.max_integral_mps2 / np.where(active, np.abs(gain), 1.0)
        self._xi_bound = np.where(active, np.minimum(quotient, np.finfo(float).max), 0.0)
        self.state_ms = np.zeros(3)

    def reset(self) -> None:
        """Empty the integral (start of an episode)."""
        self.state_ms = np.zeros(3)

    def set(self, state_ms: np.ndarray) -> None:
        """Replace ``xi`` by `state_ms` (3,) m s, any finite numbers: a state beyond the
        bound (which `update` never leaves) is clamped back by the next `update`, so the
        integral's update is defined on every state (a linearisation perturbs all of them)."""
        state = np.asarray(state_ms, dtype=float)
        if state.shape != (3,) or not np.all(np.isfinite(state)):
            raise ValueError(f"the integral state must be 3 finite numbers (m s), got {state.tolist()}")
        self.state_ms = state.copy()

    def contribution_mps2(self) -> np.ndarray:
        """The integral's part of the command.

        Returns
        -------
        numpy.ndarray
            ``gain * xi`` (3,) m/s^2, within ``max_integral_mps2`` per axis.
        """
        return self.gain * self.state_ms

    def update(self, error_m: np.ndarray, command_mps2: np.ndarray, limit_mps2: float) -> None:
        """Integrate one step of the load error (clamping anti-windup, module docstring).

        Parameters
        ----------
        error_m : numpy.ndarray
            The load error (3,) m.
        command_mps2 : numpy.ndarray
            The unclipped command (3,) m/s^2 this step produced.
        limit_mps2 : float
            The per-axis command limit (m/s^2).
        """
        saturated = np.abs(command_mps2) >= limit_mps2
        winding_up = np.sign(self.gain * error_m) == np.sign(command_mps2)
        step = np.where(saturated & winding_up, 0.0, self.dt_s * np.asarray(error_m, dtype=float))
        self.state_ms = np.clip(self.state_ms + step, -self._xi_bound, self._xi_bound)


class IntegralState:
    """The state of a controller whose only state is a `ClampedIntegral` of the load error
    (`pid`, `lqi`): `state_names` are `STATE_NAMES`, `reset` empties it, `get_state` and
    `set_state` read and replace ``xi`` (3,) m s. Listed before `Controller` among the bases.

    Attributes
    ----------
    integral : ClampedIntegral
        The integral state; the kind builds it in its ``__init__``.
    """

    integral: ClampedIntegral
    command_limit_mps2: float

    @property
    def state_names(self) -> tuple[str, ...] | None:
        """`STATE_NAMES`, the integral's (a kind may declare none, e.g. an adaptive `lqi`)."""
        return STATE_NAMES

    def reset(self, rng: np.random.Generator) -> None:
        """Empty the integral; nothing is drawn.

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused.
        """
        self.integral.reset()

    def get_state(self) -> np.ndarray:
        """The integral ``xi`` (3,) m s of the load error, per axis (`STATE_NAMES`)."""
        return self.integral.state_ms.copy()

    def set_state(self, state: np.ndarray) -> None:
        """Replace the integral ``xi`` by `state` (3,) m s (`ClampedIntegral.set`)."""
        self.integral.set(state)

    def with_integral(self, command_mps2: np.ndarray, error_m: np.ndarray) -> np.ndarray:
        """`command_mps2` plus the integral's contribution; then this step's load error
        `error_m` (3,) m is integrated, with anti-windup against the axes the sum saturates.

        Parameters
        ----------
        command_mps2 : numpy.ndarray
            The law's command (3,) m/s^2 without the integral.
        error_m : numpy.ndarray
            The load error ``p_ref - p_L`` (3,) m.

        Returns
        -------
        numpy.ndarray
            The command (3,) m/s^2 with the integral, before the bound.
        """
        cmd = command_mps2 + self.integral.contribution_mps2()
        self.integral.update(error_m, cmd, self.command_limit_mps2)
        return cmd
