"""The batched vector environment: what ``gymnasium.make_vec`` builds, each sub-environment
the single environment with the same seed to the bit (through autoresets, divergences and
either way of flying), Gymnasium's autoreset modes, bad input."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402

from slungload.envs import ENV_ID, SlungLoadEnv, SlungLoadVectorEnv  # noqa: E402
from slungload.errors import ConfigError  # noqa: E402
from slungload.studies import load_scenario  # noqa: E402

# Short episodes with every random stream of the compiled loop in play: sensor noise with
# dropouts and latency, gusts, an event, randomised plant values.
COMPILED = {"duration_s": 0.4, "settle_s": 0.1, "noise.load_position_std_m": 0.01, "noise.swing_angle_std_rad": 0.01,
            "noise.quad_position_std_m": 0.005, "noise.dropout_prob": 0.1, "noise.latency_steps": 2,
            "wind.gust_std_mps": 0.5, "events": [{"t_s": 0.2, "cable_length_m": 0.5}],
            "randomize.cable_length_m": [0.5, 0.8], "randomize.load_mass_kg": [0.03, 0.06]}
# The per-step loop: a Kalman filter.
PER_STEP = {"duration_s": 0.3, "settle_s": 0.1, "randomize.load_mass_kg": [0.03, 0.06]}


def _scenario(kind):
    return load_scenario("line", COMPILED) if kind == "compiled" else load_scenario("noise", PER_STEP)


def _both(scenario, n, mode=AutoresetMode.NEXT_STEP, **options):
    batched = SlungLoadVectorEnv(n, scenario, autoreset_mode=mode, **options)
    synced = SyncVectorEnv([lambda: SlungLoadEnv(scenario, **options)] * n, autoreset_mode=mode)
    return batched, synced


def _assert_same(got, expected):
    """Bit-equal observations, rewards and flags of a step, or observations and infos of a reset."""
    if len(got) == 2:
        np.testing.assert_array_equal(got[0], expected[0])
        assert got[1]["seed"].tolist() == expected[1]["seed"].tolist()
        for key, values in expected[1]["plant"].items():
            np.testing.assert_array_equal(got[1]["plant"][key], values)
        return
    for a, b in zip(got[:4], expected[:4], strict=True):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


def _assert_same_metrics(got, expected, i):
    """Sub-environment i's ``metrics`` (Gymnasium's vector infos: one array a key), timings aside."""
    keys = [k for k in expected if not k.startswith("_") and "_us" not in k]
    assert keys == [k for k in got if not k.startswith("_") and "_us" not in k]
    for key in keys:
        assert got[f"_{key}"][i] and expected[f"_{key}"][i]
        a, b = got[key][i], expected[key][i]
        assert a == b or (a != a and b != b), key  # NaN: no figure in either


def test_make_vec_returns_the_batched_environment_with_float32_spaces():
    envs = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point", scenario="line", base="pd")
    assert isinstance(envs, SlungLoadVectorEnv) and envs.num_envs == 4
    assert envs.observation_space.shape == (4, 25) and envs.observation_space.dtype == np.float32
    assert envs.action_space.shape == (4, 3) and envs.action_space.dtype == np.float32
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    observations, infos = envs.reset(seed=0)
    assert envs.observation_space.contains(observations)
    assert list(infos["seed"]) == [0, 1, 2, 3] and infos["_seed"].all()
    assert isinstance(gym.make_vec(ENV_ID, num_envs=2), SlungLoadVectorEnv)  # its default vectorisation


@pytest.mark.parametrize("kind, base", [("compiled", "pd"), ("compiled", "none"), ("compiled", "lqr"),
                                        ("per_step", "pd")])
def test_each_sub_environment_is_the_single_environment_with_its_seed_through_autoresets(kind, base):
    scenario = _scenario(kind)
    batched, synced = _both(scenario, 3, base=base)
    assert batched.episodes.compiled is (kind == "compiled")
    actions = np.random.default_rng(4).uniform(-1, 1, (3 * scenario.steps + 2, 3, 3)).astype(np.float32)
    _assert_same(batched.reset(seed=10), synced.reset(seed=10))
    ended = 0
    for action in actions:
        got, expected = batched.step(action), synced.step(action)
        _assert_same(got, expected)
        ended += int(np.sum(got[2] | got[3]))
        if "metrics" in expected[4]:
            np.testing.assert_array_equal(got[4]["_metrics"], expected[4]["_metrics"])
            for i in np.flatnonzero(expected[4]["_metrics"]):
                _assert_same_metrics(got[4]["metrics"], expected[4]["metrics"], i)
    assert ended >= 6  # every sub-environment ended (and was reset) at least twice


def test_a_sub_environment_that_diverges_is_terminated_as_the_single_one_is():
    scenario = load_scenario("line", {"duration_s": 20.0, "settle_s": 1.0})
    batched, synced = _both(scenario, 2, divergence_penalty=50.0)
    _assert_same(batched.reset(seed=0), synced.reset(seed=0))
    push = np.array([[1.0, 0.0, 1.0], [0.0, 0.0, 0.0]], dtype=np.float32)
    for _ in range(scenario.steps):
        got, expected = batched.step(push), synced.step(push)
        _assert_same(got, expected)
        if got[2][0]:
            break
    assert got[2][0] and not got[2][1] and got[1][0] <= -50.0
    assert got[4]["metrics"]["diverged"][0]


def test_the_same_step_autoreset_gives_the_final_observation_and_info():
    scenario = _scenario("compiled")
    batched, synced = _both(scenario, 2, AutoresetMode.SAME_STEP, base="pd")
    assert batched.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    _assert_same(batched.reset(seed=3), synced.reset(seed=3))
    actions = np.random.default_rng(5).uniform(-1, 1, (2 * scenario.steps, 2, 3)).astype(np.float32)
    finals = 0
    for action in actions:
        got, expected = batched.step(action), synced.step(action)
        _assert_same(got, expected)
        if "final_obs" in expected[4]:
            finals += 1
            for i in np.flatnonzero(expected[4]["_final_obs"]):
                np.testing.assert_array_equal(got[4]["final_obs"][i], expected[4]["final_obs"][i])
                _assert_same_metrics(got[4]["final_info"]["metrics"], expected[4]["final_info"]["metrics"], i)
    assert finals >= 1


def test_with_autoreset_disabled_the_caller_resets_the_ended_ones():
    scenario = _scenario("compiled")
    envs = SlungLoadVectorEnv(2, scenario, autoreset_mode="Disabled")
    envs.reset(seed=0)
    for _ in range(scenario.steps):
        _, _, terminated, truncated, _ = envs.step(np.zeros((2, 3)))
    assert truncated.all() and not terminated.any()
    with pytest.raises(RuntimeError, match="reset it first"):
        envs.step(np.zeros((2, 3)))
    observations, infos = envs.reset(options={"reset_mask": np.array([True, False])})
    assert infos["_seed"].tolist() == [True, False]
    single = SlungLoadEnv(scenario)
    single.reset(seed=0)
    expected, _ = single.reset()  # the next episode of sub-environment 0's generator
    np.testing.assert_array_equal(observations[0], expected)


def test_the_compiled_and_per_step_loops_fly_the_same_numbers_to_rounding():
    scenario = _scenario("compiled")
    fast = SlungLoadVectorEnv(2, scenario, base="pd")
    slow = SlungLoadVectorEnv(2, scenario, base="pd", compiled_loop=False)
    assert fast.episodes.compiled and not slow.episodes.compiled
    got, expected = fast.reset(seed=1), slow.reset(seed=1)
    np.testing.assert_array_equal(got[0], expected[0])
    for action in np.random.default_rng(2).uniform(-1, 1, (scenario.steps, 2, 3)):
        got, expected = fast.step(action), slow.step(action)
        np.testing.assert_allclose(got[0], expected[0], rtol=1e-6, atol=1e-6)  # float32 observations
        np.testing.assert_allclose(got[1], expected[1], rtol=1e-9)
        np.testing.assert_array_equal(got[3], expected[3])


@pytest.mark.parametrize("options, message", [
    ({"num_envs": 0}, r"^\[env\] num_envs must be a whole number >= 1, got 0$"),
    ({"num_envs": 2, "autoreset_mode": "Later"}, r"^\[env\] autoreset_mode must be one of 'NextStep', 'SameStep', "
                                                  r"'Disabled', got 'Later'$"),
    ({"num_envs": 2, "base": "nope"}, r"^\[env\] base: unknown controller kind 'nope'"),
    ({"num_envs": 2, "render_mode": "rgb_array"}, r"^\[env\] render_mode: SlungLoadVectorEnv does not render"),
])
def test_a_bad_option_is_a_one_line_error(options, message):
    with pytest.raises(ConfigError, match=message):
        SlungLoadVectorEnv(scenario=_scenario("compiled"), **options)


def test_bad_actions_and_seeds_are_refused():
    envs = SlungLoadVectorEnv(2, _scenario("compiled"))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"^actions must have shape \(2, 3\), got \(3,\)$"):
        envs.step(np.zeros(3))
    with pytest.raises(ValueError, match="not finite"):
        envs.step(np.array([[0.0, np.nan, 0.0], [0.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match=r"^reset needs 2 seeds \(one a sub-environment\), got 3$"):
        envs.reset(seed=[1, 2, 3])


@pytest.mark.parametrize("kind", ["compiled", "per_step"])
def test_a_levelled_observation_is_each_sub_environments_own(kind):
    options = {"preview": True, "preview_steps": 4, "preview_stride_steps": 2, "load_error_integral": True}
    batched, synced = _both(_scenario(kind), 2, base="pd", observation=options)
    assert batched.single_observation_space.shape == (25 + 4 * 9 + 3,)
    _assert_same(batched.reset(seed=1), synced.reset(seed=1))
    for action in np.random.default_rng(7).uniform(-1, 1, (2 * _scenario(kind).steps, 2, 3)).astype(np.float32):
        _assert_same(batched.step(action), synced.step(action))
