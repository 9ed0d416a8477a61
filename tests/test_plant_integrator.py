"""The inner-loop integrator: compiled stepper against the Python reference, constraint
drift over long aggressive flights, and energy bookkeeping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from slungload.plant import (
    HUMMINGBIRD,
    ControlStepper,
    PlantParams,
    flight_controller,
    hover_state,
    mechanical_energy_J,
    quad_position,
    quad_velocity,
    rk4_step,
    state_derivative,
    swing_angles,
)
from slungload.studies import Circle

INNER_DT = 0.002
N_INNER = 10


def moving_state(p: PlantParams) -> np.ndarray:
    """A swinging, tilted, rotating, moving state (with lag states when `p` has rotor lag)."""
    x = hover_state([0.2, -0.1, 1.0], p, swing_rad=(0.3, -0.2))
    x[3:6] = (0.8, -0.5, 0.3)
    q = x[6:9]
    qd = np.array([0.7, 0.4, -0.2])
    x[9:12] = qd - (qd @ q) * q
    quat = np.array([0.98, 0.1, -0.12, 0.05])
    x[12:16] = quat / np.linalg.norm(quat)
    x[16:19] = (0.5, -0.8, 0.2)
    return x


def python_control_step(x, cmd, p, wind):
    tensions = []
    for _ in range(N_INNER):
        x, tension = rk4_step(x, cmd, p, INNER_DT, wind)
        tensions.append(tension)
    return x, np.array(tensions)


@pytest.mark.parametrize("rotor_lag_s", [0.0, 0.02])
def test_compiled_control_step_matches_python_rk4_to_round_off(rotor_lag_s):
    p = HUMMINGBIRD.replace(rotor_lag_s=rotor_lag_s, quad_drag_coeff_kgpm=0.05)
    stepper = ControlStepper(N_INNER, rotor_lag_s > 0)
    stepper.set_params(p, INNER_DT)
    x_py = x_ca = moving_state(p)
    wind = np.array([3.0, -1.0, 0.5])
    for cmd in ([2.0, -1.5, 1.0], [-4.0, 3.0, -2.0], [0.0, 0.0, 8.0]):
        x_py, tensions_py = python_control_step(x_py, cmd, p, wind)
        x_ca = stepper.step(x_ca, np.array(cmd), wind)
        np.testing.assert_allclose(x_ca, x_py, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(stepper.tension_N, tensions_py, rtol=1e-12, atol=1e-12)


def test_compiled_stepper_uses_new_parameters_after_set_params():
    p_short, p_long = HUMMINGBIRD.replace(cable_length_m=0.3), HUMMINGBIRD.replace(cable_length_m=1.5)
    stepper = ControlStepper(N_INNER, False)
    x0 = hover_state([0.0, 0.0, 1.0], p_short, swing_rad=(0.2, 0.0))
    cmd, wind = np.zeros(3), np.zeros(3)
    stepper.set_params(p_long, INNER_DT)
    x_long = stepper.step(x0, cmd, wind)
    np.testing.assert_allclose(x_long, python_control_step(x0, cmd, p_long, wind)[0], rtol=1e-12, atol=1e-12)
    stepper.set_params(p_short, INNER_DT)
    np.testing.assert_allclose(stepper.step(x0, cmd, wind), python_control_step(x0, cmd, p_short, wind)[0],
                               rtol=1e-12, atol=1e-12)


def test_unwritable_cache_folder_falls_back_to_the_interpreter_with_a_warning(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("SLUNGLOAD_CACHE_DIR", str(blocker / "cache"))
    # 7 inner steps: a size no other test builds, so no earlier compile is reused.
    with pytest.warns(RuntimeWarning, match="cannot write the compiled simulator"):
        stepper = ControlStepper(7, False)
    assert not stepper.compiled
    stepper.set_params(HUMMINGBIRD, INNER_DT)
    x0 = hover_state([0.0, 0.0, 1.0], HUMMINGBIRD, swing_rad=(0.1, 0.0))
    x = stepper.step(x0, np.zeros(3), np.zeros(3))
    expected = x0
    for _ in range(7):
        expected, _ = rk4_step(expected, np.zeros(3), HUMMINGBIRD, INNER_DT)
    np.testing.assert_allclose(x, expected, rtol=1e-12, atol=1e-12)


def aggressive_flight(n_control_steps: int, seed: int):
    """Yield states of a compiled-stepper flight: PD towards a fast circle (1 m radius,
    2.5 s lap, 6.3 m/s^2 centripetal, near the 35 deg tilt limit) plus seeded random
    command kicks of up to 4 m/s^2; swings reach about 70 deg."""
    p = HUMMINGBIRD
    rng = np.random.default_rng(seed)
    stepper = ControlStepper(N_INNER, False)
    stepper.set_params(p, INNER_DT)
    circle = Circle(center=(0.0, 0.0, 1.5), radius_m=1.0, period_s=2.5)
    start = circle.sample(0.0)
    x = hover_state(start.pos, p)
    x[3:6] = start.vel
    wind = np.zeros(3)
    for k in range(n_control_steps):
        ref = circle.sample(k * N_INNER * INNER_DT)
        p_q, v_q = quad_position(x, p.cable_length_m), quad_velocity(x, p.cable_length_m)
        cmd = ref.acc + 6.0 * (ref.pos + [0.0, 0.0, p.cable_length_m] - p_q) + 4.0 * (ref.vel - v_q)
        cmd = np.clip(cmd + rng.uniform(-4.0, 4.0, 3), -15.0, 15.0)
        x = stepper.step(x, cmd, wind)
        yield x


def test_cable_constraint_does_not_drift_over_1e5_inner_steps_of_aggressive_flight():
    worst_norm = worst_dot = worst_quat = max_swing = 0.0
    count = 0
    for x in aggressive_flight(10_000, seed=3):
        q, qd = x[6:9], x[9:12]
        worst_norm = max(worst_norm, abs(np.linalg.norm(q) - 1.0))
        worst_dot = max(worst_dot, abs(q @ qd))
        worst_quat = max(worst_quat, abs(np.linalg.norm(x[12:16]) - 1.0))
        max_swing = max(max_swing, float(np.max(np.abs(swing_angles(q)))))
        count += 1
    assert count * N_INNER == 100_000
    assert math.degrees(max_swing) > 45.0, "the flight was meant to be aggressive"
    assert worst_norm < 1e-9
    assert worst_dot < 1e-9
    assert worst_quat < 1e-9


def test_dynamics_alone_keep_the_cable_constraint_to_rk4_accuracy():
    """Without the projection, the drift of one second of flight stays at RK4 round-off
    (measured 6e-10), so the projection corrects truncation error, not a wrong model."""
    p = HUMMINGBIRD
    rng = np.random.default_rng(0)
    x, dt = moving_state(p), INNER_DT
    worst_norm = worst_dot = 0.0
    for k in range(500):
        if k % N_INNER == 0:
            cmd = rng.uniform(-5.0, 5.0, 3)
        thrust, moment = flight_controller(x, cmd, p)
        k1 = state_derivative(x, thrust, moment, p)
        k2 = state_derivative(x + 0.5 * dt * k1, thrust, moment, p)
        k3 = state_derivative(x + 0.5 * dt * k2, thrust, moment, p)
        k4 = state_derivative(x + dt * k3, thrust, moment, p)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst_norm = max(worst_norm, abs(np.linalg.norm(x[6:9]) - 1.0))
        worst_dot = max(worst_dot, abs(x[6:9] @ x[9:12]))
    assert worst_norm < 1e-8
    assert worst_dot < 1e-8


def flight_power_W(x: np.ndarray, thrust: float, moment: np.ndarray, p: PlantParams) -> float:
    """Power of the thrust on the vehicle (f R e3 . v_Q) plus that of the body moments (M . Omega)."""
    w, xq, yq, zq = x[12:16]
    b3 = Rotation.from_quat([xq, yq, zq, w]).as_matrix()[:, 2]
    return float(thrust * b3 @ quad_velocity(x, p.cable_length_m) + moment @ x[16:19])


def energy_residual(dt: float, duration_s: float = 2.0) -> tuple[float, float]:
    """Fly random bounded commands with `rk4_step`, no wind or drag, and return
    ``(|Delta E - W|, integral of |P| dt)`` in J.

    The work W integrates the power over each inner step with the RK4 weights at the
    RK4 stage states, with thrust and moments held as the flight controller holds them.
    """
    p = HUMMINGBIRD.replace(quad_drag_coeff_kgpm=0.0, load_drag_coeff_kgpm=0.0)
    rng = np.random.default_rng(11)
    x = hover_state([0.0, 0.0, 1.0], p, swing_rad=(0.2, -0.1))
    e0 = mechanical_energy_J(x, p)
    work = gross = 0.0
    steps_per_command = round(0.02 / dt)
    for k in range(round(duration_s / dt)):
        if k % steps_per_command == 0:
            cmd = rng.uniform(-5.0, 5.0, 3)
        thrust, moment = flight_controller(x, cmd, p)
        k1 = state_derivative(x, thrust, moment, p)
        k2 = state_derivative(x + 0.5 * dt * k1, thrust, moment, p)
        k3 = state_derivative(x + 0.5 * dt * k2, thrust, moment, p)
        powers = [flight_power_W(s, thrust, moment, p) for s in (x, x + 0.5 * dt * k1, x + 0.5 * dt * k2, x + dt * k3)]
        step_work = dt / 6.0 * (powers[0] + 2 * powers[1] + 2 * powers[2] + powers[3])
        work += step_work
        gross += dt / 6.0 * (abs(powers[0]) + 2 * abs(powers[1]) + 2 * abs(powers[2]) + abs(powers[3]))
        x, _ = rk4_step(x, cmd, p, dt)
    return abs(mechanical_energy_J(x, p) - e0 - work), gross


def test_energy_change_equals_work_of_thrust_and_moments():
    # Tolerance: RK4's global error at inner_dt_s = 2 ms on this 2 s flight, measured
    # at 6e-10 of the gross work |P| dt (6.3 J); 1e-8 leaves a factor 16 of margin and
    # still catches any force that works but is missing from the balance.
    residual, gross = energy_residual(INNER_DT)
    assert gross > 1.0
    assert residual < 1e-8 * gross


def test_energy_residual_shrinks_at_fourth_order_with_the_step():
    coarse, _ = energy_residual(0.004, duration_s=1.0)
    fine, _ = energy_residual(0.002, duration_s=1.0)
    assert fine < coarse / 8.0


def test_a_control_step_too_large_to_compile_in_reasonable_time_runs_interpreted():
    from slungload.plant.codegen import MAX_COMPILED_INSTRUCTIONS, compile_function
    from slungload.plant.integrator import control_step_function

    large = control_step_function(60, False)
    assert large.n_instructions() > MAX_COMPILED_INSTRUCTIONS
    assert compile_function(large, "simulator", "/nonexistent/cc") is None  # refused before any compiler call
    assert control_step_function(10, False).n_instructions() < MAX_COMPILED_INSTRUCTIONS
