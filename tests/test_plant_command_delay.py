"""Transport delay of the acceleration command: the flight controller acts on the command asked
``command_delay_s`` before, a whole number of inner steps; zero is today's plant, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from slungload import compiled_loop
from slungload.cli import main
from slungload.errors import ConfigError
from slungload.estimation import PassThroughEstimator
from slungload.plant import HUMMINGBIRD, Plant
from slungload.plant.simulator import command_delay_steps
from slungload.studies import load_scenario, run_episode

INNER_DT_S = 0.002
STEP_AT = 5           # control steps of hover before the step command
STEP_MPS2 = np.array([1.0, -0.5, 0.8])


def fly(commands: np.ndarray, delay_s: float = 0.0, control_dt_s: float = 0.02) -> np.ndarray:
    """The true state after each command, from hover at rest."""
    plant = Plant(HUMMINGBIRD.replace(command_delay_s=delay_s), control_dt_s=control_dt_s, inner_dt_s=INNER_DT_S)
    plant.reset(np.random.default_rng(0))
    states = []
    for command in commands:
        plant.step(command)
        states.append(plant.get_state())
    return np.array(states)


def step_commands(steps: int, at: int = STEP_AT) -> np.ndarray:
    commands = np.zeros((steps, 3))
    commands[at:] = STEP_MPS2
    return commands


@pytest.mark.parametrize("delay_steps", [1, 3, 10, 17, 30])
def test_a_delay_shifts_the_response_to_a_step_by_exactly_the_delay(delay_steps):
    # The delayed plant's flight equals, to the bit, the undelayed plant's flight (stepped at the
    # inner rate, one inner step a control step) under the same step asked d later: from the
    # step's time shifted by d, the response is the same numbers.
    per_control = round(0.02 / INNER_DT_S)
    delayed = fly(step_commands(40), delay_steps * INNER_DT_S)
    inner = step_commands(40 * per_control, STEP_AT * per_control + delay_steps)
    undelayed = fly(inner, 0.0, control_dt_s=INNER_DT_S)[per_control - 1::per_control]
    np.testing.assert_array_equal(delayed, undelayed)
    # ...and it is a response: the step moves the vehicle, which it would not have by now without it.
    hover = fly(np.zeros((40, 3)))
    assert np.max(np.abs(delayed[-1, 3:6] - hover[-1, 3:6])) > 0.1


@pytest.mark.parametrize("delay_s", [0.02, 0.06])
def test_a_delay_of_whole_control_steps_is_the_undelayed_plant_fed_the_commands_that_much_later(delay_s):
    rng = np.random.default_rng(3)
    commands = rng.normal(scale=0.8, size=(50, 3))
    k = round(delay_s / 0.02)
    late = np.vstack([np.zeros((k, 3)), commands[:-k]])   # the queue starts full of the hover command
    np.testing.assert_array_equal(fly(commands, delay_s), fly(late))


def test_before_the_delay_has_passed_the_vehicle_flies_as_if_no_step_was_asked():
    delayed = fly(step_commands(20), 0.06)
    hover = fly(np.zeros((20, 3)))
    np.testing.assert_array_equal(delayed[:STEP_AT + 3], hover[:STEP_AT + 3])
    assert not np.array_equal(delayed[STEP_AT + 3], hover[STEP_AT + 3])


def test_the_queue_holds_the_commands_in_flight_oldest_first():
    plant = Plant(HUMMINGBIRD.replace(command_delay_s=0.026), inner_dt_s=INNER_DT_S)
    plant.reset(np.random.default_rng(0))
    assert plant.command_delay_steps == 13
    np.testing.assert_array_equal(plant.commands_in_flight_mps2, np.zeros((13, 3)))
    first, second = np.array([1.0, 0.0, 0.0]), np.array([0.0, 2.0, 0.0])
    plant.step(first)
    np.testing.assert_array_equal(plant.commands_in_flight_mps2, np.vstack([np.zeros((3, 3)), np.tile(first, (10, 1))]))
    plant.step(second)
    np.testing.assert_array_equal(plant.commands_in_flight_mps2, np.vstack([np.tile(first, (3, 1)),
                                                                            np.tile(second, (10, 1))]))
    plant.reset(np.random.default_rng(0))
    np.testing.assert_array_equal(plant.commands_in_flight_mps2, np.zeros((13, 3)))


def test_no_delay_is_the_plant_without_the_option():
    plant = Plant(HUMMINGBIRD, inner_dt_s=INNER_DT_S)
    assert plant.command_delay_steps == 0 and not plant.stepper.command_per_inner_step
    assert plant.commands_in_flight_mps2.shape == (0, 3)
    rng = np.random.default_rng(4)
    commands = rng.normal(size=(30, 3))
    np.testing.assert_array_equal(fly(commands, 0.0), fly(commands))


def test_the_compiled_loop_declines_a_delay_and_the_per_step_loop_flies_it():
    estimator = PassThroughEstimator()
    assert compiled_loop.applies(Plant(HUMMINGBIRD), estimator, ())
    assert not compiled_loop.applies(Plant(HUMMINGBIRD.replace(command_delay_s=0.02)), estimator, ())
    scenario = load_scenario("line", {"duration_s": 2.0, "settle_s": 0.0})
    on_time = run_episode(scenario)
    late = run_episode(scenario.replace(plant=scenario.plant.replace(command_delay_s=0.06)))
    assert late.metrics["rms_error_m"] > on_time.metrics["rms_error_m"]


def test_the_delay_in_inner_steps():
    assert command_delay_steps(0.0, 0.002) == 0
    assert command_delay_steps(0.06, 0.002) == 30
    assert command_delay_steps(0.0025, 0.0005) == 5


@pytest.mark.parametrize("delay_s", [0.003, 0.0201, 1e-4])
def test_a_delay_that_is_not_whole_inner_steps_is_a_value_error(delay_s):
    with pytest.raises(ValueError, match=rf"^command_delay_s \({delay_s}\) must be a whole number \(>= 0\) of inner "
                                         r"steps of inner_dt_s \(0.002\)$"):
        Plant(HUMMINGBIRD.replace(command_delay_s=delay_s), inner_dt_s=0.002)


def test_a_negative_delay_is_a_value_error():
    with pytest.raises(ValueError, match=r"^PlantParams.command_delay_s must be >= 0, got -0.02$"):
        HUMMINGBIRD.replace(command_delay_s=-0.02)
    with pytest.raises(ValueError, match=r"must be a whole number \(>= 0\)"):
        command_delay_steps(-0.02, 0.002)


def test_a_scenario_with_a_delay_not_whole_inner_steps_is_one_line():
    with pytest.raises(ConfigError) as info:
        load_scenario("line", {"plant.command_delay_s": 0.005, "inner_dt_s": 0.002})
    assert str(info.value) == ("[plant] command_delay_s (0.005) must be a whole number (>= 0) of inner steps of "
                               "inner_dt_s (0.002)")
    assert load_scenario("line", {"plant.command_delay_s": 0.006}).plant.command_delay_s == 0.006


@pytest.mark.parametrize("value, message", [
    (0.005, "slungload: error: [plant] command_delay_s (0.005) must be a whole number (>= 0) of inner steps of "
            "inner_dt_s (0.002)"),
    (-0.02, "slungload: error: [plant] command_delay_s must be >= 0, got -0.02"),
])
def test_a_bad_delay_on_the_command_line_exits_2_with_one_line(value, message, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(f'duration_s = 1.0\n[trajectory]\nkind = "hover"\n[plant]\ncommand_delay_s = {value}\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == message + "\n"
    assert not (tmp_path / "out").exists()
