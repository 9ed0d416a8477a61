"""MPC solve times per control step (``act``: preview, all three axes, solve, checks).

Closed-loop episodes on the shipped ``line`` scenario (nominal plant, 50 Hz). Linear
MPC: N = 10, 20, 40 with the chosen plugin (daqp), and N = 20 with each rejected conic
plugin (hpipm is not among them: it needs the sparse OCP form, not the condensed QP).
Nonlinear MPC: N = 10, 20, 40 with sqpmethod + qrqp, and N = 20 with ipopt and with
sqpmethod + hpipm (in a child process: hpipm segfaulted here on a plain two-variable box
QP, so it is opt-in, not the default). Percentiles come from one episode each, so expect a few percent of noise, more
when other processes share the cores.
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import numpy as np

from slungload.bench.controllers import TimedController
from slungload.studies import load_scenario, run_episode

__all__ = ["LINEAR_SECONDS", "NONLINEAR_SECONDS", "QUICK_SECONDS", "run", "step_times_us"]

LINEAR_SECONDS = 40.0
NONLINEAR_SECONDS = 2.0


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
    overrides = {"controller.kind": "mpc", "duration_s": seconds, "settle_s": min(15.0, seconds / 2)}
    overrides.update({f"controller.{key}": value for key, value in options.items()})
    scenario = load_scenario("line", overrides)
    timed = TimedController(scenario.build_controller())
    result = run_episode(scenario, controller=timed)
    return np.asarray(timed.ns[1:], dtype=float) / 1e3, result.metrics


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
    figures.update(_figures("mpc_nonlinear_ipopt_step_us", {"model": "nonlinear", "nlp_solver": "ipopt"},
                            nonlinear_s))
    hpipm = _child(json.dumps({"model": "nonlinear", "nlp_qp_solver": "hpipm"}), nonlinear_s)
    if "error" in hpipm:
        figures["mpc_nonlinear_hpipm_step_us"] = hpipm["error"]
    else:
        figures.update({key.replace("x_", "mpc_nonlinear_hpipm_step_us_", 1): value for key, value in hpipm.items()})
    figures["mpc_solvers_chosen"] = "linear: daqp (dense, condensed QP); nonlinear: sqpmethod + qrqp"
    return figures
