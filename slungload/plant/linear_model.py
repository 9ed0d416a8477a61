"""Per-axis linear model about hover (docs/conventions.md, "The per-axis linear model"),
exact zero-order-hold discretisation.

Horizontal axis, state ``[x_Q, x_Q_dot, swing, swing_dot]``, input ``a`` (commanded
vehicle acceleration, m/s^2)::

    x_Q_ddot = a,        L swing_ddot = -g swing - a,        x_L = x_Q + L swing

This treats the flight controller as delivering the commanded acceleration to the
vehicle and neglects the load's pull on it (m_L / m_Q = 0.09 for the Hummingbird
preset). The vertical axis is a double integrator ``[z, z_dot]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from slungload.plant.params import PlantParams

__all__ = [
    "LinearModel",
    "zero_order_hold",
    "horizontal_axis_model",
    "vertical_axis_model",
]


@dataclass(frozen=True)
class LinearModel:
    """A linear axis model.

    Parameters
    ----------
    A, B : numpy.ndarray
        The continuous model.
    Ad, Bd : numpy.ndarray
        Its zero-order-hold discretisation at `dt_s`.
    C_load : numpy.ndarray
        The output row that maps the state to the load's position (m).
    dt_s : float
        The discretisation step (s).
    """

    A: np.ndarray
    B: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    C_load: np.ndarray
    dt_s: float


def zero_order_hold(A: np.ndarray, B: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation with the input held over ``dt_s``: ``expm([[A, B], [0, 0]] dt)``.

    Parameters
    ----------
    A, B : numpy.ndarray
        The continuous model (n, n), (n, m).
    dt_s : float
        The step (s).

    Returns
    -------
    tuple of numpy.ndarray
        ``Ad`` (n, n) and ``Bd`` (n, m).
    """
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    phi = scipy.linalg.expm(block * dt_s)
    return phi[:n, :n], phi[:n, n:]


def horizontal_axis_model(params: PlantParams, dt_s: float) -> LinearModel:
    """Cart-pendulum model of one horizontal axis (x or y), state ``[x_Q, x_Q_dot, swing, swing_dot]``.

    Parameters
    ----------
    params : PlantParams
        The nominal parameters (cable length, gravity).
    dt_s : float
        The discretisation step (s), > 0.

    Returns
    -------
    LinearModel
        The axis model.
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s must be positive, got {dt_s!r}")
    g, length = params.gravity_mps2, params.cable_length_m
    A = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -g / length, 0.0]])
    B = np.array([[0.0], [1.0], [0.0], [-1.0 / length]])
    Ad, Bd = zero_order_hold(A, B, dt_s)
    return LinearModel(A, B, Ad, Bd, np.array([[1.0, 0.0, length, 0.0]]), dt_s)


def vertical_axis_model(params: PlantParams, dt_s: float) -> LinearModel:
    """Double integrator ``[z, z_dot]`` of the vertical axis (the load hangs ``L`` below).

    Parameters
    ----------
    params : PlantParams
        The nominal parameters (cable length).
    dt_s : float
        The discretisation step (s), > 0.

    Returns
    -------
    LinearModel
        The axis model.
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s must be positive, got {dt_s!r}")
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    Ad, Bd = zero_order_hold(A, B, dt_s)
    return LinearModel(A, B, Ad, Bd, np.array([[1.0, 0.0]]), dt_s)
