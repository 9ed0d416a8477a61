"""A sweep axis of named cases: each case sets several scenario keys at once, so one study can
put effects of different kinds (a delay, a wind model, a cable) side by side."""

from __future__ import annotations

import tomllib

import pytest

from slungload.errors import ConfigError
from slungload.studies.executor import run_study
from slungload.studies.results_store import read_rows
from slungload.studies.study import study_from_dict

STUDY = """
name = "cases"
seed = 5
controllers = ["pd"]
seeds = 2

[base]
duration_s = 0.4
settle_s = 0.2
[base.trajectory]
kind = "hover"
position = [0.0, 0.0, 1.0]
[base.plant]
takeoff_mass_kg = 0.545

[[sweep]]
key = "effect"
cases = [
    {name = "nominal"},
    {name = "delay 20 ms", set = {"plant.command_delay_s" = 0.02}},
    {name = "drag and latency", set = {"plant.load_drag_coeff_kgpm" = 3.6e-3, "noise.latency_steps" = 1}},
]

[[sweep]]
key = "plant.cable_length_m"
values = [0.5, 0.62]
"""


def study(**sweep_changes):
    data = tomllib.loads(STUDY)
    data["sweep"][0].update(sweep_changes)
    return data


def parse_error(data) -> str:
    with pytest.raises(ConfigError) as info:
        study_from_dict(data, source="cases.toml")
    assert "\n" not in str(info.value)
    return str(info.value)


def test_each_case_sets_its_keys_and_keeps_the_base_and_the_other_axes():
    runs = {(dict(r.condition)["effect"], dict(r.condition)["plant.cable_length_m"], r.seed_value): r
            for r in study_from_dict(study()).runs()}
    assert len(runs) == 3 * 2 * 2
    delayed = runs[("delay 20 ms", 0.5, 0)].scenario
    assert delayed["plant"] == {"takeoff_mass_kg": 0.545, "command_delay_s": 0.02, "cable_length_m": 0.5}
    both = runs[("drag and latency", 0.62, 1)].scenario
    assert both["plant"]["load_drag_coeff_kgpm"] == 3.6e-3 and both["noise"] == {"latency_steps": 1}
    assert runs[("nominal", 0.62, 0)].scenario["plant"] == {"takeoff_mass_kg": 0.545, "cable_length_m": 0.62}
    assert runs[("delay 20 ms", 0.5, 0)].key == "pd|effect=delay 20 ms|plant.cable_length_m=0.5|seed=0"


def test_the_first_case_is_the_nominal_one_unless_nominal_names_another():
    assert study_from_dict(study()).nominal["effect"] == "nominal"
    data = study()
    data["nominal"] = {"effect": "delay 20 ms"}
    assert study_from_dict(data).nominal["effect"] == "delay 20 ms"


@pytest.mark.parametrize("changes, message", [
    ({"values": [1, 2]}, "has both values and cases"),
    ({"key": "plant.effect"}, "must be a plain name, not a scenario key"),
    ({"key": "wind"}, "must be a plain name, not a scenario key"),
    ({"cases": []}, "cases must be a non-empty list"),
    ({"cases": [{"name": "a"}, {"name": "a"}]}, "names case 'a' twice"),
    ({"cases": [{"name": "a", "colour": 1}]}, "unknown key 'colour' (known: name, set)"),
    ({"cases": [{"set": {}}]}, "needs name"),
    ({"cases": [{"name": "a", "set": {"rotor.lag_s": 0.1}}]}, "'rotor' is not a scenario table"),
    ({"cases": [{"name": "a", "set": {"controller.kp_xy": 1.0}}]}, "controllers are set by 'controllers'"),
    ({"cases": [{"name": "a", "set": 3}]}, "set must be a table"),
])
def test_a_bad_axis_of_cases_is_one_line_naming_it(changes, message):
    assert message in parse_error(study(**changes))


def test_a_case_whose_settings_do_not_build_is_refused_before_any_run():
    bad = study(cases=[{"name": "half a step late", "set": {"plant.command_delay_s": 0.003}}])
    assert "whole number" in parse_error(bad)


def test_a_study_of_cases_runs_and_names_each_case_in_its_rows(tmp_path):
    data = study(cases=tomllib.loads(STUDY)["sweep"][0]["cases"][:2])
    data["sweep"] = data["sweep"][:1]
    data["seeds"] = 1
    progress = run_study(study_from_dict(data), tmp_path, progress=False)
    assert (progress.ran, progress.failed) == (2, 0)
    rows = read_rows(tmp_path / "runs.csv")
    assert sorted(r["effect"] for r in rows) == ["delay 20 ms", "nominal"]
    assert all(r["status"] == "ok" for r in rows)
