"""A trace written to disk as the flight runs (docs/conventions.md "Episode output folder"):
what a flight too long to hold its trace in memory (`slungload.trace.MAX_TRACE_BYTES`)
streams into.

`slungload.closed_loop.simulate` hands a `TraceSink` its trace a chunk of control steps
at a time (``chunk_steps`` rows, the last chunk shorter), so the flight's memory does not
grow with its length. `TraceWriter` is the sink that writes ``trace.csv``: it appends
each chunk to ``.trace.csv.partial`` beside it (header first, whole lines, flushed, so
the file is a readable CSV of the steps flown so far while the flight runs,
`slungload.studies.read_trace`) and renames it to ``trace.csv`` once the last chunk is
on disk (fsync, then an atomic rename). A ``trace.csv`` is therefore always complete; a
flight killed or failed midway leaves only the ``.partial`` file, which the next flight
to the same path overwrites.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import IO, Protocol

import numpy as np

__all__ = ["CHUNK_STEPS", "TraceSink", "TraceWriter", "format_rows"]

CHUNK_STEPS = 4096
"""Control steps per chunk a streamed flight hands its sink (0.6 MB of trace at 18 columns)."""


class TraceSink(Protocol):
    """Where a streamed flight's trace goes: `open` once, `write` per chunk, `close` at the end.

    `close` is called only after a flight that finished (its steps flown, or the plant
    diverged); a flight that raises leaves the sink open.
    """

    def open(self, columns: tuple[str, ...]) -> None:
        """Start a trace of these columns (`slungload.trace.trace_columns`)."""
        ...

    def write(self, rows: np.ndarray) -> None:
        """Take the next chunk: (steps, len(columns)) float64, SI, angles in rad (a view, reused after the call)."""
        ...

    def close(self) -> None:
        """The flight is over: every row has been written."""
        ...


def format_rows(rows: np.ndarray, significant_digits: int) -> str:
    """Trace rows as CSV lines.

    Parameters
    ----------
    rows : numpy.ndarray
        (steps, columns) values.
    significant_digits : int
        Digits of each number (``%.<digits>g``).

    Returns
    -------
    str
        One line per row, each ending in a newline.
    """
    line = ",".join([f"%.{significant_digits}g"] * rows.shape[1]) + "\n"
    return "".join(line % tuple(values) for values in rows.tolist())


class TraceWriter:
    """The `TraceSink` that writes ``trace.csv`` at `path` (via ``.trace.csv.partial``).

    Parameters
    ----------
    path : str or pathlib.Path
        The complete trace's file; its folder must exist.
    significant_digits : int
        Digits of each number (9 in an episode folder, 7 in a study's runs, as their
        in-memory traces are written).
    """

    def __init__(self, path: str | Path, *, significant_digits: int = 9) -> None:
        self.path = Path(path)
        self.partial_path = self.path.with_name(f".{self.path.name}.partial")
        """The file the rows go to until the flight is over."""
        self.significant_digits = significant_digits
        self.rows_written = 0
        """Rows on disk so far."""
        self._handle: IO[str] | None = None

    def open(self, columns: tuple[str, ...]) -> None:
        """Start ``.trace.csv.partial`` (truncating one an earlier flight left) with the header.

        Parameters
        ----------
        columns : tuple of str
            The trace's columns.
        """
        self._handle = open(self.partial_path, "w", encoding="utf-8")  # noqa: SIM115 -- held open across write calls
        self._handle.write(",".join(columns) + "\n")
        self._handle.flush()
        self.rows_written = 0

    def write(self, rows: np.ndarray) -> None:
        """Append a chunk of rows and flush them to the file.

        Parameters
        ----------
        rows : numpy.ndarray
            (steps, columns) values.
        """
        if self._handle is None:
            raise ValueError(f"TraceWriter for {self.path}: write before open")
        self._handle.write(format_rows(rows, self.significant_digits))
        self._handle.flush()
        self.rows_written += len(rows)

    def close(self) -> None:
        """Fsync the partial file and rename it to `path`: the trace is complete."""
        if self._handle is None:
            raise ValueError(f"TraceWriter for {self.path}: close before open")
        self._handle.flush()
        os.fsync(self._handle.fileno())
        self._handle.close()
        self._handle = None
        os.replace(self.partial_path, self.path)
