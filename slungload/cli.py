"""The `slungload` command.

Every subcommand reports bad input as one line ``slungload: error: ...`` on stderr and
exits with code 2, without a traceback; any other `OSError` (a full disk, a folder it may
not write) the same way, with code 74 (``EX_IOERR`` of sysexits.h).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn, Protocol

from slungload.errors import ConfigError

__all__ = ["DEMO_SEEDS", "PARSER_BUILDERS", "Subcommands", "build_parser", "main"]


def _cmd_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from slungload.studies import load_scenario, run_episode, write_episode
    from slungload.trace_stream import TraceWriter

    overrides = {}
    if args.controller is not None:
        overrides["controller"] = {"kind": args.controller}
    if args.seed is not None:
        overrides["seed"] = args.seed
    scenario = load_scenario(args.scenario, overrides)
    controller, estimator = scenario.build_controller(), scenario.build_estimator()
    sink = None
    if args.stream:
        args.out.mkdir(parents=True, exist_ok=True)
        sink = TraceWriter(args.out / "trace.csv")
    # Simulated time flown, on a terminal only (a test's captured stderr is not one).
    shown = sys.stderr.isatty() and not args.no_progress
    with tqdm(total=scenario.steps * scenario.control_dt_s, unit="s", file=sys.stderr, disable=not shown,
              dynamic_ncols=True, bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s flown [{elapsed}<{remaining}]",
              desc=scenario.name) as bar:
        def flown(steps: int, _total: int) -> None:
            bar.update(steps * scenario.control_dt_s - bar.n)

        result = run_episode(scenario, controller=controller, estimator=estimator, trace_sink=sink,
                             progress=flown if shown else None)
    out = write_episode(result, args.out, streamed=sink is not None)
    m = result.metrics
    status = "DIVERGED" if m["diverged"] else "ok"
    settle_error = m["max_error_after_settle_m"]
    print(f"{scenario.name}: {m['controller']} seed {m['seed']}: {status}, rms error {m['rms_error_m']:.4f} m, "
          f"max error after settle {settle_error if settle_error is None else round(settle_error, 4)} m, "
          f"rms swing {m['rms_swing_deg']:.2f} deg -> {out}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from slungload.bench import run_benchmarks

    run_benchmarks(json_path=args.json, only=args.only, quick=args.quick)
    return 0


DEMO_SEEDS = 3
"""Seeds `slungload demo` runs of the headline study's 10 (``--seeds`` changes it), so
that it finishes in minutes on two cores."""


def _cmd_demo(args: argparse.Namespace) -> int:
    from slungload.studies.study import load_study

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    study = load_study("headline", first_seeds=args.seeds)
    args.out = args.out / "headline"
    args.workers, args.scheduler, args.dask_local = os.cpu_count() or 1, None, None
    return _run_study(study, args)


class Subcommands(Protocol):
    """What each of `PARSER_BUILDERS` is given: the object ``ArgumentParser.add_subparsers()`` returns."""

    def add_parser(self, name: str, **kwargs: Any) -> argparse.ArgumentParser:
        """Add the parser of subcommand `name` (keywords as ``argparse.ArgumentParser``'s) and return it."""
        ...


def _add_demo(sub: Subcommands) -> None:
    p = sub.add_parser("demo", help="the headline study on all cores, first 3 seeds (what `make demo` runs)")
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (the study goes in OUT/headline)")
    p.add_argument("--seeds", type=int, default=DEMO_SEEDS,
                   help=f"run the first SEEDS of the study's seeds (default {DEMO_SEEDS}; 10 runs the whole study)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_demo)


def _add_run(sub: Subcommands) -> None:
    p = sub.add_parser("run", help="run one episode and write its folder")
    p.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    p.add_argument("--out", required=True, type=Path, help="episode output folder")
    p.add_argument("--controller",
                   help="replace the scenario's controller (pd, pid, lspi, lqr, lqi, mpc, geometric) with that kind "
                        "on its default options")
    p.add_argument("--seed", type=int, help="replace the scenario's seed")
    p.add_argument("--stream", action="store_true",
                   help="write trace.csv as the flight runs, in bounded memory (for flights too long to hold in "
                        "memory; no figures)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (it is off anyway without a TTY)")
    p.set_defaults(func=_cmd_run)


def _add_bench(sub: Subcommands) -> None:
    p = sub.add_parser("bench", help="measure speed on this machine")
    p.add_argument("--json", type=Path, help="also write the figures as one JSON object")
    p.add_argument("--only", action="append", help="run only the named group (repeatable)")
    p.add_argument("--quick", action="store_true",
                   help="every group on far fewer steps and runs: checks that it runs, measures nothing")
    p.set_defaults(func=_cmd_bench)


def _cmd_study(args: argparse.Namespace) -> int:
    # Runs go parallel across processes; within one, BLAS on these small matrices is
    # faster single-threaded (LSPI episode 1.7 s vs 2.8 s measured here). Must be set
    # before numpy loads; a value the user set is kept.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from slungload.studies.study import load_study

    return _run_study(load_study(args.study), args)


def _run_study(study: Any, args: argparse.Namespace) -> int:
    from slungload.studies.executor import run_study
    from slungload.studies.folder_lock import folder_lock
    from slungload.studies.report import build_report

    status = run_study(study, args.out, workers=args.workers, scheduler=args.scheduler, dask_local=args.dask_local,
                       progress=None if not args.no_progress else False)
    recorded = status.skipped + status.ran
    if status.interrupted:
        print(f"slungload: interrupted: {recorded} of {status.total} runs recorded in {args.out}; "
              "run the same command again to resume", file=sys.stderr)
        return 130
    # Processes sharing the folder write the report in turn, so the last one written read every row.
    with folder_lock(args.out):
        report = build_report(args.out)
    elsewhere = f", {status.elsewhere} left to other processes on the folder" if status.elsewhere else ""
    print(f"{study.name}: {status.ran} runs in {status.wall_s:.1f} s ({status.skipped} already recorded{elsewhere}), "
          f"{status.failed} failed, {status.diverged} diverged")
    print(f"report: {report}")
    return 0


def _add_study(sub: Subcommands) -> None:
    p = sub.add_parser("study", help="run a comparison/robustness study and write its report",
                       description="Run a study and write its report. Each process runs BLAS single-threaded "
                                   "(OPENBLAS_NUM_THREADS=1) unless that variable is set.")
    p.add_argument("study", help="study TOML file, or the name of a catalog study (headline, load-mass, ...)")
    p.add_argument("--out", required=True, type=Path, help="study folder (a rerun with the same folder resumes)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1: in this process)")
    dask = p.add_mutually_exclusive_group()
    dask.add_argument("--scheduler", help="run on a Dask cluster at this address, e.g. tcp://host:8786")
    dask.add_argument("--dask-local", type=int, metavar="N", help="run on a local Dask cluster of N workers")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (it is off anyway without a TTY)")
    p.set_defaults(func=_cmd_study)


def _cmd_report(args: argparse.Namespace) -> int:
    from slungload.studies.folder_lock import folder_lock
    from slungload.studies.report import build_report
    from slungload.studies.store_check import check_store

    if not (args.dir / "runs.csv").is_file():
        raise FileNotFoundError(f"{args.dir} has no runs.csv (not a study folder?)")
    check_store(args.dir)
    with folder_lock(args.dir):
        print(f"report: {build_report(args.dir)}")
    return 0


def _add_report(sub: Subcommands) -> None:
    p = sub.add_parser("report", help="check a study folder's runs.csv and rebuild its report from it and the traces",
                       description="Check the folder's runs.csv (no run recorded twice, every run one of the "
                                   "study's, every ok run's files present; a failing folder is refused in one line: "
                                   "see `slungload repair`), then rebuild report.md and figures/.")
    p.add_argument("dir", type=Path, help="study folder")
    p.set_defaults(func=_cmd_report)


def _cmd_repair(args: argparse.Namespace) -> int:
    from slungload.studies.store_check import repair_store

    for line in repair_store(args.dir).lines(args.dir):
        print(line)
    return 0


def _add_repair(sub: Subcommands) -> None:
    p = sub.add_parser("repair", help="make a study folder's runs.csv pass the checks of `report`, losing no run",
                       description="Drop exact repeats of a row (the first kept) and move rows of runs the study "
                                   "does not have, later rows of a recorded run with other values and ok rows whose "
                                   "files are missing to runs.rejected.csv, so that the study runs them again.")
    p.add_argument("dir", type=Path, help="study folder")
    p.set_defaults(func=_cmd_repair)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    # As for `study`: one BLAS thread per process (set before numpy loads; a user's value is kept).
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from slungload.studies.reproduce import ReproduceOptions, reproduce

    progress = sys.stderr.isatty() and not args.no_progress
    options = (ReproduceOptions.quick(args.workers, progress) if args.quick
               else ReproduceOptions(workers=args.workers, progress=progress))
    rep = reproduce(args.out, options)
    for claim in rep.claims:
        print(f"{claim.verdict}: {claim.claim} [{claim.where}]: learner {claim.learner}; base {claim.base}")
    print(f"{rep.flights} flights in {rep.wall_s:.1f} s -> {args.out / 'claims.md'}")
    return 0


def _add_reproduce(sub: Subcommands) -> None:
    p = sub.add_parser("reproduce", help="rerun the LSPI paper's simulation results; figures and claims.md",
                       description="Rerun the simulation results of Palunko et al. (ICRA 2013) with the online-LSPI "
                                   "tracker beside its base with learning off, on seeds 0-9 with sensor noise and on "
                                   "a held-out trajectory; write figures and claims.md.")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1: in this process)")
    p.add_argument("--quick", action="store_true",
                   help="a reduced check (2 seeds, 1 learning episode, 30 s flights): not the paper's claims")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (it is off anyway without a TTY)")
    p.set_defaults(func=_cmd_reproduce)


def _cmd_train(args: argparse.Namespace) -> int:
    from slungload.training import train

    try:
        result = train(args.train_file, args.out, resume=args.resume,
                       progress=sys.stderr.isatty() and not args.no_progress)
    except KeyboardInterrupt:
        print(f"slungload: interrupted: run the same command with --resume to continue from {args.out}'s last "
              "checkpoint", file=sys.stderr)
        return 130
    final = result.final
    print(f"trained {result.steps} steps in {result.wall_s:.1f} s: rms error after settle "
          f"{1000.0 * final['rms_error_after_settle_m']:.2f} mm on the held-out seeds, "
          f"{final['ratio_to_base']:.3f} of the base's -> {result.policy}")
    return 0


def _add_train(sub: Subcommands) -> None:
    p = sub.add_parser("train", help="train a residual policy with stable-baselines3 (the optional extra rl)",
                       description="Train a residual policy (docs/conventions.md, 'Training a residual policy'): "
                                   "checkpoints, a learning curve, manifest.json and the exported policy.npz in OUT.")
    p.add_argument("train_file", type=Path, help="train file (TOML)")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--resume", action="store_true", help="continue from the folder's last checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (it is off anyway without a TTY)")
    p.set_defaults(func=_cmd_train)


PARSER_BUILDERS: list[Callable[[Subcommands], None]] = [_add_run, _add_demo, _add_bench, _add_study,
                                                                       _add_report, _add_repair, _add_reproduce,
                                                                       _add_train]
"""One function per subcommand (``run``, ``demo``, ``bench``, ``study``, ``report``,
``repair``, ``reproduce``, ``train``), each adding its parser to the subparsers."""


_EX_IOERR = 74


class _Parser(argparse.ArgumentParser):
    """argparse's usage errors in the one-line form every other error has (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"slungload: error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the `slungload` command.

    Returns
    -------
    argparse.ArgumentParser
        One subcommand per entry of `PARSER_BUILDERS`; bad arguments exit with code 2.
    """
    parser = _Parser(prog="slungload", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for add in PARSER_BUILDERS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the `slungload` command.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0 on success, 2 for bad input (a missing input file included) and
        74 for any other `OSError`, e.g. a full disk (each reported as one line on
        stderr), 130 after Ctrl-C.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, ValueError, FileNotFoundError) as exc:
        print(f"slungload: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"slungload: error: {exc}", file=sys.stderr)
        return _EX_IOERR
    except KeyboardInterrupt:
        print("slungload: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
