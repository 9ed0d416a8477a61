"""
A python-control interconnection
================================

`slungload.interop` turns a controller or an estimator into a discrete-time
``control.NonlinearIOSystem`` with named signals, so python-control's ``interconnect``,
``linearize`` and ``input_output_response`` work on the very code the closed loop flies.
Here LQR closes the loop on the linear plant it was designed on.
"""

# %%
# The loop
# --------
# The controller's system reads the 16 estimate signals and the load reference (``ref_*``
# at ``t``, and ``ref1_*`` at ``t + dt``: LQR differences it for the jerk) and outputs the
# command ``cmd_x, cmd_y, cmd_z``; `interop.linear_plant_iosystem` is the per-axis linear
# plant with all 16 estimate signals as outputs. ``interconnect`` joins them by name.

import control
import numpy as np

from slungload import interop
from slungload.controllers import LQRController
from slungload.plant import HUMMINGBIRD, LINEAR_STATES
from slungload.studies.figure_rules import FONT_PT, legend_outside, new_figure
from slungload.trajectories import Hover

DT_S = 0.02
lqr = LQRController(HUMMINGBIRD, control_dt_s=DT_S)
reference = interop.reference_signal_names(lqr.reference_preview_steps)
loop = control.interconnect([interop.linear_plant_iosystem(HUMMINGBIRD, DT_S), interop.as_iosystem(lqr)],
                            inplist=list(reference), outlist=["load_x", "swing_x", "cmd_x"])
hover = np.zeros(loop.nstates)
hover[LINEAR_STATES.index("quad_z")] = HUMMINGBIRD.cable_length_m  # the load at rest at the origin
poles = control.linearize(loop, hover, np.zeros(len(reference))).poles()
print(f"{loop.nstates} states, {len(reference)} reference inputs; "
      f"largest |pole| {np.abs(poles).max():.4f} (< 1: stable)")

# %%
# A step of the reference
# -----------------------
# The load reference jumps 0.5 m in x at t = 0 (`interop.reference_signals` samples a
# trajectory into the reference inputs); python-control computes the response. The x and
# y axes share one design, so their poles coincide: 10 states, 6 distinct poles.

times = np.arange(250) * DT_S
inputs = interop.reference_signals(Hover(position=(0.5, 0.0, 0.0)), times, DT_S, lqr.reference_preview_steps)
response = control.input_output_response(loop, times, inputs, hover)

fig = new_figure(9.0, 5.0)
axes = fig.subplot_mosaic([["poles", "load_x"], ["poles", "swing_x"], ["poles", "cmd_x"]], width_ratios=[1, 2])
circle = np.exp(1j * np.linspace(-0.5, 0.5, 200))
axes["poles"].plot(circle.real, circle.imag, "k-", lw=0.6, label="unit circle")
axes["poles"].plot(poles.real, poles.imag, "x", color="C3", label="closed-loop poles")
axes["poles"].set(xlabel="Re", ylabel="Im", title="poles at hover (near z = 1)")
axes["poles"].set_aspect("equal", adjustable="datalim")
legend_outside(axes["poles"], where="below", ncols=2)
for (name, scale, unit), output in zip((("load_x", 1.0, "m"), ("swing_x", np.degrees(1.0), "deg"),
                                        ("cmd_x", 1.0, "m/s^2")), response.outputs, strict=True):
    axes[name].plot(times, scale * output, lw=1.0)
    axes[name].set_ylabel(f"{name} ({unit})", fontsize=FONT_PT)
    if name != "cmd_x":
        axes[name].sharex(axes["cmd_x"])
        axes[name].tick_params(labelbottom=False)
axes["load_x"].set_title("a 0.5 m step in ref_x")
axes["cmd_x"].set_xlabel("t (s)")
for ax in axes.values():
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=FONT_PT)
