"""Processes sharing one study folder split its runs and record each once: together they
write exactly the rows one process writes alone (docs/conventions.md "Study output folder")."""

from __future__ import annotations

import json
import multiprocessing
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from store_study import STUDY, row_lines, study

from slungload.studies.executor import execute_run, run_study
from slungload.studies.report import build_report
from slungload.studies.results_store import ResultsStore, read_rows, run_columns
from slungload.studies.run_claims import RunClaims, claim_is_stale
from slungload.studies.store_check import check_store
from slungload.studies.study import RunSpec, load_study


@pytest.fixture(scope="module")
def alone(tmp_path_factory) -> Path:
    """The study's folder as one process writes it."""
    out = tmp_path_factory.mktemp("alone")
    assert run_study(study(), out, progress=False).ran == 24
    return out


def paced_run(spec: RunSpec):
    # A pause beside each run keeps every process busy for a while, so that the processes
    # really contend for the runs however the machine schedules them.
    time.sleep(0.1)
    return execute_run(spec)


def _share(out: Path, start: multiprocessing.synchronize.Barrier, ran: multiprocessing.Queue) -> None:
    start.wait(timeout=60)
    status = run_study(study(), out, progress=False, run=paced_run)
    ran.put((status.skipped, status.ran, status.elsewhere))


def run_together(out: Path, processes: int) -> list[tuple[int, int, int]]:
    """Run the study in `processes` forked processes released at one instant; each one's
    runs recorded before it opened the folder, runs it recorded and runs it left to the others."""
    context = multiprocessing.get_context("fork")
    start, ran = context.Barrier(processes), context.Queue()
    children = [context.Process(target=_share, args=(out, start, ran)) for _ in range(processes)]
    for child in children:
        child.start()
    for child in children:
        child.join(timeout=120)
        assert child.exitcode == 0
    return [ran.get(timeout=5) for _ in children]


@pytest.mark.parametrize("processes", [2, 4])
def test_processes_started_together_split_the_runs_and_write_the_rows_of_one(tmp_path, alone, processes):
    counts = run_together(tmp_path, processes)
    keys = [row["run_key"] for row in read_rows(tmp_path / "runs.csv")]
    assert len(keys) == len(set(keys)) == 24
    assert row_lines(tmp_path) == row_lines(alone)
    assert sum(ran for _, ran, _ in counts) == 24
    assert all(ran >= 1 for _, ran, _ in counts), counts  # each took a share
    assert all(skipped + ran + elsewhere == 24 for skipped, ran, elsewhere in counts)
    assert not list((tmp_path / "claims").glob("*.claim")), "a claim outlived its recorded run"
    assert "- Runs recorded: 24 of 24 (ok 24," in build_report(tmp_path, figures=False).read_text()


def untimed_metrics(folder: Path) -> dict:
    """A run's metrics.json without its timings (wall_s, the *_us_* figures), which vary."""
    metrics = json.loads((folder / "metrics.json").read_text())
    return {k: v for k, v in metrics.items() if k != "wall_s" and not re.search(r"_us(_|$)", k)}


def test_each_run_folder_holds_what_the_single_process_wrote(tmp_path, alone):
    run_together(tmp_path, 2)
    folders = sorted(p.name for p in (alone / "runs").iterdir())
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == folders and len(folders) == 24
    for name in folders:
        shared, single = tmp_path / "runs" / name, alone / "runs" / name
        assert (shared / "trace.csv").read_bytes() == (single / "trace.csv").read_bytes()
        assert untimed_metrics(shared) == untimed_metrics(single)


def test_a_store_does_not_append_a_run_another_process_recorded_first(tmp_path):
    columns = run_columns(study().sweep_keys, "episode")
    first, second = ResultsStore(tmp_path, columns), ResultsStore(tmp_path, columns)
    row = execute_run(next(study().runs())).row
    assert first.record(row) is True
    assert second.record(row) is False
    assert len(read_rows(tmp_path / "runs.csv")) == 1
    assert second.recorded_seed(row["run_key"]) == str(row["seed"])


def test_a_row_a_killed_writer_cut_short_is_cut_off_before_the_next_append(tmp_path):
    runs = list(study().runs())
    store = ResultsStore(tmp_path, run_columns(study().sweep_keys, "episode"))
    store.record(execute_run(runs[0]).row)
    with open(tmp_path / "runs.csv", "a") as handle:
        handle.write(f"{runs[1].key},pd,fal")  # a process killed mid-append
    store.record(execute_run(runs[2]).row)
    assert [r["run_key"] for r in read_rows(tmp_path / "runs.csv")] == [runs[0].key, runs[2].key]
    assert all(len(r) == len(store.columns) and None not in r for r in read_rows(tmp_path / "runs.csv"))


def test_a_claim_is_one_processes_until_released(tmp_path):
    with RunClaims(tmp_path) as mine, RunClaims(tmp_path) as other:
        assert mine.claim("run-a")
        assert not other.claim("run-a")  # this host, a live pid: it holds
        mine.release("run-a")
        assert other.claim("run-a")
    assert not list((tmp_path / "claims").glob("*.claim")), "leaving the block releases what is held"


def _write_claim(tmp_path: Path, run: str, host: str, pid: int, age_s: float = 0.0) -> Path:
    path = tmp_path / "claims" / f"{run}.claim"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"host": host, "pid": pid, "token": "x", "lease_s": 300.0}))
    then = time.time() - age_s
    os.utime(path, (then, then))
    return path


def test_a_claim_whose_process_died_is_taken_over(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    path = _write_claim(tmp_path, "run-a", socket.gethostname(), dead.pid)
    assert claim_is_stale(path, socket.gethostname())
    with RunClaims(tmp_path) as claims:
        assert claims.claim("run-a")
        assert json.loads(path.read_text())["pid"] == os.getpid()


def test_another_hosts_claim_holds_until_its_lease_runs_out(tmp_path):
    with RunClaims(tmp_path) as claims:
        _write_claim(tmp_path, "fresh", "another-host", 1)
        assert not claims.claim("fresh")  # its pid means nothing here: only the lease counts
        _write_claim(tmp_path, "expired", "another-host", 1, age_s=301.0)
        assert claims.claim("expired")


def test_held_claims_are_renewed_and_a_taken_over_claim_is_not_released(tmp_path):
    with RunClaims(tmp_path, renew_s=0.02) as claims:
        assert claims.claim("run-a")
        path = claims.path("run-a")
        os.utime(path, (time.time() - 200.0, time.time() - 200.0))
        deadline = time.monotonic() + 10
        while time.time() - path.stat().st_mtime > 100.0:
            assert time.monotonic() < deadline, "the claim was not renewed"
            time.sleep(0.01)
        path.write_text(json.dumps({"host": "another-host", "pid": 1, "token": "theirs", "lease_s": 300.0}))
        claims.release("run-a")
        assert json.loads(path.read_text())["token"] == "theirs"


def test_a_resume_takes_over_the_claims_of_a_killed_process(tmp_path, alone):
    """A process killed mid-study leaves claims of its runs in flight; the next process
    finds their pid gone and runs them."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    for spec in list(study().runs())[:3]:
        _write_claim(tmp_path, spec.folder, socket.gethostname(), dead.pid)
    status = run_study(study(), tmp_path, progress=False)
    assert (status.ran, status.elsewhere) == (24, 0)
    assert row_lines(tmp_path) == row_lines(alone)


def test_a_live_claim_is_left_to_its_process(tmp_path, alone):
    specs = list(study().runs())
    with RunClaims(tmp_path) as other:
        assert other.claim(specs[5].folder)
        status = run_study(study(), tmp_path, progress=False)
    assert (status.ran, status.elsewhere) == (23, 1)
    assert specs[5].key not in {r["run_key"] for r in read_rows(tmp_path / "runs.csv")}
    assert run_study(study(), tmp_path, progress=False).ran == 1
    assert row_lines(tmp_path) == row_lines(alone)


def _cli_study(study_file: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "slungload.cli", "study", str(study_file), "--out", str(out),
                             "--no-progress", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})


@pytest.mark.slow
@pytest.mark.parametrize("processes", [2, 4])
def test_slungload_study_started_n_times_on_one_folder_reports_24_of_24(tmp_path, processes):
    """Real `slungload study` processes (one of them with a worker pool, whose parent takes
    the claims) on one --out, as a job array launched on a shared folder would."""
    study_file = tmp_path / "store-test.toml"
    study_file.write_text(STUDY.replace("duration_s = 1.0", "duration_s = 2.0"))
    alone, shared = tmp_path / "alone", tmp_path / "shared"
    assert run_study(load_study(study_file), alone, progress=False).ran == 24
    started = [_cli_study(study_file, shared, *(["--workers", "2"] if i == 0 else [])) for i in range(processes)]
    outputs = [p.communicate(timeout=600) for p in started]
    assert all(p.returncode == 0 for p in started), outputs
    ran = [int(re.search(r": (\d+) runs in", out).group(1)) for out, _ in outputs]
    assert sum(ran) == 24
    assert row_lines(shared) == row_lines(alone)
    assert "- Runs recorded: 24 of 24 (ok 24," in (shared / "report.md").read_text()
    check_store(shared)  # what `slungload report` checks first
