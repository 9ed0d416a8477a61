"""Shared by test_pid.py and test_lqi.py: the headline cable-mismatch runs on scenario ``line``."""

from __future__ import annotations

import numpy as np

from slungload.metrics import axis_errors
from slungload.studies import load_scenario, run_episode

# The headline study's light sensor noise (slungload/studies/catalog/headline.toml).
HEADLINE_NOISE = {"noise.quad_position_std_m": 0.002, "noise.load_position_std_m": 0.002,
                  "noise.swing_angle_std_rad": 0.005}
MODEL_CABLE_M = 0.62
SEEDS = range(10)


def mean_errors_after_settle(kind: str, true_cable_m: float) -> tuple[float, float]:
    """Mean over `SEEDS` of the xy and z rms load errors after settle (m) of `kind` on
    ``line``, true cable `true_cable_m`, every controller told `MODEL_CABLE_M`."""
    xy, z = [], []
    for seed in SEEDS:
        overrides = {"controller.kind": kind, "plant.cable_length_m": true_cable_m,
                     "model.cable_length_m": MODEL_CABLE_M, "seed": seed, **HEADLINE_NOISE}
        result = run_episode(load_scenario("line", overrides))
        assert not result.metrics["diverged"], (kind, true_cable_m, seed)
        errors = axis_errors(result.trace, result.scenario.settle_s)
        xy.append(errors[0])
        z.append(errors[1])
    return float(np.mean(xy)), float(np.mean(z))
