"""Figures of `slungload reproduce` (PNG), each showing the learner beside its base with learning off.

Drawn on `matplotlib.figure.Figure` objects, not pyplot, so no backend is chosen or changed.
The rules of `slungload.studies.figure_rules` apply: the learner in a learner colour, its
base (learning off) in the same colour dashed, errors on a log axis where they span more
than a decade, legends outside the axes.

Traces are `run_episode` traces (SI units, world frame, angles in rad); errors are
``|p_ref - p_L|`` of the true load (m).
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from slungload.metrics import vehicle_path_gap_m
from slungload.studies.figure_rules import (
    DPI,
    FONT_PT,
    MAX_WIDTH_IN,
    TITLE_PT,
    legend_outside,
    new_figure,
    row_styles,
    set_value_scale,
)

__all__ = ["Trace", "flight_figure", "noise_cable_figure", "sim_to_real_figure", "trials_figure", "xy_error_m"]

Trace = Mapping[str, np.ndarray]
_STYLES = row_styles([("learner", "learner"), ("base", "off")], {"base": "learner"})
_LEARNER = {"color": _STYLES["learner"].colour, "ls": _STYLES["learner"].linestyle, "lw": 1.0}
_BASE = {"color": _STYLES["base"].colour, "ls": _STYLES["base"].linestyle, "lw": 1.0}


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
    fig.savefig(path, dpi=DPI)


def _finish(ax: Axes, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel, fontsize=FONT_PT)
    ax.set_ylabel(ylabel, fontsize=FONT_PT)
    ax.tick_params(labelsize=FONT_PT)
    ax.grid(alpha=0.3, which="both" if ax.get_yscale() == "log" else "major")
    # Wrapped: a panel is half the figure or less, and a claim's title is long.
    ax.set_title(textwrap.fill(title, 60), fontsize=TITLE_PT)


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
    fig = new_figure(MAX_WIDTH_IN, 4.6)
    ax_p, ax_e = fig.subplots(1, 2)
    ax_p.plot(learner["ref_x"], learner["ref_y"], "k:", lw=1.2, label="load reference")
    ax_p.plot(learner["load_x"], learner["load_y"], **_LEARNER, label="load, learner")
    ax_p.plot(base["load_x"], base["load_y"], **_BASE, label="load, base (learning off)")
    ax_p.plot(learner["quad_x"], learner["quad_y"], color="0.5", lw=0.7, alpha=0.7, label="vehicle, learner")
    ax_p.set_aspect("equal", adjustable="datalim")
    _finish(ax_p, "x (m)", "y (m)", title)
    ax_e.plot(learner["t"], learner["err"], **_LEARNER)
    ax_e.plot(base["t"], base["err"], **_BASE)
    set_value_scale(ax_e, np.concatenate([learner["err"], base["err"]]), time_history=True)
    ax_e.axvline(settle_s, color="grey", ls=":", lw=1)
    _finish(ax_e, "t (s)", "|p_ref - p_L| (m)", f"load tracking error (settle at {settle_s:g} s)")
    legend_outside(ax_p, ncols=4, where="below")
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
    styles = row_styles([row for seed in seeds for row in ((f"{seed}", "learner"), (f"{seed}.off", "off"))],
                        {f"{seed}.off": f"{seed}" for seed in seeds})
    fig = new_figure(MAX_WIDTH_IN, 4.4)
    ax = fig.subplots()
    errors = []
    for a, b, seed in zip(learner, base, seeds, strict=True):
        after = a["err"][a["t"] >= settle_s]
        worst = f"{after.max() * 100:.1f} cm" if after.size else "diverged"
        ax.plot(a["t"], a["err"], color=styles[f"{seed}"].colour, lw=1.0,
                label=f"seed {seed}: learner, max after {settle_s:.0f} s {worst}")
        ax.plot(b["t"], b["err"], color=styles[f"{seed}.off"].colour, ls=styles[f"{seed}.off"].linestyle, lw=0.8,
                alpha=0.7, label=f"seed {seed}: base")
        errors += [a["err"], b["err"]]
    set_value_scale(ax, np.concatenate(errors), time_history=True)
    ax.axvline(settle_s, color="grey", ls=":", lw=1)
    _finish(ax, "t (s)", "|p_ref - p_L| (m)", "")
    legend_outside(ax)
    fig.suptitle(title, fontsize=TITLE_PT)  # over the legend too: the axes alone are too narrow for it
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
    styles = row_styles([("3d", "learner"), ("xy", "learner"), ("base", "off")], {"base": "xy"})
    fig = new_figure(MAX_WIDTH_IN, 5.8)
    ax_e, ax_s = fig.subplots(2, 1, sharex=True)
    ax_e.plot(learner["t"], learner["err"], color=styles["3d"].colour, lw=1.0, label="|e| (3D), learner")
    ax_e.plot(learner["t"], xy_error_m(learner), color=styles["xy"].colour, lw=1.0, label="|e| in xy, learner")
    ax_e.plot(base["t"], xy_error_m(base), color=styles["base"].colour, ls=styles["base"].linestyle, lw=1.0,
              label="|e| in xy, base (learning off)")
    set_value_scale(ax_e, np.concatenate([learner["err"], xy_error_m(learner), xy_error_m(base)]),
                    time_history=True)
    ax_e.axvline(event_t_s, color="k", ls=":", lw=1, label="cable length change")
    _finish(ax_e, "", "error (m)", title)
    legend_outside(ax_e)
    ax_s.plot(learner["t"], np.degrees(learner["est_swing_x"]), color="0.55", lw=0.6, label="measured swing_x")
    ax_s.plot(learner["t"], np.degrees(learner["swing_x"]), color=styles["3d"].colour, lw=1.0,
              label="true swing_x (learner's flight)")
    _finish(ax_s, "t (s)", "swing (deg)", "")
    legend_outside(ax_s)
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
    fig = new_figure(MAX_WIDTH_IN, 4.6)
    ax_p, ax_d = fig.subplots(1, 2)
    ax_p.plot(sim["ref_x"], sim["ref_y"], "k:", lw=1.0, label="load reference")
    ax_p.plot(sim["quad_x"], sim["quad_y"], color="0.45", lw=1.0, label="vehicle, simulation (predicted)")
    ax_p.plot(real["quad_x"], real["quad_y"], **_LEARNER, label="vehicle, 'real' plant")
    ax_p.set_aspect("equal", adjustable="datalim")
    _finish(ax_p, "x (m)", "y (m)", title)
    ax_d.plot(sim["t"][:gap.size], gap, **_LEARNER, label="gap, learner (frozen)")
    ax_d.plot(base_sim["t"][:base_gap.size], base_gap, **_BASE, label="gap, base (learning off)")
    set_value_scale(ax_d, np.concatenate([gap, base_gap]), time_history=True)
    _finish(ax_d, "t (s)", "|p_Q,real - p_Q,sim| (m)", "difference of the vehicle paths")
    handles, labels = ax_p.get_legend_handles_labels()
    more = ax_d.get_legend_handles_labels()
    fig.legend(handles + more[0], labels + more[1], loc="outside lower center", ncols=3, fontsize=FONT_PT)
    _save(fig, path)
