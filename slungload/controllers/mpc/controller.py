"""`kind = "mpc"`: constrained MPC with reference preview (CasADi), linear or nonlinear model.

Every step the controller samples the load reference over its horizon, at ``t + k dt``
for k = 0..N (`preview.PreviewWindow`), turns each sample into a reference state as the
LQR does (`slungload.controllers.lqr.reference_states`: small-angle steady swing
``-a/g``, vehicle ``L`` behind the load), and minimises the LQR's stage cost over the
horizon plus the DARE solution as terminal cost, subject to the acceleration bound, the
swing bound and optionally a rate bound. Unlike the LQR, which only sees the reference
now, the MPC sees where the reference is going: it starts accelerating before the
reference does and keeps the swing within its bound along the way. That preview, not
a better model, is most of its tracking advantage on a known trajectory.

Both formulations are built from the nominal ``[model]`` parameters, never the true plant.

Solver failure (infeasible, iteration limit, a result violating a constraint) never
raises: the command falls back to the LQR action of the same weights clipped to the
rate bound and ``max_accel_mps2`` (a stabilising action within the input bounds that
needs no plan), and the step is counted in ``stats()["solver_failures"]``. The swing
bound is hard, so a measured swing beyond it (an infeasible start, or the unmodelled
lag of the flight controller carrying the load past a planned bound) is such a
failure: the fallback acts until a feasible plan exists again.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from slungload.config import from_mapping
from slungload.controllers.base import Controller, check_estimate
from slungload.controllers.lqr import LQRController
from slungload.controllers.mpc.config import MPCConfig
from slungload.controllers.mpc.linear import LinearMPC
from slungload.controllers.mpc.preview import PreviewWindow
from slungload.controllers.registry import ControllerContext, register_controller
from slungload.estimation.base import Estimate
from slungload.plant.params import PlantParams
from slungload.reference import Reference

# Where the estimate goes in the 10-entry state [x-axis 4, y-axis 4, z-axis 2].
_POS, _VEL, _SWING, _SWING_RATE = np.array([0, 4, 8]), np.array([1, 5, 9]), np.array([2, 6]), np.array([3, 7])


class MPCController(Controller):
    """Constrained MPC with reference preview (see module docstring).

    Parameters: `params` the nominal model (never the true plant), `control_dt_s` the
    control period and prediction step (s), `config` an `MPCConfig`. Attributes:
    `lqr` (the `LQRController` giving terminal cost and fallback), `backend` (a
    `LinearMPC` or `NonlinearMPC`).
    """

    name = "mpc"

    def __init__(self, params: PlantParams, control_dt_s: float, config: MPCConfig = MPCConfig()) -> None:
        self.params = params
        self.config = config
        self.control_dt_s = float(control_dt_s)
        self.command_limit_mps2 = config.max_accel_mps2
        self.lqr = LQRController(params, control_dt_s, config.weights())
        self._step_change = step_change = (None if config.max_jerk_mps3 is None
                                           else config.max_jerk_mps3 * self.control_dt_s)
        max_swing_rad = math.radians(config.max_swing_deg)
        if config.model == "linear":
            self.backend: Any = LinearMPC(self.lqr.horizontal, self.lqr.vertical, params.cable_length_m,
                                          params.gravity_mps2, self.control_dt_s, config.horizon,
                                          config.max_accel_mps2, max_swing_rad, step_change, config.qp_solver)
        else:
            from slungload.controllers.mpc.nonlinear import NonlinearMPC
            self.backend = NonlinearMPC(params, self.lqr.horizontal, self.lqr.vertical, config, self.control_dt_s)
        self._preview = PreviewWindow(config.horizon + 2, self.control_dt_s)
        self._state = np.zeros(10)
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the previous command, the preview and the statistics (MPC draws nothing)."""
        self._preview.clear()
        self._u_prev = np.zeros(3)
        self.solver_failures = 0
        self.backend.reset()

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """Commanded acceleration (3,) m/s^2 within ``max_accel_mps2`` per axis."""
        check_estimate(estimate)
        self._preview.update(t, reference)
        state = self._state
        state[_POS] = estimate.quad_position_m
        state[_VEL] = estimate.quad_velocity_mps
        state[_SWING] = estimate.swing_rad
        state[_SWING_RATE] = estimate.swing_rate_radps
        u, ok = self.backend.solve(state, self._preview.data, self._u_prev)
        if not ok:
            self.solver_failures += 1
            u = self.fallback_action(state)
        self._u_prev = u
        return u

    def fallback_action(self, state: np.ndarray) -> np.ndarray:
        """The LQR action ``a - K (x - x_ref)`` for the current preview sample, clipped to
        the rate bound (if any) and to ``max_accel_mps2`` (m/s^2); `state` as in
        `LinearMPC.solve`."""
        now = self._preview
        jerk = (now.acc[1] - now.acc[0]) / self.control_dt_s
        cmd = self.lqr.feedback_action(now.pos[0], now.vel[0], now.acc[0], jerk, state[:8].reshape(2, 4), state[8:])
        if self._step_change is not None:
            cmd = np.clip(cmd, self._u_prev - self._step_change, self._u_prev + self._step_change)
        return np.clip(cmd, -self.command_limit_mps2, self.command_limit_mps2)

    def stats(self) -> dict[str, Any]:
        """``solver_failures`` (steps that fell back to the clipped LQR action) and the
        solver's own time per step, ``solver_us_median`` and ``solver_us_p99`` (us)."""
        solve_us = np.asarray(self.backend.solve_ns, dtype=float) / 1e3
        return {
            "solver_failures": int(self.solver_failures),
            "solver_us_median": float(np.median(solve_us)) if solve_us.size else None,
            "solver_us_p99": float(np.percentile(solve_us, 99)) if solve_us.size else None,
        }


def _make_mpc(options: Mapping[str, Any], context: ControllerContext) -> MPCController:
    return MPCController(context.model, context.control_dt_s, from_mapping(MPCConfig, options, "controller"))


register_controller("mpc", _make_mpc)
