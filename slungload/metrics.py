"""Episode metrics (``metrics.json``; docs/conventions.md "Episode output folder"): SI
units, angles in degrees. The per-run safety metrics (failure, swing-constraint
violation) follow the spirit of safe-control-gym (Yuan et al., "safe-control-gym: a
unified benchmark suite for safe learning-based control and reinforcement learning in
robotics", IEEE RA-L 2022): a run either fails or not, and a constraint's violation is
measured by how far and how long it is exceeded."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["METRIC_KEYS", "StreamedMetrics", "axis_errors", "episode_metrics", "failure", "swing_violation",
           "vehicle_path_gap_m"]

METRIC_KEYS = (
    "rms_error_m", "max_error_m", "max_error_after_settle_m", "rms_error_after_settle_m",
    "rms_swing_deg", "max_swing_deg", "control_effort", "slack_fraction", "diverged",
    "controller", "seed", "steps", "controller_step_us_median",
    "rms_xy_error_after_settle_m", "rms_z_error_after_settle_m",
)


def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(x * x))) if x.size else None


def _max(x: np.ndarray) -> float | None:
    return float(np.max(x)) if x.size else None


def episode_metrics(
    trace: Mapping[str, np.ndarray], *, settle_s: float, step_us: np.ndarray, slack_fraction: float,
    diverged: bool, controller: str, seed: int,
) -> dict[str, Any]:
    """Metrics of one episode's trace.

    Errors are the load's distance to its reference, ``|p_ref - p_L|`` (m). Swing is
    the magnitude ``sqrt(swing_x^2 + swing_y^2)`` (deg). ``control_effort`` is the mean
    of ``|cmd|^2`` (m^2/s^4). Timings are of ``Controller.act`` alone (us); a value
    that has no samples (e.g. nothing after ``settle_s`` before a divergence) is None.

    Parameters
    ----------
    trace : mapping of str to numpy.ndarray
        The episode's columns (`slungload.trace.TRACE_COLUMNS`), one entry per control step.
    settle_s : float
        Start of the "after settle" window, s.
    step_us : numpy.ndarray
        Wall time of each ``Controller.act`` call, us.
    slack_fraction : float
        Fraction of inner steps with a slack cable, in [0, 1].
    diverged : bool
        Whether the plant diverged.
    controller : str
        The controller's name.
    seed : int
        The episode seed.

    Returns
    -------
    dict
        The ``metrics.json`` keys of `METRIC_KEYS` (and the p95 and max step times, us).
    """
    err = np.asarray(trace["err"])
    after = err[np.asarray(trace["t"]) >= settle_s - 1e-9]
    xy_after, z_after = axis_errors(trace, settle_s)
    swing_deg = np.degrees(np.hypot(trace["swing_x"], trace["swing_y"]))
    cmd = np.stack([trace["cmd_x"], trace["cmd_y"], trace["cmd_z"]], axis=1)
    return {
        "rms_error_m": _rms(err),
        "max_error_m": _max(err),
        "max_error_after_settle_m": _max(after),
        "rms_error_after_settle_m": _rms(after),
        "rms_xy_error_after_settle_m": xy_after,
        "rms_z_error_after_settle_m": z_after,
        "rms_swing_deg": _rms(swing_deg),
        "max_swing_deg": _max(swing_deg),
        "control_effort": float(np.mean(np.sum(cmd * cmd, axis=1))) if cmd.size else None,
        "slack_fraction": float(slack_fraction),
        "diverged": bool(diverged),
        "controller": controller,
        "seed": int(seed),
        "steps": int(err.size),
        "controller_step_us_median": float(np.median(step_us)) if step_us.size else None,
        "controller_step_us_p95": float(np.percentile(step_us, 95)) if step_us.size else None,
        "controller_step_us_max": float(np.max(step_us)) if step_us.size else None,
    }


def axis_errors(trace: Mapping[str, np.ndarray], settle_s: float) -> tuple[float | None, float | None]:
    """Horizontal and vertical tracking error after settling.

    Parameters
    ----------
    trace : mapping of str to numpy.ndarray
        The episode's columns (``t``, ``ref_*``, ``load_*``).
    settle_s : float
        Start of the window, s.

    Returns
    -------
    tuple of (float or None, float or None)
        RMS over ``t >= settle_s`` of ``|(p_ref - p_L)_xy|`` and of ``(p_ref - p_L)_z``, m;
        None when nothing is after `settle_s`.
    """
    after = np.asarray(trace["t"]) >= settle_s - 1e-9
    if not after.any():
        return None, None
    xy = np.hypot(trace["ref_x"][after] - trace["load_x"][after], trace["ref_y"][after] - trace["load_y"][after])
    z = trace["ref_z"][after] - trace["load_z"][after]
    return float(np.sqrt(np.mean(xy * xy))), float(np.sqrt(np.mean(z * z)))


def vehicle_path_gap_m(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]) -> np.ndarray:
    """Distance between the vehicle positions of two traces at each step they share.

    Parameters
    ----------
    a, b : mapping of str to numpy.ndarray
        Two traces (``t`` and ``quad_x``, ``quad_y``, ``quad_z``, m).

    Returns
    -------
    numpy.ndarray
        ``|p_Q(a) - p_Q(b)|`` per shared step, m.
    """
    n = min(len(a["t"]), len(b["t"]))
    return np.linalg.norm(np.stack([a[f"quad_{c}"][:n] - b[f"quad_{c}"][:n] for c in "xyz"], axis=1), axis=1)


def failure(diverged: bool, slack_fraction: float, *, slack_modelled: bool = False) -> bool:
    """Whether a run failed.

    A run fails when the plant diverged, or the rigid cable went slack on some inner step
    (``slack_fraction > 0``: the rigid-cable model is then outside its validity, so the
    run's numbers describe a model, not the system). The elastic cable models its slack
    phases (`slack_modelled`), so there slack is no failure.

    Parameters
    ----------
    diverged : bool
        Whether the plant diverged.
    slack_fraction : float
        Fraction of inner steps (rigid) or of the time (elastic) with a slack cable.
    slack_modelled : bool
        Whether the plant models a slack cable (``cable_model = "elastic"``).

    Returns
    -------
    bool
        True for a failed run.
    """
    return bool(diverged) or (slack_fraction > 0.0 and not slack_modelled)


def swing_violation(trace: Mapping[str, np.ndarray], bound_deg: float, dt_s: float) -> tuple[float, float]:
    """How far and how long the swing magnitude exceeds a bound.

    Parameters
    ----------
    trace : mapping of str to numpy.ndarray
        The episode's columns (``swing_x``, ``swing_y``, rad).
    bound_deg : float
        The bound on ``sqrt(swing_x^2 + swing_y^2)``, deg.
    dt_s : float
        The control period, s.

    Returns
    -------
    tuple of (float, float)
        The largest excess over the bound (deg, 0 when never above) and the time above
        it (s: control steps above it times `dt_s`).
    """
    swing_deg = np.degrees(np.hypot(trace["swing_x"], trace["swing_y"]))
    excess = swing_deg - bound_deg
    if not excess.size:
        return 0.0, 0.0
    return float(max(0.0, np.max(excess))), float(np.count_nonzero(excess > 0.0) * dt_s)


class StreamedMetrics:
    """`episode_metrics` of a trace seen a chunk at a time, in memory that does not grow with it.

    Each sum, maximum and count is kept over the chunks `add` is given: the errors, swing
    and effort metrics equal `episode_metrics` of the whole trace up to the rounding of
    the sums (a few ulps; tests/test_trace_stream.py checks 1e-12 on a 60 s flight). The
    controller's step times (wall time, not reproducible anyway) go into a histogram of
    bins 1 % wide from 0.01 us to 1e9 us: their median and 95th percentile are the
    geometric centres of the bins they fall in (within 0.5 %), their maximum exact.

    Parameters
    ----------
    settle_s : float
        Start of the "after settle" window, s.
    """

    _BIN_RATIO = 1.01
    _LOWEST_US = 0.01
    _BINS = 2546  # 0.01 us * 1.01**2546 > 1e9 us

    def __init__(self, settle_s: float) -> None:
        self.settle_s = settle_s
        self.steps = 0
        self._after = 0
        self._sums = np.zeros(6)  # err^2, err^2 after, xy^2 after, z^2 after, swing^2, |cmd|^2
        self._max = [-np.inf, -np.inf, -np.inf]  # err, err after, swing (deg)
        self._step_us_counts = np.zeros(self._BINS + 1, dtype=np.int64)
        self._step_us_max = -np.inf

    def add(self, trace: Mapping[str, np.ndarray], step_us: np.ndarray) -> None:
        """Take the next chunk of the trace.

        Parameters
        ----------
        trace : mapping of str to numpy.ndarray
            The chunk's columns (`slungload.trace.TRACE_COLUMNS`), one entry per control step.
        step_us : numpy.ndarray
            Wall time of each of its ``Controller.act`` calls, us.
        """
        err = np.asarray(trace["err"])
        if not err.size:
            return
        after = np.asarray(trace["t"]) >= self.settle_s - 1e-9
        swing_deg = np.degrees(np.hypot(trace["swing_x"], trace["swing_y"]))
        xy = np.hypot(trace["ref_x"][after] - trace["load_x"][after], trace["ref_y"][after] - trace["load_y"][after])
        z = trace["ref_z"][after] - trace["load_z"][after]
        cmd = np.stack([trace["cmd_x"], trace["cmd_y"], trace["cmd_z"]], axis=1)
        err_after = err[after]
        self._sums += [np.sum(err * err), np.sum(err_after * err_after), np.sum(xy * xy), np.sum(z * z),
                       np.sum(swing_deg * swing_deg), np.sum(np.sum(cmd * cmd, axis=1))]
        self._max = [max(self._max[0], float(np.max(err))),
                     max(self._max[1], float(np.max(err_after))) if err_after.size else self._max[1],
                     max(self._max[2], float(np.max(swing_deg)))]
        self.steps += err.size
        self._after += int(np.count_nonzero(after))
        if step_us.size:
            ratio = np.log(np.maximum(step_us, self._LOWEST_US) / self._LOWEST_US) / np.log(self._BIN_RATIO)
            self._step_us_counts += np.bincount(np.minimum(ratio.astype(np.int64), self._BINS),
                                                minlength=self._BINS + 1)
            self._step_us_max = max(self._step_us_max, float(np.max(step_us)))

    def _step_us_quantile(self, q: float) -> float:
        cumulative = np.cumsum(self._step_us_counts)
        index = int(np.searchsorted(cumulative, q * (cumulative[-1] - 1) + 1))
        return self._LOWEST_US * self._BIN_RATIO ** (index + 0.5)

    def metrics(self, *, slack_fraction: float, diverged: bool, controller: str, seed: int) -> dict[str, Any]:
        """What `episode_metrics` gives for the chunks added.

        Parameters
        ----------
        slack_fraction, diverged, controller, seed
            As for `episode_metrics`.

        Returns
        -------
        dict
            The keys of `episode_metrics`, None where it has no samples.
        """
        n, after = self.steps, self._after
        sums = self._sums.tolist()
        timed = bool(self._step_us_counts.sum())

        def rms(total: float, count: int) -> float | None:
            return float(np.sqrt(total / count)) if count else None

        return {
            "rms_error_m": rms(sums[0], n),
            "max_error_m": self._max[0] if n else None,
            "max_error_after_settle_m": self._max[1] if after else None,
            "rms_error_after_settle_m": rms(sums[1], after),
            "rms_xy_error_after_settle_m": rms(sums[2], after),
            "rms_z_error_after_settle_m": rms(sums[3], after),
            "rms_swing_deg": rms(sums[4], n),
            "max_swing_deg": self._max[2] if n else None,
            "control_effort": sums[5] / n if n else None,
            "slack_fraction": float(slack_fraction),
            "diverged": bool(diverged),
            "controller": controller,
            "seed": int(seed),
            "steps": int(n),
            "controller_step_us_median": self._step_us_quantile(0.5) if timed else None,
            "controller_step_us_p95": self._step_us_quantile(0.95) if timed else None,
            "controller_step_us_max": self._step_us_max if timed else None,
        }
