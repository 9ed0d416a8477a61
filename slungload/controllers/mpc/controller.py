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

Both formulations are built from the nominal ``[model]`` parameters, never the true plant;
the linear one with ``adaptive = true`` from the model the estimator identified,
re-designed when it moves (`slungload.controllers.adaptation`).

Options beyond the LQR's (`MPCOptions`): ``actuator_model`` appends the identified
response of the flight controller to every axis that has one
(`slungload.controllers.mpc.actuator`; the vertical axis without rotor lag has none);
its states are simulated from the commands sent (the vehicle starts at rest).
``offset_free`` adds the constant disturbances estimated by the observer of
`slungload.controllers.mpc.disturbance`, which move the predictions and the target
(`slungload.controllers.mpc.prediction`), and its swing rate replaces the estimate's.
The vehicle position and velocity and the swing angle stay the estimate's: all of the
observer's states follow its nominal pendulum, and under a wrong cable feeding them to
the MPC made the loop oscillate, with LQR fallbacks. Its swing rate is needed: the
pass-through estimator's finite difference of a 0.005 rad swing noise is about
0.35 rad/s of rate noise, which the nonlinear MPC rectifies into a mean downward
command (it uses the vertical acceleration on the pendulum), a height offset at the
nominal cable that no disturbance explains, which the observer's rate removes
(measured: docs/findings/design.md, "Offset-free MPC"). At steady state the rates are
zero and the estimate and the observer agree on the measured outputs, which is all the
offset-free argument needs (Pannocchia and Rawlings 2003, Thm. 1).

Solver failure (infeasible, iteration limit, a result violating a constraint) never
raises: the command falls back to the LQR action of the same weights clipped to the
rate bound and ``max_accel_mps2`` (a stabilising action within the input bounds that
needs no plan), and the step is counted in ``stats()["solver_failures"]``. A hard
swing bound makes a measured swing beyond it (an infeasible start, or the unmodelled
lag of the flight controller carrying the load past a planned bound) such a failure:
the fallback acts until a feasible plan exists again. A soft one (``swing_constraint =
"soft"``: the linear model, and the nonlinear one's real-time iteration) plans such a
state back within the bound instead, counted in ``stats()["swing_relaxed_steps"]``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from slungload.controllers.adaptation import AdaptationOptions, CertaintyEquivalence
from slungload.controllers.base import ControllerBase, check_estimate
from slungload.controllers.lqr import LQRController
from slungload.controllers.mpc.actuator import ActuatorStates, identify_actuator
from slungload.controllers.mpc.config import MPCOptions
from slungload.controllers.mpc.disturbance import DisturbanceObserver
from slungload.controllers.mpc.linear import LinearMPC
from slungload.controllers.mpc.prediction import horizontal_prediction, vertical_prediction
from slungload.controllers.mpc.preview import PreviewWindow
from slungload.controllers.registry import ControllerKind, register_controller
from slungload.estimate import Estimate
from slungload.plant.params import PlantParams
from slungload.reference import Reference

__all__ = [
    "MPCController",
]


class MPCController(CertaintyEquivalence, ControllerBase):
    """Constrained MPC with reference preview (see module docstring).

    Parameters
    ----------
    model : PlantParams
        The nominal parameters (never the true plant).
    control_dt_s : float
        The control period and prediction step (s).
    options : MPCOptions
        Horizon, model, weights, bounds, solvers.

    Attributes
    ----------
    lqr : LQRController
        Gives the terminal cost and the fallback action.
    backend : LinearMPC, RealTimeIterationMPC or NonlinearMPC
        The optimiser.
    """

    name = "mpc"
    nominal_state_names = None  # a solver's warm start and an observer: no declared vector

    def __init__(self, model: PlantParams, control_dt_s: float, options: MPCOptions = MPCOptions()) -> None:
        super().__init__(model, control_dt_s, options)
        self._step_change = (None if options.max_jerk_mps3 is None else options.max_jerk_mps3 * self.control_dt_s)
        # The flight controller's response depends on the vehicle alone: identified once, kept by every design.
        self._actuators = [None, None] if options.actuator_model == "none" else [
            identify_actuator(model, options.actuator_model, axis) for axis in (0, 2)]
        self.start_design(options.lqr.adaptation)
        self.observer = (DisturbanceObserver(self.horizontal, self.vertical, model.cable_length_m,
                                             options.observer_position_std_m, options.observer_swing_std_rad,
                                             options.observer_accel_psd_m2ps3, options.observer_disturbance_psd_m2ps5,
                                             options.observer_offset_psd_m2ps)
                         if options.offset_free else None)
        actuators = self._actuators
        self.actuator_states = ActuatorStates((actuators[0], actuators[0], actuators[1]), self.control_dt_s)
        n_h = self.horizontal.states
        # Where the four (two) plant states of each axis sit in the backend's state.
        self._plant_index = (np.arange(4), n_h + np.arange(4), 2 * n_h + np.arange(2))
        flat = options.lqr.feedforward == "flat"
        self._preview = PreviewWindow(options.horizon + (3 if flat else 2), self.control_dt_s)
        self._state = np.zeros(2 * n_h + self.vertical.states)
        self.disturbance = np.zeros(8)
        self.reset(np.random.default_rng(0))

    def design(self, model: PlantParams) -> None:
        """The LQR (terminal cost, fallback), the prediction models and the optimiser of
        `model`; a re-design keeps the solver statistics of the episode.

        Parameters
        ----------
        model : PlantParams
            The model to predict with (nominal or identified).
        """
        options = self.options
        lqr_options = options.lqr if self.adapter is None else dataclasses.replace(options.lqr,
                                                                                   adaptation=AdaptationOptions())
        self.lqr = LQRController(model, self.control_dt_s, lqr_options)
        self.horizontal = horizontal_prediction(model, self.control_dt_s, options.lqr, self.lqr.horizontal,
                                                self._actuators[0])
        self.vertical = vertical_prediction(model, self.control_dt_s, options.lqr, self.lqr.vertical,
                                            self._actuators[1])
        previous = getattr(self, "backend", None)
        if options.model == "linear":
            self.backend: Any = LinearMPC(self.horizontal, self.vertical, model.cable_length_m,
                                          model.gravity_mps2, self.control_dt_s, options.horizon,
                                          options.lqr.max_accel_mps2, math.radians(options.max_swing_deg),
                                          self._step_change, options.qp_solver, options.offset_free,
                                          options.swing_constraint == "soft", options.lqr.feedforward == "flat")
        elif options.nlp_scheme == "rti":
            from slungload.controllers.mpc.rti import RealTimeIterationMPC
            self.backend = RealTimeIterationMPC(model, self.horizontal, self.vertical, options, self.control_dt_s)
        else:
            from slungload.controllers.mpc.nonlinear import NonlinearMPC
            self.backend = NonlinearMPC(model, self.horizontal, self.vertical, options, self.control_dt_s)
        if previous is not None:
            self.backend.continue_statistics(previous)

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the previous command, the preview, the observer or actuator states and the
        statistics (MPC draws nothing).

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused.
        """
        self.restart_design()
        self._preview.clear()
        self._u_prev = np.zeros(3)
        self.disturbance[:] = 0.0
        self.actuator_states.reset()
        if self.observer is not None:
            self.observer.reset()
        self.solver_failures = 0
        self.backend.reset()

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """The gains of the LQR that gives the terminal cost and the fallback (`LQRController.gains`)."""
        return self.lqr.gains

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """`ControllerBase.act` without its bound: the plan holds ``max_accel_mps2`` as a
        constraint, to the solver's tolerance (``FEASIBILITY_TOL`` of the backends), and the
        fallback is bounded. The plan's step is sent as planned: the previous command the
        next plan starts from and the actuator states follow it."""
        check_estimate(estimate)
        return self.unclipped_command(t, estimate, reference)

    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The plan's first step at `t`, or the fallback on a solver failure
        (`ControllerBase.unclipped_command`); adaptive: after `adapt`, compensated for the
        identified mass and bounded (the plan and the next step's ``u_prev`` stay the
        vehicle acceleration planned)."""
        self.adapt(estimate)
        self._preview.update(t, reference)
        state = self._state
        (x, y, z), n_h = self._plant_index, self.horizontal.states
        for axis, index in enumerate((x, y)):
            state[index] = (estimate.quad_position_m[axis], estimate.quad_velocity_mps[axis],
                            estimate.swing_rad[axis], estimate.swing_rate_radps[axis])
        state[z] = estimate.quad_position_m[2], estimate.quad_velocity_mps[2]
        for axis, xi in enumerate(self.actuator_states.states):
            if xi is not None:
                start = (axis + 1) * n_h - xi.size if axis < 2 else state.size - xi.size
                state[start:start + xi.size] = xi
        if self.observer is not None:
            self.disturbance[:] = self.observer.update(estimate, self._u_prev)
            for axis, index in enumerate((x, y)):
                state[index[3]] = self.observer.swing_rate_radps(axis)
            u, ok = self.backend.solve(state, self._preview.data, self._u_prev, self.disturbance)
        else:
            u, ok = self.backend.solve(state, self._preview.data, self._u_prev)
        if not ok:
            self.solver_failures += 1
            u = self.fallback_action(state)
        self._u_prev = u
        self.actuator_states.advance(u)
        return u if self.adapter is None else self.bounded(self.thrust_compensated(u))

    def fallback_action(self, state: np.ndarray) -> np.ndarray:
        """The LQR action ``a - K (x - x_ref)`` for the current preview sample.

        Parameters
        ----------
        state : numpy.ndarray
            As in `LinearMPC.solve` (only its vehicle and swing states are used).

        Returns
        -------
        numpy.ndarray
            Command (3,) m/s^2, clipped to the rate bound (if any) and to ``max_accel_mps2``.
        """
        now, dt = self._preview, self.control_dt_s
        jerk = (now.acc[1] - now.acc[0]) / dt
        snap = None if self.options.lqr.feedforward != "flat" else ((now.acc[2] - now.acc[1]) / dt - jerk) / dt
        x, y, z = self._plant_index
        cmd = self.lqr.feedback_action(now.pos[0], now.vel[0], now.acc[0], jerk, np.stack([state[x], state[y]]),
                                       state[z], snap)
        if self._step_change is not None:
            cmd = np.clip(cmd, self._u_prev - self._step_change, self._u_prev + self._step_change)
        return self.bounded(cmd)

    def stats(self) -> dict[str, Any]:
        """The episode's solver statistics.

        Returns
        -------
        dict
            ``solver_failures`` (steps that fell back to the clipped LQR action),
            ``swing_relaxed_steps`` (plans that exceed the soft swing bound; 0 when it is
            hard), and the solver's own time per step, ``solver_us_median`` and
            ``solver_us_p99`` (us).
        """
        solve_us = np.asarray(self.backend.solve_ns, dtype=float) / 1e3
        return {
            "solver_failures": int(self.solver_failures),
            "swing_relaxed_steps": int(getattr(self.backend, "relaxed_steps", 0)),
            "solver_us_median": float(np.median(solve_us)) if solve_us.size else None,
            "solver_us_p99": float(np.percentile(solve_us, 99)) if solve_us.size else None,
        }


register_controller("mpc", ControllerKind(MPCController, MPCOptions))
