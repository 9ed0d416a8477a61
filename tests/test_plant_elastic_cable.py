"""The elastic cable that can go slack (`cable_model = "elastic"`; docs/conventions.md, "Elastic cable").

A spring-damper that pulls only when stretched; the load flies free while it is slack; the
switches are located as events; the flight controller and the sensors see the same plant as
with the rigid cable, which stays the default and the reference.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from slungload import compiled_loop, simulate
from slungload.cli import main
from slungload.constraints import FieldError
from slungload.controllers import PDController
from slungload.errors import ConfigError
from slungload.estimation import PassThroughEstimator
from slungload.metrics import failure
from slungload.plant import HUMMINGBIRD, Plant, PlantEvent, SensorNoise
from slungload.plant.dynamics import STATE_NAMES, param_vector
from slungload.plant.elastic_cable import (
    ELASTIC_STATE_NAMES,
    ElasticStepper,
    cable_guard_N,
    cable_stretch_m,
    cable_tension_N,
    cable_vector,
    elastic_derivative,
    elastic_energy_J,
    elastic_event_state,
    elastic_hover_state,
    hold_step,
    inner_step,
    substeps,
)
from slungload.studies import run_episode, scenario_from_dict
from slungload.studies.executor import add_study_metrics
from slungload.studies.files import trace_text
from slungload.trace import CABLE_COLUMNS, TRACE_COLUMNS
from slungload.trajectories import Figure8, Line

DT_S = 0.02
ELASTIC = HUMMINGBIRD.replace(cable_model="elastic")
L = HUMMINGBIRD.cable_length_m


def fly(params, reference, duration_s=20.0):
    plant = Plant(params, control_dt_s=DT_S)
    run = simulate(plant, PassThroughEstimator(HUMMINGBIRD, DT_S, SensorNoise()), PDController(HUMMINGBIRD, DT_S),
                   reference, duration_s=duration_s, seed=0)
    return plant, run


def load_path(run):
    return np.stack([run.trace[f"load_{c}"] for c in "xyz"], axis=1)


def free_system(stiffness_Npm=1.0e4):
    """No gravity, drag or damping; thrust and moments held at zero."""
    params = ELASTIC.replace(cable_stiffness_Npm=stiffness_Npm, cable_damping_Nspm=0.0)
    return params, param_vector(params)._replace(g=0.0, c_quad=0.0, c_load=0.0), cable_vector(params)


def state(load_m, load_mps, quad_m=(0.0, 0.0, 0.0), quad_mps=(0.0, 0.0, 0.0)):
    x = np.zeros(19)
    x[0:3], x[3:6], x[6:9], x[9:12], x[12] = load_m, load_mps, quad_m, quad_mps, 1.0
    return x


# -- the default -------------------------------------------------------------------------------------
def test_the_rigid_cable_is_the_default_and_keeps_its_state_and_fast_path():
    plant = Plant(HUMMINGBIRD)
    assert HUMMINGBIRD.cable_model == "rigid" and not plant.elastic_cable
    assert plant.state_names == STATE_NAMES
    assert compiled_loop.applies(plant, PassThroughEstimator(HUMMINGBIRD, DT_S, SensorNoise()), ())
    with pytest.raises(ValueError, match="rigid cable has no stretch"):
        plant.cable_state()


def test_the_elastic_plant_flies_the_python_loop_with_its_own_state():
    plant = Plant(ELASTIC)
    assert plant.elastic_cable and isinstance(plant.stepper, ElasticStepper)
    assert plant.state_names == ELASTIC_STATE_NAMES
    assert not compiled_loop.applies(plant, PassThroughEstimator(HUMMINGBIRD, DT_S, SensorNoise()), ())


# -- the stiff cable is the rigid one ---------------------------------------------------------------
@pytest.mark.parametrize("reference", [Line((0.0, 0.0, 1.0), (1.0, 1.0, 1.0), 8.0),
                                       Figure8((0.0, 0.0, 1.0), 0.8, 12.0)], ids=["line", "figure8"])
def test_a_stiff_cable_flies_the_load_within_1_mm_of_the_rigid_one_over_20_s(reference):
    assert ELASTIC.cable_stiffness_Npm == 1.0e4
    _, rigid = fly(HUMMINGBIRD, reference)
    _, elastic = fly(ELASTIC, reference)
    assert len(elastic.trace["t"]) == len(rigid.trace["t"]) == 1000
    gap = np.linalg.norm(load_path(elastic) - load_path(rigid), axis=1)
    assert gap.max() < 1e-3
    assert not elastic.metrics["diverged"] and elastic.metrics["slack_time_s"] == 0.0
    # The stretch is the load's weight and its manoeuvre over k: tens of micrometres.
    assert elastic.trace["cable_stretch_m"].min() > 0.0 and elastic.trace["cable_stretch_m"].max() < 2e-4


def test_the_shipped_step_gets_substeps_that_resolve_the_axial_mode():
    mu = HUMMINGBIRD.quad_mass_kg * HUMMINGBIRD.load_mass_kg / HUMMINGBIRD.total_mass_kg
    rate = math.sqrt(1.0e4 / mu) + 2.0 / mu  # 540 1/s
    n = substeps(ELASTIC, 0.002)
    assert n == 5 and 0.002 / n * rate <= 0.25 < 0.002 / (n - 1) * rate
    assert substeps(ELASTIC.replace(cable_stiffness_Npm=10.0, cable_damping_Nspm=0.0), 0.002) == 1


def test_a_hanging_load_at_its_static_stretch_is_in_equilibrium_under_the_hover_thrust():
    x = elastic_hover_state((0.0, 0.0, 1.0), ELASTIC)
    xdot = elastic_derivative(x, HUMMINGBIRD.total_mass_kg * 9.81, (0.0, 0.0, 0.0), ELASTIC)
    np.testing.assert_allclose(xdot, np.zeros(19), atol=1e-9)  # the stretch is L + s0 - L in floats
    # Half the thrust: the vehicle sinks at once; the load feels it only as the stretch changes.
    xdot = elastic_derivative(x, 0.5 * HUMMINGBIRD.total_mass_kg * 9.81, (0.0, 0.0, 0.0), ELASTIC)
    assert xdot[11] < -4.0 and xdot[5] == pytest.approx(0.0, abs=1e-9)


# -- energy and events ------------------------------------------------------------------------------
@pytest.mark.slow
def test_a_free_system_conserves_kinetic_plus_spring_energy_within_1_percent_over_10_s_of_slack_and_taut():
    params, p, cable = free_system()
    # The load leaves the vehicle along the cable and sideways: it bounces on the cable's end,
    # flies free across, and bounces again.
    x = state((0.0, 0.0, -L), (0.4, 0.3, -0.5))
    e0 = elastic_energy_J(x, params, gravity_mps2=0.0)
    momentum0 = params.load_mass_kg * x[3:6] + params.quad_mass_kg * x[9:12]
    n_sub = substeps(params, 0.002)
    slack = switches = 0.0
    energy = []
    for _ in range(5000):
        x, slack_s, switched = hold_step(x, 0.0, (0.0, 0.0, 0.0), p, cable, 0.002, n_sub)
        slack, switches = slack + slack_s, switches + switched
        energy.append(elastic_energy_J(x, params, gravity_mps2=0.0))
    assert switches >= 8 and slack > 0.0 and 10.0 - slack > 4 * 0.0064  # four bounces of half an axial period
    assert np.max(np.abs(np.array(energy) - e0)) < 0.01 * e0
    np.testing.assert_allclose(params.load_mass_kg * x[3:6] + params.quad_mass_kg * x[9:12], momentum0, atol=1e-12)


def test_the_switch_to_taut_is_located_where_the_free_flight_reaches_the_cable_length():
    _, p, cable = free_system()
    r0, v = np.array([0.3, 0.0, -0.2]), np.array([1.0, 0.5, -0.3])
    # |r0 + v t| = L: the load flies in a straight line until the cable is taut.
    a, b, c = v @ v, 2.0 * r0 @ v, r0 @ r0 - L * L
    t_taut = (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)
    dt = t_taut + 3e-4  # the crossing falls inside a single substep, not at its end
    _, slack_s, switches = hold_step(state(r0, v), 0.0, (0.0, 0.0, 0.0), p, cable, dt, 1)
    assert switches == 1
    assert slack_s == pytest.approx(t_taut, abs=1e-12)


def test_the_taut_phase_of_a_straight_bounce_lasts_half_the_axial_period():
    params, p, cable = free_system()
    mu = params.quad_mass_kg * params.load_mass_kg / params.total_mass_kg
    half_period = math.pi / math.sqrt(params.cable_stiffness_Npm / mu)  # 6.4 ms
    x = state((L, 0.0, 0.0), (0.2, 0.0, 0.0))  # at the cable's length, moving away
    n_sub, total, slack, switches = substeps(params, 0.002), 0.0, 0.0, 0
    while total < 0.02:
        x, slack_s, switched = hold_step(x, 0.0, (0.0, 0.0, 0.0), p, cable, 0.002, n_sub)
        total, slack, switches = total + 0.002, slack + slack_s, switches + switched
    # To 1e-6 s of 6.4 ms (RK4's own phase error is 2e-7 s here), where a substep is 0.4 ms:
    # the switches are found where the flow crosses, not where a step ends.
    assert switches == 2
    assert total - slack == pytest.approx(half_period, abs=1e-6)
    # It bounces back at the speed it came in (to RK4's error, 2e-5 here): no energy lost at a switch.
    assert x[3] - x[9] == pytest.approx(-0.2, rel=1e-4)


def test_the_tension_pulls_only_and_the_damper_never_pushes():
    params = ELASTIC.replace(cable_damping_Nspm=5.0)
    stretched = state((0.0, 0.0, -L - 1e-4), (0.0, 0.0, 0.0))
    assert cable_tension_N(stretched, params) == pytest.approx(1.0e4 * 1e-4)
    assert cable_stretch_m(stretched, params) == pytest.approx(1e-4)
    slack_approaching = state((0.0, 0.0, -L + 1e-4), (0.0, 0.0, -5.0))
    assert cable_tension_N(slack_approaching, params) == 0.0
    retracting_fast = state((0.0, 0.0, -L - 1e-4), (0.0, 0.0, 1.0))  # k s = 1 N, c s_dot = -5 N
    assert cable_guard_N(retracting_fast, params) < 0.0 and cable_tension_N(retracting_fast, params) == 0.0


@pytest.mark.parametrize("rotor_lag_s", [0.0, 0.02])
def test_the_compiled_step_gives_the_float_reference_numbers_through_slack_phases(rotor_lag_s):
    params = ELASTIC.replace(cable_stiffness_Npm=200.0, cable_damping_Nspm=0.05, rotor_lag_s=rotor_lag_s)
    x0 = elastic_hover_state((0.0, 0.0, 1.0), params, (0.3, -0.2))
    x0[3:6] = (0.8, 0.0, 1.5)  # thrown up and sideways: the cable goes slack and taut again
    stepper = ElasticStepper(10, rotor_lag_s > 0.0)
    stepper.set_params(params, 0.002)
    command = np.array([1.0, -0.5, -3.0])
    fast, slow, switches = x0.copy(), x0.copy(), 0
    for _ in range(20):
        fast = stepper.step(fast, command, np.zeros(3))
        slack, tensions, flown = 0.0, [], 0
        for _ in range(10):
            slow, tension, slack_s, switched = inner_step(slow, command, params, 0.002)
            slack, flown = slack + slack_s, flown + switched
            tensions.append(tension)
        np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(stepper.tension_N, tensions, rtol=1e-12, atol=1e-14)
        assert stepper.slack_s == pytest.approx(slack, abs=1e-15) and stepper.switches == flown
        switches += flown
    assert switches >= 2


# -- the same plant to the flight controller and the sensors ----------------------------------------
def test_the_sensors_read_the_same_quantities_as_on_the_rigid_plant():
    rigid = Plant(HUMMINGBIRD, initial_load_position_m=(0.2, -0.1, 1.0), initial_swing_deg=(10.0, -5.0))
    elastic = Plant(ELASTIC, initial_load_position_m=(0.2, -0.1, 1.0), initial_swing_deg=(10.0, -5.0))
    rigid.reset(np.random.default_rng(0))
    elastic.reset(np.random.default_rng(0))
    (qr, vr, lr, sr), (qe, ve, le, se) = rigid.true_readings(), elastic.true_readings()
    np.testing.assert_allclose(se, sr, atol=1e-12)
    np.testing.assert_array_equal(le, lr)
    np.testing.assert_array_equal(ve, vr)
    # The vehicle hangs the load's static stretch m_L g / k further up the cable.
    assert np.linalg.norm(qe - qr) == pytest.approx(HUMMINGBIRD.load_mass_kg * 9.81 / 1.0e4, rel=1e-9)
    stretch, tension = elastic.cable_state()
    assert tension == pytest.approx(HUMMINGBIRD.load_mass_kg * 9.81, rel=1e-9) and stretch > 0.0


def test_the_true_swing_rate_is_the_rate_of_the_swing_angles():
    plant = Plant(ELASTIC, control_dt_s=0.002, initial_load_position_m=(0.0, 0.0, 1.0), initial_swing_deg=(20.0, -10.0))
    plant.reset(np.random.default_rng(0))
    swings, rates = [], []
    for _ in range(50):
        plant.step(np.zeros(3))
        swings.append(plant.swing_rad)
        rates.append(plant.swing_rate_radps)
    central = (np.array(swings[2:]) - np.array(swings[:-2])) / (2 * 0.002)
    assert np.max(np.abs(np.array(rates)[1:-1])) > 0.1
    np.testing.assert_allclose(np.array(rates)[1:-1], central, atol=2e-3)


def test_a_cable_length_event_keeps_the_stretch_and_the_velocities():
    x = state((0.1, 0.0, -0.6), (0.3, 0.1, 0.0), (0.0, 0.05, 0.02), (0.2, -0.1, 0.4))
    y = elastic_event_state(x, L, 0.5)
    np.testing.assert_array_equal(y[0:6], x[0:6])
    np.testing.assert_array_equal(y[9:], x[9:])
    assert cable_stretch_m(y, ELASTIC.replace(cable_length_m=0.5)) == pytest.approx(cable_stretch_m(x, ELASTIC))
    plant = Plant(ELASTIC, initial_load_position_m=(0.0, 0.0, 1.0), events=[PlantEvent(t_s=0.2, cable_length_m=0.5)])
    plant.reset(np.random.default_rng(0))
    for _ in range(20):
        plant.step(np.zeros(3))
    assert plant.params.cable_length_m == 0.5 and not plant.diverged
    assert abs(np.linalg.norm(plant.load_position_m - plant.quad_position_m) - 0.5) < 1e-4


# -- slack phases in a run --------------------------------------------------------------------------
def descent(model, duration_s=6.0):
    """Hover 3 m below the start: the thrust drops to its minimum at once, the cable rings and goes slack."""
    return scenario_from_dict({"duration_s": duration_s, "settle_s": 4.0, "trajectory": {"kind": "hover", "position":
                               [0.0, 0.0, 1.0]}, "plant": {"cable_model": model, "initial_offset_m": [0.0, 0.0, 3.0]},
                               "controller": {"kind": "pd"}})


def test_a_run_with_slack_phases_completes_and_its_metrics_give_the_time_slack():
    result = run_episode(descent("elastic"))
    m, trace = result.metrics, result.trace
    assert not m["diverged"] and m["steps"] == 300
    assert m["cable_switches"] >= 2 and 0.0 < m["slack_time_s"] < 6.0
    assert m["slack_fraction"] == pytest.approx(m["slack_time_s"] / 6.0, rel=1e-12)
    assert not failure(m["diverged"], m["slack_fraction"], slack_modelled=True)
    add_study_metrics(result, swing_bound_deg=10.0)
    assert m["failure"] == 0  # slack is modelled here, not a sign of an invalid model
    assert tuple(trace) == TRACE_COLUMNS + CABLE_COLUMNS
    tension, stretch = trace["cable_tension_N"], trace["cable_stretch_m"]
    assert np.all(tension >= 0.0) and np.all(tension[stretch <= 0.0] == 0.0) and np.any(stretch <= 0.0)
    assert trace_text(trace).splitlines()[0].endswith(",err,cable_stretch_m,cable_tension_N")
    # The same run on the rigid cable: its tension never turns negative here, so it sees no slack.
    rigid = run_episode(descent("rigid"))
    assert "slack_time_s" not in rigid.metrics and tuple(rigid.trace) == TRACE_COLUMNS
    assert rigid.metrics["slack_fraction"] == 0.0


def test_slungload_run_writes_the_cable_columns_and_the_time_slack(tmp_path, capsys):
    path = tmp_path / "descent.toml"
    path.write_text('duration_s = 2.0\nsettle_s = 1.0\n[trajectory]\nkind = "hover"\nposition = [0.0, 0.0, 1.0]\n'
                    '[plant]\ncable_model = "elastic"\ninitial_offset_m = [0.0, 0.0, 3.0]\n'
                    '[controller]\nkind = "pd"\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["slack_time_s"] > 0.0 and metrics["cable_switches"] >= 2
    header = (tmp_path / "out" / "trace.csv").read_text().splitlines()[0]
    assert header.endswith("cable_stretch_m,cable_tension_N")
    assert 'cable_model = "elastic"' in (tmp_path / "out" / "scenario.toml").read_text()


# -- bad input ---------------------------------------------------------------------------------------
def test_a_negative_stiffness_is_one_line_in_python_and_from_a_table():
    with pytest.raises(FieldError, match=r"^PlantParams.cable_stiffness_Npm must be positive, got -100.0$"):
        HUMMINGBIRD.replace(cable_stiffness_Npm=-100.0)
    assert issubclass(FieldError, ValueError)
    with pytest.raises(ConfigError, match=r"^\[plant\] cable_stiffness_Npm must be positive, got -100.0$"):
        scenario_from_dict({"duration_s": 1.0, "trajectory": {"kind": "hover"},
                            "plant": {"cable_model": "elastic", "cable_stiffness_Npm": -100.0}})
    with pytest.raises(ConfigError, match=r"^\[plant\] cable_damping_Nspm must be >= 0, got -1.0$"):
        scenario_from_dict({"duration_s": 1.0, "trajectory": {"kind": "hover"}, "plant": {"cable_damping_Nspm": -1.0}})
    with pytest.raises(ConfigError, match=r"^\[plant\] cable_model must be one of rigid, elastic, got 'rope'$"):
        scenario_from_dict({"duration_s": 1.0, "trajectory": {"kind": "hover"}, "plant": {"cable_model": "rope"}})


def test_a_negative_stiffness_on_the_command_line_exits_2_with_one_line(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('duration_s = 1.0\n[trajectory]\nkind = "hover"\n[plant]\ncable_model = "elastic"\n'
                    'cable_stiffness_Npm = -100.0\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == "slungload: error: [plant] cable_stiffness_Npm must be positive, got -100.0\n"
    assert not (tmp_path / "out").exists()


# -- bench --------------------------------------------------------------------------------------------
def test_the_plant_bench_gives_the_elastic_stepper_as_a_ratio_to_the_rigid_one():
    from slungload.bench.plant import plant_step_figures

    figures = plant_step_figures(quick=True)
    assert figures["plant_stepper_us_rigid"] > 0.0 and figures["plant_stepper_us_elastic"] > 0.0
    assert figures["plant_stepper_elastic_over_rigid"] == pytest.approx(
        figures["plant_stepper_us_elastic"] / figures["plant_stepper_us_rigid"])


def test_the_elastic_cable_with_a_command_delay_is_refused_in_one_line():
    refusal = r"command_delay_s \(0.02\) is not supported with cable_model 'elastic'"
    with pytest.raises(ValueError, match=refusal) as error:
        Plant(HUMMINGBIRD.replace(cable_model="elastic", command_delay_s=0.02), control_dt_s=0.02)
    assert "\n" not in str(error.value)
