"""How well the resolver's probabilities are calibrated: Brier score, ECE, log loss, reliability.

The probabilities are those of :func:`deixis.resolve.decide.probabilities_batch`: one per candidate and
one for "none of these", summing to 1 per trial. The truth is always one of the candidates (the
evaluation's datasets label every trial), so "none" is a hypothesis that is never true.

- :func:`brier_score`: the multi-class Brier score over the candidates and "none", averaged over trials
  (0 is perfect, 2 the worst).
- :func:`expected_calibration_error`: of the top candidate's probability (its "confidence") against
  whether it is the true one, over ``bins`` equal-width bins, weighted by their counts.
- :func:`log_loss`: the mean negative log probability of the true candidate (clipped at 1e-12).
- :func:`reliability`: every hypothesis of every trial (the candidates and "none"), binned by its
  probability: the mean probability, how often it was the truth, and how many fell in each bin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError

__all__ = ["Reliability", "brier_score", "expected_calibration_error", "log_loss", "reliability"]


def _check(
    probabilities: ArrayLike, p_none: ArrayLike, truth: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    probs = np.asarray(probabilities, dtype=np.float64)
    none = np.asarray(p_none, dtype=np.float64)
    y = np.asarray(truth, dtype=np.int64)
    if probs.ndim != 2 or none.shape != (probs.shape[0],) or y.shape != (probs.shape[0],):
        raise InputError(
            f"expected probabilities (n, m), p_none (n,) and truth (n,), got {probs.shape}, {none.shape}, "
            f"{y.shape}"
        )
    if np.any((y < 0) | (y >= probs.shape[1])):
        raise InputError(f"true indices must be in 0..{probs.shape[1] - 1}")
    return probs, none, y


def brier_score(probabilities: ArrayLike, p_none: ArrayLike, truth: ArrayLike) -> float:
    """Mean over trials of the squared distance between the probabilities and the one-hot truth."""
    probs, none, y = _check(probabilities, p_none, truth)
    onehot = np.zeros_like(probs)
    onehot[np.arange(probs.shape[0]), y] = 1.0
    return float(np.mean(np.sum((probs - onehot) ** 2, axis=1) + none**2))


def log_loss(probabilities: ArrayLike, p_none: ArrayLike, truth: ArrayLike) -> float:
    """Mean negative log probability of the true candidate."""
    probs, _, y = _check(probabilities, p_none, truth)
    p_true = probs[np.arange(probs.shape[0]), y]
    return float(-np.mean(np.log(np.clip(p_true, 1e-12, 1.0))))


def expected_calibration_error(confidence: ArrayLike, correct: ArrayLike, bins: int = 10) -> float:
    """ECE of ``confidence`` (n,) in [0, 1] against ``correct`` (n,), ``bins`` equal-width bins."""
    conf = np.asarray(confidence, dtype=np.float64)
    hit = np.asarray(correct, dtype=bool)
    edges = np.linspace(0.0, 1.0, bins + 1)
    idx = np.clip(np.digitize(conf, edges[1:-1]), 0, bins - 1)
    total = 0.0
    for b in range(bins):
        sel = idx == b
        if np.any(sel):
            total += abs(float(hit[sel].mean()) - float(conf[sel].mean())) * sel.sum()
    return total / max(len(conf), 1)


@dataclass(frozen=True)
class Reliability:
    """A reliability diagram's data, bin by bin, and the "none" hypothesis alone.

    Per bin (``edges`` has ``n_bins + 1`` values): the mean probability (``predicted``), the share that was
    the truth (``observed``; NaN for an empty bin) and the count; for "none": ``none_predicted``,
    ``none_count``.
    """

    edges: NDArray[np.float64]
    predicted: NDArray[np.float64]
    observed: NDArray[np.float64]
    count: NDArray[np.int64]
    none_predicted: NDArray[np.float64]
    none_count: NDArray[np.int64]


def reliability(probabilities: ArrayLike, p_none: ArrayLike, truth: ArrayLike, bins: int = 10) -> Reliability:
    """Bin every hypothesis (each candidate, and "none") of every trial by its probability."""
    probs, none, y = _check(probabilities, p_none, truth)
    outcome = np.zeros_like(probs)
    outcome[np.arange(probs.shape[0]), y] = 1.0
    p = np.concatenate([probs.ravel(), none])
    hit = np.concatenate([outcome.ravel(), np.zeros_like(none)])
    edges = np.linspace(0.0, 1.0, bins + 1)

    def binned(values: NDArray[np.float64]) -> NDArray[np.int64]:
        out: NDArray[np.int64] = np.clip(np.digitize(values, edges[1:-1]), 0, bins - 1).astype(np.int64)
        return out

    idx = binned(p)
    count = np.bincount(idx, minlength=bins).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        predicted = np.bincount(idx, weights=p, minlength=bins) / count
        observed = np.bincount(idx, weights=hit, minlength=bins) / count
    none_idx = binned(none)
    none_count = np.bincount(none_idx, minlength=bins).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        none_predicted = np.bincount(none_idx, weights=none, minlength=bins) / none_count
    return Reliability(edges, predicted, observed, count, none_predicted, none_count)
