"""The episode runner, its metrics and trace (docs/conventions.md, "Episode output folder")."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from slungload.controllers import Controller
from slungload.plant import HUMMINGBIRD, Plant
from slungload.studies import (
    METRIC_KEYS,
    TRACE_COLUMNS,
    episode_metrics,
    episode_seeds,
    failure,
    load_scenario,
    read_trace,
    run_episode,
    scenario_from_dict,
    swing_violation,
    write_trace,
)

DOCUMENTED_METRICS = (
    "rms_error_m", "max_error_m", "max_error_after_settle_m", "rms_error_after_settle_m", "rms_swing_deg",
    "max_swing_deg", "control_effort", "slack_fraction", "diverged", "controller", "seed", "steps",
    "controller_step_us_median",
)
DOCUMENTED_TRACE = (
    "t", "ref_x", "ref_y", "ref_z", "load_x", "load_y", "load_z", "quad_x", "quad_y", "quad_z", "swing_x",
    "swing_y", "est_swing_x", "est_swing_y", "cmd_x", "cmd_y", "cmd_z", "err",
)

SCENARIO = scenario_from_dict({
    "name": "short", "duration_s": 2.0, "settle_s": 1.0, "seed": 4,
    "trajectory": {"kind": "circle", "center": [0.0, 0.0, 1.0], "radius_m": 0.3, "period_s": 6.0},
    "plant": {"initial_swing_deg": [4.0, -2.0]},
    "noise": {"quad_position_std_m": 0.003, "swing_angle_std_rad": 0.01, "dropout_prob": 0.1},
})


@pytest.fixture(scope="module")
def episode():
    return run_episode(SCENARIO)


def test_metric_keys_are_those_of_design_section_6():
    assert set(DOCUMENTED_METRICS) <= set(METRIC_KEYS)


def test_trace_columns_are_those_of_design_section_6():
    assert TRACE_COLUMNS == DOCUMENTED_TRACE


def test_episode_metrics_hold_every_key(episode):
    assert set(METRIC_KEYS) <= set(episode.metrics)
    assert episode.metrics["estimator"] == "finite-difference" and episode.metrics["controller"] == "pd"
    assert episode.metrics["seed"] == 4 and episode.metrics["steps"] == 100


def test_trace_has_one_row_per_control_step(episode):
    assert set(episode.trace) == set(TRACE_COLUMNS)
    for name in TRACE_COLUMNS:
        assert episode.trace[name].shape == (100,), name
    np.testing.assert_allclose(episode.trace["t"], 0.02 * np.arange(100), atol=1e-12)
    assert episode.swing_cov.shape == (100, 2, 2)


def test_trace_error_is_the_distance_of_load_to_reference(episode):
    tr = episode.trace
    ref = np.stack([tr["ref_x"], tr["ref_y"], tr["ref_z"]], axis=1)
    load = np.stack([tr["load_x"], tr["load_y"], tr["load_z"]], axis=1)
    np.testing.assert_allclose(tr["err"], np.linalg.norm(ref - load, axis=1), atol=1e-12)
    np.testing.assert_allclose(ref[10], SCENARIO.reference().sample(0.2).pos, atol=1e-12)


def test_trace_vehicle_is_one_cable_length_from_the_load(episode):
    tr = episode.trace
    gap = np.stack([tr["quad_x"] - tr["load_x"], tr["quad_y"] - tr["load_y"], tr["quad_z"] - tr["load_z"]], axis=1)
    np.testing.assert_allclose(np.linalg.norm(gap, axis=1), HUMMINGBIRD.cable_length_m, rtol=1e-9)


def test_trace_starts_at_the_initial_swing_and_records_the_estimate(episode):
    tr = episode.trace
    np.testing.assert_allclose(np.degrees([tr["swing_x"][0], tr["swing_y"][0]]), [4.0, -2.0], atol=1e-9)
    # The estimate is the noisy camera reading (pass-through), about 0.01 rad from the truth.
    residual = np.concatenate([tr["est_swing_x"] - tr["swing_x"], tr["est_swing_y"] - tr["swing_y"]])
    assert 0.005 < np.std(residual) < 0.02


def test_episode_is_deterministic_per_seed(episode):
    again = run_episode(SCENARIO)
    for name in TRACE_COLUMNS:
        np.testing.assert_array_equal(again.trace[name], episode.trace[name], err_msg=name)


def test_seed_argument_overrides_the_scenario_seed(episode):
    other = run_episode(SCENARIO, seed=5)
    assert other.metrics["seed"] == 5
    assert not np.array_equal(other.trace["est_swing_x"], episode.trace["est_swing_x"])


def test_episode_seeds_are_independent_streams():
    plant_rng, controller_rng, estimator_rng = episode_seeds(3)
    assert len({plant_rng.random(), controller_rng.random(), estimator_rng.random()}) == 3
    again, _, _ = episode_seeds(3)
    assert again.random() == episode_seeds(3)[0].random()


def test_episode_seeds_keep_the_plant_and_controller_streams_of_two_children():
    # The estimator's stream was added as a third child; the first two must not move.
    plant_seq, controller_seq = np.random.SeedSequence(3).spawn(2)
    plant_rng, controller_rng, _ = episode_seeds(3)
    assert plant_rng.random() == np.random.default_rng(plant_seq).random()
    assert controller_rng.random() == np.random.default_rng(controller_seq).random()


def test_given_controller_is_the_one_used():
    class Zero(Controller):
        name = "zero"

        def reset(self, rng):
            pass

        def act(self, t, estimate, reference):
            return np.zeros(3)

    controller = Zero()
    result = run_episode(SCENARIO, controller=controller)
    assert result.controller is controller and result.metrics["controller"] == "zero"
    assert np.all(result.trace["cmd_x"] == 0.0)


def test_trace_csv_reads_back(episode, tmp_path):
    write_trace(episode.trace, tmp_path / "trace.csv")
    back = read_trace(tmp_path / "trace.csv")
    assert tuple(back) == TRACE_COLUMNS
    for name in TRACE_COLUMNS:
        np.testing.assert_allclose(back[name], episode.trace[name], rtol=1e-8, atol=1e-12, err_msg=name)


# -- metrics of a hand-made trace -------------------------------------------------------------
def synthetic_trace() -> dict[str, np.ndarray]:
    t = 0.5 * np.arange(8)  # 0.0 ... 3.5 s
    zeros = np.zeros(8)
    err = np.array([4.0, 3.0, 2.0, 1.0, 0.3, 0.4, 0.0, 0.0])
    # The load at the origin, its reference 0.6 err along x and 0.8 err along z.
    return {"t": t, "err": err, "swing_x": np.radians([3.0] * 8), "swing_y": np.radians([4.0] * 8),
            "cmd_x": np.full(8, 1.0), "cmd_y": np.full(8, 2.0), "cmd_z": zeros,
            "ref_x": 0.6 * err, "ref_y": zeros, "ref_z": 0.8 * err, "load_x": zeros, "load_y": zeros, "load_z": zeros}


def metrics_of(trace, settle_s=2.0, **overrides):
    kwargs = dict(settle_s=settle_s, step_us=np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0]),
                  slack_fraction=0.25, diverged=False, controller="pd", seed=1)
    kwargs.update(overrides)
    return episode_metrics(trace, **kwargs)


def test_errors_over_the_whole_episode():
    m = metrics_of(synthetic_trace())
    assert m["max_error_m"] == 4.0
    assert m["rms_error_m"] == pytest.approx(np.sqrt((16 + 9 + 4 + 1 + 0.09 + 0.16) / 8))


def test_after_settle_metrics_use_only_t_at_or_after_settle_s():
    m = metrics_of(synthetic_trace(), settle_s=2.0)  # samples at t = 2.0, 2.5, 3.0, 3.5
    assert m["max_error_after_settle_m"] == 0.4
    assert m["rms_error_after_settle_m"] == pytest.approx(np.sqrt((0.09 + 0.16) / 4))


def test_error_after_settle_splits_into_horizontal_and_vertical_parts():
    m = metrics_of(synthetic_trace(), settle_s=2.0)
    assert m["rms_xy_error_after_settle_m"] == pytest.approx(0.6 * m["rms_error_after_settle_m"])
    assert m["rms_z_error_after_settle_m"] == pytest.approx(0.8 * m["rms_error_after_settle_m"])


def test_after_settle_metrics_are_none_without_samples():
    m = metrics_of(synthetic_trace(), settle_s=10.0)
    assert m["max_error_after_settle_m"] is None and m["rms_error_after_settle_m"] is None
    assert m["rms_xy_error_after_settle_m"] is None and m["rms_z_error_after_settle_m"] is None


def test_swing_metric_is_the_magnitude_in_degrees():
    m = metrics_of(synthetic_trace())
    assert m["max_swing_deg"] == pytest.approx(5.0) and m["rms_swing_deg"] == pytest.approx(5.0)


def test_control_effort_is_the_mean_squared_command():
    assert metrics_of(synthetic_trace())["control_effort"] == pytest.approx(5.0)


def test_bookkeeping_metrics_are_passed_through():
    m = metrics_of(synthetic_trace(), diverged=True)
    assert (m["slack_fraction"], m["diverged"], m["controller"], m["seed"], m["steps"]) == (0.25, True, "pd", 1, 8)
    assert m["controller_step_us_median"] == 45.0 and m["controller_step_us_max"] == 80.0
    assert m["controller_step_us_p95"] == pytest.approx(np.percentile(np.arange(10.0, 81.0, 10.0), 95))


def test_failure_is_divergence_or_any_slack_cable():
    assert not failure(diverged=False, slack_fraction=0.0)
    assert failure(diverged=True, slack_fraction=0.0)
    assert failure(diverged=False, slack_fraction=1e-4)


def test_swing_violation_is_the_largest_excess_and_the_time_above_the_bound():
    trace = {"swing_x": np.radians([0.0, 3.0, 12.0, 0.0, 9.0]), "swing_y": np.radians([0.0, 4.0, 5.0, 0.0, 0.0])}
    # magnitudes 0, 5, 13, 0, 9 deg; above 8 deg: 13 (excess 5) and 9 (excess 1), 2 steps of 0.02 s.
    excess, seconds = swing_violation(trace, bound_deg=8.0, dt_s=0.02)
    assert excess == pytest.approx(5.0) and seconds == pytest.approx(0.04)
    assert swing_violation(trace, bound_deg=20.0, dt_s=0.02) == (0.0, 0.0)


# -- slack cable --------------------------------------------------------------------------------
class Push(Controller):
    """A constant command (m/s^2)."""

    name = "push"

    def __init__(self, command):
        self.command = np.asarray(command, dtype=float)

    def reset(self, rng):
        pass

    def act(self, t, estimate, reference):
        return self.command.copy()


def test_plant_counts_inner_steps_with_negative_tension():
    # A 70 deg swing with the vehicle tilting 60 deg towards the load: the thrust has a component
    # along the cable, more than the load's weight can hold taut, so the cable goes slack.
    plant = Plant(HUMMINGBIRD.replace(max_tilt_deg=60.0), initial_load_position_m=(0, 0, 1), initial_swing_deg=(70, 0))
    plant.reset(np.random.default_rng(0))
    negative = inner = 0
    while not plant.diverged and plant.t < 1.0:
        plant.step(np.array([15.0, 0.0, 0.0]))
        negative += int(np.sum(plant.tension_N < 0))
        inner += plant.tension_N.size
    assert negative > 0
    assert plant.slack_fraction == negative / inner


def test_slack_fraction_reaches_the_metrics():
    scenario = scenario_from_dict({"duration_s": 1.0, "trajectory": {"kind": "hover", "position": [0.0, 0.0, 1.0]},
                                   "plant": {"max_tilt_deg": 60.0, "initial_swing_deg": [70.0, 0.0]}})
    plant = scenario.build_plant()
    result = run_episode(scenario, controller=Push([15.0, 0.0, 0.0]), plant=plant)
    assert result.metrics["slack_fraction"] > 0.0
    assert result.metrics["slack_fraction"] == plant.slack_fraction


def test_taut_cable_has_no_slack(episode):
    assert episode.metrics["slack_fraction"] == 0.0


# -- README and user-guide examples -----------------------------------------------------------------
ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
SCENARIO_GUIDE = ROOT / "docs" / "guide" / "scenario.md"


def doc_blocks(path: Path, section: str, language: str) -> list[str]:
    """The fenced `language` code blocks of the section titled `section` of the Markdown file `path`."""
    body = path.read_text().split(f"\n## {section}\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(rf"^```{language}\n(.*?)^```", body, flags=re.S | re.M)


def test_the_guides_scenario_example_is_a_valid_scenario(tmp_path):
    (block,) = doc_blocks(SCENARIO_GUIDE, "From the command line", "toml")
    path = tmp_path / "guide.toml"
    path.write_text(block)
    scenario = load_scenario(path)
    assert scenario.plant.cable_length_m == 0.5 and scenario.model.cable_length_m == 0.62


def test_the_readmes_python_example_and_the_guides_run(capsys):
    (readme_block,) = doc_blocks(README, "Use it from Python", "python")
    # The guide shows the README's example by inclusion, between these markers, then its own.
    assert "<!-- python-example -->\n```python\n" + readme_block + "```\n<!-- /python-example -->" in README.read_text()
    assert ":start-after: <!-- python-example -->" in SCENARIO_GUIDE.read_text()
    guide_blocks = doc_blocks(SCENARIO_GUIDE, "From Python", "python")
    blocks = [(README, readme_block)] + [(SCENARIO_GUIDE, b) for b in guide_blocks]
    assert len(blocks) >= 2
    for path, block in blocks:
        exec(compile(block, str(path), "exec"), {"__name__": "doc_example"})
    printed = [float(line) for line in capsys.readouterr().out.split()]
    # Each example prints a tracking error of the load (m): LQR and PD keep it to centimetres.
    assert len(printed) == len(blocks) and all(0.0 <= e < 0.05 for e in printed)
