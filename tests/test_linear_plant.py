"""The three-axis linear plant: its matrices, outputs, StateSpace forms and simulation."""

import control
import numpy as np
import pytest

from slungload.plant import (
    HUMMINGBIRD,
    LINEAR_STATES,
    MOTION_SIGNALS,
    horizontal_axis_model,
    horizontal_axis_statespace,
    linear_outputs,
    linear_plant,
    linear_plant_statespace,
    simulate_linear,
    vertical_axis_model,
    vertical_axis_statespace,
)

DT = 0.02
L = HUMMINGBIRD.cable_length_m


def test_each_axis_block_is_its_per_axis_zero_order_hold():
    plant = linear_plant(HUMMINGBIRD, DT)
    horizontal, vertical = horizontal_axis_model(HUMMINGBIRD, DT), vertical_axis_model(HUMMINGBIRD, DT)
    for block in (slice(0, 4), slice(4, 8)):
        np.testing.assert_array_equal(plant.Ad[block, block], horizontal.Ad)
    np.testing.assert_array_equal(plant.Ad[8:, 8:], vertical.Ad)
    np.testing.assert_array_equal(plant.Bd[:, 0], np.concatenate([horizontal.Bd[:, 0], np.zeros(6)]))
    assert np.count_nonzero(plant.Ad[:4, 4:]) == 0


def test_outputs_put_the_load_L_below_the_vehicle_and_displaced_by_L_swing():
    state = np.zeros(len(LINEAR_STATES))
    state[[0, 2, 3, 8]] = [0.5, 0.1, -0.2, 2.0]
    y = dict(zip(MOTION_SIGNALS, linear_outputs(linear_plant(HUMMINGBIRD, DT), state), strict=True))
    assert y["load_x"] == pytest.approx(0.5 + L * 0.1)
    assert y["load_vx"] == pytest.approx(L * -0.2)
    assert y["load_z"] == pytest.approx(2.0 - L)
    assert y["quad_z"] == 2.0
    assert y["swing_rate_x"] == -0.2


def test_statespace_holds_the_plants_matrices_and_every_output_but_load_z():
    plant = linear_plant(HUMMINGBIRD, DT)
    sys = linear_plant_statespace(HUMMINGBIRD, DT)
    keep = [i for i, name in enumerate(MOTION_SIGNALS) if name != "load_z"]
    assert sys.dt == DT
    assert list(sys.output_labels) == [MOTION_SIGNALS[i] for i in keep]
    np.testing.assert_array_equal(sys.A, plant.Ad)
    np.testing.assert_array_equal(sys.B, plant.Bd)
    np.testing.assert_array_equal(sys.C, plant.C[keep])


def test_axis_statespaces_are_the_per_axis_models():
    horizontal = horizontal_axis_statespace(HUMMINGBIRD, DT, axis="y")
    vertical = vertical_axis_statespace(HUMMINGBIRD, DT)
    np.testing.assert_array_equal(horizontal.A, horizontal_axis_model(HUMMINGBIRD, DT).Ad)
    np.testing.assert_array_equal(vertical.B, vertical_axis_model(HUMMINGBIRD, DT).Bd)
    assert list(horizontal.input_labels) == ["cmd_y"]
    assert "load_y" in horizontal.output_labels


def test_simulate_linear_matches_python_controls_forced_response():
    plant = linear_plant(HUMMINGBIRD, DT)
    steps = 300
    t = np.arange(steps + 1) * DT
    commands = np.vstack([np.sin(t), 0.5 * np.cos(2 * t), 0.2 + 0 * t])
    x0 = np.linspace(-0.1, 0.1, len(LINEAR_STATES))
    states, applied = simulate_linear(plant, x0, lambda time, x: commands[:, round(time / DT)], steps)
    response = control.forced_response(linear_plant_statespace(HUMMINGBIRD, DT), t, commands, x0)
    np.testing.assert_allclose(states, response.states.T, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(applied, commands[:, :-1].T)


def test_simulate_linear_refuses_a_wrong_state_or_command_shape():
    plant = linear_plant(HUMMINGBIRD, DT)
    with pytest.raises(ValueError, match="initial_state"):
        simulate_linear(plant, np.zeros(4), lambda t, x: np.zeros(3), 1)
    with pytest.raises(ValueError, match="policy"):
        simulate_linear(plant, np.zeros(10), lambda t, x: np.zeros(2), 1)
