"""Cross-validated evaluation of pointing error models on a trials dataset (paper Secs. 5 and 8).

Protocol
    Every trial is resolved against *every* target of the dataset as a point candidate (on ATHCC, 27
    targets on a 3 x 3 x 3 grid 1 m apart). Leave-one-subject-out (``cv="subject"``): for each person,
    every method's model template is cloned and fitted on everyone else (``clone(template).fit(...)``,
    the estimator family of :mod:`deixis.model.base`) and tested on that person, so no one is scored by
    a model that saw them. Or a fixed, already fitted model (``model=...``) scored on the whole dataset.
    Frame datasets are first reduced to one posture per trial (the mean of its rows, see
    :meth:`TrialsDataset.endpoints`).
Methods (a fixed table; all in one run, so they share folds; :class:`Method` adds your own template)
    ``uncorrected``  the paper's distance without the mean correction (sigma from training);
    ``perpendicular``  nearest target by perpendicular distance to the ray, scaled by the training
    RMS so its decision rules have a 2-D Mahalanobis-like meaning (:class:`PerpendicularBaseline`);
    ``paper``  the paper's corrected model: one global mean and sigma per ray (Sec. 5);
    ``per-target``  the paper's Tables 1-2 as a model: each candidate target scored with the mean and
    sigma learned for it (:mod:`deixis.model.angular`);
    ``directional``  :class:`~deixis.model.directional.DirectionalErrorModel` (one ray);
    ``fused``  :class:`~deixis.model.fused.FusedErrorModel`, constant mean, full covariance;
    ``fused-directional``  the same with a direction-dependent mean;
    ``adaptive``  :class:`~deixis.model.adaptive.AdaptiveErrorModel`, starting from the population
    for each test person and updated, in the dataset's row order, from the true target of every trial
    on which the robot *asked* (its decision under ``adapt_rule``, the ratio rule by default, was not
    unique: the answer to the clarification question); each trial is scored before its own update.
    ``adapt_labels="all"`` updates after every trial, ``"none"`` never;
    ``adaptive-nested``  the adaptive model with its ray pair and degree chosen *inside* each training
    fold (:class:`SelectedModel`: an inner leave-one-subject-out evaluation of the training people,
    best top-1 wins), so the choice never sees the test person. Not in the default set: it fits every
    candidate once per inner fold.
Methods that cannot apply
    A method whose model needs joints the dataset lacks (the shoulders of a body frame, two of the
    fused model's rays) is skipped, and the reason is listed (:attr:`Evaluation.skipped`); the rest run.
Decisions
    Each method's distances go through the resolver's three rules (:mod:`deixis.resolve.decide`):
    ``ratio`` and ``threshold`` with ``d_thresh`` (2 in two dimensions, the chi-square equivalent for
    models with more, see :func:`~deixis.model.metric.chi_threshold`), and ``probability`` with
    ``p_unique``. Probabilities are the resolver's (normalised ``exp(-D^2/2)``) with the "none of these"
    hypothesis at the ``none_coverage`` quantile of the model's chi-square distribution. The headline
    rule is chosen by :func:`headline_rule` from the model alone, the same in both protocols: the
    paper's ratio rule for the paper's model and the baselines, ``adapt_rule`` for an adaptive model,
    the probability rule for the other models.
Metrics (:class:`Metrics`)
    ``accuracy_top1`` (the nearest candidate is the true one), the rates of ``unique``, ``ambiguous``
    and ``none`` decisions, ``accuracy_unique`` (right among unique decisions), how often an ambiguous
    set contains the truth, and calibration of the probabilities (:mod:`deixis.analysis.calibration`):
    the multi-class Brier score (over the candidates and "none"), the expected calibration error of the
    top candidate's probability (10 equal-width bins), the log loss, and the mean top probability
    (``mean_confidence``; below ``accuracy_top1`` means under-confident).
"""

from __future__ import annotations

import itertools
import textwrap
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Literal, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.analysis.calibration import brier_score, expected_calibration_error, log_loss
from deixis.analysis.errors import perpendicular_distances
from deixis.data.trials import TrialsDataset
from deixis.errors import InputError
from deixis.geometry.rays import NAMED_RAYS, RaySpec, unit
from deixis.model.adaptive import DEFAULT_ADAPTIVE_RAYS, AdaptiveErrorModel
from deixis.model.angular import AngularErrorModel
from deixis.model.base import ErrorModel, PointingModel, clone
from deixis.model.batch import JointArrays, check_fit_inputs, joint_positions, row_labels
from deixis.model.directional import DirectionalErrorModel
from deixis.model.fused import DEFAULT_FUSED_RAYS, FusedErrorModel
from deixis.model.io import KINDS
from deixis.model.metric import chi_threshold
from deixis.resolve.decide import RULES, ResolverConfig, decide_batch
from deixis.skeleton.joints import Joint

__all__ = [
    "DEFAULT_METHODS",
    "DEFAULT_RAY",
    "KINDS",
    "METHODS",
    "EvalConfig",
    "Evaluation",
    "Method",
    "MethodResult",
    "Metrics",
    "PerpendicularBaseline",
    "SelectedModel",
    "available_rays",
    "evaluate",
    "fit_model",
    "headline_rule",
    "metrics_from_distances",
]

Progress = Callable[[int, int, str], None]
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


@dataclass(frozen=True)
class Metrics:
    """Outcome of one method under one decision rule (module docstring). Rates are in [0, 1]."""

    n_trials: int
    accuracy_top1: float
    rate_unique: float
    rate_ambiguous: float
    rate_none: float
    accuracy_unique: float | None
    rate_wrong_unique: float
    ambiguous_contains_true: float | None
    mean_ambiguous_size: float | None
    brier: float
    ece: float
    log_loss: float
    mean_confidence: float

    def to_dict(self) -> dict[str, Any]:
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class MethodResult:
    """One method's results: a headline ``rule`` and every rule's :class:`Metrics`.

    ``distances`` ``(n_trials, n_targets)`` are the scores behind them (for figures; not in ``to_dict``).
    """

    name: str
    rays: tuple[str, ...]
    rule: str
    dof: int
    by_rule: dict[str, Metrics]
    per_subject_top1: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    per_target: dict[str, dict[str, float]] = field(default_factory=dict)
    distances: NDArray[np.float64] | None = field(default=None, repr=False, compare=False)

    @property
    def ray(self) -> str:
        return "+".join(self.rays)

    @property
    def key(self) -> str:
        return f"{self.name}:{self.ray}"

    @property
    def headline(self) -> Metrics:
        return self.by_rule[self.rule]

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "ray": self.ray,
            "rays": list(self.rays),
            "rule": self.rule,
            "dof": self.dof,
            **self.headline.to_dict(),
            "rules": {r: m.to_dict() for r, m in self.by_rule.items()},
            "per_subject_top1": {k: round(v, 6) for k, v in self.per_subject_top1.items()},
            "per_target": {k: {n: round(v, 6) for n, v in d.items()} for k, d in self.per_target.items()},
            "notes": list(self.notes),
        }


@dataclass(frozen=True)
class Evaluation:
    """All methods' results on one dataset under one protocol.

    ``skipped`` lists ``(method, reason)`` for the methods that could not apply; ``target_ids`` and
    ``truth`` (each trial's true target index) go with the methods' ``distances``.
    """

    protocol: str
    n_trials: int
    n_targets: int
    n_subjects: int
    config: EvalConfig
    methods: tuple[MethodResult, ...]
    skipped: tuple[tuple[str, str], ...] = ()
    target_ids: tuple[str, ...] = ()
    truth: NDArray[np.int64] | None = field(default=None, repr=False, compare=False)

    def method(self, name: str, ray: str | None = None) -> MethodResult:
        """The result of ``name`` (for ``ray``, if several)."""
        for m in self.methods:
            if m.name == name and (ray is None or m.ray == RaySpec.parse(ray).name or m.ray == ray):
                return m
        raise InputError(f"no result for method {name!r}{f' with ray {ray!r}' if ray else ''}")

    def to_dict(self) -> dict[str, Any]:
        cfg = asdict(self.config)
        return {
            "protocol": self.protocol,
            "n_trials": self.n_trials,
            "n_targets": self.n_targets,
            "n_subjects": self.n_subjects,
            "config": {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()},
            "methods": [m.to_dict() for m in self.methods],
            "skipped": [{"method": k, "reason": r} for k, r in self.skipped],
        }


# -- decisions and metrics --------------------------------------------------------------------------------
def metrics_from_distances(
    distances: NDArray[np.float64], truth: NDArray[np.int64], config: ResolverConfig
) -> Metrics:
    """:class:`Metrics` of distances ``(n_trials, n_candidates)`` against true indices ``(n_trials,)``."""
    d = np.asarray(distances, dtype=np.float64)
    y = np.asarray(truth, dtype=np.int64)
    if y.shape != (d.shape[0],):
        raise InputError(f"expected {d.shape[0]} true indices, got shape {y.shape}")
    decision, best, probs, p_none, amb = decide_batch(d, config)
    n = d.shape[0]
    rows = np.arange(n)
    correct = best == y
    unique = decision == 1
    ambiguous = decision == 2
    conf = np.where(best >= 0, probs[rows, np.maximum(best, 0)], 0.0)

    def share(mask: NDArray[np.bool_], of: NDArray[np.bool_]) -> float | None:
        return float(mask[of].mean()) if np.any(of) else None

    return Metrics(
        n_trials=n,
        accuracy_top1=float(correct.mean()),
        rate_unique=float(unique.mean()),
        rate_ambiguous=float(ambiguous.mean()),
        rate_none=float((decision == 0).mean()),
        accuracy_unique=share(correct, unique),
        rate_wrong_unique=float((unique & ~correct).mean()),
        ambiguous_contains_true=share(amb[rows, y], ambiguous),
        mean_ambiguous_size=float(amb[ambiguous].sum(axis=1).mean()) if np.any(ambiguous) else None,
        brier=brier_score(probs, p_none, y),
        ece=expected_calibration_error(conf, correct),
        log_loss=log_loss(probs, p_none, y),
        mean_confidence=float(conf.mean()),
    )


def _top1_hits(distances: NDArray[np.float64], truth: NDArray[np.int64]) -> NDArray[np.bool_]:
    best = np.argmin(np.where(np.isfinite(distances), distances, np.inf), axis=1)
    hit: NDArray[np.bool_] = (best == truth) & np.isfinite(distances[np.arange(len(truth)), best])
    return hit


#: Kinds whose headline is the paper's ratio rule: the paper's model and the baselines.
_RATIO_KINDS = ("angular", "perpendicular")


def headline_rule(model: PointingModel, config: EvalConfig = EvalConfig()) -> Rule:
    """The decision rule a model's results are headlined with (module docstring), in both protocols."""
    if isinstance(model, ErrorModel):
        if model.adapts:
            return config.adapt_rule
        if model.kind in _RATIO_KINDS:
            return "ratio"
    return "probability"


# -- the rows a fold fits and scores ----------------------------------------------------------------------
@dataclass(frozen=True)
class _Rows:
    """Trials as the models take them: joints ``(n, 3)``, true targets, people, target ids, truth."""

    joints: dict[Joint, NDArray[np.float64]]
    targets: NDArray[np.float64]
    subjects: NDArray[np.str_]
    target_ids: NDArray[np.str_]
    truth: NDArray[np.int64]
    up: NDArray[np.float64]
    arm: str

    @classmethod
    def of(cls, ds: TrialsDataset) -> _Rows:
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
        return int(self.targets.shape[0])

    @property
    def people(self) -> list[str]:
        """Subject ids in order of first appearance."""
        _, first = np.unique(self.subjects, return_index=True)
        return [str(self.subjects[i]) for i in np.sort(first)]

    def select(self, mask: NDArray[np.bool_]) -> _Rows:
        return _Rows(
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


def _score(
    model: PointingModel,
    rows: _Rows,
    points: NDArray[np.float64],
    ids: Sequence[str],
    config: EvalConfig,
    *,
    correction: bool = True,
    per_target: bool = False,
) -> NDArray[np.float64]:
    """Distances ``(rows.n, n_candidates)``: an adaptive model streams each person's rows in order,
    learning from the labels the robot would get (module docstring); the others score all at once."""
    target_ids = list(ids) if per_target else None
    if not isinstance(model, ErrorModel):  # any PointingModel: one pose at a time
        from deixis.skeleton.pose import Pose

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


# -- baselines and nested selection as models -------------------------------------------------------------
class PerpendicularBaseline(ErrorModel):
    """Nearest target by perpendicular distance (metres) to one ray, scaled to a 2-D ``D``.

    ``fit`` learns ``sigma_ = sqrt(mean(d^2) / 2)`` of the true targets' perpendicular distances, so that
    ``D = d / sigma_`` has the mean square of a 2-D Mahalanobis distance and the decision rules apply.
    """

    kind: ClassVar[str] = "perpendicular"

    def __init__(self, ray: str = DEFAULT_RAY) -> None:
        self.ray = ray

    @property
    def rays(self) -> tuple[str, ...]:
        return (RaySpec.parse(self.ray).name,)

    def _lines(
        self, joints: JointArrays, arm: str
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        spec = RaySpec.parse(self.ray)
        start = joint_positions(joints, spec.from_joint, arm)
        origin = joint_positions(joints, spec.to_joint, arm)
        d = origin - start
        norm = np.linalg.norm(d, axis=1)
        valid = norm >= 1e-3
        direction = np.where(
            valid[:, None], d / np.where(valid, norm, 1.0)[:, None], np.array([1.0, 0.0, 0.0])
        )
        return origin, direction, valid

    def _dist(self, joints: JointArrays, points: ArrayLike, arm: str) -> NDArray[np.float64]:
        o, d, ok = self._lines(joints, arm)
        out = perpendicular_distances(o, d, points)
        return np.where(ok[:, None], out, np.inf)

    def fit(
        self,
        joints: JointArrays,
        targets: ArrayLike,
        *,
        up: ArrayLike = (0.0, 0.0, 1.0),
        arm: str = "right",
        subjects: ArrayLike | None = None,
        target_ids: ArrayLike | None = None,
    ) -> Self:
        js, t = check_fit_inputs(joints, targets, model=type(self).__name__)
        true_d = self._dist(js, t[:, None, :], arm)[:, 0]
        true_d = true_d[np.isfinite(true_d)]
        self.sigma_ = float(np.sqrt(np.mean(true_d**2) / 2.0)) if true_d.size else 1.0
        self.up_ = unit(up, "up vector")
        return self

    def distances_batch(
        self,
        joints: JointArrays,
        points: ArrayLike,
        *,
        up: ArrayLike | None = None,
        arm: str = "right",
        correction: bool = True,
        target_ids: Sequence[str] | None = None,
    ) -> NDArray[np.float64]:
        self._check_fitted()
        out: NDArray[np.float64] = self._dist(joints, points, arm) / max(self.sigma_, 1e-6)
        return out


def _choice(model: ErrorModel) -> str:
    """How a candidate of a nested selection differs from the others: its rays and degree."""
    degree = model.get_params().get("degree")
    return "+".join(model.rays) + ("" if degree is None else f", degree {degree}")


class SelectedModel(ErrorModel):
    """Nested selection: the best of ``candidates``, chosen on the training people alone.

    ``fit`` runs the evaluation protocol inside the data it is given: leave one of its subjects out,
    fit every candidate on the others, score the left-out person's trials against every distinct
    target of the data (adaptive candidates stream, as in :func:`evaluate`, under ``config``), and keeps
    the candidate with the best top-1 accuracy (the first of equals), refitted on all the data. Then it
    scores as the chosen model does. The candidates must share their ``dof``, so that one decision
    threshold fits every fold's choice.

    Attributes: ``best_`` (the fitted choice), ``scores_`` (each candidate's inner top-1), ``choice_``.
    """

    kind: ClassVar[str] = "selected"

    def __init__(self, candidates: Sequence[ErrorModel] = (), *, config: EvalConfig = EvalConfig()) -> None:
        self.candidates = tuple(candidates)
        self.config = config

    def _check_params(self) -> None:
        if not self.candidates:
            raise InputError("a nested selection needs at least one candidate model")
        dofs = {c.dof for c in self.candidates}
        if len(dofs) != 1:
            raise InputError(f"the candidates of a nested selection must share their dof, got {sorted(dofs)}")

    @property
    def rays(self) -> tuple[str, ...]:
        if hasattr(self, "best_"):
            return self.best_.rays
        return tuple(dict.fromkeys(r for c in self.candidates for r in c.rays))

    @property
    def dof(self) -> int:
        self._check_params()
        return self.candidates[0].dof

    def required_joints(self, arm: str = "right") -> frozenset[Joint]:
        return frozenset().union(*(c.required_joints(arm) for c in self.candidates))

    @property
    def adapts(self) -> bool:
        return any(c.adapts for c in self.candidates)

    def fit(
        self,
        joints: JointArrays,
        targets: ArrayLike,
        *,
        up: ArrayLike = (0.0, 0.0, 1.0),
        arm: str = "right",
        subjects: ArrayLike | None = None,
        target_ids: ArrayLike | None = None,
    ) -> Self:
        self._check_params()
        js, t = check_fit_inputs(joints, targets, model=type(self).__name__)
        if subjects is None:
            raise InputError("a nested selection leaves people out: pass subjects (one id per row)")
        subj = row_labels(subjects, t.shape[0], "subject ids")
        if target_ids is not None:
            tid = row_labels(target_ids, t.shape[0], "target ids")
            ids, first, truth = np.unique(tid, return_index=True, return_inverse=True)
            points = t[first]
        else:
            points, truth = np.unique(t, axis=0, return_inverse=True)
            tid = truth.astype(str)
            ids = np.unique(tid)
        rows = _Rows(js, t, subj, tid, truth.astype(np.int64).reshape(-1), unit(up, "up vector"), arm)
        people = rows.people
        if len(people) < 3:
            raise InputError(
                "a nested selection needs trials of at least 3 people (2 to fit, 1 to test), "
                f"got {len(people)}"
            )
        scores = []
        for candidate in self.candidates:
            d = np.full((rows.n, points.shape[0]), np.inf)
            for person in people:
                test = rows.subjects == person
                model = rows.select(~test).fit(candidate)
                d[test] = _score(model, rows.select(test), points, ids.tolist(), self.config)
            scores.append(float(_top1_hits(d, rows.truth).mean()))
        k = int(np.argmax(scores))
        self.scores_ = {_choice(c): s for c, s in zip(self.candidates, scores, strict=True)}
        self.best_ = rows.fit(self.candidates[k])
        self.choice_ = _choice(self.candidates[k])
        return self

    def reset(self) -> Self:
        self._check_fitted()
        self.best_.reset()
        return self

    def update(self, pose: Any, target: ArrayLike, *, arm: str = "right") -> bool:
        self._check_fitted()
        return self.best_.update(pose, target, arm=arm)

    def stream(
        self,
        joints: JointArrays,
        points: ArrayLike,
        *,
        up: ArrayLike | None = None,
        arm: str = "right",
        target_ids: Sequence[str] | None = None,
    ) -> Any:
        self._check_fitted()
        return self.best_.stream(joints, points, up=up, arm=arm, target_ids=target_ids)

    def distances_batch(
        self,
        joints: JointArrays,
        points: ArrayLike,
        *,
        up: ArrayLike | None = None,
        arm: str = "right",
        correction: bool = True,
        target_ids: Sequence[str] | None = None,
    ) -> NDArray[np.float64]:
        self._check_fitted()
        return self.best_.distances_batch(
            joints, points, up=up, arm=arm, correction=correction, target_ids=target_ids
        )

    def to_dict(self) -> dict[str, Any]:
        """The chosen model's JSON form (a file of its kind)."""
        self._check_fitted()
        return self.best_.to_dict()


# -- the table of methods ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Method:
    """A named model template: cloned and fitted on every training fold, then scored on the test fold.

    ``correction=False`` scores without the mean correction; ``per_target`` passes the candidates' ids
    to the model (for per-target statistics). Pass your own to :func:`evaluate` to compare your model
    class, or another configuration of ours, under the same protocol.
    """

    name: str
    template: ErrorModel
    correction: bool = True
    per_target: bool = False

    @property
    def key(self) -> str:
        return f"{self.name}:{'+'.join(self.template.rays)}"


@dataclass(frozen=True)
class _Builtin:
    """One row of :data:`METHODS`: a template for one ray (``per_ray``) or for a ray set."""

    make: Callable[[tuple[str, ...], EvalConfig], ErrorModel]
    per_ray: bool = True
    ray_set: Callable[[EvalConfig], tuple[str, ...]] | None = None
    min_rays: int = 1
    correction: bool = True
    per_target: bool = False
    default: bool = True


def _nested(rays: tuple[str, ...], config: EvalConfig) -> ErrorModel:
    pairs = list(itertools.combinations(rays, 2))
    candidates = [AdaptiveErrorModel(pair, degree=d) for pair in pairs for d in config.nested_degrees]
    return SelectedModel(candidates, config=config)


_BUILTINS: dict[str, _Builtin] = {
    "uncorrected": _Builtin(lambda r, c: AngularErrorModel(r[0]), correction=False),
    "perpendicular": _Builtin(lambda r, c: PerpendicularBaseline(r[0])),
    "paper": _Builtin(lambda r, c: AngularErrorModel(r[0])),
    "per-target": _Builtin(lambda r, c: AngularErrorModel(r[0], per_target=True), per_target=True),
    "directional": _Builtin(lambda r, c: DirectionalErrorModel(r[0], degree=c.directional_degree)),
    "fused": _Builtin(
        lambda r, c: FusedErrorModel(r, degree=0), per_ray=False, ray_set=lambda c: c.fused_rays, min_rays=2
    ),
    "fused-directional": _Builtin(
        lambda r, c: FusedErrorModel(r, degree=c.fused_degree),
        per_ray=False,
        ray_set=lambda c: c.fused_rays,
        min_rays=2,
    ),
    "adaptive": _Builtin(
        lambda r, c: AdaptiveErrorModel(r, degree=c.adaptive_degree),
        per_ray=False,
        ray_set=lambda c: c.adaptive_rays,
    ),
    "adaptive-nested": _Builtin(
        _nested, per_ray=False, ray_set=lambda c: c.nested_rays, min_rays=2, default=False
    ),
}

#: Every built-in method, in the order results are listed.
METHODS = tuple(_BUILTINS)
#: The methods run when none are named.
DEFAULT_METHODS = tuple(name for name, b in _BUILTINS.items() if b.default)
#: Built-in methods that need one ray (evaluated for each ray given).
SINGLE_RAY = tuple(name for name, b in _BUILTINS.items() if b.per_ray)


def available_rays(dataset: TrialsDataset) -> tuple[str, ...]:
    """The named rays (``elbow-hand``, ``head-index``...) whose joints the dataset has."""
    return tuple(r for r in NAMED_RAYS if dataset.has_ray(r))


def _check_ray(dataset: TrialsDataset, ray: str, *, default: bool = False) -> str:
    name = RaySpec.parse(ray).name
    if not dataset.has_ray(name):
        have = ", ".join(available_rays(dataset)) or "none of the named rays"
        hint = " (the default; pass --ray)" if default else ""
        raise InputError(f"the dataset has no joints for ray {name!r}{hint}; rays it has: {have}")
    return name


def _joints_text(joints: frozenset[Joint]) -> str:
    return ", ".join(sorted(j.value for j in joints))


def _plan(
    names: Sequence[str | Method], rays: Sequence[str], ds: TrialsDataset, arm: str, config: EvalConfig
) -> tuple[list[Method], list[tuple[str, str]]]:
    """The methods to run, and the skipped ones with the reason."""
    have = frozenset(ds.joints)
    jobs: list[Method] = []
    skipped: list[tuple[str, str]] = []

    def add(method: Method) -> None:
        try:
            missing = method.template.required_joints(arm) - have
        except InputError as err:
            skipped.append((method.key, str(err)))
            return
        if missing:
            skipped.append(
                (
                    method.key,
                    f"needs joint(s) {_joints_text(missing)}, which the dataset lacks (it has "
                    f"{_joints_text(have)})",
                )
            )
            return
        jobs.append(method)

    for item in names:
        if isinstance(item, Method):
            add(item)
            continue
        b = _BUILTINS[item]
        if b.per_ray:
            for r in rays:
                add(Method(item, b.make((r,), config), b.correction, b.per_target))
            continue
        assert b.ray_set is not None
        wanted = tuple(RaySpec.parse(r).name for r in b.ray_set(config))
        avail = tuple(r for r in wanted if ds.has_ray(r))
        if len(avail) < b.min_rays:
            some = f": {', '.join(avail)}" if avail else ""
            skipped.append(
                (
                    item,
                    f"needs at least {b.min_rays} of its rays ({', '.join(wanted)}); the dataset has "
                    f"{len(avail)}{some}",
                )
            )
            continue
        add(Method(item, b.make(avail, config), b.correction, b.per_target))
    return jobs, skipped


def _result(
    name: str,
    rays: tuple[str, ...],
    rule: str,
    dof: int,
    distances: NDArray[np.float64],
    truth: NDArray[np.int64],
    subjects: NDArray[np.str_],
    config: EvalConfig,
    notes: tuple[str, ...] = (),
    target_ids: Sequence[str] = (),
) -> MethodResult:
    by_rule: dict[str, Metrics] = {
        r: metrics_from_distances(distances, truth, config.resolver(r, dof)) for r in RULES
    }
    hit = _top1_hits(distances, truth)
    per_subject = {str(s): float(hit[subjects == s].mean()) for s in dict.fromkeys(subjects.tolist())}
    decision = decide_batch(distances, config.resolver(rule, dof)).decision
    per_target = {}
    for k, tid in enumerate(target_ids):
        rows = truth == k
        if np.any(rows):
            per_target[tid] = {
                "n_trials": float(rows.sum()),
                "accuracy_top1": float(hit[rows].mean()),
                "rate_unique": float((decision[rows] == 1).mean()),
                "rate_wrong_unique": float(((decision == 1) & ~hit)[rows].mean()),
                "rate_ambiguous": float((decision[rows] == 2).mean()),
            }
    return MethodResult(name, rays, rule, dof, by_rule, per_subject, notes, per_target, distances)


def evaluate(
    dataset: TrialsDataset,
    *,
    rays: Sequence[str] | None = None,
    methods: Sequence[str | Method] | None = None,
    model: PointingModel | None = None,
    cv: Literal["subject", "none"] = "subject",
    config: EvalConfig = EvalConfig(),
    progress: Progress | None = None,
) -> Evaluation:
    """Evaluate pointing models on ``dataset`` (module docstring).

    Parameters
    ----------
    dataset : TrialsDataset
    rays : sequence of str, optional
        Rays for the single-ray methods (each is evaluated for every ray); default :data:`DEFAULT_RAY`.
        With ``model``, the baselines run on the model's own rays (default) or those given among them.
    methods : sequence of str or Method, optional
        Names from :data:`METHODS` (default :data:`DEFAULT_METHODS`), or :class:`Method` templates of
        your own. Methods whose model needs joints the dataset lacks are skipped (see ``skipped``).
    model : PointingModel, optional
        Evaluate this fitted model on the whole dataset instead of cross-validating (``cv`` ignored);
        its version without correction and the ``perpendicular`` baseline run beside it.
    cv : {"subject", "none"}
        ``subject``: leave one subject out. ``none`` without ``model``: fit and test on all trials
        (optimistic; for comparison only).
    progress : callable, optional
        ``progress(done, total, label)`` after each fold.
    """
    ds = dataset.endpoints(config.aggregate)
    rows = _Rows.of(ds)
    points = ds.target_points
    ids = tuple(ds.target_ids)
    if model is not None:
        return _evaluate_fixed(ds, rows, model, rays, points, config)
    names = list(DEFAULT_METHODS if methods is None else methods)
    for name in names:
        if not isinstance(name, Method) and name not in _BUILTINS:
            raise InputError(f"unknown method {name!r}; expected one of {', '.join(METHODS)}")
    if any(isinstance(n, str) and _BUILTINS[n].per_ray for n in names):
        ray_names = [_check_ray(ds, r) for r in rays] if rays else [_check_ray(ds, DEFAULT_RAY, default=True)]
    else:
        ray_names = []
    jobs, skipped = _plan(names, ray_names, ds, rows.arm, config)
    if not jobs:
        reasons = "; ".join(f"{k}: {why}" for k, why in skipped)
        raise InputError(f"nothing to evaluate: no method applies to this dataset ({reasons})")
    people = rows.people
    if cv == "subject":
        if len(people) < 2:
            raise InputError(f"leave-one-subject-out needs at least 2 subjects, got {len(people)}")
        folds = [rows.subjects == s for s in people]
        protocol = "leave-one-subject-out"
    elif cv == "none":
        folds = [None]
        protocol = "fit and test on all trials (optimistic)"
    else:
        raise InputError(f"unknown cv {cv!r}; expected 'subject' or 'none'")
    dist = [np.full((rows.n, points.shape[0]), np.inf) for _ in jobs]
    dofs = [2] * len(jobs)
    fitted_rays: list[tuple[str, ...]] = [j.template.rays for j in jobs]
    choices: list[Counter[str]] = [Counter() for _ in jobs]
    total = len(folds) * len(jobs)
    done = 0
    for test_mask in folds:
        train = rows if test_mask is None else rows.select(~test_mask)
        test = rows if test_mask is None else rows.select(test_mask)
        for k, job in enumerate(jobs):
            fitted = train.fit(job.template)
            d = _score(
                fitted, test, points, ids, config, correction=job.correction, per_target=job.per_target
            )
            if test_mask is None:
                dist[k][:] = d
            else:
                dist[k][test_mask] = d
            dofs[k] = fitted.dof
            fitted_rays[k] = fitted.rays
            if isinstance(fitted, SelectedModel):
                choices[k][fitted.choice_] += 1
            done += 1
            if progress is not None:
                progress(done, total, job.key)
    results = []
    for k, job in enumerate(jobs):
        notes: tuple[str, ...] = ()
        if choices[k]:
            chosen = ", ".join(f"{c} ({n} of {len(folds)} folds)" for c, n in choices[k].most_common())
            notes = (f"chosen inside each training fold: {chosen}",)
        job_rays = fitted_rays[k] if not choices[k] else job.template.rays
        rule = headline_rule(job.template, config)
        results.append(
            _result(job.name, job_rays, rule, dofs[k], dist[k], rows.truth, rows.subjects, config, notes, ids)
        )
    return Evaluation(
        protocol,
        ds.n_trials,
        len(points),
        len(people),
        config,
        tuple(results),
        tuple(skipped),
        ids,
        rows.truth,
    )


def _evaluate_fixed(
    ds: TrialsDataset,
    rows: _Rows,
    model: PointingModel,
    rays: Sequence[str] | None,
    points: NDArray[np.float64],
    config: EvalConfig,
) -> Evaluation:
    ids = tuple(ds.target_ids)
    model_rays = tuple(model.rays)
    for r in model_rays:
        _check_ray(ds, r)
    if isinstance(model, ErrorModel):
        missing = model.required_joints(rows.arm) - frozenset(ds.joints)
        if missing:
            raise InputError(f"the model needs joint(s) {_joints_text(missing)}, which the dataset lacks")
    if rays:
        chosen = tuple(RaySpec.parse(r).name for r in rays)
        other = [r for r in chosen if r not in model_rays]
        if other:
            raise InputError(
                f"the model reads {', '.join(model_rays)}, not {', '.join(other)}: the baselines beside a "
                f"fixed model use its rays (leave out --ray)"
            )
    else:
        chosen = model_rays
    kind = model.kind if isinstance(model, ErrorModel) else str(model.to_dict().get("kind", "model"))
    rule = headline_rule(model, config)
    name = f"model ({kind})"
    runs: list[tuple[str, tuple[str, ...], str, int, NDArray[np.float64], tuple[str, ...]]] = []
    pooled = _score(model, rows, points, ids, config)
    if isinstance(model, AngularErrorModel) and model.per_target_:
        covered = model.per_target_coverage(ids)
        if covered:
            note = f"per-target statistics for {len(covered)} of the {len(ids)} targets; the others pooled"
            d = _score(model, rows, points, ids, config, per_target=True)
            runs += [
                (name, model_rays, rule, model.dof, pooled, ()),
                (f"{name}, per target", model_rays, rule, model.dof, d, (note,)),
            ]
        else:
            some = ", ".join(list(model.per_target_)[:5])
            note = (
                f"the model's per-target statistics (targets {some}...) name none of this dataset's targets: "
                f"scored with the pooled statistics"
            )
            runs.append((name, model_rays, rule, model.dof, pooled, (note,)))
    else:
        runs.append((name, model_rays, rule, model.dof, pooled, ()))
    d_unc = _score(model, rows, points, ids, config, correction=False)
    runs.append(("uncorrected", model_rays, rule, model.dof, d_unc, ()))
    for r in chosen:
        baseline = rows.fit(PerpendicularBaseline(r))
        note = "scaled by the RMS perpendicular distance of this dataset's own trials"
        runs.append(("perpendicular", (r,), "ratio", 2, _score(baseline, rows, points, ids, config), (note,)))
    results = tuple(
        _result(n, r, rule_, dof, d, rows.truth, rows.subjects, config, notes, ids)
        for n, r, rule_, dof, d, notes in runs
    )
    return Evaluation(
        "fixed model", ds.n_trials, len(points), len(rows.people), config, results, (), ids, rows.truth
    )


# -- fitting from a dataset ---------------------------------------------------------------------------------
def _source(dataset: TrialsDataset) -> str:
    return textwrap.shorten(dataset.meta.source, 80, placeholder=" …") or "trials dataset"


def fit_model(
    dataset: TrialsDataset,
    *,
    kind: str = "angular",
    rays: Sequence[str] = (DEFAULT_RAY,),
    per_target: bool = False,
    degree: int | None = None,
) -> ErrorModel:
    """Fit a model of ``kind`` to every row of ``dataset`` (the paper's Sec. 5 statistics for ``angular``).

    ``angular`` and ``directional`` take one ray; ``fused`` and ``adaptive`` several. ``per_target``
    (``angular`` only) also learns the statistics of every target (the columns of Tables 1-2).
    ``degree`` sets the direction features' degree (defaults: directional 1, fused 0, adaptive 1).
    """
    if kind not in KINDS:
        raise InputError(f"unknown model kind {kind!r}; expected one of {', '.join(KINDS)}")
    names = [_check_ray(dataset, r) for r in rays]
    if not names:
        raise InputError("give at least one ray")
    if kind in ("angular", "directional") and len(names) != 1:
        raise InputError(f"kind {kind!r} models one ray, got {len(names)}; use --kind fused for several")
    if per_target and kind != "angular":
        raise InputError("--per-target applies to the angular kind only")
    rows = _Rows.of(dataset)
    template = _template(kind, tuple(names), per_target, degree)
    missing = template.required_joints(rows.arm) - frozenset(dataset.joints)
    if missing:
        raise InputError(
            f"a {kind} model needs joint(s) {_joints_text(missing)}, which the dataset lacks (it has "
            f"{_joints_text(frozenset(dataset.joints))})"
        )
    model = rows.fit(template)
    if isinstance(model, AngularErrorModel):
        model.source_ = f"{model.source_} ({_source(dataset)})"
    return model


_TEMPLATES: Mapping[str, Callable[[tuple[str, ...], bool, int | None], ErrorModel]] = {
    "angular": lambda r, pt, deg: AngularErrorModel(r[0], per_target=pt),
    "directional": lambda r, pt, deg: DirectionalErrorModel(r[0], degree=1 if deg is None else deg),
    "fused": lambda r, pt, deg: FusedErrorModel(r, degree=0 if deg is None else deg),
    "adaptive": lambda r, pt, deg: AdaptiveErrorModel(r, degree=1 if deg is None else deg),
}


def _template(kind: str, rays: tuple[str, ...], per_target: bool, degree: int | None) -> ErrorModel:
    return _TEMPLATES[kind](rays, per_target, degree)
