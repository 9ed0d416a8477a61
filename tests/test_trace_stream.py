"""A trace streamed to disk as the flight runs (`slungload.trace_stream`): the rows are the
in-memory trace's bit for bit, the metrics summed over the chunks equal the in-memory ones,
the file is readable while it is written and is ``trace.csv`` only once complete; a flight
whose in-memory trace would exceed the limit is refused in one line; a study that streams
its traces and is killed midway resumes with no half-written trace.csv."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from slungload import compiled_loop
from slungload.bench.soak import main as soak_main
from slungload.cli import main
from slungload.closed_loop import ClosedLoop, check_flight, simulate
from slungload.metrics import StreamedMetrics, episode_metrics
from slungload.plant import DivergenceLimits, Plant
from slungload.studies import read_trace, scenario_from_dict
from slungload.studies.executor import run_study
from slungload.studies.files import trace_text
from slungload.studies.results_store import read_rows
from slungload.studies.study import load_study, study_from_dict
from slungload.trace import MAX_TRACE_BYTES, TRACE_COLUMNS, in_memory_trace_bytes
from slungload.trace_stream import TraceWriter

TIMING = ("controller_step_us_median", "controller_step_us_p95", "controller_step_us_max")

# Sensor noise with latency and dropouts, gusts and a mid-flight event: everything a chunk
# boundary could cut through.
ROUGH = {"name": "rough", "duration_s": 6.0, "settle_s": 1.0, "trajectory": {"kind": "figure8"},
         "noise": {"quad_position_std_m": 0.01, "swing_angle_std_rad": 0.02, "latency_steps": 3,
                   "dropout_prob": 0.1},
         "wind": {"gust_std_mps": 0.5}, "events": [{"t_s": 2.0, "load_mass_kg": 0.3}]}


def fly(scenario, limits=None, **options):
    plant, estimator = scenario.build_plant(), scenario.build_estimator()
    if limits is not None:
        plant = Plant(scenario.plant, control_dt_s=scenario.control_dt_s, noise=scenario.noise, wind=scenario.wind,
                      limits=limits, initial_load_position_m=scenario.reference().sample(0.0).pos)
    flown = simulate(plant, estimator, scenario.build_controller(), scenario.reference(),
                     duration_s=scenario.duration_s, seed=3, settle_s=scenario.settle_s, **options)
    return plant, estimator, flown


def assert_same_flight(a, b):
    (plant_a, estimator_a, run_a), (plant_b, estimator_b, run_b) = a, b
    assert run_a.trace.keys() == run_b.trace.keys()
    for name in run_a.trace:
        np.testing.assert_array_equal(run_a.trace[name], run_b.trace[name], err_msg=name)
    np.testing.assert_array_equal(run_a.swing_cov, run_b.swing_cov)
    assert {k: v for k, v in run_a.metrics.items() if k not in TIMING} == \
        {k: v for k, v in run_b.metrics.items() if k not in TIMING}
    assert plant_a.t == plant_b.t and plant_a.slack_steps == plant_b.slack_steps
    np.testing.assert_array_equal(plant_a.true_state, plant_b.true_state)
    np.testing.assert_array_equal(plant_a.wind_model.get_state(), plant_b.wind_model.get_state())
    for reading_a, reading_b in zip(plant_a.sensors.history, plant_b.sensors.history, strict=True):
        for channel_a, channel_b in zip(reading_a, reading_b, strict=True):
            np.testing.assert_array_equal(channel_a, channel_b)
    np.testing.assert_array_equal(estimator_a.get_state(), estimator_b.get_state())


@pytest.mark.parametrize("estimator", ["none", "kalman"])
def test_a_flight_in_chunks_is_the_flight_in_one_piece_bit_for_bit(estimator):
    scenario = scenario_from_dict({**ROUGH, "estimator": {"kind": estimator}})
    assert compiled_loop.applies(scenario.build_plant(), scenario.build_estimator(), ()) is (estimator == "none")
    whole = fly(scenario)
    seen = []
    chunked = fly(scenario, progress=lambda steps, total: seen.append((steps, total)), chunk_steps=7)
    assert_same_flight(whole, chunked)
    assert seen[-1] == (scenario.steps, scenario.steps) and seen[0] == (7, scenario.steps)


def test_a_flight_in_chunks_stops_where_the_flight_in_one_piece_diverges():
    line = {"kind": "line", "end": [3.0, 0.0, 1.0], "period_s": 8.0}
    scenario = scenario_from_dict({**ROUGH, "events": [], "trajectory": line})
    limits = DivergenceLimits(box_half_width_m=2.0)
    whole = fly(scenario, limits)
    assert whole[2].metrics["diverged"] and 5 < whole[2].metrics["steps"] < scenario.steps
    assert_same_flight(whole, fly(scenario, limits, progress=lambda *_: None, chunk_steps=5))


@pytest.mark.parametrize("estimator", ["none", "kalman"])
def test_a_streamed_trace_is_the_csv_of_the_in_memory_trace(tmp_path, estimator):
    scenario = scenario_from_dict({**ROUGH, "estimator": {"kind": estimator}})
    _, _, whole = fly(scenario)
    writer = TraceWriter(tmp_path / "trace.csv")
    _, _, streamed = fly(scenario, trace_sink=writer, chunk_steps=11)
    assert (tmp_path / "trace.csv").read_text() == trace_text(whole.trace)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trace.csv"]
    assert writer.rows_written == scenario.steps
    assert all(len(column) == 0 for column in streamed.trace.values()) and streamed.swing_cov.shape == (0, 2, 2)


def test_the_metrics_of_a_streamed_60_s_flight_equal_the_in_memory_ones(tmp_path):
    scenario = scenario_from_dict({**ROUGH, "duration_s": 60.0, "settle_s": 15.0, "events": []})
    _, _, whole = fly(scenario)
    _, _, streamed = fly(scenario, trace_sink=TraceWriter(tmp_path / "trace.csv"), chunk_steps=256)
    assert streamed.metrics.keys() == whole.metrics.keys()
    for key, value in whole.metrics.items():
        if key in TIMING:
            continue
        if isinstance(value, float):
            assert streamed.metrics[key] == pytest.approx(value, rel=1e-12, abs=0.0), key
        else:
            assert streamed.metrics[key] == value, key


def test_streamed_step_times_land_within_a_bin_of_the_exact_quantiles():
    rng = np.random.default_rng(0)
    step_us = rng.lognormal(np.log(40.0), 0.5, 5000)
    trace = {name: np.zeros(step_us.size) for name in TRACE_COLUMNS}
    accumulated = StreamedMetrics(settle_s=0.0)
    for chunk in np.array_split(np.arange(step_us.size), 7):
        accumulated.add({name: column[chunk] for name, column in trace.items()}, step_us[chunk])
    streamed = accumulated.metrics(slack_fraction=0.0, diverged=False, controller="pd", seed=0)
    exact = episode_metrics(trace, settle_s=0.0, step_us=step_us, slack_fraction=0.0, diverged=False,
                            controller="pd", seed=0)
    assert streamed["controller_step_us_max"] == exact["controller_step_us_max"]
    for key in ("controller_step_us_median", "controller_step_us_p95"):
        assert streamed[key] == pytest.approx(exact[key], rel=0.011), key


class ReadsWhileWritten:
    """A sink that reads the partial file back after each chunk the writer appends."""

    def __init__(self, writer):
        self.writer, self.seen = writer, []

    def open(self, columns):
        self.writer.open(columns)

    def write(self, rows):
        self.writer.write(rows)
        assert not self.writer.path.exists(), "trace.csv exists before the flight is over"
        self.seen.append(len(read_trace(self.writer.partial_path)["t"]))

    def close(self):
        self.writer.close()


def test_the_partial_trace_is_readable_while_written_and_is_trace_csv_only_once_complete(tmp_path):
    scenario = scenario_from_dict({**ROUGH, "duration_s": 1.0, "settle_s": 0.5, "events": []})
    sink = ReadsWhileWritten(TraceWriter(tmp_path / "trace.csv"))
    fly(scenario, trace_sink=sink, chunk_steps=20)
    assert sink.seen == [20, 40, 50]
    assert len(read_trace(tmp_path / "trace.csv")["t"]) == 50 and not sink.writer.partial_path.exists()


def test_a_partial_trace_with_a_last_line_cut_short_reads_its_whole_lines(tmp_path):
    path = tmp_path / ".trace.csv.partial"
    path.write_text("t,err\n0,0.5\n0.02,0.25\n0.04,0.1")
    np.testing.assert_array_equal(read_trace(path)["err"], [0.5, 0.25])


class Breaks:
    """A controller that fails partway through the flight."""

    def __init__(self, controller, at_s):
        self.controller, self.at_s = controller, at_s

    def __getattr__(self, name):
        return getattr(self.controller, name)

    def act(self, t, estimate, reference):
        if t >= self.at_s:
            raise RuntimeError("controller failed")
        return self.controller.act(t, estimate, reference)


def test_a_flight_that_fails_midway_leaves_no_trace_csv(tmp_path):
    scenario = scenario_from_dict({**ROUGH, "duration_s": 2.0, "events": []})
    writer = TraceWriter(tmp_path / "trace.csv")
    with pytest.raises(RuntimeError, match="controller failed"):
        simulate(scenario.build_plant(), scenario.build_estimator(), Breaks(scenario.build_controller(), 1.0),
                 scenario.reference(), duration_s=2.0, seed=0, trace_sink=writer, chunk_steps=10)
    assert not writer.path.exists()
    assert len(read_trace(writer.partial_path)["t"]) == 50  # the chunks written before the failure


def test_a_flight_whose_trace_would_not_fit_in_memory_is_refused_in_one_line():
    scenario = scenario_from_dict({**ROUGH, "duration_s": 1e7, "events": []})
    assert in_memory_trace_bytes(scenario.steps, len(TRACE_COLUMNS)) > MAX_TRACE_BYTES
    for flight in (lambda: fly(scenario),
                   lambda: ClosedLoop(scenario.build_plant(), scenario.build_estimator(), scenario.build_controller(),
                                      scenario.reference(), duration_s=1e7, seed=0)):
        started = time.perf_counter()
        with pytest.raises(ValueError) as info:
            flight()
        assert time.perf_counter() - started < 5.0, "refused only after allocating"
        text = str(info.value)
        assert "\n" not in text and "500,000,000 control steps" in text and "slungload run --stream" in text


def test_the_longest_flight_kept_in_memory_is_documented_as_8_hours_at_50_hz():
    steps = MAX_TRACE_BYTES // in_memory_trace_bytes(1, len(TRACE_COLUMNS))
    assert 8.0 < steps * 0.02 / 3600 < 9.0


@pytest.mark.parametrize("duration_s, seed, settle_s, message", [
    (math.inf, 0, 0.0, "duration_s must be a finite number >= 0 s, got inf"),
    (math.nan, 0, 0.0, "duration_s must be a finite number >= 0 s, got nan"),
    (-1.0, 0, 0.0, "duration_s must be a finite number >= 0 s, got -1.0"),
    ("10", 0, 0.0, "duration_s must be a finite number >= 0 s, got '10'"),
    (1.0, -1, 0.0, "seed must be an integer >= 0, got -1"),
    (1.0, 1.5, 0.0, "seed must be an integer >= 0, got 1.5"),
    (1.0, True, 0.0, "seed must be an integer >= 0, got True"),
    (1.0, 0, math.inf, "settle_s must be a finite number >= 0 s, got inf"),
])
def test_flight_arguments_simulate_cannot_fly_are_refused_naming_the_value(duration_s, seed, settle_s, message):
    plant = scenario_from_dict(ROUGH).build_plant()
    with pytest.raises(ValueError) as info:
        check_flight(plant, duration_s, seed, settle_s)
    assert str(info.value) == message


def test_run_stream_writes_the_episode_folder_and_shows_no_progress_off_a_terminal(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text('name = "s"\nduration_s = 2.0\n[trajectory]\nkind = "figure8"\n')
    assert main(["run", str(scenario), "--out", str(tmp_path / "streamed"), "--stream"]) == 0
    assert main(["run", str(scenario), "--out", str(tmp_path / "whole")]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert (tmp_path / "streamed" / "trace.csv").read_text() == (tmp_path / "whole" / "trace.csv").read_text()
    assert sorted(p.name for p in (tmp_path / "streamed").iterdir()) == ["metrics.json", "scenario.toml", "trace.csv"]


def test_run_refuses_a_flight_too_long_for_memory_with_exit_2(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text('name = "s"\nduration_s = 1e7\n[trajectory]\nkind = "hover"\n')
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("slungload: error: duration_s = 1e+07 s") and "--stream" in err


STUDY = {
    "name": "streamed", "controllers": ["pd", {"kind": "pd", "label": "pd-soft", "kp_xy": 2.0}], "seeds": 2,
    "base": {"duration_s": 3.0, "settle_s": 1.0, "trajectory": {"kind": "figure8"},
             "noise": {"quad_position_std_m": 0.01}},
    "sweep": [{"key": "plant.cable_length_m", "values": [0.5, 0.8]}],
}


def test_a_study_that_streams_its_traces_records_what_one_in_memory_records(tmp_path):
    for streams in (False, True):
        study = study_from_dict({**STUDY, "stream_traces": streams})
        assert run_study(study, tmp_path / str(streams), progress=False).ran == study.n_runs
    whole, streamed = (read_rows(tmp_path / name / "runs.csv") for name in ("False", "True"))
    assert [r["run_key"] for r in whole] == [r["run_key"] for r in streamed]
    for a, b in zip(whole, streamed, strict=True):
        for column, text in a.items():
            try:
                assert float(b[column]) == pytest.approx(float(text), rel=1e-12, abs=0.0), column
            except ValueError:
                assert b[column] == text, column
    for folder in (tmp_path / "False" / "runs").iterdir():
        streamed_folder = tmp_path / "True" / "runs" / folder.name
        assert (streamed_folder / "trace.csv").read_text() == (folder / "trace.csv").read_text()
        assert sorted(p.name for p in streamed_folder.iterdir()) == ["metrics.json", "trace.csv"]


def test_stream_traces_is_a_boolean_of_the_episode_protocol():
    with pytest.raises(ValueError, match="stream_traces must be true or false, got 'yes'"):
        study_from_dict({**STUDY, "stream_traces": "yes"})


# Each run flies 10 minutes (30,000 steps): long enough for the kill to land while a trace is
# being written, however loaded the machine.
KILLED_STUDY = """
name = "killed-while-streaming"
controllers = ["pd"]
seeds = 3
stream_traces = true

[base]
duration_s = 600.0
settle_s = 2.0
[base.trajectory]
kind = "figure8"
"""


def _study(study: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "slungload.cli", "study", str(study), "--out", str(out),
                             "--no-progress"], start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})


def _partials(out: Path) -> list[Path]:
    runs = out / "runs"
    return [p for p in runs.glob("*/.trace.csv.partial") if p.stat().st_size > 1000] if runs.exists() else []


@pytest.mark.slow
def test_a_study_killed_while_streaming_a_trace_resumes_and_leaves_no_half_written_trace_csv(tmp_path):
    study_file, out = tmp_path / "killed.toml", tmp_path / "out"
    study_file.write_text(KILLED_STUDY)
    first = _study(study_file, out)
    deadline = time.monotonic() + 120
    while not _partials(out):
        assert first.poll() is None, first.communicate()
        assert time.monotonic() < deadline, "no trace was ever being written"
        time.sleep(0.01)
    os.killpg(first.pid, signal.SIGKILL)
    first.wait(timeout=30)
    recorded = {row["run_key"] for row in read_rows(out / "runs.csv")}
    (cut,) = _partials(out)
    assert not (cut.parent / "trace.csv").exists(), "a half-written trace is named trace.csv"
    assert len(recorded) < 3
    second = _study(study_file, out)
    stdout, stderr = second.communicate(timeout=600)
    assert second.returncode == 0, stderr
    assert f"({len(recorded)} already recorded)" in stdout
    rows = read_rows(out / "runs.csv")
    folders = {spec.key: spec.folder for spec in load_study(study_file).runs()}
    assert sorted(r["run_key"] for r in rows) == sorted(folders)
    for row in rows:
        folder = out / "runs" / folders[row["run_key"]]
        assert not (folder / ".trace.csv.partial").exists()
        assert len(read_trace(folder / "trace.csv")["t"]) == int(row["steps"]) == 30_000


def test_the_soak_flies_its_hours_streamed_and_reports_its_peak_memory(tmp_path, capsys):
    assert soak_main(["--hours", "0.01", "--out", str(tmp_path)]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["steps"] == 1800 == len(read_trace(tmp_path / "trace.csv")["t"])
    assert figures["peak_rss_mb"] > 0.0 and figures["rms_error_after_settle_m"] > 0.0
