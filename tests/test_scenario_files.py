"""Scenario files: defaults, the nominal model, dotted overrides, and the resolved round trip."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slungload.controllers import PDController, PDOptions
from slungload.plant import HUMMINGBIRD, PlantEvent, SensorNoise, WindParams
from slungload.studies import load_scenario, scenario_from_dict, shipped_scenarios
from slungload.studies.scenario import set_dotted

MINIMAL = {"duration_s": 2.0, "trajectory": {"kind": "hover", "position": [0.0, 0.0, 1.0]}}

RICH = {
    "name": "rich", "duration_s": 6.0, "control_dt_s": 0.01, "inner_dt_s": 0.001, "seed": 7, "settle_s": 1.5,
    "trajectory": {"kind": "lissajous", "center": [0.0, 0.0, 1.5], "amplitude_m": [0.5, 0.3, 0.0],
                   "frequency_hz": [0.1, 0.2, 0.0], "phase_rad": [0.0, 1.0, 0.0]},
    "plant": {"cable_length_m": 0.5, "load_mass_kg": 0.06, "inertia_kgm2": [4e-3, 4e-3, 8e-3], "rotor_lag_s": 0.01,
              "initial_swing_deg": [5.0, -3.0], "initial_offset_m": [0.1, 0.0, 0.0], "takeoff_mass_kg": 0.55},
    "model": {"load_mass_kg": 0.05},
    "noise": {"quad_position_std_m": 0.002, "swing_angle_std_rad": 0.01, "latency_steps": 2, "dropout_prob": 0.05},
    "wind": {"mean_mps": [1.0, 0.5, 0.0], "gust_std_mps": 0.3},
    "events": [{"t_s": 2.0, "cable_length_m": 0.7}, {"t_s": 3.0, "load_mass_kg": 0.03}],
    "controller": {"kind": "pd", "kp_xy": 5.0, "feedforward": False},
    "estimator": {"kind": "none"},
}


def test_defaults_are_filled_in():
    s = scenario_from_dict(MINIMAL)
    assert (s.name, s.control_dt_s, s.inner_dt_s, s.seed, s.settle_s) == ("scenario", 0.02, 0.002, 0, 0.0)
    assert s.plant == HUMMINGBIRD and s.model == HUMMINGBIRD
    assert s.noise == SensorNoise() and s.wind == WindParams() and s.events == ()
    assert (s.controller_kind, s.estimator_kind) == ("pd", "none")
    assert s.steps == 100


def test_model_never_follows_plant():
    s = scenario_from_dict({**MINIMAL, "plant": {"cable_length_m": 0.5, "load_mass_kg": 0.09}})
    assert s.plant.cable_length_m == 0.5 and s.plant.load_mass_kg == 0.09
    assert s.model == HUMMINGBIRD


def test_controller_is_told_the_model_not_the_plant():
    s = scenario_from_dict({**MINIMAL, "plant": {"cable_length_m": 0.5}, "model": {"cable_length_m": 0.7}})
    controller = s.build_controller()
    assert isinstance(controller, PDController) and controller.model.cable_length_m == 0.7
    assert s.build_plant().params.cable_length_m == 0.5


def test_controller_options_may_sit_in_a_kind_subtable():
    s = scenario_from_dict({**MINIMAL, "controller": {"kind": "pd", "pd": {"kp_xy": 6.0}}})
    assert s.controller_options == PDOptions(kp_xy=6.0)
    assert s.build_controller().options.kp_xy == 6.0


def test_scenario_builds_every_table():
    s = scenario_from_dict(RICH)
    assert s.plant.rotor_lag_s == 0.01 and s.plant.inertia_kgm2 == (4e-3, 4e-3, 8e-3)
    assert s.model.load_mass_kg == 0.05 and s.model.cable_length_m == 0.62
    assert s.noise.latency_steps == 2 and s.wind.mean_mps == (1.0, 0.5, 0.0)
    assert s.events == (PlantEvent(2.0, cable_length_m=0.7), PlantEvent(3.0, load_mass_kg=0.03))
    plant = s.build_plant()
    # The reference's start (lissajous at t = 0: y = 0.3 sin(1.0)) plus the initial offset.
    assert plant.initial_load_position_m.tolist() == pytest.approx([0.1, 0.3 * math.sin(1.0), 1.5])


def test_dotted_overrides_replace_values_before_validation():
    s = scenario_from_dict(RICH, {"plant.cable_length_m": 0.4, "seed": 3, "controller.kp_xy": 2.0,
                                  "noise.dropout_prob": 0.0})
    assert s.plant.cable_length_m == 0.4 and s.seed == 3
    assert s.controller_options.kp_xy == 2.0 and s.noise.dropout_prob == 0.0
    assert s.model.cable_length_m == 0.62  # overriding the plant leaves the model alone


def test_dotted_override_creates_missing_tables():
    s = scenario_from_dict(MINIMAL, {"wind.gust_std_mps": 0.5})
    assert s.wind.gust_std_mps == 0.5


def test_overrides_do_not_change_the_callers_tables():
    data = {**MINIMAL, "plant": {"cable_length_m": 0.5}}
    scenario_from_dict(data, {"plant.cable_length_m": 0.3})
    assert data["plant"] == {"cable_length_m": 0.5}


def test_set_dotted_sets_nested_keys():
    data: dict = {"a": {"b": 1}}
    set_dotted(data, "a.c.d", 2)
    assert data == {"a": {"b": 1, "c": {"d": 2}}}


@pytest.mark.parametrize("data", [MINIMAL, RICH], ids=["minimal", "rich"])
def test_resolved_dict_reads_back_to_an_equal_scenario(data):
    s = scenario_from_dict(data)
    assert scenario_from_dict(s.to_dict()) == s


@pytest.mark.parametrize("data", [MINIMAL, RICH], ids=["minimal", "rich"])
def test_written_scenario_loads_back_equal(data, tmp_path):
    s = scenario_from_dict(data)
    s.write(tmp_path / "scenario.toml")
    assert load_scenario(tmp_path / "scenario.toml") == s


def test_resolved_dict_holds_every_default():
    d = scenario_from_dict(MINIMAL).to_dict()
    names = {f.name for f in dataclasses.fields(HUMMINGBIRD)} - {"takeoff_mass_kg"}  # None: the default
    assert names <= set(d["plant"]) and names <= set(d["model"])
    assert set(d["noise"]) == {f.name for f in dataclasses.fields(SensorNoise)}
    assert set(d["wind"]) == {f.name for f in dataclasses.fields(WindParams)}
    assert d["plant"]["preset"] == "hummingbird"
    assert d["controller"] == {"kind": "pd", **dataclasses.asdict(PDOptions())} and d["estimator"] == {"kind": "none"}
    assert d["schema"] == 1


def test_shipped_line_scenario_is_the_papers_line():
    assert "line" in shipped_scenarios()
    s = load_scenario("line")
    assert s.trajectory["kind"] == "line"
    assert s.trajectory["start"] == [-1.0, -1.0, 1.0] and s.trajectory["end"] == [1.0, 1.0, 1.0]
    assert (s.duration_s, s.control_dt_s, s.inner_dt_s) == (40.0, 0.02, 0.002)
    assert s.plant == HUMMINGBIRD


positive = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False, allow_infinity=False)
small = st.floats(min_value=0.0, max_value=0.5, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(cable=positive, mass=positive, std=small, dropout=st.floats(min_value=0.0, max_value=0.99),
       latency=st.integers(0, 5), wind=st.lists(st.floats(min_value=-20, max_value=20), min_size=3, max_size=3),
       event_t=st.floats(0.0, 6.0), seed=st.integers(0, 2**32))
def test_any_valid_scenario_survives_the_toml_round_trip(tmp_path_factory, cable, mass, std, dropout, latency, wind,
                                                         event_t, seed):
    s = scenario_from_dict({
        **RICH, "seed": seed,
        "plant": {"cable_length_m": cable, "load_mass_kg": mass},
        "noise": {"load_position_std_m": std, "dropout_prob": dropout, "latency_steps": latency},
        "wind": {"mean_mps": wind}, "events": [{"t_s": event_t, "cable_length_m": cable * 1.5}],
    })
    path = tmp_path_factory.mktemp("roundtrip") / "scenario.toml"
    s.write(path)
    assert load_scenario(path) == s
