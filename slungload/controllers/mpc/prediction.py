"""Per-axis prediction models of the MPC: the LQR's model, optionally with the identified
actuator response and the constant disturbances of the offset-free formulation.

Horizontal axis, state ``[x_Q, x_Q_dot, swing, swing_dot, xi]`` (``xi`` the actuator
states of `actuator.ActuatorModel`, absent with ``actuator_model = "none"``), input the
commanded acceleration ``u`` (m/s^2), delivered acceleration ``a = C_a xi`` (``a = u``
without an actuator model)::

    x_Q_ddot = a + d_v,     L swing_ddot = -g swing - (a + d_v) + d_L,acc,     xi_dot = A_a xi + B_a u

Vertical axis, ``[z_Q, z_Q_dot, xi]``: ``z_Q_ddot = a + d_z``.

Disturbances (offset-free MPC; Pannocchia and Rawlings, "Disturbance models for
offset-free model-predictive control", AIChE J. 49(2), 2003; Maeder, Borrelli and
Morari, "Linear offset-free model predictive control", Automatica 45(10), 2009), constant
in the model, per horizontal axis ``d = [d_v, d_s, d_o]``:

- ``d_v`` (m/s^2), an input disturbance on the vehicle's acceleration: a take-off mass
  error, drag and wind on the vehicle, an acceleration the flight controller does not
  deliver; it moves the pivot, so it swings the load like the command does;
- ``d_s`` (m/s^2), an acceleration of the load alone (drag and wind on the load): it
  sets a steady swing ``d_s / g`` that the vehicle has to hold;
- ``d_o`` (m), an output disturbance on the measured load position: where the load is
  against where the model puts it (``x_Q + L swing``); a wrong cable length shows here.

Vertical ``d = [d_z, d_o]`` likewise. Measured outputs ``y = C x + C_d d``: horizontal
``[x_Q, swing, x_L]`` with ``x_L = x_Q + L swing + d_o``; vertical ``[z_Q, z_L + L]`` with
``z_L + L = z_Q + d_o`` (all from the `Estimate`; ``z_L`` its load position). There are as
many disturbances as measured outputs (3 and 2) and the augmented system is detectable
(`detectability_rank` is full: Pannocchia and Rawlings, Prop. 1, ``rank [[I - A, -B_d],
[C, C_d]] = n + n_d``), which is what makes the tracked outputs offset-free. Why these
three: under a cable-length error the vehicle lifted by the nominal cable leaves the
load too high or low by the error, a load-position offset no input disturbance
explains; wind on the load needs ``d_s`` so the target swing is the one the wind holds.

Offset-free target (`horizontal_reference_rows`): with the estimate ``d`` the steady state of a reference ``(p, v, a,
j)`` moves to ``swing = (d_s - a) / g``, ``x_Q = p - L swing - d_o`` and a delivered
acceleration ``a - d_v`` (the Pannocchia-Rawlings target, in closed form here).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from slungload.controllers.feedforward import horizontal_input_offset
from slungload.controllers.lqr import (
    AxisLQR,
    LQROptions,
    discrete_lqr,
    horizontal_cost,
    horizontal_reference,
    vertical_cost,
)
from slungload.controllers.mpc.actuator import ActuatorModel
from slungload.plant.linear_model import zero_order_hold
from slungload.plant.params import PlantParams

__all__ = [
    "HORIZONTAL_DISTURBANCES",
    "VERTICAL_DISTURBANCES",
    "AxisPrediction",
    "horizontal_prediction",
    "vertical_prediction",
    "detectability_rank",
    "actuator_reference",
    "DISTURBANCE_SIZE",
    "DISTURBANCE_SLICES",
    "horizontal_reference_rows",
    "vertical_reference_rows",
]

HORIZONTAL_DISTURBANCES = ("vehicle_accel_mps2", "load_accel_mps2", "load_offset_m")
VERTICAL_DISTURBANCES = ("vehicle_accel_mps2", "load_offset_m")


@dataclass(frozen=True)
class AxisPrediction:
    """One axis' prediction model (module docstring).

    Parameters
    ----------
    A, B, E : numpy.ndarray
        Continuous ``A (n, n)``, ``B (n, 1)``, ``E (n, n_d)`` (disturbances into the state).
    Ad, Bd, Ed : numpy.ndarray
        Their zero-order-hold discretisations at ``dt_s`` (the disturbance held constant,
        which it is in the model).
    C, Cd : numpy.ndarray
        Measured outputs ``C (n_y, n)``, ``Cd (n_y, n_d)``.
    Q, R : numpy.ndarray
        Cost (the LQR's, zero on the actuator states).
    P, K : numpy.ndarray
        DARE solution and gain of ``(Ad, Bd, Q, R)``.
    dt_s : float
        The prediction step (s).
    actuator : ActuatorModel or None
        The fitted response, if any.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Ed: np.ndarray
    C: np.ndarray
    Cd: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    K: np.ndarray
    dt_s: float
    actuator: ActuatorModel | None

    @property
    def states(self) -> int:
        """State dimension ``n``."""
        return self.A.shape[0]


def _augment(A: np.ndarray, B: np.ndarray, actuator: ActuatorModel | None) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` with the actuator's states appended; the delivered ``C_a xi`` replaces ``u``."""
    if actuator is None:
        return A, B
    A_a, B_a, C_a = actuator.matrices()
    n, m = A.shape[0], A_a.shape[0]
    A_aug = np.zeros((n + m, n + m))
    A_aug[:n, :n] = A
    A_aug[:n, n:] = B @ C_a
    A_aug[n:, n:] = A_a
    return A_aug, np.vstack([np.zeros((n, 1)), B_a])


def _prediction(A: np.ndarray, B: np.ndarray, E: np.ndarray, C: np.ndarray, Cd: np.ndarray, Q: np.ndarray,
                R: np.ndarray, dt_s: float, actuator: ActuatorModel | None, lqr: AxisLQR) -> AxisPrediction:
    A, B_aug = _augment(A, B, actuator)
    pad = A.shape[0] - E.shape[0]
    E = np.vstack([E, np.zeros((pad, E.shape[1]))])
    C = np.hstack([C, np.zeros((C.shape[0], pad))])
    if actuator is None:
        # The LQR's own matrices, so the MPC without an actuator model is today's exactly.
        Ad, Bd, Q, P, K = lqr.model.Ad, lqr.model.Bd, lqr.Q, lqr.P, lqr.K
    else:
        Ad, Bd = zero_order_hold(A, B_aug, dt_s)
        Q = np.pad(Q, ((0, pad), (0, pad)))
        K, P = discrete_lqr(Ad, Bd, Q, R)
    _, Ed = zero_order_hold(A, E, dt_s)
    return AxisPrediction(A, B_aug, E, Ad, Bd, Ed, C, Cd, Q, R, P, K, dt_s, actuator)


def horizontal_prediction(model: PlantParams, dt_s: float, weights: LQROptions, lqr: AxisLQR,
                          actuator: ActuatorModel | None) -> AxisPrediction:
    """The horizontal axis' prediction model for the nominal `model`.

    Parameters
    ----------
    model : PlantParams
        The nominal parameters.
    dt_s : float
        The prediction step (s).
    weights : LQROptions
        The stage-cost weights.
    lqr : AxisLQR
        The LQR's axis (its matrices when there is no actuator model).
    actuator : ActuatorModel or None
        The identified actuator response, if any.

    Returns
    -------
    AxisPrediction
        The axis' prediction model.
    """
    g, L = model.gravity_mps2, model.cable_length_m
    A = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -g / L, 0.0]])
    B = np.array([[0.0], [1.0], [0.0], [-1.0 / L]])
    E = np.column_stack([B[:, 0], [0.0, 0.0, 0.0, 1.0 / L], np.zeros(4)])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, L, 0.0]])
    Cd = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    Q, R = horizontal_cost(lqr.model, weights)
    return _prediction(A, B, E, C, Cd, Q, R, dt_s, actuator, lqr)


def vertical_prediction(model: PlantParams, dt_s: float, weights: LQROptions, lqr: AxisLQR,
                        actuator: ActuatorModel | None) -> AxisPrediction:
    """The vertical axis' prediction model for the nominal `model`.

    Parameters
    ----------
    model : PlantParams
        The nominal parameters.
    dt_s : float
        The prediction step (s).
    weights : LQROptions
        The stage-cost weights.
    lqr : AxisLQR
        The LQR's axis (its matrices when there is no actuator model).
    actuator : ActuatorModel or None
        The identified actuator response, if any.

    Returns
    -------
    AxisPrediction
        The axis' prediction model.
    """
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    E = np.column_stack([B[:, 0], np.zeros(2)])
    C = np.array([[1.0, 0.0], [1.0, 0.0]])
    Cd = np.array([[0.0, 0.0], [0.0, 1.0]])
    Q, R = vertical_cost(weights)
    return _prediction(A, B, E, C, Cd, Q, R, dt_s, actuator, lqr)


def detectability_rank(axis: AxisPrediction) -> int:
    """The rank that decides whether the disturbance model is detectable.

    Parameters
    ----------
    axis : AxisPrediction
        One axis' prediction model.

    Returns
    -------
    int
        ``rank [[I - Ad, -Ed], [C, Cd]]``; ``n + n_d`` means the augmented model is
        detectable when ``(Ad, C)`` is (Pannocchia and Rawlings 2003, Prop. 1).
    """
    n = axis.states
    top = np.hstack([np.eye(n) - axis.Ad, -axis.Ed])
    bottom = np.hstack([axis.C, axis.Cd])
    return int(np.linalg.matrix_rank(np.vstack([top, bottom])))


def actuator_reference(acc: Any, jerk: Any, actuator: ActuatorModel | None) -> tuple[list, Any]:
    """Reference actuator states and the command that holds them, for a delivered
    acceleration `acc` (m/s^2) changing at `jerk` (m/s^3): first order ``xi = a``,
    ``u = a + tau j``; second order ``xi = [a, j]``, ``u = a + 2 zeta j / w``; without an
    actuator model no state and ``u = a``. Plain arithmetic (NumPy or CasADi).

    Parameters
    ----------
    acc : array or CasADi expression
        Delivered acceleration (m/s^2).
    jerk : array or CasADi expression
        Its rate (m/s^3).
    actuator : ActuatorModel or None
        The actuator model.

    Returns
    -------
    tuple
        The reference actuator state rows (list) and the input reference (m/s^2).
    """
    if actuator is None:
        return [], acc
    if actuator.kind == "first_order":
        return [acc], acc + actuator.time_constant_s * jerk
    return [acc, jerk], acc + 2.0 * actuator.damping / actuator.natural_frequency_radps * jerk


DISTURBANCE_SIZE = 8
"""Length of the stacked disturbance estimate: x ``[d_v, d_s, d_o]``, y (same), z ``[d_z, d_o]``."""
DISTURBANCE_SLICES = (slice(0, 3), slice(3, 6), slice(6, 8))
"""Where each axis' disturbances sit in the stacked estimate."""


def horizontal_reference_rows(pos: Any, vel: Any, acc: Any, jerk: Any, cable_length_m: float, gravity_mps2: float,
                              actuator: ActuatorModel | None, d: Any = None,
                              snap: Any = None) -> tuple[list, Any]:
    """Reference state rows ``[x_Q, x_Q_dot, swing, swing_dot, xi]`` and the input
    reference of a horizontal axis for load reference samples (m, m/s, m/s^2, m/s^3).

    Without `d` these are `slungload.controllers.lqr.horizontal_reference` and ``u = a``
    (plus the actuator rows of `actuator_reference`). With the axis' disturbance estimate
    `d` ``[d_v, d_s, d_o]`` they are the offset-free target (module docstring): the swing
    the load acceleration ``d_s`` holds, ``x_Q`` moved by ``-d_o``, and a delivered
    acceleration ``a - d_v``. Plain arithmetic (NumPy or CasADi).

    Parameters
    ----------
    pos, vel, acc, jerk : array or CasADi expression
        One horizontal axis of the load reference (m, m/s, m/s^2, m/s^3).
    cable_length_m : float
        Nominal cable length (m).
    gravity_mps2 : float
        Gravity (m/s^2).
    actuator : ActuatorModel or None
        The axis' actuator model.
    d : array or CasADi expression, optional
        The axis' disturbance estimate ``[d_v, d_s, d_o]``.
    snap : array or CasADi expression, optional
        The axis' reference snap (m/s^4): given, the ``"flat"`` feedforward adds the
        pendulum's inertia to the delivered acceleration
        (`slungload.controllers.feedforward.horizontal_input_offset`).

    Returns
    -------
    tuple
        The reference state rows (list) and the input reference (m/s^2).
    """
    if d is None:
        rows = list(horizontal_reference(pos, vel, acc, jerk, cable_length_m, gravity_mps2))
        delivered = acc
    else:
        x_q, v_q, swing, swing_rate = horizontal_reference(pos, vel, acc - d[1], jerk, cable_length_m, gravity_mps2)
        rows = [x_q - d[2], v_q, swing, swing_rate]
        delivered = acc - d[0]
    if snap is not None:
        delivered = delivered + horizontal_input_offset(snap, cable_length_m, gravity_mps2)
    actuator_rows, u_ref = actuator_reference(delivered, jerk, actuator)
    return rows + actuator_rows, u_ref


def vertical_reference_rows(pos: Any, vel: Any, acc: Any, jerk: Any, cable_length_m: float,
                            actuator: ActuatorModel | None, d: Any = None,
                            height: tuple[Any, Any, Any] | None = None) -> tuple[list, Any]:
    """Reference rows ``[z_Q, z_Q_dot, xi]`` and input reference of the vertical axis: the
    vehicle ``L`` above the load; with `d` ``[d_z, d_o]`` ``L - d_o`` above it, and a
    delivered acceleration ``a - d_z``.

    Parameters
    ----------
    pos, vel, acc, jerk : array or CasADi expression
        The vertical load reference (m, m/s, m/s^2, m/s^3).
    cable_length_m : float
        Nominal cable length (m).
    actuator : ActuatorModel or None
        The axis' actuator model.
    d : array or CasADi expression, optional
        The axis' disturbance estimate ``[d_z, d_o]``.
    height : tuple, optional
        The ``"flat"`` feedforward's steady-cable height offset, its rate and its
        acceleration (`slungload.controllers.feedforward.cable_height_offset`), added to
        the vehicle reference and the delivered acceleration.

    Returns
    -------
    tuple
        The reference state rows (list) and the input reference (m/s^2).
    """
    if d is None:
        rows, delivered = [pos + cable_length_m, vel], acc
    else:
        rows, delivered = [pos + cable_length_m - d[1], vel], acc - d[0]
    if height is not None:
        rows = [rows[0] + height[0], rows[1] + height[1]]
        delivered = delivered + height[2]
    actuator_rows, u_ref = actuator_reference(delivered, jerk, actuator)
    return rows + actuator_rows, u_ref
