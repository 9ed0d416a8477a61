"""`kind = "lspi"`: three online-LSPI agents add a learned acceleration correction to PD.

The paper (Palunko et al., ICRA 2013, Fig. 3) runs one agent per axis whose inputs are
the load's tracking error and the swing angle of that axis and whose output is an
"additional control input to the quadrotor control system". Here that control system
is the base controller (`PDController` by default, any kind with ``base``); the command is::

    a_cmd = base(t, estimate, reference) + (u_x, u_y, u_z),   |u_i| <= max_correction

Agent states: x and y see ``(e_i, swing_i)`` (plus ``(e_dot_i, swing_rate_i)`` with
``use_rates``), z sees ``e_z`` (plus ``e_dot_z``), where ``e = p_ref - p_L`` (m) and
the swing angles are those of docs/conventions.md ("Frames and units", rad), all from the estimate. The three
agents are one stacked batch (B = 3); z's swing variables are inactive basis
variables, so its features are those of its own inputs. Reward per axis, computed from the estimate
after the action was held:

    r = -(c_e e^2 + c_a swing^2 + c_u u^2)     (z: no swing term)

an assumption (the seed's formula did not survive) with the paper's stated intent:
penalise tracking error, swing and action.

Which base the correction has to improve decides whether learning can pay. A base that
feeds the reference acceleration forward (`PDController`'s default) leaves a residual
smaller than the learned Q-function's approximation noise, so there is little for the
agents to correct. The shipped paper scenarios follow the paper's premise instead: only
the load's reference is given and the vehicle's own flight controller is augmented, so
their base does not feed forward (``feedforward = false``) and lags the load by
``a_ref (1 / kp + L / g)``; the correction that would pay there is that missing
feedforward, which the paper's inputs (error and swing, no rates, no reference
acceleration) cannot express. The options ``use_rates``, ``use_reference_acceleration``,
``basis = "quadratic"``, ``exploration = "ou"``, ``window`` and ``exploration_phase_s``
are the extensions tried for it (Lagoudakis and Parr, JMLR 2003; Bradtke, Ydstie and
Barto, ACC 1994). What each measured, online in one flight from scratch and frozen after
learning, with the command that made each number: docs/findings/lspi.md; the paper's
claims as `slungload.studies.reproduce` judges them: docs/findings/reproduce.md.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import casadi as ca
import numpy as np

from slungload.config import from_mapping, table_error, table_keys, unknown_key, warn_legacy
from slungload.constraints import Checked, at_least, between, nonnegative, one_of, positive
from slungload.controllers.base import Controller, ControllerBase, check_estimate
from slungload.controllers.lspi.agent import LSPIAgent, LSPIAgentOptions, decay_from_half_life, discount_from_horizon
from slungload.controllers.lspi.basis import ChebyshevBasis
from slungload.controllers.lspi.compiled import (
    compiled_step_type,
    compiler_available,
    lapack_addresses,
    reference_formula,
)
from slungload.controllers.lspi.quadratic import QuadraticBasis
from slungload.controllers.pd import PDOptions
from slungload.controllers.registry import (
    ControllerKind,
    base_from_table,
    base_options,
    base_options_from_table,
    controller_kind_of,
    controller_kinds,
    register_controller,
)
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant.codegen import bind_buffer, compilation_enabled
from slungload.plant.params import PlantParams
from slungload.reference import Reference

__all__ = [
    "LSPITrackerOptions",
    "tracker_options_from_table",
    "LSPITracker",
]

_PD_KEYS = tuple(table_keys(PDOptions))
_PAPER_GAMMA = 0.9
_DEFAULT_EPS_DECAY = 0.015
_STEPS = ("compiled", "interpreted", "reference")
# What the compiled step returns instead of a command (``native_step.c``).
_NEW_REFERENCE, _REBIND, _REBUILD, _REFUSED, _SOLVE_BACK = 1, 2, 3, 4, 5


@dataclass(frozen=True)
class LSPITrackerOptions(Checked):
    """Options of `LSPITracker` (scenario ``[controller]`` keys of kind "lspi"). SI units.

    Basis: ``basis`` "chebyshev" (the paper: tensor product, ``state_order`` N and
    ``action_order`` M per variable; with ``use_rates`` the rate variables get order
    ``rate_order``, the optional inputs ``extra_order``) or "quadratic" (a quadratic form
    in the inputs and the action, Bradtke, Ydstie and Barto, ACC 1994: `QuadraticBasis`;
    the orders do not apply). Scaling bounds (the inputs are clipped there):
    ``error_scale_m``, ``swing_scale_rad``, ``error_rate_scale_mps``,
    ``swing_rate_scale_radps``, each symmetric ``[-b, b]``. ``use_swing`` false leaves
    the swing (and swing rate) out of the x and y agents' inputs, ``use_error`` false the
    error (and its rate) out of all three (inactive basis variables; the reward keeps
    every term). Optional inputs per axis:
    ``use_reference_acceleration`` (the reference's acceleration, scale
    ``reference_acceleration_scale_mps2``) and ``use_error_integral`` (the running
    integral of the error since the episode began, clipped to
    ``+-error_integral_scale_ms``). Action: ``max_correction_mps2`` (x, y) and
    ``max_correction_z_mps2``, U = ``[-b, b]``. Reward weights ``error_weight`` c_e
    (1/m^2), ``swing_weight`` c_a (1/rad^2), ``action_weight`` c_u (s^4/m^2). The z agent
    alone: ``error_scale_z_m``, ``error_rate_scale_z_mps`` and ``action_weight_z`` (None:
    the shared value).

    Learning. Per control step (the paper's form): ``gamma`` (default 0.9) and
    ``eps_decay`` (default 0.015). Or in seconds, converted with the control step so one
    file means the same learner at any rate: ``horizon_s`` (``gamma = exp(-dt /
    horizon_s)``) and ``exploration_half_life_s`` (eps halves every so many seconds);
    giving both forms of one is an error. ``eps0``, ``eps_min`` (a floor on the
    exploration level), ``exploration`` "uniform" (the paper: one-step uniform kicks) or
    "ou" (an Ornstein-Uhlenbeck perturbation of the greedy action with correlation time
    ``exploration_correlation_s`` and standard deviation ``exploration_std`` times the
    correction bound, scaled by eps; `LSPIAgentOptions`), ``exploration_swing_limit_rad``
    (None: off; an x or y agent whose estimated swing exceeds it does not explore that
    step, so exploration cannot pump the swing past it), ``window`` and
    ``window_iterations`` (LSTD-Q over the last W transitions, `LSPIAgentOptions`),
    ``exploration_phase_s`` (for so many seconds the agents act on a zero correction
    plus exploration while they learn, then on their greedy policy; `LSPIAgentOptions.warmup`),
    ``share_xy`` (the x and y agents pool their statistics into one Q-function: the
    vehicle is symmetric in x and y, so both axes are samples of one problem; twice the
    data, and one axis cannot learn a policy the other's data contradicts),
    ``beta_gamma``, ``solve_every`` (K_theta), ``forgetting``, ``greedy``, ``learning``
    (false: no exploration and no learning; with nothing learned the command is exactly
    the base's).

    Step: ``step`` "compiled" (default: the whole control step, the reference sample and
    the exploration draws included, as one call of a compiled extension,
    `slungload.controllers.lspi.compiled`; the same numbers as "interpreted", to the bit),
    "interpreted" (the per-part SX kernels in CasADi's virtual machine with the NumPy
    statistics update and the LAPACK solve; also what "compiled" runs without a C
    compiler or the Python headers, with a warning, or with ``SLUNGLOAD_COMPILE=0``) or "reference" (the
    readable NumPy path of `LSPIAgent`). Options the compiled step does not express run
    the agent's own step: ``exploration`` "ou", a ``window``, ``exploration_phase_s``,
    ``basis`` "quadratic", ``action_order`` other than 2, ``greedy`` "grid".

    Base: ``base`` the options of the base controller (default ``PDOptions()``); their
    type names its kind (`controller_kind_of`), and the base is built with the tracker's
    model and control step. In a scenario: ``base`` a controller kind (default "pd") with
    its keys in ``base_options``, or a ``[controller.base]`` table with ``kind`` and that
    kind's keys. The `PDOptions` keys at top level are the legacy form (a `FutureWarning`
    once per process): for base "pd" they set the base's options, for another base they
    must keep their defaults (`tracker_options_from_table`).

    Why these defaults (on ``paper_line``, 20 Hz, with PD's default gains):
    N = M = 2 is the lowest order that holds a quadratic Q(x, u), enough for a greedy
    correction affine in the inputs; n = 27 per agent. PD alone leaves a load error of a
    few millimetres and a swing that is almost all the quasi-static lean ``a_ref / g``
    needed to accelerate the load (the error the matching lag ``L a_ref / g``), so the
    scaling bounds (2 cm, 0.03 rad, 5 cm/s, 0.1 rad/s) give those signals most of
    ``[-1, 1]``; larger errors saturate the features (clip). Fixed linear corrections
    that cut the error gave the same error clipped at 0.05 m/s^2, so ``max_correction``
    is 0.05 m/s^2: a bad policy can shift the vehicle by at most ``0.05 / kp`` (about
    1 cm) and an exploration kick (uniform in U, one control step) moves it by under a
    millimetre. Weights: c_e = 1 and c_u = 0.005 price a full correction (1.25e-5) like
    3.5 mm of error, the size of what it can fix; c_a = 0.1 keeps a swing term (the paper
    penalises swing) without letting the irreducible quasi-static lean dominate the
    reward. ``gamma`` 0.9 looks about 10 steps (0.5 s) ahead, a PD time constant.
    ``beta_gamma`` 1e-3 only regularises the first solves. Exploration: LSTD-Q needs
    actions that vary independently of the state to estimate the action terms, so
    ``eps0`` is 1 (all random at first) and ``eps_decay`` 0.015 per step leaves 1 %
    exploration at the 15 s settle time. ``solve_every`` 7 is the paper's K_theta.
    Measured: docs/findings/lspi.md, "What the tracker's defaults rest on".

    The z options exist for a z agent that can remove the height offset a cable-length
    error leaves (the PD base lifts the vehicle by the nominal cable, so the load sits
    ``L_true - L_nominal`` off; removing 0.22 m against kp_z = 9 1/s^2 takes about
    2 m/s^2): the headline study's "lspi-z" (``max_correction_z_mps2`` 2.5,
    ``error_scale_z_m`` 0.4, ``action_weight_z`` 1e-4, ``eps_decay`` 0.005). Its own
    action weight lets the learned correction grow to that size, which the shared
    ``c_u`` prices out. Measured: docs/findings/lspi.md, "The z agent".
    """

    basis: Annotated[str, one_of("chebyshev", "quadratic")] = "chebyshev"
    state_order: Annotated[int, at_least(0)] = 2
    action_order: Annotated[int, at_least(0)] = 2
    use_error: bool = True
    use_swing: bool = True
    use_rates: bool = False
    rate_order: Annotated[int, at_least(0)] = 2
    use_reference_acceleration: bool = False
    use_error_integral: bool = False
    extra_order: Annotated[int, at_least(1)] = 1
    error_scale_m: Annotated[float, positive()] = 0.02
    error_scale_z_m: Annotated[float | None, positive()] = None
    error_rate_scale_z_mps: Annotated[float | None, positive()] = None
    swing_scale_rad: Annotated[float, positive()] = 0.03
    error_rate_scale_mps: Annotated[float, positive()] = 0.05
    swing_rate_scale_radps: Annotated[float, positive()] = 0.1
    reference_acceleration_scale_mps2: Annotated[float, positive()] = 0.1
    error_integral_scale_ms: Annotated[float, positive()] = 0.1
    max_correction_mps2: Annotated[float, positive()] = 0.05
    max_correction_z_mps2: Annotated[float, positive()] = 0.05
    error_weight: Annotated[float, nonnegative()] = 1.0
    swing_weight: Annotated[float, nonnegative()] = 0.1
    action_weight: Annotated[float, nonnegative()] = 0.005
    action_weight_z: Annotated[float | None, nonnegative()] = None
    gamma: Annotated[float | None, between(0.0, 1.0)] = None
    horizon_s: Annotated[float | None, positive()] = None
    beta_gamma: Annotated[float, positive()] = 1e-3
    eps0: Annotated[float, between(0.0, 1.0, low_open=False, high_open=False)] = 1.0
    eps_decay: Annotated[float | None, nonnegative()] = None
    exploration_half_life_s: Annotated[float | None, positive()] = None
    eps_min: Annotated[float, between(0.0, 1.0, low_open=False, high_open=False)] = 0.0
    exploration: Annotated[str, one_of("uniform", "ou")] = "uniform"
    exploration_correlation_s: Annotated[float, positive()] = 0.5
    exploration_std: Annotated[float, positive()] = 0.5
    exploration_swing_limit_rad: Annotated[float | None, positive()] = None
    solve_every: Annotated[int, at_least(1)] = 7
    exploration_phase_s: Annotated[float, nonnegative()] = 0.0
    window: Annotated[int, at_least(0)] = 0
    window_iterations: Annotated[int, at_least(1)] = 1
    share_xy: bool = False
    forgetting: Annotated[float, between(0.0, 1.0, high_open=False)] = 1.0
    greedy: Annotated[str, one_of("exact", "grid")] = "exact"
    learning: bool = True
    step: Annotated[str, one_of(*_STEPS)] = "compiled"
    base: Annotated[Any, base_options("lspi")] = PDOptions()

    def __post_init__(self) -> None:
        super().__post_init__()
        # Relations between fields: one form of each learning rate, and what the agents
        # combine (a window with forgetting).
        for per_step, per_time in (("gamma", "horizon_s"), ("eps_decay", "exploration_half_life_s")):
            if getattr(self, per_step) is not None and getattr(self, per_time) is not None:
                raise ValueError(f"give {per_step} (per step) or {per_time} (seconds), not both")
        self.agent_options(0.05)

    def agent_options(self, control_dt_s: float) -> LSPIAgentOptions:
        """The options every axis agent uses.

        Parameters
        ----------
        control_dt_s : float
            The control step (s) that converts the options given in seconds.

        Returns
        -------
        LSPIAgentOptions
            The agents' per-step options.
        """
        gamma = (self.gamma if self.gamma is not None else
                 _PAPER_GAMMA if self.horizon_s is None else discount_from_horizon(self.horizon_s, control_dt_s))
        eps_decay = (self.eps_decay if self.eps_decay is not None else _DEFAULT_EPS_DECAY
                     if self.exploration_half_life_s is None
                     else decay_from_half_life(self.exploration_half_life_s, control_dt_s))
        correlation = float(np.exp(-control_dt_s / self.exploration_correlation_s))
        return LSPIAgentOptions(gamma=gamma, beta_gamma=self.beta_gamma, eps0=self.eps0, eps_decay=eps_decay,
                          eps_min=self.eps_min, exploration=self.exploration, ou_correlation=correlation,
                          ou_std=self.exploration_std, solve_every=self.solve_every,
                          warmup=round(self.exploration_phase_s / control_dt_s), window=self.window,
                          window_iterations=self.window_iterations, forgetting=self.forgetting, greedy=self.greedy,
                          pool=(0, 1) if self.share_xy else (), fast_path=self.step != "reference")

    @property
    def command_limit_mps2(self) -> float:
        """The controller's bound on each command entry (m/s^2): the base's."""
        return self.base.command_limit_mps2


def tracker_options_from_table(table: Mapping[str, Any], where: str = "controller") -> LSPITrackerOptions:
    """The `LSPITrackerOptions` of a scenario's ``[controller]`` table (kind "lspi").

    The base is ``base`` (a kind, default "pd") with ``base_options``, or a ``base``
    table (``[controller.base]``) with ``kind`` and that kind's keys. The `PDOptions`
    keys may still stand at top level (the legacy form, which warns once per process
    naming ``[controller.base]``): for base "pd" they set its options, for another base
    they must keep their defaults.

    Parameters
    ----------
    table : Mapping
        The table without ``kind``.
    where : str
        The table's name in error messages.

    Returns
    -------
    LSPITrackerOptions
        The options; a bad key or value raises `ConfigError` naming it.
    """
    table = dict(table)
    known = set(table_keys(LSPITrackerOptions)) | {"base_options", *_PD_KEYS}
    for key in table:
        if key not in known:
            raise unknown_key(where, key, known)
    base, base_options = base_from_table(table, where, "pd")
    if base == "lspi":
        raise ConfigError(f"[{where}] base must be another controller kind than 'lspi'")
    if base not in controller_kinds():
        raise ConfigError(f"[{where}] base: unknown controller kind {base!r} (known: {', '.join(controller_kinds())})")
    top_pd = {key: table.pop(key) for key in _PD_KEYS if key in table}
    for key in top_pd:
        warn_legacy(where, key, f"give the base's options in [{where}.base] (kind = \"pd\", {key} = ...)")
    options = from_mapping(LSPITrackerOptions, table, where)
    given = from_mapping(PDOptions, top_pd, where)
    if base == "pd":
        for name in base_options:
            if name in top_pd and getattr(given, name) != getattr(PDOptions, name):
                raise ConfigError(f"[{where}] {name} is given at top level and in [{where}.base]; give it once")
            if name not in _PD_KEYS:
                raise ConfigError(f"[{where}] base_options: unknown key {name!r} of base 'pd' "
                                  f"(known: {', '.join(_PD_KEYS)})")
        base_value = from_mapping(PDOptions, {**top_pd, **base_options}, where)
    else:
        for name in top_pd:
            if getattr(given, name) != getattr(PDOptions, name):
                raise ConfigError(f"[{where}] {name} applies to base 'pd' only; give base '{base}' its options "
                                  f"in [{where}.base]")
        base_value = base_options_from_table(base, base_options, where)
    try:
        return dataclasses.replace(options, base=base_value)
    except ValueError as exc:
        raise table_error(where, exc) from None


class LSPITracker(ControllerBase):
    """A base controller plus three online-LSPI corrections, one per axis (module docstring).

    Learned statistics survive `reset`, so passing the same tracker to several episodes
    keeps learning (or, with ``learning = False``, replays). `forget` starts learning
    from scratch.

    Parameters
    ----------
    model : PlantParams
        The nominal plant (``[model]``: the cable length, and whatever a model-based base
        needs).
    control_dt_s : float
        The control step (s: converts the time-based options, integrates the error), > 0.
    options : LSPITrackerOptions
        The learners' options and the base's (``options.base``).

    Attributes
    ----------
    base : Controller or None
        The base controller; None for a PD base, whose law runs inside the tracker's
        own per-step function.
    agent : LSPIAgent
        The three axis agents.
    """

    name = "lspi"
    learns_across_episodes = True

    def __init__(self, model: PlantParams, control_dt_s: float,
                 options: LSPITrackerOptions = LSPITrackerOptions()) -> None:
        super().__init__(model, control_dt_s, options)
        c = options
        self.base: Controller | None = None
        if type(c.base) is not PDOptions:
            self.base = controller_kind_of(c.base)[1].controller(model, self.control_dt_s, c.base)
        # One stacked batch of three agents. Variables: (e, swing[, e_dot, swing_rate][, a_ref][, int e]);
        # z has no swing, so its swing variables are inactive (zero features).
        names = ["error", "swing"] + (["error_rate", "swing_rate"] if c.use_rates else []) + \
            (["reference_acceleration"] if c.use_reference_acceleration else []) + \
            (["error_integral"] if c.use_error_integral else [])
        self.input_names = tuple(names)
        order_of = {"error": c.state_order, "swing": c.state_order, "error_rate": c.rate_order,
                    "swing_rate": c.rate_order, "reference_acceleration": c.extra_order,
                    "error_integral": c.extra_order}
        scale_of = {"error": c.error_scale_m, "swing": c.swing_scale_rad, "error_rate": c.error_rate_scale_mps,
                    "swing_rate": c.swing_rate_scale_radps,
                    "reference_acceleration": c.reference_acceleration_scale_mps2,
                    "error_integral": c.error_integral_scale_ms}
        scale_z = dict(scale_of)
        if c.error_scale_z_m is not None:
            scale_z["error"] = c.error_scale_z_m
        if c.error_rate_scale_z_mps is not None:
            scale_z["error_rate"] = c.error_rate_scale_z_mps
        hi = np.array([[scale_of[k] for k in names]] * 2 + [[scale_z[k] for k in names]])
        def used(k: str) -> bool:
            return not ((not c.use_swing and k.startswith("swing")) or (not c.use_error and k.startswith("error_")
                                                                          and k != "error_integral") or
                        (not c.use_error and k == "error"))

        mask = np.array([[used(k) for k in names]] * 2 + [[used(k) and not k.startswith("swing") for k in names]])
        u_hi = np.array([c.max_correction_mps2, c.max_correction_mps2, c.max_correction_z_mps2])
        if c.basis == "quadratic":
            basis: ChebyshevBasis | QuadraticBasis = QuadraticBasis(-hi, hi, -u_hi, u_hi, active=mask)
        else:
            basis = ChebyshevBasis(-hi, hi, -u_hi, u_hi, tuple(order_of[k] for k in names), c.action_order,
                                   active=mask)
        self.agent = LSPIAgent(basis, c.agent_options(self.control_dt_s), learning=c.learning)
        self._io = _TrackerIO(self, names)
        self._may_explore = np.ones(3, dtype=bool)
        self._native = self._compile()
        self.reset(np.random.default_rng(0))

    def _compile(self) -> Any:
        """The compiled whole step (`compiled_step_type`'s ``Step``), or None for the options it
        does not cover (the agent has no SX kernel: exploration "ou", a window, an exploration
        phase, the quadratic basis, action order other than 2, grid greedy), for ``step``
        "interpreted" or "reference", and without a C compiler or the Python headers (a warning)."""
        a, c = self.agent, self.options
        if c.step != "compiled" or a.kernel is None:
            return None
        step_type = compiled_step_type(self._io.function, a.kernel.function, a, float(self.command_limit_mps2),
                                       self.base is None, c.exploration_swing_limit_rad,
                                       c.error_integral_scale_ms if c.use_error_integral else None, self.control_dt_s)
        if step_type is None:
            if not compiler_available() and compilation_enabled():
                warnings.warn("no C compiler (or no Python headers) found: the LSPI tracker runs its interpreted "
                              "step (slower, same numbers)", RuntimeWarning, stacklevel=3)
            return None
        return step_type(a, lapack_addresses())

    @property
    def compiled(self) -> bool:
        """Whether `act` runs the compiled whole step (`slungload.controllers.lspi.compiled`)."""
        return self._native is not None

    @property
    def learning(self) -> bool:
        """Whether the agents learn (and explore); set False to replay the learned policy."""
        return self.agent.learning

    @learning.setter
    def learning(self, value: bool) -> None:
        self.agent.learning = bool(value)

    def forget(self) -> None:
        """Drop everything learned (the agents back to their initial statistics)."""
        self.agent.forget()

    def reset(self, rng: np.random.Generator) -> None:
        """New episode; what the agents learned is kept.

        Parameters
        ----------
        rng : numpy.random.Generator
            The agents (and the base) draw from it from now on.
        """
        self.agent.reset(rng)
        if self.base is not None:
            self.base.reset(rng)
        self._u = np.zeros(3)
        self._integral = np.zeros(3)
        self._first = True
        if self._native is not None:
            self._native.reset()

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """`ControllerBase.act`, but the compiled step with the PD base checks the estimate and
        bounds the command inside its one C call, which saves the template's NumPy check and
        bound (measured: docs/findings/design.md, "Speed")."""
        if self._native is not None and self.base is None:
            out = self._native_command(t, estimate, reference)
            return self.bounded(self._interpreted_command(t, estimate, reference)) if out is None else out
        return super().act(t, estimate, reference)

    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """Base command plus the agents' corrections (`ControllerBase.unclipped_command`)."""
        if self._native is not None:
            out = self._native_command(t, estimate, reference)
            if out is not None:
                return out if self.base is None else self.base.act(t, estimate, reference) + out
        return self._interpreted_command(t, estimate, reference)

    def _native_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray | None:
        """The compiled step's correction (with the PD base: its bounded command); None when the
        agent's options changed to ones it does not cover (the caller takes the interpreted step)."""
        out = self._native.step(t, estimate, reference)
        return self._native_status(out, t, estimate, reference) if type(out) is int else out

    def _interpreted_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """`unclipped_command` on the interpreted or reference path (the tracker's own arithmetic in Python)."""
        ref = reference.sample(t)
        k = self._io
        c = self.options
        if c.use_error_integral:
            self._integral += self.control_dt_s * (ref.pos - estimate.load_position_m)
            np.clip(self._integral, -c.error_integral_scale_ms, c.error_integral_scale_ms, out=self._integral)
        np.concatenate((ref.pos, ref.vel, ref.acc, estimate.quad_position_m, estimate.quad_velocity_mps,
                        estimate.load_position_m, estimate.load_velocity_mps, estimate.swing_rad,
                        estimate.swing_rate_radps, self._u, self._integral), out=k.v)
        may_explore = None
        if c.exploration_swing_limit_rad is not None:
            self._may_explore[:2] = np.abs(estimate.swing_rad) <= c.exploration_swing_limit_rad
            may_explore = self._may_explore
        if not np.isfinite(k.v).all():
            self._refuse(t, estimate, reference)
        k.evaluate()
        if self._first:
            reward = None
            self._first = False
        else:
            reward = k.reward
        self._u = self.agent.step(k.x, reward, may_explore)
        return (k.cmd if self.base is None else self.base.act(t, estimate, reference)) + self._u

    def _native_status(self, code: int, t: float, estimate: Estimate, reference: Reference) -> np.ndarray | None:
        """What the compiled step asked for (``native_step.c``: ``SL_*``), then its result: None when the
        agent's options changed to ones it does not cover (the caller takes the interpreted step)."""
        for _ in range(4):
            native = self._native
            if code == _NEW_REFERENCE:
                native.set_reference(reference, *reference_formula(reference))
            elif code == _REBUILD:  # a loaded file brought other options (they are compiled in)
                self._native = self._compile()
                self._carry_over(*native.state())
                if self._native is None:
                    return None
            elif code == _REBIND:  # the agent was given new arrays or a new Generator
                a = self.agent
                a.G, a.z = (np.require(m, float, ("C", "W")) for m in (a.G, a.z))
                if not (a.theta.flags.c_contiguous and a.theta.flags.writeable and a.theta.dtype == float):
                    a.theta = a.theta  # the setter stores a writable C-contiguous float64 copy
                native.bind()
            elif code == _REFUSED:
                self._refuse(t, estimate, reference)
            elif code == _SOLVE_BACK:
                self._reference_solves(native.handed_back())
                return native.finish()
            out = self._native.step(t, estimate, reference)
            if type(out) is not int:
                return out
            code = out
        raise RuntimeError(f"the compiled LSPI step keeps asking for {code}")

    @staticmethod
    def _refuse(t: float, estimate: Estimate, reference: Reference) -> None:
        """Raise `ValueError` naming what a step refused: a value not finite or a wrong size."""
        check_estimate(estimate)  # names the non-finite field
        sample = reference.sample(t)
        if not all(np.isfinite(part).all() for part in (sample.pos, sample.vel, sample.acc)):
            raise ValueError(f"reference at t = {t} is not finite")
        raise ValueError("the estimate's positions and velocities must have 3 values, its swing_rad and "
                         "swing_rate_radps 2, the reference sample's pos, vel and acc 3")

    def _carry_over(self, phi_prev: np.ndarray, u_prev: np.ndarray, integral: np.ndarray) -> None:
        """Continue the episode on the new step: the compiled one, or the interpreted path."""
        if self._native is not None:
            self._native.set_state(phi_prev.reshape(-1), u_prev, integral)
            return
        self._u, self._integral, self._first = u_prev, integral, not self.agent.has_prev
        self.agent.hold_transition(phi_prev)

    def _reference_solves(self, groups: list[int]) -> None:
        """The solve groups the compiled step handed back: `guarded_solve` as `LSPIAgent.solve` runs it."""
        for index in groups:
            self.agent.solve_group(index)

    @property
    def inputs(self) -> np.ndarray:
        """The agents' inputs (3, d) at the last step, one row per axis agent in the order of
        ``input_names`` (SI units as each name says; unscaled, before the basis clips them)."""
        return self._io.x.copy() if self._native is None else self._native.inputs()

    @property
    def correction_mps2(self) -> np.ndarray:
        """The last correction (3,) m/s^2 added to the base's command."""
        return self._u.copy() if self._native is None else self._native.correction()

    def stats(self) -> dict[str, Any]:
        """Learning counters of the agents, and the base's statistics.

        Returns
        -------
        dict
            ``lspi_transitions``, ``lspi_solves`` (batched solves of all three), and so on.
        """
        return {**(self.base.stats() if self.base is not None else {}), **self.agent.stats()}

    def save(self, path: str | Path) -> Path:
        """Write the three agents (one `LSPIAgent` file, ``.npz``).

        Parameters
        ----------
        path : str or Path
            The file to write.

        Returns
        -------
        Path
            `path`.
        """
        return self.agent.save(path)

    def load(self, path: str | Path) -> None:
        """Read agents written by `save`.

        Parameters
        ----------
        path : str or Path
            A file `save` wrote; one with another basis is refused (`ValueError`).
        """
        self.agent.load(path)


class _TrackerIO:
    """The tracker's own per-step arithmetic as one CasADi SX Function on buffers: the PD
    command (zero for another base), the agents' inputs and the rewards, from one vector
    holding the reference sample, the estimate's fields, the previous corrections and the
    error integral (NumPy would need about 20 small calls for it)."""

    SIZE = 31  # ref pos, vel, acc; quad pos, vel; load pos, vel (3 each); swing, swing rate (2 each); u, int e (3)

    def __init__(self, tracker: LSPITracker, names: list[str]) -> None:
        c = tracker.options
        v = ca.SX.sym("v", self.SIZE)
        pos, vel, acc, qp, qv, lp, lv = (v[3 * i: 3 * i + 3] for i in range(7))
        swing, swing_rate, u, integral = v[21:23], v[23:25], v[25:28], v[28:31]
        if tracker.base is None:
            g = c.base
            lift = ca.DM([0.0, 0.0, float(tracker.model.cable_length_m)])
            cmd = (ca.DM([g.kp_xy, g.kp_xy, g.kp_z]) * (pos + lift - qp)
                   + ca.DM([g.kd_xy, g.kd_xy, g.kd_z]) * (vel - qv))
            if g.feedforward:
                cmd += acc
        else:
            cmd = ca.SX.zeros(3)
        err = pos - lp
        err_rate = vel - lv
        zero = ca.SX(0.0)
        rows = []
        for i in range(3):
            value = {"error": err[i], "swing": swing[i] if i < 2 else zero, "error_rate": err_rate[i],
                     "swing_rate": swing_rate[i] if i < 2 else zero, "reference_acceleration": acc[i],
                     "error_integral": integral[i]}
            rows += [value[k] for k in names]
        action_weight = [c.action_weight, c.action_weight,
                         c.action_weight if c.action_weight_z is None else c.action_weight_z]
        reward = [-(c.error_weight * err[i] ** 2 + (c.swing_weight * swing[i] ** 2 if i < 2 else 0.0)
                    + action_weight[i] * u[i] ** 2) for i in range(3)]
        self.function = ca.Function("lspi_tracker_io", [v], [cmd, ca.vertcat(*rows), ca.vertcat(*reward)])
        self.v = np.zeros(self.SIZE)
        self.cmd = np.zeros(3)
        self.x = np.zeros((3, len(names)))
        self.reward = np.zeros(3)
        # The buffer object must outlive its use: it lives as long as this object.
        self._buffer, self.evaluate = bind_buffer(self.function, (self.v,), (self.cmd, self.x.reshape(-1), self.reward))


register_controller("lspi", ControllerKind(LSPITracker, LSPITrackerOptions, tracker_options_from_table))
