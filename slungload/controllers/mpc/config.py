"""Options of `MPCController` (scenario ``[controller]`` with ``kind = "mpc"``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from slungload.controllers.lqr import LQRWeights
from slungload.controllers.mpc.actuator import ACTUATOR_MODELS

MODELS = ("linear", "nonlinear")
QP_SOLVERS = ("daqp", "osqp", "proxqp", "qrqp")
NLP_SCHEMES = ("sqp", "rti")
NLP_SOLVERS = ("sqpmethod", "ipopt")
NLP_QP_SOLVERS = ("qrqp", "hpipm")
SWING_CONSTRAINTS = ("hard", "soft")


@dataclass(frozen=True)
class MPCConfig:
    """MPC options.

    ``horizon`` steps of ``control_dt_s`` (reference preview over the same horizon);
    ``model`` ``"linear"`` (per-axis QP) or ``"nonlinear"`` (3D point mass + spherical
    pendulum NLP). Constraints: ``max_accel_mps2`` bounds every command entry (m/s^2;
    the default 6 stays inside the 35 deg tilt limit, g tan 35 deg = 6.9 m/s^2),
    ``max_swing_deg`` each swing angle over the predicted horizon, ``max_jerk_mps3``
    (optional, None = off) the change of each command entry per second.
    All bounds are hard; a state that leaves no feasible plan is a solver failure.
    Weights: as
    `LQRWeights` (the terminal cost is the DARE solution of the same weights).
    ``qp_solver`` is the CasADi conic plugin of the linear MPC. ``nlp_scheme`` is how
    the nonlinear one meets its NLP each step: ``"sqp"`` solves it to convergence with
    the nlpsol plugin ``nlp_solver`` in at most ``nlp_max_iter`` iterations, its QPs by
    ``nlp_qp_solver`` inside sqpmethod (qrqp default; hpipm is about twice as fast but
    segfaulted here on a plain two-variable box QP, so it is opt-in; see
    `slungload.bench.mpc`); ``"rti"`` takes one SQP iteration a step from the shifted
    previous iterate, split into a preparation before and a feedback after the
    measurement (`slungload.controllers.mpc.rti`; ``nlp_solver``, ``nlp_qp_solver`` and
    ``nlp_max_iter`` do not apply).

    ``actuator_model`` gives the prediction model the flight controller's acceleration
    response, fitted to a step of the model's own flight controller
    (`slungload.controllers.mpc.actuator`): ``"none"`` (the command is the vehicle's
    acceleration), ``"first_order"`` or ``"second_order"``.

    ``swing_constraint`` ``"hard"`` makes a plan that cannot keep ``max_swing_deg`` a
    solver failure (LQR fallback); ``"soft"`` relaxes the bound by an exact-penalty slack
    instead (`slungload.controllers.mpc.linear`), so the plan exceeds it least.

    ``offset_free`` adds constant disturbances per axis, estimated by Kalman filters on
    the augmented model, and moves the steady-state target by the estimate
    (`slungload.controllers.mpc.prediction`, `slungload.controllers.mpc.disturbance`).
    Their noise: ``observer_position_std_m`` (vehicle and load position readings, m),
    ``observer_swing_std_rad``, ``observer_accel_psd_m2ps3`` (white acceleration noise
    on vehicle and load, m^2/s^3), ``observer_disturbance_psd_m2ps5`` (random walk of the
    acceleration disturbances, m^2/s^5) and ``observer_offset_psd_m2ps`` (of the load
    position offset, m^2/s). The defaults match the headline sensor noise (0.002 m,
    0.005 rad); with them (tests/test_mpc_offset_free.py) a constant 4/-3 m/s wind and a
    90 g load on a vehicle calibrated for 45 g are removed to 5 mm within 1.6 s and
    0.8 s, and a 0.4 or 0.9 m cable (model 0.62 m) leaves 0.34 mm of height error on
    `line` (10 seeds). The random walks set how fast the estimate follows a change: a
    disturbance std grows by ``sqrt(psd)`` per sqrt(s), 0.1 m/s^2 and 1 cm here.
    """

    horizon: int = 20
    model: str = "linear"
    max_accel_mps2: float = 6.0
    max_swing_deg: float = 15.0
    max_jerk_mps3: float | None = None
    q_load: float = LQRWeights.q_load
    q_swing: float = LQRWeights.q_swing
    q_swing_rate: float = LQRWeights.q_swing_rate
    r_accel: float = LQRWeights.r_accel
    q_z: float = LQRWeights.q_z
    q_z_rate: float = LQRWeights.q_z_rate
    r_z: float = LQRWeights.r_z
    qp_solver: str = "daqp"
    nlp_scheme: str = "rti"
    nlp_solver: str = "sqpmethod"
    nlp_qp_solver: str = "qrqp"
    nlp_max_iter: int = 10
    actuator_model: str = "none"
    swing_constraint: str = "hard"
    offset_free: bool = False
    observer_position_std_m: float = 0.002
    observer_swing_std_rad: float = 0.005
    observer_accel_psd_m2ps3: float = 0.01
    observer_disturbance_psd_m2ps5: float = 0.01
    observer_offset_psd_m2ps: float = 1e-4

    def __post_init__(self) -> None:
        if not 1 <= self.horizon <= 200:
            raise ValueError(f"horizon must be an integer in [1, 200], got {self.horizon!r}")
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        if self.qp_solver not in QP_SOLVERS:
            raise ValueError(f"qp_solver must be one of {', '.join(QP_SOLVERS)}, got {self.qp_solver!r}")
        if self.nlp_scheme not in NLP_SCHEMES:
            raise ValueError(f"nlp_scheme must be one of {', '.join(NLP_SCHEMES)}, got {self.nlp_scheme!r}")
        if self.nlp_solver not in NLP_SOLVERS:
            raise ValueError(f"nlp_solver must be one of {', '.join(NLP_SOLVERS)}, got {self.nlp_solver!r}")
        if self.nlp_qp_solver not in NLP_QP_SOLVERS:
            raise ValueError(f"nlp_qp_solver must be one of {', '.join(NLP_QP_SOLVERS)}, got {self.nlp_qp_solver!r}")
        if self.model == "nonlinear" and self.swing_constraint == "soft":
            raise ValueError("swing_constraint 'soft' is supported by model 'linear' only")
        if self.model == "nonlinear" and self.max_jerk_mps3 is not None:
            raise ValueError("max_jerk_mps3 is supported by model 'linear' only")
        if not self.max_accel_mps2 > 0:
            raise ValueError(f"max_accel_mps2 must be positive, got {self.max_accel_mps2!r}")
        if not 0 < self.max_swing_deg < 80:
            raise ValueError(f"max_swing_deg must lie in (0, 80), got {self.max_swing_deg!r}")
        if self.max_jerk_mps3 is not None and not (
                isinstance(self.max_jerk_mps3, (int, float)) and math.isfinite(self.max_jerk_mps3)
                and self.max_jerk_mps3 > 0):
            raise ValueError(f"max_jerk_mps3 must be a positive number, got {self.max_jerk_mps3!r}")
        if not self.nlp_max_iter >= 1:
            raise ValueError(f"nlp_max_iter must be >= 1, got {self.nlp_max_iter!r}")
        if self.actuator_model not in ACTUATOR_MODELS:
            raise ValueError(f"actuator_model must be one of {', '.join(ACTUATOR_MODELS)}, got {self.actuator_model!r}")
        if self.swing_constraint not in SWING_CONSTRAINTS:
            raise ValueError(f"swing_constraint must be one of {', '.join(SWING_CONSTRAINTS)}, "
                             f"got {self.swing_constraint!r}")
        if not isinstance(self.offset_free, bool):
            raise ValueError(f"offset_free must be true or false, got {self.offset_free!r}")
        for name in ("observer_position_std_m", "observer_swing_std_rad", "observer_accel_psd_m2ps3",
                     "observer_disturbance_psd_m2ps5", "observer_offset_psd_m2ps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value)
                                                                                     and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        self.weights()  # validates the weights with LQRWeights' messages

    def weights(self) -> LQRWeights:
        """The LQR weights (and command bound) of the terminal cost and the fallback action."""
        return LQRWeights(q_load=self.q_load, q_swing=self.q_swing, q_swing_rate=self.q_swing_rate,
                          r_accel=self.r_accel, q_z=self.q_z, q_z_rate=self.q_z_rate, r_z=self.r_z,
                          max_accel_mps2=self.max_accel_mps2)
