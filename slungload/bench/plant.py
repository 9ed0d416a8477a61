"""Real-time factor of a PD closed-loop episode (inner loop 500 Hz, control 50 Hz), and
where its time goes."""

from __future__ import annotations

import cProfile
import pstats
import time
from typing import Any

from slungload.plant.integrator import ControlStepper
from slungload.studies import load_scenario, run_episode

_PARTS = {"plant": ("simulator.py", "step"), "controller": ("pd.py", "act"),
          "estimator": ("passthrough.py", "update"), "compiled RK4": ("integrator.py", "step")}


def run() -> dict[str, Any]:
    scenario = load_scenario("line")
    run_episode(scenario.replace(duration_s=1.0))
    best = float("inf")
    for _ in range(5):
        started = time.perf_counter()
        run_episode(scenario)
        best = min(best, time.perf_counter() - started)
    profile = cProfile.Profile()
    profile.enable()
    run_episode(scenario)
    profile.disable()
    cumulative: dict[str, float] = {}
    total = 0.0
    for (path, _, func), (_, _, _, cumtime, _) in pstats.Stats(profile).stats.items():  # type: ignore[attr-defined]
        if func == "run_episode":
            total = cumtime
        for label, (file_name, name) in _PARTS.items():
            if func == name and path.endswith(file_name):
                cumulative[label] = cumulative.get(label, 0.0) + cumtime
    shares = ", ".join(f"{k} {v / total:.0%}" for k, v in cumulative.items())
    return {
        "sim_realtime_factor_pd": scenario.duration_s / best,
        "sim_episode_s_pd": best,
        "sim_control_steps_per_s_pd": scenario.steps / best,
        "sim_compiled": str(ControlStepper(10, False).compiled),
        "sim_time_share_cprofile": shares + " (rest: runner, reference, trace)",
    }
