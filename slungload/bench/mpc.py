"""MPC solve times per control step (``act``: preview, all three axes, solve, checks).

Closed-loop episodes on the shipped ``line`` scenario (nominal plant, 50 Hz). Linear
MPC: N = 10, 20, 40 with the chosen plugin (daqp), and N = 20 with each rejected conic
plugin (hpipm is not among them: it needs the sparse OCP form, not the condensed QP).
Nonlinear MPC: N = 10, 20, 40 with the default ``nlp_scheme``, and N = 20 with
sqpmethod + hpipm (in a child process: hpipm segfaulted here on a plain two-variable box
QP, so it is opt-in, not the default). Percentiles come from one episode each, so expect a few percent of noise, more
when other processes share the cores.

The nonlinear schemes at N = 20 (real-time iteration, the converged sqpmethod + qrqp,
and ipopt on the same NLP) are flown in turn, `SCHEME_ROUNDS` episodes each, so load
that drifts during the run falls on all three alike; their figures pool the rounds,
and the ratios to ipopt's median (``mpc_nonlinear_rti_median_over_ipopt_median``,
``..._rti_p99_over_ipopt_median``, ``..._sqp_median_over_ipopt_median``) come from
that one run. ``mpc_nonlinear_rti_feedback_us_median`` is the feedback phase alone,
the latency from the measurement to the command. The ``_cpu_`` figures and ratios are
the same steps in processor time (`TimedController.cpu_ns`): when other processes
share the cores, the wall-time p99 of a sub-millisecond step is mostly the wait for a
core (a scheduler time slice), which the processor time leaves out.
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import numpy as np

from slungload.bench.controllers import TimedController
from slungload.controllers import MPCController, MPCOptions
from slungload.studies import load_scenario, run_episode

__all__ = ["LINEAR_SECONDS", "NONLINEAR_SECONDS", "QUICK_SECONDS", "SCHEMES", "SCHEME_ROUNDS", "run", "scheme_figures",
           "step_times_us"]

LINEAR_SECONDS = 40.0
NONLINEAR_SECONDS = 2.0
SCHEME_ROUNDS = 3
"""Episodes of each nonlinear scheme in `scheme_figures`."""
SCHEMES = {"rti": {"nlp_scheme": "rti"}, "sqp": {"nlp_scheme": "sqp"},
           "ipopt": {"nlp_scheme": "sqp", "nlp_solver": "ipopt"}}
"""The nonlinear schemes compared on the same NLP: name to ``[controller]`` options."""


def step_times_us(options: dict[str, Any], seconds: float) -> tuple[np.ndarray, dict[str, Any]]:
    """Per-step ``act`` times and the metrics of one ``line`` episode with MPC options.

    Parameters
    ----------
    options : dict
        ``[controller]`` options of kind ``mpc``.
    seconds : float
        Flight time, s.

    Returns
    -------
    tuple of (numpy.ndarray, dict)
        One time per step after the first (us), and the episode's metrics.
    """
    times, metrics, _ = _episode(options, seconds)
    return times, metrics


def _episode(options: dict[str, Any], seconds: float) -> tuple[np.ndarray, dict[str, Any], TimedController]:
    overrides = {"controller.kind": "mpc", "duration_s": seconds, "settle_s": min(15.0, seconds / 2)}
    overrides.update({f"controller.{key}": value for key, value in options.items()})
    scenario = load_scenario("line", overrides)
    timed = TimedController(scenario.build_controller())
    result = run_episode(scenario, controller=timed)
    return np.asarray(timed.ns[1:], dtype=float) / 1e3, result.metrics, timed


def _figures(prefix: str, options: dict[str, Any], seconds: float) -> dict[str, Any]:
    us, metrics = step_times_us(options, seconds)
    return {f"{prefix}_median": float(np.median(us)), f"{prefix}_p99": float(np.percentile(us, 99)),
            f"{prefix}_failures": float(metrics["solver_failures"])}


QUICK_SECONDS = 0.1
"""Flight time of every episode with ``quick`` (s): 5 steps."""


def _child(options_json: str, seconds: float) -> dict[str, Any]:
    """Run `_figures` in a child process; a crash there is reported, not propagated."""
    code = ("import json, sys; from slungload.bench.mpc import _figures; "
            f"print(json.dumps(_figures('x', json.loads(sys.argv[1]), {seconds!r})))")
    done = subprocess.run([sys.executable, "-c", code, options_json], capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        return {"error": f"child exited with {done.returncode}"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def run(quick: bool = False) -> dict[str, Any]:
    """Linear and nonlinear MPC step times per horizon and solver (module docstring).

    Parameters
    ----------
    quick : bool
        Far fewer steps, runs and repeats: checks that the group runs, measures nothing.

    Returns
    -------
    dict
        Figure name to value (times in us or s as the name says) or text.
    """
    linear_s, rejected_s, nonlinear_s = (QUICK_SECONDS,) * 3 if quick else (LINEAR_SECONDS, 10.0, NONLINEAR_SECONDS)
    figures: dict[str, Any] = {}
    step_times_us({"horizon": 20}, min(1.0, linear_s))   # warm-up: imports, first compilation of the plant step
    for horizon in (10, 20, 40):
        got = _figures(f"mpc_linear_N{horizon}_step_us", {"horizon": horizon}, linear_s)
        figures.update(got)
    figures["mpc_linear_step_us_median"] = figures["mpc_linear_N20_step_us_median"]
    figures["mpc_linear_step_us_p99"] = figures["mpc_linear_N20_step_us_p99"]
    for plugin in ("osqp", "proxqp", "qrqp"):
        figures.update(_figures(f"mpc_linear_{plugin}_step_us", {"qp_solver": plugin}, rejected_s))
    for horizon in (10, 20, 40):
        figures.update(_figures(f"mpc_nonlinear_N{horizon}_step_us", {"model": "nonlinear", "horizon": horizon},
                                nonlinear_s))
    figures["mpc_nonlinear_step_us_median"] = figures["mpc_nonlinear_N20_step_us_median"]
    figures["mpc_nonlinear_step_us_p99"] = figures["mpc_nonlinear_N20_step_us_p99"]
    figures.update(scheme_figures(nonlinear_s, 1 if quick else SCHEME_ROUNDS))
    hpipm = _child(json.dumps({"model": "nonlinear", "nlp_scheme": "sqp", "nlp_qp_solver": "hpipm"}), nonlinear_s)
    if "error" in hpipm:
        figures["mpc_nonlinear_hpipm_step_us"] = hpipm["error"]
    else:
        figures.update({key.replace("x_", "mpc_nonlinear_hpipm_step_us_", 1): value for key, value in hpipm.items()})
    figures["mpc_solvers_chosen"] = ("linear: daqp (dense, condensed QP); nonlinear: real-time iteration "
                                     f"(condensed QP by daqp) or sqpmethod + qrqp, default {MPCOptions().nlp_scheme}")
    return figures


def scheme_figures(seconds: float = NONLINEAR_SECONDS, rounds: int = SCHEME_ROUNDS) -> dict[str, Any]:
    """Step times of the nonlinear schemes of `SCHEMES` flown in turn (module docstring).

    Parameters
    ----------
    seconds : float
        Flight time of each episode, s.
    rounds : int
        Episodes of each scheme; their steps are pooled.

    Returns
    -------
    dict
        Per scheme the median and p99 step time in wall and processor time (us) and the
        solver failures, the RTI feedback phase's median (us), and the ratios to ipopt's
        median.
    """
    wall: dict[str, list[np.ndarray]] = {name: [] for name in SCHEMES}
    cpu: dict[str, list[np.ndarray]] = {name: [] for name in SCHEMES}
    failures = dict.fromkeys(SCHEMES, 0.0)
    feedback: list[np.ndarray] = []
    for _ in range(rounds):
        for name, options in SCHEMES.items():
            us, metrics, timed = _episode({"model": "nonlinear", **options}, seconds)
            wall[name].append(us)
            cpu[name].append(np.asarray(timed.cpu_ns[1:], dtype=float) / 1e3)
            failures[name] += metrics["solver_failures"]
            if name == "rti":
                assert isinstance(timed.inner, MPCController)  # _episode built the scenario's "mpc" kind
                feedback.append(np.asarray(timed.inner.backend.feedback_ns[1:], dtype=float) / 1e3)
    figures: dict[str, Any] = {}
    for name in SCHEMES:
        for clock, times in (("", wall), ("cpu_", cpu)):
            us = np.concatenate(times[name])
            figures[f"mpc_nonlinear_{name}_step_{clock}us_median"] = float(np.median(us))
            figures[f"mpc_nonlinear_{name}_step_{clock}us_p99"] = float(np.percentile(us, 99))
        figures[f"mpc_nonlinear_{name}_failures"] = failures[name]
    figures["mpc_nonlinear_rti_feedback_us_median"] = float(np.median(np.concatenate(feedback)))
    for clock in ("", "cpu_"):
        ipopt = figures[f"mpc_nonlinear_ipopt_step_{clock}us_median"]
        prefix = "mpc_nonlinear_" + clock
        figures[f"{prefix}rti_median_over_ipopt_median"] = figures[f"mpc_nonlinear_rti_step_{clock}us_median"] / ipopt
        figures[f"{prefix}rti_p99_over_ipopt_median"] = figures[f"mpc_nonlinear_rti_step_{clock}us_p99"] / ipopt
        figures[f"{prefix}sqp_median_over_ipopt_median"] = figures[f"mpc_nonlinear_sqp_step_{clock}us_median"] / ipopt
    return figures
