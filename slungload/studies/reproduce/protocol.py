"""What `slungload reproduce` judges, on which seeds and scenarios, and with what noise.

Tuning and judging are kept apart. The tracker options of the paper scenarios are
chosen by the study ``slungload/studies/catalog/lspi-tuning.toml`` (seed values
`TUNING_SEEDS` on `TUNING_SCENARIOS`); every claim is judged on `JUDGING_SEEDS` and on
`HELD_OUT_SCENARIOS` as well, a trajectory no option was tuned on. Learning episodes
before a frozen replay use seeds ``LEARNING_SEED_BASE + 10 seed + k``, apart from both.

Every flight carries sensor noise: the paper scenarios without any get `LIGHT_NOISE`
(`with_judging_noise`). The learner is always shown beside its base with learning off
(`learning_off`): the same scenario, seeds and noise, and the learner's own base
controller alone.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from slungload.controllers.lspi import LSPITrackerOptions
from slungload.controllers.registry import controller_kind_of
from slungload.plant import SensorNoise
from slungload.studies.scenario import Scenario

__all__ = [
    "FEEDFORWARD_BASE", "HELD_OUT_SCENARIOS", "JUDGING_SEEDS", "LEARNING_EPISODES", "LEARNING_SEED_BASE",
    "LIGHT_NOISE", "PAPER_SEEDS", "PAPER_STEP_US", "SETTLE_S", "TUNING_SCENARIOS", "TUNING_SEEDS", "TUNING_STUDY",
    "base_controller", "has_noise", "learning_off", "learning_seeds", "with_controller", "with_judging_noise",
]

PAPER_SEEDS: tuple[int, ...] = (0, 1, 2)
"""The paper's three trials (Fig. 5): the seeds the trial figures show."""
JUDGING_SEEDS: tuple[int, ...] = tuple(range(10))
"""Seeds every claim is judged on (95 % Student-t intervals over them)."""
TUNING_SEEDS: tuple[int, ...] = tuple(range(100, 120))
"""Seed values of the tuning study (``catalog/lspi-tuning.toml``); never judged on."""
TUNING_SCENARIOS: tuple[str, ...] = ("paper_line",)
"""Scenarios the tracker options were tuned on."""
HELD_OUT_SCENARIOS: tuple[str, ...] = ("paper_figure8",)
"""Scenarios no option was tuned on: the paper's claims are judged there too."""
TUNING_STUDY = "lspi-tuning"
"""The catalog study that tunes the paper scenarios' tracker."""
LEARNING_EPISODES = 4
"""Learning episodes before the frozen replay of the second protocol."""
LEARNING_SEED_BASE = 1000
"""Learning episode ``k`` before the replay with `seed` uses ``LEARNING_SEED_BASE + 10 seed + k``."""
SETTLE_S = 15.0
"""The paper's "after 15 seconds" (s)."""
PAPER_STEP_US = 56.0
"""The paper's mean step time: 10,000 steps in 0.562 s of Matlab (us)."""
FEEDFORWARD_BASE: dict[str, Any] = {}
"""Tracker options of the default tracker: its PD base feeds the reference acceleration forward."""
LIGHT_NOISE = SensorNoise(quad_position_std_m=0.002, load_position_std_m=0.002, swing_angle_std_rad=0.005)
"""Sensor noise added to paper scenarios that have none: 2 mm on the vehicle and load
positions, 0.005 rad on the swing angles (the `sim-to-real` catalog study's levels),
half of ``paper_noise_cable``'s (the paper's Fig. 6)."""



def learning_seeds(seed: int, episodes: int, seed_base: int = LEARNING_SEED_BASE) -> tuple[int, ...]:
    """Seeds of the learning episodes before the recorded replay with `seed`.

    Parameters
    ----------
    seed : int
        The replay's seed.
    episodes : int
        Learning episodes.
    seed_base : int
        Offset keeping these seeds apart from the judging seeds.

    Returns
    -------
    tuple of int
        ``seed_base + 10 seed + k`` for ``k < episodes``.
    """
    return tuple(seed_base + 10 * seed + k for k in range(episodes))


def has_noise(noise: SensorNoise) -> bool:
    """Whether any sensor channel has a nonzero standard deviation.

    Parameters
    ----------
    noise : SensorNoise
        The sensor settings.

    Returns
    -------
    bool
        True when some channel is noisy.
    """
    return any(getattr(noise, name) > 0 for name in ("quad_position_std_m", "quad_velocity_std_mps",
                                                     "load_position_std_m", "swing_angle_std_rad"))


def with_judging_noise(scenario: Scenario) -> tuple[Scenario, bool]:
    """The scenario with `LIGHT_NOISE` if its sensors have no noise (latency and dropout kept).

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    tuple of (Scenario, bool)
        The scenario to judge on, and whether noise was added.
    """
    if has_noise(scenario.noise):
        return scenario, False
    noise = dataclasses.replace(LIGHT_NOISE, latency_steps=scenario.noise.latency_steps,
                                dropout_prob=scenario.noise.dropout_prob)
    return scenario.replace(noise=noise), True


def base_controller(tracker_options: LSPITrackerOptions) -> tuple[str, Any]:
    """The kind and options of the base inside LSPI tracker options (its learning off).

    Parameters
    ----------
    tracker_options : LSPITrackerOptions
        The built ``[controller]`` options of an ``lspi`` scenario.

    Returns
    -------
    tuple of (str, object)
        The base's kind and its built options.
    """
    return controller_kind_of(tracker_options.base)[0], tracker_options.base


def with_controller(scenario: Scenario, kind: str, options: Any = None) -> Scenario:
    """The scenario with its controller replaced.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    kind : str
        The new controller kind.
    options : object, optional
        Its built options, or its table (every key at its default unless given).

    Returns
    -------
    Scenario
        The changed copy.
    """
    return scenario.replace(controller_kind=kind, controller_options={} if options is None else options)


def learning_off(scenario: Scenario) -> Scenario:
    """The scenario flown by its learner's base alone (no correction, nothing learned).

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    Scenario
        The copy with the base as controller; a scenario whose controller does not learn
        is returned as it is.
    """
    if scenario.controller_kind != "lspi":
        return scenario
    return with_controller(scenario, *base_controller(scenario.controller_options))
