"""Parts built by kind: one registry type for controllers, estimators and trajectories.

A registry maps a kind name (a scenario's ``kind = "..."``) to a factory
``factory(options, context)``; `Registry.make` checks the kind and builds the part, and
every unknown kind is the same one-line `ConfigError` naming the scenario table. A kind
is registered once (a second registration is an error unless it says ``replace=True``)
or for one ``with`` block (`Registry.registered`), and may have aliases: other names that
build the same part (estimator ``"none"`` for ``"finite-difference"``).
"""

from __future__ import annotations

import abc
import contextlib
from collections.abc import Callable, Iterator, Mapping
from typing import Any, ClassVar, Generic, TypeVar

from slungload.config import from_mapping
from slungload.errors import ConfigError

__all__ = ["PartKind", "Registry"]

PartT = TypeVar("PartT")
ContextT = TypeVar("ContextT")


class PartKind(abc.ABC, Generic[PartT, ContextT]):
    """A kind of part built from an options dataclass: the factory every shipped controller
    and estimator registers (`slungload.controllers.ControllerKind`,
    `slungload.estimation.EstimatorKind`, each a frozen dataclass naming its part type).

    A subclass has the attributes ``options`` (the options dataclass) and ``parse`` (None,
    or ``parse(table, where)`` building the options from a scenario table named
    ``[where]`` in messages), the class attribute ``table`` (the scenario table's name), and
    builds its part in `build`. Called as a factory, ``kind(table, context)``, it is
    ``build(options_from_table(table), context)``.
    """

    options: type
    parse: Callable[[Mapping[str, Any], str], Any] | None
    table: ClassVar[str]

    def options_from_table(self, table: Mapping[str, Any], where: str | None = None) -> Any:
        """The options a scenario table gives.

        Parameters
        ----------
        table : Mapping
            The table's keys and values (without ``kind``).
        where : str, optional
            The table's name in error messages (default: the kind's ``table``).

        Returns
        -------
        object
            An instance of `options`; bad keys or values raise `ConfigError`. By default
            `slungload.config.from_mapping` builds it (nested options take their keys flat).
        """
        where = self.table if where is None else where
        return self.parse(table, where) if self.parse is not None else from_mapping(self.options, table, where)

    @abc.abstractmethod
    def build(self, options: Any, context: ContextT) -> PartT:
        """The part of built `options` in `context`.

        Parameters
        ----------
        options : object
            An instance of `options`.
        context : object
            What the part is told when it is built (nominal model, control period, ...).

        Returns
        -------
        object
            The built part.
        """

    def __call__(self, table: Mapping[str, Any], context: ContextT) -> PartT:
        """The part a scenario table and `context` describe.

        Parameters
        ----------
        table : Mapping
            The scenario table without ``kind``.
        context : object
            What the part is told when it is built.

        Returns
        -------
        object
            The built part.
        """
        return self.build(self.options_from_table(table), context)


class Registry(Generic[PartT, ContextT]):
    """Factories of one kind of part, by name.

    Parameters
    ----------
    table : str
        The scenario table whose ``kind`` names a part here (``"controller"``), used in
        error messages as ``[table]``.
    default_context : callable
        Builds the context `make` passes when it is given none.
    """

    def __init__(self, table: str, default_context: Callable[[], ContextT]) -> None:
        self.table = table
        self._default_context = default_context
        self._factories: dict[str, Callable[[Mapping[str, Any], ContextT], PartT]] = {}
        self._aliases: dict[str, str] = {}

    def register(self, kind: str, factory: Callable[[Mapping[str, Any], ContextT], PartT], *,
                 replace: bool = False, aliases: tuple[str, ...] = ()) -> None:
        """Make `kind` buildable, and each of `aliases` another name for it.

        Parameters
        ----------
        kind : str
            The name a scenario's ``kind = "..."`` uses.
        factory : callable
            ``factory(options, context)`` builds one part.
        replace : bool
            Replace an earlier registration of `kind` (or of a name given in `aliases`);
            without it a name already registered is a `ValueError`.
        aliases : tuple of str
            Other names that build the same part.

        Raises
        ------
        ValueError
            When a name is registered already and `replace` is false.
        """
        names = (kind, *aliases)
        taken = [name for name in names if name in self._factories or name in self._aliases]
        if taken and not replace:
            raise ValueError(f"{self.table} kind {taken[0]!r} is registered already (pass replace=True to replace it)")
        for name in names:
            self._factories.pop(name, None)
            self._aliases.pop(name, None)
        self._factories[kind] = factory
        self._aliases.update(dict.fromkeys(aliases, kind))

    @contextlib.contextmanager
    def registered(self, kind: str, factory: Callable[[Mapping[str, Any], ContextT], PartT], *,
                   replace: bool = False, aliases: tuple[str, ...] = ()) -> Iterator[None]:
        """`register` for the duration of a ``with`` block, then what those names built before.

        The registry is one per process, so a kind registered for some calls (a test's
        controller that kills its process, say) is otherwise there for every later caller,
        and for every study or table that lists the registry's kinds. Processes forked
        inside the block (a study's worker pool) inherit the kind.

        Parameters
        ----------
        kind, factory, replace, aliases
            As `register`.

        Yields
        ------
        None
            Inside the block `kind` (and `aliases`) build with `factory`; on leaving it,
            also by an exception, each of those names builds what it built before the block,
            or nothing.

        Raises
        ------
        ValueError
            When a name is registered already and `replace` is false (nothing changes).
        """
        names = (kind, *aliases)
        before = [(name, self._factories.get(name), self._aliases.get(name)) for name in names]
        self.register(kind, factory, replace=replace, aliases=aliases)
        try:
            yield
        finally:
            for name, old_factory, old_alias in before:
                self._factories.pop(name, None)
                self._aliases.pop(name, None)
                if old_factory is not None:
                    self._factories[name] = old_factory
                if old_alias is not None:
                    self._aliases[name] = old_alias

    def kinds(self) -> tuple[str, ...]:
        """The registered kinds, without their aliases.

        Returns
        -------
        tuple of str
            The kinds, sorted.
        """
        return tuple(sorted(self._factories))

    def aliases(self) -> dict[str, str]:
        """The aliases and the kind each names.

        Returns
        -------
        dict
            Alias to kind.
        """
        return dict(self._aliases)

    def canonical(self, kind: str) -> str:
        """The kind `kind` names: itself, or the kind an alias stands for.

        Parameters
        ----------
        kind : str
            A registered kind or alias (`ConfigError` if it is neither).

        Returns
        -------
        str
            The registered kind.
        """
        self.check(kind)
        return self._aliases.get(kind, kind)

    def factory(self, kind: str) -> Callable[[Mapping[str, Any], ContextT], PartT]:
        """The factory registered for a kind.

        Parameters
        ----------
        kind : str
            A registered kind (`ConfigError` if it is not).

        Returns
        -------
        callable
            ``factory(options, context)``.
        """
        return self._factories[self.canonical(kind)]

    def check(self, kind: str) -> None:
        """Raise `ConfigError` naming ``[table]`` unless `kind` is registered.

        Parameters
        ----------
        kind : str
            The kind to check.
        """
        if not isinstance(kind, str) or (kind not in self._factories and kind not in self._aliases):
            aliases = f"; aliases: {', '.join(sorted(self._aliases))}" if self._aliases else ""
            raise ConfigError(f"[{self.table}] unknown kind {kind!r} (known: {', '.join(self.kinds())}{aliases})")

    def build(self, kind: str, options: Any, context: ContextT | None = None) -> PartT:
        """Build a part from options already resolved (`Scenario` holds them so).

        Parameters
        ----------
        kind : str
            A registered kind or alias.
        options : object
            For a `PartKind`, an instance of its options dataclass; for a plain factory,
            its table (a mapping).
        context : object, optional
            What the factory needs beyond the options (default: the registry's default context).

        Returns
        -------
        object
            The part.
        """
        factory = self.factory(kind)
        context = self._default_context() if context is None else context
        if isinstance(factory, PartKind):
            return factory.build(options, context)
        return factory(dict(options), context)

    def make(self, kind: str, options: Mapping[str, Any] | None = None, context: ContextT | None = None) -> PartT:
        """Build a part; unknown kinds and options raise `ConfigError`.

        Parameters
        ----------
        kind : str
            A registered kind or alias.
        options : mapping, optional
            The part's options (the scenario table without ``kind``).
        context : object, optional
            What the factory needs beyond the options (default: the registry's default context).

        Returns
        -------
        object
            The part.
        """
        return self.factory(kind)(dict(options or {}), self._default_context() if context is None else context)
