"""Files every output folder uses: atomic text writes and ``trace.csv`` (docs/conventions.md
"Episode output folder")."""

from __future__ import annotations

import io
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from slungload.trace import CABLE_COLUMNS, IDENTIFICATION_COLUMNS, trace_columns
from slungload.trace_stream import format_rows

__all__ = ["atomic_write", "read_trace", "trace_text", "write_trace"]


def atomic_write(path: Path, data: str | bytes) -> None:
    """Write `path` via a temporary file, fsync and rename: readers see old or new, never half.

    Parameters
    ----------
    path : pathlib.Path
        The file to write.
    data : str or bytes
        Its content (text is UTF-8 encoded).
    """
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as handle:
        handle.write(data.encode() if isinstance(data, str) else data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def trace_text(trace: Mapping[str, np.ndarray], significant_digits: int = 9) -> str:
    """A trace as ``trace.csv`` text.

    Parameters
    ----------
    trace : mapping of str to numpy.ndarray
        Each of `TRACE_COLUMNS` (SI, angles in rad), one entry per control step, and the
        `IDENTIFICATION_COLUMNS` when the estimator identified the model.
    significant_digits : int
        Digits of each number.

    Returns
    -------
    str
        The header (`slungload.trace.trace_columns`), then one row per control step.
    """
    columns = trace_columns(IDENTIFICATION_COLUMNS[0] in trace, CABLE_COLUMNS[0] in trace)
    data = np.column_stack([trace[c] for c in columns]) if len(trace["t"]) else np.empty((0, len(columns)))
    return ",".join(columns) + "\n" + format_rows(data, significant_digits)


def write_trace(trace: Mapping[str, np.ndarray], path: Path) -> None:
    """Write a trace as CSV with the header of `trace_text` (9 significant digits).

    Parameters
    ----------
    trace : mapping of str to numpy.ndarray
        Each of `TRACE_COLUMNS` (and the identification columns, if any), one entry per control step.
    path : pathlib.Path
        The file to write (atomically).
    """
    atomic_write(path, trace_text(trace))


def read_trace(path: str | Path) -> dict[str, np.ndarray]:
    """Read a ``trace.csv`` back into column arrays.

    Also reads the ``.trace.csv.partial`` of a flight still streaming its trace
    (`slungload.trace_stream.TraceWriter`): a last line not yet ended is left out.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    dict of str to numpy.ndarray
        One array per header column (SI, angles in rad).
    """
    text = Path(path).read_text()
    header, _, body = text.partition("\n")
    columns = header.split(",")
    body = body[: body.rfind("\n") + 1]
    data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2) if body else np.empty((0, len(columns)))
    return {name: data[:, i] for i, name in enumerate(columns)}
