"""Study files: parsing, validation messages, expansion into runs and seed derivation."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from slungload.errors import ConfigError
from slungload.studies.study import derive_seed, load_study, study_from_dict

TINY = """
name = "tiny"
seed = 3
controllers = ["pd", {kind = "pd", label = "pd-stiff", kp_xy = 6.0}]
seeds = 2

[base]
duration_s = 1.0
settle_s = 0.5
[base.trajectory]
kind = "hover"
position = [0.0, 0.0, 1.0]
[base.noise]
quad_position_std_m = 0.01

[[sweep]]
key = "plant.cable_length_m"
values = [0.5, 0.62, 0.8]

[[sweep]]
key = "estimator.kind"
values = ["none"]
"""


def tiny(**changes):
    data = tomllib.loads(TINY)
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


def parse_error(data) -> str:
    with pytest.raises(ConfigError) as info:
        study_from_dict(data, source="tiny.toml")
    message = str(info.value)
    assert "\n" not in message
    return message


def test_grid_expands_to_controllers_times_conditions_times_seeds():
    study = study_from_dict(tiny())
    runs = list(study.runs())
    assert study.n_runs == len(runs) == 2 * 3 * 1 * 2
    assert len({r.key for r in runs}) == len(runs)
    assert len({r.folder for r in runs}) == len(runs)


def test_run_scenario_carries_condition_and_controller_overrides():
    run = next(r for r in study_from_dict(tiny()).runs() if r.controller == "pd-stiff")
    assert run.scenario["plant"]["cable_length_m"] == 0.5
    assert run.scenario["controller"] == {"kind": "pd", "kp_xy": 6.0}
    assert run.key == "pd-stiff|plant.cable_length_m=0.5|estimator.kind=none|seed=0"


def test_nominal_condition_is_the_one_the_base_describes():
    study = study_from_dict(tiny())
    assert study.nominal == {"plant.cable_length_m": 0.62, "estimator.kind": "none"}
    nominal = {r.condition for r in study.runs() if r.nominal}
    assert nominal == {(("plant.cable_length_m", 0.62), ("estimator.kind", "none"))}


def test_seed_count_and_seed_list():
    assert study_from_dict(tiny(seeds=3)).seeds == (0, 1, 2)
    assert study_from_dict(tiny(seeds=[5, 9])).seeds == (5, 9)


def test_derived_seed_is_a_pure_function_of_study_seed_and_key():
    assert derive_seed(3, "a|seed=0") == derive_seed(3, "a|seed=0")
    assert len({derive_seed(3, "a|seed=0"), derive_seed(4, "a|seed=0"), derive_seed(3, "a|seed=1")}) == 3
    expected = np.random.SeedSequence([3, *np.frombuffer(__import__("hashlib").sha256(b"a|seed=0").digest(),
                                                         dtype=np.uint32).tolist()])
    assert derive_seed(3, "a|seed=0") == int(expected.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def test_controllers_in_a_cell_share_their_seed():
    runs = [r for r in study_from_dict(tiny()).runs() if r.condition[0][1] == 0.8 and r.seed_value == 1]
    assert len(runs) == 2 and runs[0].seed == runs[1].seed


def test_unknown_top_level_key_is_named():
    assert "unknown top-level key 'sweeps'" in parse_error(tiny(sweeps=[]))


def test_unknown_sweep_key_is_named():
    message = parse_error(tiny(sweep=[{"key": "plant.cable_length_m", "values": [0.5], "step": 1}]))
    assert message.startswith("tiny.toml: [[sweep]] #1 unknown key 'step'")


def test_sweep_of_an_unknown_table_is_named():
    assert "'plnt' is not a scenario table" in parse_error(
        tiny(sweep=[{"key": "plnt.cable_length_m", "values": [1.0]}]))


def test_bad_sweep_value_names_condition_and_key():
    message = parse_error(tiny(sweep=[{"key": "plant.cable_length_m", "values": [0.5, -0.2]}]))
    assert "plant.cable_length_m = -0.2" in message and "cable_length_m" in message and "positive" in message


def test_unknown_parameter_in_a_sweep_is_named():
    message = parse_error(tiny(sweep=[{"key": "plant.cable_len", "values": [0.5]}]))
    assert "[plant] unknown key 'cable_len'" in message


def test_unknown_controller_kind_is_named():
    assert "unknown controller kind 'bangbang'" in parse_error(tiny(controllers=["pd", "bangbang"]))


def test_unknown_controller_option_is_named():
    assert "[controller] unknown key 'kp'" in parse_error(tiny(controllers=[{"kind": "pd", "kp": 1.0}]))


def test_duplicate_controller_label_is_refused():
    assert "label 'pd' is used twice" in parse_error(tiny(controllers=["pd", "pd"]))


@pytest.mark.parametrize("seeds", [0, -1, [1, 1], "ten", True, None])
def test_bad_seeds_are_refused(seeds):
    assert "seeds" in parse_error(tiny(seeds=seeds))


def test_missing_base_is_named():
    assert "missing key 'base'" in parse_error(tiny(base=None))


def test_sweeping_the_controller_is_refused():
    assert "controllers are set by 'controllers'" in parse_error(
        tiny(sweep=[{"key": "controller.kind", "values": ["pd"]}]))


def test_sim_to_real_needs_a_replay_table():
    assert "needs a [replay] table" in parse_error(tiny(protocol="sim-to-real"))


def test_unknown_protocol_is_named():
    assert "protocol must be one of" in parse_error(tiny(protocol="batch"))


def test_base_path_is_relative_to_the_study_file(tmp_path):
    (tmp_path / "scen.toml").write_text('duration_s = 1.0\n[trajectory]\nkind = "hover"\nposition = [0.0, 0.0, 1.0]\n')
    (tmp_path / "s.toml").write_text('controllers = ["pd"]\nseeds = 1\nbase = "scen.toml"\n')
    study = load_study(tmp_path / "s.toml")
    assert study.name == "s" and study.n_runs == 1 and study.base["duration_s"] == 1.0


def test_not_valid_toml_is_one_line(tmp_path):
    (tmp_path / "bad.toml").write_text("controllers = [\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML"):
        load_study(tmp_path / "bad.toml")


def test_unknown_study_name_lists_the_catalog():
    with pytest.raises(ConfigError, match="no study file 'nope'"):
        load_study("nope")


def test_sim_to_real_seeds_do_not_depend_on_the_real_plant_condition():
    study = study_from_dict(tiny(protocol="sim-to-real", replay={"noise": {"latency_steps": 1}}))
    seeds = {(r.controller, r.seed_value): set() for r in study.runs()}
    for r in study.runs():
        seeds[(r.controller, r.seed_value)].add(r.seed)
    assert all(len(s) == 1 for s in seeds.values())
    assert len({next(iter(s)) for s in seeds.values()}) == len(study.seeds)


# -- oracle entries and learning-off companions --------------------------------------------------
ROLES = """
name = "roles"
controllers = ["lqr", {kind = "lqr", label = "lqr-oracle", oracle = true}, "lspi"]
seeds = 1

[base]
duration_s = 1.0
[base.trajectory]
kind = "hover"
[base.model]
cable_length_m = 0.62

[[sweep]]
key = "plant.cable_length_m"
values = [0.4, 0.9]
"""


def roles_study(**changes):
    data = tomllib.loads(ROLES)
    data.update(changes)
    return study_from_dict(data, source="roles.toml")


def _built(run):
    from slungload.studies.scenario import scenario_from_dict

    return scenario_from_dict(run.scenario).build_controller()


def test_an_oracle_is_built_from_the_runs_true_plant_not_the_model():
    from slungload.controllers import LQRController
    from slungload.plant import HUMMINGBIRD

    for run in (r for r in roles_study().runs() if r.controller in ("lqr", "lqr-oracle")):
        cable = dict(run.condition)["plant.cable_length_m"]
        gains = _built(run).horizontal.K
        from_plant = LQRController(HUMMINGBIRD.replace(cable_length_m=cable), 0.02).horizontal.K
        from_model = LQRController(HUMMINGBIRD.replace(cable_length_m=0.62), 0.02).horizontal.K
        assert not np.allclose(from_plant, from_model)
        np.testing.assert_array_equal(gains, from_plant if run.oracle else from_model)


def test_an_oracle_model_drops_the_plants_initial_conditions():
    from slungload.studies.study import oracle_model

    tables = {"plant": {"preset": "hummingbird", "cable_length_m": 0.4, "initial_swing_deg": [5.0, 0.0],
                        "initial_offset_m": [0.1, 0.0, 0.0]}}
    assert oracle_model(tables) == {"preset": "hummingbird", "cable_length_m": 0.4}


def test_a_learning_entry_is_followed_by_its_identical_base_with_learning_off():
    study = roles_study()
    assert [c.label for c in study.controllers] == ["lqr", "lqr-oracle", "lspi", "lspi.off"]
    learner, off = study.controllers[2:]
    assert learner.learns and not off.learns and off.off_of == "lspi"
    assert dict(off.options) == {**learner.options, "learning": False} and off.kind == learner.kind


def test_the_off_row_commands_exactly_what_the_learner_would_with_learning_off():
    from slungload.studies.runner import run_episode
    from slungload.studies.scenario import scenario_from_dict

    runs = {r.controller: r for r in roles_study().runs() if r.seed_value == 0 and
            dict(r.condition)["plant.cable_length_m"] == 0.4}
    learner = _built(runs["lspi"])
    learner.learning = False
    off_scenario = scenario_from_dict(runs["lspi.off"].scenario)
    with_off = run_episode(off_scenario, seed=runs["lspi.off"].seed)
    by_hand = run_episode(off_scenario, controller=learner, seed=runs["lspi"].seed)
    np.testing.assert_array_equal(with_off.trace["cmd_x"], by_hand.trace["cmd_x"])
    np.testing.assert_array_equal(with_off.trace["cmd_z"], by_hand.trace["cmd_z"])


def test_off_row_false_leaves_the_companion_out():
    study = roles_study(controllers=[{"kind": "lspi", "off_row": False}])
    assert [c.label for c in study.controllers] == ["lspi"]


def test_non_learning_entries_get_no_off_row_and_are_baselines():
    study = roles_study()
    assert [c.label for c in study.controllers if c.baseline] == ["lqr", "lspi.off"]


@pytest.mark.parametrize("flag", ["oracle", "off_row"])
def test_an_entry_flag_that_is_not_a_boolean_is_named(flag):
    message = parse_error(tiny(controllers=[{"kind": "pd", flag: "yes"}]))
    assert flag in message and "true or false" in message


@pytest.mark.parametrize("bound", [0.0, -5.0, 95.0, "wide", float("nan")])
def test_a_bad_swing_bound_is_named(bound):
    assert "swing_bound_deg" in parse_error(tiny(swing_bound_deg=bound))
