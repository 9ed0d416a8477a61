"""Figures of one episode: the xy path of the load against the reference, error and swing.

Drawn on `matplotlib.figure.Figure` objects, not pyplot: no backend is chosen or
changed, so importing slungload leaves the user's matplotlib backend as it was. The rules
of `slungload.studies.figure_rules` apply (log error axis past a decade, legends outside
the axes).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from slungload.studies.figure_rules import DPI, FONT_PT, TITLE_PT, legend_outside, new_figure, set_value_scale

__all__ = ["plot_error_swing", "plot_path"]


def plot_path(trace: Mapping[str, np.ndarray], path: Path, title: str = "") -> None:
    """Draw the xy path (m) of the reference, the load and the vehicle.

    Parameters
    ----------
    trace : mapping of str to numpy.ndarray
        The episode's trace.
    path : pathlib.Path
        The PNG to write.
    title : str
        The figure's title.
    """
    fig = new_figure(6.0, 5.8)
    ax = fig.subplots()
    ax.plot(trace["ref_x"], trace["ref_y"], "k--", lw=1.2, label="load reference")
    ax.plot(trace["load_x"], trace["load_y"], lw=1.2, label="load")
    ax.plot(trace["quad_x"], trace["quad_y"], lw=0.8, alpha=0.7, label="vehicle")
    ax.set_xlabel("x (m)", fontsize=FONT_PT)
    ax.set_ylabel("y (m)", fontsize=FONT_PT)
    ax.tick_params(labelsize=FONT_PT)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    legend_outside(ax, ncols=3, where="below")
    ax.set_title(title or "xy path", fontsize=TITLE_PT)
    fig.savefig(path, dpi=DPI)


def plot_error_swing(trace: Mapping[str, np.ndarray], path: Path, title: str = "") -> None:
    """Draw the tracking error (m) and the swing angles, true and estimated (deg), over time (s).

    Parameters
    ----------
    trace : mapping of str to numpy.ndarray
        The episode's trace.
    path : pathlib.Path
        The PNG to write.
    title : str
        The figure's title.
    """
    fig = new_figure(9.0, 5.5)
    ax_e, ax_s = fig.subplots(2, 1, sharex=True)
    ax_e.plot(trace["t"], trace["err"], lw=1.0)
    set_value_scale(ax_e, trace["err"], time_history=True)
    ax_e.set_ylabel("|p_ref - p_L| (m)", fontsize=FONT_PT)
    ax_e.grid(alpha=0.3)
    ax_e.set_title(title or "tracking error and swing", fontsize=TITLE_PT)
    for axis, colour in (("x", "C0"), ("y", "C1")):
        ax_s.plot(trace["t"], np.degrees(trace[f"swing_{axis}"]), colour, lw=1.0, label=f"swing_{axis}")
        ax_s.plot(trace["t"], np.degrees(trace[f"est_swing_{axis}"]), colour, lw=0.6, ls=":",
                  label=f"estimated swing_{axis}")
    ax_s.set_xlabel("t (s)", fontsize=FONT_PT)
    ax_s.set_ylabel("swing (deg)", fontsize=FONT_PT)
    ax_s.grid(alpha=0.3)
    legend_outside(ax_s)
    for ax in (ax_e, ax_s):
        ax.tick_params(labelsize=FONT_PT)
    fig.savefig(path, dpi=DPI)
