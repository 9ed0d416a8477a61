"""The per-step arithmetic of `LSPIAgent` as one CasADi SX Function (the hot path).

NumPy spends about a microsecond of call overhead on each small operation and one agent
step needs about 45 of them. This Function does a whole step's arithmetic for all B
agents in one call of CasADi's virtual machine on preallocated buffers: scale and clip
the state, Chebyshev features ``psi(x)`` (with inactive variables), the greedy action
(closed form for M = 2, see `greedy._quadratic_maximum`), the features of the next
state and the greedy action there, ``diff = phi_prev - gamma phi(x, h(x))`` for the
statistics update, and the features of the action actually taken (greedy, or an
exploratory one chosen by the caller). It is used only for M = 2 and the exact greedy
action; other settings take the NumPy path, which computes the same quantities.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from slungload.controllers.lspi.basis import ChebyshevBasis
from slungload.plant.codegen import bind_buffer

__all__ = [
    "build_step_function",
    "StepKernel",
]


def _chebyshev(xi: ca.SX, order: int) -> list[ca.SX]:
    values = [ca.SX(1.0), xi]
    for _ in range(1, order):
        values.append(2.0 * xi * values[-1] - values[-2])
    return values[: order + 1]


def _kron(left: list[ca.SX], right: list[ca.SX]) -> list[ca.SX]:
    return [a * b for a in left for b in right]


def _features(action: ca.SX, lo: float, hi: float, psi: list[ca.SX]) -> list[ca.SX]:
    """phi(x, u): the action's Chebyshev terms (order 2, ``u`` scaled from [lo, hi] to [-1, 1]) times psi(x)."""
    a_bar = -1.0 + 2.0 * (action - lo) / (hi - lo)
    return _kron(_chebyshev(a_bar, 2), psi)


def build_step_function(basis: ChebyshevBasis, gamma: float) -> ca.Function:
    """``step(x, theta, improved, explore, u_explore, phi_prev) -> (u, phi_taken, diff)``.

    Shapes (flattened row-major): x (B d), theta (B n), improved (1; 0 means the initial
    policy, the middle of U), explore and u_explore (B), phi_prev (B n); outputs u (B),
    phi_taken (B n), diff (B n).

    Parameters
    ----------
    basis : ChebyshevBasis
        The features (action order 2).
    gamma : float
        The discount, baked into ``diff = phi_prev - gamma phi_next``.

    Returns
    -------
    casadi.Function
        The step function.
    """
    if basis.action_order != 2:
        raise ValueError("the SX step kernel supports action_order = 2 only")
    b, d, n, ns = basis.agents, basis.state_dim, basis.n, basis.n_state
    x = ca.SX.sym("x", b * d)
    theta = ca.SX.sym("theta", b * n)
    improved = ca.SX.sym("improved")
    explore = ca.SX.sym("explore", b)
    u_explore = ca.SX.sym("u_explore", b)
    phi_prev = ca.SX.sym("phi_prev", b * n)
    orders, active = basis.state_orders, basis.active
    assert active is not None  # the basis turned None into the all-true mask
    u_out, taken_out, diff_out = [], [], []
    for i in range(b):
        psi: list[ca.SX] = [ca.SX(1.0)]
        for j in range(d):
            lo, hi = basis.state_lo[i, j], basis.state_hi[i, j]
            xi = ca.fmax(ca.fmin(-1.0 + 2.0 * (x[i * d + j] - lo) / (hi - lo), 1.0), -1.0)
            values = _chebyshev(xi, orders[j]) if active[i, j] else [ca.SX(1.0)] + [ca.SX(0.0)] * orders[j]
            psi = _kron(psi, values)
        assert len(psi) == ns
        c = [sum(theta[i * n + a * ns + s] * psi[s] for s in range(ns)) for a in range(3)]
        concave = c[2] < 0.0
        vertex = ca.fmax(ca.fmin(c[1] / ca.if_else(concave, -4.0 * c[2], 1.0), 1.0), -1.0)
        u_bar = ca.if_else(concave, vertex, ca.if_else(c[1] > 0.0, 1.0, -1.0))
        u_bar = ca.if_else(improved > 0.0, u_bar, 0.0)
        lo_u, hi_u = basis.action_lo[i], basis.action_hi[i]
        u_greedy = ca.fmin(lo_u + (u_bar + 1.0) * (0.5 * (hi_u - lo_u)), hi_u)
        u = ca.if_else(explore[i] > 0.0, u_explore[i], u_greedy)
        phi_next = _features(u_greedy, lo_u, hi_u, psi)
        taken = _features(u, lo_u, hi_u, psi)
        u_out.append(u)
        taken_out += taken
        diff_out += [phi_prev[i * n + k] - gamma * phi_next[k] for k in range(n)]
    return ca.Function("lspi_step", [x, theta, improved, explore, u_explore, phi_prev],
                       [ca.vertcat(*u_out), ca.vertcat(*taken_out), ca.vertcat(*diff_out)])


class StepKernel:
    """`build_step_function` bound to preallocated NumPy buffers (a call allocates nothing).

    Write the inputs into the public arrays, call `evaluate`, read the outputs. The
    CasADi buffer object is kept alive as long as the kernel (it must outlive its use).

    Parameters
    ----------
    basis : ChebyshevBasis
        The features (action order 2).
    gamma : float
        The discount.
    """

    def __init__(self, basis: ChebyshevBasis, gamma: float) -> None:
        b, d, n = basis.agents, basis.state_dim, basis.n
        self.function = build_step_function(basis, gamma)
        self.x = np.zeros((b, d))
        self.theta = np.zeros((b, n))
        self.improved = np.zeros(1)
        self.explore = np.zeros(b)
        self.u_explore = np.zeros(b)
        self.phi_prev = np.zeros((b, n))
        self.u = np.zeros(b)
        self.phi_taken = np.zeros((b, n))
        self.diff = np.zeros((b, n))
        self._buffer, self.evaluate = bind_buffer(
            self.function, [a.reshape(-1) for a in (self.x, self.theta, self.improved, self.explore, self.u_explore,
                                                    self.phi_prev)],
            [a.reshape(-1) for a in (self.u, self.phi_taken, self.diff)])
