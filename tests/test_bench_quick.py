"""`slungload bench --quick`: every group runs on a reduced budget and reports each of its figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

import slungload
from slungload.bench import GROUPS, plant
from slungload.bench.controllers import ENTRIES
from slungload.bench.fidelity import OPTIONS
from slungload.bench.lspi import OPTION_VARIANTS
from slungload.bench.studies import QUICK, headline
from slungload.cli import main

EXPECTED = {
    "plant": ["sim_realtime_factor_pd", "sim_episode_s_pd", "sim_control_steps_per_s_pd",
              "sim_realtime_factor_pd_per_step", "sim_speedup_compiled_loop",
              "plant_stepper_us_rigid", "plant_stepper_us_elastic", "plant_stepper_elastic_over_rigid"],
    "estimation": [f"estimator_{kind}_update_us_{stat}" for kind in ("none", "kalman", "ukf", "ekf")
                   for stat in ("median", "mean")],
    "studies": ["study_headline_runs", "study_headline_wall_s", "study_headline_report_s", "study_workers2_speedup",
                "study_workers1_s_per_run", *(f"study_peak_rss_mb_{n}_runs" for n in QUICK.rss_runs)],
    "lspi": ["lspi_step_us", "lspi_step_us_paper_line", "lspi_agent_step_us_n27",
             *(f"lspi_step_us_{label}" for label in OPTION_VARIANTS)],
    "mpc": [f"mpc_{model}_N{n}_step_us_median" for model in ("linear", "nonlinear") for n in (10, 20, 40)]
           + [f"mpc_linear_{plugin}_step_us_median" for plugin in ("osqp", "proxqp", "qrqp")]
           + ["mpc_nonlinear_ipopt_step_us_median", "mpc_nonlinear_rti_step_us_median",
              "mpc_nonlinear_rti_feedback_us_median", "mpc_nonlinear_rti_median_over_ipopt_median",
              "mpc_nonlinear_rti_p99_over_ipopt_median", "mpc_nonlinear_cpu_rti_p99_over_ipopt_median"],
    "controllers": [f"controller_{entry.label}_step_us_{stat}" for entry in ENTRIES
                    for stat in ("median", "mean", "p99")],
    "env": [f"env_steps_per_s_{name}" for name in ("single_per_step", "single", "sync_vector_64", "batched_64")]
           + ["env_single_over_single_per_step", "env_batched_64_over_sync_vector_64",
              "env_batched_64_over_single_per_step"],
    "fidelity": ["fidelity_plant_step_us_default", "fidelity_episode_s_default",
                 *(f"fidelity_{figure}_{label}" for label in OPTIONS
                   for figure in ("plant_step_us", "plant_step_ratio", "episode_ratio"))],
}


@pytest.mark.slow
def test_quick_bench_runs_every_group_and_reports_each_of_its_figures(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(path)]) == 0
    printed = [line.split()[:2] for line in capsys.readouterr().out.splitlines()]
    figures = json.loads(path.read_text())
    assert figures["quick"] is True
    assert set(EXPECTED) == set(GROUPS)
    for group, keys in EXPECTED.items():
        for key in keys:
            assert [group, key] in printed, key
            assert math.isfinite(figures[key]) and figures[key] > 0.0, key


def test_the_quick_headline_study_flies_one_short_run_per_controller():
    study = headline(seeds=QUICK.headline_seeds, sizes=QUICK)
    assert study.n_runs == len(study.controllers)
    assert all(spec.scenario["duration_s"] == QUICK.duration_s for spec in study.runs())


def test_bench_help_offers_the_quick_mode(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    assert "--quick" in capsys.readouterr().out


def test_the_env_group_times_each_way_of_stepping_and_their_ratios():
    from slungload.bench import env

    figures = env.run(quick=True)
    for key in EXPECTED["env"]:
        assert math.isfinite(figures[key]) and figures[key] > 0.0, key
    assert figures["env_single_over_single_per_step"] == pytest.approx(
        figures["env_steps_per_s_single"] / figures["env_steps_per_s_single_per_step"])
    assert "cores" in figures["env_load_average"]


@pytest.mark.slow
def test_the_env_group_times_a_baseline_checkout_beside_this_one(monkeypatch):
    from slungload.bench import env

    root = Path(slungload.__file__).resolve().parent.parent
    monkeypatch.setenv(env.BASELINE_ENV, str(root))
    figures = env.run(quick=True)
    assert figures["env_steps_per_s_single_baseline"] > 0.0 and figures["env_single_over_single_baseline"] > 0.0
    assert f"imported {root / 'slungload'}" in figures["env_baseline"]


@pytest.mark.slow
def test_the_plant_group_times_a_baseline_checkout_beside_this_one(monkeypatch):
    root = Path(slungload.__file__).resolve().parent.parent
    monkeypatch.setenv(plant.BASELINE_ENV, str(root))
    figures = plant.run(quick=True)
    assert figures["sim_speedup_vs_baseline"] > 0.0
    assert figures["sim_realtime_factor_pd_baseline"] > 0.0
    assert f"imported {root / 'slungload'}" in figures["sim_baseline"]
