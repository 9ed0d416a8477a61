"""Kind "ekf": what the load-aware extended Kalman filter identifies, and how well.

The figures are judged on seeds 0-9; the filter's defaults were tuned on seeds 100-102 of
other cells (true cables 0.45 and 0.8 m, loads 0.03 and 0.07 kg; `EKFOptions`). Every
episode flies the headline's trajectories and sensor noise (slungload/studies/catalog/
headline.toml) with LQR, which never reads the identification, told the nominal 0.62 m
and 0.045 kg. The fast tests take a few seeds; ``-m slow`` runs all ten.
``python tests/test_estimation_ekf.py`` prints every figure on seeds 0-9.
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources

import numpy as np
import pytest

from slungload.closed_loop import ClosedLoop
from slungload.errors import ConfigError
from slungload.estimation import EKFEstimator, EKFOptions, make_estimator
from slungload.plant import Observation, SensorNoise
from slungload.plant.params import HUMMINGBIRD
from slungload.studies import load_scenario, shadow_episode
from slungload.studies.scenario import scenario_from_dict
from slungload.testing import check_estimator

HEADLINE = tomllib.loads(resources.files("slungload.studies").joinpath("catalog/headline.toml").read_text())
LINE, FIGURE8 = HEADLINE["sweep"][0]["values"]
TRAJECTORIES = {"line": LINE, "figure8": FIGURE8}
TRUE_CABLES_M = (0.4, 0.5, 0.75, 0.9)
NOMINAL_LOAD_KG = 0.045
SEEDS = tuple(range(10))
FAST_SEEDS = (0, 1)


def headline_scenario(trajectory: str, *, cable_m: float = 0.62, load_kg: float = NOMINAL_LOAD_KG, seed: int = 0,
                      duration_s: float = 6.0, events: tuple[dict, ...] = (), estimator: dict | None = None):
    """A headline cell flown by LQR with the ekf (told the nominal model), shortened."""
    base = HEADLINE["base"]
    table = {**base, "trajectory": TRAJECTORIES[trajectory], "duration_s": duration_s, "settle_s": 0.0, "seed": seed,
             "plant": {**base["plant"], "cable_length_m": cable_m, "load_mass_kg": load_kg},
             "controller": {"kind": "lqr"}, "estimator": estimator or {"kind": "ekf"}, "events": list(events)}
    return scenario_from_dict(table)


def identified(scenario) -> np.ndarray:
    """Per step: time (s), identified cable length (m) and load mass (kg)."""
    rows = []

    def record(k, observation, estimate, command, plant):
        rows.append((estimate.t_s, estimate.identified.cable_length_m, estimate.identified.load_mass_kg))

    loop = ClosedLoop(scenario.build_plant(), scenario.build_estimator(), scenario.build_controller(),
                      scenario.reference(), duration_s=scenario.duration_s, seed=scenario.seed, observers=[record])
    loop.reset()
    while not loop.done:
        loop.advance(loop.estimate())
    assert not loop.plant.diverged
    return np.array(rows)


def cable_error_at_5s(trajectory: str, cable_m: float, seed: int) -> float:
    """|identified - true| / true of the cable length 5 s after the start."""
    run = identified(headline_scenario(trajectory, cable_m=cable_m, seed=seed, duration_s=5.1))
    return abs(run[np.searchsorted(run[:, 0], 5.0 - 1e-9), 1] - cable_m) / cable_m


def reidentification_time_s(new_cable_m: float, seed: int, change_s: float = 3.0) -> float:
    """Time after a mid-flight cable change (0.62 m to `new_cable_m`, line) from which the
    identified length stays within 2 % of the new one (to 3.5 s after the change)."""
    run = identified(headline_scenario("line", seed=seed, duration_s=change_s + 3.5,
                                       events=({"t_s": change_s, "cable_length_m": new_cable_m},)))
    after = run[:, 0] >= change_s
    off = after & (np.abs(run[:, 1] - new_cable_m) > 0.02 * new_cable_m)
    return float(run[off, 0].max() + 0.02 - change_s) if off.any() else 0.0


def mass_error_after_10s(trajectory: str, load_kg: float, seed: int) -> float:
    """Largest |identified - true| / true of the load mass from 10 s to 11 s."""
    run = identified(headline_scenario(trajectory, load_kg=load_kg, seed=seed, duration_s=11.0))
    return float(np.max(np.abs(run[run[:, 0] >= 10.0, 2] - load_kg)) / load_kg)


def swing_rate_ratio(seed: int) -> float:
    """Finite difference's swing-rate rms error over the ekf's, shipped scenario `noise`
    (PD on the ekf, the finite difference watching the same observations), after settle."""
    scenario = load_scenario("noise").replace(estimator_kind="ekf")
    run = shadow_episode(scenario, scenario.build_estimator(), [make_estimator("finite-difference")], seed=seed)
    skip = round(scenario.settle_s / scenario.control_dt_s)
    ekf, finite_difference = run.errors
    return finite_difference.rate_rms_radps(skip) / ekf.rate_rms_radps(skip)


# -- contract and bad input -----------------------------------------------------------------

def test_the_ekf_keeps_the_estimator_contract_and_says_what_it_identifies():
    noise = SensorNoise(quad_position_std_m=0.002, load_position_std_m=0.002, swing_angle_std_rad=0.005)
    check_estimator(lambda: EKFEstimator(HUMMINGBIRD, 0.02, noise))
    assert EKFEstimator.identifies == ("cable_length_m", "load_mass_kg")
    assert EKFEstimator(options=EKFOptions(estimate_cable_length=False)).identifies == ("load_mass_kg",)


def test_identifying_the_cable_without_a_load_position_sensor_is_one_line_naming_both_tables():
    table = {"duration_s": 1.0, "trajectory": {"kind": "hover"}, "noise": {"load_position_sensor": False},
             "estimator": {"kind": "ekf"}}
    with pytest.raises(ConfigError, match=r"^\[estimator\] estimate_cable_length = true needs a load-position "
                                          r"sensor, got \[noise\] load_position_sensor = false$"):
        scenario_from_dict(table)
    with pytest.raises(ValueError, match="load_position_sensor = false"):
        EKFEstimator(noise=SensorNoise(load_position_sensor=False))
    table["estimator"] = {"kind": "ekf", "estimate_cable_length": False}
    assert scenario_from_dict(table).build_estimator().identifies == ("load_mass_kg",)


@pytest.mark.parametrize("key", ["cable_length_psd_m2ps", "vertical_force_bias_psd_N2ps", "force_bias_psd_N2ps"])
def test_a_negative_random_walk_intensity_is_refused_naming_key_and_value(key):
    with pytest.raises(ConfigError, match=rf"^\[estimator\] {key} must be >= 0, got -1e-06$"):
        scenario_from_dict({"duration_s": 1.0, "trajectory": {"kind": "hover"},
                            "estimator": {"kind": "ekf", key: -1e-6}})


def test_without_the_load_sensor_the_channel_reads_nan_and_the_ekf_keeps_the_told_cable():
    scenario = headline_scenario("line", cable_m=0.5, duration_s=2.0,
                                 estimator={"kind": "ekf", "estimate_cable_length": False})
    scenario = scenario.replace(noise=SensorNoise(quad_position_std_m=0.002, swing_angle_std_rad=0.005,
                                                  load_position_sensor=False))
    assert np.isnan(scenario.build_plant().reset(np.random.default_rng(0)).load_position_m).all()
    run = identified(scenario)
    assert np.all(run[:, 1] == 0.62)


def test_a_dropped_channel_only_predicts_and_the_next_reading_corrects():
    ekf = EKFEstimator(noise=SensorNoise(quad_position_std_m=0.002, load_position_std_m=0.002,
                                         swing_angle_std_rad=0.005))
    hanging = Observation(0.0, np.array([0.0, 0.0, 1.0]), np.zeros(3), np.array([0.0, 0.0, 0.45]), np.zeros(2))
    ekf.update(hanging, np.zeros(3))
    dropped = Observation(0.02, np.full(3, np.nan), np.zeros(3), np.full(3, np.nan), np.full(2, np.nan))
    before = ekf.ekf.P[10, 10]
    ekf.update(dropped, np.zeros(3))
    assert ekf.ekf.P[10, 10] > before
    estimate = ekf.update(dataclasses.replace(hanging, t_s=0.04), np.zeros(3))
    assert abs(estimate.identified.cable_length_m - 0.55) < 0.01


def test_with_force_biases_on_a_steady_wind_shows_as_a_downwind_force_of_the_vehicles_drag():
    scenario = scenario_from_dict({
        "duration_s": 10.0, "trajectory": {"kind": "hover", "position": [0.0, 0.0, 1.0]},
        "noise": HEADLINE["base"]["noise"], "wind": {"mean_mps": [1.0, 0.0, 0.0]}, "controller": {"kind": "lqr"},
        "estimator": {"kind": "ekf", "estimate_force_bias": True}})
    ekf = scenario.build_estimator()
    loop = ClosedLoop(scenario.build_plant(), ekf, scenario.build_controller(), scenario.reference(),
                      duration_s=scenario.duration_s, seed=0)
    loop.reset()
    while not loop.done:
        loop.advance(loop.estimate())
    drag_N = (scenario.plant.quad_drag_coeff_kgpm + scenario.plant.load_drag_coeff_kgpm) * 1.0 ** 2
    bias_x, bias_y = ekf.ekf.x[12:14, 0]
    assert abs(bias_x - drag_N) < 0.01 and abs(bias_y) < 0.01


# -- the trace --------------------------------------------------------------------------------

def test_the_trace_carries_the_identification_only_for_an_estimator_that_identifies():
    from slungload.studies import run_episode
    ekf = run_episode(headline_scenario("line", cable_m=0.5, duration_s=1.0))
    assert ekf.trace["est_cable_length_m"][-1] == pytest.approx(0.5, rel=0.02)
    assert np.all(ekf.trace["est_cable_length_var_m2"] > 0) and np.all(ekf.trace["est_load_mass_var_kg2"] > 0)
    kalman = run_episode(headline_scenario("line", duration_s=1.0, estimator={"kind": "kalman"}))
    assert not any(name.startswith(("est_cable", "est_load")) for name in kalman.trace)


# -- identification -------------------------------------------------------------------------

@pytest.mark.parametrize("trajectory", ["line", "figure8"])
@pytest.mark.parametrize("cable_m", TRUE_CABLES_M)
def test_the_cable_is_within_2_percent_5s_after_the_start(trajectory, cable_m):
    errors = [cable_error_at_5s(trajectory, cable_m, seed) for seed in FAST_SEEDS]
    assert max(errors) < 0.02, errors


@pytest.mark.slow
@pytest.mark.parametrize("trajectory", ["line", "figure8"])
@pytest.mark.parametrize("cable_m", TRUE_CABLES_M)
def test_the_cable_is_within_2_percent_5s_after_the_start_on_every_seed(trajectory, cable_m):
    errors = [cable_error_at_5s(trajectory, cable_m, seed) for seed in SEEDS]
    assert max(errors) < 0.02, errors


@pytest.mark.parametrize("new_cable_m", TRUE_CABLES_M)
def test_a_cable_changed_mid_flight_is_reidentified_within_3s(new_cable_m):
    assert reidentification_time_s(new_cable_m, seed=0) < 3.0


@pytest.mark.slow
@pytest.mark.parametrize("new_cable_m", TRUE_CABLES_M)
def test_a_cable_changed_mid_flight_is_reidentified_within_3s_on_every_seed(new_cable_m):
    times = [reidentification_time_s(new_cable_m, seed) for seed in SEEDS]
    assert max(times) < 3.0, times


@pytest.mark.parametrize("trajectory", ["line", "figure8"])
@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_the_load_mass_is_within_10_percent_after_10s(trajectory, factor):
    assert mass_error_after_10s(trajectory, factor * NOMINAL_LOAD_KG, seed=0) < 0.10


@pytest.mark.slow
@pytest.mark.parametrize("trajectory", ["line", "figure8"])
@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_the_load_mass_is_within_10_percent_after_10s_on_every_seed(trajectory, factor):
    errors = [mass_error_after_10s(trajectory, factor * NOMINAL_LOAD_KG, seed) for seed in SEEDS]
    assert max(errors) < 0.10, errors


def test_the_swing_rate_error_is_at_least_10x_below_the_finite_difference_on_the_noise_scenario():
    assert swing_rate_ratio(seed=0) >= 10.0


@pytest.mark.slow
def test_the_swing_rate_error_is_at_least_10x_below_the_finite_difference_on_every_seed():
    ratios = [swing_rate_ratio(seed) for seed in SEEDS]
    assert min(ratios) >= 10.0, ratios


if __name__ == "__main__":
    for name in TRAJECTORIES:
        for cable in TRUE_CABLES_M:
            errors = [cable_error_at_5s(name, cable, seed) for seed in SEEDS]
            print(f"cable at 5 s, {name}, true {cable} m: max {100 * max(errors):.3f} %, "
                  f"mean {100 * np.mean(errors):.3f} % over seeds 0-9")
    for cable in TRUE_CABLES_M:
        times = [reidentification_time_s(cable, seed) for seed in SEEDS]
        print(f"re-identification after 0.62 -> {cable} m (line): max {max(times):.2f} s over seeds 0-9")
    for name in TRAJECTORIES:
        for factor in (0.5, 2.0):
            errors = [mass_error_after_10s(name, factor * NOMINAL_LOAD_KG, seed) for seed in SEEDS]
            print(f"load mass 10-11 s, {name}, {factor}x: max {100 * max(errors):.2f} % over seeds 0-9")
    ratios = [swing_rate_ratio(seed) for seed in SEEDS]
    print(f"swing-rate rms error, finite difference / ekf, scenario noise: min {min(ratios):.1f}, "
          f"mean {np.mean(ratios):.1f} over seeds 0-9")
