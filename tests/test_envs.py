"""The Gymnasium environment: Gymnasium's own checker, seeding, the same episode as
`slungload run`, domain randomisation, vector environments."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from slungload.cli import main  # noqa: E402
from slungload.envs import ENV_ID, SlungLoadEnv  # noqa: E402
from slungload.errors import ConfigError  # noqa: E402
from slungload.studies import load_scenario  # noqa: E402

# A short noisy flight with a Kalman filter, dropouts and randomised plant values, so
# that every random stream of an episode is in play.
SHORT = {"duration_s": 2.0, "settle_s": 1.0, "noise.dropout_prob": 0.1, "randomize.cable_length_m": [0.5, 0.8],
         "randomize.load_mass_kg": [0.03, 0.06]}


def _short(**overrides):
    return load_scenario("noise", {**SHORT, **overrides})


def _timing(key: str) -> bool:
    return "_us" in key


def _fly(env, seed, actions):
    obs, info = env.reset(seed=seed)
    steps = [(obs, 0.0, False, False, info)]
    for action in actions:
        steps.append(env.step(action))
        if steps[-1][2] or steps[-1][3]:
            break
    return steps


def _same(a, b):
    """Bit-for-bit equality of two step records (timings in the final metrics aside)."""
    for x, y in zip(a, b, strict=True):
        if isinstance(x, dict):
            assert x.keys() == y.keys()
            for key in x:
                if key == "metrics":
                    assert {k: v for k, v in x[key].items() if not _timing(k)} == \
                        {k: v for k, v in y[key].items() if not _timing(k)}
                else:
                    _same([x[key]], [y[key]])
        else:
            assert np.array_equal(x, y), (x, y)


@pytest.mark.parametrize("scenario, base, render_mode", [
    ("noise", "none", None), ("noise", "pd", None), ("noise", "pd", "rgb_array"), ("line", "pd", None),
    ("line", "lqr", None)])
def test_gymnasiums_env_checker_passes_without_a_warning(scenario, base, render_mode):
    scenario = _short() if scenario == "noise" else load_scenario("line", {"duration_s": 2.0, "settle_s": 1.0})
    env = gym.make(ENV_ID, scenario=scenario, base=base, render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_the_action_space_is_physical_when_not_normalized():
    env = SlungLoadEnv(_short(), base="pd", residual_limit_mps2=0.3, normalize_action=False)
    assert np.array_equal(env.action_space.high, np.full(3, 0.3, dtype=np.float32))
    assert np.array_equal(SlungLoadEnv(_short()).action_space.high, [1.0, 1.0, 1.0])


@pytest.mark.parametrize("name", ["line", "noise"])
def test_the_spaces_are_float32_and_each_observation_lies_in_its_space(name):
    env = SlungLoadEnv(load_scenario(name, {"duration_s": 1.0, "settle_s": 0.5}), base="pd")
    assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    observations = [obs] + [step[0] for step in _fly(env, 0, np.random.default_rng(1).uniform(-1, 1, (50, 3)))[1:]]
    for obs in observations:
        assert obs.dtype == np.float32 and obs.shape == (25,)
        assert env.observation_space.contains(obs)


def test_reset_with_a_seed_twice_flies_the_same_episode_bit_for_bit():
    env = SlungLoadEnv(_short(), base="pd")
    actions = np.random.default_rng(0).uniform(-1, 1, (200, 3))
    first, second = _fly(env, 5, actions), _fly(env, 5, actions)
    assert len(first) == _short().steps + 1 and first[-1][3]
    for a, b in zip(first, second, strict=True):
        _same(a, b)


def test_another_seed_flies_another_episode():
    env = SlungLoadEnv(_short(), base="pd")
    actions = np.zeros((5, 3))
    assert not np.array_equal(_fly(env, 5, actions)[-1][0], _fly(env, 6, actions)[-1][0])


def test_a_reset_without_a_seed_continues_the_seeded_generator():
    env = SlungLoadEnv(_short(), base="pd")
    env.reset(seed=9)
    _, first = env.reset()
    env.reset(seed=9)
    _, again = env.reset()
    assert first == again and first["seed"] != 9


@pytest.mark.parametrize("name, seed", [("line", 3), ("noise", 1)])
def test_the_episode_metrics_equal_slungload_run_on_the_same_scenario_and_seed(name, seed, tmp_path):
    # A zero residual on the scenario's own PD is the scenario's controller.
    assert main(["run", name, "--out", str(tmp_path), "--seed", str(seed)]) == 0
    expected = json.loads((tmp_path / "metrics.json").read_text())
    env = SlungLoadEnv(name, base="pd")
    assert env.episodes.compiled is (name == "line")  # the compiled loop flies the pass-through estimator only
    env.reset(seed=seed)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(3))
        done = terminated or truncated
    got = info["metrics"]
    assert got["controller"] == "policy" and expected["controller"] == "pd"
    assert {k: v for k, v in got.items() if not _timing(k) and k != "controller"} == \
        {k: v for k, v in expected.items() if not _timing(k) and k not in ("controller", "wall_s")}


# The compiled loop with every random stream and an event in play, and the per-step loop.
COMPILED = {"duration_s": 2.0, "settle_s": 1.0, "noise.load_position_std_m": 0.01, "noise.swing_angle_std_rad": 0.01,
            "noise.dropout_prob": 0.1, "noise.latency_steps": 1, "wind.gust_std_mps": 0.5,
            "events": [{"t_s": 1.0, "cable_length_m": 0.5}]}


@pytest.mark.parametrize("scenario", ["compiled", "per_step"])
def test_the_trace_row_of_each_step_and_the_metrics_are_the_run_episodes(scenario):
    from slungload.studies import run_episode

    scenario = load_scenario("line", COMPILED) if scenario == "compiled" else _short(randomize={})
    expected = run_episode(scenario, seed=2)
    env = SlungLoadEnv(scenario, base="pd")
    assert env.episodes.compiled is (scenario.name == "line")
    steps = _fly(env, 2, np.zeros((scenario.steps, 3)))[1:]
    rows = [step[4]["trace"] for step in steps]
    for column, values in expected.trace.items():
        assert np.array_equal([row[column] for row in rows], values), column
    kept = {k: v for k, v in expected.metrics.items() if not _timing(k) and k not in ("controller", "wall_s")}
    assert {k: v for k, v in steps[-1][4]["metrics"].items() if k in kept} == kept


def test_truncated_after_the_duration_with_the_metrics():
    scenario = _short()
    env = SlungLoadEnv(scenario)
    steps = _fly(env, 0, np.zeros((scenario.steps + 5, 3)))
    assert len(steps) == scenario.steps + 1
    assert [s[3] for s in steps[1:]] == [False] * (scenario.steps - 1) + [True]
    assert "metrics" in steps[-1][4] and all("metrics" not in s[4] for s in steps[:-1])
    with pytest.raises(RuntimeError, match="after the episode ended; call reset"):
        env.step(np.zeros(3))
    with pytest.raises(RuntimeError, match="before reset"):
        SlungLoadEnv(scenario).step(np.zeros(3))


def test_terminated_on_divergence_with_the_penalty():
    scenario = load_scenario("line", {"duration_s": 20.0, "settle_s": 1.0})
    env = SlungLoadEnv(scenario, divergence_penalty=50.0)
    steps = _fly(env, 0, np.tile([1.0, 0.0, 1.0], (scenario.steps, 1)))
    obs, reward, terminated, truncated, info = steps[-1]
    assert terminated and not truncated and len(steps) - 1 < scenario.steps
    assert info["metrics"]["diverged"] and reward <= -50.0
    assert np.array_equal(obs, steps[-2][0])


def test_the_reward_is_the_lspi_reward_summed_over_the_axes():
    env = SlungLoadEnv(_short(randomize={}), base="pd", normalize_action=False, error_weight=2.0, swing_weight=0.5,
                       action_weight=0.1)
    env.reset(seed=1)
    action = np.array([0.2, -0.1, 0.3])
    obs, reward, _, _, info = env.step(action)
    estimate = env.episodes.estimate(0)
    np.testing.assert_array_equal(obs[6:9], estimate.load_position_m.astype(np.float32))
    error = env.reference.sample(env.scenario.control_dt_s).pos - estimate.load_position_m
    swing = np.append(estimate.swing_rad, 0.0)
    axes = -(2.0 * error ** 2 + 0.5 * swing ** 2 + 0.1 * action ** 2)
    np.testing.assert_allclose(info["reward_axes"], axes, rtol=1e-12)
    assert reward == pytest.approx(float(np.sum(axes)), rel=1e-12)


def test_observations_come_from_the_estimator_not_the_truth():
    env = SlungLoadEnv(_short(randomize={}), base="pd")
    obs, _ = env.reset(seed=1)
    obs, *_ = env.step(np.zeros(3))
    truth = env.plant.quad_position_m
    assert not np.array_equal(obs[0:3], truth)
    assert np.max(np.abs(obs[0:3] - truth)) < 0.05


def test_randomized_plant_values_are_drawn_per_episode_within_their_ranges():
    env = SlungLoadEnv(_short(), base="pd")
    _, first = env.reset(seed=1)
    _, again = env.reset(seed=1)
    _, other = env.reset(seed=2)
    assert first["plant"] == again["plant"] != other["plant"]
    assert 0.5 <= other["plant"]["cable_length_m"] <= 0.8 and 0.03 <= other["plant"]["load_mass_kg"] <= 0.06
    assert env.plant.params.cable_length_m == other["plant"]["cable_length_m"]
    assert env.scenario.model.cable_length_m == 0.62  # controllers are still told the nominal model


def test_randomize_false_flies_the_plant_as_given_and_a_table_replaces_the_scenarios():
    _, info = SlungLoadEnv(_short(), randomize=False).reset(seed=1)
    assert info["plant"] == {}
    env = SlungLoadEnv(_short(), randomize={"quad_mass_kg": [0.4, 0.6]})
    _, info = env.reset(seed=1)
    assert list(info["plant"]) == ["quad_mass_kg"]


@pytest.mark.parametrize("randomize, message", [
    ({"cable": [0.4, 0.9]}, r"^\[randomize\] unknown key 'cable' \(known: the \[plant\] numbers"),
    ({"cable_length_m": [0.9, 0.4]}, r"^\[randomize\] cable_length_m = \[0.9, 0.4\]: low must not exceed high$"),
    ({"cable_length_m": [-1.0, 0.4]},
     r"^\[randomize\] cable_length_m = \[-1.0, 0.4\]: cable_length_m must be positive"),
    ({"load_mass_kg": 0.1}, r"^\[randomize\] load_mass_kg must be a list of 2 numbers, got 0.1$"),
])
def test_a_bad_randomize_table_is_a_one_line_error(randomize, message):
    with pytest.raises(ConfigError, match=message):
        SlungLoadEnv(_short(), randomize=randomize)
    with pytest.raises(ConfigError, match=message):
        load_scenario("line", {f"randomize.{k}": v for k, v in randomize.items()})


@pytest.mark.parametrize("options, message", [
    ({"base": "nope"}, r"^\[env\] base: unknown controller kind 'nope'"),
    ({"residual_limit_mps2": -1.0}, r"^\[env\] residual_limit_mps2 must be positive"),
    ({"error_weight": "big"}, r"^\[env\] error_weight must be a finite number, got 'big'$"),
])
def test_a_bad_option_is_a_one_line_error(options, message):
    with pytest.raises(ConfigError, match=message):
        gym.make(ENV_ID, scenario=_short(), **options)


@pytest.mark.parametrize("scenario", ["compiled", "per_step"])
def test_an_rgb_array_frame_shows_the_flight_and_moves_with_it(scenario):
    scenario = load_scenario("line", COMPILED) if scenario == "compiled" else _short(randomize={})
    env = SlungLoadEnv(scenario, base="pd", render_mode="rgb_array")
    env.reset(seed=1)
    first = env.render()
    assert first.shape == (320, 640, 3) and first.dtype == np.uint8
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 10  # drawn, not a blank canvas
    for _ in range(40):
        env.step(np.array([1.0, -1.0, 0.5]))
    later = env.render()
    assert later.shape == first.shape and not np.array_equal(later, first)
    assert env.metadata["render_fps"] > 0 and set(env.metadata["render_modes"]) == {"rgb_array", "human"}


def test_the_human_mode_shows_each_step_and_returns_no_frame(monkeypatch):
    from slungload.envs import render

    shown = []
    monkeypatch.setattr(render, "show_frame", lambda window, frame, fps: shown.append((frame.shape, fps)) or "w")
    env = SlungLoadEnv(_short(randomize={}), base="pd", render_mode="human")
    env.reset(seed=1)
    env.step(np.zeros(3))
    assert env.render() is None
    assert shown == [((320, 640, 3), env.metadata["render_fps"])] * 3


def test_an_unknown_render_mode_is_a_one_line_error():
    with pytest.raises(ConfigError, match=r"^\[env\] render_mode must be None, 'rgb_array' or 'human', got 'video'$"):
        SlungLoadEnv(_short(), render_mode="video")


def test_a_scenario_file_with_randomize_round_trips(tmp_path):
    scenario = _short()
    scenario.write(tmp_path / "s.toml")
    assert load_scenario(tmp_path / "s.toml") == scenario


@pytest.mark.parametrize("vectorization", ["sync", "async"])
def test_vector_environments_take_the_first_steps_of_single_ones_with_the_same_seeds(vectorization):
    scenario = _short()
    actions = np.random.default_rng(3).uniform(-1, 1, (4, 2, 3))
    single = [[step[:3] for step in _fly(SlungLoadEnv(scenario, base="pd"), 20 + i, actions[:, i])] for i in range(2)]
    make = gym.vector.SyncVectorEnv if vectorization == "sync" else gym.vector.AsyncVectorEnv
    envs = make([lambda: SlungLoadEnv(scenario, base="pd")] * 2)
    try:
        obs, _ = envs.reset(seed=20)  # sub-environment i gets seed 20 + i
        got = [(obs, np.zeros(2))]
        for action in actions:
            obs, reward, _, _, _ = envs.step(action)
            got.append((obs, reward))
    finally:
        envs.close()
    for k, (obs, reward) in enumerate(got):
        for i in range(2):
            assert np.array_equal(obs[i], single[i][k][0])
            assert reward[i] == single[i][k][1]


def test_the_plant_read_mid_episode_is_the_per_step_loops_plant():
    scenario = load_scenario("line", COMPILED)
    fast, slow = SlungLoadEnv(scenario, base="pd"), SlungLoadEnv(scenario, base="pd", compiled_loop=False)
    assert fast.episodes.compiled and not slow.episodes.compiled
    actions = np.random.default_rng(6).uniform(-1, 1, (60, 3))
    _fly(fast, 4, actions), _fly(slow, 4, actions)
    assert fast.plant.t == slow.plant.t == pytest.approx(60 * scenario.control_dt_s)
    np.testing.assert_allclose(fast.plant.true_state, slow.plant.true_state, rtol=1e-12, atol=1e-15)
    assert fast.plant.params == slow.plant.params and fast.plant.params.cable_length_m == 0.5  # the event
    np.testing.assert_allclose(fast.estimator.get_state(), slow.estimator.get_state(), rtol=1e-12, atol=1e-15)
    fast.step(actions[0]), slow.step(actions[0])  # reading the plant does not disturb the episode
    np.testing.assert_allclose(fast.estimate.load_position_m, slow.estimate.load_position_m, rtol=1e-12)
