"""The ``feedforward`` option of the LQR, LQI and MPC: ``"flat"`` makes the load reference an
exact trajectory of the design model (slungload/controllers/feedforward.py), and that is
what the figure eight's error was made of."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources

import numpy as np
import pytest

from slungload.controllers import CONTROLLERS, ControllerContext
from slungload.controllers.feedforward import cable_height_offset, horizontal_input_offset
from slungload.controllers.lqr import horizontal_reference, reference_derivatives
from slungload.errors import ConfigError
from slungload.plant import HUMMINGBIRD
from slungload.plant.linear_model import horizontal_axis_model
from slungload.studies import run_episode, scenario_from_dict
from slungload.testing import check_controller
from slungload.trajectories import Figure8

FIGURE8 = Figure8(center=(0.0, 0.0, 1.0), amplitude_m=2.0, period_s=9.0)
L_M, G = HUMMINGBIRD.cable_length_m, HUMMINGBIRD.gravity_mps2


def _derivatives(t, dt=1e-3):
    """Acceleration, jerk and snap (3,) of the figure eight at `t` by central differences."""
    acc = [FIGURE8.sample(t + k * dt).acc for k in (-2, -1, 0, 1, 2)]
    jerk = (acc[3] - acc[1]) / (2 * dt)
    snap = (acc[3] - 2 * acc[2] + acc[1]) / dt ** 2
    return acc[2], jerk, snap


def test_the_cable_height_and_its_derivatives_are_those_of_the_steady_cable():
    dt = 1e-3
    for t in (0.7, 2.9, 5.3):
        heights = []
        for k in (-1, 0, 1):
            acc = FIGURE8.sample(t + k * dt).acc
            heights.append(L_M / np.sqrt(1 + (acc[0] ** 2 + acc[1] ** 2) / G ** 2) - L_M)
        acc, jerk, snap = _derivatives(t)
        offset, rate, accel = cable_height_offset((acc[0], acc[1]), (jerk[0], jerk[1]), (snap[0], snap[1]), L_M, G)
        assert offset == pytest.approx(heights[1], rel=1e-9)
        assert rate == pytest.approx((heights[2] - heights[0]) / (2 * dt), rel=1e-4, abs=1e-7)
        assert accel == pytest.approx((heights[2] - 2 * heights[1] + heights[0]) / dt ** 2, rel=1e-3, abs=1e-6)


def test_with_the_flat_input_the_reference_is_a_trajectory_of_the_design_model():
    """Drive the horizontal linear model (fine steps) by each reference input from the
    reference state: the flat input keeps it there, the acceleration alone does not."""
    dt, steps = 1e-3, 4000
    model = horizontal_axis_model(HUMMINGBIRD, dt)

    def reference_state(t):
        sample = FIGURE8.sample(t)
        _, jerk, _ = _derivatives(t)
        return np.array(horizontal_reference(sample.pos[1], sample.vel[1], sample.acc[1], jerk[1], L_M, G))

    drift = {}
    for flat in (False, True):
        x = reference_state(0.0)
        for k in range(steps):
            t = (k + 0.5) * dt  # the input held over the step, taken at its middle
            acc, _, snap = _derivatives(t)
            u = acc[1] + (horizontal_input_offset(snap[1], L_M, G) if flat else 0.0)
            x = model.Ad @ x + model.Bd[:, 0] * u
        load = model.C_load @ x
        drift[flat] = abs(load[0] - FIGURE8.sample(steps * dt).pos[1])
    assert drift[True] < 1e-4
    assert drift[False] > 100 * drift[True]


def test_the_default_feedforward_takes_no_snap():
    now, jerk, snap = reference_derivatives(FIGURE8, 1.0, 0.02, "acceleration")
    assert snap is None
    flat_now, flat_jerk, snap = reference_derivatives(FIGURE8, 1.0, 0.02, "flat")
    assert np.array_equal(flat_now.pos, now.pos) and np.array_equal(flat_jerk, jerk)
    assert np.allclose(snap, _derivatives(1.02)[2], rtol=0.02, atol=0.02)


@pytest.mark.parametrize("kind", ["lqr", "lqi", "mpc"])
def test_flat_kinds_pass_the_controller_checks(kind):
    factory = CONTROLLERS.factory(kind)
    options = factory.options_from_table({"feedforward": "flat"})
    check_controller(lambda: factory.build(options, ControllerContext(HUMMINGBIRD, 0.02)))


@pytest.mark.parametrize("table, message", [
    ({"kind": "lqr", "feedforward": "jerk"}, "feedforward"),
    ({"kind": "mpc", "feedforward": "flat", "model": "nonlinear"}, "feedforward 'flat'"),
    ({"kind": "mpc", "feedforward": "flat", "actuator_model": "second_order"}, "feedforward 'flat'"),
])
def test_unsupported_feedforwards_are_one_line_config_errors(table, message):
    data = {"name": "x", "duration_s": 1.0, "controller": table,
            "trajectory": {"kind": "hover", "position": [0.0, 0.0, 1.0]}}
    with pytest.raises(ConfigError, match=message) as error:
        scenario_from_dict(data)
    assert "\n" not in str(error.value)


def _headline_figure_eight(kind, feedforward, cable_m, seed):
    """The headline's figure eight with the true cable `cable_m`, the controller told it."""
    headline = tomllib.loads((resources.files("slungload.studies") / "catalog" / "headline.toml").read_text())
    data = copy.deepcopy(headline["base"])
    data["trajectory"] = copy.deepcopy(headline["sweep"][0]["values"][1])
    data["plant"] = dict(data["plant"], cable_length_m=cable_m)
    data["model"] = dict(data["model"], cable_length_m=cable_m)
    data["estimator"] = {"kind": "ekf"}
    data["controller"] = {"kind": kind, "feedforward": feedforward}
    data["seed"] = seed
    return run_episode(scenario_from_dict(data), seed=seed).metrics["rms_error_after_settle_m"]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["lqr", "mpc"])
def test_on_the_figure_eight_the_flat_feedforward_removes_most_of_the_error(kind):
    """A held-out cell (seed 100, 0.8 m cable, the model told the truth): the error the
    default leaves is the pendulum's inertia and the cable's height, not the feedback."""
    flat = _headline_figure_eight(kind, "flat", 0.8, seed=100)
    default = _headline_figure_eight(kind, "acceleration", 0.8, seed=100)
    assert flat < 0.5 * default
