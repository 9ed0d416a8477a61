"""The soft swing bound of the MPC (``swing_constraint = "soft"``): an exact penalty on slacks.

A slack ``e >= 0`` per horizontal axis relaxes every swing row of that axis over the
horizon, ``|swing_k| <= max_swing + e``, and the QP's objective gains
``SOFT_SWING_WEIGHT_LINEAR e + SOFT_SWING_WEIGHT_QUADRATIC e^2``. The linear term makes
the penalty exact: when a plan within the bound exists and the linear weight exceeds the
bound's Lagrange multiplier, the relaxed QP's minimiser is the hard one's, with ``e = 0``
(Kerrigan and Maciejowski, "Soft constraints and exact penalty functions in model
predictive control", UKACC 2000); the quadratic term keeps the QP strictly convex. A
swing the model did not predict (beyond the bound now, or unavoidably soon) then gives
the plan that exceeds the bound least instead of an infeasible QP.

The linear MPC (`slungload.controllers.mpc.linear`, one QP per axis) and the real-time
iteration of the nonlinear one (`slungload.controllers.mpc.rti`, one QP of all axes) add
the same penalty; the linear model's rows are in rad, the nonlinear model's in the
cable direction's components, rad to first order near hover.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SOFT_SWING_WEIGHT_LINEAR", "SOFT_SWING_WEIGHT_QUADRATIC", "slack_penalty"]

SOFT_SWING_WEIGHT_LINEAR = 1e5
"""Weight of a swing slack (per rad): the exact penalty (module docstring)."""
SOFT_SWING_WEIGHT_QUADRATIC = 1e5
"""Quadratic weight of a swing slack (per rad^2), which keeps the QP strictly convex."""


def slack_penalty(count: int) -> tuple[np.ndarray, np.ndarray]:
    """The penalty of `count` slacks as the Hessian and gradient blocks of a QP
    ``1/2 z' H z + g' z`` (module docstring).

    Parameters
    ----------
    count : int
        The number of slacks.

    Returns
    -------
    tuple of (numpy.ndarray, numpy.ndarray)
        ``2 SOFT_SWING_WEIGHT_QUADRATIC I`` (count, count) and ``SOFT_SWING_WEIGHT_LINEAR``
        (count,).
    """
    return 2.0 * SOFT_SWING_WEIGHT_QUADRATIC * np.eye(count), np.full(count, SOFT_SWING_WEIGHT_LINEAR)
