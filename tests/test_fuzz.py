"""Inputs that cannot crash it: every generated scenario table, study table and set of
`simulate` arguments either runs or is refused with a `ConfigError` / `ValueError` of one
line, never another exception.

The strategies start from a valid table and change one to three things: a known key set to
a value of the wrong type, out of range, non-finite or huge; an unknown key; a table that
is not a table; empty and huge sweeps and seed counts. The cases are fixed (the hypothesis
profile of tests/conftest.py: derandomized, no example database), 4,200 in all.
The regressions the search found are tests of their own here and in
tests/test_scenario_errors.py.
"""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from slungload.closed_loop import simulate
from slungload.config import table_keys
from slungload.controllers import CONTROLLERS
from slungload.errors import ConfigError
from slungload.estimation import ESTIMATORS
from slungload.plant import PlantEvent, SensorNoise, WindParams
from slungload.plant.params import field_names
from slungload.registry import PartKind
from slungload.studies import run_episode, scenario_from_dict
from slungload.studies.study import MAX_CONDITIONS, MAX_RUNS, study_from_dict
from slungload.trajectories import TRAJECTORIES

SLOW_IS_FINE = [HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large]

SCENARIO_CASES, STUDY_CASES, SIMULATE_CASES = 3000, 800, 400

# Numbers at and beyond every edge, the wrong types, and the values a table may hold.
EDGES = st.sampled_from([0, 1, -1, 3, 10**30, -(10**30), 0.0, -0.0, 1e-9, 1e-300, 1e300, 0.5, 2.0, 100.0, 1e6,
                         90.0, 180.0, math.nan, math.inf, -math.inf, True, False, "", "x", "pd", "hover", [], {}])
SCALARS = st.one_of(EDGES, st.floats(-1e3, 1e3), st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(-5, 50), st.text(max_size=4))
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=4),
                   st.dictionaries(st.sampled_from(["a", "kind", "x"]), SCALARS, max_size=2))
# A key's value: as often a plausible one (so that more tables fly) as one from the edges.
KEY_VALUES = st.one_of(VALUES, st.floats(0.05, 2.0), st.integers(1, 5),
                       st.lists(st.floats(0.0, 2.0), min_size=2, max_size=3))

PLANT_KEYS = list(field_names())
TOP_LEVEL = ["duration_s", "control_dt_s", "inner_dt_s", "seed", "settle_s", "name", "schema", "durration_s"]
TABLES = ["trajectory", "controller", "estimator", "plant", "model", "noise", "wind", "events", "randomize"]
REGISTRIES = {"trajectory": TRAJECTORIES, "controller": CONTROLLERS, "estimator": ESTIMATORS}


def _keys(table: str, kind: str) -> list[str]:
    if table in REGISTRIES:
        if kind not in REGISTRIES[table].kinds():
            return []
        factory = REGISTRIES[table].factory(kind)
        return sorted(table_keys(factory.options)) if isinstance(factory, PartKind) else []
    if table in ("plant", "model", "randomize"):
        extra = ["initial_swing_deg", "initial_offset_m"] if table == "plant" else []
        return PLANT_KEYS + ["preset"] + extra
    return sorted(table_keys(SensorNoise if table == "noise" else WindParams))


@st.composite
def scenario_tables(draw: st.DrawFn) -> dict:
    """A valid 0.1 s scenario of some trajectory, controller and estimator, then 1-3 changes."""
    data: dict = {"name": "fuzz", "duration_s": 0.1,
                  "trajectory": {"kind": draw(st.sampled_from(TRAJECTORIES.kinds()))},
                  "controller": {"kind": draw(st.sampled_from(CONTROLLERS.kinds()))},
                  "estimator": {"kind": draw(st.sampled_from(ESTIMATORS.kinds()))}}
    for _ in range(draw(st.integers(1, 3))):
        table = draw(st.sampled_from([""] + TABLES))
        if table == "":
            data[draw(st.sampled_from(TOP_LEVEL))] = draw(VALUES)
        elif draw(st.integers(0, 9)) == 0:
            data[table] = draw(VALUES)  # the whole table of a wrong type
        elif table == "events":
            if not isinstance(data.get("events", []), list):
                continue
            event = {"t_s": draw(st.one_of(EDGES, st.floats(0.0, 0.1)))}
            event[draw(st.sampled_from(sorted(table_keys(PlantEvent)) + ["when"]))] = draw(VALUES)
            data.setdefault("events", []).append(event)
        else:
            node = data.setdefault(table, {})
            if not isinstance(node, dict):
                continue
            kind = node.get("kind", "")
            known = _keys(table, kind) if isinstance(kind, str) else []
            node[draw(st.sampled_from(known + ["kind", "unknown_key"]))] = draw(KEY_VALUES)
    return data


def _refused(call) -> bool:
    """Run `call`; True when it raised a one-line ConfigError or ValueError (any other exception fails)."""
    try:
        call()
    except (ConfigError, ValueError) as exc:
        assert "\n" not in str(exc).strip(), f"a refusal of more than one line: {exc}"
        return True
    return False


@pytest.mark.slow  # 10-15 s: 3,000 tables, some 170 of them flown
@settings(max_examples=SCENARIO_CASES, suppress_health_check=SLOW_IS_FINE)
@given(scenario_tables())
def test_every_scenario_table_runs_or_is_refused_in_one_line(data):
    outcome: list = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # a legacy key the strategy may hit
        if _refused(lambda: outcome.append(scenario_from_dict(data))):
            event("refused on parsing")
            return
    scenario = outcome[0]
    if scenario.steps > 10:  # a valid change of duration or period: parsed, but too long to fly here
        event("parsed, too long to fly here")
        return
    if _refused(lambda: outcome.append(run_episode(scenario))):
        event("refused in flight")
    else:
        event("flown")
        assert 1 <= outcome[1].metrics["steps"] <= scenario.steps


BASE = {"duration_s": 0.1, "trajectory": {"kind": "hover"}}
SWEEP_KEYS = ["plant.cable_length_m", "plant.load_mass_kg", "noise.quad_position_std_m", "wind.mean_mps",
              "duration_s", "settle_s", "controller.kp_xy", "estimator.kind", "unknown.key", "", 3]


@st.composite
def sweeps(draw: st.DrawFn) -> list:
    """Sweep arrays: empty, a few axes of a few values, or axes whose grid is far beyond the limits."""
    shape = draw(st.sampled_from(["few", "huge", "empty values", "garbage"]))
    if shape == "garbage":
        return draw(st.one_of(VALUES, st.lists(VALUES, max_size=3)))
    axes = []
    for i in range(draw(st.integers(0, 3) if shape != "huge" else st.integers(4, 8))):
        if shape == "huge":
            values = [0.5 + 0.001 * j + i for j in range(draw(st.integers(20, 200)))]
        elif shape == "empty values":
            values = []
        else:
            values = draw(st.lists(st.one_of(st.floats(0.3, 1.0), SCALARS), min_size=1, max_size=3))
        axes.append({"key": draw(st.sampled_from(SWEEP_KEYS)) if shape != "huge" else f"plant.{PLANT_KEYS[i]}",
                     "values": values})
    return axes


CONTROLLER_ENTRIES = st.one_of(st.sampled_from(["pd", "pid", "lqr", "geometric", "nope"]),
                               st.fixed_dictionaries({"kind": st.sampled_from(["pd", "lqr", "lspi"])},
                                                     optional={"label": SCALARS, "oracle": VALUES,
                                                               "off_row": VALUES, "kp_xy": VALUES,
                                                               "estimator": VALUES}),
                               VALUES)


@st.composite
def study_tables(draw: st.DrawFn) -> dict:
    """A small study (base, controllers, seeds, sweeps), then 0-2 more changes."""
    data: dict = {"name": "fuzz", "base": copy.deepcopy(BASE),
                  "controllers": draw(st.one_of(st.lists(CONTROLLER_ENTRIES, max_size=3), VALUES)),
                  "seeds": draw(st.one_of(st.integers(-2, 4), st.sampled_from([10**7, 10**15, MAX_RUNS + 1]),
                                          st.lists(st.integers(-1, 5), max_size=4), VALUES)),
                  "sweep": draw(sweeps())}
    for _ in range(draw(st.integers(0, 2))):
        key = draw(st.sampled_from(["seed", "protocol", "replay", "nominal", "swing_bound_deg", "stream_traces",
                                    "description", "name", "schema", "base", "base.duration_s",
                                    "base.control_dt_s", "base.plant", "unknown"]))
        if key.startswith("base.") and isinstance(data["base"], dict):
            data["base"][key[5:]] = draw(VALUES)
        else:
            data[key] = draw(st.one_of(VALUES, st.just("sim-to-real"), st.just({"plant": {"load_mass_kg": 0.3}})))
    return data


@settings(max_examples=STUDY_CASES, suppress_health_check=SLOW_IS_FINE)
@given(study_tables())
def test_every_study_table_is_counted_or_refused_in_one_line_without_expanding_a_huge_sweep(data):
    outcome: list = []
    if _refused(lambda: outcome.append(study_from_dict(data))):
        event("refused")
        return
    event("parsed")
    study = outcome[0]
    assert study.n_runs <= MAX_RUNS and math.prod(len(axis.values) for axis in study.sweeps) <= MAX_CONDITIONS
    if study.n_runs <= 200:
        assert sum(1 for _ in study.runs()) == study.n_runs


def _parts():
    scenario = scenario_from_dict({"name": "fuzz", "duration_s": 0.1, "trajectory": {"kind": "line"}})
    return scenario.build_plant(), scenario.build_estimator(), scenario.build_controller(), scenario.reference()


# Valid durations stay under 0.2 s (flown here); the rest are refused before any step.
DURATIONS = st.one_of(st.floats(0.0, 0.2), st.sampled_from([1e7, 1e300, -0.1, math.nan, math.inf, "0.1", None, [0.1]]))
SEEDS = st.one_of(st.integers(0, 2**64), st.sampled_from([-1, 1.5, True, "0", None, np.int64(3), 2**200]))
SETTLES = st.one_of(st.floats(0.0, 1.0), st.sampled_from([-1.0, math.nan, math.inf, "0", None]))
CHUNKS = st.one_of(st.integers(1, 10), st.sampled_from([0, -3, 2.5, True, None, "8"]))
OBSERVERS = st.one_of(st.just(()), st.just((lambda *_: None,)), st.sampled_from([(3,), ("x",), [None]]))


@settings(max_examples=SIMULATE_CASES, suppress_health_check=SLOW_IS_FINE)
@given(DURATIONS, SEEDS, SETTLES, CHUNKS, OBSERVERS, st.booleans())
def test_every_set_of_simulate_arguments_flies_or_is_refused_in_one_line(duration_s, seed, settle_s, chunk_steps,
                                                                         observers, progress):
    plant, estimator, controller, reference = _parts()
    outcome: list = []
    options = {"progress": (lambda *_: None) if progress else None}
    if chunk_steps is not None:
        options["chunk_steps"] = chunk_steps
    if not _refused(lambda: outcome.append(simulate(plant, estimator, controller, reference, duration_s=duration_s,
                                                    seed=seed, settle_s=settle_s, observers=observers,
                                                    **options))):
        assert outcome[0].metrics["steps"] == len(outcome[0].trace["t"]) == round(duration_s / 0.02)


@pytest.mark.parametrize("seeds", [10**7, 10**15])
def test_a_huge_seed_count_is_refused_without_expanding_it(seeds):
    with pytest.raises(ConfigError, match=f"seeds = {seeds:,} is more than a study may run"):
        study_from_dict({"base": BASE, "controllers": ["pd"], "seeds": seeds})


def test_a_huge_sweep_is_refused_from_the_sizes_of_its_axes():
    axes = [{"key": f"plant.{key}", "values": [0.5 + 0.01 * j for j in range(100)]} for key in PLANT_KEYS[:5]]
    with pytest.raises(ConfigError, match=r"the sweeps make 100 x 100 x 100 x 100 x 100 = 10,000,000,000 conditions"):
        study_from_dict({"base": BASE, "controllers": ["pd"], "seeds": 1, "sweep": axes})


def test_runs_beyond_the_limit_are_refused_naming_the_count():
    axes = [{"key": "plant.cable_length_m", "values": [0.5 + 0.001 * j for j in range(200)]}]
    with pytest.raises(ConfigError, match=r"1 controllers x 200 conditions x 10,000 seeds = 2,000,000 runs"):
        study_from_dict({"base": BASE, "controllers": ["pd"], "seeds": 10_000, "sweep": axes})


def test_a_model_whose_lqr_has_no_gain_is_refused_in_one_line():
    scenario = scenario_from_dict({**BASE, "controller": {"kind": "lqi"}, "model": {"cable_length_m": 1e300}})
    with pytest.raises(ValueError, match=r"^no discrete LQR gain for this model and these weights: .*symmetric"):
        scenario.build_controller()
