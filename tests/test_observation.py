"""The policy's observation (`slungload.controllers.observation`): the default layout is the
25 entries it always was; the options add the MPC's reference preview, the load-error
integral (a declared state) and the identified model; the environment and a study's
policy see the same vector."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from slungload.controllers import ControllerContext, MPCOptions, PolicyController, make_controller
from slungload.controllers.mpc.preview import PreviewWindow
from slungload.controllers.observation import (
    INTEGRAL_NAMES,
    OBSERVATION_NAMES,
    ObservationOptions,
    PolicyObservation,
    observation_vector,
)
from slungload.controllers.policy import probe_observation
from slungload.errors import ConfigError
from slungload.estimate import Estimate, IdentifiedModel
from slungload.plant import HUMMINGBIRD
from slungload.studies import load_scenario, run_episode
from slungload.testing import check_controller
from slungload.trajectories import Figure8

DT = 0.02
FIGURE8 = Figure8()


def _estimate(load=(0.1, -0.2, 1.0), identified=None) -> Estimate:
    load = np.array(load, dtype=float)
    return Estimate(0.0, load + [0.0, 0.0, 0.62], np.zeros(3), load, np.zeros(3), np.zeros(2), np.zeros(2),
                    np.full((2, 2), np.nan), identified)


def _observation(**options) -> PolicyObservation:
    return PolicyObservation(ObservationOptions(**options), HUMMINGBIRD, DT)


def test_the_default_observation_is_the_25_entries_it_always_was():
    observation = _observation()
    assert observation.names == OBSERVATION_NAMES and len(observation.names) == 25
    assert observation.state_names == ()
    t = 37 * DT
    np.testing.assert_array_equal(observation.vector(t, _estimate(), FIGURE8),
                                  observation_vector(_estimate(), FIGURE8.sample(t)))
    np.testing.assert_array_equal(probe_observation(HUMMINGBIRD, observation), probe_observation(HUMMINGBIRD))


def test_the_default_preview_is_the_mpcs_horizon_sampled_as_the_mpc_samples_it():
    observation = _observation(preview=True)
    horizon = MPCOptions().horizon
    assert len(observation.names) == 25 + 9 * horizon
    assert observation.names[25:34] == ("ref_x_m_p1", "ref_y_m_p1", "ref_z_m_p1", "ref_vx_mps_p1", "ref_vy_mps_p1",
                                        "ref_vz_mps_p1", "ref_ax_mps2_p1", "ref_ay_mps2_p1", "ref_az_mps2_p1")
    assert observation.names[-1] == f"ref_az_mps2_p{horizon}"
    t = 50 * DT
    window = PreviewWindow(horizon + 2, DT)
    window.update(t, FIGURE8)
    preview = observation.vector(t, _estimate(), FIGURE8)[25:].reshape(horizon, 9)
    np.testing.assert_allclose(preview, window.data[1:horizon + 1], rtol=0, atol=1e-12)


def test_a_preview_sample_is_the_reference_at_its_control_time_whatever_came_before():
    observation = _observation(preview=True, preview_steps=4)
    for n in (10, 11, 12, 3):  # consecutive steps reuse samples; a jump back resamples
        preview = observation.vector(n * DT, _estimate(), FIGURE8)[25:].reshape(4, 9)
        for k in range(4):
            s = FIGURE8.sample((n + k + 1) * DT)
            np.testing.assert_array_equal(preview[k], np.concatenate((s.pos, s.vel, s.acc)))


def test_stride_and_quantities_choose_the_preview_entries():
    observation = _observation(preview=True, preview_steps=3, preview_stride_steps=5,
                               preview_quantities=("position", "acceleration"))
    assert observation.names[25:] == tuple(f"{n}_p{k}" for k in (5, 10, 15)
                                           for n in ("ref_x_m", "ref_y_m", "ref_z_m",
                                                     "ref_ax_mps2", "ref_ay_mps2", "ref_az_mps2"))
    values = observation.vector(20 * DT, _estimate(), FIGURE8)
    ahead = FIGURE8.sample(30 * DT)
    np.testing.assert_array_equal(values[31:37], np.concatenate((ahead.pos, ahead.acc)))


def test_preview_quantities_have_one_spelling():
    with pytest.raises(ValueError, match=r"preview_quantities must be distinct and in the order position, "
                                         r"velocity, acceleration, got \['velocity', 'position'\]"):
        ObservationOptions(preview_quantities=("velocity", "position"))


def test_the_integral_holds_the_earlier_steps_load_error_and_is_the_controllers_state():
    controller = PolicyController(HUMMINGBIRD, DT, make_controller("policy", {
        "observation": {"load_error_integral": True}}).options, policy=lambda obs: np.zeros(3))
    assert controller.state_names == INTEGRAL_NAMES
    controller.reset(np.random.default_rng(0))
    errors = []
    for k in range(4):
        estimate = _estimate(load=(0.01 * k, 0.0, 1.0 - 0.002 * k))
        seen = controller.observation.vector(k * DT, estimate, FIGURE8)
        np.testing.assert_allclose(seen[-3:], DT * np.sum(errors, axis=0) if errors else np.zeros(3), atol=1e-15)
        controller.act(k * DT, estimate, FIGURE8)
        errors.append(FIGURE8.sample(k * DT).pos - estimate.load_position_m)
    state = controller.get_state()
    np.testing.assert_allclose(state, DT * np.sum(errors, axis=0), atol=1e-15)
    controller.reset(np.random.default_rng(0))
    np.testing.assert_array_equal(controller.get_state(), np.zeros(3))
    controller.set_state(state)
    np.testing.assert_array_equal(controller.observation.vector(4 * DT, _estimate(), FIGURE8)[-3:], state)
    with pytest.raises(ValueError, match="has 3 state entries, got 2 numbers"):
        controller.set_state(np.zeros(2))


@pytest.mark.parametrize("options", [
    {"observation": {"preview": True, "load_error_integral": True}},
    {"base": "lqi", "observation": {"preview": True, "preview_steps": 5, "load_error_integral": True}},
    {"base": "mpc", "observation": {"load_error_integral": True}},
])
def test_a_policy_with_the_observation_options_keeps_the_controller_contract(options):
    controller = make_controller("policy", options, ControllerContext())
    base = options.get("base")
    expected = {None: INTEGRAL_NAMES, "lqi": ("integral_x_ms", "integral_y_ms", "integral_z_ms") + INTEGRAL_NAMES,
                "mpc": None}[base]
    assert controller.state_names == expected
    check_controller(lambda: make_controller("policy", options, ControllerContext()))


def test_the_identified_entries_are_the_estimates_else_the_nominal_models():
    observation = _observation(identified=True)
    assert observation.names[-2:] == ("identified_cable_length_m", "identified_load_mass_kg")
    nominal = observation.vector(0.0, _estimate(), FIGURE8)[-2:]
    assert nominal.tolist() == [HUMMINGBIRD.cable_length_m, HUMMINGBIRD.load_mass_kg]
    seen = observation.vector(0.0, _estimate(identified=IdentifiedModel(0.71, 1e-4, 0.09, 1e-4)), FIGURE8)
    assert seen[-2:].tolist() == [0.71, 0.09]
    with pytest.raises(ValueError, match=r"^estimate.identified is not finite: cable_length_m = nan"):
        observation.vector(0.0, _estimate(identified=IdentifiedModel(float("nan"), 1e-4, 0.09, 1e-4)), FIGURE8)


def test_identified_entries_need_an_estimator_that_identifies():
    policy = {"controller.kind": "policy", "controller.observation": {"identified": True}}
    with pytest.raises(ConfigError, match=r"^\[controller.observation\] identified = true needs an estimator that "
                                          r"identifies the model, but \[estimator\] kind 'none' identifies nothing "
                                          r"\(Estimator.identifies\)$"):
        load_scenario("line", policy)
    scenario = load_scenario("line", {**policy, "estimator.kind": "ekf"})
    assert scenario.controller_options.observation.identified
    gym = pytest.importorskip("gymnasium")
    del gym
    from slungload.envs import SlungLoadEnv
    with pytest.raises(ConfigError, match=r"^\[env.observation\] identified = true needs an estimator"):
        SlungLoadEnv("line", observation={"identified": True})


def test_the_env_observes_what_the_study_policy_observes():
    pytest.importorskip("gymnasium")
    from slungload.envs import SlungLoadEnv
    options = {"preview": True, "preview_steps": 8, "preview_stride_steps": 2, "load_error_integral": True}
    scenario = load_scenario("noise", {"duration_s": 1.0, "settle_s": 0.5})
    env = SlungLoadEnv(scenario, base="pd", observation=options, randomize=False)
    assert env.observation_space.shape == (25 + 8 * 9 + 3,)
    residuals = np.random.default_rng(3).uniform(-1, 1, (scenario.steps, 3))
    trained = [env.reset(seed=7)[0]]
    for action in residuals[:-1]:
        trained.append(env.step(action)[0])

    seen = []

    def recorded(observation):
        seen.append(observation.copy())
        return residuals[len(seen) - 1]

    policy_options = make_controller("policy", {"base": "pd", "observation": options}).options
    run_episode(scenario, seed=7, controller=PolicyController(scenario.model, scenario.control_dt_s, policy_options,
                                                              policy=recorded))
    assert len(seen) == len(trained) == scenario.steps
    for a, b in zip(trained, seen, strict=True):
        assert a.dtype == np.float32  # the environment's observation is the study's, rounded to float32
        np.testing.assert_array_equal(a, b.astype(np.float32))


def test_in_flight_the_identified_entries_are_the_ekfs_identification():
    scenario = load_scenario("line", {"duration_s": 1.0, "settle_s": 0.5, "estimator.kind": "ekf",
                                      "plant.cable_length_m": 0.8})
    seen = []

    def recorded(observation):
        seen.append(observation[-2:].copy())
        return np.zeros(3)

    options = make_controller("policy", {"base": "pd", "observation": {"identified": True}}).options
    result = run_episode(scenario, seed=0, controller=PolicyController(scenario.model, scenario.control_dt_s,
                                                                       options, policy=recorded))
    seen = np.array(seen)
    np.testing.assert_array_equal(seen[:, 0], result.trace["est_cable_length_m"])
    np.testing.assert_array_equal(seen[:, 1], result.trace["est_load_mass_kg"])
    assert abs(seen[-1, 0] - 0.8) < abs(seen[0, 0] - 0.8)  # it moves towards the true cable


def test_gymnasiums_checker_passes_on_the_levelled_observation():
    gym = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    from slungload.envs import ENV_ID
    env = gym.make(ENV_ID, scenario=load_scenario("noise", {"duration_s": 1.0, "settle_s": 0.5}), base="pd",
                   observation={"preview": True, "preview_steps": 5, "load_error_integral": True})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_a_resolved_scenario_writes_the_observation_as_a_table_and_loads_back(tmp_path):
    scenario = load_scenario("line", {"controller.kind": "policy", "controller.base": "lqi",
                                      "controller.observation": {"preview": True, "preview_quantities": ["position"]}})
    table = scenario.controller_table()["observation"]
    assert table == {"preview": True, "preview_steps": 20, "preview_stride_steps": 1,
                     "preview_quantities": ["position"], "load_error_integral": False, "identified": False}
    scenario.write(tmp_path / "scenario.toml")
    assert load_scenario(tmp_path / "scenario.toml") == scenario
