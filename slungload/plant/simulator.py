"""The plant a controller talks to: true state, flight controller, sensors, wind and events.

A small, strict contract in the style of Gymnasium's ``Env``::

    plant = Plant(HUMMINGBIRD, control_dt_s=0.02)
    obs = plant.reset(np.random.default_rng(1))
    obs = plant.step(np.array([0.0, 0.0, 0.0]))   # commanded acceleration, m/s^2

All state that changes during an episode lives here; `get_state`, `set_state` and
`set_flown_state` read and write it for a flight stepped outside `step` (the compiled
closed loop, `slungload.compiled_loop`), which never flies a command delay: its queue
(`Plant.commands_in_flight_mps2`) changes only in `step`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from slungload.constraints import Checked, between, positive
from slungload.plant.disturbances import PlantEvent, WindModel, WindParams, apply_event
from slungload.plant.dynamics import LAG_NAMES, STATE_NAMES, hover_state, quad_position, quad_velocity, swing_angles
from slungload.plant.elastic_cable import (
    ELASTIC_STATE_NAMES,
    ElasticStepper,
    cable_stretch_m,
    cable_tension_N,
    elastic_hover_state,
    elastic_readings,
)
from slungload.plant.integrator import ControlStepper
from slungload.plant.params import HUMMINGBIRD, PlantParams
from slungload.plant.sensors import Observation, SensorNoise, Sensors
from slungload.plant.swing_geometry import swing_rates_from_cable

__all__ = [
    "DivergenceLimits",
    "MAX_INNER_STEPS",
    "command_delay_steps",
    "inner_steps_per_control_step",
    "Plant",
]


@dataclass(frozen=True)
class DivergenceLimits(Checked):
    """When an episode has diverged: the state is not finite, a swing angle exceeds
    ``max_swing_deg``, or the load leaves the box ``|x_L,i| <= box_half_width_m``.

    Parameters
    ----------
    max_swing_deg : float
        Largest swing angle (deg).
    box_half_width_m : float
        Half-width of the box the load must stay in (m).
    """

    max_swing_deg: Annotated[float, between(0.0, 90.0)] = 80.0
    box_half_width_m: Annotated[float, positive()] = 100.0


MAX_INNER_STEPS = 1_000
"""The most inner RK4 steps a control step takes (the default 0.02 s / 0.002 s takes 10):
a control step of more is refused, as a mistyped ``inner_dt_s`` rather than a plant to fly."""


def inner_steps_per_control_step(control_dt_s: float, inner_dt_s: float) -> int:
    """Inner steps in a control step.

    Parameters
    ----------
    control_dt_s : float
        The control period (s).
    inner_dt_s : float
        The RK4 step (s).

    Returns
    -------
    int
        ``control_dt_s / inner_dt_s``; `ValueError` when it is not a whole number or is
        more than `MAX_INNER_STEPS`.
    """
    for name, value in (("control_dt_s", control_dt_s), ("inner_dt_s", inner_dt_s)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number, got {value!r}")
    ratio = control_dt_s / inner_dt_s
    if not ratio <= MAX_INNER_STEPS + 0.5:
        raise ValueError(f"control_dt_s ({control_dt_s}) is {ratio:.3g} inner steps of inner_dt_s ({inner_dt_s}), "
                         f"more than {MAX_INNER_STEPS}")
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"control_dt_s ({control_dt_s}) must be a whole multiple of inner_dt_s ({inner_dt_s})")
    return n


def command_delay_steps(command_delay_s: float, inner_dt_s: float) -> int:
    """Inner steps the acceleration command takes to reach the flight controller.

    Parameters
    ----------
    command_delay_s : float
        The transport delay (s), >= 0 (`PlantParams.command_delay_s`).
    inner_dt_s : float
        The RK4 step (s).

    Returns
    -------
    int
        ``command_delay_s / inner_dt_s``; `ValueError` when it is negative or not a whole number.
    """
    ratio = command_delay_s / inner_dt_s
    n = round(ratio)
    if not math.isfinite(ratio) or n < 0 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"command_delay_s ({command_delay_s}) must be a whole number (>= 0) of inner steps "
                         f"of inner_dt_s ({inner_dt_s})")
    return n


class Plant:
    """Nonlinear quadrotor with a cable-suspended load, as seen through its sensors.

    Parameters
    ----------
    params : true physical parameters.
    control_dt_s, inner_dt_s : control period and RK4 step (s); the first must be a
        whole multiple of the second.
    noise : sensor noise, latency and dropouts (default: none); give `noise` or
        `sensors`, not both.
    wind : wind acting through drag (default: none); give `wind` or `wind_model`, not both.
    events : changes of cable length or load mass at given times.
    initial_load_position_m : load position at t = 0 (m, world frame).
    initial_swing_deg : swing angles at t = 0 (deg); the vehicle starts at rest, level.
    limits : divergence criteria.
    sensors : the measurement model, for one of a user's own; it must offer
        ``reset(rng, truth) -> Observation`` and ``measure(t_s, truth) -> Observation``
        like `Sensors` (truth: quad position, quad velocity, load position, swing angles).
        Default: ``Sensors(noise)``.
    wind_model : the wind, for one of a user's own; it must offer ``reset(rng)`` and
        ``advance()``, each returning the world-frame wind velocity (3,) m/s held over
        the next control step, like `WindModel`. Default: ``WindModel(wind, control_dt_s)``.

    With ``params.command_delay_s = d > 0`` the flight controller acts at each inner step on
    the command asked ``D = d / inner_dt_s`` inner steps before (`command_delay_steps`): the
    plant keeps the last ``D`` inner steps' commands in a first-in first-out queue
    (`commands_in_flight_mps2`), filled at `reset` with the hover command (zero
    acceleration, what the vehicle at rest was flying on).
    """

    def __init__(
        self,
        params: PlantParams = HUMMINGBIRD,
        *,
        control_dt_s: float = 0.02,
        inner_dt_s: float = 0.002,
        noise: SensorNoise | None = None,
        wind: WindParams | None = None,
        events: Sequence[PlantEvent] = (),
        initial_load_position_m: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
        initial_swing_deg: Sequence[float] = (0.0, 0.0),
        limits: DivergenceLimits = DivergenceLimits(),
        sensors: Sensors | None = None,
        wind_model: WindModel | None = None,
    ) -> None:
        if sensors is not None and noise is not None:
            raise ValueError("give the plant noise or sensors, not both (sensors carry their own noise)")
        if wind_model is not None and wind is not None:
            raise ValueError("give the plant wind or wind_model, not both (a wind model carries its own parameters)")
        self.initial_params = params
        self.params = params  # the true parameters now; events change them during an episode
        self.control_dt_s = float(control_dt_s)
        self.inner_dt_s = float(inner_dt_s)
        n_inner = inner_steps_per_control_step(control_dt_s, inner_dt_s)
        self._sensors = sensors if sensors is not None else Sensors(noise if noise is not None else SensorNoise())
        self._wind_model = (wind_model if wind_model is not None
                            else WindModel(wind if wind is not None else WindParams(), self.control_dt_s))
        self.noise = getattr(self._sensors, "noise", noise)
        self.wind = getattr(self._wind_model, "params", wind)
        self.events = tuple(sorted(events, key=lambda e: e.t_s))
        self.initial_load_position_m = np.asarray(initial_load_position_m, dtype=float).reshape(3)
        self.initial_swing_rad = np.radians(np.asarray(initial_swing_deg, dtype=float).reshape(2))
        if np.max(np.abs(self.initial_swing_rad)) >= math.radians(limits.max_swing_deg):
            raise ValueError(f"initial_swing_deg {list(initial_swing_deg)} exceeds the divergence limit")
        self.limits = limits
        self.command_delay_steps = command_delay_steps(params.command_delay_s, self.inner_dt_s)
        with_lag = params.rotor_lag_s > 0.0
        self._stepper: ControlStepper | ElasticStepper
        if params.cable_model == "elastic":
            if self.command_delay_steps:
                raise ValueError(f"command_delay_s ({params.command_delay_s}) is not supported with cable_model "
                                 "'elastic' (its stepper holds one command over a control step)")
            self._stepper = ElasticStepper(n_inner, with_lag)
        else:
            self._stepper = ControlStepper(n_inner, with_lag, command_per_inner_step=self.command_delay_steps > 0)
        self._state: np.ndarray | None = None
        self._in_flight = np.zeros((self.command_delay_steps, 3))

    # -- the parts -----------------------------------------------------------------
    @property
    def sensors(self) -> Sensors:
        """The measurement model (`Sensors`, or the one given)."""
        return self._sensors

    @property
    def wind_model(self) -> WindModel:
        """The wind (`WindModel`, or the one given)."""
        return self._wind_model

    @property
    def stepper(self) -> ControlStepper | ElasticStepper:
        """The compiled stepper of one control step, set to the current true parameters
        (`ElasticStepper` with the elastic cable)."""
        return self._stepper

    @property
    def elastic_cable(self) -> bool:
        """Whether the cable is the elastic one (``cable_model = "elastic"``), whose state is
        laid out as `slungload.plant.elastic_cable.ELASTIC_STATE_NAMES`."""
        return isinstance(self._stepper, ElasticStepper)

    # -- episode -----------------------------------------------------------------
    def reset(self, rng: np.random.Generator) -> Observation:
        """Start an episode at t = 0.

        The first observation is noisy but never dropped (see `Sensors.reset`).

        Parameters
        ----------
        rng : numpy.random.Generator
            All noise and gusts are drawn from the two streams it spawns (sensors, then
            wind); ``numpy.random.default_rng(seed)`` makes one from a seed.

        Returns
        -------
        Observation
            The observation at t = 0.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"Plant.reset takes a numpy.random.Generator, got {rng!r} "
                            "(numpy.random.default_rng(seed) makes one)")
        sensor_rng, wind_rng = rng.spawn(2)
        self.params = self.initial_params
        start = elastic_hover_state if self.elastic_cable else hover_state
        self._state = start(self.initial_load_position_m, self.params, self.initial_swing_rad)
        self._step_index = 0
        self._pending_events = list(self.events)
        self._in_flight = np.zeros((self.command_delay_steps, 3))
        self.wind_mps = self._wind_model.reset(wind_rng)
        self._stepper.set_params(self.params, self.inner_dt_s)
        self.tension_N = np.full(self._stepper.n_inner, np.nan)
        self.slack_steps = 0
        self.inner_steps = 0
        self.elastic_slack_s = 0.0
        self.cable_switches = 0
        self.diverged = False
        self.divergence_reason = ""
        return self._sensors.reset(sensor_rng, self.true_readings())

    def step(self, command: np.ndarray) -> Observation:
        """Hold the commanded world-frame acceleration for one control step.

        Raises `ValueError` for a non-finite or mis-shaped command and `RuntimeError`
        before `reset` or after divergence.

        Parameters
        ----------
        command : numpy.ndarray
            The acceleration command (3,) m/s^2.

        Returns
        -------
        Observation
            The observation at the end of the step.
        """
        if self._state is None:
            raise RuntimeError("Plant.step called before Plant.reset")
        if self.diverged:
            raise RuntimeError(f"Plant.step called after divergence ({self.divergence_reason})")
        cmd = np.asarray(command, dtype=float)
        if cmd.shape != (3,):
            raise ValueError(f"command must have shape (3,), got {cmd.shape}")
        if not np.all(np.isfinite(cmd)):
            raise ValueError(f"command must be finite, got {cmd.tolist()}")
        self.apply_due_events()
        self._state = self._stepper.step(self._state, self._delayed(cmd), self.wind_mps)
        self.tension_N = self._stepper.tension_N.copy()
        if isinstance(self._stepper, ElasticStepper):
            self.slack_steps += int(np.count_nonzero(self.tension_N <= 0.0))
            self.elastic_slack_s += self._stepper.slack_s
            self.cable_switches += self._stepper.switches
        else:
            self.slack_steps += int(np.count_nonzero(self.tension_N < 0.0))
        self.inner_steps += self._stepper.n_inner
        self._step_index += 1
        self.wind_mps = self._wind_model.advance()
        self.check_divergence()
        return self._sensors.measure(self.t, self.true_readings())

    def _delayed(self, cmd: np.ndarray) -> np.ndarray:
        """The command of each inner step of this control step as the flight controller gets
        it (the queue's oldest first), the queue keeping the last `command_delay_steps` asked."""
        if not self.command_delay_steps:
            return cmd
        asked = np.concatenate([self._in_flight, np.broadcast_to(cmd, (self._stepper.n_inner, 3))])
        self._in_flight = asked[self._stepper.n_inner:]
        return asked[:self._stepper.n_inner]

    @property
    def commands_in_flight_mps2(self) -> np.ndarray:
        """The commands asked but not yet at the flight controller, oldest first: one row per
        inner step of the delay (`command_delay_steps`, 3) m/s^2; a copy."""
        return self._in_flight.copy()

    # -- state -------------------------------------------------------------------
    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the true state's entries, as `get_state` lays them out (`STATE_NAMES`,
        then `LAG_NAMES` with rotor lag; docs/conventions.md, "Plant state"; with the elastic
        cable `ELASTIC_STATE_NAMES` instead of `STATE_NAMES`)."""
        names = ELASTIC_STATE_NAMES if self.elastic_cable else STATE_NAMES
        return names + (LAG_NAMES if self._stepper.state_size > len(STATE_NAMES) else ())

    def get_state(self) -> np.ndarray:
        """A copy of the true state, laid out as `state_names`.

        Returns
        -------
        numpy.ndarray
            (19,), or (23,) with rotor lag; SI units as each name says.
        """
        return self.true_state

    def set_state(self, state: np.ndarray, step_index: int | None = None) -> None:
        """Replace the true state (after `reset`), e.g. by one a flight outside `step` reached.

        Nothing else changes: call `apply_due_events` or `check_divergence` to act on it.

        Parameters
        ----------
        state : numpy.ndarray
            The true state, laid out as `state_names` (copied).
        step_index : int or None
            Control steps since `reset` at which `state` is reached (sets `t`); None keeps `t`.
        """
        if self._state is None:
            raise RuntimeError("Plant.set_state called before Plant.reset")
        x = np.array(state, dtype=float)
        if x.shape != self._state.shape:
            raise ValueError(f"the plant's state has shape {self._state.shape}, got {x.shape}")
        self._state = x
        if step_index is not None:
            self._step_index = int(step_index)

    def set_flown_state(self, state: np.ndarray, steps: int, tension_N: np.ndarray, slack_steps: int,
                        wind_mps: np.ndarray) -> None:
        """Leave the plant as `steps` calls of `step` since `reset` would have, after a flight
        stepped outside it (the compiled closed loop), with the events applied through
        `apply_due_events` and each step's state screened by `check_divergence` on the way.

        Parameters
        ----------
        state : numpy.ndarray
            The true state at the end (copied).
        steps : int
            Control steps flown since `reset`.
        tension_N : numpy.ndarray
            The cable tension (N) at the start of each inner step of the last step (n_inner,).
        slack_steps : int
            Inner steps of the flight whose start had a negative tension.
        wind_mps : numpy.ndarray
            The wind (3,) m/s held over the next step (the wind model's, after `steps` advances).
        """
        self.set_state(state, steps)
        self.tension_N = np.array(tension_N, dtype=float)
        self.slack_steps = int(slack_steps)
        self.inner_steps = int(steps) * self._stepper.n_inner
        self._stepper.set_params(self.params, self.inner_dt_s)
        self.wind_mps = wind_mps

    @property
    def step_index(self) -> int:
        """Control steps since `reset`."""
        return self._step_index

    @property
    def pending_events(self) -> tuple[PlantEvent, ...]:
        """The events not applied yet, in time order."""
        return tuple(self._pending_events)

    def true_readings(self) -> tuple[np.ndarray, ...]:
        """What ideal sensors would read now: the input of `Sensors.measure`.

        Returns
        -------
        tuple of numpy.ndarray
            Quad position (3,) m, quad velocity (3,) m/s, load position (3,) m, swing
            angles (2,) rad; new arrays.
        """
        x = self._state
        if x is None:
            raise RuntimeError("Plant.true_readings called before Plant.reset")
        if self.elastic_cable:
            return elastic_readings(x)
        length = self.params.cable_length_m
        return (quad_position(x, length), quad_velocity(x, length), x[0:3].copy(), swing_angles(x[6:9]))

    def apply_due_events(self) -> None:
        """Apply the events due at `t`: state and parameters jump (`apply_event`), the stepper
        takes the new parameters. `step` calls it first; an event at ``t_s`` acts from the first
        control step that starts at or after ``t_s``."""
        while self._pending_events and self._pending_events[0].t_s <= self.t + 1e-9:
            event = self._pending_events.pop(0)
            assert self._state is not None
            self._state, self.params = apply_event(self._state, self.params, event)
            self._stepper.set_params(self.params, self.inner_dt_s)

    def check_divergence(self) -> None:
        """Set `diverged` and `divergence_reason` when the true state breaks `limits`
        (not finite, a swing beyond ``max_swing_deg`` or the cable not below the vehicle, the
        load out of its box); `step` calls it last. A state within the limits changes nothing."""
        x = self._state
        if x is None:
            raise RuntimeError("Plant.check_divergence called before Plant.reset")
        if not np.all(np.isfinite(x)):
            self.diverged, self.divergence_reason = True, f"non-finite state at t = {self.t:.3f} s"
            return
        cable = self._cable_vector(x)
        swing_deg = np.degrees(np.abs(swing_angles(cable)))
        if np.max(swing_deg) > self.limits.max_swing_deg or cable[2] >= 0.0:
            self.diverged = True
            self.divergence_reason = (f"swing {np.max(swing_deg):.1f} deg beyond {self.limits.max_swing_deg} deg "
                                      f"at t = {self.t:.3f} s")
            return
        if np.max(np.abs(x[0:3])) > self.limits.box_half_width_m:
            self.diverged = True
            self.divergence_reason = f"load left the {self.limits.box_half_width_m} m box at t = {self.t:.3f} s"

    # -- read-only views ---------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time (s)."""
        return self._step_index * self.control_dt_s

    @property
    def true_state(self) -> np.ndarray:
        """A copy of the true state (19 entries, 23 with rotor lag; docs/conventions.md, "Plant state")."""
        if self._state is None:
            raise RuntimeError("Plant.true_state read before Plant.reset")
        return self._state.copy()

    @property
    def load_position_m(self) -> np.ndarray:
        return self.true_state[0:3]

    @property
    def quad_position_m(self) -> np.ndarray:
        if self.elastic_cable:
            return self.true_state[6:9]
        return quad_position(self.true_state, self.params.cable_length_m)

    @property
    def swing_rad(self) -> np.ndarray:
        return swing_angles(self._cable_vector(self.true_state))

    @property
    def swing_rate_radps(self) -> np.ndarray:
        """The true swing angles' rates (2,) rad/s (`swing_rates_from_cable` of the cable vector and its rate)."""
        x = self.true_state
        if self.elastic_cable:
            return swing_rates_from_cable(x[0:3] - x[6:9], x[3:6] - x[9:12])
        return swing_rates_from_cable(x[6:9], x[9:12])

    def _cable_vector(self, x: np.ndarray) -> np.ndarray:
        # From vehicle to load: q (unit) on the rigid plant, x_L - x_Q on the elastic one.
        return x[0:3] - x[6:9] if self.elastic_cable else x[6:9]

    def cable_state(self) -> tuple[float, float]:
        """The elastic cable's stretch and tension now.

        Returns
        -------
        tuple of float
            Stretch ``|x_L - x_Q| - L`` (m, negative when slack and shorter than its length) and
            the tension (N, 0 while slack; `slungload.plant.elastic_cable.cable_tension_N`).
            `ValueError` on the rigid cable, which has no stretch.
        """
        if not self.elastic_cable:
            raise ValueError("the rigid cable has no stretch: cable_state needs cable_model = 'elastic'")
        x = self.true_state
        return cable_stretch_m(x, self.params), cable_tension_N(x, self.params)

    @property
    def slack_time_s(self) -> float:
        """Time the cable has been slack so far (s): on the elastic cable the time between located
        switches, on the rigid one the inner steps whose start had a negative tension times the step."""
        return self.elastic_slack_s if self.elastic_cable else self.slack_steps * self.inner_dt_s

    @property
    def slack_fraction(self) -> float:
        """Fraction of the time flown that the cable was slack: `slack_time_s` over it on the
        elastic cable; on the rigid one the fraction of inner steps whose start had a negative
        tension (the rigid model cannot go slack, so this flags where it is invalid)."""
        if self.elastic_cable:
            return self.elastic_slack_s / (self.inner_steps * self.inner_dt_s) if self.inner_steps else 0.0
        return self.slack_steps / self.inner_steps if self.inner_steps else 0.0
