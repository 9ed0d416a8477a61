"""`slungload reproduce --out DIR`: the simulation results of Palunko, Faust, Cruz, Tapia
and Fierro, "A reinforcement learning approach towards autonomous suspended load
manipulation using aerial robots" (ICRA 2013), with the online-LSPI tracker, as figures
and a table of claims (``DIR/claims.md``), each judged on the learner and on its base
with learning off.

Modules, one job each: `protocol` (seeds, scenarios, noise, the base with learning off),
`experiments` (the flights, serial or in processes, with progress; step timing),
`statistics` (Student-t intervals, paired comparisons), `claims` (criteria and
verdicts), `figures`, `claims_table` (``claims.md``) and `pipeline` (`reproduce`).

Items: the paper's line flown back and forth (Fig. 4), its trials reaching a few cm of
error after 15 s (Fig. 5), noise and a cable change at t = 20 s (Fig. 6), a Lissajous
curve learned in simulation and replayed on a "real" plant (Fig. 7), and its 10,000
steps in 0.562 s (56 us a step, a mean). The tracker options are read from the shipped
``paper_*.toml`` scenarios, tuned by the catalog study ``lspi-tuning``.
"""

from slungload.studies.reproduce.claims import (
    DOES_NOT_HOLD,
    HOLDS_AND_SO_DOES_THE_BASE,
    HOLDS_BECAUSE_OF_LEARNING,
    VERDICTS,
    Claim,
    improvement_claim,
    verdict,
    within_claim,
)
from slungload.studies.reproduce.experiments import (
    Trial,
    TrialResult,
    TrialRunner,
    comparison_numbers,
    learning_comparison,
    line_trials,
    run_trial,
    step_timing,
)
from slungload.studies.reproduce.pipeline import ReproduceOptions, Reproduction, reproduce
from slungload.studies.reproduce.protocol import (
    FEEDFORWARD_BASE,
    HELD_OUT_SCENARIOS,
    JUDGING_SEEDS,
    LEARNING_EPISODES,
    LIGHT_NOISE,
    PAPER_SEEDS,
    PAPER_STEP_US,
    SETTLE_S,
    TUNING_SCENARIOS,
    TUNING_SEEDS,
    base_controller,
    learning_off,
    learning_seeds,
    with_controller,
    with_judging_noise,
)
from slungload.studies.reproduce.statistics import Interval, Paired, paired, t_interval

__all__ = [
    "DOES_NOT_HOLD", "FEEDFORWARD_BASE", "HELD_OUT_SCENARIOS", "HOLDS_AND_SO_DOES_THE_BASE",
    "HOLDS_BECAUSE_OF_LEARNING", "JUDGING_SEEDS", "LEARNING_EPISODES", "LIGHT_NOISE", "PAPER_SEEDS",
    "PAPER_STEP_US", "SETTLE_S", "TUNING_SCENARIOS", "TUNING_SEEDS", "VERDICTS", "Claim", "Interval", "Paired",
    "ReproduceOptions", "Reproduction", "Trial", "TrialResult", "TrialRunner", "base_controller",
    "comparison_numbers", "improvement_claim", "learning_comparison", "learning_off", "learning_seeds",
    "line_trials", "paired", "reproduce", "run_trial", "step_timing", "t_interval", "verdict",
    "with_controller", "with_judging_noise", "within_claim",
]
