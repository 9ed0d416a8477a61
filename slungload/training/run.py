"""`slungload train`: a residual policy trained with stable-baselines3 on the batched
environment, with checkpoints, a learning curve, a manifest and the exported weights
(docs/conventions.md, "Training a residual policy").

The output folder::

    train.toml             the train file, as read (``--resume`` compares it)
    checkpoint/            model.zip, normalize.npz, rng.npz, state.json (replay_buffer.pkl for SAC)
    learning_curve.csv     `slungload.training.curve`
    learning_curve.png
    policy.npz             the exported actor (`slungload.training.export`)
    manifest.json          versions, the train file, seeds, wall time, the final evaluation

stable-baselines3 and torch are imported inside `train`, after the train file and the
folder are checked.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slungload.training.curve import read_curve, write_curve, write_curve_figure
from slungload.training.train_file import (
    JUDGING_SEEDS,
    SEED_OFFSET,
    TrainFile,
    episode_seed,
    evaluation_seeds,
    load_train_file,
)

__all__ = ["TrainResult", "evaluate", "train"]

_PACKAGES = ("slungload", "numpy", "scipy", "gymnasium", "stable-baselines3", "torch")


@dataclass(frozen=True)
class TrainResult:
    """What `train` did.

    Attributes
    ----------
    out : pathlib.Path
        The output folder.
    steps : int
        Steps trained in all (sessions summed).
    wall_s : float
        Wall time of all sessions (s).
    final : dict
        The last evaluation (a `learning_curve.csv` row).
    policy : pathlib.Path
        The exported weights file.
    """

    out: Path
    steps: int
    wall_s: float
    final: dict[str, float]
    policy: Path


def evaluate(env: Any, act: Any, seeds: list[int]) -> list[dict[str, Any]]:
    """Fly one episode per seed in `env` (a `slungload.envs.SlungLoadVectorEnv` of
    ``len(seeds)`` environments, autoreset ``"NextStep"``) with ``act(observations) -> actions``.

    Returns
    -------
    list of dict
        Per seed: ``seed``, ``return`` and the episode's ``metrics.json`` entries.
    """
    observations, _ = env.reset(seed=list(seeds))
    returns = np.zeros(len(seeds))
    results: list[dict[str, Any] | None] = [None] * len(seeds)
    while any(r is None for r in results):
        observations, rewards, terminated, truncated, _ = env.step(act(observations))
        for i in range(len(seeds)):
            if results[i] is None:
                returns[i] += rewards[i]
                if terminated[i] or truncated[i]:
                    results[i] = {"seed": seeds[i], "return": float(returns[i]), **env.episodes.metrics(i)}
    return [r for r in results if r is not None]


def _settled_rms_m(metrics: dict[str, Any]) -> float:
    value = metrics.get("rms_error_after_settle_m")
    return math.inf if value is None or metrics.get("diverged") else float(value)


def _geometric_mean(values: Any) -> float:
    return float(np.exp(np.mean(np.log(values))))


def _summary(steps: int, wall_s: float, episodes: list[dict[str, Any]], base: list[dict[str, Any]]) -> dict[str, float]:
    rms = np.array([_settled_rms_m(e) for e in episodes])
    base_rms = np.array([_settled_rms_m(e) for e in base])
    return {"steps": float(steps), "wall_s": wall_s, "mean_return": float(np.mean([e["return"] for e in episodes])),
            "rms_error_after_settle_m": _geometric_mean(rms), "ratio_to_base": _geometric_mean(rms / base_rms)}


def _check_folder(tf: TrainFile, out: Path, resume: bool) -> None:
    recorded = out / "train.toml"
    if resume:
        if not recorded.is_file():
            raise ValueError(f"--resume: {str(out)!r} holds no training (no train.toml); run without --resume")
        if recorded.read_text() != tf.text:
            raise ValueError(f"--resume: {str(out)!r} was made by another train file (its train.toml differs from "
                             f"{str(tf.path)!r}); give that file or another --out")
    elif recorded.exists():
        raise ValueError(f"{str(out)!r} already holds a training; pass --resume to continue it, or choose another "
                         f"--out")


def _checkpoint_dir(out: Path) -> Path | None:
    for name in ("checkpoint", "checkpoint.old"):  # .old: a kill between the two renames of `_save`
        if (out / name / "state.json").is_file():
            return out / name
    return None


class _Session:
    """One call of `train`: the environments, the model and the counters it checkpoints."""

    def __init__(self, tf: TrainFile, out: Path, resume: bool, keywords: dict[str, Any]) -> None:
        import torch
        from stable_baselines3.common.logger import Logger
        from stable_baselines3.common.vec_env import VecNormalize

        from slungload.envs import SlungLoadVectorEnv
        from slungload.studies import load_scenario
        from slungload.training.sb3 import algorithm_class, sb3_vec_env

        self.started_s = time.perf_counter()
        self.tf, self.out, o = tf, out, tf.options
        torch.set_num_threads(o.torch_threads)
        scenario = load_scenario(tf.scenario_source, tf.overrides)
        self.env_keywords: dict[str, Any] = {
            "scenario": scenario, "base": tf.base, "base_options": tf.base_options or None,
            "residual_limit_mps2": o.residual_limit_mps2, "randomize": tf.randomize or True,
            "observation": tf.observation}
        checkpoint = _checkpoint_dir(out) if resume else None
        state = json.loads((checkpoint / "state.json").read_text()) if checkpoint else {}
        self.steps = int(state.get("steps", 0))
        self.next_episode = int(state.get("next_episode", 0))
        self.wall_before_s = float(state.get("wall_s", 0.0))
        self.sessions = int(state.get("sessions", 0)) + 1
        self.curve = [r for r in read_curve(out / "learning_curve.csv") if r["steps"] <= self.steps]
        self.vector = SlungLoadVectorEnv(o.num_envs, autoreset_mode="Disabled", **self.env_keywords)
        self.names = self.vector.episodes.controllers[0].observation.names
        env: Any = sb3_vec_env(self.vector, self._next_seed)
        self.normalize: Any = None
        if o.normalize_observation or o.normalize_reward:
            self.normalize = env = VecNormalize(env, norm_obs=o.normalize_observation,
                                                norm_reward=o.normalize_reward, gamma=keywords.get("gamma", 0.99))
        cls = algorithm_class(o.algorithm)
        if checkpoint is None:
            self.model = cls("MlpPolicy", env, seed=o.seed, device="cpu", verbose=0, **keywords)
        else:
            self.model = cls.load(checkpoint / "model.zip", env=env, device="cpu")
            self._restore(checkpoint)
        # Without a logger of its own, every `learn` call would make an empty SB3-<date>
        # folder in the system's temporary directory; the curve is written here instead.
        self.model.set_logger(Logger(folder=None, output_formats=[]))
        self.eval_env = SlungLoadVectorEnv(o.eval_episodes, **self.env_keywords)
        self.eval_seeds = evaluation_seeds(o.seed, o.eval_episodes)
        self.base_episodes = evaluate(self.eval_env, lambda obs: np.zeros((len(obs), 3)), self.eval_seeds)
        self.last_episodes: list[dict[str, Any]] = []

    def _next_seed(self) -> int:
        seed = episode_seed(self.tf.options.seed, self.next_episode)
        self.next_episode += 1
        return seed

    @property
    def wall_s(self) -> float:
        return self.wall_before_s + time.perf_counter() - self.started_s

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The policy's deterministic actions of raw observations (normalised as in training)."""
        x = self.normalize.normalize_obs(observations) if self.normalize is not None else observations
        return self.model.predict(x, deterministic=True)[0]

    def evaluate(self) -> dict[str, float]:
        episodes = evaluate(self.eval_env, self.act, self.eval_seeds)
        row = _summary(self.steps, self.wall_s, episodes, self.base_episodes)
        self.curve = [r for r in self.curve if r["steps"] < self.steps] + [row]
        self.last_episodes = episodes
        return row

    def save(self) -> None:
        import torch

        tmp, current, old = self.out / "checkpoint.tmp", self.out / "checkpoint", self.out / "checkpoint.old"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        self.model.save(tmp / "model.zip")
        if self.tf.options.algorithm == "sac":
            self.model.save_replay_buffer(tmp / "replay_buffer.pkl")
        if self.normalize is not None:
            n = self.normalize
            np.savez(tmp / "normalize.npz", obs_mean=n.obs_rms.mean, obs_var=n.obs_rms.var, obs_count=n.obs_rms.count,
                     ret_mean=n.ret_rms.mean, ret_var=n.ret_rms.var, ret_count=n.ret_rms.count, returns=n.returns)
        # stable-baselines3 draws PPO's minibatches from NumPy's global generator: its state is kept too.
        _, key, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002  # that global generator
        np.savez(tmp / "rng.npz", torch=torch.get_rng_state().numpy(), numpy_key=key, numpy_pos=pos,
                 numpy_has_gauss=has_gauss, numpy_cached=cached)
        write_curve(self.out / "learning_curve.csv", self.curve)
        (tmp / "state.json").write_text(json.dumps({
            "steps": self.steps, "next_episode": self.next_episode, "wall_s": self.wall_s,
            "sessions": self.sessions, "train_file_sha256": self.tf.sha256}, indent=2) + "\n")
        shutil.rmtree(old, ignore_errors=True)
        if current.exists():
            current.rename(old)
        tmp.rename(current)
        shutil.rmtree(old, ignore_errors=True)

    def _restore(self, checkpoint: Path) -> None:
        import torch

        if self.tf.options.algorithm == "sac":
            self.model.load_replay_buffer(checkpoint / "replay_buffer.pkl")
        if self.normalize is not None:
            with np.load(checkpoint / "normalize.npz") as saved:
                n = self.normalize
                n.obs_rms.mean, n.obs_rms.var, n.obs_rms.count = saved["obs_mean"], saved["obs_var"], saved["obs_count"]
                n.ret_rms.mean, n.ret_rms.var, n.ret_rms.count = saved["ret_mean"], saved["ret_var"], saved["ret_count"]
                n.returns = saved["returns"]
        with np.load(checkpoint / "rng.npz") as rng:
            torch.set_rng_state(torch.from_numpy(rng["torch"]))
            numpy_state = ("MT19937", rng["numpy_key"], int(rng["numpy_pos"]), int(rng["numpy_has_gauss"]),
                           float(rng["numpy_cached"]))
            np.random.set_state(numpy_state)  # noqa: NPY002  # the global generator `save` kept


def _progress_callback(bar: Any) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        """Steps, the last episodes' mean return and rms error after settle on the bar."""

        def __init__(self) -> None:
            super().__init__()
            self.returns: deque[float] = deque(maxlen=20)
            self.errors: deque[float] = deque(maxlen=20)

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", ()):
                if "episode" in info:
                    self.returns.append(info["episode"]["r"])
                    self.errors.append(_settled_rms_m(info["metrics"]))
            bar.update(self.model.num_timesteps - bar.n)
            if self.returns and self.n_calls % 50 == 0:
                bar.set_postfix_str(f"return {np.mean(self.returns):.1f}, rms after settle "
                                    f"{1000.0 * _geometric_mean(self.errors):.2f} mm", refresh=False)
            return True

    return Progress()


def train(train_file: str | Path, out: str | Path, *, resume: bool = False, progress: bool = True) -> TrainResult:
    """Train the residual policy of `train_file` into `out` (module docstring).

    Parameters
    ----------
    train_file : str or pathlib.Path
        The train file (`slungload.training.train_file`).
    out : str or pathlib.Path
        The output folder.
    resume : bool
        Continue from the folder's last checkpoint (the same train file only): at most one
        checkpoint interval of training is lost.
    progress : bool
        Show the progress bar (steps, steps/s, ETA, the last episodes' return and error).

    Returns
    -------
    TrainResult

    Raises
    ------
    ValueError
        One line: a bad train file (`slungload.errors.ConfigError`), an unknown
        hyperparameter, a folder that already holds a training (without `resume`) or one
        made by another train file (with it), or the extra ``rl`` not installed.
    """
    from tqdm import tqdm

    from slungload.studies.results_store import package_versions
    from slungload.training.export import export_policy
    from slungload.training.sb3 import algorithm_keywords, require_library

    tf, out = load_train_file(train_file), Path(out)
    _check_folder(tf, out, resume)
    require_library()
    keywords = algorithm_keywords(tf.options.algorithm, tf.hyperparameters, f"{tf.path.name}:")
    out.mkdir(parents=True, exist_ok=True)
    session = _Session(tf, out, resume, keywords)
    (out / "train.toml").write_text(tf.text)
    o = tf.options
    if not session.curve:
        session.evaluate()
    with tqdm(total=o.total_steps, initial=session.steps, unit="step", disable=not progress,
              dynamic_ncols=True) as bar:
        callback = _progress_callback(bar)
        next_eval = (session.steps // o.eval_every_steps + 1) * o.eval_every_steps
        next_checkpoint = (session.steps // o.checkpoint_every_steps + 1) * o.checkpoint_every_steps
        while session.steps < o.total_steps:
            target = min(next_eval, next_checkpoint, o.total_steps)
            session.model.learn(target - session.steps, reset_num_timesteps=False, callback=callback)
            session.steps = int(session.model.num_timesteps)
            if session.steps >= next_eval or session.steps >= o.total_steps:
                session.evaluate()
                next_eval = (session.steps // o.eval_every_steps + 1) * o.eval_every_steps
            if session.steps >= next_checkpoint or session.steps >= o.total_steps:
                session.save()
                next_checkpoint = (session.steps // o.checkpoint_every_steps + 1) * o.checkpoint_every_steps
    if session.curve[-1]["steps"] != session.steps:
        session.evaluate()
    write_curve(out / "learning_curve.csv", session.curve)
    base_rms = _geometric_mean([_settled_rms_m(e) for e in session.base_episodes])
    write_curve_figure(out / "learning_curve.png", session.curve, base_rms,
                       f"{o.algorithm.upper()} residual on {tf.base}, {o.scenario} (seed {o.seed})")
    policy = export_policy(session.model, out / "policy.npz", session.names, session.normalize)
    final = session.curve[-1]
    episodes = session.last_episodes
    manifest = {
        "train_file": str(tf.path), "train_file_sha256": tf.sha256, "train_file_text": tf.text,
        "algorithm": o.algorithm, "steps": session.steps, "total_steps": o.total_steps, "num_envs": o.num_envs,
        "seed": o.seed, "torch_threads": o.torch_threads, "sessions": session.sessions,
        "training_episode_seeds": {"first": SEED_OFFSET * o.seed,
                                   "last": SEED_OFFSET * o.seed + session.next_episode - 1,
                                   "episodes": session.next_episode},
        "evaluation_seeds": session.eval_seeds, "judging_seeds": list(JUDGING_SEEDS),
        "observation_names": list(session.names), "controller": tf.controller_table,
        "packages": package_versions(_PACKAGES), "wall_s": session.wall_s,
        "final_evaluation": {**final, "episodes": [
            {k: e[k] for k in ("seed", "return", "rms_error_after_settle_m", "diverged")} for e in episodes]},
        "base_evaluation": {"rms_error_after_settle_m": base_rms, "episodes": [
            {k: e[k] for k in ("seed", "return", "rms_error_after_settle_m", "diverged")}
            for e in session.base_episodes]},
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return TrainResult(out=out, steps=session.steps, wall_s=session.wall_s, final=final, policy=policy)
