"""Per-person adaptation: a fused, direction-dependent model that learns the person at hand.

People point in personal ways: on ATHCC some sight along their finger with their right eye (their
head-index error is a near-constant few degrees), others aim "from behind the head" and their error
grows with the target's eccentricity. Between people these styles differ far more than one person's
repetitions do, so a model that learns the person from a few labelled gestures — for example the
answers to its own clarification questions — gains a lot.

Model (a hierarchical linear model; conjugate, so updates are closed-form)
    Stacked angular errors ``a`` of ``k`` rays (see :mod:`deixis.model.fused`) for a candidate with
    direction features ``phi`` (:mod:`deixis.model.directional`) are
    ``a = phi^T (W + dW_person) + e``, ``e ~ N(0, S_w)``, where ``W`` is the population's coefficients,
    ``dW_person`` the person's deviation with prior ``vec(dW) ~ N(0, P_0)``, and ``S_w`` the
    within-person covariance. ``W``, ``P_0`` and ``S_w`` are learned from training people:
    ``P_0`` is the covariance of per-person ridge fits of ``dW`` (shrunk towards its diagonal),
    ``S_w`` the covariance of what is left.
Update (:meth:`AdaptiveErrorModel.update`)
    A labelled gesture (posture + the true target) is one linear-Gaussian observation of ``dW``: the
    posterior ``N(theta, P)`` follows from a Kalman step. :meth:`reset` forgets the person.
Scoring
    A candidate's predictive distribution is ``N(phi^T (W + theta), S_w + H P H^T)`` with
    ``H = I ⊗ phi^T``; the returned distance is the effective one of :mod:`deixis.model.directional`,
    ``D^2 = r^T C^-1 r + log(det C / det S_w)``, so ``exp(-D^2/2)`` is proportional to the likelihood.
    Before any update this is a population model whose spread includes the between-person part.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.rays import RaySpec, as_points, unit
from deixis.model.base import ErrorModel, Stream
from deixis.model.batch import (
    BODY_FRAME_JOINTS,
    JointArrays,
    body_frames,
    check_alpha,
    check_error_bound,
    check_fit_inputs,
    check_origin,
    check_ray_params,
    direction_features,
    joints_of_pose,
    left_out,
    n_features,
    ray_angles,
    ray_joints,
    ray_tuple,
    ridge,
    row_labels,
    training_rows,
)
from deixis.model.fields import ModelFields
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose

__all__ = ["DEFAULT_ADAPTIVE_RAYS", "AdaptiveErrorModel", "Prepared"]

#: Bound on the magnitude of a file's coefficients and covariances (radians): far beyond any pointing.
_BOUND = 100.0

#: The pair of rays chosen on ATHCC (docs/RESULTS.md, which also gives the nested-selection number):
#: eye-finger sighting and arm direction.
DEFAULT_ADAPTIVE_RAYS = ("head-index", "shoulder-index")


@dataclass(frozen=True)
class Prepared:
    """Angles and features of candidates for a batch of postures, computed once (see ``prepare``).

    ``angles (n, m, q)``, ``front (n, m)``, ``features (n, m, p)``.
    """

    angles: NDArray[np.float64]
    front: NDArray[np.bool_]
    features: NDArray[np.float64]


class AdaptiveErrorModel(ErrorModel):
    """A fused, direction-dependent error model with a per-person Bayesian update (module docstring).

    Parameters
    ----------
    rays : sequence of str
        Rays to stack.
    degree : int
        Degree of the direction features of the mean (population and person).
    alpha : float
        Ridge penalty of the population fit.
    person_alpha : float
        Ridge penalty of the per-person fits that estimate the prior ``P_0``.
    shrinkage : float
        Shrinks ``P_0`` towards its diagonal.
    prior_scale : float
        Multiplies ``P_0`` (above 1: adapt faster, trust the population less).
    origin : str
        Origin joint of the body frame.
    max_error_deg : float or None
        Training rows (and updates) with any |angle| above this are ignored as failed gestures.

    Attributes
    ----------
    coef_ : ndarray of shape (n_features, 2 * n_rays)
        The population's coefficients ``W``.
    prior_covariance_ : ndarray of shape (n_features * 2 * n_rays,) * 2
        ``P_0``, the spread of people.
    within_covariance_ : ndarray of shape (2 * n_rays, 2 * n_rays)
        ``S_w``, the spread of one person's gestures.
    theta_, posterior_covariance_, n_updates_
        The person at hand: posterior mean and covariance of ``dW``, and how many labels it learned.
    n_samples_, n_people_, up_
    """

    kind: ClassVar[str] = "adaptive"
    rays: tuple[str, ...]

    def __init__(
        self,
        rays: Sequence[str] = DEFAULT_ADAPTIVE_RAYS,
        *,
        degree: int = 1,
        alpha: float = 1e-3,
        person_alpha: float = 1e-2,
        shrinkage: float = 0.3,
        prior_scale: float = 1.0,
        origin: str = "head",
        max_error_deg: float | None = 60.0,
    ) -> None:
        self.rays = ray_tuple(rays)
        self.degree = degree
        self.alpha = alpha
        self.person_alpha = person_alpha
        self.shrinkage = shrinkage
        self.prior_scale = prior_scale
        self.origin = origin
        self.max_error_deg = max_error_deg

    def _check_params(self) -> None:
        check_ray_params("an adaptive model", self.rays, self.degree, 4, self.shrinkage)
        check_alpha("alpha", self.alpha)
        check_alpha("person_alpha", self.person_alpha)
        ps = self.prior_scale
        if isinstance(ps, bool) or not isinstance(ps, int | float) or not (np.isfinite(ps) and ps > 0):
            raise InputError(f"prior_scale must be a positive number, got {ps!r}")
        check_origin(self.origin)
        check_error_bound(self.max_error_deg)

    def required_joints(self, arm: str = "right") -> frozenset[Joint]:
        """The rays' joints, both shoulders and the origin (the body frame)."""
        return ray_joints(self.rays, arm) | {*BODY_FRAME_JOINTS, check_origin(self.origin)}

    @property
    def adapts(self) -> bool:
        """True: the model learns the person at hand from labelled gestures (:meth:`update`)."""
        return True

    # -- fitting -------------------------------------------------------------------------------------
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
        """Learn the population and the spread of people from postures of labelled ``subjects``.

        ``subjects`` (n,) names the person of every row; at least two people are needed.
        ``target_ids`` is accepted like every model's and not used.
        """
        self._check_params()
        js, t = check_fit_inputs(joints, targets, model=type(self).__name__)
        if subjects is None:
            raise InputError("an adaptive model learns how people differ: pass subjects (one id per row)")
        subj = row_labels(subjects, t.shape[0], "subject ids")
        angles, front = ray_angles(js, self.rays, t[:, None, :], up, arm=arm)
        a, f = angles[:, 0], front[:, 0]
        ok = training_rows(a, f, self.max_error_deg)
        origins, rot = body_frames(js, up, origin=self.origin)
        x_all = direction_features(origins, rot, t[:, None, :], self.degree)[:, 0]
        x, y, s = x_all[ok], a[ok], subj[ok]
        people = sorted(set(s.tolist()))
        p, q = x.shape[1], y.shape[1]
        if len(people) < 2 or x.shape[0] < max(q + p + 1, 3):
            why = left_out(a, f, self.max_error_deg)
            given = len(set(subj.tolist()))
            detail = f" ({why}; {given} people in all)" if why else ""
            if len(people) < 2:
                raise InputError(
                    f"need trials of at least 2 people to learn how they differ, got {len(people)}{detail}"
                )
            raise InputError(f"need at least {max(q + p + 1, 3)} usable trials, got {x.shape[0]}{detail}")
        self.coef_ = ridge(x, y, self.alpha)
        resid = y - x @ self.coef_
        devs = []
        within = np.empty_like(resid)
        for person in people:
            rows = s == person
            xs = x[rows]
            pen = np.eye(p) * self.person_alpha * xs.shape[0]
            dw = np.linalg.lstsq(xs.T @ xs + pen, xs.T @ resid[rows], rcond=None)[0]
            devs.append(dw.T.ravel())
            within[rows] = resid[rows] - xs @ dw
        dev = np.stack(devs)
        prior = np.atleast_2d(dev.T @ dev / len(people))  # deviations have mean ~0 by construction
        prior = (1 - self.shrinkage) * prior + self.shrinkage * np.diag(np.diag(prior))
        self.prior_covariance_ = self.prior_scale * prior + np.eye(p * q) * 1e-10
        self.within_covariance_ = (
            np.atleast_2d(np.cov(within, rowvar=False)) + np.eye(q) * np.deg2rad(0.05) ** 2
        )
        self.n_samples_ = int(x.shape[0])
        self.n_people_ = len(people)
        self.up_ = unit(up, "up vector")
        self.reset()
        return self

    def reset(self) -> Self:
        """Forget the current person: back to the population prior."""
        self._check_fitted()
        q, p = self.coef_.shape[1], self.coef_.shape[0]
        self.theta_ = np.zeros(p * q)
        self.posterior_covariance_ = self.prior_covariance_.copy()
        self.n_updates_ = 0
        return self

    # -- batch machinery -------------------------------------------------------------------------------
    def prepare(
        self, joints: JointArrays, points: ArrayLike, *, up: ArrayLike | None = None, arm: str = "right"
    ) -> Prepared:
        """Angles and features of ``points`` ``(n, m, 3)`` or ``(m, 3)`` for postures ``joints``."""
        self._check_fitted()
        u = self.up_ if up is None else up
        angles, front = ray_angles(joints, self.rays, points, u, arm=arm)
        origins, rot = body_frames(joints, u, origin=self.origin)
        feats = direction_features(origins, rot, points, self.degree)
        return Prepared(angles, front, feats)

    def _h(self, phi: NDArray[np.float64]) -> NDArray[np.float64]:
        # (..., p) -> (..., q, q * p): the Kronecker product I_q ⊗ phi^T.
        q = self.coef_.shape[1]
        eye = np.eye(q)
        out: NDArray[np.float64] = np.einsum("ab,...p->...abp", eye, phi).reshape(
            *phi.shape[:-1], q, q * phi.shape[-1]
        )
        return out

    def distances_prepared(self, prep: Prepared, rows: ArrayLike | None = None) -> NDArray[np.float64]:
        """Effective distances ``(n_rows, m)`` for prepared postures, with the current person state."""
        self._check_fitted()
        idx = np.arange(prep.angles.shape[0]) if rows is None else np.atleast_1d(np.asarray(rows))
        phi = prep.features[idx]
        h = self._h(phi)
        mean = phi @ self.coef_ + h @ self.theta_
        cov = self.within_covariance_ + h @ self.posterior_covariance_ @ np.swapaxes(h, -1, -2)
        r = prep.angles[idx] - mean
        sol = np.linalg.solve(cov, r[..., None])[..., 0]
        _, logdet = np.linalg.slogdet(cov)
        _, logdet_w = np.linalg.slogdet(self.within_covariance_)
        d2 = np.sum(r * sol, axis=-1) + (logdet - logdet_w)
        return np.where(prep.front[idx], np.sqrt(np.maximum(d2, 0.0)), np.inf)

    def update_prepared(self, prep: Prepared, row: int, target: int) -> bool:
        """Learn from posture ``row`` pointing at candidate ``target`` of ``prep``.

        Returns False (and learns nothing) for a failed gesture (behind the hand, or an error beyond
        ``max_error_deg``).
        """
        self._check_fitted()
        a = prep.angles[row, target]
        if not prep.front[row, target] or not training_rows(a[None], np.array([True]), self.max_error_deg)[0]:
            return False
        phi = prep.features[row, target]
        h = self._h(phi)
        y = a - phi @ self.coef_
        p_mat = self.posterior_covariance_
        s = h @ p_mat @ h.T + self.within_covariance_
        gain = np.linalg.solve(s, h @ p_mat).T
        self.theta_ = self.theta_ + gain @ (y - h @ self.theta_)
        p_new = p_mat - gain @ h @ p_mat
        self.posterior_covariance_ = 0.5 * (p_new + p_new.T)
        self.n_updates_ += 1
        return True

    def update(self, pose: Pose, target: ArrayLike, *, arm: str = "right") -> bool:
        """Learn from one labelled gesture: ``pose`` pointed at the point ``target`` ``(3,)``."""
        t = as_points(target, "target").reshape(1, 3)
        prep = self.prepare(joints_of_pose(pose), t, up=pose.up, arm=arm)
        return self.update_prepared(prep, 0, 0)

    def stream(
        self,
        joints: JointArrays,
        points: ArrayLike,
        *,
        up: ArrayLike | None = None,
        arm: str = "right",
        target_ids: Sequence[str] | None = None,
    ) -> Stream:
        """Score the postures of one person in order, learning from the labels given in between."""
        return _PreparedStream(self, self.prepare(joints, points, up=up, arm=arm))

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
        """Distances ``(n, m)`` with the current person state (no updates between rows)."""
        prep = self.prepare(joints, points, up=up, arm=arm)
        if not correction:
            inv = np.linalg.inv(self.within_covariance_)
            d2 = np.einsum("nmi,ij,nmj->nm", prep.angles, inv, prep.angles)
            return np.where(prep.front, np.sqrt(np.maximum(d2, 0.0)), np.inf)
        return self.distances_prepared(prep)

    # -- persistence ---------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form (module docstring): hyper-parameters, population and person state, in radians."""
        self._check_fitted()
        return {
            **self._header(),
            "rays": [RaySpec.parse(r).name for r in self.rays],
            "degree": self.degree,
            "alpha": self.alpha,
            "person_alpha": self.person_alpha,
            "shrinkage": self.shrinkage,
            "prior_scale": self.prior_scale,
            "origin": self.origin,
            "max_error_deg": self.max_error_deg,
            "units": "radians",
            "layout": "theta, psi of each ray in rays order; person vector = vec over (output, feature)",
            "up": self.up_.tolist(),
            "coef": self.coef_.tolist(),
            "prior_covariance": self.prior_covariance_.tolist(),
            "within_covariance": self.within_covariance_.tolist(),
            "theta": self.theta_.tolist(),
            "posterior_covariance": self.posterior_covariance_.tolist(),
            "n_updates": self.n_updates_,
            "n_samples": self.n_samples_,
            "n_people": self.n_people_,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "model") -> Self:
        """Inverse of :meth:`to_dict` (the person state included).

        A malformed ``data`` is a :class:`DataFormatError` naming the field (``source`` names the file).
        """
        f = ModelFields(data, source)
        f.check_units("radians")
        model = cls(
            f.rays("rays"),
            degree=f.integer("degree", 1, hi=4),
            alpha=f.number("alpha", 1e-3, lo=0.0, hi=1e6),
            person_alpha=f.number("person_alpha", 1e-2, lo=0.0, hi=1e6),
            shrinkage=f.number("shrinkage", 0.3, lo=0.0, hi=1.0),
            prior_scale=f.number("prior_scale", 1.0, lo=0.0, hi=1e6, lo_open=True),
            origin=f.text("origin", "head"),
            max_error_deg=f.optional_number("max_error_deg", None, lo=0.0, hi=180.0, lo_open=True),
        )
        f.params(model._check_params)
        q, p = model.dof, n_features(model.degree)
        model.coef_ = f.array("coef", (p, q), bound=_BOUND)
        model.prior_covariance_ = f.covariance("prior_covariance", p * q, bound=_BOUND, tolerance=1e-9)
        model.within_covariance_ = f.covariance("within_covariance", q, bound=_BOUND)
        model.theta_ = f.array("theta", (p * q,), [0.0] * (p * q), bound=_BOUND)
        model.posterior_covariance_ = f.covariance(
            "posterior_covariance", p * q, data.get("prior_covariance"), bound=_BOUND, tolerance=1e-9
        )
        model.n_updates_ = f.integer("n_updates", 0)
        model.n_samples_ = f.integer("n_samples", 0)
        model.n_people_ = f.integer("n_people", 0)
        model.up_ = f.direction("up", [0.0, 0.0, 1.0])
        return model


class _PreparedStream:
    """:meth:`AdaptiveErrorModel.stream`: the candidates' angles and features computed once."""

    def __init__(self, model: AdaptiveErrorModel, prep: Prepared) -> None:
        self._model = model
        self._prep = prep

    def distances(self, row: int) -> NDArray[np.float64]:
        out: NDArray[np.float64] = self._model.distances_prepared(self._prep, [row])[0]
        return out

    def update(self, row: int, target: int) -> bool:
        return self._model.update_prepared(self._prep, row, target)
