"""Dryden turbulence: the low-altitude intensities and scale lengths, the analytic spectra and
their shaping filters discretised exactly at the control step.

The Dryden model of MIL-F-8785C (Military Specification, Flying Qualities of Piloted
Airplanes, 1980, sec. 3.7.2) and MIL-HDBK-1797 (1997, appendix A, sec. 4.9.1) gives each gust
component a rational power spectral density in the spatial frequency ``Omega`` (rad/m); a
vehicle flying through the frozen field at airspeed ``V`` sees the temporal frequency
``omega = Omega V``. With ``tau = L / V`` per component, unit white noise of two-sided
spectral density 1 through the shaping filters::

    H_u(s) = sigma_u sqrt(2 tau_u) / (1 + tau_u s)
    H_v(s) = sigma_v sqrt(tau_v) (1 + sqrt(3) tau_v s) / (1 + tau_v s)^2     (w alike)

gives the one-sided spectra (per Hz, ``f = omega / 2 pi``, `dryden_psd`)::

    S_u(f) = 4 sigma_u^2 tau_u / (1 + (2 pi f tau_u)^2)
    S_v(f) = 2 sigma_v^2 tau_v (1 + 3 (2 pi f tau_v)^2) / (1 + (2 pi f tau_v)^2)^2

each integrating to ``sigma^2``. MIL-HDBK-1797 writes the lateral and vertical forms with
half the scale length (``L_v = L_u / 2``, ``L_w = h / 2``) and the factors ``2 L``; that is
the same spectrum: the lengths here are MIL-F-8785C's.

`DrydenFilter` realises the filters as one linear stochastic system of five states
(``dx = A x dt + B dW``; u: the gust itself; v and w: the two first-order stages of the
cascade ``1/(1 + tau s)`` then ``(1 + sqrt(3) tau s)/(1 + tau s)``) and discretises it
exactly (Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23(3),
1978): sampled at the control step, the gust has the continuous model's autocovariance
exactly, so its spectrum is the Dryden one aliased at the control rate.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

__all__ = [
    "DRYDEN_ALTITUDE_M",
    "DrydenFilter",
    "LOW_ALTITUDE_WIND_20FT_MPS",
    "dryden_low_altitude",
    "dryden_psd",
]

_FOOT_M = 0.3048
_KNOT_MPS = 1852.0 / 3600.0

LOW_ALTITUDE_WIND_20FT_MPS: dict[str, float] = {
    "light": 15.0 * _KNOT_MPS, "moderate": 30.0 * _KNOT_MPS, "severe": 45.0 * _KNOT_MPS}
"""The wind speed 20 ft above ground ``W_20`` (m/s) of each intensity of MIL-F-8785C's
low-altitude model: 15, 30 and 45 knots."""

DRYDEN_ALTITUDE_M = 10.0 * _FOOT_M
"""The altitude (m) the default scale lengths and intensity ratio are evaluated at: 10 ft,
about the height of a slung-load flight."""


def dryden_low_altitude(altitude_m: float, wind_20ft_mps: float) -> tuple[tuple[float, float, float],
                                                                          tuple[float, float, float]]:
    """Intensities and scale lengths of MIL-F-8785C's low-altitude Dryden model (h < 1000 ft).

    With ``h`` the altitude in feet and ``d = 0.177 + 0.000823 h``: ``L_w = h``,
    ``L_u = L_v = h / d^1.2`` (ft); ``sigma_w = 0.1 W_20`` and ``sigma_u = sigma_v = sigma_w / d^0.4``.

    Parameters
    ----------
    altitude_m : float
        Height above ground (m), in (0, 304.8).
    wind_20ft_mps : float
        The wind speed 20 ft above ground (m/s), >= 0 (`LOW_ALTITUDE_WIND_20FT_MPS`).

    Returns
    -------
    tuple
        ``(sigma_u, sigma_v, sigma_w)`` (m/s) and ``(L_u, L_v, L_w)`` (m).
    """
    if not 0.0 < altitude_m < 1000.0 * _FOOT_M:
        raise ValueError(f"the low-altitude Dryden model holds below 1000 ft (304.8 m), got altitude_m = {altitude_m}")
    if not wind_20ft_mps >= 0.0:
        raise ValueError(f"wind_20ft_mps must be >= 0, got {wind_20ft_mps}")
    h_ft = altitude_m / _FOOT_M
    d = 0.177 + 0.000823 * h_ft
    horizontal_m = h_ft / d**1.2 * _FOOT_M
    sigma_w = 0.1 * wind_20ft_mps
    sigma_h = sigma_w / d**0.4
    return (sigma_h, sigma_h, sigma_w), (horizontal_m, horizontal_m, altitude_m)


def dryden_psd(component: str, frequency_hz: np.ndarray | float, sigma_mps: float, scale_m: float,
               airspeed_mps: float) -> np.ndarray:
    """The one-sided power spectral density of a Dryden gust component (see the module docstring).

    Parameters
    ----------
    component : str
        ``"u"`` (longitudinal), ``"v"`` or ``"w"``.
    frequency_hz : float or numpy.ndarray
        Temporal frequency (Hz), >= 0.
    sigma_mps : float
        The component's intensity (m/s).
    scale_m : float
        Its scale length (m), > 0.
    airspeed_mps : float
        The airspeed the field is flown through at (m/s), > 0.

    Returns
    -------
    numpy.ndarray
        ``S(f)`` in (m/s)^2/Hz, as `scipy.signal.welch` estimates it (``scaling="density"``).
    """
    if component not in ("u", "v", "w"):
        raise ValueError(f"component must be 'u', 'v' or 'w', got {component!r}")
    tau = scale_m / airspeed_mps
    x2 = (2.0 * math.pi * np.asarray(frequency_hz, dtype=float) * tau) ** 2
    if component == "u":
        return 4.0 * sigma_mps**2 * tau / (1.0 + x2)
    return 2.0 * sigma_mps**2 * tau * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2


class DrydenFilter:
    """The Dryden shaping filters of the three components, discretised exactly at `dt_s`.

    The state ``x`` (5,) m/s is laid out as `STATE_NAMES`; a step is
    ``x_next = transition @ x + noise_gain @ z`` with ``z`` five standard normal draws, the
    gust ``output @ x`` (u, v, w along world x, y, z), and ``stationary_gain @ z`` draws a
    state from the stationary law.

    Parameters
    ----------
    sigma_mps : sequence of 3 float
        Intensities ``(sigma_u, sigma_v, sigma_w)`` (m/s), >= 0.
    scale_m : sequence of 3 float
        Scale lengths ``(L_u, L_v, L_w)`` (m), > 0.
    airspeed_mps : float
        The airspeed ``V`` (m/s), > 0.
    dt_s : float
        The step (s), > 0.
    """

    STATE_NAMES: tuple[str, ...] = ("dryden_u_mps", "dryden_v_stage1_mps", "dryden_v_stage2_mps",
                                    "dryden_w_stage1_mps", "dryden_w_stage2_mps")
    """u's gust; for v and w, the outputs of the two first-order stages (m/s)."""

    def __init__(self, sigma_mps: tuple[float, float, float], scale_m: tuple[float, float, float],
                 airspeed_mps: float, dt_s: float) -> None:
        for name, values in (("scale_m", scale_m), ("airspeed_mps", (airspeed_mps,)), ("dt_s", (dt_s,))):
            if not all(math.isfinite(v) and v > 0 for v in values):
                raise ValueError(f"the Dryden filter's {name} must be positive, got {values}")
        if not all(math.isfinite(s) and s >= 0 for s in sigma_mps):
            raise ValueError(f"the Dryden filter's sigma_mps must be >= 0, got {sigma_mps}")
        self.transition = np.zeros((5, 5))
        self.noise_gain = np.zeros((5, 5))
        self.stationary_gain = np.zeros((5, 5))
        self.output = np.zeros((3, 5))
        blocks = [(slice(0, 1), *_first_order(scale_m[0] / airspeed_mps)),
                  (slice(1, 3), *_second_order(scale_m[1] / airspeed_mps)),
                  (slice(3, 5), *_second_order(scale_m[2] / airspeed_mps))]
        for axis, (rows, a, b, c) in enumerate(blocks):
            transition, covariance = _exact_discretisation(a, b, dt_s)
            stationary = scipy.linalg.solve_discrete_lyapunov(transition, covariance)
            self.transition[rows, rows] = transition
            # The noise enters through sigma alone, so the covariances scale with sigma^2.
            self.noise_gain[rows, rows] = sigma_mps[axis] * np.linalg.cholesky(covariance)
            self.stationary_gain[rows, rows] = sigma_mps[axis] * np.linalg.cholesky(stationary)
            self.output[axis, rows] = c


def _first_order(tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of ``sqrt(2 tau) / (1 + tau s)`` (unit intensity), the state its output."""
    return np.array([[-1.0 / tau]]), np.array([[math.sqrt(2.0 / tau)]]), np.array([1.0])


def _second_order(tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of ``sqrt(tau) (1 + sqrt(3) tau s) / (1 + tau s)^2`` (unit intensity) as the
    cascade ``eta = sqrt(tau) / (1 + tau s)``, ``zeta = eta / (1 + tau s)``; the output is
    ``sqrt(3) eta + (1 - sqrt(3)) zeta``."""
    a = np.array([[-1.0 / tau, 0.0], [1.0 / tau, -1.0 / tau]])
    b = np.array([[1.0 / math.sqrt(tau)], [0.0]])
    root3 = math.sqrt(3.0)
    return a, b, np.array([root3, 1.0 - root3])


def _exact_discretisation(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``exp(A dt)`` and ``int_0^dt exp(A t) B B^T exp(A^T t) dt`` by Van Loan's block exponential."""
    n = a.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = -a
    block[:n, n:] = b @ b.T
    block[n:, n:] = a.T
    exponential = scipy.linalg.expm(block * dt_s)
    transition = exponential[n:, n:].T
    covariance = transition @ exponential[:n, n:]
    return transition, 0.5 * (covariance + covariance.T)
