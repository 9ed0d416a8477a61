"""Scenario files (TOML; docs/conventions.md, "Scenario files (TOML)"): parse, validate, resolve and write back.

Every error is a `ConfigError` with one line naming the table and the key.
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import tomli_w

from slungload.config import SCHEMA, check_schema, did_you_mean, from_mapping, table_error, to_table, unknown_key
from slungload.constraints import Checked, FieldError, at_least, check_value, nonnegative, positive, within
from slungload.controllers import CONTROLLERS, Controller, ControllerContext, controller_kind_of
from slungload.controllers.adaptation import wants_identification
from slungload.controllers.observation import check_identification
from slungload.controllers.policy import PolicyOptions
from slungload.errors import ConfigError
from slungload.estimation import ESTIMATORS, Estimator, EstimatorContext, EstimatorKind
from slungload.plant import PRESETS, DivergenceLimits, Plant, PlantEvent, PlantParams, SensorNoise, WindParams
from slungload.plant.params import field_names
from slungload.plant.simulator import command_delay_steps, inner_steps_per_control_step
from slungload.reference import Reference
from slungload.registry import PartKind
from slungload.studies.shipped_files import resolve_toml, shipped_names
from slungload.trajectories import make_trajectory

__all__ = ["Scenario", "load_scenario", "scenario_from_dict", "scenario_path", "set_dotted", "shipped_scenarios"]

_TOP_LEVEL = {"schema", "name", "duration_s", "control_dt_s", "inner_dt_s", "seed", "settle_s"}
_TABLES = {"trajectory", "plant", "model", "noise", "wind", "events", "controller", "estimator", "randomize"}
_PLANT_EXTRA = {"preset", "initial_swing_deg", "initial_offset_m"}


@dataclass(frozen=True)
class _Episode(Checked):
    """The top-level keys of a scenario (docs/conventions.md, "Scenario files (TOML)")."""

    duration_s: Annotated[float, positive()]
    name: str = "scenario"
    control_dt_s: Annotated[float, positive()] = 0.02
    inner_dt_s: Annotated[float, positive()] = 0.002
    seed: Annotated[int, at_least(0)] = 0
    settle_s: Annotated[float, nonnegative()] = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        # Relations: whole inner steps per control step, and the settle time inside the episode.
        inner_steps_per_control_step(self.control_dt_s, self.inner_dt_s)
        if self.duration_s < self.control_dt_s:
            raise ValueError(f"duration_s ({self.duration_s}) must be at least control_dt_s ({self.control_dt_s})")
        if self.settle_s >= self.duration_s:
            raise ValueError(f"settle_s ({self.settle_s}) must be below duration_s ({self.duration_s})")


@dataclass(frozen=True)
class _InitialConditions(Checked):
    """The ``[plant]`` keys that are not `PlantParams`: where the episode starts; a swing
    at or beyond the divergence limit would end it at the first step."""

    initial_swing_deg: Annotated[tuple[float, float], within(DivergenceLimits.max_swing_deg, "deg")] = (0.0, 0.0)
    initial_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)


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
    controller_options, estimator_options : object
        Their built options (e.g. `PDOptions`, `KalmanOptions`), every default filled
        in; a mapping given here (to the constructor or `replace`) is read as the kind's
        table. A kind registered with a plain factory, not a `slungload.registry.PartKind`
        (`ControllerKind`, `EstimatorKind`), has no options type: its options stay the table given.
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
    controller_options: Any
    estimator_kind: str
    estimator_options: Any = field(default_factory=dict)
    randomize: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "controller_options",
                           _resolved(CONTROLLERS.factory(self.controller_kind), self.controller_options, "controller"))
        object.__setattr__(self, "estimator_options",
                           _resolved(ESTIMATORS.factory(self.estimator_kind), self.estimator_options, "estimator"))
        estimator_kind = ESTIMATORS.factory(self.estimator_kind)
        if isinstance(estimator_kind, EstimatorKind):
            try:
                estimator_kind.check_sensors(self.estimator_options, self.noise)
            except ValueError as exc:
                raise ConfigError(f"[estimator] {exc}") from None
        if wants_identification(self.controller_options) and not self._estimator_identifies():
            raise ConfigError(f"[controller] adaptive = true needs an estimator that identifies the model, but "
                              f"[estimator] kind {self.estimator_kind!r} identifies nothing (Estimator.identifies)")
        if isinstance(self.controller_options, PolicyOptions) and self.controller_options.observation.identified:
            check_identification(self.controller_options.observation, self._estimator_identifies(), "controller",
                                 self.estimator_kind)

    def _estimator_identifies(self) -> tuple[str, ...]:
        """What ``[estimator]``'s kind identifies, read from its class when it is a
        `PartKind`, else from an estimator built for the purpose."""
        factory = ESTIMATORS.factory(self.estimator_kind)
        part = getattr(factory, "estimator", None) if isinstance(factory, PartKind) else None
        return tuple((part or self.build_estimator()).identifies)

    @property
    def steps(self) -> int:
        """Number of control steps in the episode."""
        return round(self.duration_s / self.control_dt_s)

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
        context = ControllerContext(model=self.model, control_dt_s=self.control_dt_s)
        return CONTROLLERS.build(self.controller_kind, self.controller_options, context)

    def build_estimator(self) -> Estimator:
        """The estimator, told the nominal `model` and the sensor noise settings.

        Returns
        -------
        Estimator
            A new estimator of ``[estimator]``'s kind and options.
        """
        context = EstimatorContext(model=self.model, control_dt_s=self.control_dt_s, noise=self.noise)
        return ESTIMATORS.build(self.estimator_kind, self.estimator_options, context)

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
            raise ConfigError(f"[randomize] the drawn plant {drawn} is not valid: {table_error('', exc)}") from None

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed.

        Parameters
        ----------
        **changes
            Field names and their new values (`dataclasses.replace`). A new
            ``controller_kind`` or ``estimator_kind`` without its options takes that
            kind's defaults; options given as a mapping are read as the kind's table.

        Returns
        -------
        Scenario
            The changed copy.
        """
        for part in ("controller", "estimator"):
            if f"{part}_kind" in changes and f"{part}_options" not in changes:
                changes[f"{part}_options"] = {}
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as TOML-ready tables; `scenario_from_dict` reads it back.

        Returns
        -------
        dict
            Every table and key, defaults filled in.
        """
        out: dict[str, Any] = {
            "schema": SCHEMA, "name": self.name, "duration_s": self.duration_s, "control_dt_s": self.control_dt_s,
            "inner_dt_s": self.inner_dt_s, "seed": self.seed, "settle_s": self.settle_s,
            "trajectory": _plain(dict(self.trajectory)),
            "plant": {"preset": self.plant_preset, **_params_table(self.plant),
                      "initial_swing_deg": list(self.initial_swing_deg),
                      "initial_offset_m": list(self.initial_offset_m)},
            "model": {"preset": self.model_preset, **_params_table(self.model)},
            "noise": dataclasses.asdict(self.noise),
            "wind": _plain(dataclasses.asdict(self.wind)),
            "controller": {"kind": self.controller_kind, **self.controller_table()},
            "estimator": {"kind": self.estimator_kind, **self.estimator_table()},
        }
        if self.randomize:
            out["randomize"] = {k: list(v) for k, v in self.randomize.items()}
        if self.events:
            out["events"] = [{k: v for k, v in dataclasses.asdict(e).items() if v is not None} for e in self.events]
        return out

    def controller_table(self) -> dict[str, Any]:
        """The ``[controller]`` keys (without ``kind``) that give `controller_options`.

        Returns
        -------
        dict
            Every key of the kind, at its resolved value (`slungload.config.to_table`; a
            base controller's options as a ``base`` table with its ``kind``).
        """
        return _options_table(self.controller_options)

    def estimator_table(self) -> dict[str, Any]:
        """The ``[estimator]`` keys (without ``kind``) that give `estimator_options`.

        Returns
        -------
        dict
            Every key of the kind, at its resolved value.
        """
        return _options_table(self.estimator_options)

    def write(self, path: str | Path) -> None:
        """Write the resolved scenario as TOML.

        Parameters
        ----------
        path : str or pathlib.Path
            The file to write.
        """
        Path(path).write_text(tomli_w.dumps(self.to_dict()))


def _resolved(factory: Any, options: Any, table: str) -> Any:
    """`options` built by the kind's options type when given as a table (and the kind has one)."""
    if not isinstance(factory, PartKind):
        return options
    if isinstance(options, Mapping):
        return factory.options_from_table(options, table)
    if type(options) is not factory.options:
        raise ConfigError(f"[{table}] options must be {factory.options.__name__} for this kind, got {options!r}")
    return options


def _options_table(options: Any) -> dict[str, Any]:
    if isinstance(options, Mapping):
        return _plain(dict(options))
    return to_table(options, kind_of=lambda base: controller_kind_of(base)[0])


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


def _table(data: Mapping[str, Any], name: str) -> dict[str, Any]:
    value = data.get(name, {})
    if not isinstance(value, dict):
        raise ConfigError(f"[{name}] must be a table, got {value!r}")
    return dict(value)


def _params(table_name: str, table: dict[str, Any]) -> tuple[PlantParams, str]:
    preset = table.pop("preset", "hummingbird")
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ConfigError(f"[{table_name}] preset: unknown preset {preset!r} (known: {', '.join(sorted(PRESETS))})")
    known = set(field_names())
    for key in table:
        if key not in known:
            raise unknown_key(table_name, key, known | (_PLANT_EXTRA if table_name == "plant" else {"preset"}))
    try:
        return PRESETS[preset].replace(**table), preset
    except ValueError as exc:
        raise table_error(table_name, exc) from None


def _randomize(data: Mapping[str, Any], plant: PlantParams) -> dict[str, tuple[float, float]]:
    """The ``[randomize]`` table: ``key = [low, high]`` for scalar ``[plant]`` fields, each
    end a valid plant with the other values as given."""
    # A delay must stay a whole number of inner steps, which a uniform draw is not; the cable model is a word.
    scalar = [name for name in field_names()
              if name not in ("inertia_kgm2", "takeoff_mass_kg", "command_delay_s", "cable_model")]
    out: dict[str, tuple[float, float]] = {}
    for key, value in _table(data, "randomize").items():
        if key not in scalar:
            raise ConfigError(f"[randomize] unknown key {key!r} (known: the [plant] numbers {', '.join(scalar)})"
                              f"{did_you_mean(key, scalar)}")
        try:
            low, high = check_value("randomize", key, tuple[float, float], value)
        except FieldError as exc:
            raise table_error("randomize", exc) from None
        if low > high:
            raise ConfigError(f"[randomize] {key} = [{low}, {high}]: low must not exceed high")
        for end in (low, high):
            try:
                plant.replace(**{key: end})
            except ValueError as exc:
                raise ConfigError(f"[randomize] {key} = [{low}, {high}]: {table_error('', exc)}") from None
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


def _episode(data: Mapping[str, Any]) -> _Episode:
    """The top-level keys, checked (`_Episode`)."""
    if "duration_s" not in data:
        raise ConfigError("missing top-level key 'duration_s'")
    return from_mapping(_Episode, {k: v for k, v in data.items() if k in _TOP_LEVEL and k != "schema"}, "")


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
    reference = make_trajectory(trajectory)
    if not dataclasses.is_dataclass(reference) or isinstance(reference, type):  # its fields are the resolved keys
        raise TypeError(f"trajectory kind {trajectory['kind']!r} made a {type(reference).__name__}, "
                        "not a dataclass instance")
    return {"kind": trajectory["kind"], **_plain(dataclasses.asdict(reference))}


def _initial_conditions(plant_table: dict[str, Any]) -> _InitialConditions:
    """``initial_swing_deg`` and ``initial_offset_m``, taken out of `plant_table`."""
    given: dict[str, Any] = {key: plant_table.pop(key) for key in ("initial_swing_deg", "initial_offset_m")
                             if key in plant_table}
    return from_mapping(_InitialConditions, given, "plant")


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
    tables: dict[str, Any] = copy.deepcopy(dict(data))
    for key, value in (overrides or {}).items():
        set_dotted(tables, key, value)
    check_schema(tables)
    for key in tables:
        if key not in _TOP_LEVEL | _TABLES:
            raise unknown_key("", key, _TOP_LEVEL | _TABLES)
    episode = _episode(tables)

    resolved_trajectory = _trajectory(tables)
    plant_table = _table(tables, "plant")
    initial = _initial_conditions(plant_table)
    plant, plant_preset = _params("plant", plant_table)
    try:
        command_delay_steps(plant.command_delay_s, episode.inner_dt_s)
    except ValueError as exc:
        raise ConfigError(f"[plant] {exc}") from None
    model, model_preset = _params("model", _table(tables, "model"))
    randomize = _randomize(tables, plant)
    noise = from_mapping(SensorNoise, _table(tables, "noise"), "noise")
    wind = from_mapping(WindParams, _table(tables, "wind"), "wind")
    events = _events(tables, episode.duration_s)
    # The parts' options are built with the Scenario, so a study fails on loading, not in its first run.
    controller_kind, controller_options = _kind_and_options(tables, "controller", "pd")
    estimator_kind, estimator_options = _kind_and_options(tables, "estimator", "none")

    return Scenario(
        name=episode.name, duration_s=episode.duration_s, control_dt_s=episode.control_dt_s,
        inner_dt_s=episode.inner_dt_s, seed=episode.seed, settle_s=episode.settle_s,
        trajectory=resolved_trajectory, plant=plant, plant_preset=plant_preset,
        initial_swing_deg=initial.initial_swing_deg, initial_offset_m=initial.initial_offset_m,
        model=model, model_preset=model_preset, noise=noise, wind=wind, events=events,
        controller_kind=controller_kind, controller_options=controller_options,
        estimator_kind=estimator_kind, estimator_options=estimator_options, randomize=randomize,
    )
