"""The `Estimate`: what every estimator produces and every controller acts on.

A leaf module (it imports only NumPy) so that controllers can take this type without
importing the estimators and their dependencies (filterpy).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Estimate", "IdentifiedModel"]


@dataclass(frozen=True)
class IdentifiedModel:
    """What an identifying estimator has identified of the model it was told, with the
    variance of each figure (its filter's marginal variance).

    Attributes
    ----------
    cable_length_m : float
        The cable length, m.
    cable_length_var_m2 : float
        Its variance, m^2.
    load_mass_kg : float
        The load mass that explains the vertical force the vehicle needs (an unknown load
        mass and a thrust error look alike: both are a vertical force bias), kg.
    load_mass_var_kg2 : float
        Its variance, kg^2.
    """

    cable_length_m: float
    cable_length_var_m2: float
    load_mass_kg: float
    load_mass_var_kg2: float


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
    identified : IdentifiedModel or None
        What the estimator identified of the model (cable length, load mass), for
        estimators that identify it (`Estimator.identifies`); None for the others.
    """

    t_s: float
    quad_position_m: np.ndarray
    quad_velocity_mps: np.ndarray
    load_position_m: np.ndarray
    load_velocity_mps: np.ndarray
    swing_rad: np.ndarray
    swing_rate_radps: np.ndarray
    swing_cov: np.ndarray
    identified: IdentifiedModel | None = None
