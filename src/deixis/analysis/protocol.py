"""The evaluation protocol every method shares (paper Secs. 5 and 8): settings, trials, scoring a fold.

Protocol
    Every trial is resolved against *every* target of the dataset as a point candidate (on ATHCC, 27
    targets on a 3 x 3 x 3 grid 1 m apart). A model template (an unfitted
    :class:`~deixis.model.base.ErrorModel`) is cloned and fitted on the training trials
    (:meth:`Rows.fit`), then scores the test trials (:func:`score`): all at once, or, for a model that
    adapts to the person at hand, person by person in the rows' order, learning after each trial from
    the label the robot would get: the true target of every trial on which it *asked* (its decision
    under ``adapt_rule``, the ratio rule by default, was not unique: the answer to the clarification
    question); each trial is scored before its own update. ``adapt_labels="all"`` learns after every
    trial, ``"none"`` never.
Decisions
    Each method's distances go through the resolver's three rules (:mod:`deixis.resolve.decide`):
    ``ratio`` and ``threshold`` with ``d_thresh`` (2 in two dimensions, the chi-square equivalent for
    models with more, see :func:`~deixis.model.metric.chi_threshold`), and ``probability`` with
    ``p_unique``. Probabilities are the resolver's (normalised ``exp(-D^2/2)``) with the "none of these"
    hypothesis at the ``none_coverage`` quantile of the model's chi-square distribution
    (:meth:`EvalConfig.resolver`). The headline rule is chosen by :func:`headline_rule` from the model
    alone, the same in both protocols of :func:`deixis.analysis.evaluate.evaluate`: the paper's ratio
    rule for the paper's model and the baselines, ``adapt_rule`` for an adaptive model, the probability
    rule for the other models.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from deixis.data.trials import TrialsDataset
from deixis.errors import InputError
from deixis.geometry.rays import NAMED_RAYS, RaySpec
from deixis.model.adaptive import DEFAULT_ADAPTIVE_RAYS
from deixis.model.base import ErrorModel, PointingModel, clone
from deixis.model.fused import DEFAULT_FUSED_RAYS
from deixis.model.metric import chi_threshold
from deixis.resolve.decide import RULES, ResolverConfig, decide_batch
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose

__all__ = [
    "DEFAULT_CONFIG",
    "DEFAULT_RAY",
    "EvalConfig",
    "Rows",
    "Rule",
    "available_rays",
    "check_ray",
    "headline_rule",
    "joints_text",
    "score",
    "top1_hits",
]

Rule = Literal["ratio", "threshold", "probability"]

#: The ray of the single-ray methods, and of ``deixis fit``, when none is given.
DEFAULT_RAY = "head-hand"


@dataclass(frozen=True)
class EvalConfig:
    """Decision and protocol settings (module docstring)."""

    d_thresh: float = 2.0
    ratio: float = 0.5
    p_unique: float = 0.95
    p_min: float = 0.05
    none_coverage: float = 0.99
    aggregate: Literal["mean", "median", "last"] = "mean"
    adapt_labels: Literal["asked", "all", "none"] = "asked"
    adapt_rule: Literal["ratio", "threshold", "probability"] = "ratio"
    fused_rays: tuple[str, ...] = DEFAULT_FUSED_RAYS
    adaptive_rays: tuple[str, ...] = DEFAULT_ADAPTIVE_RAYS
    directional_degree: int = 1
    fused_degree: int = 1
    adaptive_degree: int = 1
    #: ``adaptive-nested``: every pair of these rays (those the dataset has) times every degree.
    nested_rays: tuple[str, ...] = DEFAULT_FUSED_RAYS
    nested_degrees: tuple[int, ...] = (0, 1, 2)

    def __post_init__(self) -> None:
        ResolverConfig(d_thresh=self.d_thresh, ratio=self.ratio, p_unique=self.p_unique, p_min=self.p_min)
        if not 0.5 < self.none_coverage < 1:
            raise InputError(f"none_coverage must be in (0.5, 1), got {self.none_coverage}")
        if self.adapt_labels not in ("asked", "all", "none"):
            raise InputError(f"adapt_labels must be 'asked', 'all' or 'none', got {self.adapt_labels!r}")
        if self.adapt_rule not in RULES:
            raise InputError(f"adapt_rule must be one of {', '.join(RULES)}, got {self.adapt_rule!r}")
        if not self.nested_degrees:
            raise InputError("nested_degrees needs at least one degree")

    def resolver(self, rule: str, dof: int) -> ResolverConfig:
        """The resolver settings for ``rule`` and a model whose ``D^2`` has ``dof`` dimensions."""
        from scipy.stats import chi2

        return ResolverConfig(
            d_thresh=chi_threshold(dof, self.d_thresh),
            rule=rule,  # type: ignore[arg-type]
            ratio=self.ratio,
            none_distance=float(np.sqrt(chi2.ppf(self.none_coverage, dof))),
            p_unique=self.p_unique,
            p_min=self.p_min,
        )


#: The default settings (what every ``config`` parameter defaults to).
DEFAULT_CONFIG = EvalConfig()


def top1_hits(distances: NDArray[np.float64], truth: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Per trial, whether the nearest candidate (in front of the hand) is the true one."""
    best = np.argmin(np.where(np.isfinite(distances), distances, np.inf), axis=1)
    hit: NDArray[np.bool_] = (best == truth) & np.isfinite(distances[np.arange(len(truth)), best])
    return hit


#: Kinds whose headline is the paper's ratio rule: the paper's model and the baselines.
_RATIO_KINDS = ("angular", "perpendicular")


def headline_rule(model: PointingModel, config: EvalConfig = DEFAULT_CONFIG) -> Rule:
    """The decision rule a model's results are headlined with (module docstring), in both protocols."""
    if isinstance(model, ErrorModel):
        if model.adapts:
            return config.adapt_rule
        if model.kind in _RATIO_KINDS:
            return "ratio"
    return "probability"


# -- the rows a fold fits and scores ----------------------------------------------------------------------
@dataclass(frozen=True)
class Rows:
    """Trials as the models take them, with the dataset's up and pointing arm.

    Joints (``(n, 3)`` each), true targets, people, target ids, and each row's true candidate (``truth``).
    """

    joints: dict[Joint, NDArray[np.float64]]
    targets: NDArray[np.float64]
    subjects: NDArray[np.str_]
    target_ids: NDArray[np.str_]
    truth: NDArray[np.int64]
    up: NDArray[np.float64]
    arm: str

    @classmethod
    def of(cls, ds: TrialsDataset) -> Rows:
        """Every row of ``ds``; an :class:`InputError` if its people point with more than one arm."""
        arms = {str(a) for a in ds.arms.tolist()}
        if len(arms) != 1:
            raise InputError(
                "the models are fitted per pointing arm: evaluate a dataset with one arm at a time"
            )
        return cls(
            dict(ds.joints),
            ds.target_positions(),
            np.asarray(ds.subject),
            np.asarray(ds.target),
            ds.target_index(),
            ds.up,
            arms.pop(),
        )

    @property
    def n(self) -> int:
        """The number of rows."""
        return int(self.targets.shape[0])

    @property
    def people(self) -> list[str]:
        """Subject ids in order of first appearance."""
        _, first = np.unique(self.subjects, return_index=True)
        return [str(self.subjects[i]) for i in np.sort(first)]

    def select(self, mask: NDArray[np.bool_]) -> Rows:
        """The rows where ``mask`` ``(n,)`` is True."""
        return Rows(
            {j: p[mask] for j, p in self.joints.items()},
            self.targets[mask],
            self.subjects[mask],
            self.target_ids[mask],
            self.truth[mask],
            self.up,
            self.arm,
        )

    def fit(self, template: ErrorModel) -> ErrorModel:
        """A fresh copy of ``template`` fitted on these rows."""
        return clone(template).fit(
            self.joints,
            self.targets,
            up=self.up,
            arm=self.arm,
            subjects=self.subjects,
            target_ids=self.target_ids,
        )


def score(
    model: PointingModel,
    rows: Rows,
    points: NDArray[np.float64],
    ids: Sequence[str],
    config: EvalConfig,
    *,
    correction: bool = True,
    per_target: bool = False,
) -> NDArray[np.float64]:
    """Distances ``(rows.n, n_candidates)`` of ``rows`` to the candidates under ``model``.

    An adaptive model streams each person's rows in order, learning from the labels the robot would get
    (module docstring); the others score all at once.
    """
    target_ids = list(ids) if per_target else None
    if not isinstance(model, ErrorModel):  # any PointingModel: one pose at a time
        poses = (Pose({j: p[i] for j, p in rows.joints.items()}, up=rows.up) for i in range(rows.n))
        return np.stack(
            [model.distances(pose, points, arm=rows.arm, correction=correction) for pose in poses]
        )
    if not (model.adapts and correction):
        return model.distances_batch(
            rows.joints, points, up=rows.up, arm=rows.arm, correction=correction, target_ids=target_ids
        )
    resolver = config.resolver(config.adapt_rule, model.dof)
    out = np.empty((rows.n, points.shape[0]))
    for person in rows.people:
        model.reset()
        idx = np.flatnonzero(rows.subjects == person)
        stream = model.stream(
            {j: p[idx] for j, p in rows.joints.items()},
            points,
            up=rows.up,
            arm=rows.arm,
            target_ids=target_ids,
        )
        for k, row in enumerate(idx):
            d = stream.distances(k)
            out[row] = d
            if config.adapt_labels == "none":
                continue
            if config.adapt_labels == "asked" and decide_batch(d[None], resolver).decision[0] == 1:
                continue
            stream.update(k, int(rows.truth[row]))
    return out


def available_rays(dataset: TrialsDataset) -> tuple[str, ...]:
    """The named rays (``elbow-hand``, ``head-index``...) whose joints the dataset has."""
    return tuple(r for r in NAMED_RAYS if dataset.has_ray(r))


def check_ray(dataset: TrialsDataset, ray: str, *, default: bool = False) -> str:
    """The canonical name of ``ray``, or an error listing the rays the dataset has.

    ``default``: the ray was not asked for, so the error says how to ask for another.
    """
    name = RaySpec.parse(ray).name
    if not dataset.has_ray(name):
        have = ", ".join(available_rays(dataset)) or "none of the named rays"
        hint = " (the default; pass --ray)" if default else ""
        raise InputError(f"the dataset has no joints for ray {name!r}{hint}; rays it has: {have}")
    return name


def joints_text(joints: frozenset[Joint]) -> str:
    """Joint names for a message, sorted."""
    return ", ".join(sorted(j.value for j in joints))
