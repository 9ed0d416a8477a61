"""Controller kinds by name (scenario ``[controller] kind``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

from slungload.controllers.base import Controller
from slungload.errors import ConfigError
from slungload.plant.params import HUMMINGBIRD, PlantParams


@dataclass(frozen=True)
class ControllerContext:
    """What a controller is told when it is built: the *nominal* model (``[model]``,
    never the true plant) and the control period (s)."""

    model: PlantParams = HUMMINGBIRD
    control_dt_s: float = 0.02


ControllerFactory = Callable[[Mapping[str, Any], ControllerContext], Controller]
_FACTORIES: dict[str, ControllerFactory] = {}


def register_controller(kind: str, factory: ControllerFactory) -> None:
    """Make `kind` buildable by `make_controller`; `factory(options, context)` builds one."""
    _FACTORIES[kind] = factory


def controller_kinds() -> tuple[str, ...]:
    """Registered controller kinds, sorted."""
    return tuple(sorted(_FACTORIES))


def check_controller_kind(kind: str) -> None:
    """Raise `ConfigError` naming ``[controller]`` unless `kind` is registered."""
    if kind not in _FACTORIES:
        raise ConfigError(f"[controller] unknown kind {kind!r} (known: {', '.join(controller_kinds())})")


def make_controller(kind: str, options: Mapping[str, Any] | None = None,
                    context: ControllerContext | None = None) -> Controller:
    """Build a controller by kind; unknown kinds and options raise `ConfigError`."""
    check_controller_kind(kind)
    return _FACTORIES[kind](dict(options or {}), context or ControllerContext())
