"""The flights `slungload reproduce` records: trials, run serially or in processes, with progress.

A `Trial` is one recorded flight of one controller: optionally after learning episodes
(then frozen, ``learning = False``) and optionally replayed on a second scenario (the
sim-to-real protocol of the paper's Fig. 7). `run_trial` is a pure function of its
trial, so `TrialRunner` can run independent trials in worker processes; results come
back in the order the trials were given.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slungload.controllers.lspi import LSPITracker
from slungload.estimate import Estimate
from slungload.studies.executor import freeze
from slungload.studies.reproduce.protocol import LEARNING_SEED_BASE, learning_off, learning_seeds, with_controller
from slungload.studies.runner import run_episode
from slungload.studies.scenario import Scenario, load_scenario

__all__ = [
    "CLAIM_TESTS_SEED_BASE", "Trial", "TrialResult", "TrialRunner", "base_trials", "comparison_numbers",
    "learned_trials", "learning_comparison", "line_trials", "replayed_estimates", "run_trial", "step_timing",
]


@dataclass(frozen=True)
class Trial:
    """One recorded flight: `scenario` (its controller included) with episode `seed`.

    `learn_seeds`: learning episodes flown first with the same controller, which is then
    frozen for the recorded flight (empty: the recorded flight learns online from
    scratch). `replay`: a scenario the frozen controller then also flies with `seed`
    (the "real" plant of sim-to-real). `label`: the claim it serves (progress display).

    Attributes
    ----------
    scenario : Scenario
        What is flown, its controller included.
    seed : int
        The recorded flight's episode seed.
    learn_seeds : tuple of int
        Seeds of the learning episodes flown first.
    replay : Scenario or None
        Where the frozen controller also flies.
    label : str
        The claim it serves.
    """

    scenario: Scenario
    seed: int
    learn_seeds: tuple[int, ...] = ()
    replay: Scenario | None = None
    label: str = ""


@dataclass
class TrialResult:
    """What a trial recorded: the flight's metrics and trace (`run_episode`), and the replay's.

    Attributes
    ----------
    metrics : dict
        The recorded flight's ``metrics.json`` content.
    trace : dict of str to numpy.ndarray
        Its trace (SI, angles in rad).
    replay_metrics : dict or None
        The replay's metrics.
    replay_trace : dict of str to numpy.ndarray or None
        The replay's trace.
    """

    metrics: dict[str, Any]
    trace: dict[str, np.ndarray]
    replay_metrics: dict[str, Any] | None = None
    replay_trace: dict[str, np.ndarray] | None = None


def run_trial(trial: Trial) -> TrialResult:
    """Fly a trial (`Trial`).

    Parameters
    ----------
    trial : Trial
        What to fly.

    Returns
    -------
    TrialResult
        Its metrics and traces.
    """
    controller = trial.scenario.build_controller()
    for seed in trial.learn_seeds:
        run_episode(trial.scenario, controller=controller, seed=seed)
    if trial.learn_seeds or trial.replay is not None:
        freeze(controller)
    flight = run_episode(trial.scenario, controller=controller, seed=trial.seed)
    out = TrialResult(flight.metrics, flight.trace)
    if trial.replay is not None:
        replay = run_episode(trial.replay, controller=controller, seed=trial.seed)
        out.replay_metrics, out.replay_trace = replay.metrics, replay.trace
    return out


def _ignore_sigint() -> None:
    # Ctrl-C is the main process's to handle; it cancels the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@dataclass
class TrialRunner:
    """Runs trials in this process (``workers = 1``) or in that many processes, with a tqdm
    bar on stderr (runs done of `total`, and the claim being measured) when `progress`.

    Attributes
    ----------
    workers : int
        Processes (1: this one).
    progress : bool
        Show the bar.
    total : int
        Units of work the bar counts to.
    done : int
        Units done so far.
    """

    workers: int = 1
    progress: bool = False
    total: int = 0
    done: int = field(default=0, init=False)
    _bar: Any = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ValueError(f"--workers must be an integer >= 1, got {self.workers!r}")

    def __enter__(self) -> TrialRunner:
        from tqdm import tqdm

        self._bar = tqdm(total=self.total or None, unit="run", file=sys.stderr, disable=not self.progress,
                         dynamic_ncols=True, smoothing=0.1)
        return self

    def __exit__(self, *exc: Any) -> None:
        self._bar.close()

    def describe(self, label: str) -> None:
        """Show the claim being measured on the bar.

        Parameters
        ----------
        label : str
            The claim.
        """
        if self._bar is not None:
            self._bar.set_description_str(label[:60], refresh=True)

    def advance(self, label: str) -> None:
        """Count one more unit of work done.

        Parameters
        ----------
        label : str
            The claim it served.
        """
        self.done += 1
        if self._bar is not None:
            self.describe(label)
            self._bar.update(1)

    def run(self, trials: Sequence[Trial]) -> list[TrialResult]:
        """Fly trials.

        Parameters
        ----------
        trials : sequence of Trial
            What to fly.

        Returns
        -------
        list of TrialResult
            The results, in the trials' order.
        """
        if self.workers == 1 or len(trials) < 2:
            results = []
            for trial in trials:
                self.describe(trial.label)
                results.append(run_trial(trial))
                self.advance(trial.label)
            return results
        out: list[TrialResult | None] = [None] * len(trials)
        pool = cf.ProcessPoolExecutor(max_workers=min(self.workers, len(trials)), initializer=_ignore_sigint)
        try:
            futures = {pool.submit(run_trial, trial): i for i, trial in enumerate(trials)}
            for future in cf.as_completed(futures):
                i = futures[future]
                out[i] = future.result()
                self.advance(trials[i].label)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()
        return [r for r in out if r is not None]


def learned_trials(scenario: Scenario, seeds: Sequence[int], learn_episodes: int, label: str = "",
                   replay: Scenario | None = None, seed_base: int = LEARNING_SEED_BASE) -> list[Trial]:
    """One trial per seed of `scenario`'s controller.

    Parameters
    ----------
    scenario : Scenario
        The scenario, flown by its learning controller.
    seeds : sequence of int
        The judged seeds.
    learn_episodes : int
        0: online from scratch; else frozen after that many learning episodes.
    label : str
        The claim the trials serve.
    replay : Scenario, optional
        Where the frozen policy is replayed (default: `scenario`).
    seed_base : int
        Offset of the learning episodes' seeds (`learning_seeds`).

    Returns
    -------
    list of Trial
        One per seed.
    """
    return [Trial(scenario, seed, learning_seeds(seed, learn_episodes, seed_base), replay, label) for seed in seeds]


CLAIM_TESTS_SEED_BASE = 100
"""Learning seeds ``100 + 10 seed + k`` of `line_trials` and `learning_comparison`, which
``tests/test_lspi_claims.py`` was written against; `reproduce` judges with `LEARNING_SEED_BASE`."""


def base_trials(scenario: Scenario, seeds: Sequence[int], label: str = "",
                replay: Scenario | None = None) -> list[Trial]:
    """One trial per seed of `scenario` flown by its learner's base with learning off.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    seeds : sequence of int
        The judged seeds.
    label : str
        The claim the trials serve.
    replay : Scenario, optional
        Where the base is flown (default: `scenario`).

    Returns
    -------
    list of Trial
        One per seed.
    """
    base_replay = None if replay is None else learning_off(replay)
    return [Trial(learning_off(scenario), seed, (), base_replay, label) for seed in seeds]


def _scenario(scenario: str | Scenario) -> Scenario:
    return load_scenario(scenario) if isinstance(scenario, str) else scenario


def line_trials(seeds: Sequence[int], kind: str = "lspi", scenario: str | Scenario = "paper_line",
                options: Mapping[str, Any] | None = None, learn_episodes: int = 0,
                seed_base: int = CLAIM_TESTS_SEED_BASE) -> list[TrialResult]:
    """One flight per seed of `scenario` (as given: no noise is added) with a fresh controller.

    Parameters
    ----------
    seeds : sequence of int
        The seeds.
    kind : str
        The controller kind.
    scenario : str or Scenario
        The scenario or a shipped scenario's name.
    options : mapping, optional
        The controller's options (the scenario's when `kind` is its controller).
    learn_episodes : int
        0: online from scratch; else frozen after that many learning episodes with seeds
        ``seed_base + 10 seed + k``.
    seed_base : int
        Offset of the learning episodes' seeds.

    Returns
    -------
    list of TrialResult
        One per seed.
    """
    base = _scenario(scenario)
    if options is None and kind == base.controller_kind:
        options = base.controller_options
    flown = with_controller(base, kind, options)
    episodes = learn_episodes if kind == "lspi" else 0
    return TrialRunner().run(learned_trials(flown, seeds, episodes, seed_base=seed_base))


def comparison_numbers(learner: Sequence[TrialResult], base: Sequence[TrialResult]) -> dict[str, Any]:
    """The learner against its base on the same seeds.

    Parameters
    ----------
    learner : sequence of TrialResult
        The learner's flights.
    base : sequence of TrialResult
        Its base's flights, same seeds and order.

    Returns
    -------
    dict
        Per-seed and mean ``rms_error_after_settle_m`` (m), ``rms_swing_deg`` (deg) and
        ``max_error_after_settle_m`` (m) of the learner (``"lspi"``) and its base
        (``"pd"``), the relative improvement of each mean (positive: the learner better)
        and ``diverged``.
    """
    out: dict[str, Any] = {}
    for key in ("rms_error_after_settle_m", "rms_swing_deg", "max_error_after_settle_m"):
        a = [_finite(r.metrics[key]) for r in learner]
        b = [_finite(r.metrics[key]) for r in base]
        out[key] = {"lspi": a, "pd": b, "lspi_mean": float(np.mean(a)), "pd_mean": float(np.mean(b)),
                    "improvement": float(1.0 - np.mean(a) / np.mean(b))}
    out["diverged"] = any(r.metrics["diverged"] for r in learner)
    return out


def _finite(value: float | None) -> float:
    return float("nan") if value is None else float(value)


def learning_comparison(seeds: Sequence[int], scenario: str | Scenario = "paper_line",
                        options: Mapping[str, Any] | None = None, learn_episodes: int = 0,
                        seed_base: int = CLAIM_TESTS_SEED_BASE) -> dict[str, Any]:
    """LSPI against its base with learning off, on the same scenario and seeds.

    Parameters
    ----------
    seeds : sequence of int
        The seeds.
    scenario : str or Scenario
        The scenario or a shipped scenario's name.
    options : mapping, optional
        Tracker options (default: the scenario's).
    learn_episodes : int
        0: online; else frozen after that many learning episodes (`line_trials`).
    seed_base : int
        Offset of the learning episodes' seeds.

    Returns
    -------
    dict
        `comparison_numbers` of the two.
    """
    base = _scenario(scenario)
    flown = with_controller(base, "lspi", base.controller_options if options is None else options)
    runner = TrialRunner()
    learner = runner.run(learned_trials(flown, seeds, learn_episodes, seed_base=seed_base))
    return comparison_numbers(learner, runner.run(base_trials(flown, seeds)))


def replayed_estimates(scenario: Scenario) -> list[Estimate]:
    """Estimates built from the true states of one flight of `scenario` with learning off (seed 0).

    The replayed input of `step_timing` and the LSPI benchmark: every step's true vehicle
    and load positions and swing angles, zero rates, no covariance.

    Parameters
    ----------
    scenario : Scenario
        The scenario flown.

    Returns
    -------
    list of Estimate
        One per control step (positions m, swing rad, rates zero, covariance NaN).
    """
    trace = run_episode(learning_off(scenario), seed=0).trace
    out = []
    for k in range(len(trace["t"])):
        quad = np.array([trace["quad_x"][k], trace["quad_y"][k], trace["quad_z"][k]])
        load = np.array([trace["load_x"][k], trace["load_y"][k], trace["load_z"][k]])
        swing = np.array([trace["swing_x"][k], trace["swing_y"][k]])
        out.append(Estimate(trace["t"][k], quad, np.zeros(3), load, np.zeros(3), swing, np.zeros(2),
                            np.full((2, 2), np.nan)))
    return out


def step_timing(scenario: str | Scenario = "paper_line", steps: int = 10_000) -> dict[str, float]:
    """Time calls of ``act`` of the scenario's controller and of its base with learning off.

    The calls replay the estimates of one flight. Each does everything a real step does
    (for LSPI: basis, statistics update, the solve every K_theta steps, the exact argmax,
    the base).

    Parameters
    ----------
    scenario : str or Scenario
        The scenario or a shipped scenario's name.
    steps : int
        Calls timed, at least 1.

    Returns
    -------
    dict
        Per-step ``mean_us``, ``median_us``, ``p99_us`` (us) and ``total_s`` (s) of the
        controller, the same with a ``base_`` prefix for its base, the basis size ``n`` of
        one LSPI agent, and ``load_average`` (the machine's 1-minute load average when
        timing began: other processes on the cores inflate the mean and the tail).
    """
    if steps < 1:
        raise ValueError(f"timing steps must be >= 1, got {steps}")
    flown = _scenario(scenario)
    estimates = replayed_estimates(flown)
    reference = flown.reference()
    out: dict[str, float] = {"load_average": float(os.getloadavg()[0])}
    for prefix, controller_scenario in (("", flown), ("base_", learning_off(flown))):
        controller = controller_scenario.build_controller()
        controller.reset(np.random.default_rng(0))
        times = np.empty(steps)
        for k in range(steps):
            estimate = estimates[k % len(estimates)]
            started = time.perf_counter_ns()
            controller.act(estimate.t_s, estimate, reference)
            times[k] = time.perf_counter_ns() - started
        us = times / 1e3
        out.update({f"{prefix}mean_us": float(np.mean(us)), f"{prefix}median_us": float(np.median(us)),
                    f"{prefix}p99_us": float(np.percentile(us, 99)), f"{prefix}total_s": float(np.sum(us) / 1e6)})
        if isinstance(controller, LSPITracker):
            out["n"] = int(controller.agent.basis.n)
    return out
