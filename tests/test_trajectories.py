"""Trajectories: analytic velocity and acceleration are the derivatives of the position; the line
goes back and forth smoothly; bad parameters are refused."""

from __future__ import annotations

import numpy as np
import pytest

from slungload.errors import ConfigError
from slungload.studies import TRAJECTORIES, Circle, Figure8, Hover, Line, Lissajous, Step, make_trajectory

SMOOTH = {
    "line": Line(start=(-1.0, -0.5, 1.0), end=(1.0, 1.5, 2.0), period_s=8.0),
    "circle": Circle(center=(0.5, -0.5, 1.2), radius_m=0.8, period_s=5.0),
    "figure8": Figure8(center=(0.0, 1.0, 1.0), amplitude_m=1.2, period_s=7.0),
    "lissajous": Lissajous(center=(0.0, 0.0, 1.0), amplitude_m=(1.0, 0.5, 0.2), frequency_hz=(0.2, 0.3, 0.1),
                           phase_rad=(0.1, 0.7, -0.4)),
    "hover": Hover(position=(0.3, -0.2, 1.1)),
    "step": Step(start=(0.0, 0.0, 1.0), end=(0.5, 0.2, 1.0), t_step_s=1.0),
}
TIMES = np.linspace(0.05, 12.0, 37)
H = 1e-4


def test_every_kind_is_covered():
    assert set(SMOOTH) == set(TRAJECTORIES.kinds())


def central_difference(f, t: float) -> np.ndarray:
    return (f(t + H) - f(t - H)) / (2 * H)


@pytest.mark.parametrize("kind", sorted(SMOOTH))
def test_velocity_is_the_derivative_of_position(kind):
    trajectory = SMOOTH[kind]
    for t in TIMES:
        if kind == "step" and abs(t - trajectory.t_step_s) < 2 * H:
            continue
        numeric = central_difference(lambda s: trajectory.sample(s).pos, t)
        np.testing.assert_allclose(trajectory.sample(t).vel, numeric, atol=1e-6, err_msg=f"{kind} at t = {t}")


@pytest.mark.parametrize("kind", sorted(SMOOTH))
def test_acceleration_is_the_derivative_of_velocity(kind):
    trajectory = SMOOTH[kind]
    for t in TIMES:
        numeric = central_difference(lambda s: trajectory.sample(s).vel, t)
        np.testing.assert_allclose(trajectory.sample(t).acc, numeric, atol=1e-6, err_msg=f"{kind} at t = {t}")


@pytest.mark.parametrize("kind", sorted(SMOOTH))
def test_samples_are_float_3_vectors(kind):
    sample = SMOOTH[kind].sample(0.7)
    for value in (sample.pos, sample.vel, sample.acc):
        assert value.shape == (3,) and value.dtype == float


LINE = SMOOTH["line"]


def test_line_starts_at_start_reaches_end_at_half_period_and_returns():
    np.testing.assert_allclose(LINE.sample(0.0).pos, LINE.start, atol=1e-12)
    np.testing.assert_allclose(LINE.sample(LINE.period_s / 2).pos, LINE.end, atol=1e-12)
    np.testing.assert_allclose(LINE.sample(LINE.period_s).pos, LINE.start, atol=1e-12)


def test_line_repeats_with_its_period():
    for t in TIMES:
        a, b = LINE.sample(t), LINE.sample(t + LINE.period_s)
        np.testing.assert_allclose(b.pos, a.pos, atol=1e-12)
        np.testing.assert_allclose(b.acc, a.acc, atol=1e-12)


def test_line_stays_on_the_segment():
    d = np.subtract(LINE.end, LINE.start)
    for t in np.linspace(0.0, LINE.period_s, 101):
        s = np.dot(LINE.sample(t).pos - np.asarray(LINE.start), d) / np.dot(d, d)
        assert -1e-12 <= s <= 1 + 1e-12
        np.testing.assert_allclose(LINE.sample(t).pos, np.asarray(LINE.start) + s * d, atol=1e-12)


def test_line_is_at_rest_at_both_ends():
    for t in (0.0, LINE.period_s / 2, LINE.period_s):
        np.testing.assert_allclose(LINE.sample(t).vel, 0.0, atol=1e-12)


def test_line_acceleration_is_continuous():
    # Largest jump between samples 1 ms apart, against the bound |jerk| 1 ms.
    w = 2 * np.pi / LINE.period_s
    jerk_bound = 0.5 * w**3 * np.linalg.norm(np.subtract(LINE.end, LINE.start))
    t = np.arange(0.0, 2 * LINE.period_s, 1e-3)
    acc = np.array([LINE.sample(s).acc for s in t])
    assert np.max(np.linalg.norm(np.diff(acc, axis=0), axis=1)) <= jerk_bound * 1e-3 * (1 + 1e-9)


def test_circle_keeps_its_radius_and_height():
    c = SMOOTH["circle"]
    for t in TIMES:
        offset = c.sample(t).pos - np.asarray(c.center)
        assert np.hypot(offset[0], offset[1]) == pytest.approx(c.radius_m) and offset[2] == 0.0


def test_figure8_crosses_its_center_twice_a_period():
    f = SMOOTH["figure8"]
    np.testing.assert_allclose(f.sample(0.0).pos, f.center, atol=1e-12)
    np.testing.assert_allclose(f.sample(f.period_s / 2).pos, f.center, atol=1e-12)


def test_step_jumps_at_its_time():
    s = SMOOTH["step"]
    np.testing.assert_array_equal(s.sample(s.t_step_s - 1e-9).pos, s.start)
    np.testing.assert_array_equal(s.sample(s.t_step_s).pos, s.end)


def test_make_trajectory_builds_the_named_kind():
    line = make_trajectory({"kind": "line", "start": [0, 0, 1], "end": [2, 0, 1], "period_s": 10})
    assert isinstance(line, Line)
    np.testing.assert_allclose(line.sample(5.0).pos, [2.0, 0.0, 1.0], atol=1e-12)


@pytest.mark.parametrize("table, message", [
    ({"kind": "line", "period_s": 0.0}, "[trajectory] period_s must be positive, got 0.0"),
    ({"kind": "line", "start": [0.0, float("nan"), 1.0]},
     "[trajectory] start must be a list of 3 finite numbers, got [0.0, nan, 1.0]"),
    ({"kind": "line", "end": [0.0, 1.0]}, "[trajectory] end must be a list of 3 numbers, got [0.0, 1.0]"),
    ({"kind": "circle", "radius_m": -0.5}, "[trajectory] radius_m must be positive, got -0.5"),
    ({"kind": "figure8", "amplitude_m": "big"}, "[trajectory] amplitude_m must be a finite number, got 'big'"),
    ({"kind": "lissajous", "frequency_hz": [0.1, -0.1, 0.0]},
     "[trajectory] frequency_hz must be >= 0, got [0.1, -0.1, 0.0]"),
    ({"kind": "step", "t_step_s": -1.0}, "[trajectory] t_step_s must be >= 0, got -1.0"),
    ({"kind": "hover", "position": 1.0}, "[trajectory] position must be a list of 3 numbers, got 1.0"),
    ({"kind": "hover", "radius_m": 1.0}, "[trajectory] unknown key 'radius_m' (known: position)"),
    ({"kind": "helix"}, "[trajectory] unknown kind 'helix'"),
])
def test_bad_trajectory_parameters_raise_config_error(table, message):
    with pytest.raises(ConfigError) as info:
        make_trajectory(table)
    assert str(info.value).startswith(message), str(info.value)


def test_line_turns_around_with_the_documented_acceleration():
    w = 2 * np.pi / LINE.period_s
    d = np.subtract(LINE.end, LINE.start)
    np.testing.assert_allclose(LINE.sample(0.0).acc, 0.5 * w * w * d, atol=1e-12)
    np.testing.assert_allclose(LINE.sample(LINE.period_s / 2).acc, -0.5 * w * w * d, atol=1e-12)
