"""A study's controller entry may name its own estimator, which replaces the base's in its runs."""

from __future__ import annotations

import tomllib

import pytest

from slungload.errors import ConfigError
from slungload.studies.executor import run_study
from slungload.studies.results_store import read_rows
from slungload.studies.scenario import scenario_from_dict
from slungload.studies.study import study_from_dict

STUDY = """
name = "own-estimators"
seed = 5
seeds = 1
controllers = [
    "lqr",
    {kind = "geometric", estimator = "kalman"},
    {kind = "lqr", label = "lqr-ukf", estimator = {kind = "ukf", accel_psd_m2ps3 = 0.02}},
    {kind = "lspi", estimator = "kalman"},
]

[base]
duration_s = 0.4
settle_s = 0.2
[base.trajectory]
kind = "hover"
position = [0.0, 0.0, 1.0]
[base.noise]
quad_position_std_m = 0.002
swing_angle_std_rad = 0.005
[base.estimator]
kind = "none"

[[sweep]]
key = "plant.cable_length_m"
values = [0.5, 0.62]
"""


def study(**changes):
    data = tomllib.loads(STUDY)
    data.update(changes)
    return study_from_dict(data, source="own.toml")


def error(**changes) -> str:
    with pytest.raises(ConfigError) as caught:
        study(**changes)
    message = str(caught.value)
    assert "\n" not in message
    return message


def test_an_entry_estimator_replaces_the_base_estimator_in_its_runs_only():
    estimators = {run.controller: run.scenario["estimator"] for run in study().runs()}
    assert estimators["lqr"] == {"kind": "none"}
    assert estimators["geometric"] == {"kind": "kalman"}
    assert estimators["lqr-ukf"] == {"kind": "ukf", "accel_psd_m2ps3": 0.02}
    built = scenario_from_dict(next(r for r in study().runs() if r.controller == "lqr-ukf").scenario)
    assert built.estimator_kind == "ukf" and built.estimator_options.kalman.accel_psd_m2ps3 == 0.02


def test_a_learners_off_row_takes_the_learners_estimator():
    runs = {run.controller: run for run in study().runs()}
    assert runs["lspi.off"].scenario["estimator"] == runs["lspi"].scenario["estimator"] == {"kind": "kalman"}
    assert {spec.label: spec.estimator for spec in study().controllers}["lspi.off"] == {"kind": "kalman"}


def test_rows_without_an_own_estimator_keep_their_run_keys():
    data = tomllib.loads(STUDY)
    data["controllers"] = ["lqr"]
    alone = [run.key for run in study_from_dict(data, source="own.toml").runs()]
    assert alone == [run.key for run in study().runs() if run.controller == "lqr"]
    assert alone[0] == "lqr|plant.cable_length_m=0.5|seed=0"


def test_runs_csv_records_each_rows_estimator(tmp_path):
    run_study(study(controllers=["lqr", {"kind": "geometric", "estimator": "kalman"}]), tmp_path, progress=False)
    estimators = {row["controller"]: row["estimator"] for row in read_rows(tmp_path / "runs.csv")}
    assert estimators == {"lqr": "finite-difference", "geometric": "kalman"}


@pytest.mark.parametrize("estimator, message", [
    (3, "controllers #1 estimator must be an estimator kind or a table with kind"),
    ({"accel_psd_m2ps3": 1.0}, "controllers #1 estimator must be an estimator kind or a table with kind"),
    ("magic", "[estimator] unknown kind 'magic'"),
    ({"kind": "kalman", "accel_psd_m2ps3": -1.0}, "[estimator] accel_psd_m2ps3 must be positive, got -1.0"),
])
def test_a_bad_entry_estimator_is_one_line(estimator, message):
    assert message in error(controllers=[{"kind": "lqr", "estimator": estimator}])


def test_an_adaptive_entry_needs_an_identifying_estimator():
    message = error(controllers=[{"kind": "lqr", "adaptive": True, "estimator": "kalman"}])
    assert "[controller] adaptive = true needs an estimator that identifies the model" in message
    assert "[estimator] kind 'kalman' identifies nothing" in message


def test_an_own_estimator_and_a_sweep_of_the_estimator_are_refused_together():
    sweeps = tomllib.loads(STUDY)["sweep"] + [{"key": "estimator.kind", "values": ["none", "kalman"]}]
    assert "names its own estimator, which the sweep of 'estimator.kind' would override" in error(sweep=sweeps)
