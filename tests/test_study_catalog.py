"""The catalog studies load by name and hold what each is for (mismatch axes, seeds, roles)."""

from __future__ import annotations

import pytest

from slungload.studies.study import load_study, shipped_studies

CATALOG = ("cable-change", "headline", "load-mass", "noise", "sim-to-real", "structural", "wind")


def test_catalog_ships_every_study():
    assert set(CATALOG) <= set(shipped_studies())


@pytest.mark.parametrize("name", CATALOG)
def test_catalog_study_loads_and_compares_all_four_controllers(name):
    study = load_study(name)
    # The four kinds under their own names; other kinds and labelled variants may be there too.
    assert {"pd", "lspi", "lqr", "mpc"} <= {c.kind for c in study.controllers if c.label == c.kind}


@pytest.mark.parametrize("name", CATALOG)
def test_every_learning_entry_of_a_catalog_study_has_its_learning_off_row(name):
    study = load_study(name)
    labels = {c.label for c in study.controllers}
    assert all(c.label + ".off" in labels for c in study.controllers if c.learns)


def test_headline_sweeps_two_trajectories_cable_length_and_load_mass_with_at_least_10_seeds():
    study = load_study("headline")
    axes = {a.key: a.values for a in study.sweeps}
    assert [t["kind"] for t in axes["trajectory"]] == ["line", "figure8"]
    model = study.base["model"]
    cables = axes["plant.cable_length_m"]
    assert model["cable_length_m"] == 0.62 and (min(cables), max(cables)) == (0.4, 0.9)
    masses = axes["plant.load_mass_kg"]
    assert (min(masses), max(masses)) == (pytest.approx(0.5 * model["load_mass_kg"]),
                                          pytest.approx(2 * model["load_mass_kg"]))
    assert len(study.seeds) >= 10
    assert study.nominal["plant.cable_length_m"] == 0.62 and study.nominal["trajectory"]["kind"] == "line"


def test_headline_has_oracle_rows_that_are_not_baselines():
    oracles = [c for c in load_study("headline").controllers if c.oracle]
    assert {c.kind for c in oracles} >= {"lqr", "mpc"} and not any(c.baseline for c in oracles)


def test_headline_figure_eight_is_agile_and_within_the_tilt_limit():
    import math

    import numpy as np

    from slungload.plant import HUMMINGBIRD
    from slungload.trajectories import make_trajectory

    (table,) = [t for t in {a.key: a.values for a in load_study("headline").sweeps}["trajectory"]
                if t["kind"] == "figure8"]
    eight = make_trajectory(table)
    samples = [eight.sample(t) for t in np.arange(0.0, table["period_s"], 0.01)]
    speed = max(float(np.linalg.norm(s.vel)) for s in samples)
    accel = max(float(np.linalg.norm(s.acc[:2])) for s in samples)
    assert 1.5 <= speed <= 2.0
    assert math.degrees(math.atan2(accel, HUMMINGBIRD.gravity_mps2)) < HUMMINGBIRD.max_tilt_deg


def test_the_demo_runs_the_first_seeds_of_the_headline_as_a_study_of_its_own():
    full, demo = load_study("headline"), load_study("headline", first_seeds=3)
    assert demo.seeds == full.seeds[:3] and demo.controllers == full.controllers
    assert demo.source_text != full.source_text  # its folder cannot be resumed as the whole study
    demo_keys = {r.key: r.seed for r in demo.runs()}
    assert all(demo_keys[r.key] == r.seed for r in full.runs() if r.key in demo_keys)


@pytest.mark.parametrize("seeds", [0, -1])
def test_a_demo_seed_count_below_one_is_refused(seeds):
    from slungload.errors import ConfigError

    with pytest.raises(ConfigError, match="--seeds"):
        load_study("headline", first_seeds=seeds)


def test_sim_to_real_learns_then_replays_on_a_different_plant():
    study = load_study("sim-to-real")
    run = next(study.runs())
    assert study.protocol == "sim-to-real"
    assert run.replay["noise"]["latency_steps"] == 1 and "latency_steps" not in run.scenario.get("noise", {})


def _shortened(tables):
    if tables is None:
        return None
    tables = {**tables, "duration_s": 2.0, "settle_s": 1.0}
    if "events" in tables:
        tables["events"] = [{**event, "t_s": 1.0} for event in tables["events"]]
    return tables


@pytest.mark.parametrize("name", CATALOG)
def test_catalog_study_runs_every_controller_in_its_last_condition(name):
    import dataclasses

    from slungload.studies.executor import execute_run

    study = load_study(name)
    last = list(study.conditions())[-1]
    for spec in study.runs():
        if spec.condition != last or spec.seed_value != study.seeds[0]:
            continue
        short = dataclasses.replace(spec, scenario=_shortened(spec.scenario), replay=_shortened(spec.replay))
        outcome = execute_run(short)
        assert outcome.row["status"] == "ok", (spec.key, outcome.row["message"])


def test_structural_puts_each_effect_at_two_strengths_beside_the_nominal_flight():
    study = load_study("structural")
    (axis,) = study.sweeps
    assert axis.values[0] == "nominal" and study.nominal == {"effect": "nominal"}
    for effect in ("elastic cable", "command delay", "Dryden", "sensor latency", "load drag"):
        assert sum(name.startswith(effect) for name in axis.values) == 2, effect
    assert len(study.seeds) >= 10 and study.repeat >= 2
    assert not any(c.oracle for c in study.controllers)


@pytest.mark.slow
def test_every_structural_controller_flies_the_slackening_elastic_cable_to_an_outcome():
    """Each run ends ok or diverged (the fast figure eight is beyond some baselines, pid's
    swing passes 80 deg), never in an error."""
    import dataclasses

    from slungload.studies.executor import execute_run

    study = load_study("structural")
    for spec in study.runs():
        if dict(spec.condition)["effect"] != "elastic cable 1e3 N/m" or spec.seed_value != study.seeds[0]:
            continue
        short = dataclasses.replace(spec, scenario=_shortened(spec.scenario), repeat=2 if spec.repeat else None)
        outcome = execute_run(short)
        assert outcome.row["status"] in ("ok", "diverged"), (spec.key, outcome.row["message"])
