"""Study execution: identical rows whatever the backend, fault isolation, divergence, resume."""

from __future__ import annotations

import contextlib
import os
import signal
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from slungload.controllers import CONTROLLERS, Controller
from slungload.metrics import axis_errors
from slungload.studies.executor import execute_run, freeze, run_study
from slungload.studies.results_store import ResultsStore, read_rows, run_columns
from slungload.studies.study import study_from_dict

TINY = """
name = "tiny"
seed = 11
controllers = ["pd", {kind = "pd", label = "pd-stiff", kp_xy = 6.0}]
seeds = 2

[base]
duration_s = 1.0
settle_s = 0.4
[base.trajectory]
kind = "line"
start = [-1.0, -1.0, 1.0]
end = [1.0, 1.0, 1.0]
period_s = 20.0
[base.noise]
quad_position_std_m = 0.01

[[sweep]]
key = "plant.cable_length_m"
values = [0.5, 0.62]
"""


class _Raises(Controller):
    """Fails mid-episode when told a long cable: a controller bug in one condition."""

    name = "test-raise"

    def __init__(self, cable_length_m: float):
        self.cable_length_m = cable_length_m

    def reset(self, rng):
        pass

    def act(self, t, estimate, reference):
        if self.cable_length_m > 0.7 and t > 0.1:
            raise RuntimeError("solver exploded\nsecond line")
        return np.zeros(3)


class _Pushes(Controller):
    """Accelerates the vehicle along +x without end, so the load leaves the 100 m box."""

    name = "test-push"

    def reset(self, rng):
        pass

    def act(self, t, estimate, reference):
        return np.array([15.0, 0.0, 0.0])


class _SwallowsCtrlC(Controller):
    """Interrupted mid-episode (SIGINT to its own process) inside a call that turns the
    KeyboardInterrupt into an ordinary error, as a native solver may."""

    name = "test-swallow"

    def reset(self, rng):
        pass

    def act(self, t, estimate, reference):
        if t > 0.1:
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1.0)  # the interrupt lands here
            except BaseException as exc:  # noqa: BLE001 -- the behaviour under test
                raise RuntimeError(f"solver interrupted: {exc!r}") from None
        return np.zeros(3)


@pytest.fixture(autouse=True)
def _test_kinds():
    """This module's controllers, registered for its tests only: registered at import they
    would be there for every test of the process, and the scenario fuzz test (which draws
    from the registered kinds) would fly ``test-exit``, which ends the pytest process."""
    with contextlib.ExitStack() as stack:
        for kind, factory in [("test-swallow", lambda options, context: _SwallowsCtrlC()),
                              ("test-raise", lambda options, context: _Raises(context.model.cable_length_m)),
                              ("test-push", lambda options, context: _Pushes()),
                              ("test-exit", lambda options, context: _Exits())]:
            stack.enter_context(CONTROLLERS.registered(kind, factory))
        yield


def tiny(**changes):
    data = tomllib.loads(TINY)
    data.update(changes)
    return study_from_dict(data, source="tiny.toml", source_text=repr(sorted(data.items())))


def sorted_rows(out: Path) -> list[dict[str, str]]:
    return sorted(read_rows(out / "runs.csv"), key=lambda r: r["run_key"])


def test_serial_run_records_every_run_once_with_its_trace(tmp_path):
    study = tiny()
    status = run_study(study, tmp_path, progress=False)
    rows = sorted_rows(tmp_path)
    assert status.ran == study.n_runs == len(rows) == 8
    assert {r["status"] for r in rows} == {"ok"}
    for spec in study.runs():
        assert (tmp_path / "runs" / spec.folder / "trace.csv").is_file()
    assert (tmp_path / "manifest.json").is_file()


def test_seeds_change_the_noise_and_the_metrics(tmp_path):
    run_study(tiny(), tmp_path, progress=False)
    pd_nominal = [r for r in sorted_rows(tmp_path) if r["controller"] == "pd" and r["nominal"] == "true"]
    assert len(pd_nominal) == 2 and pd_nominal[0]["rms_error_m"] != pd_nominal[1]["rms_error_m"]


def test_one_and_two_workers_give_identical_rows(tmp_path):
    study = tiny()
    run_study(study, tmp_path / "w1", workers=1, progress=False)
    run_study(study, tmp_path / "w2", workers=2, progress=False)
    assert sorted_rows(tmp_path / "w1") == sorted_rows(tmp_path / "w2")


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_rows_as_serial(tmp_path):
    pytest.importorskip("distributed", reason="dask is an optional extra: pip install -e '.[dask]'")
    study = tiny(seeds=1)
    run_study(study, tmp_path / "serial", progress=False)
    run_study(study, tmp_path / "dask", dask_local=1, progress=False)
    assert sorted_rows(tmp_path / "serial") == sorted_rows(tmp_path / "dask")


def test_a_run_that_raises_is_recorded_failed_and_the_study_goes_on(tmp_path):
    study = tiny(controllers=["pd", "test-raise"], sweep=[{"key": "model.cable_length_m", "values": [0.5, 0.9]}])
    status = run_study(study, tmp_path, progress=False)
    rows = sorted_rows(tmp_path)
    failed = [r for r in rows if r["status"] == "failed"]
    assert status.failed == len(failed) == 2
    assert all(r["controller"] == "test-raise" and r["model.cable_length_m"] == "0.9" for r in failed)
    assert failed[0]["message"] == "RuntimeError: solver exploded second line"
    assert len([r for r in rows if r["status"] == "ok"]) == 6


def test_a_diverged_run_is_recorded_diverged_with_its_reason(tmp_path):
    study = tiny(controllers=["test-push"], sweep=[], seeds=1, base={
        "duration_s": 4.0, "trajectory": {"kind": "hover", "position": [99.0, 0.0, 1.0]}})
    run_study(study, tmp_path, progress=False)
    (row,) = sorted_rows(tmp_path)
    assert row["status"] == "diverged" and "box" in row["message"]
    assert int(row["steps"]) < 200


def test_resume_skips_recorded_runs_and_repeats_none(tmp_path):
    study = tiny()
    specs = list(study.runs())
    store = ResultsStore(tmp_path, run_columns(study.sweep_keys, study.protocol))
    for spec in specs[:3]:
        outcome = execute_run(spec)
        store.write_files(outcome.folder, outcome.files)
        store.record(outcome.row)
    status = run_study(study, tmp_path, progress=False)
    assert (status.skipped, status.ran) == (3, 5)
    keys = [r["run_key"] for r in read_rows(tmp_path / "runs.csv")]
    assert sorted(keys) == sorted(s.key for s in specs)


def test_a_row_cut_short_by_a_kill_is_dropped_and_rerun(tmp_path):
    study = tiny()
    run_study(study, tmp_path, progress=False)
    path = tmp_path / "runs.csv"
    text = path.read_text()
    path.write_text(text[: len(text) - 20])
    status = run_study(study, tmp_path, progress=False)
    assert status.ran == 1
    assert sorted_rows(tmp_path) == sorted(read_rows_from_text(text), key=lambda r: r["run_key"])


def read_rows_from_text(text: str) -> list[dict[str, str]]:
    import csv
    import io
    return list(csv.DictReader(io.StringIO(text)))


def test_a_folder_of_another_study_is_refused(tmp_path):
    # More seeds would grow the folder (tests/test_store_growth.py); a longer flight changes every run.
    run_study(tiny(seeds=1), tmp_path, progress=False)
    with pytest.raises(ValueError, match="holds a different study"):
        run_study(tiny(seeds=1, base={"duration_s": 2.0, "settle_s": 0.4,
                                      "trajectory": {"kind": "hover", "position": [0.0, 0.0, 1.0]}}),
                  tmp_path, progress=False)


def test_recording_a_run_twice_is_refused(tmp_path):
    study = tiny()
    store = ResultsStore(tmp_path, run_columns(study.sweep_keys, study.protocol))
    row = execute_run(next(study.runs())).row
    store.record(row)
    with pytest.raises(ValueError, match="already recorded"):
        store.record(row)


def test_sim_to_real_learns_replays_on_the_simulation_and_on_the_real_plant(tmp_path):
    study = tiny(controllers=["pd"], seeds=1, protocol="sim-to-real", sweep=[],
                 replay={"plant": {"load_mass_kg": 0.06}, "noise": {"latency_steps": 1}})
    run_study(study, tmp_path, progress=False)
    (row,) = sorted_rows(tmp_path)
    assert row["status"] == "ok"
    # PD does not learn: its frozen replay on the simulation repeats the learning episode exactly,
    # while the real plant (heavier load, latency) flies differently.
    assert row["sim_rms_error_after_settle_m"] == row["learn_rms_error_after_settle_m"]
    assert row["rms_error_after_settle_m"] != row["sim_rms_error_after_settle_m"]
    assert float(row["sim_real_quad_path_diff_max_m"]) > 0
    folder = tmp_path / "runs" / next(study.runs()).folder
    assert {p.name for p in folder.iterdir()} >= {"trace.csv", "learn_trace.csv", "sim_trace.csv"}


def test_freeze_turns_learning_off():
    class Learner:
        learning = True

    learner = Learner()
    freeze(learner)
    assert learner.learning is False


def test_axis_errors_split_the_error_after_settle_into_horizontal_and_vertical():
    n = 4
    trace = {"t": np.arange(n) * 1.0, "ref_x": np.full(n, 1.0), "ref_y": np.zeros(n), "ref_z": np.ones(n),
             "load_x": np.array([9.0, 9.0, 0.0, 0.0]), "load_y": np.zeros(n), "load_z": np.array([0.0, 0.0, 0.5, 1.5])}
    xy, z = axis_errors(trace, settle_s=2.0)
    assert xy == pytest.approx(1.0) and z == pytest.approx(0.5)
    assert axis_errors(trace, settle_s=10.0) == (None, None)


class _Exits(Controller):
    """Kills its own process mid-episode, as a crash in native code would."""

    name = "test-exit"

    def reset(self, rng):
        pass

    def act(self, t, estimate, reference):
        import os
        os._exit(3)


def test_a_worker_process_that_dies_fails_its_own_run_only_and_the_study_goes_on(tmp_path):
    study = tiny(controllers=["pd", "test-exit"])
    status = run_study(study, tmp_path, workers=2, progress=False)
    rows = sorted_rows(tmp_path)
    assert sorted(r["run_key"] for r in rows) == sorted(s.key for s in study.runs())
    exits = [r for r in rows if r["controller"] == "test-exit"]
    assert all(r["status"] == "failed" and "worker lost" in r["message"] for r in exits)
    assert status.failed == len(exits) == 4
    assert all(r["status"] == "ok" for r in rows if r["controller"] == "pd")


def test_resuming_a_folder_whose_seeds_were_derived_differently_is_refused(tmp_path):
    study = tiny(seeds=1)
    run_study(study, tmp_path, progress=False)
    path = tmp_path / "runs.csv"
    spec = next(study.runs())
    path.write_text(path.read_text().replace(f",{spec.seed},", ",12345,", 1))
    with pytest.raises(ValueError, match="with seed 12345"):
        run_study(study, tmp_path, progress=False)


def test_a_runs_row_and_metrics_json_hold_failure_and_the_swing_violation(tmp_path):
    import json

    study = tiny(swing_bound_deg=0.5, seeds=1)
    run_study(study, tmp_path, progress=False)
    spec = next(study.runs())
    row = next(r for r in read_rows(tmp_path / "runs.csv") if r["run_key"] == spec.key)
    metrics = json.loads((tmp_path / "runs" / spec.folder / "metrics.json").read_text())
    # The line's start swings the load past 0.5 deg; nothing diverges, the cable stays taut.
    assert row["failure"] == "0" and metrics["failure"] == 0
    assert float(row["swing_excess_max_deg"]) == pytest.approx(metrics["max_swing_deg"] - 0.5)
    assert 0.0 < float(row["swing_over_bound_s"]) <= study.base["duration_s"]
    assert metrics["swing_bound_deg"] == 0.5 and row["oracle"] == "false" and row["learns"] == "false"


def test_a_diverged_run_counts_as_a_failure(tmp_path):
    study = tiny(controllers=["test-push"], sweep=[], seeds=1, base={
        "duration_s": 4.0, "trajectory": {"kind": "hover", "position": [99.0, 0.0, 1.0]}})
    run_study(study, tmp_path, progress=False)
    (row,) = read_rows(tmp_path / "runs.csv")
    assert row["status"] == "diverged" and row["failure"] == "1"


def test_a_ctrl_c_that_a_library_swallows_still_stops_the_study_and_its_run_is_not_recorded(tmp_path):
    study = tiny(controllers=["pd", "test-swallow"], seeds=1)
    # A suite started as a background job inherits SIGINT ignored, and then no Ctrl-C can
    # arrive: give this test the handler of an interactive run.
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        status = run_study(study, tmp_path, progress=False)
    finally:
        after = signal.signal(signal.SIGINT, inherited)
    rows = read_rows(tmp_path / "runs.csv")
    assert status.interrupted
    assert [r["controller"] for r in rows] == ["pd"] and rows[0]["status"] == "ok"
    assert after is signal.default_int_handler
