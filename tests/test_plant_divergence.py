"""Divergence ends an episode with ``diverged = true`` and a reason, never an exception; bad
commands and misuse of the plant raise."""

from __future__ import annotations

import json

import numpy as np
import pytest

from slungload.plant import HUMMINGBIRD, DivergenceLimits, Plant
from slungload.studies import run_episode, scenario_from_dict, write_episode


def step_scenario(start, end, initial_swing_deg=(0.0, 0.0), duration_s=4.0):
    """PD flying a far step (its command saturates), from `start` with the given swing."""
    return scenario_from_dict({
        "name": "diverge", "duration_s": duration_s, "settle_s": 2.0,
        "trajectory": {"kind": "step", "start": list(start), "end": list(end), "t_step_s": 0.02},
        "plant": {"initial_swing_deg": list(initial_swing_deg)},
    })


@pytest.fixture(scope="module")
def swing_episode():
    # A 60 deg swing towards +x while the vehicle accelerates at its tilt limit towards +x:
    # the load swings through to beyond -80 deg within a second.
    return run_episode(step_scenario((0, 0, 1), (30, 0, 1), initial_swing_deg=(60.0, 0.0)))


@pytest.fixture(scope="module")
def box_episode():
    return run_episode(step_scenario((99.5, 0, 1), (130, 0, 1)))


def test_large_swing_ends_the_episode_as_diverged(swing_episode):
    m = swing_episode.metrics
    assert m["diverged"] is True
    assert "swing" in m["divergence_reason"] and "80" in m["divergence_reason"]
    assert m["steps"] < swing_episode.scenario.steps


def test_leaving_the_box_ends_the_episode_as_diverged(box_episode):
    m = box_episode.metrics
    assert m["diverged"] is True
    assert "box" in m["divergence_reason"]
    assert m["steps"] < box_episode.scenario.steps


def test_custom_box_is_used():
    scenario = step_scenario((0, 0, 1), (10, 0, 1))
    plant = Plant(HUMMINGBIRD, initial_load_position_m=(0, 0, 1), limits=DivergenceLimits(box_half_width_m=2.0))
    result = run_episode(scenario, plant=plant)
    assert result.metrics["diverged"] is True and "2.0 m box" in result.metrics["divergence_reason"]
    assert np.max(np.abs(result.trace["load_x"])) <= 2.0


def test_non_finite_state_ends_the_episode_as_diverged():
    scenario = step_scenario((0, 0, 1), (0.5, 0, 1))
    plant = scenario.build_plant()
    healthy_step = plant.stepper.step
    calls = []

    def failing_step(x, accel, wind):
        # An integrator blow-up after 10 healthy control steps.
        calls.append(1)
        return healthy_step(x, accel, wind) if len(calls) <= 10 else np.full_like(x, np.nan)

    plant.stepper.step = failing_step
    result = run_episode(scenario, plant=plant)
    assert result.metrics["diverged"] is True
    assert "non-finite" in result.metrics["divergence_reason"]
    assert result.metrics["steps"] == 11
    assert np.all(np.isfinite(result.trace["err"]))


def test_healthy_episode_is_not_diverged():
    result = run_episode(step_scenario((0, 0, 1), (0.5, 0, 1), duration_s=3.0))
    assert result.metrics["diverged"] is False
    assert "divergence_reason" not in result.metrics
    assert result.metrics["steps"] == 150


def test_diverged_episode_writes_its_folder(swing_episode, tmp_path):
    # Diverged before settle_s: the after-settle metrics have no samples and are null.
    write_episode(swing_episode, tmp_path, figures=False)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["diverged"] is True
    assert metrics["max_error_after_settle_m"] is None


def test_step_after_divergence_raises():
    plant = Plant(HUMMINGBIRD, initial_load_position_m=(0, 0, 1), initial_swing_deg=(60.0, 0.0))
    plant.reset(np.random.default_rng(0))
    while not plant.diverged:
        plant.step(np.array([15.0, 0.0, 0.0]))
    with pytest.raises(RuntimeError, match="after divergence"):
        plant.step(np.zeros(3))


@pytest.mark.parametrize("command", [
    [np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [0.0, 0.0, -np.inf],
])
def test_non_finite_command_raises_value_error(command):
    plant = Plant(HUMMINGBIRD)
    plant.reset(np.random.default_rng(0))
    with pytest.raises(ValueError, match="command must be finite"):
        plant.step(np.array(command))


def test_mis_shaped_command_raises_value_error():
    plant = Plant(HUMMINGBIRD)
    plant.reset(np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        plant.step(np.zeros(2))


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match=r"before Plant\.reset"):
        Plant(HUMMINGBIRD).step(np.zeros(3))


def test_true_state_before_reset_raises():
    with pytest.raises(RuntimeError, match=r"before Plant\.reset"):
        _ = Plant(HUMMINGBIRD).true_state


def test_initial_swing_beyond_the_limit_is_refused():
    with pytest.raises(ValueError, match="initial_swing_deg"):
        Plant(HUMMINGBIRD, initial_swing_deg=(85.0, 0.0))
