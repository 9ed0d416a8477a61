"""The linear Kalman estimator (kind "kalman"): accuracy, consistency, gain, dropouts, contract."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.stats import chi2

from slungload.errors import ConfigError
from slungload.estimation import KalmanEstimator, KalmanOptions, PassThroughEstimator, make_estimator
from slungload.plant import HUMMINGBIRD, Observation, SensorNoise, horizontal_axis_model, vertical_axis_model
from slungload.plant.process_noise import horizontal_process_noise, vertical_process_noise
from slungload.plant.swing_geometry import cable_and_rate
from slungload.studies import load_scenario, run_episode, shadow_episode

NOISE = SensorNoise(quad_position_std_m=0.01, swing_angle_std_rad=0.02)
DT = 0.02


@pytest.fixture(scope="module")
def noise_run():
    """The noise scenario with the filter in the loop and the pass-through watching."""
    scenario = load_scenario("noise")
    assert scenario.estimator_kind == "kalman"
    run = shadow_episode(scenario, scenario.build_estimator(), [PassThroughEstimator()])
    assert run.steps == scenario.steps and not run.diverged
    return scenario, run


def test_swing_angle_rms_error_is_at_most_half_the_measurement_noise_std(noise_run):
    # Measured: 0.0069 rad against a noise std of 0.02 rad (true swing RMS 0.114 rad).
    scenario, run = noise_run
    kalman, raw = run.errors
    assert kalman.swing_rms_rad() <= 0.5 * scenario.noise.swing_angle_std_rad
    assert raw.swing_rms_rad() == pytest.approx(scenario.noise.swing_angle_std_rad, rel=0.1)


def test_swing_rate_rms_error_is_twenty_times_below_the_finite_difference(noise_run):
    # Measured on the noise scenario: finite difference 1.39 rad/s (about sqrt(2) 0.02 / 0.02 s),
    # the filter 0.042 rad/s, a factor of 33; asserted with margin for other platforms' rounding.
    _, run = noise_run
    kalman, raw = run.errors
    assert raw.rate_rms_radps() / kalman.rate_rms_radps() >= 20.0


def _simulate_linear_runs(runs: int, steps: int, filter_options: KalmanOptions, seed: int = 2024) -> np.ndarray:
    """NEES (both horizontal axes, 8 dof) per run and step of the estimator on the discrete linear
    model it assumes, with process noise drawn from the default options' Q and measurement noise from R."""
    rng = np.random.default_rng(seed)
    truth_options = KalmanOptions()
    lin_h, lin_v = horizontal_axis_model(HUMMINGBIRD, DT), vertical_axis_model(HUMMINGBIRD, DT)
    Qh = horizontal_process_noise(lin_h, truth_options.accel_psd_m2ps3, truth_options.swing_psd_rad2ps3)
    Qv = vertical_process_noise(lin_v, truth_options.accel_psd_m2ps3)
    Lh, Lv = np.linalg.cholesky(Qh), np.linalg.cholesky(Qv)
    std_pos, std_swing = NOISE.quad_position_std_m, NOISE.swing_angle_std_rad
    nees = np.zeros((runs, steps))
    for r in range(runs):
        estimator = KalmanEstimator(HUMMINGBIRD, DT, NOISE, filter_options)
        v0, w0 = truth_options.initial_velocity_std_mps, truth_options.initial_swing_rate_std_radps
        xh = [np.array([0.0, v0 * rng.standard_normal(), 0.0, w0 * rng.standard_normal()]) for _ in range(2)]
        xv = np.array([1.0, v0 * rng.standard_normal()])
        command = np.zeros(3)
        for k in range(steps):
            if k > 0:
                command_prev = command
                xh = [lin_h.Ad @ x + lin_h.Bd[:, 0] * command_prev[i] + Lh @ rng.standard_normal(4)
                      for i, x in enumerate(xh)]
                xv = lin_v.Ad @ xv + lin_v.Bd[:, 0] * command_prev[2] + Lv @ rng.standard_normal(2)
            observation = Observation(
                k * DT,
                np.array([xh[0][0], xh[1][0], xv[0]]) + std_pos * rng.standard_normal(3),
                np.full(3, np.nan), np.full(3, np.nan),
                np.array([xh[0][2], xh[1][2]]) + std_swing * rng.standard_normal(2),
            )
            estimator.update(observation, command if k > 0 else np.zeros(3))
            for axis in range(2):
                kf = estimator.filters[axis]
                err = xh[axis] - kf.x[:, 0]
                nees[r, k] += err @ np.linalg.solve(kf.P, err)
            t = k * DT
            command = np.array([0.8 * math.sin(1.3 * t), 0.5 * math.cos(0.7 * t), 0.2 * math.sin(2.0 * t)])
    return nees


def _nees_band(runs: int, dof: int) -> tuple[float, float]:
    return chi2.ppf(0.025, runs * dof) / runs, chi2.ppf(0.975, runs * dof) / runs


def test_time_averaged_nees_over_50_linear_plant_runs_lies_in_the_95_percent_chi_square_band():
    # Bar-Shalom, Li, Kirubarajan (2001), section 5.4: with N runs, N times the run-averaged
    # NEES is chi-square with N n dof. Measured: 8.12 in [6.93, 9.15] (n = 8, N = 50).
    nees = _simulate_linear_runs(runs=50, steps=150, filter_options=KalmanOptions())
    lo, hi = _nees_band(50, 8)
    assert lo <= nees.mean(axis=0).mean() <= hi


def test_filter_with_a_tenth_of_the_true_process_noise_fails_the_nees_band():
    # The consistency check has teeth: Q ten times too small is overconfident (measured NEES 29).
    nees = _simulate_linear_runs(runs=50, steps=150,
                                 filter_options=KalmanOptions(accel_psd_m2ps3=0.001, swing_psd_rad2ps3=0.0001))
    assert nees.mean(axis=0).mean() > _nees_band(50, 8)[1]


def test_steady_state_gain_agrees_with_control_dlqe():
    # dlqe gives the predictor gain L = A P C^T (C P C^T + R)^-1 with P the a-priori (predicted)
    # steady covariance; filterpy's K = P H^T S^-1 multiplies the same P without A. So compare
    # filterpy's K with P C^T (C P C^T + R)^-1 from dlqe's P, and dlqe's L with A K.
    estimator = KalmanEstimator(HUMMINGBIRD, DT, NOISE)
    observation = Observation(0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2))
    estimator.update(observation, np.zeros(3))
    for k in range(1, 1500):
        estimator.update(Observation(k * DT, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2)), np.zeros(3))
    kf = estimator.filters[0]
    A, _, Q = estimator.matrices(DT)
    H, R = kf.H, kf.R
    L, P_prior, _ = control.dlqe(A, np.eye(4), H, Q, R)
    K_dlqe = P_prior @ H.T @ np.linalg.inv(H @ P_prior @ H.T + R)
    np.testing.assert_allclose(kf.K, K_dlqe, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(L, A @ kf.K, rtol=1e-6, atol=1e-9)


def test_thirty_percent_dropped_measurements_keep_the_estimate_bounded_and_the_episode_completes():
    scenario = load_scenario("noise", {"noise.dropout_prob": 0.3, "duration_s": 20.0})
    result = run_episode(scenario)
    assert result.metrics["steps"] == scenario.steps and not result.metrics["diverged"]
    error = np.column_stack([result.trace["est_swing_x"] - result.trace["swing_x"],
                             result.trace["est_swing_y"] - result.trace["swing_y"]])
    # Measured: RMS 0.0076 rad, worst 0.031 rad; the covariance never exceeds the noise variance.
    assert np.all(np.isfinite(error)) and np.max(np.abs(error)) < 0.1
    assert np.sqrt(np.mean(error ** 2)) <= 0.5 * scenario.noise.swing_angle_std_rad
    assert np.all(result.swing_cov[:, [0, 1], [0, 1]] <= scenario.noise.swing_angle_std_rad ** 2)


def test_all_channels_missing_means_predict_only():
    estimator = KalmanEstimator(HUMMINGBIRD, DT, NOISE)
    estimator.update(Observation(0.0, np.array([0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3), np.array([0.1, 0.0])),
                     np.zeros(3))
    x0, P0 = estimator.filters[0].x.copy(), estimator.filters[0].P.copy()
    command = np.array([1.0, 0.0, 0.0])
    missing = Observation(DT, np.full(3, np.nan), np.full(3, np.nan), np.full(3, np.nan), np.full(2, np.nan))
    estimate = estimator.update(missing, command)
    F, B, Q = estimator.matrices(DT)
    np.testing.assert_allclose(estimator.filters[0].x, F @ x0 + B * 1.0)
    np.testing.assert_allclose(estimator.filters[0].P, F @ P0 @ F.T + Q)
    assert estimate.swing_rad[0] == pytest.approx((F @ x0 + B)[2, 0])


def test_swing_alone_missing_still_updates_from_the_position():
    estimator = KalmanEstimator(HUMMINGBIRD, DT, NOISE)
    estimator.update(Observation(0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2)), np.zeros(3))
    estimate = estimator.update(
        Observation(DT, np.array([0.05, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.full(2, np.nan)), np.zeros(3))
    assert estimate.quad_position_m[0] > 0.01
    assert estimate.swing_cov[0, 0] > NOISE.swing_angle_std_rad ** 2 / 4


def test_infinite_observation_is_refused():
    estimator = KalmanEstimator(HUMMINGBIRD, DT, NOISE)
    bad = Observation(0.0, np.array([np.inf, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="quad_position_m is infinite"):
        estimator.update(bad, np.zeros(3))


def test_first_observation_without_swing_is_refused():
    estimator = KalmanEstimator(HUMMINGBIRD, DT, NOISE)
    with pytest.raises(ValueError, match="swing_rad is missing"):
        estimator.update(Observation(0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.full(2, np.nan)), np.zeros(3))


def test_load_position_and_velocity_follow_from_vehicle_and_swing():
    estimator = KalmanEstimator(HUMMINGBIRD, DT, NOISE)
    estimate = estimator.update(
        Observation(0.0, np.array([0.2, -0.1, 1.5]), np.zeros(3), np.zeros(3), np.array([0.3, -0.2])), np.zeros(3))
    q = np.array(cable_and_rate(0.3, -0.2, 0.0, 0.0)[:3])
    np.testing.assert_allclose(estimate.load_position_m, estimate.quad_position_m + HUMMINGBIRD.cable_length_m * q)
    np.testing.assert_allclose(estimate.load_velocity_mps, estimate.quad_velocity_mps)


def test_unknown_option_is_a_config_error_naming_the_table():
    with pytest.raises(ConfigError, match=r"\[estimator\] unknown key 'gain'"):
        make_estimator("kalman", {"gain": 1.0})
    with pytest.raises(ConfigError, match=r"\[estimator\] accel_psd_m2ps3 must be positive, got -1.0"):
        make_estimator("kalman", {"accel_psd_m2ps3": -1.0})
