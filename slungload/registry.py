"""Parts built by kind: one registry type for controllers, estimators and trajectories.

A registry maps a kind name (a scenario's ``kind = "..."``) to a factory
``factory(options, context)``; `Registry.make` checks the kind and builds the part, and
every unknown kind is the same one-line `ConfigError` naming the scenario table. A kind
is registered once (a second registration is an error unless it says ``replace=True``),
and may have aliases: other names that build the same part (estimator ``"none"`` for
``"finite-difference"``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Generic, TypeVar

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
        if kind not in self._factories and kind not in self._aliases:
            aliases = f"; aliases: {', '.join(sorted(self._aliases))}" if self._aliases else ""
            raise ConfigError(f"[{self.table}] unknown kind {kind!r} (known: {', '.join(self.kinds())}{aliases})")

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
