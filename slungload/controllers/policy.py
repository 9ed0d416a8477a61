"""`kind = "policy"`: a controller from a Python callable, such as a policy trained elsewhere.

The callable maps an observation vector (`slungload.controllers.observation`: by default
the layout of `OBSERVATION_NAMES`, with ``observation = {...}`` a reference preview, the
load-error integral and the identified model beside it) to an action, as an agent does in
the Gymnasium environment `slungload.envs.SlungLoadEnv`, which flies this same controller
with the agent's action in place of the callable: a policy trained there runs in a study
with the same observation and the same action mapping. The action is either the world-frame acceleration command
(no base) or a bounded residual added to a base controller's command (``base = "pd"``
or any other kind); `PolicyOptions` holds both mappings and their bounds
(docs/conventions.md, "Policies and the Gymnasium environment"). The callable is a Python
function (``function = ...``) or a trained network's weights file (``weights = "file.npz"``,
`slungload.controllers.mlp`), which needs NumPy alone.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np

from slungload.config import from_mapping
from slungload.constraints import Checked, Constraint, options_table, positive
from slungload.controllers.base import Controller, ControllerBase
from slungload.controllers.mlp import MLPPolicy, load_mlp_policy
from slungload.controllers.observation import (
    OBSERVATION_BOUNDS,
    OBSERVATION_NAMES,
    ObservationOptions,
    PolicyObservation,
    observation_vector,
)
from slungload.controllers.registry import (
    ControllerKind,
    base_from_table,
    base_options,
    base_options_from_table,
    controller_kind_of,
    controller_kinds,
    register_controller,
)
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant.params import PlantParams
from slungload.reference import Reference, ReferenceSample
from slungload.trajectories import Hover

__all__ = ["OBSERVATION_BOUNDS", "OBSERVATION_NAMES", "Policy", "PolicyController", "PolicyOptions", "load_policy",
           "observation_vector", "policy_options", "probe_observation", "resolve_function_path",
           "resolve_weights_path", "zero_policy"]

Policy = Callable[[np.ndarray], Any]
"""``act(observation) -> action``: an observation vector (`PolicyObservation.names`) to an
action (3,), a function of the observation alone (a trained network is): the controller's
state is its base's and its observation's."""


def zero_policy(observation: np.ndarray) -> np.ndarray:
    """The action zero whatever the observation: the base's command alone, or (without a
    base) the command to hold the hover thrust.

    Parameters
    ----------
    observation : numpy.ndarray
        The observation (unused).

    Returns
    -------
    numpy.ndarray
        Zeros (3,).
    """
    return np.zeros(3)


_ZERO_POLICY = f"{__name__}:zero_policy"
_FUNCTION_SPEC = Constraint("be 'module:function' or 'path/to/file.py:function'", lambda v: ":" in v)
_WEIGHTS_SPEC = Constraint("name a .npz file", lambda v: v.endswith(".npz"))
_DEFAULT_OBSERVATION = ObservationOptions()


@dataclass(frozen=True)
class PolicyOptions(Checked):
    """Options of `PolicyController` (scenario ``[controller]`` keys of kind "policy"), which
    the Gymnasium environment's action takes as well. SI units.

    ``function``: the policy, ``"module:function"`` (an importable module) or
    ``"path/to/file.py:function"`` (a file, relative to the working directory; in a
    study, to the study file's folder when it is there); ``function`` may be a dotted
    attribute path (``"module:agent.act"``). Default: `zero_policy`.

    ``weights``: None, or a trained MLP's ``.npz`` file (`slungload.controllers.mlp`; a
    relative path found as ``function``'s file is) to act with in place of ``function``.
    Its observation layout and action box must be this controller's.

    ``observation``: what the policy observes (`ObservationOptions`; in a scenario a
    sub-table ``observation = {preview = true, ...}``); default the 25 entries of
    `OBSERVATION_NAMES`.

    ``base``: None (the action is the world-frame acceleration command, bounded by
    ``max_accel_mps2`` per axis) or another kind's options, e.g. ``PDOptions()`` (the
    action is a residual bounded by ``residual_limit_mps2`` per axis, added to that
    controller's command; the sum is clipped to the base's command limit); the base is
    built with the controller's model and control step. In a scenario (`policy_options`):
    ``base = "none"`` or a kind, with ``base_options``, or a ``[controller.base]`` table
    with ``kind`` and that kind's keys.

    ``normalize_action``: true (default) scales an action in ``[-1, 1]`` per axis by the
    bound (what Gymnasium's checker and most learning libraries expect); false takes the
    action in m/s^2 within ``[-bound, bound]``. An action outside its box is clipped to it.

    Why these defaults: 15 m/s^2 is the command limit every shipped controller has by
    default (the PD's ``max_accel_mps2``); a residual of 1 m/s^2 moves the PD base's
    vehicle set point by at most ``1 / kp_xy`` = 0.25 m horizontally, enough to correct
    what the PD base leaves (centimetres) without letting a poor policy swing the load
    far.
    """

    function: Annotated[str, _FUNCTION_SPEC] = _ZERO_POLICY
    base: Annotated[Any, base_options("policy", none=True)] = None
    max_accel_mps2: Annotated[float, positive()] = 15.0
    residual_limit_mps2: Annotated[float, positive()] = 1.0
    normalize_action: bool = True
    weights: Annotated[str | None, _WEIGHTS_SPEC] = None
    observation: Annotated[Any, options_table(ObservationOptions)] = _DEFAULT_OBSERVATION

    def __post_init__(self) -> None:
        super().__post_init__()
        # Relation: one source of actions.
        if self.weights is not None and self.function != _ZERO_POLICY:
            raise ValueError(f"give function or weights, not both (function = {self.function!r}, "
                             f"weights = {self.weights!r})")

    @property
    def command_limit_mps2(self) -> float:
        """The controller's bound on each command entry (m/s^2): ``max_accel_mps2`` without a
        base, the base's with one."""
        return self.max_accel_mps2 if self.base is None else self.base.command_limit_mps2

    @property
    def action_bound_mps2(self) -> float:
        """The bound (m/s^2) of each axis of the action: the residual's with a base, else the command's."""
        return self.max_accel_mps2 if self.base is None else self.residual_limit_mps2


def _file_module(path: Path) -> Any:
    name = "slungload_policy_" + hashlib.sha1(str(path).encode()).hexdigest()[:12]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ConfigError(f"[controller] function: {str(path)!r} is not a Python file")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 -- any failure of the user's file is a one-line bad input
        raise ConfigError(f"[controller] function: {str(path)!r} failed to load: {type(exc).__name__}: {exc}") from None
    return module


def _is_file(target: str) -> bool:
    return target.endswith(".py") or "/" in target or "\\" in target


def resolve_function_path(spec: str, folder: str | Path) -> str:
    """A policy spec with a relative file that exists in `folder` named by its full path
    (a study resolves its policies' files against the study file's folder).

    Parameters
    ----------
    spec : str
        ``"module:function"`` or ``"path/to/file.py:function"``.
    folder : str or pathlib.Path
        Where a relative file is looked for.

    Returns
    -------
    str
        The spec with the file's full path, or `spec` unchanged (a module, an absolute
        path, or a file not in `folder`).
    """
    target, _, attribute = spec.rpartition(":")
    if target and _is_file(target) and not Path(target).expanduser().is_absolute():
        candidate = Path(folder) / target
        if candidate.is_file():
            return f"{candidate.resolve()}:{attribute}"
    return spec


def resolve_weights_path(path: str, folder: str | Path) -> str:
    """A relative weights file that exists in `folder` named by its full path (as
    `resolve_function_path` does for a policy file).

    Parameters
    ----------
    path : str
        The ``weights`` option.
    folder : str or pathlib.Path
        Where a relative file is looked for.

    Returns
    -------
    str
        The full path, or `path` unchanged (absolute, or not in `folder`).
    """
    candidate = Path(folder) / path
    if not Path(path).expanduser().is_absolute() and candidate.is_file():
        return str(candidate.resolve())
    return path


def load_policy(spec: str) -> Policy:
    """The callable a policy spec names.

    Parameters
    ----------
    spec : str
        ``"module:function"`` or ``"path/to/file.py:function"`` (the function may be a
        dotted attribute path).

    Returns
    -------
    Policy
        The callable.

    Raises
    ------
    ConfigError
        One line naming what is wrong: no such file or module, no such attribute, not callable.
    """
    target, _, attribute = spec.rpartition(":")
    if not target or not attribute:
        raise ConfigError("[controller] function must be 'module:function' or 'path/to/file.py:function', "
                          f"got {spec!r}")
    if _is_file(target):
        path = Path(target).expanduser()
        if not path.is_file():
            raise ConfigError(f"[controller] function: no file {target!r}")
        obj = _file_module(path.resolve())
    else:
        try:
            obj = importlib.import_module(target)
        except ModuleNotFoundError as exc:
            raise ConfigError(f"[controller] function: no module named {exc.name!r} (for {spec!r})") from None
        except Exception as exc:  # noqa: BLE001 -- as for a file
            raise ConfigError(f"[controller] function: module {target!r} failed to import: "
                              f"{type(exc).__name__}: {exc}") from None
    for name in attribute.split("."):
        if not hasattr(obj, name):
            raise ConfigError(f"[controller] function: {target!r} has no attribute {attribute!r}")
        obj = getattr(obj, name)
    if not callable(obj):
        raise ConfigError(f"[controller] function: {spec!r} is not callable")
    return obj


class PolicyController(ControllerBase):
    """A controller whose command comes from a policy's action (module docstring).

    Parameters
    ----------
    model : the nominal plant (``[model]``), for a model-based base.
    control_dt_s : the control step (s), for the base.
    options : a `PolicyOptions`.
    policy : the callable to act with; default: the network ``options.weights`` holds, or the
        function ``options.function`` names, checked once on a hover observation
        (`probe_observation`) so that a wrong output fails when the controller is built.

    Attributes
    ----------
    observation : PolicyObservation
        What the policy observes (``options.observation``); the Gymnasium environment reads
        its observation from it.
    """

    name = "policy"

    def __init__(self, model: PlantParams, control_dt_s: float, options: PolicyOptions = PolicyOptions(),
                 policy: Policy | None = None) -> None:
        super().__init__(model, control_dt_s, options)
        self.base: Controller | None = None
        if options.base is not None:
            self.base = controller_kind_of(options.base)[1].controller(model, control_dt_s, options.base)
        self.observation = PolicyObservation(options.observation, model, self.control_dt_s)
        self._scale = options.action_bound_mps2 if options.normalize_action else 1.0
        self.action_limit = 1.0 if options.normalize_action else options.action_bound_mps2
        """Each axis of the action lies in ``[-action_limit, action_limit]`` (1, or m/s^2)."""
        self.action_mps2 = np.zeros(3)
        """The last action in m/s^2 (the residual with a base, else the command), after clipping."""
        if policy is None:
            if options.weights is not None:
                self._source = f"weights file {options.weights!r}"
                self.policy: Policy = self._network(options.weights)
            else:
                self._source = f"policy {options.function!r}"
                self.policy = load_policy(options.function)
            observation = probe_observation(model, self.observation)
            try:
                action = self.policy(observation)
            except Exception as exc:  # noqa: BLE001 -- the user's code failing is a one-line bad input
                raise ConfigError(f"[controller] {self._source} failed on a hover observation: "
                                  f"{type(exc).__name__}: {exc}") from None
            try:
                self._checked(action)
            except ValueError as exc:
                raise ConfigError(f"[controller] {exc} (on a hover observation)") from None
        else:
            self._source = "the action"
            self.policy = policy

    def _network(self, path: str) -> MLPPolicy:
        """The MLP of weights file `path`, refused in one line unless it takes this
        controller's observation and acts in its action box."""
        try:
            network = load_mlp_policy(path)
        except ValueError as exc:
            raise ConfigError(f"[controller] {exc}") from None
        where = f"[controller] weights file {path!r}"
        names, trained = self.observation.names, network.observation_names
        if len(trained) != len(names):
            raise ConfigError(f"{where} takes {len(trained)} observation entries (weight_0 has shape "
                              f"{network.layers[0][0].shape}), the observation options give {len(names)}")
        for i, (mine, theirs) in enumerate(zip(names, trained, strict=True)):
            if mine != theirs:
                raise ConfigError(f"{where} was trained on observation entry {i} {theirs!r}, this "
                                  f"observation's is {mine!r}")
        box = np.full(3, self.action_limit)
        if network.action_low.shape != (3,) or not (np.array_equal(network.action_low, -box)
                                                   and np.array_equal(network.action_high, box)):
            raise ConfigError(f"{where} acts in the box {network.action_low.tolist()} to "
                              f"{network.action_high.tolist()}, this controller's is {(-box).tolist()} to "
                              f"{box.tolist()} (normalize_action, residual_limit_mps2, max_accel_mps2)")
        return network

    @property
    def state_names(self) -> tuple[str, ...] | None:
        """The base's state names (none without a base) then the observation's
        (`PolicyObservation.state_names`); None when the base declares none."""
        base = () if self.base is None else self.base.state_names
        return None if base is None else tuple(base) + self.observation.state_names

    def get_state(self) -> np.ndarray:
        """The base's state then the observation's (`state_names`)."""
        if self.state_names is None:
            raise self._undeclared_state()
        base = np.zeros(0) if self.base is None else np.asarray(self.base.get_state(), dtype=float)
        return np.concatenate((base, self.observation.get_state()))

    def set_state(self, state: np.ndarray) -> None:
        """Replace the base's state and the observation's by `state` (laid out as `get_state`).

        Raises
        ------
        ValueError
            When `state` has another number of entries than `state_names`.
        """
        names = self.state_names
        if names is None:
            raise self._undeclared_state()
        values = np.asarray(state, dtype=float).reshape(-1)
        if values.shape != (len(names),):
            raise ValueError(f"{self._part_label()} has {len(names)} state entries, got {values.size} numbers")
        split = len(names) - len(self.observation.state_names)
        if self.base is not None:
            self.base.set_state(values[:split])
        self.observation.set_state(values[split:])

    def reset(self, rng: np.random.Generator) -> None:
        """New episode: the observation's integral empties, the base (if any) draws from
        `rng`; the policy is the caller's."""
        self.action_mps2 = np.zeros(3)
        self.observation.reset()
        if self.base is not None:
            self.base.reset(rng)

    def _checked(self, action: Any) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{self._source} returned {type(action).__name__}, not 3 numbers") from None
        if a.shape != (3,):
            raise ValueError(f"{self._source} returned shape {a.shape}, expected (3,)")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{self._source} returned a non-finite action {a.tolist()}")
        return a

    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The policy's action on the observation of `estimate` at `t`, clipped to its box and
        mapped to m/s^2, plus the base's command if there is one
        (`ControllerBase.unclipped_command`); then the observation integrates this step's
        load error (`PolicyObservation.advance`).

        Raises
        ------
        ValueError
            For an action that is not 3 finite numbers.
        """
        action = self.policy(self.observation.vector(t, estimate, reference))
        self.action_mps2 = np.clip(self._checked(action), -self.action_limit, self.action_limit) * self._scale
        self.observation.advance(t, estimate, reference)
        if self.base is None:
            return self.action_mps2
        return np.asarray(self.base.act(t, estimate, reference), dtype=float) + self.action_mps2

    def stats(self) -> dict[str, Any]:
        """The base's metrics (none without a base)."""
        return self.base.stats() if self.base is not None else {}


def probe_observation(model: PlantParams, observation: PolicyObservation | None = None) -> np.ndarray:
    """The observation of a hover at rest: load at (0, 0, 1) m on its reference, the
    vehicle a cable length above, nothing moving.

    Parameters
    ----------
    model : PlantParams
        Gives the cable length.
    observation : PolicyObservation, optional
        The layout (and state) to observe with; default the 25 entries of `OBSERVATION_NAMES`.

    Returns
    -------
    numpy.ndarray
        The observation (``observation.names``; (25,) by default).
    """
    load = np.array([0.0, 0.0, 1.0])
    estimate = Estimate(0.0, load + [0.0, 0.0, model.cable_length_m], np.zeros(3), load, np.zeros(3), np.zeros(2),
                        np.zeros(2), np.full((2, 2), np.nan))
    if observation is None:
        return observation_vector(estimate, ReferenceSample(load, np.zeros(3), np.zeros(3)))
    return observation.vector(0.0, estimate, Hover(position=(0.0, 0.0, 1.0)))


def policy_options(table: Mapping[str, Any], where: str = "controller") -> PolicyOptions:
    """The `PolicyOptions` of a scenario's ``[controller]`` table (kind "policy").

    Parameters
    ----------
    table : Mapping
        The keys of `PolicyOptions`, the base given as ``base = "none"`` or a kind with
        ``base_options``, or as a ``base`` table (``[controller.base]``: ``kind`` and that
        kind's keys).
    where : str
        The table's name in error messages.

    Returns
    -------
    PolicyOptions
        The checked options (`ConfigError` naming ``[where] key`` otherwise).
    """
    table = dict(table)
    base, base_options = base_from_table(table, where, "none")
    if base == "policy":
        raise ConfigError(f"[{where}] base must be 'none' or another controller kind than 'policy'")
    if base == "none":
        if base_options:
            raise ConfigError(f"[{where}] base_options needs a base (base = 'none' has no options)")
        base_value = None
    else:
        if base not in controller_kinds():
            raise ConfigError(f"[{where}] base: unknown controller kind {base!r} (known: none, "
                              f"{', '.join(k for k in controller_kinds() if k != 'policy')})")
        base_value = base_options_from_table(base, base_options, where)
    options = from_mapping(PolicyOptions, table, where)
    return dataclasses.replace(options, base=base_value)


register_controller("policy", ControllerKind(PolicyController, PolicyOptions, policy_options))
