"""The train file of `slungload train`: what to train, read and checked without the training
library (docs/conventions.md, "Training a residual policy").

A TOML file::

    scenario = "line"          # a shipped scenario or a scenario file (relative to this file)
    base = "pd"                # the controller the residual corrects (any kind; or a [base] table)
    algorithm = "ppo"          # "ppo" or "sac" (stable-baselines3)
    total_steps = 200000
    seed = 1                   # >= 1; the episodes' seeds derive from it (`episode_seed`)
    num_envs = 4
    residual_limit_mps2 = 0.5
    observation = {preview = true, load_error_integral = true}

    [hyperparameters]          # keywords of the algorithm's class (checked against its signature)
    learning_rate = 3e-4

    [randomize]                # [plant] ranges drawn per episode
    cable_length_m = [0.4, 0.9]
    load_mass_kg = [0.0225, 0.09]

    [overrides]                # scenario keys set before it is read (noise, wind, duration_s, ...)
    noise = {quad_position_std_m = 0.002}

Seeds: a training's episodes never fly the judging seeds 0-9 of a study. Training episode
``k`` flies seed ``SEED_OFFSET * seed + k`` and held-out evaluation episode ``j`` flies
``SEED_OFFSET * seed + SEED_OFFSET // 2 + j``; with ``seed >= 1`` both lie at or above
`SEED_OFFSET`.
"""

from __future__ import annotations

import hashlib
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from slungload.config import from_mapping, unknown_key
from slungload.constraints import Checked, at_least, one_of, positive
from slungload.controllers.observation import ObservationOptions
from slungload.controllers.registry import base_from_table, controller_kinds
from slungload.errors import ConfigError

__all__ = ["ALGORITHMS", "JUDGING_SEEDS", "SEED_OFFSET", "TrainFile", "TrainOptions", "episode_seed",
           "evaluation_seeds", "load_train_file"]

ALGORITHMS = ("ppo", "sac")
"""The algorithms a train file may name (stable-baselines3's ``PPO`` and ``SAC``)."""

SEED_OFFSET = 1_000_000
"""Spacing of the episode seeds of two training seeds (module docstring)."""

JUDGING_SEEDS = tuple(range(10))
"""The seeds a study judges a trained policy on, which no training episode flies."""

_TABLES = ("base", "observation", "hyperparameters", "randomize", "overrides")


@dataclass(frozen=True)
class TrainOptions(Checked):
    """The train file's top-level numbers (module docstring).

    Parameters
    ----------
    scenario : str
        A shipped scenario's name or a scenario file, relative to the train file. Default ``"line"``.
    algorithm : str
        ``"ppo"`` or ``"sac"``. Default ``"ppo"``.
    total_steps : int
        Environment steps to train (summed over the environments), >= 1.
    seed : int
        >= 1: the episodes' seeds (`episode_seed`, `evaluation_seeds`) and the algorithm's.
    num_envs : int
        Environments stepped together (`slungload.envs.SlungLoadVectorEnv`), >= 1.
    residual_limit_mps2 : float
        Bound of each axis of the residual (m/s^2), > 0.
    normalize_observation, normalize_reward : bool
        Wrap the environments in stable-baselines3's ``VecNormalize`` (running mean and
        variance of observations, of returns); the observation's statistics go into the
        exported policy. Default True, True.
    checkpoint_every_steps : int
        Steps between checkpoints (at least that many; an algorithm's update may round it up).
    eval_every_steps : int
        Steps between two evaluations of the learning curve.
    eval_episodes : int
        Held-out episodes each evaluation flies (`evaluation_seeds`), >= 1.
    torch_threads : int
        Threads torch computes with, >= 1; default 1, which reproduces a training to the bit
        on one machine (docs/conventions.md, "Training a residual policy").
    """

    scenario: str = "line"
    algorithm: Annotated[str, one_of(*ALGORITHMS)] = "ppo"
    total_steps: Annotated[int, at_least(1)] = 200_000
    seed: Annotated[int, at_least(1)] = 1
    num_envs: Annotated[int, at_least(1)] = 4
    residual_limit_mps2: Annotated[float, positive()] = 0.5
    normalize_observation: bool = True
    normalize_reward: bool = True
    checkpoint_every_steps: Annotated[int, at_least(1)] = 20_000
    eval_every_steps: Annotated[int, at_least(1)] = 20_000
    eval_episodes: Annotated[int, at_least(1)] = 4
    torch_threads: Annotated[int, at_least(1)] = 1


@dataclass(frozen=True)
class TrainFile:
    """A read train file.

    Attributes
    ----------
    path : pathlib.Path
        The file.
    text : str
        Its text, as read (the manifest records it; `--resume` compares its `sha256`).
    options : TrainOptions
        The top-level numbers.
    base : str
        The base controller's kind.
    base_options : dict
        Its table.
    observation : ObservationOptions
        The policy's observation.
    hyperparameters : dict
        Keywords of the algorithm (checked against its class where the library is installed).
    randomize : dict
        ``[plant]`` key to ``[low, high]``, drawn per episode.
    overrides : dict
        Scenario keys set before the scenario is read.
    """

    path: Path
    text: str
    options: TrainOptions
    base: str
    base_options: dict[str, Any]
    observation: ObservationOptions
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    randomize: dict[str, Any] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def sha256(self) -> str:
        """The SHA-256 of `text` (hex)."""
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def scenario_source(self) -> str:
        """The scenario as `slungload.studies.load_scenario` takes it: a shipped name, or the
        file resolved against the train file's folder."""
        name = self.options.scenario
        candidate = self.path.parent / name
        return str(candidate) if name.endswith(".toml") or candidate.is_file() else name

    @property
    def controller_table(self) -> dict[str, Any]:
        """The ``[controller]`` table that flies the exported ``policy.npz`` (kind ``policy``)."""
        table: dict[str, Any] = {"kind": "policy", "weights": "policy.npz", "base": self.base,
                                 "residual_limit_mps2": self.options.residual_limit_mps2}
        if self.base_options:
            table["base_options"] = dict(self.base_options)
        observation = {k: (list(v) if isinstance(v, tuple) else v)
                       for k, v in vars(self.observation).items() if v != getattr(ObservationOptions, k)}
        if observation:
            table["observation"] = observation
        return table


def episode_seed(seed: int, k: int) -> int:
    """The seed of training episode `k` (0, 1, ...) of training seed `seed` (module docstring).

    Raises
    ------
    ValueError
        For ``k`` beyond the training episodes' half of the seeds' range.
    """
    if not 0 <= k < SEED_OFFSET // 2:
        raise ValueError(f"training episode {k} is beyond the {SEED_OFFSET // 2} a training seed has")
    return SEED_OFFSET * seed + k


def evaluation_seeds(seed: int, episodes: int) -> list[int]:
    """The held-out seeds of the learning curve's evaluations (module docstring)."""
    return [SEED_OFFSET * seed + SEED_OFFSET // 2 + j for j in range(episodes)]


def load_train_file(path: str | Path) -> TrainFile:
    """Read and check a train file (module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.

    Returns
    -------
    TrainFile

    Raises
    ------
    ConfigError
        (a ValueError) One line naming the key and the value: an unknown key or algorithm,
        a value out of its range, an unknown base kind, a bad observation table.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"train file {str(path)!r}: no such file")
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    where = f"{path.name}:"
    scalars = {k: v for k, v in data.items() if k not in _TABLES}
    known = [*TrainOptions.__dataclass_fields__, *_TABLES]
    for key in scalars:
        if key not in TrainOptions.__dataclass_fields__:
            raise ConfigError(f"{where} {unknown_key('train', key, known)}")
    try:
        options = from_mapping(TrainOptions, scalars, "train")
    except ConfigError as exc:
        raise ConfigError(f"{where} {exc}") from None
    base, base_options = base_from_table({k: data[k] for k in ("base",) if k in data}, "train", "pd")
    if base == "policy" or base not in controller_kinds():
        raise ConfigError(f"{where} [train] base: unknown controller kind {base!r} (known: "
                          f"{', '.join(k for k in controller_kinds() if k != 'policy')})")
    tables: dict[str, dict[str, Any]] = {}
    for name in ("observation", "hyperparameters", "randomize", "overrides"):
        value = data.get(name, {})
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where} [train] {name} must be a table, got {value!r}")
        tables[name] = dict(value)
    try:
        observation = from_mapping(ObservationOptions, tables["observation"], "train.observation")
    except ConfigError as exc:
        raise ConfigError(f"{where} {exc}") from None
    return TrainFile(path=path, text=text, options=options, base=base, base_options=dict(base_options),
                     observation=observation, hyperparameters=tables["hyperparameters"],
                     randomize=tables["randomize"], overrides=tables["overrides"])
