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
from typing import Any, Mapping

import numpy as np

from slungload.config import from_mapping
from slungload.controllers.base import Controller, check_estimate
from slungload.controllers.registry import ControllerContext, register_controller
from slungload.estimate import Estimate
from slungload.reference import Reference


@dataclass(frozen=True)
class PDGains:
    """Gains (1/s^2 and 1/s) and the per-axis command bound (m/s^2) of `PDController`."""

    kp_xy: float = 4.0
    kd_xy: float = 3.6
    kp_z: float = 9.0
    kd_z: float = 6.0
    feedforward: bool = True
    max_accel_mps2: float = 15.0

    def __post_init__(self) -> None:
        for name in ("kp_xy", "kd_xy", "kp_z", "kd_z", "max_accel_mps2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PDGains.{name} must be positive, got {getattr(self, name)!r}")


class PDController(Controller):
    """Reference feedforward plus PD feedback on the vehicle position (see module docstring).

    Parameters: `cable_length_m` the nominal cable length (m); `gains` a `PDGains`.
    """

    name = "pd"
    state_names = ()

    def __init__(self, cable_length_m: float, gains: PDGains = PDGains()) -> None:
        if not cable_length_m > 0:
            raise ValueError(f"cable_length_m must be positive, got {cable_length_m!r}")
        self.cable_length_m = float(cable_length_m)
        self.gains = gains
        self.command_limit_mps2 = gains.max_accel_mps2
        self._kp = np.array([gains.kp_xy, gains.kp_xy, gains.kp_z])
        self._kd = np.array([gains.kd_xy, gains.kd_xy, gains.kd_z])
        self._lift = np.array([0.0, 0.0, self.cable_length_m])

    def reset(self, rng: np.random.Generator) -> None:
        """PD has no state and draws nothing."""

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """Commanded acceleration (3,) m/s^2, clipped to ``max_accel_mps2`` per axis."""
        check_estimate(estimate)
        ref = reference.sample(t)
        cmd = self._kp * (ref.pos + self._lift - estimate.quad_position_m) + self._kd * (ref.vel - estimate.quad_velocity_mps)
        if self.gains.feedforward:
            cmd = cmd + ref.acc
        return np.clip(cmd, -self.command_limit_mps2, self.command_limit_mps2)


def _make_pd(options: Mapping[str, Any], context: ControllerContext) -> PDController:
    return PDController(context.model.cable_length_m, from_mapping(PDGains, options, "controller"))


register_controller("pd", _make_pd)
