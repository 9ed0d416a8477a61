"""Dryden turbulence (``[wind] model = "dryden"``): the gusts have the MIL-F-8785C spectra, are
stationary from the first step and repeat per seed; the low-altitude defaults are the standard's."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
from scipy.signal import welch

from slungload import compiled_loop
from slungload.cli import main
from slungload.errors import ConfigError
from slungload.estimation import PassThroughEstimator
from slungload.plant import HUMMINGBIRD, Plant, WindModel, WindParams
from slungload.plant.disturbances import DRYDEN_LIGHT, DRYDEN_MODERATE
from slungload.plant.dryden import (
    DRYDEN_ALTITUDE_M,
    LOW_ALTITUDE_WIND_20FT_MPS,
    DrydenFilter,
    dryden_low_altitude,
    dryden_psd,
)
from slungload.studies import load_scenario, run_episode

DT_S = 0.02
# Correlation times L / V of 0.5, 0.4 and 0.2 s: a Welch segment of 20 s spans 40 of them.
SHORT = WindParams(model="dryden", dryden_sigma_mps=(1.2, 0.9, 0.6), dryden_scale_m=(5.0, 4.0, 2.0),
                   dryden_airspeed_mps=10.0)


def gusts(params: WindParams, steps: int, seed: int) -> np.ndarray:
    """The gust of each control step, (steps, 3) m/s, as the plant gets it."""
    model = WindModel(params, DT_S)
    mean = np.asarray(params.mean_mps)
    rows = [model.reset(np.random.default_rng(seed)) - mean]
    rows += [model.advance() - mean for _ in range(steps - 1)]
    return np.array(rows)


def welch_against_dryden(params: WindParams, samples: np.ndarray, nperseg: int,
                         frequencies_hz: tuple[float, ...]) -> np.ndarray:
    """Welch's PSD over the analytic Dryden PSD - 1, per component (rows u, v, w) at each frequency,
    both averaged over the bins within 10 % of it."""
    f, psd = welch(samples, fs=1.0 / DT_S, nperseg=nperseg, axis=0)
    errors = np.zeros((3, len(frequencies_hz)))
    for axis, component in enumerate("uvw"):
        for j, f0 in enumerate(frequencies_hz):
            band = (f >= f0 / 1.1) & (f <= f0 * 1.1)
            assert band.any()
            analytic = dryden_psd(component, f[band], params.dryden_sigma_mps[axis], params.dryden_scale_m[axis],
                                  params.dryden_airspeed_mps)
            errors[axis, j] = psd[band, axis].mean() / analytic.mean() - 1.0
    return errors


def test_the_gusts_welch_psd_matches_the_dryden_psd_within_15_percent_at_three_frequencies():
    # 4000 s at 50 Hz; the frequencies span below, at and above each corner 1 / (2 pi tau).
    errors = welch_against_dryden(SHORT, gusts(SHORT, 200_000, seed=0), 1024, (0.2, 1.0, 4.0))
    assert np.all(np.abs(errors) < 0.15), errors


@pytest.mark.slow
def test_the_light_preset_matches_the_dryden_psd_within_15_percent_at_three_frequencies():
    # Correlation times 4.6 s (u, v) and 0.61 s (w): segments of 164 s, 2.6e6 steps.
    errors = welch_against_dryden(DRYDEN_LIGHT, gusts(DRYDEN_LIGHT, 1_300_000, seed=1), 8192, (0.05, 0.3, 2.0))
    assert np.all(np.abs(errors) < 0.15), errors


@pytest.mark.parametrize("params", [SHORT, DRYDEN_LIGHT, DRYDEN_MODERATE], ids=["short", "light", "moderate"])
def test_the_stationary_law_drawn_at_reset_has_each_components_intensity_as_its_std(params):
    # Exact discretisation: the sampled gust keeps the continuous model's variance sigma^2.
    dryden = WindModel(params, DT_S).dryden
    assert dryden is not None
    covariance = dryden.output @ dryden.stationary_gain @ dryden.stationary_gain.T @ dryden.output.T
    np.testing.assert_allclose(np.sqrt(np.diag(covariance)), params.dryden_sigma_mps, rtol=1e-9)
    # ...and it is stationary: one step maps it to itself.
    state_covariance = dryden.stationary_gain @ dryden.stationary_gain.T
    stepped = dryden.transition @ state_covariance @ dryden.transition.T + dryden.noise_gain @ dryden.noise_gain.T
    np.testing.assert_allclose(stepped, state_covariance, rtol=1e-9, atol=1e-12)


def test_the_gust_std_over_many_independent_starts_is_the_intensity():
    model = WindModel(SHORT, DT_S)
    starts = np.array([model.reset(np.random.default_rng(seed)) for seed in range(4000)])
    np.testing.assert_allclose(starts.std(axis=0), SHORT.dryden_sigma_mps, rtol=0.05)


def test_the_longitudinal_component_is_a_first_order_gauss_markov_process_of_time_constant_l_over_v():
    dryden = DrydenFilter((1.3, 1.0, 1.0), (6.0, 2.0, 2.0), 4.0, DT_S)
    phi = math.exp(-DT_S * 4.0 / 6.0)
    assert dryden.transition[0, 0] == pytest.approx(phi, rel=1e-12)
    assert dryden.noise_gain[0, 0] == pytest.approx(1.3 * math.sqrt(1.0 - phi**2), rel=1e-12)
    np.testing.assert_array_equal(dryden.output[0], [1.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("component", ["u", "v", "w"])
def test_the_analytic_psd_integrates_to_the_intensity_squared(component):
    total, _ = scipy.integrate.quad(lambda f: float(dryden_psd(component, f, 0.7, 3.0, 5.0)), 0.0, np.inf, limit=200)
    assert total == pytest.approx(0.49, rel=1e-6)


def test_seeded_runs_repeat_to_the_bit_and_seeds_differ():
    def flight(seed: int) -> tuple[np.ndarray, np.ndarray]:
        plant = Plant(HUMMINGBIRD, wind=DRYDEN_MODERATE, initial_load_position_m=(0.0, 0.0, 1.0))
        plant.reset(np.random.default_rng(seed))
        states, winds = [], []
        for _ in range(100):
            plant.step(np.zeros(3))
            states.append(plant.get_state())
            winds.append(plant.wind_mps)
        return np.array(states), np.array(winds)

    (s1, w1), (s2, w2), (s3, w3) = flight(7), flight(7), flight(8)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(w1, w2)
    assert not np.array_equal(w1, w3) and not np.array_equal(s1, s3)


def test_the_filter_state_is_the_wind_models_state():
    model = WindModel(SHORT, DT_S)
    assert model.state_names == DrydenFilter.STATE_NAMES and len(model.state_names) == 5
    model.reset(np.random.default_rng(2))
    for _ in range(10):
        model.advance()
    saved, rng_state = model.get_state(), model.rng.bit_generator.state
    ahead = [model.advance() for _ in range(5)]
    model.set_state(saved)
    model.rng.bit_generator.state = rng_state
    np.testing.assert_array_equal([model.advance() for _ in range(5)], ahead)
    model.set_state(np.zeros(5))
    np.testing.assert_array_equal(model.wind_mps, SHORT.mean_mps)
    with pytest.raises(ValueError, match=r"the wind's state is dryden_u_mps, .* got shape \(3,\)"):
        model.set_state(np.zeros(3))


def test_the_mean_wind_adds_to_the_dryden_gust():
    with_mean = WindParams(model="dryden", mean_mps=(2.0, -1.0, 0.0))
    np.testing.assert_allclose(gusts(with_mean, 50, 3), gusts(DRYDEN_LIGHT, 50, 3), rtol=0, atol=1e-15)
    model = WindModel(with_mean, DT_S)
    model.reset(np.random.default_rng(0))
    model.set_state(np.zeros(5))
    np.testing.assert_array_equal(model.wind_mps, [2.0, -1.0, 0.0])


def test_the_low_altitude_defaults_are_mil_f_8785c_at_10_ft_with_light_intensity():
    sigma, scale = dryden_low_altitude(DRYDEN_ALTITUDE_M, LOW_ALTITUDE_WIND_20FT_MPS["light"])
    assert DRYDEN_LIGHT.dryden_sigma_mps == sigma and DRYDEN_LIGHT.dryden_scale_m == scale
    assert math.isclose(DRYDEN_ALTITUDE_M, 3.048)
    assert LOW_ALTITUDE_WIND_20FT_MPS["light"] == pytest.approx(15 * 0.514444, rel=1e-5)  # 15 kt
    assert sigma[2] == pytest.approx(0.1 * LOW_ALTITUDE_WIND_20FT_MPS["light"])           # sigma_w = 0.1 W_20
    assert sigma[0] == sigma[1] == pytest.approx(1.515, abs=1e-3)
    assert scale[0] == scale[1] == pytest.approx(23.05, abs=0.01) and scale[2] == pytest.approx(3.048)
    np.testing.assert_allclose(DRYDEN_MODERATE.dryden_sigma_mps, 2.0 * np.array(sigma), rtol=1e-12)
    assert DRYDEN_MODERATE.dryden_scale_m == scale
    assert WindParams().model == "gauss_markov"


def test_the_scale_lengths_at_50_m_are_the_textbook_low_altitude_table():
    # Beard and McLain, "Small Unmanned Aircraft" (2012), table 4.1: L_u = L_v = 200 m, L_w = 50 m at 50 m.
    _, scale = dryden_low_altitude(50.0, 7.0)
    np.testing.assert_allclose(scale, (200.0, 200.0, 50.0), rtol=0.02)
    with pytest.raises(ValueError, match=r"below 1000 ft \(304.8 m\), got altitude_m = 400.0$"):
        dryden_low_altitude(400.0, 7.0)


def test_the_compiled_loop_declines_dryden_and_an_episode_flies_in_it():
    estimator = PassThroughEstimator()
    assert compiled_loop.applies(Plant(wind=WindParams(gust_std_mps=0.5)), estimator, ())
    assert not compiled_loop.applies(Plant(wind=DRYDEN_LIGHT), estimator, ())
    scenario = load_scenario("line", {"duration_s": 2.0, "settle_s": 0.0})
    calm = run_episode(scenario)
    turbulent = run_episode(scenario.replace(wind=DRYDEN_MODERATE))
    again = run_episode(scenario.replace(wind=DRYDEN_MODERATE))
    assert turbulent.metrics["rms_error_m"] != calm.metrics["rms_error_m"]
    for column, values in turbulent.trace.items():
        np.testing.assert_array_equal(values, again.trace[column])


def test_a_scenario_reads_the_dryden_keys_and_writes_them_back():
    scenario = load_scenario("line", {"wind.model": "dryden", "wind.dryden_scale_m": [30.0, 30.0, 4.0],
                                      "wind.dryden_airspeed_mps": 3.0})
    assert scenario.wind == WindParams(model="dryden", dryden_scale_m=(30.0, 30.0, 4.0), dryden_airspeed_mps=3.0)
    table = scenario.to_dict()["wind"]
    assert table["model"] == "dryden" and table["dryden_scale_m"] == [30.0, 30.0, 4.0]


def test_a_scale_length_of_zero_is_one_line():
    with pytest.raises(ConfigError) as info:
        load_scenario("line", {"wind.model": "dryden", "wind.dryden_scale_m": [23.0, 0.0, 3.0]})
    assert str(info.value) == "[wind] dryden_scale_m must be positive, got [23.0, 0.0, 3.0]"
    with pytest.raises(ValueError, match=r"^WindParams.dryden_scale_m must be positive, got \(23.0, 0.0, 3.0\)$"):
        WindParams(model="dryden", dryden_scale_m=(23.0, 0.0, 3.0))
    with pytest.raises(ValueError, match=r"^the Dryden filter's scale_m must be positive, got \(0.0, 1.0, 1.0\)$"):
        DrydenFilter((1.0, 1.0, 1.0), (0.0, 1.0, 1.0), 5.0, DT_S)


def test_a_scale_length_of_zero_on_the_command_line_exits_2_with_one_line(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('duration_s = 1.0\n[trajectory]\nkind = "hover"\n'
                    '[wind]\nmodel = "dryden"\ndryden_scale_m = [23.0, 23.0, 0.0]\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    message = "slungload: error: [wind] dryden_scale_m must be positive, got [23.0, 23.0, 0.0]"
    assert capsys.readouterr().err == message + "\n"
    assert not (tmp_path / "out").exists()
