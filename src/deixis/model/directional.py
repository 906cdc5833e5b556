"""A direction-dependent error model: the paper's stated future work (Sec. 7.2).

The paper observes that the angular error "changes significantly with the target location" and
proposes to "parameterize any angular correction". :class:`DirectionalErrorModel` does that for one
ray: the mean error ``mu(u)`` and its spread ``sigma(u)`` are smooth functions of the candidate's
direction ``u`` seen from the person, so each candidate gets its own correction and its own spread,
including targets never seen in training.

Body-centred frame (:func:`body_frames`)
    Origin at the head (the ``origin`` joint); ``up`` the world's up; ``right`` the horizontal
    component of ``right_shoulder - left_shoulder``; ``forward = up x right``. It turns with the
    person, so the model does not depend on where the sensor is.
Features (:func:`direction_features`)
    The candidate's unit direction from the origin in that frame, ``(f, r, v)`` (forward, right, up
    components), and every monomial of ``(r, v)`` up to ``degree``: ``1, r, v, r^2, r v, v^2, ...``.
    Polynomials of the components of a unit vector span the same space as real spherical harmonics of
    the same degree, without wrap-around at +-180 degrees of azimuth.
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

The batched helpers here (:func:`body_frames`, :func:`direction_features`, :func:`ray_angles`) are
shared by :mod:`deixis.model.fused` and :mod:`deixis.model.adaptive`. Conventions:
:mod:`deixis.geometry`.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import GeometryError, InputError, NotFittedError
from deixis.geometry.angles import angles_from_points
from deixis.geometry.frames import hand_frames
from deixis.geometry.rays import RaySpec, as_points, unit
from deixis.model.base import FORMAT, register_kind, write_json_atomic
from deixis.skeleton.joints import Joint, arm_joint
from deixis.skeleton.pose import Pose

__all__ = [
    "DirectionalErrorModel",
    "JointArrays",
    "body_frames",
    "direction_features",
    "joints_of_pose",
    "n_features",
    "ray_angles",
    "ridge",
    "training_rows",
]

#: Joint positions of a batch of postures: joint -> array of shape (n_poses, 3).
JointArrays = Mapping[Joint, NDArray[np.float64]]

_LOG_CHI2_1 = -1.2704  # E[log X] for X ~ chi^2 with 1 degree of freedom


def joints_of_pose(pose: Pose) -> dict[Joint, NDArray[np.float64]]:
    """A single :class:`Pose` as a batch of one: joint -> ``(1, 3)``."""
    return {j: np.asarray(p, dtype=np.float64)[None, :] for j, p in pose.joints.items()}


def _joint(joints: JointArrays, name: str, arm: str) -> NDArray[np.float64]:
    joint = arm_joint(name, arm)
    if joint not in joints:
        raise InputError(
            f"joint {joint.value!r} is missing (have: {', '.join(sorted(j.value for j in joints)) or 'none'})"
        )
    return np.asarray(joints[joint], dtype=np.float64).reshape(-1, 3)


def body_frames(
    joints: JointArrays, up: ArrayLike = (0.0, 0.0, 1.0), *, origin: str = "head"
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Body-centred frames of a batch of postures: ``(origins (n, 3), body2world (n, 3, 3))``.

    The rotation's columns are forward, right, up (see the module docstring). Needs both shoulders
    and the ``origin`` joint.
    """
    u = unit(up, "up vector")
    o = _joint(joints, origin, "right")
    right = _joint(joints, "right_shoulder", "right") - _joint(joints, "left_shoulder", "right")
    right = right - (right @ u)[:, None] * u
    norm = np.linalg.norm(right, axis=1)
    if np.any(norm < 1e-6):
        raise GeometryError("the shoulders are on one vertical line: cannot tell the body's facing")
    right = right / norm[:, None]
    forward = np.cross(np.broadcast_to(u, right.shape), right)
    rot = np.stack([forward, right, np.broadcast_to(u, right.shape)], axis=-1)
    return o, rot


def n_features(degree: int) -> int:
    """Number of features of :func:`direction_features` for ``degree``."""
    return (degree + 1) * (degree + 2) // 2


def direction_features(
    origins: NDArray[np.float64], body2world: NDArray[np.float64], points: ArrayLike, degree: int
) -> NDArray[np.float64]:
    """Features ``(n, m, n_features)`` of points ``(n, m, 3)`` (or ``(m, 3)``, shared) per posture.

    ``1, r, v, r^2, r v, v^2, ...``: monomials of the right and up components of the unit direction
    from each posture's origin, in its body frame.
    """
    if degree < 0:
        raise InputError(f"degree must be >= 0, got {degree}")
    p = as_points(points)
    if p.ndim == 2:
        p = np.broadcast_to(p, (origins.shape[0], *p.shape))
    v = p - origins[:, None, :]
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    v = v / np.where(norm > 1e-12, norm, 1.0)
    local = np.einsum("nmj,njk->nmk", v, body2world)  # forward, right, up components
    base = [local[..., 1], local[..., 2]]
    cols = [np.ones(local.shape[:-1])]
    for d in range(1, degree + 1):
        for combo in itertools.combinations_with_replacement(range(2), d):
            cols.append(np.prod([base[i] for i in combo], axis=0))
    return np.stack(cols, axis=-1)


def ray_angles(
    joints: JointArrays,
    rays: Sequence[str],
    points: ArrayLike,
    up: ArrayLike = (0.0, 0.0, 1.0),
    *,
    arm: str = "right",
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Angles of points in the gravity hand frames of several rays, batched over postures.

    Parameters
    ----------
    joints : mapping of Joint to array of shape (n, 3)
    rays : sequence of str
        Ray names (``elbow-hand``, ``head-index``, ``shoulder-index``...).
    points : array-like of shape (n, m, 3) or (m, 3)
        Candidates per posture (or shared).

    Returns
    -------
    angles : ndarray of shape (n, m, 2 * n_rays)
        ``(theta, psi)`` of every ray, stacked in ``rays`` order, radians.
    front : ndarray of shape (n, m)
        True where the point is in front of the hand for every ray (and every ray is non-degenerate).
    """
    p = as_points(points)
    out = []
    front = None
    for name in rays:
        rs = RaySpec.parse(name)
        start = _joint(joints, rs.from_joint, arm)
        origin = _joint(joints, rs.to_joint, arm)
        d = origin - start
        length = np.linalg.norm(d, axis=1)
        ok = length >= 1e-3
        d = np.where(ok[:, None], d, np.array([1.0, 0.0, 0.0]))
        rot = hand_frames(d, up)
        pts = p if p.ndim == 3 else np.broadcast_to(p, (origin.shape[0], *p.shape))
        a, f = angles_from_points(pts, origin, rot)
        f = f & ok[:, None]
        out.append(a)
        front = f if front is None else front & f
    if front is None:
        raise InputError("no rays given")
    return np.concatenate(out, axis=-1), front


def ridge(x: NDArray[np.float64], y: NDArray[np.float64], alpha: float) -> NDArray[np.float64]:
    """Ridge coefficients ``(n_features, n_outputs)``; the first (constant) feature is not penalised."""
    p = x.shape[1]
    pen = np.eye(p) * alpha * x.shape[0]
    pen[0, 0] = 0.0
    try:
        coef: NDArray[np.float64] = np.linalg.solve(x.T @ x + pen, x.T @ y)
    except np.linalg.LinAlgError:
        coef = np.linalg.lstsq(x.T @ x + pen, x.T @ y, rcond=None)[0]
    return coef


def training_rows(
    angles: NDArray[np.float64], front: NDArray[np.bool_], max_error_deg: float | None
) -> NDArray[np.bool_]:
    """Rows usable for fitting: finite, in front of the hand, and (optionally) error within a bound."""
    ok: NDArray[np.bool_] = front & np.all(np.isfinite(angles), axis=-1)
    if max_error_deg is not None:
        ok &= np.all(np.abs(angles) <= np.deg2rad(max_error_deg), axis=-1)
    return ok


def _check_fit_inputs(
    joints: JointArrays, targets: ArrayLike
) -> tuple[dict[Joint, NDArray[np.float64]], NDArray[np.float64]]:
    t = as_points(targets, "targets").reshape(-1, 3)
    js = {}
    for j, p in joints.items():
        arr = np.asarray(p, dtype=np.float64)
        if arr.shape != t.shape:
            raise InputError(f"joint {j.value!r}: expected shape {t.shape} like the targets, got {arr.shape}")
        js[j] = arr
    return js, t


def check_ray_params(
    what: str, rays: Sequence[str], degree: object, max_degree: int, shrinkage: float
) -> None:
    """Validate what the multi-ray models share: at least one ray, all distinct, an integer degree in
    ``0..max_degree`` and a shrinkage in [0, 1]. ``what`` names the model in the message."""
    if not rays:
        raise InputError(f"{what} needs at least one ray")
    names = [RaySpec.parse(r).name for r in rays]
    if len(set(names)) != len(names):
        raise InputError(f"rays must be distinct, got {names}")
    if not isinstance(degree, int) or not 0 <= degree <= max_degree:
        raise InputError(f"degree must be an integer in 0..{max_degree}, got {degree!r}")
    if not 0 <= shrinkage <= 1:
        raise InputError(f"shrinkage must be in [0, 1], got {shrinkage}")


class BatchDistances:
    """The resolver's ``distances(pose, points)`` for models that score batches of trials.

    A model defines ``distances_batch(joints, points, *, up, arm, correction)`` over ``(n, m, 3)`` points
    for ``n`` trials; one pose is a batch of one.
    """

    def distances_batch(
        self,
        joints: JointArrays,
        points: ArrayLike,
        *,
        up: ArrayLike | None = None,
        arm: str = "right",
        correction: bool = True,
    ) -> NDArray[np.float64]:
        raise NotImplementedError

    def distances(
        self, pose: Pose, points: ArrayLike, *, arm: str = "right", correction: bool = True
    ) -> NDArray[np.float64]:
        """``D`` for every point ``(n_points, 3)`` (the resolver's interface); ``inf`` behind a hand."""
        pts = as_points(points).reshape(-1, 3)
        out: NDArray[np.float64] = self.distances_batch(
            joints_of_pose(pose), pts, up=pose.up, arm=arm, correction=correction
        )[0]
        return out


class DirectionalErrorModel(BatchDistances):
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
    """

    kind = "directional"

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
        RaySpec.parse(self.ray)
        if not isinstance(self.degree, int) or not 0 <= self.degree <= 6:
            raise InputError(f"degree must be an integer in 0..6, got {self.degree!r}")
        if not (np.isfinite(self.alpha) and self.alpha >= 0):
            raise InputError(f"alpha must be >= 0, got {self.alpha}")

    @property
    def rays(self) -> tuple[str, ...]:
        return (RaySpec.parse(self.ray).name,)

    @property
    def dof(self) -> int:
        """Dimensions of the residual (the chi-square degrees of freedom of ``D^2``)."""
        return 2

    def fit(
        self,
        joints: JointArrays,
        targets: ArrayLike,
        *,
        up: ArrayLike = (0.0, 0.0, 1.0),
        arm: str = "right",
        subjects: ArrayLike | None = None,
    ) -> DirectionalErrorModel:
        """Learn from postures ``joints`` (joint -> ``(n, 3)``) pointing at ``targets`` ``(n, 3)``.

        ``subjects`` is accepted for symmetry with :class:`~deixis.model.adaptive.AdaptiveErrorModel`
        and ignored.
        """
        self._check_params()
        js, t = _check_fit_inputs(joints, targets)
        angles, front = ray_angles(js, [self.ray], t[:, None, :], up, arm=arm)
        a, f = angles[:, 0], front[:, 0]
        ok = training_rows(a, f, self.max_error_deg)
        n_feat = n_features(self.degree)
        if ok.sum() < max(2 * n_feat, 3):
            raise InputError(
                f"need at least {max(2 * n_feat, 3)} usable trials for degree {self.degree}, "
                f"got {int(ok.sum())}"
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

    def _check_fitted(self) -> None:
        if not hasattr(self, "coef_"):
            raise NotFittedError("this DirectionalErrorModel is not fitted yet: call fit(...) first")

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
        self._check_fitted()
        return {
            "format": FORMAT,
            "version": 1,
            "kind": self.kind,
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
    def from_dict(cls, data: dict[str, Any]) -> DirectionalErrorModel:
        """Inverse of :meth:`to_dict`."""
        model = cls(
            data["ray"],
            degree=int(data["degree"]),
            alpha=float(data.get("alpha", 1e-3)),
            spread=bool(data.get("spread", True)),
            origin=str(data.get("origin", "head")),
            max_error_deg=data.get("max_error_deg"),
        )
        model._check_params()
        p = n_features(model.degree)
        model.coef_ = _array(data["coef"], (p, 2), "coef")
        model.spread_coef_ = _array(data["spread_coef"], (p, 2), "spread_coef")
        model.var_floor_ = _array(data["var_floor"], (2,), "var_floor")
        model.var_ceiling_ = _array(data["var_ceiling"], (2,), "var_ceiling")
        model.pooled_var_ = _array(data["pooled_var"], (2,), "pooled_var")
        model.var_ref_ = _array(data.get("var_ref", data["pooled_var"]), (2,), "var_ref")
        if np.any(model.var_floor_ <= 0) or np.any(model.var_ceiling_ < model.var_floor_):
            raise ValueError("var_floor must be positive and var_ceiling >= var_floor")
        model.n_samples_ = int(data.get("n_samples", 0))
        model.up_ = unit(data.get("up", (0.0, 0.0, 1.0)), "up vector")
        return model

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the model as JSON (atomically)."""
        write_json_atomic(path, self.to_dict())

    def __repr__(self) -> str:
        return f"DirectionalErrorModel(ray={self.ray!r}, degree={self.degree}, spread={self.spread})"


def _array(value: Any, shape: tuple[int, ...], what: str) -> NDArray[np.float64]:
    out = np.asarray(value, dtype=np.float64)
    if out.shape != shape or not np.all(np.isfinite(out)):
        raise ValueError(f"{what} must be {shape} finite numbers")
    return out


register_kind("directional", DirectionalErrorModel.from_dict)
