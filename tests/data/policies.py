"""Policies for tests/test_policy.py: functions of the observation vector
(`slungload.controllers.policy.OBSERVATION_NAMES`), as a policy trained elsewhere is."""

import numpy as np

KP = np.array([4.0, 4.0, 9.0])
KD = np.array([3.6, 3.6, 6.0])
LIFT = np.array([0.0, 0.0, 0.62])


def pd_act(observation):
    """`slungload.controllers.PDController`'s command on its default gains (m/s^2), from
    the observation alone: the same arithmetic in the same order."""
    quad_position, quad_velocity = observation[0:3], observation[3:6]
    ref_position, ref_velocity, ref_acceleration = observation[16:19], observation[19:22], observation[22:25]
    return KP * (ref_position + LIFT - quad_position) + KD * (ref_velocity - quad_velocity) + ref_acceleration


def nudge(observation):
    """A small residual (normalized) towards the reference in x and y."""
    error = observation[16:19] - observation[6:9]
    return np.clip(np.array([error[0], error[1], 0.0]) * 10.0, -1.0, 1.0)


def two_numbers(observation):
    return np.zeros(2)


def not_finite(observation):
    return np.array([0.0, np.nan, 0.0])


def raises(observation):
    raise KeyError("weights")


_calls = []


def late_nan(observation):
    """Finite for its first three calls (the hover probe among them), NaN after."""
    _calls.append(1)
    return np.zeros(3) if len(_calls) <= 3 else np.full(3, np.nan)
