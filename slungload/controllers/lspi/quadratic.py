"""Quadratic Q-function basis: ``Q(x, u)`` a quadratic form in the scaled inputs and action.

Bradtke, Ydstie and Barto, "Adaptive linear quadratic control using policy iteration"
(ACC 1994), represent the Q-function of a linear-quadratic problem exactly as a quadratic
form in ``(x, u)``; its greedy policy is linear in x. Here every input ``x_i`` and the
action are scaled to ``[-1, 1]`` and clipped (as `ChebyshevBasis` does) and

    psi(x) = (1, x_1 .. x_d, x_i x_j for i <= j)              ns = 1 + d + d (d + 1) / 2
    phi(x, u) = (psi(x), u_bar (1, x_1 .. x_d), T_2(u_bar))    n = ns + d + 2

``T_2(u_bar) = 2 u_bar^2 - 1`` (rather than ``u_bar^2``) makes the three action blocks the
Chebyshev coefficients ``c_0 = theta_0 . psi``, ``c_1 = theta_1 . (1, x)``, ``c_2 = theta_2``
that `greedy.exact_maximum` maximises: for ``c_2 < 0`` the greedy action is
``-c_1 / (4 c_2)``, affine in the scaled inputs, clipped to the action bounds. For d = 4
this is n = 21 parameters per agent, against 108 for the tensor Chebyshev basis with
orders (2, 2, 1, 1) and M = 2.

Inactive variables (`active`) are set to 0, so every feature that involves them vanishes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from slungload.controllers.lspi.basis import affine_clip

__all__ = [
    "QuadraticBasis",
]


@dataclass(frozen=True)
class QuadraticBasis:
    """Scaling bounds of the quadratic basis for B agents (module docstring).

    The action order is 2 (`action_order`).

    Parameters
    ----------
    state_lo, state_hi : numpy.ndarray
        (B, d) scaling bounds of the inputs (their units).
    action_lo, action_hi : numpy.ndarray
        (B,) action bounds.
    active : numpy.ndarray, optional
        (B, d) bools, the inputs each agent uses (all by default).
    """

    state_lo: np.ndarray
    state_hi: np.ndarray
    action_lo: np.ndarray
    action_hi: np.ndarray
    active: np.ndarray | None = None
    # Derived from the above by __post_init__ (the affine scalings to [-1, 1], inactive
    # inputs scaled to 0; the index pairs of the products); not arguments, and left out of
    # repr and ==.
    _state_gain: np.ndarray = field(init=False, repr=False, compare=False)
    _state_offset: np.ndarray = field(init=False, repr=False, compare=False)
    _action_gain: np.ndarray = field(init=False, repr=False, compare=False)
    _action_offset: np.ndarray = field(init=False, repr=False, compare=False)
    _pairs: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    action_order = 2
    kind = "quadratic"

    def __post_init__(self) -> None:
        for name in ("state_lo", "state_hi", "action_lo", "action_hi"):
            value = np.array(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(value)):
                raise ValueError(f"QuadraticBasis.{name} must be finite, got {value.tolist()}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if self.state_lo.ndim != 2 or self.state_lo.shape != self.state_hi.shape:
            raise ValueError("state_lo and state_hi must both have shape (agents, variables)")
        if self.action_lo.shape != (self.agents,) or self.action_hi.shape != (self.agents,):
            raise ValueError(f"action_lo and action_hi must have shape ({self.agents},)")
        if np.any(self.state_hi <= self.state_lo) or np.any(self.action_hi <= self.action_lo):
            raise ValueError("every upper scaling bound must exceed its lower bound")
        active = np.ones(self.state_lo.shape, dtype=bool) if self.active is None else np.array(self.active, dtype=bool)
        if active.shape != self.state_lo.shape:
            raise ValueError(f"QuadraticBasis.active must have shape {self.state_lo.shape}, got {active.shape}")
        active.setflags(write=False)
        object.__setattr__(self, "active", active)
        gain = 2.0 / (self.state_hi - self.state_lo)
        object.__setattr__(self, "_state_gain", np.where(active, gain, 0.0))
        object.__setattr__(self, "_state_offset", np.where(active, -1.0 - gain * self.state_lo, 0.0))
        a_gain = 2.0 / (self.action_hi - self.action_lo)
        object.__setattr__(self, "_action_gain", a_gain)
        object.__setattr__(self, "_action_offset", -1.0 - a_gain * self.action_lo)
        rows, cols = np.triu_indices(self.state_dim)
        object.__setattr__(self, "_pairs", (rows, cols))

    @property
    def agents(self) -> int:
        """Number of agents B."""
        return self.state_lo.shape[0]

    @property
    def state_dim(self) -> int:
        """Number of inputs d per agent."""
        return self.state_lo.shape[1]

    @property
    def n_state(self) -> int:
        """Entries of ``psi(x)``: ``1 + d + d (d + 1) / 2``."""
        d = self.state_dim
        return 1 + d + d * (d + 1) // 2

    @property
    def n(self) -> int:
        """Entries of ``phi(x, u)``: ``n_state + d + 2``."""
        return self.n_state + self.state_dim + 2

    def state_features(self, x: np.ndarray) -> np.ndarray:
        """The state features ``psi(x)`` (scaled, clipped, inactive inputs 0).

        Parameters
        ----------
        x : numpy.ndarray
            Inputs (B, ..., d).

        Returns
        -------
        numpy.ndarray
            (B, ..., n_state).
        """
        x = np.asarray(x, dtype=float)
        extra = (slice(None),) + (None,) * (x.ndim - 2) + (slice(None),)
        xi = affine_clip(x, self._state_gain[extra], self._state_offset[extra])
        rows, cols = self._pairs
        ones = np.ones(xi.shape[:-1] + (1,))
        return np.concatenate((ones, xi, xi[..., rows] * xi[..., cols]), axis=-1)

    def scale_action(self, u: np.ndarray) -> np.ndarray:
        """Actions scaled to ``[-1, 1]`` and clipped.

        Parameters
        ----------
        u : numpy.ndarray
            Actions (B,).

        Returns
        -------
        numpy.ndarray
            (B,) in ``[-1, 1]``.
        """
        return affine_clip(u, self._action_gain, self._action_offset)

    def coefficients(self, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """Chebyshev coefficients of ``u_bar -> Q(x, u)``.

        Parameters
        ----------
        theta : numpy.ndarray
            Weights (B, n).
        psi : numpy.ndarray
            State features (B, ..., n_state).

        Returns
        -------
        numpy.ndarray
            (B, ..., 3).
        """
        ns, d = self.n_state, self.state_dim
        extra = (slice(None),) + (None,) * (psi.ndim - 2) + (slice(None),)
        c0 = np.sum(theta[:, :ns][extra] * psi, axis=-1)
        c1 = np.sum(theta[:, ns: ns + d + 1][extra] * psi[..., : d + 1], axis=-1)
        c2 = np.broadcast_to(theta[:, -1][extra[:-1]], c0.shape)
        return np.stack((c0, c1, c2), axis=-1)

    def combine(self, psi: np.ndarray, u_bar: np.ndarray) -> np.ndarray:
        """The features ``phi`` from ``psi`` and scaled actions.

        Parameters
        ----------
        psi : numpy.ndarray
            State features (B, ..., n_state).
        u_bar : numpy.ndarray
            Scaled actions (B, ...) in ``[-1, 1]``.

        Returns
        -------
        numpy.ndarray
            (B, ..., n).
        """
        d = self.state_dim
        u_bar = np.asarray(u_bar, dtype=float)[..., None]
        return np.concatenate((psi, u_bar * psi[..., : d + 1], 2.0 * u_bar * u_bar - 1.0), axis=-1)

    def features(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The features ``phi(x, u)``.

        Parameters
        ----------
        x : numpy.ndarray
            Inputs (B, d).
        u : numpy.ndarray
            Actions (B,).

        Returns
        -------
        numpy.ndarray
            (B, n).
        """
        return self.combine(self.state_features(x), self.scale_action(np.asarray(u, dtype=float)))

    def to_dict(self) -> dict:
        """The basis as plain lists, for a saved agent file.

        Returns
        -------
        dict
            ``kind`` and the constructor's keys.
        """
        assert self.active is not None  # __post_init__ turned None into the all-true mask
        return {"kind": self.kind, "state_lo": self.state_lo.tolist(), "state_hi": self.state_hi.tolist(),
                "action_lo": self.action_lo.tolist(), "action_hi": self.action_hi.tolist(),
                "active": self.active.tolist()}

    def same_as(self, other: object) -> bool:
        """Whether both bases give the same features for every input.

        Parameters
        ----------
        other : object
            Another basis.

        Returns
        -------
        bool
            True when they do.
        """
        return (isinstance(other, QuadraticBasis) and self.state_lo.shape == other.state_lo.shape
                and all(np.array_equal(getattr(self, k), getattr(other, k))
                        for k in ("state_lo", "state_hi", "action_lo", "action_hi", "active")))
