"""Build frozen dataclasses of options from TOML tables, with errors that name table and key."""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Any, Mapping, TypeVar

from slungload.errors import ConfigError

__all__ = [
    "table_keys",
    "from_mapping",
]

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


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return None


def table_keys(cls: type) -> dict[str, tuple[str, ...]]:
    """The keys a table of the dataclass `cls` takes, each with the field path it sets.

    A field whose default is itself a dataclass instance (nested options, e.g.
    ``PIDOptions.pd``) takes no key of its own: its keys stand flat beside the others
    (``kp_xy`` sets ``pd.kp_xy``), so a table reads the same whether or not the options
    are nested.

    Parameters
    ----------
    cls : type
        A dataclass of options.

    Returns
    -------
    dict of str to tuple of str
        Key to field path, e.g. ``{"kp_xy": ("pd", "kp_xy"), "ki_z": ("ki_z",)}``.
    """
    keys: dict[str, tuple[str, ...]] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        default = _field_default(f)
        if dataclasses.is_dataclass(default) and not isinstance(default, type):
            keys.update({key: (f.name, *path) for key, path in table_keys(type(default)).items()})
        else:
            keys[f.name] = (f.name,)
    return keys


def _coerced(cls: type, default: Any, key: str, field_name: str, value: Any, table: str) -> Any:
    """`value` of `field_name` of `cls` checked against the type its default (or hint) gives."""
    hints = typing.get_type_hints(cls)
    if default is None and hints.get(field_name) in (int, typing.Optional[int]):
        default = 0
    return _coerce(table, key, value, default)


def _build(cls: type[T], values: Mapping[tuple[str, ...], Any], table: str, base: Any) -> T:
    """`cls` with the values at their paths; nested options start from their defaults in `base`
    (or in `cls`'s field defaults)."""
    kwargs: dict[str, Any] = {}
    nested: dict[str, dict[tuple[str, ...], Any]] = {}
    for path, value in values.items():
        if len(path) == 1:
            kwargs[path[0]] = value
        else:
            nested.setdefault(path[0], {})[path[1:]] = value
    for name, inner in nested.items():
        default = getattr(base, name) if base is not None else _field_default(
            next(f for f in dataclasses.fields(cls) if f.name == name))  # type: ignore[arg-type]
        kwargs[name] = _build(type(default), inner, table, default)
    return dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)


def from_mapping(cls: type[T], options: Mapping[str, Any], table: str) -> T:
    """An instance of the dataclass `cls` from `options`, checked against its fields.

    Nested options take their keys flat (`table_keys`). Unknown keys, wrong types and
    values the dataclasses themselves reject all raise `ConfigError` with a one-line
    message naming ``[table] key``.

    Parameters
    ----------
    cls : type
        The options dataclass to build.
    options : Mapping
        A scenario table: key to TOML value.
    table : str
        The table's name in messages (``"controller"`` gives ``[controller] ...``).

    Returns
    -------
    T
        The options, with every key not given at its default.
    """
    keys = table_keys(cls)
    for key in options:
        if key not in keys:
            raise ConfigError(f"[{table}] unknown key {key!r} (known: {', '.join(sorted(keys))})")
    values: dict[tuple[str, ...], Any] = {}
    for key, value in options.items():
        path = keys[key]
        owner: Any = cls
        default: Any = None
        for name in path:
            f = next(f for f in dataclasses.fields(owner) if f.name == name)
            default = _field_default(f)
            if name != path[-1]:
                owner = type(default)
        values[path] = _coerced(owner, default, key, path[-1], value, table)
    try:
        return _build(cls, values, table, None)
    except ValueError as exc:
        raise ConfigError(f"[{table}] {exc}") from None
