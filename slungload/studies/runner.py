"""One episode of a scenario: its parts built from the scenario and flown by
`slungload.closed_loop.simulate` (docs/conventions.md "The control loop")."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slungload.closed_loop import TRACE_COLUMNS, Observer, Progress, episode_seeds, simulate
from slungload.controllers import Controller
from slungload.estimation import Estimator
from slungload.estimation.evaluation import ShadowRecorder, ShadowRun
from slungload.plant import Plant
from slungload.studies.scenario import Scenario
from slungload.trace_stream import TraceSink

__all__ = ["TRACE_COLUMNS", "EpisodeResult", "episode_seeds", "run_episode", "shadow_episode"]


@dataclass
class EpisodeResult:
    """What an episode produced.

    `trace` maps each of `TRACE_COLUMNS` to an array with one entry per control step
    (the state at ``t`` and the command held over ``[t, t + dt)``); `swing_cov` holds the
    estimator's (2, 2) swing covariance per step; `metrics` is the ``metrics.json`` content.

    Attributes
    ----------
    scenario : Scenario
        The scenario flown.
    trace : dict of str to numpy.ndarray
        Each of `TRACE_COLUMNS`, one entry per control step (SI, angles in rad); empty
        arrays when the episode streamed its trace to a sink.
    swing_cov : numpy.ndarray
        (steps, 2, 2) swing covariance of the estimate, rad^2.
    metrics : dict
        The ``metrics.json`` content.
    controller : Controller
        The controller flown (with what it learned).
    estimator : Estimator
        The estimator flown.
    """

    scenario: Scenario
    trace: dict[str, np.ndarray]
    swing_cov: np.ndarray
    metrics: dict[str, Any]
    controller: Controller
    estimator: Estimator


def run_episode(
    scenario: Scenario,
    *,
    controller: Controller | None = None,
    estimator: Estimator | None = None,
    plant: Plant | None = None,
    seed: int | None = None,
    observers: Sequence[Observer] = (),
    trace_sink: TraceSink | None = None,
    progress: Progress | None = None,
) -> EpisodeResult:
    """Run `scenario` to its end, or until the plant diverges (then ``diverged = true``).

    Parameters
    ----------
    scenario : Scenario
        The episode.
    controller : Controller, optional
        Built from the scenario if not given; a given one keeps what it has learned (pass
        one with ``learning=False`` to replay a policy).
    estimator : Estimator, optional
        Built from the scenario if not given.
    plant : Plant, optional
        Built from the scenario if not given.
    seed : int, optional
        Overrides ``scenario.seed``.
    observers : sequence of Observer
        Called at every control step (`slungload.closed_loop.simulate`).
    trace_sink : TraceSink, optional
        Stream the trace to this sink as the episode flies (`slungload.closed_loop.simulate`).
    progress : Progress, optional
        Called with the steps flown and the episode's steps as it flies.

    Returns
    -------
    EpisodeResult
        The trace (SI, angles in rad), swing covariance (rad^2), metrics and the parts flown.
    """
    seed = scenario.seed if seed is None else seed
    plant = plant or scenario.build_plant()
    controller = controller or scenario.build_controller()
    estimator = estimator or scenario.build_estimator()
    flown = simulate(plant, estimator, controller, scenario.reference(), duration_s=scenario.duration_s, seed=seed,
                     settle_s=scenario.settle_s, observers=observers, trace_sink=trace_sink, progress=progress)
    return EpisodeResult(scenario, flown.trace, flown.swing_cov, flown.metrics, controller, estimator)


def shadow_episode(scenario: Scenario, loop: Estimator, shadows: Sequence[Estimator] = (),
                   seed: int | None = None) -> ShadowRun:
    """Run `scenario` with `loop` feeding the controller and `shadows` watching.

    Every estimator sees the same observations and commands (`ShadowRecorder`), so
    their errors against the true swing compare like with like.

    Parameters
    ----------
    scenario : Scenario
        The episode; its plant, controller and reference are built from it.
    loop : Estimator
        The estimator whose estimate the controller acts on.
    shadows : sequence of Estimator
        Estimators that watch without acting.
    seed : int, optional
        Overrides ``scenario.seed`` (the streams as in `run_episode`).

    Returns
    -------
    ShadowRun
        Swing errors per estimator (loop first; rad, rad/s), the true swing and whether
        the plant diverged.
    """
    seed = scenario.seed if seed is None else seed
    recorder = ShadowRecorder(loop, shadows, episode_seeds(seed)[2])
    result = run_episode(scenario, estimator=recorder.loop, seed=seed, observers=[recorder])
    return recorder.result(diverged=bool(result.metrics["diverged"]))
