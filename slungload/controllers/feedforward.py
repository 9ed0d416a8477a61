"""What a load trajectory asks of the vehicle: the model-based kinds' ``feedforward`` option.

The LQR, LQI and MPC track the vehicle state a load reference ``(p, v, a)`` implies
(`slungload.controllers.lqr.horizontal_reference`: the steady swing ``-a/g``, the vehicle
``L`` behind the load) and feed a reference input forward. Two choices:

- ``"acceleration"`` (the default): the input is the load's acceleration ``a`` and the
  vehicle flies ``L`` above the load.
- ``"flat"``: the reference input and the vehicle height that make the reference an exact
  trajectory of the design model, from the load's jerk ``j`` and snap ``s`` (the load
  position is a flat output of the cable-suspended load; Sreenath, Michael and Kumar,
  "Trajectory generation and control of a quadrotor with a cable-suspended load: a
  differentially-flat hybrid system", ICRA 2013). Per horizontal axis the linear model
  ``x_Q_ddot = u``, ``L swing_ddot = -g swing - u`` with ``swing_ref = -a/g`` and
  ``x_Q,ref = p - L swing_ref`` holds exactly for

      u_ref = a + (L / g) s,

  the pendulum's inertia the default leaves to the feedback. Vertically the cable in the
  steady swing, ``tan(swing) = -a/g`` per axis, holds the vehicle

      h = L / sqrt(1 + (a_x^2 + a_y^2) / g^2)

  above the load, not ``L``; the vertical reference becomes ``[p_z + h, v_z + h_dot]``
  with ``u_z,ref = a_z + h_ddot``. (``h`` takes ``g``, not ``g + a_z``: exact for a level
  reference, and to second order in the swing otherwise.)

docs/conventions.md ("Reference feedforward") gives what each term is worth.

Everything here is plain arithmetic, so NumPy arrays and CasADi expressions both work.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "FEEDFORWARDS",
    "horizontal_input_offset",
    "cable_height_offset",
]

FEEDFORWARDS = ("acceleration", "flat")
"""The values of the ``feedforward`` option (module docstring)."""


def horizontal_input_offset(snap: Any, cable_length_m: Any, gravity_mps2: Any) -> Any:
    """``(L / g) s``: what ``"flat"`` adds to the horizontal reference input (m/s^2).

    Parameters
    ----------
    snap : array or CasADi expression
        The load reference's snap along the axis (m/s^4).
    cable_length_m, gravity_mps2 : float or expression
        The design model's ``L`` (m) and ``g`` (m/s^2).

    Returns
    -------
    array or expression
        The input offset (m/s^2).
    """
    return cable_length_m / gravity_mps2 * snap


def cable_height_offset(acc: tuple[Any, Any], jerk: tuple[Any, Any], snap: tuple[Any, Any],
                        cable_length_m: Any, gravity_mps2: Any) -> tuple[Any, Any, Any]:
    """``(h - L, h_dot, h_ddot)`` of the steady cable's height ``h`` above the load (module
    docstring), by the chain rule on ``h = L (1 + r)^(-1/2)``, ``r = (a_x^2 + a_y^2) / g^2``.

    Parameters
    ----------
    acc, jerk, snap : tuple of two arrays or expressions
        The load reference's horizontal acceleration, jerk and snap, axes x and y
        (m/s^2, m/s^3, m/s^4).
    cable_length_m, gravity_mps2 : float or expression
        The design model's ``L`` (m) and ``g`` (m/s^2).

    Returns
    -------
    tuple
        The height offset (m), its rate (m/s) and its acceleration (m/s^2).
    """
    (ax, ay), (jx, jy), (sx, sy) = acc, jerk, snap
    g2 = gravity_mps2 * gravity_mps2
    one_r = 1.0 + (ax * ax + ay * ay) / g2
    r_dot = 2.0 * (ax * jx + ay * jy) / g2
    r_ddot = 2.0 * (jx * jx + jy * jy + ax * sx + ay * sy) / g2
    height = cable_length_m * one_r ** -0.5
    height_dot = -0.5 * cable_length_m * one_r ** -1.5 * r_dot
    height_ddot = cable_length_m * (0.75 * one_r ** -2.5 * r_dot * r_dot - 0.5 * one_r ** -1.5 * r_ddot)
    return height - cable_length_m, height_dot, height_ddot
