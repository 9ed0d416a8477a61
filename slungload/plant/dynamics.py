"""Equations of motion of a quadrotor carrying a cable-suspended point-mass load.

Geometric model of Sreenath, Lee and Kumar, "Geometric control and differential
flatness of a quadrotor UAV with a cable-suspended load", CDC 2013, eqs. (11)-(14),
extended by external (drag) forces ``F_Q`` on the vehicle and ``F_L`` on the load.

State (world frame, z up, SI), 19 entries in this order::

    x_L (3)  load position          v_L (3)  load velocity
    q (3)    unit cable vector from the quadrotor to the load
    q_dot(3) its rate               quat (4) body-to-world unit quaternion w, x, y, z
    Omega(3) body rates (body frame)

With rotor lag on, 4 more entries follow: the applied thrust (N) and body moments (N m).

The equations are written once over scalars, so the same code evaluates on Python
floats (the public functions here) and on CasADi symbols (the compiled simulator in
`slungload.plant.integrator`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from slungload.plant.params import PlantParams

__all__ = [
    "STATE_SIZE",
    "LAG_SIZE",
    "LOAD_POSITION",
    "LOAD_VELOCITY",
    "CABLE_DIRECTION",
    "CABLE_RATE",
    "QUATERNION",
    "BODY_RATE",
    "Ops",
    "FLOAT_OPS",
    "STATE_NAMES",
    "LAG_NAMES",
    "ParamVector",
    "PARAM_NAMES",
    "param_vector",
    "dot",
    "cross",
    "rotation_columns",
    "drag_force",
    "rigid_body_terms",
    "attitude_terms",
    "full_derivative",
    "state_derivative",
    "cable_tension",
    "swing_angles",
    "cable_from_swing",
    "quad_position",
    "quad_velocity",
    "hover_state",
    "mechanical_energy_J",
]

STATE_SIZE = 19
LAG_SIZE = 4
LOAD_POSITION = slice(0, 3)
LOAD_VELOCITY = slice(3, 6)
CABLE_DIRECTION = slice(6, 9)
CABLE_RATE = slice(9, 12)
QUATERNION = slice(12, 16)
BODY_RATE = slice(16, 19)
STATE_NAMES: tuple[str, ...] = (
    "load_x_m", "load_y_m", "load_z_m", "load_vx_mps", "load_vy_mps", "load_vz_mps",
    "q_x", "q_y", "q_z", "q_dot_x_ps", "q_dot_y_ps", "q_dot_z_ps",
    "quat_w", "quat_x", "quat_y", "quat_z", "omega_x_radps", "omega_y_radps", "omega_z_radps",
)
"""Names of the 19 state entries (docs/conventions.md, "Plant state"), units in the suffix."""
LAG_NAMES: tuple[str, ...] = ("thrust_N", "moment_x_Nm", "moment_y_Nm", "moment_z_Nm")
"""Names of the 4 rotor-lag entries that follow `STATE_NAMES` when ``rotor_lag_s > 0``."""


class Ops(NamedTuple):
    """The few non-arithmetic functions the scalar equations need."""

    sqrt: Callable[[Any], Any]
    fmin: Callable[[Any, Any], Any]
    fmax: Callable[[Any, Any], Any]


FLOAT_OPS = Ops(math.sqrt, min, max)


class ParamVector(NamedTuple):
    """Parameters in the flat order the compiled simulator takes them (see `param_vector`)."""

    g: Any
    m_q: Any
    m_l: Any
    length: Any
    jx: Any
    jy: Any
    jz: Any
    m_v: Any
    tan_tilt: Any
    f_min: Any
    f_max: Any
    mx_max: Any
    my_max: Any
    mz_max: Any
    krx: Any
    kry: Any
    krz: Any
    kwx: Any
    kwy: Any
    kwz: Any
    tau_lag: Any
    c_quad: Any
    c_load: Any


PARAM_NAMES: tuple[str, ...] = tuple(ParamVector.__annotations__)
"""The fields of `ParamVector` in order: the layout of the flat parameter vector."""


def param_vector(params: PlantParams) -> ParamVector:
    """Flatten `params` into the numbers the scalar equations use."""
    (krx, kry, krz), (kwx, kwy, kwz) = params.attitude_gains
    mx, my, mz = params.moment_max_Nm
    jx, jy, jz = params.inertia_kgm2
    return ParamVector(
        params.gravity_mps2, params.quad_mass_kg, params.load_mass_kg, params.cable_length_m,
        jx, jy, jz, params.vehicle_mass_kg, math.tan(math.radians(params.max_tilt_deg)),
        params.thrust_min_N, params.thrust_max_N, mx, my, mz,
        krx, kry, krz, kwx, kwy, kwz, params.rotor_lag_s,
        params.quad_drag_coeff_kgpm, params.load_drag_coeff_kgpm,
    )


def dot(a: Sequence[Any], b: Sequence[Any]) -> Any:
    """Scalar product of two 3-vectors given as scalars (floats or CasADi symbols)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Sequence[Any], b: Sequence[Any]) -> list[Any]:
    """Cross product ``a x b`` of two 3-vectors given as scalars (floats or CasADi symbols)."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def rotation_columns(quat: Sequence[Any]) -> tuple[list[Any], list[Any], list[Any]]:
    """Columns ``(R e1, R e2, R e3)`` of the rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = quat
    c1 = [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)]
    c2 = [2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)]
    c3 = [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)]
    return c1, c2, c3


def drag_force(c: Any, wind: Sequence[Any], velocity: Sequence[Any], ops: Ops) -> list[Any]:
    """Quadratic drag ``c |w - v| (w - v)`` (N) of a body moving at `velocity` in `wind`."""
    rel = [wind[i] - velocity[i] for i in range(3)]
    speed = ops.sqrt(dot(rel, rel))
    return [c * speed * r for r in rel]


def _perp(q: Sequence[Any], v: Sequence[Any]) -> list[Any]:
    """``q x (q x v) = (q . v) q - (q . q) v``."""
    qv, qq = dot(q, v), dot(q, q)
    return [qv * q[i] - qq * v[i] for i in range(3)]


def rigid_body_terms(
    x: Sequence[Any], thrust: Any, moment: Sequence[Any], p: ParamVector, wind: Sequence[Any], ops: Ops
) -> tuple[list[Any], Any]:
    """Derivative of the 19 rigid-body states and the cable tension (N), over scalars.

    Implements (Sreenath et al. 2013, eqs. 11-14, with external forces)::

        (m_Q + m_L)(a_L + g e3) = (q.(u + F_L) - m_Q L |q_dot|^2) q + (m_Q + m_L)/m_L (I - q q^T) F_L
        m_Q L q_ddot = q x (q x u) - (m_Q/m_L) q x (q x F_L) - m_Q L |q_dot|^2 q
        T = -m_L q.(a_L + g e3) + q.F_L

    with ``u = f R e3 + F_Q``. Without drag this is exactly the form of docs/conventions.md, "Plant dynamics".
    """
    v_l = x[3:6]
    q = x[6:9]
    qd = x[9:12]
    quat = x[12:16]
    w_b = x[16:19]
    _, _, b3 = rotation_columns(quat)
    v_q = [v_l[i] - p.length * qd[i] for i in range(3)]
    f_quad = drag_force(p.c_quad, wind, v_q, ops)
    f_load = drag_force(p.c_load, wind, v_l, ops)
    u = [thrust * b3[i] + f_quad[i] for i in range(3)]
    qdqd = dot(qd, qd)
    q_f_load = dot(q, f_load)
    along = (dot(q, u) + q_f_load - p.m_q * p.length * qdqd) / (p.m_q + p.m_l)
    load_perp = [f_load[i] - q_f_load * q[i] for i in range(3)]
    acc_plus_g = [along * q[i] + load_perp[i] / p.m_l for i in range(3)]
    a_l = [acc_plus_g[0], acc_plus_g[1], acc_plus_g[2] - p.g]
    perp_u = _perp(q, u)
    perp_fl = _perp(q, f_load)
    mql = p.m_q * p.length
    qdd = [(perp_u[i] - (p.m_q / p.m_l) * perp_fl[i]) / mql - qdqd * q[i] for i in range(3)]
    tension = -p.m_l * dot(q, acc_plus_g) + q_f_load
    xdot = list(v_l) + a_l + list(qd) + qdd + attitude_terms(quat, w_b, moment, p)
    return xdot, tension


def attitude_terms(quat: Sequence[Any], w_b: Sequence[Any], moment: Sequence[Any], p: ParamVector) -> list[Any]:
    """``(quat_dot, Omega_dot)`` (7,) over scalars: ``q_dot = q * (0, Omega) / 2`` and Euler's
    ``J Omega_dot = M - Omega x J Omega``, the same for either cable model."""
    qw, qx, qy, qz = quat
    wx, wy, wz = w_b
    quat_dot = [
        -0.5 * (qx * wx + qy * wy + qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy + qz * wx - qx * wz),
        0.5 * (qw * wz + qx * wy - qy * wx),
    ]
    jw = [p.jx * wx, p.jy * wy, p.jz * wz]
    gyro = cross(w_b, jw)
    w_dot = [(moment[0] - gyro[0]) / p.jx, (moment[1] - gyro[1]) / p.jy, (moment[2] - gyro[2]) / p.jz]
    return quat_dot + w_dot


def full_derivative(
    x: Sequence[Any], thrust_cmd: Any, moment_cmd: Sequence[Any], p: ParamVector,
    wind: Sequence[Any], ops: Ops, with_lag: bool,
) -> tuple[list[Any], Any]:
    """Derivative of the whole state (19, or 23 with rotor lag) and the tension (N)."""
    if not with_lag:
        return rigid_body_terms(x, thrust_cmd, moment_cmd, p, wind, ops)
    applied = x[19:23]
    xdot, tension = rigid_body_terms(x, applied[0], applied[1:4], p, wind, ops)
    commanded = [thrust_cmd, moment_cmd[0], moment_cmd[1], moment_cmd[2]]
    lag = [(commanded[i] - applied[i]) / p.tau_lag for i in range(4)]
    return xdot + lag, tension


def _checked_state(x: np.ndarray | Sequence[float], params: PlantParams) -> list[float]:
    arr = np.asarray(x, dtype=float)
    expected = STATE_SIZE + (LAG_SIZE if params.rotor_lag_s > 0.0 else 0)
    if arr.shape != (expected,):
        raise ValueError(f"state must have shape ({expected},), got {arr.shape}")
    return arr.tolist()


def state_derivative(
    x: np.ndarray,
    thrust_N: float,
    moment_Nm: np.ndarray | Sequence[float],
    params: PlantParams,
    wind_mps: Sequence[float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Time derivative of the plant state (docs/conventions.md, "Plant dynamics").

    Parameters
    ----------
    x : numpy.ndarray
        State, 19 entries (23 when ``params.rotor_lag_s > 0``), world frame, SI.
    thrust_N : float
        Collective thrust along body ``b3`` (N; commanded, when rotor lag is on).
    moment_Nm : array_like
        Body-frame moments (3,) N m.
    params : PlantParams
        True plant parameters.
    wind_mps : sequence of float
        World-frame air velocity (3,) m/s; drag uses ``params``' drag coefficients.

    Returns
    -------
    numpy.ndarray
        ``dx/dt``, the shape of `x`.
    """
    xs = _checked_state(x, params)
    moment = [float(m) for m in np.asarray(moment_Nm, dtype=float).reshape(3)]
    xdot, _ = full_derivative(
        xs, float(thrust_N), moment, param_vector(params), [float(w) for w in wind_mps],
        FLOAT_OPS, params.rotor_lag_s > 0.0,
    )
    return np.array(xdot)


def cable_tension(
    x: np.ndarray,
    thrust_N: float,
    moment_Nm: np.ndarray | Sequence[float],
    params: PlantParams,
    wind_mps: Sequence[float] = (0.0, 0.0, 0.0),
) -> float:
    """Cable tension ``T = -m_L q.(a_L + g e3) + q.F_L``.

    Parameters
    ----------
    x : numpy.ndarray
        State, 19 entries (23 when ``params.rotor_lag_s > 0``), world frame, SI.
    thrust_N : float
        Collective thrust along body ``b3`` (N; commanded, when rotor lag is on).
    moment_Nm : array_like
        Body-frame moments (3,) N m.
    params : PlantParams
        True plant parameters.
    wind_mps : sequence of float
        World-frame air velocity (3,) m/s; drag uses ``params``' drag coefficients.

    Returns
    -------
    float
        Tension (N); negative means a slack cable.
    """
    xs = _checked_state(x, params)
    moment = [float(m) for m in np.asarray(moment_Nm, dtype=float).reshape(3)]
    _, tension = full_derivative(
        xs, float(thrust_N), moment, param_vector(params), [float(w) for w in wind_mps],
        FLOAT_OPS, params.rotor_lag_s > 0.0,
    )
    return float(tension)


def swing_angles(q: np.ndarray) -> np.ndarray:
    """Swing angles of cable vector(s) (docs/conventions.md, "Frames and units").

    Parameters
    ----------
    q : numpy.ndarray
        Cable vector(s) (..., 3), vehicle to load.

    Returns
    -------
    numpy.ndarray
        (..., 2) ``(atan2(q_x, -q_z), atan2(q_y, -q_z))`` in rad.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        # One vector is the simulator's hot path: scalar atan2 avoids array overhead.
        qx, qy, qz = q.tolist()
        return np.array([math.atan2(qx, -qz), math.atan2(qy, -qz)])
    return np.stack([np.arctan2(q[..., 0], -q[..., 2]), np.arctan2(q[..., 1], -q[..., 2])], axis=-1)


def cable_from_swing(swing_rad: Sequence[float]) -> np.ndarray:
    """The unit cable vector with given swing angles (inverse of `swing_angles`).

    Parameters
    ----------
    swing_rad : sequence of float
        Swing angles (2,) rad.

    Returns
    -------
    numpy.ndarray
        ``q`` (3,).
    """
    sx, sy = (float(s) for s in swing_rad)
    v = np.array([math.tan(sx), math.tan(sy), -1.0])
    return v / np.linalg.norm(v)


def quad_position(x: np.ndarray, cable_length_m: float) -> np.ndarray:
    """Vehicle position ``x_Q = x_L - L q``.

    Parameters
    ----------
    x : numpy.ndarray
        State(s) (..., 19 or more).
    cable_length_m : float
        Cable length (m).

    Returns
    -------
    numpy.ndarray
        (..., 3) m.
    """
    x = np.asarray(x, dtype=float)
    return x[..., 0:3] - cable_length_m * x[..., 6:9]


def quad_velocity(x: np.ndarray, cable_length_m: float) -> np.ndarray:
    """Vehicle velocity ``v_Q = v_L - L q_dot``.

    Parameters
    ----------
    x : numpy.ndarray
        State(s) (..., 19 or more).
    cable_length_m : float
        Cable length (m).

    Returns
    -------
    numpy.ndarray
        (..., 3) m/s.
    """
    x = np.asarray(x, dtype=float)
    return x[..., 3:6] - cable_length_m * x[..., 9:12]


def hover_state(
    load_position_m: Sequence[float] | np.ndarray,
    params: PlantParams,
    swing_rad: Sequence[float] = (0.0, 0.0),
) -> np.ndarray:
    """A state at rest, level, with the load at `load_position_m` and the given swing.

    With rotor lag on, the actuator states start at the hover thrust ``m_v g`` and zero moments.

    Parameters
    ----------
    load_position_m : sequence of float or numpy.ndarray
        Load position (3,) m.
    params : PlantParams
        Plant parameters.
    swing_rad : sequence of float
        Swing angles (2,) rad.

    Returns
    -------
    numpy.ndarray
        The state (19, or 23 with rotor lag).
    """
    x = np.zeros(STATE_SIZE)
    x[LOAD_POSITION] = load_position_m
    x[CABLE_DIRECTION] = cable_from_swing(swing_rad)
    x[QUATERNION] = (1.0, 0.0, 0.0, 0.0)
    if params.rotor_lag_s > 0.0:
        x = np.concatenate([x, [params.vehicle_mass_kg * params.gravity_mps2, 0.0, 0.0, 0.0]])
    return x


def mechanical_energy_J(x: np.ndarray, params: PlantParams) -> float:
    """Kinetic (translational + rotational) plus potential energy of vehicle and load.

    Parameters
    ----------
    x : numpy.ndarray
        State.
    params : PlantParams
        Plant parameters.

    Returns
    -------
    float
        Energy (J).
    """
    x = np.asarray(x, dtype=float)
    v_l = x[LOAD_VELOCITY]
    v_q = quad_velocity(x, params.cable_length_m)
    w_b = x[BODY_RATE]
    z_l = x[2]
    z_q = quad_position(x, params.cable_length_m)[2]
    kinetic = 0.5 * params.load_mass_kg * v_l @ v_l + 0.5 * params.quad_mass_kg * v_q @ v_q
    rotational = 0.5 * float(np.dot(np.asarray(params.inertia_kgm2) * w_b, w_b))
    potential = params.gravity_mps2 * (params.load_mass_kg * z_l + params.quad_mass_kg * z_q)
    return float(kinetic + rotational + potential)
