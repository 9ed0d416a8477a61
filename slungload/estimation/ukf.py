"""`kind = "ukf"`: unscented Kalman filter (filterpy) on the nonlinear spherical-pendulum model.

For large swings, where the per-axis linear model (small angles, uncoupled axes) is
wrong. One `filterpy.kalman.UnscentedKalmanFilter` carries both horizontal axes and both
swing angles together, state ``[x_Q, x_Q_dot, s_x, s_x_dot, y_Q, y_Q_dot, s_y, s_y_dot]``;
its process model is `slungload.estimation.pendulum_model.pendulum_step` (RK4 over the
control period): the vehicle driven by the thrust the flight controller makes of the
commanded acceleration (the vertical part sets the pendulum's effective gravity), the
load pulling back on it, with the nominal masses and cable length. It measures the vehicle's x, y and both swing
angles. z has the same position-velocity Kalman filter as kind "kalman".

``R`` and ``Q`` are built exactly as for kind "kalman" (sensor stds; white-noise
acceleration, `slungload.plant.process_noise`), ``Q`` block-diagonal over the two
axes. Sigma points: Van der Merwe's scaled set (``alpha``, ``beta``, ``kappa``). Dropped
channels, latency and the first observation are handled as in kind "kalman".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
import scipy.linalg
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from slungload.constraints import Checked, between, nonnegative
from slungload.estimate import Estimate
from slungload.estimation.filtering import RecursiveFilterEstimator, present
from slungload.estimation.kalman import KalmanOptions, VerticalFilter
from slungload.estimation.pendulum_model import PendulumParams, pendulum_step
from slungload.estimation.registry import EstimatorKind, register_estimator
from slungload.plant.linear_model import horizontal_axis_model
from slungload.plant.params import HUMMINGBIRD, PlantParams
from slungload.plant.process_noise import horizontal_process_noise
from slungload.plant.sensors import Observation, SensorNoise
from slungload.plant.swing_geometry import load_from_quad

__all__ = [
    "UKFOptions",
    "UKFEstimator",
]

_POSITION, _SWING, _RATE, _VELOCITY = [0, 4], [2, 6], [3, 7], [1, 5]


@dataclass(frozen=True)
class UKFOptions(Checked):
    """Options of `UKFEstimator` (scenario table ``[estimator]``, kind "ukf").

    Parameters
    ----------
    kalman : KalmanOptions
        The noise model and initial uncertainty, as kind "kalman" takes them (in a
        scenario its keys stand flat beside the sigma points').
    alpha : float
        Spread of the scaled sigma points, in [1e-4, 1] (Wan and van der Merwe's "small
        positive value, e.g. 1e-3"): a smaller one makes ``alpha^2 (n + kappa)``, the sum the
        weights divide by, round to nothing.
    beta : float
        Prior knowledge of the distribution (2 is optimal for Gaussians), >= 0.
    kappa : float
        Secondary scaling, >= 0.
    """

    kalman: KalmanOptions = KalmanOptions()
    alpha: Annotated[float, between(1e-4, 1.0, low_open=False, high_open=False)] = 0.5
    beta: Annotated[float, nonnegative()] = 2.0
    kappa: Annotated[float, nonnegative()] = 0.0


def _picking(indices: list[int]) -> Callable[[np.ndarray], np.ndarray]:
    """The measurement function ``h(x) = x[indices]``."""
    rows = np.array(indices)
    return lambda x: x[rows]


class _BatchedUKF(UnscentedKalmanFilter):
    """filterpy's UKF with the process model applied to all sigma points in one array call
    (filterpy loops over them in Python; docs/findings/design.md, "Speed")."""

    def compute_process_sigmas(self, dt: float, fx: Callable[..., np.ndarray] | None = None, **fx_args: Any) -> None:
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        self.sigmas_f = (fx or self.fx)(sigmas, dt, **fx_args)


class UKFEstimator(RecursiveFilterEstimator):
    """Unscented Kalman filter on the spherical pendulum (see the module docstring).

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (masses, cable length; never the true plant).
    control_dt_s : float
        The control period (s), > 0: the filter's nominal step.
    noise : SensorNoise
        The sensor noise the filter is tuned for.
    options : UKFOptions
        Noise model and sigma points.

    Attributes
    ----------
    ukf : filterpy.kalman.UnscentedKalmanFilter
        The filter of the horizontal state.
    vertical : filterpy.kalman.KalmanFilter
        The z filter.
    """

    name = "ukf"

    def __init__(self, model: PlantParams = HUMMINGBIRD, control_dt_s: float = 0.02,
                 noise: SensorNoise = SensorNoise(), options: UKFOptions = UKFOptions()) -> None:
        super().__init__(model, control_dt_s, noise, options)
        self.cable_length_m = model.cable_length_m
        self._pendulum = PendulumParams.from_plant(model)
        self._Q: dict[float, np.ndarray] = {}
        pos_var = max(noise.quad_position_std_m, options.kalman.min_measurement_std) ** 2
        swing_var = max(noise.swing_angle_std_rad, options.kalman.min_measurement_std) ** 2
        self._measurements = {
            (True, True): (_POSITION + _SWING, np.diag([pos_var, pos_var, swing_var, swing_var])),
            (True, False): (_POSITION, np.diag([pos_var, pos_var])),
            (False, True): (_SWING, np.diag([swing_var, swing_var])),
        }
        self._hx = {key: _picking(idx) for key, (idx, _) in self._measurements.items()}
        points = MerweScaledSigmaPoints(8, alpha=options.alpha, beta=options.beta, kappa=options.kappa)
        self.ukf = _BatchedUKF(dim_x=8, dim_z=4, dt=self.control_dt_s, hx=self._hx[(True, True)],
                                         fx=self._fx, points=points)
        self.ukf.Q = self.process_noise(self.control_dt_s)
        self.ukf.R = self._measurements[(True, True)][1]
        self._vertical = VerticalFilter(model, control_dt_s, noise, options.kalman)
        self.vertical = self._vertical.kf

    def process_noise(self, dt_s: float) -> np.ndarray:
        """The process noise: the linear model's per-axis Q on both axis blocks (cached).

        Parameters
        ----------
        dt_s : float
            The step (s).

        Returns
        -------
        numpy.ndarray
            Q (8, 8).
        """
        key = round(dt_s, 12)
        if key not in self._Q:
            axis = horizontal_process_noise(horizontal_axis_model(self.model, dt_s),
                                            self.options.kalman.accel_psd_m2ps3, self.options.kalman.swing_psd_rad2ps3)
            self._Q[key] = scipy.linalg.block_diag(axis, axis)
        return self._Q[key]

    def _fx(self, x: np.ndarray, dt: float, u: np.ndarray) -> np.ndarray:
        return pendulum_step(x, u, dt, self._pendulum)

    def _advance(self, dt_s: float, command: np.ndarray, observation: Observation) -> None:
        position_m, swing_rad = present(observation.quad_position_m), present(observation.swing_rad)
        ukf = self.ukf
        ukf.Q = self.process_noise(dt_s)
        ukf.predict(dt=dt_s, u=command)
        key = (position_m is not None, swing_rad is not None)
        if key in self._measurements:
            z = np.concatenate([reading for reading in (None if position_m is None else position_m[:2], swing_rad)
                                if reading is not None])
            ukf.update(z, R=self._measurements[key][1], hx=self._hx[key])
            # P - K S K^T loses symmetry to rounding; the next sigma points need a Cholesky factor.
            ukf.P = 0.5 * (ukf.P + ukf.P.T)
        self._vertical.step(dt_s, command[2], None if position_m is None else position_m[2])

    def _start(self, observation: Observation) -> None:
        R = self._measurements[(True, True)][1]
        axis_var = [R[0, 0], self.options.kalman.initial_velocity_std_mps ** 2, R[2, 2],
                    self.options.kalman.initial_swing_rate_std_radps ** 2]
        pos, swing = observation.quad_position_m, observation.swing_rad
        self.ukf.x = np.array([pos[0], 0.0, swing[0], 0.0, pos[1], 0.0, swing[1], 0.0])
        self.ukf.P = np.diag(axis_var + axis_var)
        self._vertical.start(float(pos[2]))

    def _filters(self) -> tuple:
        return (("ukf_xy", self.ukf), ("kf_z", self.vertical))

    def _estimate(self, t_s: float) -> Estimate:
        x, P, z = self.ukf.x, self.ukf.P, self.vertical.x
        quad_position = np.array([x[0], x[4], z[0, 0]])
        quad_velocity = np.array([x[1], x[5], z[1, 0]])
        swing, swing_rate = x[_SWING], x[_RATE]
        load_position, load_velocity = load_from_quad(quad_position, quad_velocity, swing, swing_rate,
                                                      self.cable_length_m)
        return Estimate(
            t_s=t_s, quad_position_m=quad_position, quad_velocity_mps=quad_velocity,
            load_position_m=load_position, load_velocity_mps=load_velocity, swing_rad=swing,
            swing_rate_radps=swing_rate, swing_cov=P[np.ix_(_SWING, _SWING)],
        )


register_estimator("ukf", EstimatorKind(UKFEstimator, UKFOptions))
