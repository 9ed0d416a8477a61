"""The clamped load-error integral shared by pid and lqi: bounded, frozen while winding up a saturated axis."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slungload.controllers.integral import ClampedIntegral

DT = 0.02
LIMIT = 4.0
vectors = st.lists(st.floats(-20.0, 20.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=60, deadline=None)
@given(gain=st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3).map(np.array), bound=st.floats(0.05, 8.0),
       steps=st.lists(st.tuples(vectors, vectors), min_size=1, max_size=200))
def test_contribution_never_exceeds_the_bound_and_never_grows_into_saturation(gain, bound, steps):
    integral = ClampedIntegral(gain, bound, DT)
    for error, base_command in steps:
        before = integral.contribution_mps2()
        command = base_command + before
        integral.update(error, command, LIMIT)
        after = integral.contribution_mps2()
        assert np.all(np.abs(after) <= bound * (1 + 1e-12))
        pushing = (np.abs(command) >= LIMIT) & (np.sign(gain * error) == np.sign(command))
        np.testing.assert_array_equal(after[pushing], before[pushing])


def test_unsaturated_axes_integrate_dt_times_the_error():
    integral = ClampedIntegral(np.array([1.0, 2.0, 3.0]), 10.0, DT)
    integral.update(np.array([0.5, -0.5, 1.0]), np.zeros(3), LIMIT)
    np.testing.assert_allclose(integral.state_ms, DT * np.array([0.5, -0.5, 1.0]))
    np.testing.assert_allclose(integral.contribution_mps2(), DT * np.array([0.5, -1.0, 3.0]))


def test_a_saturated_axis_still_integrates_out_of_saturation():
    integral = ClampedIntegral(np.ones(3), 10.0, DT)
    integral.update(np.array([-1.0, 1.0, 0.0]), np.array([LIMIT, LIMIT, 0.0]), LIMIT)
    np.testing.assert_allclose(integral.state_ms, [-DT, 0.0, 0.0])


def test_zero_gain_axis_stays_empty():
    integral = ClampedIntegral(np.array([0.0, 1.0, 1.0]), 1.0, DT)
    for _ in range(100):
        integral.update(np.ones(3), np.zeros(3), LIMIT)
    assert integral.state_ms[0] == 0.0 and integral.contribution_mps2()[2] == pytest.approx(1.0)


@pytest.mark.parametrize("args, message", [
    ((np.ones(2), 1.0, DT), "gain must be 3 finite numbers"),
    ((np.array([1.0, np.nan, 1.0]), 1.0, DT), "gain must be 3 finite numbers"),
    ((np.ones(3), 0.0, DT), "max_integral_mps2 must be positive"),
    ((np.ones(3), 1.0, -DT), "dt_s must be positive"),
])
def test_bad_arguments_are_refused(args, message):
    with pytest.raises(ValueError, match=message):
        ClampedIntegral(*args)


def test_a_state_set_beyond_the_bound_is_clamped_back_by_the_next_update():
    integral = ClampedIntegral(np.array([2.0, 2.0, 0.0]), max_integral_mps2=1.0, dt_s=0.02)
    integral.set(np.array([0.3, -0.9, 0.1]))
    np.testing.assert_array_equal(integral.state_ms, [0.3, -0.9, 0.1])
    integral.update(np.zeros(3), np.zeros(3), limit_mps2=15.0)
    np.testing.assert_array_equal(integral.state_ms, [0.3, -0.5, 0.0])


def test_a_non_finite_state_is_refused():
    integral = ClampedIntegral(np.array([2.0, 2.0, 2.0]), max_integral_mps2=1.0, dt_s=0.02)
    with pytest.raises(ValueError, match="3 finite numbers"):
        integral.set(np.array([np.nan, 0.0, 0.0]))
