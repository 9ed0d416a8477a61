"""Fixed-step RK4 of the plant with its flight controller, in Python and compiled with CasADi.

One inner step (``inner_dt_s``): the flight controller samples the state and holds
thrust and moments for the step (a 500 Hz autopilot by default); RK4 advances the
state; then ``q`` and the quaternion are renormalised and the component of ``q_dot``
along ``q`` is removed (docs/conventions.md, "Plant dynamics"). The tension is evaluated at the start of
every inner step.

`ControlStepper` runs all inner steps of one control step in one call of a CasADi SX
Function with preallocated buffers; `rk4_step` is the readable reference it is tested
against. Where a C compiler is present, the Function is generated to C and compiled
once per machine (cached under ``$SLUNGLOAD_CACHE_DIR`` or ``~/.cache/slungload`` by
`slungload.plant.codegen`): a control step then runs as native code instead of in
CasADi's virtual machine (docs/findings/design.md, "Speed"). ``SLUNGLOAD_COMPILE=0``
turns compilation off.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from slungload.plant.codegen import bind_buffer, compilation_enabled, compile_function, find_compiler
from slungload.plant.dynamics import (
    FLOAT_OPS,
    LAG_SIZE,
    PARAM_NAMES,
    STATE_SIZE,
    Ops,
    ParamVector,
    full_derivative,
    param_vector,
)
from slungload.plant.flight_controller import flight_control_terms
from slungload.plant.params import PlantParams

__all__ = [
    "CASADI_OPS",
    "inner_step_terms",
    "rk4_step",
    "control_step_function",
    "ControlStepper",
]

CASADI_OPS = Ops(ca.sqrt, ca.fmin, ca.fmax)


def _renormalise(x: list[Any], ops: Ops) -> list[Any]:
    q = x[6:9]
    q_norm = ops.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    q = [c / q_norm for c in q]
    qd = x[9:12]
    along = q[0] * qd[0] + q[1] * qd[1] + q[2] * qd[2]
    qd = [qd[i] - along * q[i] for i in range(3)]
    quat = x[12:16]
    quat_norm = ops.sqrt(sum(c * c for c in quat))
    quat = [c / quat_norm for c in quat]
    return x[0:6] + q + qd + quat + x[16:]


def inner_step_terms(
    x: list[Any], accel_cmd: Sequence[Any], wind: Sequence[Any], p: ParamVector, dt: Any,
    ops: Ops, with_lag: bool,
) -> tuple[list[Any], Any, Any, list[Any]]:
    """One inner step over scalars: ``(x_next, tension_at_start, thrust, moment)``."""
    thrust, moment = flight_control_terms(x[12:16], x[16:19], accel_cmd, p, ops)

    def f(state: list[Any]) -> tuple[list[Any], Any]:
        return full_derivative(state, thrust, moment, p, wind, ops, with_lag)

    k1, tension = f(x)
    k2, _ = f([x[i] + 0.5 * dt * k1[i] for i in range(len(x))])
    k3, _ = f([x[i] + 0.5 * dt * k2[i] for i in range(len(x))])
    k4, _ = f([x[i] + dt * k3[i] for i in range(len(x))])
    x_next = [x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(len(x))]
    return _renormalise(x_next, ops), tension, thrust, moment


def rk4_step(
    x: np.ndarray, accel_cmd_mps2: Sequence[float], params: PlantParams, dt_s: float,
    wind_mps: Sequence[float] = (0.0, 0.0, 0.0),
) -> tuple[np.ndarray, float]:
    """One inner step on Python floats.

    Parameters
    ----------
    x : numpy.ndarray
        State (19, or 23 with rotor lag).
    accel_cmd_mps2 : sequence of float
        The acceleration command (3,) m/s^2.
    params : PlantParams
        True plant parameters.
    dt_s : float
        The step (s).
    wind_mps : sequence of float
        World-frame wind (3,) m/s.

    Returns
    -------
    tuple
        The next state and the cable tension (N) at the start.
    """
    x_next, tension, _, _ = inner_step_terms(
        np.asarray(x, dtype=float).tolist(), [float(a) for a in accel_cmd_mps2],
        [float(w) for w in wind_mps], param_vector(params), float(dt_s), FLOAT_OPS,
        params.rotor_lag_s > 0.0,
    )
    return np.array(x_next), float(tension)


@functools.lru_cache(maxsize=8)
def control_step_function(n_inner: int, with_lag: bool, command_per_inner_step: bool = False) -> ca.Function:
    """The SX Function of one control step: `n_inner` inner steps, as `ControlStepper` runs them.

    Parameters
    ----------
    n_inner : int
        Inner RK4 steps per control step.
    with_lag : bool
        Whether the state carries the rotor-lag states.
    command_per_inner_step : bool
        Whether each inner step takes its own command (a delayed command changes inside a
        control step; `slungload.plant.simulator.Plant`) instead of one held over all.

    Returns
    -------
    casadi.Function
        ``control_step(x, accel_cmd, wind, p, dt) -> (x_next, tension)``: the state
        (19 or 23), the command (3,) m/s^2 (or (3, n_inner), column ``i`` for inner step
        ``i``), the wind (3,) m/s, the parameters laid out as `PARAM_NAMES`, the inner step
        (s); the next state and the tension (N) at the start of each inner step (n_inner,).
        Cached per arguments.
    """
    n_x = STATE_SIZE + (LAG_SIZE if with_lag else 0)
    xs = ca.SX.sym("x", n_x)
    accel = ca.SX.sym("accel_cmd", 3)
    wind = ca.SX.sym("wind", 3)
    pv = ca.SX.sym("p", len(PARAM_NAMES))
    dt = ca.SX.sym("dt")
    p = ParamVector(*[pv[i] for i in range(pv.shape[0])])
    step_x, tension, _, _ = inner_step_terms(
        [xs[i] for i in range(n_x)], [accel[i] for i in range(3)], [wind[i] for i in range(3)],
        p, dt, CASADI_OPS, with_lag,
    )
    inner = ca.Function("inner_step", [xs, accel, wind, pv, dt], [ca.vertcat(*step_x), tension])
    # mapaccum threads x through n_inner steps and stacks the tensions; the other
    # inputs are repeated, so one call covers a whole control step.
    chain = inner.mapaccum("control_step", n_inner, [0], [0])
    x0 = ca.SX.sym("x0", n_x)
    commands = ca.SX.sym("accel_cmd", 3, n_inner) if command_per_inner_step else accel
    x_end, tensions = chain(x0, commands if command_per_inner_step else ca.repmat(accel, 1, n_inner),
                            ca.repmat(wind, 1, n_inner), ca.repmat(pv, 1, n_inner), ca.repmat(dt, 1, n_inner))
    name = "control_step_per_inner_command" if command_per_inner_step else "control_step"
    return ca.Function(name, [x0, commands, wind, pv, dt],
                       [x_end[:, -1], tensions.T], ["x", "accel_cmd", "wind", "p", "dt"],
                       ["x_next", "tension"])


@functools.lru_cache(maxsize=8)
def _compiled_control_step_function(n_inner: int, with_lag: bool, command_per_inner_step: bool) -> ca.Function | None:
    """The control-step Function compiled to a shared library, or None without a compiler."""
    compiler = find_compiler() if compilation_enabled() else None
    if compiler is None:
        return None
    return compile_function(control_step_function(n_inner, with_lag, command_per_inner_step), "simulator", compiler)


class ControlStepper:
    """Advances the plant by one control step (``n_inner`` inner RK4 steps) in compiled code.

    Holds its input and output arrays and the CasADi buffer that points at them, so a
    call allocates nothing. Not thread-safe: one stepper per simulator.

    Parameters
    ----------
    n_inner : int
        Inner RK4 steps per control step.
    with_lag : bool
        Whether the state carries the rotor-lag states.
    compiled : bool
        Use the compiled shared library when a C compiler is there.
    command_per_inner_step : bool
        `step` takes one command per inner step, (n_inner, 3), instead of one held over all.
    """

    def __init__(self, n_inner: int, with_lag: bool, compiled: bool = True,
                 command_per_inner_step: bool = False) -> None:
        self.n_inner = n_inner
        self.state_size = STATE_SIZE + (LAG_SIZE if with_lag else 0)
        self.command_per_inner_step = command_per_inner_step
        native = _compiled_control_step_function(n_inner, with_lag, command_per_inner_step) if compiled else None
        self.compiled = native is not None
        self._function = (native if native is not None
                          else control_step_function(n_inner, with_lag, command_per_inner_step))
        self._x = np.zeros(self.state_size)
        # (n_inner, 3) in C order is the (3, n_inner) column-major matrix the Function reads.
        self._accel = np.zeros((n_inner, 3) if command_per_inner_step else 3)
        self._wind = np.zeros(3)
        self._p = np.zeros(len(PARAM_NAMES))
        self._dt = np.zeros(1)
        self._x_next = np.zeros(self.state_size)
        self.tension_N = np.zeros(n_inner)
        # The buffer object must stay alive as long as the arrays are used with it.
        self._buffer, self._evaluate = bind_buffer(
            self._function, (self._x, self._accel, self._wind, self._p, self._dt), (self._x_next, self.tension_N))

    def set_params(self, params: PlantParams, inner_dt_s: float) -> None:
        """Use these true parameters and inner step from the next call on.

        Parameters
        ----------
        params : PlantParams
            True plant parameters.
        inner_dt_s : float
            The RK4 step (s).
        """
        self._p[:] = param_vector(params)
        self._dt[0] = inner_dt_s

    def step(self, x: np.ndarray, accel_cmd_mps2: np.ndarray, wind_mps: np.ndarray) -> np.ndarray:
        """The state after one control step; tensions land in `tension_N`.

        Parameters
        ----------
        x : numpy.ndarray
            State.
        accel_cmd_mps2 : numpy.ndarray
            The acceleration command (3,) m/s^2; with ``command_per_inner_step``, one
            per inner step (n_inner, 3).
        wind_mps : numpy.ndarray
            World-frame wind (3,) m/s.

        Returns
        -------
        numpy.ndarray
            The next state (a new array).
        """
        self._x[:] = x
        self._accel[:] = accel_cmd_mps2
        self._wind[:] = wind_mps
        self._evaluate()
        return self._x_next.copy()
