"""`kind = "pid"`: the PD baseline plus integral action on the measured load position.

    a_cmd = [a_ref] + K_p (p_ref + L e3 - p_Q) + K_d (v_ref - v_Q) + K_i xi,
    xi_{k+1} = xi_k + dt (p_ref - p_L)

The PD part is exactly `slungload.controllers.pd` (same keys, same defaults), on the
vehicle position raised by the nominal cable length; the integral acts on the load error
``e_L = p_ref - p_L`` from ``estimate.load_position_m``, so it removes what the PD cannot
see: a wrong nominal cable length (z offset ``L_model - L_true``), a wrong take-off mass,
steady wind. Anti-windup and the bound on the integral's contribution are those of
`slungload.controllers.integral` (clamping, see there why).

Default integral gains, by pole placement on each axis's closed loop with the load under
the vehicle, ``s^3 + K_d s^2 + K_p s + K_i`` (Routh: stable for ``K_i < K_p K_d``):

- z: ``K_i = 3 1/s^3`` with ``K_p = 9, K_d = 6`` gives poles -3.88, -1.65, -0.47 rad/s:
  the PD's double pole at -3 splits, and the new slow pole (time constant 2.1 s) has
  decayed by ``exp(-15 / 2.1) < 1e-3`` at the studies' ``settle_s = 15 s``; 18x below the
  Routh limit 54.
- x, y: ``K_i = 0.2 1/s^3`` with ``K_p = 4, K_d = 3.6`` gives -1.77 +- 0.82j and -0.05
  rad/s: the PD poles barely move and the integral is slow (20 s), for steady offsets
  (wind, drag) only. The line's horizontal error is periodic, not an offset, and an
  integrator lags it: on scenario ``line`` under cable mismatch (10 seeds) the xy error
  after settle grew from PD's 4.0 / 9.1 mm (cable 0.4 / 0.9 m) to 4.2 / 9.6 mm with
  ``K_i = 0.2`` and to 4.3 / 9.8 mm with 0.5.

``max_integral_mps2 = 3`` covers the z offset of a cable 0.33 m off its nominal length
(``K_p_z * 0.33 = 3 m/s^2``), beyond the 0.4-0.9 m range of the headline study.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from slungload.config import from_mapping
from slungload.controllers.base import Controller, check_estimate
from slungload.controllers.integral import STATE_NAMES, ClampedIntegral
from slungload.controllers.pd import PDGains
from slungload.controllers.registry import ControllerContext, register_controller
from slungload.estimate import Estimate
from slungload.plant.params import PlantParams
from slungload.reference import Reference


@dataclass(frozen=True)
class PIDOptions(PDGains):
    """`PDGains` (the same keys and defaults) plus the integral action.

    ``ki_xy``, ``ki_z`` (1/s^3, >= 0; 0 turns an axis's integral off) multiply the
    integral of the load error (m s); ``max_integral_mps2`` (> 0) bounds the integral's
    contribution per axis (m/s^2). Defaults: see the module docstring.
    """

    ki_xy: float = 0.2
    ki_z: float = 3.0
    max_integral_mps2: float = 3.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("ki_xy", "ki_z"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"PIDOptions.{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.max_integral_mps2 > 0:
            raise ValueError(f"PIDOptions.max_integral_mps2 must be positive, got {self.max_integral_mps2!r}")


class PIDController(Controller):
    """PD on the raised vehicle reference plus clamped integral of the load error.

    Parameters: `model` the nominal parameters (only ``cable_length_m`` is used; never the
    true plant), `control_dt_s` the control period (s), `options` a `PIDOptions`.
    Attribute `integral` (`ClampedIntegral`) holds the integral state.
    """

    name = "pid"
    state_names = STATE_NAMES

    def __init__(self, model: PlantParams, control_dt_s: float, options: PIDOptions = PIDOptions()) -> None:
        if not control_dt_s > 0:
            raise ValueError(f"control_dt_s must be positive, got {control_dt_s!r}")
        self.control_dt_s = float(control_dt_s)
        self.options = options
        self.command_limit_mps2 = options.max_accel_mps2
        self._kp = np.array([options.kp_xy, options.kp_xy, options.kp_z])
        self._kd = np.array([options.kd_xy, options.kd_xy, options.kd_z])
        self._lift = np.array([0.0, 0.0, model.cable_length_m])
        self.integral = ClampedIntegral(np.array([options.ki_xy, options.ki_xy, options.ki_z]),
                                        options.max_integral_mps2, control_dt_s)

    def reset(self, rng: np.random.Generator) -> None:
        """Empty the integral; PID draws nothing."""
        self.integral.reset()

    def get_state(self) -> np.ndarray:
        """The integral ``xi`` (3,) m s of the load error, per axis (`STATE_NAMES`)."""
        return self.integral.state_ms.copy()

    def set_state(self, state: np.ndarray) -> None:
        """Replace the integral ``xi`` by `state` (3,) m s (`ClampedIntegral.set`)."""
        self.integral.set(state)

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """Commanded acceleration (3,) m/s^2, clipped to ``max_accel_mps2`` per axis; then
        integrates this step's load error (anti-windup against the clipped axes)."""
        check_estimate(estimate)
        ref = reference.sample(t)
        cmd = self._kp * (ref.pos + self._lift - estimate.quad_position_m) + self._kd * (ref.vel - estimate.quad_velocity_mps)
        if self.options.feedforward:
            cmd = cmd + ref.acc
        cmd = cmd + self.integral.contribution_mps2()
        self.integral.update(ref.pos - estimate.load_position_m, cmd, self.command_limit_mps2)
        return np.clip(cmd, -self.command_limit_mps2, self.command_limit_mps2)


def _make_pid(options: Mapping[str, Any], context: ControllerContext) -> PIDController:
    return PIDController(context.model, context.control_dt_s, from_mapping(PIDOptions, options, "controller"))


register_controller("pid", _make_pid)
