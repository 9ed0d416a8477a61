"""Sensors: seeded noise of the configured size, latency in whole control steps, dropouts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slungload.plant import HUMMINGBIRD, Observation, Plant, SensorNoise, Sensors

CHANNELS = ("quad_position_m", "quad_velocity_mps", "load_position_m", "swing_rad")
STD_FIELDS = ("quad_position_std_m", "quad_velocity_std_mps", "load_position_std_m", "swing_angle_std_rad")


def truth_at(k: int) -> tuple[np.ndarray, ...]:
    """Distinct, step-dependent true readings (quad pos, quad vel, load pos, swing)."""
    s = float(k)
    return (np.array([s, 0.5 * s, 1.0]), np.array([0.1, -s, 2.0]), np.array([s, 0.5 * s, 0.38]),
            np.array([0.01 * s, -0.02 * s]))


def observe(noise: SensorNoise, seed: int, n: int) -> list:
    sensors = Sensors(noise)
    obs = [sensors.reset(np.random.default_rng(seed), truth_at(0))]
    obs += [sensors.measure(0.02 * k, truth_at(k)) for k in range(1, n)]
    return obs


def stacked(observations: list, channel: str) -> np.ndarray:
    return np.array([getattr(o, channel) for o in observations])


NOISY = SensorNoise(quad_position_std_m=0.01, quad_velocity_std_mps=0.05, load_position_std_m=0.02,
                    swing_angle_std_rad=0.03, latency_steps=2, dropout_prob=0.1)


def test_same_seed_gives_identical_observations():
    a, b = observe(NOISY, 5, 200), observe(NOISY, 5, 200)
    for channel in CHANNELS:
        np.testing.assert_array_equal(stacked(a, channel), stacked(b, channel))


def test_different_seeds_give_different_noise():
    a, b = observe(NOISY, 5, 50), observe(NOISY, 6, 50)
    assert not np.allclose(np.nan_to_num(stacked(a, "quad_position_m")), np.nan_to_num(stacked(b, "quad_position_m")))


def test_plant_observations_are_deterministic_per_seed():
    def run(seed: int) -> np.ndarray:
        plant = Plant(HUMMINGBIRD, noise=NOISY, initial_load_position_m=(0.0, 0.0, 1.0))
        obs = [plant.reset(np.random.default_rng(seed))]
        obs += [plant.step(np.array([0.3, -0.2, 0.1])) for _ in range(30)]
        return np.concatenate([stacked(obs, c) for c in CHANNELS], axis=1)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(np.nan_to_num(run(3)), np.nan_to_num(run(4)))


@pytest.mark.parametrize("channel, std_field", list(zip(CHANNELS, STD_FIELDS, strict=True)))
def test_noise_std_matches_configured_value(channel, std_field):
    std = 0.04
    noise = SensorNoise(**{std_field: std})
    n = 4000
    obs = observe(noise, 1, n)
    errors = stacked(obs, channel) - np.array([truth_at(k)[CHANNELS.index(channel)] for k in range(n)])
    samples = errors.size
    # The sample std of N Gaussian draws has a relative spread of 1/sqrt(2N) (0.6% here);
    # 4% is more than 6 of those.
    assert np.std(errors) == pytest.approx(std, rel=0.04)
    assert abs(np.mean(errors)) < 5 * std / math.sqrt(samples)
    for other_channel, other_field in zip(CHANNELS, STD_FIELDS, strict=True):
        if other_field != std_field:
            np.testing.assert_array_equal(
                stacked(obs, other_channel), [truth_at(k)[CHANNELS.index(other_channel)] for k in range(n)])


@pytest.mark.parametrize("latency", [1, 3])
def test_latency_delays_readings_by_whole_control_steps(latency):
    obs = observe(SensorNoise(latency_steps=latency), 0, 20)
    for k, o in enumerate(obs):
        delayed = truth_at(max(k - latency, 0))
        for channel, expected in zip(CHANNELS, delayed, strict=True):
            np.testing.assert_array_equal(getattr(o, channel), expected)


def test_observation_time_is_the_measurement_time_not_the_delayed_time():
    obs = observe(SensorNoise(latency_steps=3), 0, 10)
    assert [o.t_s for o in obs] == pytest.approx([0.02 * k for k in range(10)])


def test_dropout_fraction_matches_probability_and_drops_whole_channels():
    p, n = 0.25, 4000
    obs = observe(SensorNoise(dropout_prob=p, quad_position_std_m=0.01), 2, n)[1:]
    for channel in CHANNELS:
        values = stacked(obs, channel)
        missing_any, missing_all = np.isnan(values).any(axis=1), np.isnan(values).all(axis=1)
        np.testing.assert_array_equal(missing_any, missing_all)
        # Binomial std of the fraction: sqrt(p (1 - p) / n) = 0.0068; 5 of those.
        assert missing_all.mean() == pytest.approx(p, abs=5 * math.sqrt(p * (1 - p) / len(obs)))


def test_channels_drop_out_independently():
    obs = observe(SensorNoise(dropout_prob=0.5), 4, 400)[1:]
    dropped = np.array([[np.isnan(getattr(o, c)).all() for c in CHANNELS] for o in obs])
    assert not np.all(dropped == dropped[:, :1])


@pytest.mark.parametrize("seed", range(20))
def test_first_observation_is_never_dropped(seed):
    plant = Plant(HUMMINGBIRD, noise=SensorNoise(dropout_prob=0.99, latency_steps=2))
    first = plant.reset(np.random.default_rng(seed))
    for channel in CHANNELS:
        assert np.all(np.isfinite(getattr(first, channel)))


def test_zero_noise_reports_the_truth():
    obs = observe(SensorNoise(), 0, 5)
    for k, o in enumerate(obs):
        for channel, expected in zip(CHANNELS, truth_at(k), strict=True):
            np.testing.assert_array_equal(getattr(o, channel), expected)


@pytest.mark.parametrize("field, value", [
    ("quad_position_std_m", -0.1), ("swing_angle_std_rad", math.nan), ("dropout_prob", 1.0),
    ("dropout_prob", -0.1), ("latency_steps", -1), ("latency_steps", 1.5), ("load_position_std_m", "a"),
])
def test_sensor_noise_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        SensorNoise(**{field: value})


class _Biased:
    """A user's own sensors: exact readings except a fixed load-position bias (m)."""

    def __init__(self, bias_m: float) -> None:
        self.bias_m = bias_m

    def reset(self, rng, truth):
        return self.measure(0.0, truth)

    def measure(self, t_s, truth):
        quad_p, quad_v, load_p, swing = (np.array(v, dtype=float) for v in truth)
        return Observation(t_s, quad_p, quad_v, load_p + self.bias_m, swing)


def test_a_plant_reports_through_sensors_of_ones_own():
    plant = Plant(HUMMINGBIRD, sensors=_Biased(0.1), initial_load_position_m=(0.0, 0.0, 1.0))
    observation = plant.reset(np.random.default_rng(0))
    np.testing.assert_allclose(observation.load_position_m, plant.load_position_m + 0.1)
    observation = plant.step(np.zeros(3))
    np.testing.assert_allclose(observation.load_position_m, plant.load_position_m + 0.1)


def test_a_plant_refuses_both_noise_and_sensors():
    with pytest.raises(ValueError, match="noise or sensors, not both"):
        Plant(HUMMINGBIRD, noise=SensorNoise(), sensors=_Biased(0.0))
