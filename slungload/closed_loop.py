"""The closed loop: observe, estimate, act, step (docs/conventions.md, "The control loop").

`simulate` runs parts a user built (a `Plant`, an `Estimator`, a `Controller` and a
`Reference`) for a given time and returns the trace and the episode metrics; the
scenario runner (`slungload.studies.run_episode`) builds the parts from a scenario and
calls it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slungload import compiled_loop
from slungload.controllers.base import Controller
from slungload.estimate import Estimate
from slungload.estimation.base import Estimator
from slungload.metrics import episode_metrics
from slungload.plant.sensors import Observation
from slungload.plant.simulator import Plant
from slungload.reference import Reference
from slungload.trace import IDENTIFICATION_COLUMNS, TRACE_COLUMNS, trace_columns

__all__ = ["TRACE_COLUMNS", "ClosedLoop", "Observer", "Simulation", "episode_seeds", "loop_metrics", "simulate"]

Observer = Callable[[int, Observation, Estimate, np.ndarray, Plant], None]
"""Called at every control step ``k`` with the observation, the estimate made from it,
the command the controller returned (m/s^2) and the plant before it steps."""


@dataclass
class Simulation:
    """What `simulate` produced.

    Attributes
    ----------
    trace : dict
        Each of `TRACE_COLUMNS` as an array with one entry per control step (the state
        at ``t`` and the command held over ``[t, t + dt)``), then the
        `slungload.trace.IDENTIFICATION_COLUMNS` when the estimator identifies the model and
        the `slungload.trace.CABLE_COLUMNS` on the elastic cable.
    swing_cov : numpy.ndarray
        The estimate's (2, 2) swing covariance per step (rad^2).
    metrics : dict
        The ``metrics.json`` content (`slungload.metrics.episode_metrics`, the estimator's
        name, the controller's `stats`, and ``divergence_reason`` if it diverged).
    """

    trace: dict[str, np.ndarray]
    swing_cov: np.ndarray
    metrics: dict[str, Any]


def episode_seeds(seed: int) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """Independent Generators for the plant (sensors, gusts), the controller and the
    estimator, from one seed.

    Parameters
    ----------
    seed : int
        The episode seed.

    Returns
    -------
    tuple of numpy.random.Generator
        The plant's, the controller's and the estimator's generators (spawned
        `numpy.random.SeedSequence` children 0, 1, 2: a child depends on its index only, so
        the first two are the streams of the plant and the controller before the
        estimator's was added).
    """
    plant_seq, controller_seq, estimator_seq = np.random.SeedSequence(seed).spawn(3)
    return np.random.default_rng(plant_seq), np.random.default_rng(controller_seq), np.random.default_rng(estimator_seq)


class ClosedLoop:
    """One episode of the closed loop, a step at a time: what `simulate` runs, for a
    caller that acts between steps (`slungload.envs.SlungLoadEnv`).

    `reset` resets the parts; then each control step is `estimate` (the estimator
    turns the latest observation and the command held before it into an `Estimate`)
    followed by `advance` (the controller acts on that estimate, the step is recorded
    and observed, the plant holds the command), until `done`. `result` gives what
    `simulate` returns.

    Parameters
    ----------
    plant, estimator, controller, reference, duration_s, seed, settle_s, observers
        As for `simulate`.
    """

    def __init__(self, plant: Plant, estimator: Estimator, controller: Controller, reference: Reference, *,
                 duration_s: float, seed: int, settle_s: float = 0.0, observers: Sequence[Observer] = ()) -> None:
        self.plant, self.estimator, self.controller, self.reference = plant, estimator, controller, reference
        self.seed, self.settle_s, self.observers = seed, settle_s, tuple(observers)
        self._identifies = bool(estimator.identifies)
        self.columns = trace_columns(self._identifies, plant.elastic_cable)
        """The trace's columns (`slungload.trace.trace_columns`)."""
        self.total_steps = round(duration_s / plant.control_dt_s)
        """Control steps in a full episode."""
        self.steps = 0
        """Control steps flown since `reset`."""

    def reset(self) -> None:
        """Reset the plant, estimator and controller from the streams of the seed (`episode_seeds`)."""
        n = self.total_steps
        self._data = np.full((n, len(self.columns)), np.nan)
        self._swing_cov = np.full((n, 2, 2), np.nan)
        self._step_ns = np.zeros(n, dtype=np.int64)
        plant_rng, controller_rng, estimator_rng = episode_seeds(self.seed)
        self._observation = self.plant.reset(plant_rng)
        self.estimator.reset(estimator_rng)
        self.controller.reset(controller_rng)
        self.command = np.zeros(3)
        """The command held over the last step flown (m/s^2; zeros before the first)."""
        self.steps = 0

    @property
    def done(self) -> bool:
        """The episode is over: every step flown, or the plant diverged."""
        return self.steps >= self.total_steps or self.plant.diverged

    def estimate(self) -> Estimate:
        """The estimate from the latest observation and the command held before it.

        Returns
        -------
        Estimate
            The estimator's output for the current step.
        """
        return self.estimator.update(self._observation, self.command)

    def advance(self, estimate: Estimate) -> None:
        """Fly one control step on `estimate`: the controller's command, held for a control
        period (`last_row` is then the step's trace row).

        Parameters
        ----------
        estimate : Estimate
            What the controller acts on (`estimate` of this step).
        """
        k, plant, reference = self.steps, self.plant, self.reference
        t = plant.t
        started = time.perf_counter_ns()
        command = np.asarray(self.controller.act(t, estimate, reference), dtype=float)
        self._step_ns[k] = time.perf_counter_ns() - started
        _fill_row(self._data[k], t, reference.sample(t).pos, plant, estimate, command, self._identifies)
        self._swing_cov[k] = estimate.swing_cov
        for observer in self.observers:
            observer(k, self._observation, estimate, command, plant)
        self.steps = k + 1
        self.command = command
        self._observation = plant.step(command)

    def last_row(self) -> dict[str, float]:
        """The trace row of the last step flown.

        Returns
        -------
        dict
            Each of `columns` (SI, angles in rad): the state at the step's start, the
            command held over it.
        """
        return dict(zip(self.columns, self._data[self.steps - 1].tolist(), strict=True))

    def result(self) -> Simulation:
        """The trace and metrics of the steps flown so far.

        Returns
        -------
        Simulation
            What `simulate` returns for these steps.
        """
        steps, plant = self.steps, self.plant
        data = self._data[:steps]
        trace = {name: data[:, i].copy() for i, name in enumerate(self.columns)}
        metrics = loop_metrics(trace, self._step_ns[:steps] / 1e3, plant, self.estimator, self.controller,
                               settle_s=self.settle_s, seed=self.seed)
        return Simulation(trace, self._swing_cov[:steps].copy(), metrics)


def simulate(plant: Plant, estimator: Estimator, controller: Controller, reference: Reference, *,
             duration_s: float, seed: int, settle_s: float = 0.0,
             observers: Sequence[Observer] = ()) -> Simulation:
    """Fly `controller` with `estimator` on `plant` along `reference`.

    The flight lasts `duration_s`, or until the plant diverges (then
    ``metrics["diverged"]`` is true). The plant draws its noise and gusts, the controller
    and the estimator their random numbers, from three independent streams of `seed`
    (`episode_seeds`). The parts are reset first; a controller keeps what it learned in
    earlier episodes (pass one with ``learning = False`` to replay a policy).

    When `slungload.compiled_loop.applies` (the stock sensors, wind model and stepper, the
    pass-through estimator, no observer), all but the controller runs in one compiled
    call per step (`slungload.compiled_loop.fly`); otherwise `ClosedLoop` calls each part
    in turn in Python. Both give the same numbers (docs/conventions.md, "The control loop").

    Parameters
    ----------
    plant : Plant
        The true vehicle and load (its control period sets the step).
    estimator : Estimator
        Turns each observation into the estimate the controller acts on.
    controller : Controller
        Returns the acceleration command (m/s^2) at each step.
    reference : Reference
        The load trajectory to track.
    duration_s : float
        Flight time, s.
    seed : int
        The episode seed.
    settle_s : float
        Metrics "after settle" count the steps from this time on, s.
    observers : sequence of Observer
        Called at every step with the observation, estimate, command and plant.

    Returns
    -------
    Simulation
        The trace (SI, angles in rad), the swing covariance per step (rad^2) and the metrics.
    """
    n = round(duration_s / plant.control_dt_s)
    if n > 0 and compiled_loop.applies(plant, estimator, observers):
        data, swing_cov, step_ns = compiled_loop.fly(plant, estimator, controller, reference, n, *episode_seeds(seed))
        trace = {name: data[:, i].copy() for i, name in enumerate(TRACE_COLUMNS)}
        return Simulation(trace, swing_cov, loop_metrics(trace, step_ns / 1e3, plant, estimator, controller,
                                                         settle_s=settle_s, seed=seed))
    loop = ClosedLoop(plant, estimator, controller, reference, duration_s=duration_s, seed=seed, settle_s=settle_s,
                      observers=observers)
    loop.reset()
    while not loop.done:
        loop.advance(loop.estimate())
    return loop.result()


def _fill_row(row: np.ndarray, t: float, ref_pos: np.ndarray, plant: Plant, estimate: Estimate,
              command: np.ndarray, identifies: bool) -> None:
    """One trace row: the state at ``t`` and the command held over the step, then what the
    estimate identified when the estimator `identifies`, then the elastic cable's stretch and
    tension."""
    state = plant.true_state
    row[0] = t
    row[1:4] = ref_pos
    row[4:7] = state[0:3]
    row[7:10] = plant.quad_position_m
    row[10:12] = plant.swing_rad
    row[12:14] = estimate.swing_rad
    row[14:17] = command
    row[17] = float(np.linalg.norm(ref_pos - state[0:3]))
    if identifies:
        found = estimate.identified
        row[len(TRACE_COLUMNS):len(TRACE_COLUMNS) + len(IDENTIFICATION_COLUMNS)] = np.nan if found is None else (
            found.cable_length_m, found.cable_length_var_m2, found.load_mass_kg, found.load_mass_var_kg2)
    if plant.elastic_cable:
        row[-2:] = plant.cable_state()


def loop_metrics(trace: dict[str, np.ndarray], step_us: np.ndarray, plant: Plant, estimator: Estimator,
                 controller: Controller, *, settle_s: float, seed: int) -> dict[str, Any]:
    """The ``metrics.json`` of an episode flown: `episode_metrics`, the estimator's name, the
    divergence reason and the controller's stats.

    Parameters
    ----------
    trace : dict
        The episode's trace (`TRACE_COLUMNS`, arrays of one entry per step).
    step_us : numpy.ndarray
        Each step's controller time, us.
    plant, estimator, controller
        The parts after the episode.
    settle_s : float
        Metrics "after settle" count the steps from this time on, s.
    seed : int
        The episode seed.

    Returns
    -------
    dict
        What `Simulation.metrics` holds.
    """
    metrics = episode_metrics(
        trace, settle_s=settle_s, step_us=step_us, slack_fraction=plant.slack_fraction,
        diverged=plant.diverged, controller=controller.name, seed=seed,
    )
    metrics["estimator"] = estimator.name
    if plant.elastic_cable:
        metrics["slack_time_s"] = plant.slack_time_s
        metrics["cable_switches"] = plant.cable_switches
    if plant.diverged:
        metrics["divergence_reason"] = plant.divergence_reason
    metrics.update(controller.stats())
    return metrics
