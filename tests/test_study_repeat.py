"""The study protocol ``repeat = N``: a learner keeps its state across N flights of a run and is
judged on flight N, every flight's error reported; other controllers fly the judged flight alone;
a study without ``repeat`` is recorded exactly as before."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from slungload.cli import main
from slungload.controllers import CONTROLLERS, Controller
from slungload.errors import ConfigError
from slungload.studies import run_episode, scenario_from_dict
from slungload.studies.executor import carries_learning, execute_run, flight_seeds, run_study
from slungload.studies.results_store import REPEAT_METRICS, read_manifest, read_rows, run_columns
from slungload.studies.study import study_from_dict

STUDY = """
name = "repeat"
seed = 5
repeat = 3
controllers = ["pd", {kind = "ilc", trial_duration_s = 30.0}, {kind = "lspi", label = "lspi"}]
seeds = 1

[base]
duration_s = 30.0
settle_s = 15.0
[base.trajectory]
kind = "figure8"
center = [0.0, 0.0, 1.0]
amplitude_m = 0.8
period_s = 12.0
[base.plant]
cable_length_m = 0.5
[base.noise]
load_position_std_m = 0.002
"""


def _study(text: str = STUDY, **changes):
    data = tomllib.loads(text)
    data.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del data[key]
    return study_from_dict(data)


@pytest.mark.parametrize("value", [0, -2, 1.5, True, "3"])
def test_a_repeat_that_is_not_a_positive_count_is_refused_in_one_line(value):
    with pytest.raises(ConfigError) as info:
        _study(repeat=value)
    message = str(info.value)
    assert message == f"<study>: repeat must be an integer >= 1 (flights per run of a learner), got {value!r}"


def test_repeat_0_on_the_command_line_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(STUDY.replace("repeat = 3", "repeat = 0"))
    assert main(["study", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == "slungload: error: bad.toml: repeat must be an integer >= 1 (flights per run of a learner), got 0\n"
    assert not (tmp_path / "out").exists()


def test_repeat_belongs_to_the_episode_protocol():
    with pytest.raises(ConfigError, match="repeat applies to protocol 'episode' only, not 'sim-to-real'"):
        _study(protocol="sim-to-real", replay={"plant": {"load_mass_kg": 0.06}})


def test_flight_n_has_the_runs_own_seed_and_the_others_are_derived_from_it():
    seeds = flight_seeds(123, 4)
    assert len(seeds) == 4 and seeds[-1] == 123 and len(set(seeds)) == 4
    assert seeds == flight_seeds(123, 4) and flight_seeds(123, 1) == (123,)


def _rows(study, tmp_path):
    run_study(study, tmp_path, progress=False)
    return {row["controller"]: row for row in read_rows(tmp_path / "runs.csv")}


def test_a_learner_flies_n_flights_keeping_its_state_and_is_judged_on_the_last(tmp_path):
    study = _study()
    rows = _rows(study, tmp_path)
    assert set(rows) == {"pd", "ilc", "ilc.off", "lspi", "lspi.off"}
    for label in ("ilc", "lspi"):
        errors = json.loads(rows[label]["flight_rms_errors_after_settle_m"])
        assert rows[label]["flights"] == "3" and len(errors) == 3
        assert float(rows[label]["rms_error_after_settle_m"]) == errors[-1]
    ilc_errors = json.loads(rows["ilc"]["flight_rms_errors_after_settle_m"])
    assert ilc_errors[-1] < ilc_errors[0] / 3, ilc_errors  # what flight 1 taught was kept
    # By hand: one controller, the flights' seeds, the last flight's error.
    spec = next(s for s in study.runs() if s.controller == "ilc")
    scenario = scenario_from_dict(spec.scenario)
    controller = scenario.build_controller()
    by_hand = [run_episode(scenario, controller=controller, seed=seed).metrics["rms_error_after_settle_m"]
               for seed in flight_seeds(spec.seed, 3)]
    assert by_hand == ilc_errors
    folder = tmp_path / "runs" / spec.folder
    assert sorted(p.name for p in folder.iterdir()) == ["flight1_metrics.json", "flight2_metrics.json",
                                                        "metrics.json", "trace.csv"]
    assert read_manifest(tmp_path)["repeat"] == 3


def test_a_controller_that_carries_nothing_flies_the_judged_flight_alone_as_without_repeat(tmp_path):
    rows = _rows(_study(), tmp_path / "repeat")
    plain = _rows(_study(repeat=None), tmp_path / "plain")
    for label in ("pd", "ilc.off", "lspi.off"):
        assert rows[label]["flights"] == "1"
        assert json.loads(rows[label]["flight_rms_errors_after_settle_m"]) == [
            float(plain[label]["rms_error_after_settle_m"])]
        same = [c for c in plain[label] if c not in ("run_key",)]
        assert all(rows[label][c] == plain[label][c] for c in same), label


def test_without_repeat_the_columns_and_the_manifest_are_those_of_before(tmp_path):
    study = _study(repeat=None)
    assert study.repeat is None and all(spec.repeat is None for spec in study.runs())
    assert run_columns(study.sweep_keys, study.protocol) == run_columns(study.sweep_keys, study.protocol, None)
    assert not set(REPEAT_METRICS) & set(run_columns(study.sweep_keys, study.protocol))
    run_study(study, tmp_path, progress=False)
    header = (tmp_path / "runs.csv").read_text().split("\n", 1)[0].split(",")
    assert header == list(run_columns(study.sweep_keys, "episode"))
    assert "repeat" not in read_manifest(tmp_path)


class _Counts(Controller):
    """Counts its episodes across resets; declares that its learning survives them or not."""

    name = "test-counts"

    def __init__(self, declares: bool):
        self.learns_across_episodes = declares
        self.learning = True
        self.episodes = 0

    def reset(self, rng):
        self.episodes += 1

    def act(self, t, estimate, reference):
        return np.zeros(3)

    def stats(self):
        return {"episodes_flown": self.episodes}


@pytest.mark.parametrize("declares, flights", [(True, 3), (False, 1)])
def test_the_runner_asks_the_controller_whether_it_carries_learning_not_its_kind(declares, flights):
    kind = f"test-counts-{declares}"
    counts = _Counts(declares)
    assert carries_learning(counts) is declares
    counts.learning = False
    assert not carries_learning(counts)
    with CONTROLLERS.registered(kind, lambda options, context: _Counts(declares)):
        study = _study(controllers=[{"kind": kind, "off_row": False}])
        spec = next(iter(study.runs()))
        outcome = execute_run(spec)
    assert outcome.row["status"] == "ok" and outcome.row["flights"] == flights
    assert outcome.row["extra"]["episodes_flown"] == flights
