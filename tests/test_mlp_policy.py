"""Trained policies without the training library: the ``.npz`` weights format
(`slungload.controllers.mlp`), its NumPy forward pass, ``weights = "file.npz"`` in
`slungload run` and in a study, and one-line errors for a bad file."""

from __future__ import annotations

import itertools
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

from slungload.cli import main
from slungload.controllers import ControllerContext, make_controller
from slungload.controllers.mlp import MLPPolicy, load_mlp_policy, save_mlp_policy
from slungload.controllers.observation import OBSERVATION_NAMES, ObservationOptions, PolicyObservation
from slungload.errors import ConfigError
from slungload.plant import HUMMINGBIRD
from slungload.studies import load_scenario, run_episode
from slungload.studies.executor import run_study
from slungload.studies.results_store import read_rows
from slungload.studies.study import load_study
from slungload.testing import check_controller

BOX = (-np.ones(3), np.ones(3))
PD_BOX = (np.full(3, -15.0), np.full(3, 15.0))


def _random_layers(rng, sizes):
    return [(rng.normal(0, 0.3, (n_out, n_in)), rng.normal(0, 0.1, n_out)) for n_in, n_out in itertools.pairwise(sizes)]


def _pd_layer():
    """One linear layer computing `PDController`'s default law from the observation:
    ``kp (p_ref + L e3 - p_Q) + kd (v_ref - v_Q) + a_ref``."""
    kp, kd = np.array([4.0, 4.0, 9.0]), np.array([3.6, 3.6, 6.0])
    w = np.zeros((3, 25))
    for i in range(3):
        w[i, i], w[i, 16 + i] = -kp[i], kp[i]
        w[i, 3 + i], w[i, 19 + i] = -kd[i], kd[i]
        w[i, 22 + i] = 1.0
    return [(w, kp * np.array([0.0, 0.0, HUMMINGBIRD.cable_length_m]))]


def test_the_forward_pass_is_the_documented_network():
    rng = np.random.default_rng(1)
    layers = _random_layers(rng, [25, 16, 8, 3])
    mean, var = rng.normal(0, 1, 25), rng.uniform(0.5, 2.0, 25)
    x = rng.normal(0, 3, 25)
    for activation, f in (("tanh", np.tanh), ("relu", lambda v: np.maximum(v, 0.0))):
        for output in ("clip", "tanh"):
            policy = MLPPolicy(layers, activation=activation, observation_names=OBSERVATION_NAMES,
                               action_low=BOX[0] * 0.5, action_high=BOX[1], output=output, obs_mean=mean,
                               obs_var=var, obs_epsilon=1e-8, obs_clip=1.5)
            h = np.clip((x - mean) / np.sqrt(var + 1e-8), -1.5, 1.5)
            h = f(layers[0][0] @ h + layers[0][1])
            h = f(layers[1][0] @ h + layers[1][1])
            h = layers[2][0] @ h + layers[2][1]
            expected = (np.clip(h, -0.5, 1.0) if output == "clip" else -0.5 + 0.5 * (np.tanh(h) + 1.0) * 1.5)
            np.testing.assert_array_equal(policy(x), expected)


def test_a_weights_file_holds_plain_arrays_and_loads_back_to_the_same_policy(tmp_path):
    rng = np.random.default_rng(2)
    layers = _random_layers(rng, [25, 32, 3])
    path = save_mlp_policy(tmp_path / "p.npz", layers, activation="relu", observation_names=OBSERVATION_NAMES,
                           action_low=BOX[0], action_high=BOX[1], output="tanh", obs_mean=np.zeros(25),
                           obs_var=np.ones(25))
    with np.load(path, allow_pickle=False) as data:
        assert sorted(data.files) == sorted(["format", "version", "layers", "activation", "output", "action_low",
                                             "action_high", "observation_names", "weight_0", "bias_0", "weight_1",
                                             "bias_1", "obs_mean", "obs_var", "obs_epsilon", "obs_clip"])
        assert all(data[k].dtype != object for k in data.files)
    loaded, x = load_mlp_policy(path), rng.normal(0, 1, 25)
    original = MLPPolicy(layers, activation="relu", observation_names=OBSERVATION_NAMES, action_low=BOX[0],
                         action_high=BOX[1], output="tanh", obs_mean=np.zeros(25), obs_var=np.ones(25))
    np.testing.assert_array_equal(loaded(x), original(x))
    assert loaded.observation_names == OBSERVATION_NAMES


def test_a_weights_file_of_pds_law_flies_pds_episode(tmp_path):
    path = save_mlp_policy(tmp_path / "pd.npz", _pd_layer(), activation="tanh", observation_names=OBSERVATION_NAMES,
                           action_low=PD_BOX[0], action_high=PD_BOX[1])
    scenario = load_scenario("noise", {"duration_s": 3.0, "settle_s": 1.0})
    pd = run_episode(scenario, seed=4).metrics
    policy = make_controller("policy", {"weights": str(path), "normalize_action": False}, ControllerContext())
    flown = run_episode(scenario, seed=4, controller=policy).metrics
    for key in ("rms_error_after_settle_m", "rms_swing_deg", "control_effort"):
        assert flown[key] == pytest.approx(pd[key], rel=1e-9)


def test_a_zero_residual_network_flies_its_base_exactly(tmp_path):
    layers = [(np.zeros((8, 25)), np.zeros(8)), (np.zeros((3, 8)), np.zeros(3))]
    path = save_mlp_policy(tmp_path / "zero.npz", layers, activation="tanh", observation_names=OBSERVATION_NAMES,
                           action_low=BOX[0], action_high=BOX[1])
    scenario = load_scenario("noise", {"duration_s": 2.0, "settle_s": 1.0})
    base = run_episode(scenario, seed=1)
    residual = run_episode(scenario, seed=1, controller=make_controller("policy", {"weights": str(path), "base": "pd"}))
    assert all(np.array_equal(base.trace[k], residual.trace[k]) for k in base.trace)


STUDY = """
name = "weights"
seed = 3
controllers = [
    "pd",
    {kind = "policy", label = "mlp-pd", weights = "pd.npz", normalize_action = false},
    {kind = "policy", label = "levelled", base = "pd", observation = {preview = true, load_error_integral = true}},
]
seeds = 2

[base]
duration_s = 2.0
settle_s = 1.0
[base.trajectory]
kind = "line"
start = [-1.0, -1.0, 1.0]
end = [1.0, 1.0, 1.0]
period_s = 20.0
[base.noise]
quad_position_std_m = 0.005

[[sweep]]
key = "plant.cable_length_m"
values = [0.5, 0.62]
"""


def _weights_study(tmp_path):
    folder = tmp_path / "study"
    folder.mkdir()
    save_mlp_policy(folder / "pd.npz", _pd_layer(), activation="tanh", observation_names=OBSERVATION_NAMES,
                    action_low=PD_BOX[0], action_high=PD_BOX[1])
    (folder / "weights.toml").write_text(STUDY)
    return load_study(folder / "weights.toml")


def _check_rows(out):
    rows = read_rows(out / "runs.csv")
    by = {(r["controller"], r["plant.cable_length_m"], r["seed"]): r for r in rows}
    assert len(rows) == 12 and all(r["status"] == "ok" for r in rows)
    metric = "rms_error_after_settle_m"
    for (controller, cable, seed), row in by.items():
        pd_row = by["pd", cable, seed]
        if controller == "mlp-pd":  # pd's law as a network: pd's numbers to rounding
            assert float(row[metric]) == pytest.approx(float(pd_row[metric]), rel=1e-9)
        if controller == "levelled":  # the zero residual on the levelled observation: pd exactly
            assert row[metric] == pd_row[metric]


def test_a_study_row_flies_a_weights_file_named_relative_to_the_study(tmp_path, monkeypatch):
    study = _weights_study(tmp_path)
    monkeypatch.chdir(tmp_path)  # not the study's folder: the file is found beside the study
    status = run_study(study, tmp_path / "out", progress=False)
    assert status.ran == 12 and status.failed == 0
    _check_rows(tmp_path / "out")


@pytest.mark.slow
def test_a_dask_worker_flies_a_weights_file(tmp_path):
    pytest.importorskip("distributed", reason="dask is an optional extra: pip install -e '.[dask]'")
    status = run_study(_weights_study(tmp_path), tmp_path / "out", dask_local=1, progress=False)
    assert status.failed == 0
    _check_rows(tmp_path / "out")


def test_slungload_run_flies_a_weights_file_with_no_learning_library_importable(tmp_path):
    save_mlp_policy(tmp_path / "pd.npz", _pd_layer(), activation="relu", observation_names=OBSERVATION_NAMES,
                    action_low=PD_BOX[0], action_high=PD_BOX[1])
    (tmp_path / "s.toml").write_text('duration_s = 0.5\n[trajectory]\nkind = "hover"\n[controller]\n'
                                     'kind = "policy"\nweights = "pd.npz"\nnormalize_action = false\n')
    code = textwrap.dedent("""
        import sys
        class Blocked:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("torch", "stable_baselines3", "gymnasium", "tensorflow", "jax"):
                    raise ImportError(f"{name} is blocked")
        sys.meta_path.insert(0, Blocked())
        from slungload.cli import main
        sys.exit(main(["run", "s.toml", "--out", "out"]))
    """)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "metrics.json").is_file()


def _bad_files(tmp_path):
    """(weights file, its one-line message) for each way a file can be wrong."""
    good = {"activation": "tanh", "observation_names": OBSERVATION_NAMES, "action_low": BOX[0],
            "action_high": BOX[1]}
    layers = [(np.zeros((4, 25)), np.zeros(4)), (np.zeros((3, 4)), np.zeros(3))]
    cases = []
    missing = tmp_path / "missing.npz"
    cases.append((missing, f"weights file {str(missing)!r}: no such file"))
    text = tmp_path / "text.npz"
    text.write_text("not an archive")
    cases.append((text, f"weights file {str(text)!r} is not a .npz archive (not a zip file)"))
    ok = save_mlp_policy(tmp_path / "ok.npz", layers, **good)
    with np.load(ok, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}

    def variant(name, **changes):
        path = tmp_path / f"{name}.npz"
        np.savez(path, **{k: v for k, v in {**arrays, **changes}.items() if v is not None})
        return path

    weight = arrays["weight_1"].copy()
    weight[2, 1] = np.nan
    path = variant("nan", weight_1=weight)
    cases.append((path, f"weights file {str(path)!r}: weight_1 holds a non-finite value nan at index [2, 1]"))
    path = variant("sigmoid", activation=np.array("sigmoid"))
    cases.append((path, f"weights file {str(path)!r}: activation must be one of tanh, relu, got 'sigmoid'"))
    path = variant("chain", weight_1=np.zeros((3, 5)))
    cases.append((path, f"weights file {str(path)!r}: weight_1 has shape (3, 5), expected (out, 4) for "
                        "layer 0's 4 entries"))
    path = variant("nobias", bias_0=None)
    cases.append((path, f"weights file {str(path)!r} has no entry 'bias_0'"))
    path = variant("format", format=np.array("something-else"))
    cases.append((path, f"weights file {str(path)!r} is not a slungload-mlp-policy file (its format entry is "
                        "'something-else')"))
    pickled = tmp_path / "pickled.npz"
    with zipfile.ZipFile(pickled, "w") as z, z.open("format.npy", "w") as f:
        np.save(f, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    cases.append((pickled, f"weights file {str(pickled)!r} is not a .npz of plain arrays: ValueError"))
    return cases


def test_a_bad_weights_file_is_a_value_error_naming_the_file(tmp_path):
    for path, message in _bad_files(tmp_path):
        with pytest.raises(ValueError) as info:
            load_mlp_policy(path)
        assert str(info.value).startswith(message) and "\n" not in str(info.value), (path, str(info.value))
        with pytest.raises(ConfigError) as info:
            make_controller("policy", {"weights": str(path)})
        assert str(info.value).startswith(f"[controller] {message}")


def _run(tmp_path, capsys, table):
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'duration_s = 0.2\n[trajectory]\nkind = "hover"\n[controller]\nkind = "policy"\n{table}\n')
    code = main(["run", str(scenario), "--out", str(tmp_path / "out")])
    return code, capsys.readouterr().err


def test_a_bad_weights_file_is_one_line_and_exit_2_at_the_command_line(tmp_path, capsys):
    for path, message in _bad_files(tmp_path):
        code, err = _run(tmp_path, capsys, f'weights = "{path}"')
        assert code == 2 and err.startswith(f"slungload: error: [controller] {message}"), err
        assert err.count("\n") == 1


def test_a_study_with_a_bad_weights_file_is_one_line_and_exit_2_before_any_run(tmp_path, capsys):
    _weights_study(tmp_path)
    weights = tmp_path / "study" / "pd.npz"
    layers = [(np.zeros((3, 25)), np.full(3, np.inf))]
    np.savez(weights, **{**dict(np.load(weights, allow_pickle=False)), "weight_0": layers[0][0],
                         "bias_0": layers[0][1]})
    code = main(["study", str(tmp_path / "study" / "weights.toml"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err == (f"slungload: error: weights.toml: controller 'mlp-pd': [controller] weights file "
                                 f"{str(weights.resolve())!r}: bias_0 holds a non-finite value inf at index [0]\n")
    assert not (tmp_path / "out" / "runs.csv").exists()


def test_a_weights_file_for_another_observation_or_action_box_is_refused(tmp_path, capsys):
    layers = [(np.zeros((3, 25)), np.zeros(3))]
    path = save_mlp_policy(tmp_path / "p.npz", layers, activation="tanh", observation_names=OBSERVATION_NAMES,
                           action_low=BOX[0], action_high=BOX[1])
    code, err = _run(tmp_path, capsys, f'weights = "{path}"\nobservation = {{preview = true, preview_steps = 2}}')
    assert code == 2 and err == (f"slungload: error: [controller] weights file {str(path)!r} takes 25 observation "
                                 "entries (weight_0 has shape (3, 25)), the observation options give 43\n")
    renamed = save_mlp_policy(tmp_path / "r.npz", layers, activation="tanh",
                              observation_names=OBSERVATION_NAMES[:-1] + ("ref_az",), action_low=BOX[0],
                              action_high=BOX[1])
    with pytest.raises(ConfigError, match=r"was trained on observation entry 24 'ref_az', this observation's is "
                                          r"'ref_az_mps2'$"):
        make_controller("policy", {"weights": str(renamed)})
    with pytest.raises(ConfigError, match=r"acts in the box \[-1.0, -1.0, -1.0\] to \[1.0, 1.0, 1.0\], this "
                                          r"controller's is \[-15.0, -15.0, -15.0\] to \[15.0, 15.0, 15.0\]"):
        make_controller("policy", {"weights": str(path), "normalize_action": False})
    four = save_mlp_policy(tmp_path / "four.npz", [(np.zeros((4, 25)), np.zeros(4))], activation="tanh",
                           observation_names=OBSERVATION_NAMES, action_low=-np.ones(4), action_high=np.ones(4))
    with pytest.raises(ConfigError, match=r"acts in the box \[-1.0, -1.0, -1.0, -1.0\]"):
        make_controller("policy", {"weights": str(four)})


def test_a_network_on_the_levelled_observation_flies(tmp_path):
    observation = PolicyObservation(ObservationOptions(preview=True, load_error_integral=True), HUMMINGBIRD, 0.02)
    rng = np.random.default_rng(5)
    layers = [(w * 0.01, b * 0.0) for w, b in _random_layers(rng, [len(observation.names), 16, 3])]
    path = save_mlp_policy(tmp_path / "p.npz", layers, activation="tanh", observation_names=observation.names,
                           action_low=BOX[0], action_high=BOX[1], obs_mean=np.zeros(len(observation.names)),
                           obs_var=np.ones(len(observation.names)))
    scenario = load_scenario("noise", {"duration_s": 1.0, "settle_s": 0.5})
    controller = make_controller("policy", {"weights": str(path), "base": "pd",
                                            "observation": {"preview": True, "load_error_integral": True}})
    result = run_episode(scenario, seed=2, controller=controller)
    assert not result.metrics["diverged"] and np.any(controller.action_mps2 != 0.0)


def test_a_weights_policy_keeps_the_controller_contract(tmp_path):
    options = {"preview": True, "preview_steps": 3, "load_error_integral": True}
    names = PolicyObservation(ObservationOptions(**options), HUMMINGBIRD, 0.02).names
    layers = _random_layers(np.random.default_rng(6), [len(names), 8, 3])
    path = save_mlp_policy(tmp_path / "p.npz", layers, activation="relu", observation_names=names,
                           action_low=BOX[0], action_high=BOX[1], output="tanh")
    check_controller(lambda: make_controller("policy", {"weights": str(path), "base": "lqi",
                                                        "residual_limit_mps2": 0.2, "observation": options}))


def test_function_and_weights_are_one_or_the_other():
    with pytest.raises(ConfigError, match=r"^\[controller\] give function or weights, not both"):
        make_controller("policy", {"weights": "p.npz", "function": "numpy:zeros"})
    with pytest.raises(ConfigError, match=r"^\[controller\] weights must name a .npz file, got 'p.pt'$"):
        make_controller("policy", {"weights": "p.pt"})


@pytest.mark.rl
def test_the_forward_pass_equals_stable_baselines3s_to_1e_6(tmp_path):
    # PPO's deterministic action is action_net on mlp_extractor.policy_net, clipped to the box;
    # SAC's is tanh of mu on latent_pi, mapped onto the box; VecNormalize's statistics come
    # along. The exporter copies the arrays alone; the weights are perturbed so that PPO's
    # actions reach past the box (the clip is exercised) and SAC's spread over it. The
    # library computes in float32, the file in float64: the difference is float32's rounding,
    # which grows with the weights (measured: PPO 3.7e-7 at a perturbation of 0.15 per
    # weight; SAC's wider default network, 256 x 256, 3.5e-7 at 0.05 and 4.2e-6 at 0.15).
    sb3 = pytest.importorskip("stable_baselines3")
    torch = pytest.importorskip("torch")
    pytest.importorskip("gymnasium")
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from slungload.envs import SlungLoadEnv
    from slungload.training.export import export_policy

    scenario = load_scenario("line", {"duration_s": 1.0, "settle_s": 0.5})
    rng = np.random.default_rng(0)
    for algorithm, activation, scale, extra in ((sb3.PPO, "tanh", 0.15, {}),
                                                (sb3.SAC, "relu", 0.05, {"buffer_size": 1000})):
        env = VecNormalize(DummyVecEnv([lambda: SlungLoadEnv(scenario, base="pd")]))
        n = env.observation_space.shape[0]
        env.obs_rms.mean, env.obs_rms.var = rng.normal(0, 0.5, n), rng.uniform(0.2, 3.0, n)
        model = algorithm("MlpPolicy", env, seed=0, device="cpu", **extra)
        with torch.no_grad():
            for parameter in model.policy.parameters():
                parameter.add_(torch.randn_like(parameter) * scale)
        names = env.get_attr("controller")[0].observation.names
        ours = load_mlp_policy(export_policy(model, tmp_path / f"{activation}.npz", names, env))
        assert ours.activation == activation and ours.obs_mean is not None
        observations = rng.normal(0, 2, (200, n))
        theirs, _ = model.predict(env.normalize_obs(observations), deterministic=True)
        actions = np.array([ours(x) for x in observations])
        spread = np.mean(np.abs(actions) == 1.0) if ours.output == "clip" else np.mean(np.abs(actions) > 0.2)
        assert spread > 0.05
        np.testing.assert_allclose(actions, theirs, rtol=0, atol=1e-6)
