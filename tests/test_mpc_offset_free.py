"""Offset-free MPC: detectable disturbance model, LQR agreement, constant disturbances and
cable-length mismatch removed (linear and nonlinear model)."""

import numpy as np
import pytest

from slungload.controllers import LQRController, LQROptions, MPCController, MPCOptions, make_controller
from slungload.controllers.mpc.actuator import identify_actuator
from slungload.controllers.mpc.prediction import detectability_rank
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.metrics import axis_errors
from slungload.plant import HUMMINGBIRD
from slungload.studies import Hover, load_scenario, run_episode

HEADLINE_NOISE = {"quad_position_std_m": 0.002, "load_position_std_m": 0.002, "swing_angle_std_rad": 0.005}
HOVER = {"trajectory": {"kind": "hover", "position": [0.0, 0.0, 1.0]}, "duration_s": 5.0, "settle_s": 3.0}


def _mpc(model, offset_free, **overrides):
    return {"controller.kind": "mpc", "controller.model": model, "controller.offset_free": offset_free, **overrides}


@pytest.mark.parametrize("actuator_model", ["none", "first_order", "second_order"])
def test_augmented_model_is_detectable_with_as_many_disturbances_as_measured_outputs(actuator_model):
    controller = MPCController(HUMMINGBIRD, 0.02, MPCOptions(offset_free=True, actuator_model=actuator_model))
    for axis in (controller.horizontal, controller.vertical):
        n_y, n_d = axis.Cd.shape
        assert n_d == n_y
        assert detectability_rank(axis) == axis.states + n_d


def test_first_action_with_zero_disturbance_estimate_equals_the_lqr_action():
    config = MPCOptions(LQROptions(max_accel_mps2=15.0), max_swing_deg=60.0, offset_free=True)
    mpc = MPCController(HUMMINGBIRD, 0.02, config)
    lqr = LQRController(HUMMINGBIRD, 0.02, config.lqr)
    rng = np.random.default_rng(7)
    for _ in range(5):
        estimate = Estimate(0.0, np.array([0.0, 0.0, 1.62]) + rng.normal(0, 0.1, 3), rng.normal(0, 0.2, 3),
                            np.zeros(3), np.zeros(3), rng.normal(0, 0.05, 2), rng.normal(0, 0.2, 2),
                            np.full((2, 2), np.nan))
        mpc.reset(rng)
        action = mpc.act(0.0, estimate, Hover())
        np.testing.assert_array_equal(mpc.disturbance, np.zeros(8))   # the first estimate starts the filters
        np.testing.assert_allclose(action, lqr.act(0.0, estimate, Hover()), rtol=0, atol=1e-6)


@pytest.mark.parametrize("model", ["linear", "nonlinear"])
@pytest.mark.parametrize("disturbance", [
    {"wind": {"mean_mps": [4.0, -3.0, 0.0]}},
    {"plant.load_mass_kg": 0.09, "plant.takeoff_mass_kg": 0.545},   # flight controller calibrated for 45 g
], ids=["constant_wind", "load_mass_error"])
def test_a_constant_disturbance_is_removed_within_3_s(model, disturbance):
    # Measured (hover at 1 m, no noise): load error below 5 mm from 1.6 s (wind 4, -3 m/s)
    # and 0.8 s (90 g load) on both models; plain MPC keeps 91 mm and 44 mm.
    result = run_episode(load_scenario("line", {**_mpc(model, True), **HOVER, **disturbance}))
    plain = run_episode(load_scenario("line", {**_mpc(model, False), **HOVER, **disturbance}))
    after = result.trace["t"] >= 3.0
    assert result.trace["err"][after].max() < 0.005
    assert plain.trace["err"][after].min() > 0.04
    assert result.metrics["solver_failures"] == 0


def _cable_errors(model, offset_free, cable_length_m, seeds, **overrides):
    xy, z = [], []
    for seed in range(seeds):
        scenario = load_scenario("line", {**_mpc(model, offset_free), "plant.cable_length_m": cable_length_m,
                                          "noise": HEADLINE_NOISE, "seed": seed, **overrides})
        result = run_episode(scenario)
        assert not result.metrics["diverged"]
        errors = axis_errors(result.trace, scenario.settle_s)
        xy.append(errors[0])
        z.append(abs(errors[1]))
    return float(np.mean(xy)), float(np.mean(z))


@pytest.mark.slow
@pytest.mark.parametrize("cable_length_m", [0.4, 0.9])
def test_cable_mismatch_leaves_at_most_5_mm_of_height_error_over_10_seeds(cable_length_m):
    # Measured (linear model, 10 seeds, after 15 s): z 0.34 mm at 0.4 m and 0.9 m (worst seed
    # 0.43; plain MPC 220 and 280 mm); xy 1.72 and 2.21 mm against plain 2.71 and 3.29 mm.
    xy, z = _cable_errors("linear", True, cable_length_m, 10)
    plain_xy, plain_z = _cable_errors("linear", False, cable_length_m, 10)
    assert z <= 0.005
    assert plain_z > 0.2
    assert xy <= 1.1 * plain_xy


@pytest.mark.slow
@pytest.mark.parametrize("cable_length_m", [0.4, 0.9])
def test_nonlinear_model_removes_the_cable_mismatch_offset_too(cable_length_m):
    # One seed, 20 s (settle 10 s): the NLP takes about 5 ms a step. Measured on the full
    # 40 s line, 2 seeds: z 0.34 mm at both cables (plain 197 and 303 mm); xy 1.64 and
    # 2.14 mm (plain 2.43 and 3.62 mm).
    short = {"duration_s": 20.0, "settle_s": 10.0}
    xy, z = _cable_errors("nonlinear", True, cable_length_m, 1, **short)
    plain_xy, _ = _cable_errors("nonlinear", False, cable_length_m, 1, **short)
    assert z <= 0.005
    assert xy <= 1.1 * plain_xy


def test_offset_free_options_are_validated_naming_the_key():
    for options, message in [
        ({"offset_free": "yes"}, r"\[controller\] offset_free"),
        ({"observer_position_std_m": -0.1}, r"\[controller\] observer_position_std_m must be positive, got -0.1"),
        ({"observer_offset_psd_m2ps": float("nan")},
         r"\[controller\] observer_offset_psd_m2ps must be a finite number, got nan"),
        ({"observer_disturbance_psd_m2ps5": 0.0}, r"\[controller\] observer_disturbance_psd_m2ps5 must be"),
    ]:
        with pytest.raises(ConfigError, match=message):
            make_controller("mpc", options)


def test_the_actuator_fit_and_the_observer_come_from_the_model_not_the_plant():
    def build(**o):
        return load_scenario("line", {**_mpc("linear", True, **{"controller.actuator_model": "second_order"}),
                                      **o}).build_controller()

    base, mismatched = build(), build(**{"plant.cable_length_m": 0.4, "plant.attitude_bandwidth_radps": 20.0})
    np.testing.assert_array_equal(base.observer.filters[0].F, mismatched.observer.filters[0].F)
    assert (base.horizontal.actuator is mismatched.horizontal.actuator
            is identify_actuator(HUMMINGBIRD, "second_order", 0))
