"""A trained multilayer perceptron policy as a ``.npz`` file, and its NumPy forward pass.

A policy trained with a deep-learning library runs in `slungload run`, studies and Dask
workers with NumPy alone: `save_mlp_policy` writes the network's arrays (no pickle,
`numpy.load` with ``allow_pickle=False`` reads them back) and `load_mlp_policy` gives the
callable `kind = "policy"` flies with ``weights = "file.npz"``.

The file holds what a stable-baselines3 ``MlpPolicy`` actor is made of, so an exporter only
copies arrays:

- observation normalisation as ``VecNormalize`` keeps it: ``x = clip((o - mean) /
  sqrt(var + epsilon), -clip, clip)`` (no normalisation when the file has no mean);
- the layers, ``h_{i+1} = f(W_i h_i + b_i)`` with ``W_i`` (out, in) as ``torch.nn.Linear``
  stores it, the activation ``f`` (``tanh`` or ``relu``) after every layer but the last
  (``mlp_extractor.policy_net`` then ``action_net``, or SAC's ``latent_pi`` then ``mu``);
- the action mapping: ``"clip"`` clips the last layer's output to ``[action_low,
  action_high]`` (PPO's deterministic action in ``predict``), ``"tanh"`` squashes it and
  maps ``[-1, 1]`` onto the box (SAC's ``squash_output``);
- the observation layout it was trained on (`slungload.controllers.observation`'s
  ``names``), so that a policy flown on another layout is refused.

Keys: ``format`` (``"slungload-mlp-policy"``), ``version`` (1), ``layers`` (L),
``weight_<i>``, ``bias_<i>`` for i < L, ``activation``, ``output``, ``action_low``,
``action_high``, ``observation_names``, and optionally ``obs_mean``, ``obs_var``,
``obs_epsilon``, ``obs_clip``.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ACTIVATIONS", "FORMAT", "MLPPolicy", "OUTPUTS", "load_mlp_policy", "save_mlp_policy"]

FORMAT = "slungload-mlp-policy"
"""The ``format`` entry of a weights file."""
_VERSION = 1

ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}
"""The hidden layers' activations a file may name."""
OUTPUTS = ("clip", "tanh")
"""How the last layer's output becomes the action (module docstring)."""


class MLPPolicy:
    """``act(observation) -> action`` of a multilayer perceptron (module docstring), float64.

    Parameters
    ----------
    layers : sequence of (weight, bias)
        ``weight`` (out, in), ``bias`` (out,), finite; each layer's ``in`` is the previous
        one's ``out``.
    activation : str
        One of `ACTIVATIONS`, after every layer but the last.
    observation_names : sequence of str
        The layout of the observation the first layer takes (its ``in``).
    action_low, action_high : array_like
        The action box (per entry; the last layer's ``out`` entries).
    output : str
        One of `OUTPUTS`.
    obs_mean, obs_var : array_like, optional
        Observation normalisation (both or neither), ``var >= 0``.
    obs_epsilon : float
        Added to ``var`` under the square root, >= 0.
    obs_clip : float, optional
        Bound of the normalised observation, > 0; None: unbounded.

    Raises
    ------
    ValueError
        One line naming the array or value that is wrong.
    """

    def __init__(self, layers: Sequence[tuple[np.ndarray, np.ndarray]], *, activation: str,
                 observation_names: Sequence[str], action_low: np.ndarray, action_high: np.ndarray,
                 output: str = "clip", obs_mean: np.ndarray | None = None, obs_var: np.ndarray | None = None,
                 obs_epsilon: float = 1e-8, obs_clip: float | None = 10.0) -> None:
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {', '.join(ACTIVATIONS)}, got {activation!r}")
        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {', '.join(OUTPUTS)}, got {output!r}")
        if not layers:
            raise ValueError("an MLP needs at least one layer, got none")
        self.observation_names = tuple(str(n) for n in observation_names)
        width = len(self.observation_names)
        self.layers: list[tuple[np.ndarray, np.ndarray]] = []
        for i, (weight, bias) in enumerate(layers):
            w, b = _finite(f"weight_{i}", weight), _finite(f"bias_{i}", bias)
            if w.ndim != 2 or w.shape[1] != width:
                feeds = "the observation's" if i == 0 else f"layer {i - 1}'s"
                raise ValueError(f"weight_{i} has shape {w.shape}, expected (out, {width}) for {feeds} {width} entries")
            if b.shape != (w.shape[0],):
                raise ValueError(f"bias_{i} has shape {b.shape}, expected ({w.shape[0]},) for weight_{i}")
            self.layers.append((w, b))
            width = w.shape[0]
        self.activation, self.output = activation, output
        self._f = ACTIVATIONS[activation]
        self.action_low = _finite("action_low", action_low)
        self.action_high = _finite("action_high", action_high)
        for name, bound in (("action_low", self.action_low), ("action_high", self.action_high)):
            if bound.shape != (width,):
                raise ValueError(f"{name} has shape {bound.shape}, expected ({width},) for the last layer's outputs")
        if not np.all(self.action_low < self.action_high):
            raise ValueError(f"action_low must lie below action_high, got {self.action_low.tolist()} and "
                             f"{self.action_high.tolist()}")
        if (obs_mean is None) != (obs_var is None):
            raise ValueError("obs_mean and obs_var come together (observation normalisation), got one of them")
        n = len(self.observation_names)
        self.obs_mean = self.obs_var = None
        if obs_mean is not None:
            self.obs_mean, self.obs_var = _finite("obs_mean", obs_mean), _finite("obs_var", obs_var)
            for name, value in (("obs_mean", self.obs_mean), ("obs_var", self.obs_var)):
                if value.shape != (n,):
                    raise ValueError(f"{name} has shape {value.shape}, expected ({n},) for the observation")
            if np.any(self.obs_var < 0):
                raise ValueError(f"obs_var must be >= 0, got {float(self.obs_var.min())!r} at entry "
                                 f"{int(self.obs_var.argmin())}")
        if not (np.isfinite(obs_epsilon) and obs_epsilon >= 0):
            raise ValueError(f"obs_epsilon must be a finite number >= 0, got {obs_epsilon!r}")
        if obs_clip is not None and not (np.isfinite(obs_clip) and obs_clip > 0):
            raise ValueError(f"obs_clip must be a finite positive number, got {obs_clip!r}")
        self.obs_epsilon, self.obs_clip = float(obs_epsilon), None if obs_clip is None else float(obs_clip)
        self._scale = None if self.obs_var is None else np.sqrt(self.obs_var + self.obs_epsilon)
        if self._scale is not None and np.any(self._scale == 0):
            raise ValueError("obs_var + obs_epsilon must be positive (it divides the observation), got 0 at entry "
                             f"{int(np.argmin(self._scale))}")

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The action of `observation` (module docstring).

        Parameters
        ----------
        observation : numpy.ndarray
            ``(len(observation_names),)``, the layout of `observation_names`.

        Returns
        -------
        numpy.ndarray
            The action, within ``[action_low, action_high]``.
        """
        h = np.asarray(observation, dtype=float)
        if self.obs_mean is not None:
            h = (h - self.obs_mean) / self._scale
            if self.obs_clip is not None:
                h = np.clip(h, -self.obs_clip, self.obs_clip)
        last = len(self.layers) - 1
        for i, (w, b) in enumerate(self.layers):
            h = w @ h + b
            if i < last:
                h = self._f(h)
        if self.output == "tanh":
            return self.action_low + 0.5 * (np.tanh(h) + 1.0) * (self.action_high - self.action_low)
        return np.clip(h, self.action_low, self.action_high)


def _finite(name: str, value: object) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
    if not np.all(np.isfinite(a)):
        where = np.argwhere(~np.isfinite(a))[0].tolist()
        raise ValueError(f"{name} holds a non-finite value {float(a[tuple(where)])!r} at index {where}")
    return a


def save_mlp_policy(path: str | Path, layers: Sequence[tuple[np.ndarray, np.ndarray]], *, activation: str,
                    observation_names: Sequence[str], action_low: np.ndarray, action_high: np.ndarray,
                    output: str = "clip", obs_mean: np.ndarray | None = None, obs_var: np.ndarray | None = None,
                    obs_epsilon: float = 1e-8, obs_clip: float | None = 10.0) -> Path:
    """Write a policy's weights file (module docstring), checked as `MLPPolicy` checks it.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.npz`` file to write.
    layers, activation, observation_names, action_low, action_high, output, obs_mean, obs_var, obs_epsilon, obs_clip
        As `MLPPolicy` takes them.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        As `MLPPolicy` does, before anything is written.
    """
    policy = MLPPolicy(layers, activation=activation, observation_names=observation_names, action_low=action_low,
                       action_high=action_high, output=output, obs_mean=obs_mean, obs_var=obs_var,
                       obs_epsilon=obs_epsilon, obs_clip=obs_clip)
    arrays: dict[str, Any] = {
        "format": np.array(FORMAT), "version": np.array(_VERSION), "layers": np.array(len(policy.layers)),
        "activation": np.array(activation), "output": np.array(output), "action_low": policy.action_low,
        "action_high": policy.action_high, "observation_names": np.array(policy.observation_names, dtype=str)}
    for i, (w, b) in enumerate(policy.layers):
        arrays[f"weight_{i}"], arrays[f"bias_{i}"] = w, b
    if policy.obs_mean is not None and policy.obs_var is not None:
        arrays.update(obs_mean=policy.obs_mean, obs_var=policy.obs_var, obs_epsilon=np.array(policy.obs_epsilon))
        if policy.obs_clip is not None:
            arrays["obs_clip"] = np.array(policy.obs_clip)
    path = Path(path)
    with path.open("wb") as f:
        np.savez(f, **arrays)
    return path


def load_mlp_policy(path: str | Path) -> MLPPolicy:
    """The policy a weights file holds.

    Parameters
    ----------
    path : str or pathlib.Path
        A file `save_mlp_policy` wrote.

    Returns
    -------
    MLPPolicy

    Raises
    ------
    ValueError
        One line naming the file and what is wrong: no such file, not a ``.npz`` of plain
        arrays, another format or version, a missing entry, or what `MLPPolicy` refuses
        (a shape that does not chain, a non-finite weight, an unknown activation).
    """
    where = f"weights file {str(path)!r}"
    if not Path(path).is_file():
        raise ValueError(f"{where}: no such file")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{where} is not a .npz archive (not a zip file)")
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{where} is not a .npz of plain arrays: {type(exc).__name__}: {exc}") from None
    try:
        with data:
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{where} is not a .npz of plain arrays: {type(exc).__name__}: {exc}") from None
    if "format" not in arrays or arrays["format"].shape != () or str(arrays["format"]) != FORMAT:
        found = arrays["format"].tolist() if "format" in arrays else "missing"
        raise ValueError(f"{where} is not a {FORMAT} file (its format entry is {found!r})")

    def entry(key: str) -> np.ndarray:
        if key not in arrays:
            raise ValueError(f"{where} has no entry {key!r}")
        return arrays[key]

    def integer(key: str) -> int:
        value = entry(key)
        if value.shape != () or value.dtype.kind not in "iu":
            raise ValueError(f"{where}: {key} must be one integer, got {value.tolist()!r}")
        return int(value)

    def text(key: str) -> str:
        value = entry(key)
        if value.shape != () or value.dtype.kind != "U":
            raise ValueError(f"{where}: {key} must be one string, got {value.tolist()!r}")
        return str(value)

    version = integer("version")
    if version != _VERSION:
        raise ValueError(f"{where} is of version {version}; this slungload reads version {_VERSION}")
    names = entry("observation_names")
    if names.ndim != 1 or names.dtype.kind != "U":
        raise ValueError(f"{where}: observation_names must be a list of strings, got {names.tolist()!r}")
    layers = [(entry(f"weight_{i}"), entry(f"bias_{i}")) for i in range(integer("layers"))]
    try:
        scalar = {key: float(arrays[key]) for key in ("obs_epsilon", "obs_clip") if key in arrays}
        return MLPPolicy(layers, activation=text("activation"), observation_names=names.tolist(),
                         action_low=entry("action_low"), action_high=entry("action_high"), output=text("output"),
                         obs_mean=arrays.get("obs_mean"), obs_var=arrays.get("obs_var"),
                         obs_epsilon=scalar.get("obs_epsilon", 1e-8),
                         obs_clip=scalar.get("obs_clip") if "obs_mean" in arrays else None)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from None
