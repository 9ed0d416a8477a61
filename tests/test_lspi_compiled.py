"""The LSPI tracker's compiled whole step against the NumPy reference path."""

import dataclasses
import sysconfig
import warnings

import numpy as np
import pytest

import slungload.controllers.lspi.compiled as compiled_module
from slungload import simulate
from slungload.controllers import LSPITracker, LSPITrackerOptions
from slungload.estimate import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.reference import ReferenceSample
from slungload.studies import load_scenario, run_episode

RTOL = 1e-9
TRACE_KEYS = ("cmd_x", "cmd_y", "cmd_z", "load_x", "load_y", "load_z", "swing_x", "swing_y")


def _flight(step, options, episodes=1, duration_s=40.0, trajectory=None):
    """Episodes of the paper's line (with the light sensor noise; or of `trajectory`) flown by
    one tracker (one whole 40 s flight by default)."""
    scenario = load_scenario("paper_line", {"duration_s": duration_s, "settle_s": min(5.0, duration_s / 2)})
    scenario = scenario.replace(controller_options={**options, "step": step})
    if trajectory is not None:
        scenario = scenario.replace(trajectory=trajectory)
    tracker = scenario.build_controller()
    results = [run_episode(scenario, controller=tracker, seed=seed) for seed in range(episodes)]
    return tracker, results


def _assert_close(actual, expected, what):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    assert np.max(np.abs(actual - expected)) <= RTOL * scale, what


def _assert_same_flights(compiled, reference):
    (tracker_c, runs_c), (tracker_r, runs_r) = compiled, reference
    assert tracker_c.compiled and not tracker_r.compiled
    for run_c, run_r in zip(runs_c, runs_r, strict=True):
        for key in TRACE_KEYS:
            _assert_close(run_c.trace[key], run_r.trace[key], key)
        for key, value in run_r.metrics.items():
            if "_us" in key or key.endswith("wall_s"):  # timings
                continue
            if isinstance(value, float):
                assert run_c.metrics[key] == pytest.approx(value, rel=RTOL, abs=1e-15), key
            elif "_us" not in key and not key.endswith("_s"):
                assert run_c.metrics[key] == value, key
    for name in ("theta", "G", "z"):
        _assert_close(getattr(tracker_c.agent, name), getattr(tracker_r.agent, name), name)
    assert tracker_c.stats() == tracker_r.stats()


def _assert_identical_flights(compiled, interpreted):
    (tracker_c, runs_c), (tracker_i, runs_i) = compiled, interpreted
    assert tracker_c.compiled and not tracker_i.compiled
    for run_c, run_i in zip(runs_c, runs_i, strict=True):
        for key in TRACE_KEYS:
            np.testing.assert_array_equal(run_c.trace[key], run_i.trace[key], key)
    for name in ("theta", "G", "z"):
        np.testing.assert_array_equal(getattr(tracker_c.agent, name), getattr(tracker_i.agent, name), name)
    assert tracker_c.stats() == tracker_i.stats()


SHIPPED = {"feedforward": False, "use_rates": True, "rate_order": 1, "error_scale_m": 0.05,
           "max_correction_mps2": 0.1, "max_correction_z_mps2": 0.1}


@pytest.mark.slow
@pytest.mark.parametrize("options", [{}, {"share_xy": True, "forgetting": 0.999}],
                         ids=["default", "pooled_forgetting"])
def test_compiled_step_flies_the_numpy_reference_to_round_off(options):
    # The learning loop amplifies round-off about tenfold every few seconds, by how much
    # depending on the seed and on the BLAS kernels (the reference solves with NumPy's
    # OpenBLAS, the compiled step with SciPy's): over a whole 40 s flight of seed 0 the
    # two part by 4.6e-9 of the largest value with pooled_forgetting on an AMD EPYC (below
    # RTOL on the Intel Xeon this test was first run on), on seeds 1-7 by up to 4e-3. Over
    # the first 5 s (14 solves of each agent) they stay within 3e-11 on seed 0 and within
    # 4.8e-10 on seeds 0-19, with each of four kinds of OpenBLAS kernel.
    _assert_same_flights(_flight("compiled", options, duration_s=5.0), _flight("reference", options, duration_s=5.0))


@pytest.mark.slow
@pytest.mark.parametrize("options", [{}, SHIPPED, {**SHIPPED, "share_xy": True, "forgetting": 0.999},
                                     {"exploration_swing_limit_rad": 0.005, "use_error_integral": True}],
                         ids=["default", "paper_line", "pooled_forgetting", "swing_limit_integral"])
def test_compiled_step_repeats_the_interpreted_step_to_the_bit(options):
    # With the paper scenarios' options the learning loop amplifies round-off: the NumPy
    # reference and the interpreted step part after a few seconds. The compiled step runs
    # the interpreted step's expressions and the same LAPACK routines, so it stays on it.
    _assert_identical_flights(_flight("compiled", options), _flight("interpreted", options))


def test_compiled_step_is_the_default_and_interpreted_and_reference_select_the_other_paths():
    assert LSPITrackerOptions().step == "compiled"
    trackers = {step: _flight(step, {}, episodes=0)[0] for step in ("compiled", "interpreted", "reference")}
    assert trackers["compiled"].compiled
    assert not trackers["interpreted"].compiled and trackers["interpreted"].agent.kernel is not None
    assert not trackers["reference"].compiled and trackers["reference"].agent.kernel is None
    with pytest.raises(ValueError, match="step must be one of"):
        LSPITrackerOptions(step="fast")


@pytest.mark.parametrize("options", [{"exploration": "ou"}, {"window": 50}, {"basis": "quadratic"},
                                     {"action_order": 3}, {"greedy": "grid"}, {"exploration_phase_s": 1.0}],
                         ids=["ou", "window", "quadratic", "action_order_3", "grid", "exploration_phase"])
def test_options_the_compiled_step_cannot_express_take_the_agent_step(options):
    tracker, (run,) = _flight("compiled", options, episodes=1, duration_s=2.0)
    assert not tracker.compiled
    _, (reference,) = _flight("reference", options, episodes=1, duration_s=2.0)
    _assert_close(run.trace["cmd_x"], reference.trace["cmd_x"], "cmd_x")


def test_solves_the_compiled_solve_hands_back_go_through_the_reference_guarded_solve():
    # rcond_min = 1 refuses every matrix: the compiled solve hands each one back and
    # guarded_solve takes its regularised equations, as the interpreted step does.
    flights = []
    for step in ("compiled", "interpreted"):
        tracker = _flight(step, {}, episodes=0)[0]
        tracker.agent.options = dataclasses.replace(tracker.agent.options, rcond_min=1.0)
        scenario = load_scenario("paper_line", {"duration_s": 5.0, "settle_s": 1.0}).replace(controller_options={})
        flights.append((tracker, [run_episode(scenario, controller=tracker, seed=0)]))
    _assert_identical_flights(*flights)
    stats = flights[0][0].stats()
    assert stats["lspi_regularised_solves"] == 3 * stats["lspi_solves"] > 0  # each of the three agents, every time


def test_without_a_compiler_the_tracker_warns_and_takes_the_interpreted_step(monkeypatch):
    monkeypatch.setattr(compiled_module, "find_compiler", lambda: None)
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        tracker = _flight("compiled", {}, episodes=0)[0]
    assert not tracker.compiled and tracker.agent.kernel is not None


def test_switching_compilation_off_takes_the_interpreted_step_without_a_warning(monkeypatch):
    monkeypatch.setenv("SLUNGLOAD_COMPILE", "0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tracker = _flight("compiled", {}, episodes=0)[0]
    assert not tracker.compiled


def test_a_non_finite_estimate_is_refused_and_nothing_is_learned_from_it():
    tracker, (_run,) = _flight("compiled", {}, episodes=1, duration_s=2.0)
    before = {name: getattr(tracker.agent, name).copy() for name in ("theta", "G", "z")}
    counters = tracker.stats()
    scenario = load_scenario("paper_line")
    bad = Estimate(1.0, np.zeros(3), np.zeros(3), np.array([np.nan, 0.0, 0.0]), np.zeros(3), np.zeros(2),
                   np.zeros(2), np.full((2, 2), np.nan))
    with pytest.raises(ValueError, match="load_position_m"):
        tracker.act(1.0, bad, scenario.reference())
    assert tracker.stats() == counters
    for name, value in before.items():
        np.testing.assert_array_equal(getattr(tracker.agent, name), value)


def test_a_saved_compiled_tracker_replays_in_a_reference_tracker(tmp_path):
    tracker, _ = _flight("compiled", {}, episodes=1, duration_s=10.0)
    path = tracker.save(tmp_path / "agent.npz")
    replay = LSPITracker(tracker.model, tracker.control_dt_s, dataclasses.replace(tracker.options, step="reference"))
    replay.load(path)
    for name in ("theta", "G", "z"):
        np.testing.assert_array_equal(getattr(replay.agent, name), getattr(tracker.agent, name))


class _Wave:
    """A reference the compiled step cannot evaluate itself: it calls ``sample``."""

    def sample(self, t):
        return ReferenceSample(np.array([0.1 * np.sin(t), 0.0, 1.0]), np.array([0.1 * np.cos(t), 0.0, 0.0]),
                               np.array([-0.1 * np.sin(t), 0.0, 0.0]))


@pytest.mark.parametrize("trajectory", [{"kind": "circle", "radius_m": 0.3}, {"kind": "figure8"},
                                        {"kind": "hover", "position": [0.1, -0.2, 1.0]},
                                        {"kind": "step", "end": [0.2, 0.1, 1.0], "t_step_s": 1.0},
                                        {"kind": "lissajous"}],
                         ids=["circle", "figure8", "hover", "step", "lissajous"])
def test_compiled_step_samples_every_shipped_trajectory_as_its_sample_method_does(trajectory):
    flights = [_flight(step, {}, duration_s=4.0, trajectory=trajectory) for step in ("compiled", "interpreted")]
    _assert_identical_flights(*flights)


def test_compiled_step_calls_the_sample_method_of_any_other_reference():
    scenario = load_scenario("paper_line", {"duration_s": 4.0, "settle_s": 1.0})
    flights = []
    for step in ("compiled", "interpreted"):
        flown = scenario.replace(controller_options={"step": step})
        tracker = flown.build_controller()
        flight = simulate(flown.build_plant(), flown.build_estimator(), tracker, _Wave(), duration_s=4.0, seed=0)
        flights.append((tracker, [flight]))
    _assert_identical_flights(*flights)
    assert np.std(flights[0][1][0].trace["cmd_x"]) > 0.0


def test_the_condition_test_decides_as_lapacks_estimate_where_it_is_close():
    # Near the episode's typical rcond (about 5e-6) the cheap bound never settles the test:
    # dgecon decides, some solves pass and some are handed back, as in the interpreted step.
    flights = [_flight(step, {}, episodes=0)[0] for step in ("compiled", "interpreted")]
    scenario = load_scenario("paper_line", {"duration_s": 20.0, "settle_s": 1.0}).replace(controller_options={})
    runs = []
    for tracker in flights:
        tracker.agent.options = dataclasses.replace(tracker.agent.options, rcond_min=5e-6)
        runs.append((tracker, [run_episode(scenario, controller=tracker, seed=0)]))
    _assert_identical_flights(*runs)
    stats = runs[0][0].stats()
    assert 0 < stats["lspi_regularised_solves"] < 3 * stats["lspi_solves"]


def test_compiled_step_replays_a_learned_policy_as_the_interpreted_step_does():
    flights = []
    for step in ("compiled", "interpreted"):
        tracker, runs = _flight(step, {}, duration_s=6.0)
        tracker.learning = False
        scenario = load_scenario("paper_line", {"duration_s": 4.0, "settle_s": 1.0}).replace(controller_options={})
        flights.append((tracker, runs + [run_episode(scenario, controller=tracker, seed=5)]))
    _assert_identical_flights(*flights)


def test_compiled_step_starts_over_after_forget_and_over_several_episodes():
    flights = []
    for step in ("compiled", "interpreted"):
        tracker, runs = _flight(step, {}, episodes=2, duration_s=3.0)
        tracker.forget()
        scenario = load_scenario("paper_line", {"duration_s": 3.0, "settle_s": 1.0}).replace(controller_options={})
        flights.append((tracker, runs + [run_episode(scenario, controller=tracker, seed=7)]))
    _assert_identical_flights(*flights)


def test_compiled_step_adds_its_corrections_to_another_base_as_the_interpreted_step_does():
    flights = [_flight(step, {"base": "lqr"}, duration_s=4.0) for step in ("compiled", "interpreted")]
    _assert_identical_flights(*flights)
    assert flights[0][0].base is not None


def _estimates(steps, dt=0.05):
    """A smooth made-up flight: estimates near the line's start."""
    out = []
    for k in range(steps):
        t = k * dt
        s = np.array([np.sin(0.3 * t), np.cos(0.2 * t), np.sin(0.1 * t)])
        out.append(Estimate(t, 0.01 * s + [0.0, 0.0, 1.62], 0.01 * s, 0.01 * s + [0.0, 0.0, 1.0], 0.005 * s,
                            0.01 * s[:2], 0.02 * s[:2], np.zeros((2, 2))))
    return out


@pytest.mark.parametrize("change", [{"eps_min": 0.05}, {"forgetting": 0.999}], ids=["eps_min", "forgetting"])
def test_options_changed_mid_episode_carry_the_episode_on_as_the_interpreted_step_does(change):
    # The compiled step has the options compiled in: a change builds another and hands it the episode.
    reference = load_scenario("paper_line").reference()
    commands = {}
    for step in ("compiled", "interpreted"):
        tracker = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(step=step))
        tracker.reset(np.random.default_rng(3))
        out = []
        for k, estimate in enumerate(_estimates(120)):
            if k == 60:
                tracker.agent.options = dataclasses.replace(tracker.agent.options, **change)
            out.append(tracker.act(estimate.t_s, estimate, reference))
        commands[step] = (np.array(out), tracker)
    np.testing.assert_array_equal(commands["compiled"][0], commands["interpreted"][0])
    for name in ("theta", "G", "z"):
        np.testing.assert_array_equal(getattr(commands["compiled"][1].agent, name),
                                      getattr(commands["interpreted"][1].agent, name))


def test_without_the_python_headers_the_tracker_warns_and_takes_the_interpreted_step(monkeypatch, tmp_path):
    paths = sysconfig.get_paths()
    monkeypatch.setattr(sysconfig, "get_paths", lambda *args, **kwargs: {**paths, "include": str(tmp_path)})
    with pytest.warns(RuntimeWarning, match="no Python headers"):
        tracker = _flight("compiled", {}, episodes=0)[0]
    assert not tracker.compiled and tracker.agent.kernel is not None


def test_an_estimate_of_the_wrong_size_is_refused_with_the_sizes_it_needs():
    tracker = _flight("compiled", {}, episodes=0)[0]
    tracker.reset(np.random.default_rng(0))
    bad = Estimate(1.0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(1), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="swing_rad and swing_rate_radps 2"):
        tracker.act(1.0, bad, load_scenario("paper_line").reference())
