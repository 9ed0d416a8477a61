"""Nonlinear MPC by real-time iteration (``nlp_scheme = "rti"``).

One SQP iteration per control step on the NLP of `slungload.controllers.mpc.nonlinear`,
started from the previous iterate shifted by one step, instead of a converged solve
(Diehl, Bock, Schloeder, "A real-time iteration scheme for nonlinear optimization in
optimal feedback control", SIAM J. Control Optim. 43(5), 2005). The iteration is split
in two phases:

- preparation, which needs everything but the measured state: shift the previous
  iterate ``w_bar = (x_bar_k, u_bar_k)``, linearise the shooting steps there
  (``x_{k+1} = F(x_bar_k, u_bar_k) + A_k dx_k + B_k du_k``, ``A_k``, ``B_k`` the
  Jacobians of the RK4 step) and condense the QP onto the input steps ``du``: with
  ``dx_0`` the still unknown change of the initial state, the states follow
  ``dx = Gamma du + E dx_0 + c`` (``c`` the accumulated shooting gaps; the condensing
  of Bock and Plitt, IFAC 1984), so the QP's Hessian, constraint rows and their
  sensitivities to ``dx_0`` are formed here;
- feedback, once the state is measured: ``dx_0 = x_0 - x_bar_0`` moves the gradient
  and the row bounds linearly (the initial-value embedding of Diehl et al., Sec. 3),
  one dense QP (daqp) gives ``du``, and ``u_bar_0 + du_0`` is sent. The full step then
  updates the iterate for the next preparation.

The Hessian is the cost's, exact here: the errors are linear in the states (the
reference rows depend on the preview and the disturbance only), so only the curvature
of the dynamics times their multipliers is left out (a Gauss-Newton Hessian, the
choice of acados' RTI; Diehl et al., Sec. 4.1). It is constant, positive definite and
needs no multipliers. The swing rows are linear in the state, so the iterate keeps them
exactly; the shooting gaps are what the next iterations close.

The preparation (steps, Jacobians, cost gradient, condensing) is one CasADi Function
generated to C and compiled once per machine (`slungload.plant.codegen`); without a C compiler
it runs in CasADi's interpreter with a RuntimeWarning. With ``offset_free`` the
disturbance estimate is a parameter of the preparation, which therefore runs after
the disturbance observer's update; the state still enters in the feedback only.

With ``swing_constraint = "soft"`` the QP has two more variables, the slacks ``e_x``,
``e_y`` of `slungload.controllers.mpc.soft_swing`: every swing row of an axis becomes
``row <= e`` of that axis, with the exact penalty, so the step keeps the hard bound's
solution whenever the linearised bound can be kept. That matters because the swing of
the first stages is out of the input's reach: with the second-order actuator model a
command moves the swing of x_1 by about 1e-5 rad per m/s^2, of x_2 by 1e-4 and of x_3 by
3e-4 (it passes the actuator's two states and the pendulum's two: relative degree
four), while the model's error over one step is a few hundredths of a degree. A plan
riding a hard bound then meets a next state whose first stages are predicted past it:
an infeasible QP, after which the measured swing is beyond the bound too and the LQR
fallback, which knows no bound, flies until it is back within
(tests/test_mpc_nonlinear_soft_swing.py; measured: docs/findings/design.md, "The
nonlinear MPC's soft swing bound"). The iterate stays the NLP's
(x, u): the slacks live in the QP only.

A step fails (LQR fallback, warm start dropped) when the measured swing is beyond a
hard bound, or the QP's solution is not finite or violates its rows or bounds by more
than `slungload.controllers.mpc.nonlinear.FEASIBILITY_TOL`. Without a previous iterate
(first step, after a failure) the preparation runs on the measured state held over
the horizon with zero inputs, after the measurement.
"""

from __future__ import annotations

import time
import warnings

import casadi as ca
import numpy as np
import scipy.linalg

from slungload.controllers.mpc.config import MPCOptions
from slungload.controllers.mpc.nonlinear import (
    FEASIBILITY_TOL,
    NU,
    ShootingProblem,
    build_problem,
    cold_start,
    initial_state,
    shifted,
)
from slungload.controllers.mpc.prediction import DISTURBANCE_SIZE, AxisPrediction
from slungload.controllers.mpc.soft_swing import slack_penalty
from slungload.plant.codegen import bind_buffer, compilation_enabled, compile_function, find_compiler
from slungload.plant.params import PlantParams

__all__ = ["RealTimeIterationMPC", "preparation_function", "slack_columns"]


def slack_columns(horizon: int) -> np.ndarray:
    """(4 N, 2): the columns of the slacks ``e_x``, ``e_y`` of the soft swing bound in the
    swing rows of x_1..x_N (per stage ``q_x``, ``-q_x``, ``q_y``, ``-q_y``, as
    `nonlinear.build_problem` orders them): row ``<= e`` of its axis."""
    return -np.kron(np.ones((horizon, 1)), np.kron(np.eye(2), np.ones((2, 1))))


def preparation_function(problem: ShootingProblem, Hx: np.ndarray, Hu: np.ndarray, C: np.ndarray,
                         soft_swing: bool = False) -> ca.Function:
    """``(w, p) -> (h, g0, g_x0, a, uba0, uba_x0, m)``: the condensed QP of one iteration
    from the iterate `w` of a `nonlinear.ShootingProblem` with parameters `p`.

    In the variables ``z = du`` (N*3,), with `soft_swing` ``z = (du, e_x, e_y)`` (the
    slacks of `slungload.controllers.mpc.soft_swing`, columns `slack_columns`): Hessian
    ``h``, gradient ``g0 + g_x0 dx_0``, rows ``a z <= uba0 - uba_x0 dx_0`` (the swing rows
    of x_1..x_N); ``m`` (N*nx, N*3+nx+1) maps ``[du, dx_0, 1]`` to ``dx_1..dx_N``. `Hx`
    (N, nx, nx) and `Hu` (N, 3, 3) are the cost Hessian's blocks, `C` (4, nx) the swing
    rows of one state (`_constant_blocks`).

    The state map is propagated forward, ``m_{k+1} = A_k m_k + [B_k at du_k, gap_k]``; the
    Hessian and gradient come from the backward recursions ``P_k = Hx_k + A_k' P_{k+1} A_k``
    and ``l_k = Hx_k c_k + gx_k + A_k' l_{k+1}`` as ``h_ij = B_i' P_{i+1} m_{i+1,j}`` (j <= i)
    and ``g_i = B_i' l_{i+1} + gu_i``, O(N^2) instead of forming ``m' Hx m`` (the N^2
    condensing of Frison, Kouzoupis, Joergensen, Diehl, "An efficient implementation of
    partial condensing for nonlinear model predictive control", CDC 2016).
    """
    nx, N = problem.nx, problem.horizon
    n_u = N * NU
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", NU)
    d = ca.SX.sym("d", DISTURBANCE_SIZE) if problem.disturbance is not None else None
    inputs = [x, u] + ([d] if d is not None else [])
    x_next = problem.step(*inputs)
    # Sparse Jacobians: the products below skip their structural zeros.
    stage = ca.Function("rti_stage", inputs, [x_next, ca.jacobian(x_next, x), ca.jacobian(x_next, u)])
    gradient = ca.Function("rti_gradient", [problem.w, problem.p], [ca.gradient(problem.cost, problem.w)])
    w = ca.MX.sym("w", problem.w.numel())
    p = ca.MX.sym("p", problem.p.numel())
    stages = ca.reshape(w[:N * (nx + NU)], nx + NU, N)
    X, U = stages[:nx, :], stages[nx:, :]
    X_next = ca.horzcat(X[:, 1:], w[N * (nx + NU):])
    args = [X, U] + ([ca.repmat(p[-DISTURBANCE_SIZE:], 1, N)] if d is not None else [])
    F, A_all, B_all = stage.map(N)(*args)
    gaps = F - X_next
    A = [A_all[:, k * nx:(k + 1) * nx] for k in range(N)]
    B = [B_all[:, k * NU:(k + 1) * NU] for k in range(N)]
    grad = gradient(w, p)
    gx = [grad[problem.x_index[k]] for k in range(N + 1)]
    gu = [grad[problem.u_index[k]] for k in range(N)]
    # m[k]: columns du (N*3), dx_0 (nx), constant (1); block k of du enters at k + 1.
    m = [ca.horzcat(ca.MX(nx, n_u), ca.MX(ca.DM.eye(nx)), ca.MX(nx, 1))]
    for k in range(N):
        placed = ca.horzcat(ca.MX(nx, k * NU), B[k], ca.MX(nx, n_u - (k + 1) * NU + nx), gaps[:, k])
        m.append(ca.mtimes(A[k], m[k]) + placed)
    Hx_dm = [ca.DM(ca.sparsify(ca.DM(block))) for block in Hx]   # Hx[k - 1] weighs x_k
    P: ca.DM | ca.MX = Hx_dm[N - 1]
    lam = ca.mtimes(Hx_dm[N - 1], m[N][:, -1]) + gx[N]
    # Every entry is set below, the last stage first.
    h_rows: list[ca.MX] = [ca.MX()] * N
    g0: list[ca.MX] = [ca.MX()] * N
    g_x0: list[ca.MX] = [ca.MX()] * N
    for i in range(N - 1, -1, -1):
        BP = ca.mtimes(B[i].T, P)
        h_rows[i] = ca.mtimes(BP, m[i + 1][:, :n_u])
        g_x0[i] = ca.mtimes(BP, m[i + 1][:, n_u:n_u + nx])
        g0[i] = ca.mtimes(B[i].T, lam) + gu[i]
        if i > 0:
            P = Hx_dm[i - 1] + ca.mtimes([A[i].T, P, A[i]])
            lam = ca.mtimes(Hx_dm[i - 1], m[i][:, -1]) + gx[i] + ca.mtimes(A[i].T, lam)
    lower = ca.vertcat(*h_rows)   # block row i holds h_ij for j <= i
    diagonal = ca.diagcat(*[h_rows[i][:, i * NU:(i + 1) * NU] for i in range(N)])
    h = lower + lower.T - diagonal + ca.DM(scipy.linalg.block_diag(*Hu))
    rows = ca.vertcat(*[ca.mtimes(ca.DM(C), m[k]) for k in range(1, N + 1)])
    swing_now = ca.vec(ca.mtimes(ca.DM(C), X_next))
    gradient0, gradient_x0, a = ca.vertcat(*g0), ca.vertcat(*g_x0), rows[:, :n_u]
    if soft_swing:
        slack_hessian, slack_gradient = slack_penalty(2)
        h = ca.diagcat(h, ca.DM(slack_hessian))
        gradient0 = ca.vertcat(gradient0, ca.DM(slack_gradient))
        gradient_x0 = ca.vertcat(gradient_x0, ca.MX(2, nx))
        a = ca.horzcat(a, ca.DM(slack_columns(N)))
    outputs = [h, gradient0, gradient_x0, a, -swing_now - rows[:, -1], rows[:, n_u:n_u + nx], ca.vertcat(*m[1:])]
    # Dense outputs: the arrays bound to the buffers take every entry, structural zeros too.
    return ca.Function("rti_prepare", [w, p], [ca.densify(o) for o in outputs], ["w", "p"],
                       ["h", "g0", "g_x0", "a", "uba0", "uba_x0", "m"])


def _constant_blocks(problem: ShootingProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cost Hessian's state blocks (N, nx, nx) for x_1..x_N and input blocks (N, 3, 3),
    and the swing rows' state matrix (4, nx); raises if the cost is not quadratic, not
    stage-wise, or the swing rows are not linear and homogeneous in the state."""
    w, p = problem.w, problem.p
    hessian = ca.hessian(problem.cost, w)[0]
    swing = problem.g[problem.swing_rows.ravel()]
    swing_jacobian = ca.jacobian(swing, w)
    if ca.depends_on(hessian, ca.vertcat(w, p)) or ca.depends_on(swing_jacobian, w):
        raise ValueError("real-time iteration needs a quadratic cost and linear swing rows")
    H = np.array(ca.Function("hessian", [], [hessian])()["o0"])
    C = np.array(ca.Function("swing", [], [swing_jacobian])()["o0"])
    offset = np.array(ca.Function("offset", [w, p], [swing])(np.zeros(w.numel()), np.zeros(p.numel())))
    x_index, u_index = problem.x_index, problem.u_index
    Hx = np.stack([H[np.ix_(i, i)] for i in x_index[1:]])
    Hu = np.stack([H[np.ix_(i, i)] for i in u_index])
    blocks = np.zeros_like(H)
    for i in list(x_index) + list(u_index):
        blocks[np.ix_(i, i)] = H[np.ix_(i, i)]
    C0 = C[:4, x_index[1]]
    stagewise = np.allclose(C, np.kron(np.eye(problem.horizon), C0) @ np.eye(w.numel())[x_index[1:].ravel()])
    if not (np.array_equal(blocks, H) and stagewise and not offset.any()):
        raise ValueError("real-time iteration needs a stage-wise cost and homogeneous stage-wise swing rows")
    return Hx, Hu, C0


class RealTimeIterationMPC:
    """The NLP of `slungload.controllers.mpc.nonlinear` by one SQP iteration a step (module
    docstring); `solve` as `NonlinearMPC.solve`.

    `model` the nominal model; `horizontal`, `vertical` the `prediction.AxisPrediction`;
    `options` the `MPCOptions`; `dt_s` the prediction step (s); `compiled` False keeps the
    preparation in CasADi's interpreter. Attributes: `compiled` (whether the generated
    C code runs), `soft_swing` (``swing_constraint = "soft"``), `relaxed_steps` (steps
    whose plan exceeds the soft bound), `solve_ns`, `prepare_ns`, `feedback_ns` (per
    step, ns).
    """

    def __init__(self, model: PlantParams, horizontal: AxisPrediction, vertical: AxisPrediction, options: MPCOptions,
                 dt_s: float, compiled: bool = True) -> None:
        self.problem = problem = build_problem(model, horizontal, vertical, options, dt_s)
        self.horizon = N = problem.horizon
        self.nx = nx = problem.nx
        self.length = problem.cable_length_m
        self.max_accel = problem.max_accel_mps2
        self.max_swing_rad = problem.max_swing_rad
        self.soft_swing = options.swing_constraint == "soft"
        self._n_u = n_u = N * NU
        n_z = n_u + (2 if self.soft_swing else 0)   # the QP's variables: du, then the slacks
        rows = 4 * N
        self._cols = cols = n_u + nx + 1
        Hx, Hu, C = _constant_blocks(problem)
        function = preparation_function(problem, Hx, Hu, C, self.soft_swing)
        native = None
        if compiled and compilation_enabled():
            compiler = find_compiler()
            if compiler is None:
                warnings.warn("no C compiler found (set CC): the real-time iteration MPC's preparation runs in "
                              "CasADi's interpreter", RuntimeWarning, stacklevel=2)
            else:
                native = compile_function(function, "real-time iteration MPC", compiler)
        self.compiled = native is not None
        self._prepare_function = native if native is not None else function
        self._qp = ca.conic("rti_qp", "daqp", {"h": ca.Sparsity.dense(n_z, n_z), "a": ca.Sparsity.dense(rows, n_z)},
                            {"error_on_fail": False})
        # Arrays bound once to CasADi buffers, column-major: `_a` (n_z, rows) holds the QP's
        # rows transposed, `_m` (cols, N*nx) the state map transposed. The preparation
        # writes the QP's Hessian and rows straight into the arrays the QP reads. A buffer
        # must not outlive its Function or arrays, so this object keeps all of them.
        self._w_in = np.zeros(problem.w.numel())
        self._p_in = np.zeros(problem.p.numel())
        self._h = np.zeros((n_z, n_z))
        self._g0 = np.zeros(n_z)
        self._g_x0 = np.zeros((nx, n_z))
        self._a = np.zeros((n_z, rows))
        self._uba0 = np.zeros(rows)
        self._uba_x0 = np.zeros((nx, rows))
        self._m = np.zeros((cols, N * nx))
        self._prep_buffer, self._prep_eval = bind_buffer(
            self._prepare_function, [self._w_in, self._p_in],
            [a.reshape(-1) for a in (self._h, self._g0, self._g_x0, self._a, self._uba0, self._uba_x0, self._m)])
        self._g = np.zeros(n_z)
        self._lba = np.full(rows, -np.inf)
        self._uba = np.zeros(rows)
        self._lbx = np.zeros(n_z)
        self._ubx = np.full(n_z, np.inf)   # `prepare` sets du's bounds; the slacks' stay [0, inf)
        self._z = np.zeros(n_z)
        self._qp_out = [np.zeros(1), np.zeros(rows), np.zeros(n_z)]
        self._qp_zero = [np.zeros(n_z), np.zeros(n_z), np.zeros(rows), np.zeros(0), np.zeros(0)]
        self._qp_buffer, self._qp_eval = bind_buffer(
            self._qp, [a.reshape(-1) for a in (self._h, self._g, self._a, self._lba, self._uba, self._lbx, self._ubx,
                                               *self._qp_zero)], [self._z] + self._qp_out)
        self._step = np.zeros(cols)
        self._step[-1] = 1.0
        self.reset()

    def reset(self) -> None:
        """Forget the iterate, the solve times and the relaxed steps."""
        self._w: np.ndarray | None = None
        self._prepared: np.ndarray | None = None
        self.relaxed_steps = 0
        self.solve_ns: list[int] = []
        self.prepare_ns: list[int] = []
        self.feedback_ns: list[int] = []
        self.iterations: list[int] = []

    @property
    def plan(self) -> np.ndarray | None:
        """The current iterate ``w`` (x_0, u_0, ..., x_N stage by stage), None without one."""
        return self._w

    def set_plan(self, w: np.ndarray | None) -> None:
        """Start the next step from an iterate, e.g. a converged solution.

        Parameters
        ----------
        w : numpy.ndarray or None
            The iterate, ordered as `plan`; None forgets it.
        """
        self._w = None if w is None else np.array(w, dtype=float)

    def prepare(self, w_bar: np.ndarray, preview: np.ndarray, disturbance: np.ndarray | None = None) -> None:
        """Preparation phase: linearise and condense at `w_bar` (module docstring).

        Parameters
        ----------
        w_bar : numpy.ndarray
            The linearisation point, ordered as `plan`.
        preview : numpy.ndarray
            (N+2, 9) reference position (m), velocity (m/s), acceleration (m/s^2) at
            ``t + k dt``.
        disturbance : numpy.ndarray, optional
            (8,) disturbance estimate, with ``offset_free`` only.
        """
        N = self.horizon
        self._w_in[:] = w_bar
        self._p_in[:9 * (N + 2)] = preview.ravel()
        if disturbance is not None:
            self._p_in[9 * (N + 2):] = disturbance
        self._prep_eval()
        u_bar = w_bar[self.problem.u_index.ravel()]
        np.subtract(-self.max_accel, u_bar, out=self._lbx[:self._n_u])
        np.subtract(self.max_accel, u_bar, out=self._ubx[:self._n_u])
        self._prepared = w_bar

    def feedback(self, x0: np.ndarray) -> tuple[np.ndarray, bool]:
        """Feedback phase: one QP on the prepared data; updates the iterate (drops it on failure).

        Parameters
        ----------
        x0 : numpy.ndarray
            (nx,) measured NLP state (`nonlinear.initial_state`).

        Returns
        -------
        tuple of (numpy.ndarray, bool)
            The first action (3,) m/s^2, and whether the QP gave a feasible step.
        """
        w_bar = self._prepared
        if w_bar is None:
            raise RuntimeError("feedback needs a preparation first")
        self._prepared = None
        x_index, u_index = self.problem.x_index, self.problem.u_index
        dx0 = x0 - w_bar[x_index[0]]
        np.add(self._g0, dx0 @ self._g_x0, out=self._g)
        np.subtract(self._uba0, dx0 @ self._uba_x0, out=self._uba)
        self._qp_eval()
        z = self._z
        violation = max(np.max(z @ self._a - self._uba), np.max(z - self._ubx), np.max(self._lbx - z))
        if not (np.isfinite(z).all() and violation <= FEASIBILITY_TOL):
            self._w = None
            return np.zeros(NU), False
        if self.soft_swing and z[self._n_u:].max() > FEASIBILITY_TOL:
            self.relaxed_steps += 1
        du = z[:self._n_u]
        self._step[:self._n_u] = du
        self._step[self._n_u:-1] = dx0
        w = w_bar.copy()
        w[x_index[0]] = x0
        w[x_index[1:].ravel()] += self._step @ self._m
        w[u_index.ravel()] += du
        self._w = w
        return w[u_index[0]].copy(), True

    def iterate(self, x0: np.ndarray, preview: np.ndarray, disturbance: np.ndarray | None = None,
                w_bar: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
        """One SQP iteration, unshifted: `prepare` at `w_bar`, then `feedback` for `x0`.

        Parameters
        ----------
        x0 : numpy.ndarray
            (nx,) NLP state.
        preview, disturbance
            As in `prepare`.
        w_bar : numpy.ndarray, optional
            Where to linearise; default the current iterate, or without one
            `nonlinear.cold_start`.

        Returns
        -------
        tuple of (numpy.ndarray, bool)
            As `feedback`.
        """
        if w_bar is None:
            w_bar = self._w if self._w is not None else cold_start(self.problem, x0)
        self.prepare(w_bar, preview, disturbance)
        return self.feedback(x0)

    def solve(self, state: np.ndarray, preview: np.ndarray, u_prev: np.ndarray,
              disturbance: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
        """One control step: shift the iterate, `prepare`, then `feedback` for the measured state.

        Parameters
        ----------
        state : numpy.ndarray
            Per-axis state as in `NonlinearMPC.solve`.
        preview : numpy.ndarray
            As in `prepare`.
        u_prev : numpy.ndarray
            (3,) previous command, m/s^2 (unused: no rate bound here).
        disturbance : numpy.ndarray, optional
            As in `prepare`.

        Returns
        -------
        tuple of (numpy.ndarray, bool)
            The first action (3,) m/s^2, and whether the step was feasible (a swing
            beyond a hard bound is not).
        """
        started = time.perf_counter_ns()
        x0 = initial_state(self.problem, state, within_bound=not self.soft_swing)
        if x0 is None:
            self._w = None
            self.iterations.append(0)
            self.prepare_ns.append(0)
            self.feedback_ns.append(0)
            self.solve_ns.append(time.perf_counter_ns() - started)
            return np.zeros(NU), False
        w_bar = shifted(self.problem, self._w) if self._w is not None else cold_start(self.problem, x0)
        self.prepare(w_bar, preview, disturbance)
        prepared = time.perf_counter_ns()
        u, ok = self.feedback(x0)
        done = time.perf_counter_ns()
        self.iterations.append(1)
        self.prepare_ns.append(prepared - started)
        self.feedback_ns.append(done - prepared)
        self.solve_ns.append(done - started)
        return u, ok
