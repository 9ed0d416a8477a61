"""The study report: means and 95% confidence intervals over seeds, the advantage table,
claims that respect the intervals, and the figures; rebuilt from ``runs.csv`` and the
run traces alone (`build_report`).

Statistics. Each metric of a controller x condition cell is summarised over its seeds
by the mean and the two-sided 95% Student-t interval ``mean +- t(0.975, n-1) s / sqrt(n)``
(``s`` the sample standard deviation). Only runs with ``status = ok`` enter the means;
diverged and failed runs are counted beside them. One controller "beats" another only
where their intervals do not overlap; otherwise the report says "no significant difference".
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from scipy import stats

from slungload.studies.results_store import (
    EXTRA_COLUMN,
    RUN_COLUMNS,
    RUN_METRICS,
    SIM_TO_REAL_METRICS,
    read_manifest,
    read_rows,
)
from slungload.studies.files import atomic_write
from slungload.studies.study import run_folder

HEADLINE_METRIC = "rms_error_after_settle_m"
"""The metric of the advantage table and the claims."""

HORIZONTAL_METRIC = "rms_xy_error_after_settle_m"
"""A second advantage table and claims on the horizontal error alone (a height offset
from a wrong cable length in the model can hide horizontal differences)."""

REFERENCE_CONTROLLER = "lspi"
"""The advantage table compares every controller with this one (if the study has it)."""

_LOWER_IS_BETTER = True  # every recorded metric is an error, a swing, an effort or a fraction

Condition = tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class Interval:
    """A sample's mean with its 95% confidence interval ``[lo, hi]`` and size `n`."""

    mean: float
    lo: float
    hi: float
    n: int

    @property
    def known(self) -> bool:
        """True when the interval exists (at least two finite samples)."""
        return self.n >= 2 and math.isfinite(self.lo) and math.isfinite(self.hi)

    def text(self, scale: float = 1.0, digits: int = 3) -> str:
        """``mean [lo, hi]`` (values times `scale`), or ``-`` for no data."""
        if self.n == 0:
            return "-"
        if not self.known:
            return f"{self.mean * scale:.{digits}g} (n={self.n})"
        return f"{self.mean * scale:.{digits}g} [{self.lo * scale:.{digits}g}, {self.hi * scale:.{digits}g}]"


def ci95(values: Iterable[float]) -> Interval:
    """Mean and two-sided 95% Student-t confidence interval of the finite `values`."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    n = int(x.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(np.mean(x))
    if n == 1:
        return Interval(mean, math.nan, math.nan, 1)
    half = float(stats.t.ppf(0.975, n - 1) * np.std(x, ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n)


def compare(name_a: str, a: Interval, name_b: str, b: Interval) -> str:
    """``"A beats B"`` when A's interval lies wholly below B's (lower is better), the
    reverse likewise, else ``"no significant difference"``."""
    if not (a.known and b.known):
        return "not enough seeds to compare"
    if a.hi < b.lo:
        return f"{name_a} beats {name_b}"
    if b.hi < a.lo:
        return f"{name_b} beats {name_a}"
    return "no significant difference"


def _float(text: str) -> float | None:
    if text in ("", None):
        return None
    try:
        return float(text)
    except ValueError:
        return None


@dataclass
class StudyResults:
    """The rows of a study folder, with the structure the report needs."""

    out_dir: Path
    name: str
    rows: list[dict[str, str]]
    sweep_keys: tuple[str, ...]
    controllers: tuple[str, ...]
    conditions: tuple[Condition, ...]
    metrics: tuple[str, ...]
    nominal: Condition | None
    manifest: dict[str, Any] = field(default_factory=dict)

    def cell(self, controller: str, condition: Condition, status: str | None = "ok") -> list[dict[str, str]]:
        """Rows of one controller x condition (with the given status; None for all)."""
        return [r for r in self.rows if r["controller"] == controller and _condition(r, self.sweep_keys) == condition
                and (status is None or r["status"] == status)]

    def interval(self, controller: str, condition: Condition, metric: str) -> Interval:
        """Mean and 95% CI of `metric` over the ok seeds of a cell."""
        return ci95(row_value(r, metric) for r in self.cell(controller, condition))

    def run_dir(self, row: Mapping[str, str]) -> Path:
        """The folder of a row's run files (``runs/<run>/``)."""
        return self.out_dir / "runs" / run_folder(row["run_key"])

    def kind(self, controller: str) -> str:
        """A controller label's kind (from the manifest; else the label itself)."""
        for entry in self.manifest.get("controllers", []):
            if entry.get("label") == controller:
                return str(entry.get("kind"))
        return controller


def _condition(row: Mapping[str, str], keys: Sequence[str]) -> Condition:
    return tuple((k, row[k]) for k in keys)


def row_value(row: Mapping[str, str], metric: str) -> float | None:
    """A row's `metric` as a number (from its column, or from the ``extra`` JSON); None if absent."""
    if metric in row:
        return _float(row[metric])
    extra = json.loads(row.get(EXTRA_COLUMN) or "{}")
    value = extra.get(metric)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _sort_key(text: str) -> tuple[int, float, str]:
    number = _float(text)
    return (0, number, "") if number is not None else (1, 0.0, text)


def load_results(out_dir: str | Path) -> StudyResults:
    """Read a study folder's ``runs.csv`` (and ``manifest.json`` when there is one)."""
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


@dataclass(frozen=True)
class Advantage:
    """One line of the advantage table: `controller`'s metric relative to the reference's.

    `ratio` is the mean over paired seeds of ``metric(controller) / metric(reference)``
    with its 95% CI (< 1: the controller has the lower error); `verdict` applies the
    non-overlap rule to the two controllers' own intervals.
    """

    condition: Condition
    controller: str
    reference: str
    ratio: Interval
    verdict: str


def advantage_table(results: StudyResults, metric: str = HEADLINE_METRIC,
                    reference: str | None = None) -> list[Advantage]:
    """Per condition, every controller's `metric` relative to the reference controller.

    The reference is LSPI when the study has it, else its first controller. Seeds are
    paired (same seed value, hence the same noise and gusts in both runs).
    """
    reference = reference or _reference(results)
    lines = []
    for condition in results.conditions:
        ref_rows = {r["seed_value"]: row_value(r, metric) for r in results.cell(reference, condition)}
        ref_interval = results.interval(reference, condition, metric)
        for controller in results.controllers:
            if controller == reference:
                continue
            ratios = []
            for row in results.cell(controller, condition):
                mine, theirs = row_value(row, metric), ref_rows.get(row["seed_value"])
                if mine is not None and theirs is not None and theirs > 0:
                    ratios.append(mine / theirs)
            verdict = compare(controller, results.interval(controller, condition, metric), reference, ref_interval)
            lines.append(Advantage(condition, controller, reference, ci95(ratios), verdict))
    return lines


def _reference(results: StudyResults) -> str:
    for controller in results.controllers:
        if controller == REFERENCE_CONTROLLER or results.kind(controller) == REFERENCE_CONTROLLER:
            return controller
    return results.controllers[0]


def condition_label(condition: Condition) -> str:
    """``key = value, ...`` with the keys shortened to their last part (``estimator.kind``
    stays whole: "kind" alone says nothing); ``base`` when empty."""
    def short(key: str) -> str:
        last = key.rsplit(".", 1)[-1]
        return key if last == "kind" else last

    return ", ".join(f"{short(k)} = {v}" for k, v in condition) or "base"


def _md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def _status_counts(results: StudyResults) -> dict[str, int]:
    counts = {"ok": 0, "diverged": 0, "failed": 0}
    for row in results.rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return counts


def _timings(results: StudyResults) -> dict[str, Interval]:
    """Median controller step time (us) per controller, from the runs' ``metrics.json``."""
    per: dict[str, list[float]] = {}
    for row in results.rows:
        path = results.run_dir(row) / "metrics.json"
        if row["status"] == "ok" and path.is_file():
            value = json.loads(path.read_text()).get("controller_step_us_median")
            if isinstance(value, (int, float)):
                per.setdefault(row["controller"], []).append(float(value))
    return {c: ci95(per[c]) for c in results.controllers if c in per}


def render_markdown(results: StudyResults, figures: Sequence[str]) -> str:
    """The ``report.md`` text."""
    m = results.manifest
    counts = _status_counts(results)
    lines = [f"# Study: {results.name}", ""]
    if m.get("description"):
        lines += [m["description"], ""]
    lines += [
        f"- Runs recorded: {len(results.rows)} of {m.get('runs', '?')} "
        f"(ok {counts['ok']}, diverged {counts['diverged']}, failed {counts['failed']}).",
        f"- Controllers: {', '.join(results.controllers)}; protocol: {m.get('protocol', 'episode')}.",
        f"- Sweep: {'; '.join(f'{k} in {{{v}}}' for k, v in _axis_values(results).items()) or 'none'}.",
        f"- Nominal condition: {condition_label(results.nominal) if results.nominal is not None else 'none'}.",
        f"- Seeds per cell: {len(m.get('seeds', [])) or '?'} (study seed {m.get('study_seed', '?')}; each run's "
        "seed derives from it and the run's condition via numpy SeedSequence).",
        "- Every number is the mean over seeds with its 95% Student-t confidence interval in brackets, "
        "over the runs with status ok. One controller beats another only where the intervals do not overlap.",
        "",
    ]
    reference = _reference(results)
    metrics = [m for m in (HEADLINE_METRIC, HORIZONTAL_METRIC) if m in results.metrics]
    for metric in metrics:
        table = advantage_table(results, metric)
        if table:
            lines += [f"## Advantage: {metric} relative to {reference}", "",
                      f"Ratio = {metric}(controller) / {metric}({reference}), paired by seed; "
                      "below 1 the controller's error is lower. The verdict compares the two controllers' "
                      "own 95% intervals.", ""]
            lines += _md_table(["condition", "controller", f"ratio to {reference}", "verdict"],
                               ([condition_label(a.condition), a.controller, a.ratio.text(), a.verdict]
                                for a in table))
            lines.append("")
    lines += ["## Claims", ""]
    claimed = [f"- {claim}" for metric in metrics for claim in claims(results, metric)]
    lines += claimed or ["- (no pair of controllers to compare)"]
    lines.append("")
    for metric in results.metrics:
        lines += [f"## {metric}", ""]
        rows = []
        for condition in results.conditions:
            cells = []
            for controller in results.controllers:
                text = results.interval(controller, condition, metric).text()
                bad = len(results.cell(controller, condition, None)) - len(results.cell(controller, condition))
                cells.append(text + (f" ({bad} not ok)" if bad else ""))
            rows.append([condition_label(condition), *cells])
        lines += _md_table(["condition", *results.controllers], rows)
        lines.append("")
    timings = _timings(results)
    if timings:
        lines += ["## Controller step time (us, median per run; this machine, load may inflate it)", ""]
        lines += _md_table(["controller", "median step (us)"], ([c, timings[c].text()] for c in timings))
        lines.append("")
    problems = [r for r in results.rows if r["status"] != "ok"]
    if problems:
        lines += ["## Runs that did not finish ok", ""]
        lines += _md_table(["run", "status", "message"],
                           ([r["run_key"], r["status"], r["message"]] for r in problems[:50]))
        if len(problems) > 50:
            lines.append(f"... and {len(problems) - 50} more (see runs.csv)")
        lines.append("")
    if figures:
        lines += ["## Figures", ""]
        lines += [f"![{Path(f).stem}]({f})" for f in figures]
        lines.append("")
    packages = m.get("packages", {})
    if packages:
        lines += ["## Versions", "", ", ".join(f"{k} {v}" for k, v in packages.items()), ""]
    return "\n".join(lines)


def _axis_values(results: StudyResults) -> dict[str, str]:
    out = {}
    for i, key in enumerate(results.sweep_keys):
        values = list(dict.fromkeys(c[i][1] for c in results.conditions))
        out[key] = ", ".join(values)
    return out


def claims(results: StudyResults, metric: str = HEADLINE_METRIC) -> list[str]:
    """At the nominal condition every pair of controllers, elsewhere each against the
    reference: "X beats Y" only where the 95% intervals do not overlap."""
    out = []
    reference = _reference(results)
    for condition in results.conditions:
        nominal = condition == results.nominal
        pairs = [(a, b) for i, a in enumerate(results.controllers) for b in results.controllers[i + 1:]]
        if not nominal:
            pairs = [(a, b) for a, b in pairs if reference in (a, b)]
        for a, b in pairs:
            verdict = compare(a, results.interval(a, condition, metric), b, results.interval(b, condition, metric))
            if verdict == "no significant difference" or verdict.startswith("not enough"):
                verdict = f"{a} vs {b}: {verdict}"
            out.append(f"{condition_label(condition)}{' (nominal)' if nominal else ''}: {verdict} on {metric}")
    return out


def build_report(out_dir: str | Path, *, figures: bool = True) -> Path:
    """Rebuild ``report.md`` and ``figures/`` of a study folder from its ``runs.csv`` and run traces."""
    results = load_results(out_dir)
    paths: list[str] = []
    if figures and results.rows:
        from slungload.studies.report_figures import write_figures

        paths = write_figures(results)
    report = results.out_dir / "report.md"
    atomic_write(report, render_markdown(results, paths))
    return report
