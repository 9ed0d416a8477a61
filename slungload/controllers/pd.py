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
from slungload.controllers.base import ControllerBase
from slungload.controllers.registry import ControllerKind, register_controller
from slungload.estimate import Estimate
from slungload.plant.params import PlantParams
from slungload.reference import Reference, ReferenceSample

__all__ = [
    "PDOptions",
    "PDLaw",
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

    @property
    def command_limit_mps2(self) -> float:
        """The controller's bound on each command entry (m/s^2): ``max_accel_mps2``."""
        return self.max_accel_mps2


class PDLaw:
    """The PD command of the module docstring, shared by `pd` and `pid`.

    Parameters
    ----------
    options : PDOptions
        Gains and feedforward.
    cable_length_m : float
        The nominal cable length (m), > 0: the vehicle tracks the load reference raised by it.
    """

    def __init__(self, options: PDOptions, cable_length_m: float) -> None:
        if not cable_length_m > 0:
            raise ValueError(f"cable_length_m must be positive, got {cable_length_m!r}")
        self.kp = np.array([options.kp_xy, options.kp_xy, options.kp_z])
        self.kd = np.array([options.kd_xy, options.kd_xy, options.kd_z])
        self._lift = np.array([0.0, 0.0, float(cable_length_m)])
        self._feedforward = options.feedforward

    def command(self, ref: ReferenceSample, estimate: Estimate) -> np.ndarray:
        """``[a_ref] + K_p (p_ref + L e3 - p_Q) + K_d (v_ref - v_Q)``.

        Parameters
        ----------
        ref : ReferenceSample
            The load reference at the estimate's time.
        estimate : Estimate
            The estimator's output.

        Returns
        -------
        numpy.ndarray
            Command (3,) m/s^2 before the bound.
        """
        # kp (p_ref + L e3 - p_Q) + kd (v_ref - v_Q) [+ a_ref], in place: the same operations
        # in the same order (a product commutes exactly), without a temporary array each.
        cmd = ref.pos + self._lift
        cmd -= estimate.quad_position_m
        cmd *= self.kp
        rate = ref.vel - estimate.quad_velocity_mps
        rate *= self.kd
        cmd += rate
        if self._feedforward:
            cmd += ref.acc
        return cmd

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """``kp`` (3,) 1/s^2 and ``kd`` (3,) 1/s per axis (x, y, z); copies."""
        return {"kp": self.kp.copy(), "kd": self.kd.copy()}


class PDController(ControllerBase):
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
        super().__init__(model, control_dt_s, options)
        self._law = PDLaw(options, model.cable_length_m)

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """``kp`` (3,) 1/s^2 and ``kd`` (3,) 1/s per axis (x, y, z)."""
        return self._law.gains

    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The PD law at `t` (module docstring; `ControllerBase.unclipped_command`)."""
        return self._law.command(reference.sample(t), estimate)

    def command(self, sample: ReferenceSample, estimate: Estimate) -> np.ndarray:
        """The bounded command on a reference sample: `act` without sampling the reference
        or checking the estimate (the batched Gymnasium environment's fast path,
        `slungload.envs.EpisodeBatch`).

        The law and the bound are elementwise, so the fields of `sample` and `estimate` may
        hold a batch, (n, 3) each: row i is then the command `act` gives on row i, to the bit.

        Parameters
        ----------
        sample : ReferenceSample
            The load reference at the estimate's time.
        estimate : Estimate
            The estimator's output, finite.

        Returns
        -------
        numpy.ndarray
            The command (3,) or (n, 3), m/s^2.
        """
        command = self._law.command(sample, estimate)  # a new array: bounded in place
        limit = self.command_limit_mps2
        return np.minimum(np.maximum(command, -limit, out=command), limit, out=command)


register_controller("pd", ControllerKind(PDController, PDOptions))
