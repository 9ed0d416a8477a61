"""95 % Student-t intervals and paired learner-vs-base comparisons over seeds."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["CONFIDENCE", "Interval", "Paired", "paired", "t_interval"]

CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    """Mean of `n` values and its two-sided Student-t confidence interval ``[low, high]``.

    Attributes
    ----------
    mean : float
        The sample mean.
    low, high : float
        The interval's bounds.
    n : int
        Number of values.
    """

    mean: float
    low: float
    high: float
    n: int

    def format(self, scale: float = 1.0, digits: int = 1) -> str:
        """The interval as ``mean [low, high]``.

        Parameters
        ----------
        scale : float
            Every number is multiplied by it (e.g. 1000 for mm).
        digits : int
            Decimals.

        Returns
        -------
        str
            The text.
        """
        return (f"{self.mean * scale:.{digits}f} [{self.low * scale:.{digits}f}, "
                f"{self.high * scale:.{digits}f}]")


def t_interval(values: Sequence[float] | np.ndarray, confidence: float = CONFIDENCE) -> Interval:
    """The mean of `values` with its Student-t interval, ``mean +- t_(n-1) s / sqrt(n)``.

    Parameters
    ----------
    values : sequence of float or numpy.ndarray
        At least two finite values (`ValueError` otherwise).
    confidence : float
        The interval's confidence level, in (0, 1).

    Returns
    -------
    Interval
        Mean and interval in the values' unit; ``s`` is the sample standard deviation
        (``ddof = 1``).
    """
    x = np.asarray(values, dtype=float)
    if x.size < 2:
        raise ValueError(f"a t interval needs at least 2 values, got {x.size}")
    if not np.isfinite(x).all():
        raise ValueError(f"a t interval needs finite values, got {x.tolist()}")
    mean = float(np.mean(x))
    half = float(stats.t.ppf(0.5 + confidence / 2, x.size - 1) * np.std(x, ddof=1) / math.sqrt(x.size))
    return Interval(mean, mean - half, mean + half, int(x.size))


@dataclass(frozen=True)
class Paired:
    """One metric of the learner and of its base on the same seeds (common random numbers).

    `difference` is the interval of the per-seed ``learner - base``; `improvement` is
    ``1 - mean(learner) / mean(base)`` (positive: the learner's metric is smaller).

    Attributes
    ----------
    learner, base : tuple of float
        The metric per seed.
    learner_interval, base_interval : Interval
        Each side's mean and interval.
    difference : Interval
        Mean and interval of the per-seed ``learner - base``.
    improvement : float
        ``1 - mean(learner) / mean(base)``.
    """

    learner: tuple[float, ...]
    base: tuple[float, ...]
    learner_interval: Interval
    base_interval: Interval
    difference: Interval
    improvement: float

    @property
    def learner_significantly_smaller(self) -> bool:
        """Whether the whole interval of ``learner - base`` lies below zero."""
        return self.difference.high < 0.0


def paired(learner: Sequence[float] | np.ndarray, base: Sequence[float] | np.ndarray) -> Paired:
    """Compare a metric of the learner with its base, seed by seed.

    Parameters
    ----------
    learner, base : sequence of float or numpy.ndarray
        The metric per seed, same length and seed order.

    Returns
    -------
    Paired
        The intervals of each side and of the seed-wise difference ``learner - base``,
    and the relative improvement.
    """
    a, b = np.asarray(learner, dtype=float), np.asarray(base, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired values need the same seeds: {a.size} learner vs {b.size} base")
    return Paired(tuple(a.tolist()), tuple(b.tolist()), t_interval(a), t_interval(b), t_interval(a - b),
                  float(1.0 - np.mean(a) / np.mean(b)))
