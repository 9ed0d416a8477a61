"""Condensed (state-eliminated) QP of one axis of the linear MPC.

With ``x_{k+1} = Ad x_k + Bd u_k`` the predicted states ``X = [x_1; ...; x_N]`` are
``X = Phi x_0 + Gamma u`` (``u = [u_0 ... u_{N-1}]``). The cost

    sum_{k=0}^{N-1} (x_k - r_k)' Q (x_k - r_k) + R (u_k - ur_k)^2  +  (x_N - r_N)' P (x_N - r_N)

is, up to a constant, ``1/2 u' H u + g' u`` with

    H = 2 (Gamma' Qbar Gamma + R I),   g = G_x x_0 - G_r [r_1; ...; r_N] - 2 R ur,
    G_x = 2 Gamma' Qbar Phi,   G_r = 2 Gamma' Qbar,   Qbar = blkdiag(Q, ..., Q, P).

With ``P`` the DARE solution and no active constraint, the minimiser's first entry is
the LQR action (Bellman's principle), which the tests check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = [
    "CondensedAxis",
    "condense",
    "difference_matrix",
    "disturbance_response",
]


@dataclass(frozen=True)
class CondensedAxis:
    """Matrices of one axis' condensed QP for horizon ``N`` (see module docstring).

    Parameters
    ----------
    Phi : numpy.ndarray
        (N n, n): the predicted states' response to the initial state.
    Gamma : numpy.ndarray
        (N n, N): their response to the inputs.
    H : numpy.ndarray
        (N, N): the QP's Hessian.
    G_x : numpy.ndarray
        (N, n): the gradient's part in the initial state.
    G_r : numpy.ndarray
        (N, N n): the gradient's part in the reference states.
    r_input : float
        The input weight ``R``.
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    H: np.ndarray
    G_x: np.ndarray
    G_r: np.ndarray
    r_input: float


def condense(Ad: np.ndarray, Bd: np.ndarray, Q: np.ndarray, R: np.ndarray, P: np.ndarray,
             horizon: int) -> CondensedAxis:
    """The condensed QP of ``x+ = Ad x + Bd u`` (single input) over `horizon` steps.

    Parameters
    ----------
    Ad, Bd : numpy.ndarray
        The discrete model (n, n), (n, 1).
    Q, R, P : numpy.ndarray
        Stage state and input weights and the terminal weight.
    horizon : int
        N.

    Returns
    -------
    CondensedAxis
        The QP's matrices.
    """
    n = Ad.shape[0]
    powers = [np.eye(n)]
    for _ in range(horizon):
        powers.append(Ad @ powers[-1])
    Phi = np.vstack(powers[1:])
    Gamma = np.zeros((horizon * n, horizon))
    for k in range(1, horizon + 1):
        for j in range(k):
            Gamma[(k - 1) * n:k * n, j] = (powers[k - 1 - j] @ Bd)[:, 0]
    Qbar = scipy.linalg.block_diag(*([Q] * (horizon - 1) + [P]))
    r_input = float(R[0, 0])
    H = 2.0 * (Gamma.T @ Qbar @ Gamma + r_input * np.eye(horizon))
    H = 0.5 * (H + H.T)
    G_r = 2.0 * Gamma.T @ Qbar
    return CondensedAxis(Phi, Gamma, H, G_r @ Phi, G_r, r_input)


def difference_matrix(horizon: int) -> np.ndarray:
    """The difference operator of a plan.

    Parameters
    ----------
    horizon : int
        N.

    Returns
    -------
    numpy.ndarray
        ``D`` (N, N) with ``(D u)_k = u_k - u_{k-1}`` for k >= 1 and ``(D u)_0 = u_0`` (the
        previous command enters the bounds of row 0).
    """
    return np.eye(horizon) - np.eye(horizon, k=-1)


def disturbance_response(Ad: np.ndarray, Ed: np.ndarray, horizon: int) -> np.ndarray:
    """The predicted states' response to a disturbance ``d`` held constant,
    ``x_{k+1} = Ad x_k + Bd u_k + Ed d`` (``x_k`` gets ``sum_{j<k} Ad^j Ed d``).

    Parameters
    ----------
    Ad, Ed : numpy.ndarray
        The discrete model's state matrix (n, n) and disturbance input (n, n_d).
    horizon : int
        N.

    Returns
    -------
    numpy.ndarray
        ``Phi_d`` (N n, n_d) with ``[x_1; ...; x_N] += Phi_d d``.
    """
    n = Ad.shape[0]
    blocks, total, power = [], np.zeros_like(Ed), np.eye(n)
    for _ in range(horizon):
        total = total + power @ Ed
        blocks.append(total)
        power = Ad @ power
    return np.vstack(blocks)
