"""Faults a study folder survives, each ending in exactly the rows of an uninterrupted run:
SIGKILL of the whole `slungload study` process group at random instants, a disk that fills
up while a run is recorded, and a Dask worker killed in the middle of a run.

The fast versions run in the suite; the soaks (`slow` and `soak`: `make soak`, minutes each)
repeat the kills many times."""

from __future__ import annotations

import csv
import errno
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from store_study import tables

from slungload.cli import main
from slungload.errors import StoreWriteError
from slungload.studies import executor
from slungload.studies.executor import run_study
from slungload.studies.results_store import ResultsStore, format_cell, read_rows, run_folder
from slungload.studies.study import load_study

KILL_EXIT = -signal.SIGKILL


def write_study(folder: Path, seeds: int, duration_s: float, name: str = "faults.toml", **changes: Any) -> Path:
    """The store tests' study (tests/store_study.py) at 2 cable lengths (2 controllers x 2
    cables x `seeds` runs) of `duration_s` flights, with top-level `changes`, as a file."""
    data = tables(name="faults", seeds=seeds, **changes)
    data["base"]["duration_s"] = duration_s
    for sweep in data["sweep"]:
        sweep["values"] = [0.5, 0.62]
    path = folder / name
    path.write_text(tomli_w.dumps(data))
    return path


def reference(study_file: Path, out: Path) -> Path:
    """The study run once, uninterrupted, in this process (the rows do not depend on the
    worker count: tests/test_study_execution.py)."""
    run_study(load_study(study_file), out, progress=False)
    return out


def header_and_lines(out: Path) -> tuple[str, list[str]]:
    """``runs.csv``'s header and its complete data lines, each as the bytes on disk, sorted."""
    text = (out / "runs.csv").read_text()
    header, _, body = text.partition("\n")
    return header, sorted(body.splitlines(keepends=True)[: body.count("\n")])


def recorded(out: Path) -> int:
    path = out / "runs.csv"
    return max(0, path.read_bytes().count(b"\n") - 1) if path.exists() else 0


def assert_same_rows(out: Path, ref: Path) -> None:
    header, lines = header_and_lines(out)
    ref_header, ref_lines = header_and_lines(ref)
    assert header == ref_header
    keys = [r["run_key"] for r in read_rows(out / "runs.csv")]
    assert len(keys) == len(set(keys)), "a run was recorded twice"
    assert lines == ref_lines, "the rows differ from an uninterrupted run's"


def assert_committed_runs_intact(out: Path, ref: Path) -> None:
    """Every row on disk is one of the uninterrupted run's, byte for byte, once, and its
    ``trace.csv`` is complete (the row is the commit point: files first, then the row)."""
    if not (out / "runs.csv").exists():
        return
    _, lines = header_and_lines(out)
    _, ref_lines = header_and_lines(ref)
    assert len(lines) == len(set(lines)) and set(lines) <= set(ref_lines)
    for row in read_rows(out / "runs.csv"):
        folder = run_folder(row["run_key"])
        assert (out / "runs" / folder / "trace.csv").read_bytes() == (ref / "runs" / folder / "trace.csv").read_bytes()
        assert (out / "runs" / folder / "metrics.json").is_file()


def assert_same_folders(out: Path, ref: Path) -> None:
    """Each run folder holds the files an uninterrupted run leaves: nothing half-written stays."""
    def listing(root: Path) -> dict[str, set[str]]:
        return {d.name: {f.name for f in d.iterdir()} for d in (root / "runs").iterdir()}

    assert listing(out) == listing(ref)
    for folder in listing(ref):
        assert (out / "runs" / folder / "trace.csv").read_bytes() == (ref / "runs" / folder / "trace.csv").read_bytes()


# --- SIGKILL at random instants --------------------------------------------------------------


def start_study(study_file: Path, out: Path) -> subprocess.Popen:
    """`slungload study` with 2 worker processes, leading its own process group."""
    return subprocess.Popen([sys.executable, "-m", "slungload.cli", "study", str(study_file), "--out", str(out),
                             "--workers", "2", "--no-progress"], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})


@dataclass
class KillLog:
    """What `kill_and_resume` did: kills after the process had recorded a run (mid-study),
    kills before it had (while it started, opened the folder or ran its first runs), and
    the studies that ran to the end."""

    mid_study: int = 0
    early: int = 0
    completed: int = 0


def wait_or_kill(process: subprocess.Popen, until: float) -> bool:
    """Kill `process`'s whole group with SIGKILL at monotonic time `until` unless it ends
    first; True if it was killed."""
    while time.monotonic() < until:
        if process.poll() is not None:
            return False
        time.sleep(0.002)
    os.killpg(process.pid, signal.SIGKILL)
    return True


def kill_cycle(study_file: Path, out: Path, ref: Path, total: int, rng: np.random.Generator, log: KillLog,
               first_row_s: list[float], phase_s: float, early_share: float) -> bool:
    """Start the study on `out` and SIGKILL it at a random instant; True once it ran to the end.

    A share `early_share` of the starts is killed at a uniform instant before its first
    row could be expected (the last observed time to it, `first_row_s`); the others at a
    uniform instant in the `phase_s` seconds after their first new row.
    """
    before = recorded(out)
    process = start_study(study_file, out)
    started = time.monotonic()
    early = before < total and rng.random() < early_share
    if early:
        killed = wait_or_kill(process, started + rng.uniform(0.0, first_row_s[0]))
    else:
        while recorded(out) == before and process.poll() is None:
            time.sleep(0.002)
        if process.poll() is None:
            first_row_s[0] = time.monotonic() - started
        killed = wait_or_kill(process, time.monotonic() + rng.uniform(0.0, phase_s))
    stdout, stderr = process.communicate(timeout=120)
    if not killed:
        assert process.returncode == 0, stderr
        assert f"({before} already recorded)" in stdout
        log.completed += 1
        return True
    assert process.returncode == KILL_EXIT
    if recorded(out) < total:
        if early:
            log.early += 1
        else:
            log.mid_study += 1
    assert_committed_runs_intact(out, ref)
    return False


def kill_and_resume(tmp_path: Path, seeds: int, duration_s: float, kills: int, phase_s: float, seed: int,
                    early_share: float = 0.25, last_resume_in_process: bool = False) -> KillLog:
    """Kill the study at random instants and restart it on the same folder until `kills`
    kills have landed mid-study; a folder whose study ran to the end is checked against
    the uninterrupted run and the next kills go to a fresh folder. The last folder is
    then resumed to the end (by `run_study` with 2 workers if `last_resume_in_process`,
    which skips the command's start and report) and checked."""
    study_file = write_study(tmp_path, seeds, duration_s)
    ref = reference(study_file, tmp_path / "reference")
    total = load_study(study_file).n_runs
    rng = np.random.default_rng(seed)
    log, first_row_s, round_ = KillLog(), [2.0], 0
    out = tmp_path / "out0"
    while log.mid_study < kills:
        assert log.early + log.mid_study + log.completed < 4 * kills + 20, "the kills do not land mid-study"
        if kill_cycle(study_file, out, ref, total, rng, log, first_row_s, phase_s, early_share):
            assert_same_rows(out, ref)
            assert_same_folders(out, ref)
            round_ += 1
            out = tmp_path / f"out{round_}"
    before = recorded(out)
    if last_resume_in_process:
        status = run_study(load_study(study_file), out, workers=2, progress=False)
        assert status.skipped == before
    else:
        process = start_study(study_file, out)
        stdout, stderr = process.communicate(timeout=300)
        assert process.returncode == 0, stderr
        assert f"({before} already recorded)" in stdout
    log.completed += 1
    assert_same_rows(out, ref)
    assert_same_folders(out, ref)
    return log


def test_sigkill_at_random_instants_then_resume_gives_the_uninterrupted_rows(tmp_path):
    # 40 runs of 10 s flights: about 2 s of runs after a start of 2 to 5 s (imports, the
    # pool); the early kills and the command's own last resume are the soak's.
    log = kill_and_resume(tmp_path, seeds=10, duration_s=10.0, kills=3, phase_s=0.4, seed=1, early_share=0.0,
                          last_resume_in_process=True)
    assert log.mid_study == 3


@pytest.mark.slow
@pytest.mark.soak
def test_soak_fifty_sigkills_at_random_instants_lose_and_repeat_nothing(tmp_path):
    log = kill_and_resume(tmp_path, seeds=20, duration_s=10.0, kills=50, phase_s=0.6, seed=2)
    assert log.mid_study >= 50 and log.early > 0
    print(f"{log.mid_study} kills mid-study, {log.early} early, {log.completed} studies run to the end")


# --- A full disk ---------------------------------------------------------------------------


def fill_disk_at(monkeypatch: pytest.MonkeyPatch, nth: int, while_writing: str) -> list[str]:
    """Make the `nth` run the store records meet a full disk (``ENOSPC``), `while_writing`
    its files (nothing of them reaches the disk) or its row (the first half of the line
    does, as a write cut short by the disk filling up). Returns the run keys the store was
    given, in order."""
    given: list[str] = []
    write_files, record = ResultsStore.write_files, ResultsStore.record

    def full() -> OSError:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def files(store: ResultsStore, folder: str, texts: dict[str, str]) -> None:
        given.append(folder)
        if while_writing == "files" and len(given) == nth:
            raise full()
        write_files(store, folder, texts)

    def row(store: ResultsStore, values: dict[str, object]) -> None:
        if while_writing == "row" and len(given) == nth:
            buffer = io.StringIO()
            csv.writer(buffer, lineterminator="\n").writerow([format_cell(values.get(c)) for c in store.columns])
            line = buffer.getvalue().encode()
            with open(store.path, "ab") as handle:
                handle.write(line[: len(line) // 2])
            raise full()
        record(store, values)

    monkeypatch.setattr(ResultsStore, "write_files", files)
    monkeypatch.setattr(ResultsStore, "record", row)
    return given


@pytest.mark.parametrize("while_writing", ["files", "row"])
def test_a_full_disk_stops_the_study_keeps_what_is_recorded_and_a_resume_completes(tmp_path, monkeypatch,
                                                                                    while_writing):
    study_file = write_study(tmp_path, seeds=3, duration_s=1.0)
    ref = reference(study_file, tmp_path / "reference")
    _, ref_lines = header_and_lines(ref)
    out = tmp_path / "out"
    given = fill_disk_at(monkeypatch, 5, while_writing)
    with pytest.raises(StoreWriteError, match=r"cannot record run .* No space left on device; the 4 runs recorded "
                                              r"before it are kept") as caught:
        run_study(load_study(study_file), out, progress=False)
    assert isinstance(caught.value.__cause__, OSError) and caught.value.__cause__.errno == errno.ENOSPC
    assert len(given) == 5, "the study went on after the disk was full"
    _, lines = header_and_lines(out)
    assert len(lines) == 4 and set(lines) <= set(ref_lines)
    assert_committed_runs_intact(out, ref)
    monkeypatch.undo()  # space is freed
    status = run_study(load_study(study_file), out, progress=False)
    assert (status.skipped, status.ran) == (4, len(ref_lines) - 4)
    assert_same_rows(out, ref)
    assert_same_folders(out, ref)


def test_a_full_disk_while_a_run_streams_its_trace_stops_the_study_without_recording_it(tmp_path, monkeypatch):
    study_file = write_study(tmp_path, seeds=2, duration_s=1.0)
    study_file.write_text("stream_traces = true\n" + study_file.read_text())
    ref = reference(study_file, tmp_path / "reference")
    opened: list[Path] = []

    class FillsUp(executor.TraceWriter):
        """The third run's trace meets a full disk after its first row."""

        def open(self, columns: tuple[str, ...]) -> None:
            opened.append(self.path)
            super().open(columns)

        def write(self, rows: np.ndarray) -> None:
            if len(opened) == 3:
                super().write(rows[:1])
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            super().write(rows)

    monkeypatch.setattr(executor, "TraceWriter", FillsUp)
    with pytest.raises(StoreWriteError, match=r"cannot write run .*'s trace into .*: \[Errno 28\] No space left"):
        run_study(load_study(study_file), out := tmp_path / "out", progress=False)
    assert recorded(out) == 2, "the run the full disk stopped was recorded"
    assert_committed_runs_intact(out, ref)
    assert not opened[2].exists()
    monkeypatch.undo()
    assert run_study(load_study(study_file), out, progress=False).skipped == 2
    assert_same_rows(out, ref)


def test_a_full_disk_is_one_line_at_the_command_line(tmp_path, monkeypatch, capsys):
    study_file = write_study(tmp_path, seeds=3, duration_s=1.0)
    ref = reference(study_file, tmp_path / "reference")
    out = tmp_path / "out"
    command = ["study", str(study_file), "--out", str(out), "--workers", "2", "--no-progress"]
    fill_disk_at(monkeypatch, 7, "row")
    assert main(command) == 74
    stdout, stderr = capsys.readouterr()
    assert stdout == "" and stderr.count("\n") == 1 and "Traceback" not in stderr
    assert stderr.startswith("slungload: error: cannot record run ")
    assert stderr.endswith(": [Errno 28] No space left on device; the 6 runs recorded before it are kept: free space "
                           "and run the same command again to resume\n")
    assert not (out / "report.md").exists()
    assert recorded(out) == 6
    monkeypatch.undo()
    assert run_study(load_study(study_file), out, workers=2, progress=False).skipped == 6
    assert_same_rows(out, ref)


# --- A Dask worker killed mid-run ----------------------------------------------------------


@dataclass
class DaskCluster:
    address: str
    processes: list[subprocess.Popen]


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[DaskCluster]:
    """A scheduler and 2 single-threaded workers, each its own process, started as
    docs/guide/dask.md starts them (a free port instead of 8786, no dashboards)."""
    pytest.importorskip("distributed", reason="dask is an optional extra: pip install -e '.[dask]'")
    scheduler_file = tmp_path / "scheduler.json"
    # A worker holds one run at a time, so that a kill strikes only the run it executes: at
    # distributed's default saturation (1.1) a single-threaded worker also holds a queued
    # run, which each kill strikes too, and a run struck three times is given up
    # (allowed-failures) although no kill was aimed at it.
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0"}
    logs = open(tmp_path / "dask.log", "w")  # noqa: SIM115 -- open for the cluster's life, closed below
    scheduler = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                                  "--no-dashboard", "--scheduler-file", str(scheduler_file)],
                                 start_new_session=True, stdout=logs, stderr=logs, env=env)
    cluster = DaskCluster("", [scheduler])
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            assert scheduler.poll() is None and time.monotonic() < deadline, (tmp_path / "dask.log").read_text()
            time.sleep(0.05)
        cluster.address = json.loads(scheduler_file.read_text())["address"]
        cluster.processes.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "worker", cluster.address, "--nworkers", "2", "--nthreads", "1",
             "--no-dashboard"], start_new_session=True, stdout=logs, stderr=logs, env=env))
        yield cluster
    finally:
        for process in cluster.processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=30)
        logs.close()


def kill_workers_mid_run(address: str, kills: int, stop: threading.Event, killed: list[str]) -> None:
    """SIGKILL, `kills` times, the process of a worker seen executing a run (its task key
    names the run), each time one whose run was not killed before (the scheduler gives a
    task up after a few lost workers: distributed's ``allowed-failures``)."""
    import distributed

    pids: dict[str, int] = {}
    dead: set[str] = set()
    with distributed.Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
        while len(killed) < kills and not stop.is_set():
            time.sleep(0.02)
            try:
                workers = set(client.scheduler_info()["workers"]) - dead
                if not workers <= set(pids):  # a worker its nanny restarted: asked once, not before each kill
                    pids.update(client.run(os.getpid, workers=sorted(workers - set(pids))))
                stacks = client.call_stack()
            except OSError:  # a worker went away while asked (distributed's CommClosedError): ask again
                continue
            busy = [(worker, str(key)) for worker, keys in stacks.items() for key in keys
                    if str(key).startswith("run-") and str(key) not in killed and worker in pids and worker not in dead]
            if busy:
                worker, key = busy[0]
                os.kill(pids[worker], signal.SIGKILL)
                dead.add(worker)
                killed.append(key)


def kill_dask_workers(tmp_path: Path, cluster: DaskCluster, seeds: int, kills: int, duration_s: float) -> None:
    """A study of `seeds` runs of `duration_s` flights (5 ms a flown second, unloaded) on
    `cluster`, with `kills` of its workers killed mid-run: each killed run is retried and
    the rows are a single process's."""
    study_file = write_study(tmp_path, seeds, duration_s, name="dask.toml", controllers=["pd"], sweep=[])
    study = load_study(study_file)
    assert study.n_runs == seeds
    ref = reference(study_file, tmp_path / "reference")  # while the workers start
    stop, killed = threading.Event(), []
    watcher = threading.Thread(target=kill_workers_mid_run, args=(cluster.address, kills, stop, killed))
    watcher.start()
    try:
        status = run_study(study, tmp_path / "dask", scheduler=cluster.address, progress=False)
    finally:
        stop.set()
        watcher.join(timeout=60)
    assert len(killed) == kills, f"workers were seen running a run only {len(killed)} times"
    assert set(killed) <= {f"run-{spec.folder}" for spec in study.runs()}
    assert (status.ran, status.failed) == (seeds, 0), "a killed run was not retried"
    assert_same_rows(tmp_path / "dask", ref)
    assert_same_folders(tmp_path / "dask", ref)


def test_a_dask_worker_killed_mid_run_has_the_run_retried_and_recorded_once(tmp_path, dask_cluster):
    kill_dask_workers(tmp_path, dask_cluster, seeds=4, kills=1, duration_s=40.0)


@pytest.mark.slow
@pytest.mark.soak
def test_soak_dask_workers_killed_mid_run_ten_times(tmp_path, dask_cluster):
    kill_dask_workers(tmp_path, dask_cluster, seeds=30, kills=10, duration_s=100.0)
