"""Scenarios, the episode runner, studies, reports and their output files (and,
re-exported, the trajectories of `slungload.trajectories` and the metrics of
`slungload.metrics`).

Names resolve on first use (PEP 562), so that the reading and reporting side
(`slungload.studies.report`, `slungload.studies.study_results`) imports without the
runner and, through it, without the controllers and estimators.
"""

from __future__ import annotations

import importlib
from typing import Any

_SOURCES = {
    "slungload.studies.episode_files": ("write_episode", "write_metrics"),
    "slungload.studies.files": ("read_trace", "write_trace"),
    "slungload.metrics": ("METRIC_KEYS", "axis_errors", "episode_metrics", "failure", "swing_violation",
                          "vehicle_path_gap_m"),
    "slungload.studies.runner": ("TRACE_COLUMNS", "EpisodeResult", "episode_seeds", "run_episode",
                                 "shadow_episode"),
    "slungload.studies.scenario": ("Scenario", "load_scenario", "scenario_from_dict", "scenario_path",
                                   "shipped_scenarios"),
    "slungload.trajectories": ("TRAJECTORIES", "Circle", "Figure8", "Hover", "Line", "Lissajous", "Step",
                               "make_trajectory"),
}
_MODULE_OF = {name: module for module, names in _SOURCES.items() for name in names}

__all__ = sorted(_MODULE_OF)


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'slungload.studies' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
