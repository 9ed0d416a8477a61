"""The rules every figure of the package keeps (docs/conventions.md "Figures"), in one place.

- Size: at most `MAX_WIDTH_IN` x `DPI` = 900 px wide, about the width GitHub shows an
  image at in a Markdown page, so a figure is seen at 1:1; text at least `FONT_PT`.
- Scale: a value axis is logarithmic where its positive values span more than a decade
  (`spans_decades`, `set_value_scale`; for a time history the peak against the median):
  errors from 1 mm to 300 mm stay apart instead of collapsing onto the axis.
- Panels: none for a metric that is constant over the figure's rows, nor for a counter
  (`is_counter`: bookkeeping such as a solver's failure count or the steps learnt from).
- Colour families (`row_styles`): baselines in cool colours, solid; learners in warm
  colours, solid, each learner's learning-off companion (``.off``) in its learner's
  colour, dashed, hollow markers; oracles in greys, dash-dotted. Markers tell members
  of a family apart.
- Legends never cover data: they sit outside the axes (`legend_outside`) or in a panel of
  their own (`legend_panel`).

Figures are `matplotlib.figure.Figure` objects with constrained layout; no backend is chosen.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__ = [
    "COUNTER_METRICS", "DPI", "FONT_PT", "MAX_WIDTH_IN", "RowKind", "RowStyle", "TIME_HISTORY_DECADES", "TITLE_PT",
    "is_counter", "legend_outside", "legend_panel", "new_figure", "row_styles", "set_value_scale", "spans_decades",
]

DPI = 100
"""Dots per inch of every PNG."""

MAX_WIDTH_IN = 9.0
"""The widest figure, in: 900 px at `DPI`."""

FONT_PT = 8.0
"""The smallest text (tick labels, legends), pt: 11 px at `DPI`."""

TITLE_PT = 10.0
"""Titles, pt."""

TIME_HISTORY_DECADES = 3.0
"""How many decades below its peak a time history's log axis shows."""

COUNTER_METRICS = frozenset({
    "steps", "failure", "swing_over_bound_s", "solver_failures", "swing_relaxed_steps",
    "lspi_solves", "lspi_transitions", "lspi_regularised_solves", "lspi_kept_theta",
})
"""Metrics that count events (steps, solver fallbacks, LSPI solves) or flag a run
(``failure``, whose rate the report tabulates), or time a run spent beyond a bound
(``swing_over_bound_s``, a count of control steps): no figure draws a panel for them.
Integer values a controller's ``stats()`` reports are counters too (`is_counter`)."""

RowKind = Literal["baseline", "learner", "off", "oracle"]

# Medium to dark shades only: the colours also mark tick labels, which must read on white.
_BASELINE_COLOURS = ("#1f77b4", "#2ca02c", "#0e8c99", "#9467bd", "#393b79", "#637939", "#5254a3", "#3182bd",
                     "#31a354", "#756bb1", "#08519c", "#006d2c")
_LEARNER_COLOURS = ("#d62728", "#ff7f0e", "#8c564b", "#c51b7d", "#b8860b", "#e6550d")
_ORACLE_COLOURS = ("#000000", "#737373", "#404040", "#969696")
_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">", "h")
_LINESTYLES: Mapping[RowKind, Any] = {"baseline": "-", "learner": "-", "off": "--", "oracle": "-."}


@dataclass(frozen=True)
class RowStyle:
    """How one row (controller) is drawn.

    Attributes
    ----------
    kind : RowKind
        Its family.
    colour : str
        A matplotlib colour.
    linestyle : str
        A matplotlib line style.
    marker : str
        A matplotlib marker.
    """

    kind: RowKind
    colour: str
    linestyle: str
    marker: str

    def line(self) -> dict[str, Any]:
        """Keyword arguments of `matplotlib.axes.Axes.plot` for this row (an ``.off``
        row's markers hollow: they share their learner's shape)."""
        face = "white" if self.kind == "off" else self.colour
        return {"color": self.colour, "linestyle": self.linestyle, "marker": self.marker, "markerfacecolor": face}


def row_styles(rows: Sequence[tuple[str, RowKind]], off_of: Mapping[str, str] | None = None) -> dict[str, RowStyle]:
    """The colour family, line style and marker of each row.

    Parameters
    ----------
    rows : sequence of (str, RowKind)
        Each row's label and family, in drawing order.
    off_of : mapping of str to str, optional
        Each ``.off`` row's learner (its colour); an ``.off`` row without one takes the
        next learner colour.

    Returns
    -------
    dict of str to RowStyle
        Per label. Within a family the colours and the markers cycle with different
        periods, so a (colour, marker) pair repeats only after 20 (oracles) to 60
        (baselines) rows.
    """
    palettes = {"baseline": _BASELINE_COLOURS, "learner": _LEARNER_COLOURS, "oracle": _ORACLE_COLOURS}
    count = {"baseline": 0, "learner": 0, "oracle": 0}
    out: dict[str, RowStyle] = {}
    pending_off = []
    for label, kind in rows:
        if kind == "off":
            pending_off.append(label)
            continue
        n = count[kind]
        count[kind] += 1
        out[label] = RowStyle(kind, palettes[kind][n % len(palettes[kind])], _LINESTYLES[kind],
                              _MARKERS[n % len(_MARKERS)])
    for label in pending_off:
        learner = out.get((off_of or {}).get(label, ""))
        if learner is not None:
            out[label] = RowStyle("off", learner.colour, _LINESTYLES["off"], learner.marker)
        else:
            n = count["learner"]
            count["learner"] += 1
            out[label] = RowStyle("off", _LEARNER_COLOURS[n % len(_LEARNER_COLOURS)], _LINESTYLES["off"],
                                  _MARKERS[n % len(_MARKERS)])
    return {label: out[label] for label, _ in rows}


def is_counter(metric: str, values: Iterable[object] = ()) -> bool:
    """Whether a metric counts rather than measures (no panel is drawn for it).

    Parameters
    ----------
    metric : str
        The metric's name.
    values : iterable
        Its raw values as a controller's ``stats()`` reported them (JSON values): all
        of them integers (not floats, not booleans) make it a counter.

    Returns
    -------
    bool
        True for a name in `COUNTER_METRICS` or integer-valued controller statistics.
    """
    if metric in COUNTER_METRICS:
        return True
    seen = list(values)
    return bool(seen) and all(isinstance(v, int) and not isinstance(v, bool) for v in seen)


def spans_decades(values: Iterable[float], decades: float = 1.0, *, time_history: bool = False) -> bool:
    """Whether the finite positive values span more than `decades` decades.

    Parameters
    ----------
    values : iterable of float
        The values drawn on one axis (non-finite ones are skipped).
    decades : float
        The span that calls for a log axis.
    time_history : bool
        The values are samples over time: exact zeros are skipped (an instant, such as a
        flight starting on its reference) and the largest value is compared with the
        median rather than the least (an oscillation dips through near zero at instants,
        which says nothing of its spread; a transient far above the rest does).
        Otherwise a zero, as any value at or below 0, keeps the axis linear (a log axis
        would hide it).

    Returns
    -------
    bool
        True when every finite value considered is positive and
        ``max / min > 10 ** decades`` (``max / median`` for a time history).
    """
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if time_history:
        x = x[x != 0.0]
    if x.size < 2 or np.any(x <= 0):
        return False
    low = float(np.median(x)) if time_history else float(x.min())
    return float(x.max()) > 10.0 ** decades * low


def set_value_scale(ax: Axes, values: Iterable[float], axis: Literal["x", "y"] = "y", *,
                    time_history: bool = False) -> bool:
    """Make an axis logarithmic where its values span more than a decade (`spans_decades`).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    values : iterable of float
        Every value drawn on that axis (bands included).
    axis : {"x", "y"}
        Which axis.
    time_history : bool
        As in `spans_decades`; a log axis then shows at most `TIME_HISTORY_DECADES`
        below the peak (dips beyond leave the axis).

    Returns
    -------
    bool
        True when the axis was made logarithmic.
    """
    seen = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    log = spans_decades(seen, time_history=time_history)
    x = seen[seen > 0]
    if log:
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
        if time_history:
            # Dips far below the rest would spend most of the axis on instants.
            top = float(x.max()) * 1.5
            (ax.set_ylim if axis == "y" else ax.set_xlim)(max(float(x.min()), top / 10.0 ** TIME_HISTORY_DECADES),
                                                          top)
    return log


def new_figure(width_in: float, height_in: float) -> Figure:
    """A figure at most `MAX_WIDTH_IN` wide, with constrained layout (room for outside legends).

    Parameters
    ----------
    width_in, height_in : float
        The size, in (the width is capped at `MAX_WIDTH_IN`).

    Returns
    -------
    matplotlib.figure.Figure
        Not attached to any backend.
    """
    return Figure(figsize=(min(width_in, MAX_WIDTH_IN), height_in), dpi=DPI, layout="constrained")


def legend_outside(ax: Axes, *, ncols: int = 1, where: Literal["right", "below"] = "right") -> None:
    """The axes' legend outside it, to the right or below, so it covers no data.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes whose labelled artists are listed.
    ncols : int
        Legend columns.
    where : {"right", "below"}
        Its side: "below" puts it under the figure's panels (for a figure of one row
        of panels; constrained layout makes room for it).
    """
    if where == "right":
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=FONT_PT, ncols=ncols)
    else:
        ax.figure.legend(*ax.get_legend_handles_labels(), loc="outside lower center", fontsize=FONT_PT, ncols=ncols)


def legend_panel(fig: Figure, handles: Sequence[Any], labels: Sequence[str], *, ncols: int) -> None:
    """One legend for the whole figure, in a band below every panel.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure with constrained layout (`new_figure`).
    handles, labels : sequence
        The legend's entries.
    ncols : int
        Legend columns.
    """
    fig.legend(handles, labels, loc="outside lower center", ncols=ncols, fontsize=FONT_PT, frameon=False)
