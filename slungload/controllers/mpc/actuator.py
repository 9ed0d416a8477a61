"""The flight controller's acceleration response, identified from the nominal model.

The plant's flight controller (`slungload.plant.flight_controller`) turns a commanded
world-frame acceleration into a thrust vector through its attitude loop, so the
vehicle's acceleration follows a command late. `identify_actuator` measures that
response on the *model*: it holds a step command of `STEP_MPS2` along one axis on the
model's flight controller driving a rigid body of the model's total mass (vehicle and
load lumped, as the MPC's linear model neglects the load's pull) and inertia, with the
model's rotor lag if it has one, integrated by RK4, and fits to the delivered
acceleration ``a(t) = f (R e3)_i / m - g e3`` either a first-order lag
``tau a_dot = a_cmd - a`` (`scipy.optimize.minimize_scalar` over ``tau``) or a
second-order response ``a_ddot = w^2 (a_cmd - a) - 2 zeta w a_dot`` (Nelder-Mead over
``w, zeta``) by least squares, keeping the fit's residual. Fits are cached per
`PlantParams` (a frozen, hashable dataclass).

For the Hummingbird preset (`tests/test_mpc_actuator.py`) horizontally the second-order
fit is the attitude loop itself (its bandwidth and damping), since the horizontal
acceleration is ``g tan(tilt)`` and the tilt follows the roll/pitch loop; the best
first-order lag cannot reproduce the slow start and fits far worse. The fitted values:
docs/findings/design.md, "The flight controller's response". Vertically the collective
thrust acts at once (no state) unless the model has rotor lag, whose time constant the
fit then returns.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from slungload.plant.dynamics import FLOAT_OPS, cross, param_vector, rotation_columns
from slungload.plant.flight_controller import flight_control_terms
from slungload.plant.linear_model import zero_order_hold
from slungload.plant.params import PlantParams

__all__ = [
    "STEP_MPS2",
    "DURATION_S",
    "DT_S",
    "ACTUATOR_MODELS",
    "MIN_TIME_CONSTANT_S",
    "ActuatorModel",
    "step_response",
    "identify_actuator",
    "ActuatorStates",
]

STEP_MPS2 = 1.0
"""Size of the identification step (m/s^2), small enough to stay far from the tilt limit."""
DURATION_S = 0.5
"""Length of the identified response (s): several attitude-loop time constants."""
DT_S = 5e-4
"""RK4 step of the identification (s)."""


ACTUATOR_MODELS = ("none", "first_order", "second_order")
"""Values of `MPCOptions.actuator_model`."""
MIN_TIME_CONSTANT_S = 1e-3
"""A fitted first-order lag below this (s) counts as an immediate response (no state)."""


@dataclass(frozen=True)
class ActuatorModel:
    """A fitted linear response ``a = C xi``, ``xi_dot = A xi + B a_cmd`` of one axis.

    Parameters
    ----------
    kind : str
        ``"first_order"`` (``tau a_dot = a_cmd - a``; state ``a``) or ``"second_order"``
        (``a_ddot = w^2 (a_cmd - a) - 2 zeta w a_dot``; state ``[a, a_dot]``).
    time_constant_s : float
        ``tau`` (s; NaN for second order).
    natural_frequency_radps, damping : float
        ``w`` (rad/s) and ``zeta`` (NaN for first order).
    fit_rms : float
        The rms of the fit's residual as a fraction of the step.
    t_s, response : numpy.ndarray
        The sampled step response ``a(t) / a_step`` the fit was made to (s, fraction).
    """

    kind: str
    time_constant_s: float
    natural_frequency_radps: float
    damping: float
    fit_rms: float
    t_s: np.ndarray
    response: np.ndarray

    @property
    def states(self) -> int:
        """Number of actuator states (1 or 2)."""
        return 1 if self.kind == "first_order" else 2

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fitted response as a continuous state-space model.

        Returns
        -------
        tuple of numpy.ndarray
            ``A`` (m, m), ``B`` (m, 1), ``C`` (1, m).
        """
        if self.kind == "first_order":
            tau = self.time_constant_s
            return np.array([[-1.0 / tau]]), np.array([[1.0 / tau]]), np.array([[1.0]])
        w, zeta = self.natural_frequency_radps, self.damping
        return (np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]]), np.array([[0.0], [w * w]]),
                np.array([[1.0, 0.0]]))

    def predicted_response(self, t_s: np.ndarray) -> np.ndarray:
        """Step response of the fitted model.

        Parameters
        ----------
        t_s : numpy.ndarray
            Times (s).

        Returns
        -------
        numpy.ndarray
            ``a(t) / a_step`` at `t_s`.
        """
        A, B, C = self.matrices()
        # a(t) = C A^-1 (expm(A t) - I) B for a unit step from rest.
        A_inv_B = np.linalg.solve(A, B)
        return np.array([(C @ (scipy.linalg.expm(A * t) @ A_inv_B - A_inv_B))[0, 0] for t in t_s])


def _vehicle_derivative(state: np.ndarray, command: np.ndarray, params: PlantParams) -> np.ndarray:
    """Derivative of ``[v (3), quaternion (4), body rate (3), applied thrust and moments (4)]``
    of the lumped rigid body under the model's flight controller (world frame, SI)."""
    p = param_vector(params)
    quat, rate, applied = state[3:7], state[7:10], state[10:14]
    thrust_cmd, moment_cmd = flight_control_terms(quat.tolist(), rate.tolist(), command.tolist(), p, FLOAT_OPS)
    if params.rotor_lag_s > 0.0:
        thrust, moment = applied[0], applied[1:4]
        lag = (np.array([thrust_cmd, *moment_cmd]) - applied) / params.rotor_lag_s
    else:
        thrust, moment = thrust_cmd, np.asarray(moment_cmd)
        lag = np.zeros(4)
    _, _, b3 = rotation_columns(quat.tolist())
    accel = thrust * np.asarray(b3) / params.total_mass_kg - np.array([0.0, 0.0, params.gravity_mps2])
    qw, qx, qy, qz = quat
    wx, wy, wz = rate
    quat_dot = 0.5 * np.array([-(qx * wx + qy * wy + qz * wz), qw * wx + qy * wz - qz * wy,
                               qw * wy + qz * wx - qx * wz, qw * wz + qx * wy - qy * wx])
    inertia = np.asarray(params.inertia_kgm2)
    rate_dot = (np.asarray(moment) - np.asarray(cross(rate.tolist(), (inertia * rate).tolist()))) / inertia
    return np.concatenate([accel, quat_dot, rate_dot, lag])


def step_response(params: PlantParams, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """The step response of the lumped vehicle under the flight controller of `params`,
    starting level at hover, to a step command of `STEP_MPS2` on one axis.

    Parameters
    ----------
    params : PlantParams
        The (nominal) parameters whose flight controller is identified.
    axis : int
        World axis (0 = x, 2 = z).

    Returns
    -------
    tuple of numpy.ndarray
        Times (s) and the delivered acceleration along `axis` as a fraction of the step.
    """
    command = np.zeros(3)
    command[axis] = STEP_MPS2
    state = np.zeros(14)
    state[3] = 1.0
    state[10] = params.total_mass_kg * params.gravity_mps2
    steps = round(DURATION_S / DT_S)
    times, response = [0.0], [_vehicle_derivative(state, command, params)[axis] / STEP_MPS2]
    for k in range(steps):
        k1 = _vehicle_derivative(state, command, params)
        k2 = _vehicle_derivative(state + 0.5 * DT_S * k1, command, params)
        k3 = _vehicle_derivative(state + 0.5 * DT_S * k2, command, params)
        k4 = _vehicle_derivative(state + DT_S * k3, command, params)
        state = state + DT_S / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        state[3:7] /= np.linalg.norm(state[3:7])
        times.append((k + 1) * DT_S)
        response.append(_vehicle_derivative(state, command, params)[axis] / STEP_MPS2)
    return np.array(times), np.array(response)


def _fit(kind: str, t: np.ndarray, response: np.ndarray) -> ActuatorModel:
    nan = float("nan")

    def model(parameters: np.ndarray) -> ActuatorModel:
        if kind == "first_order":
            return ActuatorModel(kind, float(parameters[0]), nan, nan, nan, t, response)
        w, zeta = float(parameters[0]), float(parameters[1])
        return ActuatorModel(kind, nan, w, zeta, nan, t, response)

    def residual(parameters: np.ndarray) -> float:
        return float(np.mean((response - model(parameters).predicted_response(t)) ** 2))

    if kind == "first_order":
        scalar_fit = scipy.optimize.minimize_scalar(lambda tau: residual(np.array([tau])), bounds=(1e-4, DURATION_S),
                                                    method="bounded", options={"xatol": 1e-7})
        parameters = np.array([scalar_fit.x])
    else:
        # Start from the step's rise: a critically damped pair reaching 63 % at the same time.
        t63 = float(t[np.argmax(response >= 1.0 - math.exp(-1.0))])
        fit = scipy.optimize.minimize(residual, np.array([2.15 / t63, 1.0]), method="Nelder-Mead",
                                      options={"xatol": 1e-6, "fatol": 1e-14, "maxiter": 2000})
        parameters = fit.x
    fitted = model(parameters)
    return ActuatorModel(kind, fitted.time_constant_s, fitted.natural_frequency_radps, fitted.damping,
                         math.sqrt(residual(parameters)), t, response)


@functools.lru_cache(maxsize=32)
def identify_actuator(params: PlantParams, kind: str, axis: int) -> ActuatorModel | None:
    """The `kind` fit (``"first_order"`` or ``"second_order"``) of the model's response on
    world `axis` (0 = x, 1 = y, 2 = z; module docstring), cached per `params`. None when
    the response is immediate (a first-order fit below `MIN_TIME_CONSTANT_S`: the vertical
    axis without rotor lag, whose collective thrust acts at once)."""
    if kind not in ACTUATOR_MODELS[1:]:
        raise ValueError(f"actuator kind must be first_order or second_order, got {kind!r}")
    t, response = step_response(params, axis)
    t.setflags(write=False)
    response.setflags(write=False)
    if _fit("first_order", t, response).time_constant_s < MIN_TIME_CONSTANT_S:
        return None
    return _fit(kind, t, response)


class ActuatorStates:
    """The actuator states of each axis that has an `ActuatorModel`, simulated from the
    commands sent (exact zero-order hold of ``xi_dot = A_a xi + B_a u`` over `dt_s`), from rest.

    Parameters
    ----------
    actuators : tuple
        The x, y, z `ActuatorModel` or None (no states).
    dt_s : float
        The control step (s).
    """

    def __init__(self, actuators: tuple[ActuatorModel | None, ActuatorModel | None, ActuatorModel | None],
                 dt_s: float) -> None:
        self._axes = [None if actuator is None else zero_order_hold(*actuator.matrices()[:2], dt_s)
                      for actuator in actuators]
        self.reset()

    def reset(self) -> None:
        """Back to rest."""
        self.states = [None if axis is None else np.zeros(axis[0].shape[0]) for axis in self._axes]

    def advance(self, command_mps2: np.ndarray) -> None:
        """Hold a command over one step.

        Parameters
        ----------
        command_mps2 : numpy.ndarray
            The command (3,) m/s^2.
        """
        for i, axis in enumerate(self._axes):
            if axis is not None:
                Ad, Bd = axis
                self.states[i] = Ad @ self.states[i] + Bd[:, 0] * command_mps2[i]
