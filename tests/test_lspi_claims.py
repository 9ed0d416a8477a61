"""The paper's line claims, as `slungload reproduce` measures them (20 Hz, seeds 0, 1, 2).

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


def test_max_error_after_15_s_is_within_5_cm_in_three_trials_of_the_learned_policy_on_the_paper_line(
        learned_then_frozen):
    assert not learned_then_frozen["diverged"]
    assert all(m <= 0.05 for m in learned_then_frozen["max_error_after_settle_m"]["lspi"])


def test_learned_correction_improves_rms_error_or_rms_swing_by_20_percent_over_its_pd_base(learned_then_frozen):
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
                                       "gains 2 % in rms error after 15 s on the base without feedforward")
def test_online_correction_from_scratch_improves_by_20_percent_over_the_pd_base_without_feedforward():
    assert _best_improvement(learning_comparison(PAPER_SEEDS)) >= 0.20
