"""
Run a scenario and plot its trace
=================================

Fly the shipped ``line`` scenario with its trajectory replaced by a horizontal figure
eight, twice: with the scenario's PD controller and with LQR. On the command line,
``slungload run line --controller lqr --out results/line`` flies the shipped line and
writes the trace plotted here to ``trace.csv`` (a scenario file of your own takes the
place of ``line``).
"""

# %%
# Fly
# ---
# `load_scenario` reads the scenario file and applies overrides, each replacing a whole
# table; `run_episode` wires the plant, estimator and controller it names and flies them.
# Its ``trace`` has one entry per control step (``trace.csv`` in docs/conventions.md,
# "Episode output folder"), its ``metrics`` are those ``metrics.json`` holds.

import numpy as np

from slungload.studies import load_scenario, run_episode
from slungload.studies.figure_rules import FONT_PT, legend_outside, new_figure, set_value_scale

FIGURE8 = {"kind": "figure8", "center": [0.0, 0.0, 1.0], "amplitude_m": 1.0, "period_s": 20.0}
flights = {kind: run_episode(load_scenario("line", {"trajectory": FIGURE8, "controller": {"kind": kind}}), seed=0)
           for kind in ("pd", "lqr")}
for kind, result in flights.items():
    print(f"{kind}: rms error after settle {1000 * result.metrics['rms_error_after_settle_m']:.1f} mm, "
          f"rms swing {result.metrics['rms_swing_deg']:.2f} deg")

# %%
# Plot
# ----
# The load's xy path against its reference, then the tracking error ``|p_ref - p_L|``
# and the swing over time. The errors span decades, so the error axis is logarithmic
# (`set_value_scale`, docs/conventions.md "Figures").

fig = new_figure(9.0, 6.0)
path_ax, error_ax, swing_ax = fig.subplot_mosaic([["path", "error"], ["path", "swing"]]).values()
reference = flights["pd"].trace
path_ax.plot(reference["ref_x"], reference["ref_y"], "k--", lw=1.0, label="reference")
for kind, result in flights.items():
    trace = result.trace
    path_ax.plot(trace["load_x"], trace["load_y"], lw=1.0, label=kind)
    error_ax.plot(trace["t"], trace["err"], lw=1.0, label=kind)
    swing_ax.plot(trace["t"], np.degrees(np.hypot(trace["swing_x"], trace["swing_y"])), lw=1.0, label=kind)
set_value_scale(error_ax, np.concatenate([r.trace["err"] for r in flights.values()]), time_history=True)
# LQR's error runs about two decades below PD's: the axis goes down to a tenth of it.
error_ax.set_ylim(bottom=min(float(np.median(r.trace["err"])) for r in flights.values()) / 10.0)
path_ax.set(xlabel="x (m)", ylabel="y (m)", title="load path")
path_ax.set_aspect("equal", adjustable="datalim")
error_ax.set(ylabel="|p_ref - p_L| (m)", title="tracking error")
swing_ax.set(xlabel="t (s)", ylabel="swing (deg)")
for ax in (path_ax, error_ax, swing_ax):
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=FONT_PT)
legend_outside(path_ax, ncols=3, where="below")
