"""A study that only adds controllers, seeds or sweep values extends its folder: only the
new cells run, the rows are those of the grown study run from scratch, and the manifest
keeps the history of the study files. Any other change is refused in one line."""

from __future__ import annotations

import json

import pytest
from store_study import row_lines, study, tables

from slungload.studies.executor import execute_run, run_study
from slungload.studies.report import build_report
from slungload.studies.results_store import read_manifest, write_manifest
from slungload.studies.study import study_from_dict

ONE_CONTROLLER = ["pd"]
TWO_CONTROLLERS = ["pd", {"kind": "pd", "label": "pd-stiff", "kp_xy": 6.0}]
SWEEP = [{"key": "plant.cable_length_m", "values": [0.5, 0.62]}]


def counting():
    """A run function that remembers the keys it ran (runs go in this process: workers = 1)."""
    ran: list[str] = []

    def run(spec):
        ran.append(spec.key)
        return execute_run(spec)

    return run, ran


@pytest.mark.parametrize(("before", "after"), [
    ({"controllers": ONE_CONTROLLER}, {"controllers": TWO_CONTROLLERS}),
    ({"seeds": 1}, {"seeds": 2}),
    ({"seeds": [0]}, {"seeds": [7, 0]}),
    ({"sweep": SWEEP}, {"sweep": [{"key": "plant.cable_length_m", "values": [0.8, 0.5, 0.62]}]}),
], ids=["controller", "seed count", "seed list", "sweep value"])
def test_a_grown_study_runs_only_its_new_cells_and_gives_the_rows_of_a_fresh_run(tmp_path, before, after):
    small = {"controllers": ONE_CONTROLLER, "seeds": 1, "sweep": SWEEP}
    grown, old = study(**{**small, **after}), study(**{**small, **before})
    run_study(old, tmp_path / "grown", progress=False)
    run, ran = counting()
    status = run_study(grown, tmp_path / "grown", progress=False, run=run)
    assert sorted(ran) == sorted(set(grown.run_keys()) - set(old.run_keys()))
    assert (status.skipped, status.ran) == (old.n_runs, grown.n_runs - old.n_runs)
    run_study(grown, tmp_path / "fresh", progress=False)
    assert row_lines(tmp_path / "grown") == row_lines(tmp_path / "fresh")
    report = build_report(tmp_path / "grown", figures=False).read_text()
    assert f"- Runs recorded: {grown.n_runs} of {grown.n_runs} (ok {grown.n_runs}," in report


def test_the_manifest_keeps_the_study_files_that_built_the_folder_oldest_first(tmp_path):
    first, second = (study(controllers=controllers, seeds=1, sweep=[]) for controllers in (ONE_CONTROLLER,
                                                                                            TWO_CONTROLLERS))
    run_study(first, tmp_path, progress=False)
    run_study(first, tmp_path, progress=False)  # the same file again adds no entry
    run_study(second, tmp_path, progress=False)
    history = read_manifest(tmp_path)["history"]
    assert [entry["study_text"] for entry in history] == [first.source_text, second.source_text]
    assert [entry["runs"] for entry in history] == [first.n_runs, second.n_runs]
    assert read_manifest(tmp_path)["study_text"] == second.source_text


def test_the_file_may_change_in_layout_and_comments(tmp_path):
    run_study(study(seeds=1, sweep=[]), tmp_path, progress=False)
    data = tables(seeds=1, sweep=[])
    same = study_from_dict(data, source="store-test.toml", source_text="# reordered\n" + json.dumps(data))
    assert run_study(same, tmp_path, progress=False).ran == 0


@pytest.mark.parametrize(("change", "difference"), [
    ({"controllers": ["pd", {"kind": "pd", "label": "pd-stiff", "kp_xy": 7.0}]}, "controller 'pd-stiff' changed"),
    ({"controllers": ["pd"]}, "controller 'pd-stiff' is gone"),
    ({"seeds": [0]}, "seed 1 is gone"),
    ({"seed": 6}, "its study_seed differs"),
    ({"sweep": [{"key": "plant.cable_length_m", "values": [0.5, 0.63]}]}, "sweep plant.cable_length_m lost or "
                                                                           "changed 0.62"),
    ({"sweep": [*SWEEP, {"key": "plant.load_mass_kg", "values": [0.04]}]}, "its sweep axes differ"),
    ({"swing_bound_deg": 20.0}, "its swing_bound_deg differs"),
    ({"base": {**tables()["base"], "duration_s": 2.0}}, "its base differs"),
], ids=["options", "controller removed", "seed removed", "study seed", "sweep value changed", "axis added",
        "swing bound", "base"])
def test_any_other_change_is_refused_in_one_line_naming_it(tmp_path, change, difference):
    write_manifest(study(seeds=2, sweep=SWEEP), tmp_path)  # the folder's study: the refusal comes before any run
    changed = {"seeds": 2, "sweep": SWEEP, **change}
    with pytest.raises(ValueError, match="holds a different study") as refused:
        run_study(study(**changed), tmp_path, progress=False)
    assert difference in str(refused.value) and "\n" not in str(refused.value)
