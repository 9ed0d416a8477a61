"""The closed loop with the plant's side of a control step in one compiled call.

When nothing needs per-step Python but the controller (`applies`: the stock sensors and
wind model, the pass-through estimator, no observer), `fly` runs an episode with one
call per control step of a CasADi Function, generated to C and compiled like the
plant's own step (`slungload.plant.codegen.compile_function`), that does what
`Plant.step`, `Sensors.measure` and `PassThroughEstimator.update` do in Python:

1. the wind of the step, ``mean + gust``, and the next gust ``phi gust + drive z``
   (`slungload.plant.WindModel`);
2. the inner RK4 steps with the flight controller (`slungload.plant.ControlStepper`'s
   Function) and the count of inner steps with a slack cable;
3. the true readings of the new state (vehicle position and velocity, load position,
   swing angles) and the observation: the readings of ``latency_steps`` steps ago plus
   the noise, with its dropped channels (`slungload.plant.Sensors`);
4. the pass-through estimate: each channel's last valid reading, and the rates of the
   load position and swing by finite difference over the time since the previous
   valid reading (`slungload.estimation.PassThroughEstimator`);
5. screens for the divergence check: when one fires, the plant's own check decides.

The random numbers are drawn before the episode from the same Generators, in the same
order, as the per-step loop draws them (`draw_inputs`), so both give the same numbers;
the trace is assembled with NumPy after the episode, and the plant and the estimator
are left as the per-step loop leaves them. The arithmetic is the same IEEE operations
in the same order, so the two paths agree to rounding (tests/test_compiled_loop.py).

`LoopBatch` flies the same compiled step for a caller that acts between steps (the
Gymnasium environments), in slots stepped together by one call.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from slungload.controllers.base import Controller
from slungload.estimate import Estimate
from slungload.estimation.base import Estimator
from slungload.estimation.passthrough import PassThroughEstimator
from slungload.plant.codegen import bind_buffer, compilation_enabled, compile_function, find_compiler
from slungload.plant.disturbances import WindModel
from slungload.plant.dynamics import LAG_SIZE, PARAM_NAMES, STATE_SIZE, param_vector
from slungload.plant.integrator import ControlStepper, control_step_function
from slungload.plant.sensors import Sensors
from slungload.plant.simulator import Plant
from slungload.reference import Reference
from slungload.trace import TRACE_COLUMNS

__all__ = ["LoopBatch", "applies", "draw_inputs", "fly", "fly_chunked"]

_TRUTH = 11          # quad position (3), quad velocity (3), load position (3), swing (2)
_ESTIMATE = 16       # quad position, quad velocity, load position, load velocity (3 each), swing, swing rate (2 each)
_CHANNELS = ((0, 3), (3, 3), (6, 3), (9, 2))   # offset and size of each sensor channel in a truth row
_STEP = _TRUTH + 4 + 3 + 1 + _TRUTH   # noise, dropped flags, gust draw, observation time, delayed truth
_SCREENS = 5         # sum of the state, largest |swing| (rad), largest |x_L,i| (m), q_z, slack inner steps


def applies(plant: Plant, estimator: Estimator, observers: Sequence[Any]) -> bool:
    """Whether `slungload.simulate` flies these parts with `fly`.

    Parameters
    ----------
    plant : Plant
        The plant; its sensors and wind model must be the stock `Sensors` (with the
        load-position sensor) and `WindModel` (with the Gauss-Markov gust), it must step with
        the stock `ControlStepper.step` (not one patched in): the rigid cable, with no command
        delay (`Plant.command_delay_steps`). A Dryden wind or a delay flies the per-step loop;
        so does the elastic cable, whose plant steps compiled too
        (`slungload.plant.elastic_cable.ElasticStepper`) but whose loop runs in Python
        (`slungload.closed_loop.ClosedLoop`).
    estimator : Estimator
        Must be a `PassThroughEstimator` (exactly that class).
    observers : sequence
        Must be empty: an observer sees every step's observation and plant.

    Returns
    -------
    bool
        True when nothing but the controller needs Python at each step.
    """
    return (not observers and not plant.elastic_cable and type(estimator) is PassThroughEstimator
            and type(plant.sensors) is Sensors and plant.sensors.noise.load_position_sensor
            and type(plant.wind_model) is WindModel and plant.wind_model.dryden is None
            and plant.command_delay_steps == 0
            and getattr(plant.stepper.step, "__func__", None) is ControlStepper.step)


@functools.lru_cache(maxsize=8)
def _loop_step_function(n_inner: int, with_lag: bool) -> ca.Function:
    n_x = STATE_SIZE + (LAG_SIZE if with_lag else 0)
    n_p = len(PARAM_NAMES)
    carry = ca.SX.sym("carry", n_x + _ESTIMATE + 2 + 3)
    accel = ca.SX.sym("accel_cmd", 3)
    step = ca.SX.sym("step", _STEP)
    const = ca.SX.sym("const", n_p + 1 + 1 + 3 + 2)
    x, est = carry[:n_x], carry[n_x:n_x + _ESTIMATE]
    t_valid_load, t_valid_swing = carry[n_x + _ESTIMATE], carry[n_x + _ESTIMATE + 1]
    gust = carry[n_x + _ESTIMATE + 2:]
    p, dt, use_delayed = const[:n_p], const[n_p], const[n_p + 1]
    wind_mean, phi, drive = const[n_p + 2:n_p + 5], const[n_p + 5], const[n_p + 6]
    noise, dropped = step[:_TRUTH], step[_TRUTH:_TRUTH + 4]
    gust_draw, t_obs = step[_TRUTH + 4:_TRUTH + 7], step[_TRUTH + 7]
    delayed = step[_TRUTH + 8:]

    x_next, tension = control_step_function(n_inner, with_lag)(x, accel, wind_mean + gust, p, dt)
    gust_next = phi * gust + drive * gust_draw
    length = p[PARAM_NAMES.index("length")]
    truth = ca.vertcat(x_next[0:3] - length * x_next[6:9], x_next[3:6] - length * x_next[9:12], x_next[0:3],
                       ca.atan2(x_next[6], -x_next[8]), ca.atan2(x_next[7], -x_next[8]))
    reading = ca.if_else(use_delayed, delayed, truth) + noise
    held = [ca.if_else(dropped[c], est[offset:offset + size] if c < 3 else est[12:14],
                       reading[offset:offset + size]) for c, (offset, size) in enumerate(_CHANNELS)]
    load_rate = ca.if_else(dropped[2], est[9:12], (reading[6:9] - est[6:9]) / (t_obs - t_valid_load))
    swing_rate = ca.if_else(dropped[3], est[14:16], (reading[9:11] - est[12:14]) / (t_obs - t_valid_swing))
    carry_next = ca.vertcat(x_next, held[0], held[1], held[2], load_rate, held[3], swing_rate,
                            ca.if_else(dropped[2], t_valid_load, t_obs), ca.if_else(dropped[3], t_valid_swing, t_obs),
                            gust_next)
    swing_abs = ca.fmax(ca.fabs(truth[9]), ca.fabs(truth[10]))
    box = ca.fmax(ca.fmax(ca.fabs(x_next[0]), ca.fabs(x_next[1])), ca.fabs(x_next[2]))
    screens = ca.vertcat(ca.sum1(x_next), swing_abs, box, x_next[8], ca.sum1(tension < 0.0))
    return ca.Function("loop_step", [carry, accel, step, const], [carry_next, tension, ca.vertcat(screens, truth)],
                       ["carry", "accel_cmd", "step", "const"], ["carry_next", "tension", "screens_truth"])


@functools.lru_cache(maxsize=8)
def _compiled_loop_step_function(n_inner: int, with_lag: bool) -> ca.Function:
    function = _loop_step_function(n_inner, with_lag)
    compiler = find_compiler() if compilation_enabled() else None
    compiled = compile_function(function, "closed loop", compiler) if compiler is not None else None
    return compiled if compiled is not None else function


def draw_inputs(plant: Plant, n: int, first_step: int = 0) -> np.ndarray:
    """The random inputs of `n` control steps, drawn as the per-step loop draws them.

    Call right after `Plant.reset`. Row ``k`` holds what step ``k`` draws: the noise of
    the observation at its end (std times a standard normal, channels in `Sensors`'
    order, zero for a channel without noise), its dropped channels (1.0: dropped), the
    gust's standard normal draws and the observation's time (s). With dropouts the
    normal and uniform draws interleave, so they are drawn step by step; without, in one
    batch, which a `numpy.random.Generator` fills with the same numbers in the same order.

    Parameters
    ----------
    plant : Plant
        A plant with the stock `Sensors` and `WindModel`, just reset.
    n : int
        Control steps.
    first_step : int
        The first of them (a flight drawn in chunks, `fly_chunked`: the Generators fill
        rows in order, so chunks drawn in turn hold the numbers one draw of them all
        would); it sets the observation times.

    Returns
    -------
    numpy.ndarray
        (n, 19): noise (11), dropped flags (4), gust draws (3), observation time (s).
    """
    sensors, wind = plant.sensors, plant.wind_model
    rows = np.zeros((n, _TRUTH + 8))
    rng = sensors.rng
    channels = [(offset, size, std) for (offset, size), std in zip(_CHANNELS, sensors.channel_std, strict=True)]
    dropout = sensors.noise.dropout_prob
    if dropout > 0:
        for k in range(n):
            for c, (offset, size, std) in enumerate(channels):
                if std > 0:
                    rows[k, offset:offset + size] = std * rng.standard_normal(size)
                if rng.random() < dropout:
                    rows[k, _TRUTH + c] = 1.0
    else:
        noisy = [(offset, size, std) for offset, size, std in channels if std > 0]
        draws = rng.standard_normal((n, sum(size for _, size, _ in noisy)))
        column = 0
        for offset, size, std in noisy:
            rows[:, offset:offset + size] = std * draws[:, column:column + size]
            column += size
    if wind.params.gust_std_mps > 0:
        rows[:, _TRUTH + 4:_TRUTH + 7] = wind.rng.standard_normal((n, 3))
    rows[:, _TRUTH + 7] = np.arange(first_step + 1, first_step + n + 1) * plant.control_dt_s
    return rows


def fly(plant: Plant, estimator: Estimator, controller: Controller, reference: Reference,
        n: int, plant_rng: np.random.Generator, controller_rng: np.random.Generator,
        estimator_rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fly up to `n` control steps; the parts are reset first, as in `slungload.simulate`.

    Parameters
    ----------
    plant, estimator, controller, reference
        The parts, for which `applies` holds.
    n : int
        Control steps, >= 1.
    plant_rng, controller_rng, estimator_rng : numpy.random.Generator
        The streams of `slungload.closed_loop.episode_seeds`.

    Returns
    -------
    tuple of numpy.ndarray
        The trace rows (steps, len(`TRACE_COLUMNS`)), the swing covariance per step
        (steps, 2, 2; NaN) and each ``Controller.act``'s wall time (steps,) ns.
    """
    assert isinstance(estimator, PassThroughEstimator), "fly needs parts for which applies() holds"
    first = _reset(plant, estimator, controller, plant_rng, controller_rng, estimator_rng)
    inputs = draw_inputs(plant, n)
    loop = _bind_loop_step(plant, first)
    flown = _run_steps(plant, controller, reference, loop, inputs, n)
    latency = plant.sensors.noise.latency_steps
    _leave_as_per_step_loop(plant, estimator, flown.carries[flown.steps], flown.carries[flown.steps - 1],
                            flown.screens, inputs, loop.tension, flown.steps, latency, flown.steps - 1)
    trace = _trace(_reference_positions(reference, flown.steps, plant.control_dt_s), flown.carries, flown.screens,
                   flown.commands, flown.steps, plant.control_dt_s, plant.stepper.state_size)
    return trace, flown.swing_cov[:flown.steps], flown.step_ns[:flown.steps]


Emit = Callable[[np.ndarray, np.ndarray, np.ndarray], None]
"""Takes a chunk of a flight: its trace rows, swing covariances and controller times (as `fly` returns them)."""


def fly_chunked(plant: Plant, estimator: Estimator, controller: Controller, reference: Reference,
                n: int, plant_rng: np.random.Generator, controller_rng: np.random.Generator,
                estimator_rng: np.random.Generator, chunk_steps: int, emit: Emit) -> int:
    """`fly`, `chunk_steps` control steps at a time, each chunk handed to `emit` as it is
    flown: memory is that of one chunk, however long the flight.

    The chunks hold the rows `fly` returns, bit for bit (the random inputs are drawn a
    chunk at a time from the same Generators, `draw_inputs`; the delayed readings of the
    sensor latency carry over from one chunk to the next), and the parts are left as
    `fly` leaves them.

    Parameters
    ----------
    plant, estimator, controller, reference
        The parts, for which `applies` holds.
    n : int
        Control steps, >= 1.
    plant_rng, controller_rng, estimator_rng : numpy.random.Generator
        The streams of `slungload.closed_loop.episode_seeds`.
    chunk_steps : int
        Control steps per chunk, >= 1.
    emit : callable
        ``emit(rows, swing_cov, step_ns)`` per chunk: the trace rows (steps,
        len(`TRACE_COLUMNS`)), the swing covariances (steps, 2, 2; NaN) and each
        ``Controller.act``'s wall time (steps,) ns.

    Returns
    -------
    int
        Control steps flown (fewer than `n` when the plant diverged).
    """
    assert isinstance(estimator, PassThroughEstimator), "fly_chunked needs parts for which applies() holds"
    first = _reset(plant, estimator, controller, plant_rng, controller_rng, estimator_rng)
    loop = _bind_loop_step(plant, first)
    latency, dt, n_x = plant.sensors.noise.latency_steps, plant.control_dt_s, plant.stepper.state_size
    # Screens rows of the `latency` steps before a chunk and of its start (row 0 repeated before the flight).
    history = np.zeros((latency + 1, _SCREENS + _TRUTH))
    history[:, _SCREENS:] = np.concatenate(plant.true_readings())
    slack_steps, done = 0, 0
    last_valid = [0, 0, 0, 0]  # each channel's last observation not dropped that the estimator saw
    deferred: tuple[int, list[bool]] | None = None  # the last step's observation: seen once a later step flies
    flown: _Flown | None = None
    while done < n and not plant.diverged:
        inputs = draw_inputs(plant, min(chunk_steps, n - done), done)
        flown = _run_steps(plant, controller, reference, loop, inputs, len(inputs), done, history)
        steps, screens = flown.steps, flown.screens
        slack_steps += round(float(np.sum(screens[latency + 1:latency + steps + 1, 4])))
        if deferred is not None:
            last_valid = [deferred[0] if valid else j for j, valid in zip(last_valid, deferred[1], strict=True)]
        kept = inputs[:steps, _TRUTH:_TRUTH + 4] == 0.0  # row i: observation done + i + 1 not dropped
        for c in range(4):
            valid = np.flatnonzero(kept[:steps - 1, c])
            if valid.size:
                last_valid[c] = done + int(valid[-1]) + 1
        deferred = (done + steps, kept[steps - 1].tolist())
        emit(_trace(_reference_positions(reference, steps, dt, done), flown.carries, screens[latency:], flown.commands,
                    steps, dt, n_x, done), flown.swing_cov[:steps], flown.step_ns[:steps])
        history = screens[steps:steps + latency + 1].copy()
        done += steps
    assert flown is not None, "fly_chunked needs n >= 1"
    _leave(plant, estimator, flown.carries[flown.steps], flown.carries[flown.steps - 1], loop.tension, done,
           slack_steps, list(history), [float(j) * dt for j in last_valid])
    return done


@dataclass(frozen=True)
class _LoopStep:
    """The loop-step Function bound to the arrays it reads and writes in place."""

    evaluate: Callable[[], None]
    buffer: Any          # owns the bindings; kept alive as long as `evaluate` is used
    carry: np.ndarray
    accel: np.ndarray
    step: np.ndarray
    const: np.ndarray
    carry_next: np.ndarray
    tension: np.ndarray
    screens_truth: np.ndarray


@dataclass(frozen=True)
class _Flown:
    """What `_run_steps` records: rows ``0..steps`` of carries and screens are filled."""

    carries: np.ndarray
    screens: np.ndarray
    commands: np.ndarray
    swing_cov: np.ndarray
    step_ns: np.ndarray
    steps: int


def _reset(plant: Plant, estimator: Estimator, controller: Controller, plant_rng: np.random.Generator,
           controller_rng: np.random.Generator, estimator_rng: np.random.Generator) -> Estimate:
    observation = plant.reset(plant_rng)
    estimator.reset(estimator_rng)
    controller.reset(controller_rng)
    return estimator.update(observation, np.zeros(3))


def _bind_loop_step(plant: Plant, first: Estimate) -> _LoopStep:
    stepper, wind = plant.stepper, plant.wind_model
    function = _compiled_loop_step_function(stepper.n_inner, stepper.state_size > STATE_SIZE)
    n_x = stepper.state_size
    carry = np.zeros(n_x + _ESTIMATE + 5)
    carry[:n_x] = plant.get_state()
    carry[n_x:n_x + _ESTIMATE] = np.concatenate([
        first.quad_position_m, first.quad_velocity_mps, first.load_position_m, first.load_velocity_mps,
        first.swing_rad, first.swing_rate_radps])
    carry[n_x + _ESTIMATE + 2:] = wind.get_state()
    accel, step, tension = np.zeros(3), np.zeros(_STEP), np.zeros(stepper.n_inner)
    const = np.concatenate([param_vector(plant.params),
                            [plant.inner_dt_s, 1.0 if plant.sensors.noise.latency_steps else 0.0],
                            wind.mean_mps, [wind.gust_decay, wind.gust_drive_mps]])
    carry_next, screens_truth = np.zeros_like(carry), np.zeros(_SCREENS + _TRUTH)
    buffer, evaluate = bind_buffer(function, (carry, accel, step, const), (carry_next, tension, screens_truth))
    return _LoopStep(evaluate, buffer, carry, accel, step, const, carry_next, tension, screens_truth)


def _run_steps(plant: Plant, controller: Controller, reference: Reference, loop: _LoopStep,
               inputs: np.ndarray, n: int, first_step: int = 0, history: np.ndarray | None = None) -> _Flown:
    """Fly steps ``first_step ..`` (at most `n`); `history`: the screens rows of the steps
    before (`fly_chunked`: sensor latency + 1 rows, the last the chunk's start), which
    `_Flown.screens` then begins with; None: a flight's start."""
    n_x = plant.stepper.state_size
    latency = plant.sensors.noise.latency_steps
    dt = plant.control_dt_s
    carry, step, screens_truth = loop.carry, loop.step, loop.screens_truth
    carries = np.zeros((n + 1, carry.size))
    carries[0] = carry
    prefix = 0 if history is None else len(history) - 1
    screens = np.zeros((prefix + n + 1, _SCREENS + _TRUTH))
    if history is None:
        screens[0, _SCREENS:] = np.concatenate(plant.true_readings())
    else:
        screens[:prefix + 1] = history
    commands = np.zeros((n, 3))
    swing_cov = np.full((n, 2, 2), np.nan)
    step_ns = np.zeros(n, dtype=np.int64)
    swing_screen_rad = math.radians(plant.limits.max_swing_deg) * (1.0 - 1e-9)
    box_screen_m = plant.limits.box_half_width_m * (1.0 - 1e-9)
    e = n_x
    steps = 0
    pending = plant.pending_events
    for k in range(n):
        t = (first_step + k) * dt
        row = carries[k]
        estimate = Estimate(t, row[e:e + 3], row[e + 3:e + 6], row[e + 6:e + 9], row[e + 9:e + 12],
                            row[e + 12:e + 14], row[e + 14:e + 16], swing_cov[k])
        commands[k], step_ns[k] = _act(controller, t, estimate, reference)
        loop.accel[:] = commands[k]
        steps = k + 1
        if pending and pending[0].t_s <= t + 1e-9:
            _apply_plant_events(plant, loop.carry, loop.const, first_step + k)
            pending = plant.pending_events
        step[:_TRUTH + 8] = inputs[k]
        if latency:
            step[_TRUTH + 8:] = screens[max(0, prefix + k + 1 - latency), _SCREENS:]
        loop.evaluate()
        carries[k + 1] = loop.carry_next
        screens[prefix + k + 1] = screens_truth
        carry[:] = loop.carry_next
        total, swing_abs, box, q_z, _ = screens_truth[:_SCREENS].tolist()
        if not math.isfinite(total) or swing_abs > swing_screen_rad or box > box_screen_m or q_z >= 0.0:
            plant.set_state(carry[:n_x], first_step + k + 1)
            plant.check_divergence()
            if plant.diverged:
                break
    return _Flown(carries, screens, commands, swing_cov, step_ns, steps)


def _act(controller: Controller, t: float, estimate: Estimate, reference: Reference) -> tuple[np.ndarray, int]:
    started = time.perf_counter_ns()
    command = np.asarray(controller.act(t, estimate, reference), dtype=float)
    elapsed_ns = time.perf_counter_ns() - started
    if command.shape != (3,):
        raise ValueError(f"command must have shape (3,), got {command.shape}")
    if not all(map(math.isfinite, command.tolist())):
        raise ValueError(f"command must be finite, got {command.tolist()}")
    return command, elapsed_ns


def _apply_plant_events(plant: Plant, carry: np.ndarray, const: np.ndarray, k: int) -> None:
    n_x = plant.stepper.state_size
    plant.set_state(carry[:n_x], k)
    plant.apply_due_events()
    carry[:n_x] = plant.get_state()
    const[:len(PARAM_NAMES)] = param_vector(plant.params)


def _leave_as_per_step_loop(plant: Plant, estimator: PassThroughEstimator, last: np.ndarray, seen_carry: np.ndarray,
                            screens: np.ndarray, inputs: np.ndarray, tension: np.ndarray, steps: int,
                            latency: int, seen: int) -> None:
    """`last`: the carry after `steps` steps (>= 1); `seen_carry`: the carry holding the estimate
    of observation `seen`, the last the estimator saw (`steps - 1` after `simulate`: the
    loop ends on a step; `steps` for a caller that estimated after the last step)."""
    # A channel's reading time is that of its last observation not dropped (the first one
    # never is); observation j >= 1 is made at the end of step j - 1.
    valid = np.ones((seen + 1, 4), dtype=bool)
    valid[1:] = inputs[:seen, _TRUTH:_TRUTH + 4] == 0.0
    t_valid = [float(np.flatnonzero(valid[:, c])[-1]) * plant.control_dt_s for c in range(4)]
    _leave(plant, estimator, last, seen_carry, tension, steps, round(float(np.sum(screens[1:steps + 1, 4]))),
           [screens[max(0, j)] for j in range(steps - latency, steps + 1)], t_valid)


def _leave(plant: Plant, estimator: PassThroughEstimator, last: np.ndarray, seen_carry: np.ndarray,
           tension: np.ndarray, steps: int, slack_steps: int, history: list[np.ndarray], t_valid: list[float]) -> None:
    """`_leave_as_per_step_loop` given the count of slack inner steps, the screens rows of
    the sensor history (steps ``steps - latency .. steps``) and each channel's reading time (s)."""
    n_x = plant.stepper.state_size
    wind = plant.wind_model
    wind.set_state(last[n_x + _ESTIMATE + 2:])
    plant.set_flown_state(last[:n_x], steps, tension, slack_steps, wind.wind_mps)
    plant.sensors.set_history([tuple(row[_SCREENS + offset:_SCREENS + offset + size].copy()
                                     for offset, size in _CHANNELS) for row in history])
    est = seen_carry[n_x:n_x + _ESTIMATE]
    held = [est[0:3], est[3:6], est[6:9], est[12:14]]
    estimator.set_state(np.concatenate(
        [np.concatenate([[1.0], value, [t]]) for value, t in zip(held, t_valid, strict=True)]
        + [est[9:12], est[14:16]]))


def _reference_positions(reference: Reference, steps: int, dt: float, first_step: int = 0) -> np.ndarray:
    """The load reference's position at each step's start (steps, 3) m."""
    times = np.arange(first_step, first_step + steps) * dt
    return np.array([reference.sample(t).pos for t in times.tolist()]).reshape(steps, 3)


def _trace(ref: np.ndarray, carries: np.ndarray, screens: np.ndarray, commands: np.ndarray, steps: int,
           dt: float, n_x: int, first_step: int = 0) -> np.ndarray:
    """The trace rows (`TRACE_COLUMNS`) of `steps` flown steps from `first_step`, `ref` the reference positions."""
    data = np.empty((steps, len(TRACE_COLUMNS)))
    data[:, 0] = np.arange(first_step, first_step + steps) * dt
    state = carries[:steps]
    truth = screens[:steps, _SCREENS:]
    data[:, 1:4] = ref
    data[:, 4:7] = state[:, 0:3]
    data[:, 7:10] = truth[:, 0:3]
    data[:, 10:12] = truth[:, 9:11]
    data[:, 12:14] = state[:, n_x + 12:n_x + 14]
    data[:, 14:17] = commands[:steps]
    # As the per-step loop computes it (a dot product), so the two agree to the last bit.
    data[:, 17] = [math.sqrt(d.dot(d)) for d in ref - state[:, 0:3]]
    return data



class LoopBatch:
    """Episodes of the compiled closed loop in `n` slots, stepped together by one call a
    control step of the loop-step Function mapped over the slots (CasADi's serial map of the
    compiled step: each slot runs the compiled code `fly` runs, so a slot flies the numbers
    `fly` flies for the same parts, seed and commands).

    The caller owns the controllers: `estimates` gives each slot's estimate as `fly` builds
    it, the caller computes the commands, `step` flies them (`step_one` flies one slot of a
    batch of one, with less NumPy per step). A slot is started by `start` (its plant and
    estimator reset as in `slungload.simulate`); `plant` leaves its parts as the per-step
    loop leaves them. Every plant must have the step structure given here (inner steps,
    rotor lag, control period) and the stock parts `applies` asks for.

    Parameters
    ----------
    n : int
        Slots, >= 1.
    n_inner : int
        Inner RK4 steps a control step.
    with_lag : bool
        The plants model the rotor lag (their state has `LAG_SIZE` more entries).
    max_steps : int
        Control steps an episode may fly, >= 1.
    dt_s : float
        The control period, s.
    reference_pos_m : numpy.ndarray
        The load reference's position at ``k dt_s`` for ``k = 0 .. max_steps`` (max_steps + 1, 3)
        m, for the trace.
    """

    def __init__(self, n: int, n_inner: int, with_lag: bool, max_steps: int, dt_s: float,
                 reference_pos_m: np.ndarray) -> None:
        if n < 1 or max_steps < 1:
            raise ValueError(f"a LoopBatch needs n >= 1 and max_steps >= 1, got n = {n}, max_steps = {max_steps}")
        function = _compiled_loop_step_function(n_inner, with_lag)
        self.n, self.n_inner, self.max_steps, self.dt_s = n, n_inner, max_steps, float(dt_s)
        self.state_size = STATE_SIZE + (LAG_SIZE if with_lag else 0)
        self.reference_pos_m = np.asarray(reference_pos_m, dtype=float)
        self._reference_lists = self.reference_pos_m.tolist()
        n_x = self.state_size
        # Row i of each array is slot i's argument or result: (n, size) in C order is the
        # (size, n) column-major matrix the mapped Function reads and writes.
        self.carry = np.zeros((n, n_x + _ESTIMATE + 5))
        self._accel = np.zeros((n, 3))
        self._step = np.zeros((n, _STEP))
        self._const = np.zeros((n, len(PARAM_NAMES) + 7))
        self._carry_next = np.zeros_like(self.carry)
        self._tension = np.zeros((n, n_inner))
        self._screens_truth = np.zeros((n, _SCREENS + _TRUTH))
        self._buffer, self._evaluate = bind_buffer(
            function.map(n) if n > 1 else function, (self.carry, self._accel, self._step, self._const),
            (self._carry_next, self._tension, self._screens_truth))
        self.steps = np.zeros(n, dtype=np.int64)
        """Control steps each slot has flown since its `start`."""
        # What each slot's episode has flown, step by step, as `fly` keeps it.
        self._inputs = np.zeros((n, max_steps, _TRUTH + 8))
        self._carries = np.zeros((n, max_steps + 1, self.carry.shape[1]))
        self._screens = np.zeros((n, max_steps + 1, _SCREENS + _TRUTH))
        self._commands = np.zeros((n, max_steps, 3))
        self._step_ns = np.zeros((n, max_steps), dtype=np.int64)
        self._last_tension = np.zeros((n, n_inner))
        self._event_step = np.full(n, max_steps + 1, dtype=np.int64)
        self._screen_limits = np.zeros((n, 2))
        self._latency = 0
        self._plants: list[Plant | None] = [None] * n
        self._estimators: list[PassThroughEstimator | None] = [None] * n
        self._index = np.arange(n)
        # Each slot's rows of the bound arrays, made once (`step_one` writes and reads them).
        self._rows = [(self.carry[i], self._accel[i], self._step[i, :_TRUTH + 8], self._step[i, _TRUTH + 8:],
                       self._carry_next[i], self._screens_truth[i]) for i in range(n)]
        self._limits: list[tuple[float, float]] = [(0.0, 0.0)] * n
        self._flown = [(self._inputs[i], self._carries[i], self._screens[i], self._commands[i], self._step_ns[i])
                       for i in range(n)]

    def start(self, slot: int, plant: Plant, estimator: Estimator, controller: Controller,
              plant_rng: np.random.Generator, controller_rng: np.random.Generator,
              estimator_rng: np.random.Generator) -> None:
        """Start an episode in `slot`: the parts are reset as in `slungload.simulate`, and the
        random inputs of `max_steps` steps are drawn (`draw_inputs`).

        Parameters
        ----------
        slot : int
            The slot, ``0 <= slot < n``.
        plant, estimator, controller
            The slot's parts, for which `applies` holds (the controller is only reset).
        plant_rng, controller_rng, estimator_rng : numpy.random.Generator
            The streams of `slungload.closed_loop.episode_seeds`.
        """
        if not isinstance(estimator, PassThroughEstimator) or not applies(plant, estimator, ()):
            raise ValueError("LoopBatch.start needs parts for which compiled_loop.applies() holds")
        latency = plant.sensors.noise.latency_steps
        if (plant.stepper.n_inner, plant.stepper.state_size, plant.control_dt_s) != \
                (self.n_inner, self.state_size, self.dt_s) or (any(self._plants) and latency != self._latency):
            raise ValueError(f"the plant of slot {slot} steps with {plant.stepper.n_inner} inner steps, state size "
                             f"{plant.stepper.state_size}, dt {plant.control_dt_s} s and latency {latency}; this "
                             f"batch with {self.n_inner}, {self.state_size}, {self.dt_s} s and {self._latency}")
        first = _reset(plant, estimator, controller, plant_rng, controller_rng, estimator_rng)
        self._inputs[slot] = draw_inputs(plant, self.max_steps)
        bound = _bind_loop_step(plant, first)
        self.carry[slot] = bound.carry
        self._carries[slot, 0] = bound.carry
        self._const[slot] = bound.const
        self._screens[slot, 0, _SCREENS:] = np.concatenate(plant.true_readings())
        self.steps[slot] = 0
        self._latency = latency
        limits = (math.radians(plant.limits.max_swing_deg) * (1.0 - 1e-9), plant.limits.box_half_width_m * (1.0 - 1e-9))
        self._screen_limits[slot] = limits
        self._limits[slot] = limits
        self._plants[slot] = plant
        self._estimators[slot] = estimator
        self._schedule_events(slot)

    def _schedule_events(self, slot: int) -> None:
        # The first step whose start is at or after the next event (as `fly` tests it).
        plant = self._plants[slot]
        assert plant is not None
        pending = plant.pending_events
        step = self.max_steps + 1
        if pending:
            step = int(self.steps[slot])
            while step <= self.max_steps and not pending[0].t_s <= step * self.dt_s + 1e-9:
                step += 1
        self._event_step[slot] = step

    def _apply_events(self, slot: int, k: int) -> None:
        plant = self._plants[slot]
        assert plant is not None
        _apply_plant_events(plant, self.carry[slot], self._const[slot], k)
        self._schedule_events(slot)

    def estimates(self, slots: int | np.ndarray | slice) -> np.ndarray:
        """The estimates the slots' controllers act on at their current step.

        Parameters
        ----------
        slots : int, numpy.ndarray or slice
            A slot, or slot indices.

        Returns
        -------
        numpy.ndarray
            (16,) for a slot, (len(slots), 16) for indices; copies: vehicle position, vehicle velocity, load position,
            load velocity (3 each), swing angles, swing rates (2 each), as `Estimate`'s fields
            (SI, rad); the swing covariance is NaN.
        """
        e = self.state_size
        return self.carry[slots, e:e + _ESTIMATE].copy()

    def estimate_view(self, slot: int) -> np.ndarray:
        """A read-only view of `slot`'s current estimate, laid out as `estimates` (it changes
        as the slot steps; copy what must be kept).

        Parameters
        ----------
        slot : int
            A slot.

        Returns
        -------
        numpy.ndarray
            (16,) view.
        """
        e = self.state_size
        view = self.carry[slot, e:e + _ESTIMATE]
        view.flags.writeable = False
        return view

    def step(self, slots: np.ndarray | slice, commands: np.ndarray, command_ns: int = 0) -> np.ndarray:
        """Fly one control step in each of `slots` with its command.

        Slots not in `slots` keep their state. A slot's plant is consulted (and its state
        set) only when one of its events is due or a divergence screen fires, as in `fly`.

        Parameters
        ----------
        slots : numpy.ndarray or slice
            Distinct slots, each started, not diverged and with fewer than `max_steps` steps.
        commands : numpy.ndarray
            (len(slots), 3) acceleration commands (m/s^2), finite.
        command_ns : int
            Wall time of computing the commands (ns), recorded for each slot's metrics.

        Returns
        -------
        numpy.ndarray
            (len(slots),) bool: the slot's plant diverged on this step.
        """
        index = self._index[slots]
        k = self.steps[index]
        self._commands[index, k] = commands
        self._step_ns[index, k] = command_ns
        for j in np.flatnonzero(k >= self._event_step[index]).tolist():
            self._apply_events(int(index[j]), int(k[j]))
        self._accel[index] = commands
        self._step[index, :_TRUTH + 8] = self._inputs[index, k]
        if self._latency:
            self._step[index, _TRUTH + 8:] = self._screens[index, np.maximum(0, k + 1 - self._latency), _SCREENS:]
        self._evaluate()
        carry, screens = self._carry_next[index], self._screens_truth[index]
        self.carry[index] = carry
        self._carries[index, k + 1] = carry
        self._screens[index, k + 1] = screens
        self._last_tension[index] = self._tension[index]
        self.steps[index] = k + 1
        fired = (~np.isfinite(screens[:, 0]) | (screens[:, 1:3] > self._screen_limits[index]).any(axis=1)
                 | (screens[:, 3] >= 0.0))
        diverged = np.zeros(len(index), dtype=bool)
        for j in np.flatnonzero(fired).tolist():
            diverged[j] = self._diverged(int(index[j]), int(k[j]) + 1)
        return diverged

    def step_one(self, slot: int, command: np.ndarray, command_ns: int = 0) -> bool:
        """`step` for one slot, for a batch of one (`n` = 1; a larger batch would evaluate
        every slot for it): the same numbers with scalar indexing.

        Parameters
        ----------
        slot : int
            A started slot, not diverged, with fewer than `max_steps` steps.
        command : numpy.ndarray
            (3,) acceleration command (m/s^2), finite.
        command_ns : int
            Wall time of computing it (ns).

        Returns
        -------
        bool
            The slot's plant diverged on this step.
        """
        k = int(self.steps[slot])
        carry, accel, now, delayed, carry_next, screens = self._rows[slot]
        inputs, carries, screens_flown, commands, step_ns = self._flown[slot]
        commands[k] = command
        step_ns[k] = command_ns
        if k >= self._event_step[slot]:
            self._apply_events(slot, k)
        accel[:] = command
        now[:] = inputs[k]
        if self._latency:
            delayed[:] = screens_flown[max(0, k + 1 - self._latency), _SCREENS:]
        self._evaluate()
        carry[:] = carry_next
        carries[k + 1] = carry_next
        screens_flown[k + 1] = screens
        if self.n > 1:  # with one slot, no other evaluation overwrites its tension
            self._last_tension[slot] = self._tension[slot]
        self.steps[slot] = k + 1
        total, swing_abs, box, q_z = screens[:4].tolist()
        swing_limit, box_limit = self._limits[slot]
        if not math.isfinite(total) or swing_abs > swing_limit or box > box_limit or q_z >= 0.0:
            return self._diverged(slot, k + 1)
        return False

    def _diverged(self, slot: int, steps: int) -> bool:
        plant = self._plants[slot]
        assert plant is not None
        plant.set_state(self.carry[slot, :self.state_size], steps)
        plant.check_divergence()
        return bool(plant.diverged)

    def trace(self, slot: int) -> tuple[np.ndarray, np.ndarray]:
        """The trace rows of the steps `slot` has flown, as `fly` returns them, and each
        step's command time.

        Parameters
        ----------
        slot : int
            A started slot.

        Returns
        -------
        tuple of numpy.ndarray
            The rows (steps, len(`TRACE_COLUMNS`)) (SI, rad; the state at each step's start,
            the command held over it) and the commands' wall time (steps,) ns.
        """
        steps = int(self.steps[slot])
        data = _trace(self.reference_pos_m[:steps], self._carries[slot], self._screens[slot], self._commands[slot],
                      steps, self.dt_s, self.state_size)
        return data, self._step_ns[slot, :steps].copy()

    def last_row(self, slot: int) -> list[float]:
        """The row of `trace` of the last step `slot` flew.

        Parameters
        ----------
        slot : int
            A slot that has flown a step.

        Returns
        -------
        list of float
            The row's values, in the order of `TRACE_COLUMNS`.
        """
        k = int(self.steps[slot]) - 1
        _, carries, screens, commands, _ = self._flown[slot]
        c, truth = carries[k].tolist(), screens[k].tolist()
        ref = self._reference_lists[k]
        e, q = self.state_size, _SCREENS
        return [k * self.dt_s, *ref, c[0], c[1], c[2], truth[q], truth[q + 1], truth[q + 2], truth[q + 9],
                truth[q + 10], c[e + 12], c[e + 13], *commands[k].tolist(),
                _distance(ref[0] - c[0], ref[1] - c[1], ref[2] - c[2])]

    def true_readings(self, slot: int) -> np.ndarray:
        """What ideal sensors read on `slot`'s plant now (`Plant.true_readings`, concatenated).

        Parameters
        ----------
        slot : int
            A started slot.

        Returns
        -------
        numpy.ndarray
            (11,): vehicle position (m), velocity (m/s), load position (m), swing angles (rad); a copy.
        """
        return self._screens[slot, self.steps[slot], _SCREENS:].copy()

    def plant(self, slot: int) -> Plant:
        """`slot`'s plant and estimator, left as a per-step loop that estimated after each step
        leaves them (the estimator has made the estimate of the latest observation, `estimates`,
        unless the plant diverged on the last step), after the steps flown so far
        (`Plant.set_flown_state`, `PassThroughEstimator.set_state`).

        Parameters
        ----------
        slot : int
            A started slot.

        Returns
        -------
        Plant
            The slot's plant (its estimator is brought up to date too).
        """
        plant, estimator = self._plants[slot], self._estimators[slot]
        assert plant is not None and estimator is not None
        steps = int(self.steps[slot])
        if steps:
            seen = steps - 1 if plant.diverged else steps
            _leave_as_per_step_loop(plant, estimator, self._carries[slot, steps], self._carries[slot, seen],
                                    self._screens[slot], self._inputs[slot],
                                    self._tension[slot] if self.n == 1 else self._last_tension[slot], steps,
                                    self._latency, seen)
        return plant


def _distance(x: float, y: float, z: float) -> float:
    # The per-step loop's norm (a dot product of three, summed left to right: the same
    # IEEE operations; tests/test_envs.py compares the traces) on Python floats.
    return math.sqrt(x * x + y * y + z * z)
