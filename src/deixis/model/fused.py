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
true targets" are ``D <= 2`` for one ray but larger for several; :func:`chi_threshold` gives them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError, NotFittedError
from deixis.geometry.rays import RaySpec, as_points, unit
from deixis.model.base import FORMAT, chi_threshold, register_kind, write_json_atomic
from deixis.model.directional import (
    BatchDistances,
    JointArrays,
    _array,
    _check_fit_inputs,
    body_frames,
    check_ray_params,
    direction_features,
    n_features,
    ray_angles,
    ridge,
    training_rows,
)

__all__ = ["DEFAULT_FUSED_RAYS", "FusedErrorModel", "chi_threshold"]

#: A ray set that every full-arm-plus-head tracker (and ATHCC) has.
DEFAULT_FUSED_RAYS = ("elbow-hand", "head-hand", "head-index", "shoulder-index")


class FusedErrorModel(BatchDistances):
    """Joint Gaussian error model of several rays (module docstring).

    Parameters
    ----------
    rays : sequence of str
        The rays to stack, e.g. ``("elbow-hand", "head-index")``.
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
    """

    kind = "fused"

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
        self.rays_param = tuple(rays)
        self.degree = degree
        self.alpha = alpha
        self.shrinkage = shrinkage
        self.origin = origin
        self.max_error_deg = max_error_deg

    def _check_params(self) -> None:
        check_ray_params("a fused model", self.rays_param, self.degree, 6, self.shrinkage)

    @property
    def rays(self) -> tuple[str, ...]:
        return tuple(RaySpec.parse(r).name for r in self.rays_param)

    @property
    def dof(self) -> int:
        return 2 * len(self.rays_param)

    def fit(
        self,
        joints: JointArrays,
        targets: ArrayLike,
        *,
        up: ArrayLike = (0.0, 0.0, 1.0),
        arm: str = "right",
        subjects: ArrayLike | None = None,
    ) -> FusedErrorModel:
        """Learn from postures ``joints`` (joint -> ``(n, 3)``) pointing at ``targets`` ``(n, 3)``."""
        self._check_params()
        js, t = _check_fit_inputs(joints, targets)
        angles, front = ray_angles(js, self.rays, t[:, None, :], up, arm=arm)
        a, f = angles[:, 0], front[:, 0]
        ok = training_rows(a, f, self.max_error_deg)
        q = a.shape[1]
        p = n_features(self.degree)
        if ok.sum() < max(q + p + 1, 3):
            raise InputError(f"need at least {max(q + p + 1, 3)} usable trials, got {int(ok.sum())}")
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

    def _check_fitted(self) -> None:
        if not hasattr(self, "coef_"):
            raise NotFittedError("this FusedErrorModel is not fitted yet: call fit(...) first")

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
        self._check_fitted()
        return {
            "format": FORMAT,
            "version": 1,
            "kind": self.kind,
            "rays": list(self.rays),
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
    def from_dict(cls, data: dict[str, Any]) -> FusedErrorModel:
        """Inverse of :meth:`to_dict`."""
        model = cls(
            [str(r) for r in data["rays"]],
            degree=int(data.get("degree", 0)),
            alpha=float(data.get("alpha", 1e-3)),
            shrinkage=float(data.get("shrinkage", 0.0)),
            origin=str(data.get("origin", "head")),
            max_error_deg=data.get("max_error_deg"),
        )
        model._check_params()
        q = model.dof
        model.coef_ = _array(data["coef"], (n_features(model.degree), q), "coef")
        model.covariance_ = _array(data["covariance"], (q, q), "covariance")
        if not np.allclose(model.covariance_, model.covariance_.T) or np.any(
            np.linalg.eigvalsh(model.covariance_) <= 0
        ):
            raise ValueError("covariance must be symmetric positive definite")
        model.n_samples_ = int(data.get("n_samples", 0))
        model.up_ = unit(data.get("up", (0.0, 0.0, 1.0)), "up vector")
        return model

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the model as JSON (atomically)."""
        write_json_atomic(path, self.to_dict())

    def __repr__(self) -> str:
        return f"FusedErrorModel(rays={self.rays!r}, degree={self.degree})"


register_kind("fused", FusedErrorModel.from_dict)
