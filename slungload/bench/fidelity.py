"""Cost of the plant's fidelity options: `Plant.step` with each option as a ratio to the default
plant (rigid cable, no delay, no wind), and a closed-loop episode's as a ratio to the default's.
The elastic cable's stepper alone against the rigid one is group ``plant``'s
``plant_stepper_elastic_over_rigid``.

Every option of `OPTIONS` and the default are timed in one run, interleaved round by round so
that a change of the machine's load hits each alike; each figure is the best of all rounds.
The plant is stepped from hover with the hover command (zero acceleration), so every step
does the same work. The episode is the ``line`` scenario's PD flight as `run_episode` flies
it: the default in the compiled closed loop (`slungload.compiled_loop`), which the elastic
cable, a command delay or Dryden wind declines, so their episode ratio includes the
per-step loop's cost.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from slungload.plant import DRYDEN_LIGHT, HUMMINGBIRD, Plant, WindParams
from slungload.studies import load_scenario, run_episode

__all__ = ["OPTIONS", "run"]

OPTIONS: dict[str, dict[str, Any]] = {
    "elastic_cable": {"plant": {"cable_model": "elastic"}},
    "delay_20ms": {"plant": {"command_delay_s": 0.02}},
    "delay_60ms": {"plant": {"command_delay_s": 0.06}},
    "gauss_markov": {"wind": WindParams(gust_std_mps=0.5)},
    "dryden_light": {"wind": DRYDEN_LIGHT},
}
"""Label to the plant's changes: ``plant`` the `PlantParams` fields, ``wind`` the `WindParams`."""


def _plant(changes: dict[str, Any]) -> Plant:
    return Plant(HUMMINGBIRD.replace(**changes.get("plant", {})), wind=changes.get("wind"),
                 initial_load_position_m=(0.0, 0.0, 1.0))


def _step_s(plant: Plant, steps: int) -> float:
    """Wall time of one `Plant.step` (s), over `steps` steps from a reset."""
    plant.reset(np.random.default_rng(0))
    hover = np.zeros(3)
    started = time.perf_counter()
    for _ in range(steps):
        plant.step(hover)
    return (time.perf_counter() - started) / steps


def _episode_s(scenario: Any) -> float:
    started = time.perf_counter()
    run_episode(scenario)
    return time.perf_counter() - started


def run(quick: bool = False) -> dict[str, Any]:
    """``fidelity_plant_step_us_<label>``, ``fidelity_plant_step_ratio_<label>`` and
    ``fidelity_episode_ratio_<label>`` for the default and each of `OPTIONS`.

    Parameters
    ----------
    quick : bool
        Far fewer steps, runs and repeats: checks that the group runs, measures nothing.

    Returns
    -------
    dict
        Figure name to value (times in us, ratios plain) or text.
    """
    steps, rounds = (20, 1) if quick else (1000, 5)
    labels = ("default", *OPTIONS)
    plants = {label: _plant(OPTIONS.get(label, {})) for label in labels}
    scenario = load_scenario("line", {"duration_s": 0.5 if quick else 10.0, "settle_s": 0.0})
    scenarios = {"default": scenario}
    for label, changes in OPTIONS.items():
        scenarios[label] = scenario.replace(plant=scenario.plant.replace(**changes.get("plant", {})),
                                            wind=changes.get("wind", scenario.wind))
    for label in labels:  # warm up: compiled code loaded, caches filled
        _step_s(plants[label], 5)
        run_episode(scenarios[label].replace(duration_s=0.1))
    load_before = os.getloadavg()
    step_s = dict.fromkeys(labels, float("inf"))
    episode_s = dict.fromkeys(labels, float("inf"))
    for _ in range(rounds):
        for label in labels:
            step_s[label] = min(step_s[label], _step_s(plants[label], steps))
            episode_s[label] = min(episode_s[label], _episode_s(scenarios[label]))
    load_after = os.getloadavg()
    figures: dict[str, Any] = {}
    for label in labels:
        figures[f"fidelity_plant_step_us_{label}"] = step_s[label] * 1e6
    for label in OPTIONS:
        figures[f"fidelity_plant_step_ratio_{label}"] = step_s[label] / step_s["default"]
    figures["fidelity_episode_s_default"] = episode_s["default"]
    for label in OPTIONS:
        figures[f"fidelity_episode_ratio_{label}"] = episode_s[label] / episode_s["default"]
    figures["fidelity_load_average"] = (f"{load_before[0]:.2f} before, {load_after[0]:.2f} after "
                                        f"(1 min, {os.cpu_count()} cores)")
    return figures
