"""One contract for every registered controller and estimator.

The kinds are read from the registries when this file is collected, so a kind that a later
module registers (``register_controller`` / ``register_estimator`` on import of its
subpackage) is covered without editing this file. Only kinds that slungload itself
registers are covered, not the stand-ins other test files register for their own use.
The loops are short (a few tenths of a second of flight) because MPC and UKF are slow per step.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import slungload.controllers
import slungload.estimation
from slungload.controllers import ControllerContext, controller_kinds, make_controller
from slungload.controllers import registry as controller_registry
from slungload.estimation import Estimate, EstimatorContext, PassThroughEstimator, estimator_kinds, make_estimator
from slungload.estimation import registry as estimator_registry
from slungload.plant import HUMMINGBIRD, Observation, Plant, SensorNoise
from slungload.studies import Hover, Line


def _own(kinds: tuple[str, ...], factories: dict) -> list[str]:
    return [k for k in kinds if getattr(factories[k], "__module__", "").startswith("slungload.")]


CONTROLLER_KINDS = _own(controller_kinds(), controller_registry._FACTORIES)
ESTIMATOR_KINDS = _own(estimator_kinds(), estimator_registry._FACTORIES)

NOISE = SensorNoise(quad_position_std_m=0.002, quad_velocity_std_mps=0.01, load_position_std_m=0.002,
                    swing_angle_std_rad=0.005)
REFERENCE = Line(start=(0.0, 0.0, 1.0), end=(1.0, 0.5, 1.0), period_s=10.0)
STEPS = 15
SEED = 11


def test_the_baselines_are_covered():
    assert {"pd"} <= set(CONTROLLER_KINDS) and {"none"} <= set(ESTIMATOR_KINDS)


def new_controller(kind: str):
    return make_controller(kind, {}, ControllerContext())


def new_estimator(kind: str, noise: SensorNoise = NOISE):
    return make_estimator(kind, {}, EstimatorContext(noise=noise))


def closed_loop(controller, estimator, seed: int, steps: int = STEPS, noise: SensorNoise = NOISE):
    """Commands, estimates and true states of a short noisy flight along `REFERENCE`."""
    plant = Plant(HUMMINGBIRD, noise=noise, initial_load_position_m=REFERENCE.sample(0.0).pos,
                  initial_swing_deg=(3.0, -2.0))
    observation = plant.reset(seed)
    estimator.reset()
    controller.reset(np.random.default_rng(seed))
    command = np.zeros(3)
    commands, estimates, truths = [], [], []
    for _ in range(steps):
        estimate = estimator.update(observation, command)
        command = np.asarray(controller.act(plant.t, estimate, REFERENCE))
        commands.append(command.copy())
        estimates.append(estimate)
        truths.append((plant.quad_position_m, plant.swing_rad))
        observation = plant.step(command)
    return commands, estimates, truths


# -- controllers ----------------------------------------------------------------------------
@pytest.fixture(scope="module", params=CONTROLLER_KINDS)
def controller_runs(request):
    """Two controllers of one kind, each flown once with the same seed."""
    kind = request.param
    first, second = new_controller(kind), new_controller(kind)
    commands_a, _, _ = closed_loop(first, PassThroughEstimator(), SEED)
    commands_b, _, _ = closed_loop(second, PassThroughEstimator(), SEED)
    return kind, first, np.array(commands_a), np.array(commands_b)


def test_controller_has_a_name_and_a_positive_command_limit(controller_runs):
    _, controller, _, _ = controller_runs
    assert isinstance(controller.name, str) and controller.name
    assert np.isfinite(controller.command_limit_mps2) and controller.command_limit_mps2 > 0


def test_controller_commands_are_finite_3_vectors(controller_runs):
    _, _, commands, _ = controller_runs
    assert commands.shape == (STEPS, 3) and commands.dtype == float
    assert np.all(np.isfinite(commands))


def test_controller_commands_respect_the_command_limit(controller_runs):
    _, controller, commands, _ = controller_runs
    assert np.max(np.abs(commands)) <= controller.command_limit_mps2 * (1 + 1e-12)


def test_controller_is_deterministic_per_seed(controller_runs):
    _, _, commands_a, commands_b = controller_runs
    np.testing.assert_array_equal(commands_a, commands_b)


def test_controller_stats_are_json_metrics(controller_runs):
    _, controller, _, _ = controller_runs
    stats = controller.stats()
    assert isinstance(stats, dict) and all(isinstance(k, str) for k in stats)
    json.dumps(stats)


@pytest.mark.parametrize("kind", CONTROLLER_KINDS)
def test_controller_command_is_an_acceleration_without_gravity(kind):
    # At rest on a hover reference the vertical command is about zero: not the hover thrust
    # (5.3 N) and not g (9.81 m/s^2).
    controller = new_controller(kind)
    controller.reset(np.random.default_rng(0))
    length = HUMMINGBIRD.cable_length_m
    estimate = Estimate(0.0, np.array([0.0, 0.0, 1.0 + length]), np.zeros(3), np.array([0.0, 0.0, 1.0]), np.zeros(3),
                        np.zeros(2), np.zeros(2), np.eye(2) * 1e-6)
    command = controller.act(0.0, estimate, Hover(position=(0.0, 0.0, 1.0)))
    assert abs(command[2]) < 1.0


ESTIMATE_VECTORS = ("quad_position_m", "quad_velocity_mps", "load_position_m", "load_velocity_mps",
                    "swing_rad", "swing_rate_radps")


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_controller_refuses_a_non_finite_estimate(controller_runs, bad):
    _, controller, _, _ = controller_runs
    _, estimates, _ = closed_loop(new_controller("pd"), PassThroughEstimator(), SEED, steps=2)
    for name in ESTIMATE_VECTORS:
        value = np.array(getattr(estimates[-1], name), dtype=float)
        value[0] = bad
        with pytest.raises(ValueError):
            controller.act(0.04, dataclasses.replace(estimates[-1], **{name: value}), REFERENCE)


# -- estimators -----------------------------------------------------------------------------
@pytest.fixture(scope="module", params=ESTIMATOR_KINDS)
def estimator_runs(request):
    """An estimator of one kind on a short flight, and a second flight with the same seed."""
    kind = request.param
    estimator = new_estimator(kind)
    _, estimates_a, truths = closed_loop(new_controller("pd"), estimator, SEED)
    _, estimates_b, _ = closed_loop(new_controller("pd"), new_estimator(kind), SEED)
    _, estimates_c, _ = closed_loop(new_controller("pd"), estimator, SEED)  # the same one, reset
    return kind, estimator, estimates_a, estimates_b, estimates_c, truths


SHAPES = {"quad_position_m": (3,), "quad_velocity_mps": (3,), "load_position_m": (3,), "load_velocity_mps": (3,),
          "swing_rad": (2,), "swing_rate_radps": (2,), "swing_cov": (2, 2)}


def test_estimator_has_a_name():
    for kind in ESTIMATOR_KINDS:
        estimator = make_estimator(kind, {}, EstimatorContext())
        assert isinstance(estimator.name, str) and estimator.name


def test_estimate_fields_have_their_shapes(estimator_runs):
    _, _, estimates, _, _, _ = estimator_runs
    for estimate in estimates:
        for name, shape in SHAPES.items():
            assert np.shape(getattr(estimate, name)) == shape, name


def test_estimate_is_finite_and_stamped_with_the_observation_time(estimator_runs):
    _, _, estimates, _, _, _ = estimator_runs
    for k, estimate in enumerate(estimates):
        assert estimate.t_s == pytest.approx(0.02 * k)
        for name in ESTIMATE_VECTORS:
            assert np.all(np.isfinite(getattr(estimate, name))), name


def test_estimator_is_deterministic(estimator_runs):
    _, _, a, b, c, _ = estimator_runs
    for ea, eb, ec in zip(a, b, c):
        for name in SHAPES:
            np.testing.assert_array_equal(getattr(ea, name), getattr(eb, name), err_msg=f"new instance: {name}")
            np.testing.assert_array_equal(getattr(ea, name), getattr(ec, name), err_msg=f"after reset: {name}")


def test_estimate_is_close_to_the_truth(estimator_runs):
    # Sensor noise here: 2 mm, 0.3 deg. Bounds: 2 cm and 2 deg, so an estimator in the wrong
    # units or frame (degrees, swing sign, the load for the vehicle) fails.
    _, _, estimates, _, _, truths = estimator_runs
    for estimate, (quad_position, swing) in list(zip(estimates, truths))[5:]:
        assert np.max(np.abs(estimate.quad_position_m - quad_position)) < 0.02
        assert np.max(np.abs(estimate.swing_rad - swing)) < np.radians(2.0)


CHANNELS = ("quad_position_m", "quad_velocity_mps", "load_position_m", "swing_rad")


def observation_sequence(n: int = 6) -> list[Observation]:
    plant = Plant(HUMMINGBIRD, noise=NOISE, initial_load_position_m=(0.0, 0.0, 1.0), initial_swing_deg=(2.0, 0.0))
    observations = [plant.reset(SEED)]
    observations += [plant.step(np.array([0.5, 0.0, 0.0])) for _ in range(n - 1)]
    return observations


def with_channel(observation: Observation, channel: str, value: float) -> Observation:
    return dataclasses.replace(observation, **{channel: np.full(np.shape(getattr(observation, channel)), value)})


@pytest.mark.parametrize("kind", ESTIMATOR_KINDS)
@pytest.mark.parametrize("missing", CHANNELS + ("all",))
def test_estimator_tolerates_missing_channels(kind, missing):
    estimator = new_estimator(kind)
    estimator.reset()
    observations = observation_sequence()
    for obs in observations[:3]:
        estimator.update(obs, np.zeros(3))
    for obs in observations[3:]:
        for channel in CHANNELS if missing == "all" else (missing,):
            obs = with_channel(obs, channel, np.nan)
        estimate = estimator.update(obs, np.array([0.5, 0.0, 0.0]))
        for name in ESTIMATE_VECTORS:
            assert np.all(np.isfinite(getattr(estimate, name))), f"{name} with {missing} missing"


@pytest.mark.parametrize("kind", ESTIMATOR_KINDS)
@pytest.mark.parametrize("channel", CHANNELS)
def test_estimator_refuses_an_infinite_observation(kind, channel):
    estimator = new_estimator(kind)
    estimator.reset()
    first, second = observation_sequence(2)
    estimator.update(first, np.zeros(3))
    with pytest.raises(ValueError):
        estimator.update(with_channel(second, channel, np.inf), np.zeros(3))


@pytest.mark.parametrize("kind", ESTIMATOR_KINDS)
@pytest.mark.parametrize("command", [[np.nan, 0.0, 0.0], [0.0, 0.0, np.inf], [0.0, 0.0]])
def test_estimator_refuses_a_bad_command(kind, command):
    estimator = new_estimator(kind)
    estimator.reset()
    with pytest.raises(ValueError):
        estimator.update(observation_sequence(1)[0], np.array(command))


def test_modules_register_on_import():
    # The kinds covered above are importable by name from the subpackages.
    assert slungload.controllers.make_controller is make_controller
    assert slungload.estimation.make_estimator is make_estimator
