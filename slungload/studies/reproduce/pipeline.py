"""`reproduce(out)`: plan every flight, run them (in parallel if asked), judge the claims,
write the figures, ``claims.md`` and ``numbers.json``.

Protocols (Palunko, Faust, Cruz, Tapia and Fierro, ICRA 2013): the paper's claim is
online learning, so the first protocol is one flight learning from scratch; the second,
reported apart, freezes the policy after `LEARNING_EPISODES` learning episodes and
records a replay. Each is judged on the tuning scenario and on the held-out one.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slungload.metrics import vehicle_path_gap_m
from slungload.studies.reproduce import claims as judge
from slungload.studies.reproduce import figures
from slungload.studies.reproduce.claims import Claim
from slungload.studies.reproduce.claims_table import write_claims
from slungload.studies.reproduce.experiments import (
    Trial,
    TrialResult,
    TrialRunner,
    base_trials,
    learned_trials,
    step_timing,
)
from slungload.studies.reproduce.protocol import (
    HELD_OUT_SCENARIOS,
    JUDGING_SEEDS,
    LEARNING_EPISODES,
    PAPER_STEP_US,
    TUNING_SCENARIOS,
    with_judging_noise,
)
from slungload.studies.scenario import Scenario, load_scenario

__all__ = [
    "MAX_ERROR_M", "PATH_DIFFERENCE_M", "RESUME_RATIO", "TAIL_S", "ReproduceOptions", "Reproduction", "reproduce",
]

MAX_ERROR_M = 0.05
"""The paper's "a few centimetres" of load error after 15 s, taken as 5 cm."""
PATH_DIFFERENCE_M = 0.15
"""The paper's Fig. 7: vehicle paths of simulation and real flight differ by under 15 cm."""
RESUME_RATIO = 1.5
"""Tracking resumes: xy rms error over the last 10 s at most 1.5x its value before the change."""
TAIL_S = 10.0


@dataclass(frozen=True)
class ReproduceOptions:
    """How much `reproduce` runs. `seeds`: judged seeds ``0 .. seeds - 1`` (>= 2, for the
    t intervals); `learning_episodes` before the frozen replay; `duration_s` replaces
    every scenario's duration (None: the scenarios' 40 s; at least 30 s so that the last
    10 s follow the cable change at 20 s); `timing_steps` timed control steps;
    `workers` processes; `progress` a tqdm bar on stderr.

    Attributes
    ----------
    seeds : int
        Judged seeds.
    learning_episodes : int
        Learning episodes before the frozen replay.
    duration_s : float or None
        Every scenario's duration, s (None: their own).
    timing_steps : int
        Timed control steps.
    workers : int
        Processes.
    progress : bool
        Show a progress bar.
    """

    seeds: int = len(JUDGING_SEEDS)
    learning_episodes: int = LEARNING_EPISODES
    duration_s: float | None = None
    timing_steps: int = 10_000
    workers: int = 1
    progress: bool = False

    def __post_init__(self) -> None:
        for name, low in (("seeds", 2), ("learning_episodes", 1), ("timing_steps", 1), ("workers", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if self.duration_s is not None and not (isinstance(self.duration_s, (int, float))
                                                and not isinstance(self.duration_s, bool) and self.duration_s >= 30):
            raise ValueError(f"duration_s must be a number >= 30 s, got {self.duration_s!r}")

    @classmethod
    def quick(cls, workers: int = 1, progress: bool = False) -> ReproduceOptions:
        """A reduced check of the whole protocol (2 seeds, 1 learning episode, 30 s, 1,000
        timed steps): its verdicts are not the paper's claims.

        Parameters
        ----------
        workers : int
            Local processes for the flights.
        progress : bool
            Show progress bars on stderr.

        Returns
        -------
        ReproduceOptions
            The reduced options.
        """
        return cls(seeds=2, learning_episodes=1, duration_s=30.0, timing_steps=1000, workers=workers,
                   progress=progress)

    @property
    def judged_seeds(self) -> tuple[int, ...]:
        """The seeds every claim is judged on."""
        return tuple(range(self.seeds))

    @property
    def reduced(self) -> bool:
        """Whether this is less than the full protocol."""
        return self != ReproduceOptions(workers=self.workers, progress=self.progress)


@dataclass
class Reproduction:
    """What `reproduce` measured: the claims, the numbers behind them, what ran and how long.

    Attributes
    ----------
    claims : list of Claim
        The judged claims.
    numbers : dict
        The numbers behind them (``numbers.json``).
    noise_added : list of str
        Scenarios that got `LIGHT_NOISE` for judging.
    options : ReproduceOptions
        What ran.
    flights : int
        Episodes flown.
    wall_s : float
        Wall time, s.
    """

    claims: list[Claim] = field(default_factory=list)
    numbers: dict[str, Any] = field(default_factory=dict)
    noise_added: list[str] = field(default_factory=list)
    options: ReproduceOptions = field(default_factory=ReproduceOptions)
    flights: int = 0
    wall_s: float = 0.0


def _judged(name: str, options: ReproduceOptions, rep: Reproduction) -> Scenario:
    scenario, added = with_judging_noise(load_scenario(name))
    if added:
        rep.noise_added.append(name)
    if options.duration_s is not None:
        scenario = scenario.replace(duration_s=float(options.duration_s))
    return scenario


def _seeds_text(seeds: tuple[int, ...]) -> str:
    return f"seeds {seeds[0]}-{seeds[-1]}"


def _values(results: list[TrialResult], key: str) -> list[float | None]:
    return [r.metrics[key] for r in results]


def _per_seed(learner: list[TrialResult], base: list[TrialResult]) -> list[dict[str, Any]]:
    keys = ("rms_error_after_settle_m", "max_error_after_settle_m", "rms_swing_deg", "diverged")
    return [{"seed": a.metrics["seed"], **{f"learner_{k}": a.metrics[k] for k in keys},
             **{f"base_{k}": b.metrics[k] for k in keys}} for a, b in zip(learner, base, strict=True)]


def _noise_cable_measures(trace: dict[str, np.ndarray], scenario: Scenario) -> dict[str, float]:
    event = scenario.events[0]
    t, xy = trace["t"], figures.xy_error_m(trace)
    after = trace["err"][t >= event.t_s]
    before = xy[(t >= scenario.settle_s) & (t < event.t_s)]
    late = xy[t >= scenario.duration_s - TAIL_S]
    diverged = late.size == 0 or after.size == 0
    return {"max_error_after_event_m": float("nan") if diverged else float(after.max()),
            "xy_rms_before_event_m": float(np.sqrt(np.mean(before ** 2))) if before.size else float("nan"),
            "xy_rms_last_10s_m": float("nan") if diverged else float(np.sqrt(np.mean(late ** 2)))}


_TRAJECTORIES = (*TUNING_SCENARIOS, *HELD_OUT_SCENARIOS)
_SCENARIOS = (*_TRAJECTORIES, "paper_noise_cable", "paper_lissajous", "paper_lissajous_real")


def _plan(judged: dict[str, Scenario], seeds: tuple[int, ...], episodes: int) -> dict[str, list[Trial]]:
    """Every flight, grouped by what it measures. Bases do not learn: one base group per
    scenario serves both protocols."""
    plan: dict[str, list[Trial]] = {}
    for name in _TRAJECTORIES:
        plan[f"{name}/online"] = learned_trials(judged[name], seeds, 0, f"Fig. 5 {name}: learner online")
        plan[f"{name}/base"] = base_trials(judged[name], seeds, f"Fig. 5 {name}: base")
        plan[f"{name}/frozen"] = learned_trials(judged[name], seeds, episodes, f"Fig. 5 {name}: learner frozen")
    noise_cable = judged["paper_noise_cable"]
    plan["noise_cable/online"] = learned_trials(noise_cable, seeds, 0, "Fig. 6 noise, cable change: learner")
    plan["noise_cable/base"] = base_trials(noise_cable, seeds, "Fig. 6 noise, cable change: base")
    sim, real = judged["paper_lissajous"], judged["paper_lissajous_real"]
    # The paper's Fig. 7 policy is learned in simulation: one flight from scratch, then frozen.
    plan["sim_to_real/learner"] = learned_trials(sim, seeds, 1, "Fig. 7 sim-to-real: learner", real)
    plan["sim_to_real/base"] = base_trials(sim, seeds, "Fig. 7 sim-to-real: base", real)
    return plan


def _run_plan(plan: dict[str, list[Trial]], timed: Scenario, options: ReproduceOptions
              ) -> tuple[dict[str, list[TrialResult]], dict[str, float]]:
    """Results of every group of `plan` and the step timing of `timed`'s controller (after
    the flights, so that no worker shares the cores with it)."""
    trials = [trial for group in plan.values() for trial in group]
    with TrialRunner(options.workers, options.progress, total=len(trials) + 1) as runner:
        flat = runner.run(trials)
        label = f"Timing: {options.timing_steps:,} steps"
        runner.describe(label)
        timing = step_timing(timed, options.timing_steps)
        runner.advance(label)
    results: dict[str, list[TrialResult]] = {}
    position = 0
    for key, group in plan.items():
        results[key] = flat[position:position + len(group)]
        position += len(group)
    return results, timing


def reproduce(out: str | Path, options: ReproduceOptions = ReproduceOptions()) -> Reproduction:
    """Fly every protocol (module docstring), judge the claims, write figures, ``claims.md``
    and ``numbers.json``.

    Parameters
    ----------
    out : str or pathlib.Path
        The output folder (docs/conventions.md "Reproduce output folder").
    options : ReproduceOptions
        Seeds, episodes and timing budget.

    Returns
    -------
    Reproduction
        The claims with their verdicts and the numbers behind them.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a folder")
    (out / "figures").mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    rep = Reproduction(options=options)
    seeds = options.judged_seeds
    judged = {name: _judged(name, options, rep) for name in _SCENARIOS}
    plan = _plan(judged, seeds, options.learning_episodes)
    results, timing = _run_plan(plan, judged[TUNING_SCENARIOS[0]], options)
    rep.flights = sum(1 + len(t.learn_seeds) + (t.replay is not None) for group in plan.values() for t in group)
    for name in _TRAJECTORIES:
        _trajectory(rep, name, judged[name], results, out)
    _noise_cable(rep, judged["paper_noise_cable"], results["noise_cable/online"], results["noise_cable/base"],
                 seeds, out)
    _sim_to_real(rep, results["sim_to_real/learner"], results["sim_to_real/base"], seeds, out)
    rep.numbers["timing"] = timing
    rep.claims.append(judge.timing_claim(
        f"{TUNING_SCENARIOS[0]}'s tracker learning, {options.timing_steps:,} steps in one process "
        "(the base: its PD alone)", timing, PAPER_STEP_US))
    rep.wall_s = time.perf_counter() - started
    write_claims(rep, out / "claims.md")
    (out / "numbers.json").write_text(json.dumps(rep.numbers, indent=1, sort_keys=True, default=str) + "\n")
    return rep


def _trajectory(rep: Reproduction, name: str, scenario: Scenario, results: dict[str, list[TrialResult]],
                out: Path) -> None:
    """Fig. 4 and 5 claims and figures of one trajectory, online and frozen."""
    seeds, episodes = rep.options.judged_seeds, rep.options.learning_episodes
    online, base, frozen = results[f"{name}/online"], results[f"{name}/base"], results[f"{name}/frozen"]
    noise = "light noise added" if name in rep.noise_added else "its own noise"
    for protocol, learner in (("online: one flight learning from scratch", online),
                              (f"frozen after {episodes} learning episodes", frozen)):
        where = f"{name} ({noise}), {protocol}, {_seeds_text(seeds)}"
        rep.claims.append(judge.within_claim(
            "Fig. 5: max load error for t >= 15 s within a few cm (<= 5 cm) in every trial",
            "within a few centimetres (3 trials)", where, _values(learner, "max_error_after_settle_m"),
            _values(base, "max_error_after_settle_m"), MAX_ERROR_M))
        rep.claims.append(judge.improvement_claim(
            where, (_values(learner, "rms_error_after_settle_m"), _values(base, "rms_error_after_settle_m")),
            (_values(learner, "rms_swing_deg"), _values(base, "rms_swing_deg"))))
    rep.numbers[name] = {"online": _per_seed(online, base), "frozen": _per_seed(frozen, base)}
    held_out = " (held out: never tuned on)" if name in HELD_OUT_SCENARIOS else ""
    shown = seeds[:3]
    n = len(shown)
    figures.flight_figure(online[0].trace, base[0].trace,
                          f"{name}{held_out}: online, one flight from scratch, seed {seeds[0]}",
                          scenario.settle_s, out / "figures" / f"fig4_{name}_online.png")
    figures.trials_figure([r.trace for r in online[:n]], [r.trace for r in base[:n]], shown,
                          f"Fig. 5 (first protocol): {name}{held_out}, {n} of {len(seeds)} trials, "
                          "online from scratch", scenario.settle_s, out / "figures" / f"fig5a_{name}_trials_online.png")
    figures.trials_figure([r.trace for r in frozen[:n]], [r.trace for r in base[:n]], shown,
                          f"Fig. 5 (second protocol): {name}{held_out}, frozen after {episodes} "
                          "learning episodes", scenario.settle_s, out / "figures" / f"fig5b_{name}_trials_frozen.png")


def _noise_cable(rep: Reproduction, scenario: Scenario, online: list[TrialResult], base: list[TrialResult],
                 seeds: tuple[int, ...], out: Path) -> None:
    event = scenario.events[0]
    delta_l = abs(scenario.plant.cable_length_m - float(event.cable_length_m or scenario.plant.cable_length_m))
    bound = delta_l + MAX_ERROR_M
    measures = {kind: [_noise_cable_measures(r.trace, scenario) for r in group]
                for kind, group in (("learner", online), ("base", base))}
    rep.numbers["paper_noise_cable"] = {"bound_m": bound, **measures}
    where = f"paper_noise_cable (its own noise), online: one flight learning from scratch, {_seeds_text(seeds)}"
    rep.claims.append(judge.within_claim(
        f"Fig. 6: noisy swing and position and a cable change at t = {event.t_s:.0f} s: the load error after the "
        f"change stays bounded (<= |dL| + 5 cm = {bound * 100:.0f} cm; the base lifts the vehicle by the nominal "
        f"cable, so |dL| = {delta_l * 100:.0f} cm stays as height error) in every trial", "bounded", where,
        [m["max_error_after_event_m"] for m in measures["learner"]],
        [m["max_error_after_event_m"] for m in measures["base"]], bound))
    ratios = {kind: [m["xy_rms_last_10s_m"] / m["xy_rms_before_event_m"] for m in group]
              for kind, group in measures.items()}
    rep.claims.append(judge.within_claim(
        f"Fig. 6: tracking resumes after the change: xy rms error over the last {TAIL_S:.0f} s <= "
        f"{RESUME_RATIO}x its value in [15, {event.t_s:.0f}) s, in every trial", "tracking resumes", where,
        ratios["learner"], ratios["base"], RESUME_RATIO, 1.0, "x"))
    figures.noise_cable_figure(online[0].trace, base[0].trace, event.t_s,
                               f"Fig. 6: noisy swing and position, cable change at t = {event.t_s:.0f} s; online, "
                               f"seed {seeds[0]}", out / "figures" / "fig6_noise_cable.png")


def _sim_to_real(rep: Reproduction, learner: list[TrialResult], base: list[TrialResult], seeds: tuple[int, ...],
                 out: Path) -> None:
    def gaps(group: list[TrialResult]) -> list[float | None]:
        out_gaps: list[float | None] = []
        for r in group:
            assert r.replay_trace is not None and r.replay_metrics is not None
            broken = r.metrics["diverged"] or r.replay_metrics["diverged"]
            out_gaps.append(None if broken else float(vehicle_path_gap_m(r.trace, r.replay_trace).max()))
        return out_gaps

    learner_gaps, base_gaps = gaps(learner), gaps(base)
    rep.numbers["sim_to_real_max_path_difference_m"] = {"learner": learner_gaps, "base": base_gaps}
    noise = ", ".join(f"light noise added to {name}" for name in ("paper_lissajous", "paper_lissajous_real")
                      if name in rep.noise_added) or "their own noise"
    where = (f"paper_lissajous -> paper_lissajous_real ({noise}), learned in one flight from scratch, then frozen "
             f"and replayed on both plants, {_seeds_text(seeds)}")
    rep.claims.append(judge.within_claim(
        "Fig. 7: the policy learned in simulation, replayed on the 'real' plant, flies the vehicle path "
        "simulation predicted (max difference < 15 cm) in every trial", "differences under 15 cm", where,
        learner_gaps, base_gaps, PATH_DIFFERENCE_M))
    first, first_base = learner[0], base[0]
    assert first.replay_trace is not None and first_base.replay_trace is not None
    figures.sim_to_real_figure(first.trace, first.replay_trace, first_base.trace, first_base.replay_trace,
                               f"Fig. 7: learned in simulation, frozen, replayed; seed {seeds[0]}",
                               out / "figures" / "fig7_sim_to_real.png")
