"""MPC that knows its actuator: the identified flight-controller response, its LQR
agreement, and the swing bound on the nonlinear plant."""

import math

import numpy as np
import pytest

from slungload.controllers import LQROptions, MPCController, MPCOptions, make_controller
from slungload.controllers.mpc.actuator import identify_actuator
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.studies import Hover, load_scenario, run_episode


def test_second_order_fit_recovers_the_attitude_loop_of_the_model():
    fit = identify_actuator(HUMMINGBIRD, "second_order", 0)
    # The roll/pitch loop is J w^2, 2 zeta w J with w = 30 rad/s, zeta = 0.9, and a = g tan(tilt).
    assert fit.natural_frequency_radps == pytest.approx(HUMMINGBIRD.attitude_bandwidth_radps, rel=0.01)
    assert fit.damping == pytest.approx(HUMMINGBIRD.attitude_damping, rel=0.01)
    assert fit.fit_rms < 1e-3                           # measured 9e-5 of the step
    np.testing.assert_allclose(fit.predicted_response(fit.t_s), fit.response, atol=5e-3)


def test_first_order_fit_is_a_lag_of_about_60_ms_and_fits_worse():
    first = identify_actuator(HUMMINGBIRD, "first_order", 0)
    assert 0.05 < first.time_constant_s < 0.08         # measured 0.063 s
    assert first.fit_rms > 10 * identify_actuator(HUMMINGBIRD, "second_order", 0).fit_rms   # measured 0.049


def test_vertical_response_is_immediate_without_rotor_lag_and_the_rotor_lag_with_it():
    assert identify_actuator(HUMMINGBIRD, "first_order", 2) is None
    lagged = identify_actuator(HUMMINGBIRD.replace(rotor_lag_s=0.02), "first_order", 2)
    assert lagged.time_constant_s == pytest.approx(0.02, rel=1e-3)


def test_the_fit_is_cached_per_model():
    assert identify_actuator(HUMMINGBIRD, "second_order", 0) is identify_actuator(HUMMINGBIRD, "second_order", 0)
    other = HUMMINGBIRD.replace(attitude_bandwidth_radps=20.0)
    assert identify_actuator(other, "second_order", 0).natural_frequency_radps == pytest.approx(20.0, rel=0.01)


@pytest.mark.parametrize("actuator_model", ["first_order", "second_order"])
def test_first_action_equals_the_lqr_of_the_model_with_its_actuator(actuator_model):
    mpc = MPCController(HUMMINGBIRD, 0.02, MPCOptions(LQROptions(max_accel_mps2=15.0), max_swing_deg=60.0,
                                                      actuator_model=actuator_model))
    rng = np.random.default_rng(3)
    for _ in range(5):
        estimate = Estimate(0.0, np.array([0.0, 0.0, 1.62]) + rng.normal(0, 0.1, 3), rng.normal(0, 0.2, 3),
                            np.zeros(3), np.zeros(3), rng.normal(0, 0.05, 2), rng.normal(0, 0.2, 2),
                            np.full((2, 2), np.nan))
        mpc.reset(rng)   # the actuator states start at rest
        n = mpc.horizontal.states
        expected = np.empty(3)
        for axis in range(2):
            x = np.zeros(n)
            x[:4] = (estimate.quad_position_m[axis], estimate.quad_velocity_mps[axis], estimate.swing_rad[axis],
                     estimate.swing_rate_radps[axis])
            expected[axis] = -mpc.horizontal.K[0] @ x
        expected[2] = -mpc.vertical.K[0] @ (estimate.quad_position_m[2] - 1.62, estimate.quad_velocity_mps[2])
        np.testing.assert_allclose(mpc.act(0.0, estimate, Hover(position=(0.0, 0.0, 1.0))), expected, atol=1e-6)
    assert mpc.horizontal.states == 4 + (1 if actuator_model == "first_order" else 2)
    assert mpc.vertical.states == 2


STEP = ({"kind": "step", "start": [0.0, 0.0, 1.0], "end": [0.5, 0.0, 1.0], "t_step_s": 0.5}, 6.0)
FIGURE8 = ({"kind": "figure8", "amplitude_m": 1.0, "period_s": 8.0}, 10.0)


@pytest.mark.parametrize("bound_deg", [2.0, 5.0, 10.0])
@pytest.mark.parametrize("trajectory", [STEP, FIGURE8], ids=["step_0.5m", "figure8"])
def test_swing_bound_holds_on_the_nonlinear_plant_within_half_a_degree(trajectory, bound_deg):
    # Linear MPC with the second-order actuator model and the soft swing bound, 3 m/s^2.
    # Measured max |swing| per axis: step 2.00, 4.98, 8.61 deg; figure-eight 2.04, 5.00,
    # 9.71 deg. Without the actuator model (hard bound, as before) 8.2, 7.4, 10.6 and 14.3,
    # 13.8, 13.8 deg.
    table, duration = trajectory
    scenario = load_scenario("line", {
        "controller.kind": "mpc", "controller.actuator_model": "second_order", "controller.swing_constraint": "soft",
        "controller.max_swing_deg": bound_deg, "controller.max_accel_mps2": 3.0, "trajectory": table,
        "duration_s": duration, "settle_s": duration - 2.0})
    result = run_episode(scenario)
    swing_deg = np.degrees(np.abs(np.stack([result.trace["swing_x"], result.trace["swing_y"]])))
    commands = np.stack([result.trace[f"cmd_{a}"] for a in "xyz"])
    assert swing_deg.max() <= bound_deg + 0.5
    assert np.abs(commands).max() <= 3.0 + 1e-9
    assert result.metrics["solver_failures"] == 0 and not result.metrics["diverged"]


@pytest.mark.parametrize("options, message", [
    ({"actuator_model": "lag"}, r"\[controller\] actuator_model must be one of none, first_order, second_order"),
    ({"swing_constraint": "elastic"}, r"\[controller\] swing_constraint must be one of hard, soft"),
    ({"model": "nonlinear", "nlp_scheme": "sqp", "swing_constraint": "soft"},
     r"\[controller\] swing_constraint 'soft' is supported by"),
])
def test_bad_actuator_and_swing_options_are_config_errors(options, message):
    with pytest.raises(ConfigError, match=message):
        make_controller("mpc", options)


def test_nonlinear_mpc_carries_the_actuator_states():
    controller = MPCController(HUMMINGBIRD, 0.02, MPCOptions(model="nonlinear", actuator_model="second_order"))
    assert controller.backend.nx == 12 + 2 + 2
    result = run_episode(load_scenario("line", {"controller.kind": "mpc", "controller.model": "nonlinear",
                                                "controller.actuator_model": "second_order", "duration_s": 1.5,
                                                "settle_s": 1.0}))
    assert result.metrics["solver_failures"] == 0
    assert result.metrics["max_error_m"] < 0.01
    assert math.isfinite(result.metrics["solver_us_median"])


def test_actuator_states_follow_the_commands_sent_from_rest():
    from slungload.controllers.mpc import ActuatorStates
    lag = identify_actuator(HUMMINGBIRD, "first_order", 0)
    states = ActuatorStates((lag, lag, None), 0.02)
    for _ in range(5):
        states.advance(np.array([1.0, -2.0, 3.0]))
    expected = 1.0 - math.exp(-5 * 0.02 / lag.time_constant_s)
    np.testing.assert_allclose([states.states[0][0], states.states[1][0]], [expected, -2.0 * expected], rtol=1e-12)
    assert states.states[2] is None
    states.reset()
    assert states.states[0][0] == 0.0
