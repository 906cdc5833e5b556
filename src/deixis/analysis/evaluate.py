"""Cross-validated evaluation of pointing error models on a trials dataset (paper Secs. 5 and 8).

:func:`evaluate` runs the methods of :mod:`deixis.analysis.methods` under the protocol of
:mod:`deixis.analysis.protocol`: leave-one-subject-out (``cv="subject"``), every method's template
cloned and fitted on everyone else and tested on the person left out, so no one is scored by a model
that saw them; or a fixed, already fitted model (``model=...``) scored on the whole dataset, with its own
rays. Frame datasets are first reduced to one posture per trial (the mean of its rows, see
:meth:`TrialsDataset.endpoints`). :func:`fit_model` fits one model to a whole dataset (``deixis fit``).

Metrics (:class:`Metrics`)
    ``accuracy_top1`` (the nearest candidate is the true one), the rates of ``unique``, ``ambiguous``
    and ``none`` decisions, ``accuracy_unique`` (right among unique decisions), how often an ambiguous
    set contains the truth, and calibration of the probabilities (:mod:`deixis.analysis.calibration`):
    the multi-class Brier score (over the candidates and "none"), the expected calibration error of the
    top candidate's probability (10 equal-width bins), the log loss, and the mean top probability
    (``mean_confidence``; below ``accuracy_top1`` means under-confident).
"""

from __future__ import annotations

import textwrap
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from deixis.analysis.calibration import brier_score, expected_calibration_error, log_loss
from deixis.analysis.methods import (
    BUILTINS,
    DEFAULT_METHODS,
    METHODS,
    Method,
    PerpendicularBaseline,
    SelectedModel,
    plan,
)
from deixis.analysis.protocol import (
    DEFAULT_CONFIG,
    DEFAULT_RAY,
    EvalConfig,
    Rows,
    available_rays,
    check_ray,
    headline_rule,
    joints_text,
    score,
    top1_hits,
)
from deixis.data.trials import TrialsDataset
from deixis.errors import InputError
from deixis.geometry.rays import RaySpec
from deixis.model.adaptive import AdaptiveErrorModel
from deixis.model.angular import AngularErrorModel
from deixis.model.base import ErrorModel, PointingModel
from deixis.model.directional import DirectionalErrorModel
from deixis.model.fused import FusedErrorModel
from deixis.model.io import KINDS
from deixis.resolve.decide import RULES, ResolverConfig, decide_batch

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
        """The JSON form: every field, floats rounded to 6 decimals."""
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
        """The rays joined by ``+`` (``head-hand+elbow-hand``)."""
        return "+".join(self.rays)

    @property
    def key(self) -> str:
        """``name:ray``, which tells one method's results on different rays apart."""
        return f"{self.name}:{self.ray}"

    @property
    def headline(self) -> Metrics:
        """The :class:`Metrics` under the headline ``rule``."""
        return self.by_rule[self.rule]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: the headline metrics at the top, every rule's under ``rules``; no ``distances``."""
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
        """The JSON form: counts, settings, every method's results, the skipped methods and why."""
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
    hit = top1_hits(distances, truth)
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
    config: EvalConfig = DEFAULT_CONFIG,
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
        its version without correction, its per-target statistics (if it has any for this dataset's
        targets) and the ``perpendicular`` baseline run beside it. An adaptive model starts from its
        population state for every person (``reset``), as in cross-validation.
    cv : {"subject", "none"}
        ``subject``: leave one subject out. ``none`` without ``model``: fit and test on all trials
        (optimistic; for comparison only).
    progress : callable, optional
        ``progress(done, total, label)`` after each fold.
    """
    ds = dataset.endpoints(config.aggregate)
    rows = Rows.of(ds)
    points = ds.target_points
    ids = tuple(ds.target_ids)
    if model is not None:
        return _evaluate_fixed(ds, rows, model, rays, points, config)
    names = list(DEFAULT_METHODS if methods is None else methods)
    for name in names:
        if not isinstance(name, Method) and name not in BUILTINS:
            raise InputError(f"unknown method {name!r}; expected one of {', '.join(METHODS)}")
    if any(isinstance(n, str) and BUILTINS[n].per_ray for n in names):
        ray_names = [check_ray(ds, r) for r in rays] if rays else [check_ray(ds, DEFAULT_RAY, default=True)]
    else:
        ray_names = []
    jobs, skipped = plan(names, ray_names, ds, rows.arm, config)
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
            d = score(fitted, test, points, ids, config, correction=job.correction, per_target=job.per_target)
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
    rows: Rows,
    model: PointingModel,
    rays: Sequence[str] | None,
    points: NDArray[np.float64],
    config: EvalConfig,
) -> Evaluation:
    ids = tuple(ds.target_ids)
    model_rays = tuple(model.rays)
    for r in model_rays:
        check_ray(ds, r)
    if isinstance(model, ErrorModel):
        missing = model.required_joints(rows.arm) - frozenset(ds.joints)
        if missing:
            raise InputError(f"the model needs joint(s) {joints_text(missing)}, which the dataset lacks")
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
    pooled = score(model, rows, points, ids, config)
    if isinstance(model, AngularErrorModel) and model.per_target_:
        covered = model.per_target_coverage(ids)
        if covered:
            note = f"per-target statistics for {len(covered)} of the {len(ids)} targets; the others pooled"
            d = score(model, rows, points, ids, config, per_target=True)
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
    d_unc = score(model, rows, points, ids, config, correction=False)
    runs.append(("uncorrected", model_rays, rule, model.dof, d_unc, ()))
    for r in chosen:
        baseline = rows.fit(PerpendicularBaseline(r))
        note = "scaled by the RMS perpendicular distance of this dataset's own trials"
        runs.append(("perpendicular", (r,), "ratio", 2, score(baseline, rows, points, ids, config), (note,)))
    results = tuple(
        _result(n, r, rule_, dof, d, rows.truth, rows.subjects, config, notes, ids)
        for n, r, rule_, dof, d, notes in runs
    )
    return Evaluation(
        "fixed model", ds.n_trials, len(points), len(rows.people), config, results, (), ids, rows.truth
    )


# -- fitting from a dataset ---------------------------------------------------------------------------------
#: ``deixis fit``'s model of each kind, for its rays, ``per_target`` and ``degree``.
_TEMPLATES: Mapping[str, Callable[[tuple[str, ...], bool, int | None], ErrorModel]] = {
    "angular": lambda r, pt, deg: AngularErrorModel(r[0], per_target=pt),
    "directional": lambda r, pt, deg: DirectionalErrorModel(r[0], degree=1 if deg is None else deg),
    "fused": lambda r, pt, deg: FusedErrorModel(r, degree=0 if deg is None else deg),
    "adaptive": lambda r, pt, deg: AdaptiveErrorModel(r, degree=1 if deg is None else deg),
}


def _source(dataset: TrialsDataset) -> str:
    return textwrap.shorten(dataset.meta.source, 80, placeholder=" …") or "trials dataset"


def fit_model(
    dataset: TrialsDataset,
    *,
    kind: str = "angular",
    rays: Sequence[str] | None = None,
    per_target: bool = False,
    degree: int | None = None,
) -> ErrorModel:
    """Fit a model of ``kind`` to every row of ``dataset`` (the paper's Sec. 5 statistics for ``angular``).

    ``angular`` and ``directional`` take one ray (default :data:`DEFAULT_RAY`); ``fused`` and
    ``adaptive`` several. ``per_target`` (``angular`` only) also learns the statistics of every target
    (the columns of Tables 1-2). ``degree`` sets the direction features' degree (defaults: directional
    1, fused 0, adaptive 1).
    """
    if kind not in KINDS:
        raise InputError(f"unknown model kind {kind!r}; expected one of {', '.join(KINDS)}")
    names = [check_ray(dataset, r) for r in rays] if rays else [check_ray(dataset, DEFAULT_RAY, default=True)]
    if kind in ("angular", "directional") and len(names) != 1:
        raise InputError(f"kind {kind!r} models one ray, got {len(names)}; use --kind fused for several")
    if per_target and kind != "angular":
        raise InputError("--per-target applies to the angular kind only")
    rows = Rows.of(dataset)
    template = _TEMPLATES[kind](tuple(names), per_target, degree)
    missing = template.required_joints(rows.arm) - frozenset(dataset.joints)
    if missing:
        raise InputError(
            f"a {kind} model needs joint(s) {joints_text(missing)}, which the dataset lacks (it has "
            f"{joints_text(frozenset(dataset.joints))})"
        )
    model = rows.fit(template)
    if isinstance(model, AngularErrorModel):
        model.source_ = f"{model.source_} ({_source(dataset)})"
    return model
