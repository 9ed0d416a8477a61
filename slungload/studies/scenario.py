"""Scenario files (TOML; docs/conventions.md, "Scenario files (TOML)"): parse, validate, resolve and write back.

Every error is a `ConfigError` with one line naming the table and the key.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import tomli_w

from slungload.config import from_mapping
from slungload.controllers import Controller, ControllerContext, check_controller_kind, make_controller
from slungload.errors import ConfigError
from slungload.estimation import Estimator, EstimatorContext, check_estimator_kind, make_estimator
from slungload.plant import PRESETS, Plant, PlantEvent, PlantParams, SensorNoise, WindParams
from slungload.plant.params import field_names
from slungload.plant.simulator import inner_steps_per_control_step
from slungload.reference import Reference
from slungload.studies.shipped_files import resolve_toml, shipped_names
from slungload.trajectories import make_trajectory

__all__ = ["Scenario", "load_scenario", "scenario_from_dict", "scenario_path", "set_dotted", "shipped_scenarios"]

_TOP_LEVEL = {"name", "duration_s", "control_dt_s", "inner_dt_s", "seed", "settle_s"}
_TABLES = {"trajectory", "plant", "model", "noise", "wind", "events", "controller", "estimator", "randomize"}
_PLANT_EXTRA = {"preset", "initial_swing_deg", "initial_offset_m"}


@dataclass(frozen=True)
class Scenario:
    """A fully resolved scenario: every default filled in, every value checked.

    Build one with `load_scenario` (a file or a shipped name) or `scenario_from_dict`.
    `model` is what model-based controllers are told; it never follows `plant`.

    Attributes
    ----------
    name : str
        The scenario's name.
    duration_s, control_dt_s, inner_dt_s, settle_s : float
        Episode length, control period, integrator step and start of "after settle", s.
    seed : int
        The episode seed.
    trajectory : mapping
        The resolved ``[trajectory]`` table.
    plant : PlantParams
        The true vehicle and load.
    plant_preset : str
        The preset `plant` started from.
    initial_swing_deg : tuple of 2 float
        Initial swing about x and y, deg.
    initial_offset_m : tuple of 3 float
        Initial load offset from the reference's start, m.
    model : PlantParams
        What model-based controllers and estimators are told.
    model_preset : str
        The preset `model` started from.
    noise : SensorNoise
        Sensor noise, latency and dropout.
    wind : WindParams
        Mean wind and gusts.
    events : tuple of PlantEvent
        Mid-flight changes of the plant.
    controller_kind, estimator_kind : str
        The registered kinds.
    controller_options, estimator_options : mapping
        Their options.
    randomize : mapping
        ``[randomize]``: ``[plant]`` field to its ``(low, high)`` range, drawn per episode
        by the Gymnasium environment (`draw_plant`).
    """

    name: str
    duration_s: float
    control_dt_s: float
    inner_dt_s: float
    seed: int
    settle_s: float
    trajectory: Mapping[str, Any]
    plant: PlantParams
    plant_preset: str
    initial_swing_deg: tuple[float, float]
    initial_offset_m: tuple[float, float, float]
    model: PlantParams
    model_preset: str
    noise: SensorNoise
    wind: WindParams
    events: tuple[PlantEvent, ...]
    controller_kind: str
    controller_options: Mapping[str, Any]
    estimator_kind: str
    estimator_options: Mapping[str, Any] = field(default_factory=dict)
    randomize: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Number of control steps in the episode."""
        return int(round(self.duration_s / self.control_dt_s))

    def reference(self) -> Reference:
        """The load reference trajectory.

        Returns
        -------
        Reference
            The ``[trajectory]`` table's trajectory (positions in m, world frame).
        """
        return make_trajectory(self.trajectory)

    def build_plant(self) -> Plant:
        """The true plant, its load starting at the reference's start plus ``initial_offset_m``.

        Returns
        -------
        Plant
            A new plant with the ``[plant]``, ``[noise]``, ``[wind]`` and ``[[events]]`` settings.
        """
        start = self.reference().sample(0.0).pos + self.initial_offset_m
        return Plant(
            self.plant, control_dt_s=self.control_dt_s, inner_dt_s=self.inner_dt_s, noise=self.noise,
            wind=self.wind, events=self.events, initial_load_position_m=start,
            initial_swing_deg=self.initial_swing_deg,
        )

    def build_controller(self) -> Controller:
        """The controller, told the nominal `model` (never the true plant).

        Returns
        -------
        Controller
            A new controller of ``[controller]``'s kind and options.
        """
        return make_controller(self.controller_kind, self.controller_options,
                               ControllerContext(model=self.model, control_dt_s=self.control_dt_s))

    def build_estimator(self) -> Estimator:
        """The estimator, told the nominal `model` and the sensor noise settings.

        Returns
        -------
        Estimator
            A new estimator of ``[estimator]``'s kind and options.
        """
        return make_estimator(self.estimator_kind, self.estimator_options,
                              EstimatorContext(model=self.model, control_dt_s=self.control_dt_s, noise=self.noise))

    def draw_plant(self, rng: np.random.Generator) -> PlantParams:
        """The true plant with each ``[randomize]`` key drawn uniformly from its range.

        Parameters
        ----------
        rng : numpy.random.Generator
            One draw per key, in the keys' sorted order.

        Returns
        -------
        PlantParams
            `plant` with the drawn values (`plant` itself when there are none).
        """
        if not self.randomize:
            return self.plant
        drawn = {key: float(rng.uniform(*self.randomize[key])) for key in sorted(self.randomize)}
        try:
            return self.plant.replace(**drawn)
        except ValueError as exc:
            raise ConfigError(f"[randomize] the drawn plant {drawn} is not valid: "
                              f"{str(exc).replace('PlantParams.', '')}") from None

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with some fields changed.

        Parameters
        ----------
        **changes
            Field names and their new values (`dataclasses.replace`).

        Returns
        -------
        Scenario
            The changed copy.
        """
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as TOML-ready tables; `scenario_from_dict` reads it back.

        Returns
        -------
        dict
            Every table and key, defaults filled in.
        """
        out: dict[str, Any] = {
            "name": self.name, "duration_s": self.duration_s, "control_dt_s": self.control_dt_s,
            "inner_dt_s": self.inner_dt_s, "seed": self.seed, "settle_s": self.settle_s,
            "trajectory": _plain(dict(self.trajectory)),
            "plant": {"preset": self.plant_preset, **_params_table(self.plant),
                      "initial_swing_deg": list(self.initial_swing_deg),
                      "initial_offset_m": list(self.initial_offset_m)},
            "model": {"preset": self.model_preset, **_params_table(self.model)},
            "noise": dataclasses.asdict(self.noise),
            "wind": _plain(dataclasses.asdict(self.wind)),
            "controller": {"kind": self.controller_kind, **_plain(dict(self.controller_options))},
            "estimator": {"kind": self.estimator_kind, **_plain(dict(self.estimator_options))},
        }
        if self.randomize:
            out["randomize"] = {k: list(v) for k, v in self.randomize.items()}
        if self.events:
            out["events"] = [{k: v for k, v in dataclasses.asdict(e).items() if v is not None} for e in self.events]
        return out

    def write(self, path: str | Path) -> None:
        """Write the resolved scenario as TOML.

        Parameters
        ----------
        path : str or pathlib.Path
            The file to write.
        """
        Path(path).write_text(tomli_w.dumps(self.to_dict()))


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def _params_table(params: PlantParams) -> dict[str, Any]:
    return _plain(dataclasses.asdict(params))


def shipped_scenarios() -> tuple[str, ...]:
    """Names of the scenario files that ship with slungload.

    Returns
    -------
    tuple of str
        The names (without ``.toml``), sorted.
    """
    return shipped_names("scenarios")


def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file's path: an existing path, or the name of a shipped scenario.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A file path, or a name of `shipped_scenarios`.

    Returns
    -------
    pathlib.Path
        The file; neither raises `ConfigError` listing the shipped names.
    """
    return resolve_toml(name_or_path, "scenarios", "scenario file", "shipped")


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file (or a shipped scenario by name).

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A file path, or a name of `shipped_scenarios`.
    overrides : mapping, optional
        Dotted keys (``"plant.cable_length_m"``) and the values set before validation.

    Returns
    -------
    Scenario
        The validated scenario; bad input raises `ConfigError` naming the key.
    """
    path = scenario_path(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return scenario_from_dict(data, overrides)


def set_dotted(data: dict[str, Any], dotted_key: str, value: Any) -> None:
    """Set ``data['a']['b'] = value`` for ``dotted_key = 'a.b'``, creating tables on the way.

    Parameters
    ----------
    data : dict
        Nested tables, changed in place.
    dotted_key : str
        The key path, parts separated by dots.
    value : object
        The value to set.
    """
    *tables, last = dotted_key.split(".")
    node = data
    for name in tables:
        child = node.setdefault(name, {})
        if not isinstance(child, dict):
            raise ConfigError(f"{dotted_key!r}: {name!r} is not a table")
        node = child
    node[last] = value


def _number(table: str, key: str, value: Any, *, positive: bool = False, non_negative: bool = False) -> float:
    where = f"[{table}] {key}" if table else key
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ConfigError(f"{where} must be positive, got {value!r}")
    if non_negative and value < 0:
        raise ConfigError(f"{where} must be >= 0, got {value!r}")
    return float(value)


def _table(data: Mapping[str, Any], name: str) -> dict[str, Any]:
    value = data.get(name, {})
    if not isinstance(value, dict):
        raise ConfigError(f"[{name}] must be a table, got {value!r}")
    return dict(value)


def _params(table_name: str, table: dict[str, Any]) -> tuple[PlantParams, str]:
    preset = table.pop("preset", "hummingbird")
    if preset not in PRESETS:
        raise ConfigError(f"[{table_name}] preset: unknown preset {preset!r} (known: {', '.join(sorted(PRESETS))})")
    known = set(field_names())
    for key in table:
        if key not in known:
            extra = sorted(known | (_PLANT_EXTRA if table_name == "plant" else {"preset"}))
            raise ConfigError(f"[{table_name}] unknown key {key!r} (known: {', '.join(extra)})")
    changes: dict[str, Any] = {}
    for key, value in table.items():
        if key == "inertia_kgm2":
            if not isinstance(value, list) or len(value) != 3:
                raise ConfigError(f"[{table_name}] inertia_kgm2 must be a list of 3 numbers, got {value!r}")
            changes[key] = tuple(_number(table_name, key, v, positive=True) for v in value)
        else:
            changes[key] = _number(table_name, key, value)
    try:
        return PRESETS[preset].replace(**changes), preset
    except ValueError as exc:
        raise ConfigError(f"[{table_name}] {str(exc).replace('PlantParams.', '')}") from None


def _vector(table: str, key: str, value: Any, n: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise ConfigError(f"[{table}] {key} must be a list of {n} numbers, got {value!r}")
    return tuple(_number(table, key, v) for v in value)


def _randomize(data: Mapping[str, Any], plant: PlantParams) -> dict[str, tuple[float, float]]:
    """The ``[randomize]`` table: ``key = [low, high]`` for scalar ``[plant]`` fields, each
    end a valid plant with the other values as given."""
    scalar = [name for name in field_names() if name not in ("inertia_kgm2", "takeoff_mass_kg")]
    out: dict[str, tuple[float, float]] = {}
    for key, value in _table(data, "randomize").items():
        if key not in scalar:
            raise ConfigError(f"[randomize] unknown key {key!r} (known: the [plant] numbers {', '.join(scalar)})")
        low, high = _vector("randomize", key, value, 2)
        if low > high:
            raise ConfigError(f"[randomize] {key} = [{low}, {high}]: low must not exceed high")
        for end in (low, high):
            try:
                plant.replace(**{key: end})
            except ValueError as exc:
                raise ConfigError(f"[randomize] {key} = [{low}, {high}]: {str(exc).replace('PlantParams.', '')}") from None
        out[key] = (low, high)
    return out


def _kind_and_options(data: Mapping[str, Any], table: str, default_kind: str) -> tuple[str, dict[str, Any]]:
    options = _table(data, table)
    kind = options.pop("kind", default_kind)
    if not isinstance(kind, str):
        raise ConfigError(f"[{table}] kind must be a string, got {kind!r}")
    nested = options.pop(kind, None)
    if nested is not None:
        if not isinstance(nested, dict):
            raise ConfigError(f"[{table}.{kind}] must be a table, got {nested!r}")
        options.update(nested)
    return kind, options


def _timing(data: Mapping[str, Any]) -> tuple[float, float, float, int, float]:
    """``duration_s, control_dt_s, inner_dt_s, seed, settle_s`` from the top-level keys, checked."""
    if "duration_s" not in data:
        raise ConfigError("missing top-level key 'duration_s'")
    duration_s = _number("", "duration_s", data["duration_s"], positive=True)
    control_dt_s = _number("", "control_dt_s", data.get("control_dt_s", 0.02), positive=True)
    inner_dt_s = _number("", "inner_dt_s", data.get("inner_dt_s", 0.002), positive=True)
    try:
        inner_steps_per_control_step(control_dt_s, inner_dt_s)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    if duration_s < control_dt_s:
        raise ConfigError(f"duration_s ({duration_s}) must be at least control_dt_s ({control_dt_s})")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed!r}")
    settle_s = _number("", "settle_s", data.get("settle_s", 0.0), non_negative=True)
    if settle_s >= duration_s:
        raise ConfigError(f"settle_s ({settle_s}) must be below duration_s ({duration_s})")
    return duration_s, control_dt_s, inner_dt_s, seed, settle_s


def _events(data: Mapping[str, Any], duration_s: float) -> tuple[PlantEvent, ...]:
    """The ``[[events]]`` array, each event checked and within the episode."""
    raw_events = data.get("events", [])
    if not isinstance(raw_events, list):
        raise ConfigError("events must be an array of tables ([[events]])")
    events = []
    for i, event in enumerate(raw_events):
        if not isinstance(event, dict):
            raise ConfigError(f"[events #{i + 1}] must be a table, got {event!r}")
        if "t_s" not in event:
            raise ConfigError(f"[events #{i + 1}] missing key 't_s'")
        events.append(from_mapping(PlantEvent, event, f"events #{i + 1}"))
    for i, e in enumerate(events):
        if e.t_s > duration_s:
            raise ConfigError(f"[events #{i + 1}] t_s = {e.t_s} is after the end of the episode ({duration_s} s)")
    return tuple(events)


def _trajectory(data: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[trajectory]`` table with every key of its kind resolved."""
    trajectory = _table(data, "trajectory")
    if "kind" not in trajectory:
        raise ConfigError("[trajectory] missing key 'kind'")
    return {"kind": trajectory["kind"], **_plain(dataclasses.asdict(make_trajectory(trajectory)))}


def _initial_conditions(plant_table: dict[str, Any]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``initial_swing_deg`` (2,) and ``initial_offset_m`` (3,), taken out of `plant_table`."""
    initial_swing = _vector("plant", "initial_swing_deg", plant_table.pop("initial_swing_deg", [0.0, 0.0]), 2)
    if max(abs(s) for s in initial_swing) >= 80.0:
        raise ConfigError(f"[plant] initial_swing_deg must be within +-80 deg, got {list(initial_swing)}")
    initial_offset = _vector("plant", "initial_offset_m", plant_table.pop("initial_offset_m", [0.0, 0.0, 0.0]), 3)
    return initial_swing, initial_offset


def _wind(data: Mapping[str, Any]) -> WindParams:
    wind_table = _table(data, "wind")
    if "mean_mps" in wind_table:
        wind_table["mean_mps"] = _vector("wind", "mean_mps", wind_table["mean_mps"], 3)
    return from_mapping(WindParams, wind_table, "wind")


def scenario_from_dict(data: Mapping[str, Any], overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Validate scenario tables (as `tomllib` returns them) into a `Scenario`.

    Parameters
    ----------
    data : mapping
        The scenario's tables.
    overrides : mapping, optional
        Dotted keys (``"plant.cable_length_m"``, ``"seed"``) and the values set before
        validation, as a study's sweep does.

    Returns
    -------
    Scenario
        The validated scenario; bad input raises `ConfigError` naming the key.
    """
    data = copy.deepcopy(dict(data))
    for key, value in (overrides or {}).items():
        set_dotted(data, key, value)
    for key in data:
        if key not in _TOP_LEVEL | _TABLES:
            raise ConfigError(f"unknown top-level key {key!r} (known: {', '.join(sorted(_TOP_LEVEL | _TABLES))})")
    name = data.get("name", "scenario")
    if not isinstance(name, str):
        raise ConfigError(f"name must be a string, got {name!r}")
    duration_s, control_dt_s, inner_dt_s, seed, settle_s = _timing(data)

    resolved_trajectory = _trajectory(data)
    plant_table = _table(data, "plant")
    initial_swing, initial_offset = _initial_conditions(plant_table)
    plant, plant_preset = _params("plant", plant_table)
    model, model_preset = _params("model", _table(data, "model"))
    randomize = _randomize(data, plant)
    noise = from_mapping(SensorNoise, _table(data, "noise"), "noise")
    wind = _wind(data)
    events = _events(data, duration_s)

    controller_kind, controller_options = _kind_and_options(data, "controller", "pd")
    estimator_kind, estimator_options = _kind_and_options(data, "estimator", "none")
    # Kinds are checked here so a study fails on loading, not in its first run; options are
    # checked by each kind's factory when the part is built.
    check_controller_kind(controller_kind)
    check_estimator_kind(estimator_kind)

    return Scenario(
        name=name, duration_s=duration_s, control_dt_s=control_dt_s, inner_dt_s=inner_dt_s, seed=seed,
        settle_s=settle_s, trajectory=resolved_trajectory, plant=plant, plant_preset=plant_preset,
        initial_swing_deg=initial_swing, initial_offset_m=initial_offset,  # type: ignore[arg-type]
        model=model, model_preset=model_preset, noise=noise, wind=wind, events=events,
        controller_kind=controller_kind, controller_options=controller_options,
        estimator_kind=estimator_kind, estimator_options=estimator_options, randomize=randomize,
    )
