"""Parts built by kind: one registry type for controllers, estimators and trajectories.

A registry maps a kind name (a scenario's ``kind = "..."``) to a factory
``factory(options, context)``; `Registry.make` checks the kind and builds the part, and
every unknown kind is the same one-line `ConfigError` naming the scenario table.
"""

from __future__ import annotations

from typing import Any, Callable, Generic, Mapping, TypeVar

from slungload.errors import ConfigError

__all__ = ["Registry"]

PartT = TypeVar("PartT")
ContextT = TypeVar("ContextT")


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

    def register(self, kind: str, factory: Callable[[Mapping[str, Any], ContextT], PartT]) -> None:
        """Make `kind` buildable (a later registration of the same kind replaces the earlier).

        Parameters
        ----------
        kind : str
            The name a scenario's ``kind = "..."`` uses.
        factory : callable
            ``factory(options, context)`` builds one part.
        """
        self._factories[kind] = factory

    def kinds(self) -> tuple[str, ...]:
        """The registered kinds.

        Returns
        -------
        tuple of str
            The kinds, sorted.
        """
        return tuple(sorted(self._factories))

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
        self.check(kind)
        return self._factories[kind]

    def check(self, kind: str) -> None:
        """Raise `ConfigError` naming ``[table]`` unless `kind` is registered.

        Parameters
        ----------
        kind : str
            The kind to check.
        """
        if kind not in self._factories:
            raise ConfigError(f"[{self.table}] unknown kind {kind!r} (known: {', '.join(self.kinds())})")

    def make(self, kind: str, options: Mapping[str, Any] | None = None, context: ContextT | None = None) -> PartT:
        """Build a part; unknown kinds and options raise `ConfigError`.

        Parameters
        ----------
        kind : str
            A registered kind.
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
