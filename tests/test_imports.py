"""Layers import one way: each public subpackage, imported alone in a fresh interpreter,
loads none of the heavy modules of the layers above it, and no slungload module changes
the user's matplotlib backend."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("filterpy", "matplotlib", "casadi", "control", "tqdm", "slungload.estimation", "slungload.closed_loop",
         "slungload.studies")


def loaded_after_import(module: str, prelude: str = "", watched: tuple[str, ...] = HEAVY) -> list[str]:
    """Which of `watched` a fresh interpreter holds after ``import module``."""
    code = (f"{prelude}\nimport sys, json\nimport {module}\n"
            f"print(json.dumps([m for m in {watched!r} if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("module, allowed", [
    ("slungload.estimate", ()),
    ("slungload.state_interface", ()),
    ("slungload.metrics", ()),
    ("slungload.trace", ()),
    ("slungload.reference", ()),
    ("slungload.trajectories", ()),
    ("slungload.plant", ("casadi",)),
    ("slungload.controllers", ("casadi",)),
    ("slungload.estimation", ("casadi", "filterpy", "slungload.estimation")),
    ("slungload.estimation.evaluation", ("casadi", "filterpy", "slungload.estimation")),
    ("slungload.interop", ("casadi", "filterpy", "matplotlib", "control", "slungload.estimation")),
])
def test_a_layer_imports_nothing_from_the_layers_above_it(module, allowed):
    assert set(loaded_after_import(module)) <= set(allowed)


PARTS = ("casadi", "control", "filterpy", "matplotlib", "tqdm", "slungload.controllers", "slungload.estimation",
         "slungload.closed_loop", "slungload.studies.runner", "slungload.studies.scenario")


@pytest.mark.parametrize("module", ["slungload.studies", "slungload.studies.study_results",
                                    "slungload.studies.report"])
def test_reading_and_reporting_results_loads_no_controller_estimator_or_plotting_library(module):
    assert loaded_after_import(module, watched=PARTS) == []


def test_a_studies_name_loads_its_module_on_first_use():
    code = ("import sys, slungload.studies as s\nbefore = 'slungload.studies.runner' in sys.modules\n"
            "s.run_episode\nprint(before, 'slungload.studies.runner' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]


ALL_MODULES = ("slungload", "slungload.closed_loop", "slungload.plant", "slungload.controllers", "slungload.estimation",
               "slungload.interop", "slungload.testing",
               "slungload.studies", "slungload.studies.report", "slungload.studies.reproduce", "slungload.bench",
               "slungload.cli", "slungload.envs")


@pytest.mark.parametrize("module", ALL_MODULES)
def test_importing_slungload_leaves_the_users_matplotlib_backend_as_set(module):
    code = ("import matplotlib\nmatplotlib.use('svg')\n"
            f"import {module}\nprint(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "svg"
