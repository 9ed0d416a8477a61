"""Real-time factor of a PD closed-loop episode (inner loop 500 Hz, control 50 Hz)."""

from __future__ import annotations

import cProfile
import pstats
import time
from typing import Any

from slungload.studies import load_scenario, run_episode


def run() -> dict[str, Any]:
    scenario = load_scenario("line")
    run_episode(scenario.replace(duration_s=1.0))
    best = float("inf")
    for _ in range(3):
        started = time.perf_counter()
        run_episode(scenario)
        best = min(best, time.perf_counter() - started)
    profile = cProfile.Profile()
    profile.enable()
    run_episode(scenario)
    profile.disable()
    stats = pstats.Stats(profile)
    total = sum(v[3] for v in stats.stats.values() if v[4] == {})  # type: ignore[attr-defined]
    shares = {}
    for (path, _, func), (_, _, tottime, cumtime, _) in stats.stats.items():  # type: ignore[attr-defined]
        for label, name in (("plant", "step"), ("controller", "act"), ("estimator", "update")):
            if func == name and ("simulator" in path or "controllers" in path or "estimation" in path):
                shares[label] = shares.get(label, 0.0) + cumtime
    return {
        "sim_realtime_factor_pd": scenario.duration_s / best,
        "sim_episode_s_pd": best,
        "sim_time_share": ", ".join(f"{k} {v / max(total, 1e-12):.0%}" for k, v in sorted(shares.items())),
    }
