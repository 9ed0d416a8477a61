"""Greedy actions of a Chebyshev Q-function: ``argmax_u sum_a c_a T_a(u_bar)`` on ``[-1, 1]``.

For a fixed state, ``Q(x, u) = phi(x, u)^T theta = sum_a c_a(x) T_a(u_bar)`` with
``c_a(x) = psi(x)^T theta_a`` is a polynomial of degree M in the scaled action. Its
maximum over ``[-1, 1]`` lies at an endpoint or at a real root of its derivative, so
the exact greedy action compares those candidates (closed forms for M <= 3, above that
the eigenvalues of the derivative's companion matrices). A dense grid is available only as an explicit
option (`grid_maximum`), for comparison.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial import chebyshev as cheb

__all__ = [
    "cheb_to_power",
    "exact_maximum",
    "grid_maximum",
]


@lru_cache(maxsize=16)
def cheb_to_power(order: int) -> np.ndarray:
    """The change of basis from Chebyshev to power coefficients.

    Parameters
    ----------
    order : int
        M.

    Returns
    -------
    numpy.ndarray
        ``C`` (M + 1, M + 1) with ``power_coeffs = cheb_coeffs @ C`` (lowest degree first).
    """
    out = np.zeros((order + 1, order + 1))
    for a in range(order + 1):
        unit = np.zeros(order + 1)
        unit[a] = 1.0
        p = cheb.cheb2poly(unit)
        out[a, : p.size] = p
    out.setflags(write=False)
    return out


def _horner(power: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Values of the polynomials ``power`` (B, M + 1) at candidate points ``u`` (B, K)."""
    out = np.broadcast_to(power[:, -1:], u.shape).copy()
    for j in range(power.shape[1] - 2, -1, -1):
        out *= u
        out += power[:, j : j + 1]
    return out


def _critical_points(power: np.ndarray) -> np.ndarray:
    """Real roots of the derivative in ``[-1, 1]`` (B, K); missing roots are -1 (an endpoint)."""
    b, m1 = power.shape
    order = m1 - 1
    deriv = power[:, 1:] * np.arange(1, m1)  # d_j = (j + 1) p_{j+1}, j = 0 .. M-1
    if order == 1:
        return np.full((b, 1), -1.0)
    if order == 2:
        d0, d1 = deriv[:, 0], deriv[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            root = np.where(d1 != 0.0, -d0 / d1, -1.0)
        return np.clip(root, -1.0, 1.0)[:, None]
    if order == 3:
        c, bq, a = deriv[:, 0], deriv[:, 1], deriv[:, 2]
        disc = bq * bq - 4.0 * a * c
        sq = np.sqrt(np.maximum(disc, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            # Numerically stable quadratic roots: q = -(b + sign(b) sqrt(disc)) / 2.
            q = -0.5 * (bq + np.where(bq >= 0.0, sq, -sq))
            r1 = np.where(a != 0.0, q / a, np.where(bq != 0.0, -c / bq, -1.0))
            r2 = np.where(q != 0.0, c / q, -1.0)
        real = disc >= 0.0
        roots = np.stack([np.where(real, r1, -1.0), np.where(real, r2, -1.0)], axis=1)
        return np.clip(np.nan_to_num(roots, nan=-1.0, posinf=1.0, neginf=-1.0), -1.0, 1.0)
    # Degree >= 3: eigenvalues of the companion matrices, all agents in one call. A
    # negligible leading coefficient (which would overflow the companion) goes to
    # numpy.roots, which drops leading zeros.
    lead = deriv[:, -1]
    ok = np.abs(lead) > 1e-12 * np.abs(deriv).max(axis=1)
    out = np.full((b, order - 1), -1.0)
    if ok.any():
        monic = deriv[ok, :-1] / lead[ok, None]
        k = order - 1
        companion = np.zeros((monic.shape[0], k, k))
        companion[:, 1:, :-1] = np.eye(k - 1)
        companion[:, :, -1] = -monic
        roots = np.linalg.eigvals(companion)
        real = np.abs(roots.imag) <= 1e-9 * (1.0 + np.abs(roots.real))
        out[ok] = np.where(real, np.clip(roots.real, -1.0, 1.0), -1.0)
    for i in np.flatnonzero(~ok):
        d = deriv[i].copy()
        d[np.abs(d) < 1e-13 * np.abs(d).max(initial=0.0)] = 0.0
        roots = np.roots(d[::-1]) if np.any(d != 0.0) else np.empty(0)
        real_roots = roots[np.abs(roots.imag) <= 1e-9 * (1.0 + np.abs(roots.real))].real
        out[i, : real_roots.size] = np.clip(real_roots, -1.0, 1.0)
    return out


def _quadratic_maximum(c: np.ndarray) -> np.ndarray:
    """`exact_maximum` for M = 2 in closed form: ``q(u) = c0 - c2 + c1 u + 2 c2 u^2``.

    The vertex ``-c1 / (4 c2)`` is the maximum when ``c2 < 0`` (clipped to the interval);
    otherwise the better endpoint, ``sign(c1)`` (ties to -1).
    """
    c1, c2 = c[:, 1], c[:, 2]
    concave = c2 < 0.0
    with np.errstate(over="ignore"):  # a vanishing c2 < 0 gives +-inf, clipped next
        vertex = c1 / np.where(concave, -4.0 * c2, 1.0)
    np.minimum(vertex, 1.0, out=vertex)
    np.maximum(vertex, -1.0, out=vertex)
    return np.where(concave, vertex, np.where(c1 > 0.0, 1.0, -1.0))


def exact_maximum(cheb_coeffs: np.ndarray) -> np.ndarray:
    """The scaled actions maximising ``sum_a c_a T_a(u)`` on ``[-1, 1]``.

    Candidates are both endpoints and the derivative's real roots in the interval; ties
    go to the first candidate (the lower endpoint).

    Parameters
    ----------
    cheb_coeffs : numpy.ndarray
        (B, M + 1) Chebyshev coefficients ``c_a``.

    Returns
    -------
    numpy.ndarray
        (B,) scaled actions in ``[-1, 1]``.
    """
    if cheb_coeffs.shape[1] == 3:
        return _quadratic_maximum(cheb_coeffs)
    # Scaling each polynomial by a positive number moves none of its maxima.
    scale = np.abs(cheb_coeffs).max(axis=1, keepdims=True)
    scaled = cheb_coeffs / np.where(scale > 0.0, scale, 1.0)
    power = scaled @ cheb_to_power(cheb_coeffs.shape[1] - 1)
    b = power.shape[0]
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        crit = _critical_points(power)
    candidates = np.empty((b, crit.shape[1] + 2))
    candidates[:, 0] = -1.0
    candidates[:, 1] = 1.0
    candidates[:, 2:] = crit
    values = _horner(power, candidates)
    return candidates[np.arange(b), np.argmax(values, axis=1)]


def grid_maximum(cheb_coeffs: np.ndarray, points: int) -> np.ndarray:
    """Like `exact_maximum` but over evenly spaced scaled actions.

    Parameters
    ----------
    cheb_coeffs : numpy.ndarray
        (B, M + 1) Chebyshev coefficients.
    points : int
        Grid points in ``[-1, 1]``.

    Returns
    -------
    numpy.ndarray
        (B,) the best grid points.
    """
    grid = np.linspace(-1.0, 1.0, points)
    values = cheb.chebval(grid, cheb_coeffs.T, tensor=True)  # (B, points)
    return grid[np.argmax(values, axis=1)]
