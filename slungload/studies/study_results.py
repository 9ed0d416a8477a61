"""A study folder's results as data: the runs of ``runs.csv`` by controller and
condition (`load_results`), and their statistics: means and 95% confidence intervals
over seeds, ratios paired by seed, advantage matrices relative to the best baseline, the
gain of learning over the identical base with learning off, failure rates and a
worst-case CVaR. The report (`slungload.studies.report`) renders them.

Statistics. Each metric of a controller x condition cell is summarised over its seeds
by the mean and the two-sided 95% Student-t interval ``mean +- t(0.975, n-1) s / sqrt(n)``
(``s`` the sample standard deviation). Only runs with ``status = ok`` enter the means;
diverged and failed runs are counted beside them.

Roles. Baselines are the entries that neither learn nor are oracles; in each cell the
best baseline is the one with the lowest mean of the metric. An oracle (built from the
true plant) is an upper bound, shown but never a baseline to beat. A ratio is paired by
seed (every controller of a cell meets the same noise and gusts), ``metric(controller)
/ metric(reference)`` averaged over the seeds both finished ok, with its 95% interval;
a controller beats its reference only where that interval lies wholly below 1.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slungload.studies.results_store import (
    EXTRA_COLUMN,
    RUN_COLUMNS,
    RUN_METRICS,
    SIM_TO_REAL_METRICS,
    read_manifest,
    read_rows,
    run_folder,
)

__all__ = [
    "CVAR_ALPHA",
    "HEADLINE_METRIC",
    "HORIZONTAL_METRIC",
    "MATRIX_METRICS",
    "AdvantageRow",
    "Condition",
    "Interval",
    "StudyResults",
    "advantage_matrix",
    "best_baseline",
    "cell_cvar",
    "ci95",
    "condition_label",
    "controller_step_times",
    "cvar",
    "failure_rate",
    "learning_gain",
    "load_results",
    "paired_ratio",
    "row_value",
    "status_counts",
    "value_names",
    "verdict",
]

HEADLINE_METRIC = "rms_error_after_settle_m"
"""The metric of the first advantage matrix, of the CVaR and of the gain of learning."""

HORIZONTAL_METRIC = "rms_xy_error_after_settle_m"
"""The horizontal error alone (a height offset from a wrong cable length in the model
can hide horizontal differences)."""

MATRIX_METRICS = (HEADLINE_METRIC, HORIZONTAL_METRIC, "rms_z_error_after_settle_m", "rms_swing_deg")
"""One advantage matrix per metric, in this order (those the study recorded)."""

CVAR_ALPHA = 0.5
"""The CVaR level: the mean of the worse half of the seeds."""

Condition = tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class Interval:
    """A sample's mean with its 95% confidence interval ``[lo, hi]`` and size `n`.

    Attributes
    ----------
    mean : float
        The sample mean (NaN without data).
    lo, hi : float
        The interval's bounds (NaN below two samples).
    n : int
        Number of finite samples.
    """

    mean: float
    lo: float
    hi: float
    n: int

    @property
    def known(self) -> bool:
        """True when the interval exists (at least two finite samples)."""
        return self.n >= 2 and math.isfinite(self.lo) and math.isfinite(self.hi)

    def text(self, scale: float = 1.0, digits: int = 3) -> str:
        """The interval as text.

        Parameters
        ----------
        scale : float
            Every number is multiplied by it.
        digits : int
            Significant digits.

        Returns
        -------
        str
            ``mean [lo, hi]``, ``mean (n=1)`` without an interval, or ``-`` for no data.
        """
        if self.n == 0:
            return "-"
        if not self.known:
            return f"{self.mean * scale:.{digits}g} (n={self.n})"
        return f"{self.mean * scale:.{digits}g} [{self.lo * scale:.{digits}g}, {self.hi * scale:.{digits}g}]"


def ci95(values: Iterable[float | None]) -> Interval:
    """Mean and two-sided 95% Student-t confidence interval of the finite `values`.

    Parameters
    ----------
    values : iterable of float or None
        The sample (None and non-finite values are skipped).

    Returns
    -------
    Interval
        Mean and ``mean +- t(0.975, n-1) s / sqrt(n)`` in the values' unit; NaN bounds
        below two values.
    """
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    n = int(x.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(np.mean(x))
    if n == 1:
        return Interval(mean, math.nan, math.nan, 1)
    # scipy.stats takes about a second to import: loaded here, reading a folder does not pay it.
    from scipy import stats

    half = float(stats.t.ppf(0.975, n - 1) * np.std(x, ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n)


def verdict(ratio: Interval) -> str:
    """The paired ratio's verdict (lower is better).

    Parameters
    ----------
    ratio : Interval
        A paired ratio.

    Returns
    -------
    str
        ``"better"`` when its 95% interval lies wholly below 1, ``"worse"`` wholly above,
        else ``"no significant difference"`` (``"not enough seeds"`` without an interval).
    """
    if not ratio.known:
        return "not enough seeds"
    if ratio.hi < 1.0:
        return "better"
    if ratio.lo > 1.0:
        return "worse"
    return "no significant difference"


def cvar(values: Iterable[float | None], alpha: float = CVAR_ALPHA) -> float:
    """Conditional value at risk of the finite `values` (lower is better).

    The mean of the worst fraction `alpha` of the empirical distribution (Rockafellar and
    Uryasev, J. Risk 2000): the largest ``floor(alpha n)`` values in full and the next one
    with weight ``alpha n - floor(alpha n)``.

    Parameters
    ----------
    values : iterable of float or None
        The sample (None and non-finite values are skipped).
    alpha : float
        The worst fraction, in (0, 1] (`ValueError` otherwise).

    Returns
    -------
    float
        The CVaR in the values' unit; NaN without values.
    """
    if not 0 < alpha <= 1:
        raise ValueError(f"alpha must lie in (0, 1], got {alpha!r}")
    x = np.sort(np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float))[::-1]
    if x.size == 0:
        return math.nan
    mass = alpha * x.size
    full = math.floor(mass + 1e-12)
    total = float(np.sum(x[:full]))
    if full < x.size and mass - full > 1e-12:
        total += (mass - full) * float(x[full])
    return total / mass


def _float(text: str) -> float | None:
    if text in ("", None):
        return None
    try:
        return float(text)
    except ValueError:
        return None


@dataclass
class StudyResults:
    """The rows of a study folder, with the structure the report needs.

    Attributes
    ----------
    out_dir : pathlib.Path
        The study folder.
    name : str
        The study's name.
    rows : list of dict
        The ``runs.csv`` rows, as text.
    sweep_keys : tuple of str
        The swept dotted keys.
    controllers : tuple of str
        The controller labels, in the manifest's order.
    conditions : tuple of Condition
        Every condition, sorted by value.
    metrics : tuple of str
        The metrics recorded (columns, then numeric ``extra`` keys).
    nominal : Condition or None
        The nominal condition.
    manifest : dict
        The ``manifest.json`` content (empty without one).
    """

    out_dir: Path
    name: str
    rows: list[dict[str, str]]
    sweep_keys: tuple[str, ...]
    controllers: tuple[str, ...]
    conditions: tuple[Condition, ...]
    metrics: tuple[str, ...]
    nominal: Condition | None
    manifest: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # Rows by (controller, condition): the report asks for cells thousands of times.
        self._cells: dict[tuple[str, Condition], list[dict[str, str]]] = {}
        for row in self.rows:
            self._cells.setdefault((row["controller"], _condition(row, self.sweep_keys)), []).append(row)

    def cell(self, controller: str, condition: Condition, status: str | None = "ok") -> list[dict[str, str]]:
        """Rows of one controller x condition.

        Parameters
        ----------
        controller : str
            A controller label.
        condition : Condition
            The sweep values, ``((key, text), ...)``.
        status : str or None
            Keep the rows with this status; None keeps all.

        Returns
        -------
        list of dict
            The rows, as text.
        """
        rows = self._cells.get((controller, condition), [])
        return [r for r in rows if status is None or r["status"] == status]

    def interval(self, controller: str, condition: Condition, metric: str) -> Interval:
        """Mean and 95% CI of a metric over the ok seeds of a cell.

        Parameters
        ----------
        controller : str
            A controller label.
        condition : Condition
            The sweep values, ``((key, text), ...)``.
        metric : str
            A metric (a ``runs.csv`` column or an ``extra`` key).

        Returns
        -------
        Interval
            In the metric's unit.
        """
        return ci95(row_value(r, metric) for r in self.cell(controller, condition))

    def run_dir(self, row: Mapping[str, str]) -> Path:
        """The folder of a row's run files.

        Parameters
        ----------
        row : mapping
            A ``runs.csv`` row.

        Returns
        -------
        pathlib.Path
            ``<study folder>/runs/<run>/``.
        """
        return self.out_dir / "runs" / run_folder(row["run_key"])

    def kind(self, controller: str) -> str:
        """A controller label's kind.

        Parameters
        ----------
        controller : str
            A controller label.

        Returns
        -------
        str
            The kind from the manifest; else the label itself.
        """
        for entry in self.manifest.get("controllers", []):
            if entry.get("label") == controller:
                return str(entry.get("kind"))
        return controller

    def label(self, condition: Condition) -> str:
        """`condition_label` with swept tables named by their kind (`value_names`).

        Parameters
        ----------
        condition : Condition
            The sweep values, ``((key, text), ...)``.

        Returns
        -------
        str
            ``key = value, ...``.
        """
        return condition_label(condition, value_names(self.conditions))

    def _first(self, controller: str, column: str) -> str:
        return next((r.get(column) or "" for r in self.rows if r["controller"] == controller), "")

    def is_oracle(self, controller: str) -> bool:
        """Whether a controller is built from the true plant (the ``oracle`` column).

        Parameters
        ----------
        controller : str
            A controller label.

        Returns
        -------
        bool
            True for an oracle.
        """
        return self._first(controller, "oracle") == "true"

    def learns(self, controller: str) -> bool:
        """Whether a controller learns (the ``learns`` column).

        Parameters
        ----------
        controller : str
            A controller label.

        Returns
        -------
        bool
            True for a learner.
        """
        return self._first(controller, "learns") == "true"

    def off_row(self, learner: str) -> str | None:
        """The label of a learner's learning-off companion.

        Parameters
        ----------
        learner : str
            A learner's label.

        Returns
        -------
        str or None
            The companion's label, or None if the study has none.
        """
        return next((c for c in self.controllers if self._first(c, "off_of") == learner), None)

    def role(self, controller: str) -> str:
        """A controller's role in the report and its figures.

        Parameters
        ----------
        controller : str
            A controller label.

        Returns
        -------
        str
            ``"oracle"`` (built from the true plant), ``"learner"``, ``"off"`` (a learner's
            learning-off companion, the ``off_of`` column; it counts among `baselines`,
            as it neither learns nor is an oracle) or ``"baseline"``.
        """
        if self.is_oracle(controller):
            return "oracle"
        if self.learns(controller):
            return "learner"
        return "off" if self._first(controller, "off_of") else "baseline"

    @property
    def baselines(self) -> tuple[str, ...]:
        """The controllers that are neither oracles nor learners."""
        return tuple(c for c in self.controllers if not (self.is_oracle(c) or self.learns(c)))

    def header(self, controller: str) -> str:
        """The label as a table header, with its role.

        Parameters
        ----------
        controller : str
            A controller label.

        Returns
        -------
        str
            The label followed by ``[oracle]`` and ``[learns]`` where they apply.
        """
        tags = [t for t, on in (("oracle", self.is_oracle(controller)), ("learns", self.learns(controller))) if on]
        return controller + "".join(f" [{t}]" for t in tags)

    def slack_runs(self, controller: str, condition: Condition) -> int:
        """How many runs of a cell had a slack cable (``slack_fraction > 0``).

        Parameters
        ----------
        controller : str
            A controller label.
        condition : Condition
            The sweep values, ``((key, text), ...)``.

        Returns
        -------
        int
            The count, whatever the runs' status.
        """
        return sum((row_value(r, "slack_fraction") or 0.0) > 0.0 for r in self.cell(controller, condition, None))


def _condition(row: Mapping[str, str], keys: Sequence[str]) -> Condition:
    return tuple((k, row[k]) for k in keys)


def row_value(row: Mapping[str, str], metric: str) -> float | None:
    """A row's metric as a number.

    Parameters
    ----------
    row : mapping
        A ``runs.csv`` row.
    metric : str
        A metric (a ``runs.csv`` column or an ``extra`` key).

    Returns
    -------
    float or None
        From its column, or from the ``extra`` JSON; None if absent or not a number.
    """
    if metric in row:
        return _float(row[metric])
    extra = json.loads(row.get(EXTRA_COLUMN) or "{}")
    value = extra.get(metric)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _sort_key(text: str) -> tuple[int, float, str]:
    number = _float(text)
    return (0, number, "") if number is not None else (1, 0.0, text)


def load_results(out_dir: str | Path) -> StudyResults:
    """Read a study folder's ``runs.csv`` (and ``manifest.json`` when there is one).

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The study folder (`FileNotFoundError` without ``runs.csv``).

    Returns
    -------
    StudyResults
        The rows by controller and condition, the sweep keys, metrics and manifest.
    """
    out = Path(out_dir)
    path = out / "runs.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{out} has no runs.csv (not a study folder?)")
    rows = read_rows(path)
    header = path.read_text().split("\n", 1)[0].split(",")
    first_metric = header.index(RUN_METRICS[0])
    sweep_keys = tuple(header[len(RUN_COLUMNS):first_metric])
    manifest = read_manifest(out)
    order = [c["label"] for c in manifest.get("controllers", [])]
    seen = list(dict.fromkeys(r["controller"] for r in rows))
    controllers = tuple([c for c in order if c in seen] + [c for c in seen if c not in order])
    conditions = sorted({_condition(r, sweep_keys) for r in rows},
                        key=lambda c: tuple(_sort_key(v) for _, v in c))
    nominal = next((_condition(r, sweep_keys) for r in rows if r["nominal"] == "true"), None)
    metrics = [m for m in (*RUN_METRICS, *SIM_TO_REAL_METRICS) if m in header and m != "steps"]
    extras: dict[str, None] = {}
    for row in rows:
        for key, value in json.loads(row.get(EXTRA_COLUMN) or "{}").items():
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                extras[key] = None
    return StudyResults(out_dir=out, name=manifest.get("study", out.name), rows=rows, sweep_keys=sweep_keys,
                        controllers=controllers, conditions=tuple(conditions), metrics=tuple(metrics) + tuple(extras),
                        nominal=nominal, manifest=manifest)


def paired_ratio(results: StudyResults, controller: str, reference: str, condition: Condition,
                 metric: str) -> Interval:
    """Mean and 95% CI over seeds of ``metric(controller) / metric(reference)``.

    The runs of one seed value are paired (both ok, the reference's value positive).

    Parameters
    ----------
    results : StudyResults
        The study's rows.
    controller : str
        A controller label.
    reference : str
        The label of the controller divided by.
    condition : Condition
        The sweep values, ``((key, text), ...)``.
    metric : str
        A metric (a ``runs.csv`` column or an ``extra`` key).

    Returns
    -------
    Interval
        The ratio (dimensionless).
    """
    theirs = {r["seed_value"]: row_value(r, metric) for r in results.cell(reference, condition)}
    ratios = []
    for row in results.cell(controller, condition):
        mine, ref = row_value(row, metric), theirs.get(row["seed_value"])
        if mine is not None and ref is not None and ref > 0:
            ratios.append(mine / ref)
    return ci95(ratios)


def best_baseline(results: StudyResults, condition: Condition, metric: str) -> str | None:
    """The baseline with the lowest mean of a metric in a cell.

    Oracles and learners are never baselines.

    Parameters
    ----------
    results : StudyResults
        The study's rows.
    condition : Condition
        The sweep values, ``((key, text), ...)``.
    metric : str
        A metric (a ``runs.csv`` column or an ``extra`` key).

    Returns
    -------
    str or None
        Its label; None when no baseline has an ok run there.
    """
    means = {c: results.interval(c, condition, metric) for c in results.baselines}
    known = {c: i.mean for c, i in means.items() if i.n > 0}
    return min(known, key=lambda c: (known[c], results.controllers.index(c))) if known else None


@dataclass(frozen=True)
class AdvantageRow:
    """One condition of an advantage matrix: the best baseline there and every other
    controller's paired ratio to it (< 1: lower than the best baseline).

    Attributes
    ----------
    condition : Condition
        The sweep values.
    best : str or None
        The best baseline there (None: no baseline has an ok run).
    ratios : mapping of str to Interval
        Every other controller's paired ratio to it.
    """

    condition: Condition
    best: str | None
    ratios: Mapping[str, Interval]


def advantage_matrix(results: StudyResults, metric: str = HEADLINE_METRIC) -> list[AdvantageRow]:
    """Per condition, each controller's metric relative to that cell's best baseline.

    Parameters
    ----------
    results : StudyResults
        The study's rows.
    metric : str
        A metric (a ``runs.csv`` column or an ``extra`` key).

    Returns
    -------
    list of AdvantageRow
        One per condition, in `StudyResults.conditions` order.
    """
    rows = []
    for condition in results.conditions:
        best = best_baseline(results, condition, metric)
        ratios = {} if best is None else {c: paired_ratio(results, c, best, condition, metric)
                                         for c in results.controllers if c != best}
        rows.append(AdvantageRow(condition, best, ratios))
    return rows


def learning_gain(results: StudyResults, metric: str = HEADLINE_METRIC) -> dict[str, list[Interval]]:
    """The gain of learning: each learner against its learning-off companion.

    Parameters
    ----------
    results : StudyResults
        The study's rows.
    metric : str
        A metric (a ``runs.csv`` column or an ``extra`` key).

    Returns
    -------
    dict of str to list of Interval
        Per learner that has a companion, per condition (in `StudyResults.conditions`
        order), the paired ratio ``metric(learner) / metric(learner.off)``: < 1 is a gain.
    """
    out = {}
    for learner in results.controllers:
        off = results.off_row(learner) if results.learns(learner) else None
        if off is not None:
            out[learner] = [paired_ratio(results, learner, off, c, metric) for c in results.conditions]
    return out


def failure_rate(results: StudyResults, controller: str, condition: Condition) -> tuple[int, int]:
    """Failures among a cell's episodes.

    Episodes are its runs that finished (ok or diverged; a run that raised is not an
    episode), failures those with ``failure = 1`` (diverged, or a slack cable) or that
    diverged.

    Parameters
    ----------
    results : StudyResults
        The study's rows.
    controller : str
        A controller label.
    condition : Condition
        The sweep values, ``((key, text), ...)``.

    Returns
    -------
    tuple of (int, int)
        ``(failures, episodes)``.
    """
    episodes = [r for r in results.cell(controller, condition, None) if r["status"] in ("ok", "diverged")]
    failed = sum(r["status"] == "diverged" or (row_value(r, "failure") or 0.0) > 0 for r in episodes)
    return failed, len(episodes)


def cell_cvar(results: StudyResults, controller: str, condition: Condition, metric: str = HEADLINE_METRIC) -> float:
    """`cvar` at `CVAR_ALPHA` of a metric over the ok seeds of a cell.

    Parameters
    ----------
    results : StudyResults
        The study's rows.
    controller : str
        A controller label.
    condition : Condition
        The sweep values, ``((key, text), ...)``.
    metric : str
        A metric (a ``runs.csv`` column or an ``extra`` key).

    Returns
    -------
    float
        The CVaR in the metric's unit; NaN without ok runs.
    """
    return cvar(row_value(r, metric) for r in results.cell(controller, condition))


def condition_label(condition: Condition, names: Mapping[str, str] | None = None) -> str:
    """A condition as text.

    Parameters
    ----------
    condition : Condition
        The sweep values, ``((key, text), ...)``.
    names : mapping of str to str, optional
        How to show each value text (`value_names`).

    Returns
    -------
    str
        ``key = value, ...`` with the keys shortened to their last part (``estimator.kind``
        stays whole: "kind" alone says nothing); ``base`` when empty.
    """
    def short(key: str) -> str:
        last = key.rsplit(".", 1)[-1]
        return key if last == "kind" else last

    names = names or {}
    return ", ".join(f"{short(k)} = {names.get(v, v)}" for k, v in condition) or "base"


def value_names(conditions: Iterable[Condition]) -> dict[str, str]:
    """Short names for swept table values.

    Parameters
    ----------
    conditions : iterable of Condition
        The study's conditions.

    Returns
    -------
    dict of str to str
        ``{kind=figure8,...}`` as ``figure8`` where the kind tells the values of one axis
        apart; every other value keeps its text (and is absent here).
    """
    by_axis: dict[str, set[str]] = {}
    for condition in conditions:
        for key, text in condition:
            by_axis.setdefault(key, set()).add(text)
    names = {}
    for texts in by_axis.values():
        kinds = {t: m.group(1) for t in texts if (m := re.search(r"(?:^\{|,)kind=([^,}]+)", t)) and t.startswith("{")}
        if len(kinds) == len(texts) and len(set(kinds.values())) == len(texts):
            names.update(kinds)
    return names


def status_counts(results: StudyResults) -> dict[str, int]:
    """How many rows have each status.

    Parameters
    ----------
    results : StudyResults
        The study's rows.

    Returns
    -------
    dict
        Rows per status: ``ok``, ``diverged`` and ``failed`` always present.
    """
    counts = {"ok": 0, "diverged": 0, "failed": 0}
    for row in results.rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return counts


def controller_step_times(results: StudyResults) -> dict[str, Interval]:
    """Median controller step time per controller, from the ok runs' ``metrics.json``.

    Parameters
    ----------
    results : StudyResults
        The study's rows (the run folders are read for the timings).

    Returns
    -------
    dict
        Per controller with timings, the mean and 95% CI over runs of each run's median
        step time, us.
    """
    per: dict[str, list[float]] = {}
    for row in results.rows:
        path = results.run_dir(row) / "metrics.json"
        if row["status"] == "ok" and path.is_file():
            value = json.loads(path.read_text()).get("controller_step_us_median")
            if isinstance(value, (int, float)):
                per.setdefault(row["controller"], []).append(float(value))
    return {c: ci95(per[c]) for c in results.controllers if c in per}
