"""The `slungload` command: the episode folder of `run`, overrides, bad input, `bench`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from slungload.cli import main
from slungload.controllers import PDOptions
from slungload.studies import METRIC_KEYS, TRACE_COLUMNS, load_scenario, read_trace

SCENARIO = """\
name = "cli"
duration_s = 2.0
settle_s = 1.0
seed = 1

[trajectory]
kind = "line"
start = [0.0, 0.0, 1.0]
end = [0.5, 0.5, 1.0]
period_s = 8.0

[noise]
swing_angle_std_rad = 0.01

[controller]
kind = "pd"
kp_xy = 5.0
"""


def slungload(*args: str) -> subprocess.CompletedProcess:
    """Run the command in a fresh process, as a user would."""
    return subprocess.run([sys.executable, "-m", "slungload.cli", *args], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "cli.toml"
    path.write_text(SCENARIO)
    return path


@pytest.fixture(scope="module")
def run_folder(scenario_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "episode"
    result = slungload("run", str(scenario_file), "--out", str(out))
    assert result.returncode == 0, result.stderr
    return out, result


def test_run_prints_one_summary_line(run_folder):
    out, result = run_folder
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cli: pd seed 1: ok") and str(out) in lines[0]


def test_run_writes_metrics_with_every_key(run_folder):
    out, _ = run_folder
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(METRIC_KEYS) <= set(metrics)
    assert metrics["steps"] == 100 and metrics["seed"] == 1 and metrics["diverged"] is False


def test_run_writes_the_trace_with_every_column(run_folder):
    out, _ = run_folder
    assert (out / "trace.csv").read_text().splitlines()[0] == ",".join(TRACE_COLUMNS)
    trace = read_trace(out / "trace.csv")
    assert all(trace[c].shape == (100,) for c in TRACE_COLUMNS)


def test_run_writes_the_resolved_scenario_that_loads_back(run_folder, scenario_file):
    out, _ = run_folder
    assert load_scenario(out / "scenario.toml") == load_scenario(scenario_file)
    assert "inner_dt_s" in (out / "scenario.toml").read_text()  # defaults are written out


def test_run_writes_the_figures(run_folder):
    out, _ = run_folder
    for name in ("path_xy.png", "error_swing.png"):
        data = (out / "figures" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_seed_and_controller_options_override_the_file(scenario_file, tmp_path, capsys):
    assert main(["run", str(scenario_file), "--out", str(tmp_path), "--seed", "7", "--controller", "pd"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["seed"] == 7 and metrics["controller"] == "pd"
    resolved = load_scenario(tmp_path / "scenario.toml")
    # --controller replaces the whole [controller] table, options included.
    assert resolved.seed == 7 and resolved.controller_kind == "pd" and resolved.controller_options == PDOptions()


def test_unknown_controller_kind_on_the_command_line_is_reported(scenario_file, tmp_path, capsys):
    assert main(["run", str(scenario_file), "--out", str(tmp_path), "--controller", "bangbang"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("slungload: error: [controller] unknown kind 'bangbang'") and err.count("\n") == 1


BAD_INPUT = [
    ("unknown key", "[plant]\ncable_lenght_m = 0.5\n", "slungload: error: [plant] unknown key 'cable_lenght_m'"),
    ("negative mass", "[plant]\nload_mass_kg = -0.1\n",
     "slungload: error: [plant] load_mass_kg must be positive, got -0.1"),
    ("broken TOML", "[plant\n", "slungload: error: "),
]


def bad_scenario(tmp_path: Path, extra: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text('duration_s = 1.0\n[trajectory]\nkind = "hover"\n' + extra)
    return path


def test_bad_scenario_exits_2_with_one_line_and_no_traceback_in_a_real_process(tmp_path):
    _, extra, message = BAD_INPUT[0]
    result = slungload("run", str(bad_scenario(tmp_path, extra)), "--out", str(tmp_path / "out"))
    assert result.returncode == 2
    assert result.stderr.startswith(message) and result.stderr.count("\n") == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("extra, message", [(e, m) for _, e, m in BAD_INPUT], ids=[w for w, _, _ in BAD_INPUT])
def test_bad_scenario_exits_2_with_one_line(extra, message, tmp_path, capsys):
    assert main(["run", str(bad_scenario(tmp_path, extra)), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, message", [
    (["run", "no_such_scenario", "--out", "x"], "slungload: error: no scenario file 'no_such_scenario'"),
    (["run", "line"], "slungload: error: slungload run: the following arguments are required: --out"),
    (["run", "line", "--out", "x", "--seed", "abc"], "slungload: error: slungload run: argument --seed: invalid int"),
    (["fly"], "slungload: error: slungload: argument command: invalid choice: 'fly'"),
])
def test_bad_command_line_exits_2_with_one_line(args, message, capsys):
    with pytest.raises(SystemExit) as info:
        code = main(args)
        raise SystemExit(code)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1, err


@pytest.mark.slow
def test_bench_plant_writes_the_real_time_factor_and_the_machine(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--only", "plant", "--json", str(path)]) == 0
    figures = json.loads(path.read_text())
    assert figures["sim_realtime_factor_pd"] > 0
    assert {"processor", "cores"} <= set(figures["machine"])
    assert "sim_realtime_factor_pd" in capsys.readouterr().out


def test_bench_refuses_an_unknown_group(capsys):
    assert main(["bench", "--only", "nothing"]) == 2
    assert capsys.readouterr().err.startswith("slungload: error: unknown benchmark group 'nothing'")
