"""The study folder checks itself: `check_store` refuses a ``runs.csv`` that double-counts
or points at nothing, `repair_store` sets such rows aside without losing a recorded run.

The checks, in file order, the first failure named: no run key recorded twice; every
key a run of the study (`Study.run_keys`, or the keys the folder's manifest describes);
every ``ok`` row's ``runs/<run folder>/`` holds ``metrics.json`` and ``trace.csv``.
Imports neither the runner nor the controllers (`slungload report` uses it).
"""

from __future__ import annotations

import csv
import itertools
from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slungload.errors import ConfigError
from slungload.studies.files import atomic_write
from slungload.studies.folder_lock import folder_lock
from slungload.studies.results_store import read_manifest, run_folder, run_key

__all__ = ["REJECTED_FILE", "RUN_FILES", "RepairReport", "StoreError", "check_store", "manifest_run_keys",
           "repair_store", "store_problems"]

RUN_FILES = ("metrics.json", "trace.csv")
"""The files every ``ok`` run's folder holds."""

REJECTED_FILE = "runs.rejected.csv"
"""Where `repair_store` moves the rows it takes out of ``runs.csv`` (same header)."""


class StoreError(ConfigError):
    """A study folder's ``runs.csv`` fails a check; the message names the first problem."""


def manifest_run_keys(manifest: Mapping[str, Any]) -> frozenset[str] | None:
    """The run keys of the study a folder's manifest describes.

    Parameters
    ----------
    manifest : mapping
        The ``manifest.json`` content.

    Returns
    -------
    frozenset of str or None
        Every controller x condition x seed key; None for a manifest without controllers
        or seeds (nothing to check keys against).
    """
    if not manifest.get("controllers") or not manifest.get("seeds"):
        return None
    axes = manifest.get("sweeps", [])
    keys = [axis["key"] for axis in axes]
    values = [[case["name"] for case in axis["cases"]] if "cases" in axis else axis["values"] for axis in axes]
    return frozenset(run_key(entry["label"], tuple(zip(keys, condition, strict=True)), seed)
                     for condition in itertools.product(*values) for seed in manifest["seeds"]
                     for entry in manifest["controllers"])


@dataclass
class _Lines:
    """``runs.csv`` split into its header and its complete rows, each with its text."""

    header: str
    columns: list[str]
    rows: list[tuple[str, dict[str, str]]]
    cut_short: bool


def _read_lines(path: Path) -> _Lines:
    text = path.read_text()
    cut_short = not text.endswith("\n")
    lines = text[: text.rfind("\n") + 1].split("\n")[:-1]
    if not lines:
        raise StoreError(f"{path} is empty (not a study folder?)")
    columns = next(csv.reader([lines[0]]))
    rows = [(line + "\n", dict(zip(columns, next(csv.reader([line]), []), strict=False))) for line in lines[1:]]
    return _Lines(lines[0] + "\n", columns, rows, cut_short)


def _missing_file(out: Path, key: str) -> str | None:
    folder = out / "runs" / run_folder(key)
    return next((name for name in RUN_FILES if not (folder / name).is_file()), None)


def store_problems(out_dir: str | Path, keys: Collection[str] | None = None) -> Iterator[str]:
    """Every problem of a study folder's ``runs.csv``, in file order.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The study folder.
    keys : collection of str, optional
        The study's run keys (default: those of the folder's manifest; with neither,
        keys are not checked).

    Yields
    ------
    str
        One problem, naming the line, the run and what is wrong.
    """
    out = Path(out_dir)
    if keys is None:
        keys = manifest_run_keys(read_manifest(out))
    first_line: dict[str, int] = {}
    for line_number, (_, row) in enumerate(_read_lines(out / "runs.csv").rows, start=2):
        key = row.get("run_key", "")
        if key in first_line:
            yield f"runs.csv line {line_number} records run {key!r} again (first at line {first_line[key]})"
            continue
        first_line[key] = line_number
        if keys is not None and key not in keys:
            yield f"runs.csv line {line_number} records run {key!r}, which is not a run of the study"
        elif row.get("status") == "ok" and (name := _missing_file(out, key)) is not None:
            yield f"runs.csv line {line_number}: run {key!r} is ok but runs/{run_folder(key)}/{name} is missing"


def check_store(out_dir: str | Path, keys: Collection[str] | None = None) -> None:
    """Refuse a study folder whose ``runs.csv`` fails a check (`store_problems`).

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The study folder.
    keys : collection of str, optional
        The study's run keys (default: those of the folder's manifest).

    Raises
    ------
    StoreError
        Naming the first problem, and `repair_store` as the way out.
    """
    problem = next(store_problems(out_dir, keys), None)
    if problem is not None:
        raise StoreError(f"{out_dir}: {problem}; `slungload repair {out_dir}` sets such rows aside "
                         "(their runs rerun with the study)")


@dataclass
class RepairReport:
    """What `repair_store` did.

    Attributes
    ----------
    kept : int
        Rows left in ``runs.csv``.
    duplicates : int
        Exact repeats of an earlier row, dropped.
    cut_short : bool
        A last row cut short by a kill was dropped.
    moved : dict of str to int
        Rows moved to `REJECTED_FILE`, by reason.
    """

    kept: int = 0
    duplicates: int = 0
    cut_short: bool = False
    moved: dict[str, int] = field(default_factory=dict)

    def lines(self, out_dir: str | Path) -> list[str]:
        """The report in a few lines of text (what `slungload repair` prints).

        Parameters
        ----------
        out_dir : str or pathlib.Path
            The study folder repaired.

        Returns
        -------
        list of str
            What was dropped and moved, then how many runs ``runs.csv`` holds.
        """
        lines = []
        if self.cut_short:
            lines.append("dropped a last row cut short by a kill")
        if self.duplicates:
            lines.append(f"dropped {self.duplicates} exact repeat(s) of an earlier row (the first of each kept)")
        if self.moved:
            reasons = ", ".join(f"{n} {reason}" for reason, n in self.moved.items())
            lines.append(f"moved {sum(self.moved.values())} row(s) to {REJECTED_FILE} ({reasons}): "
                         "their runs rerun with the study")
        if not lines:
            lines.append("nothing to repair")
        lines.append(f"{Path(out_dir) / 'runs.csv'}: {self.kept} run(s) recorded")
        return lines


def repair_store(out_dir: str | Path, keys: Collection[str] | None = None) -> RepairReport:
    """Make a study folder pass `check_store` without losing a recorded run.

    Exact repeats of a row are dropped (the first kept); a later row of a recorded key
    with other values, a row of a run the study does not have and an ``ok`` row whose
    files are missing move to `REJECTED_FILE`, so that ``runs.csv`` no longer counts them
    and the study runs them again. Held under the folder lock.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The study folder.
    keys : collection of str, optional
        The study's run keys (default: those of the folder's manifest).

    Returns
    -------
    RepairReport
        What was dropped and moved.
    """
    out = Path(out_dir)
    path = out / "runs.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{out} has no runs.csv (not a study folder?)")
    if keys is None:
        keys = manifest_run_keys(read_manifest(out))
    report = RepairReport()
    with folder_lock(out):
        lines = _read_lines(path)
        report.cut_short = lines.cut_short
        kept: dict[str, str] = {}
        rejected: list[str] = []
        for text, row in lines.rows:
            key = row.get("run_key", "")
            if key in kept:
                reason = None if kept[key] == text else "recorded again with other values"
                report.duplicates += reason is None
            elif keys is not None and key not in keys:
                reason = "not runs of the study"
            elif row.get("status") == "ok" and _missing_file(out, key) is not None:
                reason = "with files missing"
            else:
                kept[key] = text
                continue
            if reason is not None:
                report.moved[reason] = report.moved.get(reason, 0) + 1
                rejected.append(text)
        report.kept = len(kept)
        if rejected:
            side = out / REJECTED_FILE
            before = side.read_text() if side.is_file() else lines.header
            atomic_write(side, before + "".join(rejected))
        if rejected or report.duplicates or report.cut_short:
            atomic_write(path, lines.header + "".join(kept.values()))
    return report

