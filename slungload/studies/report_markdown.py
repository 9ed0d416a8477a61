"""The ``report.md`` text of a study (`render_markdown`): the answer first (the summary
figure and the verdict table: each condition's best baseline and each learner's verdict
against it), then the setup, the advantage matrices, the gain of learning, failures and
worst case, the slack flag, one table per metric, the controller step times, the runs that
did not finish ok, the other figures and the package versions, each section rendered from
`slungload.studies.study_results`."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path

from slungload.studies.study_results import (
    CVAR_ALPHA,
    HEADLINE_METRIC,
    MATRIX_METRICS,
    Condition,
    Interval,
    StudyResults,
    advantage_matrix,
    cell_cvar,
    controller_step_times,
    failure_rate,
    learning_gain,
    row_value,
    status_counts,
    value_names,
    verdict,
)

__all__ = ["SUMMARY_FIGURE", "ratio_text", "render_markdown"]

SUMMARY_FIGURE = "figures/summary.png"
"""The summary figure's path in the study folder; the report opens with it when it is among the figures."""


def _md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines



_MARKS = {"better": " ▼", "worse": " ▲"}


def ratio_text(ratio: Interval) -> str:
    """A ratio as ``mean [lo, hi]``.

    Parameters
    ----------
    ratio : Interval
        A paired ratio (dimensionless).

    Returns
    -------
    str
        Three decimals from 0.1 to 10 (so 1.004 does not print as 1), else three
        significant digits; ``Interval.text`` without an interval.
    """
    if not ratio.known:
        return ratio.text()
    fmt = ".3f" if 0.1 <= abs(ratio.mean) < 10.0 else ".3g"
    return f"{ratio.mean:{fmt}} [{ratio.lo:{fmt}}, {ratio.hi:{fmt}}]"


def _ratio_cell(ratio: Interval, slack: int) -> str:
    text = ratio_text(ratio) + _MARKS.get(verdict(ratio), "")
    return text + (f" †{slack}" if slack else "")


def _matrix_lines(results: StudyResults, metric: str) -> list[str]:
    rows = advantage_matrix(results, metric)
    if not any(r.best for r in rows):
        return []
    lines = [f"### {metric}", ""]
    body = []
    for row in rows:
        cells = []
        for c in results.controllers:
            slack = results.slack_runs(c, row.condition)
            if c == row.best:
                cells.append("best baseline" + (f" †{slack}" if slack else ""))
            elif row.best is None:
                cells.append("-")
            else:
                cells.append(_ratio_cell(row.ratios[c], slack))
        body.append([results.label(row.condition), row.best or "-", *cells])
    lines += _md_table(["condition", "best baseline", *(results.header(c) for c in results.controllers)], body)
    return lines + [""]


def _gain_lines(results: StudyResults) -> list[str]:
    gains = learning_gain(results)
    if not gains:
        return []
    lines = ["## Gain of learning", "",
             f"Each learner against its identical base with learning off (`<label>.off`): paired ratio "
             f"{HEADLINE_METRIC}(learner) / {HEADLINE_METRIC}(learner.off), mean [95% CI] over seeds; "
             "below 1 learning lowered the error. ▼ / ▲: the interval excludes 1.", ""]
    body = [[results.label(c), *(_ratio_cell(gains[learner][i], results.slack_runs(learner, c))
                                   for learner in gains)] for i, c in enumerate(results.conditions)]
    lines += _md_table(["condition", *(f"{learner} vs {results.off_row(learner)}" for learner in gains)], body)
    return lines + [""]


def _safety_lines(results: StudyResults) -> list[str]:
    lines = ["## Failures and worst case", "",
             f"Each cell: failure rate (runs that diverged or whose cable went slack, of the runs that finished) "
             f"and CVaR at {CVAR_ALPHA:g} of {HEADLINE_METRIC} over the ok seeds (the mean of the worse half).", ""]
    body = []
    for condition in results.conditions:
        cells = []
        for c in results.controllers:
            failed, n = failure_rate(results, c, condition)
            worst = cell_cvar(results, c, condition)
            cells.append(f"{failed}/{n}; {'-' if math.isnan(worst) else f'{worst:.3g}'}")
        body.append([results.label(condition), *cells])
    lines += _md_table(["condition", *(results.header(c) for c in results.controllers)], body)
    return lines + [""]


def _slack_lines(results: StudyResults) -> list[str]:
    slack = [r for r in results.rows if (row_value(r, "slack_fraction") or 0.0) > 0.0]
    if not slack:
        return []
    lines = ["## Runs with a slack cable", "",
             f"{len(slack)} runs had slack_fraction > 0 (marked † with their count in the matrices). On the "
             "rigid cable the model is outside its validity there, so their numbers describe the model, not a "
             "real slung load (failure 1). On the elastic cable (cable_model = \"elastic\") slack is modelled: "
             "slack_fraction is the fraction of the flight the cable was slack, and the run is no failure.", ""]
    lines += _md_table(["run", "status", "slack_fraction"],
                       ([r["run_key"], r["status"], r["slack_fraction"]] for r in slack[:50]))
    if len(slack) > 50:
        lines.append(f"... and {len(slack) - 50} more (see runs.csv)")
    return lines + [""]


def _title_lines(results: StudyResults) -> list[str]:
    lines = [f"# Study: {results.name}", ""]
    description = results.manifest.get("description")
    return lines + [description, ""] if description else lines


def _verdict_cell(results: StudyResults, learner: str, condition: Condition, ratio: Interval | None) -> str:
    if ratio is None:
        return "-"
    bad = len(results.cell(learner, condition, None)) - len(results.cell(learner, condition))
    text = verdict(ratio) + (f" {ratio_text(ratio)}" if ratio.n else "")
    return text + (f" ({bad} not ok)" if bad else "")


def _answer_lines(results: StudyResults, figures: Sequence[str]) -> list[str]:
    rows = advantage_matrix(results, HEADLINE_METRIC)
    if not any(r.best for r in rows):
        return []
    learners = [c for c in results.controllers if results.learns(c)]
    lines = ["## Summary", ""]
    if SUMMARY_FIGURE in figures:
        lines += [f"![summary]({SUMMARY_FIGURE})", "",
                  f"Each cell: {HEADLINE_METRIC} of the column's controller over that of the row's best baseline "
                  "(lowest mean among the entries that neither learn nor are oracles), paired by seed, on a log "
                  "colour scale (blue: lower error, red: higher). ▼ / ▲: the 95% interval lies below / above 1; "
                  "●: the best baseline; dark ✕: a run of the cell diverged or failed.", ""]
    for learner in learners:
        tally = Counter(verdict(r.ratios[learner]) for r in rows if r.best is not None and learner in r.ratios)
        lines.append(f"- {learner} against the best baseline: " + ", ".join(
            f"{word} in {tally[word]}" for word in ("better", "no significant difference", "worse",
                                                  "not enough seeds") if tally[word])
                     + f" of {len(rows)} conditions.")
    if learners:
        lines.append("")
    lines.append(f"Best baseline per condition (its {HEADLINE_METRIC} in mm) and each learner's verdict against it: "
                 "better / no significant difference / worse by the paired ratio's 95% interval, with the ratio.")
    lines.append("")
    body = []
    for row in rows:
        best = results.interval(row.best, row.condition, HEADLINE_METRIC).text(1000.0) if row.best else "-"
        body.append([results.label(row.condition), row.best or "-", best,
                     *(_verdict_cell(results, c, row.condition, row.ratios.get(c)) for c in learners)])
    lines += _md_table(["condition", "best baseline", f"{HEADLINE_METRIC} (mm)", *learners], body)
    return lines + [""]


def _setup_lines(results: StudyResults) -> list[str]:
    m = results.manifest
    counts = status_counts(results)
    oracles = [c for c in results.controllers if results.is_oracle(c)]
    learners = [c for c in results.controllers if results.learns(c)]
    return [
        "## Setup",
        "",
        f"- Runs recorded: {len(results.rows)} of {m.get('runs', '?')} "
        f"(ok {counts['ok']}, diverged {counts['diverged']}, failed {counts['failed']}).",
        f"- Controllers: {', '.join(results.controllers)}; protocol: {m.get('protocol', 'episode')}.",
        f"- Baselines (neither learning nor oracle): {', '.join(results.baselines) or 'none'}; learners: "
        f"{', '.join(learners) or 'none'}; oracles (built from the true plant: an upper bound, never a "
        f"baseline to beat): {', '.join(oracles) or 'none'}.",
        f"- Sweep: {'; '.join(f'{k} in {{{v}}}' for k, v in _axis_values(results).items()) or 'none'}.",
        f"- Nominal condition: {results.label(results.nominal) if results.nominal is not None else 'none'}.",
        f"- Seeds per cell: {len(m.get('seeds', [])) or '?'} (study seed {m.get('study_seed', '?')}; each run's "
        "seed derives from it and the run's condition via numpy SeedSequence).",
        f"- Swing bound: {m.get('swing_bound_deg', '?')} deg (swing_excess_max_deg, swing_over_bound_s).",
        "- Every number is the mean over seeds with its 95% Student-t confidence interval in brackets, "
        "over the runs with status ok.",
        "",
    ]


def _advantage_lines(results: StudyResults) -> list[str]:
    lines = [
        "## Advantage over the best baseline",
        "",
        "One matrix per metric: rows are conditions, columns controllers; each cell is the paired ratio "
        "metric(controller) / metric(best baseline of that row), mean [95% CI] over seeds. ▼: the interval "
        "lies below 1 (the controller beats the best baseline); ▲: above 1 (it loses); no mark: no significant "
        "difference. †k: k runs of the cell had a slack cable.",
        "",
    ]
    for metric in MATRIX_METRICS:
        if metric in results.metrics:
            lines += _matrix_lines(results, metric)
    return lines


def _metric_lines(results: StudyResults, metric: str) -> list[str]:
    rows = []
    for condition in results.conditions:
        cells = []
        for controller in results.controllers:
            text = results.interval(controller, condition, metric).text()
            bad = len(results.cell(controller, condition, None)) - len(results.cell(controller, condition))
            cells.append(text + (f" ({bad} not ok)" if bad else ""))
        rows.append([results.label(condition), *cells])
    return [f"## {metric}", "", *_md_table(["condition", *(results.header(c) for c in results.controllers)], rows), ""]


def _timing_lines(results: StudyResults) -> list[str]:
    timings = controller_step_times(results)
    if not timings:
        return []
    lines = ["## Controller step time (us, median per run; this machine, load may inflate it)", ""]
    lines += _md_table(["controller", "median step (us)"], ([c, timings[c].text()] for c in timings))
    return lines + [""]


def _problem_lines(results: StudyResults) -> list[str]:
    problems = [r for r in results.rows if r["status"] != "ok"]
    if not problems:
        return []
    lines = ["## Runs that did not finish ok", ""]
    lines += _md_table(["run", "status", "message"], ([r["run_key"], r["status"], r["message"]] for r in problems[:50]))
    if len(problems) > 50:
        lines.append(f"... and {len(problems) - 50} more (see runs.csv)")
    return lines + [""]


def _figure_lines(figures: Sequence[str]) -> list[str]:
    rest = [f for f in figures if f != SUMMARY_FIGURE]
    if not rest:
        return []
    return ["## Figures", "", *(f"![{Path(f).stem}]({f})" for f in rest), ""]


def _version_lines(results: StudyResults) -> list[str]:
    packages = results.manifest.get("packages", {})
    if not packages:
        return []
    return ["## Versions", "", ", ".join(f"{k} {v}" for k, v in packages.items()), ""]


def render_markdown(results: StudyResults, figures: Sequence[str]) -> str:
    """The ``report.md`` text of a study.

    Parameters
    ----------
    results : StudyResults
        The study's rows (`slungload.studies.study_results.load_results`).
    figures : sequence of str
        Figure paths relative to the study folder: `SUMMARY_FIGURE` opens the report, the
        others are linked under "Figures" in the order given.

    Returns
    -------
    str
        The Markdown text: title, the summary (figure, each learner's tally, the best
        baseline per condition and each learner's verdict), setup, advantage matrices,
        gain of learning, failures and worst case, slack runs, one table per metric, step
        times, runs not ok, figures and package versions.
    """
    lines = _title_lines(results) + _answer_lines(results, figures) + _setup_lines(results)
    lines += _advantage_lines(results)
    lines += _gain_lines(results)
    lines += _safety_lines(results)
    lines += _slack_lines(results)
    for metric in results.metrics:
        lines += _metric_lines(results, metric)
    lines += _timing_lines(results)
    lines += _problem_lines(results)
    lines += _figure_lines(figures)
    lines += _version_lines(results)
    return "\n".join(lines)


def _axis_values(results: StudyResults) -> dict[str, str]:
    out = {}
    names = value_names(results.conditions)
    for i, key in enumerate(results.sweep_keys):
        values = list(dict.fromkeys(c[i][1] for c in results.conditions))
        out[key] = ", ".join(names.get(v, v) for v in values)
    return out
