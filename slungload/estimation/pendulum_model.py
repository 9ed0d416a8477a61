"""Vehicle and cable-suspended load as a spherical pendulum on a force-driven vehicle, in swing angles.

The flight controller turns the commanded acceleration into the thrust vector
``F = m_v (a_cmd + g e3)`` (docs/conventions.md, "Plant dynamics"); here the attitude is taken to follow
it at once (no tilt limit). The vehicle and the point-mass load on a rigid massless
cable of length ``L`` and unit direction ``q`` (vehicle to load) then obey the
equations of Sreenath, Lee, Kumar (CDC 2013) with ``f R e3 = F``::

    m_Q L q_ddot = (q . F) q - F - m_Q L |q_dot|^2 q
    (m_Q + m_L)(a_L + g e3) = (q . F - m_Q L |q_dot|^2) q,      a_Q = a_L - L q_ddot

Unlike the per-axis linear model (docs/conventions.md, "The per-axis linear model") the swing is not assumed small,
both angles are coupled, and the load pulls the vehicle. The swing angles
``s_x = atan2(q_x, -q_z)`` (likewise y) follow by the chain rule::

    s_x_ddot = (q_x qdd_z - q_z qdd_x) / D_x - (q_x qd_z - q_z qd_x) 2 (q_x qd_x + q_z qd_z) / D_x^2,
    D_x = q_x^2 + q_z^2.

With ``m_L -> 0`` this reduces to the linear model's ``x_Q_ddot = a``,
``L s_ddot = -g s - a`` at small angles. State layout (the per-axis blocks of
docs/conventions.md, "The per-axis linear model", x then y):
``[x_Q, x_Q_dot, s_x, s_x_dot, y_Q, y_Q_dot, s_y, s_y_dot]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from slungload.plant.params import PlantParams

__all__ = [
    "PendulumParams",
    "accelerations",
    "pendulum_step",
]


class PendulumParams(NamedTuple):
    """Nominal numbers the model needs.

    Parameters
    ----------
    quad_mass_kg, load_mass_kg : float
        Masses of vehicle and load (kg).
    vehicle_mass_kg : float
        The flight controller's take-off mass ``m_v`` (kg).
    cable_length_m : float
        Cable length (m).
    gravity_mps2 : float
        Gravity (m/s^2).
    """

    quad_mass_kg: float
    load_mass_kg: float
    vehicle_mass_kg: float
    cable_length_m: float
    gravity_mps2: float

    @classmethod
    def from_plant(cls, params: PlantParams) -> PendulumParams:
        """The numbers of a parameter set.

        Parameters
        ----------
        params : PlantParams
            The (nominal) parameters.

        Returns
        -------
        PendulumParams
            Their masses, cable length and gravity.
        """
        return cls(params.quad_mass_kg, params.load_mass_kg, params.vehicle_mass_kg, params.cable_length_m,
                   params.gravity_mps2)


def accelerations(states: np.ndarray, command_mps2: Sequence[float] | np.ndarray, p: PendulumParams) -> np.ndarray:
    """Time derivative of the 8-state(s) ``states`` (..., 8) under the command ``(ax, ay, az)`` m/s^2.

    Works on a batch of states at once (the UKF's sigma points).

    Parameters
    ----------
    states : numpy.ndarray
        (..., 8) ``[x_Q, x_Q_dot, s_x, s_x_dot, y_Q, y_Q_dot, s_y, s_y_dot]`` (m, m/s, rad, rad/s).
    command_mps2 : sequence of float or numpy.ndarray
        The command ``(ax, ay, az)`` (m/s^2).
    p : PendulumParams
        The model's numbers.

    Returns
    -------
    numpy.ndarray
        (..., 8) ``x_Q_dot, a_Qx, s_x_dot, s_x_ddot, y_Q_dot, a_Qy, s_y_dot, s_y_ddot``
        (module docstring).
    """
    sx, wx, sy, wy = states[..., 2], states[..., 3], states[..., 6], states[..., 7]
    tx, ty = np.tan(sx), np.tan(sy)
    dvx, dvy = wx * (1.0 + tx * tx), wy * (1.0 + ty * ty)
    n2 = 1.0 + tx * tx + ty * ty
    n = np.sqrt(n2)
    proj = (tx * dvx + ty * dvy) / (n2 * n)
    qx, qy, qz = tx / n, ty / n, -1.0 / n
    dqx, dqy, dqz = dvx / n - tx * proj, dvy / n - ty * proj, proj
    m_q, length, g = p.quad_mass_kg, p.cable_length_m, p.gravity_mps2
    ax, ay, az = (float(a) for a in command_mps2)
    fx, fy, fz = p.vehicle_mass_kg * ax, p.vehicle_mass_kg * ay, p.vehicle_mass_kg * (az + g)
    along = qx * fx + qy * fy + qz * fz
    speed2 = dqx * dqx + dqy * dqy + dqz * dqz
    k = 1.0 / (m_q * length)
    ddx = (qx * along - fx) * k - speed2 * qx
    ddy = (qy * along - fy) * k - speed2 * qy
    ddz = (qz * along - fz) * k - speed2 * qz
    pull = (along - m_q * length * speed2) / (m_q + p.load_mass_kg)
    dx, dy = qx * qx + qz * qz, qy * qy + qz * qz
    out = np.empty_like(states)
    out[..., 0], out[..., 4] = states[..., 1], states[..., 5]
    out[..., 1], out[..., 5] = pull * qx - length * ddx, pull * qy - length * ddy
    out[..., 2], out[..., 6] = wx, wy
    out[..., 3] = (qx * ddz - qz * ddx) / dx - (qx * dqz - qz * dqx) * 2.0 * (qx * dqx + qz * dqz) / (dx * dx)
    out[..., 7] = (qy * ddz - qz * ddy) / dy - (qy * dqz - qz * dqy) * 2.0 * (qy * dqy + qz * dqz) / (dy * dy)
    return out


def pendulum_step(states: np.ndarray, command_mps2: Sequence[float] | np.ndarray, dt_s: float, p: PendulumParams,
                  substeps: int = 1) -> np.ndarray:
    """The state(s) after ``dt_s`` with the command held: classical RK4.

    Parameters
    ----------
    states : numpy.ndarray
        (..., 8) as in `accelerations`.
    command_mps2 : sequence of float or numpy.ndarray
        The command ``(ax, ay, az)`` (m/s^2).
    dt_s : float
        The step (s).
    p : PendulumParams
        The model's numbers.
    substeps : int
        RK4 steps within ``dt_s``.

    Returns
    -------
    numpy.ndarray
        (..., 8) the states after ``dt_s``.
    """
    s = np.asarray(states, dtype=float)
    h = dt_s / substeps
    for _ in range(substeps):
        k1 = accelerations(s, command_mps2, p)
        k2 = accelerations(s + 0.5 * h * k1, command_mps2, p)
        k3 = accelerations(s + 0.5 * h * k2, command_mps2, p)
        k4 = accelerations(s + h * k3, command_mps2, p)
        s = s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return s
