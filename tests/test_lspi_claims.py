"""The paper's line claims, as `slungload reproduce` measures them (20 Hz, seeds 0, 1, 2;
the frozen policy's max error over seeds 0-19, since which trials hold it depends on the draw).

The shipped paper_line tracker augments a PD base without reference feedforward (the
paper's premise, `slungload.studies.reproduce`); the tracker's default base feeds the
reference acceleration forward. Both are specified here as measured.
"""

import pytest

from slungload.studies.reproduce import (
    FEEDFORWARD_BASE,
    LEARNING_EPISODES,
    PAPER_SEEDS,
    learning_comparison,
    line_trials,
)


@pytest.fixture(scope="module")
def learned_then_frozen():
    """paper_line's tracker after LEARNING_EPISODES learning episodes, frozen, against its base."""
    return learning_comparison(PAPER_SEEDS, learn_episodes=LEARNING_EPISODES)


def _best_improvement(comparison):
    return max(comparison["rms_error_after_settle_m"]["improvement"], comparison["rms_swing_deg"]["improvement"])


DRAWS = tuple(range(20))


@pytest.mark.slow
def test_max_error_after_15_s_is_within_5_cm_in_some_but_not_all_of_20_trials_of_the_learned_policy():
    # The learning loop amplifies round-off (tests/test_lspi_compiled.py), so which trials
    # hold depends on the machine's BLAS kernels as well as on the seeds. Seeds 0-2 held it
    # on an Intel Xeon (29.6-33.3 mm), 2 of 3 on an AMD EPYC (66.6, 34.3, 34.8 mm). Over
    # seeds 0-19 on the AMD EPYC: 16 of 20 (worst 78.8 mm); made to load OpenBLAS's
    # Sandybridge or Nehalem kernels, 11 and 14 of 20. The base alone holds it (43.2 mm).
    comparison = learning_comparison(DRAWS, learn_episodes=LEARNING_EPISODES)
    assert not comparison["diverged"]
    assert all(m <= 0.05 for m in comparison["max_error_after_settle_m"]["pd"])
    within = sum(m <= 0.05 for m in comparison["max_error_after_settle_m"]["lspi"])
    assert 0 < within < len(DRAWS)


def test_learned_correction_improves_rms_error_or_rms_swing_by_20_percent_over_its_pd_base(learned_then_frozen):
    # Measured on seeds 0-2 (rms error): 36 % on an Intel Xeon, 27 % on an AMD EPYC (32 % and
    # 28 % there with OpenBLAS's Sandybridge and Nehalem kernels). They are lucky seeds: over
    # seeds 0-19 it is 20.5 % on the AMD EPYC (15.0 % and 21.2 % with those kernels).
    assert _best_improvement(learned_then_frozen) >= 0.20


def test_max_error_after_15_s_is_within_5_cm_in_three_online_trials_with_the_feedforward_base():
    for result in line_trials(PAPER_SEEDS, "lspi", options=FEEDFORWARD_BASE):
        assert not result.metrics["diverged"]
        assert result.metrics["max_error_after_settle_m"] <= 0.05


@pytest.mark.xfail(strict=True, reason="measured: online LSPI is worse than its PD base with reference feedforward "
                                       "(rms error 10.9 mm vs 6.2 mm): the base leaves too little to correct")
def test_online_correction_improves_by_20_percent_over_the_pd_base_with_feedforward():
    assert _best_improvement(learning_comparison(PAPER_SEEDS, options=FEEDFORWARD_BASE)) >= 0.20


@pytest.mark.xfail(strict=True, reason="measured: learning online in one 40 s episode from scratch the correction "
                                       "gains 2 % in rms error after 15 s on the base without feedforward on an "
                                       "Intel Xeon, loses 6 % on an AMD EPYC")
def test_online_correction_from_scratch_improves_by_20_percent_over_the_pd_base_without_feedforward():
    assert _best_improvement(learning_comparison(PAPER_SEEDS)) >= 0.20
