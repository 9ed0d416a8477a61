"""Field constraints declared once, on the dataclass, and the one check that reads them.

Every options or parameters dataclass declares each field's type and constraint in its
annotation, ``kp_xy: Annotated[float, positive()] = 4.0``, and derives from `Checked`,
whose ``__post_init__`` checks every field against its annotation: the type (read from the
annotation, never from the default), then the constraint. A check that relates two fields
stays in the class's own ``__post_init__``, after ``super().__post_init__()``.

Types: ``bool`` (true or false), ``int`` (an integer, not a bool), ``float`` (a finite
real number, stored as float), ``str``, ``tuple[float, float, float]`` (a list of that many numbers,
stored as a tuple), ``tuple[float, ...]`` / ``tuple[int, ...]`` / ``tuple[str, ...]`` (a list of any length),
``X | None`` (None, or an ``X``), a dataclass type (an instance of it) and ``Any`` (only
the constraint is checked). The constraint of a list applies to every entry.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = [
    "Constraint",
    "Checked",
    "FieldError",
    "OptionsTable",
    "at_least",
    "between",
    "check_value",
    "constraint_of",
    "declared_fields",
    "nonnegative",
    "one_of",
    "options_table",
    "positive",
    "requirement_of_type",
    "within",
]


@dataclass(frozen=True)
class Constraint:
    """A declared constraint: what a value must satisfy, and how a message says it.

    Parameters
    ----------
    requirement : str
        The words after "must" in a message: ``"be positive"``, ``"lie in (0, 1]"``.
    test : callable
        ``test(value) -> bool`` for a value already of the field's type.
    """

    requirement: str
    test: Callable[[Any], bool]


@dataclass(frozen=True)
class OptionsTable(Constraint):
    """The constraint of an ``Any`` field holding options of one dataclass that a table
    gives as a sub-table of its own (``observation = {preview = true}``), not flat beside
    the table's other keys (`options_table`).

    Parameters
    ----------
    options : type
        The dataclass the sub-table builds.
    """

    options: type = object


def options_table(cls: type) -> OptionsTable:
    """The field holds a `cls` instance, given in a table as a sub-table of `cls`'s keys
    (`slungload.config.from_mapping` builds it, `slungload.config.to_table` writes it)."""
    return OptionsTable(f"be a table of {cls.__name__} keys", lambda v: isinstance(v, cls), cls)


def _number_text(x: float) -> str:
    return f"{x:g}"


def positive() -> Constraint:
    """``> 0``."""
    return Constraint("be positive", lambda v: v > 0)


def nonnegative() -> Constraint:
    """``>= 0``."""
    return Constraint("be >= 0", lambda v: v >= 0)


def at_least(low: int) -> Constraint:
    """An integer ``>= low``."""
    return Constraint(f"be an integer >= {low}", lambda v: v >= low)


def between(low: float, high: float, *, low_open: bool = True, high_open: bool = True) -> Constraint:
    """Within ``(low, high)``; ``low_open`` / ``high_open`` False includes that end."""
    left, right = "(" if low_open else "[", ")" if high_open else "]"

    def test(v: float) -> bool:
        above = v > low if low_open else v >= low
        below = v < high if high_open else v <= high
        return above and below

    return Constraint(f"lie in {left}{_number_text(low)}, {_number_text(high)}{right}", test)


def within(limit: float, unit: str) -> Constraint:
    """``|v| < limit``, the limit in `unit`."""
    return Constraint(f"be within +-{_number_text(limit)} {unit}", lambda v: abs(v) < limit)


def one_of(*choices: str) -> Constraint:
    """One of the given strings."""
    return Constraint(f"be one of {', '.join(choices)}", lambda v: v in choices)


class FieldError(ValueError):
    """A field's value that breaks its declared type or constraint (one line).

    Parameters
    ----------
    owner : str
        The dataclass's name.
    name : str
        The field.
    value : object
        The value as given.
    requirement : str
        The words after "must".
    """

    def __init__(self, owner: str, name: str, value: Any, requirement: str) -> None:
        super().__init__(f"{owner}.{name} must {requirement}, got {value!r}")
        self.owner, self.name, self.value, self.requirement = owner, name, value, requirement


def _split_optional(hint: Any) -> tuple[Any, bool]:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0], True
    return hint, False


def _split_annotated(hint: Any) -> tuple[Any, Constraint | None]:
    if typing.get_origin(hint) is typing.Annotated:
        base, *extras = typing.get_args(hint)
        found = [e for e in extras if isinstance(e, Constraint)]
        return base, (found[0] if found else None)
    return hint, None


def requirement_of_type(hint: Any) -> str:
    """The words after "must" for a value not of type `hint` (``"be a finite number"``).

    Parameters
    ----------
    hint : type
        A field's type, without its constraint.

    Returns
    -------
    str
        The requirement.
    """
    hint, _ = _split_optional(hint)
    if hint is bool:
        return "be true or false"
    if hint is int:
        return "be an integer"
    if hint is float:
        return "be a finite number"
    if hint is str:
        return "be a string"
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        noun = {int: "integers", str: "strings"}.get(args[0] if args else float, "numbers")
        if len(args) == 2 and args[1] is Ellipsis:
            return f"be a list of {noun}"
        return f"be a list of {len(args)} {noun}"
    if isinstance(hint, type):
        return f"be {hint.__name__}"
    return f"be {hint}"


_NOT = object()


def _of_type(hint: Any, value: Any) -> Any:
    """`value` as type `hint` (int to float, list to tuple), or `_NOT`."""
    if hint is Any:
        return value
    if hint is bool:
        return value if isinstance(value, bool) else _NOT
    if hint is int:
        return int(value) if isinstance(value, numbers.Integral) and not isinstance(value, bool) else _NOT
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
            return _NOT
        return float(value)
    if hint is str:
        return value if isinstance(value, str) else _NOT
    if typing.get_origin(hint) is tuple:
        if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
            return _NOT
        items = list(value)
        args = typing.get_args(hint)
        entry = args[0] if args else float
        if not (len(args) == 2 and args[1] is Ellipsis) and len(items) != len(args):
            return _NOT
        converted = tuple(_of_type(entry, v) for v in items)
        return _NOT if any(v is _NOT for v in converted) else converted
    if isinstance(hint, type):
        return value if isinstance(value, hint) else _NOT
    return value


def check_value(owner: str, name: str, hint: Any, value: Any) -> Any:
    """`value` checked against a field's annotation `hint` (type, then constraint).

    Parameters
    ----------
    owner, name : str
        The dataclass and the field, for the message.
    hint : type
        The field's annotation, e.g. ``Annotated[float | None, positive()]``.
    value : object
        The value given.

    Returns
    -------
    object
        The value as the type stores it (an int given for a float is a float, a list a
        tuple); `FieldError` when it breaks the type or the constraint.
    """
    base, constraint = _split_annotated(hint)
    inner, optional = _split_optional(base)
    if value is None and optional:
        return None
    converted = _of_type(inner, value)
    if converted is _NOT:
        wanted = requirement_of_type(inner)
        if typing.get_origin(inner) is tuple and wanted.endswith(" numbers") and _of_type(
                tuple[Any, ...], value) is not _NOT and (len(list(value)) == len(typing.get_args(inner))
                                                      or typing.get_args(inner)[-1] is Ellipsis):
            wanted = wanted[:-len("numbers")] + "finite numbers"  # the length is right, an entry is not
        # A constraint that names the type too ("be an integer >= 0") says the whole requirement.
        if constraint is not None and constraint.requirement.startswith(wanted):
            wanted = constraint.requirement
        raise FieldError(owner, name, value, wanted)
    if constraint is not None:
        entries = converted if typing.get_origin(inner) is tuple else (converted,)
        if not all(constraint.test(v) for v in entries):
            raise FieldError(owner, name, value, constraint.requirement)
    return converted


_HINTS: dict[type, dict[str, Any]] = {}


def declared_fields(cls: type) -> dict[str, Any]:
    """Every init field of the dataclass `cls` with its annotation (constraints kept).

    Parameters
    ----------
    cls : type
        A dataclass.

    Returns
    -------
    dict of str to type
        Field name to annotation, in field order.
    """
    if cls not in _HINTS:
        hints = typing.get_type_hints(cls, include_extras=True)
        _HINTS[cls] = {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init}
    return _HINTS[cls]


def constraint_of(hint: Any) -> Constraint | None:
    """The constraint an annotation declares, or None.

    Parameters
    ----------
    hint : type
        A field's annotation.

    Returns
    -------
    Constraint or None
        What ``Annotated[..., constraint]`` carries.
    """
    return _split_annotated(hint)[1]


class Checked:
    """Base of a dataclass whose fields are checked against their annotations on
    construction (module docstring); a subclass with a relation between fields checks it
    after ``super().__post_init__()``."""

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name, hint in declared_fields(type(self)).items():
            value = getattr(self, name)
            checked = check_value(owner, name, hint, value)
            if checked is not value:
                object.__setattr__(self, name, checked)
