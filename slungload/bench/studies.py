"""Studies: headline-study wall time, speed-up of 2 local workers over 1, where a run's
time goes (plant, controller, estimator, trace formatting, I/O), and peak RSS of a study
of 100 and of 1,000 tiny runs (each measured in a fresh subprocess, serial, so the main
process holds every in-flight result)."""

from __future__ import annotations

import cProfile
import os
import pstats
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

from slungload.controllers import controller_kinds
from slungload.studies.executor import execute_run, run_study
from slungload.studies.report import build_report
from slungload.studies.results_store import ResultsStore, run_columns
from slungload.studies.study import Study, study_from_dict, study_path

_PARTS = {"plant": ("simulator.py", "step"), "controller": (None, "act"), "estimator": (None, "update"),
          "trace formatting": ("executor.py", "trace_csv")}

_RSS_SCRIPT = """
import resource, sys, tempfile
from slungload.studies.executor import run_study
from slungload.studies.study import study_from_dict
n = int(sys.argv[1])
study = study_from_dict({
    "name": "rss", "controllers": ["pd"], "seeds": n,
    "base": {"duration_s": 0.2, "trajectory": {"kind": "hover", "position": [0.0, 0.0, 1.0]}},
}, source="rss.toml", source_text=f"rss {n}")
with tempfile.TemporaryDirectory() as out:
    status = run_study(study, out, progress=False)
    assert status.ran == n
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def headline(seeds: int | None = None) -> Study:
    """The catalog's headline study, with the controllers registered here (and fewer seeds if asked)."""
    path = study_path("headline")
    data = tomllib.loads(path.read_text())
    data["controllers"] = [c for c in data["controllers"] if c in controller_kinds()]
    if seeds is not None:
        data["seeds"] = seeds
    return study_from_dict(data, base_dir=path.parent, source=str(path), source_text=repr(data))


def _wall(study: Study, workers: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        run_study(study, out, workers=workers, progress=False)
        return time.perf_counter() - started


def _time_split(study: Study) -> str:
    """Shares of one run per controller at the nominal condition: compute split by cProfile,
    I/O (the run's files and its fsync'd row) timed directly, both against unprofiled wall time."""
    specs = [s for s in study.runs() if s.nominal and s.seed_value == study.seeds[0]]
    started = time.perf_counter()
    outcomes = [execute_run(spec) for spec in specs]
    compute_s = time.perf_counter() - started
    profile = cProfile.Profile()
    profile.enable()
    for spec in specs:
        execute_run(spec)
    profile.disable()
    with tempfile.TemporaryDirectory() as out:
        store = ResultsStore(out, run_columns(study.sweep_keys, study.protocol))
        started = time.perf_counter()
        for outcome in outcomes:
            store.write_files(outcome.folder, outcome.files)
            store.record(outcome.row)
        io_s = time.perf_counter() - started
    total = 0.0
    parts = dict.fromkeys(_PARTS, 0.0)

    def own(path: str, label: str, file_name: str | None) -> bool:
        if label == "controller":
            return "/controllers/" in path
        if label == "estimator":
            return "/estimation/" in path
        return file_name is not None and path.endswith(file_name)

    for (path, _, func), (_, _, _, cumtime, callers) in pstats.Stats(profile).stats.items():  # type: ignore[attr-defined]
        if func == "execute_run":
            total = cumtime
        for label, (file_name, name) in _PARTS.items():
            if func == name and own(path, label, file_name):
                # A controller wrapping another (LSPI adds to PD): count the outermost act only.
                nested = sum(c[3] for (cpath, _, cfunc), c in callers.items() if cfunc == name and own(cpath, label, None))
                parts[label] += cumtime - (nested if label in ("controller", "estimator") else 0.0)
    scale = compute_s / (compute_s + io_s)
    shares = {k: v / total * scale for k, v in parts.items()}
    shares["I/O (files + fsync'd row)"] = io_s / (compute_s + io_s)
    return ", ".join(f"{k} {v:.1%}" for k, v in shares.items()) + " (rest: runner loop, reference, metrics)"


def _peak_rss_mb(n_runs: int) -> float:
    out = subprocess.run([sys.executable, "-c", _RSS_SCRIPT, str(n_runs)], capture_output=True, text=True, check=True,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")})
    return int(out.stdout.strip().splitlines()[-1]) / 1024.0


def run() -> dict[str, Any]:
    full = headline()
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        run_study(full, out, workers=os.cpu_count() or 1, progress=False)
        runs_s = time.perf_counter() - started
        build_report(out)
        total_s = time.perf_counter() - started
    small = headline(seeds=2)
    one = _wall(small, 1)
    two = _wall(small, 2)
    return {
        "study_headline_controllers": ",".join(c.label for c in full.controllers),
        "study_headline_runs": float(full.n_runs),
        "study_headline_wall_s": total_s,
        "study_headline_runs_wall_s": runs_s,
        "study_headline_report_s": total_s - runs_s,
        "study_workers2_speedup": one / two,
        "study_workers1_s_per_run": one / small.n_runs,
        "study_time_share": _time_split(full),
        "study_peak_rss_mb_100_runs": _peak_rss_mb(100),
        "study_peak_rss_mb_1000_runs": _peak_rss_mb(1000),
    }
