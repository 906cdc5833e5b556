"""Fusing rays: one error model over the stacked (theta, psi) of several rays, with a full covariance.

The paper scores elbow-hand and head-hand separately. A posture gives several rays at once
(elbow-hand, head-hand, head-index, shoulder-index, ...), and their errors are neither equal nor
independent: a person who sights along their finger has a small head-index error and a large
elbow-hand one, and the two move together with the person's style. :class:`FusedErrorModel` stacks a
candidate's angles in every ray's gravity hand frame into one vector ``a`` of ``2 k`` numbers (theta
then psi of each ray, in ``rays`` order) and models its error as Gaussian with mean ``mu`` (constant, or
a smooth function of the candidate's direction as in :mod:`deixis.model.directional`) and a full
``2k x 2k`` covariance ``S``. The distance is ``D = sqrt((a - mu)^T S^-1 (a - mu))``.

Why it helps: for a fixed posture the angle *differences* between rays are the same for every
candidate (up to parallax), so the joint Gaussian amounts to predicting each ray's error from how the
rays disagree in this posture (a regression on the posture, learned from the covariance), which a
single corrected ray cannot do. Targets that lie on one line of sight from the person still give
nearly the same angles in every ray, so they stay ambiguous, as they should.

``D^2`` has ``2k`` degrees of freedom (:attr:`FusedErrorModel.dof`): thresholds that mean "86% of
true targets" are ``D <= 2`` for one ray but larger for several;
:func:`deixis.model.metric.chi_threshold` gives them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.rays import RaySpec, as_points, unit
from deixis.model.base import ErrorModel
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
    left_out,
    n_features,
    ray_angles,
    ray_joints,
    ray_tuple,
    ridge,
    training_rows,
)
from deixis.model.fields import ModelFields
from deixis.skeleton.joints import Joint

__all__ = ["DEFAULT_FUSED_RAYS", "FusedErrorModel"]

#: Bound on the magnitude of a file's coefficients and covariances (radians): far beyond any pointing.
_BOUND = 100.0

#: A ray set that every full-arm-plus-head tracker (and ATHCC) has.
DEFAULT_FUSED_RAYS = ("elbow-hand", "head-hand", "head-index", "shoulder-index")


class FusedErrorModel(ErrorModel):
    """Joint Gaussian error model of several rays (module docstring).

    Parameters
    ----------
    rays : sequence of str
        The rays to stack, e.g. ``("elbow-hand", "head-index")`` (stored as a tuple).
    degree : int
        Degree of the direction-dependent mean (0: a constant mean per ray and angle).
    alpha : float
        Ridge penalty of the direction coefficients.
    shrinkage : float
        Shrinks the covariance towards its diagonal (``(1 - s) S + s diag(S)``), for few trials.
    origin : str
        Origin joint of the body frame (for ``degree > 0``).
    max_error_deg : float or None
        Training rows with any |angle| above this are dropped as failed gestures.

    Attributes
    ----------
    coef_ : ndarray of shape (n_features, 2 * n_rays)
    covariance_ : ndarray of shape (2 * n_rays, 2 * n_rays)
    n_samples_ : int
    up_ : ndarray of shape (3,)
    """

    kind: ClassVar[str] = "fused"
    rays: tuple[str, ...]

    def __init__(
        self,
        rays: Sequence[str] = DEFAULT_FUSED_RAYS,
        *,
        degree: int = 0,
        alpha: float = 1e-3,
        shrinkage: float = 0.0,
        origin: str = "head",
        max_error_deg: float | None = 60.0,
    ) -> None:
        self.rays = ray_tuple(rays)
        self.degree = degree
        self.alpha = alpha
        self.shrinkage = shrinkage
        self.origin = origin
        self.max_error_deg = max_error_deg

    def _check_params(self) -> None:
        check_ray_params("a fused model", self.rays, self.degree, 6, self.shrinkage)
        check_alpha("alpha", self.alpha)
        check_origin(self.origin)
        check_error_bound(self.max_error_deg)

    def required_joints(self, arm: str = "right") -> frozenset[Joint]:
        """The rays' joints, and with a direction-dependent mean the body frame's."""
        joints = ray_joints(self.rays, arm)
        if self.degree > 0:
            joints |= {*BODY_FRAME_JOINTS, check_origin(self.origin)}
        return joints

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
        """Learn from postures ``joints`` (joint -> ``(n, 3)``) pointing at ``targets`` ``(n, 3)``.

        ``subjects`` and ``target_ids`` are accepted like every model's and not used.
        """
        self._check_params()
        js, t = check_fit_inputs(joints, targets, model=type(self).__name__)
        angles, front = ray_angles(js, self.rays, t[:, None, :], up, arm=arm)
        a, f = angles[:, 0], front[:, 0]
        ok = training_rows(a, f, self.max_error_deg)
        q = a.shape[1]
        p = n_features(self.degree)
        if ok.sum() < max(q + p + 1, 3):
            why = left_out(a, f, self.max_error_deg)
            raise InputError(
                f"need at least {max(q + p + 1, 3)} usable trials, got {int(ok.sum())}"
                + (f" ({why})" if why else "")
            )
        if self.degree > 0:
            origins, rot = body_frames(js, up, origin=self.origin)
            x = direction_features(origins[ok], rot[ok], t[ok][:, None, :], self.degree)[:, 0]
        else:
            x = np.ones((int(ok.sum()), 1))
        y = a[ok]
        self.coef_ = ridge(x, y, self.alpha)
        resid = y - x @ self.coef_
        cov = np.atleast_2d(np.cov(resid, rowvar=False))
        cov = (1 - self.shrinkage) * cov + self.shrinkage * np.diag(np.diag(cov))
        self.covariance_ = cov + np.eye(q) * np.deg2rad(0.05) ** 2
        self.n_samples_ = int(ok.sum())
        self.up_ = unit(up, "up vector")
        return self

    def predict_mean(
        self, joints: JointArrays, points: ArrayLike, up: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Predicted stacked mean errors ``(n, m, 2 k)`` of candidate ``points`` per posture."""
        self._check_fitted()
        p = as_points(points)
        n = next(iter(joints.values())).shape[0]
        if self.degree == 0:
            shape = (n, p.shape[-2], self.coef_.shape[1])
            return np.broadcast_to(self.coef_[0], shape)
        origins, rot = body_frames(joints, self.up_ if up is None else up, origin=self.origin)
        out: NDArray[np.float64] = direction_features(origins, rot, p, self.degree) @ self.coef_
        return out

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
        """Distances ``(n, m)`` of ``points`` ``(n, m, 3)`` or ``(m, 3)``; ``inf`` behind a hand."""
        self._check_fitted()
        u = self.up_ if up is None else up
        angles, front = ray_angles(joints, self.rays, points, u, arm=arm)
        r = angles - self.predict_mean(joints, points, u) if correction else angles
        inv = np.linalg.inv(self.covariance_)
        d2 = np.einsum("nmi,ij,nmj->nm", r, inv, r)
        return np.where(front, np.sqrt(np.maximum(d2, 0.0)), np.inf)

    # -- persistence ---------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form (module docstring): hyper-parameters, the learned mean and covariance (radians)."""
        self._check_fitted()
        return {
            **self._header(),
            "rays": [RaySpec.parse(r).name for r in self.rays],
            "degree": self.degree,
            "alpha": self.alpha,
            "shrinkage": self.shrinkage,
            "origin": self.origin,
            "max_error_deg": self.max_error_deg,
            "units": "radians",
            "layout": "theta, psi of each ray in rays order",
            "up": self.up_.tolist(),
            "coef": self.coef_.tolist(),
            "covariance": self.covariance_.tolist(),
            "n_samples": self.n_samples_,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "model") -> Self:
        """Inverse of :meth:`to_dict`.

        A malformed ``data`` is a :class:`DataFormatError` naming the field (``source`` names the file).
        """
        f = ModelFields(data, source)
        f.check_units("radians")
        model = cls(
            f.rays("rays"),
            degree=f.integer("degree", 0, hi=6),
            alpha=f.number("alpha", 1e-3, lo=0.0, hi=1e6),
            shrinkage=f.number("shrinkage", 0.0, lo=0.0, hi=1.0),
            origin=f.text("origin", "head"),
            max_error_deg=f.optional_number("max_error_deg", None, lo=0.0, hi=180.0, lo_open=True),
        )
        f.params(model._check_params)
        q = model.dof
        model.coef_ = f.array("coef", (n_features(model.degree), q), bound=_BOUND)
        model.covariance_ = f.covariance("covariance", q, bound=_BOUND)
        model.n_samples_ = f.integer("n_samples", 0)
        model.up_ = f.direction("up", [0.0, 0.0, 1.0])
        return model
