"""Options of `MPCController` (scenario ``[controller]`` with ``kind = "mpc"``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from slungload.constraints import Checked, at_least, between, one_of, positive
from slungload.controllers.lqr import LQROptions
from slungload.controllers.mpc.actuator import ACTUATOR_MODELS
from slungload.plant.simulator import DivergenceLimits

__all__ = [
    "MODELS",
    "QP_SOLVERS",
    "NLP_SCHEMES",
    "NLP_SOLVERS",
    "NLP_QP_SOLVERS",
    "SWING_CONSTRAINTS",
    "MPCOptions",
]

MODELS = ("linear", "nonlinear")
QP_SOLVERS = ("daqp", "osqp", "proxqp", "qrqp")
NLP_SCHEMES = ("sqp", "rti")
NLP_SOLVERS = ("sqpmethod", "ipopt")
NLP_QP_SOLVERS = ("qrqp", "hpipm")
SWING_CONSTRAINTS = ("hard", "soft")


@dataclass(frozen=True)
class MPCOptions(Checked):
    """Options of `MPCController`.

    Parameters
    ----------
    lqr : LQROptions
        The LQR's weights, which are the stage cost (the terminal cost is the DARE
        solution of the same weights) and the fallback action's, and the command bound
        ``max_accel_mps2`` (m/s^2; the default 6 stays inside the 35 deg tilt limit, g tan
        35 deg = 6.9 m/s^2), which bounds every planned command, and its ``adaptive``,
        ``adapt_tolerance_m``, ``adapt_tolerance_kg`` (`slungload.controllers.adaptation`;
        model ``"linear"`` without ``offset_free`` only). In a scenario its keys stand
        flat beside the others.
    horizon : int
        Prediction steps of ``control_dt_s``, in [1, 200].
    model : str
        ``"linear"`` or ``"nonlinear"``.
    max_swing_deg : float
        Bound on each swing angle over the horizon (deg), in (0, 80) (below
        `DivergenceLimits.max_swing_deg`).
    max_jerk_mps3 : float or None
        Bound on the change of each command entry per second (m/s^3); None: off.
    qp_solver, nlp_solver, nlp_qp_solver : str
        Solver plugins (see Notes).
    nlp_max_iter : int
        Iterations of the nonlinear MPC per step, >= 1.
    actuator_model : str
        ``"none"``, ``"first_order"`` or ``"second_order"`` (see Notes).
    swing_constraint : str
        ``"hard"`` or ``"soft"`` (see Notes).
    offset_free : bool
        Estimate and remove constant disturbances (see Notes).
    observer_position_std_m, observer_swing_std_rad : float
        Noise of the observer's position (m) and swing (rad) readings.
    observer_accel_psd_m2ps3, observer_disturbance_psd_m2ps5, observer_offset_psd_m2ps : float
        PSDs of the observer's acceleration noise (m^2/s^3), disturbance random walk
        (m^2/s^5) and load position offset random walk (m^2/s).

    Notes
    -----
    ``horizon`` steps of ``control_dt_s`` (reference preview over the same horizon);
    ``model`` ``"linear"`` (per-axis QP) or ``"nonlinear"`` (3D point mass + spherical
    pendulum NLP). Constraints: ``lqr.max_accel_mps2`` bounds every command entry,
    ``max_swing_deg`` each swing angle over the predicted horizon, ``max_jerk_mps3``
    (optional, None = off) the change of each command entry per second.
    The bounds are hard (the swing bound unless ``swing_constraint = "soft"``); a state
    that leaves no feasible plan is a solver failure.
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

    ``swing_constraint`` ``"hard"`` makes a plan that cannot keep ``max_swing_deg``, and a
    measured swing beyond it, a solver failure (LQR fallback); ``"soft"`` relaxes the
    bound by an exact-penalty slack per horizontal axis instead
    (`slungload.controllers.mpc.soft_swing`), so the plan keeps the bound whenever it can
    and otherwise exceeds it least: in the linear MPC's QPs and in the real-time
    iteration's (``nlp_scheme = "rti"``); the converged ``"sqp"`` keeps the hard bound.

    ``offset_free`` adds constant disturbances per axis, estimated by Kalman filters on
    the augmented model, and moves the steady-state target by the estimate
    (`slungload.controllers.mpc.prediction`, `slungload.controllers.mpc.disturbance`).
    Their noise: ``observer_position_std_m`` (vehicle and load position readings, m),
    ``observer_swing_std_rad``, ``observer_accel_psd_m2ps3`` (white acceleration noise
    on vehicle and load, m^2/s^3), ``observer_disturbance_psd_m2ps5`` (random walk of the
    acceleration disturbances, m^2/s^5) and ``observer_offset_psd_m2ps`` (of the load
    position offset, m^2/s). The defaults match the headline sensor noise (0.002 m,
    0.005 rad); with them a constant wind, a doubled load and a wrong cable are removed
    (tests/test_mpc_offset_free.py asserts it; measured: docs/findings/design.md,
    "Offset-free MPC"). The random walks set how fast the estimate follows a change: a
    disturbance std grows by ``sqrt(psd)`` per sqrt(s), 0.1 m/s^2 and 1 cm here.
    """

    lqr: LQROptions = LQROptions(max_accel_mps2=6.0)
    horizon: Annotated[int, between(1, 200, low_open=False, high_open=False)] = 20
    model: Annotated[str, one_of(*MODELS)] = "linear"
    max_swing_deg: Annotated[float, between(0.0, DivergenceLimits.max_swing_deg)] = 15.0
    max_jerk_mps3: Annotated[float | None, positive()] = None
    qp_solver: Annotated[str, one_of(*QP_SOLVERS)] = "daqp"
    nlp_scheme: Annotated[str, one_of(*NLP_SCHEMES)] = "rti"
    nlp_solver: Annotated[str, one_of(*NLP_SOLVERS)] = "sqpmethod"
    nlp_qp_solver: Annotated[str, one_of(*NLP_QP_SOLVERS)] = "qrqp"
    nlp_max_iter: Annotated[int, at_least(1)] = 10
    actuator_model: Annotated[str, one_of(*ACTUATOR_MODELS)] = "none"
    swing_constraint: Annotated[str, one_of(*SWING_CONSTRAINTS)] = "hard"
    offset_free: bool = False
    observer_position_std_m: Annotated[float, positive()] = 0.002
    observer_swing_std_rad: Annotated[float, positive()] = 0.005
    observer_accel_psd_m2ps3: Annotated[float, positive()] = 0.01
    observer_disturbance_psd_m2ps5: Annotated[float, positive()] = 0.01
    observer_offset_psd_m2ps: Annotated[float, positive()] = 1e-4

    def __post_init__(self) -> None:
        super().__post_init__()
        # Relations: what the nonlinear model does not offer.
        if self.model == "nonlinear" and self.nlp_scheme == "sqp" and self.swing_constraint == "soft":
            raise ValueError("swing_constraint 'soft' is supported by model 'linear' and by nlp_scheme 'rti' only "
                             "(the converged sqp keeps the hard bound)")
        if self.model == "nonlinear" and self.max_jerk_mps3 is not None:
            raise ValueError("max_jerk_mps3 is supported by model 'linear' only")
        if self.lqr.adaptation.adaptive and self.model == "nonlinear":
            raise ValueError("adaptive = true is supported by model 'linear' only (the nonlinear NLP holds the "
                             "cable length as a constant, not a parameter)")
        if self.lqr.feedforward == "flat" and (self.model == "nonlinear" or self.actuator_model != "none"):
            raise ValueError("feedforward 'flat' is supported by model 'linear' with actuator_model 'none' only (the "
                             "actuator's reference would need the snap's derivative)")
        if self.lqr.adaptation.adaptive and self.offset_free:
            raise ValueError("adaptive = true and offset_free = true do not combine (the disturbance observer's "
                             "pendulum keeps the nominal cable)")

    @property
    def command_limit_mps2(self) -> float:
        """The controller's bound on each command entry (m/s^2): the LQR's ``max_accel_mps2``."""
        return self.lqr.command_limit_mps2
