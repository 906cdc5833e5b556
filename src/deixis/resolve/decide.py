"""Deciding the intended target (paper Sec. 5): distances -> none / unique / ambiguous.

Rules (``rule=``)
    ``"ratio"`` (default, the paper's Sec. 5): candidates with ``D > d_thresh`` are dropped; none left
    means *none*; one left means *unique*; with two or more, the ratio ``D1 / D2`` of the least and
    second-least distances is compared with ``ratio``: above it the pointing is *ambiguous*.
    ``"threshold"`` (the paper's Sec. 8 reading): ambiguous as soon as two candidates have
    ``D <= d_thresh``.
    ``"probability"``: *unique* when the best candidate's probability is at least ``p_unique``
    (default 0.8: with "none" at ``D = 2`` the best candidate can reach at most 88%),
    *none* when the "none of these" hypothesis is the most probable, else *ambiguous* among the
    candidates whose probability is at least ``p_min``.

Decision on the ratio threshold, which the paper leaves without a value: ``ratio = 0.5`` — the nearest
candidate must be at most half as far (in ``D``) as the runner-up. For Gaussian errors that means the
runner-up's likelihood is at most ``exp(-(D2^2 - D1^2)/2)``, i.e. below 22% of the best one's for
``D1 = 1``: the robot asks when the runner-up is still plausible and not otherwise. ``docs/DECISIONS.md``
shows the sweep behind it.

Models over several rays (``model.dof > 2``): ``d_thresh`` and ``none_distance`` keep their 2-D
meaning — the share of true targets inside (86.5% for 2) — and are converted to the distance with the
same coverage in ``dof`` dimensions (:func:`deixis.model.metric.chi_threshold`).

One implementation: :func:`decide_batch` applies the rule to many trials at once (the evaluation's
case); :func:`decide` and :func:`resolve` are its batch of one.

Probabilities: each candidate's likelihood is ``exp(-D^2 / 2)`` (a Gaussian in the corrected angles;
its normalising constant is shared by all candidates of one model), and an explicit "none of these"
hypothesis has the likelihood of a candidate lying exactly at ``none_distance`` (default ``d_thresh``).
Probabilities are the likelihoods normalised over the candidates plus "none".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from deixis.errors import GeometryError, InputError
from deixis.geometry.rays import Ray
from deixis.model.base import PointingModel
from deixis.model.metric import chi_threshold
from deixis.resolve.candidates import Candidates
from deixis.skeleton.pose import Pose

__all__ = [
    "DECISIONS",
    "RULES",
    "CandidateScore",
    "Decision",
    "Decisions",
    "Resolution",
    "ResolverConfig",
    "decide",
    "decide_batch",
    "probabilities",
    "probabilities_batch",
    "resolve",
]

Decision = Literal["none", "unique", "ambiguous"]
#: The decisions, in the order of their codes in :class:`Decisions` (0, 1, 2).
DECISIONS: tuple[Decision, ...] = ("none", "unique", "ambiguous")
Rule = Literal["ratio", "threshold", "probability"]
RULES: tuple[Rule, ...] = ("ratio", "threshold", "probability")


@dataclass(frozen=True)
class ResolverConfig:
    """How distances become a decision; see the module docstring."""

    d_thresh: float = 2.0
    rule: Rule = "ratio"
    ratio: float = 0.5
    correction: bool = True
    none_distance: float | None = None
    p_unique: float = 0.8
    p_min: float = 0.1

    def __post_init__(self) -> None:
        if not (np.isfinite(self.d_thresh) and self.d_thresh > 0):
            raise InputError(f"d_thresh must be a positive number, got {self.d_thresh}")
        if self.rule not in RULES:
            raise InputError(f"unknown rule {self.rule!r}; expected one of {', '.join(RULES)}")
        if not 0 < self.ratio <= 1:
            raise InputError(f"ratio must be in (0, 1], got {self.ratio}")
        if not (0 < self.p_min <= self.p_unique <= 1):
            raise InputError(f"need 0 < p_min <= p_unique <= 1, got {self.p_min}, {self.p_unique}")

    @property
    def none_d(self) -> float:
        """The distance of the "none" hypothesis: ``none_distance``, else ``d_thresh``."""
        return self.d_thresh if self.none_distance is None else float(self.none_distance)


@dataclass(frozen=True)
class CandidateScore:
    """One candidate's score: ``distance`` D, ``probability``, and the closest point of the object."""

    id: str
    distance: float
    probability: float
    label: str | None = None
    position: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Resolution:
    """The answer for one pointing gesture. ``to_dict`` gives the ``--json`` form."""

    decision: Decision
    target: str | None
    candidates: tuple[CandidateScore, ...]
    probability_none: float
    question: str | None = None
    ray: Ray | None = None
    arm: str | None = None
    config: ResolverConfig = field(default_factory=ResolverConfig)

    @property
    def ambiguous_ids(self) -> tuple[str, ...]:
        """The candidates the robot should ask about (empty unless ambiguous)."""
        if self.decision != "ambiguous":
            return ()
        cfg = self.config
        if cfg.rule == "probability":
            return tuple(c.id for c in self.candidates if c.probability >= cfg.p_min)
        return tuple(c.id for c in self.candidates if c.distance <= cfg.d_thresh)

    def to_dict(self) -> dict[str, Any]:
        """The ``--json`` form: decision, candidates (non-finite distances as null), question, ray, config."""

        def num(x: float) -> float | None:
            return None if not np.isfinite(x) else round(float(x), 6)

        return {
            "decision": self.decision,
            "target": self.target,
            "candidates": [
                {
                    "id": c.id,
                    "label": c.label,
                    "distance": num(c.distance),
                    "probability": round(c.probability, 6),
                    "position": list(c.position) if c.position is not None else None,
                }
                for c in self.candidates
            ],
            "probability_none": round(self.probability_none, 6),
            "question": self.question,
            "ambiguous": list(self.ambiguous_ids),
            "arm": self.arm,
            "ray": self.ray.to_dict() if self.ray is not None else None,
            "config": asdict(self.config),
        }


class Decisions(NamedTuple):
    """The decision rule applied to many trials at once (:func:`decide_batch`)."""

    #: ``(n_trials,)``: 0 = none, 1 = unique, 2 = ambiguous (the index into :data:`DECISIONS`).
    decision: NDArray[np.int8]
    #: ``(n_trials,)``: the nearest candidate, -1 when every candidate is behind the hand.
    best: NDArray[np.int64]
    #: ``(n_trials, n_candidates)``: the candidates' probabilities.
    probabilities: NDArray[np.float64]
    #: ``(n_trials,)``: the probability of "none of these".
    p_none: NDArray[np.float64]
    #: ``(n_trials, n_candidates)``: the candidates an ambiguous decision asks about (False elsewhere).
    ambiguous: NDArray[np.bool_]


def probabilities_batch(
    distances: NDArray[np.float64], none_distance: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normalised likelihoods ``exp(-D^2/2)`` of the candidates ``(n, m)`` and of "none" ``(n,)``."""
    d = np.asarray(distances, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        logl = -0.5 * (d * d)  # D beyond 1e154 overflows to -inf, as unlikely as it is
    logl[~np.isfinite(d)] = -np.inf  # NaN and inf: no likelihood
    log_none = -0.5 * none_distance**2
    top = np.maximum(np.max(logl, axis=1, initial=-np.inf), log_none)
    w = np.exp(logl - top[:, None])
    w_none = np.exp(log_none - top)
    total = w.sum(axis=1) + w_none
    return w / total[:, None], w_none / total


def probabilities(distances: NDArray[np.float64], none_distance: float) -> tuple[NDArray[np.float64], float]:
    """:func:`probabilities_batch` for one trial: candidates ``(m,)`` and "none" (see module docstring)."""
    probs, p_none = probabilities_batch(np.asarray(distances, dtype=np.float64).reshape(1, -1), none_distance)
    return probs[0], float(p_none[0])


def decide_batch(distances: NDArray[np.float64], config: ResolverConfig = ResolverConfig()) -> Decisions:
    """Apply the decision rule (module docstring) to the distances ``(n_trials, n_candidates)``.

    The one implementation of the rule: :func:`decide` is its batch of one.
    """
    d = np.asarray(distances, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] == 0:
        raise InputError(f"expected distances of shape (n_trials, n_candidates), got {d.shape}")
    n, m = d.shape
    probs, p_none = probabilities_batch(d, config.none_d)
    order = np.argsort(d, axis=1, kind="stable")
    rows = np.arange(n)
    first = order[:, 0]
    d1 = d[rows, first]
    best = np.where(np.isfinite(d1), first, -1).astype(np.int64, copy=False)
    d2 = d[rows, order[:, 1]] if m > 1 else np.full(n, np.inf)
    decision = np.zeros(n, dtype=np.int8)
    if config.rule == "probability":
        p_best = np.where(best >= 0, probs[rows, np.maximum(best, 0)], 0.0)
        is_none = (best < 0) | (p_none >= p_best)
        decision[~is_none & (p_best >= config.p_unique)] = 1
        decision[~is_none & (p_best < config.p_unique)] = 2
        amb = (probs >= config.p_min) & (decision == 2)[:, None]
    else:
        inside = d <= config.d_thresh
        count = inside.sum(axis=1)
        decision[count == 1] = 1
        several = count >= 2
        if config.rule == "threshold":
            decision[several] = 2
        else:
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio = np.where(d2 > 0, d1 / np.where(d2 > 0, d2, 1.0), 1.0)
            decision[several & (ratio > config.ratio)] = 2
            decision[several & (ratio <= config.ratio)] = 1
        amb = inside & (decision == 2)[:, None]
    return Decisions(decision, best, probs, p_none, amb)


def decide(
    distances: NDArray[np.float64], config: ResolverConfig = ResolverConfig()
) -> tuple[Decision, int | None, NDArray[np.float64], float]:
    """Apply the decision rule to one trial's per-candidate ``distances`` ``(n_candidates,)``.

    Returns ``(decision, index of the chosen/best candidate or None when the decision is none,
    probabilities, p_none)``.
    """
    d = np.asarray(distances, dtype=np.float64).reshape(1, -1)
    out = decide_batch(d, config)
    decision = DECISIONS[int(out.decision[0])]
    best = None if decision == "none" else int(out.best[0])
    return decision, best, out.probabilities[0], float(out.p_none[0])


def resolve(
    model: PointingModel,
    pose: Pose,
    candidates: Candidates,
    *,
    arm: str | None = None,
    config: ResolverConfig = ResolverConfig(),
    ask: bool = True,
) -> Resolution:
    """Decide which of ``candidates`` ``pose`` points at: none, unique or ambiguous (paper Sec. 5).

    ``arm`` defaults to :meth:`Pose.pointing_arm`. Raises :class:`GeometryError` when every candidate
    is behind the hand (the person points away from all of them; a caller that prefers "none" there
    can catch it).
    """
    from deixis.resolve.question import clarification_question

    arm = arm or pose.pointing_arm()
    dof = model.dof
    if dof != 2:
        # D_thresh is given with its 2-D meaning (the share of true targets it keeps); a model over
        # several rays gets the threshold with the same coverage in its dimension.
        config = replace(
            config,
            d_thresh=chi_threshold(dof, config.d_thresh),
            none_distance=None if config.none_distance is None else chi_threshold(dof, config.none_distance),
        )
    dist, where = candidates.nearest(model, pose, arm=arm, correction=config.correction)
    if not np.any(np.isfinite(dist)):
        raise GeometryError(
            f"every candidate ({len(candidates)}) is behind the pointing hand: the {model.rays[0]} ray "
            f"points away from all of them"
        )
    decision, best, probs, p_none = decide(dist, config)
    # Python lists once, not a numpy scalar per field per candidate.
    d_list, p_list, at = dist.tolist(), probs.tolist(), where.tolist()
    positions = candidates.points[np.maximum(where, 0)].tolist()
    ids, labels = candidates.ids, candidates.labels
    scores = tuple(
        CandidateScore(
            id=ids[i],
            distance=d_list[i],
            probability=p_list[i],
            label=labels[i],
            position=tuple(positions[i]) if at[i] >= 0 else None,
        )
        for i in np.argsort(dist, kind="stable").tolist()
    )
    result = Resolution(
        decision=decision,
        target=candidates.ids[best] if decision == "unique" and best is not None else None,
        candidates=scores,
        probability_none=p_none,
        ray=pose.ray(model.rays[0], arm),
        arm=arm,
        config=config,
    )
    if ask and decision == "ambiguous":
        index = {c: i for i, c in enumerate(ids)}
        idx = [index[c] for c in result.ambiguous_ids]
        question = clarification_question([labels[i] for i in idx], candidates.centroids[idx], pose, arm)
        result = replace(result, question=question)
    return result
