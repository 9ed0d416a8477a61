"""Geometric load-position control (Sreenath, Lee, Kumar, CDC 2013) through this plant's flight controller."""

from __future__ import annotations

import numpy as np
import pytest

from slungload.controllers import ControllerContext, GeometricController, GeometricOptions, make_controller
from slungload.controllers.geometric import cable_force, desired_cable
from slungload.errors import ConfigError
from slungload.estimation import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.plant.swing_geometry import cable_and_rate
from slungload.studies import Figure8, Hover, Step, run_episode, scenario_from_dict

L = HUMMINGBIRD.cable_length_m
DT = 0.02
HOVER = Hover(position=(0.0, 0.0, 1.0))


def estimate(load_position_m=(0.0, 0.0, 1.0), load_velocity_mps=(0.0, 0.0, 0.0), swing_rad=(0.0, 0.0),
             swing_rate_radps=(0.0, 0.0)) -> Estimate:
    q = np.array(cable_and_rate(*swing_rad, *swing_rate_radps)[:3])
    load = np.asarray(load_position_m, dtype=float)
    return Estimate(0.0, load - L * q, np.zeros(3), load, np.asarray(load_velocity_mps, dtype=float),
                    np.asarray(swing_rad, dtype=float), np.asarray(swing_rate_radps, dtype=float),
                    np.full((2, 2), np.nan))


def episode(trajectory: dict, duration_s: float, settle_s: float, plant: dict | None = None,
            options: dict | None = None):
    return run_episode(scenario_from_dict({
        "name": "geometric", "duration_s": duration_s, "settle_s": settle_s, "trajectory": trajectory,
        "plant": plant or {}, "controller": {"kind": "geometric", **(options or {})}, "estimator": {"kind": "none"}}))


def test_at_hover_equilibrium_the_command_is_zero():
    controller = GeometricController(HUMMINGBIRD, DT)
    np.testing.assert_allclose(controller.act(0.0, estimate(), HOVER), 0.0, atol=1e-12)


def test_desired_cable_points_against_the_load_force_and_down_when_it_vanishes():
    np.testing.assert_allclose(desired_cable(np.array([0.0, 3.0, 4.0])), [0.0, -0.6, -0.8])
    np.testing.assert_array_equal(desired_cable(np.zeros(3)), [0.0, 0.0, -1.0])


def test_with_the_cable_on_its_desired_direction_the_force_is_the_load_force():
    # q = q_c, q_dot = 0, q_c constant: e_q = e_q_dot = 0, F_ff = 0, F = F_n = A.
    load_force = np.array([1.0, -0.5, 6.0])
    q = desired_cable(load_force)
    force = cable_force(q, np.zeros(3), q, np.zeros(3), np.zeros(3), load_force, 20.0, 5.0, 0.31)
    np.testing.assert_allclose(force, load_force, rtol=1e-12)


def test_cable_error_pushes_the_vehicle_towards_the_swung_out_load():
    # Load swung to +x (q_x > 0) with q_c straight down: the vehicle must move +x to bring
    # the cable back, so the commanded x acceleration is positive.
    controller = GeometricController(HUMMINGBIRD, DT)
    command = controller.act(0.0, estimate(swing_rad=(0.1, 0.0)), HOVER)
    assert command[0] > 0.5 and abs(command[1]) < 1e-12


def test_load_position_error_tilts_the_desired_cable_against_it():
    # Load 0.1 m short of the reference in x: A gains +x, q_c tilts to -x (vehicle ahead
    # of the load), and the vehicle accelerates +x.
    controller = GeometricController(HUMMINGBIRD, DT)
    command = controller.act(0.0, estimate(load_position_m=(-0.1, 0.0, 1.0)), HOVER)
    assert command[0] > 0.0


def test_reference_cable_derivatives_vanish_for_a_constant_reference_acceleration():
    controller = GeometricController(HUMMINGBIRD, DT)
    q_c_dot, q_c_ddot = controller.reference_cable(Step(start=(0.0, 0.0, 1.0), end=(1.0, 0.0, 1.0), t_step_s=5.0), 1.0)
    np.testing.assert_array_equal(q_c_dot, 0.0)
    np.testing.assert_array_equal(q_c_ddot, 0.0)


def test_reference_cable_rate_matches_the_analytic_rate_on_the_figure_eight():
    # q_c = -a / |a| with a = a_ref + g e3; its rate is -(a_dot / |a| - a (a . a_dot) / |a|^3).
    figure8 = Figure8(center=(0.0, 0.0, 1.0), amplitude_m=1.0, period_s=10.0)
    controller = GeometricController(HUMMINGBIRD, DT)
    t, h = 2.3, 1e-5
    a = figure8.sample(t).acc + [0.0, 0.0, 9.81]
    a_dot = (figure8.sample(t + h).acc - figure8.sample(t - h).acc) / (2 * h)
    n = np.linalg.norm(a)
    expected = -(a_dot / n - a * (a @ a_dot) / n**3)
    q_c_dot, _ = controller.reference_cable(figure8, t)
    np.testing.assert_allclose(q_c_dot, expected, atol=2e-3 * np.max(np.abs(expected)))


def test_command_is_clipped_per_axis():
    controller = GeometricController(HUMMINGBIRD, DT, GeometricOptions(max_accel_mps2=2.0))
    command = controller.act(0.0, estimate(load_position_m=(-30.0, 0.0, 1.0)), HOVER)
    assert command[0] == 2.0


def test_registry_builds_from_the_model():
    model = HUMMINGBIRD.replace(load_mass_kg=0.1, cable_length_m=0.8)
    controller = make_controller("geometric", {"kp_cable": 49.0}, ControllerContext(model=model, control_dt_s=0.01))
    assert isinstance(controller, GeometricController)
    assert controller.model is model and controller.control_dt_s == 0.01 and controller.options.kp_cable == 49.0


@pytest.mark.parametrize("options, message", [
    ({"kp_load": 0.0}, r"\[controller\] kp_load must be positive"),
    ({"kd_cable": -1.0}, r"\[controller\] kd_cable must be positive"),
    ({"kp_cable": float("nan")}, r"\[controller\] kp_cable must be a finite number"),
    ({"cable_feedforward": 1}, r"\[controller\] cable_feedforward must be true or false"),
    ({"k_x": 1.0}, r"\[controller\] unknown key 'k_x'"),
])
def test_bad_options_are_refused_in_one_line(options, message):
    with pytest.raises(ConfigError, match=message) as caught:
        make_controller("geometric", options)
    assert "\n" not in str(caught.value)


def test_stabilises_hover_from_a_30_degree_swing():
    # Measured: swing below 0.14 deg after 5 s, load error 0.35 mm rms and 1.6 mm max
    # after 5 s (PD: swing still 15 deg after 5 s, 64 mm rms).
    result = episode({"kind": "hover", "position": [0.0, 0.0, 1.0]}, 15.0, 5.0,
                     plant={"initial_swing_deg": [30.0, 0.0]})
    trace = result.trace
    swing_deg = np.degrees(np.hypot(trace["swing_x"], trace["swing_y"]))
    assert not result.metrics["diverged"]
    assert swing_deg[0] == pytest.approx(30.0, abs=0.5)
    assert np.max(swing_deg[trace["t"] >= 5.0]) < 1.0
    assert result.metrics["rms_error_after_settle_m"] < 0.002
    assert result.metrics["max_error_after_settle_m"] < 0.005


FIGURE8 = {"kind": "figure8", "center": [0.0, 0.0, 1.0], "amplitude_m": 1.0, "period_s": 20.0}


@pytest.mark.slow
def test_tracks_the_figure_eight_on_the_true_model_within_2_5_mm_rms():
    # Plant == model, no noise. Measured 1.30 mm rms and 1.81 mm max after 15 s (PD: 10.8
    # and 19.9 mm; LQR 0.27 and 0.38 mm).
    result = episode(FIGURE8, 40.0, 15.0)
    assert not result.metrics["diverged"]
    assert result.metrics["rms_error_after_settle_m"] < 0.0025
    assert result.metrics["max_error_after_settle_m"] < 0.0035


def test_cable_feedforward_reduces_the_figure_eight_error():
    # Measured 1.30 mm rms with F_ff and the q_c_dot term, 5.63 mm without.
    with_ff = episode(FIGURE8, 25.0, 15.0)
    without = episode(FIGURE8, 25.0, 15.0, options={"cable_feedforward": False})
    assert 2.0 * with_ff.metrics["rms_error_after_settle_m"] < without.metrics["rms_error_after_settle_m"]


@pytest.mark.slow
def test_with_a_kalman_filter_under_the_headline_noise_tracks_the_figure_eight_within_3_mm_rms():
    # Swing rates must be filtered: the law differentiates through q_dot. Measured 1.63 mm
    # rms (seeds 0-3: 1.63-1.94 mm); with the finite-difference rates of estimator "none"
    # the height error on line is about 190 mm (docs/guide/controllers.md).
    result = run_episode(scenario_from_dict({
        "name": "geometric-noise", "duration_s": 40.0, "settle_s": 15.0, "seed": 0, "trajectory": FIGURE8,
        "controller": {"kind": "geometric"}, "estimator": {"kind": "kalman"},
        "noise": {"quad_position_std_m": 0.002, "load_position_std_m": 0.002, "swing_angle_std_rad": 0.005}}))
    assert not result.metrics["diverged"]
    assert result.metrics["rms_error_after_settle_m"] < 0.003


# -- integral action in the load loop --------------------------------------------------------
@pytest.mark.parametrize("key", ["ki_load_xy", "ki_load_z"])
def test_an_integral_gain_that_breaks_the_routh_condition_is_one_line_naming_it(key):
    with pytest.raises(ValueError, match=f"{key} = 14.4 makes the load loop unstable") as error:
        GeometricOptions(**{key: 14.4})  # kp_load kd_load = 4 x 3.6
    assert "\n" not in str(error.value)
    GeometricOptions(**{key: 14.0})


def test_without_integral_action_it_declares_no_state_and_with_it_the_integral():
    assert GeometricController(HUMMINGBIRD, DT).state_names == ()
    assert GeometricController(HUMMINGBIRD, DT, GeometricOptions(ki_load_z=1.0)).state_names == (
        "integral_x_ms", "integral_y_ms", "integral_z_ms")


def test_with_integral_action_it_passes_the_controller_checks():
    from slungload.testing import check_controller
    check_controller(lambda: GeometricController(HUMMINGBIRD, DT, GeometricOptions(ki_load_z=1.0)))


def test_a_held_height_error_builds_up_lift():
    controller = GeometricController(HUMMINGBIRD, DT, GeometricOptions(ki_load_z=1.0))
    low = estimate(load_position_m=(0.0, 0.0, 0.99))
    first = controller.act(0.0, low, HOVER)[2]
    for k in range(1, 50):
        later = controller.act(k * DT, low, HOVER)[2]
    assert later - first == pytest.approx(1.0 * 0.01 * 49 * DT * HUMMINGBIRD.total_mass_kg
                                          / HUMMINGBIRD.vehicle_mass_kg, rel=0.05)


@pytest.mark.slow
def test_integral_action_removes_the_height_the_filtered_noise_costs_on_the_line():
    """The headline's line, 0.8 m cable told, the ekf under the headline noise (a held-out
    cell, seed 100): the cable loop's noise costs thrust, the load hangs low, the integral
    lifts it back."""
    import copy
    import tomllib
    from importlib import resources

    headline = tomllib.loads((resources.files("slungload.studies") / "catalog" / "headline.toml").read_text())
    data = copy.deepcopy(headline["base"])
    data["plant"] = dict(data["plant"], cable_length_m=0.8)
    data["model"] = dict(data["model"], cable_length_m=0.8)
    data["estimator"] = {"kind": "ekf"}
    data["seed"] = 100
    z_error = {}
    for ki in (0.0, 1.0):
        data["controller"] = {"kind": "geometric", "ki_load_z": ki}
        z_error[ki] = run_episode(scenario_from_dict(data), seed=100).metrics["rms_z_error_after_settle_m"]
    assert z_error[0.0] > 3e-3
    assert z_error[1.0] < 0.3 * z_error[0.0]
