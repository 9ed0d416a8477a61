"""Certainty-equivalence adaptation, shared by the adaptive `lqr`, `lqi`, `mpc` and `geometric`.

With ``adaptive = true`` a model-based kind designs from the model the estimator has
identified (``Estimate.identified``: cable length and load mass) instead of the nominal
``[model]``, and from the nominal model while nothing is identified yet (``identified``
is None). The design model is the nominal one with the identified cable length and load
mass, and the take-off mass ``m_v`` the flight controller was calibrated with kept at the
nominal model's (``PlantParams.vehicle_mass_kg``): the flight controller forms
``F = m_v (a_cmd + g e3)`` with that mass whatever load hangs below.

What the identified values change:

- the cable length: the vehicle's reference ``p_Q,ref = p_ref + L e3`` (the lift), the
  small-angle reference swing offset ``x_Q,ref = x_ref - L swing_ref``, and the swing
  dynamics of the per-axis linear model (LQR gains, MPC prediction and terminal cost),
  or the cable loop's ``m_Q l`` (geometric);
- the load mass: the thrust. A kind that commands the vehicle's acceleration ``a``
  (`lqr`, `lqi`, `mpc`) needs ``F = M (a + g e3)`` with ``M`` the identified total mass,
  so it sends ``a_cmd = (M / m_v)(a + g e3) - g e3`` (`ModelAdapter.compensated`); the
  geometric controller forms its force with ``M`` and divides by ``m_v`` itself.

Re-solving: the design follows the identified values with a dead band. When the cable
length differs from the design's by more than ``adapt_tolerance_m`` or the load mass by
more than ``adapt_tolerance_kg``, the kind re-designs at the identified values; between
re-designs each step costs what the non-adaptive kind's does, plus the mass ratio. A
re-design costs two DARE solutions for `lqr`, four for `lqi`, and for `mpc` the DAREs,
the condensed QPs and a new CasADi step function with its three QP solvers; for
`geometric` five products (timed by `slungload.bench.controllers`; measured:
docs/findings/design.md, "Speed"). The dead band bounds what it leaves:
a lift error of at most ``adapt_tolerance_m`` and a vertical force error of at most
``adapt_tolerance_kg g``; with the defaults (2 mm, 1 g) that is 2 mm and, against the
LQR's vertical gain, under 1 mm of height. `reset` returns to the nominal design.

Projection: before it is designed from, each identified value is clipped to the range the
designer knows it lies in (``cable_length_range_m``, ``load_mass_range_kg``), the
parameter projection of adaptive control (Ioannou and Sun, "Robust Adaptive Control",
1996, Sec. 4.4.2). A filter's estimate may leave the physical set in a transient (a light
load's identified mass dips below zero while the figure eight starts at full speed), and a
design from a negative mass or cable has no meaning.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np

from slungload.constraints import Checked, positive
from slungload.estimate import Estimate, IdentifiedModel
from slungload.plant.params import PlantParams

__all__ = [
    "AdaptationOptions",
    "ModelAdapter",
    "CertaintyEquivalence",
    "wants_identification",
]


@dataclass(frozen=True)
class AdaptationOptions(Checked):
    """Whether a model-based kind adapts to the identified model, and its dead band
    (module docstring). In a scenario its keys stand flat beside the kind's others.

    Parameters
    ----------
    adaptive : bool
        Design from ``Estimate.identified`` (certainty equivalence); needs an estimator
        that identifies the model (``Estimator.identifies`` not empty). Default False:
        the nominal ``[model]`` only.
    adapt_tolerance_m : float
        Re-design when the identified cable length moves by more than this (m), > 0.
        Default 0.002 m: at most 2 mm of lift error.
    adapt_tolerance_kg : float
        Re-design when the identified load mass moves by more than this (kg), > 0.
        Default 0.001 kg: at most 9.8 mN of vertical force error.
    cable_length_range_m : tuple of 2 float
        ``(low, high)``, m: the identified cable length is clipped to it before a design
        (projection, module docstring). Default (0.05, 5.0).
    load_mass_range_kg : tuple of 2 float
        ``(low, high)``, kg: the identified load mass is clipped to it. Default (0.001, 5.0).
    """

    adaptive: bool = False
    adapt_tolerance_m: Annotated[float, positive()] = 0.002
    adapt_tolerance_kg: Annotated[float, positive()] = 0.001
    cable_length_range_m: Annotated[tuple[float, float], positive()] = (0.05, 5.0)
    load_mass_range_kg: Annotated[tuple[float, float], positive()] = (0.001, 5.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        # Relation: each range is (low, high) with low < high.
        for name in ("cable_length_range_m", "load_mass_range_kg"):
            low, high = getattr(self, name)
            if not low < high:
                raise ValueError(f"{type(self).__name__}.{name} must be (low, high) with low < high, "
                                 f"got {list(getattr(self, name))!r}")


class ModelAdapter:
    """The model an adaptive kind designs from, following ``Estimate.identified`` with a
    dead band (module docstring).

    Parameters
    ----------
    nominal : PlantParams
        The nominal model (``[model]``), the design until something is identified.
    options : AdaptationOptions
        The dead band.

    Attributes
    ----------
    model : PlantParams
        The current design model.
    redesigns : int
        Re-designs since the last `reset`.
    """

    def __init__(self, nominal: PlantParams, options: AdaptationOptions) -> None:
        self.nominal = nominal
        self.options = options
        self._calibrated_mass_kg = nominal.vehicle_mass_kg
        self.reset()

    def reset(self) -> None:
        """Return to the nominal model (a new episode: nothing identified yet)."""
        self.model = self.nominal
        self.redesigns = 0

    def update(self, identified: IdentifiedModel | None) -> bool:
        """Move the design model to `identified` (projected onto the options' ranges) when it
        left the dead band.

        Parameters
        ----------
        identified : IdentifiedModel or None
            This step's identification; None keeps the design.

        Returns
        -------
        bool
            Whether the design model changed (the kind re-designs).
        """
        if identified is None:
            return False
        length, mass = identified.cable_length_m, identified.load_mass_kg
        if not (math.isfinite(length) and math.isfinite(mass)):
            raise ValueError(f"estimate.identified is not finite: cable_length_m = {length!r}, "
                             f"load_mass_kg = {mass!r}")
        length = min(max(length, self.options.cable_length_range_m[0]), self.options.cable_length_range_m[1])
        mass = min(max(mass, self.options.load_mass_range_kg[0]), self.options.load_mass_range_kg[1])
        if (abs(length - self.model.cable_length_m) <= self.options.adapt_tolerance_m
                and abs(mass - self.model.load_mass_kg) <= self.options.adapt_tolerance_kg):
            return False
        self.model = self.nominal.replace(cable_length_m=length, load_mass_kg=mass,
                                          takeoff_mass_kg=self._calibrated_mass_kg)
        self.redesigns += 1
        return True

    def compensated(self, command_mps2: np.ndarray) -> np.ndarray:
        """The command that gives the design model's total mass the acceleration
        `command_mps2` through a flight controller calibrated with ``m_v``:
        ``(M / m_v)(a + g e3) - g e3`` (module docstring); `command_mps2` itself when the
        two masses agree.

        Parameters
        ----------
        command_mps2 : numpy.ndarray
            The vehicle acceleration the law wants (3,) m/s^2.

        Returns
        -------
        numpy.ndarray
            The command to send (3,) m/s^2, before the kind's bound.
        """
        ratio = self.model.total_mass_kg / self.model.vehicle_mass_kg
        if ratio == 1.0:
            return command_mps2
        out = ratio * np.asarray(command_mps2, dtype=float)
        out[2] += (ratio - 1.0) * self.model.gravity_mps2
        return out


class CertaintyEquivalence:
    """The adaptive part of a model-based kind, listed before `ControllerBase` among its
    bases: the kind implements `design` (build everything that depends on the model),
    sets `nominal_state_names` unless it has no state, and calls `start_design` in its
    ``__init__``, `adapt` at the start of its law and, if it commands the vehicle's
    acceleration, `thrust_compensated` on its result. `reset`
    returns to the nominal design. A kind with ``adaptive = false`` has no adapter: it
    designs once from the nominal model and `adapt` and `thrust_compensated` do nothing.

    Attributes
    ----------
    adapter : ModelAdapter or None
        The design model's keeper; None when the kind does not adapt.
    """

    model: PlantParams
    adapter: ModelAdapter | None
    nominal_state_names: tuple[str, ...] | None = ()
    """The kind's `state_names` when it does not adapt (None: not declared, e.g. `mpc`)."""

    @property
    def state_names(self) -> tuple[str, ...] | None:
        """`nominal_state_names`; None when the kind adapts: its design follows
        ``Estimate.identified``, which a state vector read back by `set_state` and the
        python-control form's estimate inputs do not carry (`slungload.interop` refuses it)."""
        return self.nominal_state_names if self.adapter is None else None

    def start_design(self, options: AdaptationOptions) -> None:
        """Keep an adapter if `options` ask for it, and design from the nominal model.

        Parameters
        ----------
        options : AdaptationOptions
            The kind's adaptation options.
        """
        self.adapter = ModelAdapter(self.model, options) if options.adaptive else None
        self.design(self.model)

    def design(self, model: PlantParams) -> None:
        """Build what the kind derives from `model` (gains, predictions, solvers).

        Parameters
        ----------
        model : PlantParams
            The nominal or the identified model.
        """
        raise NotImplementedError(f"{type(self).__name__} must implement design(model)")

    @property
    def design_model(self) -> PlantParams:
        """The model the current design was built from: the adapter's, or the nominal ``model``."""
        return self.model if self.adapter is None else self.adapter.model

    @property
    def redesigns(self) -> int:
        """Re-designs since the episode started (0 for a kind that does not adapt)."""
        return 0 if self.adapter is None else self.adapter.redesigns

    def restart_design(self) -> None:
        """Return to the nominal design (a new episode), re-designing only if it had moved."""
        if self.adapter is not None and self.adapter.model is not self.model:
            self.adapter.reset()
            self.design(self.model)

    def reset(self, rng: np.random.Generator) -> None:
        """Return to the nominal design, then the kind's other bases' `reset`.

        Parameters
        ----------
        rng : numpy.random.Generator
            Passed on.
        """
        self.restart_design()
        super().reset(rng)  # type: ignore[misc]  # a mixin: the kind's Controller base, next in its MRO, has reset

    def adapt(self, estimate: Estimate) -> None:
        """Re-design when ``estimate.identified`` left the dead band of the design.

        Parameters
        ----------
        estimate : Estimate
            This step's estimate.
        """
        if self.adapter is not None and self.adapter.update(estimate.identified):
            self.design(self.adapter.model)

    def thrust_compensated(self, command_mps2: np.ndarray) -> np.ndarray:
        """`ModelAdapter.compensated` of the design; `command_mps2` unchanged without adapter.

        Parameters
        ----------
        command_mps2 : numpy.ndarray
            The vehicle acceleration (3,) m/s^2 the law wants.

        Returns
        -------
        numpy.ndarray
            The command (3,) m/s^2 to send.
        """
        return command_mps2 if self.adapter is None else self.adapter.compensated(command_mps2)


def wants_identification(options: Any) -> bool:
    """Whether controller `options` (or any options nested in them, a learner's base
    included) hold `AdaptationOptions` with ``adaptive = true``.

    Parameters
    ----------
    options : object
        A controller kind's options (a dataclass; anything else adapts nothing).

    Returns
    -------
    bool
    """
    if isinstance(options, AdaptationOptions):
        return options.adaptive
    if not dataclasses.is_dataclass(options) or isinstance(options, type):
        return False
    return any(wants_identification(getattr(options, f.name)) for f in dataclasses.fields(options))
