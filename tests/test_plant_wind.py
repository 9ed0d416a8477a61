"""Wind: quadratic drag pushes vehicle and load downwind; gusts are a seeded Gauss-Markov process."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slungload.controllers import PDController
from slungload.estimation import PassThroughEstimator
from slungload.plant import HUMMINGBIRD, Plant, WindModel, WindParams
from slungload.studies import Hover

HOVER = (0.0, 0.0, 1.0)


def hover_under_pd(wind: WindParams, seconds: float, seed: int = 0) -> Plant:
    """The plant after `seconds` of PD holding the load at `HOVER` in `wind`."""
    reference = Hover(position=HOVER)
    plant = Plant(HUMMINGBIRD, wind=wind, initial_load_position_m=HOVER)
    estimator, controller = PassThroughEstimator(), PDController(HUMMINGBIRD, 0.02)
    observation = plant.reset(np.random.default_rng(seed))
    estimator.reset(np.random.default_rng(0))
    controller.reset(np.random.default_rng(seed))
    command = np.zeros(3)
    for _ in range(round(seconds / plant.control_dt_s)):
        command = controller.act(plant.t, estimator.update(observation, command), reference)
        observation = plant.step(command)
    return plant


WIND_MPS = 5.0


@pytest.fixture(scope="module")
def steady_in_wind() -> Plant:
    # The swing is damped only by the load's drag: after 30 s its oscillation about the
    # steady angle is below 2 % of that angle.
    return hover_under_pd(WindParams(mean_mps=(WIND_MPS, 0.0, 0.0)), 30.0)


def test_steady_wind_pushes_the_vehicle_downwind_by_drag_over_pd_stiffness(steady_in_wind):
    # At rest in the wind, the PD command balances the drag: m_v K_p dx = c_Q w^2 + c_L w^2
    # (the whole drag acts on the vehicle through the cable), so dx = 0.215 m here.
    p = HUMMINGBIRD
    drag_N = (p.quad_drag_coeff_kgpm + p.load_drag_coeff_kgpm) * WIND_MPS**2
    expected_m = drag_N / (p.vehicle_mass_kg * PDController(p, 0.02).options.kp_xy)
    offset = steady_in_wind.quad_position_m[0] - HOVER[0]
    assert offset == pytest.approx(expected_m, rel=0.05)
    assert abs(steady_in_wind.quad_position_m[1]) < 1e-3 * expected_m


def test_steady_wind_swings_the_load_downwind_by_its_drag_over_weight(steady_in_wind):
    p = HUMMINGBIRD
    expected_rad = math.atan(p.load_drag_coeff_kgpm * WIND_MPS**2 / (p.load_mass_kg * p.gravity_mps2))
    assert steady_in_wind.swing_rad[0] == pytest.approx(expected_rad, rel=0.05)
    assert steady_in_wind.load_position_m[0] > HOVER[0]


def test_wind_direction_sets_the_push_direction():
    plant = hover_under_pd(WindParams(mean_mps=(0.0, -WIND_MPS, 0.0)), 3.0)
    assert plant.quad_position_m[1] < -0.1
    assert plant.swing_rad[1] < 0.0
    assert abs(plant.quad_position_m[0]) < 1e-3


def test_no_wind_no_drift():
    plant = hover_under_pd(WindParams(), 3.0)
    np.testing.assert_allclose(plant.load_position_m, HOVER, atol=1e-9)


GUSTY = WindParams(mean_mps=(1.0, 0.0, 0.0), gust_std_mps=1.5, gust_time_constant_s=1.0)


def test_gusts_are_deterministic_per_seed():
    a = hover_under_pd(GUSTY, 1.0, seed=4).true_state
    b = hover_under_pd(GUSTY, 1.0, seed=4).true_state
    np.testing.assert_array_equal(a, b)


def test_gusts_differ_between_seeds():
    a = hover_under_pd(GUSTY, 1.0, seed=4).true_state
    b = hover_under_pd(GUSTY, 1.0, seed=5).true_state
    assert np.max(np.abs(a[0:3] - b[0:3])) > 1e-4


def gust_samples(params: WindParams, dt_s: float, n: int, seed: int) -> np.ndarray:
    model = WindModel(params, dt_s)
    first = model.reset(np.random.default_rng(seed))
    return np.array([first] + [model.advance() for _ in range(n - 1)]) - np.asarray(params.mean_mps)


def test_gust_std_is_the_configured_stationary_std():
    # dt = 2 tau: consecutive samples correlate by exp(-2) = 0.14, so 20,000 samples pin the std
    # to about 0.6 % (1 sigma); the bound is 3 %.
    params = WindParams(gust_std_mps=0.8, gust_time_constant_s=0.5)
    gusts = gust_samples(params, 1.0, 20_000, seed=1)
    np.testing.assert_allclose(gusts.std(axis=0), 0.8, rtol=0.03)
    np.testing.assert_allclose(gusts.mean(axis=0), 0.0, atol=0.03)


def test_gust_correlation_over_one_step_is_exp_of_minus_dt_over_tau():
    params = WindParams(gust_std_mps=1.0, gust_time_constant_s=0.1)
    gusts = gust_samples(params, 0.02, 50_000, seed=2)[:, 0]
    lag1 = np.corrcoef(gusts[:-1], gusts[1:])[0, 1]
    assert lag1 == pytest.approx(math.exp(-0.2), abs=0.01)


def test_gust_free_wind_is_the_mean():
    gusts = gust_samples(WindParams(mean_mps=(2.0, 1.0, 0.0)), 0.02, 10, seed=0)
    np.testing.assert_array_equal(gusts, 0.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"mean_mps": (1.0, 2.0)}, r"WindParams.mean_mps must be a list of 3 numbers, got \(1.0, 2.0\)"),
    ({"gust_std_mps": -0.1}, "gust_std_mps must be >= 0"),
    ({"gust_time_constant_s": 0.0}, "gust_time_constant_s must be positive"),
    ({"mean_mps": (0.0, float("nan"), 0.0)}, "WindParams.mean_mps must be a list of 3 finite numbers"),
])
def test_bad_wind_is_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        WindParams(**kwargs)


class _ConstantWind:
    """A user's own wind model: a constant world-frame wind (m/s)."""

    def __init__(self, wind_mps: tuple[float, float, float]) -> None:
        self.wind_mps = np.array(wind_mps)

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        return self.wind_mps.copy()

    def advance(self) -> np.ndarray:
        return self.wind_mps.copy()


def test_a_wind_model_of_ones_own_acts_like_the_built_in_one_with_the_same_wind():
    def load_after(plant: Plant) -> np.ndarray:
        plant.reset(np.random.default_rng(0))
        for _ in range(50):
            plant.step(np.zeros(3))
        return plant.load_position_m

    built_in = Plant(HUMMINGBIRD, wind=WindParams(mean_mps=(3.0, 0.0, 0.0)), initial_load_position_m=HOVER)
    own = Plant(HUMMINGBIRD, wind_model=_ConstantWind((3.0, 0.0, 0.0)), initial_load_position_m=HOVER)
    np.testing.assert_array_equal(load_after(own), load_after(built_in))


def test_a_plant_refuses_both_wind_and_a_wind_model():
    with pytest.raises(ValueError, match="wind or wind_model, not both"):
        Plant(HUMMINGBIRD, wind=WindParams(), wind_model=_ConstantWind((0.0, 0.0, 0.0)))
