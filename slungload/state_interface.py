"""The state interface controllers and estimators share: `reset`, `state_names`, `get_state`, `set_state`.

`reset(rng)` starts an episode, `rng` the `numpy.random.Generator` every draw of the
episode comes from (`slungload.closed_loop.episode_seeds` gives each part its own).

One convention for both (docs/conventions.md, "The part skeleton"): ``state_names`` is
a tuple naming the entries of the internal state as a vector of numbers, ``()`` for a
part whose output depends on its inputs alone, and None (the default) when the state is
not declared or is not a fixed vector (a learner's statistics, a solver's warm start).
It may be a class attribute or a property (a filter's state size follows its filters).
"""

from __future__ import annotations

import abc

import numpy as np

__all__ = ["DeclaredState"]


class DeclaredState:
    """`reset` (abstract), and `state_names`, `get_state`, `set_state` with the defaults of
    the module docstring.

    A part with a state vector sets `state_names` and overrides `get_state` and
    `set_state`; a part without state sets ``state_names = ()`` and keeps the defaults.
    """

    name: str = "part"
    _PART = "part"  # what the messages call it: "controller", "estimator"

    @property
    def state_names(self) -> tuple[str, ...] | None:
        """Names of the internal state as a vector of numbers, read and written by
        `get_state` and `set_state`; ``()`` for no state; None (the default) when it is not
        declared. A python-control form of the part (`slungload.interop`) exists only when
        it is not None. A part overrides it by a class attribute or a property."""
        return None

    @abc.abstractmethod
    def reset(self, rng: np.random.Generator) -> None:
        """Start a new episode: forget what the previous one left; the next step is its first.

        Parameters
        ----------
        rng : numpy.random.Generator
            Every random draw of the episode comes from it.
        """

    def get_state(self) -> np.ndarray:
        """The internal state, one float per entry of `state_names`.

        Returns
        -------
        numpy.ndarray
            ``(len(state_names),)``; empty for a part without state.

        Raises
        ------
        NotImplementedError
            When `state_names` is None (the state is not a declared vector).
        """
        if self.state_names != ():
            raise self._undeclared_state()
        return np.zeros(0)

    def set_state(self, state: np.ndarray) -> None:
        """Replace the internal state by `state`, laid out as `get_state` returns it.

        Parameters
        ----------
        state : numpy.ndarray
            ``(len(state_names),)``.

        Raises
        ------
        NotImplementedError
            When `state_names` is None (the state is not a declared vector).
        ValueError
            When `state` has another number of entries.
        """
        if self.state_names != ():
            raise self._undeclared_state()
        if np.size(state) != 0:
            raise ValueError(f"{self._part_label()} has no state, got {np.size(state)} numbers")

    def _part_label(self) -> str:
        return f"{self._PART} {self.name!r}"

    def _undeclared_state(self) -> NotImplementedError:
        return NotImplementedError(f"{self._part_label()} ({type(self).__name__}) does not declare its internal "
                                   "state as a vector (state_names is None)")
