"""One lock per study folder, taken by every process that changes the folder's shared files.

``study.lock`` in the folder, locked with `fcntl.flock` (exclusive) for the few
milliseconds an append to ``runs.csv``, a rewrite of ``manifest.json``, a reclaimed run
claim or a report takes. The lock dies with its process, so a process killed while
holding it blocks no one. The file is opened anew for each hold and closed after it: a
worker process forked while no hold is open inherits no descriptor of it (a descriptor
inherited across ``fork`` would share, and could keep, the parent's lock).
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["LOCK_FILE", "folder_lock"]

LOCK_FILE = "study.lock"
"""The lock file's name in a study folder."""


@contextmanager
def folder_lock(out_dir: str | Path) -> Iterator[None]:
    """Hold the study folder's lock for the ``with`` block (waiting for another holder).

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The study folder (it must exist).

    Yields
    ------
    None
        While the lock is held.
    """
    fd = os.open(Path(out_dir) / LOCK_FILE, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)
