"""Estimator kinds by name (scenario ``[estimator] kind``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from slungload.estimation.base import Estimator, EstimatorBase
from slungload.plant.params import HUMMINGBIRD, PlantParams
from slungload.plant.sensors import SensorNoise
from slungload.registry import PartKind, Registry

__all__ = [
    "EstimatorContext",
    "EstimatorFactory",
    "ESTIMATORS",
    "EstimatorKind",
    "register_estimator",
    "estimator_kinds",
    "check_estimator_kind",
    "make_estimator",
]


@dataclass(frozen=True)
class EstimatorContext:
    """What an estimator is told when it is built.

    Parameters
    ----------
    model : PlantParams
        The nominal model (``[model]``).
    control_dt_s : float
        The control period (s).
    noise : SensorNoise
        The sensor noise settings it may tune itself from.
    """

    model: PlantParams = HUMMINGBIRD
    control_dt_s: float = 0.02
    noise: SensorNoise = field(default_factory=SensorNoise)


EstimatorFactory = Callable[[Mapping[str, Any], EstimatorContext], Estimator]
ESTIMATORS: Registry[Estimator, EstimatorContext] = Registry("estimator", EstimatorContext)
"""Every estimator kind; the functions below are its methods under their public names."""


@dataclass(frozen=True)
class EstimatorKind(PartKind[Estimator, EstimatorContext]):
    """An estimator kind built the one way every shipped kind is:
    ``estimator(model, control_dt_s, noise, options)``; it is the factory `register_estimator`
    takes (`slungload.registry.PartKind`: ``options_from_table``, ``build``, and called as a
    factory).

    Parameters
    ----------
    estimator : type
        The `EstimatorBase` subclass.
    options : type
        Its options dataclass.
    parse : callable, optional
        ``parse(table, where)`` builds the options from a scenario table named ``[where]``
        in messages; by default `slungload.config.from_mapping`.
    sensors : callable, optional
        ``sensors(options, noise)`` raises `ValueError` when the options ask for what
        the sensors do not give (kind "ekf": the cable without a load-position sensor);
        see `check_sensors`.
    """

    estimator: type[EstimatorBase]
    options: type
    parse: Callable[[Mapping[str, Any], str], Any] | None = None
    sensors: Callable[[Any, SensorNoise], None] | None = None
    table: ClassVar[str] = "estimator"

    def check_sensors(self, options: Any, noise: SensorNoise) -> None:
        """Refuse options that ask for what the sensors do not give (`ValueError`), so that
        a scenario fails when it is resolved, not in its first step.

        Parameters
        ----------
        options : object
            An instance of `options`.
        noise : SensorNoise
            The sensors (``[noise]``).
        """
        if self.sensors is not None:
            self.sensors(options, noise)

    def build(self, options: Any, context: EstimatorContext) -> Estimator:
        """The estimator of built `options`, told the context's model, control period and noise.

        Parameters
        ----------
        options : object
            An instance of `options`.
        context : EstimatorContext
            Nominal model, control period and sensor noise.

        Returns
        -------
        Estimator
            The built estimator.
        """
        return self.estimator(context.model, context.control_dt_s, context.noise, options)


def register_estimator(kind: str, factory: EstimatorFactory, *, replace: bool = False,
                       aliases: tuple[str, ...] = ()) -> None:
    """Make `kind` buildable by `make_estimator`.

    Parameters
    ----------
    kind : str
        The name a scenario's ``[estimator] kind`` gives.
    factory : callable
        ``factory(options, context)`` builds one.
    replace : bool
        Replace an earlier registration of `kind`; without it that is a `ValueError`.
    aliases : tuple of str
        Other names for `kind` (``"none"`` for ``"finite-difference"``).
    """
    ESTIMATORS.register(kind, factory, replace=replace, aliases=aliases)


def estimator_kinds() -> tuple[str, ...]:
    """The registered estimator kinds, without their aliases (`ESTIMATORS.aliases`).

    Returns
    -------
    tuple of str
        Sorted.
    """
    return ESTIMATORS.kinds()


def check_estimator_kind(kind: str) -> None:
    """Raise `ConfigError` naming ``[estimator]`` unless `kind` is registered.

    Parameters
    ----------
    kind : str
        An estimator kind.
    """
    ESTIMATORS.check(kind)


def make_estimator(kind: str, options: Mapping[str, Any] | None = None,
                   context: EstimatorContext | None = None) -> Estimator:
    """Build an estimator by kind.

    Parameters
    ----------
    kind : str
        A registered kind or alias.
    options : Mapping, optional
        Its scenario table without ``kind`` (flat keys).
    context : EstimatorContext, optional
        Nominal model, control period and sensor noise.

    Returns
    -------
    Estimator
        The built estimator; unknown kinds and options raise `ConfigError`.
    """
    return ESTIMATORS.make(kind, options, context)
