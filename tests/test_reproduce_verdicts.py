"""The verdict of each claims.md row, on synthetic numbers: holds because of learning only
where the base alone fails; holds, and so does the base; or does not hold."""

import pytest

from slungload.studies.reproduce import (
    DOES_NOT_HOLD,
    HOLDS_AND_SO_DOES_THE_BASE,
    HOLDS_BECAUSE_OF_LEARNING,
    VERDICTS,
    improvement_claim,
    verdict,
    within_claim,
)
from slungload.studies.reproduce.claims import timing_claim


@pytest.mark.parametrize("learner, base, expected", [
    (True, False, HOLDS_BECAUSE_OF_LEARNING),
    (True, True, HOLDS_AND_SO_DOES_THE_BASE),
    (False, True, DOES_NOT_HOLD),
    (False, False, DOES_NOT_HOLD),
])
def test_verdict_of_learner_and_base_results(learner, base, expected):
    assert verdict(learner, base) == expected


def test_there_are_exactly_three_verdicts():
    assert VERDICTS == (HOLDS_BECAUSE_OF_LEARNING, HOLDS_AND_SO_DOES_THE_BASE, DOES_NOT_HOLD)


def _within(learner, base):
    return within_claim("max error within 5 cm", "a few cm", "synthetic", learner, base, 0.05)


def test_threshold_claim_holds_because_of_learning_when_the_base_exceeds_it_in_one_trial():
    assert _within([0.03, 0.04, 0.045], [0.03, 0.06, 0.04]).verdict == HOLDS_BECAUSE_OF_LEARNING


def test_threshold_claim_holds_and_so_does_the_base_when_both_stay_within_in_every_trial():
    assert _within([0.03, 0.04, 0.045], [0.02, 0.03, 0.04]).verdict == HOLDS_AND_SO_DOES_THE_BASE


def test_threshold_claim_does_not_hold_when_one_learner_trial_exceeds_it():
    claim = _within([0.03, 0.051, 0.04], [0.02, 0.03, 0.04])
    assert claim.verdict == DOES_NOT_HOLD
    assert claim.learner.startswith("2 of 3 within; worst 5.1 cm")


def test_threshold_claim_does_not_hold_when_a_learner_trial_diverged():
    claim = _within([0.03, None, 0.04], [0.02, 0.03, 0.04])
    assert claim.verdict == DOES_NOT_HOLD
    assert "1 diverged" in claim.learner


def test_improvement_claim_holds_because_of_learning_when_every_seed_is_30_percent_better():
    base = [0.030, 0.029, 0.031, 0.030]
    claim = improvement_claim("synthetic", ([0.7 * b for b in base], base), ([1.0] * 4, [1.0] * 4))
    assert claim.verdict == HOLDS_BECAUSE_OF_LEARNING
    assert "30% below the base" in claim.learner


def test_improvement_claim_does_not_hold_at_10_percent():
    base = [0.030, 0.029, 0.031, 0.030]
    claim = improvement_claim("synthetic", ([0.9 * b for b in base], base), ([1.0] * 4, [1.0] * 4))
    assert claim.verdict == DOES_NOT_HOLD


def test_improvement_claim_says_when_the_learner_is_worse_than_its_base():
    base = [0.030, 0.029, 0.031, 0.030]
    claim = improvement_claim("synthetic", ([1.1 * b for b in base], base), ([1.0] * 4, [1.0] * 4))
    assert claim.verdict == DOES_NOT_HOLD and "rms error 33.0" in claim.learner
    assert "10% above the base" in claim.learner


def test_improvement_claim_does_not_hold_when_a_30_percent_mean_gain_is_not_significant():
    # Mean 30 % lower, but one seed much worse: the paired interval straddles zero.
    base = [0.030, 0.030, 0.030]
    claim = improvement_claim("synthetic", ([0.003, 0.005, 0.055], base), ([1.0] * 3, [1.0] * 3))
    assert claim.verdict == DOES_NOT_HOLD


def test_improvement_claim_holds_on_swing_alone():
    claim = improvement_claim("synthetic", ([0.03, 0.03, 0.031], [0.03, 0.031, 0.03]),
                              ([0.5, 0.52, 0.49], [1.0, 1.01, 0.99]))
    assert claim.verdict == HOLDS_BECAUSE_OF_LEARNING


def test_improvement_claim_of_a_diverged_learner_does_not_hold():
    claim = improvement_claim("synthetic", ([0.01, None], [0.03, 0.03]), ([0.5, 0.5], [1.0, 1.0]))
    assert claim.verdict == DOES_NOT_HOLD and claim.learner == "diverged"


def _timing(mean_us, base_mean_us):
    return {"mean_us": mean_us, "median_us": mean_us, "p99_us": mean_us, "base_mean_us": base_mean_us,
            "base_median_us": base_mean_us, "base_p99_us": base_mean_us, "n": 27}


def test_timing_claim_is_judged_on_the_mean_step():
    assert timing_claim("synthetic", _timing(50.0, 10.0), 56.0).verdict == HOLDS_AND_SO_DOES_THE_BASE
    assert timing_claim("synthetic", _timing(57.0, 10.0), 56.0).verdict == DOES_NOT_HOLD
