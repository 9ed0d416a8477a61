"""Malformed scenarios: each gets one line naming its table and key (a `ConfigError`)."""

from __future__ import annotations

import copy
import re

import pytest

from slungload.errors import ConfigError
from slungload.studies import load_scenario, scenario_from_dict

VALID = {
    "name": "valid", "duration_s": 2.0,
    "trajectory": {"kind": "line", "start": [0.0, 0.0, 1.0], "end": [1.0, 1.0, 1.0], "period_s": 20.0},
}

NAN = float("nan")

# (what is wrong, the tables to change (None deletes a top-level key), the message's start)
MALFORMED = [
    ("unknown top-level key", {"durration_s": 2.0}, "unknown top-level key 'durration_s' (known: control_dt_s,"),
    ("missing duration", {"duration_s": None}, "missing top-level key 'duration_s'"),
    ("negative duration", {"duration_s": -1.0}, "duration_s must be positive, got -1.0"),
    ("dt not a multiple", {"inner_dt_s": 0.003}, "control_dt_s (0.02) must be a whole multiple of inner_dt_s (0.003)"),
    ("settle after the end", {"settle_s": 5.0}, "settle_s (5.0) must be below duration_s (2.0)"),
    ("negative seed", {"seed": -1}, "seed must be an integer >= 0, got -1"),
    ("non-integer seed", {"seed": 1.5}, "seed must be an integer >= 0, got 1.5"),
    ("name not a string", {"name": 3}, "name must be a string, got 3"),
    ("table not a table", {"plant": 3}, "[plant] must be a table, got 3"),
    ("unknown plant key", {"plant": {"cable_lenght_m": 0.5}},
     "[plant] unknown key 'cable_lenght_m' (known: arm_length_m,"),
    ("initial swing in model", {"model": {"initial_swing_deg": [1.0, 0.0]}}, "[model] unknown key 'initial_swing_deg'"),
    ("wrong type", {"plant": {"cable_length_m": "long"}}, "[plant] cable_length_m must be a finite number, got 'long'"),
    ("boolean for a number", {"plant": {"cable_length_m": True}},
     "[plant] cable_length_m must be a finite number, got True"),
    ("negative mass", {"plant": {"load_mass_kg": -0.1}}, "[plant] load_mass_kg must be positive, got -0.1"),
    ("zero cable in model", {"model": {"cable_length_m": 0.0}}, "[model] cable_length_m must be positive, got 0.0"),
    ("NaN", {"plant": {"quad_mass_kg": NAN}}, "[plant] quad_mass_kg must be a finite number, got nan"),
    ("tilt out of range", {"plant": {"max_tilt_deg": 95.0}}, "[plant] max_tilt_deg must lie in (0, 90), got 95.0"),
    ("short inertia", {"plant": {"inertia_kgm2": [1e-3, 1e-3]}}, "[plant] inertia_kgm2 must be a list of 3 numbers"),
    ("initial swing too large", {"plant": {"initial_swing_deg": [85.0, 0.0]}},
     "[plant] initial_swing_deg must be within +-80 deg, got [85.0, 0.0]"),
    ("short initial offset", {"plant": {"initial_offset_m": [0.0, 0.0]}},
     "[plant] initial_offset_m must be a list of 3 numbers"),
    ("bad preset", {"plant": {"preset": "crazyflie"}},
     "[plant] preset: unknown preset 'crazyflie' (known: hummingbird)"),
    ("unknown controller kind", {"controller": {"kind": "bangbang"}}, "[controller] unknown kind 'bangbang' (known: "),
    ("controller kind not a string", {"controller": {"kind": 3}}, "[controller] kind must be a string, got 3"),
    ("controller subtable not a table", {"controller": {"kind": "pd", "pd": 3}},
     "[controller.pd] must be a table, got 3"),
    ("unknown estimator kind", {"estimator": {"kind": "particle"}}, "[estimator] unknown kind 'particle' (known: "),
    ("bad trajectory kind", {"trajectory": {"kind": "spiral"}}, "[trajectory] unknown kind 'spiral' (known: circle,"),
    ("trajectory without kind", {"trajectory": {"start": [0.0, 0.0, 1.0]}}, "[trajectory] missing key 'kind'"),
    ("unknown trajectory key", {"trajectory": {"kind": "circle", "radius": 1.0}},
     "[trajectory] unknown key 'radius' (known: center, period_s, radius_m)"),
    ("negative radius", {"trajectory": {"kind": "circle", "radius_m": -1.0}},
     "[trajectory] radius_m must be positive, got -1.0"),
    ("short trajectory point", {"trajectory": {"kind": "line", "start": [0.0, 0.0]}},
     "[trajectory] start must be a list of 3 numbers, got [0.0, 0.0]"),
    ("events not an array", {"events": {"t_s": 1.0}}, "events must be an array of tables ([[events]])"),
    ("event without time", {"events": [{"cable_length_m": 0.5}]}, "[events #1] missing key 't_s'"),
    ("event changing nothing", {"events": [{"t_s": 1.0}]},
     "[events #1] PlantEvent needs cable_length_m or load_mass_kg"),
    ("negative event cable", {"events": [{"t_s": 1.0, "load_mass_kg": 0.05}, {"t_s": 1.5, "cable_length_m": -0.5}]},
     "[events #2] cable_length_m must be positive, got -0.5"),
    ("unknown event key", {"events": [{"t_s": 1.0, "rope_m": 0.5}]}, "[events #1] unknown key 'rope_m'"),
    ("event after the end", {"events": [{"t_s": 5.0, "cable_length_m": 0.5}]},
     "[events #1] t_s = 5.0 is after the end of the episode (2.0 s)"),
    ("unknown noise key", {"noise": {"gps_std": 0.1}}, "[noise] unknown key 'gps_std' (known: dropout_prob,"),
    ("negative noise", {"noise": {"swing_angle_std_rad": -0.01}},
     "[noise] swing_angle_std_rad must lie in [0, 3.14159], got -0.01"),
    ("certain dropout", {"noise": {"dropout_prob": 1.0}}, "[noise] dropout_prob must lie in [0, 1), got 1.0"),
    ("fractional latency", {"noise": {"latency_steps": 1.5}}, "[noise] latency_steps must be an integer >= 0, got 1.5"),
    ("noise as a word", {"noise": {"quad_position_std_m": "small"}},
     "[noise] quad_position_std_m must be a finite number, got 'small'"),
    ("infinite noise", {"noise": {"quad_position_std_m": float("inf")}},
     "[noise] quad_position_std_m must be a finite number, got inf"),
    ("unknown wind key", {"wind": {"speed": 1.0}},
     "[wind] unknown key 'speed' (known: dryden_airspeed_mps, dryden_scale_m,"),
    ("short wind vector", {"wind": {"mean_mps": [1.0, 2.0]}},
     "[wind] mean_mps must be a list of 3 numbers, got [1.0, 2.0]"),
    # Found by the property-based tests (tests/test_fuzz.py): each crashed with a TypeError or
    # in CasADi before it was refused.
    ("preset not a string", {"model": {"preset": ["hummingbird"]}}, "[model] preset: unknown preset ['hummingbird']"),
    ("kind not a string", {"trajectory": {"kind": ["hover"]}}, "[trajectory] unknown kind ['hover'] (known: circle,"),
    ("inner steps beyond count", {"inner_dt_s": 1e-300},
     "control_dt_s (0.02) is 2e+298 inner steps of inner_dt_s (1e-300), more than 1000"),
    ("gravity too strong for the EKF", {"model": {"gravity_mps2": 1.3407807929942597e+154}},
     "[model] gravity_mps2 must lie in [0.1, 100], got 1.3407807929942597e+154"),
    ("gravity too weak for the EKF", {"plant": {"gravity_mps2": 2.1335185865396419e-165}},
     "[plant] gravity_mps2 must lie in [0.1, 100], got 2.13"),
    ("sensor std whose square overflows", {"noise": {"quad_position_std_m": 1.3407807929942597e+154}},
     "[noise] quad_position_std_m must lie in [0, 100], got 1.3407807929942597e+154"),
    ("swing std beyond a half turn", {"noise": {"swing_angle_std_rad": 4.0}},
     "[noise] swing_angle_std_rad must lie in [0, 3.14"),
    ("filter std whose square overflows", {"estimator": {"kind": "kalman", "initial_velocity_std_mps": 1.34e154}},
     "[estimator] initial_velocity_std_mps must lie in (0, 1e+06], got 1.34e+154"),
    ("ekf floor whose square overflows", {"estimator": {"kind": "ekf", "min_measurement_std": 1.34e154}},
     "[estimator] min_measurement_std must lie in (0, 1e+06], got 1.34e+154"),
    ("ukf spread whose weights divide by zero", {"estimator": {"kind": "ukf", "alpha": 3.8859477857399927e-212}},
     "[estimator] alpha must lie in [0.0001, 1], got 3.8859477857399927e-212"),
    ("inner steps overflow", {"control_dt_s": 1e300, "inner_dt_s": 1e-300, "duration_s": 1e301},
     "control_dt_s (1e+300) is inf inner steps of inner_dt_s (1e-300), more than 1000"),
]


def malformed(changes: dict) -> dict:
    data = copy.deepcopy(VALID)
    for key, value in changes.items():
        if value is None:
            del data[key]
        else:
            data[key] = value
    return data


def test_the_valid_base_loads():
    assert scenario_from_dict(VALID).name == "valid"


@pytest.mark.parametrize("changes, message", [(c, m) for _, c, m in MALFORMED], ids=[w for w, _, _ in MALFORMED])
def test_malformed_scenario_names_its_problem_in_one_line(changes, message):
    with pytest.raises(ConfigError) as info:
        scenario_from_dict(malformed(changes))
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(message), text


def test_malformed_override_is_reported_like_the_file_value():
    with pytest.raises(ConfigError, match=re.escape("[plant] load_mass_kg must be positive, got -0.1")):
        scenario_from_dict(VALID, {"plant.load_mass_kg": -0.1})


def test_override_through_a_value_that_is_not_a_table():
    with pytest.raises(ConfigError, match=re.escape("'name.first': 'name' is not a table")):
        scenario_from_dict(VALID, {"name.first": "x"})


@pytest.mark.parametrize("options, message", [
    ({"kind": "pd", "kp": 3.0}, "[controller] unknown key 'kp' (known: feedforward,"),
    ({"kind": "pd", "kp_xy": -3.0}, "[controller] kp_xy must be positive, got -3.0"),
    ({"kind": "pd", "feedforward": 1}, "[controller] feedforward must be true or false, got 1"),
])
def test_bad_controller_options_are_named_when_the_scenario_is_read(options, message):
    with pytest.raises(ConfigError) as info:
        scenario_from_dict({**VALID, "controller": options})
    assert str(info.value).startswith(message), str(info.value)


def test_pass_through_estimator_refuses_options():
    message = "[estimator] kind 'finite-difference' (or 'none') takes no options, got 'q'"
    with pytest.raises(ConfigError, match=re.escape(message)):
        scenario_from_dict({**VALID, "estimator": {"kind": "none", "q": 3.0}})


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("duration_s = = 2\n")
    with pytest.raises(ConfigError, match=r"broken\.toml: not valid TOML"):
        load_scenario(path)


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match=r"no scenario file 'nowhere' \(shipped: .*line"):
        load_scenario("nowhere")
