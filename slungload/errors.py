"""Exceptions slungload raises for bad input, and for a study folder it cannot write."""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "StoreWriteError",
]


class ConfigError(ValueError):
    """A scenario, study or controller option is wrong; the message names the table and key."""


class StoreWriteError(OSError):
    """A study folder cannot take a finished run's results (a full disk, a quota, a folder
    made read-only): the study stops there; the message names the run and the folder.

    The runs recorded before it stay recorded, and running the same study on the folder
    again resumes (docs/conventions.md, "Study output folder"). The `OSError` the write
    raised is its ``__cause__``.
    """
