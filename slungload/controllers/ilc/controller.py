"""`kind = "ilc"`: a feedforward learned across repeated flights of one trajectory, on a base.

Iterative learning control (Bristow, Tharayil and Alleyne, IEEE Control Systems Magazine
26(3), 2006): the command at control step k of a flight is::

    a_cmd(k) = base(t_k, estimate, reference) + u_j(k)

with ``u_j`` (m/s^2, one value per step and axis) the feedforward of flight j. During a
flight the controller records the load error ``e_j(k) = p_ref(t_k) - p_L(k)`` from the
estimate; when the next flight begins (`reset`, or `update`) the feedforward takes the
norm-optimal step with a learning gain and a Q-filter on the lifted model
(`slungload.controllers.ilc.lifted`)::

    u_{j+1} = clip(Q (u_j + gamma (T^T T + rho I)^{-1} T^T e_j), +-max_feedforward_mps2)

``T`` is the lifted per-axis closed loop of the base on the linear model of ``[model]``
(docs/conventions.md, "The per-axis linear model"): its Markov parameters are the load's
response to an impulse of feedforward, the base flying `slungload.plant.linear_plant`
from hover (x for both horizontal axes, z for the vertical), so the one construction
serves any base; a base that is not linear is linearised by that response (an impulse
of 1e-3 m/s^2, less its flight without the impulse). The clip is a projection onto a
box, which never lengthens a step, so it keeps the monotone condition.

Robustness: ``0 < gamma < 2 (1 + rho / s_max^2)`` (``s_max`` the largest singular value
of T over `trial_duration_s`) makes ``||Q (I - gamma L T)||_2 < 1`` on the model: the
feedforward converges monotonically to its fixed point when the model is the plant. A
gain outside it is refused when the controller is built (`ValueError`, a one-line
`ConfigError` from a scenario). Where the plant differs from the model (a wrong cable
moves the pendulum mode), the Q-filter is what keeps the learning stable: it passes the
trajectory's low frequencies, where a cable-length error changes the response little,
and removes what lies near and above the pendulum mode (0.63 Hz for 0.62 m), where the
phase of the true response departs from the model's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np

from slungload.config import from_mapping, table_error
from slungload.constraints import Checked, nonnegative, positive
from slungload.controllers.base import Controller, ControllerBase
from slungload.controllers.ilc.lifted import LiftedAxis, gain_limit
from slungload.controllers.pd import PDOptions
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
from slungload.plant.linear_plant import LINEAR_STATES, MOTION_SIGNALS, linear_outputs, linear_plant
from slungload.plant.params import PlantParams
from slungload.reference import Reference
from slungload.trajectories import Hover

__all__ = ["ILCController", "ILCOptions", "closed_loop_markov", "ilc_options_from_table"]

_IMPULSE_MPS2 = 1e-3


@dataclass(frozen=True)
class ILCOptions(Checked):
    """Options of `ILCController` (scenario ``[controller]`` keys of kind "ilc"). SI units.

    Parameters
    ----------
    learning_gain : float
        ``gamma``, the norm-optimal step's gain, > 0, and below ``2 (1 + rho / s_max^2)``
        on the model (module docstring; 1 is the norm-optimal step itself).
    input_weight_s4 : float
        ``rho`` (s^4 = m^2 per (m/s^2)^2): the price of changing the feedforward between
        flights against the next flight's squared error, >= 0. Larger: smaller, smoother
        steps, the poorly observable directions learned slower.
    q_filter_hz : float or None
        The Q-filter's -3 dB frequency (Hz; a zero-phase Gaussian, `q_filter_gains`); None:
        no filter (Q = I). The default 0.2 Hz passes a figure eight of period 12 s (0.08 and
        0.17 Hz, gains 0.94 and 0.76) and leaves 1.4 % of the pendulum mode of a 0.5 m cable
        (0.70 Hz). A lower cutoff converges to a larger error, a higher one passes the
        pendulum mode, which the PD base leaves nearly undamped on the true plant and the
        lifted model puts at another frequency, so the error can grow between flights
        (measured: docs/findings/design.md, "Iterative learning control").
    trial_duration_s : float
        The length of the learned feedforward (s): a flight learns over its first so many
        seconds and flies the base alone after them.
    max_feedforward_mps2 : float
        Bound on each feedforward entry (m/s^2), > 0.
    learning : bool
        False: no update (the feedforward stays as it is; with nothing learned the command
        is exactly the base's).
    base : object
        The base controller's options (default ``PDOptions()``); their type names its kind
        (`controller_kind_of`). In a scenario: ``base`` a kind with ``base_options``, or a
        ``[controller.base]`` table.
    """

    learning_gain: Annotated[float, positive()] = 1.0
    input_weight_s4: Annotated[float, nonnegative()] = 1e-4
    q_filter_hz: Annotated[float | None, positive()] = 0.2
    trial_duration_s: Annotated[float, positive()] = 40.0
    max_feedforward_mps2: Annotated[float, positive()] = 3.0
    learning: bool = True
    base: Annotated[Any, base_options("ilc")] = PDOptions()

    @property
    def command_limit_mps2(self) -> float:
        """The controller's bound on each command entry (m/s^2): the base's."""
        return float(self.base.command_limit_mps2)


def ilc_options_from_table(table: Mapping[str, Any], where: str = "controller") -> ILCOptions:
    """The `ILCOptions` of a scenario's ``[controller]`` table (kind "ilc").

    Parameters
    ----------
    table : Mapping
        The keys of `ILCOptions`; the base as ``base = "kind"`` (default "pd") with
        ``base_options``, or a ``base`` table (``[controller.base]``: ``kind`` and its keys).
    where : str
        The table's name in error messages.

    Returns
    -------
    ILCOptions
        The checked options (`ConfigError` naming ``[where] key`` otherwise).
    """
    table = dict(table)
    base, base_table = base_from_table(table, where, "pd")
    if base == "ilc":
        raise ConfigError(f"[{where}] base must be another controller kind than 'ilc'")
    if base not in controller_kinds():
        raise ConfigError(f"[{where}] base: unknown controller kind {base!r} (known: {', '.join(controller_kinds())})")
    base_value = base_options_from_table(base, base_table, where)
    options = from_mapping(ILCOptions, table, where)
    try:
        return dataclasses.replace(options, base=base_value)
    except ValueError as exc:
        raise table_error(where, exc) from None


def _estimate(t: float, outputs: np.ndarray) -> Estimate:
    """The `Estimate` of the linear plant's outputs (`MOTION_SIGNALS` order)."""
    return Estimate(t, outputs[0:3].copy(), outputs[3:6].copy(), outputs[6:9].copy(), outputs[9:12].copy(),
                    outputs[12:14].copy(), outputs[14:16].copy(), np.zeros((2, 2)))


def closed_loop_markov(base: Controller, model: PlantParams, control_dt_s: float,
                       steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The Markov parameters of `base` flying the linear model of `model`, from a feedforward
    added to its command to the load position: horizontal (from x) and vertical.

    The base holds the load at the origin from hover (`slungload.plant.linear_plant`); an
    impulse of 1e-3 m/s^2 on every axis at step 0 is added to its command, and the load's
    response less that of the same flight without the impulse, per m/s^2, is ``h``:
    ``h[m]`` is the response at step ``m + 1``.

    Parameters
    ----------
    base : Controller
        The base (reset with a fixed seed before each of the two flights).
    model : PlantParams
        The nominal parameters (``[model]``).
    control_dt_s : float
        The control step (s).
    steps : int
        N, the trial's length in control steps.

    Returns
    -------
    tuple of numpy.ndarray
        ``h_xy`` and ``h_z``, (N,) each, m per m/s^2.
    """
    plant = linear_plant(model, control_dt_s)
    reference = Hover(position=(0.0, 0.0, 0.0))
    start = np.zeros(len(LINEAR_STATES))
    start[LINEAR_STATES.index("quad_z")] = model.cable_length_m
    load = [MOTION_SIGNALS.index(name) for name in ("load_x", "load_z")]

    def fly(impulse: float) -> np.ndarray:
        base.reset(np.random.default_rng(0))
        x = start.copy()
        out = np.zeros((steps, 2))
        for k in range(steps):
            t = k * control_dt_s
            u = np.asarray(base.act(t, _estimate(t, linear_outputs(plant, x)), reference), dtype=float)
            if k == 0:
                u = u + impulse
            x = plant.Ad @ x + plant.Bd @ u
            out[k] = linear_outputs(plant, x)[load]
        return out

    response = (fly(_IMPULSE_MPS2) - fly(0.0)) / _IMPULSE_MPS2
    return response[:, 0].copy(), response[:, 1].copy()


class ILCController(ControllerBase):
    """A base controller plus a feedforward learned across flights (module docstring).

    The feedforward survives `reset` (which first applies the update of the flight just
    flown), so flying the same controller again keeps learning; `feedforward_mps2` reads
    and writes it, `forget` clears it.

    Parameters
    ----------
    model : PlantParams
        The nominal plant (``[model]``): the lifted model, and whatever the base needs.
    control_dt_s : float
        The control step (s), > 0.
    options : ILCOptions
        The learning options and the base's (``options.base``).

    Raises
    ------
    ValueError
        A learning gain outside the monotone condition on the model (one line naming it
        and the bound).

    Attributes
    ----------
    base : Controller
        The base controller.
    gain_limit : float
        ``2 (1 + rho / s_max^2)`` on the model: the gain must stay below it.
    """

    name = "ilc"
    learns_across_episodes = True

    def __init__(self, model: PlantParams, control_dt_s: float, options: ILCOptions = ILCOptions()) -> None:
        super().__init__(model, control_dt_s, options)
        kind = controller_kind_of(options.base)[1]
        self.base: Controller = kind.controller(model, self.control_dt_s, options.base)
        self.steps = max(2, round(options.trial_duration_s / self.control_dt_s))
        # The learned part covers steps 0 .. N-2: the error at step k + 1 is the first that
        # a feedforward at step k moves.
        probe_options = (dataclasses.replace(options.base, learning=False)
                         if hasattr(options.base, "learning") else options.base)
        probe = kind.controller(model, self.control_dt_s, probe_options)
        h_xy, h_z = closed_loop_markov(probe, model, self.control_dt_s, self.steps - 1)
        limit = min(gain_limit(h_xy, options.input_weight_s4), gain_limit(h_z, options.input_weight_s4))
        self.gain_limit = limit
        if not options.learning_gain < limit:
            raise ValueError(f"learning_gain {options.learning_gain!r} breaks the monotone-convergence condition "
                             f"0 < gain < 2 (1 + rho / s_max^2) = {limit:.6g} on the model (cable "
                             f"{model.cable_length_m!r} m, rho {options.input_weight_s4!r} s^4)")
        self._axes = tuple(LiftedAxis(h, options.input_weight_s4, options.learning_gain, options.q_filter_hz,
                                      self.control_dt_s) for h in (h_xy, h_z))
        self._learning = bool(options.learning)
        self._feedforward = np.zeros((self.steps, 3))
        self._errors = np.zeros((self.steps, 3))
        self._recorded = 0
        self._updates = 0
        self.reset(np.random.default_rng(0))

    @property
    def learning(self) -> bool:
        """Whether flights update the feedforward; set False to replay it as it is."""
        return self._learning

    @learning.setter
    def learning(self, value: bool) -> None:
        self._learning = bool(value)

    @property
    def feedforward_mps2(self) -> np.ndarray:
        """The learned feedforward (N, 3) m/s^2, row k added at control step k (a copy)."""
        return self._feedforward.copy()

    @feedforward_mps2.setter
    def feedforward_mps2(self, value: np.ndarray) -> None:
        table = np.array(value, dtype=float)
        if table.shape != self._feedforward.shape or not np.all(np.isfinite(table)):
            raise ValueError(f"feedforward_mps2 must be a finite {self._feedforward.shape} array, got shape "
                             f"{table.shape}")
        self._feedforward = table
        self._recorded = 0

    @property
    def updates(self) -> int:
        """How many flights have updated the feedforward."""
        return self._updates

    def forget(self) -> None:
        """Drop the learned feedforward and the flight being recorded."""
        self._feedforward[:] = 0.0
        self._recorded = 0
        self._updates = 0

    def update(self) -> None:
        """Apply the update of the flight recorded since the last one (nothing when none was,
        or with learning off); `reset` calls it."""
        n = self._recorded - 1
        self._recorded = 0
        if not self._learning or n < 1:
            return
        errors = self._errors[1:n + 1]
        for axis, lifted in ((0, self._axes[0]), (1, self._axes[0]), (2, self._axes[1])):
            self._feedforward[:-1, axis] = lifted.update(self._feedforward[:-1, axis], errors[:, axis])
        limit = self.options.max_feedforward_mps2
        np.clip(self._feedforward, -limit, limit, out=self._feedforward)
        self._updates += 1

    def reset(self, rng: np.random.Generator) -> None:
        """New flight: the last flight's update (`update`), then the base's reset.

        Parameters
        ----------
        rng : numpy.random.Generator
            The base draws from it.
        """
        self.update()
        self.base.reset(rng)

    def unclipped_command(self, t: float, estimate: Estimate, reference: Reference) -> np.ndarray:
        """The base's command plus the feedforward of this step (`ControllerBase.unclipped_command`)."""
        k = round(t / self.control_dt_s)
        command = np.asarray(self.base.act(t, estimate, reference), dtype=float)
        if not 0 <= k < self.steps:
            return command
        if self._learning and k == self._recorded:
            self._errors[k] = reference.sample(t).pos - estimate.load_position_m
            self._recorded = k + 1
        return command + self._feedforward[k]

    def stats(self) -> dict[str, Any]:
        """The base's statistics and ``ilc_updates`` (flights that updated the feedforward).

        Returns
        -------
        dict
            JSON-serialisable values.
        """
        return {**self.base.stats(), "ilc_updates": self._updates}


register_controller("ilc", ControllerKind(ILCController, ILCOptions, ilc_options_from_table))
