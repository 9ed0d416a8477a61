"""Which changes of a study file a study folder takes: only growth.

A folder built by one study file can be resumed with another whose study differs only
by added controllers, added seeds and added sweep values (each sweep axis keeps its key,
its place and every value, or case, it had): every recorded run is then a run of the
new study, with the same key, seed and scenario, and only the new cells run. Anything
else (a changed base, controller options, study seed, nominal condition, protocol, ...)
would make recorded runs disagree with the new study and is refused. The comparison is
of the two studies' manifests (`slungload.studies.results_store.write_manifest`), so
comments, layout and key order of the file do not count.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

__all__ = ["FIXED_FIELDS", "growth_difference"]

FIXED_FIELDS = ("study", "description", "study_seed", "protocol", "repeat", "swing_bound_deg", "stream_traces",
                "nominal", "base", "replay")
"""Manifest fields a study may not change and still extend its folder."""


def _text(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def _sweep_entries(axis: Mapping[str, Any]) -> list[str]:
    return [_text(entry) for entry in axis.get("cases", axis.get("values", []))]


def growth_difference(recorded: Mapping[str, Any], study: Mapping[str, Any]) -> str | None:
    """What keeps `study` from extending the folder that `recorded` describes.

    Parameters
    ----------
    recorded : mapping
        The folder's manifest (as read from ``manifest.json``).
    study : mapping
        The new study's manifest, as JSON would read it back.

    Returns
    -------
    str or None
        None when `study` equals `recorded` or only adds controllers, seeds or sweep values;
        else the first difference, in words.
    """
    controllers = {entry["label"]: _text(entry) for entry in study.get("controllers", [])}
    for entry in recorded.get("controllers", []):
        if entry["label"] not in controllers:
            return f"controller {entry['label']!r} is gone"
        if controllers[entry["label"]] != _text(entry):
            return f"controller {entry['label']!r} changed"
    seeds = set(study.get("seeds", []))
    for seed in recorded.get("seeds", []):
        if seed not in seeds:
            return f"seed {seed} is gone"
    axes, before = study.get("sweeps", []), recorded.get("sweeps", [])
    if [(a["key"], "cases" in a) for a in axes] != [(a["key"], "cases" in a) for a in before]:
        return (f"its sweep axes differ ({', '.join(a['key'] for a in before) or 'none'} before, "
                f"{', '.join(a['key'] for a in axes) or 'none'} now)")
    for old, new in zip(before, axes, strict=True):
        entries = set(_sweep_entries(new))
        for entry in _sweep_entries(old):
            if entry not in entries:
                return f"sweep {old['key']} lost or changed {entry}"
    for name in FIXED_FIELDS:
        if _text(recorded.get(name)) != _text(study.get(name)):
            return f"its {name} differs"
    return None
