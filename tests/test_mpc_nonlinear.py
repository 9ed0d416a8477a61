"""Nonlinear MPC (3D point mass + spherical pendulum NLP): agreement, episodes, constraints."""

import math

import numpy as np
import pytest

from slungload.controllers import MPCController, MPCOptions, make_controller
from slungload.controllers.mpc.nonlinear import cable_state
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.studies import Hover, load_scenario, run_episode


def _nonlinear(**overrides):
    return {"controller.kind": "mpc", "controller.model": "nonlinear", **overrides}


def test_cable_state_inverts_the_swing_angle_definition():
    swing, rate = np.array([0.3, -0.2]), np.array([0.5, 0.1])
    q, q_dot = cable_state(swing, rate)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose([math.atan2(q[0], -q[2]), math.atan2(q[1], -q[2])], swing, atol=1e-12)
    h = 1e-6
    q_ahead, _ = cable_state(swing + h * rate, rate)
    np.testing.assert_allclose((q_ahead - q) / h, q_dot, atol=1e-5)
    assert q @ q_dot == pytest.approx(0.0, abs=1e-12)


def test_first_action_approaches_the_linear_mpc_quadratically_near_hover():
    linear = MPCController(HUMMINGBIRD, 0.02, MPCOptions())
    nonlinear = MPCController(HUMMINGBIRD, 0.02, MPCOptions(model="nonlinear"))
    rng = np.random.default_rng(0)
    offsets = (rng.normal(0, 0.02, 3), rng.normal(0, 0.05, 3), rng.normal(0, 0.01, 2), rng.normal(0, 0.05, 2))
    gaps = []
    for scale in (0.1, 0.01):
        estimate = Estimate(0.0, np.array([0.0, 0.0, 1.62]) + scale * offsets[0], scale * offsets[1], np.zeros(3),
                            np.zeros(3), scale * offsets[2], scale * offsets[3], np.full((2, 2), np.nan))
        linear.reset(rng)
        nonlinear.reset(rng)
        gaps.append(np.abs(nonlinear.act(0.0, estimate, Hover()) - linear.act(0.0, estimate, Hover())).max())
    assert nonlinear.stats()["solver_failures"] == 0
    assert gaps[1] < 1e-5                 # measured 3.7e-6 (actions about 6e-3 m/s^2)
    assert gaps[0] / gaps[1] > 50         # second order in the deviation: measured 100


def test_short_line_episode_on_the_nominal_plant_tracks_within_1_cm():
    # Measured over 2 s: max error 7.6 mm, no solver failure, solve about 4-5 ms.
    result = run_episode(load_scenario("line", _nonlinear(duration_s=1.5, settle_s=1.0)))
    assert result.metrics["solver_failures"] == 0
    assert result.metrics["max_error_m"] < 0.01
    assert result.metrics["solver_us_p99"] > 0


@pytest.mark.slow
def test_bounds_on_the_nonlinear_plant_commands_exact_swing_within_4_deg():
    # As for the linear MPC (same step, 5 deg, 3 m/s^2); measured max swing 7.8 deg: the
    # flight controller's unmodelled lag carries the load past a plan that rides the bound.
    scenario = load_scenario("line", _nonlinear(**{
        "controller.max_swing_deg": 5.0, "controller.max_accel_mps2": 3.0, "duration_s": 1.6, "settle_s": 1.0,
        "trajectory": {"kind": "step", "start": [0.0, 0.0, 1.0], "end": [0.5, 0.0, 1.0], "t_step_s": 0.5}}))
    result = run_episode(scenario)
    commands = np.stack([result.trace[f"cmd_{a}"] for a in "xyz"], axis=1)
    assert np.abs(commands).max() <= 3.0 + 1e-9
    assert result.metrics["max_swing_deg"] <= 5.0 + 4.0
    assert not result.metrics["diverged"]


def test_an_infeasible_start_falls_back_and_is_counted():
    scenario = load_scenario("line", _nonlinear(**{"controller.max_swing_deg": 10.0,
                                                    "plant.initial_swing_deg": [25.0, 0.0],
                                                    "duration_s": 1.0, "settle_s": 0.5}))
    result = run_episode(scenario)
    assert result.metrics["solver_failures"] > 0
    assert result.metrics["steps"] == scenario.steps and not result.metrics["diverged"]


def test_rate_bound_is_refused_for_the_nonlinear_model():
    with pytest.raises(ConfigError, match=r"\[controller\] max_jerk_mps3 is supported by model 'linear' only"):
        make_controller("mpc", {"model": "nonlinear", "max_jerk_mps3": 10.0})


def test_changing_only_the_plant_leaves_the_nonlinear_model_unchanged():
    base = load_scenario("line", _nonlinear()).build_controller()
    mismatched = load_scenario("line", _nonlinear(**{"plant.cable_length_m": 0.4})).build_controller()
    retold = load_scenario("line", _nonlinear(**{"model.cable_length_m": 0.4})).build_controller()
    assert base.backend.length == mismatched.backend.length == HUMMINGBIRD.cable_length_m
    assert retold.backend.length == 0.4
    np.testing.assert_array_equal(base.lqr.horizontal.P, mismatched.lqr.horizontal.P)
