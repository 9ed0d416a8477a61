"""Process-noise covariance of the per-axis models: continuous white noise, discretised exactly.

Why this Q: the per-axis model (docs/conventions.md, "The per-axis linear model") assumes the vehicle's acceleration
equals the command. On the plant it does not: the attitude loop (30 rad/s) delivers the
acceleration late, the load pulls the vehicle (``m_L g s / m_Q``, the model neglects it),
and drag and wind push it. These errors are unknown, zero on average and far faster to
change than a controller can follow, so they are modelled as a white-noise acceleration
``w_a`` (power spectral density ``q_a``, m^2/s^3) added to the commanded one. It moves the
vehicle and, through the cable, the swing: it enters the state exactly like the command,
along ``B``. A second white-noise term ``w_s`` (PSD ``q_s``, rad^2/s^3) acts on the swing
alone and stands for what moves the load but not the vehicle: drag and wind on the load
and the pendulum's nonlinearity at larger angles. Over one period the covariance is the
exact integral (Van Loan, "Computing integrals involving the matrix exponential", IEEE
TAC 1978)::

    Q = int_0^dt expm(A t) G W G^T expm(A^T t) dt,      G = [B, e_swing_rate], W = diag(q_a, q_s)

A constant acceleration error held over a step would give a rank-one Q (``Bd Bd^T``),
which lets the filter believe some state combinations exactly; the integral is full
rank. The PSD relates to an acceleration std ``sigma`` averaged over ``dt`` by
``q = sigma^2 dt``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from slungload.plant.linear_model import LinearModel

__all__ = [
    "van_loan_covariance",
    "horizontal_process_noise",
    "vertical_process_noise",
]


def van_loan_covariance(A: np.ndarray, G: np.ndarray, W: np.ndarray, dt_s: float) -> np.ndarray:
    """The discrete covariance of continuous white noise ``G w``, ``E[w w^T] = W delta`` (Van Loan).

    Parameters
    ----------
    A : numpy.ndarray
        The continuous state matrix (n, n).
    G : numpy.ndarray
        The noise input (n, k).
    W : numpy.ndarray
        The noise PSD (k, k).
    dt_s : float
        The step (s).

    Returns
    -------
    numpy.ndarray
        ``int_0^dt expm(A t) G W G^T expm(A^T t) dt`` (n, n), symmetric.
    """
    n = A.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = -A
    block[:n, n:] = G @ W @ G.T
    block[n:, n:] = A.T
    phi = scipy.linalg.expm(block * dt_s)
    Q = phi[n:, n:].T @ phi[:n, n:]
    return 0.5 * (Q + Q.T)


def horizontal_process_noise(model: LinearModel, accel_psd_m2ps3: float, swing_psd_rad2ps3: float) -> np.ndarray:
    """Process noise of one horizontal axis ``[x_Q, x_Q_dot, swing, swing_dot]`` over ``model.dt_s``.

    Parameters
    ----------
    model : LinearModel
        The axis model.
    accel_psd_m2ps3 : float
        PSD of the vehicle's acceleration error (m^2/s^3).
    swing_psd_rad2ps3 : float
        PSD of the swing angular acceleration acting on the load alone (rad^2/s^3).

    Returns
    -------
    numpy.ndarray
        Q (4, 4).
    """
    G = np.column_stack([model.B[:, 0], [0.0, 0.0, 0.0, 1.0]])
    return van_loan_covariance(model.A, G, np.diag([accel_psd_m2ps3, swing_psd_rad2ps3]), model.dt_s)


def vertical_process_noise(model: LinearModel, accel_psd_m2ps3: float) -> np.ndarray:
    """Process noise of the vertical axis ``[z, z_dot]`` over ``model.dt_s``.

    Parameters
    ----------
    model : LinearModel
        The axis model.
    accel_psd_m2ps3 : float
        PSD of the vehicle's acceleration error (m^2/s^3).

    Returns
    -------
    numpy.ndarray
        Q (2, 2).
    """
    return van_loan_covariance(model.A, model.B, np.array([[accel_psd_m2ps3]]), model.dt_s)
