"""The per-axis linear model (docs/conventions.md, "The per-axis linear model"): exact ZOH
matrices, and agreement with the nonlinear plant under the PD baseline for small steps."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal

from slungload.controllers import PDController
from slungload.estimation import PassThroughEstimator
from slungload.plant import HUMMINGBIRD, Plant, horizontal_axis_model, vertical_axis_model, zero_order_hold
from slungload.studies import Step

DT = 0.02


def test_horizontal_model_is_the_cart_pendulum_of_design_section_4():
    m = horizontal_axis_model(HUMMINGBIRD, DT)
    g, length = HUMMINGBIRD.gravity_mps2, HUMMINGBIRD.cable_length_m
    # x_Q_ddot = a; L swing_ddot = -g swing - a; x_L = x_Q + L swing.
    np.testing.assert_array_equal(m.A[1], [0, 0, 0, 0])
    np.testing.assert_allclose(m.A[3], [0, 0, -g / length, 0])
    np.testing.assert_allclose(m.B[:, 0], [0, 1, 0, -1 / length])
    np.testing.assert_allclose(m.C_load, [[1, 0, length, 0]])


@pytest.mark.parametrize("dt_s", [0.002, 0.02, 0.1])
def test_horizontal_zoh_equals_scipy_cont2discrete(dt_s):
    m = horizontal_axis_model(HUMMINGBIRD, dt_s)
    Ad, Bd, *_ = scipy.signal.cont2discrete((m.A, m.B, np.eye(4), np.zeros((4, 1))), dt_s, method="zoh")
    np.testing.assert_allclose(m.Ad, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(m.Bd, Bd, rtol=1e-12, atol=1e-14)


def test_horizontal_zoh_equals_python_control_c2d():
    m = horizontal_axis_model(HUMMINGBIRD.replace(cable_length_m=0.4), DT)
    sysd = control.c2d(control.ss(m.A, m.B, np.eye(4), np.zeros((4, 1))), DT, method="zoh")
    np.testing.assert_allclose(m.Ad, sysd.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(m.Bd, sysd.B, rtol=1e-12, atol=1e-14)


def test_horizontal_zoh_is_not_euler():
    m = horizontal_axis_model(HUMMINGBIRD, DT)
    assert not np.allclose(m.Ad, np.eye(4) + DT * m.A, rtol=0, atol=1e-6)


def test_vertical_zoh_is_the_exact_double_integrator():
    m = vertical_axis_model(HUMMINGBIRD, DT)
    np.testing.assert_allclose(m.Ad, [[1.0, DT], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(m.Bd, [[DT * DT / 2.0], [DT]], atol=1e-15)


def test_zero_order_hold_reproduces_a_held_input_response():
    # A damped oscillator with a held input: compare against direct integration.
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([[0.0], [2.0]])
    Ad, Bd = zero_order_hold(A, B, 0.3)
    x0, u = np.array([0.5, -0.2]), 0.7
    t = np.linspace(0.0, 0.3, 3001)
    _, _, states = scipy.signal.lsim((A, B, np.eye(2), np.zeros((2, 1))), np.full(t.size, u), t, X0=x0)
    np.testing.assert_allclose(Ad @ x0 + Bd[:, 0] * u, states[-1], atol=1e-6)


def test_non_positive_dt_is_refused():
    with pytest.raises(ValueError, match="dt_s must be positive"):
        horizontal_axis_model(HUMMINGBIRD, 0.0)


# -- linear model vs nonlinear closed loop --------------------------------------------------
STEP_M = 0.05
N_STEPS = 100  # 2 s at 50 Hz


def nonlinear_step_response(step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Load x (m) and swing_x (rad) of the nonlinear plant under PD for a step of the load reference."""
    reference = Step(start=(0.0, 0.0, 1.0), end=(step_m, 0.0, 1.0), t_step_s=0.0)
    plant = Plant(HUMMINGBIRD, control_dt_s=DT, initial_load_position_m=(0.0, 0.0, 1.0))
    estimator, controller = PassThroughEstimator(), PDController(HUMMINGBIRD, 0.02)
    observation = plant.reset(np.random.default_rng(0))
    estimator.reset(np.random.default_rng(0))
    controller.reset(np.random.default_rng(0))
    command, load_x, swing_x = np.zeros(3), [], []
    for _ in range(N_STEPS):
        command = controller.act(plant.t, estimator.update(observation, command), reference)
        load_x.append(plant.load_position_m[0])
        swing_x.append(plant.swing_rad[0])
        observation = plant.step(command)
    return np.array(load_x), np.array(swing_x)


def linear_step_response(step_m: float, cable_length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The same PD loop closed around the discrete linear x-axis model."""
    model = horizontal_axis_model(HUMMINGBIRD.replace(cable_length_m=cable_length_m), DT)
    gains = PDController(HUMMINGBIRD, 0.02).options
    s = np.zeros(4)
    load_x, swing_x = [], []
    for _ in range(N_STEPS):
        command = gains.kp_xy * (step_m - s[0]) - gains.kd_xy * s[1]
        load_x.append(float(model.C_load[0] @ s))
        swing_x.append(s[2])
        s = model.Ad @ s + model.Bd[:, 0] * command
    return np.array(load_x), np.array(swing_x)


@pytest.fixture(scope="module")
def nonlinear_response():
    return nonlinear_step_response(STEP_M)


# Tolerances: the linear model neglects the attitude loop (30 rad/s, damping 0.9: the
# acceleration lags the command by about 2 zeta / omega = 0.06 s) and the load's pull on the
# vehicle (m_L / m_Q = 0.09; the coupled pendulum runs at sqrt((m_Q + m_L) g / (m_Q L)), 4.4 %
# above sqrt(g / L)). Measured: the load path differs by 2.4 % of the step, the swing by 10 %
# of its peak. Bounds with about 2x margin: 5 % of the step for the load, 20 % of the peak for
# the swing. A model with a 20 % wrong cable length (0.5 m) misses them (16 % and 57 %).
LOAD_TOLERANCE = 0.05
SWING_TOLERANCE = 0.20


def test_linear_model_predicts_the_load_path_of_the_nonlinear_closed_loop(nonlinear_response):
    load_nl, _ = nonlinear_response
    load_lin, _ = linear_step_response(STEP_M, HUMMINGBIRD.cable_length_m)
    assert np.max(np.abs(load_nl - load_lin)) < LOAD_TOLERANCE * STEP_M


def test_linear_model_predicts_the_swing_of_the_nonlinear_closed_loop(nonlinear_response):
    _, swing_nl = nonlinear_response
    _, swing_lin = linear_step_response(STEP_M, HUMMINGBIRD.cable_length_m)
    assert np.max(np.abs(swing_lin)) > np.radians(1.0)  # the step excites a visible swing
    assert np.max(np.abs(swing_nl - swing_lin)) < SWING_TOLERANCE * np.max(np.abs(swing_lin))


def test_comparison_detects_a_wrong_cable_length(nonlinear_response):
    load_nl, swing_nl = nonlinear_response
    load_lin, swing_lin = linear_step_response(STEP_M, 0.5)
    assert np.max(np.abs(load_nl - load_lin)) > LOAD_TOLERANCE * STEP_M
    assert np.max(np.abs(swing_nl - swing_lin)) > SWING_TOLERANCE * np.max(np.abs(swing_lin))


def test_small_step_response_scales_linearly():
    load_small, swing_small = nonlinear_step_response(STEP_M / 5)
    load_big, swing_big = nonlinear_step_response(STEP_M)
    np.testing.assert_allclose(5 * load_small, load_big, atol=1e-3 * STEP_M)
    np.testing.assert_allclose(5 * swing_small, swing_big, atol=1e-3 * np.max(np.abs(swing_big)))
