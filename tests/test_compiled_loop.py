"""The compiled loop (`slungload.compiled_loop`) flies an episode to the same numbers as the
per-step loop: trace, metrics, the plant and the estimator afterwards, and the random
draws; it applies only when nothing but the controller needs Python at each step."""

from __future__ import annotations

import numpy as np
import pytest

from slungload import compiled_loop, simulate
from slungload.closed_loop import episode_seeds
from slungload.controllers import PDController
from slungload.estimate import Estimate
from slungload.estimation import KalmanEstimator, PassThroughEstimator
from slungload.plant import (
    HUMMINGBIRD,
    DivergenceLimits,
    Plant,
    PlantEvent,
    SensorNoise,
    Sensors,
    WindModel,
    WindParams,
)
from slungload.trace import TRACE_COLUMNS
from slungload.trajectories import Figure8, Line, Step

DT_S = 0.02


def ignore_step(*_):
    """An observer: its presence makes `simulate` run the loop step by step."""


def build(noise=SensorNoise(), **plant_options):
    params = plant_options.pop("params", HUMMINGBIRD)
    plant = Plant(params, control_dt_s=DT_S, noise=noise, **plant_options)
    return plant, PassThroughEstimator(HUMMINGBIRD, DT_S, noise), PDController(HUMMINGBIRD, DT_S)


def fly_both(reference=Line((0.0, 0.0, 1.0), (1.0, 1.0, 1.0), 8.0), duration_s=4.0, seed=7, **options):
    """(compiled plant, its Simulation), (per-step plant, its Simulation) of the same episode."""
    flown = []
    for observers in ((), (ignore_step,)):
        plant, estimator, controller = build(**options)
        assert compiled_loop.applies(plant, estimator, observers) is not observers
        flown.append((plant, estimator, simulate(plant, estimator, controller, reference, duration_s=duration_s,
                                                 seed=seed, settle_s=1.0, observers=observers)))
    return flown


def assert_same_episode(fast, slow):
    (fast_plant, fast_estimator, fast_run), (slow_plant, slow_estimator, slow_run) = fast, slow
    assert fast_run.trace.keys() == slow_run.trace.keys()
    for name in fast_run.trace:
        np.testing.assert_allclose(fast_run.trace[name], slow_run.trace[name], rtol=1e-12, atol=1e-15, err_msg=name)
    np.testing.assert_array_equal(np.isnan(fast_run.swing_cov), np.isnan(slow_run.swing_cov))
    timing = ("controller_step_us_median", "controller_step_us_p95", "controller_step_us_max")
    fast_metrics = {k: v for k, v in fast_run.metrics.items() if k not in timing}
    slow_metrics = {k: v for k, v in slow_run.metrics.items() if k not in timing}
    assert fast_metrics.keys() == slow_metrics.keys()
    for key, value in fast_metrics.items():
        if isinstance(value, float):
            assert value == pytest.approx(slow_metrics[key], rel=1e-12, abs=1e-15), key
        else:
            assert value == slow_metrics[key], key
    assert fast_plant.t == slow_plant.t
    np.testing.assert_allclose(fast_plant.true_state, slow_plant.true_state, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fast_plant.tension_N, slow_plant.tension_N, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fast_plant.wind_mps, slow_plant.wind_mps, rtol=1e-12, atol=1e-15)
    assert (fast_plant.slack_steps, fast_plant.inner_steps) == (slow_plant.slack_steps, slow_plant.inner_steps)
    assert (fast_plant.diverged, fast_plant.divergence_reason) == (slow_plant.diverged, slow_plant.divergence_reason)
    assert fast_plant.params == slow_plant.params
    np.testing.assert_allclose(fast_plant.wind_model.get_state(), slow_plant.wind_model.get_state(),
                               rtol=1e-12, atol=1e-15)
    assert len(fast_plant.sensors.history) == len(slow_plant.sensors.history)
    for fast_reading, slow_reading in zip(fast_plant.sensors.history, slow_plant.sensors.history, strict=True):
        for fast_channel, slow_channel in zip(fast_reading, slow_reading, strict=True):
            np.testing.assert_allclose(fast_channel, slow_channel, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fast_estimator.get_state(), slow_estimator.get_state(), rtol=1e-12, atol=1e-15)


NOISE = SensorNoise(quad_position_std_m=0.01, quad_velocity_std_mps=0.02, load_position_std_m=0.01,
                    swing_angle_std_rad=0.01)


@pytest.mark.parametrize("options", [
    {},
    {"noise": NOISE},
    {"noise": SensorNoise(load_position_std_m=0.01, swing_angle_std_rad=0.02, latency_steps=2)},
    {"noise": SensorNoise(quad_position_std_m=0.01, swing_angle_std_rad=0.01, latency_steps=1, dropout_prob=0.2)},
    {"wind": WindParams(mean_mps=(1.0, -0.5, 0.0), gust_std_mps=0.8, gust_time_constant_s=0.5)},
    {"events": (PlantEvent(1.0, cable_length_m=0.9), PlantEvent(2.5, load_mass_kg=0.1))},
    {"params": HUMMINGBIRD.replace(rotor_lag_s=0.03), "initial_swing_deg": (10.0, -5.0)},
], ids=["noiseless", "noise", "latency", "dropout", "gusts", "events", "rotor-lag"])
def test_the_compiled_loop_flies_the_same_episode_as_the_per_step_loop(options):
    assert_same_episode(*fly_both(**options))


def test_the_compiled_loop_stops_where_the_per_step_loop_stops_when_the_load_leaves_the_box():
    fast, slow = fly_both(limits=DivergenceLimits(box_half_width_m=0.5))
    assert fast[2].metrics["diverged"] and 0 < fast[2].metrics["steps"] < 200
    assert "box" in fast[2].metrics["divergence_reason"]
    assert_same_episode(fast, slow)


def test_the_compiled_loop_stops_where_the_per_step_loop_stops_when_the_swing_passes_its_limit():
    fast, slow = fly_both(reference=Step((0.0, 0.0, 1.0), (3.0, 0.0, 1.0), 0.0),
                          limits=DivergenceLimits(max_swing_deg=12.0), noise=NOISE)
    assert fast[2].metrics["diverged"] and "swing" in fast[2].metrics["divergence_reason"]
    assert_same_episode(fast, slow)


@pytest.mark.parametrize("noise", [NOISE, SensorNoise(swing_angle_std_rad=0.01, dropout_prob=0.3)],
                         ids=["batch", "interleaved"])
def test_the_compiled_loop_draws_as_many_numbers_from_the_plants_generators(noise):
    (fast_plant, _, _), (slow_plant, _, _) = fly_both(
        reference=Figure8(), noise=noise, wind=WindParams(gust_std_mps=0.5))
    for part in ("sensors", "wind_model"):
        assert getattr(fast_plant, part).rng.bit_generator.state == getattr(slow_plant, part).rng.bit_generator.state


def test_the_per_step_loop_flies_parts_that_need_python_at_each_step():
    plant, estimator, _ = build(noise=NOISE)
    assert compiled_loop.applies(plant, estimator, ())
    assert not compiled_loop.applies(plant, estimator, (ignore_step,))
    assert not compiled_loop.applies(plant, KalmanEstimator(HUMMINGBIRD, DT_S, NOISE), ())

    class OwnSensors(Sensors):
        pass

    class OwnWind(WindModel):
        pass

    assert not compiled_loop.applies(Plant(sensors=OwnSensors(NOISE)), estimator, ())
    assert not compiled_loop.applies(Plant(wind_model=OwnWind(WindParams(), DT_S)), estimator, ())
    patched = Plant()
    patched.stepper.step = lambda x, accel, wind: x
    assert not compiled_loop.applies(patched, estimator, ())


class _Returns(PDController):
    def __init__(self, command):
        super().__init__(HUMMINGBIRD, DT_S)
        self.command = command

    def act(self, t, estimate, reference):
        return self.command if t > 0.1 else super().act(t, estimate, reference)


@pytest.mark.parametrize("command, message", [
    (np.array([0.0, np.nan, 0.0]), "command must be finite"),
    (np.zeros(2), "shape"),
], ids=["non-finite", "mis-shaped"])
@pytest.mark.parametrize("observers", [(), (ignore_step,)], ids=["compiled", "per-step"])
def test_a_bad_command_is_refused_on_either_path(command, message, observers):
    plant, estimator, _ = build()
    with pytest.raises(ValueError, match=message):
        simulate(plant, estimator, _Returns(command), Line(), duration_s=1.0, seed=1, observers=observers)


def test_an_episode_of_no_steps_leaves_the_estimator_unused():
    plant, estimator, controller = build()
    flown = simulate(plant, estimator, controller, Line(), duration_s=0.0, seed=1)
    assert flown.metrics["steps"] == 0 and not estimator.get_state().any()


def test_a_loop_batch_flies_each_slot_as_fly_flies_its_episode():
    reference = Line((0.0, 0.0, 1.0), (1.0, 1.0, 1.0), 8.0)
    n_steps = 100
    expected = []
    for seed in (3, 4):
        plant, estimator, controller = build(noise=NOISE, wind=WindParams(gust_std_mps=0.5))
        expected.append(simulate(plant, estimator, controller, reference, duration_s=n_steps * DT_S, seed=seed))
    positions = np.array([reference.sample(k * DT_S).pos for k in range(n_steps + 1)])
    batch = compiled_loop.LoopBatch(2, 10, False, n_steps, DT_S, positions)
    controllers = []
    for slot, seed in enumerate((3, 4)):
        plant, estimator, controller = build(noise=NOISE, wind=WindParams(gust_std_mps=0.5))
        batch.start(slot, plant, estimator, controller, *episode_seeds(seed))
        controllers.append(controller)
    for k in range(n_steps):
        rows = batch.estimates(np.arange(2))
        commands = np.array([c.act(k * DT_S, Estimate(k * DT_S, r[0:3], r[3:6], r[6:9], r[9:12], r[12:14], r[14:16],
                                                      np.full((2, 2), np.nan)), reference)
                             for c, r in zip(controllers, rows, strict=True)])
        assert not batch.step(np.arange(2), commands).any()
    for slot in range(2):
        data, _ = batch.trace(slot)
        for i, name in enumerate(TRACE_COLUMNS):
            np.testing.assert_array_equal(data[:, i], expected[slot].trace[name], err_msg=name)


def test_a_loop_batch_refuses_parts_the_compiled_loop_cannot_fly():
    batch = compiled_loop.LoopBatch(1, 10, False, 10, DT_S, np.zeros((11, 3)))
    plant, _, controller = build(noise=NOISE)
    with pytest.raises(ValueError, match=r"compiled_loop\.applies\(\) holds"):
        batch.start(0, plant, KalmanEstimator(HUMMINGBIRD, DT_S, NOISE), controller, *episode_seeds(0))
    lagged, estimator, controller = build(params=HUMMINGBIRD.replace(rotor_lag_s=0.03))
    with pytest.raises(ValueError, match="state size 23"):
        batch.start(0, lagged, estimator, controller, *episode_seeds(0))
    with pytest.raises(ValueError, match="n >= 1 and max_steps >= 1"):
        compiled_loop.LoopBatch(0, 10, False, 10, DT_S, np.zeros((11, 3)))
