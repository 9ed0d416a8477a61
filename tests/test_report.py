"""The study report: confidence intervals, the non-overlap rule, the advantage table and
rebuilding the report from a folder's runs.csv and traces alone."""

from __future__ import annotations

import shutil
import tomllib

import numpy as np
import pytest
from scipy import stats

from slungload.studies.executor import run_study
from slungload.studies.report import Interval, advantage_table, build_report, ci95, compare, load_results
from slungload.studies.study import study_from_dict

STUDY = """
name = "report-test"
seed = 5
controllers = [{kind = "pd", label = "lspi"}, {kind = "pd", label = "pd-soft", kp_xy = 1.0, kd_xy = 1.5}]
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


def test_disjoint_intervals_make_a_claim_lower_wins():
    low, high = Interval(1.0, 0.9, 1.1, 5), Interval(2.0, 1.8, 2.2, 5)
    assert compare("mpc", low, "pd", high) == "mpc beats pd"
    assert compare("pd", high, "mpc", low) == "mpc beats pd"


def test_overlapping_intervals_are_no_significant_difference():
    a, b = Interval(1.0, 0.8, 1.25, 5), Interval(1.4, 1.2, 1.6, 5)
    assert compare("a", a, "b", b) == "no significant difference"


def test_a_single_seed_is_not_enough_to_claim():
    assert compare("a", Interval(1.0, float("nan"), float("nan"), 1), "b", Interval(9.0, 8.0, 10.0, 4)).startswith(
        "not enough")


def test_cells_hold_the_mean_and_ci_of_their_seeds(folder):
    results = load_results(folder)
    condition = (("plant.cable_length_m", "0.5"),)
    values = [float(r["rms_error_m"]) for r in results.cell("pd-soft", condition)]
    assert len(values) == 3
    assert results.interval("pd-soft", condition, "rms_error_m") == ci95(values)


def test_advantage_is_the_paired_ratio_to_lspi(folder):
    results = load_results(folder)
    line = next(a for a in advantage_table(results) if a.condition == (("plant.cable_length_m", "0.62"),))
    assert (line.controller, line.reference) == ("pd-soft", "lspi")
    by_seed = {r["seed_value"]: float(r["rms_error_after_settle_m"]) for r in results.cell("lspi", line.condition)}
    ratios = [float(r["rms_error_after_settle_m"]) / by_seed[r["seed_value"]]
              for r in results.cell("pd-soft", line.condition)]
    assert line.ratio == ci95(ratios)


def test_report_rebuilds_from_runs_csv_and_traces_alone(folder, tmp_path):
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(folder / "runs.csv", copy / "runs.csv")
    shutil.copytree(folder / "runs", copy / "runs")
    report = build_report(copy)
    text = report.read_text()
    assert "## Advantage: rms_error_after_settle_m relative to lspi" in text
    assert "## Claims" in text and "cable_length_m = 0.62 (nominal)" in text
    for name in ("metrics_vs_plant_cable_length_m.png", "box_rms_error_after_settle_m.png",
                 "nominal_time_histories.png", "lspi_learning_curve.png"):
        assert (copy / "figures" / name).stat().st_size > 1000
        assert f"figures/{name}" in text
    assert build_report(folder).read_text().split("## Figures")[0].split("## Advantage")[1] == \
        text.split("## Figures")[0].split("## Advantage")[1]


def test_report_of_a_folder_without_runs_csv_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="no runs.csv"):
        build_report(tmp_path)
