"""`kind = "geometric"`: the load-position controller of Sreenath, Lee and Kumar.

K. Sreenath, T. Lee, V. Kumar, "Geometric control and differential flatness of a
quadrotor UAV with a cable-suspended load", CDC 2013, section IV (load position
tracking through the cable attitude). With ``m_Q`` the vehicle mass, ``m_L`` the load
mass, ``l`` the cable length (all nominal, from ``[model]``), ``q`` the unit cable vector
from vehicle to load and ``e3`` up (docs/conventions.md "Frames and units")::

    e_x = x_L - x_L,d,   e_v = v_L - v_L,d
    A   = -k_x e_x - k_v e_v + (m_Q + m_L)(a_L,d + g e3) + m_Q l (q_dot . q_dot) q
    q_c = -A / |A|,      F_n = (A . q) q                                 (load position loop)
    e_q = q x (q x q_c),   e_q_dot = q_dot - (q_c x q_c_dot) x q
    F_pd = -k_q e_q - k_w e_q_dot
    F_ff = m_Q l (q . (q_c x q_c_dot)) (q x q_dot) + m_Q l (q_c x q_c_ddot) x q
    F    = F_n - F_pd - F_ff                                             (cable attitude loop on S^2)

The paper's third loop tracks the vehicle attitude so that its thrust ``f R e3`` realises
``F`` (``f = F . R e3``, ``R e3 -> F / |F|``). This plant's onboard flight controller does
exactly that from an acceleration command: it forms ``F = m_v (a_cmd + g e3)`` and tracks
``b3_d = F / |F|`` with the SO(3) controller of Lee, Leok, McClamroch (CDC 2010), with
``f = F . R e3`` (`slungload.plant.flight_controller`). So the command is
``a_cmd = F / m_v - g e3`` with the nominal take-off mass ``m_v``, the flight controller
plays the paper's quadrotor-attitude loop, and both of the paper's outer loops (load
position, cable attitude) stay here, unchanged. Differences from the paper: the
flight controller's tilt and thrust limits, and the per-axis clip of ``a_cmd``.

State used: ``x_L, v_L`` from ``estimate.load_position_m`` / ``load_velocity_mps``; ``q,
q_dot`` from the swing angles and rates by `slungload.plant.swing_geometry.cable_and_rate`
(the convention ``swing = atan2(q_xy, -q_z)``).

``q_c_dot, q_c_ddot``: the paper's ``q_c`` derivatives involve the derivatives of the
estimated errors, i.e. the load's jerk and snap, which noisy estimates cannot give. Here
they are the derivatives of the reference part of ``q_c``, ``-A_ref / |A_ref|`` with
``A_ref = (m_Q + m_L)(a_L,d + g e3)``, by second-order one-sided differences of the
(analytic) reference over one control step; they are exact when the load tracks.

Gains are per unit mass so they read as bandwidths: ``k_x = (m_Q + m_L) kp_load``,
``k_v = (m_Q + m_L) kd_load``, ``k_q = m_Q l kp_cable``, ``k_w = m_Q l kd_cable``. Near
hover the load error obeys ``e_ddot + kd_load e_dot + kp_load e = 0`` once the cable
follows ``q_c``, and the cable error ``m_Q l e_q_ddot = -k_q e_q - k_w e_q_dot``, i.e.
``s^2 + kd_cable s + kp_cable``. Defaults: load loop 2 rad/s with damping 0.9 (as the PD
baseline, ``kp_load = 4, kd_load = 3.6``), cable loop 8 rad/s critically damped
(``kp_cable = 64, kd_cable = 16``): 4x faster than the load loop, so ``q`` follows
``q_c`` (the cascade the paper's proof needs), and about 4x below the flight
controller's 30 rad/s attitude bandwidth, which the cable loop takes as instantaneous.

Noise: the cable loop acts on ``q_dot`` with ``k_w``, so it needs a filtered swing rate.
With the finite-difference rates of ``[estimator] kind = "none"`` (0.35 rad/s of noise
at 0.005 rad and 50 Hz) the commanded force direction jumps every step, the attitude
loop cannot follow it, and the lost thrust leaves the load low; with ``kalman`` (or the
load-aware ``ekf``) it tracks. Measured: docs/findings/design.md, "The geometric
controller's estimator".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from slungload.constraints import Checked, nonnegative, positive
from slungload.controllers.adaptation import AdaptationOptions, CertaintyEquivalence
from slungload.controllers.base import ControllerBase
from slungload.controllers.integral import STATE_NAMES, ClampedIntegral
from slungload.controllers.registry import ControllerKind, register_controller
from slungload.estimate import Estimate
from slungload.plant.params import PlantParams
from slungload.plant.swing_geometry import cable_and_rate
from slungload.reference import Reference

__all__ = [
    "GeometricOptions",
    "desired_cable",
    "cable_force",
    "GeometricController",
]

_E3 = np.array([0.0, 0.0, 1.0])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two (3,) vectors; `np.cross` costs about ten times more on 3-vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@dataclass(frozen=True)
class GeometricOptions(Checked):
    """Gains of `GeometricController` per unit mass (module docstring) and the command bound.

    Parameters
    ----------
    kp_load, kd_load : float
        Load position loop (1/s^2, 1/s), > 0.
    kp_cable, kd_cable : float
        Cable attitude loop (1/s^2, 1/s), > 0.
    cable_feedforward : bool
        Include ``F_ff`` and the ``q_c_dot`` term of ``e_q_dot``.
    adaptation : AdaptationOptions
        ``adaptive`` (masses and cable length from the identified model, default false),
        ``adapt_tolerance_m``, ``adapt_tolerance_kg``; keys flat beside the gains
        (`slungload.controllers.adaptation`).
    max_accel_mps2 : float
        Bound on each command entry (m/s^2), > 0.
    ki_load_xy, ki_load_z : float
        Integral action in the load position loop (1/s^3), >= 0 (default 0: none):
        ``A`` gains ``(m_Q + m_L) ki xi`` with ``xi`` the clamped integral of the load
        error (`slungload.controllers.integral.ClampedIntegral`). Near hover the load
        error obeys ``s^3 + kd_load s^2 + kp_load s + ki``, stable (Routh) for
        ``ki < kp_load kd_load``, which is checked.
    max_integral_mps2 : float
        Bound on the integral's part of ``A / (m_Q + m_L)`` per axis (m/s^2), > 0.
    """

    kp_load: Annotated[float, positive()] = 4.0
    kd_load: Annotated[float, positive()] = 3.6
    kp_cable: Annotated[float, positive()] = 64.0
    kd_cable: Annotated[float, positive()] = 16.0
    cable_feedforward: bool = True
    adaptation: AdaptationOptions = AdaptationOptions()
    max_accel_mps2: Annotated[float, positive()] = 15.0
    ki_load_xy: Annotated[float, nonnegative()] = 0.0
    ki_load_z: Annotated[float, nonnegative()] = 0.0
    max_integral_mps2: Annotated[float, positive()] = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        limit = self.kp_load * self.kd_load
        for name in ("ki_load_xy", "ki_load_z"):
            if getattr(self, name) >= limit:
                raise ValueError(f"{name} = {getattr(self, name)!r} makes the load loop unstable: it must stay "
                                 f"below kp_load * kd_load = {limit!r}")

    @property
    def command_limit_mps2(self) -> float:
        """The controller's bound on each command entry (m/s^2): ``max_accel_mps2``."""
        return self.max_accel_mps2


def desired_cable(force_n: np.ndarray) -> np.ndarray:
    """The desired cable direction ``q_c = -A / |A|``.

    Parameters
    ----------
    force_n : numpy.ndarray
        The load loop's force ``A`` (3,) N, world frame.

    Returns
    -------
    numpy.ndarray
        Unit vector (3,); straight down (``-e3``) if ``|A|`` vanishes (a commanded free
        fall, where no cable direction holds).
    """
    norm = float(np.linalg.norm(force_n))
    return -force_n / norm if norm > 1e-9 else -_E3


def cable_force(q: np.ndarray, q_dot: np.ndarray, q_c: np.ndarray, q_c_dot: np.ndarray, q_c_ddot: np.ndarray,
                load_force_n: np.ndarray, k_q: float, k_w: float, quad_cable_mass_m: float) -> np.ndarray:
    """The vehicle force ``F = F_n - F_pd - F_ff`` (module docstring).

    Parameters
    ----------
    q, q_dot : numpy.ndarray
        The cable direction (3,) and its rate (3,) 1/s.
    q_c, q_c_dot, q_c_ddot : numpy.ndarray
        The desired direction (3,) and its derivatives (1/s, 1/s^2).
    load_force_n : numpy.ndarray
        The load loop's ``A`` (3,) N.
    k_q, k_w : float
        Cable gains (N, N s).
    quad_cable_mass_m : float
        The product ``m_Q l`` (kg m).

    Returns
    -------
    numpy.ndarray
        ``F`` (3,) N, world frame.
    """
    f_n = (load_force_n @ q) * q
    e_q = _cross(q, _cross(q, q_c))
    omega_c = _cross(q_c, q_c_dot)
    e_q_dot = q_dot - _cross(omega_c, q)
    f_pd = -k_q * e_q - k_w * e_q_dot
    f_ff = quad_cable_mass_m * ((q @ omega_c) * _cross(q, q_dot) + _cross(_cross(q_c, q_c_ddot), q))
    return f_n - f_pd - f_ff


class GeometricController(CertaintyEquivalence, ControllerBase):
    """Geometric load-position and cable-attitude control (module docstring).

    With ``adaptive = true`` (`slungload.controllers.adaptation`) ``m_L`` and ``l`` are
    the identified ones (re-set when they leave the dead band): the force ``F`` carries
    the identified total mass and the division by the calibrated ``m_v`` turns it into
    the command the flight controller needs.

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (masses, cable length, gravity, take-off mass; never the
        true plant).
    control_dt_s : float
        The control period (s, also the step of the reference differences), > 0.
    options : GeometricOptions
        Gains and command bound.
    """

    name = "geometric"

    def __init__(self, model: PlantParams, control_dt_s: float, options: GeometricOptions = GeometricOptions()) -> None:
        super().__init__(model, control_dt_s, options)
        gains = np.array([options.ki_load_xy, options.ki_load_xy, options.ki_load_z])
        self.integral = ClampedIntegral(gains, options.max_integral_mps2, control_dt_s)
        self._integrates = bool(np.any(gains > 0.0))
        self.nominal_state_names = STATE_NAMES if self._integrates else ()
        self.start_design(options.adaptation)
        # The cable feedforward differentiates the reference acceleration at t, t + h, t + 2h.
        self.reference_preview_steps = 2 if options.cable_feedforward else 0

    def design(self, model: PlantParams) -> None:
        """The paper's gains and masses of `model` (module docstring).

        Parameters
        ----------
        model : PlantParams
            The masses and cable length to take.
        """
        options = self.options
        self._total_mass_kg = model.total_mass_kg
        self._vehicle_mass_kg = model.vehicle_mass_kg
        self._quad_cable_mass_m = model.quad_mass_kg * model.cable_length_m
        self._k_x = self._total_mass_kg * options.kp_load
        self._k_v = self._total_mass_kg * options.kd_load
        self._k_q = self._quad_cable_mass_m * options.kp_cable
        self._k_w = self._quad_cable_mass_m * options.kd_cable
        self._gravity = model.gravity_mps2 * _E3

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """The paper's gains from the per-unit-mass options (module docstring), each a 0-d
        array (they act on vectors, not per axis): ``k_x`` (N/m), ``k_v`` (N s/m) of the
        load loop, ``k_q`` (N), ``k_w`` (N s) of the cable loop."""
        return {name: np.array(value) for name, value in
                (("k_x", self._k_x), ("k_v", self._k_v), ("k_q", self._k_q), ("k_w", self._k_w))}

    def reset(self, rng: np.random.Generator) -> None:
        """The nominal design again and an empty integral; nothing is drawn.

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused.
        """
        super().reset(rng)
        self.integral.reset()

    def get_state(self) -> np.ndarray:
        """The load-error integral ``xi`` (3,) m s with integral action, else empty (`state_names`)."""
        return self.integral.state_ms.copy() if self._integrates else np.zeros(0)

    def set_state(self, state: np.ndarray) -> None:
        """Replace the integral by `state` (3,) m s (`ClampedIntegral.set`); without
        integral action only an empty `state` is accepted.

        Parameters
        ----------
        state : numpy.ndarray
            As `get_state` gives it.

        Raises
        ------
        ValueError
            When `state` does not fit `state_names`.
        """
        if self._integrates:
            self.integral.set(state)
        elif np.size(state):
            raise ValueError(f"geometric without integral action has no state, got {np.size(state)} numbers")

    def reference_cable(self, reference: Reference, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Derivatives of the reference part of ``q_c`` by one-sided second-order
        differences over one control step (module docstring).

        Parameters
        ----------
        reference : Reference
            The load trajectory.
        t : float
            Time (s).

        Returns
        -------
        tuple of numpy.ndarray
            ``q_c_dot`` (3,) 1/s and ``q_c_ddot`` (3,) 1/s^2.
        """
        h = self.control_dt_s
        q0, q1, q2 = (desired_cable(self._total_mass_kg * (reference.sample(t + k * h).acc + self._gravity))
                      for k in range(3))
        return (-3.0 * q0 + 4.0 * q1 - q2) / (2.0 * h), (q0 - 2.0 * q1 + q2) / (h * h)

    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """``a_cmd = F / m_v - g e3`` (module docstring; `ControllerBase.unclipped_command`);
        adaptive: after `adapt`; with integral action, then this step's load error is
        integrated (clamped against the axes the command saturates)."""
        self.adapt(estimate)
        ref = reference.sample(t)
        qx, qy, qz, dqx, dqy, dqz = cable_and_rate(float(estimate.swing_rad[0]), float(estimate.swing_rad[1]),
                                                   float(estimate.swing_rate_radps[0]),
                                                   float(estimate.swing_rate_radps[1]))
        q, q_dot = np.array([qx, qy, qz]), np.array([dqx, dqy, dqz])
        load_force = (-self._k_x * (estimate.load_position_m - ref.pos)
                      - self._k_v * (estimate.load_velocity_mps - ref.vel)
                      + self._total_mass_kg * (ref.acc + self._gravity) + self._quad_cable_mass_m * (q_dot @ q_dot) * q)
        if self.options.cable_feedforward:
            q_c_dot, q_c_ddot = self.reference_cable(reference, t)
        else:
            q_c_dot = q_c_ddot = np.zeros(3)
        if self._integrates:
            load_force = load_force + self._total_mass_kg * self.integral.contribution_mps2()
        force = cable_force(q, q_dot, desired_cable(load_force), q_c_dot, q_c_ddot, load_force, self._k_q, self._k_w,
                            self._quad_cable_mass_m)
        command = force / self._vehicle_mass_kg - self._gravity
        if self._integrates:
            self.integral.update(ref.pos - estimate.load_position_m, command, self.options.max_accel_mps2)
        return command


register_controller("geometric", ControllerKind(GeometricController, GeometricOptions))
