"""The shipped estimation scenarios: noise-level pairs with and without the filter."""

from __future__ import annotations

import pytest

from slungload.studies import load_scenario, run_episode

LEVELS = ("low", "mid", "high")


@pytest.mark.parametrize("level", LEVELS)
def test_each_noise_level_is_a_pair_that_differs_only_in_the_estimator(level):
    filtered, raw = load_scenario(f"noise_{level}"), load_scenario(f"noise_{level}_nofilter")
    assert (filtered.estimator_kind, raw.estimator_kind) == ("kalman", "none")
    assert raw.replace(name=filtered.name, estimator_kind="kalman") == filtered


def test_noise_levels_increase():
    noises = [load_scenario(f"noise_{level}").noise for level in LEVELS]
    for field in ("quad_position_std_m", "quad_velocity_std_mps", "swing_angle_std_rad"):
        values = [getattr(n, field) for n in noises]
        assert values == sorted(values) and values[0] < values[-1]


def test_the_filter_lowers_pd_tracking_error_at_high_noise():
    # Measured after settling: 29.6 mm with the filter, 43.4 mm without (PD, seed 0).
    with_filter = run_episode(load_scenario("noise_high")).metrics["rms_error_after_settle_m"]
    without = run_episode(load_scenario("noise_high_nofilter")).metrics["rms_error_after_settle_m"]
    assert with_filter < 0.8 * without


def test_noise_scenario_has_the_issue_noise_levels():
    noise = load_scenario("noise").noise
    assert (noise.swing_angle_std_rad, noise.quad_position_std_m, noise.load_position_std_m) == (0.02, 0.01, 0.01)
