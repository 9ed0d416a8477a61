"""The lifted (trial-domain) model and update of iterative learning control.

Lifted form (Bristow, Tharayil and Alleyne, "A survey of iterative learning control",
IEEE Control Systems Magazine 26(3), 2006, "Lifted-system representation"): over a trial
of N control steps an axis' feedforward ``u = (u_0 .. u_{N-1})`` (m/s^2) moves the load
position at steps ``1 .. N`` by ``T u``, with ``T`` the lower-triangular Toeplitz matrix
of the closed loop's impulse response (its Markov parameters ``h_0, h_1, ..``: the
response at step ``k + 1 + m`` to a unit feedforward at step ``k``). The error
``e = r - y`` of trial j is then ``e_j = d - T u_j``, ``d`` what the trial would leave
without feedforward (the same every trial of the same trajectory).

Norm-optimal update (Amann, Owens and Rogers, "Iterative learning control for discrete-
time systems with exponential rate of convergence", IEE Proc. Control Theory Appl. 143(2),
1996; Bristow et al. 2006, "Norm-optimal design"): ``u_{j+1} - u_j`` minimises
``|e_{j+1}|^2 + rho |u_{j+1} - u_j|^2``, so ``L = (T^T T + rho I)^{-1} T^T``; a learning
gain ``gamma`` scales the step, and the Q-filter ``Q`` (zero-phase low-pass) acts on
the result::

    u_{j+1} = Q (u_j + gamma L e_j)

Robustness (monotone) condition on the model (Bristow et al. 2006, "Monotonic
convergence": ``||Q (I - L T)||_2 < 1``): ``L T`` is symmetric with eigenvalues
``s_i^2 / (s_i^2 + rho)`` (``s_i`` the singular values of ``T``), so
``||I - gamma L T||_2 < 1`` holds exactly when ``0 < gamma < 2 (1 + rho / s_max^2)``
(T is nonsingular when ``h_0 != 0``: 1.05e-7 m per m/s^2 for the Hummingbird at 50 Hz,
so its smallest singular values, the directions learned slowest, are tiny); the
Q-filter here is symmetric with ``||Q||_2 = 1`` (`q_filter_gains`), so
``||Q (I - gamma L T)||_2 <= ||Q||_2 ||I - gamma L T||_2 < 1``: the feedforward's
distance to its fixed point shrinks every trial on the model. The leading block of
``T`` (a shorter trial) has a largest singular value no larger than ``T``'s, so the
condition at N holds for every shorter trial too.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.fft
import scipy.linalg
import scipy.sparse.linalg

__all__ = [
    "LiftedAxis",
    "gain_limit",
    "lifted_matrix",
    "q_filter",
    "q_filter_gains",
]


def lifted_matrix(markov: np.ndarray) -> np.ndarray:
    """The lifted lower-triangular Toeplitz matrix ``T[i, j] = h_{i - j}`` (i >= j).

    Parameters
    ----------
    markov : numpy.ndarray
        (N,) Markov parameters ``h_0 .. h_{N-1}`` (m per m/s^2).

    Returns
    -------
    numpy.ndarray
        (N, N) ``T``.
    """
    h = np.asarray(markov, dtype=float)
    return np.tril(scipy.linalg.toeplitz(h, np.zeros_like(h)))


def q_filter_gains(cutoff_hz: float | None, steps: int, dt_s: float) -> np.ndarray:
    """The Q-filter's gains on the cosine modes of a trial of `steps` steps: a zero-phase
    Gaussian low-pass ``2^(-(f / f_c)^2 / 2)`` (-3 dB at `cutoff_hz`) at the mode
    frequencies ``f_k = k / (2 N dt)``, ``k = 0 .. N-1``; all ones for None (no filter).

    Filtering on the orthonormal DCT-II (`q_filter`) is the symmetric convolution of the
    trial's mirror extension (Martucci, IEEE Trans. Signal Process. 42(5), 1994), so the
    trial's ends are filtered like its middle and a constant passes unchanged; the lifted
    filter ``Q = C^T diag(g) C`` is symmetric with ``||Q||_2 = max g = 1``.

    Parameters
    ----------
    cutoff_hz : float or None
        The -3 dB frequency (Hz), > 0.
    steps : int
        N, the trial's length in steps.
    dt_s : float
        The control step (s).

    Returns
    -------
    numpy.ndarray
        (N,) gains in (0, 1], the first 1.
    """
    if cutoff_hz is None:
        return np.ones(steps)
    frequency_hz = np.arange(steps) / (2.0 * steps * dt_s)
    return np.exp2(-0.5 * (frequency_hz / cutoff_hz) ** 2)


def q_filter(gains: np.ndarray, signal: np.ndarray) -> np.ndarray:
    """``Q u``: `signal`'s orthonormal DCT-II scaled by `gains` and transformed back.

    Parameters
    ----------
    gains : numpy.ndarray
        (N,) from `q_filter_gains`.
    signal : numpy.ndarray
        (N,) one axis' feedforward.

    Returns
    -------
    numpy.ndarray
        (N,) filtered.
    """
    if np.all(gains == 1.0):
        return np.array(signal, dtype=float)
    return scipy.fft.idct(gains * scipy.fft.dct(signal, type=2, norm="ortho"), type=2, norm="ortho")


def gain_limit(markov: np.ndarray, input_weight: float) -> float:
    """The largest learning gain of the monotone condition: ``2 (1 + rho / s_max^2)``,
    ``s_max`` the largest singular value of the lifted ``T`` of `markov` (module docstring).

    Parameters
    ----------
    markov : numpy.ndarray
        (N,) Markov parameters.
    input_weight : float
        ``rho`` (s^4), >= 0.

    Returns
    -------
    float
        The bound (the gain must lie strictly between 0 and it); inf when ``T`` is zero.
    """
    T = lifted_matrix(markov)
    if not np.any(T):
        return math.inf
    if T.shape[0] <= 64:
        s_max = float(np.linalg.norm(T, 2))
    else:
        # One singular value by Lanczos: a few dozen products with T instead of a full SVD.
        s_max = float(scipy.sparse.linalg.svds(T, k=1, return_singular_vectors=False,
                                               random_state=np.random.default_rng(0))[0])
    return 2.0 * (1.0 + input_weight / s_max ** 2)


@dataclass
class LiftedAxis:
    """One axis' norm-optimal update on its lifted model, with the factorisation of
    ``T^T T + rho I`` kept per trial length (a trial cut short learns over what it flew).

    Parameters
    ----------
    markov : numpy.ndarray
        (N,) Markov parameters of the trial (`lifted_matrix`).
    input_weight : float
        ``rho`` (s^4), >= 0.
    learning_gain : float
        ``gamma``.
    cutoff_hz : float or None
        The Q-filter's -3 dB frequency (`q_filter_gains`); None: no filter.
    dt_s : float
        The control step (s).
    """

    markov: np.ndarray
    input_weight: float
    learning_gain: float
    cutoff_hz: float | None
    dt_s: float

    def __post_init__(self) -> None:
        self._factors: dict[int, tuple[np.ndarray, Callable[[np.ndarray], np.ndarray], np.ndarray]] = {}

    def _factor(self, n: int) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray], np.ndarray]:
        """T's n x n block, the solve with ``T^T T + rho I`` and the Q-filter's gains of n steps."""
        if n not in self._factors:
            T = lifted_matrix(self.markov[:n])
            normal = T.T @ T + self.input_weight * np.eye(n)
            factor = scipy.linalg.cho_factor(normal)
            self._factors[n] = (T, lambda rhs: scipy.linalg.cho_solve(factor, rhs),
                                q_filter_gains(self.cutoff_hz, n, self.dt_s))
        return self._factors[n]

    def update(self, feedforward: np.ndarray, error: np.ndarray) -> np.ndarray:
        """``Q (u + gamma (T^T T + rho I)^{-1} T^T e)`` over the first ``n = error.size``
        steps (T's principal n x n block); the entries after them are left as they are.

        Parameters
        ----------
        feedforward : numpy.ndarray
            (N,) this trial's feedforward, m/s^2.
        error : numpy.ndarray
            (n,) the load error at steps ``1 .. n`` of the trial, m (n <= N).

        Returns
        -------
        numpy.ndarray
            (N,) the next trial's feedforward.
        """
        n = error.size
        out = np.array(feedforward, dtype=float)
        if n == 0:
            return out
        T, solve, gains = self._factor(n)
        step = solve(T.T @ error)
        out[:n] = q_filter(gains, out[:n] + self.learning_gain * step)
        return out
