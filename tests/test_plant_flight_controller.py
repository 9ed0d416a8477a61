"""Onboard flight controller: thrust vector from the commanded acceleration, tilt and thrust
limits, and geometric SO(3) attitude control (Lee, Leok, McClamroch 2010)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slungload.plant import HUMMINGBIRD, Plant, flight_controller, hover_state, rk4_step
from slungload.plant.dynamics import BODY_RATE, QUATERNION, rotation_columns

P = HUMMINGBIRD
WEIGHT_N = P.vehicle_mass_kg * P.gravity_mps2


def attitude(axis: str, angle_deg: float) -> np.ndarray:
    """Hover state with the vehicle rotated by `angle_deg` about body `axis` (x, y or z)."""
    x = hover_state((0.0, 0.0, 1.0), P)
    half = math.radians(angle_deg) / 2
    quat = np.zeros(4)
    quat[0] = math.cos(half)
    quat[1 + "xyz".index(axis)] = math.sin(half)
    x[QUATERNION] = quat
    return x


def tilt_deg(x: np.ndarray) -> float:
    b3 = rotation_columns(x[QUATERNION].tolist())[2]
    return math.degrees(math.acos(max(-1.0, min(1.0, b3[2]))))


def yaw_deg(x: np.ndarray) -> float:
    b1 = rotation_columns(x[QUATERNION].tolist())[0]
    return math.degrees(math.atan2(b1[1], b1[0]))


def test_level_hover_command_gives_the_weight_and_no_moment():
    thrust, moment = flight_controller(hover_state((0, 0, 1), P), (0.0, 0.0, 0.0), P)
    assert thrust == pytest.approx(WEIGHT_N, rel=1e-12)
    np.testing.assert_allclose(moment, 0.0, atol=1e-15)


def test_vertical_command_adds_take_off_mass_times_acceleration():
    thrust, _ = flight_controller(hover_state((0, 0, 1), P), (0.0, 0.0, 2.0), P)
    assert thrust == pytest.approx(P.vehicle_mass_kg * (P.gravity_mps2 + 2.0), rel=1e-12)


def test_configured_take_off_mass_is_used():
    params = P.replace(takeoff_mass_kg=0.6)
    thrust, _ = flight_controller(hover_state((0, 0, 1), params), (0.0, 0.0, 0.0), params)
    assert thrust == pytest.approx(0.6 * P.gravity_mps2, rel=1e-12)


def test_thrust_saturates_at_the_collective_limit():
    thrust, _ = flight_controller(hover_state((0, 0, 1), P), (0.0, 0.0, 100.0), P)
    assert thrust == pytest.approx(P.thrust_max_N)


def test_thrust_has_a_floor():
    thrust, _ = flight_controller(hover_state((0, 0, 1), P), (0.0, 0.0, -100.0), P)
    assert thrust == pytest.approx(P.thrust_min_N)


def test_tilted_vehicle_applies_the_projection_of_the_thrust_vector():
    thrust, _ = flight_controller(attitude("x", 10.0), (0.0, 0.0, 0.0), P)
    assert thrust == pytest.approx(WEIGHT_N * math.cos(math.radians(10.0)), rel=1e-12)


def test_attitude_error_gives_the_restoring_moment_k_r_sin_angle():
    # R = R_x(phi), R_d = I: e_R = vee(R - R^T) / 2 = (sin phi, 0, 0).
    _, moment = flight_controller(attitude("x", 5.0), (0.0, 0.0, 0.0), P)
    k_r, _ = P.attitude_gains
    np.testing.assert_allclose(moment, [-k_r[0] * math.sin(math.radians(5.0)), 0.0, 0.0], atol=1e-12)


def test_body_rate_is_damped():
    x = hover_state((0, 0, 1), P)
    x[BODY_RATE] = (0.0, 2.0, 0.0)
    _, moment = flight_controller(x, (0.0, 0.0, 0.0), P)
    _, k_w = P.attitude_gains
    np.testing.assert_allclose(moment, [0.0, -2.0 * k_w[1], 0.0], atol=1e-12)


def test_moments_saturate_at_the_rotor_limits():
    _, moment = flight_controller(attitude("y", 60.0), (0.0, 0.0, 0.0), P)
    assert moment[1] == pytest.approx(-P.moment_max_Nm[1])
    _, moment = flight_controller(attitude("z", 90.0), (0.0, 0.0, 0.0), P)
    assert moment[2] == pytest.approx(-P.moment_max_Nm[2])


def test_flight_controller_never_sees_the_load():
    x = attitude("x", 3.0)
    other = x.copy()
    other[0:12] = [5.0, -2.0, 3.0, 1.0, 0.5, -0.3, 0.6, 0.0, -0.8, 0.1, 0.4, 0.075]
    for command in ((1.0, -2.0, 0.5), (0.0, 0.0, 0.0)):
        a, b = flight_controller(x, command, P), flight_controller(other, command, P)
        assert a[0] == b[0]
        np.testing.assert_array_equal(a[1], b[1])


def fly(x: np.ndarray, command, seconds: float) -> list[np.ndarray]:
    states = [x]
    for _ in range(round(seconds / 0.002)):
        x, _ = rk4_step(x, command, P, 0.002)
        states.append(x)
    return states


def test_tilt_is_removed_within_the_attitude_loop_settling_time():
    # 30 rad/s with damping 0.9 settles (2 %) in 4 / (zeta omega) = 0.15 s.
    states = fly(attitude("x", 10.0), (0.0, 0.0, 0.0), 0.3)
    assert tilt_deg(states[0]) == pytest.approx(10.0)
    assert tilt_deg(states[-1]) < 0.1


def test_yaw_error_is_removed():
    # Yaw has 10 rad/s, damping 0.9 and a small moment limit: 1 s is ample.
    states = fly(attitude("z", 20.0), (0.0, 0.0, 0.0), 1.0)
    assert abs(yaw_deg(states[-1])) < 0.5


def test_large_horizontal_command_tilts_the_vehicle_to_the_tilt_limit_and_no_further():
    plant = Plant(P, initial_load_position_m=(0.0, 0.0, 1.0))
    plant.reset(np.random.default_rng(0))
    tilts = []
    for _ in range(50):
        plant.step(np.array([15.0, 0.0, 0.0]))
        tilts.append(tilt_deg(plant.true_state))
    assert max(tilts) < P.max_tilt_deg + 0.5
    assert tilts[-1] == pytest.approx(P.max_tilt_deg, abs=0.5)


def test_moderate_horizontal_command_tilts_by_atan_a_over_g():
    plant = Plant(P, initial_load_position_m=(0.0, 0.0, 1.0))
    plant.reset(np.random.default_rng(0))
    for _ in range(25):
        plant.step(np.array([2.0, 0.0, 0.0]))
    assert tilt_deg(plant.true_state) == pytest.approx(math.degrees(math.atan(2.0 / P.gravity_mps2)), abs=0.2)
