"""Cable geometry in swing-angle coordinates (docs/conventions.md, "Frames and units"), on plain floats.

The swing angles ``s_x = atan2(q_x, -q_z)``, ``s_y = atan2(q_y, -q_z)`` fix the unit
cable vector ``q = v / |v|`` with ``v = (tan s_x, tan s_y, -1)``; the load hangs at
``x_L = x_Q + L q``. These functions run once per control step (and per sigma point in
the UKF), so they use `math` on floats instead of small NumPy arrays.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "cable_and_rate",
    "swing_rates_from_cable",
    "load_from_quad",
]


def cable_and_rate(sx: float, sy: float, wx: float, wy: float) -> tuple[float, float, float, float, float, float]:
    """Cable vector ``q`` and its rate ``q_dot`` from swing angles and rates.

    ``q = v / n`` with ``v = (tan s_x, tan s_y, -1)``, ``n = |v|``, so
    ``q_dot = v_dot / n - v (v . v_dot) / n^3`` with ``v_dot = (w_x sec^2 s_x, w_y sec^2 s_y, 0)``.

    Parameters
    ----------
    sx, sy : float
        Swing angles (rad).
    wx, wy : float
        Their rates (rad/s).

    Returns
    -------
    tuple of float
        ``(q_x, q_y, q_z, qd_x, qd_y, qd_z)``; the rates in 1/s.
    """
    tx, ty = math.tan(sx), math.tan(sy)
    dvx, dvy = wx * (1.0 + tx * tx), wy * (1.0 + ty * ty)
    n2 = 1.0 + tx * tx + ty * ty
    n = math.sqrt(n2)
    proj = (tx * dvx + ty * dvy) / (n2 * n)
    return tx / n, ty / n, -1.0 / n, dvx / n - tx * proj, dvy / n - ty * proj, proj


def swing_rates_from_cable(q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
    """Swing-angle rates (rad/s) of cable vector(s) ``q`` moving at ``q_dot`` (..., 3).

    ``d/dt atan2(q_x, -q_z) = (q_x qd_z - q_z qd_x) / (q_x^2 + q_z^2)``, likewise for y.
    The truth a filter's swing-rate estimate is scored against.

    Parameters
    ----------
    q : numpy.ndarray
        Cable vector(s) (..., 3).
    q_dot : numpy.ndarray
        Their rates (..., 3) 1/s.

    Returns
    -------
    numpy.ndarray
        (..., 2) swing rates (rad/s).
    """
    q, q_dot = np.asarray(q, dtype=float), np.asarray(q_dot, dtype=float)
    qz, qdz = q[..., 2], q_dot[..., 2]
    rate_x = (q[..., 0] * qdz - qz * q_dot[..., 0]) / (q[..., 0] ** 2 + qz ** 2)
    rate_y = (q[..., 1] * qdz - qz * q_dot[..., 1]) / (q[..., 1] ** 2 + qz ** 2)
    return np.stack([rate_x, rate_y], axis=-1)


def load_from_quad(quad_position_m: np.ndarray, quad_velocity_mps: np.ndarray, swing_rad: np.ndarray,
                   swing_rate_radps: np.ndarray, cable_length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Load position and velocity: ``x_L = x_Q + L q``, ``v_L = v_Q + L q_dot``.

    Parameters
    ----------
    quad_position_m, quad_velocity_mps : numpy.ndarray
        Vehicle position (3,) m and velocity (3,) m/s, world frame.
    swing_rad, swing_rate_radps : numpy.ndarray
        Swing angles (2,) rad and rates (2,) rad/s.
    cable_length_m : float
        Cable length (m).

    Returns
    -------
    tuple of numpy.ndarray
        Load position (3,) m and velocity (3,) m/s, world frame.
    """
    qx, qy, qz, dqx, dqy, dqz = cable_and_rate(float(swing_rad[0]), float(swing_rad[1]),
                                               float(swing_rate_radps[0]), float(swing_rate_radps[1]))
    position = quad_position_m + cable_length_m * np.array([qx, qy, qz])
    velocity = quad_velocity_mps + cable_length_m * np.array([dqx, dqy, dqz])
    return position, velocity
