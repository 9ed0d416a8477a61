"""Step time of every controller kind's ``act`` (median, mean, p99 in us) on a short closed loop.

Each entry of `ENTRIES` is one ``(label, kind, options)`` row flown on the shipped
``line`` scenario (nominal plant, 50 Hz, pass-through estimator) for `SECONDS` of
flight; a variant of a kind (e.g. ``mpc`` with other options) is one more row. The first
step is left out of the figures (first-call imports and caches). Timings are of ``act``
alone, so they include the reference sampling each controller does, not the plant.

An entry with ``identified`` flies its kind with ``adaptive = true`` on the pass-through
estimate with the true cable (0.4 m, the model told 0.62 m) and load mass identified
(`slungload.testing.OracleIdentifier`): its step figures are those of the steps after the
first re-design, and ``controller_<label>_redesign_us_{median,mean}`` time the re-design
itself (`CertaintyEquivalence.design` of the identified model, `REDESIGNS` times).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slungload.controllers import CONTROLLERS, Controller, ControllerContext
from slungload.controllers.adaptation import CertaintyEquivalence
from slungload.estimate import Estimate
from slungload.estimation import PassThroughEstimator
from slungload.reference import Reference
from slungload.studies import Scenario, load_scenario, run_episode
from slungload.testing import OracleIdentifier

__all__ = ["ENTRIES", "IDENTIFIED_CABLE_M", "QUICK_REDESIGNS", "QUICK_SECONDS", "REDESIGNS", "SECONDS", "Entry",
           "TimedController", "identified_flight", "redesign_times_us", "run", "step_times_us"]


@dataclass(frozen=True)
class Entry:
    """One benchmarked controller: figure `label`, registered `kind`, its `options`.

    Attributes
    ----------
    label : str
        The figures' name part.
    kind : str
        The registered controller kind.
    options : mapping
        Its ``[controller]`` options.
    identified : bool
        Fly it with ``adaptive = true`` on the oracle identifier (module docstring).
    """

    label: str
    kind: str
    options: Mapping[str, Any] = field(default_factory=dict)
    identified: bool = False


ENTRIES: tuple[Entry, ...] = (
    Entry("pd", "pd"),
    Entry("pid", "pid"),
    Entry("lqr", "lqr"),
    Entry("lqi", "lqi"),
    Entry("geometric", "geometric"),
    Entry("lspi", "lspi"),
    # The first flight's step (the feedforward is read per step; the update runs between flights).
    Entry("ilc", "ilc"),
    Entry("mpc", "mpc"),
    Entry("mpc_nonlinear", "mpc", {"model": "nonlinear"}),
    Entry("mpc_offset_free", "mpc", {"offset_free": True}),
    Entry("mpc_offset_free_nonlinear", "mpc", {"model": "nonlinear", "offset_free": True}),
    Entry("mpc_actuator", "mpc", {"actuator_model": "second_order", "swing_constraint": "soft"}),
    # The zero policy on the PD base: what the observation vector and the action mapping add to PD.
    Entry("policy", "policy", {"base": "pd"}),
    Entry("lqr_adaptive", "lqr", {"adaptive": True}, identified=True),
    Entry("lqi_adaptive", "lqi", {"adaptive": True}, identified=True),
    Entry("mpc_adaptive", "mpc", {"adaptive": True}, identified=True),
    Entry("geometric_adaptive", "geometric", {"adaptive": True}, identified=True),
)

IDENTIFIED_CABLE_M = 0.4
"""The true cable of the ``identified`` entries' flights (m; the model is told 0.62 m)."""
REDESIGNS = 10
"""Re-designs timed per ``identified`` entry (``QUICK_REDESIGNS`` with ``quick``)."""
QUICK_REDESIGNS = 2

SECONDS = 10.0
"""Flight time per entry (s): 500 steps at 50 Hz, so p99 is not just the slowest step."""


class TimedController(Controller):
    """Delegates to `inner` and records the wall time of each ``act`` (ns) in `ns`, and the
    processor time this process spent in it (all threads, ns) in `cpu_ns`: on a loaded
    machine the wall time also holds the time the process waited for a core.

    Parameters
    ----------
    inner : Controller
        The controller timed; its name, command limit and stats pass through.
    """

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.name = inner.name
        self.command_limit_mps2 = inner.command_limit_mps2
        self.ns: list[int] = []
        self.cpu_ns: list[int] = []

    def reset(self, rng: np.random.Generator) -> None:
        """Reset the inner controller and forget the recorded times.

        Parameters
        ----------
        rng : numpy.random.Generator
            Passed to the inner controller.
        """
        self.inner.reset(rng)
        self.ns.clear()
        self.cpu_ns.clear()

    def act(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The inner controller's command, timing the call.

        Parameters
        ----------
        t : float
            Time, s.
        estimate : Estimate
            The state estimate.
        reference : Reference
            The load trajectory.

        Returns
        -------
        numpy.ndarray
            The (3,) acceleration command, m/s^2.
        """
        started, cpu_started = time.perf_counter_ns(), time.process_time_ns()
        command = self.inner.act(t, estimate, reference)
        self.ns.append(time.perf_counter_ns() - started)
        self.cpu_ns.append(time.process_time_ns() - cpu_started)
        return command

    def stats(self) -> dict[str, Any]:
        """The inner controller's stats.

        Returns
        -------
        dict
            JSON-serialisable metrics.
        """
        return self.inner.stats()


def step_times_us(entry: Entry, seconds: float) -> np.ndarray:
    """``act`` times of an entry over a flight of the ``line`` scenario, first step left out.

    Parameters
    ----------
    entry : Entry
        The controller kind and options.
    seconds : float
        Flight time, s.

    Returns
    -------
    numpy.ndarray
        One time per step after the first, us.
    """
    if entry.identified:
        scenario, controller = identified_flight(entry, seconds)
        timed = TimedController(controller)
        run_episode(scenario, controller=timed, estimator=OracleIdentifier(PassThroughEstimator(), scenario.plant))
        return np.asarray(timed.ns[1:], dtype=float) / 1e3
    overrides: dict[str, Any] = {"controller.kind": entry.kind, "duration_s": seconds, "settle_s": 0.0}
    overrides.update({f"controller.{key}": value for key, value in entry.options.items()})
    scenario = load_scenario("line", overrides)
    timed = TimedController(scenario.build_controller())
    run_episode(scenario, controller=timed)
    return np.asarray(timed.ns[1:], dtype=float) / 1e3


def identified_flight(entry: Entry, seconds: float) -> tuple[Scenario, Controller]:
    """The ``line`` scenario with the true cable `IDENTIFIED_CABLE_M` and the entry's
    controller built from its options (``adaptive = true``), told the nominal model.

    Parameters
    ----------
    entry : Entry
        An ``identified`` entry.
    seconds : float
        Flight time, s.

    Returns
    -------
    tuple
        The scenario (its own controller the kind without adaptation, which needs no
        identifying estimator) and the adaptive controller.
    """
    scenario = load_scenario("line", {"controller.kind": entry.kind, "duration_s": seconds, "settle_s": 0.0,
                                      "plant.cable_length_m": IDENTIFIED_CABLE_M})
    factory = CONTROLLERS.factory(entry.kind)
    controller = factory(dict(entry.options), ControllerContext(scenario.model, scenario.control_dt_s))
    return scenario, controller


def redesign_times_us(entry: Entry, repeats: int) -> np.ndarray:
    """The time of `repeats` re-designs of an ``identified`` entry's controller, alternating
    between the identified and the nominal model.

    Parameters
    ----------
    entry : Entry
        An ``identified`` entry.
    repeats : int
        Re-designs timed.

    Returns
    -------
    numpy.ndarray
        One time per re-design, us.
    """
    scenario, controller = identified_flight(entry, QUICK_SECONDS)
    models = (scenario.model.replace(cable_length_m=IDENTIFIED_CABLE_M), scenario.model)
    if not isinstance(controller, CertaintyEquivalence):
        raise TypeError(f"{entry!r} is not an adaptive kind: it has no design to time")
    times = []
    for k in range(repeats):
        started = time.perf_counter_ns()
        controller.design(models[k % 2])
        times.append(time.perf_counter_ns() - started)
    return np.asarray(times, dtype=float) / 1e3


QUICK_SECONDS = 0.1
"""Flight time per entry with ``quick`` (s): 5 steps."""


def run(seconds: float | None = None, quick: bool = False) -> dict[str, Any]:
    """``controller_<label>_step_us_{median,mean,p99}`` for every entry.

    Parameters
    ----------
    seconds : float, optional
        Flight time per entry, s (default `SECONDS`, or `QUICK_SECONDS` with `quick`).
    quick : bool
        Fly `QUICK_SECONDS` per entry.

    Returns
    -------
    dict
        Figure name to time, us.
    """
    figures: dict[str, Any] = {}
    if seconds is None:
        seconds = QUICK_SECONDS if quick else SECONDS
    for entry in ENTRIES:
        us = step_times_us(entry, seconds)
        prefix = f"controller_{entry.label}_step_us"
        figures[f"{prefix}_median"] = float(np.median(us))
        figures[f"{prefix}_mean"] = float(np.mean(us))
        figures[f"{prefix}_p99"] = float(np.percentile(us, 99))
        if entry.identified:
            redesign = redesign_times_us(entry, QUICK_REDESIGNS if quick else REDESIGNS)
            figures[f"controller_{entry.label}_redesign_us_median"] = float(np.median(redesign))
            figures[f"controller_{entry.label}_redesign_us_mean"] = float(np.mean(redesign))
    return figures
