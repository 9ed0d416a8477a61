"""State and constant-disturbance estimation of the offset-free MPC (filterpy Kalman filters).

One `filterpy.kalman.KalmanFilter` per axis runs on the augmented model of
`prediction.AxisPrediction` (Pannocchia and Rawlings, AIChE J. 2003, eq. 4)::

    [x; d]+ = [[Ad, Ed], [0, I]] [x; d] + [Bd; 0] u + w,     y = [C, Cd] [x; d] + v

with the measured outputs of `prediction` taken from the controller's `Estimate`:
horizontal ``[x_Q, swing, x_L]``, vertical ``[z_Q, z_L + L]``. The process noise ``w`` is
a white-noise acceleration of PSD ``observer_accel_psd_m2ps3`` on the vehicle and,
separately, on the load (both along the columns of ``E`` that ``d_v`` and ``d_s`` use;
discretised exactly by `slungload.plant.process_noise.van_loan_covariance`), and a
random walk of each disturbance: PSD ``observer_disturbance_psd_m2ps5`` for the
accelerations, ``observer_offset_psd_m2ps`` for the load-position offset (variance
``psd * dt`` per step). ``v`` has the stds ``observer_position_std_m`` (vehicle and load
positions) and ``observer_swing_std_rad``.

The first `update` of an episode starts the filters at the estimate (rates included,
actuator states at zero: the vehicle starts at rest) with zero disturbances of std
`INITIAL_ACCEL_STD_MPS2` and `INITIAL_OFFSET_STD_M`; later ones predict with the command
applied since the previous estimate, then update.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from slungload.controllers.mpc.prediction import DISTURBANCE_SIZE, DISTURBANCE_SLICES, AxisPrediction
from slungload.estimate import Estimate
from slungload.plant.process_noise import van_loan_covariance

__all__ = [
    "INITIAL_ACCEL_STD_MPS2",
    "INITIAL_OFFSET_STD_M",
    "INITIAL_RATE_STD",
    "INITIAL_ACTUATOR_STD_MPS2",
    "augmented_filter",
    "DisturbanceObserver",
]

if TYPE_CHECKING:
    from filterpy.kalman import KalmanFilter

INITIAL_ACCEL_STD_MPS2 = 1.0
"""Std of the initial acceleration disturbances (m/s^2): a wind of several m/s, or a take-off mass 10 % off."""
INITIAL_OFFSET_STD_M = 0.3
"""Std of the initial load-position offset (m): cable errors of tens of centimetres."""
INITIAL_RATE_STD = 0.5
"""Std of the initial vehicle velocity (m/s) and swing rate (rad/s) taken from the estimate."""
INITIAL_ACTUATOR_STD_MPS2 = 0.1
"""Std of the initial actuator states (m/s^2, and m/s^3 for a second-order model's rate)."""


def augmented_filter(axis: AxisPrediction, position_std_m: float, swing_std_rad: float, accel_psd_m2ps3: float,
                     disturbance_psd_m2ps5: float, offset_psd_m2ps: float) -> KalmanFilter:
    """The filterpy filter of one axis on its augmented model (module docstring).

    Parameters
    ----------
    axis : AxisPrediction
        The axis' prediction model.
    position_std_m, swing_std_rad : float
        Noise of the position (m) and swing (rad) readings.
    accel_psd_m2ps3, disturbance_psd_m2ps5, offset_psd_m2ps : float
        PSDs of the acceleration noise (m^2/s^3), the disturbance random walk (m^2/s^5)
        and the load offset random walk (m^2/s).

    Returns
    -------
    filterpy.kalman.KalmanFilter
        The filter.
    """
    # Imported here, not with the module: `import slungload.controllers` must not load
    # filterpy (2 s), which only an offset-free MPC needs.
    from filterpy.kalman import KalmanFilter

    n, n_d = axis.states, axis.Ed.shape[1]
    horizontal = n_d == 3
    kf = KalmanFilter(dim_x=n + n_d, dim_z=axis.C.shape[0], dim_u=1)
    kf.F = np.block([[axis.Ad, axis.Ed], [np.zeros((n_d, n)), np.eye(n_d)]])
    kf.B = np.vstack([axis.Bd, np.zeros((n_d, 1))])
    kf.H = np.hstack([axis.C, axis.Cd])
    noise_inputs = axis.E[:, :2] if horizontal else axis.E[:, :1]
    state_q = van_loan_covariance(axis.A, noise_inputs, accel_psd_m2ps3 * np.eye(noise_inputs.shape[1]), axis.dt_s)
    walk = [disturbance_psd_m2ps5] * (n_d - 1) + [offset_psd_m2ps]
    kf.Q = scipy.linalg.block_diag(state_q, np.diag(walk) * axis.dt_s)
    stds = [position_std_m, swing_std_rad, position_std_m] if horizontal else [position_std_m, position_std_m]
    kf.R = np.diag(np.square(stds))
    return kf


class DisturbanceObserver:
    """The three axis filters of the module docstring.

    Parameters
    ----------
    horizontal, vertical : AxisPrediction
        The prediction models.
    cable_length_m : float
        The nominal cable length (m; the vertical output ``z_L + L``).
    position_std_m, swing_std_rad, accel_psd_m2ps3, disturbance_psd_m2ps5, offset_psd_m2ps : float
        As in `augmented_filter`.

    Attributes
    ----------
    filters : list of filterpy.kalman.KalmanFilter
        x, y, z, for inspection.
    """

    def __init__(self, horizontal: AxisPrediction, vertical: AxisPrediction, cable_length_m: float,
                 position_std_m: float, swing_std_rad: float, accel_psd_m2ps3: float,
                 disturbance_psd_m2ps5: float, offset_psd_m2ps: float) -> None:
        self.horizontal, self.vertical = horizontal, vertical
        self.cable_length_m = cable_length_m
        noise = (position_std_m, swing_std_rad, accel_psd_m2ps3, disturbance_psd_m2ps5, offset_psd_m2ps)
        self.filters = (augmented_filter(horizontal, *noise), augmented_filter(horizontal, *noise),
                        augmented_filter(vertical, *noise))
        self._initial_p = []
        for axis, kf in zip((horizontal, horizontal, vertical), self.filters, strict=True):
            rates = [INITIAL_RATE_STD, INITIAL_RATE_STD] if axis is horizontal else [INITIAL_RATE_STD]
            measured = np.sqrt(np.diag(kf.R))
            plant = ([measured[0], rates[0], measured[1], rates[1]] if axis is horizontal
                     else [measured[0], rates[0]])
            actuator = [INITIAL_ACTUATOR_STD_MPS2] * (axis.states - len(plant))
            disturbances = [INITIAL_ACCEL_STD_MPS2] * (axis.Ed.shape[1] - 1) + [INITIAL_OFFSET_STD_M]
            self._initial_p.append(np.diag(np.square(plant + actuator + disturbances)))
        self.reset()

    def reset(self) -> None:
        """Forget the episode: the next `update` starts the filters again."""
        self._started = False

    def _start(self, estimate: Estimate) -> None:
        for i, kf in enumerate(self.filters):
            x = np.zeros(kf.dim_x)
            if i < 2:
                x[:4] = [estimate.quad_position_m[i], estimate.quad_velocity_mps[i], estimate.swing_rad[i],
                         estimate.swing_rate_radps[i]]
            else:
                x[:2] = [estimate.quad_position_m[2], estimate.quad_velocity_mps[2]]
            kf.x = x.reshape(-1, 1)
            kf.P = self._initial_p[i].copy()
        self._started = True

    def swing_rate_radps(self, axis: int) -> float:
        """The filter's swing rate.

        Parameters
        ----------
        axis : int
            Horizontal axis (0 = x, 1 = y).

        Returns
        -------
        float
            The swing rate (rad/s).
        """
        return float(self.filters[axis].x[3, 0])

    def update(self, estimate: Estimate, command_mps2: np.ndarray) -> np.ndarray:
        """The disturbance estimate after `estimate`; the filters' state estimates stay
        inside (`filters`).

        Parameters
        ----------
        estimate : Estimate
            The estimator's output.
        command_mps2 : numpy.ndarray
            The command (3,) m/s^2 applied since the previous one.

        Returns
        -------
        numpy.ndarray
            The estimate (8,) (`prediction.DISTURBANCE_SLICES`).
        """
        if not self._started:
            self._start(estimate)
        else:
            for i, kf in enumerate(self.filters):
                kf.predict(u=command_mps2[i])
                if i < 2:
                    y = [estimate.quad_position_m[i], estimate.swing_rad[i], estimate.load_position_m[i]]
                else:
                    y = [estimate.quad_position_m[2], estimate.load_position_m[2] + self.cable_length_m]
                kf.update(np.array(y).reshape(-1, 1))
        disturbance = np.empty(DISTURBANCE_SIZE)
        for kf, where in zip(self.filters, DISTURBANCE_SLICES, strict=True):
            n = kf.dim_x - (where.stop - where.start)
            disturbance[where] = kf.x[n:, 0]
        return disturbance
