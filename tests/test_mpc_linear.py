"""Linear MPC: agreement with LQR, honest model mismatch, constraints, infeasible starts."""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from slungload.controllers import LQRController, LQROptions, MPCController, MPCOptions, make_controller
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.reference import ReferenceSample
from slungload.studies import Hover, Step, load_scenario, run_episode

INACTIVE = MPCOptions(LQROptions(max_accel_mps2=15.0), max_swing_deg=60.0)


@dataclass(frozen=True)
class Ramp:
    """Constant-velocity load reference: exactly a trajectory of the linear model."""

    start: tuple = (0.2, -0.1, 1.0)
    velocity: tuple = (0.3, -0.2, 0.1)

    def sample(self, t):
        return ReferenceSample(np.add(self.start, np.multiply(self.velocity, t)), np.array(self.velocity, float),
                               np.zeros(3))


def _estimate(t, quad_pos, quad_vel, swing, swing_rate):
    return Estimate(t, np.asarray(quad_pos, float), np.asarray(quad_vel, float), np.zeros(3), np.zeros(3),
                    np.asarray(swing, float), np.asarray(swing_rate, float), np.full((2, 2), np.nan))


def _simulate_linear(controller, reference, seconds):
    """Closed loop on the controller's own linear model; returns swing (K, 2) and commands (K, 3)."""
    h, v = controller.lqr.horizontal.model, controller.lqr.vertical.model
    L = controller.model.cable_length_m
    x = np.zeros((2, 4))
    x[:, 0] = reference.sample(0.0).pos[:2]
    z = np.array([reference.sample(0.0).pos[2] + L, 0.0])
    swings, commands = [], []
    for k in range(round(seconds / 0.02)):
        u = controller.act(k * 0.02, _estimate(k * 0.02, [x[0, 0], x[1, 0], z[0]], [x[0, 1], x[1, 1], z[1]],
                                                x[:, 2], x[:, 3]), reference)
        swings.append(x[:, 2].copy())
        commands.append(u)
        x = x @ h.Ad.T + u[:2, None] * h.Bd[:, 0]
        z = v.Ad @ z + v.Bd[:, 0] * u[2]
    return np.array(swings), np.array(commands)


@pytest.mark.parametrize("reference", [Hover(position=(0.0, 0.0, 1.0)), Ramp()], ids=["hover", "ramp"])
def test_first_action_equals_the_lqr_action_with_constraints_inactive(reference):
    mpc = MPCController(HUMMINGBIRD, 0.02, INACTIVE)
    lqr = LQRController(HUMMINGBIRD, 0.02, INACTIVE.lqr)
    rng = np.random.default_rng(4)
    for _ in range(10):
        t = float(rng.uniform(0.0, 5.0))
        ref = reference.sample(t)
        estimate = _estimate(t, ref.pos + [0, 0, 0.62] + rng.normal(0, 0.1, 3), ref.vel + rng.normal(0, 0.2, 3),
                             rng.normal(0, 0.05, 2), rng.normal(0, 0.2, 2))
        mpc.reset(rng)
        np.testing.assert_allclose(mpc.act(t, estimate, reference), lqr.act(t, estimate, reference), rtol=0, atol=1e-6)
    assert mpc.stats()["solver_failures"] == 0


def test_osqp_plugin_agrees_with_daqp_on_a_constrained_step():
    reference = Step(start=(0.0, 0.0, 1.0), end=(1.0, 0.0, 1.0), t_step_s=0.0)
    config = MPCOptions(LQROptions(max_accel_mps2=3.0), max_swing_deg=5.0)
    estimate = _estimate(0.0, [0.0, 0.0, 1.62], np.zeros(3), np.zeros(2), np.zeros(2))
    daqp = MPCController(HUMMINGBIRD, 0.02, config)
    osqp = MPCController(HUMMINGBIRD, 0.02,
                         MPCOptions(LQROptions(max_accel_mps2=3.0), max_swing_deg=5.0, qp_solver="osqp"))
    np.testing.assert_allclose(osqp.act(0.0, estimate, reference), daqp.act(0.0, estimate, reference), atol=1e-4)
    assert daqp.backend.plan[0].max() == pytest.approx(3.0)   # the bound is active in this plan


def test_changing_only_the_plant_leaves_the_mpc_matrices_unchanged():
    def build(**overrides):
        return load_scenario("line", {"controller.kind": "mpc", **overrides}).build_controller()
    base, mismatched = build(), build(**{"plant.cable_length_m": 0.4, "plant.quad_mass_kg": 0.7})
    retold = build(**{"model.cable_length_m": 0.4})
    for axis in ("xy", "z"):
        for name in ("H", "G_x", "G_r", "Phi", "Gamma"):
            np.testing.assert_array_equal(getattr(getattr(base.backend, axis), name),
                                          getattr(getattr(mismatched.backend, axis), name))
    np.testing.assert_array_equal(base.lqr.horizontal.P, mismatched.lqr.horizontal.P)
    assert not np.allclose(base.backend.xy.H, retold.backend.xy.H)


@pytest.mark.parametrize("max_jerk", [None, 20.0])
def test_bounds_hold_exactly_on_the_linear_model(max_jerk):
    config = MPCOptions(LQROptions(max_accel_mps2=3.0), max_swing_deg=5.0, max_jerk_mps3=max_jerk)
    controller = MPCController(HUMMINGBIRD, 0.02, config)
    swing, commands = _simulate_linear(controller, Step(start=(0.0, 0.0, 1.0), end=(1.0, 0.5, 1.0), t_step_s=0.5), 5.0)
    assert controller.stats()["solver_failures"] == 0
    assert np.abs(swing).max() <= math.radians(5.0) + 1e-6
    assert np.abs(swing).max() >= math.radians(5.0) - 1e-3   # the swing bound was active
    assert np.abs(commands).max() <= 3.0 + 1e-9
    if max_jerk is not None:
        assert np.abs(np.diff(commands, axis=0)).max() <= max_jerk * 0.02 + 1e-9


def test_bounds_on_the_nonlinear_plant_commands_exact_swing_within_4_deg():
    # 0.5 m step, swing bound 5 deg, 3 m/s^2, 20 m/s^3. Measured: max swing 8.4 deg (LQR 11.6
    # deg): the flight controller delivers the commanded acceleration about 0.1 s late, which
    # the 4-state model omits, so a plan that rides the bound overshoots it; those steps are
    # infeasible and fall back to the clipped LQR action (23 steps measured).
    scenario = load_scenario("line", {
        "controller.kind": "mpc", "controller.max_swing_deg": 5.0, "controller.max_accel_mps2": 3.0,
        "controller.max_jerk_mps3": 20.0, "duration_s": 6.0, "settle_s": 4.0,
        "trajectory": {"kind": "step", "start": [0.0, 0.0, 1.0], "end": [0.5, 0.0, 1.0], "t_step_s": 0.5}})
    result = run_episode(scenario)
    lqr = run_episode(scenario.replace(controller_kind="lqr", controller_options={}))
    commands = np.stack([result.trace[f"cmd_{a}"] for a in "xyz"], axis=1)
    swing = np.degrees(np.abs(np.stack([result.trace["swing_x"], result.trace["swing_y"]])))
    assert np.abs(commands).max() <= 3.0 + 1e-9
    assert np.abs(np.diff(commands, axis=0)).max() <= 20.0 * 0.02 + 1e-9
    assert swing.max() <= 5.0 + 4.0
    assert swing.max() < lqr.metrics["max_swing_deg"]
    assert result.metrics["max_error_after_settle_m"] < 0.005


def test_an_infeasible_start_falls_back_and_is_counted():
    scenario = load_scenario("line", {"controller.kind": "mpc", "controller.max_swing_deg": 10.0,
                                      "plant.initial_swing_deg": [25.0, 0.0], "duration_s": 6.0, "settle_s": 4.0})
    result = run_episode(scenario)
    assert result.metrics["solver_failures"] > 0
    assert not result.metrics["diverged"] and result.metrics["steps"] == scenario.steps
    late = result.trace["t"] >= 3.0
    assert np.degrees(np.abs(result.trace["swing_x"][late])).max() <= 10.0


def test_tracks_the_line_on_the_nominal_nonlinear_plant_within_2_mm():
    # Measured 0.56 mm max and 0.35 mm rms after settling, as the LQR (constraints inactive).
    result = run_episode(load_scenario("line", {"controller.kind": "mpc"}))
    assert result.metrics["max_error_after_settle_m"] < 0.002
    assert result.metrics["solver_failures"] == 0
    assert result.metrics["solver_us_median"] > 0


@pytest.mark.parametrize("options, message", [
    ({"horizn": 10}, r"\[controller\] unknown key 'horizn'"),
    ({"model": "quadratic"}, r"\[controller\] model must be one of linear, nonlinear"),
    ({"max_swing_deg": -1.0}, r"\[controller\] max_swing_deg must lie in"),
    ({"max_jerk_mps3": "fast"}, r"\[controller\] max_jerk_mps3 must be a finite number, got 'fast'"),
])
def test_bad_options_are_config_errors_naming_the_controller_table(options, message):
    with pytest.raises(ConfigError, match=message):
        make_controller("mpc", options)
