"""Calibration metrics against hand-computed values."""

import numpy as np
import pytest

from deixis.analysis.calibration import brier_score, expected_calibration_error, log_loss, reliability
from deixis.errors import InputError

# Two trials, two candidates and "none": trial 0 sure and right, trial 1 split and wrong.
PROBS = np.array([[1.0, 0.0], [0.25, 0.25]])
P_NONE = np.array([0.0, 0.5])
TRUTH = np.array([0, 1])


def test_brier_and_log_loss_hand_computed():
    # Trial 1: (0.25 - 0)^2 + (0.25 - 1)^2 + 0.5^2 = 0.875; the mean with trial 0's 0.
    assert brier_score(PROBS, P_NONE, TRUTH) == pytest.approx(0.4375)
    assert log_loss(PROBS, P_NONE, TRUTH) == pytest.approx(-np.log(0.25) / 2)


def test_ece_hand_computed():
    # Bin [0.9, 1.0]: confidence 0.95, 1 of 2 right -> |0.5 - 0.95| = 0.45; bin [0.2, 0.3): 0.25 vs 0.
    conf = np.array([0.95, 0.95, 0.25, 0.25])
    correct = np.array([True, False, False, False])
    assert expected_calibration_error(conf, correct) == pytest.approx((0.45 * 2 + 0.25 * 2) / 4)
    assert expected_calibration_error(np.array([1.0, 0.0]), np.array([True, False])) == 0.0


def test_reliability_counts_every_hypothesis_and_none():
    rel = reliability(PROBS, P_NONE, TRUTH, bins=4)
    assert rel.count.sum() == 6  # 2 trials x (2 candidates + none)
    # Bin [0, 0.25): the 0.0 probabilities (trial 0's second candidate and its none): never the truth.
    assert rel.count[0] == 2 and rel.observed[0] == 0.0
    # Bin [0.25, 0.5): the two 0.25s, one of which was the truth.
    assert rel.count[1] == 2 and rel.observed[1] == 0.5 and rel.predicted[1] == 0.25
    assert rel.count[3] == 1 and rel.observed[3] == 1.0
    assert rel.none_count.tolist() == [1, 0, 1, 0] and np.isnan(rel.none_predicted[1])


def test_shapes_are_checked():
    with pytest.raises(InputError, match="expected probabilities"):
        brier_score(PROBS, P_NONE[:1], TRUTH)
    with pytest.raises(InputError, match="true indices"):
        log_loss(PROBS, P_NONE, np.array([0, 2]))
