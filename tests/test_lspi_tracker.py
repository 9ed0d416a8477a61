"""The three-axis LSPI tracker (controller kind "lspi")."""

import numpy as np
import pytest

from slungload.controllers import LSPITracker, LSPITrackerOptions, make_controller
from slungload.errors import ConfigError
from slungload.plant import HUMMINGBIRD, SensorNoise
from slungload.studies import load_scenario, run_episode

NOMINAL_CABLE_M = 0.62
CONFIG = LSPITrackerOptions()


def _line_with_default_tracker():
    """The paper's line flown by the tracker with its default options (the shipped
    paper_line sets its own; these tests specify the defaults)."""
    return load_scenario("paper_line").replace(controller_options={})


def _mismatch_bound_m(plant, kp_z=CONFIG.base.kp_z):
    """Bound on the max load error after settle on a mismatched plant (m).

    The PD base lifts the vehicle by the NOMINAL cable length, so the load sits
    |L - 0.62| off in z; a heavier load than the flight controller's take-off mass sags
    by g (m_true / m_v - 1) / kp_z. On top: 5 cm, which covers the largest correction's
    shift (0.05 m/s^2 / kp <= 1.3 cm), the lag and learning transients measured on the
    nominal line (<= 2.7 cm) and the noise.
    """
    sag = plant.gravity_mps2 * (plant.total_mass_kg / plant.vehicle_mass_kg - 1.0) / kp_z
    return abs(plant.cable_length_m - NOMINAL_CABLE_M) + abs(sag) + 0.05


@pytest.mark.parametrize("changes", [dict(cable_length_m=0.4), dict(cable_length_m=0.9),
                                     dict(load_mass_kg=0.09, takeoff_mass_kg=0.545)],
                         ids=["cable_0.4m", "cable_0.9m", "load_twice_as_heavy"])
def test_lspi_stays_bounded_under_model_mismatch_with_noise(changes):
    base = _line_with_default_tracker()
    plant = base.plant.replace(**changes)
    scenario = base.replace(plant=plant, noise=SensorNoise(swing_angle_std_rad=0.01, load_position_std_m=0.005,
                                                           quad_position_std_m=0.002))
    metrics = run_episode(scenario, seed=0).metrics
    assert metrics["controller"] == "lspi" and not metrics["diverged"]
    assert metrics["max_error_after_settle_m"] <= _mismatch_bound_m(plant)


def test_corrections_never_leave_their_bounds_during_an_episode():
    scenario = _line_with_default_tracker().replace(duration_s=10.0)
    tracker = scenario.build_controller()
    corrections = []
    act = tracker.act

    def act_and_record(t, estimate, reference):
        command = act(t, estimate, reference)
        corrections.append(np.array(tracker.correction_mps2))
        return command

    tracker.act = act_and_record
    run_episode(scenario, controller=tracker)
    c = np.array(corrections)
    assert np.all(np.abs(c[:, :2]) <= CONFIG.max_correction_mps2)
    assert np.all(np.abs(c[:, 2]) <= CONFIG.max_correction_z_mps2)
    assert np.abs(c).max() > 0.0  # it explored


def test_saved_tracker_replays_identical_commands(tmp_path):
    scenario = _line_with_default_tracker().replace(duration_s=8.0)
    learner = scenario.build_controller()
    run_episode(scenario, controller=learner, seed=5)
    path = learner.save(tmp_path / "tracker.npz")
    replay = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(learning=False))
    replay.load(path)
    learner.learning = False
    a = run_episode(scenario, controller=learner, seed=1).trace
    b = run_episode(scenario, controller=replay, seed=1).trace
    for key in ("cmd_x", "cmd_y", "cmd_z"):
        np.testing.assert_array_equal(a[key], b[key])


def test_tracker_with_rates_runs_and_refuses_a_file_of_the_other_basis(tmp_path):
    path = LSPITracker(HUMMINGBIRD, 0.05).save(tmp_path / "no_rates.npz")
    with_rates = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(use_rates=True))
    assert with_rates.agent.basis.n == 3 * 81
    with pytest.raises(ValueError, match="does not match"):
        with_rates.load(path)


def test_lspi_kind_is_registered_and_bad_options_are_one_line_config_errors():
    assert isinstance(make_controller("lspi"), LSPITracker)
    with pytest.raises(ConfigError, match=r"\[controller\] unknown key 'gama'"):
        make_controller("lspi", {"gama": 0.9})
    with pytest.raises(ConfigError, match=r"\[controller\] gamma must lie in \(0, 1\)"):
        make_controller("lspi", {"gamma": 1.5})
    with pytest.raises(ConfigError, match="max_correction_mps2 must be positive"):
        make_controller("lspi", {"max_correction_mps2": 0.0})


def test_before_its_first_solve_and_without_exploration_the_tracker_commands_exactly_pd():
    # h_0 is the middle of U (zero correction) until the first policy improvement (step 8).
    scenario = _line_with_default_tracker().replace(duration_s=0.35)
    lspi = run_episode(scenario, controller=LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(eps0=0.0))).trace
    pd = run_episode(scenario.replace(controller_kind="pd", controller_options={})).trace
    for key in ("cmd_x", "cmd_y", "cmd_z"):
        np.testing.assert_allclose(lspi[key], pd[key], rtol=1e-12, atol=1e-12)
