"""Chebyshev basis functions of online LSPI (Palunko et al., ICRA 2013, eq. (3)).

Every variable ``xi`` is scaled to ``[-1, 1]`` by ``xi_bar = -1 + 2 (xi - xi_L) / (xi_H - xi_L)``
and clipped there. The Chebyshev polynomials of the first kind, ``T_0 = 1``,
``T_1 = xi``, ``T_{j+1} = 2 xi T_j - T_{j-1}``, give per variable the values up to order
N (state; one N for all variables, or one per variable) or M (action). The state
part ``psi(x)`` is the tensor product over the state variables (``prod_i (N_i + 1)``
entries, ``(N + 1)^d`` for one N, the last variable varying fastest, as in
``numpy.kron``); the action part ``Psi(u)`` has ``M + 1`` entries, and
``phi(x, u) = kron(Psi(u), psi(x))`` has ``n = (M + 1) prod_i (N_i + 1)``.

Everything is batched over a leading axis of agents (``B``): agent ``b`` has its own
scaling bounds but all share the orders. An agent with fewer state variables than the
others is stacked with them by marking the missing variables inactive (`active`): an
inactive variable contributes ``(1, 0, ..., 0)``, so the features that involve it are
exactly zero and that agent's features are the tensor product over its own variables.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "affine_clip",
    "chebyshev_values",
    "tensor_product",
    "ChebyshevBasis",
]


def affine_clip(values: np.ndarray, gain: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Values scaled to ``[-1, 1]``: ``-1 + 2 (values - lo) / (hi - lo)``, clipped.

    np.minimum and np.maximum in place: np.clip's dispatch costs several us a call.

    Parameters
    ----------
    values : numpy.ndarray
        The values (units of ``lo`` and ``hi``).
    gain : numpy.ndarray
        ``2 / (hi - lo)``, broadcast against `values`.
    offset : numpy.ndarray
        ``-1 - gain lo``, broadcast against `values`.

    Returns
    -------
    numpy.ndarray
        The scaled values in ``[-1, 1]`` (a new array).
    """
    out = values * gain
    out += offset
    np.minimum(out, 1.0, out=out)
    np.maximum(out, -1.0, out=out)
    return out


def chebyshev_values(xi: np.ndarray, order: int) -> np.ndarray:
    """Chebyshev polynomials by the three-term recurrence.

    Parameters
    ----------
    xi : numpy.ndarray
        Points in ``[-1, 1]``.
    order : int
        The highest order.

    Returns
    -------
    numpy.ndarray
        ``T_0(xi) .. T_order(xi)`` along a new last axis.
    """
    xi = np.asarray(xi, dtype=float)
    out = np.empty(xi.shape + (order + 1,))
    out[..., 0] = 1.0
    if order >= 1:
        out[..., 1] = xi
    if order >= 2:
        two_xi = xi + xi
        for j in range(1, order):
            np.multiply(two_xi, out[..., j], out=out[..., j + 1])
            out[..., j + 1] -= out[..., j - 1]
    return out


def tensor_product(values: np.ndarray, orders: tuple[int, ...] | None = None) -> np.ndarray:
    """Row-wise Kronecker product over the variables, last variable fastest.

    Parameters
    ----------
    values : numpy.ndarray
        (B, d, K): per agent and variable, K polynomial values.
    orders : tuple of int, optional
        Variable i contributes its first ``orders[i] + 1`` entries (all K if None).

    Returns
    -------
    numpy.ndarray
        (B, prod_i (orders[i] + 1)) products.
    """
    b, d, k = values.shape
    orders = orders or (k - 1,) * d
    out = values[:, 0, : orders[0] + 1]
    for i in range(1, d):
        out = (out[:, :, None] * values[:, i, None, : orders[i] + 1]).reshape(b, -1)
    return out


@dataclass(frozen=True)
class ChebyshevBasis:
    """Scaling bounds and orders of ``phi(x, u) = kron(Psi(u), psi(x))`` for B agents.

    Parameters
    ----------
    state_lo, state_hi : numpy.ndarray
        (B, d) the scaling bounds ``xi_L, xi_H`` of each agent's state variables (their units).
    action_lo, action_hi : numpy.ndarray
        (B,) the action bounds ``[u_lo, u_hi]`` (the action is scaled with them too).
    state_order : int or tuple of int
        N, for every variable or per variable (d ints).
    action_order : int
        M.
    active : numpy.ndarray, optional
        (B, d) bools, the variables each agent uses (all by default; module docstring).
    """

    state_lo: np.ndarray
    state_hi: np.ndarray
    action_lo: np.ndarray
    action_hi: np.ndarray
    state_order: int | tuple[int, ...]
    action_order: int
    active: np.ndarray | None = None
    # Derived from the above by __post_init__ (the affine scalings to [-1, 1], the mask of
    # inactive variables); not arguments, and left out of repr and ==.
    _state_gain: np.ndarray = field(init=False, repr=False, compare=False)
    _state_offset: np.ndarray = field(init=False, repr=False, compare=False)
    _action_gain: np.ndarray = field(init=False, repr=False, compare=False)
    _action_offset: np.ndarray = field(init=False, repr=False, compare=False)
    _mask: np.ndarray | None = field(init=False, repr=False, compare=False)
    _uniform_orders: bool = field(init=False, repr=False, compare=False)

    kind = "chebyshev"

    def __post_init__(self) -> None:
        for name in ("state_lo", "state_hi", "action_lo", "action_hi"):
            value = np.array(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(value)):
                raise ValueError(f"ChebyshevBasis.{name} must be finite, got {value.tolist()}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if self.state_lo.ndim != 2 or self.state_lo.shape != self.state_hi.shape:
            raise ValueError(f"state_lo and state_hi must both have shape (agents, variables), got "
                             f"{self.state_lo.shape} and {self.state_hi.shape}")
        if self.action_lo.shape != (self.agents,) or self.action_hi.shape != (self.agents,):
            raise ValueError(f"action_lo and action_hi must have shape ({self.agents},)")
        if np.any(self.state_hi <= self.state_lo) or np.any(self.action_hi <= self.action_lo):
            raise ValueError("every upper scaling bound must exceed its lower bound")
        orders = self.state_order
        if isinstance(orders, (list, tuple)):
            if len(orders) != self.state_dim:
                raise ValueError(f"ChebyshevBasis.state_order needs {self.state_dim} entries, got {len(orders)}")
            orders = tuple(orders)
            if len(set(orders)) == 1:
                orders = orders[0]
        object.__setattr__(self, "state_order", orders)
        for order in (self.state_orders + (self.action_order,)):
            if isinstance(order, bool) or not isinstance(order, int) or order < 0:
                raise ValueError(f"ChebyshevBasis orders must be integers >= 0, got {order!r}")
        active = np.ones(self.state_lo.shape, dtype=bool) if self.active is None else np.array(self.active, dtype=bool)
        if active.shape != self.state_lo.shape:
            raise ValueError(f"ChebyshevBasis.active must have shape {self.state_lo.shape}, got {active.shape}")
        active.setflags(write=False)
        object.__setattr__(self, "active", active)
        mask = np.ones(self.state_lo.shape + (max(self.state_orders) + 1,))
        mask[~active, 1:] = 0.0
        object.__setattr__(self, "_mask", None if active.all() else mask)
        for prefix, lo, hi in (("_state", self.state_lo, self.state_hi), ("_action", self.action_lo, self.action_hi)):
            gain = 2.0 / (hi - lo)
            object.__setattr__(self, prefix + "_gain", gain)
            object.__setattr__(self, prefix + "_offset", -1.0 - gain * lo)
        object.__setattr__(self, "_uniform_orders", isinstance(self.state_order, int))
        if self.action_order < 1:
            raise ValueError("ChebyshevBasis.action_order must be >= 1 "
                             "(a Q-function constant in u has no greedy action)")

    @property
    def agents(self) -> int:
        """Number of agents B."""
        return self.state_lo.shape[0]

    @property
    def state_dim(self) -> int:
        """Number of state variables d per agent."""
        return self.state_lo.shape[1]

    @property
    def state_orders(self) -> tuple[int, ...]:
        """The order N_i of each state variable."""
        if isinstance(self.state_order, tuple):
            return self.state_order
        return (self.state_order,) * self.state_dim

    @property
    def n_state(self) -> int:
        """Entries of ``psi(x)``: ``prod_i (N_i + 1)``."""
        return int(np.prod([k + 1 for k in self.state_orders]))

    @property
    def n(self) -> int:
        """Entries of ``phi(x, u)``: ``(M + 1) (N + 1)^d``."""
        return (self.action_order + 1) * self.n_state

    def state_features(self, x: np.ndarray) -> np.ndarray:
        """The state features ``psi(x)``.

        Parameters
        ----------
        x : numpy.ndarray
            States (B, d).

        Returns
        -------
        numpy.ndarray
            (B, n_state).
        """
        xi = affine_clip(x, self._state_gain, self._state_offset)
        orders = self.state_orders
        values = chebyshev_values(xi, max(orders))
        if self._mask is not None:
            values *= self._mask
        return tensor_product(values, None if self._uniform_orders else orders)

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

    def unscale_action(self, u_bar: np.ndarray) -> np.ndarray:
        """Inverse of `scale_action` on ``[-1, 1]``.

        Parameters
        ----------
        u_bar : numpy.ndarray
            Scaled actions (B,).

        Returns
        -------
        numpy.ndarray
            Actions (B,) in ``[u_lo, u_hi]``.
        """
        return self.action_lo + 0.5 * (np.asarray(u_bar, dtype=float) + 1.0) * (self.action_hi - self.action_lo)

    def action_features(self, u: np.ndarray) -> np.ndarray:
        """The action features ``Psi(u)``.

        Parameters
        ----------
        u : numpy.ndarray
            Actions (B,).

        Returns
        -------
        numpy.ndarray
            (B, M + 1).
        """
        return chebyshev_values(self.scale_action(u), self.action_order)

    def coefficients(self, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """Chebyshev coefficients of ``u_bar -> Q(x, u)``: ``c_a = psi(x)^T theta_a``.

        Parameters
        ----------
        theta : numpy.ndarray
            Weights (B, n).
        psi : numpy.ndarray
            State features (B, ..., n_state).

        Returns
        -------
        numpy.ndarray
            (B, ..., M + 1).
        """
        theta3 = theta.reshape(self.agents, self.action_order + 1, self.n_state)
        return np.einsum("bas,b...s->b...a", theta3, psi)

    def combine(self, psi: np.ndarray, u_bar: np.ndarray) -> np.ndarray:
        """The features ``kron(Psi(u), psi)``.

        Parameters
        ----------
        psi : numpy.ndarray
            State features (B, ..., n_state).
        u_bar : numpy.ndarray
            Scaled actions (B, ...).

        Returns
        -------
        numpy.ndarray
            (B, ..., n).
        """
        big_psi = chebyshev_values(u_bar, self.action_order)
        return (big_psi[..., :, None] * psi[..., None, :]).reshape(psi.shape[:-1] + (self.n,))

    def features(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The features ``phi(x, u) = kron(Psi(u), psi(x))``.

        Parameters
        ----------
        x : numpy.ndarray
            States (B, d).
        u : numpy.ndarray
            Actions (B,).

        Returns
        -------
        numpy.ndarray
            (B, n).
        """
        psi = self.state_features(x)
        big_psi = self.action_features(u)
        return (big_psi[:, :, None] * psi[:, None, :]).reshape(self.agents, -1)

    def to_dict(self) -> dict:
        """The basis as plain lists and ints, for a saved agent file.

        Returns
        -------
        dict
            Keys as the constructor's.
        """
        assert self.active is not None  # __post_init__ turned None into the all-true mask
        return {"state_lo": self.state_lo.tolist(), "state_hi": self.state_hi.tolist(),
                "action_lo": self.action_lo.tolist(), "action_hi": self.action_hi.tolist(),
                "state_order": list(self.state_orders), "action_order": self.action_order,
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
        return (isinstance(other, ChebyshevBasis) and self.state_order == other.state_order
                and self.action_order == other.action_order
                and self.state_lo.shape == other.state_lo.shape
                and all(np.array_equal(getattr(self, k), getattr(other, k))
                        for k in ("state_lo", "state_hi", "action_lo", "action_hi", "active")))
