"""The study folder checks itself: `slungload report` and every resume refuse a runs.csv
that records a run twice, records a run the study does not have, or counts an ok run
whose files are gone; `slungload repair` sets such rows aside and then the folder passes."""

from __future__ import annotations

import re

import pytest
from store_study import row_lines, study

from slungload.cli import main
from slungload.studies.executor import run_study
from slungload.studies.results_store import read_rows
from slungload.studies.store_check import REJECTED_FILE, StoreError, check_store, repair_store


def small():
    """1 controller x 3 seeds, no sweep: 3 runs."""
    return study(controllers=["pd"], seeds=3, sweep=[])


@pytest.fixture
def folder(tmp_path):
    out = tmp_path / "study"
    assert run_study(small(), out, progress=False).ran == 3
    return out


def lines(out):
    return (out / "runs.csv").read_text().splitlines(keepends=True)


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("slungload: error: "), err
    return err


def test_a_duplicated_row_is_refused_in_one_line_and_repair_makes_report_pass(folder, capsys):
    original = row_lines(folder)
    text = lines(folder)
    (folder / "runs.csv").write_text("".join([*text, text[2]]))
    assert main(["report", str(folder)]) == 2
    err = one_line_error(capsys)
    assert f"line 5 records run {read_rows(folder / 'runs.csv')[1]['run_key']!r} again (first at line 3)" in err
    assert f"slungload repair {folder}" in err
    assert main(["repair", str(folder)]) == 0
    assert "dropped 1 exact repeat" in capsys.readouterr().out
    assert row_lines(folder) == original and not (folder / REJECTED_FILE).exists()
    assert main(["report", str(folder)]) == 0
    assert "- Runs recorded: 3 of 3 (ok 3," in (folder / "report.md").read_text()


def test_a_foreign_row_is_refused_and_repair_moves_it_aside(folder, capsys):
    original = row_lines(folder)
    text = lines(folder)
    foreign = text[1].replace("pd|seed=0,pd,", "lqr|seed=0,lqr,")
    assert foreign != text[1]
    (folder / "runs.csv").write_text("".join([text[0], foreign, *text[1:]]))
    assert main(["report", str(folder)]) == 2
    assert "line 2 records run 'lqr|seed=0', which is not a run of the study" in one_line_error(capsys)
    assert main(["repair", str(folder)]) == 0
    out = capsys.readouterr().out
    assert f"moved 1 row(s) to {REJECTED_FILE} (1 not runs of the study)" in out
    assert row_lines(folder) == original
    assert (folder / REJECTED_FILE).read_text() == text[0] + foreign
    check_store(folder)


def test_resuming_a_folder_that_fails_a_check_is_refused(folder):
    text = lines(folder)
    (folder / "runs.csv").write_text("".join([*text, text[1]]))
    with pytest.raises(StoreError, match=re.escape("records run 'pd|seed=0' again (first at line 2)")):
        run_study(small(), folder, progress=False)


def test_an_ok_run_whose_trace_is_gone_is_set_aside_and_run_again(folder):
    original = row_lines(folder)
    key = read_rows(folder / "runs.csv")[1]["run_key"]
    (trace,) = [p for p in (folder / "runs").glob("*/trace.csv") if "seed=1" in p.parent.name]
    trace.unlink()
    with pytest.raises(StoreError, match=r"run 'pd\|seed=1' is ok but runs/.*/trace.csv is missing"):
        run_study(small(), folder, progress=False)
    report = repair_store(folder)
    assert report.moved == {"with files missing": 1} and report.kept == 2
    status = run_study(small(), folder, progress=False)
    assert (status.skipped, status.ran) == (2, 1)
    assert row_lines(folder) == original and trace.is_file()
    assert key in (folder / REJECTED_FILE).read_text()


def test_a_run_recorded_again_with_other_values_keeps_the_first_and_moves_the_other(folder):
    text = lines(folder)
    changed = text[1].replace(",ok,", ",failed,")
    assert changed != text[1]
    (folder / "runs.csv").write_text("".join([*text, changed]))
    report = repair_store(folder)
    assert report.moved == {"recorded again with other values": 1} and report.duplicates == 0
    assert lines(folder) == text
    check_store(folder)


def test_repair_of_a_sound_folder_changes_nothing(folder, capsys):
    before = (folder / "runs.csv").read_bytes()
    assert main(["repair", str(folder)]) == 0
    assert capsys.readouterr().out.splitlines()[0] == "nothing to repair"
    assert (folder / "runs.csv").read_bytes() == before
