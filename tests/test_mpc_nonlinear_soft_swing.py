"""The nonlinear MPC's soft swing bound (real-time iteration, ``swing_constraint = "soft"``):
the penalty is exact, a swing past the bound is planned back instead of refused, and with
the second-order actuator model the flights keep the bound within half a degree."""

import math

import numpy as np
import pytest

from slungload.controllers import MPCController, MPCOptions, make_controller
from slungload.controllers.mpc.nonlinear import initial_state
from slungload.controllers.mpc.preview import PreviewWindow
from slungload.controllers.mpc.rti import RealTimeIterationMPC, slack_columns
from slungload.errors import ConfigError
from slungload.plant import HUMMINGBIRD
from slungload.studies import load_scenario, run_episode
from slungload.trajectories import Figure8

DT = 0.02
BOUND_DEG = 5.0
# The figure eight of the report this bound answers: 0.8 m, 12 s (its y axis needs a
# steady swing of up to 2.6 deg, so a 2 deg bound is active for the whole flight).
FIGURE8 = {"kind": "figure8", "center": [0.0, 0.0, 1.0], "amplitude_m": 0.8, "period_s": 12.0}
STEP = {"kind": "step", "start": [0.0, 0.0, 1.0], "end": [0.5, 0.0, 1.0], "t_step_s": 0.5}


def _backend(swing_constraint, bound_deg=BOUND_DEG):
    # Without an actuator model: the penalty's algebra is the same, and identifying the
    # second-order one costs seconds (the flights below fly it).
    controller = MPCController(HUMMINGBIRD, DT, MPCOptions(
        model="nonlinear", max_swing_deg=bound_deg, swing_constraint=swing_constraint))
    assert isinstance(controller.backend, RealTimeIterationMPC)
    return controller.backend


def _preview():
    window = PreviewWindow(MPCOptions().horizon + 2, DT)
    window.update(0.0, Figure8(center=(0.0, 0.0, 1.0), amplitude_m=0.8, period_s=12.0))
    return window.data.copy()


def _state(backend, swing_deg, swing_rate_degps):
    """Per-axis state: the vehicle at rest a cable length above the figure eight's start, the
    x swing and its rate as given."""
    n_h = backend.problem.horizontal_states
    state = np.zeros(2 * n_h + 2)
    state[2], state[3] = math.radians(swing_deg), math.radians(swing_rate_degps)
    state[2 * n_h] = 1.62
    return state


def _planned_swing_excess(backend):
    """Per horizontal axis, the largest planned ``|q_i| - tan(bound) (-q_z)`` over x_1..x_N (the
    swing rows of `nonlinear.build_problem`; > 0 beyond the bound)."""
    X = backend.plan[backend.problem.x_index[1:]]
    return np.max(np.abs(X[:, 6:8]) - math.tan(backend.max_swing_rad) * (-X[:, 8:9]), axis=0)


def _planned_swing_deg(backend):
    X = backend.plan[backend.problem.x_index[1:]]
    return math.degrees(np.abs(np.arctan2(X[:, 6:8], -X[:, 8:9])).max())


def test_slack_columns_relax_the_four_rows_of_each_stage_by_their_own_axis():
    columns = slack_columns(3)
    assert columns.shape == (12, 2)
    np.testing.assert_array_equal(columns[:4], [[-1, 0], [-1, 0], [0, -1], [0, -1]])
    np.testing.assert_array_equal(columns[4:8], columns[:4])


@pytest.mark.parametrize("swing_deg, rate_degps", [(0.0, 0.0), (4.5, 5.0), (4.9, 3.0)])
def test_where_the_hard_bound_can_be_kept_the_soft_plan_is_the_hard_plan(swing_deg, rate_degps):
    # The figure eight starts at full speed from rest: both plans ride the bound (an active
    # row, a nonzero multiplier), so the penalty's exactness is what is tested.
    hard, soft = _backend("hard"), _backend("soft")
    preview = _preview()
    for _ in range(5):
        _, hard_ok = hard.iterate(initial_state(hard.problem, _state(hard, swing_deg, rate_degps)), preview)
        _, soft_ok = soft.iterate(initial_state(soft.problem, _state(soft, swing_deg, rate_degps)), preview)
        assert hard_ok and soft_ok
    assert np.abs(_planned_swing_excess(hard)).min() < 1e-9      # riding the bound
    np.testing.assert_allclose(soft.plan, hard.plan, rtol=0.0, atol=1e-9)
    assert soft.relaxed_steps == 0


def test_a_swing_heading_past_the_bound_gets_the_plan_that_exceeds_it_least():
    # 4.5 deg, at 40 deg/s: no command within 6 m/s^2 stops it within 5 deg. The hard step
    # is infeasible; the soft one exceeds the bound by the least any plan can: a hard bound
    # at bound + 0.99 of that excess is still infeasible, at 1.01 of it feasible (the same
    # linearisation: the cold start from the same state).
    soft = _backend("soft")
    state = _state(soft, 4.5, 40.0)
    u, ok = soft.solve(state, _preview(), np.zeros(3))
    assert ok and np.isfinite(u).all() and np.abs(u).max() <= soft.max_accel + 1e-9
    assert soft.relaxed_steps == 1
    excess_x, excess_y = _planned_swing_excess(soft)
    assert excess_x > 1e-3 and excess_y <= 1e-9                 # only the x axis is relaxed
    beyond_deg = _planned_swing_deg(soft) - BOUND_DEG
    assert 0.1 < beyond_deg < 2.0                               # measured 0.680 deg
    for factor, feasible in ((0.99, False), (1.01, True)):
        hard = _backend("hard", BOUND_DEG + factor * beyond_deg)
        _, ok = hard.solve(state, _preview(), np.zeros(3))
        assert ok is feasible


def test_a_measured_swing_beyond_the_bound_is_planned_back_not_refused():
    hard, soft = _backend("hard"), _backend("soft")
    state = _state(hard, BOUND_DEG + 0.5, -10.0)
    _, hard_ok = hard.solve(state, _preview(), np.zeros(3))
    u, soft_ok = soft.solve(state, _preview(), np.zeros(3))
    assert not hard_ok and soft_ok and np.isfinite(u).all()
    X = soft.plan[soft.problem.x_index]
    swing_deg = np.degrees(np.arctan2(X[:, 6], -X[:, 8]))
    assert swing_deg[0] > BOUND_DEG and swing_deg[-1] < BOUND_DEG
    assert soft.relaxed_steps == 1


def test_the_soft_bound_is_the_real_time_iteration_s_only():
    assert make_controller("mpc", {"model": "nonlinear", "swing_constraint": "soft"}).backend.soft_swing
    assert not make_controller("mpc", {"model": "nonlinear"}).backend.soft_swing
    with pytest.raises(ConfigError, match=r"\[controller\] swing_constraint 'soft' is supported by model 'linear' and "
                                          r"by nlp_scheme 'rti' only"):
        make_controller("mpc", {"model": "nonlinear", "nlp_scheme": "sqp", "swing_constraint": "soft"})


def _flight(trajectory, bound_deg, swing_constraint, duration_s, settle_s):
    overrides = {"controller.kind": "mpc", "controller.model": "nonlinear", "controller.actuator_model": "second_order",
                 "controller.max_swing_deg": bound_deg, "controller.swing_constraint": swing_constraint,
                 "trajectory": trajectory, "duration_s": duration_s, "settle_s": settle_s}
    if trajectory["kind"] == "step":
        overrides["controller.max_accel_mps2"] = 3.0   # the step of tests/test_mpc_rti.py
    result = run_episode(load_scenario("line", overrides))
    swing_deg = np.degrees(np.abs(np.stack([result.trace["swing_x"], result.trace["swing_y"]])))
    return result.metrics, swing_deg.max()


@pytest.mark.slow
def test_the_hard_bound_gives_way_on_the_reported_flight_and_the_soft_one_holds():
    # Over the first 2 s of the 30 s flight reported (11.7 deg, 384 fallbacks): the hard
    # bound's first infeasible QP comes at 0.6 s, after which the measured swing is beyond
    # it and the LQR fallback flies (measured 8.1 deg within 1 s); soft: 2.0 deg.
    hard, hard_swing_deg = _flight(FIGURE8, 2.0, "hard", 2.0, 1.0)
    soft, soft_swing_deg = _flight(FIGURE8, 2.0, "soft", 2.0, 1.0)
    assert hard["solver_failures"] > 10 and hard_swing_deg > 5.0
    assert soft["solver_failures"] == 0 and soft_swing_deg <= 2.5
    assert soft["swing_relaxed_steps"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("bound_deg", [2.0, 5.0, 10.0])
@pytest.mark.parametrize("trajectory, duration_s", [(FIGURE8, 12.0), (STEP, 5.0)], ids=["figure8", "step_0.5m"])
def test_the_soft_bound_holds_within_half_a_degree_without_a_solver_failure(trajectory, duration_s, bound_deg):
    # Measured max |swing| per axis (30 s figure eight, 5 s step): figure eight 2.01, 4.99,
    # 6.93 deg; step 2.00, 4.98, 8.56 deg. The hard bound: 11.7 deg with 384 failures and
    # 3.18 deg with 27 at 2 deg, as soft at 5 and 10 deg.
    metrics, swing_deg = _flight(trajectory, bound_deg, "soft", duration_s, duration_s - 2.0)
    assert swing_deg <= bound_deg + 0.5
    assert metrics["solver_failures"] == 0 and not metrics["diverged"]


@pytest.mark.slow
@pytest.mark.parametrize("trajectory, duration_s", [(FIGURE8, 12.0), (STEP, 5.0)], ids=["figure8", "step_0.5m"])
def test_where_the_bound_is_inactive_the_soft_bound_tracks_as_the_hard_one(trajectory, duration_s):
    # 10 deg is above either flight's swing (6.9 and 8.6 deg): no step is relaxed, and the
    # rms error after settle is the hard bound's (measured: equal to 1e-15 m).
    (hard, _), (soft, _) = (_flight(trajectory, 10.0, c, duration_s, duration_s - 2.0) for c in ("hard", "soft"))
    assert soft["swing_relaxed_steps"] == 0
    assert soft["rms_error_after_settle_m"] <= 1.1 * hard["rms_error_after_settle_m"]
    assert hard["solver_failures"] == soft["solver_failures"] == 0
