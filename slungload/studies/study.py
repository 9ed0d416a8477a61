"""Study files (TOML; docs/conventions.md "Study files (TOML)"): parse, validate and expand into run specs.

A study names a base scenario, the controllers to compare, the seeds, and ``[[sweep]]``
axes that combine as a grid. A controller entry with ``oracle = true`` is built from each
run's true ``[plant]`` (the upper bound a perfect model reaches, never a baseline to
beat); every entry whose controller learns is followed by its identical base with
learning off (``<label>.off``, options plus ``learning = false``) unless the entry says
``off_row = false``. `Study.runs()` yields one `RunSpec` per controller x
condition x seed, lazily, each with a stable `RunSpec.key` and a seed derived from the
study seed and the run's condition and seed value (`numpy.random.SeedSequence`), so the
numbers depend neither on worker count nor on the order in which runs execute.

Every error is a `ConfigError` with one line naming the study file and the key.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slungload.config import check_schema, unknown_key
from slungload.controllers import controller_kinds
from slungload.controllers.policy import resolve_function_path, resolve_weights_path
from slungload.errors import ConfigError
from slungload.studies.results_store import format_value, run_folder, run_key
from slungload.studies.scenario import Scenario, scenario_from_dict, scenario_path, set_dotted
from slungload.studies.shipped_files import resolve_toml, shipped_names

__all__ = [
    "MAX_CONDITIONS", "MAX_RUNS", "OFF_SUFFIX", "PROTOCOLS", "SWING_BOUND_DEG", "ControllerSpec", "RunSpec", "Study",
    "SweepAxis",
    "condition_key", "derive_seed", "format_value", "load_study", "oracle_model", "shipped_studies",
    "study_from_dict", "study_path",
]

PROTOCOLS = ("episode", "sim-to-real")
"""``episode``: one episode per run. ``sim-to-real``: the controller learns one episode
on the base scenario (the simulation), is frozen, and is replayed on the base scenario
(what simulation predicts) and on the base plus ``[replay]`` plus the run's condition
(the "real", higher-fidelity plant); the run's metrics are those of the real replay.

Either protocol ``episode`` may be repeated: ``repeat = N`` flies each run of a controller
that learns across episodes (`Controller.learns_across_episodes`, with its learning on)
N times in a row, the same controller keeping what it learned, and judges flight N
(`slungload.studies.executor`)."""

_TOP_LEVEL = {"schema", "name", "description", "seed", "base", "controllers", "seeds", "sweep", "protocol", "replay",
              "nominal", "swing_bound_deg", "repeat", "stream_traces"}
_ENTRY_FLAGS = ("oracle", "off_row")  # study-level keys of a controller entry, not controller options
_ENTRY_ESTIMATOR = "estimator"  # a controller entry's own [estimator] table, not a controller option

SWING_BOUND_DEG = 15.0
"""Default ``swing_bound_deg``: the swing magnitude (deg) above which a run counts as
violating the swing constraint. 15 deg is the MPC's default ``max_swing_deg``
(`slungload.controllers.mpc.MPCOptions`) and about where the small-angle models of the
LQR and MPC stop holding (``sin(15 deg)`` is 1.2 % below 15 deg in rad)."""

MAX_RUNS = 1_000_000
"""The most runs (controllers x conditions x seeds) a study may have; counted from the
sizes of its axes, never by expanding them."""

MAX_CONDITIONS = 10_000
"""The most sweep conditions (the product of the axes' lengths) a study may have: each
is built for every controller before any run starts (the headline study's 30 x 19
take 2 s)."""

OFF_SUFFIX = ".off"
"""Label suffix of the learning-off companion of a learning controller entry."""
_SWEEP_KEYS = {"key", "values", "cases"}
_CASE_KEYS = {"name", "set"}
_SCENARIO_ROOTS = {"duration_s", "control_dt_s", "inner_dt_s", "settle_s", "trajectory", "plant", "model", "noise",
                   "wind", "events", "estimator"}


@dataclass(frozen=True)
class ControllerSpec:
    """One compared controller: its registered `kind`, its `options` (the ``[controller]``
    table of each run's scenario) and a unique `label` used in ``runs.csv`` and figures.

    `oracle`: built from each run's true plant instead of ``[model]``. `learns`: the
    built controller learns (its ``learning`` attribute is True). `off_of`: for a
    learning-off companion, the label of the learning entry it mirrors. `estimator`: the
    entry's own ``[estimator]`` table (with its ``kind``), which replaces the base's in
    this entry's runs; None: the base's.

    Attributes
    ----------
    label : str
        Unique name in ``runs.csv`` and figures.
    kind : str
        The registered controller kind.
    options : mapping
        The ``[controller]`` options.
    oracle : bool
        Built from each run's true plant.
    learns : bool
        The built controller learns.
    off_of : str or None
        For a learning-off companion, the learner's label.
    estimator : mapping or None
        The entry's own ``[estimator]`` table, ``kind`` included; None: the base's.
    """

    label: str
    kind: str
    options: Mapping[str, Any] = field(default_factory=dict)
    oracle: bool = False
    learns: bool = False
    off_of: str | None = None
    estimator: Mapping[str, Any] | None = None

    @property
    def baseline(self) -> bool:
        """A baseline to beat: neither an oracle nor a learner."""
        return not (self.oracle or self.learns)


@dataclass(frozen=True)
class SweepAxis:
    """One ``[[sweep]]`` axis: a dotted scenario key and the values it takes, or a named
    axis of cases, each setting several scenario keys at once.

    Attributes
    ----------
    key : str
        The dotted scenario key (``"plant.cable_length_m"``), or the axis's name when it
        has `cases`.
    values : tuple
        The values it takes, in file order (the case names for an axis of cases).
    cases : mapping or None
        Case name -> ``{dotted scenario key: value}`` it sets; None for a key's axis.
    """

    key: str
    values: tuple[Any, ...]
    cases: Mapping[str, Mapping[str, Any]] | None = None

    def overrides(self, value: Any) -> dict[str, Any]:
        """The scenario keys this axis sets when it takes `value`.

        Parameters
        ----------
        value : object
            One of `values`.

        Returns
        -------
        dict
            ``{dotted key: value}``: the case's settings, or ``{key: value}``.
        """
        return dict(self.cases[value]) if self.cases is not None else {self.key: value}

    @property
    def scenario_keys(self) -> tuple[str, ...]:
        """The dotted scenario keys the axis sets: `key`, or those of all its cases."""
        if self.cases is None:
            return (self.key,)
        return tuple(dict.fromkeys(k for settings in self.cases.values() for k in settings))


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs to run one controller x condition x seed.

    `scenario` holds the run's scenario tables (base, condition and controller applied;
    for an oracle its ``[model]`` is the run's true plant), `replay` the real plant's
    tables for the ``sim-to-real`` protocol (else None); `seed` is the derived episode
    seed, `seed_value` the study's seed entry it came from; `oracle`, `learns` and
    `off_of` are the controller entry's (`ControllerSpec`).

    Attributes
    ----------
    key : str
        The run key (condition, seed value and controller).
    controller : str
        The controller's label.
    condition : tuple of (str, object) pairs
        The sweep values.
    seed_value : int
        The study's seed entry.
    seed : int
        The derived episode seed (`derive_seed`).
    nominal : bool
        Whether the condition is the nominal one.
    protocol : str
        ``"episode"`` or ``"sim-to-real"``.
    scenario : mapping
        The run's scenario tables.
    replay : mapping or None
        The real plant's scenario tables (``sim-to-real`` only).
    swing_bound_deg : float
        The study's swing bound, deg.
    oracle, learns : bool
        The controller entry's roles.
    off_of : str or None
        The learner a learning-off companion mirrors.
    repeat : int or None
        Flights of a learner in this run (the study's ``repeat``); None: one episode.
    trace_folder : str or None
        The folder the run streams its ``trace.csv`` into as it flies (`run_study` sets it
        for a study with ``stream_traces``); None: the trace comes back as text.
    """

    key: str
    controller: str
    condition: tuple[tuple[str, Any], ...]
    seed_value: int
    seed: int
    nominal: bool
    protocol: str
    scenario: Mapping[str, Any]
    replay: Mapping[str, Any] | None = None
    swing_bound_deg: float = SWING_BOUND_DEG
    oracle: bool = False
    learns: bool = False
    off_of: str | None = None
    repeat: int | None = None
    trace_folder: str | None = None

    @property
    def folder(self) -> str:
        """The run's folder name under ``runs/`` (`run_folder` of its key)."""
        return run_folder(self.key)


@dataclass(frozen=True)
class Study:
    """A validated study. Build one with `load_study` or `study_from_dict`.

    Attributes
    ----------
    name : str
        The study's name.
    seed : int
        The study seed every run seed derives from.
    base : mapping
        The base scenario tables.
    controllers : tuple of ControllerSpec
        The compared controllers (learning-off companions included).
    seeds : tuple of int
        The seed entries of every cell.
    sweeps : tuple of SweepAxis
        The sweep axes.
    nominal : mapping
        The nominal value of each sweep key.
    protocol : str
        ``"episode"`` or ``"sim-to-real"``.
    replay : mapping or None
        What the real plant changes (``sim-to-real`` only), dotted keys.
    description : str
        Free text for the report.
    source : str
        Where the study came from.
    source_text : str
        The study file's text.
    swing_bound_deg : float
        The swing bound of the safety metrics, deg.
    repeat : int or None
        Flights per run of a controller that learns across episodes (``repeat``, >= 1; None:
        not given, one episode per run).
    stream_traces : bool
        Each run writes its ``trace.csv`` into its folder as it flies, in bounded memory
        (`slungload.trace_stream.TraceWriter`; the workers must see the study folder).
    """

    name: str
    seed: int
    base: Mapping[str, Any]
    controllers: tuple[ControllerSpec, ...]
    seeds: tuple[int, ...]
    sweeps: tuple[SweepAxis, ...]
    nominal: Mapping[str, Any]
    protocol: str = "episode"
    replay: Mapping[str, Any] | None = None
    description: str = ""
    source: str = ""
    source_text: str = ""
    swing_bound_deg: float = SWING_BOUND_DEG
    repeat: int | None = None
    stream_traces: bool = False

    @property
    def sweep_keys(self) -> tuple[str, ...]:
        """The dotted keys of the sweep axes, in file order."""
        return tuple(axis.key for axis in self.sweeps)

    def conditions(self) -> Iterator[tuple[tuple[str, Any], ...]]:
        """Every combination of sweep values (the grid).

        Yields
        ------
        tuple of (str, object) pairs
            ``((key, value), ...)`` in sweep order.
        """
        for values in itertools.product(*(axis.values for axis in self.sweeps)):
            yield tuple(zip(self.sweep_keys, values, strict=True))

    @property
    def n_runs(self) -> int:
        """Number of runs: controllers x conditions x seeds."""
        return len(self.controllers) * math.prod(len(a.values) for a in self.sweeps) * len(self.seeds)

    def runs(self) -> Iterator[RunSpec]:
        """The runs, lazily, controller-major (so early results cover every controller per condition).

        Yields
        ------
        RunSpec
            One per controller x condition x seed.
        """
        for condition in self.conditions():
            nominal = all(_same(value, self.nominal[key]) for key, value in condition)
            for seed_value in self.seeds:
                # sim-to-real: the condition is the real plant's only, so one seed learns the
                # same policy under every condition and the replays compare like with like.
                randomness = () if self.protocol == "sim-to-real" else condition
                seed = derive_seed(self.seed, condition_key(randomness, seed_value))
                for controller in self.controllers:
                    yield self.run_spec(controller, condition, seed_value, seed, nominal)

    def run_keys(self) -> Iterator[str]:
        """The run keys of `runs`, in its order, without building the runs' scenarios.

        Yields
        ------
        str
            One per controller x condition x seed (`run_key`).
        """
        for condition in self.conditions():
            for seed_value in self.seeds:
                for controller in self.controllers:
                    yield run_key(controller.label, condition, seed_value)

    def run_spec(self, controller: ControllerSpec, condition: tuple[tuple[str, Any], ...], seed_value: int, seed: int,
                 nominal: bool) -> RunSpec:
        """The run of `controller` under `condition` with one seed, as `runs` yields it.

        Parameters
        ----------
        controller : ControllerSpec
            One of `controllers`.
        condition : tuple of (str, value)
            The swept keys and their values (empty: the base).
        seed_value : int
            The episode seed.
        seed : int
            Its index in `seeds`.
        nominal : bool
            Whether `condition` is the nominal one.

        Returns
        -------
        RunSpec
            The run's key and its scenario tables (and replay under sim-to-real).
        """
        with_controller = _with_controller(self.base, controller)
        axes = {axis.key: axis for axis in self.sweeps}
        overrides = {k: v for key, value in condition for k, v in axes[key].overrides(value).items()}
        replay = None
        if self.protocol == "sim-to-real":
            scenario = with_controller
            replay = _apply(_apply(with_controller, self.replay or {}), overrides)
        else:
            scenario = _apply(with_controller, overrides)
        if controller.oracle:
            # The true plant of this run: the real plant's under sim-to-real, else the condition's.
            truth = oracle_model(replay if replay is not None else scenario)
            scenario["model"] = truth
            if replay is not None:
                replay["model"] = copy.deepcopy(truth)
        return RunSpec(key=run_key(controller.label, condition, seed_value), controller=controller.label,
                       condition=condition, seed_value=seed_value, seed=seed,
                       nominal=nominal, protocol=self.protocol, scenario=scenario, replay=replay,
                       swing_bound_deg=self.swing_bound_deg, oracle=controller.oracle, learns=controller.learns,
                       off_of=controller.off_of, repeat=self.repeat)


def oracle_model(tables: Mapping[str, Any]) -> dict[str, Any]:
    """A ``[model]`` table equal to the ``[plant]`` of scenario `tables`.

    Parameters
    ----------
    tables : mapping
        Scenario tables.

    Returns
    -------
    dict
        The plant's preset and parameters (its initial conditions are not model parameters).
    """
    plant = copy.deepcopy(dict(tables.get("plant", {})))
    for key in ("initial_swing_deg", "initial_offset_m"):
        plant.pop(key, None)
    return plant


def condition_key(condition: tuple[tuple[str, Any], ...], seed_value: int) -> str:
    """The part of a run key that fixes its randomness: the condition and the seed value.

    The controller is left out on purpose: every controller in a cell then meets the same
    sensor noise and gusts, which makes the comparison paired (common random numbers).

    Parameters
    ----------
    condition : tuple of (str, object) pairs
        The sweep values.
    seed_value : int
        The study's seed entry.

    Returns
    -------
    str
        ``key=value|...|seed=<seed_value>``.
    """
    return "|".join([*(f"{k}={format_value(v)}" for k, v in condition), f"seed={seed_value}"])


def derive_seed(study_seed: int, key: str) -> int:
    """An episode seed from the study seed and a run's key, via `numpy.random.SeedSequence`.

    The key's SHA-256 digest enters the entropy, so the seed is a pure function of
    ``(study_seed, key)``: no order, worker or process dependence.

    Parameters
    ----------
    study_seed : int
        The study's ``seed``.
    key : str
        The run's `condition_key`.

    Returns
    -------
    int
        The episode seed, a non-negative 63-bit integer.
    """
    words = np.frombuffer(hashlib.sha256(key.encode()).digest(), dtype=np.uint32)
    sequence = np.random.SeedSequence([study_seed, *words.tolist()])
    return int(sequence.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-12)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def _apply(tables: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    data = copy.deepcopy(dict(tables))
    for key, value in overrides.items():
        set_dotted(data, key, copy.deepcopy(value))
    return data


def _with_controller(base: Mapping[str, Any], controller: ControllerSpec) -> dict[str, Any]:
    data = copy.deepcopy(dict(base))
    data["controller"] = {"kind": controller.kind, **copy.deepcopy(dict(controller.options))}
    if controller.estimator is not None:
        data["estimator"] = copy.deepcopy(dict(controller.estimator))
    return data


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables as dotted keys (lists, including arrays of tables, stay whole)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, dotted + "."))
        else:
            out[dotted] = value
    return out


def _lookup(resolved: Mapping[str, Any], dotted: str) -> Any:
    node: Any = resolved
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def shipped_studies() -> tuple[str, ...]:
    """Names of the studies in the catalog (`slungload/studies/catalog/`).

    Returns
    -------
    tuple of str
        The names, sorted.
    """
    return shipped_names("catalog")


def study_path(name_or_path: str | Path) -> Path:
    """A study file's path: an existing path, or the name of a catalog study.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A file path, or a name of `shipped_studies`.

    Returns
    -------
    pathlib.Path
        The file; neither raises `ConfigError`.
    """
    return resolve_toml(name_or_path, "catalog", "study file", "catalog")


def load_study(name_or_path: str | Path, *, first_seeds: int | None = None) -> Study:
    """Read and validate a study file, or a catalog study by name.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A file path, or a name of `shipped_studies`.
    first_seeds : int, optional
        Keep only that many of the study's seeds, from the start (a quicker look, as
        `slungload demo` takes; the runs it has are those of the whole study, but its
        folder is another study's, so a whole-study run cannot resume it).

    Returns
    -------
    Study
        The validated study; bad input raises `ConfigError` naming the key.
    """
    path = study_path(name_or_path)
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path.name}: not valid TOML: {exc}") from None
    if first_seeds is not None:
        if isinstance(first_seeds, bool) or not isinstance(first_seeds, int) or first_seeds < 1:
            raise ConfigError(f"--seeds must be an integer >= 1, got {first_seeds!r}")
        try:
            seeds = _parse_seeds(data.get("seeds"))
        except ConfigError as exc:
            raise ConfigError(f"{path.name}: {exc}") from None
        if first_seeds < len(seeds):
            data["seeds"] = list(seeds[:first_seeds])
            data["description"] = (f"{data.get('description', '')} (This run: the first {first_seeds} of its "
                                   f"{len(seeds)} seeds.)").strip()
            text += f"\n# first {first_seeds} seeds\n"
    return study_from_dict(data, base_dir=path.parent, source=str(path), source_text=text)


def study_from_dict(data: Mapping[str, Any], *, base_dir: str | Path = ".", source: str = "<study>",
                    source_text: str = "") -> Study:
    """Validate study tables (as `tomllib` returns them) into a `Study`.

    Every condition x controller combination is validated as a scenario here, so a bad
    sweep value fails before any run starts.

    Parameters
    ----------
    data : mapping
        The study's tables.
    base_dir : str or pathlib.Path
        Resolves a ``base = "path.toml"`` given relative to the study file.
    source : str
        Where the tables came from (the manifest and messages name it).
    source_text : str
        The file's text (its hash goes into the manifest).

    Returns
    -------
    Study
        The validated study.
    """
    where = Path(source).name
    if not source_text:
        # No file text: the tables themselves identify the study (for the manifest's digest).
        source_text = json.dumps(data, sort_keys=True, default=str)
    try:
        return _parse(data, Path(base_dir), source, source_text)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _parse_header(data: Mapping[str, Any], source: str) -> tuple[str, str, int, str, float]:
    """The top-level scalars: name, description, seed, protocol and swing bound (deg)."""
    check_schema(data)
    for key in data:
        if key not in _TOP_LEVEL:
            raise unknown_key("", key, _TOP_LEVEL)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"name must be a non-empty string, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"description must be a string, got {description!r}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed!r}")
    protocol = data.get("protocol", "episode")
    if protocol not in PROTOCOLS:
        raise ConfigError(f"protocol must be one of {', '.join(PROTOCOLS)}, got {protocol!r}")
    swing_bound_deg = data.get("swing_bound_deg", SWING_BOUND_DEG)
    if (isinstance(swing_bound_deg, bool) or not isinstance(swing_bound_deg, (int, float))
            or not 0 < swing_bound_deg < 90):
        raise ConfigError(f"swing_bound_deg must be a number in (0, 90) deg, got {swing_bound_deg!r}")
    return name, description, seed, protocol, float(swing_bound_deg)


def _parse_replay(data: Mapping[str, Any], protocol: str) -> dict[str, Any] | None:
    """The flattened ``[replay]`` table of a sim-to-real study (None for other protocols)."""
    if protocol != "sim-to-real":
        if "replay" in data:
            raise ConfigError("[replay] is only used with protocol = 'sim-to-real'")
        return None
    raw = data.get("replay")
    if not isinstance(raw, dict) or not raw:
        raise ConfigError("protocol 'sim-to-real' needs a [replay] table: what the real plant changes")
    replay = _flatten(raw)
    for key in replay:
        _check_scenario_key("[replay]", key)
    return replay


def _parse_repeat(data: Mapping[str, Any], protocol: str) -> int | None:
    """``repeat``: flights per run of a learner, an integer >= 1 (None when not given)."""
    if "repeat" not in data:
        return None
    repeat = data["repeat"]
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise ConfigError(f"repeat must be an integer >= 1 (flights per run of a learner), got {repeat!r}")
    if protocol != "episode":
        raise ConfigError(f"repeat applies to protocol 'episode' only, not {protocol!r}")
    return repeat


def _parse_nominal(data: Mapping[str, Any], base: Mapping[str, Any], replay: Mapping[str, Any] | None,
                   sweeps: tuple[SweepAxis, ...]) -> dict[str, Any]:
    """The nominal value of every sweep axis: as ``[nominal]`` gives it, else the value the
    base scenario (with the replay's changes) describes, else the axis's first value."""
    resolved = _scenario(base, {}, "base").to_dict()
    nominal_raw = data.get("nominal", {})
    if not isinstance(nominal_raw, dict):
        raise ConfigError(f"nominal must be a table of sweep key = value, got {nominal_raw!r}")
    nominal_given = _flatten(nominal_raw)
    for key in nominal_given:
        if key not in {a.key for a in sweeps}:
            raise ConfigError(f"[nominal] {key!r} is not a sweep key (sweep keys: {', '.join(a.key for a in sweeps)})")
    replay_resolved = (_scenario(_apply(base, replay or {}), {}, "[replay]").to_dict() if replay else resolved)
    nominal: dict[str, Any] = {}
    for axis in sweeps:
        if axis.key in nominal_given:
            value = nominal_given[axis.key]
            if not any(_same(value, v) for v in axis.values):
                raise ConfigError(f"[nominal] {axis.key} = {value!r} is not among the sweep's values")
        else:
            base_value = _lookup(replay_resolved, axis.key)
            value = next((v for v in axis.values if base_value is not None and _same(v, base_value)), axis.values[0])
        nominal[axis.key] = value
    return nominal


def _check_every_condition_builds(study: Study) -> None:
    """Build each controller's scenario (and replay) under every condition, so that a bad
    combination is an error before any run starts."""
    for condition in study.conditions():
        label = ", ".join(f"{k} = {format_value(v)}" for k, v in condition) or "base"
        for controller in study.controllers:
            run = study.run_spec(controller, condition, study.seeds[0], 0, False)
            _scenario(run.scenario, {}, f"sweep {label}")
            if run.replay is not None:
                _scenario(run.replay, {}, f"replay with {label}")


def _parse(data: Mapping[str, Any], base_dir: Path, source: str, source_text: str) -> Study:
    name, description, seed, protocol, swing_bound_deg = _parse_header(data, source)
    stream_traces = data.get("stream_traces", False)
    if not isinstance(stream_traces, bool):
        raise ConfigError(f"stream_traces must be true or false, got {stream_traces!r}")
    if stream_traces and protocol != "episode":
        raise ConfigError(f"stream_traces is for protocol = 'episode' (the {protocol} protocol compares its "
                          "flights' traces in memory)")
    base = _parse_base(data, base_dir)
    controllers = _parse_controllers(data.get("controllers"), base_dir)
    seeds = _parse_seeds(data.get("seeds"))
    sweeps = _parse_sweeps(data.get("sweep", []))
    _check_size(len(controllers), sweeps, len(seeds))
    _check_own_estimators(controllers, sweeps)
    replay = _parse_replay(data, protocol)
    repeat = _parse_repeat(data, protocol)
    if stream_traces and repeat is not None:
        raise ConfigError("stream_traces and repeat do not combine: a learner's repeated flights keep their traces "
                          "in memory")
    nominal = _parse_nominal(data, base, replay, sweeps)
    study = Study(name=name, seed=seed, base=base, controllers=_with_off_rows(base, controllers), seeds=seeds,
                  sweeps=sweeps, nominal=nominal, protocol=protocol, replay=replay, description=description,
                  source=source, source_text=source_text, swing_bound_deg=swing_bound_deg, repeat=repeat,
                  stream_traces=stream_traces)
    _check_size(len(study.controllers), sweeps, len(seeds))
    _check_every_condition_builds(study)
    return study


def _check_size(controllers: int, sweeps: tuple[SweepAxis, ...], seeds: int) -> None:
    """Refuse more than `MAX_CONDITIONS` conditions or `MAX_RUNS` runs, counted, not expanded."""
    conditions = math.prod(len(axis.values) for axis in sweeps)
    if conditions > MAX_CONDITIONS:
        sizes = " x ".join(str(len(axis.values)) for axis in sweeps)
        raise ConfigError(f"the sweeps make {sizes} = {conditions:,} conditions, more than {MAX_CONDITIONS:,} "
                          "(each is checked before any run starts): split the study")
    runs = controllers * conditions * seeds
    if runs > MAX_RUNS:
        raise ConfigError(f"{controllers} controllers x {conditions:,} conditions x {seeds:,} seeds = {runs:,} runs, "
                          f"more than {MAX_RUNS:,}: split the study")


def _build(base: Mapping[str, Any], controller: ControllerSpec) -> Any:
    try:
        return _scenario(_with_controller(base, controller), {}, "base").build_controller()
    except (ConfigError, ValueError) as exc:
        raise ConfigError(f"controller {controller.label!r}: {exc}") from None


def _with_off_rows(base: Mapping[str, Any], entries: list[tuple[ControllerSpec, bool]]) -> tuple[ControllerSpec, ...]:
    """Each entry built once (a bad option fails here, not in every run), marked `learns`
    when the built controller learns, and followed by its learning-off companion unless
    its ``off_row`` is false (or the study already lists that label)."""
    out: list[ControllerSpec] = []
    given = {spec.label for spec, _ in entries}
    for spec, off_row in entries:
        learns = getattr(_build(base, spec), "learning", False) is True
        spec = ControllerSpec(spec.label, spec.kind, spec.options, oracle=spec.oracle, learns=learns,
                              estimator=spec.estimator)
        out.append(spec)
        label = spec.label + OFF_SUFFIX
        if not (learns and off_row) or label in given:
            continue
        off = ControllerSpec(label, spec.kind, {**spec.options, "learning": False}, oracle=spec.oracle,
                             off_of=spec.label, estimator=spec.estimator)
        if getattr(_build(base, off), "learning", None) is not False:
            raise ConfigError(f"controller {spec.label!r} learns, but 'learning = false' does not turn it off: "
                              "give it off_row = false")
        out.append(off)
    return tuple(out)



def _scenario(tables: Mapping[str, Any], overrides: Mapping[str, Any], where: str) -> Scenario:
    try:
        return scenario_from_dict(tables, overrides)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _parse_base(data: Mapping[str, Any], base_dir: Path) -> dict[str, Any]:
    if "base" not in data:
        raise ConfigError("missing key 'base' (a scenario file path, a shipped scenario name, or a [base] table)")
    raw = data["base"]
    if isinstance(raw, str):
        candidate = base_dir / raw
        path = candidate if candidate.is_file() else scenario_path(raw)
        try:
            return tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"base {raw!r}: not valid TOML: {exc}") from None
    if isinstance(raw, dict):
        return copy.deepcopy(raw)
    raise ConfigError(f"base must be a scenario path or a [base] table, got {raw!r}")


def _parse_controllers(raw: Any, base_dir: Path) -> list[tuple[ControllerSpec, bool]]:
    """The entries, each with its ``off_row`` flag (add the learning-off companion); a
    policy's file (``function``, ``weights``) found in the study file's folder `base_dir`
    is named by its full path."""
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"controllers must be a non-empty list of kinds or tables, got {raw!r}")
    known = controller_kinds()
    specs: list[tuple[ControllerSpec, bool]] = []
    for i, entry in enumerate(raw):
        flags = {"oracle": False, "off_row": True}
        estimator = None
        if isinstance(entry, str):
            kind, label, options = entry, entry, {}
        elif isinstance(entry, dict):
            options = dict(entry)
            if _ENTRY_ESTIMATOR in options:
                estimator = _entry_estimator(i, options.pop(_ENTRY_ESTIMATOR))
            for flag in _ENTRY_FLAGS:
                value = options.pop(flag, flags[flag])
                if not isinstance(value, bool):
                    raise ConfigError(f"controllers #{i + 1} {flag} must be true or false, got {value!r}")
                flags[flag] = value
            kind = options.pop("kind", None)
            if not isinstance(kind, str):
                raise ConfigError(f"controllers #{i + 1} needs kind = \"...\", got {entry!r}")
            label = options.pop("label", kind)
            if not isinstance(label, str) or not re.fullmatch(r"[A-Za-z0-9_.+-]+", label):
                raise ConfigError(f"controllers #{i + 1} label must be letters, digits and _.+-, got {label!r}")
        else:
            raise ConfigError(f"controllers #{i + 1} must be a kind or a table, got {entry!r}")
        if kind not in known:
            raise ConfigError(f"controllers #{i + 1}: unknown controller kind {kind!r} (known: {', '.join(known)})")
        if label in {s.label for s, _ in specs}:
            raise ConfigError(f"controllers #{i + 1}: label {label!r} is used twice (give a table a distinct label)")
        if kind == "policy" and isinstance(options.get("function"), str):
            options["function"] = resolve_function_path(options["function"], base_dir)
        if kind == "policy" and isinstance(options.get("weights"), str):
            options["weights"] = resolve_weights_path(options["weights"], base_dir)
        specs.append((ControllerSpec(label=label, kind=kind, options=options, oracle=flags["oracle"],
                                     estimator=estimator), flags["off_row"]))
    return specs


def _entry_estimator(i: int, raw: Any) -> dict[str, Any]:
    """A controller entry's ``estimator``: a kind, or a table with its ``kind`` and options
    (checked when the entry's scenarios are built)."""
    if isinstance(raw, str):
        return {"kind": raw}
    if isinstance(raw, dict) and isinstance(raw.get("kind"), str):
        return copy.deepcopy(raw)
    raise ConfigError(f"controllers #{i + 1} estimator must be an estimator kind or a table with kind = \"...\", "
                      f"got {raw!r}")


def _check_own_estimators(controllers: list[tuple[ControllerSpec, bool]], sweeps: tuple[SweepAxis, ...]) -> None:
    """A sweep of the ``[estimator]`` table would override an entry's own estimator: refused."""
    swept = [key for axis in sweeps for key in axis.scenario_keys if key.split(".", 1)[0] == "estimator"]
    own = [spec.label for spec, _ in controllers if spec.estimator is not None]
    if swept and own:
        raise ConfigError(f"controller {own[0]!r} names its own estimator, which the sweep of {swept[0]!r} "
                          "would override: sweep the estimator or name it per entry, not both")


def _parse_seeds(raw: Any) -> tuple[int, ...]:
    if isinstance(raw, bool) or raw is None:
        raise ConfigError(f"seeds must be a count >= 1 or a list of integers >= 0, got {raw!r}")
    if isinstance(raw, int):
        if raw < 1:
            raise ConfigError(f"seeds must be a count >= 1 or a list of integers >= 0, got {raw!r}")
        if raw > MAX_RUNS:
            raise ConfigError(f"seeds = {raw:,} is more than a study may run ({MAX_RUNS:,} runs): split the study")
        return tuple(range(raw))
    if isinstance(raw, list) and raw and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in raw):
        if len(set(raw)) != len(raw):
            raise ConfigError(f"seeds lists a seed twice: {raw!r}")
        return tuple(raw)
    raise ConfigError(f"seeds must be a count >= 1 or a list of integers >= 0, got {raw!r}")


def _check_scenario_key(where: str, key: str) -> None:
    root = key.split(".", 1)[0]
    if root == "controller":
        raise ConfigError(f"{where} {key!r}: controllers are set by 'controllers', not swept")
    if root not in _SCENARIO_ROOTS:
        raise ConfigError(f"{where} key {key!r}: {root!r} is not a scenario table or key "
                          f"(known: {', '.join(sorted(_SCENARIO_ROOTS))})")


def _parse_sweeps(raw: Any) -> tuple[SweepAxis, ...]:
    if not isinstance(raw, list):
        raise ConfigError("sweep must be an array of tables ([[sweep]] with key and values)")
    axes: list[SweepAxis] = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict):
            raise ConfigError(f"[[sweep]] #{i + 1} must be a table")
        for key in entry:
            if key not in _SWEEP_KEYS:
                raise ConfigError(f"[[sweep]] #{i + 1} unknown key {key!r} (known: key, values, cases)")
        key, values = entry.get("key"), entry.get("values")
        if not isinstance(key, str) or not key:
            raise ConfigError(f"[[sweep]] #{i + 1} needs key = \"table.name\", got {key!r}")
        if key in {a.key for a in axes}:
            raise ConfigError(f"[[sweep]] {key} is swept twice")
        if "cases" in entry:
            axes.append(_parse_cases(key, entry))
            continue
        _check_scenario_key(f"[[sweep]] #{i + 1}", key)
        if not isinstance(values, list) or not values:
            raise ConfigError(f"[[sweep]] {key} values must be a non-empty list, got {values!r}")
        texts = [format_value(v) for v in values]
        if len(set(texts)) != len(texts):
            raise ConfigError(f"[[sweep]] {key} lists a value twice: {values!r}")
        axes.append(SweepAxis(key=key, values=tuple(values)))
    return tuple(axes)


def _parse_cases(key: str, entry: Mapping[str, Any]) -> SweepAxis:
    """An axis of named cases: ``key`` names it (not a scenario key), each case is a table
    ``{name = "...", set = {"plant.command_delay_s" = 0.02, ...}}``."""
    if "values" in entry:
        raise ConfigError(f"[[sweep]] {key} has both values and cases: give one")
    if "." in key or key in _SCENARIO_ROOTS:
        raise ConfigError(f"[[sweep]] {key!r} names an axis of cases, so it must be a plain name, not a scenario key")
    raw = entry["cases"]
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"[[sweep]] {key} cases must be a non-empty list of tables, got {raw!r}")
    cases: dict[str, dict[str, Any]] = {}
    for j, case in enumerate(raw):
        where = f"[[sweep]] {key} case #{j + 1}"
        if not isinstance(case, dict):
            raise ConfigError(f"{where} must be a table {{name = \"...\", set = {{...}}}}, got {case!r}")
        for name in case:
            if name not in _CASE_KEYS:
                raise ConfigError(f"{where} unknown key {name!r} (known: name, set)")
        label, settings = case.get("name"), case.get("set", {})
        if not isinstance(label, str) or not label:
            raise ConfigError(f"{where} needs name = \"...\", got {label!r}")
        if label in cases:
            raise ConfigError(f"[[sweep]] {key} names case {label!r} twice")
        if not isinstance(settings, dict):
            raise ConfigError(f"{where} set must be a table of dotted scenario keys, got {settings!r}")
        for dotted in settings:
            _check_scenario_key(where, dotted)
        cases[label] = dict(settings)
    return SweepAxis(key=key, values=tuple(cases), cases=cases)
