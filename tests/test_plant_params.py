"""PlantParams: the documented preset, and validation that names the offending field."""

from __future__ import annotations

import dataclasses
import math

import pytest

from slungload.plant import HUMMINGBIRD, PRESETS, PlantParams


def test_hummingbird_preset_has_the_documented_values():
    assert PRESETS["hummingbird"] is HUMMINGBIRD
    assert HUMMINGBIRD.quad_mass_kg == 0.5
    assert HUMMINGBIRD.inertia_kgm2 == (3.65e-3, 3.68e-3, 7.03e-3)
    assert HUMMINGBIRD.arm_length_m == 0.17
    assert HUMMINGBIRD.load_mass_kg == 0.045
    assert HUMMINGBIRD.cable_length_m == 0.62
    assert HUMMINGBIRD.gravity_mps2 == 9.81
    assert HUMMINGBIRD.rotor_lag_s == 0.0


def test_takeoff_mass_defaults_to_vehicle_plus_load():
    assert HUMMINGBIRD.vehicle_mass_kg == pytest.approx(0.545)
    assert HUMMINGBIRD.replace(takeoff_mass_kg=0.6).vehicle_mass_kg == 0.6


def test_params_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        HUMMINGBIRD.quad_mass_kg = 1.0  # type: ignore[misc]


def test_thrust_limit_lets_the_preset_hover_with_margin():
    assert HUMMINGBIRD.thrust_max_N > 2.0 * HUMMINGBIRD.total_mass_kg * HUMMINGBIRD.gravity_mps2
    assert HUMMINGBIRD.thrust_min_N < HUMMINGBIRD.total_mass_kg * HUMMINGBIRD.gravity_mps2


@pytest.mark.parametrize("field, value", [
    ("quad_mass_kg", 0.0),
    ("quad_mass_kg", -0.5),
    ("load_mass_kg", 0.0),
    ("load_mass_kg", -1e-3),
    ("cable_length_m", 0.0),
    ("cable_length_m", -0.62),
    ("gravity_mps2", -9.81),
    ("takeoff_mass_kg", 0.0),
    ("rotor_lag_s", -0.01),
    ("quad_drag_coeff_kgpm", -1.0),
    ("max_tilt_deg", 90.0),
])
def test_out_of_range_value_raises_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"PlantParams.{field}"):
        PlantParams(**{field: value})


@pytest.mark.parametrize("field", ["quad_mass_kg", "load_mass_kg", "cable_length_m", "gravity_mps2", "arm_length_m"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_value_raises_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"PlantParams.{field}"):
        PlantParams(**{field: value})


@pytest.mark.parametrize("value", ["0.5", None, True])
def test_non_number_raises_naming_the_field(value):
    with pytest.raises(ValueError, match=r"PlantParams\.quad_mass_kg"):
        PlantParams(quad_mass_kg=value)  # type: ignore[arg-type]


@pytest.mark.parametrize("inertia", [
    (3.65e-3, 3.68e-3),
    (1e-3, 1e-3, 1e-3, 1e-3),
    ((1e-3, 1e-3, 1e-3),),
    1e-3,
    (1e-3, 0.0, 1e-3),
    (1e-3, math.nan, 1e-3),
    (1e-3, -1e-3, 1e-3),
])
def test_bad_inertia_raises_naming_the_field(inertia):
    with pytest.raises(ValueError, match="inertia_kgm2"):
        PlantParams(inertia_kgm2=inertia)  # type: ignore[arg-type]


def test_inertia_given_as_a_list_is_stored_as_a_tuple():
    assert PlantParams(inertia_kgm2=[1e-3, 2e-3, 3e-3]).inertia_kgm2 == (1e-3, 2e-3, 3e-3)  # type: ignore[arg-type]


def test_minimum_thrust_must_be_below_the_thrust_limit():
    with pytest.raises(ValueError, match="thrust_min_N"):
        PlantParams(thrust_min_N=20.0)


def test_replace_validates_the_new_values():
    with pytest.raises(ValueError, match=r"PlantParams\.cable_length_m"):
        HUMMINGBIRD.replace(cable_length_m=-1.0)


def test_replace_refuses_an_unknown_field():
    with pytest.raises(ValueError, match="cable_lenght_m"):
        HUMMINGBIRD.replace(cable_lenght_m=1.0)
