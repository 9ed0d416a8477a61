"""The closed loop: observe, estimate, act, step (docs/conventions.md, "The control loop").

`simulate` runs parts a user built (a `Plant`, an `Estimator`, a `Controller` and a
`Reference`) for a given time and returns the trace and the episode metrics; the
scenario runner (`slungload.studies.run_episode`) builds the parts from a scenario and
calls it.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slungload import compiled_loop
from slungload.controllers.base import Controller
from slungload.estimate import Estimate
from slungload.estimation.base import Estimator
from slungload.metrics import StreamedMetrics, episode_metrics
from slungload.plant.sensors import Observation
from slungload.plant.simulator import Plant
from slungload.reference import Reference
from slungload.trace import IDENTIFICATION_COLUMNS, TRACE_COLUMNS, check_in_memory, trace_columns
from slungload.trace_stream import CHUNK_STEPS, TraceSink

__all__ = ["TRACE_COLUMNS", "ClosedLoop", "Observer", "Progress", "Simulation", "check_flight", "episode_seeds",
           "loop_metrics", "simulate"]

Observer = Callable[[int, Observation, Estimate, np.ndarray, Plant], None]
"""Called at every control step ``k`` with the observation, the estimate made from it,
the command the controller returned (m/s^2) and the plant before it steps."""

Progress = Callable[[int, int], None]
"""Called as a flight goes with the control steps flown and the steps of the whole flight."""


@dataclass
class Simulation:
    """What `simulate` produced.

    Attributes
    ----------
    trace : dict
        Each of `TRACE_COLUMNS` as an array with one entry per control step (the state
        at ``t`` and the command held over ``[t, t + dt)``), then the
        `slungload.trace.IDENTIFICATION_COLUMNS` when the estimator identifies the model and
        the `slungload.trace.CABLE_COLUMNS` on the elastic cable; a flight that streamed its
        trace to a sink holds none here (empty arrays).
    swing_cov : numpy.ndarray
        The estimate's (2, 2) swing covariance per step (rad^2; none when streamed).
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

    With `chunk_steps`, the loop keeps the trace of that many steps only: `take_chunk`
    hands over the rows recorded since the last call (a caller streaming the trace calls
    it whenever `chunk_full`), and `result` is not available.

    Parameters
    ----------
    plant, estimator, controller, reference, duration_s, seed, settle_s, observers
        As for `simulate`.
    chunk_steps : int, optional
        Keep the trace of at most this many steps (None: the whole episode's, which
        `slungload.trace.check_in_memory` must allow).
    """

    def __init__(self, plant: Plant, estimator: Estimator, controller: Controller, reference: Reference, *,
                 duration_s: float, seed: int, settle_s: float = 0.0, observers: Sequence[Observer] = (),
                 chunk_steps: int | None = None) -> None:
        self.plant, self.estimator, self.controller, self.reference = plant, estimator, controller, reference
        self.seed, self.settle_s, self.observers = seed, settle_s, tuple(observers)
        self._identifies = bool(estimator.identifies)
        self.columns = trace_columns(self._identifies, plant.elastic_cable)
        """The trace's columns (`slungload.trace.trace_columns`)."""
        self.total_steps = check_flight(plant, duration_s, seed, settle_s)
        """Control steps in a full episode."""
        if chunk_steps is None:
            check_in_memory(self.total_steps, len(self.columns), duration_s)
        elif not (isinstance(chunk_steps, int) and chunk_steps >= 1):
            raise ValueError(f"chunk_steps must be an integer >= 1, got {chunk_steps!r}")
        self.chunk_steps = chunk_steps
        self.steps = 0
        """Control steps flown since `reset`."""

    def reset(self) -> None:
        """Reset the plant, estimator and controller from the streams of the seed (`episode_seeds`)."""
        n = self.total_steps if self.chunk_steps is None else min(self.total_steps, self.chunk_steps)
        self._data = np.full((n, len(self.columns)), np.nan)
        self._swing_cov = np.full((n, 2, 2), np.nan)
        self._step_ns = np.zeros(n, dtype=np.int64)
        self._filled = 0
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
        k, i, plant, reference = self.steps, self._filled, self.plant, self.reference
        t = plant.t
        started = time.perf_counter_ns()
        command = np.asarray(self.controller.act(t, estimate, reference), dtype=float)
        self._step_ns[i] = time.perf_counter_ns() - started
        _fill_row(self._data[i], t, reference.sample(t).pos, plant, estimate, command, self._identifies)
        self._swing_cov[i] = estimate.swing_cov
        for observer in self.observers:
            observer(k, self._observation, estimate, command, plant)
        self.steps = k + 1
        self._filled = i + 1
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
        return dict(zip(self.columns, self._data[self._filled - 1].tolist(), strict=True))

    @property
    def chunk_full(self) -> bool:
        """The trace kept holds `chunk_steps` rows: `take_chunk` before the next step."""
        return self._filled == len(self._data)

    def take_chunk(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rows recorded since the last call, and forget them.

        Returns
        -------
        tuple of numpy.ndarray
            The trace rows (steps, len(`columns`)), the swing covariances (steps, 2, 2,
            rad^2) and each ``Controller.act``'s wall time (steps,) ns: views, valid until
            the next step.
        """
        filled, self._filled = self._filled, 0
        return self._data[:filled], self._swing_cov[:filled], self._step_ns[:filled]

    def result(self) -> Simulation:
        """The trace and metrics of the steps flown so far.

        Returns
        -------
        Simulation
            What `simulate` returns for these steps.
        """
        if self.chunk_steps is not None:
            raise ValueError("a ClosedLoop with chunk_steps keeps no whole trace: take_chunk hands it over")
        steps, plant = self.steps, self.plant
        data = self._data[:steps]
        trace = {name: data[:, i].copy() for i, name in enumerate(self.columns)}
        metrics = loop_metrics(trace, self._step_ns[:steps] / 1e3, plant, self.estimator, self.controller,
                               settle_s=self.settle_s, seed=self.seed)
        return Simulation(trace, self._swing_cov[:steps].copy(), metrics)


def check_flight(plant: Plant, duration_s: Any, seed: Any, settle_s: Any) -> int:
    """Refuse flight arguments `simulate` cannot fly, in one line naming the value.

    Parameters
    ----------
    plant : Plant
        The plant (its control period sets the steps).
    duration_s, seed, settle_s
        As for `simulate`: a finite time >= 0 s, an integer >= 0, a finite time >= 0 s.

    Returns
    -------
    int
        The flight's control steps, ``round(duration_s / control_dt_s)``.
    """
    if not isinstance(plant, Plant):
        raise ValueError(f"plant must be a slungload.plant.Plant, got {plant!r}")
    for name, value in (("duration_s", duration_s), ("settle_s", settle_s)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be a finite number >= 0 s, got {value!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return round(float(duration_s) / plant.control_dt_s)


def simulate(plant: Plant, estimator: Estimator, controller: Controller, reference: Reference, *,
             duration_s: float, seed: int, settle_s: float = 0.0,
             observers: Sequence[Observer] = (), trace_sink: TraceSink | None = None,
             progress: Progress | None = None, chunk_steps: int = CHUNK_STEPS) -> Simulation:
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

    A flight whose trace would not fit in memory (`slungload.trace.check_in_memory`: over
    `slungload.trace.MAX_TRACE_BYTES`) is refused unless it streams: with `trace_sink`,
    the trace goes to the sink `chunk_steps` steps at a time as the flight runs
    (`slungload.trace_stream.TraceWriter` writes ``trace.csv``), memory stays that of a
    chunk, and the metrics are summed over the chunks (`slungload.metrics.StreamedMetrics`).
    The rows are those of the in-memory trace, bit for bit.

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
        Flight time, s (finite, >= 0).
    seed : int
        The episode seed (>= 0).
    settle_s : float
        Metrics "after settle" count the steps from this time on, s (finite, >= 0).
    observers : sequence of Observer
        Called at every step with the observation, estimate, command and plant.
    trace_sink : TraceSink, optional
        Stream the trace to this sink (`slungload.trace_stream.TraceSink`) instead of
        returning it.
    progress : Progress, optional
        Called with the steps flown and the flight's steps, every `chunk_steps` steps
        (the flight then runs in chunks; its numbers are the same).
    chunk_steps : int
        Control steps per chunk of a streamed flight or of `progress`.

    Returns
    -------
    Simulation
        The trace (SI, angles in rad; empty when streamed), the swing covariance per step
        (rad^2) and the metrics.
    """
    n = check_flight(plant, duration_s, seed, settle_s)
    if isinstance(chunk_steps, bool) or not isinstance(chunk_steps, int) or chunk_steps < 1:
        raise ValueError(f"chunk_steps must be an integer >= 1, got {chunk_steps!r}")
    observers = tuple(observers)
    if not all(callable(observer) for observer in observers):
        raise ValueError(f"observers must be callables, got {observers!r}")
    columns = trace_columns(bool(estimator.identifies), plant.elastic_cable)
    if trace_sink is None:
        check_in_memory(n, len(columns), duration_s)
    if trace_sink is not None or progress is not None:
        return _simulate_chunked(plant, estimator, controller, reference, n, duration_s, seed, settle_s, observers,
                                 trace_sink, progress, chunk_steps)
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


class _Chunks:
    """Takes a chunked flight's chunks: to the sink and the streamed metrics, or kept for one trace."""

    def __init__(self, columns: tuple[str, ...], sink: TraceSink | None, progress: Progress | None, total: int,
                 settle_s: float) -> None:
        self.columns, self.sink, self.progress, self.total = columns, sink, progress, total
        self.metrics = StreamedMetrics(settle_s) if sink is not None else None
        self.kept: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.steps = 0
        if sink is not None:
            sink.open(columns)

    def __call__(self, rows: np.ndarray, swing_cov: np.ndarray, step_ns: np.ndarray) -> None:
        if self.sink is not None and self.metrics is not None:
            self.sink.write(rows)
            self.metrics.add({name: rows[:, i] for i, name in enumerate(self.columns)}, step_ns / 1e3)
        else:
            self.kept.append((rows.copy(), swing_cov.copy(), step_ns.copy()))
        self.steps += len(rows)
        if self.progress is not None:
            self.progress(self.steps, self.total)

    def result(self, plant: Plant, estimator: Estimator, controller: Controller, seed: int,
               settle_s: float) -> Simulation:
        if self.sink is not None and self.metrics is not None:
            self.sink.close()
            metrics = self.metrics.metrics(slack_fraction=plant.slack_fraction, diverged=plant.diverged,
                                           controller=controller.name, seed=seed)
            _add_part_metrics(metrics, plant, estimator, controller)
            empty = np.empty((0, len(self.columns)))
            return Simulation({name: empty[:, i] for i, name in enumerate(self.columns)}, np.empty((0, 2, 2)),
                              metrics)
        data = np.concatenate([rows for rows, _, _ in self.kept]) if self.kept else np.empty((0, len(self.columns)))
        swing_cov = np.concatenate([cov for _, cov, _ in self.kept]) if self.kept else np.empty((0, 2, 2))
        step_ns = np.concatenate([ns for _, _, ns in self.kept]) if self.kept else np.empty(0, dtype=np.int64)
        trace = {name: data[:, i].copy() for i, name in enumerate(self.columns)}
        return Simulation(trace, swing_cov, loop_metrics(trace, step_ns / 1e3, plant, estimator, controller,
                                                         settle_s=settle_s, seed=seed))


def _simulate_chunked(plant: Plant, estimator: Estimator, controller: Controller, reference: Reference, n: int,
                      duration_s: float, seed: int, settle_s: float, observers: tuple[Observer, ...],
                      sink: TraceSink | None, progress: Progress | None, chunk_steps: int) -> Simulation:
    """`simulate` a chunk at a time: the compiled loop's `fly_chunked`, or `ClosedLoop` with `chunk_steps`."""
    if n > 0 and compiled_loop.applies(plant, estimator, observers):
        chunks = _Chunks(TRACE_COLUMNS, sink, progress, n, settle_s)
        compiled_loop.fly_chunked(plant, estimator, controller, reference, n, *episode_seeds(seed), chunk_steps,
                                  chunks)
        return chunks.result(plant, estimator, controller, seed, settle_s)
    loop = ClosedLoop(plant, estimator, controller, reference, duration_s=duration_s, seed=seed, settle_s=settle_s,
                      observers=observers, chunk_steps=chunk_steps)
    chunks = _Chunks(loop.columns, sink, progress, n, settle_s)
    loop.reset()
    while not loop.done:
        loop.advance(loop.estimate())
        if loop.chunk_full:
            chunks(*loop.take_chunk())
    rows, swing_cov, step_ns = loop.take_chunk()
    if len(rows):
        chunks(rows, swing_cov, step_ns)
    return chunks.result(plant, estimator, controller, seed, settle_s)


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
    _add_part_metrics(metrics, plant, estimator, controller)
    return metrics


def _add_part_metrics(metrics: dict[str, Any], plant: Plant, estimator: Estimator, controller: Controller) -> None:
    metrics["estimator"] = estimator.name
    if plant.elastic_cable:
        metrics["slack_time_s"] = plant.slack_time_s
        metrics["cable_switches"] = plant.cable_switches
    if plant.diverged:
        metrics["divergence_reason"] = plant.divergence_reason
    metrics.update(controller.stats())
