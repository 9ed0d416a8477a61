"""The paper's line claims, as `slungload reproduce` measures them (20 Hz, seeds 0, 1, 2)."""

import pytest

from slungload.studies.reproduce import PAPER_SEEDS, learning_comparison, line_trials


def test_max_error_after_15_s_is_within_5_cm_in_three_trials_on_the_paper_line():
    for result in line_trials(PAPER_SEEDS, "lspi"):
        assert not result.metrics["diverged"]
        assert result.metrics["max_error_after_settle_m"] <= 0.05


@pytest.mark.xfail(strict=True, reason="measured: online LSPI is worse than its PD base on the paper line "
                                       "(rms error 10.9 mm vs 6.2 mm); see the issue-3 report")
def test_learned_correction_improves_rms_error_or_rms_swing_by_20_percent_over_pd():
    comparison = learning_comparison(PAPER_SEEDS)
    best = max(comparison["rms_error_after_settle_m"]["improvement"], comparison["rms_swing_deg"]["improvement"])
    assert best >= 0.20
