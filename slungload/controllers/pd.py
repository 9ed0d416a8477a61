"""PD baseline: the vehicle tracks the load reference raised by the cable length.

    p_Q,ref = p_ref + L e3,   a_cmd = a_ref + K_p (p_Q,ref - p_Q) + K_d (v_ref - v_Q)

It knows the nominal cable length and nothing about swing. Default gains place the
per-axis closed loop ``s^2 + K_d s + K_p`` at 2.0 rad/s with damping 0.9 (horizontal)
and 3.0 rad/s with damping 1.0 (vertical): well below the pendulum's sqrt(g/L) = 4.0
rad/s for L = 0.62 m, so the vehicle does not jerk the load, and fast enough to follow
the paper's line (period 40 s) with centimetre lag. Online LSPI adds its learned
correction on top of exactly this controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from slungload.constraints import Checked, positive
from slungload.controllers.base import Controller, check_estimate
from slungload.controllers.registry import ControllerKind, register_controller
from slungload.estimate import Estimate
from slungload.plant.params import PlantParams
from slungload.reference import Reference

__all__ = [
    "PDOptions",
    "PDController",
]


@dataclass(frozen=True)
class PDOptions(Checked):
    """Gains and the command bound of `PDController` (scenario ``[controller]`` keys).

    Parameters
    ----------
    kp_xy, kd_xy : float
        Horizontal proportional (1/s^2) and derivative (1/s) gains, > 0.
    kp_z, kd_z : float
        Vertical gains (1/s^2, 1/s), > 0.
    feedforward : bool
        Add the reference acceleration ``a_ref`` to the command.
    max_accel_mps2 : float
        Bound on each command entry (m/s^2), > 0.
    """

    kp_xy: Annotated[float, positive()] = 4.0
    kd_xy: Annotated[float, positive()] = 3.6
    kp_z: Annotated[float, positive()] = 9.0
    kd_z: Annotated[float, positive()] = 6.0
    feedforward: bool = True
    max_accel_mps2: Annotated[float, positive()] = 15.0


class PDController(Controller):
    """Reference feedforward plus PD feedback on the vehicle position (module docstring).

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (only ``cable_length_m`` is used; never the true plant).
    control_dt_s : float
        The control period (s), > 0; PD itself does not use it.
    options : PDOptions
        Gains and command bound.
    """

    name = "pd"
    state_names = ()

    def __init__(self, model: PlantParams, control_dt_s: float, options: PDOptions = PDOptions()) -> None:
        if not control_dt_s > 0:
            raise ValueError(f"control_dt_s must be positive, got {control_dt_s!r}")
        if not model.cable_length_m > 0:
            raise ValueError(f"cable_length_m must be positive, got {model.cable_length_m!r}")
        self.model = model
        self.control_dt_s = float(control_dt_s)
        self.options = options
        self.command_limit_mps2 = options.max_accel_mps2
        self._kp = np.array([options.kp_xy, options.kp_xy, options.kp_z])
        self._kd = np.array([options.kd_xy, options.kd_xy, options.kd_z])
        self._lift = np.array([0.0, 0.0, float(model.cable_length_m)])

    def reset(self, rng: np.random.Generator) -> None:
        """PD has no state and draws nothing.

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused.
        """

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The command at `t`, clipped to ``max_accel_mps2`` per axis.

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
            Commanded acceleration (3,) m/s^2.
        """
        check_estimate(estimate)
        ref = reference.sample(t)
        cmd = self._kp * (ref.pos + self._lift - estimate.quad_position_m) + self._kd * (ref.vel - estimate.quad_velocity_mps)
        if self.options.feedforward:
            cmd = cmd + ref.acc
        # np.minimum/np.maximum are np.clip's arithmetic without its dispatch (a few us a step).
        return np.minimum(np.maximum(cmd, -self.command_limit_mps2), self.command_limit_mps2)


register_controller("pd", ControllerKind(PDController, PDOptions))
