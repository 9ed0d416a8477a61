"""Online least-squares policy iteration with epsilon-greedy exploration.

Algorithm 1 of Palunko, Faust, Cruz, Tapia, Fierro (ICRA 2013), which is the online
LSPI of Busoniu, Ernst, De Schutter, Babuska (ADPRL 2010) with Chebyshev features.
The agent knows nothing about quadrotors: it sees a state vector, a reward and picks a
scalar action in ``[u_lo, u_hi]``. The initial policy ``h_0`` (before the first solve)
is the middle of ``[u_lo, u_hi]``, a zero correction for a symmetric action range. B independent
agents are batched as stacked arrays (the tracker runs three, one per axis); a single agent is B = 1.

Statistics (the paper's ``Gamma``, ``Lambda``, ``z``): ``Gamma_0 = beta_Gamma I``,
``Lambda_0 = 0``, ``z_0 = 0``; each transition ``(x_k, u_k, r_{k+1}, x_{k+1})`` adds
``phi_k phi_k^T`` to Gamma, ``phi_k phi(x_{k+1}, h(x_{k+1}))^T`` to Lambda and
``phi_k r_{k+1}`` to z. Only ``G = Gamma - gamma Lambda`` and z enter the solve
``(Gamma - gamma Lambda) theta = z`` (the paper's line 15 with the ``1/(k+1)`` factors
cancelled), so the agent keeps ``G`` itself, updated by the single rank-1 term
``phi_k (phi_k - gamma phi_next)^T``: the same numbers with half the work.

Because Lambda is accumulated with the policy of the moment and never recomputed,
the statistics mix the evaluations of every policy so far. Letting old samples fade
(``forgetting < 1``) with longer evaluation phases (larger K_theta) lets the greedy gain
settle on a double integrator whose Q is exactly representable, where the paper's
schedule keeps it wandering (tests/test_lspi_agent.py; measured: docs/findings/lspi.md,
"The agent's schedule"). The default keeps the paper's algorithm.

Guarded solve (every K_theta transitions, per agent): LU factorisation with partial
pivoting (LAPACK getrf) and its reciprocal condition number (gecon). If the matrix is
singular or ``rcond < rcond_min``, theta comes from the Tikhonov-regularised normal
equations ``(G^T G + mu I) theta = G^T z`` with ``mu = (tikhonov * ||G||_1)^2``, which
exist for any G. If the result is still not finite the previous theta is kept. Both
events are counted (`LSPIAgent.stats`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from scipy.linalg import lapack

from slungload.constraints import Checked, at_least, between, nonnegative, one_of, positive
from slungload.controllers.lspi.basis import ChebyshevBasis
from slungload.controllers.lspi.greedy import exact_maximum, grid_maximum
from slungload.controllers.lspi.kernel import StepKernel
from slungload.controllers.lspi.persistence import Basis, basis_from_dict, read_agent_file, write_agent_file

__all__ = [
    "LSPIAgentOptions",
    "discount_from_horizon",
    "decay_from_half_life",
    "LSPIAgent",
    "guarded_solve",
]

@dataclass(frozen=True)
class LSPIAgentOptions(Checked):
    """Learning parameters of `LSPIAgent`, per control step (dimensionless unless stated).

    Parameters
    ----------
    gamma
        discount factor in (0, 1).
    beta_gamma
        ``Gamma_0 = beta_gamma I``; a small positive value keeps the first
        solves well posed and fades as samples accumulate (sums, not averages).
    eps0, eps_decay, eps_min
        exploration level ``eps_k = max(eps_min, eps0 exp(-eps_decay k))``,
        k the number of transitions learned from so far; ``eps_min`` 0 is the paper's
        schedule, a positive floor keeps exploring (an extension).
    exploration
        "uniform" (the paper: with probability eps_k the action is drawn
        uniformly from U, for one step) or "ou" (an extension: the greedy action plus an
        Ornstein-Uhlenbeck perturbation ``n_{k+1} = a n_k + sqrt(1 - a^2) w_k``,
        ``w_k ~ N(0, (ou_std h)^2)`` with h the half-width of U, scaled by eps_k and clipped
        to U; ``a = ou_correlation``). One-step kicks barely move a vehicle whose loop
        is slower than the control step; a correlated perturbation holds its push long
        enough to change the state, so LSTD-Q sees the action's effect.
    solve_every
        K_theta, transitions between policy improvements.
    warmup
        for the first `warmup` transitions the agent acts on h_0 (the middle of U)
        plus its exploration while it learns and improves as usual; then on its greedy
        policy, and eps_k starts to decay (explore-then-exploit, an extension). LSTD-Q is off-policy, so the data
        of the fixed behaviour evaluate every later policy; 0 (the paper) acts greedily
        from the first improvement on.
    window
        0 is online LSPI (statistics accumulated once, Lambda with the policy of the
        moment). W > 0 keeps the last W transitions and rebuilds Gamma, Lambda and z from
        them at every improvement, Lambda with the CURRENT policy's greedy actions at the
        stored next states: LSTD-Q on a sample window (Lagoudakis and Parr, JMLR 2003,
        section 5), so each policy is evaluated without the bias of past policies'
        actions. ``window_iterations`` evaluate-and-improve passes over the window at each
        improvement (LSPI's inner loop; 1 is one improvement per K_theta steps).
    greedy
        "exact" (derivative roots plus endpoints) or "grid" (`grid_points` evenly
        spaced actions; only for comparison).
    rcond_min, tikhonov
        the guarded solve (module docstring).
    forgetting
        rho in (0, 1]; before each transition is added the statistics are
        scaled by rho (and ``(1 - rho) beta_gamma I`` added, so G never falls below
        ``beta_gamma I``). 1.0 is the paper's algorithm; rho < 1 lets samples of old
        policies fade (an extension; see the module docstring). Not with a window.
    pool
        indices of agents that share one Q-function (an extension): their statistics
        are summed at every improvement and they get the same theta (their basis scaling
        must agree). () keeps every agent on its own, as in the paper.
    fast_path
        run each step's arithmetic as one CasADi SX Function (`kernel`) when
        the basis is Chebyshev with action order 2, the greedy action exact, exploration
        uniform and no window; the NumPy path computes the same numbers (to rounding).
        `LSPITracker` runs its whole step compiled on top of this kernel (its ``step``
        option, `slungload.controllers.lspi.compiled`).
    """

    gamma: Annotated[float, between(0.0, 1.0)] = 0.9
    beta_gamma: Annotated[float, positive()] = 1e-3
    eps0: Annotated[float, between(0.0, 1.0, low_open=False, high_open=False)] = 0.1
    eps_decay: Annotated[float, nonnegative()] = 0.005
    eps_min: Annotated[float, between(0.0, 1.0, low_open=False, high_open=False)] = 0.0
    exploration: Annotated[str, one_of("uniform", "ou")] = "uniform"
    ou_correlation: Annotated[float, between(0.0, 1.0, low_open=False)] = 0.9
    ou_std: Annotated[float, positive()] = 0.5
    solve_every: Annotated[int, at_least(1)] = 7
    warmup: Annotated[int, at_least(0)] = 0
    window: Annotated[int, at_least(0)] = 0
    window_iterations: Annotated[int, at_least(1)] = 1
    greedy: Annotated[str, one_of("exact", "grid")] = "exact"
    grid_points: Annotated[int, at_least(2)] = 1001
    rcond_min: Annotated[float, nonnegative()] = 1e-12
    tikhonov: Annotated[float, positive()] = 1e-6
    forgetting: Annotated[float, between(0.0, 1.0, high_open=False)] = 1.0
    pool: Annotated[tuple[int, ...], at_least(0)] = ()
    fast_path: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()  # a saved file's list pool becomes a tuple here
        if self.window and self.forgetting < 1.0:
            raise ValueError("forgetting and window are alternatives: give forgetting = 1 with a window")
        if len(set(self.pool)) != len(self.pool):
            raise ValueError(f"pool must list distinct agent indices, got {self.pool!r}")


def discount_from_horizon(horizon_s: float, dt_s: float) -> float:
    """Per-step discount ``gamma = exp(-dt_s / horizon_s)`` of a time horizon.

    ``sum_k gamma^k dt = dt / (1 - gamma)`` is about `horizon_s` when dt << horizon, so the
    same horizon weighs the same stretch of future at every control rate.

    Parameters
    ----------
    horizon_s : float
        The horizon (s).
    dt_s : float
        The control step (s).

    Returns
    -------
    float
        ``gamma`` in (0, 1).
    """
    return math.exp(-dt_s / horizon_s)


def decay_from_half_life(half_life_s: float, dt_s: float) -> float:
    """Per-step ``eps_decay = ln 2 dt_s / half_life_s``: eps halves every `half_life_s` seconds.

    Parameters
    ----------
    half_life_s : float
        The exploration's half-life (s).
    dt_s : float
        The control step (s).

    Returns
    -------
    float
        ``eps_decay`` per step.
    """
    return math.log(2.0) * dt_s / half_life_s


class LSPIAgent:
    """B batched online-LSPI agents sharing one basis layout (module docstring).

    Use: `reset(rng)` at the start of each episode, then ``u = step(x, r)`` each control
    step with the new state `x` (B, d) and the reward `r` (B,) earned by the previous
    action (ignored on the first step after `reset`). ``learning=False`` freezes the
    statistics and theta and acts greedily, to replay a learned policy.

    Parameters
    ----------
    basis : ChebyshevBasis or QuadraticBasis
        The features (Chebyshev: the paper); its batch size is B.
    options : LSPIAgentOptions
        The learning parameters.
    learning : bool
        Whether the agents learn and explore.

    Attributes
    ----------
    G, z : numpy.ndarray
        The statistics ``Gamma - gamma Lambda`` (B, n, n) and ``z`` (B, n).
    transitions, solves : int
        Transitions learned from and policy improvements, since `forget`.
    since_solve : int
        Transitions since the last policy improvement; a solve is due when it reaches
        ``solve_every``.
    has_prev : bool
        Whether the SX kernel's (or the compiled tracker step's) pending transition is
        held, so the next step learns from it; `reset` clears it.
    rng : numpy.random.Generator
        The Generator every exploration draw comes from (`reset` sets it).

    The compiled tracker step (`slungload.controllers.lspi.compiled`) reads and writes
    ``G``, ``z``, `theta`, ``rng``, ``transitions``, ``since_solve``, ``solves`` and
    ``has_prev`` by these names.
    """

    def __init__(self, basis: Basis, options: LSPIAgentOptions = LSPIAgentOptions(), *, learning: bool = True) -> None:
        self.basis = basis
        self.options = options
        self.learning = bool(learning)
        b, n = basis.agents, basis.n
        self._a_lo = basis.action_lo
        self._a_hi = basis.action_hi
        self._a_mid = 0.5 * (basis.action_lo + basis.action_hi)
        self._a_half = 0.5 * (basis.action_hi - basis.action_lo)
        self._diff = np.empty((b, n))
        self._u_gain = 2.0 / (basis.action_hi - basis.action_lo)
        self._u_offset = -1.0 - self._u_gain * basis.action_lo
        self._eye = np.eye(n)
        self._outer = np.empty((b, n, n))
        self.rng = np.random.default_rng(0)
        self._kernel = self._make_kernel()
        self._groups = self._solve_groups()
        self.forget()
        self.reset(np.random.default_rng(0))

    def _solve_groups(self) -> list[list[int]]:
        """The agents solved together: the pooled ones as one group, every other on its own."""
        pool = list(self.options.pool)
        b = self.basis.agents
        if any(i >= b for i in pool):
            raise ValueError(f"pool {pool} names an agent beyond the {b} agents")
        for name in ("state_lo", "state_hi", "action_lo", "action_hi", "active"):
            values = getattr(self.basis, name)
            if any(not np.array_equal(values[pool[0]], values[i]) for i in pool[1:]):
                raise ValueError(f"pooled agents {pool} must share the basis scaling ({name} differs)")
        return ([pool] if pool else []) + [[i] for i in range(b) if i not in pool]

    @property
    def solve_groups(self) -> tuple[tuple[int, ...], ...]:
        """The agents solved together: the pooled ones (``pool``) as one group, every other on its own."""
        return tuple(tuple(group) for group in self._groups)

    @property
    def kernel(self) -> StepKernel | None:
        """The SX Function that runs a step's arithmetic (`LSPIAgentOptions.fast_path`), or None
        when the options need the NumPy path."""
        return self._kernel

    def _make_kernel(self) -> StepKernel | None:
        c, basis = self.options, self.basis
        if not (c.fast_path and c.greedy == "exact" and c.exploration == "uniform" and c.window == 0 and c.warmup == 0
                and isinstance(basis, ChebyshevBasis) and basis.action_order == 2):
            return None
        return StepKernel(basis, c.gamma)

    # -- lifecycle ------------------------------------------------------------------
    def forget(self) -> None:
        """Drop everything learned: statistics back to ``Gamma_0``, theta to zero, window emptied."""
        b, n = self.basis.agents, self.basis.n
        self.G = np.broadcast_to(self.options.beta_gamma * self._eye, (b, n, n)).copy()
        self.z = np.zeros((b, n))
        self.theta = np.zeros((b, n))
        self.transitions = 0
        self.solves = 0
        self.regularised_solves = 0
        self.kept_theta = 0
        self.since_solve = 0
        w = self.options.window
        self._window_phi = np.zeros((b, w, n))
        self._window_reward = np.zeros((b, w))
        self._window_psi_next = np.zeros((b, w, self.basis.n_state))

    @property
    def _diag(self) -> np.ndarray:
        """A writable view of G's diagonals (B, n); G may be replaced, so it is taken on use."""
        return np.einsum("bii->bi", self.G)

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode: forget the pending transition.

        What was learned (statistics, window, theta, the exploration schedule) is kept;
        the OU perturbation restarts at zero.

        Parameters
        ----------
        rng : numpy.random.Generator
            Every draw from now on comes from it.
        """
        self.rng = rng
        self._prev_phi: np.ndarray | None = None
        self.has_prev = False
        self._noise = np.zeros(self.basis.agents)

    def hold_transition(self, phi: np.ndarray) -> None:
        """Take `phi` as the features of the pending transition's state and action, where the
        agent's own step keeps them: the compiled tracker step keeps them itself and hands them
        over here when the interpreted path takes over. Held only while `has_prev` is True.

        Parameters
        ----------
        phi : numpy.ndarray
            Features (B, n) of the last state and the action taken there.
        """
        if self._kernel is not None:
            self._kernel.phi_prev[...] = phi
        self._prev_phi = phi if self.has_prev else None

    def _epsilon_at(self, transitions: int) -> float:
        c = self.options
        # The decay starts when the warm-up ends (at once without one).
        return max(c.eps_min, c.eps0 * math.exp(-c.eps_decay * max(0, transitions - c.warmup)))

    @property
    def epsilon(self) -> float:
        """Current exploration level (probability for "uniform", noise scale for "ou"; 0 when not learning)."""
        if not self.learning:
            return 0.0
        return self._epsilon_at(self.transitions)

    # -- the policy ------------------------------------------------------------------
    def greedy_from_features(self, psi: np.ndarray) -> np.ndarray:
        """The greedy actions of state features, as `greedy` computes them.

        Parameters
        ----------
        psi : numpy.ndarray
            State features (B, ..., n_state), ``basis.state_features(x)``.

        Returns
        -------
        numpy.ndarray
            Actions (B, ...) in ``[u_lo, u_hi]``; the middle of U before the first solve.
        """
        if self.solves == 0:  # h_0, before any policy improvement: the middle of U
            return np.broadcast_to(self._a_mid.reshape((-1,) + (1,) * (psi.ndim - 2)), psi.shape[:-1]).copy()
        if psi.ndim == 2 and isinstance(self.basis, ChebyshevBasis):
            coeffs = np.matmul(self._theta3, psi[:, :, None])[:, :, 0]  # the per-step case, without einsum's overhead
        else:
            coeffs = self.basis.coefficients(self._theta, psi)
        flat = coeffs.reshape(-1, coeffs.shape[-1])
        u_bar = exact_maximum(flat) if self.options.greedy == "exact" else grid_maximum(flat, self.options.grid_points)
        u_bar = u_bar.reshape(coeffs.shape[:-1])
        extra = (slice(None),) + (None,) * (psi.ndim - 2)
        u = self._a_lo[extra] + (u_bar + 1.0) * self._a_half[extra]
        return np.minimum(u, self._a_hi[extra], out=u)  # rounding must not leave U

    @property
    def theta(self) -> np.ndarray:
        """The Q-function weights (B, n)."""
        return self._theta

    @theta.setter
    def theta(self, value: np.ndarray) -> None:
        self._theta = np.array(value, dtype=float).reshape(self.basis.agents, self.basis.n)
        if isinstance(self.basis, ChebyshevBasis):
            self._theta3 = self._theta.reshape(self.basis.agents, self.basis.action_order + 1, -1)

    def greedy(self, x: np.ndarray) -> np.ndarray:
        """The greedy actions ``argmax_u phi(x, u)^T theta``.

        Parameters
        ----------
        x : numpy.ndarray
            States (B, d).

        Returns
        -------
        numpy.ndarray
            Actions (B,) in ``[u_lo, u_hi]``.
        """
        return self.greedy_from_features(self.basis.state_features(np.asarray(x, dtype=float)))

    def q_values(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The Q-values ``phi(x, u)^T theta``.

        Parameters
        ----------
        x : numpy.ndarray
            States (B, d).
        u : numpy.ndarray
            Actions (B,).

        Returns
        -------
        numpy.ndarray
            Q-values (B,).
        """
        return np.einsum("bn,bn->b", self.basis.features(x, u), self.theta)

    def action_features(self, psi: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The features ``phi(x, u)`` of state features and actions already in U (not clipped).

        Parameters
        ----------
        psi : numpy.ndarray
            State features (B, ..., n_state), ``basis.state_features(x)``.
        u : numpy.ndarray
            Actions (B, ...) in ``[u_lo, u_hi]``.

        Returns
        -------
        numpy.ndarray
            Features (B, ..., n).
        """
        extra = (slice(None),) + (None,) * (psi.ndim - 2)
        return self.basis.combine(psi, u * self._u_gain[extra] + self._u_offset[extra])

    # -- one control step ------------------------------------------------------------
    def step(self, x: np.ndarray, reward: np.ndarray | None, may_explore: np.ndarray | None = None) -> np.ndarray:
        """Learn from the transition into `x` (when learning), then act.

        Random draws per step: "uniform": ``random(B)`` for the exploration decision,
        then ``uniform(u_lo, u_hi)`` only when some agent explores; "ou":
        ``standard_normal(B)``.

        Parameters
        ----------
        x : numpy.ndarray
            The state reached (B, d).
        reward : numpy.ndarray or None
            The reward of the previous action (B,); ignored on the first step.
        may_explore : numpy.ndarray, optional
            (B,) bools, the agents allowed to explore this step (all if None).

        Returns
        -------
        numpy.ndarray
            The actions (B,).
        """
        if self._kernel is not None:
            return self._step_kernel(x, reward, may_explore)
        psi = self.basis.state_features(np.asarray(x, dtype=float))
        u = self.greedy_from_features(psi)
        if not self.learning:
            return u
        phi_next = None
        if self._prev_phi is not None:
            reward = np.asarray(reward, dtype=float)
            if self.options.window:
                self._remember(self._prev_phi, reward, psi)
            else:
                phi_next = self.action_features(psi, u)
                self.update(self._prev_phi, phi_next, reward)
            if self.since_solve == 0:  # the policy just improved: act on the new theta
                u = self.greedy_from_features(psi)
                phi_next = None
        acting = self._a_mid.copy() if self.transitions < self.options.warmup else u
        taken = self._explore(acting, may_explore)
        self._prev_phi = self.action_features(psi, taken) if phi_next is None or taken is not u else phi_next
        return taken

    def _explore(self, u: np.ndarray, may_explore: np.ndarray | None) -> np.ndarray:
        """The action taken: `u` itself, or an exploratory one (`LSPIAgentOptions.exploration`)."""
        eps = self.epsilon
        b = self.basis.agents
        if self.options.exploration == "ou":
            a = self.options.ou_correlation
            self._noise *= a
            self._noise += math.sqrt(1.0 - a * a) * self.options.ou_std * self._a_half * self.rng.standard_normal(b)
            push = eps * self._noise
            if may_explore is not None:
                push = np.where(may_explore, push, 0.0)
            return np.clip(u + push, self._a_lo, self._a_hi)
        explore = self.rng.random(b) < eps
        if may_explore is not None:
            explore &= may_explore
        if explore.any():
            return np.where(explore, self.rng.uniform(self._a_lo, self._a_hi), u)
        return u

    def _step_kernel(self, x: np.ndarray, reward: np.ndarray | None, may_explore: np.ndarray | None) -> np.ndarray:
        """`step` with the arithmetic in the SX kernel (same draws, same numbers)."""
        k = self._kernel
        assert k is not None
        k.x[...] = x
        k.theta[...] = self._theta
        k.improved[0] = 1.0 if self.solves else 0.0
        learn = self.learning and self.has_prev
        if self.learning:
            # The exploration probability after this step's transition is counted, as in the NumPy path.
            explore = self.rng.random(self.basis.agents) < self._epsilon_at(self.transitions + int(learn))
            if may_explore is not None:
                explore &= may_explore
            k.explore[...] = explore
            if explore.any():
                k.u_explore[...] = self.rng.uniform(self._a_lo, self._a_hi)
        else:
            k.explore[...] = 0.0
        k.evaluate()
        if learn:
            self.accumulate(k.phi_prev, k.diff, np.asarray(reward, dtype=float))
            if self.since_solve == 0:  # the policy just improved: act on the new theta
                k.theta[...] = self._theta
                k.improved[0] = 1.0
                k.evaluate()
        u = k.u.copy()
        if self.learning:
            k.phi_prev[...] = k.phi_taken
            self.has_prev = True
        return u

    def update(self, phi: np.ndarray, phi_next: np.ndarray, reward: np.ndarray) -> None:
        """Add one transition per agent to the statistics; solve every K_theta transitions.

        Parameters
        ----------
        phi : numpy.ndarray
            Features (B, n) of the state and action taken.
        phi_next : numpy.ndarray
            Features (B, n) of the next state and the current policy's action there.
        reward : numpy.ndarray
            Rewards (B,).
        """
        diff = self._diff
        np.multiply(phi_next, -self.options.gamma, out=diff)
        diff += phi
        self.accumulate(phi, diff, reward)

    def accumulate(self, phi: np.ndarray, diff: np.ndarray, reward: np.ndarray) -> None:
        """Add one transition per agent given ``diff = phi - gamma phi_next``: ``G += phi diff^T``,
        ``z += phi r`` (after forgetting); count it and solve when due (as `update` does).

        Parameters
        ----------
        phi : numpy.ndarray
            Features (B, n) of the state and action taken.
        diff : numpy.ndarray
            ``phi - gamma phi_next`` (B, n).
        reward : numpy.ndarray
            Rewards (B,).
        """
        rho = self.options.forgetting
        if rho < 1.0:
            self.G *= rho
            diagonal = self._diag
            diagonal += (1.0 - rho) * self.options.beta_gamma
            self.z *= rho
        np.multiply(phi[:, :, None], diff[:, None, :], out=self._outer)
        self.G += self._outer
        self.z += phi * reward[:, None]
        self._count_and_solve()

    def _remember(self, phi: np.ndarray, reward: np.ndarray, psi_next: np.ndarray) -> None:
        """Store one transition per agent in the window (the oldest drops out); solve when due."""
        slot = self.transitions % self.options.window
        self._window_phi[:, slot] = phi
        self._window_reward[:, slot] = reward
        self._window_psi_next[:, slot] = psi_next
        self._count_and_solve()

    def _count_and_solve(self) -> None:
        self.transitions += 1
        self.since_solve += 1
        if self.since_solve >= self.options.solve_every:
            self.solve()

    def _rebuild_from_window(self) -> None:
        """``G = beta I + Phi^T (Phi - gamma Phi'_pi)``, ``z = Phi^T r`` over the stored
        transitions, ``Phi'_pi`` with the current policy's greedy actions at the next states."""
        k = min(self.transitions, self.options.window)
        phi = self._window_phi[:, :k]
        psi_next = self._window_psi_next[:, :k]
        phi_next = self.action_features(psi_next, self.greedy_from_features(psi_next))
        self.G = np.matmul(phi.transpose(0, 2, 1), phi - self.options.gamma * phi_next)
        diagonal = self._diag
        diagonal += self.options.beta_gamma
        self.z = np.einsum("bwn,bw->bn", phi, self._window_reward[:, :k])

    def solve(self) -> None:
        """Policy improvement: ``theta = (Gamma - gamma Lambda)^{-1} z``, guarded per agent
        (with a window: Gamma, Lambda and z rebuilt first, `window_iterations` times)."""
        self.since_solve = 0
        for _ in range(self.options.window_iterations if self.options.window else 1):
            if self.options.window:
                self._rebuild_from_window()
            self.solves += 1
            for group in self._groups:
                self._solve_group(group)

    def solve_group(self, index: int) -> None:
        """`guarded_solve` of one solve group into theta, as `solve` runs it for each group
        (without counting a solve); the compiled tracker step hands back the groups it could
        not solve on the guarded solve's first branch.

        Parameters
        ----------
        index : int
            The group's index in `solve_groups`.
        """
        self._solve_group(self._groups[index])

    def _solve_group(self, group: list[int]) -> None:
        """`guarded_solve` of one solve group (pooled agents: their summed statistics) into theta."""
        matrix, rhs = (self.G[group[0]], self.z[group[0]]) if len(group) == 1 else \
            (self.G[group].sum(axis=0), self.z[group].sum(axis=0))
        theta, regularised = guarded_solve(matrix, rhs, self.options.rcond_min, self.options.tikhonov)
        self.regularised_solves += int(regularised)
        if np.isfinite(theta).all():
            self._theta[group] = theta
        else:
            self.kept_theta += 1

    def stats(self) -> dict[str, Any]:
        """The learning counters.

        Returns
        -------
        dict
            ``lspi_transitions``, ``lspi_solves``, ``lspi_regularised_solves``, ``lspi_kept_theta``.
        """
        return {"lspi_transitions": self.transitions, "lspi_solves": self.solves,
                "lspi_regularised_solves": self.regularised_solves, "lspi_kept_theta": self.kept_theta}

    # -- files ---------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write theta, the statistics and the full options to an ``.npz`` file
        (`slungload.controllers.lspi.persistence`).

        Parameters
        ----------
        path : str or Path
            The file to write.

        Returns
        -------
        Path
            `path`.
        """
        window = {"window_phi": self._window_phi, "window_reward": self._window_reward,
                  "window_psi_next": self._window_psi_next} if self.options.window else {}
        return write_agent_file(path, self.basis.to_dict(), dataclasses.asdict(self.options), self.transitions,
                                self.solves, {"theta": self.theta, "G": self.G, "z": self.z, **window})

    def load(self, path: str | Path) -> None:
        """Read a file written by `save` into this agent.

        Parameters
        ----------
        path : str or Path
            A file `save` wrote; another format, version or basis raises `ValueError`.
        """
        header, arrays = read_agent_file(path)
        basis = basis_from_dict(header["basis"])
        if not basis.same_as(self.basis):
            raise ValueError(f"{path}: saved basis {header['basis']} does not match this agent's "
                             f"{self.basis.to_dict()}")
        options = LSPIAgentOptions(**header["config"])
        if options != self.options:
            # The kernel bakes gamma in, and the window's size follows the options.
            self.options = options
            self._kernel = self._make_kernel()
            self._groups = self._solve_groups()
            self.forget()
        self.theta = arrays["theta"]
        self.G = arrays["G"].copy()
        self.z = arrays["z"].copy()
        if options.window:
            self._window_phi = arrays["window_phi"].copy()
            self._window_reward = arrays["window_reward"].copy()
            self._window_psi_next = arrays["window_psi_next"].copy()
        self.transitions = int(header["transitions"])
        self.solves = int(header["solves"])
        self.since_solve = 0

    @classmethod
    def from_file(cls, path: str | Path, *, learning: bool = False) -> LSPIAgent:
        """A new agent with the basis, options and theta saved in `path`.

        Parameters
        ----------
        path : str or Path
            A file `save` wrote.
        learning : bool
            Whether the new agent goes on learning.

        Returns
        -------
        LSPIAgent
            The agent.
        """
        header, _ = read_agent_file(path)
        agent = cls(basis_from_dict(header["basis"]), LSPIAgentOptions(**header["config"]), learning=learning)
        agent.load(path)
        return agent


def guarded_solve(matrix: np.ndarray, rhs: np.ndarray, rcond_min: float, tikhonov: float) -> tuple[np.ndarray, bool]:
    """Solve ``matrix theta = rhs``, guarded.

    LU with a condition estimate; when singular or ``rcond < rcond_min`` the
    Tikhonov-regularised normal equations (module docstring) are solved instead.

    Parameters
    ----------
    matrix : numpy.ndarray
        (n, n).
    rhs : numpy.ndarray
        (n,).
    rcond_min : float
        The smallest reciprocal condition number accepted.
    tikhonov : float
        The regularisation's relative size.

    Returns
    -------
    tuple
        ``theta`` (n,) and whether the regularised equations were solved.
    """
    # Non-finite entries need no check of their own: they give a NaN norm, hence a
    # failed condition test, and the fallback below then returns NaN.
    anorm = float(lapack.dlange("1", matrix))  # type: ignore[call-arg]  # scipy-stubs give it 1 parameter of its 2
    lu, piv, info = lapack.dgetrf(matrix)
    if info == 0:
        rcond, cinfo = lapack.dgecon(lu, anorm, norm="1")
        if cinfo == 0 and rcond >= rcond_min:
            theta, sinfo = lapack.dgetrs(lu, piv, rhs)
            if sinfo == 0:
                return theta, False
    mu = (tikhonov * anorm) ** 2
    normal = matrix.T @ matrix + mu * np.eye(matrix.shape[0])
    with np.errstate(all="ignore"):
        try:
            theta = np.linalg.lstsq(normal, matrix.T @ rhs, rcond=None)[0]
        except np.linalg.LinAlgError:  # e.g. NaN entries: the caller keeps its theta
            theta = np.full(matrix.shape[0], np.nan)
    return theta, True
