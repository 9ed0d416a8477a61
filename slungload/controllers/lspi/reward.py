"""The LSPI tracker's reward per axis, as a NumPy function: the tracker evaluates the same
formula, in the same order of operations, inside its CasADi step (an LSPI agent learning
from these rewards through the Gymnasium environment flies the tracker's episode bit for
bit: `tests/test_examples.py`)."""

from __future__ import annotations

import numpy as np

__all__ = ["tracking_reward"]


def tracking_reward(error_m: np.ndarray, swing_rad: np.ndarray, action_mps2: np.ndarray, *, error_weight: float,
                    swing_weight: float, action_weight: float, action_weight_z: float | None = None) -> np.ndarray:
    """Rewards (3,) of the x, y and z agents (`slungload.controllers.lspi.tracker`).

    Each axis::

        r_i = -(c_e e_i^2 + c_a swing_i^2 + c_u u_i^2)     (z: no swing term)

    Parameters
    ----------
    error_m : numpy.ndarray
        The load's tracking error ``p_ref - p_L`` (3,) m, or a batch (n, 3) (the batched
        Gymnasium environment, `slungload.envs.SlungLoadVectorEnv`).
    swing_rad : numpy.ndarray
        The swing angles (2,) rad, or (n, 2).
    action_mps2 : numpy.ndarray
        The action held over the step (3,) m/s^2, or (n, 3).
    error_weight, swing_weight, action_weight : float
        ``c_e`` (1/m^2), ``c_a`` (1/rad^2), ``c_u`` (s^4/m^2).
    action_weight_z : float, optional
        ``c_u`` of the z axis (None: `action_weight`).

    Returns
    -------
    numpy.ndarray
        The three rewards (dimensionless, <= 0): (3,), or (n, 3) for a batch.
    """
    e = np.asarray(error_m, dtype=float)
    u = np.asarray(action_mps2, dtype=float)
    swing = np.asarray(swing_rad, dtype=float)
    # -(c_e e^2 + c_a swing^2 + c_u u^2) with swing_z = 0, added in that order: negating each
    # term instead of the sum gives the same numbers (rounding is symmetric), and
    # c_e e_z^2 + 0 is c_e e_z^2, so the zero needs no array.
    total = -error_weight * (e * e)
    total[..., :2] -= swing_weight * (swing * swing)
    c_u = action_weight if action_weight_z is None else np.array([action_weight, action_weight, action_weight_z])
    total -= c_u * (u * u)
    return total
