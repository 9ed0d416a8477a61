"""Training a residual policy with a deep-learning library of today (the optional extra
``rl``: stable-baselines3 and torch), by one command, ``slungload train TRAIN_FILE --out
DIR`` (docs/conventions.md, "Training a residual policy").

`slungload.training.train_file` reads the train file with the core dependencies only;
`slungload.training.run` trains, checkpoints, evaluates and exports, importing the library
only when a training starts. The exported ``policy.npz`` flies as ``kind = "policy"`` with
``weights = "policy.npz"`` without it.
"""

from slungload.training.run import TrainResult, train
from slungload.training.train_file import TrainFile, TrainOptions, load_train_file

__all__ = ["TrainFile", "TrainOptions", "TrainResult", "load_train_file", "train"]
