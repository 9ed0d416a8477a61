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
  integrator lags it: on scenario ``line`` under cable mismatch (10 seeds) the xy error
  after settle grew from PD's 4.0 / 9.1 mm (cable 0.4 / 0.9 m) to 4.2 / 9.6 mm with
  ``K_i = 0.2`` and to 4.3 / 9.8 mm with 0.5.

``max_integral_mps2 = 3`` covers the z offset of a cable 0.33 m off its nominal length
(``K_p_z * 0.33 = 3 m/s^2``), beyond the 0.4-0.9 m range of the headline study.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from slungload.constraints import Checked, nonnegative, positive
from slungload.controllers.base import Controller, check_estimate
from slungload.controllers.integral import STATE_NAMES, ClampedIntegral
from slungload.controllers.pd import PDOptions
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


class PIDController(Controller):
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
    state_names = STATE_NAMES

    def __init__(self, model: PlantParams, control_dt_s: float, options: PIDOptions = PIDOptions()) -> None:
        if not control_dt_s > 0:
            raise ValueError(f"control_dt_s must be positive, got {control_dt_s!r}")
        self.model = model
        self.control_dt_s = float(control_dt_s)
        self.options = options
        pd = options.pd
        self.command_limit_mps2 = pd.max_accel_mps2
        self._kp = np.array([pd.kp_xy, pd.kp_xy, pd.kp_z])
        self._kd = np.array([pd.kd_xy, pd.kd_xy, pd.kd_z])
        self._lift = np.array([0.0, 0.0, model.cable_length_m])
        self.integral = ClampedIntegral(np.array([options.ki_xy, options.ki_xy, options.ki_z]),
                                        options.max_integral_mps2, control_dt_s)

    def reset(self, rng: np.random.Generator) -> None:
        """Empty the integral; PID draws nothing.

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused.
        """
        self.integral.reset()

    def get_state(self) -> np.ndarray:
        """The integral ``xi`` (3,) m s of the load error, per axis (`STATE_NAMES`)."""
        return self.integral.state_ms.copy()

    def set_state(self, state: np.ndarray) -> None:
        """Replace the integral ``xi`` by `state` (3,) m s (`ClampedIntegral.set`)."""
        self.integral.set(state)

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The command at `t`; then integrates this step's load error (anti-windup
        against the clipped axes).

        Parameters
        ----------
        t : float
            Time (s).
        estimate : Estimate
            The estimator's output.
        reference : Reference
            The load trajectory.

        Returns
        -------
        numpy.ndarray
            Commanded acceleration (3,) m/s^2, clipped to ``max_accel_mps2`` per axis.
        """
        check_estimate(estimate)
        ref = reference.sample(t)
        cmd = self._kp * (ref.pos + self._lift - estimate.quad_position_m) + self._kd * (ref.vel - estimate.quad_velocity_mps)
        if self.options.pd.feedforward:
            cmd = cmd + ref.acc
        cmd = cmd + self.integral.contribution_mps2()
        self.integral.update(ref.pos - estimate.load_position_m, cmd, self.command_limit_mps2)
        return np.clip(cmd, -self.command_limit_mps2, self.command_limit_mps2)


register_controller("pid", ControllerKind(PIDController, PIDOptions))
