"""`slungload study` and `slungload report` at the command line: bad input is one line, exit 2."""

from __future__ import annotations

import sys

import pytest

from slungload.cli import main


def test_bad_study_file_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('controllers = ["pd"]\nseeds = 0\nbase = "line"\n')
    assert main(["study", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("slungload: error: bad.toml: seeds must be") and err.count("\n") == 1


def test_unknown_study_name_is_exit_2(tmp_path, capsys):
    assert main(["study", "no-such-study", "--out", str(tmp_path)]) == 2
    assert "no study file 'no-such-study'" in capsys.readouterr().err


def test_zero_workers_is_exit_2(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text('controllers = ["pd"]\nseeds = 1\n[base]\nduration_s = 0.2\n[base.trajectory]\n'
                     'kind = "hover"\nposition = [0.0, 0.0, 1.0]\n')
    assert main(["study", str(study), "--out", str(tmp_path / "out"), "--workers", "0"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err


def test_report_of_a_folder_that_is_not_a_study_is_exit_2(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "has no runs.csv" in capsys.readouterr().err


def test_study_command_writes_the_folder_and_prints_the_report_path(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text('controllers = ["pd"]\nseeds = 2\n[base]\nduration_s = 0.4\n[base.trajectory]\n'
                     'kind = "hover"\nposition = [0.0, 0.0, 1.0]\n')
    out = tmp_path / "out"
    assert main(["study", str(study), "--out", str(out), "--no-progress"]) == 0
    assert f"report: {out / 'report.md'}" in capsys.readouterr().out
    assert {p.name for p in out.iterdir()} >= {"runs.csv", "report.md", "figures", "manifest.json", "runs"}


def test_demo_with_no_seeds_is_exit_2(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--seeds", "0"]) == 2
    assert "--seeds" in capsys.readouterr().err


@pytest.mark.parametrize("option", [["--dask-local", "1"], ["--scheduler", "tcp://127.0.0.1:8786"]])
def test_a_dask_option_without_dask_installed_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, option):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` raises ImportError
    study = tmp_path / "s.toml"
    study.write_text('controllers = ["pd"]\nseeds = 1\n[base]\nduration_s = 0.2\n[base.trajectory]\n'
                     'kind = "hover"\nposition = [0.0, 0.0, 1.0]\n')
    assert main(["study", str(study), "--out", str(tmp_path / "out"), "--no-progress", *option]) == 2
    err = capsys.readouterr().err
    assert err.startswith("slungload: error: --scheduler/--dask-local need dask") and err.count("\n") == 1
