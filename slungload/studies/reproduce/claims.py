"""The claims of `slungload reproduce`: each judged on the learner and on its base, with a verdict.

Every row names the scenario, the protocol and the seeds, shows the learner and its base
with learning off measured on the same flights' conditions, and gets one of `VERDICTS`
(`verdict`): "holds because of learning" only where the base alone fails the claim.
Threshold claims ("within 5 cm") must hold in every trial, as the paper states them per
trial; improvement claims need the learner's mean to be smaller by the stated fraction
and the 95 % interval of the per-seed difference to lie below zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slungload.studies.reproduce.statistics import Paired, paired, t_interval

__all__ = [
    "DOES_NOT_HOLD", "HOLDS_AND_SO_DOES_THE_BASE", "HOLDS_BECAUSE_OF_LEARNING", "IMPROVEMENT_ASKED", "VERDICTS",
    "Claim", "all_within", "describe_within", "improvement_claim", "improves", "timing_claim", "verdict",
    "within_claim",
]

HOLDS_BECAUSE_OF_LEARNING = "holds because of learning"
HOLDS_AND_SO_DOES_THE_BASE = "holds, and so does the base"
DOES_NOT_HOLD = "does not hold"
VERDICTS = (HOLDS_BECAUSE_OF_LEARNING, HOLDS_AND_SO_DOES_THE_BASE, DOES_NOT_HOLD)
IMPROVEMENT_ASKED = 0.20
"""Learning earns its place: rms error after 15 s or rms swing at least 20 % below the base's."""


def verdict(learner_holds: bool, base_holds: bool) -> str:
    """One of `VERDICTS`.

    Parameters
    ----------
    learner_holds : bool
        Whether the claim holds for the learner.
    base_holds : bool
        Whether it holds for the learner's base with learning off.

    Returns
    -------
    str
        The claim fails for the learner, holds for both, or holds for the learner alone.
    """
    if not learner_holds:
        return DOES_NOT_HOLD
    return HOLDS_AND_SO_DOES_THE_BASE if base_holds else HOLDS_BECAUSE_OF_LEARNING


@dataclass(frozen=True)
class Claim:
    """One row of ``claims.md``: the claim as tested, the paper's value, where it was
    judged (scenario, protocol, seeds), what the learner and its base measured.

    Attributes
    ----------
    claim : str
        The claim as tested.
    paper : str
        The paper's value and where it states it.
    where : str
        Scenario, protocol and seeds it was judged on.
    learner, base : str
        What the learner and its base measured.
    learner_holds, base_holds : bool
        Whether the claim holds for each.
    """

    claim: str
    paper: str
    where: str
    learner: str
    base: str
    learner_holds: bool
    base_holds: bool

    @property
    def verdict(self) -> str:
        """`verdict` of the learner's and the base's results."""
        return verdict(self.learner_holds, self.base_holds)

    @property
    def holds(self) -> bool:
        """Whether the claim holds for the learner."""
        return self.learner_holds


def _finite(values: Sequence[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in values], dtype=float)


def all_within(values: Sequence[float | None], bound: float) -> bool:
    """Whether every value is finite (no divergence) and at most `bound`.

    Parameters
    ----------
    values : sequence of float or None
        One value per trial (None: the trial diverged).
    bound : float
        The bound, in the values' unit.

    Returns
    -------
    bool
        True when all are within.
    """
    x = _finite(values)
    return bool(np.isfinite(x).all() and (x <= bound).all())


def describe_within(values: Sequence[float | None], bound: float, scale: float, unit: str) -> str:
    """``k of n within; worst w; mean [95 % interval]`` of `values`.

    Parameters
    ----------
    values : sequence of float or None
        One value per trial (None: the trial diverged).
    bound : float
        The bound, in the values' unit.
    scale : float
        Shown values are multiplied by it.
    unit : str
        The unit shown.

    Returns
    -------
    str
        The description.
    """
    x = _finite(values)
    inside = int(np.sum(np.isfinite(x) & (x <= bound)))
    text = f"{inside} of {x.size} within; worst {np.nanmax(x) * scale:.1f} {unit}"
    if np.isfinite(x).all() and x.size >= 2:
        text += f"; mean {t_interval(x).format(scale)} {unit}"
    else:
        text += f"; {int(np.sum(~np.isfinite(x)))} diverged"
    return text


def within_claim(claim: str, paper: str, where: str, learner: Sequence[float | None],
                 base: Sequence[float | None], bound: float, scale: float = 100.0, unit: str = "cm") -> Claim:
    """A claim "the value stays at most `bound` in every trial", for the learner and the base.

    Parameters
    ----------
    claim : str
        The claim's text.
    paper : str
        Where the paper makes it.
    where : str
        The scenario it is judged on.
    learner, base : sequence of float or None
        The value per trial (None: diverged), in m unless `unit` says otherwise.
    bound : float
        The bound, same unit.
    scale : float
        Shown values are multiplied by it (100: cm).
    unit : str
        The unit shown.

    Returns
    -------
    Claim
        The claim with both results.
    """
    return Claim(claim, paper, where, describe_within(learner, bound, scale, unit),
                 describe_within(base, bound, scale, unit), all_within(learner, bound), all_within(base, bound))


def improves(comparison: Paired, fraction: float = IMPROVEMENT_ASKED) -> bool:
    """Whether the learner's mean is at least `fraction` below the base's and significantly so.

    Parameters
    ----------
    comparison : Paired
        The learner's and its base's metric, seed by seed.
    fraction : float
        The relative improvement asked, in (0, 1).

    Returns
    -------
    bool
        True when both hold.
    """
    return comparison.improvement >= fraction and comparison.learner_significantly_smaller


def _describe_paired(comparison: Paired, scale: float, unit: str) -> str:
    d, gain = comparison.difference, comparison.improvement
    side = "below" if gain >= 0 else "above"
    return (f"{comparison.learner_interval.format(scale)} {unit} ({abs(gain):.0%} {side} the base; "
            f"paired learner - base {d.format(scale)} {unit})")


def improvement_claim(where: str, rms_error: tuple[Sequence[float | None], Sequence[float | None]],
                      rms_swing: tuple[Sequence[float | None], Sequence[float | None]]) -> Claim:
    """"Learning earns its place": the learner's rms error after 15 s or rms swing is at
    least `IMPROVEMENT_ASKED` below its base's.

    The base cannot improve on itself, so the claim holds because of learning or not at all.

    Parameters
    ----------
    where : str
        The scenario it is judged on.
    rms_error : tuple of two sequences
        The learner's and the base's rms error after settle per seed, m.
    rms_swing : tuple of two sequences
        The learner's and the base's rms swing per seed, deg.

    Returns
    -------
    Claim
        The claim with its result.
    """
    error_l, error_b = _finite(rms_error[0]), _finite(rms_error[1])
    swing_l, swing_b = _finite(rms_swing[0]), _finite(rms_swing[1])
    statement = (f"Learning earns its place: rms load error after 15 s or rms swing >= "
                 f"{IMPROVEMENT_ASKED:.0%} below the base with learning off (same flights' seeds and noise)")
    if not all(np.isfinite(x).all() for x in (error_l, error_b, swing_l, swing_b)):
        return Claim(statement, "not a paper figure", where, "diverged", "-", False, False)
    error, swing = paired(error_l, error_b), paired(swing_l, swing_b)
    learner = (f"rms error {_describe_paired(error, 1000.0, 'mm')}; "
               f"rms swing {_describe_paired(swing, 1.0, 'deg')}")
    base = (f"rms error {error.base_interval.format(1000.0)} mm; "
            f"rms swing {swing.base_interval.format(1.0, 2)} deg")
    return Claim(statement, "not a paper figure", where, learner, base, improves(error) or improves(swing), False)


def timing_claim(where: str, timing: dict[str, float], paper_us: float) -> Claim:
    """Mean time per control step at most the paper's, for the learner and its base.

    Parameters
    ----------
    where : str
        The scenario timed.
    timing : dict
        The numbers of `step_timing` (us).
    paper_us : float
        The paper's mean step time (its 10,000 steps in 0.562 s), us.

    Returns
    -------
    Claim
        The claim with both results.
    """
    def text(t: dict[str, float], prefix: str) -> str:
        return (f"mean {t[prefix + 'mean_us']:.1f} us, median {t[prefix + 'median_us']:.1f} us, "
                f"p99 {t[prefix + 'p99_us']:.1f} us")
    return Claim("Timing: mean time of one three-agent control step within the paper's 56 us",
                 f"{paper_us:.0f} us per step (0.562 s for 10,000 steps, Matlab)", where,
                 text(timing, "") + (f"; n = {int(timing['n'])} per agent" if "n" in timing else "")
                 + (f"; machine load average {timing['load_average']:.1f}" if "load_average" in timing else ""),
                 text(timing, "base_"), timing["mean_us"] <= paper_us, timing["base_mean_us"] <= paper_us)
