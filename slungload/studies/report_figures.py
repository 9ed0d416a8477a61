"""Figures of a study report (PNG), each keeping the rules of
`slungload.studies.figure_rules` (docs/conventions.md "Figures"): the summary figure first
(`slungload.studies.summary_figure`), then the metrics that vary against each sweep axis
with 95% CI bands, box plots over seeds at the nominal condition, the nominal condition's
time histories, the LSPI learning curve across seeds, and the sim-to-real paths. Each
reads only ``runs.csv`` (via `StudyResults`) and the runs' traces."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from scipy import stats

from slungload.metrics import vehicle_path_gap_m
from slungload.studies.figure_rules import (
    DPI,
    FONT_PT,
    MAX_WIDTH_IN,
    TITLE_PT,
    is_counter,
    legend_outside,
    legend_panel,
    new_figure,
    set_value_scale,
)
from slungload.studies.files import read_trace
from slungload.studies.report_markdown import SUMMARY_FIGURE
from slungload.studies.results_store import EXTRA_COLUMN
from slungload.studies.study_results import (
    HEADLINE_METRIC,
    HORIZONTAL_METRIC,
    Condition,
    StudyResults,
    row_value,
    value_names,
)
from slungload.studies.summary_figure import column_order, study_row_styles, summary_figure

__all__ = [
    "boxes_figure", "metric_vs_axis_figure", "nominal_histories_figure", "panel_metrics",
    "plot_boxes", "plot_learning_curve", "plot_metric_vs_axis", "plot_nominal_histories", "plot_sim_to_real_paths",
    "rolling_rms", "varying_metrics", "write_figures",
]

_LEARNING_WINDOW_S = 1.0
_PANEL_COLUMNS = 3
_LEGEND_COLUMNS = 4


def _save(fig: Figure, path: Path) -> None:
    fig.savefig(path, dpi=DPI)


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


def panel_metrics(results: StudyResults) -> tuple[str, ...]:
    """The metrics a figure draws a panel for: those that vary (`varying_metrics`) and
    are not counters (`slungload.studies.figure_rules.is_counter`, judged on the raw
    ``extra`` values a controller's ``stats()`` reported).

    Parameters
    ----------
    results : StudyResults
        The study's rows.

    Returns
    -------
    tuple of str
        The metrics, in `StudyResults.metrics` order.
    """
    raw: dict[str, list[object]] = {}
    for row in results.rows:
        for key, value in json.loads(row.get(EXTRA_COLUMN) or "{}").items():
            raw.setdefault(key, []).append(value)
    return tuple(m for m in varying_metrics(results) if not is_counter(m, raw.get(m, ())))


def _legend_entries(results: StudyResults, controllers: Sequence[str]) -> tuple[list[Line2D], list[str]]:
    styles = study_row_styles(results)
    handles = [Line2D([], [], lw=1.4, ms=4, **styles[c].line()) for c in controllers]
    return handles, [results.header(c) for c in controllers]


def metric_vs_axis_figure(results: StudyResults, axis: int) -> Figure | None:
    """Every metric with a panel (`panel_metrics`) against one sweep axis, the other axes nominal.

    One line (mean over the ok seeds) and 95% CI band per controller in its family's
    style (along an axis of categories, such as trajectories, a marker and error bar per
    controller and category); no panel for a metric whose means are all equal along this axis; a log value
    axis where a panel's means span more than a decade (limits a factor 3 beyond them);
    one legend below the panels.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    axis : int
        Index of the sweep axis.

    Returns
    -------
    matplotlib.figure.Figure or None
        None when no metric has a panel.
    """
    conditions = _axis_slice(results, axis)
    controllers = column_order(results)
    means = {m: np.array([[results.interval(c, k, m).mean for k in conditions] for c in controllers])
             for m in panel_metrics(results)}
    # A metric that varies over the study may still be constant along this slice.
    metrics = [m for m, v in means.items() if np.isfinite(v).any() and np.nanmax(v) - np.nanmin(v) > 1e-12 *
               max(1.0, float(np.nanmax(np.abs(v))))]
    if not metrics:
        return None
    names = value_names(results.conditions)
    labels = [names.get(c[axis][1], c[axis][1]) for c in conditions]
    x = _numeric(labels)
    positions = x if x is not None else list(range(len(labels)))
    styles = study_row_styles(results)
    rows = math.ceil(len(metrics) / _PANEL_COLUMNS)
    legend_rows = math.ceil(len(controllers) / _LEGEND_COLUMNS)
    fig = new_figure(MAX_WIDTH_IN, 2.3 * rows + 0.9 + 0.17 * legend_rows)
    key = results.sweep_keys[axis]
    for i, metric in enumerate(metrics):
        ax = fig.add_subplot(rows, _PANEL_COLUMNS, i + 1)
        for n, controller in enumerate(controllers):
            cells = [results.interval(controller, c, metric) for c in conditions]
            mean = np.array([c.mean for c in cells])
            lo = np.array([c.lo if c.known else c.mean for c in cells])
            hi = np.array([c.hi if c.known else c.mean for c in cells])
            style = styles[controller]
            if x is None:
                # Categories (e.g. trajectories): no line between them, each controller a
                # little apart with its interval as an error bar.
                at = np.array(positions) + 0.5 * (n + 0.5 - len(controllers) / 2) / len(controllers)
                ax.errorbar(at, mean, yerr=[mean - lo, hi - mean], ms=3, elinewidth=0.8,
                            **{**style.line(), "linestyle": "none"})
            else:
                ax.plot(positions, mean, ms=3, lw=1.1, **style.line())
                ax.fill_between(positions, lo, hi, color=style.colour, alpha=0.08, lw=0)
        # The means decide the scale and, on a log axis, the limits: a wide band of few
        # seeds (reaching zero or below) is clipped at the edge rather than setting them.
        drawn = means[metric][np.isfinite(means[metric])]
        if set_value_scale(ax, drawn):
            ax.set_ylim(float(drawn.min()) / 3.0, float(drawn.max()) * 3.0)
        if x is not None:
            set_value_scale(ax, x, "x")
        else:
            ax.set_xticks(positions, labels)
        ax.set_title(metric, fontsize=FONT_PT + 1)
        ax.grid(alpha=0.3, which="both" if ax.get_yscale() == "log" else "major")
        ax.tick_params(labelsize=FONT_PT)
        if i >= len(metrics) - _PANEL_COLUMNS:
            ax.set_xlabel(key, fontsize=FONT_PT)
    legend_panel(fig, *_legend_entries(results, controllers), ncols=_LEGEND_COLUMNS)
    fig.suptitle(f"{results.name}: metrics vs {key} (mean, 95% CI over seeds; other axes nominal)",
                 fontsize=TITLE_PT)
    return fig


def plot_metric_vs_axis(results: StudyResults, axis: int, path: Path) -> bool:
    """Write `metric_vs_axis_figure` as a PNG.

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
        False (no file) when no metric has a panel.
    """
    fig = metric_vs_axis_figure(results, axis)
    if fig is None:
        return False
    _save(fig, path)
    return True


def boxes_figure(results: StudyResults, metric: str) -> Figure:
    """Box plots of a metric over the ok seeds at the nominal condition, one box per controller.

    Boxes in their controller's family colour, a log axis where the values span more
    than a decade (the other conditions are in the summary figure and the report's tables).

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    metric : str
        The metric.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    condition = results.nominal or results.conditions[0]
    controllers = column_order(results)
    styles = study_row_styles(results)
    fig = new_figure(MAX_WIDTH_IN, 1.3 + 0.24 * len(controllers))
    ax = fig.add_subplot(1, 1, 1)
    drawn: list[float] = []
    for n, controller in enumerate(controllers):
        values = [v for v in (row_value(r, metric) for r in results.cell(controller, condition)) if v is not None]
        if not values:
            continue
        parts = ax.boxplot([values], positions=[n], widths=0.6, orientation="horizontal", patch_artist=True,
                           manage_ticks=False, medianprops={"color": "black"})
        for box in parts["boxes"]:
            box.set_facecolor(styles[controller].colour)
            box.set_alpha(0.6)
        drawn += values
    set_value_scale(ax, drawn, "x")
    ax.set_yticks(range(len(controllers)), [results.header(c) for c in controllers], fontsize=FONT_PT)
    for tick, controller in zip(ax.get_yticklabels(), controllers, strict=True):
        tick.set_color(styles[controller].colour)
    ax.set_ylim(len(controllers) - 0.5, -0.5)
    ax.set_xlabel(metric, fontsize=FONT_PT)
    ax.tick_params(labelsize=FONT_PT)
    ax.grid(alpha=0.3, axis="x", which="both")
    ax.set_title(f"{results.name}: {metric} over seeds (status ok)\nat {results.label(condition)}",
                 fontsize=TITLE_PT)
    return fig


def plot_boxes(results: StudyResults, metric: str, path: Path) -> None:
    """Write `boxes_figure` as a PNG.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    metric : str
        The metric.
    path : pathlib.Path
        The PNG to write.
    """
    _save(boxes_figure(results, metric), path)


def _first_ok(results: StudyResults, controller: str, condition: Condition) -> tuple[dict[str, str], Path] | None:
    rows = sorted(results.cell(controller, condition), key=lambda r: int(r["seed_value"]))
    for row in rows:
        trace = results.run_dir(row) / "trace.csv"
        if trace.is_file():
            return row, trace
    return None


def nominal_histories_figure(results: StudyResults) -> Figure | None:
    """The load's tracking error (whole, horizontal, height) and the swing over time.

    Every controller at the nominal condition (its first ok seed with a trace), in its
    family's style; each panel on a log axis where it spans more than a decade (the
    errors' exact zeros at the start left out).

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).

    Returns
    -------
    matplotlib.figure.Figure or None
        None when no trace is there.
    """
    condition = results.nominal or results.conditions[0]
    controllers = column_order(results)
    styles = study_row_styles(results)
    drawn = []
    traces = []
    for controller in controllers:
        first = _first_ok(results, controller, condition)
        if first is not None:
            drawn.append(controller)
            traces.append(read_trace(first[1]))
    if not drawn:
        return None
    legend_rows = math.ceil(len(drawn) / _LEGEND_COLUMNS)
    fig = new_figure(MAX_WIDTH_IN, 8.0 + 0.17 * legend_rows)
    axes = fig.subplots(4, 1, sharex=True)
    drawn_values: list[list[float]] = [[], [], [], []]
    for controller, tr in zip(drawn, traces, strict=True):
        style = {"color": styles[controller].colour, "ls": styles[controller].linestyle, "lw": 0.9}
        panels = (tr["err"], np.hypot(tr["ref_x"] - tr["load_x"], tr["ref_y"] - tr["load_y"]),
                  tr["ref_z"] - tr["load_z"], np.degrees(np.hypot(tr["swing_x"], tr["swing_y"])))
        for ax, values, seen in zip(axes, panels, drawn_values, strict=True):
            ax.plot(tr["t"], values, **style)
            seen += list(values[np.isfinite(values)])
    for ax, values in zip(axes, drawn_values, strict=True):
        set_value_scale(ax, values, time_history=True)
    labels = ("|p_ref - p_L| (m)", "horizontal |p_ref - p_L| (m)", "z_ref - z_L (m)", "swing (deg)")
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label, fontsize=FONT_PT)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=FONT_PT)
    axes[-1].set_xlabel("t (s)", fontsize=FONT_PT)
    handles, names = _legend_entries(results, drawn)
    for handle in handles:
        handle.set_marker("")
    legend_panel(fig, handles, names, ncols=_LEGEND_COLUMNS)
    fig.suptitle(f"{results.name}: time histories at the nominal condition, first ok seed\n"
                 f"({results.label(condition)})", fontsize=TITLE_PT)
    return fig


def plot_nominal_histories(results: StudyResults, path: Path) -> bool:
    """Write `nominal_histories_figure` as a PNG.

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
    fig = nominal_histories_figure(results)
    if fig is None:
        return False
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

    The trailing 1 s RMS (mean and 95% CI over seeds) of the learning episode, each
    learner in its family colour; a log axis where it spans more than a decade.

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
    learners = [c for c in column_order(results) if results.learns(c)]
    styles = study_row_styles(results)
    fig = new_figure(MAX_WIDTH_IN, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    drawn: list[float] = []
    for controller in learners:
        curves = _learning_curves(results, controller, condition)
        if curves is None:
            continue
        t, data = curves
        colour = styles[controller].colour
        for curve in data:
            ax.plot(t, curve, color=colour, lw=0.4, alpha=0.35)
        mean = data.mean(axis=0)
        ax.plot(t, mean, color=colour, lw=1.6, label=f"{controller}: mean of {len(data)} seeds")
        if len(data) >= 2:
            half = stats.t.ppf(0.975, len(data) - 1) * data.std(axis=0, ddof=1) / math.sqrt(len(data))
            ax.fill_between(t, mean - half, mean + half, color=colour, alpha=0.25, lw=0, label="95% CI")
        drawn += list(data.ravel())
    if not drawn:
        return False
    if not set_value_scale(ax, drawn):
        ax.set_ylim(bottom=0.0)
    ax.set_xlabel("t (s)", fontsize=FONT_PT)
    ax.set_ylabel(f"trailing {_LEARNING_WINDOW_S:g} s RMS error (m)", fontsize=FONT_PT)
    ax.tick_params(labelsize=FONT_PT)
    ax.grid(alpha=0.3)
    legend_outside(ax)
    ax.set_title(f"{results.name}: LSPI learning curve at {results.label(condition)}", fontsize=TITLE_PT)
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
    styles = study_row_styles(results)
    pairs = []
    for controller in column_order(results):
        first = _first_ok(results, controller, condition)
        if first is None:
            continue
        trace_path = first[1]
        if (trace_path.parent / "sim_trace.csv").is_file():
            pairs.append((controller, read_trace(trace_path), read_trace(trace_path.parent / "sim_trace.csv")))
    if not pairs:
        return False
    columns = min(len(pairs), _PANEL_COLUMNS)
    rows = math.ceil(len(pairs) / columns)
    fig = new_figure(MAX_WIDTH_IN, 3.2 * rows + 1.0)
    for i, (controller, real, sim) in enumerate(pairs):
        ax = fig.add_subplot(rows, columns, i + 1)
        ax.plot(sim["quad_x"], sim["quad_y"], "k:", lw=1.2)
        ax.plot(real["quad_x"], real["quad_y"], color=styles[controller].colour, lw=1.0)
        gap = vehicle_path_gap_m(real, sim)
        ax.set_title(f"{controller}: max gap {gap.max() * 100:.1f} cm", fontsize=FONT_PT + 1)
        ax.set_xlabel("quad x (m)", fontsize=FONT_PT)
        ax.set_ylabel("quad y (m)", fontsize=FONT_PT)
        ax.tick_params(labelsize=FONT_PT)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    legend_panel(fig, [Line2D([], [], color="k", ls=":", lw=1.2), Line2D([], [], color="0.4", lw=1.0)],
                 ["simulation (predicted)", "real plant (each controller's colour)"], ncols=2)
    fig.suptitle(f"{results.name}: vehicle path, real plant vs simulation ({results.label(condition)})",
                 fontsize=TITLE_PT)
    _save(fig, path)
    return True


def write_figures(results: StudyResults) -> list[str]:
    """Write every figure into the study folder's ``figures/``, the summary first.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).

    Returns
    -------
    list of str
        The figures' paths relative to the study folder, `SUMMARY_FIGURE` first when
        the study has a baseline to compare against.
    """
    folder = results.out_dir / "figures"
    folder.mkdir(exist_ok=True)
    written = []
    summary = summary_figure(results)
    if summary is not None:
        _save(summary, results.out_dir / SUMMARY_FIGURE)
        written.append(Path(SUMMARY_FIGURE).name)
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
