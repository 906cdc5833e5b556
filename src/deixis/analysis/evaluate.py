"""Cross-validated evaluation of pointing error models on a trials dataset (paper Secs. 5 and 8).

Protocol
    Every trial is resolved against *every* target of the dataset as a point candidate (on ATHCC, 27
    targets on a 3 x 3 x 3 grid 1 m apart). Leave-one-subject-out (``cv="subject"``): for each person,
    the models are fitted on everyone else and tested on that person, so no one is scored by a model
    that saw them. Or a fixed, already fitted model (``model=...``) scored on the whole dataset.
    Frame datasets are first reduced to one posture per trial (the mean of its rows, see
    :meth:`TrialsDataset.endpoints`).
Methods (all in one run, so they share folds)
    ``uncorrected``  the paper's distance without the mean correction (sigma from training);
    ``perpendicular``  nearest target by perpendicular distance to the ray, scaled by the training
    RMS so its decision rules have a 2-D Mahalanobis-like meaning;
    ``paper``  the paper's corrected model: one global mean and sigma per ray (Sec. 5);
    ``directional``  :class:`~deixis.model.directional.DirectionalErrorModel` (one ray);
    ``fused``  :class:`~deixis.model.fused.FusedErrorModel`, constant mean, full covariance;
    ``fused-directional``  the same with a direction-dependent mean;
    ``adaptive``  :class:`~deixis.model.adaptive.AdaptiveErrorModel`, starting from the population
    for each test person and updated, in the dataset's row order, from the true target of every trial
    on which the robot *asked* (its decision under ``adapt_rule``, the ratio rule by default, was not
    unique: the answer to the clarification question); each trial is scored before its own update.
    ``adapt_labels="all"`` updates after every trial, ``"none"`` never.
Decisions
    Each method's distances go through the resolver's three rules (:mod:`deixis.resolve.decide`):
    ``ratio`` and ``threshold`` with ``d_thresh`` (2 in two dimensions, the chi-square equivalent for
    models with more, see :func:`~deixis.model.fused.chi_threshold`), and ``probability`` with
    ``p_unique``. Probabilities are the resolver's (normalised ``exp(-D^2/2)``) with the "none of these"
    hypothesis at the ``none_coverage`` quantile of the model's chi-square distribution.
Metrics (:class:`Metrics`)
    ``accuracy_top1`` (the nearest candidate is the true one), the rates of ``unique``, ``ambiguous``
    and ``none`` decisions, ``accuracy_unique`` (right among unique decisions), how often an ambiguous
    set contains the truth, and calibration of the probabilities: the multi-class Brier score (over the
    candidates and "none"), the expected calibration error of the top candidate's probability (10
    equal-width bins), the log loss, and the mean top probability (``mean_confidence``; below
    ``accuracy_top1`` means under-confident).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from deixis.analysis.errors import angular_errors, perpendicular_distances
from deixis.data.trials import TrialsDataset
from deixis.errors import InputError
from deixis.geometry.angles import angles_from_points
from deixis.geometry.frames import hand_frames
from deixis.geometry.rays import RaySpec
from deixis.model.adaptive import DEFAULT_ADAPTIVE_RAYS, AdaptiveErrorModel
from deixis.model.angular import AngularErrorModel
from deixis.model.base import PointingModel
from deixis.model.directional import DirectionalErrorModel
from deixis.model.fused import DEFAULT_FUSED_RAYS, FusedErrorModel, chi_threshold
from deixis.resolve.decide import RULES, ResolverConfig

__all__ = [
    "BASELINES",
    "METHODS",
    "EvalConfig",
    "Evaluation",
    "MethodResult",
    "Metrics",
    "decide_batch",
    "evaluate",
    "fit_model",
    "metrics_from_distances",
]

Progress = Callable[[int, int, str], None]

#: Methods that need one ray (evaluated for each ``--ray``), and the multi-ray ones.
BASELINES = ("uncorrected", "perpendicular", "paper")
SINGLE_RAY = (*BASELINES, "directional")
MULTI_RAY = ("fused", "fused-directional", "adaptive")
METHODS = (*SINGLE_RAY, *MULTI_RAY)

_DECISION_NAMES = ("none", "unique", "ambiguous")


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

    def __post_init__(self) -> None:
        ResolverConfig(d_thresh=self.d_thresh, ratio=self.ratio, p_unique=self.p_unique, p_min=self.p_min)
        if not 0.5 < self.none_coverage < 1:
            raise InputError(f"none_coverage must be in (0.5, 1), got {self.none_coverage}")
        if self.adapt_labels not in ("asked", "all", "none"):
            raise InputError(f"adapt_labels must be 'asked', 'all' or 'none', got {self.adapt_labels!r}")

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
    """One method's results: a headline ``rule`` and every rule's :class:`Metrics`."""

    name: str
    rays: tuple[str, ...]
    rule: str
    dof: int
    by_rule: dict[str, Metrics]
    per_subject_top1: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    per_target: dict[str, dict[str, float]] = field(default_factory=dict)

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
    """All methods' results on one dataset under one protocol."""

    protocol: str
    n_trials: int
    n_targets: int
    n_subjects: int
    config: EvalConfig
    methods: tuple[MethodResult, ...]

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
        }


# -- decisions and metrics --------------------------------------------------------------------------------
def decide_batch(
    distances: NDArray[np.float64], config: ResolverConfig
) -> tuple[NDArray[np.int8], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`deixis.resolve.decide` for many trials at once.

    Parameters
    ----------
    distances : ndarray of shape (n_trials, n_candidates)

    Returns
    -------
    decision : ndarray of shape (n_trials,)
        0 = none, 1 = unique, 2 = ambiguous.
    best : ndarray of shape (n_trials,)
        Index of the nearest candidate, -1 when every candidate is behind the hand.
    probabilities : ndarray of shape (n_trials, n_candidates)
    p_none : ndarray of shape (n_trials,)
    ambiguous : ndarray of shape (n_trials, n_candidates)
        The candidates an ambiguous decision would ask about (False elsewhere).
    """
    d = np.asarray(distances, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] == 0:
        raise InputError(f"expected distances of shape (n_trials, n_candidates), got {d.shape}")
    n, m = d.shape
    finite = np.isfinite(d)
    logl = np.where(finite, -0.5 * np.where(finite, d, 0.0) ** 2, -np.inf)
    log_none = -0.5 * config.none_d**2
    top = np.maximum(np.max(logl, axis=1), log_none)
    w = np.exp(logl - top[:, None])
    w_none = np.exp(log_none - top)
    total = w.sum(axis=1) + w_none
    probs = w / total[:, None]
    p_none = w_none / total
    order = np.argsort(d, axis=1, kind="stable")
    rows = np.arange(n)
    best = np.where(finite[rows, order[:, 0]], order[:, 0], -1).astype(np.int64)
    d1 = d[rows, order[:, 0]]
    d2 = d[rows, order[:, 1]] if m > 1 else np.full(n, np.inf)
    decision = np.zeros(n, dtype=np.int8)
    if config.rule == "probability":
        p_best = np.where(best >= 0, probs[rows, np.maximum(best, 0)], 0.0)
        is_none = (best < 0) | (p_none >= p_best)
        decision[~is_none & (p_best >= config.p_unique)] = 1
        decision[~is_none & (p_best < config.p_unique)] = 2
        amb = (probs >= config.p_min) & (decision == 2)[:, None]
    else:
        count = np.sum(d <= config.d_thresh, axis=1)
        decision[count == 1] = 1
        several = count >= 2
        if config.rule == "threshold":
            decision[several] = 2
        else:
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio = np.where(d2 > 0, d1 / np.where(d2 > 0, d2, 1.0), 1.0)
            decision[several & (ratio > config.ratio)] = 2
            decision[several & (ratio <= config.ratio)] = 1
        amb = (d <= config.d_thresh) & (decision == 2)[:, None]
    return decision, best, probs, p_none, amb


def _ece(confidence: NDArray[np.float64], correct: NDArray[np.bool_], bins: int = 10) -> float:
    edges = np.linspace(0.0, 1.0, bins + 1)
    idx = np.clip(np.digitize(confidence, edges[1:-1]), 0, bins - 1)
    total = 0.0
    for b in range(bins):
        sel = idx == b
        if np.any(sel):
            total += abs(float(correct[sel].mean()) - float(confidence[sel].mean())) * sel.sum()
    return total / max(len(confidence), 1)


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
    onehot = np.zeros_like(probs)
    onehot[rows, y] = 1.0
    brier = float(np.mean(np.sum((probs - onehot) ** 2, axis=1) + p_none**2))
    p_true = probs[rows, y]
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
        brier=brier,
        ece=_ece(conf, correct),
        log_loss=float(-np.mean(np.log(np.clip(p_true, 1e-12, 1.0)))),
        mean_confidence=float(conf.mean()),
    )


# -- scoring one fold -------------------------------------------------------------------------------------
def _joints(ds: TrialsDataset) -> dict[Any, NDArray[np.float64]]:
    return dict(ds.joints)


def _arm(ds: TrialsDataset) -> str:
    arms = {str(a) for a in ds.arms.tolist()}
    if len(arms) != 1:
        raise InputError("the models are fitted per pointing arm: evaluate a dataset with one arm at a time")
    return arms.pop()


def _candidate_angles(
    ds: TrialsDataset, ray: str, points: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    origin, direction, ok = ds.ray_arrays(ray)
    safe = np.where(ok[:, None], direction, np.array([1.0, 0.0, 0.0]))
    rot = hand_frames(safe, ds.up)
    angles, front = angles_from_points(np.broadcast_to(points, (ds.n_rows, *points.shape)), origin, rot)
    return angles, front & ok[:, None]


def _fit_angular(train: TrialsDataset, ray: str) -> AngularErrorModel:
    angles, valid = angular_errors(train, ray)
    if valid.sum() < 2:
        raise InputError(f"fewer than 2 usable training trials for ray {ray!r}")
    return AngularErrorModel(ray).fit(angles[valid])


def _angular_distances(
    model: AngularErrorModel, test: TrialsDataset, points: NDArray[np.float64], correction: bool
) -> NDArray[np.float64]:
    angles, front = _candidate_angles(test, model.ray, points)
    d = model.distance_from_angles(angles, correction=correction)
    return np.where(front, d, np.inf)


def _perpendicular(
    train: TrialsDataset | None, test: TrialsDataset, ray: str, points: NDArray[np.float64]
) -> NDArray[np.float64]:
    def dist(ds: TrialsDataset, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        o, d, ok = ds.ray_arrays(ray)
        safe = np.where(ok[:, None], d, np.array([1.0, 0.0, 0.0]))
        out = perpendicular_distances(o, safe, pts)
        return np.where(ok[:, None], out, np.inf)

    ref = train if train is not None else test
    true_d = dist(ref, ref.target_positions()[:, None, :])[:, 0]
    true_d = true_d[np.isfinite(true_d)]
    sigma = float(np.sqrt(np.mean(true_d**2) / 2.0)) if true_d.size else 1.0
    return dist(test, points) / max(sigma, 1e-6)


def _stream_adaptive(
    model: AdaptiveErrorModel,
    test: TrialsDataset,
    points: NDArray[np.float64],
    truth: NDArray[np.int64],
    config: EvalConfig,
) -> NDArray[np.float64]:
    """Score each trial in row order, updating from the labels the robot would get (module docstring)."""
    arm = _arm(test)
    resolver = config.resolver(config.adapt_rule, model.dof)
    out = np.empty((test.n_rows, points.shape[0]))
    for subject in test.subjects:
        model.reset()
        rows = np.flatnonzero(test.subject == subject)
        prep = model.prepare({j: p[rows] for j, p in test.joints.items()}, points, up=test.up, arm=arm)
        for k, row in enumerate(rows):
            d = model.distances_prepared(prep, [k])
            out[row] = d[0]
            if config.adapt_labels == "none":
                continue
            if config.adapt_labels == "asked":
                decision = decide_batch(d, resolver)[0][0]
                if decision == 1:
                    continue
            model.update_prepared(prep, k, int(truth[row]))
    return out


def _available_rays(ds: TrialsDataset, rays: Sequence[str]) -> tuple[str, ...]:
    return tuple(RaySpec.parse(r).name for r in rays if ds.has_ray(r))


def _score_method(
    name: str,
    ray: str | None,
    train: TrialsDataset,
    test: TrialsDataset,
    points: NDArray[np.float64],
    truth: NDArray[np.int64],
    config: EvalConfig,
) -> tuple[NDArray[np.float64], int]:
    arm = _arm(train)
    if name in ("uncorrected", "paper"):
        assert ray is not None
        model = _fit_angular(train, ray)
        return _angular_distances(model, test, points, correction=name == "paper"), 2
    if name == "perpendicular":
        assert ray is not None
        return _perpendicular(train, test, ray, points), 2
    if name == "directional":
        assert ray is not None
        dm = DirectionalErrorModel(ray, degree=config.directional_degree)
        dm.fit(_joints(train), train.target_positions(), up=train.up, arm=arm)
        return dm.distances_batch(_joints(test), points, up=test.up, arm=arm), dm.dof
    if name in ("fused", "fused-directional"):
        rays = _available_rays(train, config.fused_rays)
        fm = FusedErrorModel(rays, degree=0 if name == "fused" else config.fused_degree)
        fm.fit(_joints(train), train.target_positions(), up=train.up, arm=arm)
        return fm.distances_batch(_joints(test), points, up=test.up, arm=arm), fm.dof
    if name == "adaptive":
        rays = _available_rays(train, config.adaptive_rays)
        am = AdaptiveErrorModel(rays, degree=config.adaptive_degree)
        am.fit(_joints(train), train.target_positions(), up=train.up, arm=arm, subjects=train.subject)
        return _stream_adaptive(am, test, points, truth, config), am.dof
    raise InputError(f"unknown method {name!r}; expected one of {', '.join(METHODS)}")


def _method_rays(name: str, ray: str | None, ds: TrialsDataset, config: EvalConfig) -> tuple[str, ...]:
    if name in SINGLE_RAY:
        assert ray is not None
        return (RaySpec.parse(ray).name,)
    return _available_rays(ds, config.adaptive_rays if name == "adaptive" else config.fused_rays)


def _result(
    name: str,
    rays: tuple[str, ...],
    dof: int,
    distances: NDArray[np.float64],
    truth: NDArray[np.int64],
    subjects: NDArray[np.str_],
    config: EvalConfig,
    notes: tuple[str, ...] = (),
    target_ids: Sequence[str] = (),
) -> MethodResult:
    by_rule: dict[str, Metrics] = {
        rule: metrics_from_distances(distances, truth, config.resolver(rule, dof)) for rule in RULES
    }
    best = np.argmin(np.where(np.isfinite(distances), distances, np.inf), axis=1)
    hit = (best == truth) & np.isfinite(distances[np.arange(len(truth)), best])
    per_subject = {str(s): float(hit[subjects == s].mean()) for s in dict.fromkeys(subjects.tolist())}
    rule = "ratio" if name in BASELINES else "probability"
    if name == "adaptive":
        rule = config.adapt_rule
    decision = decide_batch(distances, config.resolver(rule, dof))[0]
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
    return MethodResult(name, rays, rule, dof, by_rule, per_subject, notes, per_target)


def evaluate(
    dataset: TrialsDataset,
    *,
    rays: Sequence[str] = ("head-hand",),
    methods: Sequence[str] | None = None,
    model: PointingModel | None = None,
    cv: Literal["subject", "none"] = "subject",
    config: EvalConfig = EvalConfig(),
    progress: Progress | None = None,
) -> Evaluation:
    """Evaluate pointing models on ``dataset`` (module docstring).

    Parameters
    ----------
    dataset : TrialsDataset
    rays : sequence of str
        Rays for the single-ray methods (each is evaluated for every ray).
    methods : sequence of str, optional
        Subset of :data:`METHODS` (default: all; the fused methods are skipped when the dataset has
        fewer than two of their rays, the adaptive one when it has none).
    model : PointingModel, optional
        Evaluate this fitted model on the whole dataset instead of cross-validating (``cv`` ignored);
        the ``perpendicular`` baseline runs beside it.
    cv : {"subject", "none"}
        ``subject``: leave one subject out. ``none`` without ``model``: fit and test on all trials
        (optimistic; for comparison only).
    progress : callable, optional
        ``progress(done, total, label)`` after each fold.
    """
    ds = dataset.endpoints(config.aggregate)
    _arm(ds)
    points = ds.target_points
    truth = ds.target_index()
    for r in rays:
        if not ds.has_ray(r):
            raise InputError(f"the dataset has no joints for ray {RaySpec.parse(r).name!r}")
    if model is not None:
        return _evaluate_fixed(ds, model, rays, points, truth, config)
    names = list(METHODS if methods is None else methods)
    for name in names:
        if name not in METHODS:
            raise InputError(f"unknown method {name!r}; expected one of {', '.join(METHODS)}")
    jobs: list[tuple[str, str | None]] = []
    for name in names:
        if name in SINGLE_RAY:
            jobs.extend((name, r) for r in rays)
        else:
            avail = _method_rays(name, None, ds, config)
            if len(avail) < (1 if name == "adaptive" else 2):
                continue
            jobs.append((name, None))
    if not jobs:
        raise InputError("nothing to evaluate: no method applies to this dataset")
    subjects = ds.subjects
    if cv == "subject":
        if len(subjects) < 2:
            raise InputError(f"leave-one-subject-out needs at least 2 subjects, got {len(subjects)}")
        folds = [(ds.subject != s, ds.subject == s) for s in subjects]
        protocol = "leave-one-subject-out"
    elif cv == "none":
        everyone = np.ones(ds.n_rows, dtype=bool)
        folds = [(everyone, everyone)]
        protocol = "fit and test on all trials (optimistic)"
    else:
        raise InputError(f"unknown cv {cv!r}; expected 'subject' or 'none'")
    dist = {job: np.full((ds.n_rows, points.shape[0]), np.inf) for job in jobs}
    dofs: dict[tuple[str, str | None], int] = {}
    total = len(folds) * len(jobs)
    done = 0
    for train_mask, test_mask in folds:
        train, test = ds.select(train_mask), ds.select(test_mask)
        for job in jobs:
            d, dof = _score_method(job[0], job[1], train, test, points, truth[test_mask], config)
            dist[job][test_mask] = d
            dofs[job] = dof
            done += 1
            if progress is not None:
                progress(done, total, f"{job[0]}{':' + job[1] if job[1] else ''}")
    results = tuple(
        _result(
            job[0],
            _method_rays(job[0], job[1], ds, config),
            dofs[job],
            dist[job],
            truth,
            ds.subject,
            config,
            (),
            ds.target_ids,
        )
        for job in jobs
    )
    return Evaluation(protocol, ds.n_trials, len(points), len(subjects), config, results)


def _evaluate_fixed(
    ds: TrialsDataset,
    model: PointingModel,
    rays: Sequence[str],
    points: NDArray[np.float64],
    truth: NDArray[np.int64],
    config: EvalConfig,
) -> Evaluation:
    arm = _arm(ds)
    dof = int(getattr(model, "dof", 2))
    if isinstance(model, AdaptiveErrorModel):
        d = _stream_adaptive(model, ds, points, truth, config)
    elif isinstance(model, AngularErrorModel):
        d = _angular_distances(model, ds, points, correction=True)
    elif hasattr(model, "distances_batch"):
        d = model.distances_batch(_joints(ds), points, up=ds.up, arm=arm)
    else:  # any PointingModel: one pose at a time
        d = np.stack([model.distances(ds.pose(i), points, arm=arm) for i in range(ds.n_rows)])
    kind = str(model.to_dict().get("kind", "model"))
    ids = ds.target_ids
    results = [_result(f"model ({kind})", tuple(model.rays), dof, d, truth, ds.subject, config, (), ids)]
    if isinstance(model, AngularErrorModel):
        d_unc = _angular_distances(model, ds, points, correction=False)
        results.append(
            _result("uncorrected", tuple(model.rays), 2, d_unc, truth, ds.subject, config, (), ids)
        )
    for r in rays:
        results.append(
            _result(
                "perpendicular",
                (RaySpec.parse(r).name,),
                2,
                _perpendicular(None, ds, r, points),
                truth,
                ds.subject,
                config,
                ("scaled by the RMS perpendicular distance of this dataset's own trials",),
                ids,
            )
        )
    return Evaluation("fixed model", ds.n_trials, len(points), len(ds.subjects), config, tuple(results))


# -- fitting from a dataset ---------------------------------------------------------------------------------
KINDS = ("angular", "directional", "fused", "adaptive")


def fit_model(
    dataset: TrialsDataset,
    *,
    kind: str = "angular",
    rays: Sequence[str] = ("elbow-hand",),
    per_target: bool = False,
    degree: int | None = None,
) -> PointingModel:
    """Fit a model of ``kind`` to every row of ``dataset`` (the paper's Sec. 5 statistics for ``angular``).

    ``angular`` and ``directional`` take one ray; ``fused`` and ``adaptive`` several. ``per_target``
    (``angular`` only) also learns the statistics of every target (the columns of Tables 1-2).
    ``degree`` sets the direction features' degree (defaults: directional 1, fused 0, adaptive 1).
    """
    if kind not in KINDS:
        raise InputError(f"unknown model kind {kind!r}; expected one of {', '.join(KINDS)}")
    names = [RaySpec.parse(r).name for r in rays]
    if not names:
        raise InputError("give at least one ray")
    for r in names:
        if not dataset.has_ray(r):
            raise InputError(f"the dataset has no joints for ray {r!r}")
    if kind in ("angular", "directional") and len(names) != 1:
        raise InputError(f"kind {kind!r} models one ray, got {len(names)}; use --kind fused for several")
    if per_target and kind != "angular":
        raise InputError("--per-target applies to the angular kind only")
    arm = _arm(dataset)
    if kind == "angular":
        angles, valid = angular_errors(dataset, names[0])
        if valid.sum() < 2:
            raise InputError(f"fewer than 2 usable trials for ray {names[0]!r}")
        model = AngularErrorModel(names[0], per_target=per_target)
        model.fit(angles[valid], dataset.target[valid])
        model.source_ = f"fit on {int(valid.sum())} rows ({dataset.meta.source[:60] or 'trials dataset'})"
        if (~valid).any():
            model.notes_.append(f"{int((~valid).sum())} rows left out: target behind the hand")
        return model
    joints = _joints(dataset)
    targets = dataset.target_positions()
    if kind == "directional":
        dm = DirectionalErrorModel(names[0], degree=1 if degree is None else degree)
        return dm.fit(joints, targets, up=dataset.up, arm=arm)
    if kind == "fused":
        fm = FusedErrorModel(names, degree=0 if degree is None else degree)
        return fm.fit(joints, targets, up=dataset.up, arm=arm)
    am = AdaptiveErrorModel(names, degree=1 if degree is None else degree)
    return am.fit(joints, targets, up=dataset.up, arm=arm, subjects=dataset.subject)
