"""The study report (docs/conventions.md "Study output folder"): ``report.md`` and ``figures/``
rebuilt from a study folder's ``runs.csv`` and run traces alone (`build_report`).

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

The results are read and their statistics computed by `slungload.studies.study_results`,
the text rendered by `slungload.studies.report_markdown` and the figures drawn by
`slungload.studies.report_figures` (imported only when figures are asked for, so that
importing this module loads neither matplotlib nor the controllers).
"""

from __future__ import annotations

from pathlib import Path

from slungload.studies.files import atomic_write
from slungload.studies.report_markdown import render_markdown
from slungload.studies.study_results import load_results

__all__ = ["build_report"]


def build_report(out_dir: str | Path, *, figures: bool = True) -> Path:
    """Rebuild ``report.md`` and ``figures/`` of a study folder from its ``runs.csv`` and run traces.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The study folder.
    figures : bool
        Draw the figures (PNG) too.

    Returns
    -------
    pathlib.Path
        The path of the ``report.md`` written.
    """
    results = load_results(out_dir)
    paths: list[str] = []
    if figures and results.rows:
        from slungload.studies.report_figures import write_figures

        paths = write_figures(results)
    report = results.out_dir / "report.md"
    atomic_write(report, render_markdown(results, paths))
    return report
