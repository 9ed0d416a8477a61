"""`kind = "ekf"`: a load-aware extended Kalman filter (filterpy) that identifies the cable
length and the load mass online.

State (18, `STATE_LAYOUT`): the vehicle's position ``p_Q`` (3, m) and velocity ``v_Q``
(3, m/s), both swing angles ``s`` (2, rad) and their rates (2, rad/s), the cable length
``L`` (m), a vertical force bias ``b_z`` (N) on vehicle and load together, horizontal
force biases ``b_x, b_y`` (N, wind) on the vehicle, and the horizontal part ``b3_h`` of
the thrust axis with its rate (2, 2; 1/s).

Process model: the vehicle and point-mass load of docs/conventions.md, "Plant dynamics",
in swing angles. The flight controller asks for the thrust ``F = m_v (a_cmd + g e3)``
after its tilt and collective limits (`slungload.plant.flight_control_terms`, steps
1-2); its attitude loop turns the thrust axis towards ``F / |F|`` as the second-order
lag its gains are designed for (the model's ``attitude_bandwidth_radps`` ``w`` and
``attitude_damping`` ``zeta``): ``b3_h'' = w^2 (F_h / |F| - b3_h) - 2 zeta w b3_h'``;
the rotors give the collective ``F . b3`` along ``b3`` (step 3). Without that lag (about
``2 zeta / w``, 60 ms) the estimate trails the agile figure eight (docs/conventions.md,
"The load-aware estimator"). To the thrust add ``(b_x, b_y, 0)`` and the nominal
quadratic drag of vehicle and load in still air; the model's masses; ``L`` from the
state. The flight controller is
calibrated with the take-off mass, so a load heavier than the model's ``m_L0`` is a
vertical force deficit: in hover ``b_z = -(m_L - m_L0) g``, and the filter reports the
load mass ``m_L0 - b_z / g`` (variance ``var(b_z) / g^2``); a thrust error looks the same.
``b_z`` accelerates vehicle and load alike by ``b_z / (m_Q + m_L0)``, as a wrong total
mass does: the swing equation has no gravity in it, so neither feels it, and the swing
readings do not argue against the bias (a force on the vehicle alone would change the
pendulum, and on the figure eight the swing would pin the bias near zero). The bias
enters no horizontal equation, so errors of the horizontal model do not leak into the
mass. One RK4 step over the
time since the last observation; its Jacobian (the EKF's ``F``) comes from CasADi's
automatic differentiation of the same expression, exact to round-off. ``L`` and the
biases are random walks.

Measurements, each only when its channel arrived (NaN: dropped) and when the sensors
have it (`SensorNoise.load_position_sensor`): the vehicle position (3), the load
position ``p_Q + L q(s)`` (3) and the swing angles (2). The load position is what makes
the cable length observable: ``|p_L - p_Q| = L``. ``R`` is the sensor stds squared,
floored at ``min_measurement_std``. The vehicle velocity reading is not used.

Why an extended rather than an unscented filter: over one 20 ms step the model is close
to linear, and the measurement is bilinear in ``L`` and the swing, so linearising at the
estimate loses nothing measurable, while the exact Jacobian costs one compiled call per
step; the unscented filter would need 37 sigma points through RK4 for 18 states.

A cable-length event (`slungload.plant.apply_event`) moves the vehicle by the length
change at once, which no random walk explains. When the normalised innovation squared of
the position readings exceeds ``restart_nis`` (a chi-square quantile far beyond chance),
the filter widens the variances of the vehicle position and the cable length to the
cable's prior variance and lets this step's readings place them anew, instead of
following the jump over many seconds.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Annotated

import casadi as ca
import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from slungload.constraints import Checked, between, nonnegative, positive
from slungload.estimate import Estimate, IdentifiedModel
from slungload.estimation.filtering import RecursiveFilterEstimator, present
from slungload.estimation.registry import EstimatorKind, register_estimator
from slungload.plant.params import HUMMINGBIRD, PlantParams
from slungload.plant.sensors import Observation, SensorNoise
from slungload.plant.swing_geometry import load_from_quad

__all__ = ["EKFEstimator", "EKFOptions", "STATE_LAYOUT", "check_sensors"]

STATE_LAYOUT = (
    "quad_x_m", "quad_y_m", "quad_z_m", "quad_vx_mps", "quad_vy_mps", "quad_vz_mps",
    "swing_x_rad", "swing_y_rad", "swing_rate_x_radps", "swing_rate_y_radps",
    "cable_length_m", "force_bias_z_N", "force_bias_x_N", "force_bias_y_N",
    "thrust_axis_x", "thrust_axis_y", "thrust_axis_rate_x_ps", "thrust_axis_rate_y_ps",
)
"""The EKF's state entries, in order (units in the suffix)."""

_N = len(STATE_LAYOUT)
_POS, _VEL, _SWING, _RATE = slice(0, 3), slice(3, 6), slice(6, 8), slice(8, 10)
_L, _BZ, _BIAS = 10, 11, slice(12, 14)
_AXIS, _AXIS_RATE = slice(14, 16), slice(16, 18)
_INITIAL_AXIS_STD, _INITIAL_AXIS_RATE_STD_PS = 0.01, 0.1
"""Std of the level, still thrust axis the filter starts from (about 0.6 deg and 6 deg/s):
a flight starts in hover."""
_SPEED_FLOOR = 1e-6
"""m/s added in quadrature to a speed inside the drag, so that its derivative at rest is finite."""


@dataclass(frozen=True)
class EKFOptions(Checked):
    """Tuning of `EKFEstimator` (scenario table ``[estimator]``, kind "ekf").

    Parameters
    ----------
    accel_psd_m2ps3 : float
        PSD of the white-noise error of the vehicle's acceleration (m^2/s^3), > 0.
    swing_psd_rad2ps3 : float
        PSD of a white-noise swing angular acceleration (rad^2/s^3), > 0.
    cable_length_psd_m2ps : float
        Random-walk intensity of the cable length (m^2/s), >= 0.
    vertical_force_bias_psd_N2ps : float
        Random-walk intensity of the vertical force bias (N^2/s), >= 0.
    force_bias_psd_N2ps : float
        Random-walk intensity of each horizontal force bias (N^2/s), >= 0.
    initial_velocity_std_mps, initial_swing_rate_std_radps : float
        Std of the zero rates the filter starts from (m/s, rad/s), > 0.
    initial_cable_length_std_m : float
        Std of the model's cable length as the filter's prior (m), > 0.
    initial_vertical_force_bias_std_N : float
        Std of the zero vertical force bias the filter starts from (N), > 0 (0.5 N: about
        the weight of 0.05 kg).
    initial_force_bias_std_N : float
        Std of the zero horizontal force biases the filter starts from (N), > 0.
    estimate_cable_length, estimate_load_mass, estimate_force_bias : bool
        Which of the cable length, the load mass (the vertical force bias) and the
        horizontal force biases the filter identifies; one it does not is held at the
        model's value (zero for the biases) with zero variance.
    restart_nis : float
        Normalised innovation squared of the position readings above which the filter
        restarts its position and cable-length estimates (see the module docstring), > 0.
    min_measurement_std : float
        Floor (m or rad) on the measurement stds that make ``R``. Every std of these
        options lies in (0, 1e6]: its square stays finite.

    Notes
    -----
    Tuned on seeds 100-102 of cells tests/test_estimation_ekf.py does not judge: the
    headline's line and figure eight with true cables 0.45 and 0.8 m and loads 0.03 and
    0.07 kg, flown by LQR. The vertical bias intensity ``1e-4 N^2/s`` keeps the identified
    load mass in a narrower band around the truth than ``1e-3``. The cable's ``1e-6 m^2/s``
    is not tuned but set: with 2 mm position noise it gives the length a time constant of
    about 0.4 s and a steady std well under a millimetre. The vehicle's acceleration PSD
    is ten times kind "kalman"'s and the swing's is kind "kalman"'s; against their
    neighbours (adaptive LQR on the two cables) neither neighbour wins on both
    trajectories, so they stand. ``restart_nis = 200`` for up to 6 readings is beyond any
    chance reading (the 1e-9 quantile of chi-square with 6 degrees of freedom is about
    53) and far below what a 0.1 m jump of the vehicle gives under millimetre noise, so a
    cable change is re-identified at once instead of over a second. Measured:
    docs/findings/design.md, "The EKF's tuning".
    """

    accel_psd_m2ps3: Annotated[float, positive()] = 0.1
    swing_psd_rad2ps3: Annotated[float, positive()] = 0.001
    cable_length_psd_m2ps: Annotated[float, nonnegative()] = 1e-6
    vertical_force_bias_psd_N2ps: Annotated[float, nonnegative()] = 1e-4
    force_bias_psd_N2ps: Annotated[float, nonnegative()] = 1e-4
    initial_velocity_std_mps: Annotated[float, between(0.0, 1e6, high_open=False)] = 0.5
    initial_swing_rate_std_radps: Annotated[float, between(0.0, 1e6, high_open=False)] = 0.5
    initial_cable_length_std_m: Annotated[float, between(0.0, 1e6, high_open=False)] = 0.3
    initial_vertical_force_bias_std_N: Annotated[float, between(0.0, 1e6, high_open=False)] = 0.5
    initial_force_bias_std_N: Annotated[float, between(0.0, 1e6, high_open=False)] = 0.1
    estimate_cable_length: bool = True
    estimate_load_mass: bool = True
    estimate_force_bias: bool = False
    restart_nis: Annotated[float, positive()] = 200.0
    min_measurement_std: Annotated[float, between(0.0, 1e6, high_open=False)] = 1e-4


def check_sensors(options: EKFOptions, noise: SensorNoise) -> None:
    """Refuse to identify the cable without a load-position sensor (`ValueError`).

    Parameters
    ----------
    options : EKFOptions
        The filter's options.
    noise : SensorNoise
        The sensors it is told.
    """
    if options.estimate_cable_length and not noise.load_position_sensor:
        raise ValueError("estimate_cable_length = true needs a load-position sensor, "
                         "got [noise] load_position_sensor = false")


def _cable(s: ca.SX, w: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The cable's unit direction ``q`` and its rate from the swing angles and rates."""
    tx, ty = ca.tan(s[0]), ca.tan(s[1])
    dvx, dvy = w[0] * (1 + tx * tx), w[1] * (1 + ty * ty)
    n2 = 1 + tx * tx + ty * ty
    n = ca.sqrt(n2)
    proj = (tx * dvx + ty * dvy) / (n2 * n)
    q = ca.vertcat(tx / n, ty / n, -1 / n)
    dq = ca.vertcat(dvx / n - tx * proj, dvy / n - ty * proj, proj)
    return q, dq


def _drag(c: float, velocity: ca.SX) -> ca.SX:
    return -c * ca.sqrt(ca.dot(velocity, velocity) + _SPEED_FLOOR ** 2) * velocity


def _thrust(a_cmd: ca.SX, model: PlantParams) -> ca.SX:
    """The thrust vector the flight controller asks for, tilt and collective limits applied
    (`slungload.plant.flight_control_terms`, steps 1-2)."""
    m_v, g = model.vehicle_mass_kg, model.gravity_mps2
    fz = ca.fmax(m_v * (a_cmd[2] + g), 1e-3 * m_v * g)
    horizontal = ca.sqrt(m_v * m_v * (a_cmd[0] * a_cmd[0] + a_cmd[1] * a_cmd[1]) + _SPEED_FLOOR ** 2)
    tilt_scale = ca.fmin(1.0, fz * np.tan(np.radians(model.max_tilt_deg)) / horizontal)
    force = ca.vertcat(m_v * a_cmd[0] * tilt_scale, m_v * a_cmd[1] * tilt_scale, fz)
    return force * ca.fmin(1.0, model.thrust_max_N / ca.norm_2(force))


def _derivative(x: ca.SX, a_cmd: ca.SX, model: PlantParams) -> ca.SX:
    """The state's time derivative (module docstring; docs/conventions.md, "Plant dynamics")."""
    v, s, w, length = x[_VEL], x[_SWING], x[_RATE], x[_L]
    m_q, m_l, g = model.quad_mass_kg, model.load_mass_kg, model.gravity_mps2
    q, dq = _cable(s, w)
    asked = _thrust(a_cmd, model)
    axis_h = x[_AXIS]
    # The floor keeps the root differentiable should an estimate stray to a horizontal axis.
    axis = ca.vertcat(axis_h, ca.sqrt(ca.fmax(1 - ca.dot(axis_h, axis_h), 1e-6)))
    u = ca.dot(asked, axis) * axis + ca.vertcat(x[12], x[13], 0) + _drag(model.quad_drag_coeff_kgpm, v)
    w_a, zeta = model.attitude_bandwidth_radps, model.attitude_damping
    axis_accel = w_a * w_a * (asked[:2] / ca.norm_2(asked) - axis_h) - 2 * zeta * w_a * x[_AXIS_RATE]
    f_load = _drag(model.load_drag_coeff_kgpm, v + length * dq)
    speed2 = ca.dot(dq, dq)
    q_f_load = ca.dot(q, f_load)
    along = (ca.dot(q, u) + q_f_load - m_q * length * speed2) / (m_q + m_l)
    # The vertical bias accelerates vehicle and load alike, as a wrong mass does: the swing does not feel it.
    a_load = along * q + (f_load - q_f_load * q) / m_l - ca.vertcat(0, 0, g - x[_BZ] / (m_q + m_l))
    perp_u, perp_f = ca.dot(q, u) * q - u, q_f_load * q - f_load
    qdd = (perp_u - (m_q / m_l) * perp_f) / (m_q * length) - speed2 * q
    a_quad = a_load - length * qdd
    rates = []
    for i in (0, 1):
        d = q[i] * q[i] + q[2] * q[2]
        rates.append((q[i] * qdd[2] - q[2] * qdd[i]) / d
                     - (q[i] * dq[2] - q[2] * dq[i]) * 2 * (q[i] * dq[i] + q[2] * dq[2]) / (d * d))
    return ca.vertcat(v, a_quad, w, ca.vertcat(*rates), ca.SX.zeros(4), x[_AXIS_RATE], axis_accel)


@functools.lru_cache(maxsize=16)
def _functions(model: PlantParams) -> tuple[ca.Function, ca.Function]:
    """``step(x, a_cmd, dt) -> (x_next, F)`` (RK4 and its Jacobian) and ``load(x) -> (p_L, H)``."""
    x, a_cmd, dt = ca.SX.sym("x", _N), ca.SX.sym("a_cmd", 3), ca.SX.sym("dt")
    k1 = _derivative(x, a_cmd, model)
    k2 = _derivative(x + 0.5 * dt * k1, a_cmd, model)
    k3 = _derivative(x + 0.5 * dt * k2, a_cmd, model)
    k4 = _derivative(x + dt * k3, a_cmd, model)
    x_next = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("ekf_step", [x, a_cmd, dt], [x_next, ca.jacobian(x_next, x)])
    q, _ = _cable(x[_SWING], x[_RATE])
    load = x[_POS] + x[_L] * q
    return step, ca.Function("ekf_load", [x], [load, ca.jacobian(load, x)])


def _selector(entries: slice) -> np.ndarray:
    """The rows of ``H`` that read `entries` of the state directly."""
    return np.eye(_N)[entries]


class _ModelEKF(ExtendedKalmanFilter):
    """filterpy's EKF whose prediction is the model's RK4 step; ``u`` is ``(command, dt_s)``.
    filterpy's `predict` calls `predict_x` and then forms ``F P F^T + Q`` with the ``F`` set here."""

    x: np.ndarray
    F: np.ndarray

    def __init__(self, step: ca.Function) -> None:
        super().__init__(dim_x=_N, dim_z=8)
        self.model_step = step

    def predict_x(self, u: tuple[np.ndarray, float] = (np.zeros(3), 0.0)) -> None:
        command, dt_s = u
        x_next, F = self.model_step(np.asarray(self.x), command, dt_s)
        self.x, self.F = np.asarray(x_next), np.asarray(F)


class EKFEstimator(RecursiveFilterEstimator):
    """Load-aware extended Kalman filter identifying cable length and load mass (see the
    module docstring).

    Parameters
    ----------
    model : PlantParams
        The nominal parameters: the prior cable length and load mass, the masses and
        drag of the process model.
    control_dt_s : float
        The expected period between observations (s), > 0.
    noise : SensorNoise
        The sensor noise the filter is tuned for; identifying the cable needs its load
        position sensor (`check_sensors`).
    options : EKFOptions
        Noise model, initial uncertainty and what to identify.

    Attributes
    ----------
    ekf : filterpy.kalman.ExtendedKalmanFilter
        The filter, for inspection (``x``, ``P``, ``K``).
    identifies : tuple of str
        ``"cable_length_m"`` and ``"load_mass_kg"`` as the options ask for them.
    restarts : int
        How many times the filter restarted on a jump since `reset`.
    """

    name = "ekf"
    identifies: tuple[str, ...] = ("cable_length_m", "load_mass_kg")

    def __init__(self, model: PlantParams = HUMMINGBIRD, control_dt_s: float = 0.02,
                 noise: SensorNoise = SensorNoise(), options: EKFOptions = EKFOptions()) -> None:
        super().__init__(model, control_dt_s, noise, options)
        check_sensors(options, noise)
        self.identifies = tuple(name for name, on in (("cable_length_m", options.estimate_cable_length),
                                                      ("load_mass_kg", options.estimate_load_mass)) if on)
        self._step, self._load = _functions(model)
        floor = options.min_measurement_std
        self._variances = {
            "quad": max(noise.quad_position_std_m, floor) ** 2,
            "load": max(noise.load_position_std_m, floor) ** 2,
            "swing": max(noise.swing_angle_std_rad, floor) ** 2,
        }
        self._Q: dict[float, np.ndarray] = {}
        self.ekf = _ModelEKF(self._step)
        self.ekf.x = self._initial_mean(np.zeros(3), np.zeros(2))
        self.ekf.P = self._initial_covariance()
        self.restarts = 0

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the filter state and the restarts; the next `update` starts a new episode.

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused: nothing is drawn.
        """
        super().reset(rng)
        self.restarts = 0

    def _estimated(self) -> np.ndarray:
        """Which entries the filter moves: False for a parameter it holds (`EKFOptions`)."""
        moves = np.ones(_N, dtype=bool)
        moves[_L] = self.options.estimate_cable_length
        moves[_BZ] = self.options.estimate_load_mass
        moves[_BIAS] = self.options.estimate_force_bias
        return moves

    def _initial_mean(self, position_m: np.ndarray, swing_rad: np.ndarray) -> np.ndarray:
        x = np.zeros(_N)
        x[_POS], x[_SWING] = position_m, swing_rad
        x[_L] = self.model.cable_length_m
        return x.reshape(-1, 1)

    def _initial_covariance(self) -> np.ndarray:
        o = self.options
        std = np.empty(_N)
        std[_POS] = np.sqrt(self._variances["quad"])
        std[_VEL] = o.initial_velocity_std_mps
        std[_SWING] = np.sqrt(self._variances["swing"])
        std[_RATE] = o.initial_swing_rate_std_radps
        std[_L], std[_BZ], std[_BIAS] = (o.initial_cable_length_std_m, o.initial_vertical_force_bias_std_N,
                                         o.initial_force_bias_std_N)
        std[_AXIS], std[_AXIS_RATE] = _INITIAL_AXIS_STD, _INITIAL_AXIS_RATE_STD_PS
        return np.diag(np.where(self._estimated(), std, 0.0) ** 2)

    def process_noise(self, dt_s: float) -> np.ndarray:
        """The process noise over one step (cached: the control period almost always).

        Parameters
        ----------
        dt_s : float
            The step (s).

        Returns
        -------
        numpy.ndarray
            Q (18, 18): white accelerations on the vehicle and the swing (exact for a
            double integrator), random walks on the identified parameters, none on the
            thrust axis (its lag is the model's).
        """
        key = round(dt_s, 12)
        if key not in self._Q:
            o = self.options
            Q = np.zeros((_N, _N))
            pair = np.array([[dt_s ** 3 / 3, dt_s ** 2 / 2], [dt_s ** 2 / 2, dt_s]])
            for pos, rate, psd in [(i, i + 3, o.accel_psd_m2ps3) for i in range(3)] + \
                                  [(6 + i, 8 + i, o.swing_psd_rad2ps3) for i in range(2)]:
                Q[np.ix_([pos, rate], [pos, rate])] = psd * pair
            walk = np.zeros(_N)
            walk[_L], walk[_BZ], walk[_BIAS] = (o.cable_length_psd_m2ps, o.vertical_force_bias_psd_N2ps,
                                                o.force_bias_psd_N2ps)
            Q += np.diag(np.where(self._estimated(), walk, 0.0) * dt_s)
            self._Q[key] = Q
        return self._Q[key]

    def _start(self, observation: Observation) -> None:
        self.ekf.x = self._initial_mean(observation.quad_position_m, observation.swing_rad)
        self.ekf.P = self._initial_covariance()
        self._correct(observation)

    def _advance(self, dt_s: float, command: np.ndarray, observation: Observation) -> None:
        self.ekf.Q = self.process_noise(dt_s)
        self.ekf.predict(u=(command, dt_s))
        self._correct(observation)

    def _readings(self, observation: Observation,
                  x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(z, h(x), H, R diagonal)`` of the channels present, the position channels first."""
        blocks = []
        quad = present(observation.quad_position_m)
        if quad is not None:
            blocks.append((quad, x[_POS, 0], _selector(_POS), self._variances["quad"]))
        load = present(observation.load_position_m) if self.noise.load_position_sensor else None
        if load is not None:
            predicted, jacobian = self._load(x)
            blocks.append((load, np.asarray(predicted).ravel(), np.asarray(jacobian), self._variances["load"]))
        swing = present(observation.swing_rad)
        if swing is not None:
            blocks.append((swing, x[_SWING, 0], _selector(_SWING), self._variances["swing"]))
        if not blocks:
            return np.empty(0), np.empty(0), np.empty((0, _N)), np.empty(0)
        return (np.concatenate([b[0] for b in blocks]), np.concatenate([b[1] for b in blocks]),
                np.vstack([b[2] for b in blocks]), np.concatenate([np.full(b[0].size, b[3]) for b in blocks]))

    def _correct(self, observation: Observation) -> None:
        ekf = self.ekf
        z, h, H, R = self._readings(observation, ekf.x)
        if z.size == 0:
            return
        position_rows = z.size - (2 if present(observation.swing_rad) is not None else 0)
        # A restart widens P only; the readings, h(x) and H stand as they are.
        if position_rows and self._jumped(z[:position_rows] - h[:position_rows], H[:position_rows], R[:position_rows]):
            self._restart()
        ekf.update(z.reshape(-1, 1), lambda _x: H, lambda _x: h.reshape(-1, 1), R=np.diag(R))
        # The Joseph form keeps P symmetric only to rounding; the next products assume symmetry.
        ekf.P = 0.5 * (ekf.P + ekf.P.T)

    def _jumped(self, innovation: np.ndarray, H: np.ndarray, R: np.ndarray) -> bool:
        S = H @ self.ekf.P @ H.T + np.diag(R)
        return float(innovation @ np.linalg.solve(S, innovation)) > self.options.restart_nis

    def _restart(self) -> None:
        """Widen the variances of the vehicle position and the cable length to the cable's
        prior variance, dropping their correlations: the readings then place both anew
        (module docstring)."""
        self.restarts += 1
        widen = np.zeros(_N, dtype=bool)
        widen[_POS], widen[_L] = True, self.options.estimate_cable_length
        P = self.ekf.P.copy()
        P[widen, :], P[:, widen] = 0.0, 0.0
        P[widen, widen] = self.options.initial_cable_length_std_m ** 2
        self.ekf.P = P

    def _filters(self) -> tuple:
        return (("ekf", self.ekf),)

    def _estimate(self, t_s: float) -> Estimate:
        x, P, g = self.ekf.x[:, 0], self.ekf.P, self.model.gravity_mps2
        swing, swing_rate = x[_SWING], x[_RATE]
        load_position, load_velocity = load_from_quad(x[_POS], x[_VEL], swing, swing_rate, float(x[_L]))
        return Estimate(
            t_s=t_s, quad_position_m=x[_POS].copy(), quad_velocity_mps=x[_VEL].copy(),
            load_position_m=load_position, load_velocity_mps=load_velocity, swing_rad=swing.copy(),
            swing_rate_radps=swing_rate.copy(), swing_cov=P[_SWING, _SWING].copy(),
            identified=IdentifiedModel(float(x[_L]), float(P[_L, _L]), self.model.load_mass_kg - float(x[_BZ]) / g,
                                       float(P[_BZ, _BZ]) / g ** 2),
        )


register_estimator("ekf", EstimatorKind(EKFEstimator, EKFOptions, sensors=check_sensors))
