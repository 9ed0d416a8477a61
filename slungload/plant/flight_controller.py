"""Onboard flight controller: commanded world-frame acceleration to thrust and body moments.

Part of the plant, as on a real vehicle, and blind to the load's state:

1. desired thrust vector ``F = m_v (a_cmd + g e3)`` with ``m_v`` the configured take-off mass;
2. tilt saturation (horizontal part scaled so the angle to vertical is at most
   ``max_tilt_deg``), then the collective limit ``|F| <= thrust_max_N``;
3. collective thrust ``f = F . R e3`` clipped to ``[thrust_min_N, thrust_max_N]``;
4. geometric attitude control on SO(3) (Lee, Leok, McClamroch, "Geometric tracking
   control of a quadrotor UAV on SE(3)", CDC 2010, eqs. (10)-(11) and (16)) towards
   ``R_d = [b1_d, b2_d, b3_d]`` with ``b3_d = F / |F|`` and zero yaw
   (``b1_c = e1``), the desired body rate taken as zero::

       M = -k_R e_R - k_Omega Omega + Omega x J Omega,   e_R = vee(R_d^T R - R^T R_d) / 2

5. moments clipped to ``PlantParams.moment_max_Nm``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from slungload.plant.dynamics import (
    BODY_RATE,
    FLOAT_OPS,
    QUATERNION,
    Ops,
    ParamVector,
    cross,
    dot,
    param_vector,
    rotation_columns,
)
from slungload.plant.params import PlantParams

__all__ = [
    "flight_control_terms",
    "flight_controller",
]


def _clip(value: Any, bound: Any, ops: Ops) -> Any:
    return ops.fmin(ops.fmax(value, -bound), bound)


def flight_control_terms(
    quat: Sequence[Any], body_rate: Sequence[Any], accel_cmd: Sequence[Any], p: ParamVector, ops: Ops
) -> tuple[Any, list[Any]]:
    """Thrust and body moments over scalars (see the module docstring).

    Parameters
    ----------
    quat : sequence
        Attitude quaternion (w, x, y, z).
    body_rate : sequence
        Body rates (3,) rad/s.
    accel_cmd : sequence
        The commanded world-frame acceleration (3,) m/s^2.
    p : ParamVector
        The parameters.
    ops : Ops
        The non-arithmetic functions (floats or CasADi).

    Returns
    -------
    tuple
        Thrust (N) and body moments (3,) N m.
    """
    fx = p.m_v * accel_cmd[0]
    fy = p.m_v * accel_cmd[1]
    fz = ops.fmax(p.m_v * (accel_cmd[2] + p.g), 1e-3 * p.m_v * p.g)
    horizontal = ops.sqrt(fx * fx + fy * fy)
    tilt_scale = ops.fmin(1.0, fz * p.tan_tilt / (horizontal + 1e-12))
    fx, fy = fx * tilt_scale, fy * tilt_scale
    norm = ops.sqrt(fx * fx + fy * fy + fz * fz)
    magnitude_scale = ops.fmin(1.0, p.f_max / norm)
    force = [fx * magnitude_scale, fy * magnitude_scale, fz * magnitude_scale]
    norm = norm * magnitude_scale
    b3d = [c / norm for c in force]
    r1, r2, r3 = rotation_columns(quat)
    thrust = ops.fmin(ops.fmax(dot(force, r3), p.f_min), p.f_max)
    # b2_d = b3_d x e1, normalised; well defined since the tilt limit keeps b3_d off e1.
    b2_raw = [0.0 * b3d[0], b3d[2], -b3d[1]]
    b2_norm = ops.sqrt(dot(b2_raw, b2_raw))
    b2d = [c / b2_norm for c in b2_raw]
    b1d = cross(b2d, b3d)
    rd = (b1d, b2d, b3d)
    r = (r1, r2, r3)
    # (R_d^T R)_{ij} = b_i^d . r_j, so e_R = vee(A - A^T)/2 with A = R_d^T R.
    a = [[dot(rd[i], r[j]) for j in range(3)] for i in range(3)]
    e_r = [0.5 * (a[2][1] - a[1][2]), 0.5 * (a[0][2] - a[2][0]), 0.5 * (a[1][0] - a[0][1])]
    jw = [p.jx * body_rate[0], p.jy * body_rate[1], p.jz * body_rate[2]]
    gyro = cross(body_rate, jw)
    k_r = (p.krx, p.kry, p.krz)
    k_w = (p.kwx, p.kwy, p.kwz)
    limits = (p.mx_max, p.my_max, p.mz_max)
    moment = [_clip(-k_r[i] * e_r[i] - k_w[i] * body_rate[i] + gyro[i], limits[i], ops) for i in range(3)]
    return thrust, moment


def flight_controller(
    x: np.ndarray, accel_cmd_mps2: Sequence[float], params: PlantParams
) -> tuple[float, np.ndarray]:
    """What the flight controller applies in state `x`.

    Parameters
    ----------
    x : numpy.ndarray
        The plant state.
    accel_cmd_mps2 : sequence of float
        The commanded world-frame acceleration (3,) m/s^2.
    params : PlantParams
        The parameters (take-off mass, gains, limits).

    Returns
    -------
    tuple
        Thrust (N) and body moments (3,) N m, body frame.
    """
    x = np.asarray(x, dtype=float)
    thrust, moment = flight_control_terms(
        x[QUATERNION].tolist(), x[BODY_RATE].tolist(),
        [float(a) for a in accel_cmd_mps2], param_vector(params), FLOAT_OPS,
    )
    return float(thrust), np.array(moment, dtype=float)
