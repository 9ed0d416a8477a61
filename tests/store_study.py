"""The tiny study of the results-store tests (tests/test_store_*.py): 2 controllers x 3
cable lengths x 4 seeds = 24 runs of a 1 s flight (about 40 ms each), and its folder."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from slungload.studies.study import Study, study_from_dict

STUDY = """
name = "store-test"
seed = 5
controllers = ["pd", {kind = "pd", label = "pd-stiff", kp_xy = 6.0}]
seeds = 4

[base]
duration_s = 1.0
settle_s = 0.4
[base.trajectory]
kind = "line"
start = [-1.0, -1.0, 1.0]
end = [1.0, 1.0, 1.0]
period_s = 20.0
[base.noise]
quad_position_std_m = 0.01

[[sweep]]
key = "plant.cable_length_m"
values = [0.5, 0.62, 0.8]
"""


def tables(**changes: Any) -> dict[str, Any]:
    """The study's tables with top-level `changes`."""
    data = tomllib.loads(STUDY)
    data.update(changes)
    return data


def study(**changes: Any) -> Study:
    """The study with top-level `changes` (``sweep=[]``, ``seeds=2``, ...)."""
    data = tables(**changes)
    return study_from_dict(data, source="store-test.toml", source_text=repr(sorted(data.items())))


def row_lines(out: Path) -> list[str]:
    """The rows of ``out/runs.csv`` as text, sorted (their order is the processes')."""
    return sorted((out / "runs.csv").read_text().splitlines()[1:])
