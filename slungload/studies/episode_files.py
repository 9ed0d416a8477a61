"""The episode output folder (docs/conventions.md "Episode output folder"): metrics.json,
trace.csv, scenario.toml, figures/."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from slungload.studies.figures import plot_error_swing, plot_path
from slungload.studies.files import atomic_write, write_trace
from slungload.studies.runner import EpisodeResult

__all__ = ["write_episode", "write_metrics"]


def write_metrics(metrics: Mapping[str, Any], path: Path) -> None:
    """Write `metrics` as indented JSON.

    Parameters
    ----------
    metrics : mapping
        The ``metrics.json`` content.
    path : pathlib.Path
        The file to write (atomically).
    """
    atomic_write(path, json.dumps(dict(metrics), indent=2, sort_keys=True) + "\n")


def write_episode(result: EpisodeResult, out_dir: str | Path, *, figures: bool = True, streamed: bool = False) -> Path:
    """Write the episode folder for `result` (docs/conventions.md "Episode output folder").

    Parameters
    ----------
    result : EpisodeResult
        The episode.
    out_dir : str or pathlib.Path
        The folder (created if needed).
    figures : bool
        Draw the figures (PNG) too.
    streamed : bool
        The episode streamed its trace to ``trace.csv`` in the folder as it flew
        (`slungload.trace_stream.TraceWriter`): the other files are written, no figures
        (they would need the whole trace in memory).

    Returns
    -------
    pathlib.Path
        The folder written: ``metrics.json``, ``trace.csv``, ``scenario.toml`` and ``figures/``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not streamed:
        write_trace(result.trace, out / "trace.csv")
    result.scenario.write(out / "scenario.toml")
    if figures and not streamed:
        fig_dir = out / "figures"
        fig_dir.mkdir(exist_ok=True)
        label = f"{result.scenario.name}: {result.metrics['controller']}, seed {result.metrics['seed']}"
        plot_path(result.trace, fig_dir / "path_xy.png", label)
        plot_error_swing(result.trace, fig_dir / "error_swing.png", label)
    write_metrics(result.metrics, out / "metrics.json")
    return out
