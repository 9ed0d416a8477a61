"""Run a study's runs serially, in local processes, or on a Dask cluster, into its folder.

`execute_run` is the unit of work: a pure function of a `RunSpec` that never raises for
the run's own faults (an exception becomes ``status = failed`` and its message) and
returns the run's ``runs.csv`` row and files as text, so that a remote Dask worker needs
no access to the study folder. `run_study` feeds runs lazily through a bounded window of
in-flight futures (memory stays flat however many runs a study has), records each
finished run durably through `ResultsStore` and skips runs already recorded. Processes
sharing one study folder split its runs: each run is claimed (`RunClaims`) by the process
that submits it before it starts, and left alone by the others.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import errno
import json
import re
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slungload.errors import ConfigError, StoreWriteError
from slungload.metrics import failure, swing_violation, vehicle_path_gap_m
from slungload.studies.files import trace_text
from slungload.studies.results_store import (
    EXTRA_COLUMN,
    REPEAT_METRICS,
    RUN_METRICS,
    SIM_TO_REAL_METRICS,
    ResultsStore,
    run_columns,
    write_manifest,
)
from slungload.studies.run_claims import RunClaims
from slungload.studies.runner import EpisodeResult, run_episode
from slungload.studies.scenario import scenario_from_dict
from slungload.studies.store_check import check_store
from slungload.studies.study import RunSpec, Study, derive_seed, format_value
from slungload.trace import TRACE_COLUMNS
from slungload.trace_stream import TraceSink, TraceWriter

__all__ = ["RunOutcome", "StudyProgress", "SwingWatch", "add_study_metrics", "carries_learning", "execute_run",
           "flight_seeds", "freeze", "run_study"]

@dataclass
class RunOutcome:
    """What one run produced: its ``runs.csv`` row and its files (name -> text).

    Attributes
    ----------
    key : str
        The run key.
    folder : str
        Its folder name under ``runs/``.
    row : dict
        Its ``runs.csv`` row.
    files : dict of str to str
        File name to text (``trace.csv``, ``metrics.json``, ...).
    """

    key: str
    folder: str
    row: dict[str, Any]
    files: dict[str, str] = field(default_factory=dict)


@dataclass
class StudyProgress:
    """Counts of a `run_study` call: runs in the study, skipped (recorded before), run now.

    Attributes
    ----------
    total : int
        Runs in the study.
    skipped : int
        Runs recorded before the call.
    ran : int
        Runs recorded by the call.
    failed : int
        Of those, how many failed.
    diverged : int
        Of those, how many diverged.
    interrupted : bool
        Whether Ctrl-C stopped the call.
    wall_s : float
        Wall time of the call, s.
    elsewhere : int
        Runs left to other processes sharing the folder: claimed or recorded by them
        during the call.
    """

    total: int
    skipped: int = 0
    ran: int = 0
    failed: int = 0
    diverged: int = 0
    interrupted: bool = False
    wall_s: float = 0.0
    elsewhere: int = 0


def freeze(controller: Any) -> None:
    """Stop a learning controller from learning (``learning = False``), for a replay.

    Controllers without a ``learning`` attribute (PD, LQR, MPC) do not learn and are
    replayed as they are.

    Parameters
    ----------
    controller : Controller
        The controller, changed in place.
    """
    if hasattr(controller, "learning"):
        controller.learning = False


def carries_learning(controller: Any) -> bool:
    """Whether flying `controller` again goes on from what it learned: it declares that its
    learning survives `reset` (`Controller.learns_across_episodes`) and its learning is on.

    Parameters
    ----------
    controller : Controller
        The built controller.

    Returns
    -------
    bool
        True for a learner the ``repeat`` protocol flies N times.
    """
    return bool(getattr(controller, "learns_across_episodes", False)) and getattr(controller, "learning", False) is True


def flight_seeds(seed: int, flights: int) -> tuple[int, ...]:
    """The episode seeds of a run's `flights` under ``repeat``: flight k < N draws
    `derive_seed` of the run's seed and ``flight=k``, flight N the run's own seed (so the
    judged flight meets the sensor noise and gusts every controller of the cell meets).

    Parameters
    ----------
    seed : int
        The run's episode seed (`RunSpec.seed`).
    flights : int
        N, >= 1.

    Returns
    -------
    tuple of int
        N seeds, the run's last.
    """
    return (*(derive_seed(seed, f"flight={k}") for k in range(1, flights)), seed)


def _base_row(spec: RunSpec) -> dict[str, Any]:
    row: dict[str, Any] = {"run_key": spec.key, "controller": spec.controller, "oracle": spec.oracle,
                           "learns": spec.learns, "off_of": spec.off_of, "seed_value": spec.seed_value,
                           "seed": spec.seed, "nominal": spec.nominal}
    row.update({key: format_value(value) for key, value in spec.condition})
    return row


def add_study_metrics(result: EpisodeResult, swing_bound_deg: float,
                      violation: tuple[float, float] | None = None) -> None:
    """Add a study run's safety metrics to `result.metrics`.

    So ``metrics.json`` and the ``runs.csv`` row both hold them: ``failure`` (0 or 1:
    diverged, or the rigid cable went slack), ``swing_excess_max_deg`` and ``swing_over_bound_s``
    (the swing magnitude above `swing_bound_deg`: largest excess, deg, and time above, s),
    and the bound.

    Parameters
    ----------
    result : EpisodeResult
        The run's episode; its metrics are changed in place.
    swing_bound_deg : float
        The study's swing bound, deg.
    violation : tuple of (float, float), optional
        The excess and the time above the bound of an episode that streamed its trace
        (`SwingWatch`); None: from `result.trace`.
    """
    m = result.metrics
    m["failure"] = int(failure(m["diverged"], m["slack_fraction"],
                               slack_modelled=result.scenario.plant.cable_model == "elastic"))
    m["swing_bound_deg"] = float(swing_bound_deg)
    if violation is None:
        violation = swing_violation(result.trace, swing_bound_deg, result.scenario.control_dt_s)
    m["swing_excess_max_deg"], m["swing_over_bound_s"] = violation


class SwingWatch:
    """A `TraceSink` that passes the trace on to another and measures the swing above a bound
    as it goes (`slungload.metrics.swing_violation` of the whole trace, chunk by chunk).

    Parameters
    ----------
    sink : TraceSink
        Where the trace goes.
    bound_deg : float
        The swing bound, deg.
    dt_s : float
        The control period, s.
    """

    _SWING = (TRACE_COLUMNS.index("swing_x"), TRACE_COLUMNS.index("swing_y"))

    def __init__(self, sink: TraceSink, bound_deg: float, dt_s: float) -> None:
        self.sink, self.bound_deg, self.dt_s = sink, bound_deg, dt_s
        self._excess, self._over = 0.0, 0.0

    def open(self, columns: tuple[str, ...]) -> None:
        """Open the sink."""
        self.sink.open(columns)

    def write(self, rows: np.ndarray) -> None:
        """Pass a chunk on and measure its swing."""
        self.sink.write(rows)
        excess, over = swing_violation({"swing_x": rows[:, self._SWING[0]], "swing_y": rows[:, self._SWING[1]]},
                                       self.bound_deg, self.dt_s)
        self._excess = max(self._excess, excess)
        self._over += over

    def close(self) -> None:
        """Close the sink."""
        self.sink.close()

    @property
    def violation(self) -> tuple[float, float]:
        """The largest excess over the bound (deg) and the time above it (s) so far."""
        return self._excess, self._over


def _metrics_row(result: EpisodeResult) -> dict[str, Any]:
    m = dict(result.metrics)
    row = {key: m.get(key) for key in RUN_METRICS}
    row["estimator"] = m.get("estimator")
    # Timings (keys with a "_us" part, e.g. solver_us_median) vary from run to run: they
    # stay in the run's metrics.json so that runs.csv rows are reproducible.
    extra = {k: v for k, v in result.controller.stats().items()
             if isinstance(v, (int, float, str, bool)) and not re.search(r"_us(_|$)", k)}
    row[EXTRA_COLUMN] = extra
    if m["diverged"]:
        row["status"], row["message"] = "diverged", m.get("divergence_reason", "")
    else:
        row["status"], row["message"] = "ok", ""
    return row


def _path_difference(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> tuple[float | None, float | None]:
    gap = vehicle_path_gap_m(a, b)
    if gap.size == 0:
        return None, None
    return float(np.max(gap)), float(np.sqrt(np.mean(gap * gap)))


def _episode_files(result: EpisodeResult, wall_s: float, prefix: str = "", streamed: bool = False) -> dict[str, str]:
    metrics = {k: v for k, v in result.metrics.items()}
    metrics["wall_s"] = wall_s
    files = {} if streamed else {f"{prefix}trace.csv": trace_text(result.trace, significant_digits=7)}
    files[f"{prefix}metrics.json"] = json.dumps(metrics, indent=2, sort_keys=True, default=str) + "\n"
    return files


def _streamed_episode(spec: RunSpec, scenario: Any, started: float) -> tuple[dict[str, str], dict[str, Any]]:
    """The run's episode with its trace written into `spec.trace_folder` as it flies."""
    assert spec.trace_folder is not None
    folder = Path(spec.trace_folder)
    folder.mkdir(parents=True, exist_ok=True)
    watch = SwingWatch(TraceWriter(folder / "trace.csv", significant_digits=7), spec.swing_bound_deg,
                       scenario.control_dt_s)
    result = run_episode(scenario, seed=spec.seed, trace_sink=watch)
    add_study_metrics(result, spec.swing_bound_deg, watch.violation)
    return _episode_files(result, time.perf_counter() - started, streamed=True), _metrics_row(result)


def execute_run(spec: RunSpec) -> RunOutcome:
    """Run one study run; never raises for the run's own failures (recorded as ``failed``).

    Parameters
    ----------
    spec : RunSpec
        The run.

    Returns
    -------
    RunOutcome
        The run's ``runs.csv`` row, its folder name and its files' text.

    Raises
    ------
    StoreWriteError
        When the disk is full (or the quota reached) as the run streams its trace.
    """
    row = _base_row(spec)
    started = time.perf_counter()
    try:
        scenario = scenario_from_dict(spec.scenario)
        if spec.protocol == "sim-to-real":
            files, metrics_row = _sim_to_real(spec, scenario, started)
        elif spec.repeat is not None:
            files, metrics_row = _repeated(spec, scenario, started)
        elif spec.trace_folder is not None:
            files, metrics_row = _streamed_episode(spec, scenario, started)
        else:
            result = run_episode(scenario, seed=spec.seed)
            add_study_metrics(result, spec.swing_bound_deg)
            files = _episode_files(result, time.perf_counter() - started)
            metrics_row = _metrics_row(result)
        row.update(metrics_row)
        return RunOutcome(spec.key, spec.folder, row, files)
    except Exception as exc:  # fault isolation: a run's own failure is recorded, never fatal
        if spec.trace_folder is not None and isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            # The folder is full, not the run wrong: recorded as failed, it would never run again.
            raise StoreWriteError(f"cannot write run {spec.key!r}'s trace into {spec.trace_folder}: {exc}; the "
                                  "runs recorded before it are kept: free space and run the same command again to "
                                  "resume") from exc
        message = " ".join(f"{type(exc).__name__}: {exc}".split())
        row.update(status="failed", message=message[:500])
        return RunOutcome(spec.key, spec.folder, row, {"error.txt": traceback.format_exc()})


def _sim_to_real(spec: RunSpec, scenario: Any, started: float) -> tuple[dict[str, str], dict[str, Any]]:
    """Learn on the simulation, freeze, replay on it (the prediction) and on the real plant."""
    assert spec.replay is not None
    controller = scenario.build_controller()
    learn = run_episode(scenario, controller=controller, seed=spec.seed)
    freeze(controller)
    sim = run_episode(scenario, controller=controller, seed=spec.seed)
    real = run_episode(scenario_from_dict(spec.replay), controller=controller, seed=spec.seed)
    for result in (learn, sim, real):
        add_study_metrics(result, spec.swing_bound_deg)
    wall_s = time.perf_counter() - started
    row = _metrics_row(real)
    row["failure"] = max(r.metrics["failure"] for r in (learn, sim, real))
    path_max, path_rms = _path_difference(real.trace, sim.trace)
    extra = (learn.metrics["rms_error_after_settle_m"], sim.metrics["rms_error_after_settle_m"], path_max, path_rms)
    row.update(dict(zip(SIM_TO_REAL_METRICS, extra, strict=True)))
    if learn.metrics["diverged"] or sim.metrics["diverged"]:
        phase = "learning" if learn.metrics["diverged"] else "simulated replay"
        reason = (learn if learn.metrics["diverged"] else sim).metrics.get("divergence_reason", "")
        row["status"], row["message"] = "diverged", f"{phase}: {reason}"
    files = _episode_files(real, wall_s)
    files.update(_episode_files(learn, wall_s, "learn_"))
    files.update(_episode_files(sim, wall_s, "sim_"))
    return files, row


def _repeated(spec: RunSpec, scenario: Any, started: float) -> tuple[dict[str, str], dict[str, Any]]:
    """``repeat = N``: a learner (`carries_learning`) flies N flights of the run with one
    controller and is judged on the last; any other controller flies the last alone (its
    earlier flights would leave nothing behind). Each earlier flight's metrics are kept."""
    assert spec.repeat is not None
    controller = scenario.build_controller()
    seeds = flight_seeds(spec.seed, spec.repeat) if carries_learning(controller) else (spec.seed,)
    results = []
    for seed in seeds:
        result = run_episode(scenario, controller=controller, seed=seed)
        add_study_metrics(result, spec.swing_bound_deg)
        results.append(result)
        if result.metrics["diverged"]:
            break
    last = results[-1]
    wall_s = time.perf_counter() - started
    row = _metrics_row(last)
    errors = [r.metrics["rms_error_after_settle_m"] for r in results]
    row.update(dict(zip(REPEAT_METRICS, (len(results), json.dumps(errors)), strict=True)))
    row["failure"] = max(r.metrics["failure"] for r in results)
    if last.metrics["diverged"] and len(results) < len(seeds):
        row["message"] = f"flight {len(results)} of {len(seeds)}: {row['message']}"
    files = _episode_files(last, wall_s)
    for k, result in enumerate(results[:-1], start=1):
        files[f"flight{k}_metrics.json"] = json.dumps(result.metrics, indent=2, sort_keys=True, default=str) + "\n"
    return files, row


class _CtrlC:
    """Remembers a Ctrl-C (SIGINT) while a study runs, then raises `KeyboardInterrupt`.

    Some native libraries catch the interrupt raised inside them and turn it into an
    ordinary error (CasADi reports an interrupted solve as a failed call), which
    `execute_run` would record as a failed run while the study went on and finally
    exited 0. The flag survives that: `run_study` checks it after every run and stops
    without recording the run it interrupted. Installed only over Python's default
    handler, so an inherited ``SIG_IGN`` (a background job) or a caller's handler is kept.
    """

    def __init__(self) -> None:
        self.seen = False
        self._previous: Any = None

    def __enter__(self) -> _CtrlC:
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        self.seen = True
        raise KeyboardInterrupt

    def check(self) -> None:
        """Raise `KeyboardInterrupt` if a Ctrl-C came, even one a library swallowed."""
        if self.seen:
            raise KeyboardInterrupt

    def __exit__(self, *exc: Any) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def _ignore_sigint() -> None:
    # Ctrl-C is the main process's to handle; workers finish their run and exit with the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _Backend:
    """submit(spec) -> future, and wait for the first of some futures to finish."""

    def __init__(self, workers: int, scheduler: str | None, dask_local: int | None, run: Callable[[RunSpec], Any]):
        self.run = run
        self._pool: cf.ProcessPoolExecutor | None = None
        self._client: Any = None
        self._cluster: Any = None
        if scheduler or dask_local:
            try:
                import distributed
            except ImportError:
                raise ConfigError("--scheduler/--dask-local need dask: pip install 'slungload[dask]' "
                                  "(or '.[dask]' in a checkout)") from None
            self._distributed = distributed
            if scheduler:
                try:
                    self._client = distributed.Client(scheduler, timeout="20s")
                except (OSError, TimeoutError) as exc:
                    raise ConfigError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
            else:
                self._cluster = distributed.LocalCluster(n_workers=dask_local, threads_per_worker=1, processes=True,
                                                         dashboard_address=None, silence_logs=40)
                self._client = distributed.Client(self._cluster)
            threads = sum(self._client.nthreads().values()) or 1
            self.window = 2 * threads
        elif workers > 1:
            self._workers = workers
            self._pool = self._new_pool()
            self.window = 2 * workers
        else:
            self.window = 1

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self._workers, initializer=_ignore_sigint)

    def submit(self, spec: RunSpec) -> Any:
        if self._client is not None:
            return self._client.submit(self.run, spec, key=f"run-{spec.folder}", pure=False)
        if self._pool is not None:
            try:
                return self._pool.submit(self.run, spec)
            except BrokenProcessPool:
                # A worker died (a crash in native code, the OOM killer): a fresh pool carries
                # on; the runs that were in flight are rerun one by one (`_outcome`).
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = self._new_pool()
                return self._pool.submit(self.run, spec)
        future: cf.Future = cf.Future()
        future.set_result(self.run(spec))
        return future

    def wait_first(self, pending: set[Any]) -> tuple[set[Any], set[Any]]:
        if self._client is not None:
            done, rest = self._distributed.wait(list(pending), return_when="FIRST_COMPLETED")
            return set(done), set(rest)
        done, rest = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
        return set(done), set(rest)

    def close(self, cancel: bool = False) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=not cancel, cancel_futures=cancel)
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _lost(spec: RunSpec, exc: BaseException) -> RunOutcome:
    row = _base_row(spec)
    row.update(status="failed", message=" ".join(f"worker lost: {type(exc).__name__}: {exc}".split())[:500])
    return RunOutcome(spec.key, spec.folder, row, {})


def _outcome(future: Any, spec: RunSpec, run: Callable[[RunSpec], RunOutcome]) -> RunOutcome:
    try:
        return future.result()
    except StoreWriteError:
        raise
    except BrokenProcessPool:
        # Every run in flight fails when one worker dies; rerun this one alone in a fresh
        # process, so only the run that kills its process is recorded failed.
        with cf.ProcessPoolExecutor(max_workers=1, initializer=_ignore_sigint) as solo:
            try:
                return solo.submit(run, spec).result()
            except Exception as exc:  # noqa: BLE001 -- this run kills its process: record it failed
                return _lost(spec, exc)
    except Exception as exc:  # noqa: BLE001 -- a Dask worker that died or a lost node fails its run only
        return _lost(spec, exc)


def _progress_bar(total: int, initial: int, failed: int, enabled: bool) -> Any:
    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, unit="run", file=sys.stderr, disable=not enabled, dynamic_ncols=True,
               smoothing=0.1)
    bar.set_postfix(failed=failed, refresh=False)
    return bar


def _check_backend_options(workers: int, scheduler: str | None, dask_local: int | None) -> None:
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    if scheduler and dask_local:
        raise ValueError("give --scheduler or --dask-local, not both")
    if dask_local is not None and dask_local < 1:
        raise ValueError(f"--dask-local must be >= 1, got {dask_local}")


def _open_store(study: Study, out: Path) -> ResultsStore:
    """The study folder's store, refusing one that fails a check (`check_store`) or whose
    recorded seeds this version would not derive."""
    out.mkdir(parents=True, exist_ok=True)
    write_manifest(study, out)
    store = ResultsStore(out, run_columns(study.sweep_keys, study.protocol, study.repeat))
    check_store(out, frozenset(study.run_keys()))
    for spec in study.runs():
        recorded = store.recorded_seed(spec.key)
        if recorded is not None and recorded != str(spec.seed):
            raise ConfigError(f"{out} recorded run {spec.key!r} with seed {recorded}, but this slungload derives "
                              f"{spec.seed}: the runs would not be comparable; choose another --out")
    return store


def _claimed(specs: Iterator[RunSpec], store: ResultsStore, claims: RunClaims,
             status: StudyProgress) -> Iterator[RunSpec]:
    """The runs of `specs` this process claims, lazily; those recorded when the store opened
    are skipped, those another process claimed or recorded since are left to it."""
    recorded_before = store.done
    for spec in specs:
        if spec.key in recorded_before:
            continue
        if store.recorded_seed(spec.key) is None and claims.claim(spec.folder):
            # Its owner may have recorded it and let go of the claim just before this one.
            store.refresh()
            if store.recorded_seed(spec.key) is None:
                yield spec
                continue
            claims.release(spec.folder)
        status.elsewhere += 1


def _record(outcome: RunOutcome, store: ResultsStore, claims: RunClaims, status: StudyProgress, bar: Any) -> None:
    try:
        store.write_files(outcome.folder, outcome.files)
        recorded = store.record(outcome.row)
    except OSError as exc:
        # A full disk fails every run after this one too: stop, keeping what is recorded (a
        # row cut short is dropped on reopening), rather than record runs as failed.
        raise StoreWriteError(f"cannot record run {outcome.key!r} in {store.out_dir}: {exc}; the {store.n_done} "
                              "runs recorded before it are kept: free space and run the same command again to "
                              "resume") from exc
    claims.release(outcome.folder)
    if not recorded:
        status.elsewhere += 1
        return
    status.ran += 1
    status.failed += outcome.row["status"] == "failed"
    status.diverged += outcome.row["status"] == "diverged"
    bar.update(1)
    bar.set_postfix(failed=store.n_failed, diverged=status.diverged, refresh=False)


def _drain(backend: _Backend, todo: Iterator[RunSpec], run: Callable[[RunSpec], RunOutcome], ctrl_c: _CtrlC,
           record: Callable[[RunOutcome], None]) -> None:
    """Keep `backend`'s window full from `todo` and record each run as it finishes."""
    pending: dict[Any, RunSpec] = {}
    exhausted = False
    while True:
        while not exhausted and len(pending) < backend.window:
            spec = next(todo, None)
            if spec is None:
                exhausted = True
            else:
                pending[backend.submit(spec)] = spec
        if not pending:
            break
        finished, _ = backend.wait_first(set(pending))
        for future in finished:
            outcome = _outcome(future, pending.pop(future), run)
            ctrl_c.check()  # a run that a swallowed Ctrl-C cut short is not recorded
            record(outcome)


def run_study(
    study: Study,
    out_dir: str | Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    dask_local: int | None = None,
    progress: bool | None = None,
    run: Callable[[RunSpec], RunOutcome] = execute_run,
) -> StudyProgress:
    """Run every run of `study` not yet recorded in `out_dir`, recording each as it finishes.

    Ctrl-C stops cleanly: what is recorded stays, and running the same call again resumes.
    So does a run whose results cannot be written (a full disk): `StoreWriteError`.
    Other processes may run the same study on the same folder at the same time: each run
    goes to the process that claims it first (`RunClaims`), and is recorded once.
    A study with ``stream_traces`` has each run write its ``trace.csv`` into its folder as
    it flies (`RunSpec.trace_folder`): a run cut short leaves only ``.trace.csv.partial``,
    never a ``trace.csv``, and is run again on resuming.

    Parameters
    ----------
    study : Study
        The study to run.
    out_dir : str or pathlib.Path
        The study folder (created if missing; its recorded runs are skipped).
    workers : int
        1 runs in this process, more in that many local processes.
    scheduler : str, optional
        A ``dask.distributed`` scheduler address (``tcp://host:8786``) to run on instead.
    dask_local : int, optional
        Run on a local Dask cluster of that many workers instead.
    progress : bool, optional
        Show a tqdm bar on stderr (default: only when stderr is a terminal).
    run : callable
        Runs one `RunSpec` (`execute_run`; tests pass others).

    Returns
    -------
    StudyProgress
        Runs ran, skipped, failed and diverged, whether Ctrl-C stopped it, wall time (s).

    Raises
    ------
    StoreWriteError
        When a finished run's files or row cannot be written into `out_dir`, or the disk
        fills up as a run streams its trace.
    """
    _check_backend_options(workers, scheduler, dask_local)
    store = _open_store(study, Path(out_dir))
    status = StudyProgress(total=study.n_runs, skipped=store.n_done)
    started = time.perf_counter()
    bar = _progress_bar(status.total, status.skipped, store.n_failed,
                        sys.stderr.isatty() if progress is None else progress)
    backend: _Backend | None = None
    with _CtrlC() as ctrl_c, RunClaims(store.out_dir) as claims:
        todo = _claimed(study.runs(), store, claims, status)
        if study.stream_traces:
            runs_dir = store.runs_dir.resolve()
            todo = (dataclasses.replace(spec, trace_folder=str(runs_dir / spec.folder)) for spec in todo)
        try:
            backend = _Backend(workers, scheduler, dask_local, run)
            _drain(backend, todo, run, ctrl_c, lambda outcome: _record(outcome, store, claims, status, bar))
        except KeyboardInterrupt:
            status.interrupted = True
            if backend is not None:
                backend.close(cancel=True)
            backend = None
        except StoreWriteError:
            if backend is not None:  # the runs in flight could not be recorded either
                backend.close(cancel=True)
            backend = None
            raise
        finally:
            bar.close()
            if backend is not None:
                backend.close()
            status.wall_s = time.perf_counter() - started
    return status
