"""Figures of a study report (PNG, Agg): the metrics that vary against each sweep axis
with 95% CI bands (oracles dashed, learning-off companions dotted), box plots per
condition, the nominal condition's time histories, and the LSPI learning curve across
seeds. Each reads only ``runs.csv`` (via `StudyResults`) and the runs' traces."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

from slungload.metrics import vehicle_path_gap_m
from slungload.studies.files import read_trace
from slungload.studies.study_results import (
    HEADLINE_METRIC,
    HORIZONTAL_METRIC,
    Condition,
    StudyResults,
    row_value,
    value_names,
)

__all__ = [
    "plot_boxes", "plot_learning_curve", "plot_metric_vs_axis", "plot_nominal_histories", "plot_sim_to_real_paths",
    "rolling_rms", "varying_metrics", "write_figures",
]

_DPI = 100
_LEARNING_WINDOW_S = 1.0


def _save(fig: Figure, path: Path) -> None:
    fig.savefig(path, dpi=_DPI)


def _numeric(values: Sequence[str]) -> list[float] | None:
    try:
        return [float(v) for v in values]
    except ValueError:
        return None


def _axis_slice(results: StudyResults, axis: int) -> list[Condition]:
    """Conditions along sweep axis `axis`, the other axes held at their nominal values."""
    anchor = results.nominal or results.conditions[0]
    return [c for c in results.conditions if all(c[j] == anchor[j] for j in range(len(c)) if j != axis)]


def varying_metrics(results: StudyResults) -> tuple[str, ...]:
    """The metrics whose ok-run values are not all the same.

    Bookkeeping counters such as a solver's failure count that stays 0, or the step
    count, are left out.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).

    Returns
    -------
    tuple of str
        The metrics, in `StudyResults.metrics` order.
    """
    out = []
    for metric in results.metrics:
        values = np.array([v for v in (row_value(r, metric) for r in results.rows if r["status"] == "ok")
                           if v is not None and math.isfinite(v)])
        if values.size and np.ptp(values) > 1e-12 * max(1.0, float(np.max(np.abs(values)))):
            out.append(metric)
    return tuple(out)


def _style(results: StudyResults, controller: str) -> str:
    if results.is_oracle(controller):
        return "--"
    return ":" if controller.endswith(".off") and not results.learns(controller) else "-"


def plot_metric_vs_axis(results: StudyResults, axis: int, path: Path) -> bool:
    """Draw every metric that varies (`varying_metrics`) against one sweep axis.

    One line and 95% CI band per controller.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    axis : int
        Index of the sweep axis.
    path : pathlib.Path
        The PNG to write.

    Returns
    -------
    bool
        False (no file) when no metric varies.
    """
    conditions = _axis_slice(results, axis)
    names = value_names(results.conditions)
    labels = [names.get(c[axis][1], c[axis][1]) for c in conditions]
    x = _numeric(labels)
    positions = x if x is not None else list(range(len(labels)))
    metrics = varying_metrics(results)
    if not metrics:
        return False
    cols = 3
    rows = math.ceil(len(metrics) / cols)
    fig = Figure(figsize=(4.2 * cols, 3.0 * rows))
    key = results.sweep_keys[axis]
    for i, metric in enumerate(metrics):
        ax = fig.add_subplot(rows, cols, i + 1)
        for n, controller in enumerate(results.controllers):
            cells = [results.interval(controller, c, metric) for c in conditions]
            mean = np.array([c.mean for c in cells])
            lo = np.array([c.lo if c.known else c.mean for c in cells])
            hi = np.array([c.hi if c.known else c.mean for c in cells])
            ax.plot(positions, mean, _style(results, controller), marker="o", ms=3, lw=1.2, color=f"C{n % 10}",
                    label=results.header(controller))
            ax.fill_between(positions, lo, hi, color=f"C{n % 10}", alpha=0.2, lw=0)
        ax.set_title(metric, fontsize=9)
        ax.grid(alpha=0.3)
        if x is None:
            ax.set_xticks(positions, labels, fontsize=7)
        ax.tick_params(labelsize=7)
        if i >= len(metrics) - cols:
            ax.set_xlabel(key, fontsize=8)
    fig.axes[0].legend(fontsize=6, loc="upper left")
    fig.suptitle(f"{results.name}: metrics vs {key} (mean, 95% CI over seeds; other axes nominal)", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    return True


def plot_boxes(results: StudyResults, metric: str, path: Path) -> None:
    """Draw box plots of a metric over seeds: one group per condition, one box per controller.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    metric : str
        The metric.
    path : pathlib.Path
        The PNG to write.
    """
    n_ctrl = len(results.controllers)
    width = 0.8 / n_ctrl
    fig = Figure(figsize=(max(6.0, 0.35 * n_ctrl * len(results.conditions) + 2), 4.0))
    ax = fig.add_subplot(1, 1, 1)
    for n, controller in enumerate(results.controllers):
        data, pos = [], []
        for g, condition in enumerate(results.conditions):
            values = [v for v in (row_value(r, metric) for r in results.cell(controller, condition)) if v is not None]
            if values:
                data.append(values)
                pos.append(g - 0.4 + width * (n + 0.5))
        if data:
            parts = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True, manage_ticks=False)
            for box in parts["boxes"]:
                box.set_facecolor(f"C{n % 10}")
                box.set_alpha(0.6)
            ax.plot([], [], color=f"C{n % 10}", lw=6, alpha=0.6, label=controller)
    ax.set_xticks(range(len(results.conditions)), [results.label(c) for c in results.conditions], fontsize=7,
                  rotation=30, ha="right")
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"{results.name}: {metric} per condition (box over seeds, status ok)", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def _first_ok(results: StudyResults, controller: str, condition: Condition) -> tuple[dict[str, str], Path] | None:
    rows = sorted(results.cell(controller, condition), key=lambda r: int(r["seed_value"]))
    for row in rows:
        trace = results.run_dir(row) / "trace.csv"
        if trace.is_file():
            return row, trace
    return None


def plot_nominal_histories(results: StudyResults, path: Path) -> bool:
    """Draw the load's x against its reference, tracking error and swing over time.

    Every controller at the nominal condition (first ok seed).

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    path : pathlib.Path
        The PNG to write.

    Returns
    -------
    bool
        False (no file) when no trace is there.
    """
    condition = results.nominal or results.conditions[0]
    fig = Figure(figsize=(9, 8))
    axes = [fig.add_subplot(4, 1, i + 1) for i in range(4)]
    drawn = False
    for n, controller in enumerate(results.controllers):
        first = _first_ok(results, controller, condition)
        if first is None:
            continue
        row, trace_path = first
        tr = read_trace(trace_path)
        if not drawn:
            axes[0].plot(tr["t"], tr["ref_x"], "k--", lw=1.0, label="reference")
            axes[1].plot(tr["t"], tr["ref_y"], "k--", lw=1.0)
        axes[0].plot(tr["t"], tr["load_x"], color=f"C{n % 10}", lw=1.0,
                     label=f"{controller} (seed {row['seed_value']})")
        axes[1].plot(tr["t"], tr["load_y"], color=f"C{n % 10}", lw=1.0)
        axes[2].plot(tr["t"], tr["err"], color=f"C{n % 10}", lw=1.0)
        axes[3].plot(tr["t"], np.degrees(np.hypot(tr["swing_x"], tr["swing_y"])), color=f"C{n % 10}", lw=1.0)
        drawn = True
    if not drawn:
        return False
    for ax, label in zip(axes, ("load x (m)", "load y (m)", "|p_ref - p_L| (m)", "swing (deg)"), strict=True):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7, ncol=3, loc="upper left")
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(f"{results.name}: time histories at the nominal condition ({results.label(condition)})",
                      fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    return True


def rolling_rms(t: np.ndarray, err: np.ndarray, window_s: float) -> np.ndarray:
    """Trailing RMS of `err` over the last `window_s` seconds at each sample.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times, s, increasing.
    err : numpy.ndarray
        The values (e.g. tracking error, m).
    window_s : float
        The window, s.

    Returns
    -------
    numpy.ndarray
        The RMS at each sample, in `err`'s unit.
    """
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    k = max(1, round(window_s / dt))
    c = np.concatenate([[0.0], np.cumsum(err * err)])
    idx = np.arange(1, len(err) + 1)
    lo = np.maximum(0, idx - k)
    return np.sqrt((c[idx] - c[lo]) / (idx - lo))


def _learning_curves(results: StudyResults, controller: str,
                     condition: Condition) -> tuple[np.ndarray, np.ndarray] | None:
    """Times (s) and the trailing RMS error (m) of each ok seed's learning episode, from
    the first full window on, cut to the shortest; None without traces."""
    curves = []
    t_ref = None
    for row in results.cell(controller, condition):
        folder = results.run_dir(row)
        trace_path = folder / "learn_trace.csv" if (folder / "learn_trace.csv").is_file() else folder / "trace.csv"
        if not trace_path.is_file():
            continue
        tr = read_trace(trace_path)
        curves.append(rolling_rms(tr["t"], tr["err"], _LEARNING_WINDOW_S))
        if t_ref is None or len(tr["t"]) > len(t_ref):
            t_ref = tr["t"]
    if not curves or t_ref is None:
        return None
    length = min(len(c) for c in curves)
    start = int(np.searchsorted(t_ref, _LEARNING_WINDOW_S))  # the first window is not full yet
    return t_ref[start:length], np.stack([c[start:length] for c in curves])


def plot_learning_curve(results: StudyResults, path: Path) -> bool:
    """Draw LSPI's tracking error over time across seeds, at the nominal condition.

    The trailing 1 s RMS (mean and 95% CI over seeds) of the learning episode.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    path : pathlib.Path
        The PNG to write.

    Returns
    -------
    bool
        False (no file) when the study has no learner.
    """
    condition = results.nominal or results.conditions[0]
    learners = [c for c in results.controllers if results.learns(c)]
    fig = Figure(figsize=(8, 4))
    ax = fig.add_subplot(1, 1, 1)
    drawn = False
    for controller in learners:
        curves = _learning_curves(results, controller, condition)
        if curves is None:
            continue
        t, data = curves
        colour = f"C{results.controllers.index(controller) % 10}"
        for curve in data:
            ax.plot(t, curve, color=colour, lw=0.4, alpha=0.35)
        mean = data.mean(axis=0)
        ax.plot(t, mean, color=colour, lw=1.6, label=f"{controller}: mean of {len(data)} seeds")
        if len(data) >= 2:
            half = stats.t.ppf(0.975, len(data) - 1) * data.std(axis=0, ddof=1) / math.sqrt(len(data))
            ax.fill_between(t, mean - half, mean + half, color=colour, alpha=0.25, lw=0, label="95% CI")
        drawn = True
    if not drawn:
        return False
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"trailing {_LEARNING_WINDOW_S:g} s RMS error (m)")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"{results.name}: LSPI learning curve at {results.label(condition)}", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    return True


def plot_sim_to_real_paths(results: StudyResults, path: Path) -> bool:
    """Draw, for the sim-to-real protocol, the vehicle's xy path on the real plant
    against the path the simulation predicted (frozen replay on the simulation), per
    controller, nominal condition, first ok seed.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    path : pathlib.Path
        The PNG to write.

    Returns
    -------
    bool
        False (no file) when the runs have no ``sim_trace.csv``.
    """
    condition = results.nominal or results.conditions[0]
    pairs = []
    for controller in results.controllers:
        first = _first_ok(results, controller, condition)
        if first is None:
            continue
        trace_path = first[1]
        if (trace_path.parent / "sim_trace.csv").is_file():
            pairs.append((controller, read_trace(trace_path), read_trace(trace_path.parent / "sim_trace.csv")))
    if not pairs:
        return False
    fig = Figure(figsize=(4.0 * len(pairs), 4.2))
    for i, (controller, real, sim) in enumerate(pairs):
        ax = fig.add_subplot(1, len(pairs), i + 1)
        ax.plot(sim["quad_x"], sim["quad_y"], "k--", lw=1.0, label="simulation (predicted)")
        ax.plot(real["quad_x"], real["quad_y"], color=f"C{results.controllers.index(controller) % 10}", lw=1.0,
                label="real plant")
        gap = vehicle_path_gap_m(real, sim)
        ax.set_title(f"{controller}: max gap {gap.max() * 100:.1f} cm", fontsize=9)
        ax.set_xlabel("quad x (m)")
        ax.set_ylabel("quad y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{results.name}: vehicle path, real plant vs simulation ({results.label(condition)})", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    return True


def write_figures(results: StudyResults) -> list[str]:
    """Write every figure into the study folder's ``figures/``.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).

    Returns
    -------
    list of str
        The figures' paths relative to the study folder.
    """
    folder = results.out_dir / "figures"
    folder.mkdir(exist_ok=True)
    written = []
    for axis, key in enumerate(results.sweep_keys):
        name = f"metrics_vs_{key.replace('.', '_')}.png"
        if plot_metric_vs_axis(results, axis, folder / name):
            written.append(name)
    for metric in (HEADLINE_METRIC, HORIZONTAL_METRIC, "rms_swing_deg"):
        if metric in results.metrics:
            name = f"box_{metric}.png"
            plot_boxes(results, metric, folder / name)
            written.append(name)
    if plot_nominal_histories(results, folder / "nominal_time_histories.png"):
        written.append("nominal_time_histories.png")
    if plot_learning_curve(results, folder / "lspi_learning_curve.png"):
        written.append("lspi_learning_curve.png")
    if plot_sim_to_real_paths(results, folder / "sim_to_real_paths.png"):
        written.append("sim_to_real_paths.png")
    return [f"figures/{name}" for name in written]
