"""`kind = "lspi"`: three online-LSPI agents add a learned acceleration correction to PD.

The paper (Faust et al., ICRA 2013, Fig. 3) runs one agent per axis whose inputs are
the load's tracking error and the swing angle of that axis and whose output is an
"additional control input to the quadrotor control system". Here that control system
is `PDController`; the command is

    a_cmd = PD(t, estimate, reference) + (u_x, u_y, u_z),   |u_i| <= max_correction

Agent states: x and y see ``(e_i, swing_i)`` (plus ``(e_dot_i, swing_rate_i)`` with
``use_rates``), z sees ``e_z`` (plus ``e_dot_z``), where ``e = p_ref - p_L`` (m) and
the swing angles are those of DESIGN.md section 2 (rad), all from the estimate. The three
agents are one stacked batch (B = 3); z's swing variables are inactive basis
variables, so its features are those of its own inputs. Reward per axis, computed from the estimate after the action was held:

    r = -(c_e e^2 + c_a swing^2 + c_u u^2)     (z: no swing term)

an assumption (the seed's formula did not survive) with the paper's stated intent:
penalise tracking error, swing and action.

Which base the correction has to improve decides whether learning pays (measured on
``paper_line``, 20 Hz, seeds 0-2; `slungload.studies.reproduce`). The default base feeds
the reference acceleration forward, as `PDController` does, and leaves about 6 mm of
error; what is left to correct (about 0.01 m/s^2) is below the learned Q-function's
approximation noise and online LSPI is worse than that base (about 11 mm). The shipped
paper scenarios follow the paper's premise instead: only the load's reference is given
and the vehicle's own flight controller is augmented, so their base does not feed
forward (``feedforward = false``) and lags the load by ``a_ref (1 / kp + L / g)``, 43 mm;
with ``use_rates`` (``rate_order = 1``), ``error_scale_m = 0.05`` and corrections of
up to 0.1 m/s^2 (the line's reference acceleration per axis is 0.099 m/s^2), a policy
learned over four episodes and then frozen cuts the rms error after 15 s by about a
third against that base with learning off (without the rates: 6 %; 19 % with a slower
exploration decay). Learning online in
one episode from scratch does not reach it (2 %). The swing gets larger with the
correction in every case.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import casadi as ca
import numpy as np

from slungload.config import from_mapping
from slungload.controllers.base import Controller, check_estimate
from slungload.controllers.lspi.agent import LSPIAgent, LSPIConfig
from slungload.controllers.lspi.basis import ChebyshevBasis
from slungload.controllers.pd import PDGains
from slungload.controllers.registry import ControllerContext, register_controller
from slungload.estimation.base import Estimate
from slungload.reference import Reference


@dataclass(frozen=True)
class LSPITrackerConfig:
    """Options of `LSPITracker` (scenario ``[controller]`` keys of kind "lspi"). SI units.

    Basis: ``state_order`` N and ``action_order`` M (Chebyshev orders per variable);
    with ``use_rates`` the rate variables get order ``rate_order``. Scaling bounds (the
    inputs are clipped there): ``error_scale_m``, ``swing_scale_rad``,
    ``error_rate_scale_mps``, ``swing_rate_scale_radps``, each symmetric ``[-b, b]``.
    Action: ``max_correction_mps2`` (x, y) and ``max_correction_z_mps2``, U = ``[-b, b]``.
    Reward weights ``error_weight`` c_e (1/m^2), ``swing_weight`` c_a (1/rad^2),
    ``action_weight`` c_u (s^4/m^2). The z agent alone: ``error_scale_z_m``,
    ``error_rate_scale_z_mps`` and ``action_weight_z`` (None: the shared value).
    Learning: ``gamma``, ``beta_gamma``, ``eps0``, ``eps_decay`` (per control step),
    ``solve_every`` (K_theta), ``forgetting``, ``greedy``, ``learning`` (false replays
    a frozen policy). The PD base has the `PDGains` keys.

    Why these defaults (measured on ``paper_line``, 20 Hz, with PD's default gains):
    N = M = 2 is the lowest order that holds a quadratic Q(x, u), enough for a greedy
    correction affine in the inputs; n = 27 per agent. PD alone leaves about 6 mm of
    load error and 0.6 deg of swing there (the swing is almost all the quasi-static
    lean ``a_ref / g`` needed to accelerate the load, the error the matching lag
    ``L a_ref / g``), so the scaling bounds (2 cm, 0.03 rad, 5 cm/s, 0.1 rad/s) give
    those signals most of ``[-1, 1]``; larger errors saturate the features (clip).
    Hand-tuned fixed linear corrections that cut the error by 16-41 % (the reference
    row of ``slungload reproduce``) give the same error clipped at 0.05 or 0.1 m/s^2,
    so ``max_correction`` is 0.05 m/s^2: a bad policy can shift the vehicle
    by at most ``0.05 / kp`` (about 1 cm) and an exploration kick (uniform in U, one
    control step) moves it by under a millimetre. Weights: c_e = 1 and c_u = 0.005
    price a full correction (1.25e-5) like 3.5 mm of error, the size of what it can
    fix; c_a = 0.1 keeps a swing term (the paper penalises swing) without letting the
    irreducible quasi-static lean dominate the reward. ``gamma`` 0.9 looks about 10
    steps (0.5 s) ahead, a PD time constant. ``beta_gamma`` 1e-3 only regularises the
    first solves. Exploration: LSTD-Q needs actions that vary independently of the
    state to estimate the action terms, so ``eps0`` is 1 (all random at first) and
    ``eps_decay`` 0.015 per step leaves 1 % exploration at the 15 s settle time.
    ``solve_every`` 7 is the paper's K_theta.

    The z options exist for a z agent that can remove the height offset a cable-length
    error leaves (the PD base lifts the vehicle by the nominal cable, so the load sits
    ``L_true - L_nominal`` off; removing 0.22 m against kp_z = 9 1/s^2 takes about
    2 m/s^2). The headline study's "lspi-z" (``max_correction_z_mps2`` 2.5,
    ``error_scale_z_m`` 0.4, ``action_weight_z`` 1e-4, ``eps_decay`` 0.005) cuts the z
    error after settle online by about two thirds at 0.4 and 0.9 m (10 seeds; some seeds
    do not learn it) and raises it from 0.3 to 6 mm at the nominal cable (numbers in
    `slungload/studies/catalog/headline.toml`). Measured on seeds 0-2: with the shared
    c_u = 0.005 the learned correction stays small (z error -15 % at 0.4 m, -2 % at
    0.9 m), and with the default exploration decay the policy hardly changes once
    exploration has died out (about 6 s), wherever it then is.
    """

    state_order: int = 2
    action_order: int = 2
    use_rates: bool = False
    rate_order: int = 2
    error_scale_m: float = 0.02
    error_scale_z_m: float | None = None
    error_rate_scale_z_mps: float | None = None
    swing_scale_rad: float = 0.03
    error_rate_scale_mps: float = 0.05
    swing_rate_scale_radps: float = 0.1
    max_correction_mps2: float = 0.05
    max_correction_z_mps2: float = 0.05
    error_weight: float = 1.0
    swing_weight: float = 0.1
    action_weight: float = 0.005
    action_weight_z: float | None = None
    gamma: float = 0.9
    beta_gamma: float = 1e-3
    eps0: float = 1.0
    eps_decay: float = 0.015
    solve_every: int = 7
    forgetting: float = 1.0
    greedy: str = "exact"
    learning: bool = True
    kp_xy: float = PDGains.kp_xy
    kd_xy: float = PDGains.kd_xy
    kp_z: float = PDGains.kp_z
    kd_z: float = PDGains.kd_z
    feedforward: bool = PDGains.feedforward
    max_accel_mps2: float = PDGains.max_accel_mps2

    def __post_init__(self) -> None:
        for name in ("error_scale_z_m", "error_rate_scale_z_mps", "action_weight_z"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
                raise ValueError(f"{name} must be a number, got {value!r}")
        for name in ("error_scale_m", "swing_scale_rad", "error_rate_scale_mps", "swing_rate_scale_radps",
                     "max_correction_mps2", "max_correction_z_mps2", "error_scale_z_m", "error_rate_scale_z_mps"):
            if getattr(self, name) is not None and not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("error_weight", "swing_weight", "action_weight", "action_weight_z"):
            if getattr(self, name) is not None and not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        self.agent_config()  # validates the learning parameters
        self.pd_gains()

    def agent_config(self) -> LSPIConfig:
        """The `LSPIConfig` every axis agent uses."""
        return LSPIConfig(gamma=self.gamma, beta_gamma=self.beta_gamma, eps0=self.eps0, eps_decay=self.eps_decay,
                          solve_every=self.solve_every, forgetting=self.forgetting, greedy=self.greedy)

    def pd_gains(self) -> PDGains:
        """Gains of the PD base."""
        return PDGains(kp_xy=self.kp_xy, kd_xy=self.kd_xy, kp_z=self.kp_z, kd_z=self.kd_z,
                       feedforward=self.feedforward, max_accel_mps2=self.max_accel_mps2)


class LSPITracker(Controller):
    """PD plus three online-LSPI corrections, one per axis (module docstring).

    Parameters: `cable_length_m` the nominal cable length (m, for the PD base);
    `config` a `LSPITrackerConfig`. Learned statistics survive `reset`, so passing the
    same tracker to several episodes keeps learning (or, with ``learning = False``,
    replays). `forget` starts learning from scratch.
    """

    name = "lspi"

    def __init__(self, cable_length_m: float, config: LSPITrackerConfig = LSPITrackerConfig()) -> None:
        if not cable_length_m > 0:
            raise ValueError(f"cable_length_m must be positive, got {cable_length_m!r}")
        self.cable_length_m = float(cable_length_m)
        self.config = config
        gains = config.pd_gains()
        self.command_limit_mps2 = gains.max_accel_mps2
        self._kp = np.array([gains.kp_xy, gains.kp_xy, gains.kp_z])
        self._kd = np.array([gains.kd_xy, gains.kd_xy, gains.kd_z])
        self._lift = np.array([0.0, 0.0, self.cable_length_m])
        c = config
        # One stacked batch of three agents. Variables: (e, swing[, e_dot, swing_rate]);
        # z has no swing, so its swing variables are inactive (zero features).
        scale = [c.error_scale_m, c.swing_scale_rad]
        orders = [c.state_order, c.state_order]
        active = [True, True]
        if c.use_rates:
            scale += [c.error_rate_scale_mps, c.swing_rate_scale_radps]
            orders += [c.rate_order, c.rate_order]
            active += [True, True]
        scale_z = [c.error_scale_m if c.error_scale_z_m is None else c.error_scale_z_m, c.swing_scale_rad]
        if c.use_rates:
            scale_z += [c.error_rate_scale_mps if c.error_rate_scale_z_mps is None else c.error_rate_scale_z_mps,
                        c.swing_rate_scale_radps]
        hi = np.array([scale, scale, scale_z])
        mask = np.array([active, active, [a and i % 2 == 0 for i, a in enumerate(active)]])
        u_hi = np.array([c.max_correction_mps2, c.max_correction_mps2, c.max_correction_z_mps2])
        basis = ChebyshevBasis(-hi, hi, -u_hi, u_hi, tuple(orders), c.action_order, active=mask)
        self.agent = LSPIAgent(basis, c.agent_config(), learning=c.learning)
        self._io = _TrackerIO(self, len(scale))
        self._u = np.zeros(3)
        self._first = True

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
        """New episode: the agents draw from `rng` from now on; what they learned is kept."""
        self.agent.reset(rng)
        self._u = np.zeros(3)
        self._first = True

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """PD command plus the agents' corrections (3,) m/s^2, clipped to ``max_accel_mps2``."""
        ref = reference.sample(t)
        k = self._io
        k.v[:] = np.concatenate((ref.pos, ref.vel, ref.acc, estimate.quad_position_m, estimate.quad_velocity_mps,
                                 estimate.load_position_m, estimate.load_velocity_mps, estimate.swing_rad,
                                 estimate.swing_rate_radps, self._u))
        if not np.isfinite(k.v).all():
            check_estimate(estimate)  # names the non-finite field
            raise ValueError(f"reference at t = {t} is not finite")
        k.evaluate()
        if self._first:
            reward = None
            self._first = False
        else:
            reward = k.reward
        self._u = self.agent.step(k.x, reward)
        cmd = k.cmd + self._u
        np.minimum(cmd, self.command_limit_mps2, out=cmd)
        return np.maximum(cmd, -self.command_limit_mps2, out=cmd)

    @property
    def correction_mps2(self) -> np.ndarray:
        """The last correction (3,) m/s^2 added to the PD command."""
        return self._u.copy()

    def stats(self) -> dict[str, Any]:
        """Learning counters of the agents (``lspi_solves`` counts batched solves of all three)."""
        return self.agent.stats()

    def save(self, path: str | Path) -> Path:
        """Write the three agents (one `LSPIAgent` file, ``.npz``) to `path`."""
        return self.agent.save(path)

    def load(self, path: str | Path) -> None:
        """Read agents written by `save`; a file with another basis is refused (`ValueError`)."""
        self.agent.load(path)


class _TrackerIO:
    """The tracker's own per-step arithmetic as one CasADi SX Function on buffers: the PD
    command, the agents' inputs and the rewards, from one vector holding the reference
    sample, the estimate's fields and the previous corrections (NumPy would need about
    20 small calls for it)."""

    SIZE = 28  # ref pos, vel, acc; quad pos, vel; load pos, vel (3 each); swing, swing rate (2 each); u (3)

    def __init__(self, tracker: "LSPITracker", dim: int) -> None:
        c = tracker.config
        v = ca.SX.sym("v", self.SIZE)
        pos, vel, acc, qp, qv, lp, lv = (v[3 * i: 3 * i + 3] for i in range(7))
        swing, swing_rate, u = v[21:23], v[23:25], v[25:28]
        lift = ca.DM([0.0, 0.0, tracker.cable_length_m])
        cmd = ca.DM(tracker._kp) * (pos + lift - qp) + ca.DM(tracker._kd) * (vel - qv)
        if c.feedforward:
            cmd += acc
        err = pos - lp
        err_rate = vel - lv
        rows = []
        for i in range(3):
            row = [err[i], swing[i] if i < 2 else ca.SX(0.0)]
            if c.use_rates:
                row += [err_rate[i], swing_rate[i] if i < 2 else ca.SX(0.0)]
            rows += row
        action_weight = [c.action_weight, c.action_weight,
                         c.action_weight if c.action_weight_z is None else c.action_weight_z]
        reward = [-(c.error_weight * err[i] ** 2 + (c.swing_weight * swing[i] ** 2 if i < 2 else 0.0)
                    + action_weight[i] * u[i] ** 2) for i in range(3)]
        self.function = ca.Function("lspi_tracker_io", [v], [cmd, ca.vertcat(*rows), ca.vertcat(*reward)])
        self.v = np.zeros(self.SIZE)
        self.cmd = np.zeros(3)
        self.x = np.zeros((3, dim))
        self.reward = np.zeros(3)
        # The buffer object must outlive its use: it lives as long as this object.
        self._buffer, self.evaluate = self.function.buffer()
        self._buffer.set_arg(0, memoryview(self.v))
        for i, arr in enumerate((self.cmd, self.x.reshape(-1), self.reward)):
            self._buffer.set_res(i, memoryview(arr))


def _make_lspi(options: Mapping[str, Any], context: ControllerContext) -> LSPITracker:
    return LSPITracker(context.model.cable_length_m, from_mapping(LSPITrackerConfig, options, "controller"))


register_controller("lspi", _make_lspi)
