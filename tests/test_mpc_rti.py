"""Nonlinear MPC by real-time iteration: one iteration is one SQP step, iterations converge
to the NLP's solution, it tracks as the converged SQP does, and it runs without a compiler."""

import math

import casadi as ca
import numpy as np
import pytest

from slungload.controllers import MPCController, MPCOptions, make_controller
from slungload.controllers.mpc.nonlinear import NonlinearMPC, initial_state, shifted
from slungload.controllers.mpc.preview import PreviewWindow
from slungload.controllers.mpc.rti import RealTimeIterationMPC
from slungload.errors import ConfigError
from slungload.plant import HUMMINGBIRD
from slungload.studies import load_scenario, run_episode
from slungload.trajectories import Figure8

DT = 0.02


def _backends(**options):
    """An SQP and an RTI backend of the same MPC (the controller builds their predictions)."""
    sqp = MPCController(HUMMINGBIRD, DT, MPCOptions(model="nonlinear", nlp_scheme="sqp", **options))
    rti = MPCController(HUMMINGBIRD, DT, MPCOptions(model="nonlinear", nlp_scheme="rti", **options))
    assert isinstance(sqp.backend, NonlinearMPC) and isinstance(rti.backend, RealTimeIterationMPC)
    return sqp.backend, rti.backend


def _preview(t):
    window = PreviewWindow(MPCOptions().horizon + 2, DT)
    window.update(t, Figure8(center=(0.0, 0.0, 1.0), amplitude_m=1.0, period_s=6.0))
    return window.data.copy()


def _state(rng):
    """Per-axis state (x: position, velocity, swing, swing rate; y likewise; z, z rate) near the
    figure eight's start (the vehicle a cable length above the load), off the reference."""
    return np.array([0.02, 0.3, 0.05, -0.2, -0.03, 0.1, -0.04, 0.3, 1.62, 0.0]) + rng.normal(0.0, 0.01, 10)


def _gauss_newton_step(problem, w_bar, x0, preview):
    """One SQP step from `w_bar` with the cost's Hessian, by the uncondensed sparse QP (qrqp)."""
    terms = ca.Function("terms", [problem.w, problem.p], [
        ca.gradient(problem.cost, problem.w), ca.hessian(problem.cost, problem.w)[0], problem.g,
        ca.jacobian(problem.g, problem.w)])
    gradient, hessian, g, jacobian = terms(w_bar, preview.ravel())
    qp = ca.conic("reference", "qrqp", {"h": hessian.sparsity(), "a": jacobian.sparsity()},
                  {"print_iter": False, "print_header": False, "print_info": False})
    lbx, ubx = np.full(w_bar.size, -np.inf), np.full(w_bar.size, np.inf)
    lbx[problem.u_index] = -problem.max_accel_mps2 - w_bar[problem.u_index]
    ubx[problem.u_index] = problem.max_accel_mps2 - w_bar[problem.u_index]
    lbx[problem.x_index[0]] = ubx[problem.x_index[0]] = x0 - w_bar[problem.x_index[0]]
    g = np.asarray(g).ravel()
    step = qp(h=hessian, g=gradient, a=jacobian, lba=problem.lbg - g, uba=problem.ubg - g, lbx=lbx, ubx=ubx)
    return w_bar + np.asarray(step["x"]).ravel()


def test_one_iteration_from_a_shifted_converged_solution_is_the_uncondensed_sqp_step():
    sqp, rti = _backends()
    rng = np.random.default_rng(3)
    state = _state(rng)
    _, ok = sqp.solve(state, _preview(0.0), np.zeros(3))
    assert ok
    converged = sqp.plan.copy()
    # One step later: the plant went elsewhere than planned, the reference moved on.
    state_next = _state(rng)
    preview_next = _preview(DT)
    rti.set_plan(converged)
    u, ok = rti.solve(state_next, preview_next, np.zeros(3))
    assert ok
    x0 = initial_state(rti.problem, state_next)
    expected = _gauss_newton_step(rti.problem, shifted(rti.problem, converged), x0, preview_next)
    assert np.abs(expected - converged[:expected.size]).max() > 1e-2   # a real step, not a fixed point
    np.testing.assert_allclose(rti.plan, expected, atol=1e-8)
    np.testing.assert_allclose(u, expected[rti.problem.u_index[0]], atol=1e-8)


def test_a_converged_solution_is_a_fixed_point_of_the_iteration():
    sqp, rti = _backends()
    state, preview = _state(np.random.default_rng(4)), _preview(0.0)
    u_sqp, ok = sqp.solve(state, preview, np.zeros(3))
    assert ok
    u, ok = rti.iterate(initial_state(rti.problem, state), preview, w_bar=sqp.plan.copy())
    assert ok
    np.testing.assert_allclose(rti.plan, sqp.plan, atol=1e-6)
    np.testing.assert_allclose(u, u_sqp, atol=1e-6)


def test_iterations_on_a_fixed_problem_converge_to_the_converged_sqp_solution():
    sqp, rti = _backends()
    state, preview = _state(np.random.default_rng(5)), _preview(0.0)
    u_sqp, ok = sqp.solve(state, preview, np.zeros(3))
    assert ok
    x0 = initial_state(rti.problem, state)
    gaps = []
    for _ in range(20):
        u, ok = rti.iterate(x0, preview)
        assert ok
        gaps.append(np.abs(rti.plan - sqp.plan).max())
    assert gaps[0] > 1e-3                 # the first iteration from the cold start is not there yet
    assert gaps[-1] < 1e-6                # the SQP's own tolerance
    assert gaps[3] < 0.1 * gaps[0]        # contracting (Gauss-Newton: linearly, about 0.37 a step here)
    np.testing.assert_allclose(u, u_sqp, atol=1e-6)


FIGURE8 = {"kind": "figure8", "center": [0.0, 0.0, 1.0], "amplitude_m": 1.0, "period_s": 10.0}
# The 0.5 m step of tests/test_mpc_nonlinear.py, flown until it has settled.
STEP = {"controller.max_swing_deg": 5.0, "controller.max_accel_mps2": 3.0, "duration_s": 5.0, "settle_s": 3.0,
        "trajectory": {"kind": "step", "start": [0.0, 0.0, 1.0], "end": [0.5, 0.0, 1.0], "t_step_s": 0.5}}


def _flight(scheme, overrides):
    scenario = load_scenario("line", {"controller.kind": "mpc", "controller.model": "nonlinear",
                                      "controller.nlp_scheme": scheme, **overrides})
    result = run_episode(scenario)
    swing_deg = np.degrees(np.maximum(np.abs(result.trace["swing_x"]), np.abs(result.trace["swing_y"])))
    bound = overrides.get("controller.max_swing_deg", MPCOptions().max_swing_deg)
    return result.metrics, max(0.0, swing_deg.max() - bound), int((swing_deg > bound).sum())


@pytest.mark.slow
def test_tracks_the_figure_eight_within_10_percent_of_the_converged_sqp():
    # Measured: rms after settle 2.312 mm (RTI) against 2.311 mm (SQP); the swing stays
    # within its 15 deg bound on both (12.2 deg per axis at most).
    overrides = {"trajectory": FIGURE8, "duration_s": 8.0, "settle_s": 3.0}
    (sqp, sqp_beyond_deg, sqp_steps), (rti, rti_beyond_deg, rti_steps) = (_flight(s, overrides) for s in ("sqp", "rti"))
    assert rti["rms_error_after_settle_m"] <= 1.1 * sqp["rms_error_after_settle_m"]
    assert rti_beyond_deg <= sqp_beyond_deg and rti_steps <= sqp_steps
    assert rti["solver_failures"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("end", [[0.5, 0.0, 1.0], [0.0, 0.5, 1.0]], ids=["along_x", "along_y"])
def test_tracks_the_step_within_10_percent_of_the_converged_sqp_and_overshoots_the_swing_bound_by_under_3_deg(end):
    # Measured, the same on an Intel Xeon and an AMD EPYC and along x and y: RTI rms after
    # settle 1.19 mm, swing at most 7.72 deg on 12 steps (bound 5 deg; the flight
    # controller's unmodelled lag carries the load past it, and the fallback flies those
    # steps). The converged SQP's flight depends on which steps its solver fails on, and
    # that on round-off: along x 1.33 mm, 6.36 deg on 9 steps (22 failures) on the AMD
    # EPYC, 1.85 mm, 7.82 deg on 13 on the Intel Xeon; along y 1.85 mm, 7.80 deg on 13 (31
    # failures); one ULP more or less in the measured swing's tangent gives 6.49 deg and 23
    # failures, and leaves the RTI's flight as it was. So the RTI's swing is not specified
    # against the SQP's: on the steps of 0.3, 0.4 and 0.6 m along x its peak is the higher
    # one (6.31 / 6.98 / 8.36 deg against 6.06 / 5.56 / 7.78), on 0.7 m the lower.
    step = {**STEP, "trajectory": {**STEP["trajectory"], "end": end}}
    (sqp, _, _), (rti, rti_beyond_deg, _) = (_flight(s, step) for s in ("sqp", "rti"))
    assert rti["rms_error_after_settle_m"] <= 1.1 * sqp["rms_error_after_settle_m"]
    assert 0.0 < rti_beyond_deg < 3.0
    assert not rti["diverged"]


def test_without_a_c_compiler_the_preparation_runs_in_the_interpreter_with_a_warning(tmp_path, monkeypatch):
    compiled = MPCController(HUMMINGBIRD, DT, MPCOptions(model="nonlinear", nlp_scheme="rti")).backend
    monkeypatch.setenv("CC", str(tmp_path / "no_such_compiler"))
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.warns(RuntimeWarning, match="no C compiler found"):
        interpreted = MPCController(HUMMINGBIRD, DT, MPCOptions(model="nonlinear", nlp_scheme="rti")).backend
    assert compiled.compiled and not interpreted.compiled
    state, preview = _state(np.random.default_rng(6)), _preview(0.0)
    for _ in range(3):
        u_compiled, _ = compiled.solve(state, preview, np.zeros(3))
        u_interpreted, ok = interpreted.solve(state, preview, np.zeros(3))
        assert ok
        np.testing.assert_allclose(u_interpreted, u_compiled, rtol=1e-10, atol=1e-12)


def test_compilation_turned_off_runs_the_interpreter_without_a_warning(monkeypatch, recwarn):
    monkeypatch.setenv("SLUNGLOAD_COMPILE", "0")
    backend = MPCController(HUMMINGBIRD, DT, MPCOptions(model="nonlinear", nlp_scheme="rti")).backend
    assert not backend.compiled
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_the_scenario_controller_table_selects_the_scheme():
    for scheme, backend in (("sqp", NonlinearMPC), ("rti", RealTimeIterationMPC)):
        scenario = load_scenario("line", {"controller.kind": "mpc", "controller.model": "nonlinear",
                                          "controller.nlp_scheme": scheme})
        assert isinstance(scenario.build_controller().backend, backend)


def test_real_time_iteration_is_the_default_scheme():
    assert isinstance(make_controller("mpc", {"model": "nonlinear"}).backend, RealTimeIterationMPC)


def test_an_unknown_scheme_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match=r"\[controller\] nlp_scheme must be one of sqp, rti, got 'newton'"):
        make_controller("mpc", {"model": "nonlinear", "nlp_scheme": "newton"})


def test_an_infeasible_start_fails_and_drops_the_iterate():
    _, rti = _backends(max_swing_deg=10.0)
    state, preview = _state(np.random.default_rng(7)), _preview(0.0)
    rti.solve(state, preview, np.zeros(3))
    assert rti.plan is not None
    state[2] = math.radians(12.0)
    u, ok = rti.solve(state, preview, np.zeros(3))
    assert not ok and rti.plan is None
    np.testing.assert_array_equal(u, np.zeros(3))
