"""The tracker's extensions of the paper's learner: time-based options, informative inputs,
the quadratic Q basis, exploration limits and LSPI on any base controller."""

import math

import numpy as np
import pytest

from slungload.controllers import LQRController, LSPITracker, LSPITrackerOptions, make_controller
from slungload.controllers.lspi import LSPIAgent, QuadraticBasis
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant import HUMMINGBIRD, SensorNoise
from slungload.reference import ReferenceSample
from slungload.studies import load_scenario, run_episode
from slungload.studies.scenario import scenario_from_dict

LINE = load_scenario("paper_line")


def _commands(scenario, controller=None, seed=3):
    trace = run_episode(scenario, controller=controller, seed=seed).trace
    return np.stack([trace[k] for k in ("cmd_x", "cmd_y", "cmd_z")])


def _estimate(swing_rad=(0.0, 0.0)):
    return Estimate(0.0, np.array([0.0, 0.0, 1.62]), np.zeros(3), np.array([0.01, -0.02, 1.0]), np.zeros(3),
                    np.array(swing_rad), np.zeros(2), np.full((2, 2), np.nan))


class _Parabola:
    """A reference with constant acceleration (1, 2, 0) m/s^2."""

    def sample(self, t: float) -> ReferenceSample:
        return ReferenceSample(pos=np.array([0.5 * t * t, t * t, 1.0]), vel=np.array([t, 2 * t, 0.0]),
                               acc=np.array([1.0, 2.0, 0.0]))


# -- time-based options -------------------------------------------------------------

@pytest.mark.parametrize("pair", [("gamma", "horizon_s"), ("eps_decay", "exploration_half_life_s")])
def test_giving_a_per_step_option_and_its_time_based_form_is_a_one_line_config_error(pair):
    per_step, per_time = pair
    with pytest.raises(ConfigError, match=rf"\[controller\] give {per_step} \(per step\) or {per_time} \(seconds\), "
                                          r"not both"):
        make_controller("lspi", {per_step: 0.5, per_time: 2.0})


@pytest.mark.parametrize("key", ["horizon_s", "exploration_half_life_s", "exploration_correlation_s",
                                 "exploration_swing_limit_rad", "error_integral_scale_ms",
                                 "reference_acceleration_scale_mps2"])
def test_time_and_scale_options_must_be_positive(key):
    with pytest.raises(ConfigError, match=rf"\[controller\] {key} must be positive"):
        make_controller("lspi", {key: -1.0})


def test_one_time_based_file_is_the_same_learner_at_20_and_50_hz():
    config = LSPITrackerOptions(horizon_s=2.0, exploration_half_life_s=4.0, exploration="ou",
                               exploration_correlation_s=0.5)
    slow, fast = config.agent_options(0.05), config.agent_options(0.02)
    # Discount, exploration decay and noise correlation over one second are equal.
    assert slow.gamma ** 20 == pytest.approx(fast.gamma ** 50, rel=1e-12) == pytest.approx(math.exp(-0.5))
    assert math.exp(-slow.eps_decay * 20 * 4.0) == pytest.approx(0.5) == pytest.approx(math.exp(-fast.eps_decay * 200))
    assert slow.ou_correlation ** 20 == pytest.approx(fast.ou_correlation ** 50) == pytest.approx(math.exp(-2.0))


def test_without_time_based_options_the_learner_keeps_the_papers_per_step_values():
    config = LSPITrackerOptions().agent_options(0.02)
    assert (config.gamma, config.eps_decay, config.solve_every, config.window) == (0.9, 0.015, 7, 0)


# -- informative inputs ---------------------------------------------------------------

def test_agents_see_the_reference_acceleration_and_the_integral_of_the_error_per_axis():
    tracker = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(use_reference_acceleration=True,
                                                               use_error_integral=True, error_integral_scale_ms=10.0))
    assert tracker.input_names == ("error", "swing", "reference_acceleration", "error_integral")
    tracker.reset(np.random.default_rng(0))
    reference = _Parabola()
    for _ in range(3):
        tracker.act(0.0, _estimate(), reference)
    x = tracker.inputs
    error = reference.sample(0.0).pos - _estimate().load_position_m
    np.testing.assert_allclose(x[:, 0], error)
    np.testing.assert_allclose(x[:, 2], [1.0, 2.0, 0.0])
    np.testing.assert_allclose(x[:, 3], 3 * 0.05 * error)  # three steps of the rectangle rule


def test_error_integral_is_clipped_at_its_scale():
    tracker = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(use_error_integral=True, error_integral_scale_ms=1e-3))
    tracker.reset(np.random.default_rng(0))
    for _ in range(10):
        tracker.act(0.0, _estimate(), _Parabola())
    np.testing.assert_allclose(np.abs(tracker.inputs[:2, 2]), 1e-3)


def test_quadratic_basis_has_far_fewer_parameters_than_the_tensor_chebyshev_basis():
    options = dict(use_rates=True, use_reference_acceleration=True, rate_order=1)
    quadratic = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(basis="quadratic", **options))
    chebyshev = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(**options))
    assert isinstance(quadratic.agent.basis, QuadraticBasis)
    assert quadratic.agent.basis.n == 1 + 5 + 15 + 5 + 2 == 28
    assert chebyshev.agent.basis.n == 3 * 3 * 3 * 2 * 2 * 2 == 216


def test_quadratic_greedy_policy_is_affine_in_the_inputs_until_it_clips():
    basis = QuadraticBasis([[-1.0, -1.0, -1.0]], [[1.0, 1.0, 1.0]], [-1.0], [1.0])
    rng = np.random.default_rng(1)
    theta = rng.normal(size=(1, basis.n))
    theta[0, -1] = -5.0  # strongly concave in u: the vertex stays inside U near x = 0
    agent = LSPIAgent(basis)
    agent.solves, agent.theta = 1, theta
    points = rng.uniform(-0.05, 0.05, (20, 3))
    u = np.array([agent.greedy(p[None])[0] for p in points])
    assert np.all(np.abs(u) < 1.0)
    fit = np.linalg.lstsq(np.c_[np.ones(20), points], u, rcond=None)
    np.testing.assert_allclose(np.c_[np.ones(20), points] @ fit[0], u, atol=1e-12)
    grid = np.linspace(-1.0, 1.0, 20001)
    q = [agent.q_values(points[0][None], np.array([g]))[0] for g in grid]
    assert u[0] == pytest.approx(grid[int(np.argmax(q))], abs=1e-4)


def test_inputs_left_out_are_inactive_basis_variables_of_every_agent():
    tracker = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(use_error=False, use_swing=False, use_rates=True,
                                                               use_reference_acceleration=True))
    assert tracker.input_names == ("error", "swing", "error_rate", "swing_rate", "reference_acceleration")
    np.testing.assert_array_equal(tracker.agent.basis.active, [[False, False, False, False, True]] * 3)


def test_shared_xy_agents_hold_one_q_function():
    tracker = make_controller("lspi", {"share_xy": True, "eps0": 1.0})
    assert tracker.agent.options.pool == (0, 1)
    tracker.reset(np.random.default_rng(3))
    for _ in range(15):
        tracker.act(0.0, _estimate(), LINE.reference())
    assert tracker.agent.solves == 2 and np.array_equal(tracker.agent.theta[0], tracker.agent.theta[1])
    assert not np.array_equal(tracker.agent.theta[0], tracker.agent.theta[2])


# -- exploration limits -----------------------------------------------------------------

def test_an_axis_whose_swing_exceeds_the_limit_does_not_explore():
    tracker = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(eps0=1.0, eps_decay=0.0,
                                                               exploration_swing_limit_rad=0.02))
    tracker.reset(np.random.default_rng(2))
    corrections = []
    for _ in range(6):  # before the first policy improvement the greedy correction is 0
        tracker.act(0.0, _estimate(swing_rad=(0.03, 0.01)), LINE.reference())
        corrections.append(tracker.correction_mps2)
    c = np.array(corrections)
    assert np.all(c[:, 0] == 0.0) and np.all(c[:, 1] != 0.0) and np.all(c[:, 2] != 0.0)


# -- any base ----------------------------------------------------------------------------

def _line_with(controller):
    data = LINE.to_dict()
    data["controller"] = controller
    return scenario_from_dict(data).replace(duration_s=6.0, settle_s=2.0)


def test_a_controller_base_table_in_a_scenario_builds_that_base_with_its_options_and_the_model():
    scenario = _line_with({"kind": "lspi", "base": {"kind": "lqr", "q_load": 50.0}})
    tracker = scenario.build_controller()
    assert isinstance(tracker.base, LQRController) and tracker.base.options.q_load == 50.0
    assert tracker.command_limit_mps2 == tracker.base.command_limit_mps2
    assert scenario_from_dict(scenario.to_dict()).controller_options == scenario.controller_options


@pytest.mark.parametrize("base", [{"kind": "lqr"}, {"kind": "pid", "ki_xy": 0.5}, {"kind": "pd", "feedforward": False}],
                         ids=["lqr", "pid", "pd"])
def test_without_learning_and_nothing_learned_the_command_is_exactly_the_bases(base):
    options = {k: v for k, v in base.items() if k != "kind"}
    lspi = _commands(_line_with({"kind": "lspi", "base": base, "learning": False}))
    alone = _commands(_line_with({"kind": base["kind"], **options}))
    if base["kind"] == "pd":  # the PD base runs inside the tracker's fused SX function: equal to rounding
        np.testing.assert_allclose(lspi, alone, rtol=1e-12, atol=1e-12)
    else:
        np.testing.assert_array_equal(lspi, alone)


def test_learning_corrections_on_an_lqr_base_stay_within_their_bounds():
    scenario = _line_with({"kind": "lspi", "base": "lqr", "max_correction_mps2": 0.1})
    tracker = scenario.build_controller()
    lqr = LQRController(LINE.model, LINE.control_dt_s)
    recorded = []
    act = tracker.act

    def act_and_compare(t, estimate, reference):
        command = act(t, estimate, reference)
        recorded.append(command - lqr.act(t, estimate, reference))
        return command

    tracker.act = act_and_compare
    result = run_episode(scenario, controller=tracker)
    difference = np.array(recorded)
    assert not result.metrics["diverged"] and result.metrics["lspi_solves"] == 120 // 7
    assert np.all(np.abs(difference[:, :2]) <= 0.1 + 1e-12) and np.abs(difference).max() > 0.0


def test_the_pd_keys_at_top_level_still_set_the_pd_base():
    tracker = make_controller("lspi", {"kp_xy": 3.0, "feedforward": False})
    assert tracker.base is None and tracker.options.base.kp_xy == 3.0
    nested = make_controller("lspi", {"base": {"kind": "pd", "kp_xy": 3.0}})
    assert nested.options.base == tracker.options.base.__class__(kp_xy=3.0)


@pytest.mark.parametrize("options, message", [
    ({"base": "lspi"}, r"base must be another controller kind than 'lspi'"),
    ({"base": "nope"}, r"base: unknown controller kind 'nope'"),
    ({"base": "lqr", "kp_xy": 2.0}, r"kp_xy applies to base 'pd' only"),
    ({"base": {"kind": "lqr", "q_lod": 1.0}}, r"\[controller.base\] unknown key 'q_lod'"),
    ({"base": {"kind": "pd", "kp": 1.0}}, r"base_options: unknown key 'kp' of base 'pd'"),
    ({"kp_xy": 2.0, "base": {"kind": "pd", "kp_xy": 3.0}}, r"kp_xy is given at top level and in \[controller.base\]"),
])
def test_bad_base_options_are_one_line_config_errors(options, message):
    with pytest.raises(ConfigError, match=message):
        make_controller("lspi", options)


# -- estimation and robustness for every option --------------------------------------------

def test_tracker_learns_on_kalman_filtered_swing_and_rates_from_noisy_measurements():
    data = LINE.to_dict()
    data["estimator"] = {"kind": "kalman"}
    data["noise"] = {**data["noise"], "swing_angle_std_rad": 0.01, "load_position_std_m": 0.005}
    scenario = scenario_from_dict(data)
    metrics = run_episode(scenario, seed=0).metrics
    assert metrics["controller"] == "lspi" and not metrics["diverged"]
    assert metrics["lspi_solves"] > 100 and metrics["max_error_after_settle_m"] <= 0.1


NEW_OPTIONS = {
    "time_based": {"horizon_s": 2.0, "exploration_half_life_s": 5.0},
    "window_shared_xy": {"window": 200, "window_iterations": 2, "share_xy": True},
    "ou_exploration": {"exploration": "ou", "eps_min": 0.2, "exploration_swing_limit_rad": 0.05},
    "quadratic_inputs": {"basis": "quadratic", "use_rates": True, "use_reference_acceleration": True,
                         "use_error_integral": True},
    "lqr_base": {"base": "lqr"},
    "reference_acceleration_only": {"basis": "quadratic", "use_error": False, "use_swing": False,
                                    "use_reference_acceleration": True},
}


def _mismatch_bound_m(plant, kp_z=LSPITrackerOptions().base.kp_z):
    """The bound of tests/test_lspi_tracker.py: cable-length error, load sag, plus 5 cm."""
    sag = plant.gravity_mps2 * (plant.total_mass_kg / plant.vehicle_mass_kg - 1.0) / kp_z
    return abs(plant.cable_length_m - 0.62) + abs(sag) + 0.05


@pytest.mark.slow
@pytest.mark.parametrize("option", list(NEW_OPTIONS), ids=list(NEW_OPTIONS))
@pytest.mark.parametrize("changes", [dict(cable_length_m=0.4), dict(cable_length_m=0.9),
                                     dict(load_mass_kg=0.09, takeoff_mass_kg=0.545)],
                         ids=["cable_0.4m", "cable_0.9m", "load_twice_as_heavy"])
def test_lspi_stays_bounded_under_model_mismatch_with_noise_for_every_new_option(changes, option):
    base = LINE.replace(controller_options=NEW_OPTIONS[option])
    plant = base.plant.replace(**changes)
    scenario = base.replace(plant=plant, noise=SensorNoise(swing_angle_std_rad=0.01, load_position_std_m=0.005,
                                                           quad_position_std_m=0.002))
    metrics = run_episode(scenario, seed=0).metrics
    assert metrics["controller"] == "lspi" and not metrics["diverged"]
    assert metrics["max_error_after_settle_m"] <= _mismatch_bound_m(plant)


@pytest.mark.slow
def test_bench_times_the_tracker_with_every_option_variant():
    from slungload.bench.lspi import OPTION_VARIANTS, tracker_timing
    for options in OPTION_VARIANTS.values():
        figures = tracker_timing(options, 5)
        assert figures["median_us"] > 0 and figures["n"] == make_controller("lspi", options).agent.basis.n
