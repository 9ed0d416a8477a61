"""`kind = "lqi"`: the LQR of `slungload.controllers.lqr` with integral states of the load error.

Each axis's ZOH model (the LQR's 4-state cart-pendulum per horizontal axis, the z double
integrator) is augmented by the discrete integral ``xi`` (m s) of the load error
``e_L = p_ref - p_L``; in deviation coordinates ``e_L = -C_load (x - x_ref)``, so::

    [x]        [ Ad            0 ] [x]   [Bd]
    [xi]_k+1 = [ -dt C_load    1 ] [xi]_k + [ 0] u_k,     Q_aug = blkdiag(Q, q_int),  R

with the LQR's own ``Q, R`` (`LQROptions`, the same keys and defaults), and
``[K_x, k_xi] = control.dlqr(A_aug, B_aug, Q_aug, R)``. The law is::

    u = a_ref - K_x (x - x_ref) - k_xi xi,     xi_{k+1} = xi_k + dt (p_ref - p_L)

with ``xi`` fed by the *measured* load position (``estimate.load_position_m``), which is
what makes it offset-free when the nominal cable length (or mass) is wrong. Anti-windup
and the bound on ``|k_xi xi|`` are those of `slungload.controllers.integral` (clamping).

A zero integral weight on an axis makes ``xi`` unobservable in the cost on the unit
circle, where the DARE has no stabilising solution; that axis then uses the LQR's gain
unchanged and no integral, so ``q_int_xy = q_int_z = 0`` is exactly `lqr`.

Default integral weights by Bryson's rule (1 / acceptable^2): an acceptable integral of
the load error of 0.1 m s horizontally (``q_int_xy = 100``) and 0.1 m s vertically
(``q_int_z = 100``), i.e. a 0.1 m offset for a second, or a 1 cm offset for 10 s. For
the Hummingbird at 50 Hz this puts the integral pole at -1.0 rad/s on each axis and
leaves the LQR's other poles within a few percent. The integral must cancel the state
feedback's pull towards the wrong vehicle height, ``K_x[0] * (L_model - L_true)`` with
``K_x[0] = 25.3 1/s^2`` in z, so ``max_integral_mps2 = 8`` covers a cable 0.31 m off its
nominal length (the headline study's 0.9 m against 0.62 m needs 7.1 m/s^2, its 0.4 m
5.6 m/s^2: a bound of 3 m/s^2 saturates there and leaves the offset; measured:
docs/findings/design.md, "Integral baselines").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
import scipy.linalg

from slungload.constraints import Checked, nonnegative, positive
from slungload.controllers.adaptation import CertaintyEquivalence
from slungload.controllers.base import ControllerBase
from slungload.controllers.integral import STATE_NAMES, ClampedIntegral, IntegralState
from slungload.controllers.lqr import (
    AxisLQR,
    LQROptions,
    design_axes,
    discrete_lqr,
    estimate_states,
    reference_derivatives,
    state_feedback,
)
from slungload.controllers.registry import ControllerKind, register_controller
from slungload.estimate import Estimate
from slungload.plant.params import PlantParams
from slungload.reference import Reference

__all__ = [
    "LQIOptions",
    "augmented_model",
    "integral_gains",
    "LQIController",
]


@dataclass(frozen=True)
class LQIOptions(Checked):
    """Options of `LQIController`: the LQR's `LQROptions` and the integral states.

    Parameters
    ----------
    lqr : LQROptions
        The LQR's weights and command bound (in a scenario its keys stand flat beside
        the integral's).
    q_int_xy, q_int_z : float
        Weights on the integral of the load error (1/(m s)^2, >= 0; 0 gives the LQR on
        that axis). Defaults: see the module docstring.
    max_integral_mps2 : float
        Bound on the integral's contribution ``|k_xi xi|`` per axis (m/s^2), > 0.
    """

    lqr: LQROptions = LQROptions()
    q_int_xy: Annotated[float, nonnegative()] = 100.0
    q_int_z: Annotated[float, nonnegative()] = 100.0
    max_integral_mps2: Annotated[float, positive()] = 8.0

    @property
    def command_limit_mps2(self) -> float:
        """The controller's bound on each command entry (m/s^2): the LQR's."""
        return self.lqr.command_limit_mps2


def augmented_model(axis: AxisLQR) -> tuple[np.ndarray, np.ndarray]:
    """The axis model with the integral of ``-C_load x`` appended (module docstring).

    Parameters
    ----------
    axis : AxisLQR
        One axis of the LQR.

    Returns
    -------
    tuple of numpy.ndarray
        ``A_aug`` (n+1, n+1) and ``B_aug`` (n+1, 1).
    """
    model = axis.model
    n = model.Ad.shape[0]
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = model.Ad
    A[n, :n] = -model.dt_s * model.C_load[0]
    A[n, n] = 1.0
    return A, np.vstack([model.Bd, np.zeros((1, 1))])


def integral_gains(axis: AxisLQR, q_int: float) -> tuple[np.ndarray, float]:
    """State gain row and integral gain of one axis (module docstring).

    Parameters
    ----------
    axis : AxisLQR
        One axis of the LQR.
    q_int : float
        Weight on the integral (1/(m s)^2); 0 keeps the LQR.

    Returns
    -------
    tuple
        ``K_x`` (n,) and ``k_xi`` (m/s^2 per m s); the LQR's own row and 0 when `q_int` is 0.
    """
    if q_int == 0.0:
        return axis.K[0], 0.0
    A, B = augmented_model(axis)
    K = discrete_lqr(A, B, scipy.linalg.block_diag(axis.Q, [[q_int]]), axis.R)[0][0]
    return K[:-1], float(K[-1])


class LQIController(CertaintyEquivalence, IntegralState, ControllerBase):
    """Per-axis discrete LQR with integral of the measured load error (module docstring).

    With ``adaptive = true`` (`slungload.controllers.adaptation`) the gains and the
    reference states come from the identified model, re-solved when it leaves the dead
    band (the integral keeps its value across a re-design), and the command with the
    integral is compensated for the identified load mass.

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (never the true plant).
    control_dt_s : float
        The control period (s), > 0.
    options : LQIOptions
        LQR weights, command bound and integral action.

    Attributes
    ----------
    horizontal, vertical : AxisLQR
        The LQR's axes.
    integral : ClampedIntegral
        The integral state.
    """

    name = "lqi"
    reference_preview_steps = 1
    nominal_state_names = STATE_NAMES

    def __init__(self, model: PlantParams, control_dt_s: float, options: LQIOptions = LQIOptions()) -> None:
        super().__init__(model, control_dt_s, options)
        self.reference_preview_steps = 2 if options.lqr.feedforward == "flat" else 1
        self.start_design(options.lqr.adaptation)

    def design(self, model: PlantParams) -> None:
        """Solve the four DAREs of `model` (the LQR's and the augmented ones) and build the
        integral with its gains, keeping the value of the integral it replaces.

        Parameters
        ----------
        model : PlantParams
            The model of the LQR and of its integral augmentation.
        """
        options = self.options
        self.horizontal, self.vertical = design_axes(model, self.control_dt_s, options.lqr)
        self._k_xy, k_int_xy = integral_gains(self.horizontal, options.q_int_xy)
        self._k_z, k_int_z = integral_gains(self.vertical, options.q_int_z)
        self._k_int = np.array([k_int_xy, k_int_xy, k_int_z])
        # u = ... - k_xi xi, so the integral's gain on xi is -k_xi.
        integral = ClampedIntegral(-self._k_int, options.max_integral_mps2, self.control_dt_s)
        if hasattr(self, "integral"):
            integral.set(self.integral.state_ms)
        self.integral = integral

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """The LQR's rows (`LQRController.gains`: ``k_xy`` (4,), ``k_z`` (2,)) with the
        integral states, and ``k_int`` (3,) per axis (m/s^2 per m s) in ``u = ... - k_int xi``; copies."""
        return {"k_xy": self._k_xy.copy(), "k_z": self._k_z.copy(), "k_int": self._k_int.copy()}

    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The LQR law with the integral at `t`, then integrates this step's load error
        (`IntegralState.with_integral`; `ControllerBase.unclipped_command`); adaptive: after
        `adapt`, compensated for the identified mass."""
        self.adapt(estimate)
        now, jerk, snap = reference_derivatives(reference, t, self.control_dt_s, self.options.lqr.feedforward)
        cmd = state_feedback(now.pos, now.vel, now.acc, jerk, *estimate_states(estimate), self._k_xy, self._k_z,
                             self.design_model, snap)
        return self.thrust_compensated(self.with_integral(cmd, now.pos - estimate.load_position_m))


register_controller("lqi", ControllerKind(LQIController, LQIOptions))
