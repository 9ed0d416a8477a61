"""
A controller of your own, checked and flown
===========================================

A controller of your own is built on the skeleton every shipped kind uses,
`slungload.controllers.ControllerBase` (docs/conventions.md, "The part skeleton"):
``Kind(model, control_dt_s, options)``; its ``act`` refuses a non-finite estimate, calls
the law you write, ``unclipped_command``, and clips the result to
``options.command_limit_mps2``. `slungload.testing.check_controller` checks it against
the contract every shipped kind keeps; registered, it flies in scenarios and studies.
"""

# %%
# The controller
# --------------
# A PD law on the vehicle's position, holding it a cable length above the load
# reference, with the reference's velocity and acceleration fed forward (the law of the
# shipped ``pd``, with one set of gains for all three axes). The options are a frozen
# dataclass whose constraints are checked on construction (``HoldAboveOptions(kp=-1.0)``
# is refused in one line).

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from slungload.constraints import Checked, positive
from slungload.controllers import ControllerBase, ControllerKind, register_controller
from slungload.plant import HUMMINGBIRD
from slungload.studies import load_scenario, run_episode
from slungload.studies.figure_rules import FONT_PT, legend_outside, new_figure, set_value_scale
from slungload.testing import check_controller


@dataclass(frozen=True)
class HoldAboveOptions(Checked):
    """Gains of `HoldAbove`."""

    kp: Annotated[float, positive()] = 4.0  # 1/s^2
    kd: Annotated[float, positive()] = 3.6  # 1/s
    command_limit_mps2: Annotated[float, positive()] = 10.0  # m/s^2


class HoldAbove(ControllerBase):
    """Holds the vehicle a cable length above the load reference: a PD on the vehicle's
    position and velocity plus the reference acceleration (m/s^2)."""

    name = "hold-above"
    state_names = ()  # no internal state (python-control interop and the checks rely on it)

    def unclipped_command(self, t, estimate, reference):
        target = reference.sample(t)
        error = target.pos + [0.0, 0.0, self.model.cable_length_m] - estimate.quad_position_m
        return self.options.kp * error + self.options.kd * (target.vel - estimate.quad_velocity_mps) + target.acc


# %%
# Check it
# --------
# Pass a factory rather than one controller, so that determinism is checked on two
# built alike. Each broken rule is an `AssertionError` naming it; a law that adds
# gravity to its command, for one, is caught:

check_controller(lambda: HoldAbove(HUMMINGBIRD, 0.02, HoldAboveOptions()))
print("hold-above keeps the contract")


class WithGravity(HoldAbove):
    def unclipped_command(self, t, estimate, reference):
        return super().unclipped_command(t, estimate, reference) + [0.0, 0.0, 9.81]


try:
    check_controller(lambda: WithGravity(HUMMINGBIRD, 0.02, HoldAboveOptions()))
except AssertionError as exc:
    print(f"with gravity: {exc}")

# %%
# Fly it
# ------
# Registered, it is a scenario's ``[controller] kind = "hold-above"`` (and so a row of
# a study), its table read and refused key by key from the options' declarations. Here
# it flies the shipped ``line`` with three position gains, on the same seed.

register_controller("hold-above", ControllerKind(HoldAbove, HoldAboveOptions), replace=True)
try:
    load_scenario("line", {"controller": {"kind": "hold-above", "kp": -1.0}})
except ValueError as exc:  # a ConfigError
    print(exc)
flights = {f"kp = {kp:g} 1/s^2": run_episode(load_scenario("line", {"controller": {"kind": "hold-above", "kp": kp}}),
                                            seed=0)
           for kp in (1.0, 4.0, 16.0)}

fig = new_figure(9.0, 3.5)
ax = fig.subplots()
for kind, result in flights.items():
    ax.plot(result.trace["t"], result.trace["err"], lw=1.0,
            label=f"{kind}: rms after settle {1000 * result.metrics['rms_error_after_settle_m']:.1f} mm")
set_value_scale(ax, np.concatenate([r.trace["err"] for r in flights.values()]), time_history=True)
ax.set(xlabel="t (s)", ylabel="|p_ref - p_L| (m)", title="line, seed 0")
ax.grid(alpha=0.3)
ax.tick_params(labelsize=FONT_PT)
legend_outside(ax)
