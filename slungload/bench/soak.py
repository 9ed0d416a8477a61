"""The soak flight: hours of `pd` on the figure eight with sensor noise and gusts, its trace
streamed to disk (`slungload.trace_stream.TraceWriter`), and the process's peak memory.

Not a group of `slungload bench`: the peak resident memory (``resource.getrusage``) is the
whole process's, so the flight runs alone in a fresh one::

    OPENBLAS_NUM_THREADS=1 python -m slungload.bench.soak            # 2 h: 360,000 steps
    OPENBLAS_NUM_THREADS=1 python -m slungload.bench.soak --hours 0.1 --out soak

It prints one JSON object: steps flown, wall time (s), peak resident memory (MB), the trace's
size on disk (MB) and the flight's rms error after settle (m).
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["SOAK_SCENARIO", "main", "soak"]

SOAK_SCENARIO: dict[str, Any] = {
    "name": "soak", "settle_s": 10.0, "trajectory": {"kind": "figure8", "period_s": 20.0},
    "noise": {"quad_position_std_m": 0.01, "swing_angle_std_rad": 0.02}, "wind": {"gust_std_mps": 0.3},
    "controller": {"kind": "pd"},
}
"""The soak's scenario tables, but for its ``duration_s``."""


def soak(hours: float, out: Path) -> dict[str, Any]:
    """Fly `hours` of `SOAK_SCENARIO` with the trace streamed to ``out/trace.csv``.

    Parameters
    ----------
    hours : float
        Flight time, h.
    out : pathlib.Path
        An existing folder for the trace.

    Returns
    -------
    dict
        ``steps``, ``wall_s``, ``peak_rss_mb`` (the process's, ``ru_maxrss``), ``trace_mb``
        and ``rms_error_after_settle_m``.
    """
    from slungload.studies import run_episode, scenario_from_dict
    from slungload.trace_stream import TraceWriter

    scenario = scenario_from_dict({**SOAK_SCENARIO, "duration_s": hours * 3600.0})
    writer = TraceWriter(out / "trace.csv")
    started = time.perf_counter()
    result = run_episode(scenario, trace_sink=writer)
    wall_s = time.perf_counter() - started
    return {"hours": hours, "steps": result.metrics["steps"], "wall_s": round(wall_s, 1),
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
            "trace_mb": round(writer.path.stat().st_size / 2**20, 1),
            "rms_error_after_settle_m": result.metrics["rms_error_after_settle_m"]}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the soak from the command line and print its figures as JSON.

    Parameters
    ----------
    argv : sequence of str, optional
        ``[--hours H] [--out DIR]`` (default 2 h into a temporary folder, removed after).

    Returns
    -------
    int
        0.
    """
    parser = argparse.ArgumentParser(prog="python -m slungload.bench.soak", description=__doc__.split("\n")[0])
    parser.add_argument("--hours", type=float, default=2.0, help="flight time, h (default 2: 360,000 steps)")
    parser.add_argument("--out", type=Path, help="keep the trace in this folder (default: a temporary one)")
    args = parser.parse_args(argv)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        figures = soak(args.hours, args.out)
    else:
        with tempfile.TemporaryDirectory() as folder:
            figures = soak(args.hours, Path(folder))
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
