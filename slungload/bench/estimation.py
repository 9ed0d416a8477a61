"""Time of one estimator update (predict + update of every filter it runs), per kind.

Each kind filters the same 1,000 seeded noisy observations of a load swinging on a 0.62 m
cable (the load position consistent with the swing); the figures are the median and the
mean over them. Kind "kalman" runs three filterpy KalmanFilters (x, y, z); kind "ukf" one
8-state filterpy UnscentedKalmanFilter (17 sigma points) plus z; kind "ekf" one 18-state
filterpy ExtendedKalmanFilter whose step and Jacobians are CasADi Functions.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from slungload.estimation import EstimatorContext, make_estimator
from slungload.plant import Observation, SensorNoise
from slungload.plant.swing_geometry import load_from_quad

__all__ = ["run"]

_NOISE = SensorNoise(quad_position_std_m=0.01, load_position_std_m=0.01, swing_angle_std_rad=0.02)
_STEPS = 1000


def _observations(dt_s: float, steps: int) -> list[Observation]:
    rng = np.random.default_rng(0)
    out = []
    for k in range(steps):
        t = k * dt_s
        swing = 0.5 * np.array([math.cos(3.9 * t), math.sin(3.9 * t)])
        load, _ = load_from_quad(np.zeros(3), np.zeros(3), swing, np.zeros(2), 0.62)
        out.append(Observation(t, 0.01 * rng.standard_normal(3), np.zeros(3), load + 0.01 * rng.standard_normal(3),
                               swing + 0.02 * rng.standard_normal(2)))
    return out


def run(quick: bool = False) -> dict[str, Any]:
    """``estimator_<kind>_update_us_median`` and ``_mean`` for kinds none, kalman, ukf and ekf.

    Parameters
    ----------
    quick : bool
        Far fewer steps, runs and repeats: checks that the group runs, measures nothing.

    Returns
    -------
    dict
        Figure name to value (times in us or s as the name says) or text.
    """
    context = EstimatorContext(noise=_NOISE)
    observations = _observations(context.control_dt_s, 20 if quick else _STEPS)
    command = np.array([0.3, -0.2, 0.1])
    results: dict[str, Any] = {}
    for kind in ("none", "kalman", "ukf", "ekf"):
        estimator = make_estimator(kind, {}, context)
        estimator.update(observations[0], np.zeros(3))
        times = np.empty(len(observations) - 1)
        for k, observation in enumerate(observations[1:]):
            started = time.perf_counter_ns()
            estimator.update(observation, command)
            times[k] = time.perf_counter_ns() - started
        results[f"estimator_{kind}_update_us_median"] = float(np.median(times) / 1e3)
        results[f"estimator_{kind}_update_us_mean"] = float(np.mean(times) / 1e3)
    return results
