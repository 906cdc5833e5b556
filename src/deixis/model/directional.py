"""A direction-dependent error model: the paper's stated future work (Sec. 7.2).

The paper observes that the angular error "changes significantly with the target location" and
proposes to "parameterize any angular correction". :class:`DirectionalErrorModel` does that for one
ray: the mean error ``mu(u)`` and its spread ``sigma(u)`` are smooth functions of the candidate's
direction ``u`` seen from the person, so each candidate gets its own correction and its own spread,
including targets never seen in training.

Features
    The body-centred frame and the direction features of :mod:`deixis.model.batch`: monomials of the
    (right, up) components of the candidate's unit direction from the head, up to ``degree``.
Fit
    Ridge regression of the (theta, psi) errors of the true targets on the features (the intercept is
    not penalised); then, for the spread, ridge regression of ``log(residual^2)`` on the same features,
    offset by ``E[log chi^2_1] = -1.2704`` so that ``exp`` of it estimates the variance. Training rows
    whose error exceeds ``max_error_deg`` are dropped as failed gestures.
Distance
    With a candidate-dependent spread, ranking by the plain Mahalanobis distance would favour
    candidates where the model is vague. The likelihood is ``N(a; mu_c, S_c)``; we return the
    *effective distance* ``D^2 = r^T S_c^-1 r + log(det S_c / det S_ref)`` where ``S_ref`` is the
    geometric mean of the spreads fitted over the training trials, so ``exp(-D^2 / 2)`` is proportional
    to the likelihood and the resolver's probabilities (:mod:`deixis.resolve.decide`) stay exact. ``D^2``
    is clipped at 0 (it could only go below for a candidate right at the predicted mean where the
    spread is smaller than typical), and ``D`` keeps the scale of the paper's distance on average.

Conventions: :mod:`deixis.geometry`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.rays import RaySpec, unit
from deixis.model.base import ErrorModel
from deixis.model.batch import (
    BODY_FRAME_JOINTS,
    JointArrays,
    body_frames,
    check_alpha,
    check_error_bound,
    check_fit_inputs,
    check_origin,
    check_ray,
    direction_features,
    left_out,
    n_features,
    ray_angles,
    ray_joints,
    ridge,
    training_rows,
)
from deixis.model.fields import ModelFields
from deixis.skeleton.joints import Joint

__all__ = ["DirectionalErrorModel"]

_LOG_CHI2_1 = -1.2704  # E[log X] for X ~ chi^2 with 1 degree of freedom
#: Bound on the magnitude of a file's coefficients and variances (radians): far beyond any pointing.
_BOUND = 100.0


class DirectionalErrorModel(ErrorModel):
    """Mean and spread of one ray's angular error as smooth functions of the target direction.

    Parameters
    ----------
    ray : str
        The ray (``head-hand``, ``elbow-hand``, ``head-index``...).
    degree : int
        Polynomial degree of the direction features (0 = the paper's constant model).
    alpha : float
        Ridge penalty (per training row) on the non-constant coefficients.
    spread : bool
        Also model the spread as a function of direction (else one pooled spread).
    origin : str
        Joint at the origin of the body-centred frame.
    max_error_deg : float or None
        Training rows whose |theta| or |psi| exceeds this are dropped (failed gestures).

    Attributes
    ----------
    coef_ : ndarray of shape (n_features, 2)
        Mean error coefficients (radians).
    spread_coef_ : ndarray of shape (n_features, 2)
        Log-variance coefficients.
    var_floor_, var_ceiling_ : ndarray of shape (2,)
        Bounds on the predicted variances (radians squared).
    var_ref_ : ndarray of shape (2,)
        Reference variances of the effective distance (geometric mean over the training trials).
    pooled_var_ : ndarray of shape (2,)
        Variance of the residuals over all training rows.
    n_samples_ : int
    up_ : ndarray of shape (3,)
    """

    kind: ClassVar[str] = "directional"

    def __init__(
        self,
        ray: str = "head-hand",
        *,
        degree: int = 1,
        alpha: float = 1e-3,
        spread: bool = True,
        origin: str = "head",
        max_error_deg: float | None = 60.0,
    ) -> None:
        self.ray = ray
        self.degree = degree
        self.alpha = alpha
        self.spread = spread
        self.origin = origin
        self.max_error_deg = max_error_deg

    def _check_params(self) -> None:
        check_ray("ray", self.ray)
        if not isinstance(self.degree, int) or isinstance(self.degree, bool) or not 0 <= self.degree <= 6:
            raise InputError(f"degree must be an integer in 0..6, got {self.degree!r}")
        check_alpha("alpha", self.alpha)
        if not isinstance(self.spread, bool):
            raise InputError(f"spread must be True or False, got {self.spread!r}")
        check_origin(self.origin)
        check_error_bound(self.max_error_deg)

    @property
    def rays(self) -> tuple[str, ...]:
        """The one ray, by its canonical name."""
        return (RaySpec.parse(self.ray).name,)

    def required_joints(self, arm: str = "right") -> frozenset[Joint]:
        """The ray's joints, both shoulders and the origin (the body frame)."""
        return ray_joints(self.rays, arm) | {*BODY_FRAME_JOINTS, check_origin(self.origin)}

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
        angles, front = ray_angles(js, [self.ray], t[:, None, :], up, arm=arm)
        a, f = angles[:, 0], front[:, 0]
        ok = training_rows(a, f, self.max_error_deg)
        n_feat = n_features(self.degree)
        if ok.sum() < max(2 * n_feat, 3):
            why = left_out(a, f, self.max_error_deg)
            raise InputError(
                f"need at least {max(2 * n_feat, 3)} usable trials for degree {self.degree}, "
                f"got {int(ok.sum())}" + (f" ({why})" if why else "")
            )
        origins, rot = body_frames(js, up, origin=self.origin)
        x = direction_features(origins[ok], rot[ok], t[ok][:, None, :], self.degree)[:, 0]
        y = a[ok]
        self.coef_ = ridge(x, y, self.alpha)
        resid = y - x @ self.coef_
        self.pooled_var_ = np.maximum(resid.var(axis=0, ddof=min(n_feat, len(y) - 1)), np.deg2rad(0.1) ** 2)
        if self.spread and self.degree > 0:
            z = np.log(resid**2 + np.deg2rad(0.01) ** 2)
            self.spread_coef_ = ridge(x, z, max(self.alpha, 1e-3))
            self.spread_coef_[0] -= _LOG_CHI2_1
            fitted = np.exp(x @ self.spread_coef_)
            self.var_floor_ = np.maximum(0.5 * fitted.min(axis=0), np.deg2rad(0.25) ** 2)
            self.var_ceiling_ = 2.0 * fitted.max(axis=0)
            self.var_ref_ = np.exp(
                np.mean(np.log(np.clip(fitted, self.var_floor_, self.var_ceiling_)), axis=0)
            )
        else:
            self.spread_coef_ = np.zeros_like(self.coef_)
            self.spread_coef_[0] = np.log(self.pooled_var_)
            self.var_floor_ = self.pooled_var_.copy()
            self.var_ceiling_ = self.pooled_var_.copy()
            self.var_ref_ = self.pooled_var_.copy()
        self.n_samples_ = int(ok.sum())
        self.up_ = unit(up, "up vector")
        return self

    def predict(
        self, joints: JointArrays, points: ArrayLike, up: ArrayLike | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Predicted mean errors and variances ``(n, m, 2)`` for candidate ``points`` per posture."""
        self._check_fitted()
        origins, rot = body_frames(joints, self.up_ if up is None else up, origin=self.origin)
        x = direction_features(origins, rot, points, self.degree)
        mean = x @ self.coef_
        var = np.clip(np.exp(x @ self.spread_coef_), self.var_floor_, self.var_ceiling_)
        return mean, var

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
        """Effective distances ``(n, m)`` (module docstring) of ``points`` ``(n, m, 3)`` or ``(m, 3)``."""
        self._check_fitted()
        u = self.up_ if up is None else up
        angles, front = ray_angles(joints, [self.ray], points, u, arm=arm)
        if not correction:
            d2 = np.sum(angles**2 / self.pooled_var_, axis=-1)
        else:
            mean, var = self.predict(joints, points, u)
            d2 = np.sum((angles - mean) ** 2 / var + np.log(var / self.var_ref_), axis=-1)
        return np.where(front, np.sqrt(np.maximum(d2, 0.0)), np.inf)

    # -- persistence ---------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form (module docstring): hyper-parameters, and the learned mean and spread, in radians."""
        self._check_fitted()
        return {
            **self._header(),
            "ray": RaySpec.parse(self.ray).name,
            "degree": self.degree,
            "alpha": self.alpha,
            "spread": self.spread,
            "origin": self.origin,
            "max_error_deg": self.max_error_deg,
            "units": "radians",
            "features": "monomials of the (right, up) components of the candidate direction, body frame",
            "up": self.up_.tolist(),
            "coef": self.coef_.tolist(),
            "spread_coef": self.spread_coef_.tolist(),
            "var_floor": self.var_floor_.tolist(),
            "var_ceiling": self.var_ceiling_.tolist(),
            "var_ref": self.var_ref_.tolist(),
            "pooled_var": self.pooled_var_.tolist(),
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
            f.text("ray"),
            degree=f.integer("degree", hi=6),
            alpha=f.number("alpha", 1e-3, lo=0.0, hi=1e6),
            spread=f.flag("spread", True),
            origin=f.text("origin", "head"),
            max_error_deg=f.optional_number("max_error_deg", None, lo=0.0, hi=180.0, lo_open=True),
        )
        f.params(model._check_params)
        p = n_features(model.degree)
        model.coef_ = f.array("coef", (p, 2), bound=_BOUND)
        model.spread_coef_ = f.array("spread_coef", (p, 2), bound=_BOUND)
        model.var_floor_ = f.array("var_floor", (2,), bound=_BOUND, positive=True)
        model.var_ceiling_ = f.array("var_ceiling", (2,), bound=_BOUND, positive=True)
        model.pooled_var_ = f.array("pooled_var", (2,), bound=_BOUND, positive=True)
        model.var_ref_ = f.array("var_ref", (2,), data.get("pooled_var"), bound=_BOUND, positive=True)
        if np.any(model.var_ceiling_ < model.var_floor_):
            raise f.error("var_ceiling", "values >= var_floor", data.get("var_ceiling"))
        model.n_samples_ = f.integer("n_samples", 0)
        model.up_ = f.direction("up", [0.0, 0.0, 1.0])
        return model
