"""Controller kinds by name (scenario ``[controller] kind``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from slungload.constraints import Constraint
from slungload.controllers.base import Controller, ControllerBase
from slungload.errors import ConfigError
from slungload.plant.params import HUMMINGBIRD, PlantParams
from slungload.registry import PartKind, Registry

__all__ = [
    "ControllerContext",
    "ControllerFactory",
    "CONTROLLERS",
    "ControllerKind",
    "register_controller",
    "controller_kinds",
    "check_controller_kind",
    "controller_kind_of",
    "base_options",
    "make_controller",
    "base_from_table",
    "base_options_from_table",
]


@dataclass(frozen=True)
class ControllerContext:
    """What a controller is told when it is built.

    Parameters
    ----------
    model : PlantParams
        The *nominal* model (``[model]``, never the true plant).
    control_dt_s : float
        The control period (s).
    """

    model: PlantParams = HUMMINGBIRD
    control_dt_s: float = 0.02


ControllerFactory = Callable[[Mapping[str, Any], ControllerContext], Controller]
CONTROLLERS: Registry[Controller, ControllerContext] = Registry("controller", ControllerContext)
"""Every controller kind; the functions below are its methods under their public names."""


@dataclass(frozen=True)
class ControllerKind(PartKind[Controller, ControllerContext]):
    """A controller kind built the one way every shipped kind is:
    ``controller(model, control_dt_s, options)``; it is the factory `register_controller` takes
    (`slungload.registry.PartKind`: ``options_from_table``, ``build``, and called as a factory).

    Parameters
    ----------
    controller : type
        The `ControllerBase` subclass.
    options : type
        Its options dataclass.
    parse : callable, optional
        ``parse(table, where)`` builds the options from a scenario table named ``[where]``
        in messages; by default `slungload.config.from_mapping` (nested options take their
        keys flat).
    """

    controller: type[ControllerBase]
    options: type
    parse: Callable[[Mapping[str, Any], str], Any] | None = None
    table: ClassVar[str] = "controller"

    def build(self, options: Any, context: ControllerContext) -> Controller:
        """The controller of built `options`, told ``context.model`` and ``context.control_dt_s``.

        Parameters
        ----------
        options : object
            An instance of `options`.
        context : ControllerContext
            Nominal model and control period.

        Returns
        -------
        Controller
            The built controller.
        """
        return self.controller(context.model, context.control_dt_s, options)


def register_controller(kind: str, factory: ControllerFactory, *, replace: bool = False) -> None:
    """Make `kind` buildable by `make_controller`.

    Parameters
    ----------
    kind : str
        The name a scenario's ``[controller] kind`` gives.
    factory : callable
        ``factory(options, context)`` builds one; a `ControllerKind` also lets an options
        object name its kind (`controller_kind_of`).
    replace : bool
        Replace an earlier registration of `kind`; without it that is a `ValueError`.
    """
    CONTROLLERS.register(kind, factory, replace=replace)


def controller_kinds() -> tuple[str, ...]:
    """The registered controller kinds.

    Returns
    -------
    tuple of str
        Sorted.
    """
    return CONTROLLERS.kinds()


def check_controller_kind(kind: str) -> None:
    """Raise `ConfigError` naming ``[controller]`` unless `kind` is registered.

    Parameters
    ----------
    kind : str
        A controller kind.
    """
    CONTROLLERS.check(kind)


def controller_kind_of(options: Any) -> tuple[str, ControllerKind]:
    """The registered kind whose options `options` are.

    Parameters
    ----------
    options : object
        An options instance, e.g. ``LQROptions()``.

    Returns
    -------
    tuple
        The kind's name and its `ControllerKind`; `ValueError` if no kind takes this type.
    """
    for kind in CONTROLLERS.kinds():
        factory = CONTROLLERS.factory(kind)
        if isinstance(factory, ControllerKind) and type(options) is factory.options:
            return kind, factory
    raise ValueError(f"{type(options).__name__} are not the options of a controller kind")


def base_options(other_than: str, *, none: bool = False) -> Constraint:
    """The constraint of a field holding a base controller's options (an ``Any`` field).

    Parameters
    ----------
    other_than : str
        The kind that may not be its own base.
    none : bool
        Whether None (no base) is allowed.

    Returns
    -------
    Constraint
        The options of a registered kind other than `other_than` (`controller_kind_of`).
    """
    def test(value: Any) -> bool:
        if value is None:
            return none
        try:
            return controller_kind_of(value)[0] != other_than
        except ValueError:
            return False

    nothing = "None or " if none else ""
    return Constraint(f"be {nothing}the options of a controller kind other than {other_than!r}", test)


def base_from_table(table: dict[str, Any], where: str, default: str) -> tuple[str, dict[str, Any]]:
    """Take a controller's base (the part a learner or a residual policy corrects) out of its
    table: ``base = "kind"`` with an optional ``base_options`` table, or a ``base`` table
    (``[where.base]``: ``kind`` and that kind's keys).

    Parameters
    ----------
    table : dict
        The controller's table; ``base`` and ``base_options`` are removed from it.
    where : str
        The table's name in error messages.
    default : str
        The base kind when the table names none.

    Returns
    -------
    tuple of (str, dict)
        The base's kind (not checked against the registry) and its table.
    """
    given_base_options = "base_options" in table
    base = table.pop("base", default)
    base_options = table.pop("base_options", {})
    if isinstance(base, Mapping):
        if given_base_options:
            raise ConfigError(f"[{where}] give the base's options in [{where}.base] or base_options, not both")
        base_options = dict(base)
        base = base_options.pop("kind", default)
    if not isinstance(base, str):
        raise ConfigError(f"[{where}] base must be a controller kind, got {base!r}")
    if not isinstance(base_options, Mapping):
        raise ConfigError(f"[{where}] base_options must be a table, got {base_options!r}")
    return base, dict(base_options)


def base_options_from_table(base: str, table: Mapping[str, Any], where: str) -> Any:
    """The built options of a base of kind `base` from its table (named ``[where.base]``).

    Parameters
    ----------
    base : str
        A registered controller kind.
    table : Mapping
        The base's keys and values.
    where : str
        The controller's table name in error messages.

    Returns
    -------
    object
        The base kind's options; a kind registered with a plain factory has none, and is
        refused with `ConfigError`.
    """
    factory = CONTROLLERS.factory(base)
    if not isinstance(factory, ControllerKind):
        raise ConfigError(f"[{where}] base: kind {base!r} is not built from options (register a ControllerKind)")
    return factory.options_from_table(table, f"{where}.base")


def make_controller(kind: str, options: Mapping[str, Any] | None = None,
                    context: ControllerContext | None = None) -> Controller:
    """Build a controller by kind.

    Parameters
    ----------
    kind : str
        A registered kind.
    options : Mapping, optional
        Its scenario table without ``kind`` (flat keys).
    context : ControllerContext, optional
        Nominal model and control period (default: Hummingbird at 50 Hz).

    Returns
    -------
    Controller
        The built controller; unknown kinds and options raise `ConfigError`.
    """
    return CONTROLLERS.make(kind, options, context)
