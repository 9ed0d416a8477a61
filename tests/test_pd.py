"""PD baseline: its control law, and how well it tracks the paper's line (a physics prediction)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from slungload.controllers import ControllerContext, PDController, PDOptions, make_controller
from slungload.errors import ConfigError
from slungload.estimation import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.studies import Line, load_scenario, run_episode

L = HUMMINGBIRD.cable_length_m
DT = 0.02
REFERENCE = Line(start=(0.0, 0.0, 1.0), end=(2.0, 1.0, 1.5), period_s=10.0)
ESTIMATE = Estimate(
    t_s=1.3, quad_position_m=np.array([0.3, 0.1, 1.5]), quad_velocity_mps=np.array([0.2, -0.1, 0.05]),
    load_position_m=np.array([0.3, 0.1, 0.9]), load_velocity_mps=np.zeros(3),
    swing_rad=np.array([0.05, -0.02]), swing_rate_radps=np.array([0.1, 0.0]), swing_cov=np.full((2, 2), np.nan),
)


def test_command_is_feedforward_plus_pd_on_the_raised_vehicle_reference():
    gains = PDOptions()
    controller = PDController(HUMMINGBIRD, DT, gains)
    ref = REFERENCE.sample(1.3)
    kp = np.array([gains.kp_xy, gains.kp_xy, gains.kp_z])
    kd = np.array([gains.kd_xy, gains.kd_xy, gains.kd_z])
    expected = (ref.acc + kp * (ref.pos + [0.0, 0.0, L] - ESTIMATE.quad_position_m)
                + kd * (ref.vel - ESTIMATE.quad_velocity_mps))
    np.testing.assert_allclose(controller.act(1.3, ESTIMATE, REFERENCE), expected, rtol=1e-12)


def test_feedforward_off_drops_the_reference_acceleration():
    with_ff = PDController(HUMMINGBIRD, DT).act(1.3, ESTIMATE, REFERENCE)
    without = PDController(HUMMINGBIRD, DT, PDOptions(feedforward=False)).act(1.3, ESTIMATE, REFERENCE)
    np.testing.assert_allclose(with_ff - without, REFERENCE.sample(1.3).acc, atol=1e-12)


def test_pd_ignores_the_swing():
    other = dataclasses.replace(ESTIMATE, swing_rad=np.array([0.4, 0.3]), swing_rate_radps=np.array([2.0, -1.0]))
    np.testing.assert_array_equal(PDController(HUMMINGBIRD, DT).act(1.3, other, REFERENCE),
                                  PDController(HUMMINGBIRD, DT).act(1.3, ESTIMATE, REFERENCE))


def test_command_is_clipped_per_axis():
    far = dataclasses.replace(ESTIMATE, quad_position_m=np.array([-50.0, 0.0, 1.5]))
    command = PDController(HUMMINGBIRD, DT, PDOptions(max_accel_mps2=4.0)).act(1.3, far, REFERENCE)
    assert command[0] == 4.0
    assert abs(command[1]) < 4.0


def test_default_gains_place_the_documented_closed_loop_poles():
    # s^2 + K_d s + K_p: 2.0 rad/s with damping 0.9 horizontally, 3.0 rad/s critically damped in z.
    g = PDOptions()
    assert (np.sqrt(g.kp_xy), g.kd_xy / (2 * np.sqrt(g.kp_xy))) == pytest.approx((2.0, 0.9))
    assert (np.sqrt(g.kp_z), g.kd_z / (2 * np.sqrt(g.kp_z))) == pytest.approx((3.0, 1.0))
    assert np.sqrt(g.kp_xy) < np.sqrt(HUMMINGBIRD.gravity_mps2 / L) / 1.5  # well below the pendulum


def test_registry_builds_pd_on_the_nominal_cable_length():
    controller = make_controller("pd", {"kp_xy": 2.0}, ControllerContext(model=HUMMINGBIRD.replace(cable_length_m=0.8)))
    assert controller.model.cable_length_m == 0.8 and controller.options.kp_xy == 2.0


@pytest.mark.parametrize("options, message", [
    ({"kd_xy": 0.0}, r"\[controller\] kd_xy must be positive, got 0.0"),
    ({"max_accel_mps2": -1.0}, r"\[controller\] max_accel_mps2 must be positive, got -1.0"),
    ({"gain": 1.0}, "unknown key 'gain'"),
])
def test_bad_gains_are_refused(options, message):
    with pytest.raises(ConfigError, match=message):
        make_controller("pd", options)


def test_non_positive_cable_length_is_refused():
    with pytest.raises(ValueError, match="cable_length_m must be positive"):
        PDController(HUMMINGBIRD.replace(cable_length_m=0.0), DT)


# -- tracking the paper's line ----------------------------------------------------------------
def predicted_max_error_m(scenario, feedforward: bool) -> float:
    """Steady-state amplitude of |p_ref - p_L| on the line (a sinusoid of frequency w per axis).

    The vehicle's error is ``a_ref / (K_p - w^2 + j K_d w)`` (zero with feedforward), and the
    load hangs behind the vehicle by the quasi-static pendulum lag ``L a / g``; both are in
    the direction of the reference acceleration, whose amplitude is ``w^2 |end - start| / 2``.
    """
    traj = scenario.trajectory
    w = 2 * np.pi / traj["period_s"]
    acc_amplitude = w * w * np.linalg.norm(np.subtract(traj["end"], traj["start"])) / 2
    g = PDOptions()
    vehicle = 1 / complex(g.kp_xy - w * w, g.kd_xy * w) if not feedforward else 0.0
    return float(acc_amplitude * abs(vehicle + L / HUMMINGBIRD.gravity_mps2))


@pytest.fixture(scope="module")
def line():
    return load_scenario("line")


def test_with_feedforward_the_error_is_the_pendulum_lag(line):
    # Predicted 8.8 mm amplitude (6.2 mm rms); measured 9.2 mm max, 6.2 mm rms. Bound 10 %.
    m = run_episode(line).metrics
    predicted = predicted_max_error_m(line, feedforward=True)
    assert m["max_error_after_settle_m"] == pytest.approx(predicted, rel=0.10)
    assert m["rms_error_after_settle_m"] == pytest.approx(predicted / np.sqrt(2), rel=0.10)


def test_without_feedforward_the_vehicle_lags_as_the_pd_loop_predicts(line):
    # Predicted 42.9 mm amplitude; measured 43.3 mm. Bound 10 %.
    m = run_episode(line, controller=PDController(HUMMINGBIRD, DT, PDOptions(feedforward=False))).metrics
    assert m["max_error_after_settle_m"] == pytest.approx(predicted_max_error_m(line, feedforward=False), rel=0.10)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pd_tracks_the_line_with_motion_capture_noise(line, seed):
    # Vicon-class noise (2 mm, 1 cm/s). Measured over seeds 0-2: rms 6.3-7.3 mm, max 10.7-13.7 mm
    # after settle. Bounds: rms 1 cm, max 2 cm, no divergence, no slack cable, swing under 1 deg rms.
    noisy = line.replace(noise=dataclasses.replace(line.noise, quad_position_std_m=0.002, quad_velocity_std_mps=0.01))
    m = run_episode(noisy, seed=seed).metrics
    assert not m["diverged"] and m["slack_fraction"] == 0.0
    assert m["rms_error_after_settle_m"] < 0.010
    assert m["max_error_after_settle_m"] < 0.020
    assert m["rms_swing_deg"] < 1.0
