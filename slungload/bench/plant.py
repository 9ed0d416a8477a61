"""Real-time factor of a PD closed-loop episode (inner loop 500 Hz, control 50 Hz), where
its time goes, and the cost of a plant step with each cable model.

The same episode is timed three ways in one run, interleaved round by round so that a
change of the machine's load hits each alike: as `slungload.simulate` flies it (the
compiled loop, `slungload.compiled_loop`), step by step in Python (the loop an observer
gets, here one that does nothing), and, when ``SLUNGLOAD_BENCH_BASELINE`` names another
checkout of slungload (say a worktree of an earlier commit), with that checkout's code in
a subprocess. Each figure is the best episode of all rounds; the load average is printed
beside them. The compiled stepper alone is timed on the rigid and on the elastic cable
(`slungload.plant.elastic_cable`), interleaved the same way, and given as a ratio (the whole
`Plant.step` with each fidelity option is group ``fidelity``'s).
"""

from __future__ import annotations

import cProfile
import json
import os
import pstats
import time
from pathlib import Path
from typing import Any

import numpy as np

from slungload.bench.baseline import BASELINE_ENV, commit_of, run_in_checkout
from slungload.plant import HUMMINGBIRD, Plant
from slungload.plant.integrator import ControlStepper
from slungload.studies import load_scenario, run_episode

__all__ = ["BASELINE_ENV", "plant_step_figures", "run"]


_PARTS = {"controller": ("pd.py", "act"), "reference": ("trajectories.py", "sample")}

# Runs in the baseline checkout; it uses only names every version of slungload.studies has.
_BASELINE_SCRIPT = """
import json, sys, time
import slungload
from slungload.studies import load_scenario, run_episode
overrides, repeats = json.loads(sys.argv[1]), int(sys.argv[2])
scenario = load_scenario("line", overrides or None)
run_episode(scenario.replace(duration_s=min(1.0, scenario.duration_s)))
best = float("inf")
for _ in range(repeats):
    started = time.perf_counter()
    run_episode(scenario)
    best = min(best, time.perf_counter() - started)
print(json.dumps({"best_s": best, "module": slungload.__file__}))
"""


def _ignore_step(*_: Any) -> None:
    """An observer that does nothing: with it, the loop runs step by step in Python."""


def _best(repeats: int, fly: Any) -> float:
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        fly()
        best = min(best, time.perf_counter() - started)
    return best


def _stepper_s(plant: Plant, steps: int) -> float:
    """Seconds per call of the plant's stepper alone, over `steps` steps of hover from a
    fresh reset."""
    plant.reset(np.random.default_rng(0))
    command, wind = np.zeros(3), np.zeros(3)
    x = plant.get_state()
    stepper = plant.stepper
    started = time.perf_counter()
    for _ in range(steps):
        stepper.step(x, command, wind)
    return (time.perf_counter() - started) / steps


def plant_step_figures(quick: bool = False) -> dict[str, Any]:
    """The compiled stepper's cost with the rigid and the elastic cable, and their ratio.

    Parameters
    ----------
    quick : bool
        Far fewer steps and rounds: checks that it runs, measures nothing.

    Returns
    -------
    dict
        ``plant_stepper_us_rigid``, ``plant_stepper_us_elastic`` (us per call, a control step
        of 10 inner steps, best of the rounds) and ``plant_stepper_elastic_over_rigid``: the
        physics without the Python around it.
    """
    plants = {"rigid": Plant(HUMMINGBIRD), "elastic": Plant(HUMMINGBIRD.replace(cable_model="elastic"))}
    steps, rounds = (20, 1) if quick else (500, 5)
    alone = {name: float("inf") for name in plants}
    for plant in plants.values():
        _stepper_s(plant, 5)
    for _ in range(rounds):
        for name, plant in plants.items():
            alone[name] = min(alone[name], _stepper_s(plant, steps))
    return {"plant_stepper_us_rigid": alone["rigid"] * 1e6, "plant_stepper_us_elastic": alone["elastic"] * 1e6,
            "plant_stepper_elastic_over_rigid": alone["elastic"] / alone["rigid"]}


def run(quick: bool = False) -> dict[str, Any]:
    """Real-time factors and time shares of a PD episode on the ``line`` scenario.

    Parameters
    ----------
    quick : bool
        Far fewer steps, runs and repeats: checks that the group runs, measures nothing.

    Returns
    -------
    dict
        Figure name to value (times in us or s as the name says, real-time factors and
        speed-ups as plain ratios) or text.
    """
    overrides = {"duration_s": 0.5, "settle_s": 0.0} if quick else None
    scenario = load_scenario("line", overrides)
    run_episode(scenario.replace(duration_s=min(1.0, scenario.duration_s)))
    run_episode(scenario.replace(duration_s=min(1.0, scenario.duration_s)), observers=[_ignore_step])
    baseline_folder = os.environ.get(BASELINE_ENV)
    rounds, repeats = (1, 1) if quick else (3, 3)
    load_before = os.getloadavg()
    compiled = per_step = baseline = float("inf")
    baseline_module = ""
    for _ in range(rounds):
        compiled = min(compiled, _best(repeats, lambda: run_episode(scenario)))
        per_step = min(per_step, _best(repeats, lambda: run_episode(scenario, observers=[_ignore_step])))
        if baseline_folder:
            result = run_in_checkout(baseline_folder, _BASELINE_SCRIPT, json.dumps(overrides or {}), str(repeats))
            baseline_module = str(result["module"])
            baseline = min(baseline, float(result["best_s"]))
    load_after = os.getloadavg()

    profile = cProfile.Profile()
    profile.enable()
    run_episode(scenario)
    profile.disable()
    cumulative: dict[str, float] = {}
    total = 0.0
    for (path, _, func), (_, _, _, cumtime, _) in pstats.Stats(profile).stats.items():  # type: ignore[attr-defined]  # typeshed omits Stats.stats
        if func == "run_episode":
            total = cumtime
        for label, (file_name, name) in _PARTS.items():
            if func == name and path.endswith(file_name):
                cumulative[label] = cumulative.get(label, 0.0) + cumtime
    shares = ", ".join(f"{k} {v / total:.0%}" for k, v in cumulative.items())
    figures: dict[str, Any] = {
        "sim_realtime_factor_pd": scenario.duration_s / compiled,
        "sim_episode_s_pd": compiled,
        "sim_control_steps_per_s_pd": scenario.steps / compiled,
        "sim_realtime_factor_pd_per_step": scenario.duration_s / per_step,
        "sim_speedup_compiled_loop": per_step / compiled,
    }
    if baseline_folder:
        figures["sim_realtime_factor_pd_baseline"] = scenario.duration_s / baseline
        figures["sim_speedup_vs_baseline"] = baseline / compiled
        figures["sim_baseline"] = f"{BASELINE_ENV}={baseline_folder} ({commit_of(baseline_folder)}, " \
                                  f"imported {Path(baseline_module).parent})"
    figures["sim_load_average"] = (f"{load_before[0]:.2f} before, {load_after[0]:.2f} after "
                                   f"(1 min, {os.cpu_count()} cores)")
    figures["sim_compiled"] = str(ControlStepper(10, False).compiled)
    figures["sim_time_share_cprofile"] = shares + " (rest: the compiled step, the loop, the trace)"
    figures.update(plant_step_figures(quick))
    return figures
