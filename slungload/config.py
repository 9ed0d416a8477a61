"""Scenario and study tables to checked dataclasses: keys, legacy keys, schema, one-line errors.

A table's keys are the fields of its dataclass (nested options flat beside the others,
`table_keys`); each value is checked by the dataclass itself against the type and the
constraint its field declares (`slungload.constraints`). Every error is one
`ConfigError` line naming ``[table] key`` and the value; an unknown key adds the closest
known key (difflib). A legacy key (a form still read, with a replacement) warns once per
process with a `FutureWarning` naming the replacement.
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
import warnings
from collections.abc import Callable, Iterable, Mapping
from typing import Annotated, Any, TypeVar

from slungload.constraints import FieldError, OptionsTable, at_least, check_value, constraint_of, declared_fields
from slungload.errors import ConfigError

__all__ = [
    "SCHEMA",
    "check_schema",
    "did_you_mean",
    "from_mapping",
    "table_error",
    "table_keys",
    "to_table",
    "unknown_key",
    "warn_legacy",
]

T = TypeVar("T")

SCHEMA = 1
"""The schema of scenario and study files this version reads and writes (top-level
``schema``, optional; a file of a newer schema is refused)."""


def _where(table: str) -> str:
    return f"[{table}] " if table else ""


def table_error(table: str, exc: ValueError) -> ConfigError:
    """The one-line `ConfigError` of a value a dataclass of table `table` refused.

    Parameters
    ----------
    table : str
        The table's name (``""`` for top-level keys).
    exc : ValueError
        What the dataclass raised: a `FieldError` (one field's type or constraint) is
        said as ``[table] key must ..., got value``; any other (a relation between
        fields) keeps its text after ``[table]``.

    Returns
    -------
    ConfigError
        The error to raise.
    """
    if isinstance(exc, FieldError):
        return ConfigError(f"{_where(table)}{exc.name} must {exc.requirement}, got {exc.value!r}")
    return ConfigError(f"{_where(table)}{exc}")


def unknown_key(table: str, key: str, known: Iterable[str], what: str = "key") -> ConfigError:
    """The one-line error of a key `table` does not take, with the closest known key.

    Parameters
    ----------
    table : str
        The table's name (``""`` for top-level keys, said as "top-level").
    key : str
        The unknown key.
    known : iterable of str
        The keys the table takes.
    what : str
        What the key is, in the message.

    Returns
    -------
    ConfigError
        ``[table] unknown key 'x' (known: ...); did you mean 'y'?`` (no suggestion when
        none is close).
    """
    names = sorted(known)
    where = f"[{table}] unknown {what}" if table else f"unknown top-level {what}"
    return ConfigError(f"{where} {key!r} (known: {', '.join(names)}){did_you_mean(key, names)}")


def did_you_mean(key: str, known: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` with the known name closest to `key` (difflib), or ``""``.

    Parameters
    ----------
    key : str
        An unknown name.
    known : iterable of str
        The names that are known.

    Returns
    -------
    str
        The suffix for a message.
    """
    close = difflib.get_close_matches(str(key), list(known), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


_WARNED: set[tuple[str, str]] = set()


def warn_legacy(table: str, key: str, replacement: str) -> None:
    """Warn, once per process for each table and key, that `key` is a legacy form.

    Parameters
    ----------
    table : str
        The table the key stands in.
    key : str
        The legacy key.
    replacement : str
        What to write instead.
    """
    if (table, key) in _WARNED:
        return
    _WARNED.add((table, key))
    warnings.warn(f"{_where(table)}{key} is a legacy key: {replacement}", FutureWarning, stacklevel=3)


def check_schema(data: Mapping[str, Any]) -> None:
    """Refuse a file whose top-level ``schema`` is not an integer or is newer than `SCHEMA`.

    Parameters
    ----------
    data : mapping
        The file's top-level tables (``schema`` absent means `SCHEMA`).
    """
    if "schema" not in data:
        return
    value = data["schema"]
    try:
        check_value("", "schema", Annotated[int, at_least(1)], value)
    except FieldError as exc:
        raise table_error("", exc) from None
    if value > SCHEMA:
        raise ConfigError(f"schema = {value} is newer than this slungload reads (schema {SCHEMA}); "
                          "upgrade slungload to read this file")


def _nested(hint: Any) -> type | None:
    """The dataclass a field's annotation names (nested options), or None."""
    if typing.get_origin(hint) is Annotated:
        hint = typing.get_args(hint)[0]
    return hint if isinstance(hint, type) and dataclasses.is_dataclass(hint) else None


def _subtable(hint: Any) -> type | None:
    """The dataclass a field given as a sub-table holds (`slungload.constraints.options_table`), or None."""
    constraint = constraint_of(hint)
    return constraint.options if isinstance(constraint, OptionsTable) else None


def _hint_at(cls: type, path: tuple[str, ...]) -> Any:
    for name in path[:-1]:
        cls = typing.cast(type, _nested(declared_fields(cls)[name]))
    return declared_fields(cls)[path[-1]]


def table_keys(cls: type) -> dict[str, tuple[str, ...]]:
    """The keys a table of the dataclass `cls` takes, each with the field path it sets.

    A field whose annotated type is itself a dataclass (nested options, e.g.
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
    for name, hint in declared_fields(cls).items():
        inner = _nested(hint)
        if inner is not None:
            keys.update({key: (name, *path) for key, path in table_keys(inner).items()})
        else:
            keys[name] = (name,)
    return keys


def _field_default(cls: type, name: str) -> Any:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _build(cls: type[T], values: Mapping[tuple[str, ...], Any], base: Any) -> T:
    """`cls` with the values at their paths; nested options start from their defaults in
    `base` (or in `cls`'s field defaults)."""
    kwargs: dict[str, Any] = {}
    nested: dict[str, dict[tuple[str, ...], Any]] = {}
    for path, value in values.items():
        if len(path) == 1:
            kwargs[path[0]] = value
        else:
            nested.setdefault(path[0], {})[path[1:]] = value
    for name, inner in nested.items():
        default = getattr(base, name) if base is not None else _field_default(cls, name)
        kwargs[name] = _build(type(default), inner, default)
    return dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)


def from_mapping(cls: type[T], options: Mapping[str, Any], table: str) -> T:
    """An instance of the dataclass `cls` from `options`, checked against its fields.

    Nested options take their keys flat (`table_keys`) and start from the nesting
    field's default (``MPCOptions.lqr`` keeps its 6 m/s^2 bound unless given); a field
    declared with `slungload.constraints.options_table` takes a sub-table, built here,
    whose errors name ``[table.key] ...``. Unknown
    keys (`unknown_key`), values a field's declared type or constraint refuses and
    relations the dataclass refuses all raise a one-line `ConfigError` naming
    ``[table] key`` (`table_error`).

    Parameters
    ----------
    cls : type
        The options dataclass to build.
    options : Mapping
        A scenario table: key to TOML value.
    table : str
        The table's name in messages (``"controller"`` gives ``[controller] ...``; ``""``
        top-level keys).

    Returns
    -------
    T
        The options, with every key not given at its default.
    """
    keys = table_keys(cls)
    values: dict[tuple[str, ...], Any] = {}
    for key, value in options.items():
        if key not in keys:
            raise unknown_key(table, key, keys)
        inner = _subtable(_hint_at(cls, keys[key]))
        values[keys[key]] = (from_mapping(inner, value, f"{table}.{key}")
                             if inner is not None and isinstance(value, Mapping) else value)
    try:
        return _build(cls, values, None)
    except ValueError as exc:
        raise table_error(table, exc) from None


def to_table(options: Any, kind_of: Callable[[Any], str] | None = None) -> dict[str, Any]:
    """The flat table of a dataclass of options, the inverse of `from_mapping`.

    Parameters
    ----------
    options : dataclass instance
        The options.
    kind_of : callable, optional
        For a field of type ``Any`` that holds another dataclass (a base controller's
        options), the kind that dataclass belongs to: the field becomes a table
        ``{kind = ..., ...}``.

    Returns
    -------
    dict
        Every key `table_keys` gives, at its value (lists for tuples; None left out; a
        sub-table field as the table of its options).
    """
    out: dict[str, Any] = {}
    for name, hint in declared_fields(type(options)).items():
        value = getattr(options, name)
        if _nested(hint) is not None:
            out.update(to_table(value, kind_of))
        elif _subtable(hint) is not None:
            out[name] = to_table(value, kind_of)
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            if kind_of is None:
                raise TypeError(f"{type(options).__name__}.{name} holds options of a kind; give kind_of")
            out[name] = {"kind": kind_of(value), **to_table(value, kind_of)}
        elif isinstance(value, tuple):
            out[name] = list(value)
        elif value is not None:
            out[name] = value
    return out
