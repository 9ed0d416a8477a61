"""Controller kinds by name (scenario ``[controller] kind``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from slungload.config import from_mapping
from slungload.constraints import Constraint
from slungload.controllers.base import Controller, ControllerBase
from slungload.plant.params import HUMMINGBIRD, PlantParams
from slungload.registry import Registry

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
class ControllerKind:
    """A controller kind built the one way every shipped kind is:
    ``controller(model, control_dt_s, options)``; it is the factory `register_controller` takes.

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

    def options_from_table(self, table: Mapping[str, Any], where: str = "controller") -> Any:
        """The options a scenario table gives.

        Parameters
        ----------
        table : Mapping
            The table's keys and values (without ``kind``).
        where : str
            The table's name in error messages.

        Returns
        -------
        object
            An instance of `options`; bad keys or values raise `ConfigError`.
        """
        return self.parse(table, where) if self.parse is not None else from_mapping(self.options, table, where)

    def build(self, options: Any, context: ControllerContext) -> Controller:
        """The controller of built `options` in `context`.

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

    def __call__(self, table: Mapping[str, Any], context: ControllerContext) -> Controller:
        """The controller a scenario table and `context` describe.

        Parameters
        ----------
        table : Mapping
            The ``[controller]`` table without ``kind``.
        context : ControllerContext
            Nominal model and control period.

        Returns
        -------
        Controller
            The built controller.
        """
        return self.build(self.options_from_table(table), context)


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
