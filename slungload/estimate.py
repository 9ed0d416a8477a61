"""The `Estimate`: what every estimator produces and every controller acts on.

A leaf module (it imports only NumPy) so that controllers can take this type without
importing the estimators and their dependencies (filterpy).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Estimate"]


@dataclass(frozen=True)
class Estimate:
    """State estimate at ``t_s`` that controllers act on (world frame, SI).

    Attributes
    ----------
    t_s : float
        Time of the observation it came from, s.
    quad_position_m, load_position_m : numpy.ndarray
        (3,) vehicle and load positions, m.
    quad_velocity_mps, load_velocity_mps : numpy.ndarray
        (3,) vehicle and load velocities, m/s.
    swing_rad : numpy.ndarray
        (2,) swing angles about x and y, rad.
    swing_rate_radps : numpy.ndarray
        (2,) their rates, rad/s.
    swing_cov : numpy.ndarray
        (2, 2) covariance of the swing-angle estimate, rad^2 (NaN where the estimator
        has none).
    """

    t_s: float
    quad_position_m: np.ndarray
    quad_velocity_mps: np.ndarray
    load_position_m: np.ndarray
    load_velocity_mps: np.ndarray
    swing_rad: np.ndarray
    swing_rate_radps: np.ndarray
    swing_cov: np.ndarray
