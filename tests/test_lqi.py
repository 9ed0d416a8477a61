"""LQI: the LQR augmented by integrals of the measured load error; exactly the LQR without them."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from cable_mismatch import HEADLINE_NOISE, mean_errors_after_settle
from hypothesis import given, settings
from hypothesis import strategies as st

from slungload.config import table_keys
from slungload.controllers import (
    ControllerContext,
    LQIController,
    LQIOptions,
    LQRController,
    LQROptions,
    make_controller,
)
from slungload.controllers.lqi import augmented_model
from slungload.errors import ConfigError
from slungload.estimation import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.studies import Hover, load_scenario, run_episode

L = HUMMINGBIRD.cable_length_m
DT = 0.02
HOVER = Hover(position=(0.0, 0.0, 1.0))


def table_defaults(cls) -> dict:
    """Each key a scenario table of the options `cls` takes, with its default."""
    defaults = {}
    for key, path in table_keys(cls).items():
        value = cls()
        for name in path:
            value = getattr(value, name)
        defaults[key] = value
    return defaults


def hover_estimate(load_position_m, quad_position_m) -> Estimate:
    return Estimate(0.0, np.asarray(quad_position_m, dtype=float), np.zeros(3),
                    np.asarray(load_position_m, dtype=float), np.zeros(3), np.zeros(2), np.zeros(2),
                    np.full((2, 2), np.nan))


def test_lqi_has_the_lqr_keys_and_defaults():
    lqr_fields = table_defaults(LQROptions)
    lqi_fields = table_defaults(LQIOptions)
    assert lqr_fields.items() <= lqi_fields.items()


@pytest.mark.parametrize("axis, index", [("horizontal", 0), ("vertical", 2)])
def test_gains_solve_the_dare_of_the_augmented_model(axis, index):
    lqi = LQIController(HUMMINGBIRD, DT)
    design = getattr(lqi, axis)
    A, B = augmented_model(design)
    q_int = lqi.options.q_int_xy if axis == "horizontal" else lqi.options.q_int_z
    Q = scipy.linalg.block_diag(design.Q, [[q_int]])
    P = scipy.linalg.solve_discrete_are(A, B, Q, design.R)
    K = np.linalg.solve(design.R + B.T @ P @ B, B.T @ P @ A)[0]
    state_gain = lqi.gains["k_xy"] if axis == "horizontal" else lqi.gains["k_z"]
    np.testing.assert_allclose(np.append(state_gain, lqi.gains["k_int"][index]), K, rtol=1e-8, atol=1e-10)


def test_augmented_model_integrates_minus_the_load_output():
    design = LQRController(HUMMINGBIRD, DT).horizontal
    A, B = augmented_model(design)
    np.testing.assert_array_equal(A[:4, :4], design.model.Ad)
    np.testing.assert_allclose(A[4], np.append(-DT * design.model.C_load[0], 1.0))
    np.testing.assert_array_equal(B[4], 0.0)


@pytest.mark.parametrize("axis", ["horizontal", "vertical"])
def test_augmented_closed_loop_is_stable_with_the_integral_pole_near_1_rad_per_s(axis):
    lqi = LQIController(HUMMINGBIRD, DT)
    design = getattr(lqi, axis)
    A, B = augmented_model(design)
    gains = lqi.gains
    k = np.append(gains["k_xy"] if axis == "horizontal" else gains["k_z"],
                  gains["k_int"][0 if axis == "horizontal" else 2])
    poles = np.log(np.linalg.eigvals(A - B @ k[None]).astype(complex)) / DT
    assert np.max(poles.real) < 0
    slowest = poles[np.argmin(np.abs(poles))]
    assert slowest.imag == pytest.approx(0.0, abs=1e-9) and slowest.real == pytest.approx(-1.0, abs=0.1)


def test_zero_integral_weights_give_exactly_the_lqr_on_a_closed_loop():
    overrides = {"plant.cable_length_m": 0.5, "duration_s": 10.0, "settle_s": 5.0, "seed": 3, **HEADLINE_NOISE}
    lqr = run_episode(load_scenario("line", {"controller.kind": "lqr", **overrides}))
    lqi = run_episode(load_scenario("line", {"controller.kind": "lqi", "controller.q_int_xy": 0.0,
                                             "controller.q_int_z": 0.0, **overrides}))
    commands = [np.stack([r.trace[f"cmd_{c}"] for c in "xyz"], axis=1) for r in (lqr, lqi)]
    assert commands[0].shape == (500, 3)
    np.testing.assert_allclose(commands[1], commands[0], rtol=0, atol=1e-9)


def test_one_zero_integral_weight_keeps_the_lqr_on_that_axis_only():
    lqi = LQIController(HUMMINGBIRD, DT, LQIOptions(q_int_xy=0.0))
    lqr = LQRController(HUMMINGBIRD, DT)
    np.testing.assert_array_equal(lqi.gains["k_xy"], lqr.horizontal.K[0])
    assert lqi.gains["k_int"][0] == lqi.gains["k_int"][1] == 0.0 and lqi.gains["k_int"][2] < 0.0


def test_integral_acts_on_the_measured_load_error():
    # Vehicle where the nominal cable puts it, load 0.2 m low: the LQR part is zero and
    # the integral climbs at -k_int * dt * 0.2 per step.
    lqi = LQIController(HUMMINGBIRD, DT)
    lqi.reset(np.random.default_rng(0))
    estimate = hover_estimate([0.0, 0.0, 0.8], [0.0, 0.0, 1.0 + L])
    commands = np.array([lqi.act(k * DT, estimate, HOVER) for k in range(10)])
    assert commands[0] == pytest.approx(np.zeros(3), abs=1e-12)
    assert commands[9][2] == pytest.approx(-lqi.gains["k_int"][2] * 9 * DT * 0.2, rel=1e-9)
    lqi.reset(np.random.default_rng(0))
    assert lqi.act(0.0, estimate, HOVER) == pytest.approx(np.zeros(3), abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(offset_m=st.floats(-50.0, 50.0).filter(lambda v: abs(v) > 1.5), steps=st.integers(10, 400),
       bound=st.floats(0.1, 8.0))
def test_anti_windup_bounds_the_integral_and_stops_it_while_saturated(offset_m, steps, bound):
    lqi = LQIController(HUMMINGBIRD, DT, LQIOptions(LQROptions(max_accel_mps2=4.0), max_integral_mps2=bound))
    lqi.reset(np.random.default_rng(0))
    load = np.array([-offset_m, offset_m, 1.0 - offset_m])
    estimate = hover_estimate(load, load + [0.0, 0.0, L])
    for k in range(steps):
        command = lqi.act(k * DT, estimate, HOVER)
        assert np.all(np.abs(lqi.integral.contribution_mps2()) <= bound * (1 + 1e-12))
        np.testing.assert_array_equal(np.abs(command), 4.0)
    np.testing.assert_array_equal(lqi.integral.state_ms, 0.0)


def test_integral_contribution_stops_at_its_bound():
    lqi = LQIController(HUMMINGBIRD, DT, LQIOptions(max_integral_mps2=0.5))
    lqi.reset(np.random.default_rng(0))
    estimate = hover_estimate([0.0, 0.0, 0.8], [0.0, 0.0, 1.0 + L])
    for k in range(500):
        command = lqi.act(k * DT, estimate, HOVER)
    assert command[2] == pytest.approx(0.5) and lqi.integral.contribution_mps2()[2] == pytest.approx(0.5)


def test_registry_builds_lqi_from_the_model():
    model = HUMMINGBIRD.replace(cable_length_m=0.8)
    lqi = make_controller("lqi", {"q_int_z": 10.0}, ControllerContext(model=model, control_dt_s=0.01))
    reference = LQIController(model, 0.01, LQIOptions(q_int_z=10.0))
    np.testing.assert_array_equal(lqi.gains["k_int"], reference.gains["k_int"])
    np.testing.assert_array_equal(lqi.gains["k_xy"], reference.gains["k_xy"])


@pytest.mark.parametrize("options, message", [
    ({"q_int_xy": -1.0}, r"\[controller\] q_int_xy must be >= 0, got -1.0"),
    ({"q_int_z": float("nan")}, r"\[controller\] q_int_z must be a finite number, got nan"),
    ({"max_integral_mps2": -2.0}, r"\[controller\] max_integral_mps2 must be positive, got -2.0"),
    ({"r_z": 0.0}, r"\[controller\] r_z must be positive"),
    ({"q_int": 1.0}, r"\[controller\] unknown key 'q_int'"),
])
def test_bad_options_are_refused_in_one_line(options, message):
    with pytest.raises(ConfigError, match=message) as caught:
        make_controller("lqi", options)
    assert "\n" not in str(caught.value)


@pytest.mark.slow
@pytest.mark.parametrize("true_cable_m", [0.4, 0.9])
def test_cable_mismatch_leaves_under_5_mm_of_z_error_and_xy_within_10_percent_of_lqr(true_cable_m):
    # Measured (10 seeds): z 0.46 / 0.46 mm at 0.4 / 0.9 m (LQR 220 / 280 mm); xy 1.94 / 2.36 mm
    # (LQR 2.73 / 3.26 mm).
    lqr_xy, lqr_z = mean_errors_after_settle("lqr", true_cable_m)
    lqi_xy, lqi_z = mean_errors_after_settle("lqi", true_cable_m)
    assert lqr_z > 0.2
    assert lqi_z <= 0.005
    assert lqi_xy <= 1.10 * lqr_xy
