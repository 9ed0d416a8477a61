"""Steps a second of the Gymnasium environment, four ways in one run (``line``, a residual on
``pd``, seeded random actions in the action space):

- ``single_per_step``: one `slungload.envs.SlungLoadEnv` on the per-step closed loop
  (``compiled_loop=False``: the way every step went before the compiled path, and where
  it does not apply);
- ``single``: one `SlungLoadEnv` as built by default (the compiled closed loop);
- ``sync_vector_64``: `gymnasium.vector.SyncVectorEnv` over 64 of those;
- ``batched_64``: `slungload.envs.SlungLoadVectorEnv` with 64 sub-environments (one call a
  step for all).

The four are timed round by round, interleaved, so that a change of the machine's load
hits each alike; each figure is the best round. With ``SLUNGLOAD_BENCH_BASELINE`` naming
another checkout (an earlier commit), its `SlungLoadEnv` is timed beside them in a
subprocess (``single_baseline``). The load average is printed beside the figures.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from slungload.bench.baseline import BASELINE_ENV, commit_of, run_in_checkout
from slungload.studies import load_scenario

__all__ = ["BASELINE_ENV", "BATCH", "run"]

BATCH = 64
"""Sub-environments of the vector environments timed."""

# Runs in the baseline checkout with names every version of slungload.envs has.
_BASELINE_SCRIPT = """
import json, sys, time
import numpy as np
import slungload
from slungload.envs import SlungLoadEnv
from slungload.studies import load_scenario
overrides, steps, repeats = json.loads(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
env = SlungLoadEnv(load_scenario("line", overrides or None), base="pd")
actions = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, 3))
best = float("inf")
for _ in range(repeats):
    env.reset(seed=0)
    started = time.perf_counter()
    for action in actions:
        env.step(action)
    best = min(best, time.perf_counter() - started)
print(json.dumps({"steps_per_s": steps / best, "module": slungload.__file__}))
"""


def _single(env: Any, actions: np.ndarray) -> Callable[[], float]:
    # Steps only, as the baseline script times them: a reset (the episode is `actions` long
    # at most) is outside the clock.
    def fly() -> float:
        env.reset(seed=0)
        started = time.perf_counter()
        for action in actions:
            env.step(action)
        return len(actions) / (time.perf_counter() - started)
    return fly


def _vector(envs: Any, actions: np.ndarray) -> Callable[[], float]:
    def fly() -> float:
        envs.reset(seed=0)
        started = time.perf_counter()
        for action in actions:
            envs.step(action)
        return actions.shape[0] * actions.shape[1] / (time.perf_counter() - started)
    return fly


def run(quick: bool = False) -> dict[str, Any]:
    """Environment steps a second (sub-environment steps for the vector ones) and their ratios.

    Parameters
    ----------
    quick : bool
        Far fewer steps and rounds: checks that the group runs, measures nothing.

    Returns
    -------
    dict
        Figure name to value (steps a second, ratios) or text.
    """
    import gymnasium as gym

    from slungload.envs import SlungLoadEnv, SlungLoadVectorEnv

    overrides = {"duration_s": 1.0, "settle_s": 0.5} if quick else None
    scenario = load_scenario("line", overrides)
    single_steps, vector_steps, rounds = (20, 5, 1) if quick else (scenario.steps, 300, 3)  # a single one: an episode
    rng = np.random.default_rng(0)
    single_actions = rng.uniform(-1.0, 1.0, (single_steps, 3)).astype(np.float32)
    vector_actions = rng.uniform(-1.0, 1.0, (vector_steps, BATCH, 3)).astype(np.float32)
    sync = gym.vector.SyncVectorEnv([lambda: SlungLoadEnv(scenario, base="pd")] * BATCH)
    flights = {
        "single_per_step": _single(SlungLoadEnv(scenario, base="pd", compiled_loop=False), single_actions),
        "single": _single(SlungLoadEnv(scenario, base="pd"), single_actions),
        f"sync_vector_{BATCH}": _vector(sync, vector_actions),
        f"batched_{BATCH}": _vector(SlungLoadVectorEnv(BATCH, scenario, base="pd"), vector_actions),
    }
    for fly in flights.values():  # warm: compiled code loaded, caches filled
        fly()
    baseline_folder = os.environ.get(BASELINE_ENV)
    best = dict.fromkeys(flights, 0.0)
    baseline = 0.0
    baseline_module = ""
    load_before = os.getloadavg()
    for _ in range(rounds):
        for name, fly in flights.items():
            best[name] = max(best[name], fly())
        if baseline_folder:
            result = run_in_checkout(baseline_folder, _BASELINE_SCRIPT, json.dumps(overrides or {}),
                                     str(single_steps), "2")
            baseline = max(baseline, float(result["steps_per_s"]))
            baseline_module = str(result["module"])
    load_after = os.getloadavg()
    sync.close()
    figures: dict[str, Any] = {f"env_steps_per_s_{name}": value for name, value in best.items()}
    figures["env_single_over_single_per_step"] = best["single"] / best["single_per_step"]
    figures[f"env_batched_{BATCH}_over_sync_vector_{BATCH}"] = best[f"batched_{BATCH}"] / best[f"sync_vector_{BATCH}"]
    figures[f"env_batched_{BATCH}_over_single_per_step"] = best[f"batched_{BATCH}"] / best["single_per_step"]
    if baseline_folder:
        figures["env_steps_per_s_single_baseline"] = baseline
        figures["env_single_over_single_baseline"] = best["single"] / baseline
        figures[f"env_batched_{BATCH}_over_single_baseline"] = best[f"batched_{BATCH}"] / baseline
        figures["env_baseline"] = f"{BASELINE_ENV}={baseline_folder} ({commit_of(baseline_folder)}, " \
                                  f"imported {Path(baseline_module).parent})"
    figures["env_load_average"] = (f"{load_before[0]:.2f} before, {load_after[0]:.2f} after "
                                   f"(1 min, {os.cpu_count()} cores)")
    return figures
