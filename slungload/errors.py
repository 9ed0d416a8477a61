"""Exceptions slungload raises for bad input."""

from __future__ import annotations

__all__ = [
    "ConfigError",
]


class ConfigError(ValueError):
    """A scenario, study or controller option is wrong; the message names the table and key."""
