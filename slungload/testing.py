"""The contract every controller and estimator kind passes, as functions a user can run.

slungload's own suite runs these checks on every registered kind
(``tests/test_conformance.py``); a user who writes a controller or an estimator of their
own, on the skeleton every shipped kind uses (`slungload.controllers.ControllerBase`,
`slungload.estimation.EstimatorBase`) or directly on the interface (`Controller`,
`Estimator`), runs the same ones on it::

    from slungload.testing import check_controller
    check_controller(lambda: MyController(...))

Each check raises `AssertionError` naming the rule a part breaks, and returns None when
it holds. `check_controller` and `check_estimator` run every check of their kind;
`CONTROLLER_CHECKS` and `ESTIMATOR_CHECKS` hold them one by one (name, function), for a
test suite that reports each rule on its own.

The flights are short (15 control steps of 0.02 s) on the nominal Hummingbird with light
sensor noise (2 mm, 0.3 deg), because model predictive controllers and the UKF are slow
per step.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from slungload.closed_loop import simulate
from slungload.controllers.base import Controller
from slungload.controllers.pd import PDController
from slungload.estimate import Estimate, IdentifiedModel
from slungload.estimation.base import Estimator
from slungload.estimation.passthrough import PassThroughEstimator
from slungload.plant import HUMMINGBIRD, Observation, Plant, PlantParams, SensorNoise
from slungload.trajectories import Hover, Line

__all__ = [
    "CONTROLLER_CHECKS", "ESTIMATOR_CHECKS", "ControllerSource", "EstimatorSource", "OracleIdentifier",
    "check_controller", "check_estimator",
]

ControllerSource = Controller | Callable[[], Controller]
"""A controller, or a function of no arguments that builds a new one. Determinism across
instances is checked only for a function (an instance cannot be built twice)."""
EstimatorSource = Estimator | Callable[[], Estimator]
"""An estimator, or a function of no arguments that builds a new one."""

NOISE = SensorNoise(quad_position_std_m=0.002, quad_velocity_std_mps=0.01, load_position_std_m=0.002,
                    swing_angle_std_rad=0.005)
"""The sensor noise of the checks' flights."""
STEPS = 15
SEED = 11
_DT_S = 0.02
_ESTIMATE_VECTORS = ("quad_position_m", "quad_velocity_mps", "load_position_m", "load_velocity_mps",
                     "swing_rad", "swing_rate_radps")
_SHAPES = {"quad_position_m": (3,), "quad_velocity_mps": (3,), "load_position_m": (3,), "load_velocity_mps": (3,),
           "swing_rad": (2,), "swing_rate_radps": (2,), "swing_cov": (2, 2)}
_CHANNELS = ("quad_position_m", "quad_velocity_mps", "load_position_m", "swing_rad")


REFERENCE = Line(start=(0.0, 0.0, 1.0), end=(1.0, 0.5, 1.0), period_s=10.0)
"""The load reference of the checks' flights."""


@dataclass
class _Flight:
    commands: np.ndarray
    estimates: list[Estimate]
    truths: list[tuple[np.ndarray, np.ndarray]]


def _fly(controller: Controller, estimator: Estimator, seed: int = SEED, steps: int = STEPS) -> _Flight:
    """A short noisy flight along `REFERENCE` (`slungload.closed_loop.simulate`); the
    commands, estimates and true (vehicle position, swing) of each step."""
    plant = Plant(HUMMINGBIRD, control_dt_s=_DT_S, noise=NOISE, initial_load_position_m=(0.0, 0.0, 1.0),
                  initial_swing_deg=(3.0, -2.0))
    commands, estimates, truths = [], [], []

    def record(k: int, observation: Observation, estimate: Estimate, command: np.ndarray, plant: Plant) -> None:
        commands.append(command.copy())
        estimates.append(estimate)
        truths.append((plant.quad_position_m, plant.swing_rad))

    simulate(plant, estimator, controller, REFERENCE, duration_s=steps * _DT_S, seed=seed, observers=(record,))
    return _Flight(np.array(commands), estimates, truths)


def _controller(source: ControllerSource) -> Controller:
    return source if isinstance(source, Controller) else source()


def _estimator(source: EstimatorSource) -> Estimator:
    return source if isinstance(source, Estimator) else source()


# -- controllers ----------------------------------------------------------------------------
def check_controller_name_and_limit(source: ControllerSource) -> None:
    """A controller has a non-empty `name` and a positive, finite `command_limit_mps2`.

    Parameters
    ----------
    source : ControllerSource
        The controller, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the controller breaks.
    """
    controller = _controller(source)
    assert isinstance(controller.name, str) and controller.name, \
        f"name must be a non-empty string, got {controller.name!r}"
    limit = controller.command_limit_mps2
    assert np.isfinite(limit) and limit > 0, f"command_limit_mps2 must be positive and finite, got {limit!r}"


def check_controller_commands(source: ControllerSource) -> None:
    """Its commands are finite float (3,) accelerations (m/s^2) within its command limit.

    Parameters
    ----------
    source : ControllerSource
        The controller, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the controller breaks.
    """
    controller = _controller(source)
    # One call outside the loop, because the closed loop turns every command into a float array.
    first = _fly(_controller(source), PassThroughEstimator(HUMMINGBIRD, _DT_S, NOISE), steps=1).estimates[0]
    raw = controller.act(0.0, first, REFERENCE)
    assert isinstance(raw, np.ndarray) and raw.shape == (3,) and raw.dtype == float, \
        f"act must return a float (3,) numpy array, got {type(raw).__name__} {np.shape(raw)} of {np.asarray(raw).dtype}"
    commands = _fly(controller, PassThroughEstimator(HUMMINGBIRD, _DT_S, NOISE)).commands
    assert np.all(np.isfinite(commands)), "act returned a non-finite command"
    worst = float(np.max(np.abs(commands)))
    assert worst <= controller.command_limit_mps2 * (1 + 1e-12), \
        f"a command of {worst:.4g} m/s^2 exceeds command_limit_mps2 = {controller.command_limit_mps2}"


def check_controller_determinism(source: ControllerSource) -> None:
    """Two controllers built alike and reset with the same seed command the same numbers
    (every random draw comes from the Generator given to `reset`).

    Parameters
    ----------
    source : ControllerSource
        The controller, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the controller breaks.
    """
    if isinstance(source, Controller):
        return
    first = _fly(source(), PassThroughEstimator(HUMMINGBIRD, _DT_S, NOISE)).commands
    second = _fly(source(), PassThroughEstimator(HUMMINGBIRD, _DT_S, NOISE)).commands
    assert np.array_equal(first, second), "two controllers built alike and seeded alike commanded different numbers"


def check_controller_stats(source: ControllerSource) -> None:
    """`stats()` after a flight is a dict of JSON-serialisable metrics with string keys.

    Parameters
    ----------
    source : ControllerSource
        The controller, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the controller breaks.
    """
    controller = _controller(source)
    _fly(controller, PassThroughEstimator(HUMMINGBIRD, _DT_S, NOISE))
    stats = controller.stats()
    assert isinstance(stats, dict) and all(isinstance(k, str) for k in stats), \
        f"stats() must be a dict with string keys, got {stats!r}"
    try:
        json.dumps(stats)
    except TypeError as exc:
        raise AssertionError(f"stats() is not JSON-serialisable: {exc}") from None


def check_controller_command_excludes_gravity(source: ControllerSource) -> None:
    """At rest on a hover reference the vertical command is about zero: the command is
    the world-frame acceleration the flight controller adds to hover, not the hover
    thrust (5.3 N) nor g (9.81 m/s^2).

    Parameters
    ----------
    source : ControllerSource
        The controller, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the controller breaks.
    """
    controller = _controller(source)
    controller.reset(np.random.default_rng(0))
    length = HUMMINGBIRD.cable_length_m
    estimate = Estimate(0.0, np.array([0.0, 0.0, 1.0 + length]), np.zeros(3), np.array([0.0, 0.0, 1.0]), np.zeros(3),
                        np.zeros(2), np.zeros(2), np.eye(2) * 1e-6)
    command = np.asarray(controller.act(0.0, estimate, Hover(position=(0.0, 0.0, 1.0))))
    assert abs(command[2]) < 1.0, f"vertical command at rest in hover is {command[2]:.3g} m/s^2 (gravity included?)"


def check_controller_refuses_non_finite_estimates(source: ControllerSource) -> None:
    """A NaN or infinite entry in any estimate vector is refused with `ValueError`.

    Parameters
    ----------
    source : ControllerSource
        The controller, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the controller breaks.
    """
    controller = _controller(source)
    estimates = _fly(_controller(source), PassThroughEstimator(HUMMINGBIRD, _DT_S, NOISE), steps=2).estimates
    for bad in (np.nan, np.inf):
        for name in _ESTIMATE_VECTORS:
            value = np.array(getattr(estimates[-1], name), dtype=float)
            value[0] = bad
            changed: dict[str, Any] = {name: value}  # a field chosen at run time, so typed as any field
            try:
                controller.act(0.04, dataclasses.replace(estimates[-1], **changed), REFERENCE)
            except ValueError:
                continue
            raise AssertionError(f"act accepted estimate.{name} = {value.tolist()} (must raise ValueError)")


def check_controller_state_is_complete(source: ControllerSource) -> None:
    """A declared state (`Controller.state_names` not None) is everything `act` carries
    from step to step: `get_state` has one number per name, and `act` after
    ``set_state(s)`` commands the same and leaves the same state, however often it is
    repeated (what `slungload.interop`'s systems rely on). Parts that declare none pass."""
    controller = _controller(source)
    if controller.state_names is None:
        return
    flight = _fly(controller, PassThroughEstimator(HUMMINGBIRD, _DT_S, NOISE), steps=6)
    state = np.array(controller.get_state(), dtype=float)
    assert state.shape == (len(controller.state_names),), \
        f"get_state() has shape {state.shape} for {len(controller.state_names)} state_names"
    outcomes = []
    for _ in range(2):
        controller.set_state(state)
        command = np.array(controller.act(6 * _DT_S, flight.estimates[-1], REFERENCE), dtype=float)
        outcomes.append((command, np.array(controller.get_state(), dtype=float)))
    assert np.array_equal(outcomes[0][0], outcomes[1][0]) and np.array_equal(outcomes[0][1], outcomes[1][1]), \
        "act after set_state(get_state()) differs between repeats: state_names leaves some state out"


CONTROLLER_CHECKS: tuple[tuple[str, Callable[[ControllerSource], None]], ...] = (
    ("name and command limit", check_controller_name_and_limit),
    ("finite commands within the limit", check_controller_commands),
    ("deterministic per seed", check_controller_determinism),
    ("stats are JSON metrics", check_controller_stats),
    ("command is an acceleration without gravity", check_controller_command_excludes_gravity),
    ("refuses a non-finite estimate", check_controller_refuses_non_finite_estimates),
    ("a declared state is complete", check_controller_state_is_complete),
)


def check_controller(source: ControllerSource) -> None:
    """Run every check of `CONTROLLER_CHECKS` on `source` (a controller, or a function of
    no arguments that builds one; pass a function so that determinism is checked too).

    Parameters
    ----------
    source : ControllerSource
        The controller, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the first rule the controller breaks.
    """
    for _, check in CONTROLLER_CHECKS:
        check(source)


# -- estimators -----------------------------------------------------------------------------
def _observations(n: int = 6) -> list[Observation]:
    plant = Plant(HUMMINGBIRD, control_dt_s=_DT_S, noise=NOISE, initial_load_position_m=(0.0, 0.0, 1.0),
                  initial_swing_deg=(2.0, 0.0))
    observations = [plant.reset(np.random.default_rng(SEED))]
    observations += [plant.step(np.array([0.5, 0.0, 0.0])) for _ in range(n - 1)]
    return observations


def _with_channel(observation: Observation, channel: str, value: float) -> Observation:
    changed: dict[str, Any] = {channel: np.full(np.shape(getattr(observation, channel)), value)}  # a run-time field
    return dataclasses.replace(observation, **changed)


def _pd() -> Controller:
    return PDController(HUMMINGBIRD, _DT_S)


def check_estimator_name(source: EstimatorSource) -> None:
    """An estimator has a non-empty `name`.

    Parameters
    ----------
    source : EstimatorSource
        The estimator, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the estimator breaks.
    """
    estimator = _estimator(source)
    assert isinstance(estimator.name, str) and estimator.name, \
        f"name must be a non-empty string, got {estimator.name!r}"


def check_estimate_shapes_and_stamps(source: EstimatorSource) -> None:
    """Each estimate has the fields of `Estimate` in their shapes, finite vectors, and the
    time of the observation it came from.

    Parameters
    ----------
    source : EstimatorSource
        The estimator, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the estimator breaks.
    """
    for k, estimate in enumerate(_fly(_pd(), _estimator(source)).estimates):
        for name, shape in _SHAPES.items():
            assert np.shape(getattr(estimate, name)) == shape, \
                f"estimate.{name} has shape {np.shape(getattr(estimate, name))}, not {shape}"
        for name in _ESTIMATE_VECTORS:
            assert np.all(np.isfinite(getattr(estimate, name))), f"estimate.{name} is not finite at step {k}"
        assert abs(estimate.t_s - _DT_S * k) < 1e-9, f"estimate.t_s = {estimate.t_s} at step {k}, expected {_DT_S * k}"


def check_estimator_determinism(source: EstimatorSource) -> None:
    """The same observations give the same estimates after `reset` (and, for a function,
    from a second estimator built alike).

    Parameters
    ----------
    source : EstimatorSource
        The estimator, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the estimator breaks.
    """
    estimator = _estimator(source)
    runs = [_fly(_pd(), estimator).estimates, _fly(_pd(), estimator).estimates]
    if not isinstance(source, Estimator):
        runs.append(_fly(_pd(), source()).estimates)
    for other in runs[1:]:
        for a, b in zip(runs[0], other, strict=True):
            for name in _SHAPES:
                assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), \
                    f"estimate.{name} differs between identical flights"


def check_estimate_is_close_to_the_truth(source: EstimatorSource) -> None:
    """After five steps the vehicle position is within 2 cm and the swing within 2 deg of
    the truth (noise 2 mm and 0.3 deg), so wrong units or frames fail.

    Parameters
    ----------
    source : EstimatorSource
        The estimator, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the estimator breaks.
    """
    flight = _fly(_pd(), _estimator(source))
    for estimate, (quad_position, swing) in list(zip(flight.estimates, flight.truths, strict=True))[5:]:
        gap = float(np.max(np.abs(estimate.quad_position_m - quad_position)))
        assert gap < 0.02, f"vehicle position estimate {gap:.3g} m from the truth"
        swing_gap = float(np.degrees(np.max(np.abs(estimate.swing_rad - swing))))
        assert swing_gap < 2.0, f"swing estimate {swing_gap:.3g} deg from the truth"


def check_estimator_tolerates_missing_channels(source: EstimatorSource) -> None:
    """NaN channels (dropped readings), one at a time and all at once, give finite estimates.

    Parameters
    ----------
    source : EstimatorSource
        The estimator, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the estimator breaks.
    """
    for missing in _CHANNELS + ("all",):
        estimator = _estimator(source)
        estimator.reset(np.random.default_rng(SEED))
        observations = _observations()
        for obs in observations[:3]:
            estimator.update(obs, np.zeros(3))
        for obs in observations[3:]:
            for channel in _CHANNELS if missing == "all" else (missing,):
                obs = _with_channel(obs, channel, np.nan)
            estimate = estimator.update(obs, np.array([0.5, 0.0, 0.0]))
            for name in _ESTIMATE_VECTORS:
                assert np.all(np.isfinite(getattr(estimate, name))), \
                    f"estimate.{name} not finite with {missing} missing"


def check_estimator_refuses_bad_input(source: EstimatorSource) -> None:
    """An infinite observation channel, and a non-finite or mis-shaped command, raise `ValueError`.

    Parameters
    ----------
    source : EstimatorSource
        The estimator, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the rule the estimator breaks.
    """
    first, second = _observations(2)
    for channel in _CHANNELS:
        estimator = _estimator(source)
        estimator.reset(np.random.default_rng(SEED))
        estimator.update(first, np.zeros(3))
        try:
            estimator.update(_with_channel(second, channel, np.inf), np.zeros(3))
        except ValueError:
            continue
        raise AssertionError(f"update accepted an infinite {channel} (must raise ValueError)")
    for command in ([np.nan, 0.0, 0.0], [0.0, 0.0, np.inf], [0.0, 0.0]):
        estimator = _estimator(source)
        estimator.reset(np.random.default_rng(SEED))
        try:
            estimator.update(first, np.array(command))
        except ValueError:
            continue
        raise AssertionError(f"update accepted the command {command} (must raise ValueError)")


def check_estimator_state_is_complete(source: EstimatorSource) -> None:
    """A declared state (`Estimator.state_names` not None) is everything `update` carries
    from step to step: after ``set_state(s)`` the same observation gives the same estimate
    and the same state, however often it is repeated. Parts that declare none pass."""
    estimator = _estimator(source)
    if estimator.state_names is None:
        return
    estimator.reset(np.random.default_rng(SEED))
    observations = _observations()
    for obs in observations[:-1]:
        estimator.update(obs, np.array([0.5, 0.0, 0.0]))
    state = np.array(estimator.get_state(), dtype=float)
    assert state.shape == (len(estimator.state_names),), \
        f"get_state() has shape {state.shape} for {len(estimator.state_names)} state_names"
    outcomes = []
    for _ in range(2):
        estimator.set_state(state)
        estimate = estimator.update(observations[-1], np.array([0.5, 0.0, 0.0]))
        outcomes.append([getattr(estimate, name) for name in _ESTIMATE_VECTORS] + [estimator.get_state()])
    assert all(np.array_equal(a, b) for a, b in zip(*outcomes, strict=True)), \
        "update after set_state(get_state()) differs between repeats: state_names leaves some state out"


ESTIMATOR_CHECKS: tuple[tuple[str, Callable[[EstimatorSource], None]], ...] = (
    ("name", check_estimator_name),
    ("estimate shapes, finiteness and time stamps", check_estimate_shapes_and_stamps),
    ("deterministic", check_estimator_determinism),
    ("close to the truth", check_estimate_is_close_to_the_truth),
    ("tolerates missing channels", check_estimator_tolerates_missing_channels),
    ("refuses bad input", check_estimator_refuses_bad_input),
    ("a declared state is complete", check_estimator_state_is_complete),
)


def check_estimator(source: EstimatorSource) -> None:
    """Run every check of `ESTIMATOR_CHECKS` on `source` (an estimator, or a function of
    no arguments that builds one).

    Parameters
    ----------
    source : EstimatorSource
        The estimator, or a function of no arguments that builds a new one.

    Raises
    ------
    AssertionError
        Naming the first rule the estimator breaks.
    """
    for _, check in ESTIMATOR_CHECKS:
        check(source)


# -- test doubles ---------------------------------------------------------------------------
class OracleIdentifier(Estimator):
    """A stand-in for an identifying estimator: `inner`'s estimate with the cable length
    and load mass of `truth` in ``Estimate.identified`` (variances 0) from the first step,
    what a perfect identifier would report. For testing and timing the adaptive
    controllers (`slungload.controllers.adaptation`) apart from any filter; it reports
    `truth` throughout, so a mid-flight change of the plant goes unseen.

    `inner` is given the acceleration the command gives the true total mass ``M``, not
    the command: the flight controller calibrated with ``m_v`` turns ``a_cmd`` into
    ``F = m_v (a_cmd + g e3)``, so the vehicle accelerates by ``(m_v / M)(a_cmd + g e3) -
    g e3``, and an adaptive controller sends the command that makes this its wanted
    acceleration. A filter that takes the command as the acceleration (`kalman`, `ukf`)
    would otherwise read the mass compensation as a climb and bias its heights, as a
    load-aware filter that identifies the mass does not (measured:
    docs/findings/design.md, "The oracle identifier").

    Parameters
    ----------
    inner : Estimator
        Gives the state estimate (e.g. the pass-through estimator, or a Kalman filter
        told the true cable, so that its rebuilt load position is the true one).
    truth : PlantParams
        The plant flown; its ``cable_length_m`` and ``load_mass_kg`` are reported.
    """

    identifies = ("cable_length_m", "load_mass_kg")

    def __init__(self, inner: Estimator, truth: PlantParams) -> None:
        self.inner = inner
        self.name = f"oracle-{inner.name}"
        self.identified = IdentifiedModel(cable_length_m=truth.cable_length_m, cable_length_var_m2=0.0,
                                          load_mass_kg=truth.load_mass_kg, load_mass_var_kg2=0.0)
        self._thrust_ratio = truth.vehicle_mass_kg / truth.total_mass_kg
        self._gravity_mps2 = truth.gravity_mps2

    @property
    def state_names(self) -> tuple[str, ...] | None:
        """`inner`'s (the identification is constant)."""
        return self.inner.state_names

    def get_state(self) -> np.ndarray:
        """`inner`'s state."""
        return self.inner.get_state()

    def set_state(self, state: np.ndarray) -> None:
        """Replace `inner`'s state by `state`."""
        self.inner.set_state(state)

    def reset(self, rng: np.random.Generator) -> None:
        """Reset `inner`.

        Parameters
        ----------
        rng : numpy.random.Generator
            Passed to `inner`.
        """
        self.inner.reset(rng)

    def update(self, observation: Observation, command: np.ndarray) -> Estimate:
        """`inner`'s estimate, given the acceleration `command` gives the true mass (class
        docstring), with ``identified`` set (`Estimator.update`).

        Parameters
        ----------
        observation : Observation
            This step's readings.
        command : numpy.ndarray
            The previous command (3,) m/s^2.

        Returns
        -------
        Estimate
        """
        accel = np.array(command, dtype=float)
        if self._thrust_ratio != 1.0:
            accel = self._thrust_ratio * accel
            accel[2] += (self._thrust_ratio - 1.0) * self._gravity_mps2
        return dataclasses.replace(self.inner.update(observation, accel), identified=self.identified)
