"""The episode output folder (DESIGN.md section 6): metrics.json, trace.csv, scenario.toml, figures/."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from slungload.studies.figures import plot_error_swing, plot_path
from slungload.studies.runner import TRACE_COLUMNS, EpisodeResult


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def write_trace(trace: Mapping[str, np.ndarray], path: Path) -> None:
    """Write `trace` as CSV with the `TRACE_COLUMNS` header."""
    data = np.column_stack([trace[c] for c in TRACE_COLUMNS]) if len(trace["t"]) else np.empty((0, len(TRACE_COLUMNS)))
    lines = [",".join(TRACE_COLUMNS)] + [",".join(f"{v:.9g}" for v in row) for row in data]
    _atomic_write(path, "\n".join(lines) + "\n")


def read_trace(path: str | Path) -> dict[str, np.ndarray]:
    """Read a ``trace.csv`` back into column arrays."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    header = Path(path).read_text().split("\n", 1)[0].split(",")
    return {name: data[:, i] for i, name in enumerate(header)}


def write_metrics(metrics: Mapping[str, Any], path: Path) -> None:
    """Write `metrics` as indented JSON."""
    _atomic_write(path, json.dumps(dict(metrics), indent=2, sort_keys=True) + "\n")


def write_episode(result: EpisodeResult, out_dir: str | Path, *, figures: bool = True) -> Path:
    """Write the episode folder for `result` into `out_dir` (created if needed)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_trace(result.trace, out / "trace.csv")
    result.scenario.write(out / "scenario.toml")
    if figures:
        fig_dir = out / "figures"
        fig_dir.mkdir(exist_ok=True)
        label = f"{result.scenario.name}: {result.metrics['controller']}, seed {result.metrics['seed']}"
        plot_path(result.trace, fig_dir / "path_xy.png", label)
        plot_error_swing(result.trace, fig_dir / "error_swing.png", label)
    write_metrics(result.metrics, out / "metrics.json")
    return out
