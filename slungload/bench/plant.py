"""Real-time factor of a PD closed-loop episode (inner loop 500 Hz, control 50 Hz), and
where its time goes."""

from __future__ import annotations

import cProfile
import pstats
import time
from typing import Any

from slungload.plant.integrator import ControlStepper
from slungload.studies import load_scenario, run_episode

__all__ = ["run"]

_PARTS = {"plant": ("simulator.py", "step"), "controller": ("pd.py", "act"),
          "estimator": ("passthrough.py", "update"), "compiled RK4": ("integrator.py", "step")}


def run(quick: bool = False) -> dict[str, Any]:
    """Real-time factor and time shares of a PD episode on the ``line`` scenario.

    Parameters
    ----------
    quick : bool
        Far fewer steps, runs and repeats: checks that the group runs, measures nothing.

    Returns
    -------
    dict
        Figure name to value (times in us or s as the name says) or text.
    """
    scenario = load_scenario("line", {"duration_s": 0.5, "settle_s": 0.0} if quick else None)
    run_episode(scenario.replace(duration_s=min(1.0, scenario.duration_s)))
    best = float("inf")
    for _ in range(1 if quick else 5):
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
