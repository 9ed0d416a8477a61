"""Speed of the online-LSPI tracker: one three-agent control step with everything in it.

``lspi_step_us`` is the median over 10,000 calls of a learning `LSPITracker.act` with
the tracker's default options (kind "lspi", n = 27 per agent); the ``_paper_line``
figures time the paper scenarios' tracker (with rates, n = 108). Each call holds
everything: the PD base and the reference sample, the basis, the statistics update,
the guarded solve amortised over K_theta = 7 steps, the exact argmax, exploration, on
the estimates of a recorded episode; the paper reports 56 us per step in Matlab. Also: the agent step
alone for n = 27, 45 and 126 basis functions per agent, and where the time goes; and
``lspi_step_us_<variant>`` / ``lspi_step_us_mean_<variant>`` (median and mean over 3,000
calls) of the default tracker with each extension of `OPTION_VARIANTS` (a sample window
of 200 or 1000 transitions, OU exploration, the quadratic Q basis, the rate and extra
inputs). The window variants pay for rebuilding Lambda every K_theta steps, which the
mean shows and the median (six steps in seven) mostly does not.

The tracker's step runs compiled by default (`slungload.controllers.lspi.compiled`:
one call of a compiled extension a step). ``lspi_compiled_*`` compares it, in one run,
with the interpreted step (``step = "interpreted"``: the per-part SX kernels in CasADi's
virtual machine, the statistics update in NumPy and the LAPACK solve, kept selectable):
both trackers replay the same estimates in alternating blocks of 500 calls, so both see
the same load on the machine. Figures per path (median, mean, p99 in us),
``lspi_compiled_mean_ratio`` (compiled mean over interpreted mean),
``lspi_compiled_mean_over_median`` (the solve's tail: the mean over the median), the
same for the paper scenarios' tracker (``_paper_line``), the machine's 1-minute load
average when the comparison began, and the commit of the code measured.

With ``SLUNGLOAD_BENCH_BASELINE`` naming another checkout of slungload (say a worktree of
an earlier commit), ``lspi_step_*_baseline`` time that checkout's default tracker the
same way (`step_timing`, 10,000 calls) in a subprocess, alternating with this code's
over three rounds; ``lspi_step_mean_ratio_baseline`` is the median over the rounds of
this code's mean over the baseline's mean in the same round.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from slungload.bench.baseline import BASELINE_ENV, commit_of, run_in_checkout
from slungload.controllers.lspi import ChebyshevBasis, LSPIAgent, LSPIAgentOptions, LSPITracker
from slungload.studies.reproduce import step_timing, with_controller
from slungload.studies.reproduce.experiments import replayed_estimates
from slungload.studies.scenario import load_scenario

__all__ = ["OPTION_VARIANTS", "against_baseline", "run", "tracker_timing"]

# label -> (state orders of the two variables, action order): n = (M + 1) (N_1 + 1) (N_2 + 1).
# M = 2 runs the SX kernel; "45_M4" is the general-M NumPy path (derivative roots).
_SIZES = {"27": ((2, 2), 2), "45": ((4, 2), 2), "126": ((6, 5), 2), "45_M4": ((2, 2), 4)}


# label -> tracker options (on the default tracker): one figure pair per extension.
OPTION_VARIANTS: dict[str, dict[str, Any]] = {
    "window200": {"window": 200},
    "window1000": {"window": 1000},
    "ou_exploration": {"exploration": "ou", "eps_min": 0.1},
    "quadratic": {"basis": "quadratic"},
    "rates_inputs": {"use_rates": True, "use_reference_acceleration": True, "use_error_integral": True,
                     "rate_order": 1},
    "quadratic_rates_inputs": {"basis": "quadratic", "use_rates": True, "use_reference_acceleration": True,
                               "use_error_integral": True},
}


def _agent(state_order: tuple[int, int], action_order: int) -> LSPIAgent:
    hi = np.array([[0.02, 0.03]] * 3)
    basis = ChebyshevBasis(-hi, hi, -np.full(3, 0.05), np.full(3, 0.05), state_order, action_order)
    agent = LSPIAgent(basis, LSPIAgentOptions(eps0=1.0, eps_decay=0.001))
    agent.reset(np.random.default_rng(0))
    return agent


def _median_us(fn: Callable[[int], object], calls: int) -> float:
    times = np.empty(calls)
    for k in range(calls):
        started = time.perf_counter_ns()
        fn(k)
        times[k] = time.perf_counter_ns() - started
    return float(np.median(times) / 1e3)


def _agent_step_us(state_order: tuple[int, int], action_order: int, steps: int = 3000,
                   calls: int = 1000) -> dict[str, Any]:
    agent = _agent(state_order, action_order)
    rng = np.random.default_rng(1)
    states = rng.normal(scale=0.01, size=(steps, 3, 2))
    rewards = -rng.random((steps, 3)) * 1e-4
    times = np.empty(steps)
    for k in range(steps):
        started = time.perf_counter_ns()
        agent.step(states[k], rewards[k])
        times[k] = time.perf_counter_ns() - started
    us = times / 1e3
    x, r = states[0], rewards[0]
    kernel = agent.kernel
    if kernel is not None:
        def update(_: int) -> None:
            agent.since_solve = 0
            agent.accumulate(kernel.phi_prev, kernel.diff, r)

        parts = {"SX kernel (features, argmax, phi)": _median_us(lambda _: kernel.evaluate(), calls),
                 "statistics update": _median_us(update, calls)}
    else:
        psi = agent.basis.state_features(x)
        u = agent.greedy_from_features(psi)
        phi = agent.action_features(psi, u)

        def update(_: int) -> None:
            agent.since_solve = 0
            agent.update(phi, phi, r)

        parts = {"features": _median_us(lambda _: agent.basis.state_features(x), calls),
                 "argmax (roots)": _median_us(lambda _: agent.greedy_from_features(psi), calls),
                 "phi": _median_us(lambda _: agent.action_features(psi, u), calls),
                 "statistics update": _median_us(update, calls)}
    parts["solve / K_theta"] = _median_us(lambda _: agent.solve(), max(1, calls // 5)) / agent.options.solve_every
    parts["exploration draw"] = _median_us(lambda _: agent.rng.random(3), calls)
    return {"median": float(np.median(us)), "mean": float(np.mean(us)), "parts": parts}


_QUICK_FLIGHT = {"duration_s": 1.0, "settle_s": 0.0}
"""With ``quick``: the recorded flight whose estimates the timed calls replay."""


def tracker_timing(options: dict[str, Any], steps: int, quick: bool = False) -> dict[str, float]:
    """`step_timing` of ``paper_line`` flown by the tracker with `options` (default tracker plus them).

    Parameters
    ----------
    options : dict
        ``[controller.options]`` keys of the LSPI tracker, over its defaults.
    steps : int
        Calls of ``act`` timed.
    quick : bool
        Replay the estimates of a 1 s flight instead of the scenario's whole one.

    Returns
    -------
    dict
        `slungload.studies.reproduce.step_timing`'s figures (us per step, ``n``, ``load_average``).
    """
    return step_timing(with_controller(load_scenario("paper_line", _QUICK_FLIGHT if quick else None), "lspi", options),
                       steps)


# Runs in the baseline checkout; it uses only names slungload.studies has had since step timing existed.
_BASELINE_SCRIPT = """
import json, sys
import slungload
from slungload.studies.reproduce import step_timing, with_controller
from slungload.studies.scenario import load_scenario
overrides, steps = json.loads(sys.argv[1]), int(sys.argv[2])
timing = step_timing(with_controller(load_scenario("paper_line", overrides or None), "lspi", {}), steps)
print(json.dumps({**timing, "module": slungload.__file__}))
"""


def against_baseline(folder: str, steps: int, rounds: int = 3, quick: bool = False) -> dict[str, Any]:
    """The default tracker's step times here and in the checkout `folder`, alternating round by round.

    Parameters
    ----------
    folder : str
        Another checkout of slungload (its code is imported in a subprocess).
    steps : int
        Calls timed per round and path.
    rounds : int
        Rounds; each times the baseline, then this code.
    quick : bool
        A 1 s recorded flight instead of the scenario's.

    Returns
    -------
    dict
        ``lspi_step_us_{mean,median,p99}_baseline`` and the same for this code
        (``_here``; medians over the rounds, us), ``lspi_step_mean_ratio_baseline`` and
        ``lspi_step_median_ratio_baseline`` (this code over the baseline, median over the
        rounds of each round's ratio), ``lspi_step_mean_over_median_here`` and
        ``lspi_baseline`` (the folder, its commit and the module imported).
    """
    overrides = _QUICK_FLIGHT if quick else None
    stats: dict[str, dict[str, list[float]]] = {"baseline": {}, "here": {}}
    module = ""
    for _ in range(rounds):
        baseline = run_in_checkout(folder, _BASELINE_SCRIPT, json.dumps(overrides or {}), str(steps))
        module = str(baseline["module"])
        here = tracker_timing({}, steps, quick)
        for path, timing in (("baseline", baseline), ("here", here)):
            for stat in ("mean", "median", "p99"):
                stats[path].setdefault(stat, []).append(float(timing[f"{stat}_us"]))
    out: dict[str, Any] = {}
    for path, values in stats.items():
        for stat, series in values.items():
            out[f"lspi_step_us_{stat}_{path}"] = float(np.median(series))
    for stat in ("mean", "median"):
        ratios = np.divide(stats["here"][stat], stats["baseline"][stat])
        out[f"lspi_step_{stat}_ratio_baseline"] = float(np.median(ratios))
    out["lspi_step_mean_over_median_here"] = out["lspi_step_us_mean_here"] / out["lspi_step_us_median_here"]
    out["lspi_baseline"] = (f"{BASELINE_ENV}={folder} ({commit_of(folder)}, imported {Path(module).parent}); "
                            f"{rounds} rounds")
    return out


def compiled_against_interpreted(scenario: Any, steps: int, block: int = 500) -> dict[str, float]:
    """Per-call times of ``act`` of the scenario's tracker, compiled and interpreted, interleaved.

    Parameters
    ----------
    scenario : Scenario
        A scenario whose controller is kind "lspi" (its ``step`` option is overridden).
    steps : int
        Calls timed per path.
    block : int
        Calls of one path before the other's turn.

    Returns
    -------
    dict
        ``{path}_{median,mean,p99}_us`` for ``compiled`` and ``interpreted`` (us),
        ``compiled`` (1.0 when the compiled step was built, else 0.0), ``n`` and
        ``load_average``.
    """
    estimates = replayed_estimates(scenario)
    reference = scenario.reference()
    trackers: dict[str, LSPITracker] = {}
    for path in ("compiled", "interpreted"):
        options = dataclasses.replace(scenario.controller_options, step=path)
        tracker = with_controller(scenario, "lspi", options).build_controller()
        assert isinstance(tracker, LSPITracker)  # the kind "lspi" just asked for
        tracker.reset(np.random.default_rng(0))
        trackers[path] = tracker
    times = {path: np.empty(steps) for path in trackers}
    load = float(os.getloadavg()[0])
    for start in range(0, steps, block):
        for path, tracker in trackers.items():
            out = times[path]
            for k in range(start, min(start + block, steps)):
                estimate = estimates[k % len(estimates)]
                began = time.perf_counter_ns()
                tracker.act(estimate.t_s, estimate, reference)
                out[k] = time.perf_counter_ns() - began
    figures: dict[str, float] = {"load_average": load, "n": float(trackers["compiled"].agent.basis.n),
                                 "compiled": float(trackers["compiled"].compiled)}
    for path, ns in times.items():
        us = ns / 1e3
        figures.update({f"{path}_median_us": float(np.median(us)), f"{path}_mean_us": float(np.mean(us)),
                        f"{path}_p99_us": float(np.percentile(us, 99))})
    return figures


def _comparison_figures(figures: dict[str, float], suffix: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for path in ("compiled", "interpreted"):
        for stat in ("median", "mean", "p99"):
            out[f"lspi_{path}_step_us_{stat}{suffix}"] = figures[f"{path}_{stat}_us"]
    out[f"lspi_compiled_mean_ratio{suffix}"] = figures["compiled_mean_us"] / figures["interpreted_mean_us"]
    out[f"lspi_compiled_median_ratio{suffix}"] = figures["compiled_median_us"] / figures["interpreted_median_us"]
    out[f"lspi_compiled_mean_over_median{suffix}"] = figures["compiled_mean_us"] / figures["compiled_median_us"]
    out[f"lspi_compiled_built{suffix}"] = bool(figures["compiled"])
    out[f"lspi_compiled_load_average{suffix}"] = figures["load_average"]
    return out


def run(quick: bool = False) -> dict[str, Any]:
    """The LSPI tracker's and agents' step times (module docstring).

    Parameters
    ----------
    quick : bool
        Far fewer steps, runs and repeats: checks that the group runs, measures nothing.

    Returns
    -------
    dict
        Figure name to value (times in us or s as the name says) or text.
    """
    steps, variant_steps, agent_steps, calls = (50, 50, 50, 20) if quick else (10_000, 3000, 3000, 1000)
    timing = tracker_timing({}, steps, quick)
    paper = step_timing(load_scenario("paper_line", _QUICK_FLIGHT if quick else None), steps)
    out: dict[str, Any] = {
        "lspi_step_us": timing["median_us"],
        "lspi_step_us_mean": timing["mean_us"],
        "lspi_step_us_p99": timing["p99_us"],
        "lspi_step_mean_over_median": timing["mean_us"] / timing["median_us"],
        "lspi_step_basis_n": timing["n"],
        "lspi_step_us_paper_line": paper["median_us"],
        "lspi_step_us_p99_paper_line": paper["p99_us"],
        "lspi_step_basis_n_paper_line": paper["n"],
    }
    baseline_folder = os.environ.get(BASELINE_ENV)
    if baseline_folder:
        out.update(against_baseline(baseline_folder, steps, 1 if quick else 3, quick))
    flight = _QUICK_FLIGHT if quick else None
    out.update(_comparison_figures(compiled_against_interpreted(
        with_controller(load_scenario("paper_line", flight), "lspi", {}), steps, min(500, steps)), ""))
    out.update(_comparison_figures(compiled_against_interpreted(
        load_scenario("paper_line", flight), steps, min(500, steps)), "_paper_line"))
    out["lspi_compiled_note"] = (f"code at commit {commit_of(Path(__file__).parent)}; compiled = the default step, "
                                 "interpreted = step 'interpreted' (the tracker's step before the compiled one); "
                                 "both trackers learning on the same replayed estimates, timed in alternating blocks "
                                 "of 500 calls")
    for label, options in OPTION_VARIANTS.items():
        figures = tracker_timing(options, variant_steps, quick)
        out[f"lspi_step_us_{label}"] = figures["median_us"]
        out[f"lspi_step_us_mean_{label}"] = figures["mean_us"]
        out[f"lspi_step_basis_n_{label}"] = figures["n"]
    for n, (state_order, action_order) in _SIZES.items():
        agent_figures = _agent_step_us(state_order, action_order, agent_steps, calls)
        out[f"lspi_agent_step_us_n{n}"] = agent_figures["median"]
        out[f"lspi_agent_step_us_mean_n{n}"] = agent_figures["mean"]
        out[f"lspi_time_share_n{n}"] = ", ".join(f"{k} {v:.1f} us" for k, v in agent_figures["parts"].items())
    out["lspi_time_share_note"] = ("medians of each part of one step of three batched agents; n = 27, 45 and 126 "
                                   "use the SX kernel (M = 2); n45_M4 is the NumPy path with derivative roots (M = 4); "
                                   "lspi_step_us adds the PD base, the reference sample and the tracker's bookkeeping")
    return out
