"""An elastic cable that can go slack: vehicle and load as two free bodies joined by a
spring-damper that pulls only when stretched (docs/conventions.md, "Elastic cable").

The rigid model (`slungload.plant.dynamics`) holds the load at the cable's length; here the
vehicle's position is a state of its own and the cable a unilateral force, the hybrid
taut/slack model of RotorTM (Li, Wang, Liu, Dong, Sreenath, Kumar, "RotorTM: a flexible
simulator for aerial transportation and manipulation", IEEE T-RO 2023). With
``d = x_L - x_Q``, ``n = d / |d|``, stretch ``s = |d| - L`` and its rate ``s_dot = n . (v_L - v_Q)``::

    T = k s + c s_dot   while taut,   T = 0   while slack
    m_L a_L = F_L - T n - m_L g e3
    m_Q a_Q = f R e3 + F_Q + T n - m_Q g e3

with the attitude, drag and rotor lag as in the rigid model. The cable is taut while the
guard ``sigma = min(k s, k s + c s_dot)`` (N) is positive: stretched and not retracting so
fast that the damper would push. ``sigma`` is continuous, and within a mode the right-hand
side is smooth, so each substep is RK4 in the mode of its start; when ``sigma`` changes sign
over it, the crossing time is located by the Illinois variant of regula falsi (Dowell and
Jarratt, BIT 1971) on the substep's own RK4 flow and the rest of the substep is integrated in
the new mode. A switch is thus found where the flow crosses, not where a step ends.

The cable's axial mode is stiff (``sqrt(k / mu)``, ``mu`` the reduced mass: 490 rad/s for
1e4 N/m and the preset): `substeps` splits each inner step so that RK4 resolves it.

State (19, or 23 with rotor lag; `ELASTIC_STATE_NAMES`): load position and velocity, vehicle
position and velocity, quaternion, body rates, then the lag states. The equations are
written once over scalars, evaluated on floats (`inner_step`, the readable reference) and on
CasADi symbols (the compiled `ElasticStepper`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from slungload.plant.codegen import bind_buffer, compilation_enabled, compile_function, find_compiler
from slungload.plant.dynamics import (
    LAG_SIZE,
    PARAM_NAMES,
    STATE_SIZE,
    Ops,
    ParamVector,
    attitude_terms,
    cable_from_swing,
    dot,
    drag_force,
    param_vector,
    rotation_columns,
    swing_angles,
)
from slungload.plant.flight_controller import flight_control_terms
from slungload.plant.params import PlantParams

__all__ = [
    "ELASTIC_STATE_NAMES",
    "CableVector",
    "ELASTIC_PARAM_NAMES",
    "LOCATE_ITERATIONS",
    "SUBSTEP_RATE_BOUND",
    "cable_vector",
    "substeps",
    "elastic_derivative",
    "cable_guard_N",
    "cable_stretch_m",
    "cable_tension_N",
    "located_substep",
    "hold_step",
    "inner_step",
    "elastic_hover_state",
    "elastic_readings",
    "elastic_energy_J",
    "elastic_event_state",
    "ElasticStepper",
]

ELASTIC_STATE_NAMES: tuple[str, ...] = (
    "load_x_m", "load_y_m", "load_z_m", "load_vx_mps", "load_vy_mps", "load_vz_mps",
    "quad_x_m", "quad_y_m", "quad_z_m", "quad_vx_mps", "quad_vy_mps", "quad_vz_mps",
    "quat_w", "quat_x", "quat_y", "quat_z", "omega_x_radps", "omega_y_radps", "omega_z_radps",
)
"""Names of the elastic plant's 19 state entries (`LAG_NAMES` follow with rotor lag)."""

LOCATE_ITERATIONS = 8
"""Illinois iterations that locate a switch within a substep (a fixed count, the same on floats
and in the compiled step); they put a free flight's switch to taut within 1e-12 s of the
analytic time (tests/test_plant_elastic_cable.py)."""

SUBSTEP_RATE_BOUND = 0.25
"""Largest ``h (sqrt(k / mu) + c / mu)`` of a substep ``h``: RK4's amplitude error per step of
the axial mode is then below 1e-5 (``(h w)^6 / 144``)."""


class CableVector(NamedTuple):
    """The elastic cable's parameters in the order the compiled step takes them after `PARAM_NAMES`."""

    stiffness: Any
    damping: Any


ELASTIC_PARAM_NAMES: tuple[str, ...] = PARAM_NAMES + tuple(CableVector.__annotations__)
"""The flat parameter vector of the compiled elastic step: `PARAM_NAMES`, then `CableVector`'s fields."""


class _Ops(NamedTuple):
    sqrt: Callable[[Any], Any]
    fmin: Callable[[Any, Any], Any]
    fmax: Callable[[Any, Any], Any]
    if_else: Callable[[Any, Any, Any], Any]


_FLOAT = _Ops(math.sqrt, min, max, lambda c, a, b: a if c else b)
_CASADI = _Ops(ca.sqrt, ca.fmin, ca.fmax, ca.if_else)


def _as_ops(ops: _Ops) -> Ops:
    return Ops(ops.sqrt, ops.fmin, ops.fmax)


def cable_vector(params: PlantParams) -> CableVector:
    """The elastic cable's numbers of `params`: ``(k, c)`` in N/m and N s/m."""
    return CableVector(params.cable_stiffness_Npm, params.cable_damping_Nspm)


def substeps(params: PlantParams, inner_dt_s: float) -> int:
    """RK4 substeps per inner step for the elastic cable.

    Parameters
    ----------
    params : PlantParams
        The true plant (stiffness, damping, masses).
    inner_dt_s : float
        The inner step (s), over which the flight controller holds its output.

    Returns
    -------
    int
        The least ``n >= 1`` with ``(inner_dt_s / n) (sqrt(k / mu) + c / mu) <= SUBSTEP_RATE_BOUND``,
        ``mu = m_Q m_L / (m_Q + m_L)``: 5 for the default cable (1e4 N/m, 2 N s/m), the preset and
        the shipped 2 ms step.
    """
    mu = params.quad_mass_kg * params.load_mass_kg / params.total_mass_kg
    rate = math.sqrt(params.cable_stiffness_Npm / mu) + params.cable_damping_Nspm / mu
    return max(1, math.ceil(inner_dt_s * rate / SUBSTEP_RATE_BOUND - 1e-9))


def _stretch_terms(x: Sequence[Any], length: Any, ops: _Ops) -> tuple[list[Any], Any, Any]:
    """Unit vector ``n`` from vehicle to load, stretch ``s`` (m) and its rate (m/s)."""
    d = [x[i] - x[6 + i] for i in range(3)]
    dist = ops.sqrt(dot(d, d))
    n = [c / dist for c in d]
    rate = dot(n, [x[3 + i] - x[9 + i] for i in range(3)])
    return n, dist - length, rate


def _guard(x: Sequence[Any], length: Any, cable: CableVector, ops: _Ops) -> Any:
    _, s, rate = _stretch_terms(x, length, ops)
    return ops.fmin(cable.stiffness * s, cable.stiffness * s + cable.damping * rate)


def _derivative(x: Sequence[Any], thrust: Any, moment: Sequence[Any], p: ParamVector, cable: CableVector,
                wind: Sequence[Any], taut: Any, ops: _Ops, with_lag: bool) -> list[Any]:
    """``dx/dt`` in one mode: `taut` is 1 (the spring-damper pulls, smoothly continued) or 0 (slack)."""
    if with_lag:
        applied = x[19:23]
        thrust, moment = applied[0], applied[1:4]
    v_l, v_q, quat, w_b = x[3:6], x[9:12], x[12:16], x[16:19]
    n, s, rate = _stretch_terms(x, p.length, ops)
    tension = taut * (cable.stiffness * s + cable.damping * rate)
    plain = _as_ops(ops)
    f_load = drag_force(p.c_load, wind, v_l, plain)
    f_quad = drag_force(p.c_quad, wind, v_q, plain)
    _, _, b3 = rotation_columns(quat)
    a_l = [(f_load[i] - tension * n[i]) / p.m_l for i in range(3)]
    a_q = [(thrust * b3[i] + f_quad[i] + tension * n[i]) / p.m_q for i in range(3)]
    a_l[2] = a_l[2] - p.g
    a_q[2] = a_q[2] - p.g
    return list(v_l) + a_l + list(v_q) + a_q + attitude_terms(quat, w_b, moment, p)


def _with_lag_terms(x: Sequence[Any], xdot: list[Any], thrust_cmd: Any, moment_cmd: Sequence[Any],
                    p: ParamVector) -> list[Any]:
    commanded = [thrust_cmd, moment_cmd[0], moment_cmd[1], moment_cmd[2]]
    return xdot + [(commanded[i] - x[19 + i]) / p.tau_lag for i in range(4)]


def _rhs(x: Sequence[Any], thrust: Any, moment: Sequence[Any], p: ParamVector, cable: CableVector,
         wind: Sequence[Any], taut: Any, ops: _Ops, with_lag: bool) -> list[Any]:
    xdot = _derivative(x, thrust, moment, p, cable, wind, taut, ops, with_lag)
    return _with_lag_terms(x, xdot, thrust, moment, p) if with_lag else xdot


def _rk4(x: list[Any], h: Any, f: Callable[[list[Any]], list[Any]]) -> list[Any]:
    n = len(x)
    k1 = f(x)
    k2 = f([x[i] + 0.5 * h * k1[i] for i in range(n)])
    k3 = f([x[i] + 0.5 * h * k2[i] for i in range(n)])
    k4 = f([x[i] + h * k3[i] for i in range(n)])
    return [x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(n)]


def _substep_start(x: list[Any], thrust: Any, moment: Sequence[Any], p: ParamVector, cable: CableVector,
                   wind: Sequence[Any], h: Any, ops: _Ops, with_lag: bool) -> tuple[Any, list[Any], Any, Any, Any]:
    """The substep in the mode of its start: ``(taut0, x_end, sigma(x), sigma(x_end), switched)``."""
    g0 = _guard(x, p.length, cable, ops)
    taut0 = ops.if_else(g0 > 0.0, 1.0, 0.0)
    x_end = _rk4(x, h, _flow(thrust, moment, p, cable, wind, taut0, ops, with_lag))
    g1 = _guard(x_end, p.length, cable, ops)
    return taut0, x_end, g0, g1, ops.if_else(taut0 > 0.5, g1 <= 0.0, g1 > 0.0)


def _flow(thrust: Any, moment: Sequence[Any], p: ParamVector, cable: CableVector, wind: Sequence[Any], taut: Any,
          ops: _Ops, with_lag: bool) -> Callable[[list[Any]], list[Any]]:
    return lambda state: _rhs(state, thrust, moment, p, cable, wind, taut, ops, with_lag)


def _located(x: list[Any], thrust: Any, moment: Sequence[Any], p: ParamVector, cable: CableVector,
             wind: Sequence[Any], h: Any, taut0: Any, g0: Any, g1: Any, ops: _Ops,
             with_lag: bool) -> tuple[list[Any], Any]:
    """The substep with its switch located: the state after it and the time slack in it (s).

    Illinois steps on ``tau -> sigma(RK4(x, tau))`` over the bracket ``[0, h]``, whose ends
    `g0` and `g1` have opposite signs; then the rest of the substep in the other mode.
    """
    lo, f_lo, hi, f_hi = 0.0 * h, g0, h, g1
    x_hi = x
    for _ in range(LOCATE_ITERATIONS):
        # A zero denominator means the bracket has closed on a root (the start itself, when the
        # substep begins exactly on the switch): stay there.
        denominator = f_hi - f_lo
        closed = denominator == 0.0
        tau = ops.if_else(closed, hi, hi - f_hi * (hi - lo) / ops.if_else(closed, 1.0, denominator))
        tau = ops.fmin(ops.fmax(tau, ops.fmin(lo, hi)), ops.fmax(lo, hi))
        x_tau = _rk4(x, tau, _flow(thrust, moment, p, cable, wind, taut0, ops, with_lag))
        f_tau = _guard(x_tau, p.length, cable, ops)
        keep_lo = f_tau * f_hi < 0.0
        lo, f_lo = ops.if_else(keep_lo, hi, lo), ops.if_else(keep_lo, f_hi, 0.5 * f_lo)
        hi, f_hi, x_hi = tau, f_tau, x_tau
    rest = _rk4(x_hi, h - hi, _flow(thrust, moment, p, cable, wind, 1.0 - taut0, ops, with_lag))
    return rest, (1.0 - taut0) * hi + taut0 * (h - hi)


def located_substep(x: list[Any], thrust: Any, moment: Sequence[Any], p: ParamVector, cable: CableVector,
                    wind: Sequence[Any], h: float, with_lag: bool) -> tuple[list[Any], float, int]:
    """One RK4 substep of length `h` with a taut/slack switch located inside it, on floats.

    The substep is taken in the mode of its start (taut when the guard ``sigma > 0``). When
    ``sigma`` at its end has the other sign, `LOCATE_ITERATIONS` Illinois steps on
    ``tau -> sigma(RK4(x, tau))`` find the crossing ``tau`` (the bracket's ends have opposite
    signs); the state there is carried on in the
    other mode for ``h - tau``. At most one switch per substep is located (a second one inside
    the same substep, a graze shorter than ``h``, is missed).

    Parameters
    ----------
    x : list of float
        State, laid out as `ELASTIC_STATE_NAMES`.
    thrust, moment
        Thrust (N) and body moments (3,) N m, held.
    p, cable
        Flat parameters (`ParamVector`, `CableVector`).
    wind : sequence of float
        World-frame wind (3,) m/s.
    h : float
        The substep (s).
    with_lag : bool
        Whether `x` carries the rotor-lag states.

    Returns
    -------
    tuple
        The state after the substep, the time spent slack in it (s) and 1 if it switched, else 0.
    """
    taut0, x_end, g0, g1, switched = _substep_start(x, thrust, moment, p, cable, wind, h, _FLOAT, with_lag)
    if not switched:
        return x_end, (1.0 - taut0) * h, 0
    x_next, slack_s = _located(x, thrust, moment, p, cable, wind, h, taut0, g0, g1, _FLOAT, with_lag)
    return x_next, slack_s, 1


def _renormalise(x: list[Any], ops: _Ops) -> list[Any]:
    quat = x[12:16]
    norm = ops.sqrt(sum(c * c for c in quat))
    return x[0:12] + [c / norm for c in quat] + x[16:]


def _held_steps(x: list[Any], thrust: Any, moment: Sequence[Any], p: ParamVector, cable: CableVector,
                wind: Sequence[Any], dt: float, n_sub: int, with_lag: bool) -> tuple[list[Any], float, int]:
    slack, switches = 0.0, 0
    h = dt / n_sub
    for _ in range(n_sub):
        x, slack_s, switched = located_substep(x, thrust, moment, p, cable, wind, h, with_lag)
        slack, switches = slack + slack_s, switches + switched
    return _renormalise(x, _FLOAT), slack, switches


def _tension(x: Sequence[Any], length: Any, cable: CableVector, ops: _Ops) -> Any:
    _, s, rate = _stretch_terms(x, length, ops)
    return ops.if_else(_guard(x, length, cable, ops) > 0.0, cable.stiffness * s + cable.damping * rate, 0.0)


def _controls(x: list[Any], accel_cmd: Sequence[Any], p: ParamVector, cable: CableVector,
              ops: _Ops) -> tuple[Any, list[Any], Any]:
    """What the flight controller holds over an inner step, and the tension (N) at its start."""
    thrust, moment = flight_control_terms(x[12:16], x[16:19], accel_cmd, p, _as_ops(ops))
    return thrust, moment, _tension(x, p.length, cable, ops)


def _floats(x: np.ndarray | Sequence[float]) -> list[float]:
    return [float(v) for v in np.asarray(x, dtype=float).reshape(-1)]


def _check(x: np.ndarray | Sequence[float], with_lag: bool) -> list[float]:
    values = _floats(x)
    expected = STATE_SIZE + (LAG_SIZE if with_lag else 0)
    if len(values) != expected:
        raise ValueError(f"an elastic-cable state has {expected} entries, got {len(values)}")
    return values


def elastic_derivative(x: np.ndarray, thrust_N: float, moment_Nm: Sequence[float], params: PlantParams,
                       wind_mps: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Time derivative of the elastic-cable plant's state (module docstring).

    Parameters
    ----------
    x : numpy.ndarray
        State (19, or 23 with rotor lag), laid out as `ELASTIC_STATE_NAMES`.
    thrust_N : float
        Collective thrust along ``b3`` (N; commanded, with rotor lag).
    moment_Nm : sequence of float
        Body moments (3,) N m.
    params : PlantParams
        The true plant.
    wind_mps : sequence of float
        World-frame air velocity (3,) m/s.

    Returns
    -------
    numpy.ndarray
        ``dx/dt``; the cable pulls only where `cable_guard_N` is positive.
    """
    with_lag = params.rotor_lag_s > 0.0
    xs = _check(x, with_lag)
    p, cable = param_vector(params), cable_vector(params)
    taut = 1.0 if _guard(xs, p.length, cable, _FLOAT) > 0.0 else 0.0
    return np.array(_rhs(xs, float(thrust_N), _floats(moment_Nm), p, cable, _floats(wind_mps), taut, _FLOAT,
                         with_lag))


def cable_guard_N(x: np.ndarray, params: PlantParams) -> float:
    """The switching function ``sigma = min(k s, k s + c s_dot)`` (N): taut while positive.

    Parameters
    ----------
    x : numpy.ndarray
        State, laid out as `ELASTIC_STATE_NAMES`.
    params : PlantParams
        The true plant.

    Returns
    -------
    float
        ``sigma`` (N).
    """
    return float(_guard(_floats(x), params.cable_length_m, cable_vector(params), _FLOAT))


def cable_stretch_m(x: np.ndarray, params: PlantParams) -> float:
    """Stretch ``s = |x_L - x_Q| - L`` (m); negative while the cable is slack and shorter than its length.

    Parameters
    ----------
    x : numpy.ndarray
        State, laid out as `ELASTIC_STATE_NAMES`.
    params : PlantParams
        The true plant.

    Returns
    -------
    float
        ``s`` (m).
    """
    return float(_stretch_terms(_floats(x), params.cable_length_m, _FLOAT)[1])


def cable_tension_N(x: np.ndarray, params: PlantParams) -> float:
    """Tension the cable pulls with (N): ``k s + c s_dot`` while taut, 0 while slack.

    Parameters
    ----------
    x : numpy.ndarray
        State, laid out as `ELASTIC_STATE_NAMES`.
    params : PlantParams
        The true plant.

    Returns
    -------
    float
        ``T >= 0`` (N).
    """
    return float(_tension(_floats(x), params.cable_length_m, cable_vector(params), _FLOAT))


def hold_step(x: np.ndarray, thrust_N: float, moment_Nm: Sequence[float], p: ParamVector, cable: CableVector,
              dt_s: float, n_sub: int, wind_mps: Sequence[float] = (0.0, 0.0, 0.0),
              with_lag: bool = False) -> tuple[np.ndarray, float, int]:
    """`n_sub` located substeps over `dt_s` with thrust and moments held, on floats.

    The flat parameters are given directly so that a test may take gravity and drag out
    (``param_vector(params)._replace(g=0.0, c_quad=0.0, c_load=0.0)``).

    Parameters
    ----------
    x : numpy.ndarray
        State, laid out as `ELASTIC_STATE_NAMES`.
    thrust_N : float
        Thrust (N), held.
    moment_Nm : sequence of float
        Body moments (3,) N m, held.
    p : ParamVector
        The plant's flat parameters (`slungload.plant.dynamics.param_vector`).
    cable : CableVector
        Stiffness (N/m) and damping (N s/m).
    dt_s : float
        The step (s).
    n_sub : int
        Substeps, >= 1.
    wind_mps : sequence of float
        World-frame wind (3,) m/s.
    with_lag : bool
        Whether `x` carries the rotor-lag states.

    Returns
    -------
    tuple
        The state after `dt_s`, the time slack in it (s) and the switches located.
    """
    x_next, slack, switches = _held_steps(_check(x, with_lag), float(thrust_N), _floats(moment_Nm), p, cable,
                                          _floats(wind_mps), float(dt_s), int(n_sub), with_lag)
    return np.array(x_next), float(slack), int(switches)


def inner_step(x: np.ndarray, accel_cmd_mps2: Sequence[float], params: PlantParams, dt_s: float,
               wind_mps: Sequence[float] = (0.0, 0.0, 0.0)) -> tuple[np.ndarray, float, float, int]:
    """One inner step of the elastic plant on Python floats: the readable reference of `ElasticStepper`.

    The flight controller samples the state once and holds thrust and moments over the
    `substeps` substeps, as over the rigid model's one RK4 step.

    Parameters
    ----------
    x : numpy.ndarray
        State, laid out as `ELASTIC_STATE_NAMES`.
    accel_cmd_mps2 : sequence of float
        The acceleration command (3,) m/s^2.
    params : PlantParams
        The true plant.
    dt_s : float
        The inner step (s).
    wind_mps : sequence of float
        World-frame wind (3,) m/s.

    Returns
    -------
    tuple
        The next state, the tension (N) at the start, the time slack (s) and the switches located.
    """
    with_lag = params.rotor_lag_s > 0.0
    xs, p, cable = _check(x, with_lag), param_vector(params), cable_vector(params)
    thrust, moment, tension = _controls(xs, _floats(accel_cmd_mps2), p, cable, _FLOAT)
    x_next, slack, switches = _held_steps(xs, thrust, moment, p, cable, _floats(wind_mps), float(dt_s),
                                          substeps(params, dt_s), with_lag)
    return np.array(x_next), float(tension), float(slack), int(switches)


def elastic_hover_state(load_position_m: Sequence[float] | np.ndarray, params: PlantParams,
                        swing_rad: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """A state at rest, level, the load at `load_position_m`, the cable at the given swing and
    stretched by the load's weight ``m_L g / k`` (so a hanging load starts in equilibrium).

    Parameters
    ----------
    load_position_m : sequence of float or numpy.ndarray
        Load position (3,) m.
    params : PlantParams
        The true plant.
    swing_rad : sequence of float
        Swing angles (2,) rad.

    Returns
    -------
    numpy.ndarray
        The state (19, or 23 with rotor lag, the lag states at the hover thrust ``m_v g``).
    """
    x = np.zeros(STATE_SIZE)
    x[0:3] = load_position_m
    stretch = params.load_mass_kg * params.gravity_mps2 / params.cable_stiffness_Npm
    x[6:9] = x[0:3] - (params.cable_length_m + stretch) * cable_from_swing(swing_rad)
    x[12] = 1.0
    if params.rotor_lag_s > 0.0:
        x = np.concatenate([x, [params.vehicle_mass_kg * params.gravity_mps2, 0.0, 0.0, 0.0]])
    return x


def elastic_readings(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What ideal sensors read: the same quantities as on the rigid plant.

    Parameters
    ----------
    x : numpy.ndarray
        State, laid out as `ELASTIC_STATE_NAMES`.

    Returns
    -------
    tuple of numpy.ndarray
        Vehicle position (3,) m, vehicle velocity (3,) m/s, load position (3,) m and the swing
        angles (2,) rad of the vehicle-to-load vector (`slungload.plant.dynamics.swing_angles`).
    """
    x = np.asarray(x, dtype=float)
    return x[6:9].copy(), x[9:12].copy(), x[0:3].copy(), swing_angles(x[0:3] - x[6:9])


def elastic_energy_J(x: np.ndarray, params: PlantParams, gravity_mps2: float | None = None) -> float:
    """Kinetic (translational and rotational), gravitational and spring energy (J).

    Parameters
    ----------
    x : numpy.ndarray
        State, laid out as `ELASTIC_STATE_NAMES`.
    params : PlantParams
        The plant (masses, inertia, length, stiffness).
    gravity_mps2 : float or None
        ``g`` (m/s^2) of the potential; None: ``params.gravity_mps2``.

    Returns
    -------
    float
        The energy; the spring's ``k s^2 / 2`` counts only while stretched (``s > 0``).
    """
    x = np.asarray(x, dtype=float)
    g = params.gravity_mps2 if gravity_mps2 is None else gravity_mps2
    v_l, v_q, w_b = x[3:6], x[9:12], x[16:19]
    kinetic = 0.5 * params.load_mass_kg * v_l @ v_l + 0.5 * params.quad_mass_kg * v_q @ v_q
    rotational = 0.5 * float(np.dot(np.asarray(params.inertia_kgm2) * w_b, w_b))
    potential = g * (params.load_mass_kg * x[2] + params.quad_mass_kg * x[8])
    stretch = max(0.0, cable_stretch_m(x, params))
    return float(kinetic + rotational + potential + 0.5 * params.cable_stiffness_Npm * stretch * stretch)


def elastic_event_state(x: np.ndarray, old_length_m: float, new_length_m: float) -> np.ndarray:
    """The state just after the cable's length changes from `old_length_m` to `new_length_m`.

    As on the rigid plant (`slungload.plant.apply_event`): the load keeps its position and
    velocity and the vehicle its velocity, and the vehicle moves along the cable by the
    change, so the stretch (and the tension) is the same before and after.

    Parameters
    ----------
    x : numpy.ndarray
        State, laid out as `ELASTIC_STATE_NAMES`.
    old_length_m, new_length_m : float
        The cable's length before and after (m).

    Returns
    -------
    numpy.ndarray
        The new state (a copy).
    """
    x = np.array(x, dtype=float)
    d = x[0:3] - x[6:9]
    x[6:9] = x[6:9] - (new_length_m - old_length_m) * d / np.linalg.norm(d)
    return x


def _symbols(with_lag: bool) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ParamVector, CableVector]:
    n_x = STATE_SIZE + (LAG_SIZE if with_lag else 0)
    x, thrust, moment = ca.SX.sym("x", n_x), ca.SX.sym("thrust"), ca.SX.sym("moment", 3)
    wind, pv = ca.SX.sym("wind", 3), ca.SX.sym("p", len(ELASTIC_PARAM_NAMES))
    n_p = len(PARAM_NAMES)
    return (x, thrust, moment, wind, pv, ParamVector(*[pv[i] for i in range(n_p)]),
            CableVector(pv[n_p], pv[n_p + 1]))


def _entries(v: ca.SX) -> list[Any]:
    return [v[i] for i in range(v.shape[0])]


@functools.lru_cache(maxsize=8)
def _substep_function(with_lag: bool) -> ca.Function:
    """One located substep as a Function whose located branch runs only when the mode switches
    (a `casadi.Function.if_else` is a real branch in the generated C)."""
    x, thrust, moment, wind, pv, p, cable = _symbols(with_lag)
    h, taut0, g0, g1 = ca.SX.sym("h"), ca.SX.sym("taut0"), ca.SX.sym("g0"), ca.SX.sym("g1")
    xl, ml, wl = _entries(x), _entries(moment), _entries(wind)
    t0, x_end, f0, f1, switched = _substep_start(xl, thrust, ml, p, cable, wl, h, _CASADI, with_lag)
    start = ca.Function("elastic_substep_start", [x, thrust, moment, wind, pv, h],
                        [t0, ca.vertcat(*x_end), f0, f1, switched])
    x_end_in = ca.SX.sym("x_end", x.shape[0])
    branch_inputs = [x, thrust, moment, wind, pv, h, taut0, g0, g1, x_end_in]
    rest, slack = _located(xl, thrust, ml, p, cable, wl, h, taut0, g0, g1, _CASADI, with_lag)
    located = ca.Function("elastic_located", branch_inputs, [ca.vertcat(*rest), slack, ca.SX(1.0)])
    plain = ca.Function("elastic_plain", branch_inputs, [x_end_in, (1.0 - taut0) * h, ca.SX(0.0)])
    branch = ca.Function.if_else("elastic_switch", located, plain)
    mx = [ca.MX.sym(name, v.shape[0]) for name, v in zip(("x", "thrust", "moment", "wind", "p", "h"),
                                                         (x, thrust, moment, wind, pv, h), strict=True)]
    t0_m, x_end_m, g0_m, g1_m, switched_m = start.call(mx)
    out = branch.call([switched_m, *mx, t0_m, g0_m, g1_m, x_end_m])
    return ca.Function("elastic_substep", mx, out, ["x", "thrust", "moment", "wind", "p", "h"],
                       ["x_next", "slack_s", "switched"])


@functools.lru_cache(maxsize=8)
def _control_step_function(n_inner: int, n_sub: int, with_lag: bool) -> ca.Function:
    """``elastic_control_step(x, accel_cmd, wind, p, dt) -> (x_next, tension, slack_s, switches)``:
    `n_inner` inner steps of `n_sub` located substeps, as `inner_step` takes them on floats."""
    x, _, _, _, pv, p, cable = _symbols(with_lag)
    accel = ca.SX.sym("accel_cmd", 3)
    thrust, moment, tension = _controls(_entries(x), _entries(accel), p, cable, _CASADI)
    controls = ca.Function("elastic_controls", [x, accel, pv], [thrust, ca.vertcat(*moment), tension])
    renormalise = ca.Function("elastic_renormalise", [x], [ca.vertcat(*_renormalise(_entries(x), _CASADI))])
    n_x = x.shape[0]
    xm, am, wm, pm, dtm = (ca.MX.sym("x", n_x), ca.MX.sym("accel_cmd", 3), ca.MX.sym("wind", 3),
                           ca.MX.sym("p", pv.shape[0]), ca.MX.sym("dt"))
    thrust_m, moment_m, tension_m = controls(xm, am, pm)
    h = dtm / n_sub
    chain = _substep_function(with_lag).mapaccum("elastic_substeps", n_sub, [0], [0])
    xs, slacks, switched = chain(xm, ca.repmat(thrust_m, 1, n_sub), ca.repmat(moment_m, 1, n_sub),
                                 ca.repmat(wm, 1, n_sub), ca.repmat(pm, 1, n_sub), ca.repmat(h, 1, n_sub))
    inner = ca.Function("elastic_inner_step", [xm, am, wm, pm, dtm],
                        [renormalise(xs[:, -1]), tension_m, ca.sum2(slacks), ca.sum2(switched)])
    steps = inner.mapaccum("elastic_inner_steps", n_inner, [0], [0])
    x0 = ca.MX.sym("x0", n_x)
    x_end, tensions, slack_s, switches = steps(x0, ca.repmat(am, 1, n_inner), ca.repmat(wm, 1, n_inner),
                                               ca.repmat(pm, 1, n_inner), ca.repmat(dtm, 1, n_inner))
    return ca.Function("elastic_control_step", [x0, am, wm, pm, dtm],
                       [x_end[:, -1], tensions.T, ca.sum2(slack_s), ca.sum2(switches)],
                       ["x", "accel_cmd", "wind", "p", "dt"], ["x_next", "tension", "slack_s", "switches"])


@functools.lru_cache(maxsize=8)
def _compiled_function(n_inner: int, n_sub: int, with_lag: bool) -> ca.Function | None:
    compiler = find_compiler() if compilation_enabled() else None
    if compiler is None:
        return None
    return compile_function(_control_step_function(n_inner, n_sub, with_lag), "elastic-cable simulator", compiler)


class ElasticStepper:
    """Advances the elastic plant by one control step in compiled code, like
    `slungload.plant.ControlStepper` does the rigid one.

    Parameters
    ----------
    n_inner : int
        Inner steps per control step (the flight controller's rate).
    with_lag : bool
        Whether the state carries the rotor-lag states.
    compiled : bool
        Use the compiled shared library when a C compiler is there.
    """

    def __init__(self, n_inner: int, with_lag: bool, compiled: bool = True) -> None:
        self.n_inner = n_inner
        self.with_lag = with_lag
        self.use_compiled = compiled
        self.state_size = STATE_SIZE + (LAG_SIZE if with_lag else 0)
        self.n_sub = 0
        """RK4 substeps per inner step (`substeps`), set by `set_params`."""
        self._x = np.zeros(self.state_size)
        self._accel = np.zeros(3)
        self._wind = np.zeros(3)
        self._p = np.zeros(len(ELASTIC_PARAM_NAMES))
        self._dt = np.zeros(1)
        self._x_next = np.zeros(self.state_size)
        self.tension_N = np.zeros(n_inner)
        """The tension (N) at the start of each inner step of the last call."""
        self._slack = np.zeros(1)
        self._switches = np.zeros(1)
        self.compiled = False
        self._buffer: Any = None
        self._evaluate: Callable[[], None] = lambda: None

    @property
    def slack_s(self) -> float:
        """Time (s) the cable was slack in the last call."""
        return float(self._slack[0])

    @property
    def switches(self) -> int:
        """Taut/slack switches located in the last call."""
        return int(self._switches[0])

    def set_params(self, params: PlantParams, inner_dt_s: float) -> None:
        """Use these true parameters and inner step from the next call on (choosing `n_sub`).

        Parameters
        ----------
        params : PlantParams
            True plant parameters.
        inner_dt_s : float
            The inner step (s).
        """
        self._p[:] = tuple(param_vector(params)) + tuple(cable_vector(params))
        self._dt[0] = inner_dt_s
        n_sub = substeps(params, inner_dt_s)
        if n_sub != self.n_sub:
            self.n_sub = n_sub
            native = _compiled_function(self.n_inner, n_sub, self.with_lag) if self.use_compiled else None
            self.compiled = native is not None
            function = native if native is not None else _control_step_function(self.n_inner, n_sub, self.with_lag)
            # The buffer object must stay alive as long as the arrays are used with it.
            self._buffer, self._evaluate = bind_buffer(
                function, (self._x, self._accel, self._wind, self._p, self._dt),
                (self._x_next, self.tension_N, self._slack, self._switches))

    def step(self, x: np.ndarray, accel_cmd_mps2: np.ndarray, wind_mps: np.ndarray) -> np.ndarray:
        """The state after one control step; tensions, slack time and switches land in
        `tension_N`, `slack_s` and `switches`.

        Parameters
        ----------
        x : numpy.ndarray
            State, laid out as `ELASTIC_STATE_NAMES`.
        accel_cmd_mps2 : numpy.ndarray
            The acceleration command (3,) m/s^2.
        wind_mps : numpy.ndarray
            World-frame wind (3,) m/s.

        Returns
        -------
        numpy.ndarray
            The next state (a new array).
        """
        if self.n_sub == 0:
            raise RuntimeError("ElasticStepper.step called before set_params")
        self._x[:] = x
        self._accel[:] = accel_cmd_mps2
        self._wind[:] = wind_mps
        self._evaluate()
        return self._x_next.copy()

