"""The equations of motion (docs/conventions.md, "Plant dynamics") checked against physics derived here.

The reference derivation is Newton-Euler on the two point masses with the cable as a
holonomic constraint |x_L - x_Q| = L: the accelerations and the tension are solved
from the differential-algebraic system as one linear system, independently of the
closed form that `state_derivative` implements.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from slungload.plant import (
    HUMMINGBIRD,
    PlantParams,
    cable_tension,
    hover_state,
    state_derivative,
    swing_angles,
)

E3 = np.array([0.0, 0.0, 1.0])


def random_state(rng: np.random.Generator) -> np.ndarray:
    """A consistent state: unit q, q_dot perpendicular to q, unit quaternion, any rates."""
    q = rng.standard_normal(3)
    q /= np.linalg.norm(q)
    qd = rng.standard_normal(3) * 2.0
    qd -= (qd @ q) * q
    quat = rng.standard_normal(4)
    quat /= np.linalg.norm(quat)
    return np.concatenate([rng.uniform(-2, 2, 3), rng.standard_normal(3), q, qd, quat, rng.standard_normal(3) * 3.0])


def drag(c: float, wind: np.ndarray, v: np.ndarray) -> np.ndarray:
    rel = wind - v
    return c * np.linalg.norm(rel) * rel


def newton_euler_derivative(x, thrust, moment, p: PlantParams, wind=None):
    """Reference derivative and tension from Newton-Euler with the constraint force.

    Unknowns a_Q (3), a_L (3), T::

        m_Q a_Q = f R e3 - m_Q g e3 + F_Q + T q
        m_L a_L = -m_L g e3 + F_L - T q
        q . (a_L - a_Q) = -L |q_dot|^2      (second derivative of |x_L - x_Q|^2 = L^2)

    then q_ddot = (a_L - a_Q) / L; attitude from q_dot = q (x) (0, Omega) / 2 and Euler's
    equation with numpy's own cross product.
    """
    wind = np.zeros(3) if wind is None else wind
    m_q, m_l, length, g = p.quad_mass_kg, p.load_mass_kg, p.cable_length_m, p.gravity_mps2
    v_l, q, qd, quat, omega = x[3:6], x[6:9], x[9:12], x[12:16], x[16:19]
    w, xq, yq, zq = quat
    b3 = Rotation.from_quat([xq, yq, zq, w]).as_matrix()[:, 2]
    v_q = v_l - length * qd
    f_q = drag(p.quad_drag_coeff_kgpm, wind, v_q)
    f_l = drag(p.load_drag_coeff_kgpm, wind, v_l)
    a = np.zeros((7, 7))
    b = np.zeros(7)
    a[0:3, 0:3] = m_q * np.eye(3)
    a[0:3, 6] = -q
    b[0:3] = thrust * b3 - m_q * g * E3 + f_q
    a[3:6, 3:6] = m_l * np.eye(3)
    a[3:6, 6] = q
    b[3:6] = -m_l * g * E3 + f_l
    a[6, 0:3] = -q
    a[6, 3:6] = q
    b[6] = -length * (qd @ qd)
    sol = np.linalg.solve(a, b)
    a_q, a_l, tension = sol[0:3], sol[3:6], sol[6]
    qdd = (a_l - a_q) / length
    hamilton_omega = np.array([
        [w, -xq, -yq, -zq],
        [xq, w, -zq, yq],
        [yq, zq, w, -xq],
        [zq, -yq, xq, w],
    ])
    quat_dot = 0.5 * hamilton_omega @ np.concatenate([[0.0], omega])
    inertia = np.diag(p.inertia_kgm2)
    omega_dot = np.linalg.solve(inertia, moment - np.cross(omega, inertia @ omega))
    return np.concatenate([v_l, a_l, qd, qdd, quat_dot, omega_dot]), tension


def assert_close_relative(actual: np.ndarray, expected: np.ndarray, rtol: float) -> None:
    """Each block of the state derivative agrees to `rtol` relative to that block's size."""
    for block in (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 16), slice(16, 19)):
        scale = max(np.linalg.norm(expected[block]), 1e-300)
        assert np.linalg.norm(actual[block] - expected[block]) <= rtol * scale, (block, actual[block], expected[block])


def test_hover_with_hanging_load_has_zero_acceleration():
    p = HUMMINGBIRD
    x = hover_state([0.3, -0.2, 1.5], p)
    xdot = state_derivative(x, p.total_mass_kg * p.gravity_mps2, np.zeros(3), p)
    np.testing.assert_allclose(xdot, np.zeros(19), atol=1e-14)


def test_hover_tension_equals_load_weight():
    p = HUMMINGBIRD
    x = hover_state([0.0, 0.0, 1.0], p)
    tension = cable_tension(x, p.total_mass_kg * p.gravity_mps2, np.zeros(3), p)
    assert tension == pytest.approx(p.load_mass_kg * p.gravity_mps2, rel=1e-14)


@pytest.mark.parametrize("seed", range(20))
def test_state_derivative_matches_newton_euler_without_drag(seed):
    rng = np.random.default_rng(seed)
    p = HUMMINGBIRD.replace(quad_drag_coeff_kgpm=0.0, load_drag_coeff_kgpm=0.0,
                            load_mass_kg=rng.uniform(0.02, 0.4), cable_length_m=rng.uniform(0.2, 2.0))
    x = random_state(rng)
    thrust, moment = rng.uniform(1.0, 12.0), rng.standard_normal(3) * 0.05
    expected, _ = newton_euler_derivative(x, thrust, moment, p)
    assert_close_relative(state_derivative(x, thrust, moment, p), expected, 1e-10)


@pytest.mark.parametrize("seed", range(20))
def test_state_derivative_matches_newton_euler_with_drag_in_wind(seed):
    rng = np.random.default_rng(100 + seed)
    # Drag coefficients far above the preset's, so drag terms are not lost in round-off.
    p = HUMMINGBIRD.replace(quad_drag_coeff_kgpm=rng.uniform(0.01, 0.5), load_drag_coeff_kgpm=rng.uniform(0.01, 0.5))
    x = random_state(rng)
    wind = rng.standard_normal(3) * 4.0
    thrust, moment = rng.uniform(1.0, 12.0), rng.standard_normal(3) * 0.05
    expected, _ = newton_euler_derivative(x, thrust, moment, p, wind)
    assert_close_relative(state_derivative(x, thrust, moment, p, wind), expected, 1e-10)


@pytest.mark.parametrize("seed", range(10))
def test_cable_tension_matches_newton_euler_constraint_force(seed):
    rng = np.random.default_rng(200 + seed)
    p = HUMMINGBIRD.replace(quad_drag_coeff_kgpm=0.2, load_drag_coeff_kgpm=0.1)
    x = random_state(rng)
    wind = rng.standard_normal(3) * 3.0
    thrust, moment = rng.uniform(1.0, 12.0), rng.standard_normal(3) * 0.05
    _, expected = newton_euler_derivative(x, thrust, moment, p, wind)
    assert cable_tension(x, thrust, moment, p, wind) == pytest.approx(expected, rel=1e-10, abs=1e-12)


def test_rotor_lag_states_relax_towards_the_command_and_drive_the_rigid_body():
    rng = np.random.default_rng(7)
    p = HUMMINGBIRD.replace(rotor_lag_s=0.03)
    applied = np.array([6.0, 0.01, -0.02, 0.003])
    x = np.concatenate([random_state(rng), applied])
    thrust_cmd, moment_cmd = 4.0, np.array([0.05, 0.0, -0.01])
    xdot = state_derivative(x, thrust_cmd, moment_cmd, p)
    rigid, _ = newton_euler_derivative(x[:19], applied[0], applied[1:], p)
    assert_close_relative(xdot[:19], rigid, 1e-10)
    np.testing.assert_allclose(xdot[19:], (np.concatenate([[thrust_cmd], moment_cmd]) - applied) / 0.03, rtol=1e-12)


def rk4(x: np.ndarray, thrust: float, moment: np.ndarray, p: PlantParams, dt: float) -> np.ndarray:
    """Classical RK4 on `state_derivative` at fixed thrust and moment (no flight controller)."""
    k1 = state_derivative(x, thrust, moment, p)
    k2 = state_derivative(x + 0.5 * dt * k1, thrust, moment, p)
    k3 = state_derivative(x + 0.5 * dt * k2, thrust, moment, p)
    k4 = state_derivative(x + dt * k3, thrust, moment, p)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def zero_crossing_times(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Times where `y` changes sign, by linear interpolation between samples."""
    i = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def test_small_swing_of_free_vehicle_oscillates_at_two_body_pendulum_frequency():
    p = HUMMINGBIRD.replace(quad_drag_coeff_kgpm=0.0, load_drag_coeff_kgpm=0.0)
    omega_expected = math.sqrt(p.total_mass_kg * p.gravity_mps2 / (p.quad_mass_kg * p.cable_length_m))
    x = hover_state([0.0, 0.0, 1.0], p, swing_rad=(math.radians(2.0), 0.0))
    thrust, moment, dt = p.total_mass_kg * p.gravity_mps2, np.zeros(3), 2e-3
    n = int(6 * 2 * math.pi / omega_expected / dt)
    swing = np.empty(n)
    for k in range(n):
        swing[k] = swing_angles(x[6:9])[0]
        x = rk4(x, thrust, moment, p, dt)
    crossings = zero_crossing_times(np.arange(n) * dt, swing)
    assert len(crossings) >= 10
    period = 2.0 * (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert 2 * math.pi / period == pytest.approx(omega_expected, rel=0.01)


def test_small_swing_frequency_is_not_the_fixed_pivot_pendulum_frequency():
    """Guards the test above: the two frequencies differ by more than its 1% tolerance."""
    p = HUMMINGBIRD
    two_body = math.sqrt(p.total_mass_kg * p.gravity_mps2 / (p.quad_mass_kg * p.cable_length_m))
    fixed_pivot = math.sqrt(p.gravity_mps2 / p.cable_length_m)
    assert two_body / fixed_pivot - 1.0 > 0.03

