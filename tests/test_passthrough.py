"""`kind = "none"`: measurements pass through, rates by finite difference, missing readings held."""

from __future__ import annotations

import numpy as np
import pytest

from slungload.errors import ConfigError
from slungload.estimation import PassThroughEstimator, make_estimator
from slungload.plant import Observation


def obs(t: float, k: float, **missing: bool) -> Observation:
    """An observation whose readings are simple functions of `k`; `missing` names dropped channels."""
    values = {
        "quad_position_m": np.array([k, 2 * k, 1.6]),
        "quad_velocity_mps": np.array([1.0, 2.0, 0.0]) * k,
        "load_position_m": np.array([k, 2 * k, 1.0]),
        "swing_rad": np.array([0.01, -0.02]) * k,
    }
    for name in missing:
        values[name] = np.full(values[name].shape, np.nan)
    return Observation(t, **values)


def test_readings_pass_through_unchanged():
    estimator = PassThroughEstimator()
    estimate = estimator.update(obs(0.0, 3.0), np.zeros(3))
    np.testing.assert_array_equal(estimate.quad_position_m, [3.0, 6.0, 1.6])
    np.testing.assert_array_equal(estimate.load_position_m, [3.0, 6.0, 1.0])
    np.testing.assert_array_equal(estimate.swing_rad, [0.03, -0.06])
    assert estimate.t_s == 0.0


def test_rates_are_zero_at_the_first_reading_then_finite_differences():
    estimator = PassThroughEstimator()
    first = estimator.update(obs(0.0, 1.0), np.zeros(3))
    np.testing.assert_array_equal(first.load_velocity_mps, 0.0)
    second = estimator.update(obs(0.02, 1.5), np.zeros(3))
    np.testing.assert_allclose(second.load_velocity_mps, [0.5 / 0.02, 1.0 / 0.02, 0.0])
    np.testing.assert_allclose(second.swing_rate_radps, [0.005 / 0.02, -0.01 / 0.02])


def test_missing_channel_holds_its_last_reading_and_rate():
    estimator = PassThroughEstimator()
    estimator.update(obs(0.0, 1.0), np.zeros(3))
    before = estimator.update(obs(0.02, 2.0), np.zeros(3))
    held = estimator.update(obs(0.04, 3.0, swing_rad=True), np.zeros(3))
    np.testing.assert_array_equal(held.swing_rad, before.swing_rad)
    np.testing.assert_array_equal(held.swing_rate_radps, before.swing_rate_radps)
    np.testing.assert_array_equal(held.quad_position_m, [3.0, 6.0, 1.6])  # other channels go on


def test_rate_after_a_gap_spans_the_time_since_the_last_valid_reading():
    estimator = PassThroughEstimator()
    estimator.update(obs(0.0, 1.0), np.zeros(3))
    estimator.update(obs(0.02, 2.0, load_position_m=True), np.zeros(3))
    after = estimator.update(obs(0.04, 3.0), np.zeros(3))
    np.testing.assert_allclose(after.load_velocity_mps, [2.0 / 0.04, 4.0 / 0.04, 0.0])


def test_swing_covariance_is_unknown():
    estimate = PassThroughEstimator().update(obs(0.0, 1.0), np.zeros(3))
    assert estimate.swing_cov.shape == (2, 2) and np.all(np.isnan(estimate.swing_cov))


def test_reset_forgets_the_last_readings():
    estimator = PassThroughEstimator()
    estimator.update(obs(0.0, 1.0), np.zeros(3))
    estimator.reset(np.random.default_rng(0))
    with pytest.raises(ValueError, match="no earlier reading"):
        estimator.update(obs(0.02, 2.0, swing_rad=True), np.zeros(3))


def test_first_reading_missing_is_refused():
    with pytest.raises(ValueError, match=r"observation.quad_position_m is missing"):
        PassThroughEstimator().update(obs(0.0, 1.0, quad_position_m=True), np.zeros(3))


def test_kind_none_takes_no_options():
    assert isinstance(make_estimator("none"), PassThroughEstimator)
    with pytest.raises(ConfigError, match="takes no options"):
        make_estimator("none", {"alpha": 0.5})
