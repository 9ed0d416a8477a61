"""The summary figure a study report opens with (`summary_figure`): conditions x
controllers, each cell the paired ratio of the controller's ``rms_error_after_settle_m``
to that condition's best baseline (`slungload.studies.study_results.advantage_matrix`) on
a logarithmic colour scale diverging at 1, with the verdict of its 95% interval marked and
the best baseline named beside each row. The figure rules of
`slungload.studies.figure_rules` apply: family colours on the column labels, at most 900 px
wide."""

from __future__ import annotations

import math
from typing import cast

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

from slungload.studies.figure_rules import FONT_PT, MAX_WIDTH_IN, TITLE_PT, RowKind, RowStyle, new_figure, row_styles
from slungload.studies.study_results import (
    HEADLINE_METRIC,
    Condition,
    StudyResults,
    advantage_matrix,
    value_names,
    verdict,
)

__all__ = ["FAILED_COLOUR", "MARKS", "NO_DATA_COLOUR", "column_order", "study_row_styles", "summary_figure"]

MARKS = {"better": "▼", "worse": "▲", "best": "●"}
"""Cell marks: the ratio's 95% interval lies below 1, above 1; the row's best baseline."""

FAILED_COLOUR = "#3a3a3a"
"""A cell with a run that diverged or failed: hatched, crossed, no ratio."""

NO_DATA_COLOUR = "#e0e0e0"
"""A cell without a ratio and without a failure (no run recorded, or fewer than two seeds)."""

_ROW_IN = 0.24
_NUMBERED_COLUMNS = 12  # up to this many columns a cell is wide enough to print its ratio
_SPAN_LIMITS = (1.5, 100.0)


def study_row_styles(results: StudyResults) -> dict[str, RowStyle]:
    """Every controller's colour family and style (`slungload.studies.figure_rules.row_styles`).

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).

    Returns
    -------
    dict of str to RowStyle
        Per controller label.
    """
    off_of = {off: learner for learner in results.controllers if (off := results.off_row(learner))}
    return row_styles([(c, cast(RowKind, results.role(c))) for c in column_order(results)], off_of)


def column_order(results: StudyResults) -> list[str]:
    """The controllers grouped by family: baselines, each learner followed by its ``.off``
    row, then oracles, each group in the study's order.

    Parameters
    ----------
    results : StudyResults
        The study's rows.

    Returns
    -------
    list of str
        The controller labels.
    """
    roles = {c: results.role(c) for c in results.controllers}
    order = [c for c in results.controllers if roles[c] == "baseline"]
    for learner in (c for c in results.controllers if roles[c] == "learner"):
        order.append(learner)
        off = results.off_row(learner)
        if off is not None:
            order.append(off)
    order += [c for c in results.controllers if roles[c] == "off" and c not in order]
    return order + [c for c in results.controllers if roles[c] == "oracle"]


def _row_label(condition: Condition, names: dict[str, str]) -> str:
    return ", ".join(names.get(v, v) for _, v in condition) or "base"


def _failed(results: StudyResults, controller: str, condition: Condition) -> bool:
    return any(r["status"] != "ok" for r in results.cell(controller, condition, None))


def _ratio_ticks(span: float) -> list[float]:
    candidates = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 0.67, 1.0, 1.5, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
    ticks = [t for t in candidates if 1.0 / span <= t <= span]
    return ticks[::2] if len(ticks) > 9 else ticks


def summary_figure(results: StudyResults, metric: str = HEADLINE_METRIC) -> Figure | None:
    """Draw the study's answer: every controller's paired ratio to each condition's best baseline.

    Rows are conditions, columns controllers (`column_order`). A cell's colour is the
    mean paired ratio ``metric(controller) / metric(best baseline)`` over the seeds on a
    log scale diverging at 1 (blue: lower error than the best baseline; red: higher);
    ▼ / ▲ mark a 95% interval wholly below / above 1 (`verdict`), ● the best baseline
    itself, named again at the row's right; up to 12 columns each cell prints its ratio.
    A cell where any run diverged or failed is drawn dark, hatched and crossed, with no
    ratio (its ok seeds would be a biased sample); a cell with no ratio otherwise (no
    runs, or no paired seed) is light grey.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    metric : str
        The metric compared.

    Returns
    -------
    matplotlib.figure.Figure or None
        None when no condition has a best baseline (the study has no baseline, or no
        baseline finished a run ok).
    """
    rows = advantage_matrix(results, metric)
    if not any(r.best for r in rows):
        return None
    columns = column_order(results)
    ratio = np.full((len(rows), len(columns)), math.nan)
    marks: list[tuple[int, int, str]] = []
    failed: list[tuple[int, int]] = []
    for i, row in enumerate(rows):
        for j, controller in enumerate(columns):
            if _failed(results, controller, row.condition):
                failed.append((i, j))
            elif controller == row.best:
                ratio[i, j] = 1.0
                marks.append((i, j, MARKS["best"]))
            elif row.best is not None and row.ratios[controller].n > 0:
                cell = row.ratios[controller]
                ratio[i, j] = cell.mean if cell.mean > 0 else math.nan
                if verdict(cell) in MARKS:
                    marks.append((i, j, MARKS[verdict(cell)]))
    finite = ratio[np.isfinite(ratio)]
    span = float(np.clip(np.max(np.abs(np.log(finite))) if finite.size else 0.0, *np.log(_SPAN_LIMITS)))
    span = math.exp(span)
    norm = LogNorm(vmin=1.0 / span, vmax=span)
    cmap = colormaps["RdBu_r"].with_extremes(bad=NO_DATA_COLOUR)

    fig = new_figure(MAX_WIDTH_IN, 2.4 + _ROW_IN * len(rows))
    ax = fig.add_subplot(1, 1, 1)
    image = ax.imshow(np.ma.masked_invalid(ratio), cmap=cmap, norm=norm, aspect="auto", interpolation="nearest")
    for i, j in failed:
        # Faint hatch lines (the edge colour) so that the cross on top stays legible.
        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1.0, 1.0, facecolor=FAILED_COLOUR, hatch="///",
                               edgecolor="#6e6e6e", lw=0.0))
        ax.text(j, i, "✕", ha="center", va="center", color="white", fontsize=FONT_PT + 2, fontweight="bold")
    numbers = len(columns) <= _NUMBERED_COLUMNS
    marked = {(i, j): mark for i, j, mark in marks}
    for i, j in zip(*np.nonzero(np.isfinite(ratio)), strict=True):
        mark = marked.get((i, j), "")
        if mark == MARKS["best"] or not numbers:
            text = mark
        else:
            # Near 1 three decimals, so that a significant 1.004 does not print as 1.
            value = f"{ratio[i, j]:.3f}" if 0.9 <= ratio[i, j] < 1.1 else f"{ratio[i, j]:.3g}"
            text = f"{value} {mark}".strip()
        if text:
            ax.text(j, i, text, ha="center", va="center", fontsize=FONT_PT,
                    color="white" if abs(float(norm(ratio[i, j])) - 0.5) > 0.3 else "black")
    for i in range(1, len(rows)):
        # A line where the first sweep axis changes value groups the rows (with more than one axis).
        if len(results.sweep_keys) > 1 and rows[i].condition[:1] != rows[i - 1].condition[:1]:
            ax.axhline(i - 0.5, color="black", lw=1.2)
    ax.set_xticks(np.arange(len(columns)), columns, rotation=55, ha="right", rotation_mode="anchor",
                  fontsize=FONT_PT)
    styles = study_row_styles(results)
    for tick, controller in zip(ax.get_xticklabels(), columns, strict=True):
        tick.set_color(styles[controller].colour)
    names = value_names(results.conditions)
    ax.set_yticks(np.arange(len(rows)), [_row_label(r.condition, names) for r in rows], fontsize=FONT_PT)
    ax.set_ylabel(", ".join(k.rsplit(".", 1)[-1] if not k.endswith(".kind") else k for k in results.sweep_keys)
                  or "condition", fontsize=FONT_PT)
    ax.tick_params(length=0)
    ax.set_xticks(np.arange(len(columns) + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(len(rows) + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="white", lw=0.6)
    ax.tick_params(which="minor", length=0)
    best = ax.secondary_yaxis("right")
    best.set_yticks(np.arange(len(rows)), [f"best: {r.best or '-'}" for r in rows], fontsize=FONT_PT)
    best.tick_params(length=0)
    bar = fig.colorbar(image, ax=ax, location="top", shrink=0.55, aspect=35, pad=0.01)
    bar.ax.xaxis.set_major_locator(FixedLocator(_ratio_ticks(span)))
    bar.ax.xaxis.set_minor_locator(NullLocator())
    bar.ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    bar.ax.tick_params(labelsize=FONT_PT)
    bar.set_label(f"{metric} / best baseline's (paired by seed; log scale)", fontsize=FONT_PT)
    fig.suptitle(f"{results.name}: each controller against each condition's best baseline\n"
                 f"{MARKS['better']} / {MARKS['worse']}: 95% interval below / above 1; {MARKS['best']}: the best "
                 "baseline; ✕ (dark): a run diverged or failed; grey: no ratio", fontsize=TITLE_PT)
    return fig

