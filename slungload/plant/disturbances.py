"""Disturbances: wind (mean plus gusts) and mid-flight changes of the cable or the load."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from slungload.constraints import Checked, nonnegative, one_of, positive
from slungload.plant.dryden import DRYDEN_ALTITUDE_M, LOW_ALTITUDE_WIND_20FT_MPS, DrydenFilter, dryden_low_altitude
from slungload.plant.dynamics import CABLE_RATE, quad_velocity
from slungload.plant.elastic_cable import elastic_event_state
from slungload.plant.params import PlantParams

__all__ = [
    "DRYDEN_LIGHT",
    "DRYDEN_MODERATE",
    "WindParams",
    "WindModel",
    "PlantEvent",
    "apply_event",
]


_LIGHT_SIGMA_MPS, _LOW_ALTITUDE_SCALE_M = dryden_low_altitude(DRYDEN_ALTITUDE_M, LOW_ALTITUDE_WIND_20FT_MPS["light"])
_MODERATE_SIGMA_MPS, _ = dryden_low_altitude(DRYDEN_ALTITUDE_M, LOW_ALTITUDE_WIND_20FT_MPS["moderate"])


@dataclass(frozen=True)
class WindParams(Checked):
    """Wind in the world frame (scenario table ``[wind]``).

    The air velocity is ``mean_mps + g(t)``, sampled at the control rate and held over a
    control step; it acts through the drag coefficients of `PlantParams` on vehicle and
    load. The gust ``g`` is one of two models:

    - ``model = "gauss_markov"``: each component a first-order Gauss-Markov
      (Ornstein-Uhlenbeck) process of stationary std ``gust_std_mps`` and correlation time
      ``gust_time_constant_s``;
    - ``model = "dryden"``: Dryden turbulence (MIL-F-8785C, MIL-HDBK-1797; `slungload.plant.dryden`),
      components u, v, w along world x, y, z of intensities ``dryden_sigma_mps`` and scale
      lengths ``dryden_scale_m``, flown through at ``dryden_airspeed_mps``. The defaults are
      MIL-F-8785C's low-altitude model at 10 ft with light intensity (`DRYDEN_LIGHT`;
      `DRYDEN_MODERATE` doubles the intensities).

    Parameters
    ----------
    mean_mps : tuple of float
        Mean air velocity (3,) m/s.
    gust_std_mps : float
        Gauss-Markov: stationary std of each gust component (m/s), >= 0.
    gust_time_constant_s : float
        Gauss-Markov: correlation time of the gusts (s), > 0.
    model : str
        The gust model: ``"gauss_markov"`` or ``"dryden"``.
    dryden_sigma_mps : tuple of 3 float
        Dryden: intensities ``(sigma_u, sigma_v, sigma_w)`` (m/s), >= 0.
    dryden_scale_m : tuple of 3 float
        Dryden: scale lengths ``(L_u, L_v, L_w)`` (m, MIL-F-8785C's convention), > 0.
    dryden_airspeed_mps : float
        Dryden: the airspeed ``V`` (m/s) the frozen field passes the vehicle at, > 0; the
        gusts' correlation times are ``L / V``. Default 5 m/s (an assumption: a small
        multirotor's speed through the air, its own or the wind's).
    """

    mean_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_mps: Annotated[float, nonnegative()] = 0.0
    gust_time_constant_s: Annotated[float, positive()] = 2.0
    model: Annotated[str, one_of("gauss_markov", "dryden")] = "gauss_markov"
    dryden_sigma_mps: Annotated[tuple[float, float, float], nonnegative()] = _LIGHT_SIGMA_MPS
    dryden_scale_m: Annotated[tuple[float, float, float], positive()] = _LOW_ALTITUDE_SCALE_M
    dryden_airspeed_mps: Annotated[float, positive()] = 5.0


DRYDEN_LIGHT = WindParams(model="dryden")
"""Light Dryden turbulence, MIL-F-8785C's low-altitude model at 10 ft with ``W_20`` = 15 kt:
intensities (1.51, 1.51, 0.77) m/s, scale lengths (23.1, 23.1, 3.05) m, airspeed 5 m/s."""

DRYDEN_MODERATE = WindParams(model="dryden", dryden_sigma_mps=_MODERATE_SIGMA_MPS)
"""Moderate Dryden turbulence (``W_20`` = 30 kt): intensities (3.03, 3.03, 1.54) m/s, the
scale lengths and airspeed of `DRYDEN_LIGHT`."""


class WindModel:
    """The wind's time history: exact discretisation of the gust process at ``dt_s``.

    Parameters
    ----------
    params : WindParams
        The wind.
    dt_s : float
        The control step (s) over which a wind value is held.
    """

    def __init__(self, params: WindParams, dt_s: float) -> None:
        self.params = params
        self._mean = np.asarray(params.mean_mps, dtype=float)
        self._phi = math.exp(-dt_s / params.gust_time_constant_s)
        self._drive = params.gust_std_mps * math.sqrt(1.0 - self._phi**2)
        self._dryden = (DrydenFilter(params.dryden_sigma_mps, params.dryden_scale_m, params.dryden_airspeed_mps,
                                     dt_s) if params.model == "dryden" else None)
        self.state_names: tuple[str, ...] = (DrydenFilter.STATE_NAMES if self._dryden is not None
                                             else ("gust_x_mps", "gust_y_mps", "gust_z_mps"))
        """The state `get_state` and `set_state` read and write: the gust (m/s, world frame),
        or with Dryden the filter's states (`DrydenFilter.STATE_NAMES`)."""
        self._state = np.zeros(len(self.state_names))
        self._gust = np.zeros(3)
        self._rng = np.random.default_rng(0)

    def get_state(self) -> np.ndarray:
        """The current gust, or with Dryden the filter's states.

        Returns
        -------
        numpy.ndarray
            (3,) or (5,) m/s, laid out as `state_names`; zero without gusts.
        """
        return self._state.copy() if self._dryden is not None else self._gust.copy()

    def set_state(self, state: np.ndarray) -> None:
        """Replace the current gust (or the Dryden filter's states), e.g. by the one a compiled flight reached.

        Parameters
        ----------
        state : numpy.ndarray
            (3,) or (5,) m/s, laid out as `state_names`.
        """
        values = np.array(state, dtype=float)
        if values.shape != (len(self.state_names),):
            raise ValueError(f"the wind's state is {', '.join(self.state_names)} (m/s), got shape {values.shape}")
        if self._dryden is not None:
            self._state = values
            self._gust = self._dryden.output @ values
        else:
            self._gust = values

    @property
    def wind_mps(self) -> np.ndarray:
        """The air velocity now, ``mean + gust`` (3,) m/s, as `reset` and `advance` return it."""
        return self._mean + self._gust

    @property
    def mean_mps(self) -> np.ndarray:
        """A copy of the mean air velocity (3,) m/s."""
        return self._mean.copy()

    @property
    def gust_decay(self) -> float:
        """Gauss-Markov: ``phi = exp(-dt_s / gust_time_constant_s)``; each step's gust is ``phi gust + drive w``."""
        return self._phi

    @property
    def gust_drive_mps(self) -> float:
        """Gauss-Markov: ``drive = gust_std_mps sqrt(1 - phi^2)`` (m/s), scaling the standard normal draws ``w``."""
        return self._drive

    @property
    def dryden(self) -> DrydenFilter | None:
        """The Dryden filter (``model = "dryden"``), else None."""
        return self._dryden

    @property
    def rng(self) -> np.random.Generator:
        """The Generator the gusts are drawn from: the one given to `reset`."""
        return self._rng

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Draw the initial gust (or Dryden filter state) from the stationary law.

        Parameters
        ----------
        rng : numpy.random.Generator
            Every gust from now on is drawn from it.

        Returns
        -------
        numpy.ndarray
            The air velocity (3,) m/s.
        """
        self._rng = rng
        if self._dryden is not None:
            self._state = self._dryden.stationary_gain @ rng.standard_normal(len(self.state_names))
            self._gust = self._dryden.output @ self._state
        else:
            self._gust = (self.params.gust_std_mps * rng.standard_normal(3) if self.params.gust_std_mps > 0
                          else np.zeros(3))
        return self._mean + self._gust

    def advance(self) -> np.ndarray:
        """The wind of the next control step.

        Returns
        -------
        numpy.ndarray
            The air velocity (3,) m/s.
        """
        if self._dryden is not None:
            self._state = (self._dryden.transition @ self._state
                           + self._dryden.noise_gain @ self._rng.standard_normal(len(self.state_names)))
            self._gust = self._dryden.output @ self._state
        elif self.params.gust_std_mps > 0:
            self._gust = self._phi * self._gust + self._drive * self._rng.standard_normal(3)
        return self._mean + self._gust


@dataclass(frozen=True)
class PlantEvent(Checked):
    """A change of the true plant (scenario ``[[events]]``); ``None`` keeps a value.

    Parameters
    ----------
    t_s : float
        When (s), >= 0.
    cable_length_m : float or None
        The new cable length (m).
    load_mass_kg : float or None
        The new load mass (kg).
    """

    t_s: Annotated[float, nonnegative()]
    cable_length_m: Annotated[float | None, positive()] = None
    load_mass_kg: Annotated[float | None, positive()] = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.cable_length_m is None and self.load_mass_kg is None:
            raise ValueError("PlantEvent needs cable_length_m or load_mass_kg")


def apply_event(x: np.ndarray, params: PlantParams, event: PlantEvent) -> tuple[np.ndarray, PlantParams]:
    """State and parameters just after `event`.

    Cable length: the load keeps its position and velocity, the cable its direction
    ``q`` (so the swing angles are continuous) and the vehicle its velocity (finite
    rotor forces cannot change it in an instant). Then ``L q_dot = v_L - v_Q`` gives
    ``q_dot_new = q_dot L_old / L_new``; the vehicle's position ``x_L - L q`` moves by
    ``-(L_new - L_old) q``, which is what a winch that reels the cable in or out between
    two control steps does to the vehicle-load distance. On the elastic cable
    (`slungload.plant.elastic_cable.elastic_event_state`) the same: the vehicle moves along
    the cable by the change, its velocity and the stretch stay.

    Load mass: positions and velocities stay (a part of the load leaves, or is added,
    at the load's own velocity, so no impulse acts on what remains). The flight
    controller keeps the take-off mass it was configured with.

    Parameters
    ----------
    x : numpy.ndarray
        The state before the event.
    params : PlantParams
        The true parameters before it.
    event : PlantEvent
        The event.

    Returns
    -------
    tuple
        The state and the `PlantParams` after it.
    """
    x = np.array(x, dtype=float)
    changes: dict[str, float] = {}
    if params.takeoff_mass_kg is None:
        changes["takeoff_mass_kg"] = params.vehicle_mass_kg
    if event.cable_length_m is not None and params.cable_model == "elastic":
        x = elastic_event_state(x, params.cable_length_m, event.cable_length_m)
        changes["cable_length_m"] = event.cable_length_m
    elif event.cable_length_m is not None:
        v_quad = quad_velocity(x, params.cable_length_m)
        x[CABLE_RATE] = (x[3:6] - v_quad) / event.cable_length_m
        changes["cable_length_m"] = event.cable_length_m
    if event.load_mass_kg is not None:
        changes["load_mass_kg"] = event.load_mass_kg
    return x, params.replace(**changes)
