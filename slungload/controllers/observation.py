"""The observation a policy acts on, built one way for the Gymnasium environment and for
`kind = "policy"` in a study (docs/conventions.md, "Policies and the Gymnasium environment").

The default is 25 entries (`OBSERVATION_NAMES`): the estimate and the load reference at
the same time. `ObservationOptions` add, after them, what levels the field with a model
predictive controller (Kunapuli et al., "Leveling the playing field", 2025: a learner and
a controller compared fairly see the same information):

- a preview of the load reference over the MPC's horizon, sampled as the MPC samples it
  (`slungload.controllers.mpc`, ``horizon`` steps of ``control_dt_s``);
- the integral of the load error, the state `pid` and `lqi` integrate;
- the cable length and load mass an identifying estimator reports (``Estimate.identified``).

`PolicyObservation` builds the vector; `slungload.controllers.PolicyController` owns one
and the environment reads its observation from that controller's, so a policy trained
there sees in a study exactly what it saw in training.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from slungload.constraints import Checked, at_least, between, one_of
from slungload.controllers.mpc.config import MPCOptions
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant.params import PlantParams
from slungload.reference import Reference, ReferenceSample

__all__ = ["IDENTIFIED_NAMES", "INTEGRAL_NAMES", "OBSERVATION_BOUNDS", "OBSERVATION_NAMES", "PREVIEW_QUANTITIES",
           "ObservationOptions", "PolicyObservation", "check_identification", "observation_vector"]

OBSERVATION_NAMES = (
    "quad_x_m", "quad_y_m", "quad_z_m", "quad_vx_mps", "quad_vy_mps", "quad_vz_mps",
    "load_x_m", "load_y_m", "load_z_m", "load_vx_mps", "load_vy_mps", "load_vz_mps",
    "swing_x_rad", "swing_y_rad", "swing_rate_x_radps", "swing_rate_y_radps",
    "ref_x_m", "ref_y_m", "ref_z_m", "ref_vx_mps", "ref_vy_mps", "ref_vz_mps",
    "ref_ax_mps2", "ref_ay_mps2", "ref_az_mps2",
)
"""The default observation's entries in order: the estimate's vehicle and load positions
and velocities, swing angles and rates (world frame, SI; docs/conventions.md "Frames and
units"), then the load reference's position, velocity and acceleration at the same time."""

_POSITION_M, _VELOCITY_MPS, _SWING_RAD, _SWING_RATE_RADPS, _ACCEL_MPS2 = 1000.0, 1000.0, math.pi, 1000.0, 1000.0
OBSERVATION_BOUNDS = np.array(
    [_POSITION_M] * 3 + [_VELOCITY_MPS] * 3 + [_POSITION_M] * 3 + [_VELOCITY_MPS] * 3 + [_SWING_RAD] * 2
    + [_SWING_RATE_RADPS] * 2 + [_POSITION_M] * 3 + [_VELOCITY_MPS] * 3 + [_ACCEL_MPS2] * 3
)
"""Each default observation entry lies in ``[-b, b]`` (its unit that of its name): far
beyond anything a flight reaches before it diverges (the load leaves a 100 m box, the swing
exceeds 80 deg), so that the bounds are finite, as Gymnasium's checker asks; an entry
beyond its bound (a diverging flight, a wild filter) is clipped to it."""
_OBSERVATION_LOW = -OBSERVATION_BOUNDS

PREVIEW_QUANTITIES = {
    "position": (("ref_x_m", "ref_y_m", "ref_z_m"), _POSITION_M),
    "velocity": (("ref_vx_mps", "ref_vy_mps", "ref_vz_mps"), _VELOCITY_MPS),
    "acceleration": (("ref_ax_mps2", "ref_ay_mps2", "ref_az_mps2"), _ACCEL_MPS2),
}
"""What a preview sample may hold: each quantity's entry names (suffixed ``_p<steps>``
ahead) and bound."""

INTEGRAL_NAMES = ("load_error_integral_x_ms", "load_error_integral_y_ms", "load_error_integral_z_ms")
"""The load-error integral's entries (m s), also the observation's state names."""
_INTEGRAL_MS = 1000.0  # 10 m of error held for 100 s: beyond any flight that has not diverged

IDENTIFIED_NAMES = ("identified_cable_length_m", "identified_load_mass_kg")
"""The identified model's entries: cable length (m), load mass (kg)."""
_IDENTIFIED_BOUNDS = (1000.0, 1000.0)  # a finite Box for Gymnasium; no identification comes near it


@dataclass(frozen=True)
class ObservationOptions(Checked):
    """What the policy's observation holds beyond the default 25 entries (module docstring).
    In a scenario: ``observation = {preview = true, ...}`` on ``kind = "policy"``; in the
    environment: ``observation = {...}``. SI units. The defaults add nothing: the
    observation is `OBSERVATION_NAMES`.

    Parameters
    ----------
    preview : bool
        Append the load reference at ``t + k s dt``, k = 1..``preview_steps`` (s the stride,
        dt the control step; k = 0 is in the default entries). Default False.
    preview_steps : int
        Samples ahead, 1-200. Default the MPC's ``horizon`` (20), so that with the default
        stride the policy previews what the MPC does: the reference over its horizon, one
        sample a control step.
    preview_stride_steps : int
        Control steps between two samples, >= 1. Default 1, the MPC's sampling.
    preview_quantities : tuple of str
        Which of ``"position"``, ``"velocity"``, ``"acceleration"`` each sample holds, in
        that order; default all three, as the MPC's preview does.
    load_error_integral : bool
        Append ``xi_k = dt sum_{j<k} (p_ref(t_j) - p_L(t_j))`` (3,) m s, the load error the
        estimate shows integrated over the episode's earlier steps, as `pid` and `lqi`
        integrate it (`slungload.controllers.integral`), clipped to +-1000 m s. It is the
        observation's state: reset with the episode, read and replaced through the
        controller's `get_state` and `set_state`. Default False.
    identified : bool
        Append the cable length (m) and load mass (kg) of ``Estimate.identified``, the
        nominal model's while nothing is identified; needs an estimator that identifies the
        model (``Estimator.identifies`` not empty, kind ``ekf``). Default False.
    """

    preview: bool = False
    preview_steps: Annotated[int, between(1, 200, low_open=False, high_open=False)] = MPCOptions.horizon
    preview_stride_steps: Annotated[int, at_least(1)] = 1
    preview_quantities: Annotated[tuple[str, ...], one_of(*PREVIEW_QUANTITIES)] = tuple(PREVIEW_QUANTITIES)
    load_error_integral: bool = False
    identified: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        # Relation: the quantities are distinct and in the documented order, so a layout has one spelling.
        order = [q for q in PREVIEW_QUANTITIES if q in self.preview_quantities]
        if list(self.preview_quantities) != order:
            raise ValueError(f"{type(self).__name__}.preview_quantities must be distinct and in the order "
                             f"{', '.join(PREVIEW_QUANTITIES)}, got {list(self.preview_quantities)!r}")

    @property
    def preview_offsets_steps(self) -> tuple[int, ...]:
        """The preview samples' offsets ahead of ``t``, in control steps (empty without a preview)."""
        if not self.preview:
            return ()
        return tuple(k * self.preview_stride_steps for k in range(1, self.preview_steps + 1))


def check_identification(options: ObservationOptions, identifies: tuple[str, ...], where: str,
                         estimator: str) -> None:
    """Refuse ``identified = true`` beside an estimator that identifies nothing (as an
    adaptive kind's ``adaptive = true`` is refused).

    Parameters
    ----------
    options : ObservationOptions
        The observation asked for.
    identifies : tuple of str
        What the estimator identifies (``Estimator.identifies``).
    where : str
        The table in the message (``"controller"``, ``"env"``).
    estimator : str
        The estimator's kind, for the message.

    Raises
    ------
    ConfigError
        One line naming the problem.
    """
    if options.identified and not identifies:
        raise ConfigError(f"[{where}.observation] identified = true needs an estimator that identifies the model, "
                          f"but [estimator] kind {estimator!r} identifies nothing (Estimator.identifies)")


def observation_vector(estimate: Estimate, sample: ReferenceSample) -> np.ndarray:
    """The default observation (`OBSERVATION_NAMES`).

    Parameters
    ----------
    estimate : Estimate
        The estimator's output.
    sample : ReferenceSample
        The load reference at the estimate's time.

    Returns
    -------
    numpy.ndarray
        The (25,) entries of `OBSERVATION_NAMES` (SI), clipped to `OBSERVATION_BOUNDS`.
    """
    values = np.concatenate((estimate.quad_position_m, estimate.quad_velocity_mps, estimate.load_position_m,
                             estimate.load_velocity_mps, estimate.swing_rad, estimate.swing_rate_radps,
                             sample.pos, sample.vel, sample.acc), axis=-1).astype(float, copy=False)
    # np.clip's arithmetic without its dispatch (as `Controller.bounded`); fields (n, k) give (n, 25).
    return np.minimum(np.maximum(values, _OBSERVATION_LOW), OBSERVATION_BOUNDS)


class PolicyObservation:
    """The observation of `ObservationOptions` for a controller of model `model` stepping
    every `control_dt_s` (module docstring).

    Parameters
    ----------
    options : ObservationOptions
        What it holds.
    model : PlantParams
        The nominal model, whose cable length and load mass stand in for the identified
        ones until the estimator reports them.
    control_dt_s : float
        The control step (s): the preview's spacing and the integral's step.

    Attributes
    ----------
    names : tuple of str
        Every entry's name, in order: `OBSERVATION_NAMES`, then per preview sample (k
        ahead, ``s k`` steps) its quantities' names suffixed ``_p<s k>``
        (``ref_x_m_p1``, ...), then `INTEGRAL_NAMES`, then ``identified_cable_length_m``,
        ``identified_load_mass_kg``: the complete layout, which a weights file records.
    bounds : numpy.ndarray
        Each entry lies in ``[-bounds, bounds]`` (clipped to it).
    state_names : tuple of str
        `INTEGRAL_NAMES` with the integral, else ``()``.
    """

    def __init__(self, options: ObservationOptions, model: PlantParams, control_dt_s: float) -> None:
        self.options = options
        self.control_dt_s = float(control_dt_s)
        self._nominal = (model.cable_length_m, model.load_mass_kg)
        names, bounds = list(OBSERVATION_NAMES), list(OBSERVATION_BOUNDS)
        self._quantities = options.preview_quantities
        self._offsets = options.preview_offsets_steps
        for offset in self._offsets:
            for quantity in self._quantities:
                entries, bound = PREVIEW_QUANTITIES[quantity]
                names += [f"{name}_p{offset}" for name in entries]
                bounds += [bound] * 3
        if options.load_error_integral:
            names += INTEGRAL_NAMES
            bounds += [_INTEGRAL_MS] * 3
        if options.identified:
            names += IDENTIFIED_NAMES
            bounds += _IDENTIFIED_BOUNDS
        self.names = tuple(names)
        self.bounds = np.array(bounds)
        self.state_names: tuple[str, ...] = INTEGRAL_NAMES if options.load_error_integral else ()
        self.integral_ms = np.zeros(3)
        """The load-error integral ``xi`` (3,) m s (zeros without it)."""
        picks = [i for i, q in enumerate(PREVIEW_QUANTITIES) if q in self._quantities]
        self._columns = np.array([3 * i + j for i in picks for j in range(3)], dtype=int)
        head = len(OBSERVATION_NAMES)
        self._preview_slice = slice(head, head + 3 * len(picks) * len(self._offsets))
        span = self._offsets[-1] if self._offsets else 0
        self._window = np.zeros((span, 9))  # row i: the reference at control step n + 1 + i
        self._window_start: int | None = None
        self._window_reference: Reference | None = None
        self._picks = np.array(self._offsets, dtype=int) - 1
        self._last: tuple[float, Reference, np.ndarray] | None = None  # (t, reference, p_ref(t)) of `vector`

    def reset(self) -> None:
        """A new episode: the integral starts at zero."""
        self.integral_ms = np.zeros(3)

    def get_state(self) -> np.ndarray:
        """The integral ``xi`` (3,) m s with ``load_error_integral``, else empty (`state_names`)."""
        return self.integral_ms.copy() if self.state_names else np.zeros(0)

    def set_state(self, state: np.ndarray) -> None:
        """Replace the integral by `state` (`state_names`; finite numbers, clipped to the bound).

        Raises
        ------
        ValueError
            When `state` has another size than `state_names` or is not finite.
        """
        values = np.asarray(state, dtype=float).reshape(-1)
        if values.shape != (len(self.state_names),) or not np.all(np.isfinite(values)):
            raise ValueError(f"the observation's state must be {len(self.state_names)} finite numbers "
                             f"({', '.join(self.state_names) or 'none'}), got {values.tolist()}")
        if self.state_names:
            self.integral_ms = np.clip(values, -_INTEGRAL_MS, _INTEGRAL_MS)

    def vector(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The observation at `t` (`names`), clipped to `bounds`; changes no state (the
        preview's samples are kept for the next step, a function of their time alone).

        Parameters
        ----------
        t : float
            The control time (s).
        estimate : Estimate
            The estimator's output.
        reference : Reference
            The load trajectory.

        Returns
        -------
        numpy.ndarray
            ``(len(names),)``.

        Raises
        ------
        ValueError
            For identified entries that are not finite.
        """
        now = reference.sample(t)
        head = observation_vector(estimate, now)
        if len(self.names) == len(OBSERVATION_NAMES):
            return head
        parts = [head]
        if self._offsets:
            bound = self.bounds[self._preview_slice]
            parts.append(np.clip(self._preview(t, reference), -bound, bound))
        if self.options.load_error_integral:
            parts.append(self.integral_ms.copy())
            self._last = (t, reference, np.array(now.pos, dtype=float))
        if self.options.identified:
            identified = estimate.identified
            values = (self._nominal if identified is None
                      else (identified.cable_length_m, identified.load_mass_kg))
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"estimate.identified is not finite: cable_length_m = {values[0]!r}, "
                                 f"load_mass_kg = {values[1]!r}")
            bound = self.bounds[-2:]
            parts.append(np.clip(np.array(values, dtype=float), -bound, bound))
        return np.concatenate(parts)

    def advance(self, t: float, estimate: Estimate, reference: Reference) -> None:
        """After the step at `t` acted: integrate its load error (with ``load_error_integral``).

        Parameters
        ----------
        t : float
            The control time (s).
        estimate : Estimate
            The step's estimate.
        reference : Reference
            The load trajectory.
        """
        if self.options.load_error_integral:
            last = self._last
            # The reference at t is a function of t alone: the one `vector` sampled serves.
            same = last is not None and last[0] == t and last[1] is reference
            position = last[2] if last is not None and same else reference.sample(t).pos
            error = position - estimate.load_position_m
            self.integral_ms = np.clip(self.integral_ms + self.control_dt_s * error, -_INTEGRAL_MS, _INTEGRAL_MS)

    def _preview(self, t: float, reference: Reference) -> np.ndarray:
        """The preview samples, each at ``(n + offset) dt`` when ``t = n dt`` is a control time,
        else at ``t + offset dt``. On the control-time grid a sample's time is a function of its
        step index alone, so the window of the previous step, shifted, holds the same numbers
        and a step samples the reference once (as `slungload.controllers.mpc.preview.PreviewWindow`
        does), whatever state was restored in between."""
        dt = self.control_dt_s
        n = round(t / dt)
        if n * dt != t:
            rows = [reference.sample(t + offset * dt) for offset in self._offsets]
            data = np.array([np.concatenate((r.pos, r.vel, r.acc)) for r in rows])
            return data[:, self._columns].reshape(-1)
        span = len(self._window)
        start = self._window_start
        shift = None if start is None or reference is not self._window_reference else n - start
        if shift is None or not 0 <= shift < span:
            fresh = range(span)
        else:
            self._window[:span - shift] = self._window[shift:]
            fresh = range(span - shift, span)
        for i in fresh:
            sample = reference.sample((n + 1 + i) * dt)
            row = self._window[i]
            row[0:3], row[3:6], row[6:9] = sample.pos, sample.vel, sample.acc
        self._window_start, self._window_reference = n, reference
        return self._window[self._picks][:, self._columns].reshape(-1)
