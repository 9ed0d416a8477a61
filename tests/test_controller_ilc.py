"""Kind "ilc": the norm-optimal feedforward with a Q-filter learned across flights (Bristow,
Tharayil and Alleyne, IEEE CSM 2006), its stated monotone condition, its learned state, and
what it does over repeated flights of one trajectory."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from slungload.cli import main
from slungload.controllers import ILCController, ILCOptions, LQROptions, PDController, PDOptions, make_controller
from slungload.controllers.ilc import (
    LiftedAxis,
    closed_loop_markov,
    gain_limit,
    lifted_matrix,
    q_filter,
    q_filter_gains,
)
from slungload.errors import ConfigError
from slungload.plant import HUMMINGBIRD
from slungload.studies import load_scenario, run_episode
from slungload.studies.reproduce.experiments import learned_trials, run_trial
from slungload.studies.reproduce.protocol import JUDGING_SEEDS, LEARNING_EPISODES, learning_seeds, with_judging_noise
from slungload.testing import check_controller

DT_S = 0.02
SHORT = ILCOptions(trial_duration_s=2.0)

# The held-out figure eight of the nonlinear MPC's swing-bound tests: amplitude 0.8 m, period 12 s.
FIGURE8 = {"trajectory": {"kind": "figure8", "center": [0.0, 0.0, 1.0], "amplitude_m": 0.8, "period_s": 12.0},
           "duration_s": 30.0, "plant.cable_length_m": 0.5, "model.cable_length_m": 0.62,
           "controller.kind": "ilc", "controller.trial_duration_s": 30.0}


def test_it_keeps_the_controller_contract():
    check_controller(lambda: ILCController(HUMMINGBIRD, DT_S, SHORT))
    check_controller(lambda: ILCController(HUMMINGBIRD, DT_S, ILCOptions(trial_duration_s=2.0, base=LQROptions())))


def test_it_is_registered_and_read_from_a_table_with_its_base():
    controller = make_controller("ilc", {"trial_duration_s": 2.0, "base": {"kind": "lqr", "q_load": 50.0}})
    assert isinstance(controller, ILCController) and controller.options.base == LQROptions(q_load=50.0)
    assert controller.learns_across_episodes and controller.learning
    with pytest.raises(ConfigError, match=r"\[controller\] base must be another controller kind than 'ilc'"):
        make_controller("ilc", {"base": "ilc"})


def test_the_gain_limit_is_two_times_one_plus_rho_over_the_largest_singular_value_squared():
    h = closed_loop_markov(PDController(HUMMINGBIRD, DT_S), HUMMINGBIRD, DT_S, 50)[1]
    s_max = np.linalg.svd(lifted_matrix(h), compute_uv=False)[0]
    assert gain_limit(h, 0.01) == pytest.approx(2 * (1 + 0.01 / s_max ** 2), rel=1e-9)
    assert gain_limit(np.zeros(5), 0.01) == np.inf


def test_a_gain_that_breaks_the_condition_on_the_model_is_refused_in_one_line():
    heavy = ILCOptions(trial_duration_s=2.0, input_weight_s4=1.0)
    limit = ILCController(HUMMINGBIRD, DT_S, heavy).gain_limit
    assert limit > 2.5  # a heavier step price widens the band, by the model's gain
    ILCController(HUMMINGBIRD, DT_S, ILCOptions(trial_duration_s=2.0, input_weight_s4=1.0,
                                                learning_gain=0.99 * limit))
    with pytest.raises(ValueError, match=r"^learning_gain 2.5 breaks the monotone-convergence condition") as info:
        ILCController(HUMMINGBIRD, DT_S, ILCOptions(trial_duration_s=2.0, learning_gain=2.5))
    assert "\n" not in str(info.value) and "cable 0.62 m" in str(info.value)


def test_a_bad_gain_in_a_scenario_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "ilc.toml"
    path.write_text('duration_s = 1.0\n[trajectory]\nkind = "hover"\n'
                    '[controller]\nkind = "ilc"\ntrial_duration_s = 1.0\nlearning_gain = 3.0\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("slungload: error: learning_gain 3.0 breaks the monotone-convergence condition")
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()


def test_the_q_filter_is_symmetric_of_norm_one_passes_a_constant_and_halves_the_power_at_its_cutoff():
    n, cutoff_hz = 200, 0.5
    gains = q_filter_gains(cutoff_hz, n, DT_S)
    Q = np.column_stack([q_filter(gains, column) for column in np.eye(n)])
    assert np.allclose(Q, Q.T, atol=1e-12) and np.linalg.norm(Q, 2) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(q_filter(gains, np.full(n, 0.7)), 0.7, atol=1e-12)
    mode = 2 * n * DT_S * cutoff_hz  # the cosine mode at the cutoff: f_k = k / (2 N dt)
    cosine = np.cos(np.pi * mode * (np.arange(n) + 0.5) / n)
    assert np.linalg.norm(q_filter(gains, cosine)) == pytest.approx(np.linalg.norm(cosine) / np.sqrt(2), rel=1e-9)
    assert np.array_equal(q_filter(q_filter_gains(None, n, DT_S), cosine), cosine)


def _lifted_iterations(gain: float, cutoff_hz: float | None, trials: int = 30) -> tuple[list[np.ndarray], np.ndarray]:
    """The feedforwards u_j of trials of the update on the model itself (e_j = d - T u_j), and its
    fixed point ``(I - Q (I - gamma L T)) u* = gamma Q L d``."""
    h = closed_loop_markov(PDController(HUMMINGBIRD, DT_S), HUMMINGBIRD, DT_S, 120)[0]
    axis = LiftedAxis(h, 1e-4, gain, cutoff_hz, DT_S)
    T = lifted_matrix(h)
    n = h.size
    Q = np.column_stack([q_filter(q_filter_gains(cutoff_hz, n, DT_S), column) for column in np.eye(n)])
    L = np.linalg.solve(T.T @ T + 1e-4 * np.eye(n), T.T)
    d = np.sin(np.linspace(0.0, 3.0, n)) * 0.05
    fixed = np.linalg.solve(np.eye(n) - Q @ (np.eye(n) - gain * L @ T), gain * Q @ L @ d)
    u = np.zeros(n + 1)
    feedforwards = [u[:-1]]
    for _ in range(trials):
        u = axis.update(u, d - T @ u[:-1])
        feedforwards.append(u[:-1])
    return feedforwards, fixed


def test_on_the_model_a_gain_inside_the_condition_converges_monotonically():
    feedforwards, fixed = _lifted_iterations(1.0, 0.15)
    distances = [float(np.linalg.norm(u - fixed)) for u in feedforwards]
    # Non-increasing to round-off (the distance ends near 1e-16 m/s^2).
    assert all(b <= a + 1e-14 for a, b in itertools.pairwise(distances)), distances
    assert distances[-1] < 1e-9 * distances[0]


def test_on_the_model_a_gain_outside_the_condition_diverges_without_a_q_filter():
    feedforwards, _ = _lifted_iterations(2.3, None)
    assert np.linalg.norm(feedforwards[-1]) > 100 * np.linalg.norm(feedforwards[1])


def test_the_feedforward_is_the_learned_state_and_carries_to_a_new_controller():
    scenario = load_scenario("line", {"controller.kind": "ilc", "controller.trial_duration_s": 4.0, "duration_s": 4.0,
                                      "settle_s": 1.0})
    trained = scenario.build_controller()
    run_episode(scenario, controller=trained, seed=1)
    trained.update()
    assert trained.updates == 1 and np.any(trained.feedforward_mps2 != 0.0)
    fresh = scenario.build_controller()
    fresh.feedforward_mps2 = trained.feedforward_mps2
    a = run_episode(scenario, controller=trained, seed=2).trace
    b = run_episode(scenario, controller=fresh, seed=2).trace
    assert all(np.array_equal(a[name], b[name]) for name in a)
    with pytest.raises(ValueError, match=r"feedforward_mps2 must be a finite \(200, 3\) array"):
        fresh.feedforward_mps2 = np.zeros((3, 3))
    fresh.forget()
    assert fresh.updates == 0 and not np.any(fresh.feedforward_mps2)


def test_with_learning_off_it_commands_exactly_what_its_base_does():
    scenario = load_scenario("line", {"controller.kind": "ilc", "controller.trial_duration_s": 4.0,
                                      "controller.learning": False, "duration_s": 4.0, "settle_s": 1.0})
    controller = scenario.build_controller()
    flights = [run_episode(scenario, controller=controller, seed=3).trace for _ in range(2)]
    alone = run_episode(scenario.replace(controller_kind="pd", controller_options=PDOptions()), seed=3).trace
    assert all(np.array_equal(f["cmd_x"], alone["cmd_x"]) and np.array_equal(f["cmd_z"], alone["cmd_z"])
               for f in flights)
    assert controller.updates == 0


@pytest.mark.slow
def test_on_a_figure_eight_with_a_wrong_cable_flight_10_has_a_fifth_of_flight_1s_error_and_it_never_grows():
    scenario = load_scenario("line", FIGURE8)
    controller = scenario.build_controller()
    errors = [run_episode(scenario, controller=controller, seed=100 + j).metrics["rms_error_after_settle_m"]
              for j in range(20)]
    assert errors[9] <= errors[0] / 5, errors
    # Noise-free flights: the sequence is deterministic, and once converged it repeats to round-off.
    assert all(b <= a * (1 + 1e-9) for a, b in itertools.pairwise(errors)), errors


@pytest.mark.slow
def test_with_sensor_noise_flight_10_still_has_under_a_fifth_of_flight_1s_error():
    noisy = {**FIGURE8, "noise.quad_position_std_m": 0.002, "noise.load_position_std_m": 0.002,
             "noise.swing_angle_std_rad": 0.005}
    scenario = load_scenario("line", noisy)
    controller = scenario.build_controller()
    errors = [run_episode(scenario, controller=controller, seed=100 + j).metrics["rms_error_after_settle_m"]
              for j in range(10)]
    assert errors[9] <= errors[0] / 5, errors


@pytest.mark.slow
def test_on_paper_line_flight_4_beats_the_paper_tracker_frozen_after_four_episodes():
    # The paper tracker's second protocol as `slungload reproduce` judges it: judging noise,
    # seeds 0-9, four learning episodes then the frozen replay.
    line, _ = with_judging_noise(load_scenario("paper_line"))
    frozen = np.mean([run_trial(trial).metrics["rms_error_after_settle_m"]
                      for trial in learned_trials(line, JUDGING_SEEDS, LEARNING_EPISODES)])
    ilc = line.replace(controller_kind="ilc", controller_options=ILCOptions(base=line.controller_options.base))
    fourth = []
    for seed in JUDGING_SEEDS:
        controller = ilc.build_controller()
        for learn in learning_seeds(seed, 3):
            run_episode(ilc, controller=controller, seed=learn)
        fourth.append(run_episode(ilc, controller=controller, seed=seed).metrics["rms_error_after_settle_m"])
    assert np.mean(fourth) < frozen, (np.mean(fourth), frozen)
