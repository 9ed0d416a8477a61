"""The `slungload` command.

Every subcommand reports bad input as one line ``slungload: error: ...`` on stderr and
exits with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable, Sequence

from slungload.errors import ConfigError

Command = Callable[[argparse.Namespace], int]


def _cmd_run(args: argparse.Namespace) -> int:
    from slungload.studies import load_scenario, run_episode, write_episode

    overrides = {}
    if args.controller is not None:
        overrides["controller"] = {"kind": args.controller}
    if args.seed is not None:
        overrides["seed"] = args.seed
    scenario = load_scenario(args.scenario, overrides)
    controller, estimator = scenario.build_controller(), scenario.build_estimator()
    result = run_episode(scenario, controller=controller, estimator=estimator)
    out = write_episode(result, args.out)
    m = result.metrics
    status = "DIVERGED" if m["diverged"] else "ok"
    print(f"{scenario.name}: {m['controller']} seed {m['seed']}: {status}, rms error {m['rms_error_m']:.4f} m, "
          f"max error after settle {m['max_error_after_settle_m'] if m['max_error_after_settle_m'] is None else round(m['max_error_after_settle_m'], 4)} m, "
          f"rms swing {m['rms_swing_deg']:.2f} deg -> {out}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from slungload.bench import run_benchmarks

    run_benchmarks(json_path=args.json, only=args.only)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    args.scenario, args.controller, args.seed = "line", None, None
    args.out = args.out / "line-pd"
    return _cmd_run(args)


def _add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job on its defaults (what `make demo` runs)")
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    p.set_defaults(func=_cmd_demo)


def _add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run one episode and write its folder")
    p.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    p.add_argument("--out", required=True, type=Path, help="episode output folder")
    p.add_argument("--controller", help="replace the scenario's controller kind (pd, lspi, lqr, mpc)")
    p.add_argument("--seed", type=int, help="replace the scenario's seed")
    p.set_defaults(func=_cmd_run)


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="measure speed on this machine")
    p.add_argument("--json", type=Path, help="also write the figures as one JSON object")
    p.add_argument("--only", action="append", help="run only the named group (repeatable)")
    p.set_defaults(func=_cmd_bench)


PARSER_BUILDERS: list[Callable[[argparse._SubParsersAction], None]] = [_add_run, _add_demo, _add_bench]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="slungload", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for add in PARSER_BUILDERS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, ValueError, FileNotFoundError) as exc:
        print(f"slungload: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("slungload: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
