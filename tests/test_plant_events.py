"""Mid-flight events: a cable-length change keeps the load's position and velocity, a load-mass
change changes the mass, and each takes effect at the control step that starts at its ``t_s``."""

from __future__ import annotations

import numpy as np
import pytest

from slungload.plant import HUMMINGBIRD, Plant, PlantEvent, apply_event, quad_position, quad_velocity
from slungload.plant.dynamics import CABLE_DIRECTION, CABLE_RATE, LOAD_POSITION, LOAD_VELOCITY

COMMAND = np.array([2.0, -1.5, 0.5])


def moving_state() -> np.ndarray:
    """A state with the load swinging and the vehicle moving (after 0.6 s of a sideways command)."""
    plant = Plant(HUMMINGBIRD, initial_load_position_m=(0.0, 0.0, 1.0), initial_swing_deg=(10.0, -5.0))
    plant.reset(np.random.default_rng(0))
    for _ in range(30):
        plant.step(COMMAND)
    x = plant.true_state
    assert np.linalg.norm(x[CABLE_RATE]) > 0.1 and np.linalg.norm(x[LOAD_VELOCITY]) > 0.1
    return x


@pytest.fixture(scope="module")
def x_before() -> np.ndarray:
    return moving_state()


@pytest.fixture(scope="module")
def shortened(x_before):
    return apply_event(x_before, HUMMINGBIRD, PlantEvent(t_s=0.0, cable_length_m=0.4))


def test_cable_event_sets_the_new_length(shortened):
    _, params = shortened
    assert params.cable_length_m == 0.4


def test_cable_event_keeps_load_position_and_velocity(x_before, shortened):
    x_after, _ = shortened
    np.testing.assert_array_equal(x_after[LOAD_POSITION], x_before[LOAD_POSITION])
    np.testing.assert_array_equal(x_after[LOAD_VELOCITY], x_before[LOAD_VELOCITY])


def test_cable_event_keeps_cable_direction_and_vehicle_velocity(x_before, shortened):
    x_after, params = shortened
    np.testing.assert_array_equal(x_after[CABLE_DIRECTION], x_before[CABLE_DIRECTION])
    np.testing.assert_allclose(quad_velocity(x_after, params.cable_length_m),
                               quad_velocity(x_before, HUMMINGBIRD.cable_length_m), atol=1e-14)


def test_cable_event_scales_cable_rate_by_old_over_new_length(x_before, shortened):
    x_after, _ = shortened
    np.testing.assert_allclose(x_after[CABLE_RATE], x_before[CABLE_RATE] * 0.62 / 0.4, rtol=1e-12)
    assert abs(np.dot(x_after[CABLE_RATE], x_after[CABLE_DIRECTION])) < 1e-12


def test_cable_event_moves_the_vehicle_along_the_cable(x_before, shortened):
    x_after, _ = shortened
    shift = quad_position(x_after, 0.4) - quad_position(x_before, 0.62)
    np.testing.assert_allclose(shift, (0.62 - 0.4) * x_before[CABLE_DIRECTION], atol=1e-14)


def test_load_mass_event_changes_the_mass_and_nothing_in_the_state(x_before):
    x_after, params = apply_event(x_before, HUMMINGBIRD, PlantEvent(t_s=0.0, load_mass_kg=0.09))
    assert params.load_mass_kg == 0.09
    assert params.cable_length_m == HUMMINGBIRD.cable_length_m
    np.testing.assert_array_equal(x_after, x_before)


def test_load_mass_event_keeps_the_configured_takeoff_mass(x_before):
    _, params = apply_event(x_before, HUMMINGBIRD, PlantEvent(t_s=0.0, load_mass_kg=0.09))
    assert params.vehicle_mass_kg == pytest.approx(HUMMINGBIRD.vehicle_mass_kg)


def lengths_over_steps(event: PlantEvent, n: int) -> list[tuple[float, float]]:
    """``(t at the start of a step, cable length used over that step)`` for `n` steps."""
    plant = Plant(HUMMINGBIRD, events=[event], initial_load_position_m=(0.0, 0.0, 1.0))
    plant.reset(np.random.default_rng(0))
    out = []
    for _ in range(n):
        t = plant.t
        plant.step(np.zeros(3))
        out.append((t, plant.params.cable_length_m))
    return out


@pytest.mark.parametrize("t_event, first_new_step", [(0.5, 0.5), (0.0, 0.0), (0.51, 0.52)])
def test_event_acts_from_the_first_control_step_starting_at_or_after_t_s(t_event, first_new_step):
    history = lengths_over_steps(PlantEvent(t_s=t_event, cable_length_m=0.5), 35)
    for t, length in history:
        expected = 0.5 if t >= first_new_step - 1e-9 else 0.62
        assert length == expected, f"step at t = {t:.2f} s used L = {length}"


def test_load_mass_event_in_the_plant_at_its_time():
    plant = Plant(HUMMINGBIRD, events=[PlantEvent(t_s=0.2, load_mass_kg=0.1)], initial_load_position_m=(0, 0, 1))
    plant.reset(np.random.default_rng(0))
    for _ in range(10):
        plant.step(np.zeros(3))
    assert plant.params.load_mass_kg == HUMMINGBIRD.load_mass_kg
    plant.step(np.zeros(3))
    assert plant.params.load_mass_kg == 0.1


def test_plant_event_keeps_the_load_where_it_was():
    plant = Plant(HUMMINGBIRD, events=[PlantEvent(t_s=0.3, cable_length_m=0.4)], initial_load_position_m=(0, 0, 1))
    plant.reset(np.random.default_rng(0))
    for _ in range(15):
        plant.step(COMMAND)
    before = plant.true_state
    plant.apply_due_events()  # the event the next step() would apply first
    after = plant.true_state
    np.testing.assert_array_equal(after[0:6], before[0:6])
    assert plant.params.cable_length_m == 0.4


def test_reset_restores_the_initial_plant_and_replays_events():
    def run(plant: Plant) -> np.ndarray:
        plant.reset(np.random.default_rng(3))
        return np.array([plant.step(COMMAND).load_position_m for _ in range(40)])

    plant = Plant(HUMMINGBIRD, events=[PlantEvent(t_s=0.4, cable_length_m=0.45, load_mass_kg=0.06)],
                  initial_load_position_m=(0.0, 0.0, 1.0))
    first = run(plant)
    assert plant.params.cable_length_m == 0.45
    second = run(plant)
    np.testing.assert_array_equal(first, second)


@pytest.mark.parametrize("changes, message", [
    ({"cable_length_m": 0.0}, "cable_length_m must be positive"),
    ({"load_mass_kg": -0.1}, "load_mass_kg must be positive"),
    ({}, "needs cable_length_m or load_mass_kg"),
    ({"cable_length_m": float("nan")}, "cable_length_m must be a finite number"),
])
def test_bad_event_is_refused(changes, message):
    with pytest.raises(ValueError, match=message):
        PlantEvent(t_s=1.0, **changes)
