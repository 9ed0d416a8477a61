"""The UKF's process model: swing-angle spherical pendulum on a force-driven vehicle, and cable geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slungload.estimation.pendulum_model import PendulumParams, accelerations, pendulum_step
from slungload.plant import HUMMINGBIRD, horizontal_axis_model, state_derivative, swing_angles
from slungload.plant.swing_geometry import cable_and_rate, swing_rates_from_cable

STATE = np.array([0.1, 0.3, 0.6, 0.8, -0.2, -0.1, 0.4, -0.5])  # about 40 deg of swing, moving
COMMAND = (1.2, -0.7, 0.5)


def test_cable_and_rate_inverts_the_swing_angles_and_their_rates():
    qx, qy, qz, dqx, dqy, dqz = cable_and_rate(0.6, 0.4, 0.8, -0.5)
    q, q_dot = np.array([qx, qy, qz]), np.array([dqx, dqy, dqz])
    assert np.linalg.norm(q) == pytest.approx(1.0) and q @ q_dot == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(swing_angles(q), [0.6, 0.4])
    np.testing.assert_allclose(swing_rates_from_cable(q, q_dot), [0.8, -0.5])


def test_linearised_at_hover_with_a_massless_load_it_is_the_per_axis_linear_model():
    params = HUMMINGBIRD.replace(load_mass_kg=1e-9)
    p = PendulumParams.from_plant(params)
    lin = horizontal_axis_model(params, 0.02)
    h = 1e-6
    jac_x = np.column_stack([(accelerations(h * e, (0.0, 0.0, 0.0), p)
                              - accelerations(-h * e, (0.0, 0.0, 0.0), p))[:4] / (2 * h)
                             for e in np.eye(8)[:4]])
    jac_u = (accelerations(np.zeros(8), (h, 0.0, 0.0), p) - accelerations(np.zeros(8), (-h, 0.0, 0.0), p))[:4] / (2 * h)
    np.testing.assert_allclose(jac_x, lin.A, atol=1e-6)
    np.testing.assert_allclose(jac_u, lin.B[:, 0], atol=1e-6)


def _quaternion_from_z_to(b: np.ndarray) -> np.ndarray:
    axis = np.cross([0.0, 0.0, 1.0], b)
    angle = math.acos(b[2])
    return np.concatenate([[math.cos(angle / 2)], axis / np.linalg.norm(axis) * math.sin(angle / 2)])


def test_accelerations_match_the_plant_dynamics_when_the_attitude_follows_the_thrust():
    params = HUMMINGBIRD.replace(quad_drag_coeff_kgpm=0.0, load_drag_coeff_kgpm=0.0)
    p = PendulumParams.from_plant(params)
    sx, wx, sy, wy = STATE[2], STATE[3], STATE[6], STATE[7]
    qx, qy, qz, dqx, dqy, dqz = cable_and_rate(sx, sy, wx, wy)
    q, q_dot = np.array([qx, qy, qz]), np.array([dqx, dqy, dqz])
    force = params.vehicle_mass_kg * (np.array(COMMAND) + [0.0, 0.0, params.gravity_mps2])
    x = np.zeros(19)
    x[3:6] = [STATE[1], STATE[5], 0.0] + params.cable_length_m * q_dot
    x[6:9], x[9:12] = q, q_dot
    x[12:16] = _quaternion_from_z_to(force / np.linalg.norm(force))
    xdot = state_derivative(x, float(np.linalg.norm(force)), np.zeros(3), params)
    load_acc, q_ddot = xdot[3:6], xdot[9:12]
    expected = accelerations(STATE, COMMAND, p)
    np.testing.assert_allclose(expected[[1, 5]], (load_acc - params.cable_length_m * q_ddot)[:2], rtol=1e-9, atol=1e-9)
    h = 1e-3  # second difference of the swing along the exact quadratic path of q
    swing = [swing_angles(q + t * q_dot + 0.5 * t * t * q_ddot) for t in (-h, 0.0, h)]
    np.testing.assert_allclose(expected[[3, 7]], (swing[0] - 2 * swing[1] + swing[2]) / h ** 2, rtol=1e-5)


def test_horizontal_momentum_is_conserved_without_a_horizontal_command():
    p = PendulumParams.from_plant(HUMMINGBIRD)

    def momentum(s: np.ndarray) -> np.ndarray:
        dq = np.array(cable_and_rate(s[2], s[6], s[3], s[7])[3:5])
        v_q = s[[1, 5]]
        return p.quad_mass_kg * v_q + p.load_mass_kg * (v_q + p.cable_length_m * dq)

    s = STATE.copy()
    for _ in range(100):
        s = pendulum_step(s, (0.0, 0.0, 0.3), 0.02, p)
    np.testing.assert_allclose(momentum(s), momentum(STATE), atol=1e-7)


def test_a_batch_of_states_steps_like_each_state_alone():
    p = PendulumParams.from_plant(HUMMINGBIRD)
    batch = np.stack([STATE, 0.5 * STATE, -STATE])
    stepped = pendulum_step(batch, COMMAND, 0.02, p)
    for row, state in zip(stepped, batch, strict=True):
        np.testing.assert_allclose(row, pendulum_step(state, COMMAND, 0.02, p))
