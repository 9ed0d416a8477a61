"""Build frozen dataclasses of options from TOML tables, with errors that name table and key."""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Any, Mapping, TypeVar

from slungload.errors import ConfigError

T = TypeVar("T")


def _coerce(table: str, key: str, value: Any, default: Any) -> Any:
    where = f"[{table}] {key}"
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if isinstance(default, int) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        return value
    if isinstance(default, float) or default is None:
        if default is None and isinstance(value, str):
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where} must be finite, got {value!r}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be a list, got {value!r}")
        if default and len(value) != len(default):
            raise ConfigError(f"{where} must have {len(default)} entries, got {len(value)}")
        template = default[0] if default else 0.0
        return tuple(_coerce(table, key, v, template) for v in value)
    return value


def from_mapping(cls: type[T], options: Mapping[str, Any], table: str) -> T:
    """An instance of the dataclass `cls` from `options`, checked against its fields.

    Unknown keys, wrong types and values the dataclass itself rejects all raise
    `ConfigError` with a one-line message naming ``[table] key``.
    """
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    for key in options:
        if key not in fields:
            raise ConfigError(f"[{table}] unknown key {key!r} (known: {', '.join(sorted(fields))})")
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for key, value in options.items():
        f = fields[key]
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)  # type: ignore[misc]
        if default is None and hints.get(key) in (int, typing.Optional[int]):
            default = 0
        values[key] = _coerce(table, key, value, default)
    try:
        return cls(**values)
    except ValueError as exc:
        raise ConfigError(f"[{table}] {exc}") from None
