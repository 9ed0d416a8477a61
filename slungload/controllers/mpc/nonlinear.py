"""Nonlinear MPC: 3D point-mass vehicle carrying the load as a spherical pendulum (an NLP).

Model (state 12: vehicle position ``p`` and velocity ``v``, cable direction ``q`` from
vehicle to load, ``q_dot``; input the vehicle acceleration ``a``, m/s^2)::

    p_dot = v,   v_dot = a,   L q_ddot = -(I - q q') (a + g e3) - L |q_dot|^2 q

the pendulum with a moving pivot (the cable-direction equation of Sreenath, Lee, Kumar,
CDC 2013, with the vehicle's acceleration as the input instead of its thrust, which
neglects the load's pull on the vehicle as the linear model does). It is integrated by
one RK4 step per control step; the NLP is a multiple-shooting transcription over N
steps.

Cost: the linear MPC's, on the same error coordinates: per horizontal axis
``[x_Q, x_Q_dot, q_x, q_x_dot]`` (``q_x`` is the sine of the swing, equal to first
order) minus the reference state, weighted by the LQR's ``Q`` and, at the end, the DARE
solution ``P``; z ``[z_Q, z_Q_dot]`` likewise; input ``R (a - a_ref)^2``. Near hover it
is the linear MPC. Constraints: ``|a_i| <= max_accel``, ``|swing| <= max_swing`` on both
axes as ``|q_x| <= tan(max_swing) (-q_z)`` (the swing angle's definition,
docs/conventions.md, "Frames and units"). The rate bound is the linear MPC's only (`MPCOptions` refuses it here).
The NLP's swing rows are hard; with ``swing_constraint = "soft"`` the real-time
iteration relaxes them in its QPs (`slungload.controllers.mpc.rti`).

With an actuator model (`MPCOptions.actuator_model`) the state carries the actuator
states of each axis that has one (x, y, then z) and the pendulum is driven by the
delivered acceleration ``C_a xi`` instead of the command; with ``offset_free`` the
disturbances of `prediction` are parameters of the NLP: ``v_dot = a + d_v`` per axis,
the load's acceleration ``d_s`` enters the pendulum as ``drive = a + d_v + g e3 - d_s``,
and the reference states are the offset-free target (`prediction.horizontal_reference_rows`).
The error coordinates then append the actuator states to each axis' four (two).

With ``nlp_scheme = "sqp"`` (`NonlinearMPC`) solved to convergence by sqpmethod (exact
Hessian, its QPs by qrqp or hpipm) or ipopt, warm-started from the previous solution
shifted by one step; with ``"rti"`` (the default) by one SQP iteration a step
(`slungload.controllers.mpc.rti`), on the same `ShootingProblem`. Variables and constraints
are ordered stage by stage (x_0, u_0, x_1, ...), the structure hpipm needs, which also
makes qrqp's sparse factorisation faster than a states-then-inputs order
(docs/findings/design.md, "Speed").
A solve fails when the solver reports failure or its solution violates a constraint by
more than `FEASIBILITY_TOL` (checked here); the warm start is then dropped.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from slungload.controllers.mpc.config import MPCOptions
from slungload.controllers.mpc.prediction import (
    DISTURBANCE_SIZE,
    DISTURBANCE_SLICES,
    AxisPrediction,
    horizontal_reference_rows,
    vertical_reference_rows,
)
from slungload.plant.params import PlantParams

__all__ = [
    "FEASIBILITY_TOL",
    "pendulum_dynamics",
    "rk4",
    "rk4_step",
    "extended_dynamics",
    "cable_state",
    "ShootingProblem",
    "build_problem",
    "initial_state",
    "shifted",
    "cold_start",
    "NonlinearMPC",
]

FEASIBILITY_TOL = 1e-5
"""Largest accepted constraint violation of an NLP solution (m, m/s or dimensionless)."""

NX, NU = 12, 3


def pendulum_dynamics(x: ca.SX, a: ca.SX, cable_length_m: float, gravity_mps2: float) -> ca.SX:
    """``x_dot`` of the 12-state model (module docstring) for input `a` (m/s^2)."""
    v, q, q_dot = x[3:6], x[6:9], x[9:12]
    drive = a + ca.vertcat(0.0, 0.0, gravity_mps2)
    q_ddot = -(drive - q * ca.dot(q, drive)) / cable_length_m - ca.dot(q_dot, q_dot) * q
    return ca.vertcat(v, a, q_dot, q_ddot)


def rk4(f: Callable[[ca.SX, ca.SX], ca.SX], x: ca.SX, u: ca.SX, dt_s: float) -> ca.SX:
    """One RK4 step of ``x_dot = f(x, u)`` with `u` held over `dt_s`."""
    k1 = f(x, u)
    k2 = f(x + 0.5 * dt_s * k1, u)
    k3 = f(x + 0.5 * dt_s * k2, u)
    k4 = f(x + dt_s * k3, u)
    return x + dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_step(x: ca.SX, a: ca.SX, dt_s: float, cable_length_m: float, gravity_mps2: float) -> ca.SX:
    """One RK4 step of `pendulum_dynamics` with `a` held over `dt_s`."""
    k1 = pendulum_dynamics(x, a, cable_length_m, gravity_mps2)
    k2 = pendulum_dynamics(x + 0.5 * dt_s * k1, a, cable_length_m, gravity_mps2)
    k3 = pendulum_dynamics(x + 0.5 * dt_s * k2, a, cable_length_m, gravity_mps2)
    k4 = pendulum_dynamics(x + dt_s * k3, a, cable_length_m, gravity_mps2)
    return x + dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def extended_dynamics(x: ca.SX, u: ca.SX, cable_length_m: float, gravity_mps2: float,
                      actuators: list, disturbance: ca.SX | None) -> ca.SX:
    """``x_dot`` of the model with actuator states and constant disturbances (module
    docstring): `x` the 12 states then the actuator states of each axis in
    `actuators` (x, y, z: `actuator.ActuatorModel` or None), `u` the command;
    `disturbance` the 8 entries of `prediction.DISTURBANCE_SLICES` or None."""
    delivered, xi_dot, offset = [], [], NX
    for i, actuator in enumerate(actuators):
        if actuator is None:
            delivered.append(u[i])
            continue
        A_a, B_a, C_a = (ca.DM(m) for m in actuator.matrices())
        xi = x[offset:offset + A_a.shape[0]]
        delivered.append(ca.mtimes(C_a, xi))
        xi_dot.append(ca.mtimes(A_a, xi) + B_a * u[i])
        offset += A_a.shape[0]
    a = ca.vertcat(*delivered)
    v, q, q_dot = x[3:6], x[6:9], x[9:12]
    if disturbance is not None:
        a = a + ca.vertcat(disturbance[0], disturbance[3], disturbance[6])
        drive = a + ca.vertcat(-disturbance[1], -disturbance[4], gravity_mps2)
    else:
        drive = a + ca.vertcat(0.0, 0.0, gravity_mps2)
    q_ddot = -(drive - q * ca.dot(q, drive)) / cable_length_m - ca.dot(q_dot, q_dot) * q
    return ca.vertcat(v, a, q_dot, q_ddot, *xi_dot)


def cable_state(swing_rad: np.ndarray, swing_rate_radps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``q`` and ``q_dot`` from the swing angles ``atan2(q_x, -q_z)``, ``atan2(q_y, -q_z)`` and
    their rates: ``q = (tan sx, tan sy, -1) / n``, ``n = |(tan sx, tan sy, -1)|``."""
    s = np.tan(swing_rad)
    s_dot = swing_rate_radps / np.cos(swing_rad) ** 2
    w = np.array([s[0], s[1], -1.0])
    w_dot = np.array([s_dot[0], s_dot[1], 0.0])
    n = math.sqrt(w @ w)
    return w / n, w_dot / n - w * (w @ w_dot) / n**3


@dataclass(frozen=True)
class ShootingProblem:
    """The multiple-shooting NLP of the module docstring, symbolic.

    `w` the variables stage by stage (x_0, u_0, x_1, ..., x_N; `x_index` (N+1, nx) and
    `u_index` (N, 3) locate them), `p` the parameters (the preview (9, N+2) column by
    column, then the disturbance (8,) with ``offset_free``), `cost` the objective, `g`
    the constraint rows with bounds `lbg`, `ubg` (per stage: the shooting gap
    ``x_{k+1} - step(x_k, u_k)`` at rows `gap_rows` (N, nx), then the four swing rows of
    x_k, k >= 1, at `swing_rows` (N, 4)), `step` the Function ``(x, u[, d]) -> x_next``
    of one control step (RK4), `disturbance` the disturbance symbol inside `p` (or None).
    """

    w: ca.SX
    p: ca.SX
    cost: ca.SX
    g: ca.SX
    lbg: np.ndarray
    ubg: np.ndarray
    step: ca.Function
    disturbance: ca.SX | None
    x_index: np.ndarray
    u_index: np.ndarray
    gap_rows: np.ndarray
    swing_rows: np.ndarray
    nx: int
    horizon: int
    horizontal_states: int
    max_accel_mps2: float
    max_swing_rad: float
    dt_s: float
    cable_length_m: float
    gravity_mps2: float


def _state_layout(horizontal: AxisPrediction, vertical: AxisPrediction) -> tuple[list, np.ndarray]:
    """The actuator model of each axis (x, y, z; None without one) and where each axis'
    actuator states start in the NLP state (its last entry the state size)."""
    actuators = [horizontal.actuator, horizontal.actuator, vertical.actuator]
    xi_sizes = [0 if actuator is None else actuator.states for actuator in actuators]
    return actuators, np.cumsum([NX] + xi_sizes)


def _reference_terms(preview: ca.SX, horizon: int, dt_s: float) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """Reference position, velocity, acceleration and jerk (3, N+1) of the preview symbol
    (9, N+2); the jerk is the forward difference of the acceleration over `dt_s` (s)."""
    N = horizon
    pos, vel, acc = preview[0:3, :N + 1], preview[3:6, :N + 1], preview[6:9, :N + 1]
    jerk = (preview[6:9, 1:] - preview[6:9, :N + 1]) / dt_s
    return pos, vel, acc, jerk


def _step_function(nx: int, offset_free: bool, dt_s: float, cable_length_m: float, gravity_mps2: float,
                   actuators: list) -> ca.Function:
    """The shooting dynamics: one RK4 control step ``(x, u[, d]) -> x_next`` of the plain
    pendulum model, or of `extended_dynamics` with actuator states or disturbances."""
    L, g = cable_length_m, gravity_mps2
    x_sym, a_sym = ca.SX.sym("x", nx), ca.SX.sym("a", NU)
    if nx == NX and not offset_free:
        return ca.Function("rk4", [x_sym, a_sym], [rk4_step(x_sym, a_sym, dt_s, L, g)])
    d_sym = ca.SX.sym("d", DISTURBANCE_SIZE) if offset_free else None
    step_inputs = [x_sym, a_sym] + ([d_sym] if d_sym is not None else [])
    return ca.Function("rk4", step_inputs, [rk4(
        lambda x, u: extended_dynamics(x, u, L, g, actuators, d_sym), x_sym, a_sym, dt_s)])


def _stage_errors(k: int, xk: ca.SX, reference: tuple[ca.SX, ca.SX, ca.SX, ca.SX], disturbance: ca.SX | None,
                  actuators: list, xi_start: np.ndarray, cable_length_m: float,
                  gravity_mps2: float) -> tuple[list[ca.SX], ca.SX]:
    """The error coordinates of each axis (x, y, z) at stage `k` (module docstring) and the
    reference input (3,) m/s^2 of that stage."""
    pos, vel, acc, jerk = reference
    L, g = cable_length_m, gravity_mps2
    errors, input_refs = [], []
    for i in range(3):
        d = None if disturbance is None else disturbance[DISTURBANCE_SLICES[i]]
        xi = xk[int(xi_start[i]):int(xi_start[i + 1])]
        if i < 2:
            rows, u_ref = horizontal_reference_rows(pos[i, k], vel[i, k], acc[i, k], jerk[i, k], L, g,
                                                    actuators[i], d)
            model_state = ca.vertcat(xk[i], xk[3 + i], xk[6 + i], xk[9 + i], xi)
        else:
            rows, u_ref = vertical_reference_rows(pos[2, k], vel[2, k], acc[2, k], jerk[2, k], L,
                                                  actuators[2], d)
            model_state = ca.vertcat(xk[2], xk[5], xi)
        errors.append(model_state - ca.vertcat(*rows))
        input_refs.append(u_ref)
    return errors, ca.vertcat(*input_refs)


def _add_stage_cost(cost: ca.SX, errors: list[ca.SX], weights: list[np.ndarray], uk: ca.SX | None,
                    u_ref: ca.SX, r_input: ca.DM) -> ca.SX:
    """`cost` plus the stage's state terms ``e' W e`` per axis, then (unless `uk` is None,
    the terminal stage) the input term ``R (u - u_ref)^2``, added term by term."""
    for e, weight in zip(errors, weights, strict=True):
        cost += ca.bilin(ca.DM(weight), e, e)
    if uk is not None:
        du = uk - u_ref
        cost += ca.dot(r_input * du, du)
    return cost


def _shooting_gap(step: ca.Function, xk: ca.SX, uk: ca.SX, x_next: ca.SX, disturbance: ca.SX | None) -> ca.SX:
    """The multiple-shooting continuity rows ``x_{k+1} - step(x_k, u_k[, d])`` (nx,)."""
    step_args = [xk, uk] + ([disturbance] if disturbance is not None else [])
    return x_next - step(*step_args)


def _swing_rows(xk: ca.SX, tan_max: float) -> list[ca.SX]:
    """The four swing-bound rows (each <= 0) of state `xk`: ``|q_x| <= tan(max_swing) (-q_z)``,
    the same for ``q_y``."""
    depth = -xk[8] * tan_max
    return [xk[6] - depth, -xk[6] - depth, xk[7] - depth, -xk[7] - depth]


def _variable_indices(nx: int, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """`ShootingProblem.x_index` (N+1, nx) and `u_index` (N, 3) of the stage-wise variables."""
    N = horizon
    x_index = np.array([[(nx + NU) * k + i for i in range(nx)] for k in range(N + 1)])
    u_index = np.array([[nx * (k + 1) + NU * k + i for i in range(NU)] for k in range(N)])
    return x_index, u_index


def build_problem(model: PlantParams, horizontal: AxisPrediction, vertical: AxisPrediction, options: MPCOptions,
                  dt_s: float) -> ShootingProblem:
    """The `ShootingProblem` of `model` (the nominal model), the `prediction.AxisPrediction`
    of each axis (weights, DARE terminal cost, actuator models), `options` and the
    prediction step `dt_s` (s)."""
    N = options.horizon
    L, g = model.cable_length_m, model.gravity_mps2
    tan_max = math.tan(math.radians(options.max_swing_deg))
    actuators, xi_start = _state_layout(horizontal, vertical)
    nx = int(xi_start[-1])
    X = ca.SX.sym("X", nx, N + 1)
    U = ca.SX.sym("U", NU, N)
    preview = ca.SX.sym("preview", 9, N + 2)   # column k: reference pos, vel, acc at t + k dt
    reference = _reference_terms(preview, N, dt_s)
    disturbance = ca.SX.sym("disturbance", DISTURBANCE_SIZE) if options.offset_free else None
    step = _step_function(nx, disturbance is not None, dt_s, L, g, actuators)

    r_input = ca.DM([horizontal.R[0, 0], horizontal.R[0, 0], vertical.R[0, 0]])
    cost = ca.SX(0)
    constraints: list = []
    lbg: list[float] = []
    ubg: list[float] = []
    gap_rows, swing_rows = [], []
    # Stage-wise order (variables x_0, u_0, x_1, ..., x_N; rows: the shooting gap of
    # stage k, then the swing rows of x_k) is the OCP structure hpipm detects.
    for k in range(N + 1):
        xk = X[:, k]
        weights = [axis.P if k == N else axis.Q for axis in (horizontal, horizontal, vertical)]
        errors, u_ref = _stage_errors(k, xk, reference, disturbance, actuators, xi_start, L, g)
        cost = _add_stage_cost(cost, errors, weights, U[:, k] if k < N else None, u_ref, r_input)
        if k < N:
            gap_rows.append(np.arange(len(lbg), len(lbg) + nx))
            constraints.append(_shooting_gap(step, xk, U[:, k], X[:, k + 1], disturbance))
            lbg += [0.0] * nx
            ubg += [0.0] * nx
        if k > 0:
            swing_rows.append(np.arange(len(lbg), len(lbg) + 4))
            constraints += _swing_rows(xk, tan_max)
            lbg += [-ca.inf] * 4
            ubg += [0.0] * 4

    w = ca.vertcat(*[ca.vertcat(X[:, k], U[:, k]) for k in range(N)], X[:, N])
    p = ca.vec(preview) if disturbance is None else ca.vertcat(ca.vec(preview), disturbance)
    x_index, u_index = _variable_indices(nx, N)
    return ShootingProblem(
        w=w, p=p, cost=cost, g=ca.vertcat(*constraints), lbg=np.array(lbg), ubg=np.array(ubg), step=step,
        disturbance=disturbance, x_index=x_index, u_index=u_index,
        gap_rows=np.array(gap_rows), swing_rows=np.array(swing_rows), nx=nx, horizon=N,
        horizontal_states=horizontal.states, max_accel_mps2=options.lqr.max_accel_mps2,
        max_swing_rad=math.radians(options.max_swing_deg), dt_s=dt_s, cable_length_m=L, gravity_mps2=g)


def initial_state(problem: ShootingProblem, state: np.ndarray, within_bound: bool = True) -> np.ndarray | None:
    """The NLP's x_0 from the per-axis `state` of `LinearMPC.solve`; with `within_bound`
    (a hard swing bound), None when a swing angle is beyond its bound (then the plan is
    infeasible from its first step)."""
    n_h = problem.horizontal_states
    swing_index = [2, n_h + 2]
    if within_bound and np.abs(state[swing_index]).max() > problem.max_swing_rad:
        return None
    q, q_dot = cable_state(state[swing_index], state[[3, n_h + 3]])
    return np.concatenate([state[[0, n_h, 2 * n_h]], state[[1, n_h + 1, 2 * n_h + 1]], q, q_dot,
                           state[4:n_h], state[n_h + 4:2 * n_h], state[2 * n_h + 2:]])


def shifted(problem: ShootingProblem, w: np.ndarray) -> np.ndarray:
    """`w` moved one step ahead: x_k, u_k take x_{k+1}, u_{k+1}; the last ones are repeated."""
    out = np.empty_like(w)
    X, U = w[problem.x_index], w[problem.u_index]
    out[problem.x_index[:-1]] = X[1:]
    out[problem.x_index[-1]] = X[-1]
    out[problem.u_index[:-1]] = U[1:]
    out[problem.u_index[-1]] = U[-1]
    return out


def cold_start(problem: ShootingProblem, x0: np.ndarray) -> np.ndarray:
    """The initial guess without a previous plan: every state `x0`, every input zero."""
    w = np.zeros(problem.x_index.size + problem.u_index.size)
    w[problem.x_index] = x0
    return w


class NonlinearMPC:
    """The NLP of the module docstring solved to convergence every step (``nlp_scheme =
    "sqp"``), warm-started from the previous solution shifted by one step.

    `model` the nominal model; `horizontal`, `vertical` the `prediction.AxisPrediction`
    (weights, DARE terminal cost, actuator models); `options` the `MPCOptions`; `dt_s` the prediction step (s).
    """

    def __init__(self, model: PlantParams, horizontal: AxisPrediction, vertical: AxisPrediction, options: MPCOptions,
                 dt_s: float) -> None:
        self.problem = problem = build_problem(model, horizontal, vertical, options, dt_s)
        self.horizon = problem.horizon
        self.dt_s = dt_s
        self.length = problem.cable_length_m
        self.gravity = problem.gravity_mps2
        self.max_accel = problem.max_accel_mps2
        self.max_swing_rad = problem.max_swing_rad
        self.nx = problem.nx
        self.horizontal_states = problem.horizontal_states
        self.offset_free = options.offset_free
        self._u_index, self._x_index = problem.u_index, problem.x_index
        solver_options: dict = {"expand": True, "print_time": False, "error_on_fail": False}
        if options.nlp_solver == "ipopt":
            solver_options["ipopt"] = {"print_level": 0, "max_iter": options.nlp_max_iter, "tol": 1e-6,
                                       "acceptable_tol": 1e-4, "warm_start_init_point": "yes", "mu_init": 1e-3,
                                       "sb": "yes", "linear_solver": "mumps", "max_wall_time": 0.2}
        else:
            # qrqp's default of 1000 active-set iterations lets an infeasible QP take seconds.
            qp_options = ({"print_iter": False, "print_header": False, "print_info": False, "max_iter": 100}
                          if options.nlp_qp_solver == "qrqp" else {})
            solver_options.update({"qpsol": options.nlp_qp_solver, "max_iter": options.nlp_max_iter,
                                   "print_header": False, "print_iteration": False, "print_status": False,
                                   "qpsol_options": {**qp_options, "error_on_fail": False}})
        self.solver = ca.nlpsol("nonlinear_mpc", options.nlp_solver, {"x": problem.w, "p": problem.p,
                                                                    "f": problem.cost, "g": problem.g}, solver_options)
        self._lbg = problem.lbg
        self._ubg = problem.ubg
        self._n_w = problem.w.numel()
        self._lbx = np.full(self._n_w, -np.inf)
        self._ubx = np.full(self._n_w, np.inf)
        self._lbx[self._u_index] = -self.max_accel
        self._ubx[self._u_index] = self.max_accel
        self.reset()

    @property
    def plan(self) -> np.ndarray | None:
        """The last solution ``w`` (x_0, u_0, ..., x_N stage by stage), the next solve's warm
        start; None before the first solve or after a failed one."""
        return self._w

    def reset(self) -> None:
        """Forget the warm start and the solve times."""
        self._w: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self._lam_x: np.ndarray | None = None
        self.solve_ns: list[int] = []
        self.iterations: list[int] = []

    def _warm_start(self, x0: np.ndarray) -> np.ndarray:
        if self._w is None:
            return cold_start(self.problem, x0)
        w = shifted(self.problem, self._w)
        w[self._x_index[0]] = x0
        return w

    def solve(self, state: np.ndarray, preview: np.ndarray, u_prev: np.ndarray,
              disturbance: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
        """First action (3,) m/s^2 and whether the NLP was solved to a feasible point.

        Arguments as `LinearMPC.solve`: `state` the per-axis states (vehicle position,
        velocity, swing angle and rate, actuator states; z position, velocity, actuator
        states), `preview` (N+2, 9), `u_prev` (3,) (unused: no rate bound here),
        `disturbance` (8,) with ``offset_free``.
        """
        started = time.perf_counter_ns()
        x0 = initial_state(self.problem, state)
        if x0 is None:
            # Beyond the bound now means (nearly) beyond it at k = 1: infeasible, skip the solver.
            self._w = self._lam_g = self._lam_x = None
            self.iterations.append(0)
            self.solve_ns.append(time.perf_counter_ns() - started)
            return np.zeros(NU), False
        self._lbx[self._x_index[0]] = x0
        self._ubx[self._x_index[0]] = x0
        p = preview.ravel() if disturbance is None else np.concatenate([preview.ravel(), disturbance])
        args = {"x0": self._warm_start(x0), "p": p,
                "lbg": self._lbg, "ubg": self._ubg, "lbx": self._lbx, "ubx": self._ubx}
        if self._lam_g is not None and self._lam_x is not None:   # set and cleared together
            args["lam_g0"] = self._lam_g
            args["lam_x0"] = self._lam_x
        result = self.solver(**args)
        stats = self.solver.stats()
        w = np.asarray(result["x"]).ravel()
        g = np.asarray(result["g"]).ravel()
        violation = max(np.max(g - self._ubg), np.max(self._lbg - g),
                        np.max(np.abs(w[self._u_index])) - self.max_accel,
                        np.max(np.abs(w[self._x_index[0]] - x0)))
        ok = bool(stats["success"]) and np.isfinite(w).all() and violation <= FEASIBILITY_TOL
        if ok:
            self._w = w
            self._lam_g = np.asarray(result["lam_g"]).ravel()
            self._lam_x = np.asarray(result["lam_x"]).ravel()
        else:
            self._w = self._lam_g = self._lam_x = None
        self.iterations.append(int(stats.get("iter_count", -1)))
        self.solve_ns.append(time.perf_counter_ns() - started)
        return w[self._u_index[0]].copy(), ok
