"""The methods an evaluation compares.

A fixed table of model templates, and the two that are evaluation's own (the perpendicular baseline, nested
selection).

Methods (:data:`METHODS`; all in one run, so they share folds; :class:`Method` adds your own template)
    ``uncorrected``  the paper's distance without the mean correction (sigma from training);
    ``perpendicular``  nearest target by perpendicular distance to the ray, scaled by the training
    RMS so its decision rules have a 2-D Mahalanobis-like meaning (:class:`PerpendicularBaseline`);
    ``paper``  the paper's corrected model: one global mean and sigma per ray (Sec. 5);
    ``per-target``  the paper's Tables 1-2 as a model: each candidate target scored with the mean and
    sigma learned for it (:mod:`deixis.model.angular`);
    ``directional``  :class:`~deixis.model.directional.DirectionalErrorModel` (one ray);
    ``fused``  :class:`~deixis.model.fused.FusedErrorModel`, constant mean, full covariance;
    ``fused-directional``  the same with a direction-dependent mean;
    ``adaptive``  :class:`~deixis.model.adaptive.AdaptiveErrorModel`, starting from the population for
    each test person and learning from the answers to its questions (:mod:`deixis.analysis.protocol`);
    ``adaptive-nested``  the adaptive model with its ray pair and degree chosen *inside* each training
    fold (:class:`SelectedModel`: an inner leave-one-subject-out evaluation of the training people,
    best top-1 wins), so the choice never sees the test person. Not in the default set
    (:data:`DEFAULT_METHODS`): it fits every candidate once per inner fold.
Methods that cannot apply (:func:`plan`)
    A method whose model needs joints the dataset lacks (the shoulders of a body frame, two of the
    fused model's rays) is skipped, and the reason is given; the rest run.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.analysis.errors import perpendicular_distances
from deixis.analysis.protocol import (
    DEFAULT_CONFIG,
    DEFAULT_RAY,
    EvalConfig,
    Rows,
    joints_text,
    score,
    top1_hits,
)
from deixis.data.trials import TrialsDataset
from deixis.errors import InputError
from deixis.geometry.rays import MIN_RAY_LENGTH, RaySpec, unit
from deixis.model.adaptive import AdaptiveErrorModel
from deixis.model.angular import AngularErrorModel
from deixis.model.base import ErrorModel
from deixis.model.batch import (
    JointArrays,
    check_fit_inputs,
    check_ray,
    joint_positions,
    ray_joints,
    row_labels,
)
from deixis.model.directional import DirectionalErrorModel
from deixis.model.fused import FusedErrorModel
from deixis.skeleton.joints import Joint

__all__ = [
    "DEFAULT_METHODS",
    "METHODS",
    "SINGLE_RAY",
    "Method",
    "PerpendicularBaseline",
    "SelectedModel",
    "plan",
]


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
        """The one ray, by its canonical name."""
        return (RaySpec.parse(self.ray).name,)

    def _lines(
        self, joints: JointArrays, arm: str
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        spec = RaySpec.parse(self.ray)
        start = joint_positions(joints, spec.from_joint, arm)
        origin = joint_positions(joints, spec.to_joint, arm)
        d = origin - start
        norm = np.linalg.norm(d, axis=1)
        valid = norm >= MIN_RAY_LENGTH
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
        """Fit ``sigma_`` to the true targets' perpendicular distances (class docstring); returns ``self``."""
        check_ray("ray", self.ray)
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
        """Perpendicular distances ``(n, m)`` over ``sigma_``; ``inf`` behind a hand or on a too-short ray."""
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

    def __init__(self, candidates: Sequence[ErrorModel] = (), *, config: EvalConfig = DEFAULT_CONFIG) -> None:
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
        """The chosen model's rays once fitted; before, every candidate's, each once."""
        if hasattr(self, "best_"):
            return self.best_.rays
        return tuple(dict.fromkeys(r for c in self.candidates for r in c.rays))

    @property
    def dof(self) -> int:
        """The candidates' shared ``dof`` (an :class:`InputError` if they do not share one)."""
        self._check_params()
        return self.candidates[0].dof

    def required_joints(self, arm: str = "right") -> frozenset[Joint]:
        """The joints every candidate needs, pointing with ``arm``."""
        return frozenset().union(*(c.required_joints(arm) for c in self.candidates))

    @property
    def adapts(self) -> bool:
        """Whether any candidate learns the person at hand."""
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
        """Choose the best candidate on the training people alone (class docstring); returns ``self``."""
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
        rows = Rows(js, t, subj, tid, truth.astype(np.int64).reshape(-1), unit(up, "up vector"), arm)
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
                d[test] = score(model, rows.select(test), points, ids.tolist(), self.config)
            scores.append(float(top1_hits(d, rows.truth).mean()))
        k = int(np.argmax(scores))
        self.scores_ = {_choice(c): s for c, s in zip(self.candidates, scores, strict=True)}
        self.best_ = rows.fit(self.candidates[k])
        self.choice_ = _choice(self.candidates[k])
        return self

    def reset(self) -> Self:
        """Forget the person at hand (the chosen model's :meth:`reset`)."""
        self._check_fitted()
        self.best_.reset()
        return self

    def update(self, pose: Any, target: ArrayLike, *, arm: str = "right") -> bool:
        """Learn from one labelled gesture, as the chosen model does."""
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
        """The chosen model's :class:`~deixis.model.base.Stream` over ``joints`` and ``points``."""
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
        """The chosen model's distances ``(n, m)``; ``inf`` behind a hand."""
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
        """``name:rays``, the key of the method's result (:attr:`MethodResult.key`)."""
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


BUILTINS: dict[str, _Builtin] = {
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
METHODS = tuple(BUILTINS)
#: The methods run when none are named.
DEFAULT_METHODS = tuple(name for name, b in BUILTINS.items() if b.default)
#: Built-in methods that need one ray (evaluated for each ray given).
SINGLE_RAY = tuple(name for name, b in BUILTINS.items() if b.per_ray)


def plan(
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
            of_rays = missing & ray_joints(method.template.rays, arm)
            why = [f"{joints_text(of_rays)} (its rays)"] if of_rays else []
            if missing - of_rays:
                why.append(f"{joints_text(missing - of_rays)} (its body frame)")
            skipped.append(
                (
                    method.key,
                    f"needs joint(s) {' and '.join(why)}, which the dataset lacks "
                    f"(it has {joints_text(have)})",
                )
            )
            return
        jobs.append(method)

    for item in names:
        if isinstance(item, Method):
            add(item)
            continue
        b = BUILTINS[item]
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
