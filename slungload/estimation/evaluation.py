"""Score estimators against the true swing on one closed-loop episode.

One estimator closes the loop (the controller acts on its estimate); others may run in
its shadow on the very same observations and commands, so that their errors compare
like with like. `ShadowRecorder` is an observer of the closed loop
(`slungload.closed_loop.simulate`, docs/conventions.md "The control loop"): it never
imports the loop, so this module stays in the estimation layer; a scenario's episode is
scored by `slungload.studies.shadow_episode`.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slungload.estimation.base import Estimate, Estimator
from slungload.plant.sensors import Observation
from slungload.plant.simulator import Plant

__all__ = ["ShadowRecorder", "ShadowRun", "SwingErrors", "TimedEstimator"]


@dataclass(frozen=True)
class SwingErrors:
    """Per-step swing errors of one estimator (estimate minus truth).

    Attributes
    ----------
    name : str
        The estimator's name.
    swing_rad : numpy.ndarray
        Swing-angle error per step and axis, shape (steps, 2), rad.
    swing_rate_radps : numpy.ndarray
        Swing-rate error per step and axis, shape (steps, 2), rad/s.
    update_us_median : float
        Median time of one `Estimator.update` call, us.
    """

    name: str
    swing_rad: np.ndarray
    swing_rate_radps: np.ndarray
    update_us_median: float

    def swing_rms_rad(self, skip: int = 0) -> float:
        """RMS swing-angle error over both axes.

        Parameters
        ----------
        skip : int
            Steps left out at the start.

        Returns
        -------
        float
            The RMS error over the steps from `skip` on, rad.
        """
        return float(np.sqrt(np.mean(self.swing_rad[skip:] ** 2)))

    def rate_rms_radps(self, skip: int = 0) -> float:
        """RMS swing-rate error over both axes.

        Parameters
        ----------
        skip : int
            Steps left out at the start.

        Returns
        -------
        float
            The RMS error over the steps from `skip` on, rad/s.
        """
        return float(np.sqrt(np.mean(self.swing_rate_radps[skip:] ** 2)))


@dataclass(frozen=True)
class ShadowRun:
    """What a `ShadowRecorder` measured over one episode.

    Attributes
    ----------
    errors : tuple of SwingErrors
        One per estimator, the loop estimator first, then the shadows in order.
    true_swing_rad : numpy.ndarray
        The true swing angles per step, shape (steps, 2), rad.
    true_swing_rate_radps : numpy.ndarray
        The true swing rates per step, shape (steps, 2), rad/s.
    steps : int
        Control steps flown.
    diverged : bool
        Whether the plant diverged.
    """

    errors: tuple[SwingErrors, ...]
    true_swing_rad: np.ndarray
    true_swing_rate_radps: np.ndarray
    steps: int
    diverged: bool


class TimedEstimator(Estimator):
    """An estimator that records how long each `update` of the one it wraps takes.

    Parameters
    ----------
    inner : Estimator
        The estimator to run; its name and estimates pass through unchanged.
    """

    def __init__(self, inner: Estimator) -> None:
        self.inner = inner
        self.name = inner.name
        self.update_ns: list[int] = []

    def reset(self, rng: np.random.Generator) -> None:
        """Reset the wrapped estimator and forget the recorded times.

        Parameters
        ----------
        rng : numpy.random.Generator
            Passed to the wrapped estimator.
        """
        self.inner.reset(rng)
        self.update_ns = []

    def update(self, observation: Observation, command: np.ndarray) -> Estimate:
        """The wrapped estimator's estimate, timing the call.

        Parameters
        ----------
        observation : Observation
            The sensor reading.
        command : numpy.ndarray
            (3,) acceleration command applied since the previous observation, m/s^2.

        Returns
        -------
        Estimate
            What the wrapped estimator returned.
        """
        started = time.perf_counter_ns()
        estimate = self.inner.update(observation, command)
        self.update_ns.append(time.perf_counter_ns() - started)
        return estimate


class ShadowRecorder:
    """A closed-loop observer that records the true swing, the loop estimator's
    estimate and the estimates of `shadows` fed the same observations and commands.

    Fly `loop` (the wrapped loop estimator, which times its updates) as the loop's
    estimator and pass the recorder among the observers; `result` then gives the errors.

    Parameters
    ----------
    loop : Estimator
        The estimator whose estimate the controller acts on.
    shadows : sequence of Estimator
        Estimators that watch; they are reset at the first step.
    rng : numpy.random.Generator
        The loop estimator's stream (`slungload.closed_loop.episode_seeds`): each shadow is
        reset with a copy of it, so it draws what it would draw in the loop.
    """

    def __init__(self, loop: Estimator, shadows: Sequence[Estimator], rng: np.random.Generator) -> None:
        self.loop = TimedEstimator(loop)
        self.shadows = tuple(TimedEstimator(s) for s in shadows)
        self._rng = copy.deepcopy(rng)
        self._start()

    def _start(self) -> None:
        for shadow in self.shadows:
            shadow.reset(copy.deepcopy(self._rng))
        self._previous_command = np.zeros(3)
        self._truth: list[np.ndarray] = []
        self._estimates: list[list[np.ndarray]] = [[] for _ in range(1 + len(self.shadows))]

    def __call__(self, k: int, observation: Observation, estimate: Estimate, command: np.ndarray,
                 plant: Plant) -> None:
        """Record step `k` (the closed loop's `Observer` signature).

        Parameters
        ----------
        k : int
            The control step; 0 starts a new episode.
        observation : Observation
            What the sensors read at step `k`.
        estimate : Estimate
            The loop estimator's estimate from `observation`.
        command : numpy.ndarray
            (3,) command the controller returned at step `k`, m/s^2.
        plant : Plant
            The plant before it steps (its true state is the truth).
        """
        if k == 0:
            self._start()
        self._truth.append(np.concatenate([plant.swing_rad, plant.swing_rate_radps]))
        estimates = [estimate, *(s.update(observation, self._previous_command) for s in self.shadows)]
        for record, made in zip(self._estimates, estimates, strict=True):
            record.append(np.concatenate([made.swing_rad, made.swing_rate_radps]))
        self._previous_command = np.array(command, dtype=float)

    def result(self, diverged: bool) -> ShadowRun:
        """The errors of every estimator over the steps recorded.

        Parameters
        ----------
        diverged : bool
            Whether the plant diverged (the closed loop's ``metrics["diverged"]``).

        Returns
        -------
        ShadowRun
            Errors per estimator (loop first) and the true swing, rad and rad/s.
        """
        truth = np.array(self._truth).reshape(-1, 4)
        errors = []
        for timed, record in zip((self.loop, *self.shadows), self._estimates, strict=True):
            error = np.array(record).reshape(-1, 4) - truth
            errors.append(SwingErrors(timed.name, error[:, :2], error[:, 2:],
                                      float(np.median(timed.update_ns) / 1e3)))
        return ShadowRun(tuple(errors), truth[:, :2], truth[:, 2:], len(truth), diverged)
