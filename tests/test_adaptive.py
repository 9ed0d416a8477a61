"""Adaptive (certainty-equivalence) `lqr`, `lqi`, `mpc` and `geometric`: the option, its
refusals, and what the identified model buys on the headline's line and figure eight.

The identification comes from `slungload.testing.OracleIdentifier` (the true plant's cable
and load mass), so these tests measure the controllers, not a filter.
"""

from __future__ import annotations

import copy
import tomllib
from importlib import resources

import numpy as np
import pytest

from slungload.cli import main
from slungload.controllers import CONTROLLERS, ControllerContext
from slungload.controllers.adaptation import AdaptationOptions, ModelAdapter, wants_identification
from slungload.errors import ConfigError
from slungload.estimate import Estimate, IdentifiedModel
from slungload.estimation import ESTIMATORS, EstimatorContext, PassThroughEstimator
from slungload.interop import as_iosystem
from slungload.plant import HUMMINGBIRD
from slungload.studies import run_episode, scenario_from_dict
from slungload.testing import OracleIdentifier, check_controller

ADAPTIVE_KINDS = ("lqr", "lqi", "mpc", "geometric")
HEADLINE = tomllib.loads((resources.files("slungload.studies") / "catalog" / "headline.toml").read_text())
LINE, FIGURE8 = HEADLINE["sweep"][0]["values"]
TOLD_CABLE_M = 0.62


def headline_scenario(trajectory, cable_m, mass_kg=0.045, kind="lqr", options=None, oracle=False, seed=0,
                      estimator="none"):
    """The headline study's base with one trajectory and true plant; `oracle`: told the truth."""
    data = copy.deepcopy(HEADLINE["base"])
    data["estimator"] = {"kind": estimator}
    data["trajectory"] = copy.deepcopy(trajectory)
    data["plant"] = dict(data.get("plant", {}), cable_length_m=cable_m, load_mass_kg=mass_kg)
    data["controller"] = {"kind": kind, **(options or {})}
    data["seed"] = seed
    if oracle:
        data["model"] = dict(data["plant"])
    return scenario_from_dict(data)


def adaptive_controller(kind, scenario, **options):
    factory = CONTROLLERS.factory(kind)
    built = factory.options_from_table({"adaptive": True, **options})
    return factory.build(built, ControllerContext(scenario.model, scenario.control_dt_s))


def oracle_identifier(scenario, inner="none"):
    """The oracle identifier around `inner`, which is told the true cable and load (a
    Kalman filter told the nominal cable rebuilds the load at the wrong height)."""
    truth = scenario.plant
    told = scenario.model.replace(cable_length_m=truth.cable_length_m, load_mass_kg=truth.load_mass_kg)
    return OracleIdentifier(ESTIMATORS.make(inner, {}, EstimatorContext(told, scenario.control_dt_s, scenario.noise)),
                            truth)


def fly_adaptive(kind, trajectory, cable_m, mass_kg=0.045, inner="none", seed=0):
    scenario = headline_scenario(trajectory, cable_m, mass_kg, seed=seed)
    return run_episode(scenario, controller=adaptive_controller(kind, scenario),
                       estimator=oracle_identifier(scenario, inner)).metrics


def fly_plain(kind, trajectory, cable_m, mass_kg=0.045, estimator="none", oracle=False, seed=0):
    return run_episode(headline_scenario(trajectory, cable_m, mass_kg, kind, oracle=oracle, seed=seed,
                                         estimator=estimator), seed=seed).metrics


# -- the option and its refusals ------------------------------------------------------------
@pytest.mark.parametrize("kind", ADAPTIVE_KINDS)
@pytest.mark.parametrize("estimator", ["none", "finite-difference", "kalman", "ukf"])
def test_adaptive_with_an_estimator_that_identifies_nothing_is_one_config_error(kind, estimator):
    with pytest.raises(ConfigError) as caught:
        headline_scenario(LINE, 0.4, kind=kind, options={"adaptive": True}, estimator=estimator)
    message = str(caught.value)
    assert message.startswith("[controller] adaptive = true needs an estimator that identifies the model")
    assert f"[estimator] kind {estimator!r} identifies nothing" in message and "\n" not in message


def test_adaptive_with_the_none_estimator_exits_2_with_one_line_on_the_command_line(tmp_path, capsys):
    path = tmp_path / "adaptive.toml"
    path.write_text('duration_s = 1.0\n[trajectory]\nkind = "hover"\n[controller]\nkind = "lqr"\nadaptive = true\n'
                    '[estimator]\nkind = "none"\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("slungload: error: [controller] adaptive = true needs an estimator") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("options, message", [
    ({"kind": "lqr", "adapt_tolerance_m": -0.01}, "[controller] adapt_tolerance_m must be positive, got -0.01"),
    ({"kind": "lqi", "adapt_tolerance_kg": 0.0}, "[controller] adapt_tolerance_kg must be positive, got 0.0"),
    ({"kind": "geometric", "adaptive": "yes"}, "[controller] adaptive must be"),
    ({"kind": "mpc", "adaptive": True, "model": "nonlinear"},
     "[controller] adaptive = true is supported by model 'linear' only"),
    ({"kind": "mpc", "adaptive": True, "offset_free": True},
     "[controller] adaptive = true and offset_free = true do not combine"),
])
def test_bad_adaptation_keys_are_one_line_config_errors(options, message):
    data = copy.deepcopy(HEADLINE["base"])
    data["controller"] = options
    with pytest.raises(ConfigError) as caught:
        scenario_from_dict(data)
    assert str(caught.value).startswith(message) and "\n" not in str(caught.value), str(caught.value)


def test_a_negative_tolerance_is_a_value_error_naming_it_in_the_api():
    with pytest.raises(ValueError, match=r"adapt_tolerance_m must be positive, got -0\.5"):
        AdaptationOptions(adaptive=True, adapt_tolerance_m=-0.5)


def test_adaptive_is_off_by_default_and_found_in_nested_options():
    assert not wants_identification(CONTROLLERS.factory("lqr").options_from_table({}))
    for kind in ADAPTIVE_KINDS:
        assert wants_identification(CONTROLLERS.factory(kind).options_from_table({"adaptive": True})), kind
    lspi_on_adaptive_lqr = CONTROLLERS.factory("lspi").options_from_table({"base": {"kind": "lqr", "adaptive": True}})
    assert wants_identification(lspi_on_adaptive_lqr)


# -- the adapter ----------------------------------------------------------------------------
def identified(cable_m, mass_kg):
    return IdentifiedModel(cable_length_m=cable_m, cable_length_var_m2=0.0, load_mass_kg=mass_kg, load_mass_var_kg2=0.0)


def test_the_design_follows_the_identification_outside_the_dead_band_only():
    adapter = ModelAdapter(HUMMINGBIRD, AdaptationOptions(adaptive=True, adapt_tolerance_m=0.01,
                                                          adapt_tolerance_kg=0.002))
    nominal_cable, nominal_mass = HUMMINGBIRD.cable_length_m, HUMMINGBIRD.load_mass_kg
    assert not adapter.update(None)
    assert not adapter.update(identified(nominal_cable + 0.009, nominal_mass + 0.0019))
    assert adapter.model is HUMMINGBIRD
    assert adapter.update(identified(nominal_cable + 0.011, nominal_mass))
    assert adapter.model.cable_length_m == nominal_cable + 0.011 and adapter.redesigns == 1
    assert adapter.update(identified(nominal_cable + 0.011, nominal_mass + 0.0021))
    assert adapter.model.load_mass_kg == nominal_mass + 0.0021 and adapter.redesigns == 2
    # The flight controller stays calibrated with the nominal take-off mass.
    assert adapter.model.vehicle_mass_kg == HUMMINGBIRD.vehicle_mass_kg
    adapter.reset()
    assert adapter.model is HUMMINGBIRD and adapter.redesigns == 0


def test_a_heavier_identified_load_asks_for_the_thrust_it_needs():
    adapter = ModelAdapter(HUMMINGBIRD, AdaptationOptions(adaptive=True))
    hover = np.zeros(3)
    assert adapter.compensated(hover) is hover
    adapter.update(identified(HUMMINGBIRD.cable_length_m, 2 * HUMMINGBIRD.load_mass_kg))
    total, calibrated, g = adapter.model.total_mass_kg, HUMMINGBIRD.vehicle_mass_kg, HUMMINGBIRD.gravity_mps2
    command = adapter.compensated(np.array([1.0, -2.0, 0.5]))
    # What the flight controller makes of it, m_v (a_cmd + g e3), is M (a + g e3).
    np.testing.assert_allclose(calibrated * (command + [0.0, 0.0, g]), total * np.array([1.0, -2.0, 0.5 + g]))
    assert command[2] > 0.5


def test_an_identification_outside_the_known_ranges_is_projected_onto_them_before_a_design():
    # A light load's identified mass dips below zero in the figure eight's start-up transient
    # (measured in the headline); the design takes the range's end, never a negative mass.
    adapter = ModelAdapter(HUMMINGBIRD, AdaptationOptions(adaptive=True, cable_length_range_m=(0.3, 1.2),
                                                          load_mass_range_kg=(0.005, 0.5)))
    assert adapter.update(identified(0.1, -0.004))
    assert (adapter.model.cable_length_m, adapter.model.load_mass_kg) == (0.3, 0.005)
    assert adapter.update(identified(7.0, 3.0))
    assert (adapter.model.cable_length_m, adapter.model.load_mass_kg) == (1.2, 0.5)
    assert not adapter.update(identified(9.0, 4.0))  # still the ends: no re-design


def test_a_range_whose_ends_are_out_of_order_is_refused():
    message = r"load_mass_range_kg must be \(low, high\) with low < high, got \[0\.5, 0\.1\]"
    with pytest.raises(ValueError, match=message):
        AdaptationOptions(load_mass_range_kg=(0.5, 0.1))


def test_a_non_finite_identification_is_refused():
    adapter = ModelAdapter(HUMMINGBIRD, AdaptationOptions(adaptive=True))
    with pytest.raises(ValueError, match=r"estimate\.identified is not finite"):
        adapter.update(identified(float("nan"), 0.045))


@pytest.mark.parametrize("kind", ADAPTIVE_KINDS)
def test_adaptive_without_identification_commands_exactly_what_the_nominal_kind_does(kind):
    scenario = headline_scenario(LINE, 0.4).replace(duration_s=4.0)
    plain = run_episode(scenario.replace(controller_kind=kind), estimator=PassThroughEstimator())
    adaptive = run_episode(scenario, controller=adaptive_controller(kind, scenario), estimator=PassThroughEstimator())
    for column in ("cmd_x", "cmd_y", "cmd_z"):
        np.testing.assert_array_equal(adaptive.trace[column], plain.trace[column])


def test_lqi_keeps_its_integral_across_a_redesign():
    controller = CONTROLLERS.make("lqi", {"adaptive": True})
    controller.set_state(np.array([0.01, -0.02, 0.03]))
    gains_before = controller.gains["k_xy"]
    at_rest = Estimate(0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2), np.zeros(2), np.eye(2),
                       identified=identified(0.4, HUMMINGBIRD.load_mass_kg))
    controller.adapt(at_rest)
    np.testing.assert_array_equal(controller.get_state(), [0.01, -0.02, 0.03])
    assert controller.redesigns == 1 and not np.allclose(controller.gains["k_xy"], gains_before)
    controller.reset(np.random.default_rng(0))
    assert controller.redesigns == 0
    np.testing.assert_array_equal(controller.gains["k_xy"], gains_before)


# -- conformance and interop ----------------------------------------------------------------
@pytest.mark.parametrize("kind", ADAPTIVE_KINDS)
def test_adaptive_kinds_pass_the_controller_checks(kind):
    check_controller(lambda: CONTROLLERS.make(kind, {"adaptive": True}))


@pytest.mark.parametrize("kind", ["lqr", "lqi", "geometric"])
def test_interop_refuses_adaptive_kinds_with_a_type_error(kind):
    as_iosystem(CONTROLLERS.make(kind))
    with pytest.raises(TypeError, match="has no python-control system form"):
        as_iosystem(CONTROLLERS.make(kind, {"adaptive": True}))


# -- what it buys on the headline -----------------------------------------------------------
@pytest.mark.parametrize("cable_m", [0.4, 0.9])
@pytest.mark.parametrize("kind, inner", [("lqr", "none"), ("mpc", "none"), ("geometric", "kalman")])
def test_line_under_cable_mismatch_leaves_at_most_5_mm_of_height_error(kind, inner, cable_m):
    adaptive = fly_adaptive(kind, LINE, cable_m, inner=inner)
    plain = fly_plain(kind, LINE, cable_m, estimator=inner)
    assert not adaptive["diverged"]
    assert adaptive["rms_z_error_after_settle_m"] <= 0.005, adaptive["rms_z_error_after_settle_m"]
    assert plain["rms_z_error_after_settle_m"] > 0.2   # the told cable's 0.22 / 0.28 m of lift
    assert adaptive["rms_xy_error_after_settle_m"] <= plain["rms_xy_error_after_settle_m"]


@pytest.mark.parametrize("kind, inner", [("lqr", "none"), ("mpc", "none"), ("geometric", "kalman")])
def test_a_heavier_load_is_lifted_to_the_reference(kind, inner):
    adaptive = fly_adaptive(kind, LINE, TOLD_CABLE_M, mass_kg=0.09, inner=inner)
    plain = fly_plain(kind, LINE, TOLD_CABLE_M, mass_kg=0.09, estimator=inner)
    assert adaptive["rms_z_error_after_settle_m"] <= 0.005 < 0.04 < plain["rms_z_error_after_settle_m"]


@pytest.mark.parametrize("cable_m", [0.4, 0.9])
@pytest.mark.parametrize("kind", ["lqr", "mpc"])
def test_figure_eight_under_cable_error_comes_within_1_5x_of_the_oracle(kind, cable_m):
    adaptive = fly_adaptive(kind, FIGURE8, cable_m)
    oracle = fly_plain(kind, FIGURE8, cable_m, oracle=True)
    plain = fly_plain(kind, FIGURE8, cable_m)
    assert not adaptive["diverged"]
    assert adaptive["rms_error_after_settle_m"] <= 1.5 * oracle["rms_error_after_settle_m"]
    assert adaptive["rms_error_after_settle_m"] < plain["rms_error_after_settle_m"]


# LQR to the bit; the MPC to round-off (its QPs, solved in another CasADi Function than
# the oracle's, differ by up to 3e-13 m/s^2).
@pytest.mark.parametrize("kind, atol", [("lqr", 0.0), ("mpc", 1e-9)])
def test_with_a_perfect_identification_from_the_first_step_it_flies_as_the_oracle(kind, atol):
    oracle = headline_scenario(FIGURE8, 0.4, kind=kind, oracle=True).replace(duration_s=6.0)
    told = headline_scenario(FIGURE8, 0.4).replace(duration_s=6.0)
    adaptive = run_episode(told, controller=adaptive_controller(kind, told), estimator=oracle_identifier(told))
    flown = run_episode(oracle, estimator=PassThroughEstimator())
    assert adaptive.controller.redesigns == 1
    for column in ("cmd_x", "cmd_y", "cmd_z", "load_z"):
        np.testing.assert_allclose(adaptive.trace[column], flown.trace[column], rtol=0.0, atol=atol)
