"""`slungload bench`: speed figures measured on this machine (never asserted in tests).

Each group is a module here with ``run(quick=False) -> dict[str, float | str]``;
`GROUPS` lists them. ``quick=True`` (``slungload bench --quick``) measures the same
figures on far fewer steps, runs and repeats: a check that every group runs, not a
measurement (the JSON then says ``"quick": true``). Set ``OPENBLAS_NUM_THREADS=1`` in the
environment for stable small-matrix timings; this module never changes threads behind a user's back.
"""

from __future__ import annotations

import importlib
import json
import os
import platform
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = ["GROUPS", "machine", "run_benchmarks"]

GROUPS: tuple[str, ...] = ("plant", "estimation", "studies", "lspi", "mpc", "controllers", "env", "fidelity")


def machine() -> dict[str, Any]:
    """Processor and core count of this machine.

    Returns
    -------
    dict
        ``processor``, ``cores``, ``python`` and ``openblas_num_threads``.
    """
    processor = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                processor = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"processor": processor, "cores": os.cpu_count(), "python": platform.python_version(),
            "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS", "unset")}


def run_benchmarks(json_path: Path | None = None, only: Iterable[str] | None = None, *,
                   quick: bool = False) -> dict[str, Any]:
    """Run the benchmark groups, print one line a figure, and optionally write one JSON object.

    Parameters
    ----------
    json_path : pathlib.Path, optional
        Also write the figures there, with ``machine`` and ``quick``.
    only : iterable of str, optional
        The groups to run (default: every group of `GROUPS`; an unknown one raises
        `ValueError`).
    quick : bool
        Each group on far fewer steps, runs and repeats (a check that it runs).

    Returns
    -------
    dict
        Every figure (units in its name), ``machine`` and ``quick``.
    """
    selected = list(only) if only else list(GROUPS)
    unknown = [g for g in selected if g not in GROUPS]
    if unknown:
        raise ValueError(f"unknown benchmark group {unknown[0]!r} (known: {', '.join(GROUPS)})")
    results: dict[str, Any] = {}
    for group in selected:
        module = importlib.import_module(f"slungload.bench.{group}")
        figures = module.run(quick=quick)
        for key, value in figures.items():
            text = f"{value:.4g}" if isinstance(value, float) else str(value)
            print(f"{group:10s} {key:40s} {text}", flush=True)
        results.update(figures)
    results["machine"] = machine()
    results["quick"] = quick
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    return results
