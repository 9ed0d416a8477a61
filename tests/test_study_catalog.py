"""The catalog studies load by name and say what the issue asks of them."""

from __future__ import annotations

import pytest

from slungload.studies.study import load_study, shipped_studies

CATALOG = ("cable-change", "headline", "load-mass", "noise", "sim-to-real", "wind")


def test_catalog_ships_every_study():
    assert set(CATALOG) <= set(shipped_studies())


@pytest.mark.parametrize("name", CATALOG)
def test_catalog_study_loads_and_compares_all_four_controllers(name):
    study = load_study(name)
    # The four kinds under their own names; labelled variants (headline's "lspi-z") may follow.
    assert [c.kind for c in study.controllers if c.label == c.kind] == ["pd", "lspi", "lqr", "mpc"]


def test_headline_is_cable_mismatch_with_a_062_m_model_and_10_seeds():
    study = load_study("headline")
    (axis,) = study.sweeps
    assert axis.key == "plant.cable_length_m" and min(axis.values) == 0.4 and max(axis.values) == 0.9
    assert study.base["model"]["cable_length_m"] == 0.62 and len(study.seeds) == 10
    assert study.nominal == {"plant.cable_length_m": 0.62}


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
