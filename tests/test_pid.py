"""PID: the PD law plus a clamped integral of the measured load error; offset-free under cable mismatch."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from cable_mismatch import mean_errors_after_settle
from hypothesis import given, settings
from hypothesis import strategies as st

from slungload.config import table_keys
from slungload.controllers import ControllerContext, PDController, PDOptions, PIDController, PIDOptions, make_controller
from slungload.errors import ConfigError
from slungload.estimation import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.studies import Hover, Line

L = HUMMINGBIRD.cable_length_m
DT = 0.02
REFERENCE = Line(start=(0.0, 0.0, 1.0), end=(2.0, 1.0, 1.5), period_s=10.0)
ESTIMATE = Estimate(
    t_s=1.3, quad_position_m=np.array([0.3, 0.1, 1.5]), quad_velocity_mps=np.array([0.2, -0.1, 0.05]),
    load_position_m=np.array([0.3, 0.1, 0.9]), load_velocity_mps=np.zeros(3),
    swing_rad=np.array([0.05, -0.02]), swing_rate_radps=np.array([0.1, 0.0]), swing_cov=np.full((2, 2), np.nan),
)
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


def hover_estimate(load_z_m: float) -> Estimate:
    """At rest with the vehicle where the nominal cable puts it, the load at `load_z_m`."""
    return Estimate(0.0, np.array([0.0, 0.0, 1.0 + L]), np.zeros(3), np.array([0.0, 0.0, load_z_m]), np.zeros(3),
                    np.zeros(2), np.zeros(2), np.full((2, 2), np.nan))


def test_pid_has_the_pd_keys_and_defaults():
    pd_fields = table_defaults(PDOptions)
    pid_fields = table_defaults(PIDOptions)
    assert pd_fields.items() <= pid_fields.items()


def test_zero_integral_gains_give_the_pd_command_at_every_step():
    pid = PIDController(HUMMINGBIRD, DT, PIDOptions(ki_xy=0.0, ki_z=0.0))
    pd = PDController(HUMMINGBIRD, DT)
    pid.reset(np.random.default_rng(0))
    for k in range(20):
        t = 1.3 + k * DT
        np.testing.assert_array_equal(pid.act(t, ESTIMATE, REFERENCE), pd.act(t, ESTIMATE, REFERENCE))


def test_first_command_is_the_pd_command_and_the_integral_then_adds_ki_dt_e():
    options = PIDOptions(ki_xy=0.4, ki_z=2.0)
    pid = PIDController(HUMMINGBIRD, DT, options)
    pid.reset(np.random.default_rng(0))
    first = pid.act(1.3, ESTIMATE, REFERENCE)
    np.testing.assert_allclose(first, PDController(HUMMINGBIRD, DT).act(1.3, ESTIMATE, REFERENCE), rtol=1e-12)
    error = REFERENCE.sample(1.3).pos - ESTIMATE.load_position_m
    second = pid.act(1.3 + DT, ESTIMATE, REFERENCE)
    expected = PDController(HUMMINGBIRD, DT).act(1.3 + DT, ESTIMATE, REFERENCE) + np.array([0.4, 0.4, 2.0]) * DT * error
    np.testing.assert_allclose(second, expected, rtol=1e-12)


def test_integral_acts_on_the_load_not_the_vehicle():
    # Vehicle exactly where the nominal cable says; load 0.2 m low (a longer true cable).
    pid = PIDController(HUMMINGBIRD, DT)
    pid.reset(np.random.default_rng(0))
    commands = [pid.act(k * DT, hover_estimate(0.8), HOVER) for k in range(50)]
    assert commands[0][2] == pytest.approx(0.0, abs=1e-12)
    assert commands[-1][2] == pytest.approx(3.0 * 49 * DT * 0.2, rel=1e-9)   # ki_z * xi, climbing
    np.testing.assert_array_equal(np.array(commands)[:, :2], 0.0)


def test_reset_empties_the_integral():
    pid = PIDController(HUMMINGBIRD, DT)
    pid.reset(np.random.default_rng(0))
    for k in range(30):
        pid.act(k * DT, hover_estimate(0.8), HOVER)
    pid.reset(np.random.default_rng(0))
    assert pid.act(0.0, hover_estimate(0.8), HOVER)[2] == pytest.approx(0.0, abs=1e-12)


def displaced_estimate(offset_m: float) -> Estimate:
    """At rest, load and vehicle displaced together by ``(-offset, offset, -offset)`` from hover."""
    load = np.array([-offset_m, offset_m, 1.0 - offset_m])
    return dataclasses.replace(hover_estimate(1.0), load_position_m=load, quad_position_m=load + [0.0, 0.0, L])


@settings(max_examples=40, deadline=None)
@given(offset_m=st.floats(-50.0, 50.0).filter(lambda v: abs(v) > 1.5), steps=st.integers(10, 400),
       bound=st.floats(0.1, 5.0))
def test_anti_windup_bounds_the_integral_and_stops_it_while_saturated(offset_m, steps, bound):
    # |offset| > 1.5 m saturates every axis of a 4 m/s^2 command (kp_xy = 4): the integral's
    # contribution stays within max_integral_mps2 and never grows, since the error pushes
    # each axis further into its limit.
    pid = PIDController(HUMMINGBIRD, DT, PIDOptions(PDOptions(max_accel_mps2=4.0), max_integral_mps2=bound))
    pid.reset(np.random.default_rng(0))
    for k in range(steps):
        command = pid.act(k * DT, displaced_estimate(offset_m), HOVER)
        assert np.all(np.abs(pid.integral.contribution_mps2()) <= bound * (1 + 1e-12))
        np.testing.assert_array_equal(np.abs(command), 4.0)
    np.testing.assert_array_equal(pid.integral.state_ms, 0.0)


def test_integral_bound_holds_when_the_command_is_not_saturated():
    pid = PIDController(HUMMINGBIRD, DT, PIDOptions(max_integral_mps2=0.5))
    pid.reset(np.random.default_rng(0))
    for k in range(500):
        command = pid.act(k * DT, hover_estimate(0.8), HOVER)
    assert command[2] == pytest.approx(0.5)
    assert pid.integral.contribution_mps2()[2] == pytest.approx(0.5)


def test_registry_builds_pid_from_the_model_not_the_plant():
    context = ControllerContext(model=HUMMINGBIRD.replace(cable_length_m=0.8), control_dt_s=0.01)
    pid = make_controller("pid", {"ki_z": 1.5, "kp_xy": 2.0}, context)
    assert isinstance(pid, PIDController)
    assert pid.options.ki_z == 1.5 and pid.options.pd.kp_xy == 2.0 and pid.integral.dt_s == 0.01
    pid.reset(np.random.default_rng(0))
    at_rest = dataclasses.replace(hover_estimate(1.0), quad_position_m=np.array([0.0, 0.0, 1.8]))
    np.testing.assert_allclose(pid.act(0.0, at_rest, HOVER), 0.0, atol=1e-12)


@pytest.mark.parametrize("options, message", [
    ({"ki_z": -1.0}, r"\[controller\] ki_z must be >= 0, got -1.0"),
    ({"ki_xy": float("nan")}, r"\[controller\] ki_xy must be a finite number, got nan"),
    ({"max_integral_mps2": 0.0}, r"\[controller\] max_integral_mps2 must be positive, got 0.0"),
    ({"kd_z": -2.0}, r"\[controller\] kd_z must be positive, got -2.0"),
    ({"ki": 1.0}, r"\[controller\] unknown key 'ki'"),
])
def test_bad_options_are_refused_in_one_line(options, message):
    with pytest.raises(ConfigError, match=message) as caught:
        make_controller("pid", options)
    assert "\n" not in str(caught.value)


@pytest.mark.slow
@pytest.mark.parametrize("true_cable_m", [0.4, 0.9])
def test_cable_mismatch_leaves_under_5_mm_of_z_error_and_xy_within_10_percent_of_pd(true_cable_m):
    # Measured (10 seeds): z 0.29 / 0.30 mm at 0.4 / 0.9 m (PD 220 / 280 mm); xy 4.16 / 9.55 mm
    # (PD 3.96 / 9.06 mm, +5 %).
    pd_xy, pd_z = mean_errors_after_settle("pd", true_cable_m)
    pid_xy, pid_z = mean_errors_after_settle("pid", true_cable_m)
    assert pd_z > 0.2
    assert pid_z <= 0.005
    assert pid_xy <= 1.10 * pd_xy
