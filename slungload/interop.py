"""Controllers, estimators and the linear plant as python-control systems.

``import slungload.interop`` imports python-control (``control``, >= 0.10); nothing else in
slungload imports this module, so the lower layers stay free of it. It gives:

- `as_iosystem(controller)`: a discrete-time `control.NonlinearIOSystem` with sampling
  period ``dt`` = the control step, inputs `ESTIMATE_SIGNALS` then the reference signals
  (`reference_signal_names`), outputs `COMMAND_SIGNALS`, and as state the controller's
  internal state (`Controller.state_names`; none for a stateless controller);
- `as_iosystem(estimator)`: inputs `OBSERVATION_SIGNALS` then `COMMAND_SIGNALS`, outputs
  `ESTIMATE_SIGNALS`, state the estimator's (`Estimator.state_names`) followed by the
  command it will use at the next step (``cmd_prev_x``, ``cmd_prev_y``, ``cmd_prev_z``);
- `linear_plant_iosystem`: the three-axis linear plant with all 16 `ESTIMATE_SIGNALS` as
  outputs (`slungload.plant.linear_plant_statespace` is the `control.StateSpace` without
  the affine ``load_z``).

Signals are SI, world frame, z up, as in docs/conventions.md ("Frames and units", "The
python-control systems"); their names are those of ``trace.csv`` where it has them, so
`control.interconnect` connects a plant, an estimator and a controller by name.

Every call of a system's update or output function sets a private copy of the part to the
given state, runs the part's own ``act`` or ``update`` once and reads the state back: the
system computes exactly what the part computes, and the part handed in is never changed.
Its output at step ``k`` and its state at ``k + 1`` come from the same call, so the
update and output functions are pure functions of ``(t, x, u)``.

How a part exposes its state: ``state_names`` (one convention for controllers and
estimators, `slungload.state_interface`) names a vector of floats that ``get_state``
returns and ``set_state`` writes back. ``()`` declares a stateless controller (``pd``, ``lqr``, ``geometric``); ``pid``
and ``lqi`` expose their integrals ``xi`` (m s, ``integral_x_ms`` ...); the Kalman filter
and the UKF expose ``started``, the previous observation time and each filter's mean and
covariance; the pass-through estimator its last readings and rates. A part whose
``state_names`` is None has no system form and `as_iosystem` raises `TypeError`: ``lspi``
(its state is the learner's growing sample statistics, weights and exploration
generator, and its policy changes as it learns) and ``mpc`` (a solver warm-started from
its previous plan, and, with ``offset_free``, a disturbance observer) are such kinds, as
is any controller of your own until it declares its state.

The reference reaches a controller as its samples at ``t, t + dt, ..., t + n dt`` with ``n``
= `Controller.reference_preview_steps` (``lqr`` and ``lqi`` 1: their jerk is a forward
difference; ``geometric`` 2 with ``cable_feedforward``); a controller that samples it
anywhere else raises `ValueError` naming the time. `reference_signals` computes these
inputs from a `Reference`.

python-control interpolates a system's inputs between samples, so a NaN input (a dropped
sensor channel) leaks into the neighbouring step of `control.input_output_response`;
evaluate the system step by step (``sys.output``, ``sys.dynamics``) to feed dropouts.
"""

from __future__ import annotations

import copy
from typing import Any

import control
import numpy as np

from slungload.controllers.base import Controller
from slungload.estimate import Estimate
from slungload.estimation.base import Estimator
from slungload.plant.linear_plant import COMMAND_SIGNALS, LINEAR_STATES, MOTION_SIGNALS, linear_outputs, linear_plant
from slungload.plant.params import PlantParams
from slungload.plant.sensors import Observation
from slungload.reference import Reference, ReferenceSample

__all__ = [
    "COMMAND_SIGNALS", "ESTIMATE_SIGNALS", "OBSERVATION_SIGNALS", "as_iosystem", "controller_iosystem",
    "estimate_from_signals", "estimate_signals", "estimator_iosystem", "initial_state", "linear_plant_iosystem",
    "observation_signals", "reference_signal_names", "reference_signals",
]

ESTIMATE_SIGNALS = MOTION_SIGNALS
"""The 16 inputs of a controller system and outputs of an estimator system, an `Estimate`'s
fields in order (`slungload.plant.MOTION_SIGNALS`)."""

OBSERVATION_SIGNALS = tuple(f"obs_{name}" for name in MOTION_SIGNALS[:9] + ("swing_x", "swing_y"))
"""The 11 measured inputs of an estimator system, an `Observation`'s fields in order:
``obs_quad_*`` (m), ``obs_quad_v*`` (m/s), ``obs_load_*`` (m), ``obs_swing_x/y`` (rad)."""

_REFERENCE_FIELDS = ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az")
_CMD_PREV = ("cmd_prev_x", "cmd_prev_y", "cmd_prev_z")
_TIME_TOLERANCE = 1e-9


def reference_signal_names(preview_steps: int = 0) -> tuple[str, ...]:
    """Names of the reference inputs of a controller system.

    Parameters
    ----------
    preview_steps : int
        `Controller.reference_preview_steps` of the controller, >= 0.

    Returns
    -------
    tuple of str
        ``ref_x, ref_y, ref_z`` (m), ``ref_vx ...`` (m/s), ``ref_ax ...`` (m/s^2): the load
        reference at ``t``; then ``ref1_x ... ref1_az`` at ``t + dt``, up to ``ref<n>_*``.
    """
    names: list[str] = []
    for k in range(preview_steps + 1):
        prefix = "ref" if k == 0 else f"ref{k}"
        names += [f"{prefix}_{field}" for field in _REFERENCE_FIELDS]
    return tuple(names)


def reference_signals(reference: Reference, times_s: np.ndarray, dt_s: float, preview_steps: int = 0) -> np.ndarray:
    """The reference inputs (`reference_signal_names`) of a controller system at `times_s`.

    Parameters
    ----------
    reference : Reference
        The load reference.
    times_s : numpy.ndarray
        (N,) times (s).
    dt_s : float
        The control step (s).
    preview_steps : int
        How many steps ahead each column also holds (`Controller.reference_preview_steps`).

    Returns
    -------
    numpy.ndarray
        (9 (preview_steps + 1), N), SI, rows in the order of `reference_signal_names`.
    """
    columns = []
    for t in np.asarray(times_s, dtype=float):
        samples = [reference.sample(float(t) + k * dt_s) for k in range(preview_steps + 1)]
        columns.append(np.concatenate([np.concatenate([s.pos, s.vel, s.acc]) for s in samples]))
    return np.array(columns, dtype=float).reshape(-1, 9 * (preview_steps + 1)).T


def estimate_signals(estimate: Estimate) -> np.ndarray:
    """The `ESTIMATE_SIGNALS` (16,) of `estimate` (``swing_cov`` is not a signal)."""
    return np.concatenate([estimate.quad_position_m, estimate.quad_velocity_mps, estimate.load_position_m,
                           estimate.load_velocity_mps, estimate.swing_rad, estimate.swing_rate_radps]).astype(float)


def estimate_from_signals(t_s: float, values: np.ndarray) -> Estimate:
    """The `Estimate` at `t_s` (s) whose fields are the `ESTIMATE_SIGNALS` `values` (16,);
    its ``swing_cov`` is NaN (no covariance), as the pass-through estimator gives."""
    v = np.asarray(values, dtype=float)
    if v.shape != (len(ESTIMATE_SIGNALS),):
        raise ValueError(f"expected the {len(ESTIMATE_SIGNALS)} estimate signals, got shape {v.shape}")
    return Estimate(t_s=float(t_s), quad_position_m=v[0:3].copy(), quad_velocity_mps=v[3:6].copy(),
                    load_position_m=v[6:9].copy(), load_velocity_mps=v[9:12].copy(), swing_rad=v[12:14].copy(),
                    swing_rate_radps=v[14:16].copy(), swing_cov=np.full((2, 2), np.nan))


def observation_signals(observation: Observation) -> np.ndarray:
    """The `OBSERVATION_SIGNALS` (11,) of `observation` (NaN where a channel dropped)."""
    return np.concatenate([observation.quad_position_m, observation.quad_velocity_mps, observation.load_position_m,
                           observation.swing_rad]).astype(float)


def _observation_from_signals(t_s: float, values: np.ndarray) -> Observation:
    v = np.asarray(values, dtype=float)
    return Observation(t_s=float(t_s), quad_position_m=v[0:3].copy(), quad_velocity_mps=v[3:6].copy(),
                       load_position_m=v[6:9].copy(), swing_rad=v[9:11].copy())


class _SampledReference:
    """The reference a controller system sees at ``t``: its input samples at ``t + k dt``."""

    def __init__(self, t_s: float, dt_s: float, samples: np.ndarray) -> None:
        self._t_s, self._dt_s, self._samples = t_s, dt_s, samples

    def sample(self, t: float) -> ReferenceSample:
        steps = (t - self._t_s) / self._dt_s
        k = round(steps)
        if not (0 <= k < len(self._samples) and abs(steps - k) <= _TIME_TOLERANCE):
            raise ValueError(
                f"the controller sampled the reference at t = {self._t_s:g} s + {t - self._t_s:g} s; its system's "
                f"reference inputs hold t + k dt for k = 0..{len(self._samples) - 1} only "
                "(Controller.reference_preview_steps)")
        row = self._samples[k]
        return ReferenceSample(pos=row[0:3].copy(), vel=row[3:6].copy(), acc=row[6:9].copy())


def _control_step(part: Any, control_dt_s: float | None) -> float:
    dt = control_dt_s if control_dt_s is not None else getattr(part, "control_dt_s", None)
    if dt is None:
        raise TypeError(f"{type(part).__name__} keeps no control step: pass control_dt_s")
    if not dt > 0:
        raise ValueError(f"control_dt_s must be positive, got {dt!r}")
    return float(dt)


def _no_state_form(kind: str, part: Any) -> TypeError:
    return TypeError(f"{kind} {part.name!r} ({type(part).__name__}) has no python-control system form: it does not "
                     "declare its internal state as a vector (state_names is None; see slungload.interop)")


def controller_iosystem(controller: Controller, *, control_dt_s: float | None = None,
                        name: str | None = None) -> control.NonlinearIOSystem:
    """The discrete-time python-control system of `controller` (module docstring).

    Parameters
    ----------
    controller : Controller
        Any controller whose ``state_names`` is not None; the system works on a copy.
    control_dt_s : float, optional
        The sampling period (s); by default the controller's own ``control_dt_s``.
    name : str, optional
        The system's name; by default the controller's ``name``.

    Returns
    -------
    control.NonlinearIOSystem
        ``dt = control_dt_s``; inputs `ESTIMATE_SIGNALS` + ``reference_signal_names(
        controller.reference_preview_steps)``; outputs `COMMAND_SIGNALS` (m/s^2, the
        command ``act`` returns, clipped as it clips); states ``controller.state_names``.
        Its initial state is `initial_state` of the controller.

    Raises
    ------
    TypeError
        When the controller's state is not declared (``lspi``, ``mpc``).
    """
    if controller.state_names is None:
        raise _no_state_form("controller", controller)
    states = tuple(controller.state_names)
    preview = int(controller.reference_preview_steps)
    dt = _control_step(controller, control_dt_s)
    part = copy.deepcopy(controller)
    n_estimate = len(ESTIMATE_SIGNALS)

    def evaluate(t: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if states:
            part.set_state(np.asarray(x, dtype=float))
        reference = _SampledReference(float(t), dt, np.asarray(u[n_estimate:], dtype=float).reshape(preview + 1, 9))
        command = np.asarray(part.act(float(t), estimate_from_signals(t, u[:n_estimate]), reference), dtype=float)
        return part.get_state(), command

    return control.nlsys(
        (lambda t, x, u, params: evaluate(t, x, u)[0]) if states else None,
        lambda t, x, u, params: evaluate(t, x, u)[1],
        inputs=list(ESTIMATE_SIGNALS + reference_signal_names(preview)), outputs=list(COMMAND_SIGNALS),
        states=list(states) if states else None, dt=dt, name=name or controller.name,
    )


def estimator_iosystem(estimator: Estimator, *, control_dt_s: float | None = None,
                       name: str | None = None) -> control.NonlinearIOSystem:
    """The discrete-time python-control system of `estimator` (module docstring).

    At step ``k`` the output is the estimate ``update(observation_k, cmd_prev)`` returns,
    where ``cmd_prev`` (a state) is the command input of step ``k - 1``: the command applied
    since the previous observation, as in the closed loop. So the output does not depend
    on this step's command, and an estimator feeding a controller that feeds it back makes
    no algebraic loop.

    Parameters
    ----------
    estimator : Estimator
        Any estimator whose ``state_names`` is not None; the system works on a copy.
    control_dt_s : float, optional
        The sampling period (s), the time between observations; by default the
        estimator's own ``dt_s``.
    name : str, optional
        The system's name; by default the estimator's ``name``.

    Returns
    -------
    control.NonlinearIOSystem
        ``dt = control_dt_s``; inputs `OBSERVATION_SIGNALS` + `COMMAND_SIGNALS`; outputs
        `ESTIMATE_SIGNALS`; states ``estimator.state_names`` + ``cmd_prev_x, cmd_prev_y,
        cmd_prev_z`` (m/s^2). Its initial state is `initial_state` of the estimator.

    Raises
    ------
    TypeError
        When the estimator's state is not declared.
    """
    if estimator.state_names is None:
        raise _no_state_form("estimator", estimator)
    states = tuple(estimator.state_names) + _CMD_PREV
    dt = _control_step(estimator, control_dt_s)
    part = copy.deepcopy(estimator)
    n_obs = len(OBSERVATION_SIGNALS)

    def evaluate(t: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        part.set_state(x[:-3])
        estimate = part.update(_observation_from_signals(t, u[:n_obs]), x[-3:])
        return np.concatenate([part.get_state(), np.asarray(u[n_obs:], dtype=float)]), estimate_signals(estimate)

    return control.nlsys(
        lambda t, x, u, params: evaluate(t, x, u)[0], lambda t, x, u, params: evaluate(t, x, u)[1],
        inputs=list(OBSERVATION_SIGNALS + COMMAND_SIGNALS), outputs=list(ESTIMATE_SIGNALS), states=list(states),
        dt=dt, name=name or estimator.name,
    )


def as_iosystem(part: Controller | Estimator, *, control_dt_s: float | None = None,
                name: str | None = None) -> control.NonlinearIOSystem:
    """`controller_iosystem` or `estimator_iosystem` of `part`, whichever it is.

    Parameters
    ----------
    part : Controller or Estimator
        The controller or estimator.
    control_dt_s : float, optional
        The sampling period (s); by default the part's own control step.
    name : str, optional
        The system's name; by default the part's ``name``.

    Returns
    -------
    control.NonlinearIOSystem
        The discrete-time system (module docstring).

    Raises
    ------
    TypeError
        When `part` is neither, or its state is not declared.
    """
    if isinstance(part, Controller):
        return controller_iosystem(part, control_dt_s=control_dt_s, name=name)
    if isinstance(part, Estimator):
        return estimator_iosystem(part, control_dt_s=control_dt_s, name=name)
    raise TypeError(f"expected a Controller or an Estimator, got {type(part).__name__}")


def initial_state(part: Controller | Estimator) -> np.ndarray:
    """The state of `as_iosystem(part)` that matches `part` as it is now.

    Parameters
    ----------
    part : Controller or Estimator
        The controller or estimator (after ``reset`` for the start of an episode).

    Returns
    -------
    numpy.ndarray
        ``part.get_state()``, and for an estimator a zero previous command after it (the
        closed loop's first command is zero).
    """
    if isinstance(part, Estimator):
        return np.concatenate([part.get_state(), np.zeros(len(_CMD_PREV))])
    return np.asarray(part.get_state(), dtype=float)


def linear_plant_iosystem(params: PlantParams, dt_s: float, *, prefix: str = "",
                          name: str = "linear_plant") -> control.NonlinearIOSystem:
    """The three-axis linear plant (`slungload.plant.linear_plant`) with all 16 outputs.

    Parameters
    ----------
    params : PlantParams
        Nominal parameters.
    dt_s : float
        Sampling period (s), > 0.
    prefix : str
        Put before each output name: ``""`` feeds a controller system, ``"obs_"`` an
        estimator system (which reads the 11 `OBSERVATION_SIGNALS` of them).
    name : str
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        States `slungload.plant.LINEAR_STATES`, inputs `COMMAND_SIGNALS`, outputs
        `ESTIMATE_SIGNALS` (with `prefix`): ``C x + offset``, the linear model's outputs
        including the affine ``load_z = quad_z - L``.
    """
    plant = linear_plant(params, dt_s)
    return control.nlsys(
        lambda t, x, u, params: plant.Ad @ x + plant.Bd @ u, lambda t, x, u, params: linear_outputs(plant, x),
        inputs=list(COMMAND_SIGNALS), outputs=[prefix + signal for signal in ESTIMATE_SIGNALS],
        states=list(LINEAR_STATES), dt=float(dt_s), name=name,
    )
