"""Linear MPC: one condensed QP per axis (x, y: cart-pendulum; z: double integrator).

Each QP (`condensed.condense`) has the N accelerations of its axis as variables, box
bounds ``|u_k| <= max_accel``, for x and y the swing rows ``|swing_k| <= max_swing``
(k = 1..N; the swing at k = 0 is measured, not decided), and with a rate bound the rows
``|u_k - u_{k-1}| <= max_jerk dt`` (u_{-1} = the previous command). With a soft swing
bound (``swing_constraint = "soft"``) each horizontal QP has one more variable, a slack
``e >= 0`` over its horizon: ``|swing_k| <= max_swing + e``, with the exact penalty of
`slungload.controllers.mpc.soft_swing`, so a swing the model did not predict (beyond the
bound now, or unavoidably soon) gives the plan that exceeds the bound least instead of an
infeasible QP.

One CasADi Function does a whole control step: it forms the three QPs' gradients and
row bounds from the state and the previewed reference, calls the three ``conic``
solvers (default plugin daqp, a dense active-set solver, measured fastest here: see
`slungload.bench.mpc`), and returns the plans and their largest constraint violation.
It is called through `casadi.Function.buffer` with arrays bound once, so a step costs
one call into C instead of dozens of NumPy calls; CasADi crashes the process if a
buffer outlives its Function or an array it points to, so this object keeps all three.

A step counts as failed when the result is not finite or violates a bound or row by
more than `FEASIBILITY_TOL`: residuals are checked rather than the solver's flag
(qrqp once reported success at an infeasible point; reading a flag through ``stats()``
also costs time every QP: docs/findings/design.md, "Speed").
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from slungload.controllers.feedforward import cable_height_offset
from slungload.controllers.mpc.condensed import CondensedAxis, condense, difference_matrix, disturbance_response
from slungload.controllers.mpc.prediction import (
    DISTURBANCE_SIZE,
    DISTURBANCE_SLICES,
    AxisPrediction,
    horizontal_reference_rows,
    vertical_reference_rows,
)
from slungload.controllers.mpc.soft_swing import slack_penalty
from slungload.plant.codegen import bind_buffer

__all__ = [
    "FEASIBILITY_TOL",
    "PLUGIN_OPTIONS",
    "LinearMPC",
]

FEASIBILITY_TOL = 1e-6
"""Largest accepted constraint violation of a QP solution (m/s^2 or rad)."""

PLUGIN_OPTIONS: dict[str, dict[str, Any]] = {
    "daqp": {},
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-8, "eps_rel": 1e-8, "polish": False}},
    "proxqp": {"proxqp": {"eps_abs": 1e-9}},
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
}


def _conic(plugin: str, n: int, rows: int) -> ca.Function:
    options = {"error_on_fail": False, **PLUGIN_OPTIONS[plugin]}
    if plugin != "proxqp":
        options["print_time"] = False
    return ca.conic(f"mpc_qp_{n}x{rows}", plugin, {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(rows, n)},
                    options)


class LinearMPC:
    """Per-axis condensed QPs over `horizon` steps (see module docstring).

    Parameters
    ----------
    horizontal, vertical : AxisPrediction
        The prediction models of the nominal model (models, weights and the DARE
        terminal cost ``P``).
    cable_length_m : float
        Nominal cable length (m), for the reference states.
    gravity_mps2 : float
        Gravity (m/s^2).
    dt_s : float
        The prediction step (s).
    horizon : int
        N, the steps predicted.
    max_accel_mps2 : float
        Bound on each command entry (m/s^2).
    max_swing_rad : float
        Bound on each swing angle (rad).
    max_step_change_mps2 : float or None
        Bound on the change of a command entry per step (m/s^2); None: no rate bound.
    qp_solver : str
        A CasADi conic plugin name.
    offset_free : bool
        Add the disturbance estimate ``d`` (8,) as an input of every step: predictions
        carry ``Phi_d d`` and the reference states move to the offset-free target.
    soft_swing : bool
        Relax the swing bound by a penalised slack.
    flat_feedforward : bool
        The ``"flat"`` feedforward (`slungload.controllers.feedforward`): the preview has
        one more sample, for the snap.

    Attributes
    ----------
    plan : numpy.ndarray
        (3, N): the last solution (m/s^2, rows x, y, z).
    """

    def __init__(self, horizontal: AxisPrediction, vertical: AxisPrediction, cable_length_m: float,
                 gravity_mps2: float, dt_s: float, horizon: int, max_accel_mps2: float, max_swing_rad: float,
                 max_step_change_mps2: float | None, qp_solver: str, offset_free: bool = False,
                 soft_swing: bool = False, flat_feedforward: bool = False) -> None:
        self.horizon = N = horizon
        self.soft_swing = soft_swing
        self.flat_feedforward = flat_feedforward
        self.preview_samples = N + 3 if flat_feedforward else N + 2
        self.horizontal, self.vertical = horizontal, vertical
        self.offset_free = offset_free
        self.xy: CondensedAxis = condense(horizontal.Ad, horizontal.Bd, horizontal.Q, horizontal.R, horizontal.P, N)
        self.z: CondensedAxis = condense(vertical.Ad, vertical.Bd, vertical.Q, vertical.R, vertical.P, N)
        self.function = self._step_function(cable_length_m, gravity_mps2, dt_s, max_accel_mps2, max_swing_rad,
                                            max_step_change_mps2, qp_solver)
        self.state_size = 2 * horizontal.states + vertical.states
        self._state = np.zeros(self.state_size)
        self._preview = np.zeros((self.preview_samples, 9))
        self._u_prev = np.zeros(3)
        self._disturbance = np.zeros(DISTURBANCE_SIZE)
        self.plan = np.zeros((3, N), order="F")
        self._violation = np.zeros(1)
        self._slack = np.zeros(1)
        arguments = [self._state, self._preview, self._u_prev] + ([self._disturbance] if offset_free else [])
        results = [self.plan.reshape(-1, order="F"), self._violation] + ([self._slack] if soft_swing else [])
        self._buffer, self._trigger = bind_buffer(self.function, [a.reshape(-1) for a in arguments], results)
        self.reset()

    def _step_function(self, length: float, gravity: float, dt: float, max_accel: float, max_swing: float,
                       step_change: float | None, plugin: str) -> ca.Function:
        N = self.horizon
        n_h, n_v = self.horizontal.states, self.vertical.states
        state = ca.MX.sym("state", 2 * n_h + n_v)   # [x-axis n_h, y-axis n_h, z-axis n_v]
        preview = ca.MX.sym("preview", 9, self.preview_samples)    # column k: reference pos, vel, acc at t + k dt
        u_prev = ca.MX.sym("u_prev", 3)
        disturbance = ca.MX.sym("disturbance", DISTURBANCE_SIZE) if self.offset_free else None
        pos, vel, acc = preview[0:3, :N + 1], preview[3:6, :N + 1], preview[6:9, :N + 1]
        jerk = (preview[6:9, 1:N + 2] - preview[6:9, :N + 1]) / dt
        snap = height = None
        if self.flat_feedforward:
            snap = ((preview[6:9, 2:N + 3] - preview[6:9, 1:N + 2]) / dt - jerk) / dt
            height = cable_height_offset((acc[0, :], acc[1, :]), (jerk[0, :], jerk[1, :]), (snap[0, :], snap[1, :]),
                                         length, gravity)
        plans, violations, slacks = [], [], []
        for axis in range(3):
            model = self.horizontal if axis < 2 else self.vertical
            d = None if disturbance is None else disturbance[DISTURBANCE_SLICES[axis]]
            if axis < 2:
                cond, x0 = self.xy, state[n_h * axis:n_h * axis + n_h]
                rows, u_ref = horizontal_reference_rows(pos[axis, :], vel[axis, :], acc[axis, :], jerk[axis, :],
                                                        length, gravity, model.actuator, d,
                                                        None if snap is None else snap[axis, :])
            else:
                cond, x0 = self.z, state[2 * n_h:]
                rows, u_ref = vertical_reference_rows(pos[2, :], vel[2, :], acc[2, :], jerk[2, :], length,
                                                      model.actuator, d, height)
            g, phi_d = self._axis_gradient(cond, model, x0, ca.vertcat(*rows), u_ref, d)
            A, lba, uba, slack_column = self._axis_constraints(axis, cond, x0, phi_d, d, u_prev, max_swing,
                                                               step_change)
            A, solution, u, slack = self._axis_solve(axis, cond, g, A, lba, uba, slack_column, max_accel, plugin)
            if slack is not None:
                slacks.append(slack)
                violations.append(-slack)
            plans.append(u.T)
            violations.append(ca.mmax(ca.fabs(u)) - max_accel)
            if A.shape[0]:
                Au = ca.mtimes(ca.DM(A), solution)
                violations.append(ca.mmax(ca.fmax(Au - uba, lba - Au)))
        # fmax ignores NaN; a non-finite plan is caught in `solve`.
        inputs, names = [state, preview, u_prev], ["state", "preview", "u_prev"]
        if disturbance is not None:
            inputs.append(disturbance)
            names.append("disturbance")
        outputs, output_names = [ca.vertcat(*plans), ca.mmax(ca.vertcat(*violations))], ["plan", "violation"]
        if self.soft_swing:
            outputs.append(ca.mmax(ca.vertcat(*slacks)))
            output_names.append("slack")
        return ca.Function("linear_mpc_step", inputs, outputs, names, output_names)

    def _axis_gradient(self, cond: CondensedAxis, model: AxisPrediction, x0: ca.MX, refs: ca.MX, u_ref: ca.MX,
                       d: ca.MX | None) -> tuple[ca.MX, np.ndarray | None]:
        """The QP gradient of one axis over its input plan, and the plan's response to the
        disturbance (None without the offset-free observer)."""
        N = self.horizon
        g = (ca.mtimes(cond.G_x, x0) - ca.mtimes(cond.G_r, ca.vec(refs[:, 1:]))
             - 2.0 * cond.r_input * u_ref[:N].T)
        phi_d = None
        if d is not None:
            phi_d = disturbance_response(model.Ad, model.Ed, N)
            g = g + ca.mtimes(ca.DM(cond.G_r @ phi_d), d)
        return g, phi_d

    def _axis_constraints(self, axis: int, cond: CondensedAxis, x0: ca.MX, phi_d: np.ndarray | None,
                          d: ca.MX | None, u_prev: ca.MX, max_swing: float, step_change: float | None,
                          ) -> tuple[np.ndarray, ca.MX | ca.DM, ca.MX | ca.DM, list[np.ndarray]]:
        """Rows ``lba <= A u <= uba`` of one axis (swing bound on x and y, command step
        change) and the slack's column of each block."""
        N = self.horizon
        n_h = self.horizontal.states
        rows: list[np.ndarray] = []
        slack_column: list[np.ndarray] = []
        lower: list[ca.MX | ca.DM] = []
        upper: list[ca.MX | ca.DM] = []
        if axis < 2:
            free = ca.mtimes(cond.Phi[2::n_h], x0)   # swing_k with u = 0
            if phi_d is not None and d is not None:   # both or neither (`_axis_gradient`)
                free = free + ca.mtimes(ca.DM(phi_d[2::n_h]), d)
            swing_rows = cond.Gamma[2::n_h]
            if self.soft_swing:
                # swing - slack <= max and swing + slack >= -max (module docstring).
                rows += [swing_rows, swing_rows]
                slack_column += [-np.ones(N), np.ones(N)]
                lower += [-ca.inf * ca.DM.ones(N, 1), -max_swing - free]
                upper += [max_swing - free, ca.inf * ca.DM.ones(N, 1)]
            else:
                rows.append(swing_rows)
                slack_column.append(np.zeros(N))
                lower.append(-max_swing - free)
                upper.append(max_swing - free)
        if step_change is not None:
            first = ca.vertcat(u_prev[axis], ca.DM.zeros(N - 1, 1))
            rows.append(difference_matrix(N))
            slack_column.append(np.zeros(N))
            lower.append(first - step_change)
            upper.append(first + step_change)
        A = np.vstack(rows) if rows else np.zeros((0, N))
        lba = ca.vertcat(*lower) if lower else ca.DM(0, 1)
        uba = ca.vertcat(*upper) if upper else ca.DM(0, 1)
        return A, lba, uba, slack_column

    def _axis_solve(self, axis: int, cond: CondensedAxis, g: ca.MX, A: np.ndarray, lba: ca.MX | ca.DM,
                    uba: ca.MX | ca.DM, slack_column: list[np.ndarray], max_accel: float, plugin: str,
                    ) -> tuple[np.ndarray, ca.MX, ca.MX, ca.MX | None]:
        """One axis's QP as a CasADi expression: its constraint rows over the solution (with
        the slack's column when the swing bound is soft), the solution (slack last), its input
        plan, and the slack (None with a hard bound)."""
        N = self.horizon
        bound = max_accel * ca.DM.ones(N, 1)
        if self.soft_swing and axis < 2:
            A = np.hstack([A, np.concatenate(slack_column)[:, None]])
            slack_hessian, slack_gradient = slack_penalty(1)
            H = scipy.linalg.block_diag(cond.H, slack_hessian)
            solution = _conic(plugin, N + 1, A.shape[0])(
                h=ca.DM(H), g=ca.vertcat(g, ca.DM(slack_gradient)), a=ca.DM(A), lba=lba, uba=uba,
                lbx=ca.vertcat(-bound, 0.0), ubx=ca.vertcat(bound, ca.inf))["x"]
            return A, solution, solution[:N], solution[N]
        solution = _conic(plugin, N, A.shape[0])(h=ca.DM(cond.H), g=g, a=ca.DM(A), lba=lba, uba=uba,
                                                 lbx=-bound, ubx=bound)["x"]
        return A, solution, solution, None

    def reset(self) -> None:
        """Forget the solve times and relaxed steps of the previous episode."""
        self.solve_ns: list[int] = []
        self.relaxed_steps = 0

    def continue_statistics(self, previous: LinearMPC) -> None:
        """Carry on the solve times and relaxed steps of `previous`, the optimiser this one
        replaces in the middle of an episode (an adaptive MPC's re-design).

        Parameters
        ----------
        previous : LinearMPC
            The replaced optimiser.
        """
        self.solve_ns = previous.solve_ns
        self.relaxed_steps = previous.relaxed_steps

    def solve(self, state: np.ndarray, preview: np.ndarray, u_prev: np.ndarray,
              disturbance: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
        """Solve one control step.

        Parameters
        ----------
        state : numpy.ndarray
            (`state_size`,): the prediction-model states of x ``[x_Q, x_Q_dot, swing,
            swing_dot, xi]``, y (same) and z ``[z_Q, z_Q_dot, xi]`` (``xi`` the actuator
            states, if any).
        preview : numpy.ndarray
            (N+2, 9): the reference position, velocity, acceleration at ``t + k dt``
            (`PreviewWindow.data`).
        u_prev : numpy.ndarray
            The previous command (3,) m/s^2.
        disturbance : numpy.ndarray, optional
            The estimate (8,) (offset-free only, see `prediction.DISTURBANCE_SLICES`).

        Returns
        -------
        tuple
            The first action (3,) m/s^2 and whether the plan is finite and feasible.
        """
        started = time.perf_counter_ns()
        self._state[:] = state
        self._preview[:] = preview
        self._u_prev[:] = u_prev
        if self.offset_free:
            self._disturbance[:] = disturbance
        self._trigger()
        ok = bool(self._violation[0] <= FEASIBILITY_TOL) and bool(np.isfinite(self.plan).all())
        if ok and self.soft_swing and self._slack[0] > FEASIBILITY_TOL:
            self.relaxed_steps += 1
        first = self.plan[:, 0].copy()
        self.solve_ns.append(time.perf_counter_ns() - started)
        return first, ok
