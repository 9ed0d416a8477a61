"""A training's learning curve: ``learning_curve.csv`` and ``learning_curve.png``.

Each row is one evaluation on the held-out seeds (`slungload.training.train_file.evaluation_seeds`)
after ``steps`` training steps: the mean episode return, the geometric mean of the
episodes' rms error after settle (m) and the geometric mean of its ratio to the base
controller's on the same seeds (below 1: the residual helps).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["CURVE_COLUMNS", "read_curve", "write_curve", "write_curve_figure"]

CURVE_COLUMNS = ("steps", "wall_s", "mean_return", "rms_error_after_settle_m", "ratio_to_base")
"""The columns of ``learning_curve.csv``."""


def write_curve(path: Path, rows: Sequence[dict[str, float]]) -> None:
    """Write `rows` (each with `CURVE_COLUMNS`) as ``learning_curve.csv``."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CURVE_COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(float(row[k])) for k in CURVE_COLUMNS})


def read_curve(path: Path) -> list[dict[str, float]]:
    """The rows `write_curve` wrote (none when there is no file)."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def write_curve_figure(path: Path, rows: Sequence[dict[str, float]], base_rms_m: float, title: str) -> None:
    """Draw the rms error after settle (mm) against the training steps, beside the base's,
    on a log axis where the values span more than a decade.

    Parameters
    ----------
    path : pathlib.Path
        The PNG to write.
    rows : sequence of dict
        The curve's rows.
    base_rms_m : float
        The base controller's geometric mean on the same seeds (m), drawn as a line.
    title : str
        The figure's title.
    """
    from slungload.studies.figure_rules import DPI, legend_outside, new_figure, row_styles, set_value_scale

    styles = row_styles([("policy", "learner"), ("base", "off")], {"base": "policy"})

    steps = np.array([r["steps"] for r in rows])
    rms_mm = 1000.0 * np.array([r["rms_error_after_settle_m"] for r in rows])
    fig = new_figure(7.5, 4.0)
    ax = fig.add_subplot()
    ax.plot(steps, rms_mm, label="policy (held-out seeds)", **styles["policy"].line())
    ax.axhline(1000.0 * base_rms_m, color=styles["base"].colour, linestyle=styles["base"].linestyle,
               label="base alone (learning off)")
    set_value_scale(ax, np.append(rms_mm, 1000.0 * base_rms_m))
    ax.set_xlabel("training steps")
    ax.set_ylabel("rms error after settle (mm), geometric mean")
    ax.set_title(title)
    legend_outside(ax)
    ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=DPI)
