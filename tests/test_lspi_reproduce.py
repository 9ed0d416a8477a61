"""`slungload reproduce`: the protocol (judging apart from tuning, noise, the base with
learning off), progress, parallel runs, and the claims table it writes."""

import re

import numpy as np
import pytest

from slungload.cli import main
from slungload.config import from_mapping
from slungload.controllers import LQROptions, PDOptions
from slungload.controllers.lspi import tracker_options_from_table
from slungload.estimate import Estimate
from slungload.studies import load_scenario, run_episode
from slungload.studies.reproduce import (
    JUDGING_SEEDS,
    TUNING_SEEDS,
    VERDICTS,
    ReproduceOptions,
    Trial,
    TrialRunner,
    base_controller,
    learning_off,
    learning_seeds,
    with_judging_noise,
)
from slungload.studies.study import load_study


def test_reproduce_refuses_an_out_path_that_is_a_file_in_one_line(tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("")
    assert main(["reproduce", "--out", str(target)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"slungload: error: --out {target} exists and is not a folder"]


@pytest.mark.parametrize("key, value", [("seeds", 1), ("learning_episodes", 0), ("timing_steps", 0),
                                        ("workers", 0), ("duration_s", 20.0), ("seeds", True)])
def test_reproduce_options_refuse_a_bad_value_naming_the_key(key, value):
    with pytest.raises(ValueError, match=f"^{key} must be"):
        ReproduceOptions(**{key: value})


def test_reproduce_refuses_zero_workers_in_one_line(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--workers", "0"]) == 2
    assert capsys.readouterr().err.strip() == "slungload: error: workers must be an integer >= 1, got 0"


def test_judging_seeds_tuning_seeds_and_learning_seeds_never_meet():
    learning = {s for seed in JUDGING_SEEDS for s in learning_seeds(seed, 8)}
    assert not set(JUDGING_SEEDS) & set(TUNING_SEEDS)
    assert not learning & (set(JUDGING_SEEDS) | set(TUNING_SEEDS))


def test_tuning_study_runs_on_the_tuning_seeds_and_not_on_the_held_out_trajectory():
    study = load_study("lspi-tuning")
    assert study.seeds == TUNING_SEEDS
    assert study.base["name"] == "paper_line"


def test_tuning_study_ships_paper_lines_tracker_and_its_base():
    # If paper_line's [controller] changes, catalog/lspi-tuning.toml's "shipped" and "base" must follow.
    line = load_scenario("paper_line")
    controllers = {c.label: c for c in load_study("lspi-tuning").controllers}
    assert tracker_options_from_table(controllers["shipped"].options) == line.controller_options
    base_kind, base_options = base_controller(line.controller_options)
    assert controllers["base"].kind == base_kind
    assert from_mapping(PDOptions, controllers["base"].options, "controller") == base_options


def test_held_out_figure8_flies_paper_lines_tracker_at_its_rate():
    line, held_out = load_scenario("paper_line"), load_scenario("paper_figure8")
    assert held_out.trajectory["kind"] == "figure8"
    assert (held_out.controller_kind, held_out.controller_options) == (line.controller_kind, line.controller_options)
    assert (held_out.control_dt_s, held_out.duration_s, held_out.settle_s) == (line.control_dt_s, line.duration_s,
                                                                               line.settle_s)


def test_light_noise_is_added_only_where_a_scenario_has_none():
    line, added = with_judging_noise(load_scenario("paper_line"))
    assert added and line.noise.swing_angle_std_rad > 0 and line.noise.load_position_std_m > 0
    noisy = load_scenario("paper_noise_cable")
    kept, added = with_judging_noise(noisy)
    assert not added and kept.noise == noisy.noise


def test_light_noise_keeps_the_real_plants_latency():
    real, added = with_judging_noise(load_scenario("paper_lissajous_real"))
    assert added and real.noise.latency_steps == 1


def test_learning_off_flies_the_trackers_pd_base_with_its_gains():
    line = load_scenario("paper_line")
    base = learning_off(line)
    assert base.controller_kind == "pd"
    assert base.controller_options == PDOptions(feedforward=False)
    assert (base.noise, base.trajectory) == (line.noise, line.trajectory)


def test_base_controller_reads_a_base_table_with_its_kind():
    options = tracker_options_from_table({"base": {"kind": "lqr", "q_load": 2.0}, "gamma": 0.9})
    assert base_controller(options) == ("lqr", LQROptions(q_load=2.0))
    options = tracker_options_from_table({"base": "lqr", "base_options": {"q_load": 2.0}})
    assert base_controller(options) == ("lqr", LQROptions(q_load=2.0))


def test_base_controller_of_a_pd_base_joins_top_level_gains_and_base_options():
    options = {"feedforward": False, "base": "pd", "base_options": {"kp_xy": 3.0}, "gamma": 0.9}
    assert base_controller(tracker_options_from_table(options)) == ("pd", PDOptions(feedforward=False, kp_xy=3.0))


def _tracker_scenario(base):
    line = load_scenario("paper_line").replace(duration_s=1.0, settle_s=0.5)
    return line.replace(controller_options={**line.controller_table(), "base": base})


def test_learning_off_of_a_pd_base_has_the_trackers_pd_gains():
    scenario = _tracker_scenario({"kind": "pd", "kp_xy": 3.0, "feedforward": False})
    tracker, base = scenario.build_controller(), learning_off(scenario).build_controller()
    assert base.options == tracker.options.base


def test_learning_off_of_an_lqr_base_commands_what_the_trackers_base_commands():
    scenario = _tracker_scenario({"kind": "lqr"})
    tracker, base = scenario.build_controller(), learning_off(scenario).build_controller()
    flight = run_episode(learning_off(scenario))
    reference = scenario.reference()
    for controller in (tracker.base, base):
        controller.reset(np.random.default_rng(0))
    for k in (0, 5, 10):
        tr = flight.trace
        estimate = Estimate(tr["t"][k], np.array([tr[f"quad_{c}"][k] for c in "xyz"]), np.zeros(3),
                            np.array([tr[f"load_{c}"][k] for c in "xyz"]), np.zeros(3),
                            np.array([tr["swing_x"][k], tr["swing_y"][k]]), np.zeros(2), np.full((2, 2), np.nan))
        assert np.array_equal(tracker.base.act(tr["t"][k], estimate, reference),
                              base.act(tr["t"][k], estimate, reference))


def _short_trials():
    scenario = load_scenario("paper_line").replace(duration_s=1.0, settle_s=0.5)
    return [Trial(scenario, seed, (), None, "Fig. 5: short") for seed in (0, 1)]


def test_progress_shows_runs_done_of_the_total_and_the_claim_being_measured(capsys):
    with TrialRunner(progress=True, total=2) as runner:
        runner.run(_short_trials())
    err = capsys.readouterr().err
    assert re.search(r"Fig\. 5: short.*2/2", err)


def test_parallel_runs_give_the_same_flights_in_the_same_order_as_serial_runs():
    with TrialRunner() as serial:
        one = serial.run(_short_trials())
    with TrialRunner(workers=2) as parallel:
        two = parallel.run(_short_trials())
    assert [r.metrics["seed"] for r in two] == [0, 1]
    assert [r.metrics["rms_error_m"] for r in one] == [r.metrics["rms_error_m"] for r in two]


@pytest.mark.slow
def test_reduced_reproduce_writes_the_figures_and_a_claims_row_per_claim_with_learner_base_and_verdict(tmp_path):
    assert main(["reproduce", "--out", str(tmp_path), "--quick", "--workers", "2", "--no-progress"]) == 0
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert figures == ["fig4_paper_figure8_online.png", "fig4_paper_line_online.png",
                       "fig5a_paper_figure8_trials_online.png", "fig5a_paper_line_trials_online.png",
                       "fig5b_paper_figure8_trials_frozen.png", "fig5b_paper_line_trials_frozen.png",
                       "fig6_noise_cable.png", "fig7_sim_to_real.png"]
    text = (tmp_path / "claims.md").read_text()
    assert "Reduced run" in text and "seed values 100-119" in text and "paper_figure8 was never tuned on" in text
    table = text.split("## Claims")[1].split("## Per seed")[0]
    header, _, *rows = [line for line in table.splitlines() if line.startswith("|")]
    assert header == "| claim | paper | judged on | learner | base (learning off) | verdict |"
    # Per trajectory (tuning, held out) x protocol (online, frozen): Fig. 5 and the gain
    # over the base; then Fig. 6 (bounded, resumes), Fig. 7 and the timing.
    assert len(rows) == 2 * 2 * 2 + 2 + 1 + 1
    for row in rows:
        cells = [cell.strip() for cell in re.split(r"(?<!\\)\|", row.strip()[1:-1])]
        assert len(cells) == 6 and cells[3] and cells[4] and cells[5] in VERDICTS, row
    assert sum("online" in row for row in rows) >= 4 and sum("frozen after 1" in row for row in rows) == 4
