"""The study folder on disk: ``runs.csv`` (one durable row per finished run) and ``runs/<run>/``.

Durability: a run's files are written first (each by write, fsync, atomic rename), then
its row is appended to ``runs.csv`` with one ``write`` followed by ``fsync``. The row is
the commit point: a run counts as done only once its row is on disk, so a study killed
at any instant (SIGKILL included) loses at most the runs that were in flight, and a
restart with the same folder skips exactly the recorded run keys. A row cut short by a
kill (no trailing newline) is dropped on reopening.

Several processes may share one folder (`slungload.studies.run_claims` splits the runs
between them): every append happens under the folder lock (`folder_lock`) after reading
the rows the others appended since, so a run key is never recorded twice and a row cut
short by a process killed mid-append is dropped before the next is appended.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import platform
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from slungload.errors import ConfigError
from slungload.studies.files import atomic_write
from slungload.studies.folder_lock import folder_lock

__all__ = [
    "EXTRA_COLUMN", "MANIFEST_PACKAGES", "REPEAT_METRICS", "RUN_COLUMNS", "RUN_METRICS", "SIM_TO_REAL_METRICS",
    "ResultsStore",
    "format_cell", "format_value", "package_versions", "read_manifest", "read_rows", "run_columns", "run_folder",
    "run_key", "write_manifest",
]

RUN_COLUMNS = ("run_key", "controller", "oracle", "learns", "off_of", "seed_value", "seed", "nominal", "status",
               "message")
"""Columns every row starts with; the condition's sweep keys follow, then the metrics.
``oracle``, ``learns`` and ``off_of`` say the controller's role (`ControllerSpec`), so
the report needs no more than ``runs.csv``."""

RUN_METRICS = (
    "rms_error_m", "max_error_m", "max_error_after_settle_m", "rms_error_after_settle_m",
    "rms_xy_error_after_settle_m", "rms_z_error_after_settle_m", "rms_swing_deg",
    "max_swing_deg", "control_effort", "slack_fraction", "failure", "swing_excess_max_deg", "swing_over_bound_s",
    "steps",
)
"""Deterministic episode metrics recorded in ``runs.csv`` (timings go to the run's
``metrics.json`` only, so that rows are identical whatever the worker count). The
``xy``/``z`` split of the error after settle separates horizontal tracking from a height
offset (a wrong cable length in the model puts the load that far too high or low).
``failure`` is 1 for a run that diverged or whose rigid cable went slack, else 0;
``swing_excess_max_deg`` and ``swing_over_bound_s`` measure the swing above the study's
``swing_bound_deg`` (`slungload.studies.executor.add_study_metrics`)."""

SIM_TO_REAL_METRICS = ("learn_rms_error_after_settle_m", "sim_rms_error_after_settle_m",
                       "sim_real_quad_path_diff_max_m", "sim_real_quad_path_diff_rms_m")
"""Extra columns of the ``sim-to-real`` protocol (see `slungload.studies.executor`)."""

REPEAT_METRICS = ("flights", "flight_rms_errors_after_settle_m")
"""Extra columns of a study with ``repeat``: the flights the run flew (N for a learner, 1
for a controller that carries nothing across episodes) and the rms error after settle of
each, in order (a JSON list, m); the row's other metrics are the last flight's."""

EXTRA_COLUMN = "extra"
"""A JSON object of whatever else a controller reports (`Controller.stats()`)."""


def run_columns(sweep_keys: Sequence[str], protocol: str, repeat: int | None = None) -> tuple[str, ...]:
    """The header of ``runs.csv``.

    Parameters
    ----------
    sweep_keys : sequence of str
        The study's sweep keys.
    protocol : str
        ``"episode"`` or ``"sim-to-real"`` (which adds `SIM_TO_REAL_METRICS`).
    repeat : int, optional
        The study's ``repeat`` (given: adds `REPEAT_METRICS`).

    Returns
    -------
    tuple of str
        `RUN_COLUMNS`, the sweep keys, `RUN_METRICS`, the protocol's extras, ``estimator``
        and `EXTRA_COLUMN`.
    """
    extra = SIM_TO_REAL_METRICS if protocol == "sim-to-real" else REPEAT_METRICS if repeat is not None else ()
    return (*RUN_COLUMNS, *sweep_keys, *RUN_METRICS, *extra, "estimator", EXTRA_COLUMN)


def run_folder(key: str) -> str:
    """A run's folder name under ``runs/``.

    Parameters
    ----------
    key : str
        The run key (``RunSpec.key``).

    Returns
    -------
    str
        The key made file-safe, plus the first 8 hex digits of its SHA-256.
    """
    safe = re.sub(r"[^A-Za-z0-9._=-]+", "_", key.replace("|", "__"))
    return f"{safe}-{hashlib.sha256(key.encode()).hexdigest()[:8]}"


def format_value(value: Any) -> str:
    """A sweep value as text for run keys and ``runs.csv``.

    Parameters
    ----------
    value : object
        A number, list or table.

    Returns
    -------
    str
        Numbers by `repr`, lists in brackets, tables (e.g. an ``[[events]]`` entry) as
        ``{key=value,...}``.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(format_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}={format_value(v)}" for k, v in sorted(value.items())) + "}"
    return repr(value) if isinstance(value, float) else str(value)


def run_key(label: str, condition: Sequence[tuple[str, Any]], seed_value: int) -> str:
    """A run's key: ``<controller label>|<sweep key>=<value>|...|seed=<seed value>``.

    Parameters
    ----------
    label : str
        The controller's label.
    condition : sequence of (str, object) pairs
        The sweep keys and values (`format_value` writes each value).
    seed_value : int
        The study's seed entry.

    Returns
    -------
    str
        The key ``runs.csv`` records the run under.
    """
    return "|".join([label, *(f"{k}={format_value(v)}" for k, v in condition), f"seed={seed_value}"])


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def format_cell(value: Any) -> str:
    """A value as a ``runs.csv`` cell.

    Parameters
    ----------
    value : object
        A number, text, bool or None.

    Returns
    -------
    str
        Floats by `repr` (exact round trip), None as empty.
    """
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return str(value)


def read_rows(path: str | Path) -> list[dict[str, str]]:
    """The complete rows of a ``runs.csv`` (a row cut short is left out).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    list of dict
        One dict of column to text per row.
    """
    text = Path(path).read_text()
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    return list(csv.DictReader(io.StringIO(text)))


class ResultsStore:
    """Append-only store of a study's runs in `out_dir`, safe to share between processes.

    Opening an existing folder checks that its header matches `columns` (the same study)
    and repairs a last row cut short by a kill.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The study folder (``runs/`` is created in it).
    columns : sequence of str
        The ``runs.csv`` header (`run_columns`).
    """

    def __init__(self, out_dir: str | Path, columns: Sequence[str]):
        self.out_dir = Path(out_dir)
        self.columns = tuple(columns)
        self.runs_dir = self.out_dir / "runs"
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        self.path = self.out_dir / "runs.csv"
        self._done: dict[str, str] = {}
        self._failures = 0
        self._read_to = 0
        self._inode = -1
        with folder_lock(self.out_dir):
            if not (self.path.exists() and self.path.stat().st_size):
                atomic_write(self.path, self._line(self.columns))
                _fsync_dir(self.out_dir)
            self._sync(locked=True)

    def _line(self, cells: Sequence[str]) -> str:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(cells)
        return buffer.getvalue()

    def _sync(self, locked: bool) -> None:
        """Read the rows appended since the last read (all of them the first time, or after
        `repair_store` replaced the file). Holding the folder lock (`locked`), a row cut
        short is a killed writer's and is cut off the file; without it, it may be a row
        being written and is left for the next read."""
        with open(self.path, "rb+" if locked else "rb") as handle:
            inode = os.fstat(handle.fileno()).st_ino
            if inode != self._inode or os.fstat(handle.fileno()).st_size < self._read_to:
                self._done, self._failures, self._read_to, self._inode = {}, 0, 0, inode
            handle.seek(self._read_to)
            data = handle.read()
            complete = data[: data.rfind(b"\n") + 1]
            if locked and len(complete) != len(data):
                handle.truncate(self._read_to + len(complete))
                handle.flush()
                os.fsync(handle.fileno())
        text = complete.decode()
        if self._read_to == 0:
            header, _, text = text.partition("\n")
            if tuple(next(csv.reader([header]), [])) != self.columns:
                raise ConfigError(f"{self.path} holds runs of a different study (or of another slungload version): "
                                  "its columns differ; choose another --out")
        for cells in csv.reader(io.StringIO(text)):
            row = dict(zip(self.columns, cells, strict=False))
            self._done.setdefault(row["run_key"], row["seed"])
            self._failures += row["status"] == "failed"
        self._read_to += len(complete)

    def refresh(self) -> None:
        """Take in the rows other processes recorded since this store last read ``runs.csv``."""
        self._sync(locked=False)

    @property
    def done(self) -> frozenset[str]:
        """Run keys already recorded."""
        return frozenset(self._done)

    def recorded_seed(self, key: str) -> str | None:
        """The seed recorded for a run.

        Parameters
        ----------
        key : str
            The run key.

        Returns
        -------
        str or None
            The seed as text, or None if the run is not recorded.
        """
        return self._done.get(key)

    @property
    def n_done(self) -> int:
        """How many runs are recorded."""
        return len(self._done)

    @property
    def n_failed(self) -> int:
        """How many recorded runs failed."""
        return self._failures

    def write_files(self, folder: str, files: Mapping[str, str]) -> None:
        """Write a run's files (e.g. ``trace.csv``) into ``runs/<folder>/``, each atomically.

        Parameters
        ----------
        folder : str
            The run's folder name (`run_folder`).
        files : mapping of str to str
            File name to text.
        """
        target = self.runs_dir / folder
        target.mkdir(exist_ok=True)
        for name, text in files.items():
            atomic_write(target / name, text)

    def record(self, row: Mapping[str, Any]) -> bool:
        """Append one run's row and fsync it; the run then counts as done.

        Parameters
        ----------
        row : mapping
            Values for the columns (`format_cell` writes them).

        Returns
        -------
        bool
            True; False when another process sharing the folder recorded the run first
            (the row is then not appended: a run is recorded once).

        Raises
        ------
        ValueError
            On a run key this store already knew as recorded (a run is never repeated).
        """
        key = str(row["run_key"])
        if key in self._done:
            raise ValueError(f"run {key!r} is already recorded in {self.path}")
        unknown = set(row) - set(self.columns)
        if unknown:
            raise ValueError(f"row has columns runs.csv does not: {sorted(unknown)}")
        line = self._line([format_cell(row.get(c)) for c in self.columns]).encode()
        with folder_lock(self.out_dir):
            self._sync(locked=True)
            if key in self._done:
                return False
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
            try:
                written = os.write(fd, line)
                while written < len(line):
                    written += os.write(fd, line[written:])
                os.fsync(fd)
            finally:
                os.close(fd)
            self._read_to += len(line)
        self._done[key] = format_cell(row.get("seed"))
        self._failures += row.get("status") == "failed"
        return True

    def rows(self) -> Iterator[dict[str, str]]:
        """The recorded rows.

        Yields
        ------
        dict
            Column to text, one per row.
        """
        yield from read_rows(self.path)


MANIFEST_PACKAGES = ("slungload", "numpy", "scipy", "casadi", "control", "filterpy", "matplotlib", "tqdm", "dask",
                     "distributed")


def package_versions(names: Sequence[str] = MANIFEST_PACKAGES) -> dict[str, str]:
    """Installed versions of slungload and the packages its numbers depend on.

    Parameters
    ----------
    names : sequence of str
        The distributions to look up (default `MANIFEST_PACKAGES`).

    Returns
    -------
    dict of str to str
        ``python`` and each of `names` to its version (``"not installed"`` if absent).
    """
    from importlib import metadata

    versions = {"python": platform.python_version()}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def write_manifest(study: Any, out_dir: str | Path) -> dict[str, Any]:
    """Write ``manifest.json`` (package versions, seeds, the study file) into `out_dir`.

    A folder that already holds a different study is refused, so a resumed study never
    mixes runs of two studies, unless `study` only grows the recorded one: it adds
    controllers, seeds or sweep values (`slungload.studies.study_growth`). ``history``
    lists the study files that built the folder, oldest first. Written under the folder
    lock, so processes starting together on one folder see one another's manifest.

    Parameters
    ----------
    study : Study
        The study.
    out_dir : str or pathlib.Path
        The study folder.

    Returns
    -------
    dict
        The manifest written.
    """
    from slungload.studies.study_growth import growth_difference

    out = Path(out_dir)
    digest = hashlib.sha256(study.source_text.encode()).hexdigest()
    path = out / "manifest.json"
    built = {"study_file": study.source, "study_sha256": digest, "study_text": study.source_text,
             "runs": study.n_runs}
    manifest = {
        "study": study.name,
        "description": study.description,
        "study_file": study.source,
        "study_sha256": digest,
        "study_text": study.source_text,
        "study_seed": study.seed,
        "seeds": list(study.seeds),
        "controllers": [{"label": c.label, "kind": c.kind, "options": dict(c.options), "oracle": c.oracle,
                         "learns": c.learns, "off_of": c.off_of,
                         **({} if c.estimator is None else {"estimator": dict(c.estimator)})}
                        for c in study.controllers],
        "swing_bound_deg": study.swing_bound_deg,
        "sweeps": [{"key": a.key, "values": list(a.values)} if a.cases is None
                   else {"key": a.key, "cases": [{"name": n, "set": dict(v)} for n, v in a.cases.items()]}
                   for a in study.sweeps],
        "nominal": dict(study.nominal),
        "protocol": study.protocol,
        **({} if study.repeat is None else {"repeat": study.repeat}),
        "base": dict(study.base),
        "replay": None if study.replay is None else dict(study.replay),
        "stream_traces": study.stream_traces,
        "runs": study.n_runs,
        "seed_derivation": ("numpy.random.SeedSequence([study_seed, *sha256(condition|seed=value) as uint32 words]); "
                            "sim-to-real: sha256(seed=value), the condition being the real plant's only"),
        "packages": package_versions(),
        "platform": platform.platform(),
        "history": [built],
    }
    manifest = json.loads(json.dumps(manifest, default=str))
    with folder_lock(out):
        if path.exists():
            try:
                previous = json.loads(path.read_text())
            except json.JSONDecodeError:
                previous = {}
            history = previous.get("history") or ([{key: previous.get(key) for key in built}] if previous else [])
            if previous.get("study_sha256") not in (None, digest):
                # Manifests written before the growth rule lack the fields it compares: only the same file resumes.
                difference = (growth_difference(previous, manifest) if "base" in previous
                              else "its study file differs")
                if difference is not None:
                    raise ConfigError(f"{out} holds a different study ({previous.get('study', '?')!r}): {difference} "
                                      "(a study may only add controllers, seeds or sweep values to the one that "
                                      "built the folder); choose another --out")
            if history and history[-1].get("study_sha256") == digest:
                manifest["history"] = history
            else:
                manifest["history"] = [*history, built]
        atomic_write(path, json.dumps(manifest, indent=2) + "\n")
    return manifest


def read_manifest(out_dir: str | Path) -> dict[str, Any]:
    """The study folder's ``manifest.json``.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The study folder.

    Returns
    -------
    dict
        The manifest, or an empty dict when there is none.
    """
    path = Path(out_dir) / "manifest.json"
    return json.loads(path.read_text()) if path.exists() else {}
