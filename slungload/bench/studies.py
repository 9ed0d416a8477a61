"""Studies: wall time of the headline study on the 3 seeds `slungload demo` runs, speed-up
of 2 local workers over 1, where a run's time goes (plant, controller, estimator, trace
formatting, I/O), and peak RSS of a study of 100 and of 1,000 tiny runs (each measured in
a fresh subprocess, serial, so the main process holds every in-flight result).

With ``quick`` the headline study keeps its controllers but only the first value of
each sweep axis, one seed and 0.2 s of flight, the speed-up is one repeat of it, and the
peak RSS is of 5 and of 20 tiny runs (`QUICK`)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from slungload.controllers import Controller, controller_kinds
from slungload.estimation import Estimator
from slungload.studies.executor import execute_run, run_study
from slungload.studies.report import build_report
from slungload.studies.results_store import ResultsStore, run_columns
from slungload.studies.study import Study, study_from_dict, study_path

__all__ = ["FULL", "QUICK", "Sizes", "headline", "run"]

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


@dataclass(frozen=True)
class Sizes:
    """How much the group runs.

    Attributes
    ----------
    headline_seeds : int
        Seeds of the headline study timed whole.
    duration_s : float or None
        Flight time of each headline run, s (None: the study's own).
    first_values_only : bool
        Sweep only the first value of each headline axis.
    repeats : int
        Repeats of the 1- vs 2-worker timing (best of each).
    rss_runs : tuple of int
        Run counts of the peak-RSS studies.
    """

    headline_seeds: int = 3
    duration_s: float | None = None
    first_values_only: bool = False
    repeats: int = 3
    rss_runs: tuple[int, ...] = (100, 1000)


FULL = Sizes()
"""What ``slungload bench`` measures: the seeds `slungload demo` runs (the 10-seed study,
4,500 runs, would take most of an hour)."""

QUICK = Sizes(headline_seeds=1, duration_s=0.2, first_values_only=True, repeats=1, rss_runs=(5, 20))
"""What ``slungload bench --quick`` runs: one run per controller."""


def headline(seeds: int | None = None, sizes: Sizes = FULL) -> Study:
    """The catalog's headline study, with the controllers registered here.

    Parameters
    ----------
    seeds : int, optional
        Seeds per cell (default: the study's own).
    sizes : Sizes
        With ``duration_s`` or ``first_values_only`` set, shorter runs or fewer conditions.

    Returns
    -------
    Study
        The validated study.
    """
    path = study_path("headline")
    data = tomllib.loads(path.read_text())
    # Entries are kind names or tables with a "kind" key; keep those whose kind is registered.
    kinds = controller_kinds()
    data["controllers"] = [c for c in data["controllers"] if (c if isinstance(c, str) else c.get("kind")) in kinds]
    if seeds is not None:
        data["seeds"] = seeds
    if sizes.duration_s is not None:
        data["base"]["duration_s"] = sizes.duration_s
        data["base"]["settle_s"] = sizes.duration_s / 2
    if sizes.first_values_only:
        data["sweep"] = [{**axis, "values": axis["values"][:1]} for axis in data["sweep"]]
        data.pop("nominal", None)
    return study_from_dict(data, base_dir=path.parent, source=str(path), source_text=repr(data))


def _wall(study: Study, workers: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        run_study(study, out, workers=workers, progress=False)
        return time.perf_counter() - started


class _Stopwatch:
    """Accumulates the wall time of wrapped calls, per label."""

    def __init__(self, *labels: str) -> None:
        self.seconds: dict[str, float] = dict.fromkeys(labels, 0.0)

    def wrap(self, label: str, func: Callable[..., Any]) -> Callable[..., Any]:
        self.seconds.setdefault(label, 0.0)

        def timed(*args: Any, **kwargs: Any) -> Any:
            started = time.perf_counter()
            try:
                return func(*args, **kwargs)
            finally:
                self.seconds[label] += time.perf_counter() - started

        return timed


def _time_split(study: Study) -> str:
    """Where one run per controller (nominal condition, first seed) spends its wall time:
    the plant's step, the controller's act, the estimator's update (each wrapped with a
    timer on the instance or class, so nested calls such as LSPI's inner PD are not
    counted twice), the trace's CSV formatting, and I/O (the run's files and its fsync'd
    row, timed directly)."""
    from slungload.plant import Plant
    from slungload.studies import executor
    from slungload.studies.scenario import Scenario

    specs = [s for s in study.runs() if s.nominal and s.seed_value == study.seeds[0]]
    watch = _Stopwatch("plant", "controller", "estimator", "trace formatting")
    saved = (Plant.step, Scenario.build_controller, Scenario.build_estimator, executor.trace_text)

    # The timers are patched in, on the built instances and on the classes, and restored below.
    def build_controller(scenario: Scenario) -> Controller:
        controller = saved[1](scenario)
        controller.act = watch.wrap("controller", controller.act)  # type: ignore[method-assign]  # timer, on purpose
        return controller

    def build_estimator(scenario: Scenario) -> Estimator:
        estimator = saved[2](scenario)
        estimator.update = watch.wrap("estimator", estimator.update)  # type: ignore[method-assign]  # timer, on purpose
        return estimator

    Plant.step = watch.wrap("plant", saved[0])  # type: ignore[method-assign]  # timer, on purpose
    # mypy takes a function set on a class for one with two selves, hence [assignment] too.
    Scenario.build_controller = build_controller  # type: ignore[method-assign, assignment]  # timer, on purpose
    Scenario.build_estimator = build_estimator  # type: ignore[method-assign, assignment]  # timer, on purpose
    executor.trace_text = watch.wrap("trace formatting", saved[3])
    try:
        started = time.perf_counter()
        outcomes = [execute_run(spec) for spec in specs]
        compute_s = time.perf_counter() - started
    finally:
        Plant.step = saved[0]  # type: ignore[method-assign]  # the original, restored
        Scenario.build_controller, Scenario.build_estimator = saved[1], saved[2]  # type: ignore[method-assign]  # restored
        executor.trace_text = saved[3]
    with tempfile.TemporaryDirectory() as out:
        store = ResultsStore(out, run_columns(study.sweep_keys, study.protocol))
        started = time.perf_counter()
        for outcome in outcomes:
            store.write_files(outcome.folder, outcome.files)
            store.record(outcome.row)
        io_s = time.perf_counter() - started
    total = compute_s + io_s
    shares = {label: seconds / total for label, seconds in watch.seconds.items()}
    shares["I/O (files + fsync'd row)"] = io_s / total
    rest = 1.0 - sum(shares.values())
    return ", ".join(f"{k} {v:.1%}" for k, v in shares.items()) + f", rest {rest:.1%} (runner loop, reference, metrics)"


def _peak_rss_mb(n_runs: int) -> float:
    out = subprocess.run([sys.executable, "-c", _RSS_SCRIPT, str(n_runs)], capture_output=True, text=True, check=True,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")})
    return int(out.stdout.strip().splitlines()[-1]) / 1024.0


def run(quick: bool = False) -> dict[str, Any]:
    """The headline study's wall time, the 2-worker speed-up, time shares and peak RSS.

    Parameters
    ----------
    quick : bool
        Far fewer steps, runs and repeats: checks that the group runs, measures nothing.

    Returns
    -------
    dict
        Figure name to value (times in us or s as the name says) or text.
    """
    sizes = QUICK if quick else FULL
    load_before = os.getloadavg()[0]
    full = headline(seeds=sizes.headline_seeds, sizes=sizes)
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        run_study(full, out, workers=os.cpu_count() or 1, progress=False)
        runs_s = time.perf_counter() - started
        build_report(out)
        total_s = time.perf_counter() - started
    # Interleaved repeats, best of each: other load on the machine only ever slows a repeat down.
    small = headline(seeds=1, sizes=sizes)
    one, two = float("inf"), float("inf")
    for _ in range(sizes.repeats):
        one = min(one, _wall(small, 1))
        two = min(two, _wall(small, 2))
    return {
        "study_headline_controllers": ",".join(c.label for c in full.controllers),
        "study_headline_runs": float(full.n_runs),
        "study_headline_wall_s": total_s,
        "study_headline_runs_wall_s": runs_s,
        "study_headline_report_s": total_s - runs_s,
        "study_workers2_speedup": one / two,
        "study_workers1_s_per_run": one / small.n_runs,
        "study_time_share": _time_split(full),
        **{f"study_peak_rss_mb_{n}_runs": _peak_rss_mb(n) for n in sizes.rss_runs},
        # Other jobs on the machine inflate the times and shrink the speed-up: say how busy it was.
        "study_loadavg_1min_before_after": f"{load_before:.2f} / {os.getloadavg()[0]:.2f}",
    }
