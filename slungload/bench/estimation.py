"""Time of one estimator update (predict + update of every filter it runs), per kind.

Each kind filters the same 1,000 seeded noisy observations of a swinging load; the
figure is the median over them. Kind "kalman" runs three filterpy KalmanFilters (x, y,
z); kind "ukf" one 8-state filterpy UnscentedKalmanFilter (17 sigma points) plus z.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from slungload.estimation import EstimatorContext, make_estimator
from slungload.plant import Observation, SensorNoise

__all__ = ["run"]

_NOISE = SensorNoise(quad_position_std_m=0.01, swing_angle_std_rad=0.02)
_STEPS = 1000


def _observations(dt_s: float, steps: int) -> list[Observation]:
    rng = np.random.default_rng(0)
    out = []
    for k in range(steps):
        t = k * dt_s
        swing = 0.5 * np.array([math.cos(3.9 * t), math.sin(3.9 * t)]) + 0.02 * rng.standard_normal(2)
        out.append(Observation(t, 0.01 * rng.standard_normal(3), np.zeros(3), np.zeros(3), swing))
    return out


def run(quick: bool = False) -> dict[str, Any]:
    """``estimator_<kind>_update_us_median`` for kinds none, kalman and ukf.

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
    for kind in ("none", "kalman", "ukf"):
        estimator = make_estimator(kind, {}, context)
        estimator.update(observations[0], np.zeros(3))
        times = np.empty(len(observations) - 1)
        for k, observation in enumerate(observations[1:]):
            started = time.perf_counter_ns()
            estimator.update(observation, command)
            times[k] = time.perf_counter_ns() - started
        results[f"estimator_{kind}_update_us_median"] = float(np.median(times) / 1e3)
    return results
