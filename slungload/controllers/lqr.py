"""`kind = "lqr"`: discrete LQR per axis on the per-axis linear model
(docs/conventions.md, "The per-axis linear model").

Each horizontal axis uses the 4-state cart-pendulum ``[x_Q, x_Q_dot, swing, swing_dot]``
(`slungload.plant.linear_model.horizontal_axis_model`, zero-order hold at the control
step); z is a double integrator ``[z_Q, z_Q_dot]``. Gains come from `control.dlqr` with

    Q_xy = C_load^T q_load C_load + diag(0, 0, q_swing, q_swing_rate),   R_xy = r_accel
    Q_z  = diag(q_z, q_z_rate),                                         R_z  = r_z

i.e. the horizontal cost weighs the *load* position error ``C_load (x - x_ref)`` (what
the tracking task is judged on), the swing angle and its rate (what makes the load
swing-free), and the commanded acceleration. Default weights follow Bryson's rule
(1 / acceptable^2): load error 0.1 m (q_load = 100), swing 0.1 rad = 5.7 deg (q_swing =
100), swing rate 0.5 rad/s (q_swing_rate = 4), acceleration 2 m/s^2 (r_accel = 0.25);
z error 0.1 m and 0.5 m/s, acceleration 2 m/s^2. With these the slowest closed-loop pole
of the horizontal axis sits near 2 rad/s and the fastest below 10 rad/s, well inside the
30 rad/s attitude loop the linear model ignores.

Reference tracking: the load reference ``(p, v, a)`` and the jerk ``j`` (forward
difference of the reference acceleration over one control step) define the reference
state by the small-angle steady swing the reference acceleration implies (in the linear
model the load obeys ``x_L_ddot = -g swing`` exactly)::

    swing_ref = -a / g,  swing_dot_ref = -j / g,  x_Q,ref = p - L swing_ref,  v_Q,ref = v - L swing_dot_ref

and ``u = a - K (x - x_ref)`` feeds the reference acceleration forward. With
``feedforward = "flat"`` the reference input gains the pendulum's inertia ``(L / g) s``
(``s`` the snap, second forward difference) and the vehicle reference the steady cable's
height instead of ``L`` (`slungload.controllers.feedforward`). The swing rate
comes from ``estimate.swing_rate_radps``: the pass-through estimator finite-differences
it, a Kalman filter estimates it (``[estimator] kind`` swaps one for the other).

Everything is built from the nominal ``[model]`` parameters (`ControllerContext.model`),
never from the true plant; with ``adaptive = true`` from the model the estimator
identified (`slungload.controllers.adaptation`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np

from slungload.constraints import Checked, nonnegative, one_of, positive
from slungload.controllers.adaptation import AdaptationOptions, CertaintyEquivalence
from slungload.controllers.base import ControllerBase
from slungload.controllers.feedforward import FEEDFORWARDS, cable_height_offset, horizontal_input_offset
from slungload.controllers.registry import ControllerKind, register_controller
from slungload.estimate import Estimate
from slungload.plant.linear_model import LinearModel, horizontal_axis_model, vertical_axis_model
from slungload.plant.params import PlantParams
from slungload.reference import Reference, ReferenceSample

__all__ = [
    "LQROptions",
    "AxisLQR",
    "horizontal_cost",
    "vertical_cost",
    "discrete_lqr",
    "design_axes",
    "reference_states",
    "horizontal_reference",
    "estimate_states",
    "state_feedback",
    "sample_with_jerk",
    "reference_derivatives",
    "LQRController",
]


@dataclass(frozen=True)
class LQROptions(Checked):
    """LQR weights (see the module docstring for the reasoning) and the command bound.

    Parameters
    ----------
    q_load : float
        Weight on the load position error (1/m^2), > 0.
    q_swing, q_swing_rate : float
        Weights on the swing angle (1/rad^2) and its rate (s^2/rad^2), >= 0.
    r_accel : float
        Weight on each horizontal command (s^4/m^2), > 0.
    q_z, q_z_rate, r_z : float
        The vertical axis' weights on position (1/m^2, > 0), velocity (s^2/m^2, >= 0) and
        command (s^4/m^2, > 0).
    max_accel_mps2 : float
        Bound on each command entry (m/s^2), > 0.
    feedforward : str
        ``"acceleration"`` (default: the load's acceleration as reference input, the
        vehicle ``L`` above the load) or ``"flat"`` (the reference input and vehicle
        height that make the reference a trajectory of the design model;
        `slungload.controllers.feedforward`).
    adaptation : AdaptationOptions
        ``adaptive`` (design from the identified model, default false),
        ``adapt_tolerance_m``, ``adapt_tolerance_kg`` (its dead band); in a scenario the
        keys stand flat beside the weights (`slungload.controllers.adaptation`).
    """

    q_load: Annotated[float, positive()] = 100.0
    q_swing: Annotated[float, nonnegative()] = 100.0
    q_swing_rate: Annotated[float, nonnegative()] = 4.0
    r_accel: Annotated[float, positive()] = 0.25
    q_z: Annotated[float, positive()] = 100.0
    q_z_rate: Annotated[float, nonnegative()] = 4.0
    r_z: Annotated[float, positive()] = 0.25
    max_accel_mps2: Annotated[float, positive()] = 15.0
    feedforward: Annotated[str, one_of(*FEEDFORWARDS)] = "acceleration"
    adaptation: AdaptationOptions = AdaptationOptions()

    @property
    def command_limit_mps2(self) -> float:
        """The controller's bound on each command entry (m/s^2): ``max_accel_mps2``."""
        return self.max_accel_mps2


@dataclass(frozen=True)
class AxisLQR:
    """One axis of the LQR.

    Parameters
    ----------
    model : LinearModel
        The axis' discrete model.
    Q, R : numpy.ndarray
        Cost matrices.
    K : numpy.ndarray
        The gain (``u = -K x``).
    P : numpy.ndarray
        The DARE solution (the infinite-horizon cost-to-go, MPC's terminal cost).
    """

    model: LinearModel
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    P: np.ndarray


def horizontal_cost(model: LinearModel, weights: LQROptions) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, R)`` of a horizontal axis: load error via ``C_load``, swing, swing rate, input.

    Parameters
    ----------
    model : LinearModel
        The axis' linear model (its ``C_load``).
    weights : LQROptions
        The weights.

    Returns
    -------
    tuple of numpy.ndarray
        ``Q`` (4, 4) and ``R`` (1, 1).
    """
    Q = model.C_load.T @ model.C_load * weights.q_load + np.diag([0.0, 0.0, weights.q_swing, weights.q_swing_rate])
    return Q, np.array([[weights.r_accel]])


def vertical_cost(weights: LQROptions) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, R)`` of the vertical double integrator.

    Parameters
    ----------
    weights : LQROptions
        The weights.

    Returns
    -------
    tuple of numpy.ndarray
        ``Q`` (2, 2) and ``R`` (1, 1).
    """
    return np.diag([weights.q_z, weights.q_z_rate]), np.array([[weights.r_z]])


def discrete_lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The discrete LQR ``u = -K x`` (`control.dlqr`).

    Parameters
    ----------
    A, B : numpy.ndarray
        The discrete model ``x_{k+1} = A x_k + B u_k``.
    Q, R : numpy.ndarray
        State and input weights.

    Returns
    -------
    tuple of numpy.ndarray
        The gain ``K`` and the DARE solution ``P``; a `ValueError` when the DARE has no
        solution python-control accepts (a model far outside the physical, e.g. a 1e300 m
        cable, leaves ``P`` unsymmetric by round-off).
    """
    # python-control is imported here, when a gain is designed, not with this module:
    # it imports matplotlib.pyplot, which `import slungload.controllers` must not load.
    import control

    try:
        K, P, _ = control.dlqr(A, B, Q, R)
    except (np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ValueError(f"no discrete LQR gain for this model and these weights: {exc}") from None
    return np.asarray(K), np.asarray(P)


def design_axes(model: PlantParams, dt_s: float, weights: LQROptions) -> tuple[AxisLQR, AxisLQR]:
    """The horizontal (shared by x and y) and vertical LQR of the nominal `model`.

    Parameters
    ----------
    model : PlantParams
        The nominal parameters.
    dt_s : float
        The control period (s) of the zero-order hold.
    weights : LQROptions
        The weights.

    Returns
    -------
    tuple of AxisLQR
        Horizontal and vertical axis.
    """
    horizontal = horizontal_axis_model(model, dt_s)
    vertical = vertical_axis_model(model, dt_s)
    axes = []
    for linear, (Q, R) in ((horizontal, horizontal_cost(horizontal, weights)), (vertical, vertical_cost(weights))):
        K, P = discrete_lqr(linear.Ad, linear.Bd, Q, R)
        axes.append(AxisLQR(linear, Q, R, K, P))
    return axes[0], axes[1]


def reference_states(pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, jerk: np.ndarray,
                     cable_length_m: float, gravity_mps2: float) -> tuple[np.ndarray, np.ndarray]:
    """Reference states implied by load reference samples (module docstring).

    Parameters
    ----------
    pos, vel, acc, jerk : numpy.ndarray
        ``(..., 3)`` world-frame load reference (m, m/s, m/s^2, m/s^3).
    cable_length_m : float
        Nominal cable length (m).
    gravity_mps2 : float
        Gravity (m/s^2).

    Returns
    -------
    tuple of numpy.ndarray
        The horizontal reference states ``(..., 2, 4)`` (axes x, y; ``[x_Q, x_Q_dot,
        swing, swing_dot]``) and the vertical ``(..., 2)`` (``[z_Q, z_Q_dot]``, the vehicle
        ``L`` above the load).
    """
    xy = np.stack(horizontal_reference(pos[..., :2], vel[..., :2], acc[..., :2], jerk[..., :2],
                                       cable_length_m, gravity_mps2), axis=-1)
    z = np.stack([pos[..., 2] + cable_length_m, vel[..., 2]], axis=-1)
    return xy, z


def horizontal_reference(pos: Any, vel: Any, acc: Any, jerk: Any, cable_length_m: Any, gravity_mps2: Any) -> tuple:
    """The horizontal reference state (module docstring) by plain arithmetic, so NumPy
    arrays and CasADi expressions both work.

    Parameters
    ----------
    pos, vel, acc, jerk : array or CasADi expression
        One horizontal axis of the load reference (m, m/s, m/s^2, m/s^3).
    cable_length_m : float or expression
        Nominal cable length (m).
    gravity_mps2 : float or expression
        Gravity (m/s^2).

    Returns
    -------
    tuple
        ``(x_Q, x_Q_dot, swing, swing_dot)`` in m, m/s, rad, rad/s.
    """
    swing = -acc / gravity_mps2
    swing_rate = -jerk / gravity_mps2
    return pos - cable_length_m * swing, vel - cable_length_m * swing_rate, swing, swing_rate


def estimate_states(estimate: Estimate) -> tuple[np.ndarray, np.ndarray]:
    """The estimate as per-axis linear-model states.

    Parameters
    ----------
    estimate : Estimate
        The estimator's output.

    Returns
    -------
    tuple of numpy.ndarray
        Horizontal (2, 4) (x, y rows of ``[x_Q, x_Q_dot, swing, swing_dot]``) and vertical
        (2,) ``[z_Q, z_Q_dot]``.
    """
    xy = np.stack([estimate.quad_position_m[:2], estimate.quad_velocity_mps[:2],
                   estimate.swing_rad, estimate.swing_rate_radps], axis=-1)
    return xy, np.array([estimate.quad_position_m[2], estimate.quad_velocity_mps[2]])


def state_feedback(ref_pos: np.ndarray, ref_vel: np.ndarray, ref_acc: np.ndarray, ref_jerk: np.ndarray,
                   x_xy: np.ndarray, x_z: np.ndarray, k_xy: np.ndarray, k_z: np.ndarray,
                   model: PlantParams, ref_snap: np.ndarray | None = None) -> np.ndarray:
    """``u_ref - K (x - x_ref)`` with reference states from `reference_states`.

    Parameters
    ----------
    ref_pos, ref_vel, ref_acc, ref_jerk : numpy.ndarray
        Load reference (3,) each: m, m/s, m/s^2, m/s^3.
    x_xy, x_z : numpy.ndarray
        Per-axis states (2, 4) and (2,) as `estimate_states` gives them.
    k_xy, k_z : numpy.ndarray
        Gain rows: horizontal (4,) shared by x and y, vertical (2,).
    model : PlantParams
        The nominal parameters (cable length, gravity).
    ref_snap : numpy.ndarray, optional
        The load reference's snap (3,) m/s^4: given, the ``"flat"`` feedforward
        (`slungload.controllers.feedforward`); None, ``u_ref = a`` and the vehicle ``L``
        above the load.

    Returns
    -------
    numpy.ndarray
        Command (3,) m/s^2 before the command bound.
    """
    length, gravity = model.cable_length_m, model.gravity_mps2
    ref_xy, ref_z = reference_states(ref_pos, ref_vel, ref_acc, ref_jerk, length, gravity)
    cmd = np.array(ref_acc, dtype=float)
    if ref_snap is not None:
        cmd[:2] += horizontal_input_offset(ref_snap[:2], length, gravity)
        height, height_rate, height_accel = cable_height_offset(
            (ref_acc[0], ref_acc[1]), (ref_jerk[0], ref_jerk[1]), (ref_snap[0], ref_snap[1]), length, gravity)
        ref_z = ref_z + (height, height_rate)
        cmd[2] += height_accel
    cmd[:2] -= (x_xy - ref_xy) @ k_xy
    cmd[2] -= (x_z - ref_z) @ k_z
    return cmd


def sample_with_jerk(reference: Reference, t: float, dt_s: float) -> tuple[ReferenceSample, np.ndarray]:
    """The reference sample at `t` and its jerk by forward difference.

    Parameters
    ----------
    reference : Reference
        The load trajectory.
    t : float
        Time (s).
    dt_s : float
        The difference step (s).

    Returns
    -------
    tuple
        The `ReferenceSample` at `t` and the jerk (3,) m/s^3.
    """
    now = reference.sample(t)
    return now, (reference.sample(t + dt_s).acc - now.acc) / dt_s


def reference_derivatives(reference: Reference, t: float, dt_s: float,
                          feedforward: str) -> tuple[ReferenceSample, np.ndarray, np.ndarray | None]:
    """The reference sample at `t`, its jerk by forward difference and, for the ``"flat"``
    feedforward, its snap by the second forward difference (None otherwise).

    Parameters
    ----------
    reference : Reference
        The load trajectory.
    t : float
        Time (s).
    dt_s : float
        The difference step (s).
    feedforward : str
        The kind's ``feedforward`` option.

    Returns
    -------
    tuple
        The `ReferenceSample` at `t`, the jerk (3,) m/s^3 and the snap (3,) m/s^4 or None.
    """
    if feedforward != "flat":
        now, jerk = sample_with_jerk(reference, t, dt_s)
        return now, jerk, None
    now, ahead, after = (reference.sample(t + k * dt_s) for k in (0.0, 1.0, 2.0))
    jerk = (ahead.acc - now.acc) / dt_s
    return now, jerk, ((after.acc - ahead.acc) / dt_s - jerk) / dt_s


class LQRController(CertaintyEquivalence, ControllerBase):
    """Per-axis discrete LQR with reference feedforward (see module docstring).

    With ``adaptive = true`` (`slungload.controllers.adaptation`) the gains and the
    reference states come from the identified model, re-solved when it leaves the dead
    band, and the command is compensated for the identified load mass.

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (never the true plant).
    control_dt_s : float
        The control period (s), > 0.
    options : LQROptions
        Weights and command bound.

    Attributes
    ----------
    horizontal, vertical : AxisLQR
        The models, weights, gains and DARE solutions of the design model.
    """

    name = "lqr"
    reference_preview_steps = 1

    def __init__(self, model: PlantParams, control_dt_s: float, options: LQROptions = LQROptions()) -> None:
        super().__init__(model, control_dt_s, options)
        # The jerk differences the reference at t, t + h; the flat feedforward's snap also at t + 2h.
        self.reference_preview_steps = 2 if options.feedforward == "flat" else 1
        self.start_design(options.adaptation)

    def design(self, model: PlantParams) -> None:
        """Solve the two DAREs of `model` (`design_axes`).

        Parameters
        ----------
        model : PlantParams
            What to design from: ``[model]`` or the identified model.
        """
        self.horizontal, self.vertical = design_axes(model, self.control_dt_s, self.options)
        self._k_xy = self.horizontal.K[0]
        self._k_z = self.vertical.K[0]

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """The state-feedback rows (``u = a_ref - K (x - x_ref)``), copies: ``k_xy`` (4,) on
        ``[x_Q, x_Q_dot, swing, swing_dot]`` of each horizontal axis (1/s^2, 1/s, m/s^2 per
        rad, m/s per rad) and ``k_z`` (2,) on ``[z_Q, z_Q_dot]`` (1/s^2, 1/s)."""
        return {"k_xy": self._k_xy.copy(), "k_z": self._k_z.copy()}

    def feedback_action(self, ref_pos: np.ndarray, ref_vel: np.ndarray, ref_acc: np.ndarray, ref_jerk: np.ndarray,
                        x_xy: np.ndarray, x_z: np.ndarray, ref_snap: np.ndarray | None = None) -> np.ndarray:
        """``u_ref - K (x - x_ref)`` per axis, before the command bound (`state_feedback`).

        Parameters
        ----------
        ref_pos, ref_vel, ref_acc, ref_jerk : numpy.ndarray
            The load reference (3,) each: m, m/s, m/s^2, m/s^3.
        x_xy, x_z : numpy.ndarray
            Per-axis states (2, 4) and (2,) (`estimate_states`).
        ref_snap : numpy.ndarray, optional
            The reference's snap (3,) m/s^4, for the ``"flat"`` feedforward.

        Returns
        -------
        numpy.ndarray
            Command (3,) m/s^2.
        """
        return state_feedback(ref_pos, ref_vel, ref_acc, ref_jerk, x_xy, x_z, self._k_xy, self._k_z,
                              self.design_model, ref_snap)

    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """`feedback_action` for the reference at `t`, its derivatives by forward differences
        over one step (`reference_derivatives`; `ControllerBase.unclipped_command`);
        adaptive: after `adapt`, compensated for the identified mass."""
        self.adapt(estimate)
        now, jerk, snap = reference_derivatives(reference, t, self.control_dt_s, self.options.feedforward)
        return self.thrust_compensated(self.feedback_action(now.pos, now.vel, now.acc, jerk,
                                                            *estimate_states(estimate), snap))


register_controller("lqr", ControllerKind(LQRController, LQROptions))
