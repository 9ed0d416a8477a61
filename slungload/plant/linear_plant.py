"""The three axes of the per-axis linear model as one discrete-time plant
(docs/conventions.md, "The per-axis linear model"), its named signals and its simulation.

State (10,), `LINEAR_STATES`: the x axis ``[x_Q, x_Q_dot, swing_x, swing_rate_x]``, the y
axis likewise, then ``[z_Q, z_Q_dot]``; input (3,), `COMMAND_SIGNALS`: the commanded
acceleration (m/s^2, world frame). Each axis evolves by its exact zero-order hold
(`slungload.plant.linear_model`), uncoupled from the others.

Outputs (16,), `MOTION_SIGNALS`: the vehicle's position and velocity, the load's position
and velocity, the swing angles and their rates, i.e. what an ``Estimate`` holds, in its
order. In the linear model the load sits at ``x_L = x_Q + L swing`` horizontally and ``L``
below the vehicle, so every output is linear in the state except ``load_z = z_Q - L``,
which is affine: `linear_outputs` adds that offset. A `control.StateSpace` cannot hold it,
so `linear_plant_statespace` leaves ``load_z`` out (``slungload.interop`` has the plant
with all 16 outputs as a python-control system).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from slungload.plant.linear_model import LinearModel, horizontal_axis_model, vertical_axis_model
from slungload.plant.params import PlantParams

__all__ = [
    "LINEAR_STATES",
    "COMMAND_SIGNALS",
    "MOTION_SIGNALS",
    "LinearPlant",
    "linear_plant",
    "linear_outputs",
    "LinearPolicy",
    "simulate_linear",
    "horizontal_axis_statespace",
    "vertical_axis_statespace",
    "linear_plant_statespace",
]

LINEAR_STATES = ("quad_x", "quad_vx", "swing_x", "swing_rate_x", "quad_y", "quad_vy", "swing_y", "swing_rate_y",
                 "quad_z", "quad_vz")
"""State names of `linear_plant` (m, m/s, rad, rad/s)."""

COMMAND_SIGNALS = ("cmd_x", "cmd_y", "cmd_z")
"""The commanded acceleration (m/s^2), as in ``trace.csv``."""

MOTION_SIGNALS = ("quad_x", "quad_y", "quad_z", "quad_vx", "quad_vy", "quad_vz",
                  "load_x", "load_y", "load_z", "load_vx", "load_vy", "load_vz",
                  "swing_x", "swing_y", "swing_rate_x", "swing_rate_y")
"""The motion as 16 named signals, an ``Estimate``'s fields in order: vehicle position (m)
and velocity (m/s), load position (m) and velocity (m/s), swing angles (rad) and rates (rad/s)."""


@dataclass(frozen=True)
class LinearPlant:
    """The discrete three-axis linear plant ``x+ = Ad x + Bd u``, ``y = C x + offset``.

    Attributes
    ----------
    Ad : numpy.ndarray
        (10, 10) state transition over one step, block-diagonal over x, y, z.
    Bd : numpy.ndarray
        (10, 3) input matrix (per m/s^2 of command).
    C : numpy.ndarray
        (16, 10) outputs `MOTION_SIGNALS` from the state `LINEAR_STATES`.
    offset : numpy.ndarray
        (16,) constant output term: ``-L`` on ``load_z`` (m), zero elsewhere.
    dt_s : float
        The step (s).
    horizontal, vertical : LinearModel
        The per-axis models the matrices are built from.
    """

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    offset: np.ndarray
    dt_s: float
    horizontal: LinearModel
    vertical: LinearModel


def _index(name: str) -> int:
    return LINEAR_STATES.index(name)


def linear_plant(params: PlantParams, dt_s: float) -> LinearPlant:
    """The three-axis linear plant of nominal `params` discretised at `dt_s`.

    Parameters
    ----------
    params : PlantParams
        Nominal parameters (cable length and gravity are used).
    dt_s : float
        Step (s), > 0.

    Returns
    -------
    LinearPlant
        Matrices over one step (module docstring).
    """
    horizontal = horizontal_axis_model(params, dt_s)
    vertical = vertical_axis_model(params, dt_s)
    Ad = scipy.linalg.block_diag(horizontal.Ad, horizontal.Ad, vertical.Ad)
    Bd = scipy.linalg.block_diag(horizontal.Bd, horizontal.Bd, vertical.Bd)
    length = params.cable_length_m
    C = np.zeros((len(MOTION_SIGNALS), len(LINEAR_STATES)))
    offset = np.zeros(len(MOTION_SIGNALS))
    for axis in "xyz":
        C[MOTION_SIGNALS.index(f"quad_{axis}"), _index(f"quad_{axis}")] = 1.0
        C[MOTION_SIGNALS.index(f"quad_v{axis}"), _index(f"quad_v{axis}")] = 1.0
        C[MOTION_SIGNALS.index(f"load_{axis}"), _index(f"quad_{axis}")] = 1.0
        C[MOTION_SIGNALS.index(f"load_v{axis}"), _index(f"quad_v{axis}")] = 1.0
    for axis in "xy":
        # x_L = x_Q + L swing (the linear model's load, docs/conventions.md).
        C[MOTION_SIGNALS.index(f"load_{axis}"), _index(f"swing_{axis}")] = length
        C[MOTION_SIGNALS.index(f"load_v{axis}"), _index(f"swing_rate_{axis}")] = length
        C[MOTION_SIGNALS.index(f"swing_{axis}"), _index(f"swing_{axis}")] = 1.0
        C[MOTION_SIGNALS.index(f"swing_rate_{axis}"), _index(f"swing_rate_{axis}")] = 1.0
    offset[MOTION_SIGNALS.index("load_z")] = -length
    return LinearPlant(Ad, Bd, C, offset, float(dt_s), horizontal, vertical)


def linear_outputs(plant: LinearPlant, state: np.ndarray) -> np.ndarray:
    """The `MOTION_SIGNALS` ``C x + offset`` of `state` (..., 10), shape (..., 16), SI."""
    return np.asarray(state, dtype=float) @ plant.C.T + plant.offset


LinearPolicy = Callable[[float, np.ndarray], Any]
"""``policy(t_s, state)``: the command (3,) m/s^2 held over ``[t_s, t_s + dt_s)`` for the
state (10,) at ``t_s``."""


def simulate_linear(plant: LinearPlant, initial_state: np.ndarray, policy: LinearPolicy,
                    steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Run `policy` on the linear plant for `steps` steps from `initial_state`.

    At step ``k`` (time ``t = k dt_s``) the command is ``u_k = policy(t, x_k)`` and the
    state advances by ``x_{k+1} = Ad x_k + Bd u_k``.

    Parameters
    ----------
    plant : LinearPlant
        The plant (`linear_plant`).
    initial_state : numpy.ndarray
        (10,) state at ``t = 0``, `LINEAR_STATES`.
    policy : LinearPolicy
        Maps ``(t_s, state)`` to the command (3,) m/s^2.
    steps : int
        Number of control steps, >= 0.

    Returns
    -------
    states : numpy.ndarray
        (steps + 1, 10): ``x_0 ... x_steps``.
    commands : numpy.ndarray
        (steps, 3) m/s^2: ``u_0 ... u_{steps-1}``.
    """
    x = np.asarray(initial_state, dtype=float)
    if x.shape != (len(LINEAR_STATES),):
        raise ValueError(f"initial_state must have shape ({len(LINEAR_STATES)},), got {x.shape}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ValueError(f"steps must be an integer >= 0, got {steps!r}")
    states = np.zeros((steps + 1, x.size))
    commands = np.zeros((steps, len(COMMAND_SIGNALS)))
    states[0] = x
    for k in range(steps):
        u = np.asarray(policy(k * plant.dt_s, states[k]), dtype=float)
        if u.shape != (3,):
            raise ValueError(f"policy must return a (3,) command, got shape {u.shape}")
        commands[k] = u
        states[k + 1] = plant.Ad @ states[k] + plant.Bd @ u
    return states, commands


def _statespace(A: np.ndarray, B: np.ndarray, C: np.ndarray, dt_s: float, states: tuple[str, ...],
                inputs: tuple[str, ...], outputs: tuple[str, ...], name: str) -> Any:
    # python-control is imported when a system is built, not with this module: it imports
    # matplotlib.pyplot, which `import slungload.plant` must not load.
    import control

    return control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])), dt_s, states=list(states), inputs=list(inputs),
                      outputs=list(outputs), name=name)


def horizontal_axis_statespace(params: PlantParams, dt_s: float, axis: str = "x") -> Any:
    """One horizontal axis of the linear model as a discrete `control.StateSpace`.

    Parameters
    ----------
    params : PlantParams
        Nominal parameters.
    dt_s : float
        Sampling period (s), > 0; the zero-order hold of `horizontal_axis_model`.
    axis : {"x", "y"}
        Which axis names the signals.

    Returns
    -------
    control.StateSpace
        States ``quad_<axis>, quad_v<axis>, swing_<axis>, swing_rate_<axis>``, input
        ``cmd_<axis>``, outputs ``quad_<axis>, quad_v<axis>, load_<axis>, load_v<axis>,
        swing_<axis>, swing_rate_<axis>`` (SI; ``load = quad + L swing``).
    """
    if axis not in ("x", "y"):
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
    model = horizontal_axis_model(params, dt_s)
    length = params.cable_length_m
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [1.0, 0.0, length, 0.0], [0.0, 1.0, 0.0, length],
                  [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    states = (f"quad_{axis}", f"quad_v{axis}", f"swing_{axis}", f"swing_rate_{axis}")
    outputs = (f"quad_{axis}", f"quad_v{axis}", f"load_{axis}", f"load_v{axis}", f"swing_{axis}",
               f"swing_rate_{axis}")
    return _statespace(model.Ad, model.Bd, C, dt_s, states, (f"cmd_{axis}",), outputs, f"linear_{axis}")


def vertical_axis_statespace(params: PlantParams, dt_s: float) -> Any:
    """The vertical double integrator as a discrete `control.StateSpace`.

    Parameters
    ----------
    params : PlantParams
        Nominal parameters.
    dt_s : float
        Sampling period (s), > 0.

    Returns
    -------
    control.StateSpace
        States ``quad_z, quad_vz``, input ``cmd_z``, outputs ``quad_z, quad_vz, load_vz``
        (``load_z = quad_z - L`` is affine and left out, module docstring).
    """
    model = vertical_axis_model(params, dt_s)
    C = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    return _statespace(model.Ad, model.Bd, C, dt_s, ("quad_z", "quad_vz"), ("cmd_z",),
                       ("quad_z", "quad_vz", "load_vz"), "linear_z")


def linear_plant_statespace(params: PlantParams, dt_s: float) -> Any:
    """The three-axis linear plant (`linear_plant`) as a discrete `control.StateSpace`.

    Parameters
    ----------
    params : PlantParams
        Nominal parameters.
    dt_s : float
        Sampling period (s), > 0.

    Returns
    -------
    control.StateSpace
        States `LINEAR_STATES`, inputs `COMMAND_SIGNALS`, outputs `MOTION_SIGNALS`
        without ``load_z`` (15 signals; module docstring).
    """
    plant = linear_plant(params, dt_s)
    keep = [i for i, name in enumerate(MOTION_SIGNALS) if name != "load_z"]
    return _statespace(plant.Ad, plant.Bd, plant.C[keep], dt_s, LINEAR_STATES, COMMAND_SIGNALS,
                       tuple(MOTION_SIGNALS[i] for i in keep), "linear_plant")
