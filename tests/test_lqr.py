"""LQR: gains from the DARE, stability, tracking on the nonlinear plant, honest model mismatch."""

import numpy as np
import pytest
import scipy.linalg

from slungload.controllers import LQRController, LQROptions, make_controller
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.studies import Hover, load_scenario, run_episode


def _dare_gain(Ad, Bd, Q, R):
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad), P


@pytest.mark.parametrize("axis", ["horizontal", "vertical"])
def test_gain_equals_the_one_from_scipy_dare(axis):
    lqr = getattr(LQRController(HUMMINGBIRD, 0.02), axis)
    K, P = _dare_gain(lqr.model.Ad, lqr.model.Bd, lqr.Q, lqr.R)
    np.testing.assert_allclose(lqr.K, K, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(lqr.P, P, rtol=1e-8, atol=1e-10)


def test_horizontal_cost_weighs_load_position_through_c_load():
    weights = LQROptions(q_load=50.0, q_swing=0.0, q_swing_rate=0.0)
    lqr = LQRController(HUMMINGBIRD, 0.02, weights).horizontal
    L = HUMMINGBIRD.cable_length_m
    x = np.array([0.3, 0.0, -0.3 / L, 0.0])   # vehicle offset cancelled by swing: load on target
    assert x @ lqr.Q @ x == pytest.approx(0.0, abs=1e-12)
    assert np.array([1.0, 0, 0, 0]) @ lqr.Q @ np.array([1.0, 0, 0, 0]) == pytest.approx(50.0)


@pytest.mark.parametrize("axis", ["horizontal", "vertical"])
def test_closed_loop_is_stable_on_the_linear_model(axis):
    lqr = getattr(LQRController(HUMMINGBIRD, 0.02), axis)
    closed = lqr.model.Ad - lqr.model.Bd @ lqr.K
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 0.97
    x = np.ones(closed.shape[0]) * 0.2
    for _ in range(500):   # 10 s
        x = closed @ x
    assert np.linalg.norm(x) < 1e-6


def test_tracks_the_line_on_the_nominal_nonlinear_plant_within_2_mm():
    # Measured 0.54 mm max and 0.33 mm rms after settling (PD: 9.2 mm and 6.2 mm).
    result = run_episode(load_scenario("line", {"controller.kind": "lqr"}))
    assert not result.metrics["diverged"]
    assert result.metrics["max_error_after_settle_m"] < 0.002
    assert result.metrics["rms_error_after_settle_m"] < 0.001
    assert result.metrics["controller"] == "lqr"


def test_changing_only_the_plant_leaves_the_gains_unchanged():
    base = load_scenario("line", {"controller.kind": "lqr"})
    mismatched = load_scenario("line", {"controller.kind": "lqr", "plant.cable_length_m": 0.4,
                                        "plant.load_mass_kg": 0.1})
    retold = load_scenario("line", {"controller.kind": "lqr", "model.cable_length_m": 0.4})
    a, b, c = (s.build_controller() for s in (base, mismatched, retold))
    for axis in ("horizontal", "vertical"):
        for name in ("K", "P", "Q", "R"):
            np.testing.assert_array_equal(getattr(getattr(a, axis), name), getattr(getattr(b, axis), name))
        np.testing.assert_array_equal(getattr(a, axis).model.Ad, getattr(b, axis).model.Ad)
    assert not np.allclose(a.horizontal.K, c.horizontal.K)


def test_holds_the_command_within_its_bound():
    controller = LQRController(HUMMINGBIRD, 0.02, LQROptions(max_accel_mps2=1.0))
    far = Estimate(0.0, np.array([5.0, -5.0, 3.0]), np.zeros(3), np.array([5.0, -5.0, 2.38]), np.zeros(3),
                   np.zeros(2), np.zeros(2), np.full((2, 2), np.nan))
    cmd = controller.act(0.0, far, Hover(position=(0.0, 0.0, 1.0)))
    np.testing.assert_allclose(np.abs(cmd), 1.0)


def test_unknown_option_is_a_config_error_naming_the_controller_table():
    with pytest.raises(ConfigError, match=r"\[controller\] unknown key 'q_lod'"):
        make_controller("lqr", {"q_lod": 1.0})
    with pytest.raises(ConfigError, match=r"\[controller\] r_accel must be positive"):
        make_controller("lqr", {"r_accel": 0.0})
