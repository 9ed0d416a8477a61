"""The unscented Kalman estimator (kind "ukf"): large swings, dropouts, contract."""

from __future__ import annotations

import numpy as np
import pytest

from slungload.errors import ConfigError
from slungload.estimation import KalmanEstimator, UKFEstimator, make_estimator
from slungload.plant import HUMMINGBIRD, Observation, SensorNoise
from slungload.studies import load_scenario, run_episode, shadow_episode

NOISE = SensorNoise(quad_position_std_m=0.01, swing_angle_std_rad=0.02)
DT = 0.02


def test_ukf_beats_the_linear_filter_on_the_large_swing_scenario():
    # Measured (UKF in the loop, KF watching the same observations): swing RMS error
    # 0.0066 rad (UKF) vs 0.0084 rad (KF), 0.0084 vs 0.0132 over the first 2 s where the
    # swing reaches 46 deg; swing-rate RMS error 0.034 vs 0.052 rad/s.
    scenario = load_scenario("large_swing")
    assert scenario.estimator_kind == "ukf"
    linear = KalmanEstimator(scenario.model, scenario.control_dt_s, scenario.noise)
    run = shadow_episode(scenario, scenario.build_estimator(), [linear])
    assert not run.diverged
    assert np.degrees(np.max(np.hypot(run.true_swing_rad[:, 0], run.true_swing_rad[:, 1]))) > 40.0
    ukf, kf = run.errors
    assert ukf.swing_rms_rad() < 0.9 * kf.swing_rms_rad()
    assert ukf.rate_rms_radps() < kf.rate_rms_radps()


def test_thirty_percent_dropped_measurements_keep_the_ukf_bounded_and_the_episode_completes():
    scenario = load_scenario("large_swing", {"noise.dropout_prob": 0.3, "duration_s": 8.0})
    result = run_episode(scenario)
    assert result.metrics["steps"] == scenario.steps and not result.metrics["diverged"]
    error = np.column_stack([result.trace["est_swing_x"] - result.trace["swing_x"],
                             result.trace["est_swing_y"] - result.trace["swing_y"]])
    # Measured: RMS 0.0072 rad, worst 0.031 rad (the first reading's noise).
    assert np.all(np.isfinite(error)) and np.max(np.abs(error)) < 0.1
    assert np.sqrt(np.mean(error ** 2)) <= 0.5 * scenario.noise.swing_angle_std_rad


def test_swing_covariance_is_symmetric_positive_definite_and_couples_the_axes():
    estimator = UKFEstimator(HUMMINGBIRD, DT, NOISE)
    rng = np.random.default_rng(3)
    estimate = estimator.update(Observation(0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.array([0.5, 0.4])),
                                np.zeros(3))
    for k in range(1, 50):
        swing = np.array([0.5, 0.4]) + NOISE.swing_angle_std_rad * rng.standard_normal(2)
        estimate = estimator.update(Observation(k * DT, np.zeros(3), np.zeros(3), np.zeros(3), swing),
                                    np.array([0.5, 0.0, 0.0]))
    cov = estimate.swing_cov
    assert cov.shape == (2, 2) and np.allclose(cov, cov.T)
    assert np.all(np.linalg.eigvalsh(cov) > 0) and cov[0, 1] != 0.0
    assert np.all(np.diag(cov) < NOISE.swing_angle_std_rad ** 2)


def test_all_channels_missing_means_predict_only():
    estimator = UKFEstimator(HUMMINGBIRD, DT, NOISE)
    estimator.update(Observation(0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.array([0.3, 0.0])), np.zeros(3))
    P0 = estimator.ukf.P.copy()
    missing = Observation(DT, np.full(3, np.nan), np.full(3, np.nan), np.full(3, np.nan), np.full(2, np.nan))
    estimate = estimator.update(missing, np.zeros(3))
    np.testing.assert_allclose(estimator.ukf.x, estimator.ukf.x_prior)
    assert estimate.swing_cov[0, 0] > P0[2, 2] and estimate.swing_cov[1, 1] > P0[6, 6]
    assert estimate.swing_rad[0] < 0.3  # the load swings back towards the vertical


def test_infinite_command_is_refused():
    estimator = UKFEstimator(HUMMINGBIRD, DT, NOISE)
    with pytest.raises(ValueError, match="command must be finite"):
        estimator.update(Observation(0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2)),
                         np.array([np.inf, 0.0, 0.0]))


def test_bad_sigma_point_option_is_a_config_error():
    with pytest.raises(ConfigError, match=r"\[estimator\] alpha must lie in \[0.0001, 1\], got 2.0"):
        make_estimator("ukf", {"alpha": 2.0})
