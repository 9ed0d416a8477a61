"""Figures of `slungload reproduce` (PNG), each showing the learner beside its base with learning off.

Drawn on `matplotlib.figure.Figure` objects, not pyplot, so no backend is chosen or changed.

Traces are `run_episode` traces (SI units, world frame, angles in rad); errors are
``|p_ref - p_L|`` of the true load (m).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from slungload.metrics import vehicle_path_gap_m

__all__ = ["Trace", "flight_figure", "noise_cable_figure", "sim_to_real_figure", "trials_figure", "xy_error_m"]

Trace = Mapping[str, np.ndarray]
_BASE_STYLE = {"color": "0.45", "ls": "--", "lw": 1.0}


def xy_error_m(trace: Trace) -> np.ndarray:
    """Horizontal load error ``|(p_ref - p_L)_xy|`` at each step.

    Parameters
    ----------
    trace : mapping of str to numpy.ndarray
        A flight's trace.

    Returns
    -------
    numpy.ndarray
        The error per step, m.
    """
    return np.hypot(trace["ref_x"] - trace["load_x"], trace["ref_y"] - trace["load_y"])


def _save(fig: Figure, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def flight_figure(learner: Trace, base: Trace, title: str, settle_s: float, path: Path) -> None:
    """Draw one flight: xy paths (reference, load and vehicle) and the load error over time.

    Parameters
    ----------
    learner, base : mapping of str to numpy.ndarray
        The traces of the learner and of its base.
    title : str
        The figure's title.
    settle_s : float
        Marked on the time axis, s.
    path : pathlib.Path
        The PNG to write.
    """
    fig = Figure(figsize=(11, 4.5))
    ax_p, ax_e = fig.subplots(1, 2)
    ax_p.plot(learner["ref_x"], learner["ref_y"], "k:", lw=1.2, label="load reference")
    ax_p.plot(learner["load_x"], learner["load_y"], lw=1.0, label="load, learner")
    ax_p.plot(base["load_x"], base["load_y"], **_BASE_STYLE, label="load, base (learning off)")
    ax_p.plot(learner["quad_x"], learner["quad_y"], lw=0.8, alpha=0.6, label="vehicle, learner")
    ax_p.set_xlabel("x (m)"), ax_p.set_ylabel("y (m)"), ax_p.set_aspect("equal", adjustable="datalim")
    ax_p.legend(loc="best", fontsize=8), ax_p.grid(alpha=0.3), ax_p.set_title(title, fontsize=10)
    ax_e.plot(learner["t"], learner["err"], lw=1.0, label="learner")
    ax_e.plot(base["t"], base["err"], **_BASE_STYLE, label="base (learning off)")
    ax_e.axvline(settle_s, color="grey", ls=":", lw=1)
    ax_e.set_xlabel("t (s)"), ax_e.set_ylabel("|p_ref - p_L| (m)"), ax_e.grid(alpha=0.3)
    ax_e.legend(loc="best", fontsize=8), ax_e.set_title("load tracking error", fontsize=10)
    _save(fig, path)


def trials_figure(learner: Sequence[Trace], base: Sequence[Trace], seeds: Sequence[int], title: str,
                  settle_s: float, path: Path) -> None:
    """Draw the load error over time of several trials: learner solid, its base dashed, one colour per seed.

    Parameters
    ----------
    learner, base : sequence of mapping of str to numpy.ndarray
        The traces, one per seed.
    seeds : sequence of int
        The seeds, for the legend.
    title : str
        The figure's title.
    settle_s : float
        Marked on the time axis, s.
    path : pathlib.Path
        The PNG to write.
    """
    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.subplots()
    for i, (a, b, seed) in enumerate(zip(learner, base, seeds, strict=True)):
        colour = f"C{i}"
        after = a["err"][a["t"] >= settle_s]
        worst = f"{after.max() * 100:.1f} cm" if after.size else "diverged"
        ax.plot(a["t"], a["err"], color=colour, lw=1.0, label=f"seed {seed}: learner, max after {settle_s:.0f} s "
                                                                f"{worst}")
        ax.plot(b["t"], b["err"], color=colour, ls="--", lw=0.8, alpha=0.7, label=f"seed {seed}: base")
    ax.axvline(settle_s, color="grey", ls=":", lw=1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|p_ref - p_L| (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    ax.set_title(title, fontsize=10)
    _save(fig, path)


def noise_cable_figure(learner: Trace, base: Trace, event_t_s: float, title: str, path: Path) -> None:
    """Draw the load error of learner and base around a cable-length change, and measured vs true swing.

    Parameters
    ----------
    learner, base : mapping of str to numpy.ndarray
        The traces of the learner and of its base.
    event_t_s : float
        When the cable changes, s.
    title : str
        The figure's title.
    path : pathlib.Path
        The PNG to write.
    """
    fig = Figure(figsize=(7.5, 5.8))
    ax_e, ax_s = fig.subplots(2, 1, sharex=True)
    ax_e.plot(learner["t"], learner["err"], lw=1.0, label="|e| (3D), learner")
    ax_e.plot(learner["t"], xy_error_m(learner), lw=1.0, label="|e| in xy, learner")
    ax_e.plot(base["t"], xy_error_m(base), **_BASE_STYLE, label="|e| in xy, base (learning off)")
    ax_e.axvline(event_t_s, color="r", ls=":", lw=1, label="cable length change")
    ax_e.set_ylabel("error (m)"), ax_e.grid(alpha=0.3), ax_e.legend(loc="best", fontsize=8)
    ax_e.set_title(title, fontsize=10)
    ax_s.plot(learner["t"], np.degrees(learner["est_swing_x"]), lw=0.6, alpha=0.6, label="measured swing_x")
    ax_s.plot(learner["t"], np.degrees(learner["swing_x"]), lw=1.0, label="true swing_x (learner's flight)")
    ax_s.set_xlabel("t (s)"), ax_s.set_ylabel("swing (deg)"), ax_s.grid(alpha=0.3)
    ax_s.legend(loc="best", fontsize=8)
    _save(fig, path)


def sim_to_real_figure(sim: Trace, real: Trace, base_sim: Trace, base_real: Trace, title: str, path: Path) -> None:
    """Draw the vehicle paths of the frozen learner on the simulated and the "real" plant,
    and the distance between the two paths over time, for the learner and for its base.

    Parameters
    ----------
    sim, real : mapping of str to numpy.ndarray
        The learner's traces on the simulated and the real plant.
    base_sim, base_real : mapping of str to numpy.ndarray
        Its base's traces on the two.
    title : str
        The figure's title.
    path : pathlib.Path
        The PNG to write.
    """
    gap, base_gap = vehicle_path_gap_m(sim, real), vehicle_path_gap_m(base_sim, base_real)
    fig = Figure(figsize=(11, 4.5))
    ax_p, ax_d = fig.subplots(1, 2)
    ax_p.plot(sim["ref_x"], sim["ref_y"], "k:", lw=1.0, label="load reference")
    ax_p.plot(sim["quad_x"], sim["quad_y"], lw=1.0, label="vehicle, simulation (predicted)")
    ax_p.plot(real["quad_x"], real["quad_y"], lw=1.0, label="vehicle, 'real' plant")
    ax_p.set_xlabel("x (m)"), ax_p.set_ylabel("y (m)"), ax_p.set_aspect("equal", adjustable="datalim")
    ax_p.grid(alpha=0.3), ax_p.legend(loc="best", fontsize=8), ax_p.set_title(title, fontsize=10)
    ax_d.plot(sim["t"][:gap.size], gap, lw=1.0, label="learner (frozen)")
    ax_d.plot(base_sim["t"][:base_gap.size], base_gap, **_BASE_STYLE, label="base (learning off)")
    ax_d.set_xlabel("t (s)"), ax_d.set_ylabel("|p_Q,real - p_Q,sim| (m)"), ax_d.grid(alpha=0.3)
    ax_d.legend(loc="best", fontsize=8), ax_d.set_title("difference of the vehicle paths", fontsize=10)
    _save(fig, path)
