"""python-control forms of controllers, estimators and the linear plant (`slungload.interop`):
closed-loop poles against `control.dlqr`, responses against slungload's own loops."""

import re
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.optimize

from slungload import interop
from slungload.controllers import Controller, ControllerContext, make_controller
from slungload.controllers.lqi import augmented_model
from slungload.estimation import EstimatorContext, make_estimator
from slungload.plant import (
    HUMMINGBIRD,
    LINEAR_STATES,
    Observation,
    SensorNoise,
    linear_outputs,
    linear_plant,
    linear_plant_statespace,
    simulate_linear,
)
from slungload.trajectories import Circle, Hover

DT = 0.02
CONTEXT = ControllerContext(HUMMINGBIRD, DT)


def closed_loop(controller, statespace=False):
    """The linear plant and `controller`'s system, connected by signal name; inputs the
    reference. The plant is `linear_plant_statespace` (a `control.StateSpace` without
    ``load_z``, which lqr does not read) or `linear_plant_iosystem` (all 16 signals)."""
    if statespace:
        plant, ignore = linear_plant_statespace(HUMMINGBIRD, DT), ["load_z"]
    else:
        plant, ignore = interop.linear_plant_iosystem(HUMMINGBIRD, DT), None
    names = interop.reference_signal_names(controller.reference_preview_steps)
    outputs = [name for name in interop.ESTIMATE_SIGNALS if name in plant.output_labels] + list(interop.COMMAND_SIGNALS)
    return control.interconnect([plant, interop.as_iosystem(controller)], inplist=list(names), outlist=outputs,
                                ignore_inputs=ignore), names


def hover_equilibrium(n_states):
    """Load at rest at the origin (the vehicle ``L`` above it), integrals empty."""
    x = np.zeros(n_states)
    x[LINEAR_STATES.index("quad_z")] = HUMMINGBIRD.cable_length_m
    return x


def max_pole_error(poles, expected):
    """Largest distance between the two pole sets, paired one to one at least total distance."""
    cost = np.abs(np.asarray(poles)[:, None] - np.asarray(expected)[None, :])
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    assert len(rows) == len(poles) == len(expected)
    return cost[rows, cols].max()


def test_lqr_on_the_linear_statespace_has_the_closed_loop_poles_dlqr_reports():
    lqr = make_controller("lqr", {}, CONTEXT)
    loop, names = closed_loop(lqr, statespace=True)
    poles = control.linearize(loop, hover_equilibrium(loop.nstates), np.zeros(len(names))).poles()
    expected = []
    for axis in (lqr.horizontal, lqr.horizontal, lqr.vertical):  # x and y share the horizontal design
        expected.extend(control.dlqr(axis.model.Ad, axis.model.Bd, axis.Q, axis.R)[2])
    assert loop.nstates == 10
    assert max_pole_error(poles, expected) < 1e-9


def test_lqi_on_the_linear_plant_has_the_poles_of_its_augmented_designs():
    lqi = make_controller("lqi", {}, CONTEXT)
    loop, names = closed_loop(lqi)
    poles = control.linearize(loop, hover_equilibrium(loop.nstates), np.zeros(len(names))).poles()
    expected = []
    gains = lqi.gains
    for axis, k_state, k_int in ((lqi.horizontal, gains["k_xy"], gains["k_int"][0]),
                                 (lqi.horizontal, gains["k_xy"], gains["k_int"][1]),
                                 (lqi.vertical, gains["k_z"], gains["k_int"][2])):
        A, B = augmented_model(axis)
        expected.extend(np.linalg.eigvals(A - B @ np.append(k_state, k_int)[None, :]))
    assert loop.nstates == 13
    assert max_pole_error(poles, expected) < 1e-9


@pytest.fixture(scope="module", params=[True, False], ids=["statespace", "iosystem"])
def lqr_responses(request):
    """LQR along a circle from a displaced, swinging start: python-control's response of the
    interconnected system and slungload's `simulate_linear` with the controller's own `act`."""
    reference = Circle(center=(0.0, 0.0, 1.0), radius_m=0.5, period_s=8.0)
    lqr = make_controller("lqr", {}, CONTEXT)
    steps = 500
    times = np.arange(steps + 1) * DT
    x0 = hover_equilibrium(len(LINEAR_STATES))
    x0[[0, 2, 4, 6, 8]] += [0.6, 0.1, -0.3, -0.05, 1.0]
    loop, _ = closed_loop(lqr, statespace=request.param)
    U = interop.reference_signals(reference, times, DT, lqr.reference_preview_steps)
    response = control.input_output_response(loop, times, U, x0)

    plant = linear_plant(HUMMINGBIRD, DT)

    def policy(t, x):
        return lqr.act(t, interop.estimate_from_signals(t, linear_outputs(plant, x)), reference)

    states, commands = simulate_linear(plant, x0, policy, steps)
    return response, states, commands


def test_lqr_response_of_python_control_matches_slungloads_linear_simulation_to_1e_9(lqr_responses):
    response, states, commands = lqr_responses
    assert np.max(np.abs(response.states.T - states)) < 1e-9
    assert np.max(np.abs(response.outputs[-3:, :-1].T - commands)) < 1e-9


def test_lqr_response_comparison_moves_the_load(lqr_responses):
    # Guards the comparison above against a trivial pass: the loop does fly.
    _, states, commands = lqr_responses
    assert np.ptp(states[:, LINEAR_STATES.index("quad_x")]) > 0.5
    assert np.max(np.abs(commands)) > 1.0


def estimate_inputs(steps, rng):
    """(16, steps) estimate signals along a slow wobble, large enough to clip and wind up."""
    t = np.arange(steps) * DT
    wobble = np.sin(0.7 * t)[None, :]
    signals = 0.3 * wobble * np.linspace(0.5, 1.5, 16)[:, None] + 0.01 * rng.standard_normal((16, steps))
    signals[2] += 1.0   # height of the vehicle
    signals[8] += 0.4   # of the load
    signals[[2, 8], steps // 2:] -= 3.0   # a large height error: the z command clips
    return signals


def system_and_controller(controller, reference, steps):
    """The system's response to random estimates and `reference` over `steps` steps, and
    the commands and states `act` gives the same inputs (from a reset)."""
    controller.reset(np.random.default_rng(0))
    times = np.arange(steps) * DT
    estimates = estimate_inputs(steps, np.random.default_rng(3))
    U = np.vstack([estimates, interop.reference_signals(reference, times, DT, controller.reference_preview_steps)])
    response = control.input_output_response(interop.as_iosystem(controller), times, U,
                                             interop.initial_state(controller))
    commands, states = [], []
    for k, t in enumerate(times):
        states.append(controller.get_state())
        commands.append(controller.act(t, interop.estimate_from_signals(t, estimates[:, k]), reference))
    return response, np.array(commands), np.array(states)


@pytest.mark.parametrize("kind", ["pid", "lqi"])
def test_integral_controller_system_carries_the_integral_act_accumulates(kind):
    controller = make_controller(kind, {}, CONTEXT)
    response, commands, integrals = system_and_controller(
        controller, Circle(center=(0.0, 0.0, 0.4), radius_m=0.5, period_s=8.0), 300)
    assert np.max(np.abs(commands)) >= controller.command_limit_mps2   # anti-windup was exercised
    np.testing.assert_allclose(response.outputs.T, commands, rtol=0, atol=1e-12)
    np.testing.assert_allclose(response.states.T, integrals, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind, options", [("lqr", {"feedforward": "flat"}), ("lqi", {"feedforward": "flat"}),
                                           ("geometric", {"ki_load_z": 1.0})])
def test_the_flat_feedforward_and_the_geometric_integral_have_systems_that_act_as_the_controller(kind, options):
    controller = make_controller(kind, options, CONTEXT)
    response, commands, states = system_and_controller(
        controller, Circle(center=(0.0, 0.0, 0.4), radius_m=0.5, period_s=3.0), 200)
    np.testing.assert_allclose(response.outputs.T, commands, rtol=0, atol=1e-12)
    if states.size:
        np.testing.assert_allclose(response.states.T, states, rtol=0, atol=1e-12)


def test_stateless_controller_system_has_no_states_and_the_named_signals():
    system = interop.as_iosystem(make_controller("pd", {}, CONTEXT), control_dt_s=DT)
    assert system.nstates == 0
    assert system.dt == DT
    assert tuple(system.input_labels) == interop.ESTIMATE_SIGNALS + interop.reference_signal_names(0)
    assert tuple(system.output_labels) == ("cmd_x", "cmd_y", "cmd_z")


def test_geometric_system_with_cable_feedforward_gives_acts_command():
    reference = Circle(center=(0.0, 0.0, 1.0), radius_m=0.5, period_s=4.0)
    geometric = make_controller("geometric", {}, CONTEXT)
    system = interop.as_iosystem(geometric)
    estimate = interop.estimate_from_signals(1.3, np.linspace(-0.2, 0.3, 16) + np.eye(16)[8])
    u = np.concatenate([interop.estimate_signals(estimate), interop.reference_signals(reference, [1.3], DT, 2)[:, 0]])
    assert geometric.reference_preview_steps == 2
    np.testing.assert_array_equal(system.output(1.3, [], u), geometric.act(1.3, estimate, reference))


def test_controller_sampling_the_reference_beyond_its_declared_preview_is_refused():
    class PeeksAhead(Controller):
        name = "peeks-ahead"
        state_names = ()

        def reset(self, rng):
            pass

        def act(self, t, estimate, reference):
            return reference.sample(t + 0.5).acc

    system = interop.as_iosystem(PeeksAhead(), control_dt_s=DT)
    with pytest.raises(ValueError, match="reference_preview_steps"):
        system.output(0.0, [], np.zeros(16 + 9))


@pytest.mark.parametrize("kind", ["lspi", "mpc"])
def test_controller_without_a_declared_state_vector_has_no_system(kind):
    with pytest.raises(TypeError, match="state_names is None"):
        interop.as_iosystem(make_controller(kind, {}, CONTEXT))


def test_a_controller_of_your_own_needs_to_declare_its_state():
    class Undeclared(Controller):
        name = "undeclared"

        def reset(self, rng):
            pass

        def act(self, t, estimate, reference):
            return np.zeros(3)

    with pytest.raises(TypeError, match="state_names is None"):
        interop.as_iosystem(Undeclared(), control_dt_s=DT)


def test_system_leaves_the_controller_handed_in_unchanged():
    pid = make_controller("pid", {}, CONTEXT)
    system = interop.as_iosystem(pid)
    u = np.concatenate([np.ones(16), np.zeros(9)])
    assert np.any(system.dynamics(0.0, np.zeros(3), u) != 0.0)
    np.testing.assert_array_equal(pid.get_state(), np.zeros(3))


NOISE = SensorNoise(quad_position_std_m=0.01, quad_velocity_std_mps=0.02, load_position_std_m=0.01,
                    swing_angle_std_rad=0.02)


def observation_inputs(steps, rng, dropouts=False):
    """(11, steps) noisy observations of a swinging hover, optionally with dropped channels."""
    t = np.arange(steps) * DT
    swing = 0.1 * np.cos(4.0 * t)
    clean = np.vstack([0.1 * np.sin(t), 0.05 * t, 1.0 + 0 * t, 0.1 * np.cos(t), 0.05 + 0 * t, 0 * t,
                       0.1 * np.sin(t) + 0.6 * swing, 0.05 * t - 0.6 * swing, 0.38 + 0 * t, swing, -swing])
    observations = clean + 0.01 * rng.standard_normal(clean.shape)
    if dropouts:
        for start, stop in ((0, 3), (3, 6), (6, 9), (9, 11)):
            observations[start:stop, rng.random(steps) < 0.2] = np.nan
        observations[:, 0] = clean[:, 0]   # the first observation initialises the filters
    return observations


def direct_estimates(estimator, observations, commands):
    """What `update` returns along the sequence, each with the previous step's command."""
    estimator.reset(np.random.default_rng(0))
    previous = np.zeros(3)
    out = []
    for k in range(observations.shape[1]):
        obs = observations[:, k]
        observation = Observation(k * DT, obs[0:3], obs[3:6], obs[6:9], obs[9:11])
        out.append(interop.estimate_signals(estimator.update(observation, previous)))
        previous = commands[:, k]
    return np.array(out)


@pytest.mark.parametrize("kind", ["none", "kalman", "ukf", "ekf"])
def test_estimator_system_response_is_its_update_sequence(kind):
    estimator = make_estimator(kind, {}, EstimatorContext(HUMMINGBIRD, DT, NOISE))
    estimator.reset(np.random.default_rng(0))
    steps = 200
    rng = np.random.default_rng(11)
    observations, commands = observation_inputs(steps, rng), rng.standard_normal((3, steps))
    x0 = interop.initial_state(estimator)
    response = control.input_output_response(interop.as_iosystem(estimator, control_dt_s=DT), np.arange(steps) * DT,
                                             np.vstack([observations, commands]), x0)
    np.testing.assert_allclose(response.outputs.T, direct_estimates(estimator, observations, commands), rtol=0,
                               atol=1e-12)


@pytest.mark.parametrize("kind", ["none", "kalman", "ukf", "ekf"])
def test_estimator_system_stepped_by_hand_follows_dropped_channels(kind):
    estimator = make_estimator(kind, {}, EstimatorContext(HUMMINGBIRD, DT, NOISE))
    estimator.reset(np.random.default_rng(0))
    steps = 150
    rng = np.random.default_rng(12)
    observations, commands = observation_inputs(steps, rng, dropouts=True), rng.standard_normal((3, steps))
    system = interop.as_iosystem(estimator, control_dt_s=DT)
    x = interop.initial_state(estimator)
    outputs = []
    for k in range(steps):
        u = np.concatenate([observations[:, k], commands[:, k]])
        outputs.append(system.output(k * DT, x, u))
        x = system.dynamics(k * DT, x, u)
    assert np.isnan(observations).any()
    np.testing.assert_allclose(outputs, direct_estimates(estimator, observations, commands), rtol=0, atol=1e-12)


def test_kalman_and_lqr_close_the_loop_on_the_linear_plant_without_an_algebraic_loop():
    estimator = make_estimator("kalman", {}, EstimatorContext(HUMMINGBIRD, DT, NOISE))
    lqr = make_controller("lqr", {}, CONTEXT)
    plant = interop.linear_plant_iosystem(HUMMINGBIRD, DT, prefix="obs_")
    names = interop.reference_signal_names(1)
    loop = control.interconnect([plant, interop.as_iosystem(estimator), interop.as_iosystem(lqr)],
                                inplist=list(names), outlist=["obs_load_x", "obs_load_z"],
                                ignore_outputs=["obs_load_vx", "obs_load_vy", "obs_load_vz", "obs_swing_rate_x",
                                                "obs_swing_rate_y"])
    x0 = np.concatenate([hover_equilibrium(len(LINEAR_STATES)), interop.initial_state(estimator)])
    x0[LINEAR_STATES.index("quad_x")] = 0.3
    times = np.arange(400) * DT
    reference = Hover(position=(0.0, 0.0, 0.0))
    response = control.input_output_response(loop, times, interop.reference_signals(reference, times, DT, 1), x0)
    # From 0.3 m off, the filtered loop brings the load home on the model it was designed for.
    assert abs(response.outputs[0, 0]) > 0.29
    assert np.max(np.abs(response.outputs[:, -50:])) < 1e-3


def test_the_guides_python_control_example_runs(capsys):
    page = Path(__file__).resolve().parents[1] / "docs" / "guide" / "python-control.md"
    (block,) = re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.S | re.M)
    exec(compile(block, str(page), "exec"), {"__name__": "guide_example"})
    largest_pole = float(capsys.readouterr().out.split()[-1])
    assert 0.9 < largest_pole < 1.0


def test_lqi_without_integral_weights_has_the_lqr_poles_and_inert_integrals():
    # q_int = 0 is exactly lqr; the clamp returns its integral states to zero at every
    # step, whatever they were: three poles at 0.
    lqi = make_controller("lqi", {"q_int_xy": 0.0, "q_int_z": 0.0}, CONTEXT)
    lqr = make_controller("lqr", {}, CONTEXT)
    loop, names = closed_loop(lqi)
    poles = control.linearize(loop, hover_equilibrium(loop.nstates), np.zeros(len(names))).poles()
    expected = [0.0, 0.0, 0.0]
    for axis in (lqr.horizontal, lqr.horizontal, lqr.vertical):
        expected.extend(control.dlqr(axis.model.Ad, axis.model.Bd, axis.Q, axis.R)[2])
    assert max_pole_error(poles, expected) < 1e-9
