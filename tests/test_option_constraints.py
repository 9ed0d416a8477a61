"""Every declared field constraint, fed a bad value through its scenario table, is refused in one
line naming the table, the key and the value; unknown keys get a suggestion, legacy keys warn
once, and a file of a newer schema is refused."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import types
import typing
import warnings

import pytest

from slungload.config import table_keys
from slungload.constraints import FieldError, OptionsTable, check_value, constraint_of, declared_fields
from slungload.controllers import CONTROLLERS, ControllerKind
from slungload.errors import ConfigError
from slungload.estimation import ESTIMATORS, EstimatorKind
from slungload.plant import PlantEvent, PlantParams, SensorNoise, WindParams
from slungload.studies import scenario_from_dict
from slungload.studies.study import study_from_dict
from slungload.trajectories import Circle, Figure8, Hover, Line, Lissajous, Step

VALID = {"name": "valid", "duration_s": 2.0,
         "trajectory": {"kind": "line", "start": [0.0, 0.0, 1.0], "end": [1.0, 1.0, 1.0], "period_s": 20.0}}


def _leaf_fields(cls):
    """(key, annotation) of every key a table of `cls` takes, nested options flat."""
    out = []
    for key, path in table_keys(cls).items():
        owner = cls
        for name in path[:-1]:
            owner = typing.get_type_hints(owner)[name]
        out.append((key, declared_fields(owner)[path[-1]]))
    return out


def _scenario_with(table, key, value):
    """Scenario tables with ``[table] key = value`` (events and the top level as they stand)."""
    data = {**VALID, "trajectory": dict(VALID["trajectory"])}
    if table == "":
        data[key] = value
    elif table.startswith("trajectory:"):
        data["trajectory"] = {"kind": table.split(":")[1], key: value}
    elif table == "events #1":
        data["events"] = [{"t_s": 1.0, "cable_length_m": 0.5, key: value}]
    elif table.startswith("controller:") and "." in table:  # a sub-table, e.g. controller:policy.observation
        kind, sub = table.split(":")[1].split(".")
        data["controller"] = {"kind": kind, sub: {key: value}}
    elif table.startswith(("controller:", "estimator:")):
        part, kind = table.split(":")
        data[part] = {"kind": kind, key: value}
    else:
        data[table] = {key: value}
    return data


def _cases():
    """(table as named in messages, table spec, key, annotation) for every declared field."""
    cases = []
    for kind in CONTROLLERS.kinds():
        factory = CONTROLLERS.factory(kind)
        if isinstance(factory, ControllerKind):
            cases += [("controller", f"controller:{kind}", k, h) for k, h in _leaf_fields(factory.options)]
            for key, hint in _leaf_fields(factory.options):
                sub = constraint_of(hint)
                if isinstance(sub, OptionsTable):  # a sub-table's keys, named [controller.key] in messages
                    cases += [(f"controller.{key}", f"controller:{kind}.{key}", k, h)
                              for k, h in _leaf_fields(sub.options)]
    for kind in ESTIMATORS.kinds():
        factory = ESTIMATORS.factory(kind)
        if isinstance(factory, EstimatorKind):
            cases += [("estimator", f"estimator:{kind}", k, h) for k, h in _leaf_fields(factory.options)]
    for kind, cls in (("line", Line), ("circle", Circle), ("figure8", Figure8), ("lissajous", Lissajous),
                      ("hover", Hover), ("step", Step)):
        cases += [("trajectory", f"trajectory:{kind}", k, h) for k, h in _leaf_fields(cls)]
    for table, cls in (("plant", PlantParams), ("model", PlantParams), ("noise", SensorNoise), ("wind", WindParams)):
        cases += [(table, table, k, h) for k, h in _leaf_fields(cls)]
    cases += [("events #1", "events #1", k, h) for k, h in _leaf_fields(PlantEvent)]
    return cases


CASES = _cases()


def _wrong_type(hint):
    """A TOML value no annotation of this kind takes (a table fits none of them)."""
    return {"not": "a value"}


def _out_of_range(hint):
    """A value of the field's type that its constraint refuses, or None when none is found."""
    base = typing.get_args(hint)[0]
    union = typing.get_origin(base) in (typing.Union, types.UnionType)
    entry_type = next(a for a in typing.get_args(base) if a is not type(None)) if union else base
    is_tuple = typing.get_origin(entry_type) is tuple
    scalar = typing.get_args(entry_type)[0] if is_tuple else entry_type
    candidates = {float: [-1.0, 0.0, 1e9, 2.0, 85.0, 95.0, -1e9], int: [-1, 0, 1000, -5],
                  str: ["no-such-choice", "nocolon"]}.get(scalar, [])
    constraint = constraint_of(hint)
    for value in candidates:
        if not constraint.test(value):
            if is_tuple:
                n = len(typing.get_args(entry_type)) if typing.get_args(entry_type)[-1] is not Ellipsis else 1
                return [value] * n
            return value
    return None


def test_every_options_type_and_scenario_table_is_enumerated():
    tables = {c[0] for c in CASES}
    assert {"controller", "estimator", "trajectory", "plant", "model", "noise", "wind", "events #1"} <= tables
    shipped = {"controller:" + k for k in ("pd", "pid", "lqr", "lqi", "mpc", "geometric", "lspi", "policy", "ilc")}
    assert shipped | {"estimator:kalman", "estimator:ukf", "controller:policy.observation"} <= {c[1] for c in CASES}
    assert sum(constraint_of(c[3]) is not None for c in CASES) > 100


# A base controller's options are given as a kind and its own table, which the tracker and
# policy parsers read before any field sees them (tests/test_lspi_options.py, tests/test_policy.py);
# a sub-table's keys are cases of their own, and a table given for it is read as one.
TYPED = [c for c in CASES if c[2] != "base" and not isinstance(constraint_of(c[3]), OptionsTable)]


@pytest.mark.parametrize("where, spec, key, hint", TYPED, ids=[f"{c[1]}.{c[2]}" for c in TYPED])
def test_a_value_of_the_wrong_type_is_one_line_naming_table_key_and_value(where, spec, key, hint):
    value = _wrong_type(hint)
    with pytest.raises(ConfigError) as info:
        scenario_from_dict(_scenario_with(spec, key, value))
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(f"[{where}] {key} must "), text
    assert text.endswith(f"got {value!r}"), text


CONSTRAINED = [c for c in CASES if constraint_of(c[3]) is not None and _out_of_range(c[3]) is not None]


@pytest.mark.parametrize("where, spec, key, hint", CONSTRAINED, ids=[f"{c[1]}.{c[2]}" for c in CONSTRAINED])
def test_a_value_out_of_its_declared_range_is_one_line_naming_table_key_and_value(where, spec, key, hint):
    value = _out_of_range(hint)
    with pytest.raises(ConfigError) as info:
        scenario_from_dict(_scenario_with(spec, key, value))
    text = str(info.value)
    assert text == f"[{where}] {key} must {constraint_of(hint).requirement}, got {value!r}"


def test_every_declared_range_is_fed_a_value_it_refuses():
    # base options take a whole options object, which a scenario table cannot misspell as a number
    untested = [f"{c[1]}.{c[2]}" for c in CASES if constraint_of(c[3]) is not None and _out_of_range(c[3]) is None]
    assert untested == ["controller:ilc.base", "controller:lspi.base", "controller:policy.base",
                        "controller:policy.observation"]


def test_a_sub_table_given_as_a_value_is_one_line():
    with pytest.raises(ConfigError) as info:
        scenario_from_dict(_scenario_with("controller:policy", "observation", 3))
    assert str(info.value) == "[controller] observation must be a table of ObservationOptions keys, got 3"
    with pytest.raises(ConfigError,
                       match=r"^\[controller.observation\] unknown key 'previw' .*did you mean 'preview'\?$"):
        scenario_from_dict(_scenario_with("controller:policy", "observation", {"previw": True}))


def test_the_top_level_keys_are_checked_by_their_declarations():
    for key, value, message in [("duration_s", "long", "duration_s must be a finite number, got 'long'"),
                                ("control_dt_s", 0.0, "control_dt_s must be positive, got 0.0"),
                                ("seed", -2, "seed must be an integer >= 0, got -2"),
                                ("settle_s", -1.0, "settle_s must be >= 0, got -1.0")]:
        with pytest.raises(ConfigError, match=f"^{message}$"):
            scenario_from_dict({**VALID, key: value})


def test_the_initial_conditions_are_checked_by_their_declarations():
    for key, value, message in [
            ("initial_swing_deg", [0.0, 80.0], "[plant] initial_swing_deg must be within +-80 deg, got [0.0, 80.0]"),
            ("initial_swing_deg", "big", "[plant] initial_swing_deg must be a list of 2 numbers, got 'big'"),
            ("initial_offset_m", [0.0, "x", 0.0],
             "[plant] initial_offset_m must be a list of 3 finite numbers, got [0.0, 'x', 0.0]")]:
        with pytest.raises(ConfigError) as info:
            scenario_from_dict({**VALID, "plant": {key: value}})
        assert str(info.value) == message


def test_a_value_given_in_python_is_checked_by_the_same_declaration():
    with pytest.raises(FieldError, match=r"^PlantParams.cable_length_m must be positive, got -1$"):
        PlantParams(cable_length_m=-1)
    assert check_value("x", "y", typing.Annotated[float | None, None], None) is None


def test_an_unknown_key_names_the_closest_known_one():
    with pytest.raises(ConfigError,
                       match=r"^\[controller\] unknown key 'kp_yx' \(known: .*\); did you mean 'kp_xy'\?$"):
        scenario_from_dict({**VALID, "controller": {"kind": "pd", "kp_yx": 1.0}})
    with pytest.raises(ConfigError, match=r"^unknown top-level key 'durration_s' .*; did you mean 'duration_s'\?$"):
        scenario_from_dict({**VALID, "durration_s": 2.0})
    with pytest.raises(ConfigError, match=r"\(known: [^)]*\)$"):  # nothing close: no suggestion
        scenario_from_dict({**VALID, "noise": {"zzzz": 1.0}})


def test_a_legacy_key_warns_once_per_process_naming_its_replacement():
    # A fresh interpreter: "once per process" counts from its start.
    code = (
        "import warnings\n"
        "from slungload.studies import scenario_from_dict\n"
        f"valid = {VALID!r}\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    for _ in range(3):\n"
        "        s = scenario_from_dict({**valid, 'controller': {'kind': 'lspi', 'kp_z': 8.0}})\n"
        "legacy = [w for w in caught if issubclass(w.category, FutureWarning)]\n"
        "print(len(legacy), s.controller_options.base.kp_z)\n"
        "print(legacy[0].message)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out[0] == "1 8.0"
    assert out[1] == ('[controller] kp_z is a legacy key: give the base\'s options in [controller.base] '
                      '(kind = "pd", kp_z = ...)')


def test_the_new_form_of_a_legacy_key_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)
        s = scenario_from_dict({**VALID, "controller": {"kind": "lspi", "base": {"kind": "pd", "kp_z": 8.0}}})
    assert s.controller_options.base.kp_z == 8.0


@pytest.mark.parametrize("schema, message", [
    (2, "schema = 2 is newer than this slungload reads (schema 1); upgrade slungload to read this file"),
    (1.5, "schema must be an integer >= 1, got 1.5"),
    ("1", "schema must be an integer >= 1, got '1'"),
    (0, "schema must be an integer >= 1, got 0"),
])
def test_a_scenario_of_a_newer_or_malformed_schema_is_refused_in_one_line(schema, message):
    with pytest.raises(ConfigError) as info:
        scenario_from_dict({**VALID, "schema": schema})
    assert str(info.value) == message


def test_schema_1_and_no_schema_read_the_same_and_the_resolved_scenario_names_its_schema():
    s = scenario_from_dict(VALID)
    assert scenario_from_dict({**VALID, "schema": 1}) == s
    assert s.to_dict()["schema"] == 1 and scenario_from_dict(s.to_dict()) == s


def test_a_study_of_a_newer_schema_is_refused_in_one_line(tmp_path):
    study = {"schema": 2, "name": "s", "controllers": ["pd"], "seeds": 1, "base": VALID}
    with pytest.raises(ConfigError) as info:
        study_from_dict(study, base_dir=tmp_path, source="s.toml")
    assert str(info.value) == ("s.toml: schema = 2 is newer than this slungload reads (schema 1); "
                               "upgrade slungload to read this file")
    assert study_from_dict({**study, "schema": 1}, base_dir=tmp_path, source="s.toml").name == "s"


def test_resolved_options_are_the_built_dataclasses():
    s = scenario_from_dict({**VALID, "controller": {"kind": "pid", "ki_z": 1.0}, "estimator": {"kind": "ukf"}})
    assert dataclasses.is_dataclass(s.controller_options) and s.controller_options.ki_z == 1.0
    assert type(s.estimator_options).__name__ == "UKFOptions"
    assert scenario_from_dict(s.to_dict()) == s
