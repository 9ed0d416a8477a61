"""`slungload train`: the train file, its one-line errors, the seeds kept apart from the
judging seeds, and, where the extra rl is installed (`make test-rl`), a short training
exported and flown as a study row, reproduced, resumed and refused on bad input."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from slungload.cli import main
from slungload.errors import ConfigError
from slungload.training.sb3 import INSTALL_HINT
from slungload.training.train_file import (
    JUDGING_SEEDS,
    SEED_OFFSET,
    episode_seed,
    evaluation_seeds,
    load_train_file,
)

SHORT = """\
scenario = "line"
base = "pd"
algorithm = "ppo"
total_steps = 6144
seed = 3
num_envs = 4
residual_limit_mps2 = 0.5
checkpoint_every_steps = 2048
eval_every_steps = 2048
eval_episodes = 3
observation = {preview = true, preview_steps = 5, load_error_integral = true}

[hyperparameters]
n_steps = 256
batch_size = 256
n_epochs = 4
policy_kwargs = {net_arch = [32, 32]}

[randomize]
cable_length_m = [0.4, 0.9]
load_mass_kg = [0.0225, 0.09]

[overrides]
duration_s = 6.0
settle_s = 2.0
noise = {quad_position_std_m = 0.002, load_position_std_m = 0.002, swing_angle_std_rad = 0.005}
wind = {gust_std_mps = 0.3}
"""


def _write(tmp_path, text=SHORT, name="short.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_train_file_reads_to_its_options(tmp_path):
    tf = load_train_file(_write(tmp_path))
    assert (tf.options.algorithm, tf.options.total_steps, tf.options.seed, tf.base) == ("ppo", 6144, 3, "pd")
    assert tf.observation.preview and tf.observation.preview_steps == 5 and tf.observation.load_error_integral
    assert tf.randomize == {"cable_length_m": [0.4, 0.9], "load_mass_kg": [0.0225, 0.09]}
    assert tf.overrides["wind"] == {"gust_std_mps": 0.3} and tf.hyperparameters["n_steps"] == 256
    assert tf.controller_table == {"kind": "policy", "weights": "policy.npz", "base": "pd",
                                   "residual_limit_mps2": 0.5,
                                   "observation": {"preview": True, "preview_steps": 5, "load_error_integral": True}}


@pytest.mark.parametrize("change, message", [
    (('algorithm = "ppo"', 'algorithm = "dqn"'),
     "short.toml: [train] algorithm must be one of ppo, sac, got 'dqn'"),
    (("seed = 3", "seed = 0"), "short.toml: [train] seed must be an integer >= 1, got 0"),
    (("num_envs = 4", "num_envs = 4\nlearning_rate = 0.1"), "short.toml: [train] unknown key 'learning_rate'"),
    (('base = "pd"', 'base = "pdd"'), "short.toml: [train] base: unknown controller kind 'pdd'"),
    (("preview_steps = 5", "preview_steps = 500"), "short.toml: [train.observation] preview_steps"),
])
def test_a_bad_train_file_is_one_line_naming_the_key_and_value(tmp_path, capsys, change, message):
    path = _write(tmp_path, SHORT.replace(*change))
    with pytest.raises(ConfigError) as info:
        load_train_file(path)
    assert str(info.value).startswith(message) and "\n" not in str(info.value), str(info.value)
    code = main(["train", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"slungload: error: {message}") and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_training_episodes_never_fly_a_judging_seed_nor_an_evaluation_seed():
    for seed in (1, 2, 17):
        training = {episode_seed(seed, k) for k in (0, 1, 1000, SEED_OFFSET // 2 - 1)}
        held_out = set(evaluation_seeds(seed, 10))
        assert min(training | held_out) >= SEED_OFFSET and not training & held_out
        assert not (training | held_out) & set(JUDGING_SEEDS)
    assert not {episode_seed(1, k) for k in range(0, SEED_OFFSET // 2, 997)} & set(evaluation_seeds(2, 50))
    with pytest.raises(ValueError, match="beyond the 500000 a training seed has"):
        episode_seed(1, SEED_OFFSET // 2)


def test_without_the_extra_train_says_how_to_install_it_in_one_line(tmp_path):
    path = _write(tmp_path)
    code = textwrap.dedent(f"""
        import sys
        class Blocked:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("torch", "stable_baselines3"):
                    raise ImportError(f"{{name}} is blocked")
        sys.meta_path.insert(0, Blocked())
        from slungload.cli import main
        sys.exit(main(["train", {str(path)!r}, "--out", "out"]))
    """)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr == f"slungload: error: {INSTALL_HINT}\n"
    assert not (tmp_path / "out").exists()


def test_resume_on_a_folder_of_another_train_file_is_one_line_before_anything_loads(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "train.toml").write_text(SHORT.replace("seed = 3", "seed = 4"))
    code = main(["train", str(_write(tmp_path)), "--out", str(out), "--resume"])
    err = capsys.readouterr().err
    assert code == 2 and err == (f"slungload: error: --resume: {str(out)!r} was made by another train file (its "
                                 f"train.toml differs from {str(tmp_path / 'short.toml')!r}); give that file or "
                                 "another --out\n")
    code = main(["train", str(_write(tmp_path)), "--out", str(out)])
    assert code == 2 and "already holds a training; pass --resume" in capsys.readouterr().err
    code = main(["train", str(_write(tmp_path)), "--out", str(tmp_path / "empty"), "--resume"])
    assert code == 2 and "holds no training (no train.toml)" in capsys.readouterr().err


# ---- with the extra rl (make test-rl) ----

def _sb3():
    return pytest.importorskip("stable_baselines3", reason="the extra rl: make test-rl")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """The short training of `SHORT`, trained once for the tests below."""
    _sb3()
    from slungload.training import train

    folder = tmp_path_factory.mktemp("train")
    path = _write(folder)
    result = train(path, folder / "out", progress=False)
    return path, result


@pytest.mark.rl
def test_a_short_training_writes_its_folder_and_the_manifest_records_the_seeds(trained):
    path, result = trained
    out = result.out
    for name in ("train.toml", "learning_curve.csv", "learning_curve.png", "policy.npz", "manifest.json",
                 "checkpoint/model.zip", "checkpoint/normalize.npz", "checkpoint/rng.npz", "checkpoint/state.json"):
        assert (out / name).is_file(), name
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["train_file_text"] == path.read_text() and manifest["steps"] == result.steps >= 6144
    assert manifest["judging_seeds"] == list(range(10))
    assert manifest["evaluation_seeds"] == evaluation_seeds(3, 3)
    first, last = manifest["training_episode_seeds"]["first"], manifest["training_episode_seeds"]["last"]
    assert first == 3 * SEED_OFFSET and last == first + manifest["training_episode_seeds"]["episodes"] - 1
    assert last < min(manifest["evaluation_seeds"])
    assert {"torch", "stable-baselines3", "numpy", "slungload"} <= set(manifest["packages"])
    assert manifest["final_evaluation"]["rms_error_after_settle_m"] == result.final["rms_error_after_settle_m"]
    rows = (out / "learning_curve.csv").read_text().splitlines()
    assert rows[0] == "steps,wall_s,mean_return,rms_error_after_settle_m,ratio_to_base"
    assert [float(r.split(",")[0]) for r in rows[1:]] == [0.0, 2048.0, 4096.0, 6144.0]


@pytest.mark.rl
def test_the_exported_policy_is_the_trained_actor_to_1e_6(trained):
    _, result = trained
    from stable_baselines3 import PPO

    from slungload.controllers.mlp import load_mlp_policy

    model = PPO.load(result.out / "checkpoint" / "model.zip", device="cpu")
    ours = load_mlp_policy(result.policy)
    with np.load(result.out / "checkpoint" / "normalize.npz") as stats:
        mean, var = stats["obs_mean"], stats["obs_var"]
    np.testing.assert_array_equal(ours.obs_mean, mean)
    rng = np.random.default_rng(1)
    observations = mean + np.sqrt(var) * rng.normal(0, 1.5, (300, mean.size))
    normalised = np.clip((observations - mean) / np.sqrt(var + 1e-8), -10, 10)
    theirs, _ = model.predict(normalised, deterministic=True)
    np.testing.assert_allclose([ours(x) for x in observations], theirs, rtol=0, atol=1e-6)


@pytest.mark.rl
def test_a_study_row_flies_the_exported_policy_with_the_manifests_controller_table(trained):
    _, result = trained
    import tomli_w

    from slungload.studies.executor import run_study
    from slungload.studies.results_store import read_rows
    from slungload.studies.study import load_study

    table = json.loads((result.out / "manifest.json").read_text())["controller"]
    study = {"name": "trained", "seed": 5, "seeds": 2, "controllers": ["pd", {**table, "label": "ppo-pd"}],
             "base": {"duration_s": 6.0, "settle_s": 2.0,
                      "trajectory": {"kind": "line", "start": [-1.0, -1.0, 1.0], "end": [1.0, 1.0, 1.0],
                                     "period_s": 20.0},
                      "noise": {"quad_position_std_m": 0.002}},
             "sweep": [{"key": "plant.cable_length_m", "values": [0.5, 0.75]}]}
    (result.out / "study.toml").write_text(tomli_w.dumps(study))
    status = run_study(load_study(result.out / "study.toml"), result.out / "study", progress=False)
    assert status.ran == 8 and status.failed == 0
    rows = read_rows(result.out / "study" / "runs.csv")
    by = {(r["controller"], r["plant.cable_length_m"], r["seed"]): float(r["rms_error_after_settle_m"]) for r in rows}
    policy = {k: v for k, v in by.items() if k[0] == "ppo-pd"}
    assert len(policy) == 4 and all(np.isfinite(v) for v in policy.values())
    assert all(v != by["pd", k[1], k[2]] for k, v in policy.items())  # the residual acts


@pytest.mark.rl
def test_the_same_train_file_and_seed_give_the_same_final_evaluation(trained, tmp_path):
    path, result = trained
    from slungload.training import train

    again = train(path, tmp_path / "again", progress=False)
    for key in ("rms_error_after_settle_m", "ratio_to_base", "mean_return"):
        assert again.final[key] == pytest.approx(result.final[key], rel=0.01), key
    # One torch thread on one machine: bit-equal (docs/conventions.md, "Training a residual policy").
    assert again.final["rms_error_after_settle_m"] == result.final["rms_error_after_settle_m"]


@pytest.mark.rl
def test_training_leaves_no_logger_folders_in_the_temporary_directory(tmp_path, monkeypatch):
    _sb3()
    import tempfile

    from slungload.training import train

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    train(_write(tmp_path), tmp_path / "out", progress=False)
    # torch keeps its compiler cache there (torchinductor_<user>, reused by every run)
    assert [p.name for p in scratch.iterdir() if p.name.startswith("SB3-")] == []


@pytest.mark.rl
def test_an_interrupted_training_resumes_from_its_last_checkpoint(tmp_path, monkeypatch):
    _sb3()
    from slungload.training import run

    path = _write(tmp_path)
    save = run._Session.save
    calls = []

    def interrupting_save(self):
        save(self)
        calls.append(self.steps)
        if len(calls) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(run._Session, "save", interrupting_save)
    with pytest.raises(KeyboardInterrupt):
        run.train(path, tmp_path / "out", progress=False)
    monkeypatch.setattr(run._Session, "save", save)
    state = json.loads((tmp_path / "out" / "checkpoint" / "state.json").read_text())
    assert state["steps"] == calls[-1] == 4096
    before = (tmp_path / "out" / "learning_curve.csv").read_text().splitlines()
    assert main(["train", str(path), "--out", str(tmp_path / "out"), "--resume", "--no-progress"]) == 0
    after = (tmp_path / "out" / "learning_curve.csv").read_text().splitlines()
    assert after[:len(before)] == before and len(after) == len(before) + 1  # 6144 added, nothing redone
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["sessions"] == 2 and manifest["steps"] == 6144


@pytest.mark.rl
@pytest.mark.parametrize("table, message", [
    ("learning_rat = 0.001", "'learning_rat' is not a keyword of stable-baselines3's PPO (known: "),
    ("n_steps = 256.5", "n_steps must be int as PPO's default 2048, got 256.5"),
    ("seed = 4", "'seed' is not a keyword"),
    ("policy_kwargs = {activation_fn = \"gelu\"}", "activation_fn must be one of tanh, relu, got 'gelu'"),
])
def test_an_unknown_or_mistyped_hyperparameter_is_one_line(tmp_path, capsys, table, message):
    _sb3()
    text = SHORT.replace("[hyperparameters]\nn_steps = 256\n", f"[hyperparameters]\n{table}\n")
    text = text.replace("policy_kwargs = {net_arch = [32, 32]}\n", "") if "policy_kwargs" in table else text
    code = main(["train", str(_write(tmp_path, text)), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("slungload: error: short.toml: [hyperparameters") and message in err, err
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()


@pytest.mark.rl
def test_sac_trains_and_exports_a_squashed_policy(tmp_path):
    _sb3()
    from slungload.controllers.mlp import load_mlp_policy
    from slungload.training import train

    text = SHORT.replace('algorithm = "ppo"', 'algorithm = "sac"').replace("total_steps = 6144", "total_steps = 600")
    text = text.replace("checkpoint_every_steps = 2048", "checkpoint_every_steps = 300")
    text = text.replace("eval_every_steps = 2048", "eval_every_steps = 300")
    text = text.replace("n_steps = 256\nbatch_size = 256\nn_epochs = 4\n",
                        "learning_starts = 100\nbuffer_size = 5000\n")
    result = train(_write(tmp_path, text), tmp_path / "out", progress=False)
    policy = load_mlp_policy(result.policy)
    assert policy.output == "tanh" and policy.activation == "relu" and result.steps == 600
    assert (tmp_path / "out" / "checkpoint" / "replay_buffer.pkl").is_file()


def test_the_example_train_file_flies_the_headlines_model_ranges():
    from pathlib import Path

    from slungload.studies import load_scenario

    tf = load_train_file(Path(__file__).resolve().parents[1] / "examples" / "train_ppo_pd.toml")
    scenario = load_scenario(tf.scenario_source, tf.overrides)
    assert (scenario.model.cable_length_m, scenario.model.load_mass_kg) == (0.62, 0.045)
    assert scenario.plant.takeoff_mass_kg == 0.545 and scenario.noise.quad_position_std_m == 0.002
    assert tf.randomize == {"cable_length_m": [0.4, 0.9], "load_mass_kg": [0.0225, 0.09]}
    assert tf.options.seed >= 1 and tf.base == "pd" and tf.options.algorithm == "ppo"


def test_importing_the_training_code_loads_no_learning_library():
    code = ("import sys, slungload.training, slungload.training.sb3, slungload.training.export, slungload.cli\n"
            "print([m for m in ('torch', 'stable_baselines3') if m in sys.modules])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
