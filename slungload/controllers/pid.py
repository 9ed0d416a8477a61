"""`kind = "pid"`: the PD baseline plus integral action on the measured load position.

    a_cmd = [a_ref] + K_p (p_ref + L e3 - p_Q) + K_d (v_ref - v_Q) + K_i xi,
    xi_{k+1} = xi_k + dt (p_ref - p_L)

The PD part is exactly `slungload.controllers.pd` (`PDOptions`: same keys, same defaults), on the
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
  integrator lags it: under cable mismatch on the line the xy error after settle grows
  with ``K_i`` (measured: docs/findings/design.md, "Integral baselines").

``max_integral_mps2 = 3`` covers the z offset of a cable 0.33 m off its nominal length
(``K_p_z * 0.33 = 3 m/s^2``), beyond the 0.4-0.9 m range of the headline study.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from slungload.constraints import Checked, nonnegative, positive
from slungload.controllers.base import ControllerBase
from slungload.controllers.integral import ClampedIntegral, IntegralState
from slungload.controllers.pd import PDLaw, PDOptions
from slungload.controllers.registry import ControllerKind, register_controller
from slungload.estimate import Estimate
from slungload.plant.params import PlantParams
from slungload.reference import Reference

__all__ = [
    "PIDOptions",
    "PIDController",
]


@dataclass(frozen=True)
class PIDOptions(Checked):
    """Options of `PIDController`: the PD part's `PDOptions` and the integral action.

    Parameters
    ----------
    pd : PDOptions
        The PD part (in a scenario its keys stand flat beside the integral's).
    ki_xy, ki_z : float
        Integral gains (1/s^3, >= 0; 0 turns an axis's integral off) on the integral of
        the load error (m s). Defaults: see the module docstring.
    max_integral_mps2 : float
        Bound on the integral's contribution per axis (m/s^2), > 0.
    """

    pd: PDOptions = PDOptions()
    ki_xy: Annotated[float, nonnegative()] = 0.2
    ki_z: Annotated[float, nonnegative()] = 3.0
    max_integral_mps2: Annotated[float, positive()] = 3.0

    @property
    def command_limit_mps2(self) -> float:
        """The controller's bound on each command entry (m/s^2): the PD part's."""
        return self.pd.command_limit_mps2


class PIDController(IntegralState, ControllerBase):
    """PD on the raised vehicle reference plus clamped integral of the load error.

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (only ``cable_length_m`` is used; never the true plant).
    control_dt_s : float
        The control period (s), > 0.
    options : PIDOptions
        PD gains and integral action.

    Attributes
    ----------
    integral : ClampedIntegral
        The integral state.
    """

    name = "pid"

    def __init__(self, model: PlantParams, control_dt_s: float, options: PIDOptions = PIDOptions()) -> None:
        super().__init__(model, control_dt_s, options)
        self._law = PDLaw(options.pd, model.cable_length_m)
        self.integral = ClampedIntegral(np.array([options.ki_xy, options.ki_xy, options.ki_z]),
                                        options.max_integral_mps2, control_dt_s)

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """``kp`` (3,) 1/s^2, ``kd`` (3,) 1/s and ``ki`` (3,) 1/s^3 per axis (x, y, z); copies."""
        return {**self._law.gains, "ki": self.integral.gain.copy()}

    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The PD law plus the integral at `t`, then integrates this step's load error
        (`IntegralState.with_integral`; `ControllerBase.unclipped_command`)."""
        ref = reference.sample(t)
        return self.with_integral(self._law.command(ref, estimate), ref.pos - estimate.load_position_m)


register_controller("pid", ControllerKind(PIDController, PIDOptions))
