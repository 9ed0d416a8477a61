"""`kind = "kalman"`: linear Kalman filters (filterpy) on the per-axis model
(docs/conventions.md, "The per-axis linear model").

Three independent `filterpy.kalman.KalmanFilter` s run at the control rate:

- x and y: state ``[x_Q, x_Q_dot, swing, swing_dot]`` (m, m/s, rad, rad/s), the exact
  zero-order-hold model of `slungload.plant.linear_model.horizontal_axis_model` with the
  commanded acceleration (m/s^2) as the input; they measure the vehicle position and the
  swing angle of their axis;
- z: ``[z_Q, z_Q_dot]``, a double integrator driven by the vertical command, measuring z_Q.

Measurement noise ``R`` is the scenario's ``quad_position_std_m`` and
``swing_angle_std_rad`` squared (floored at ``min_measurement_std``, so a noise-free
sensor still gives an invertible innovation covariance). Process noise ``Q`` is a
white-noise acceleration model discretised exactly (see
`slungload.plant.process_noise` for what it stands for and why). The measured
vehicle velocity and load position are not used: the filter's velocity comes from
positions and the model, the load from the vehicle and the swing.

A dropped channel (NaN) removes its rows from the update; with none left the filter
only predicts. Observations are taken as the sensors stamp them (``t_s``): a sensor
latency is not compensated. The first observation initialises the state at the measured
position and swing with zero rates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
from filterpy.kalman import KalmanFilter

from slungload.constraints import Checked, between, positive
from slungload.estimate import Estimate
from slungload.estimation.filtering import RecursiveFilterEstimator, present
from slungload.estimation.registry import EstimatorKind, register_estimator
from slungload.plant.linear_model import horizontal_axis_model, vertical_axis_model
from slungload.plant.params import HUMMINGBIRD, PlantParams
from slungload.plant.process_noise import horizontal_process_noise, vertical_process_noise
from slungload.plant.sensors import Observation, SensorNoise
from slungload.plant.swing_geometry import load_from_quad

__all__ = [
    "KalmanOptions",
    "measurement_models",
    "VerticalFilter",
    "KalmanEstimator",
]


@dataclass(frozen=True)
class KalmanOptions(Checked):
    """Tuning of `KalmanEstimator`, and of `UKFEstimator` as ``UKFOptions.kalman``
    (scenario table ``[estimator]``).

    Parameters
    ----------
    accel_psd_m2ps3 : float
        PSD ``q_a`` of the white-noise error of the vehicle's acceleration (m^2/s^3);
        ``sqrt(q_a / dt)`` is the std of that error averaged over one step.
    swing_psd_rad2ps3 : float
        PSD ``q_s`` of a white-noise swing angular acceleration acting on the load alone
        (rad^2/s^3).
    initial_velocity_std_mps, initial_swing_rate_std_radps : float
        Std of the zero rates the filter starts from (m/s, rad/s).
    min_measurement_std : float
        Floor (m or rad) on the measurement stds that make ``R``. Every std of these
        options lies in (0, 1e6]: its square stays finite.

    Notes
    -----
    Why the default PSDs: on the nonlinear plant they leave the per-axis filter slightly
    conservative (its NEES a little below its state count), so it is neither
    overconfident nor slow; ten times smaller is overconfident, ten times larger has
    larger swing and swing-rate errors. Measured: docs/findings/design.md, "The Kalman
    filter's tuning".
    """

    accel_psd_m2ps3: Annotated[float, positive()] = 0.01
    swing_psd_rad2ps3: Annotated[float, positive()] = 0.001
    initial_velocity_std_mps: Annotated[float, between(0.0, 1e6, high_open=False)] = 0.5
    initial_swing_rate_std_radps: Annotated[float, between(0.0, 1e6, high_open=False)] = 0.5
    min_measurement_std: Annotated[float, between(0.0, 1e6, high_open=False)] = 1e-4


_POS_ROW = np.array([[1.0, 0.0, 0.0, 0.0]])
_SWING_ROW = np.array([[0.0, 0.0, 1.0, 0.0]])


def measurement_models(noise: SensorNoise, floor: float) -> dict[tuple[bool, bool], tuple[np.ndarray, np.ndarray]]:
    """The measurement models of one horizontal axis.

    Parameters
    ----------
    noise : SensorNoise
        The sensor noise (its position and swing stds).
    floor : float
        Floor on the stds (m or rad).

    Returns
    -------
    dict
        ``(H, R)`` for each ``(has_position, has_swing)`` with something to use.
    """
    pos_var = max(noise.quad_position_std_m, floor) ** 2
    swing_var = max(noise.swing_angle_std_rad, floor) ** 2
    return {
        (True, True): (np.vstack([_POS_ROW, _SWING_ROW]), np.diag([pos_var, swing_var])),
        (True, False): (_POS_ROW, np.array([[pos_var]])),
        (False, True): (_SWING_ROW, np.array([[swing_var]])),
    }


class VerticalFilter:
    """Position-velocity Kalman filter of the vertical axis, measuring ``z_Q`` (shared with the UKF).

    Parameters
    ----------
    model : PlantParams
        The nominal parameters.
    control_dt_s : float
        The nominal step (s).
    noise : SensorNoise
        The sensor noise (its position std).
    options : KalmanOptions
        Noise model and initial uncertainty.
    """

    def __init__(self, model: PlantParams, control_dt_s: float, noise: SensorNoise, options: KalmanOptions) -> None:
        self._model, self._options = model, options
        self._matrices: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.dt_s = float(control_dt_s)
        self.kf = KalmanFilter(dim_x=2, dim_z=1, dim_u=1)
        self.kf.F, self.kf.B, self.kf.Q = self.matrices(self.dt_s)
        self.kf.H = np.array([[1.0, 0.0]])
        self.kf.R = np.array([[max(noise.quad_position_std_m, options.min_measurement_std) ** 2]])

    def matrices(self, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The discrete model (cached: the control period almost always).

        Parameters
        ----------
        dt_s : float
            The step (s).

        Returns
        -------
        tuple of numpy.ndarray
            ``(F, B, Q)`` over ``dt_s``.
        """
        key = round(dt_s, 12)
        if key not in self._matrices:
            lin = vertical_axis_model(self._model, dt_s)
            self._matrices[key] = (lin.Ad, lin.Bd, vertical_process_noise(lin, self._options.accel_psd_m2ps3))
        return self._matrices[key]

    def start(self, z_m: float) -> None:
        """Start at the measured height, at rest.

        Parameters
        ----------
        z_m : float
            The vehicle's measured height (m).
        """
        self.kf.x = np.array([[z_m], [0.0]])
        self.kf.P = np.diag([self.kf.R[0, 0], self._options.initial_velocity_std_mps ** 2])

    def step(self, dt_s: float, accel_mps2: float, z_m: float | None) -> None:
        """Predict with the vertical command, then update with the height.

        Parameters
        ----------
        dt_s : float
            The step (s).
        accel_mps2 : float
            The vertical command (m/s^2).
        z_m : float or None
            The measured height (m); None: missing.
        """
        F, B, Q = self.matrices(dt_s)
        self.kf.predict(u=accel_mps2, B=B, F=F, Q=Q)
        if z_m is not None:
            self.kf.update(z_m)


class KalmanEstimator(RecursiveFilterEstimator):
    """Per-axis linear Kalman filters (see the module docstring).

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (cable length and gravity are used).
    control_dt_s : float
        The expected period between observations (s), > 0.
    noise : SensorNoise
        The sensor noise the filter is tuned for.
    options : KalmanOptions
        Noise model and initial uncertainty.

    Attributes
    ----------
    filters : list of filterpy.kalman.KalmanFilter
        The filters of x, y and z, for inspection (``K``, ``P``).
    """

    name = "kalman"

    def __init__(self, model: PlantParams = HUMMINGBIRD, control_dt_s: float = 0.02,
                 noise: SensorNoise = SensorNoise(), options: KalmanOptions = KalmanOptions()) -> None:
        super().__init__(model, control_dt_s, noise, options)
        self.cable_length_m = model.cable_length_m
        self._matrices: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._measurements = measurement_models(noise, options.min_measurement_std)
        self._vertical = VerticalFilter(model, control_dt_s, noise, options)
        F, B, Q = self.matrices(self.control_dt_s)
        self._axes = []
        for _ in range(2):
            kf = KalmanFilter(dim_x=4, dim_z=2, dim_u=1)
            kf.F, kf.B, kf.Q = F, B, Q
            kf.H, kf.R = self._measurements[(True, True)]
            self._axes.append(kf)
        self.filters: tuple[KalmanFilter, KalmanFilter, KalmanFilter] = (self._axes[0], self._axes[1],
                                                                         self._vertical.kf)

    def matrices(self, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The discrete model of a horizontal axis (cached).

        Parameters
        ----------
        dt_s : float
            The step (s).

        Returns
        -------
        tuple of numpy.ndarray
            ``(F, B, Q)`` over ``dt_s``.
        """
        key = round(dt_s, 12)
        if key not in self._matrices:
            lin = horizontal_axis_model(self.model, dt_s)
            Q = horizontal_process_noise(lin, self.options.accel_psd_m2ps3, self.options.swing_psd_rad2ps3)
            self._matrices[key] = (lin.Ad, lin.Bd, Q)
        return self._matrices[key]

    def _advance(self, dt_s: float, command: np.ndarray, observation: Observation) -> None:
        position_m, swing_rad = present(observation.quad_position_m), present(observation.swing_rad)
        F, B, Q = self.matrices(dt_s)
        measurement = self._measurements.get((position_m is not None, swing_rad is not None))
        for axis, kf in enumerate(self._axes):
            kf.predict(u=command[axis], B=B, F=F, Q=Q)
            if measurement is not None:
                H, R = measurement
                z = [reading[axis] for reading in (position_m, swing_rad) if reading is not None]
                kf.update(np.array(z).reshape(-1, 1), R=R, H=H)
        self._vertical.step(dt_s, command[2], None if position_m is None else position_m[2])

    def _start(self, observation: Observation) -> None:
        R = self._measurements[(True, True)][1]
        P0 = np.diag([R[0, 0], self.options.initial_velocity_std_mps ** 2, R[1, 1],
                      self.options.initial_swing_rate_std_radps ** 2])
        for axis, kf in enumerate(self._axes):
            kf.x = np.array([[observation.quad_position_m[axis]], [0.0], [observation.swing_rad[axis]], [0.0]])
            kf.P = P0.copy()
        self._vertical.start(float(observation.quad_position_m[2]))

    def _filters(self) -> tuple:
        return tuple(zip(("kf_x", "kf_y", "kf_z"), self.filters, strict=True))

    def _estimate(self, t_s: float) -> Estimate:
        fx, fy, fz = self._axes[0], self._axes[1], self._vertical.kf
        quad_position = np.array([fx.x[0, 0], fy.x[0, 0], fz.x[0, 0]])
        quad_velocity = np.array([fx.x[1, 0], fy.x[1, 0], fz.x[1, 0]])
        swing = np.array([fx.x[2, 0], fy.x[2, 0]])
        swing_rate = np.array([fx.x[3, 0], fy.x[3, 0]])
        load_position, load_velocity = load_from_quad(quad_position, quad_velocity, swing, swing_rate,
                                                      self.cable_length_m)
        return Estimate(
            t_s=t_s, quad_position_m=quad_position, quad_velocity_mps=quad_velocity,
            load_position_m=load_position, load_velocity_mps=load_velocity, swing_rad=swing,
            swing_rate_radps=swing_rate,
            # x and y are separate filters: their swing errors are uncorrelated by construction.
            swing_cov=np.array([[fx.P[2, 2], 0.0], [0.0, fy.P[2, 2]]]),
        )


register_estimator("kalman", EstimatorKind(KalmanEstimator, KalmanOptions))
