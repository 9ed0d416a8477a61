"""The study report: confidence intervals, the best-baseline advantage matrices, the gain
of learning, failure rates and CVaR, the slack flag, the figures, and rebuilding the
report from a folder's runs.csv and traces alone."""

from __future__ import annotations

import csv
import io
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from slungload.studies.executor import run_study
from slungload.studies.report import build_report
from slungload.studies.report_figures import varying_metrics
from slungload.studies.report_markdown import render_markdown
from slungload.studies.results_store import run_columns
from slungload.studies.study import study_from_dict
from slungload.studies.study_results import (
    Interval,
    advantage_matrix,
    best_baseline,
    ci95,
    condition_label,
    cvar,
    failure_rate,
    learning_gain,
    load_results,
    value_names,
    verdict,
)

STUDY = """
name = "report-test"
seed = 5
controllers = ["pd", {kind = "pd", label = "pd-soft", kp_xy = 1.0, kd_xy = 1.5}, "lspi"]
seeds = 3

[base]
duration_s = 1.5
settle_s = 0.5
[base.trajectory]
kind = "line"
start = [-1.0, -1.0, 1.0]
end = [1.0, 1.0, 1.0]
period_s = 20.0
[base.noise]
quad_position_std_m = 0.02

[[sweep]]
key = "plant.cable_length_m"
values = [0.5, 0.62]
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    run_study(study_from_dict(tomllib.loads(STUDY), source="report-test.toml", source_text=STUDY), out,
              progress=False)
    return out


def test_ci95_matches_scipy_t_interval():
    x = np.array([0.12, 0.15, 0.11, 0.19, 0.14, 0.13])
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    ci = ci95(x)
    assert ci.n == 6 and ci.mean == pytest.approx(x.mean())
    assert (ci.lo, ci.hi) == (pytest.approx(lo, rel=1e-12), pytest.approx(hi, rel=1e-12))


def test_ci95_of_one_sample_has_no_interval_and_skips_missing_values():
    ci = ci95([0.3, None, float("nan")])
    assert ci.n == 1 and ci.mean == 0.3 and not ci.known


def test_a_ratio_interval_wholly_below_one_is_better_above_is_worse():
    assert verdict(Interval(0.5, 0.4, 0.6, 5)) == "better"
    assert verdict(Interval(1.5, 1.2, 1.8, 5)) == "worse"


def test_a_ratio_interval_that_holds_one_is_no_significant_difference():
    assert verdict(Interval(0.9, 0.7, 1.1, 5)) == "no significant difference"


def test_a_single_seed_is_not_enough_to_judge():
    assert verdict(Interval(0.5, float("nan"), float("nan"), 1)) == "not enough seeds"


def test_cvar_at_one_half_is_the_mean_of_the_worse_half_of_the_seeds():
    assert cvar([1.0, 4.0, 2.0, 3.0]) == pytest.approx(3.5)
    # Odd count: the worst value in full and half of the next (mass 1.5 of 3 samples).
    assert cvar([1.0, 2.0, 3.0]) == pytest.approx((3.0 + 0.5 * 2.0) / 1.5)
    assert cvar([2.0, 2.0, None, float("nan")]) == pytest.approx(2.0)


def test_cvar_is_at_least_the_mean_and_at_most_the_worst():
    x = np.random.default_rng(0).lognormal(size=11)
    assert x.mean() <= cvar(x) <= x.max()


# -- synthetic study folders ---------------------------------------------------------------------
def write_rows(folder: Path, rows: list[dict]) -> None:
    """A runs.csv of hand-made rows for one sweep key ``plant.cable_length_m``."""
    columns = run_columns(("plant.cable_length_m",), "episode")
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        full = {c: "" for c in columns}
        full.update({"oracle": "false", "learns": "false", "status": "ok", "nominal": "true",
                     "plant.cable_length_m": "0.62", "slack_fraction": "0.0", "failure": "0"})
        full.update({k: str(v) for k, v in row.items()})
        full["run_key"] = f"{full['controller']}|seed={full['seed_value']}"
        writer.writerow(full)
    (folder / "runs.csv").write_text(buffer.getvalue())


def synthetic(folder: Path, errors: dict[str, list[float]], **roles: dict) -> None:
    rows = []
    for controller, values in errors.items():
        for seed, value in enumerate(values):
            rows.append({"controller": controller, "seed_value": seed, "rms_error_after_settle_m": value,
                         **roles.get(controller, {})})
    write_rows(folder, rows)


def test_best_baseline_excludes_oracles_and_learners(tmp_path):
    synthetic(tmp_path, {"pd": [3.0, 3.1, 2.9], "lqr": [2.0, 2.1, 1.9], "lqr-oracle": [0.5, 0.6, 0.4],
                         "lspi": [1.0, 1.1, 0.9]},
              **{"lqr-oracle": {"oracle": "true"}, "lspi": {"learns": "true"}})
    results = load_results(tmp_path)
    assert results.baselines == ("pd", "lqr")
    (row,) = advantage_matrix(results)
    assert row.best == best_baseline(results, row.condition, "rms_error_after_settle_m") == "lqr"
    assert set(row.ratios) == {"pd", "lqr-oracle", "lspi"}


def test_advantage_is_paired_by_seed_against_the_best_baseline(tmp_path):
    synthetic(tmp_path, {"pd": [2.0, 4.0, 3.0], "mpc": [1.0, 3.0, 1.5]})
    (row,) = advantage_matrix(load_results(tmp_path))
    assert row.best == "mpc"
    assert row.ratios["pd"] == ci95([2.0, 4.0 / 3.0, 2.0])


def test_matrix_cells_carry_the_ratio_its_interval_and_the_verdict_mark(tmp_path):
    synthetic(tmp_path, {"pd": [2.0, 2.2, 2.1, 1.9], "lspi": [1.0, 1.1, 1.0, 0.9], "lqr": [2.1, 2.0, 2.3, 2.0]},
              lspi={"learns": "true"})
    text = render_markdown(load_results(tmp_path), [])
    matrix = text.split("### rms_error_after_settle_m")[1].split("\n\n")[1]
    header, _, cells = matrix.splitlines()
    assert header == "| condition | best baseline | pd | lspi [learns] | lqr |"
    cells = [c.strip() for c in cells.strip("|").split("|")]
    lspi = ci95([1.0 / 2.0, 1.1 / 2.2, 1.0 / 2.1, 0.9 / 1.9])
    assert cells[:3] == ["cable_length_m = 0.62", "pd", "best baseline"]
    assert cells[3] == f"{lspi.mean:.3f} [{lspi.lo:.3f}, {lspi.hi:.3f}] ▼"
    assert "▼" not in cells[4] and "▲" not in cells[4]


def test_gain_of_learning_pairs_each_learner_with_its_own_off_row(tmp_path):
    synthetic(tmp_path, {"pd": [2.0, 2.0], "lspi": [1.0, 3.0], "lspi.off": [2.0, 2.0]},
              lspi={"learns": "true"}, **{"lspi.off": {"off_of": "lspi"}})
    results = load_results(tmp_path)
    assert results.off_row("lspi") == "lspi.off"
    assert learning_gain(results) == {"lspi": [ci95([0.5, 1.5])]}
    assert "| condition | lspi vs lspi.off |" in render_markdown(results, [])


def test_failure_rate_counts_divergence_and_slack_among_finished_runs(tmp_path):
    write_rows(tmp_path, [
        {"controller": "pd", "seed_value": 0, "rms_error_after_settle_m": 1.0},
        {"controller": "pd", "seed_value": 1, "rms_error_after_settle_m": 1.0, "slack_fraction": 0.01,
         "failure": 1},
        {"controller": "pd", "seed_value": 2, "status": "diverged", "failure": 1},
        {"controller": "pd", "seed_value": 3, "status": "failed", "failure": ""},
    ])
    results = load_results(tmp_path)
    assert failure_rate(results, "pd", results.conditions[0]) == (2, 3)


def test_runs_with_a_slack_cable_are_flagged(tmp_path):
    write_rows(tmp_path, [
        {"controller": "pd", "seed_value": 0, "rms_error_after_settle_m": 1.0},
        {"controller": "pd", "seed_value": 1, "rms_error_after_settle_m": 1.2, "slack_fraction": 0.01,
         "failure": 1},
        {"controller": "mpc", "seed_value": 0, "rms_error_after_settle_m": 2.0},
        {"controller": "mpc", "seed_value": 1, "rms_error_after_settle_m": 2.0},
    ])
    text = render_markdown(load_results(tmp_path), [])
    assert "## Runs with a slack cable" in text and "pd|seed=1" in text
    assert "best baseline †1" in text


def test_metrics_that_do_not_vary_are_left_out_of_the_figures(tmp_path):
    write_rows(tmp_path, [{"controller": "pd", "seed_value": s, "rms_error_after_settle_m": 1.0 + s,
                           "rms_swing_deg": 2.0, "extra": f'{{"solver_failures": 0, "updates": {s}}}'}
                          for s in range(3)])
    metrics = varying_metrics(load_results(tmp_path))
    assert "rms_error_after_settle_m" in metrics and "updates" in metrics
    assert "rms_swing_deg" not in metrics and "solver_failures" not in metrics


def test_cells_hold_the_mean_and_ci_of_their_seeds(folder):
    results = load_results(folder)
    condition = (("plant.cable_length_m", "0.5"),)
    values = [float(r["rms_error_m"]) for r in results.cell("pd-soft", condition)]
    assert len(values) == 3
    assert results.interval("pd-soft", condition, "rms_error_m") == ci95(values)


def test_a_learning_entry_gets_its_off_row_in_the_folder(folder):
    results = load_results(folder)
    assert results.controllers == ("pd", "pd-soft", "lspi", "lspi.off")
    assert results.learns("lspi") and not results.learns("lspi.off") and results.off_row("lspi") == "lspi.off"


def test_report_rebuilds_from_runs_csv_and_traces_alone(folder, tmp_path):
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(folder / "runs.csv", copy / "runs.csv")
    shutil.copytree(folder / "runs", copy / "runs")
    report = build_report(copy)
    text = report.read_text()
    assert "## Advantage over the best baseline" in text and "### rms_error_after_settle_m" in text
    assert "## Gain of learning" in text and "## Failures and worst case" in text
    for name in ("summary.png", "metrics_vs_plant_cable_length_m.png", "box_rms_error_after_settle_m.png",
                 "nominal_time_histories.png", "lspi_learning_curve.png"):
        assert (copy / "figures" / name).stat().st_size > 1000
        assert f"figures/{name}" in text
    assert text.split("![", 1)[1].startswith("summary](figures/summary.png)")
    assert build_report(folder).read_text().split("## Figures")[0].split("## Advantage")[1] == \
        text.split("## Figures")[0].split("## Advantage")[1]


def test_report_of_a_folder_without_runs_csv_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no runs\.csv"):
        build_report(tmp_path)


def test_swept_tables_are_named_by_their_kind_where_that_tells_them_apart():
    line, eight = "{end=[1.0],kind=line,period_s=20.0}", "{amplitude_m=2.0,kind=figure8,period_s=9.0}"
    conditions = [(("trajectory", line), ("plant.cable_length_m", "0.4")),
                  (("trajectory", eight), ("plant.cable_length_m", "0.4"))]
    assert value_names(conditions) == {line: "line", eight: "figure8"}
    assert condition_label(conditions[1], value_names(conditions)) == "trajectory = figure8, cable_length_m = 0.4"
    slow = "{kind=line,period_s=40.0}"
    assert value_names([(("trajectory", line),), (("trajectory", slow),)]) == {}
