"""The paper's error model (Secs. 5 and 7): mean and spread of the angular error of one ray.

The model learns, from trials where the true target is known, the mean ``mu`` and standard deviation
``sigma`` of the target's angles (theta, psi) in the hand frame of one ray type (the angular error, see
:mod:`deixis.geometry`). At run time a candidate's angles are corrected by subtracting ``mu`` and
scored by a Mahalanobis distance.

Decision on the covariance: the paper writes ``S = diag(sigma_theta, sigma_psi)``. A covariance holds
variances, so the default here is ``diag(sigma^2)`` (``metric="mahalanobis"``), which makes ``D`` unitless
and its square chi-square distributed with 2 degrees of freedom for a Gaussian error: ``D <= 2`` then
holds 86% of true targets. ``metric="paper"`` computes the formula as printed, with angles and sigmas in
degrees: ``D = sqrt(theta^2 / sigma_theta + psi^2 / sigma_psi)``. That is the metric the paper's
``D_thresh = 2`` was tuned with; it equals the proper distance times ``sqrt(sigma / 1 deg)``, i.e. it is
looser for sigmas above one degree. ``covariance="full"`` fits the theta-psi correlation too. The
metrics themselves: :mod:`deixis.model.metric`.

Per-target statistics (``per_target=True``, the columns of the paper's Tables 1-2): the model also
learns ``mu`` and ``S`` of every reference target. Given the candidates' ids (``target_ids`` of
:meth:`AngularErrorModel.distances_batch`), each candidate that is a known target is scored with its own
statistics, the others with the pooled ones. Spreads then differ between candidates, so with the
Mahalanobis metric the distance is the effective one of :mod:`deixis.model.directional`,
``D^2 = r^T S_k^-1 r + log(det S_k / det S_ref)`` with ``S_ref`` the trial-weighted geometric mean of the
targets' covariances: ``exp(-D^2/2)`` stays proportional to the likelihood, and ``D`` keeps the paper's
scale on average. The paper's metric is used as printed, per candidate. The resolver's
``distances(pose, points)`` knows no ids and uses the pooled statistics; :meth:`for_target` makes a model
of one target's row (the paper's Sec. 8 used Target 2's).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.angles import angles_from_points
from deixis.geometry.frames import FRAMES, Frame, hand_frames
from deixis.geometry.rays import RaySpec, as_points, unit
from deixis.model.base import ErrorModel
from deixis.model.batch import JointArrays, check_fit_inputs, check_ray, left_out, ray_angles, row_labels
from deixis.model.fields import ModelFields
from deixis.model.kernel import NUMPY_MAX_POINTS, angular_distances, as_cloud, min_per_object, nearest_points
from deixis.model.metric import Metric, check_metric, mahalanobis
from deixis.model.presets import preset_row
from deixis.skeleton.pose import Pose

__all__ = ["AngularErrorModel", "TargetStats"]

_MIN_SIGMA = np.deg2rad(0.05)
#: Bounds of a file's angles (degrees): a mean error or spread beyond a half turn is not a pointing.
_MAX_DEG = 180.0


@dataclass(frozen=True)
class TargetStats:
    """Learned statistics for one reference target (or for all): radians."""

    mean: NDArray[np.float64]
    std: NDArray[np.float64]
    covariance: NDArray[np.float64]
    n_samples: int


def _stats(angles: NDArray[np.float64], full: bool) -> TargetStats:
    n = angles.shape[0]
    mean = angles.mean(axis=0)
    if n < 2:
        raise InputError(f"need at least 2 trials to estimate a spread, got {n}")
    cov = np.cov(angles, rowvar=False, ddof=1)
    std = np.sqrt(np.maximum(np.diag(cov), _MIN_SIGMA**2))
    cov = cov + np.eye(2) * _MIN_SIGMA**2 * 1e-3 if full else np.diag(std**2)
    return TargetStats(mean, std, cov, n)


def _stats_dict(s: TargetStats) -> dict[str, Any]:
    return {
        "mean_deg": np.rad2deg(s.mean).tolist(),
        "std_deg": np.rad2deg(s.std).tolist(),
        "covariance_deg2": np.rad2deg(np.rad2deg(s.covariance)).tolist(),
        "n_samples": s.n_samples,
    }


def _stats_from(f: ModelFields, *, require_covariance: bool) -> TargetStats:
    mean = np.deg2rad(f.array("mean_deg", (2,), bound=_MAX_DEG))
    std = np.deg2rad(f.array("std_deg", (2,), bound=_MAX_DEG, positive=True))
    if require_covariance or f.get("covariance_deg2", None) is not None:
        cov = np.deg2rad(np.deg2rad(f.covariance("covariance_deg2", 2, bound=_MAX_DEG**2)))
    else:
        cov = np.diag(std**2)
    return TargetStats(mean, std, cov, f.integer("n_samples", 0))


class AngularErrorModel(ErrorModel):
    """Mean and covariance of one ray's angular error (paper Sec. 5), as an estimator.

    Parameters
    ----------
    ray : str
        The ray whose errors are modelled: ``elbow-hand``, ``head-hand``, ``head-index``, ``A-B``...
    frame : {"gravity", "axis-angle"}
        Hand frame construction (see :mod:`deixis.geometry`).
    metric : {"mahalanobis", "paper"}
        Distance as explained in the module docstring.
    covariance : {"diagonal", "full"}
        Whether theta-psi correlation is learned.
    per_target : bool
        Also learn statistics per reference target (the paper's Tables 1-2 columns).

    Attributes (after ``fit``, ``fit_angles`` or ``from_preset``)
    -----------------------------------------------------------
    mean_ : ndarray of shape (2,)
        Mean (theta, psi) error, radians.
    std_ : ndarray of shape (2,)
        Standard deviations, radians.
    covariance_ : ndarray of shape (2, 2)
        Covariance, radians squared.
    n_samples_ : int
    per_target_ : dict of str to TargetStats
        Only with ``per_target=True``.
    up_ : ndarray of shape (3,)
        The training data's up (``distances_batch``'s default).
    source_, notes_
        Where the statistics come from, and what was left out.
    """

    kind: ClassVar[str] = "angular"
    _not_fitted_hint: ClassVar[str] = " or use from_preset(...)"

    def __init__(
        self,
        ray: str = "elbow-hand",
        *,
        frame: Frame = "gravity",
        metric: Metric = "mahalanobis",
        covariance: Literal["diagonal", "full"] = "diagonal",
        per_target: bool = False,
    ) -> None:
        self.ray = ray
        self.frame = frame
        self.metric = metric
        self.covariance = covariance
        self.per_target = per_target

    # -- estimator -------------------------------------------------------------------------------
    def _check_params(self) -> None:
        check_ray("ray", self.ray)
        if self.frame not in FRAMES:
            raise InputError(f"unknown hand frame {self.frame!r}; expected one of {', '.join(FRAMES)}")
        check_metric(self.metric)
        if self.covariance not in ("diagonal", "full"):
            raise InputError(f"unknown covariance {self.covariance!r}; expected 'diagonal' or 'full'")
        if not isinstance(self.per_target, bool):
            raise InputError(f"per_target must be True or False, got {self.per_target!r}")

    @property
    def rays(self) -> tuple[str, ...]:
        """The one ray, by its canonical name."""
        return (RaySpec.parse(self.ray).name,)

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

        Rows whose target is behind the hand are left out (and counted in ``notes_``); ``target_ids``
        (n,) names each row's target, needed with ``per_target=True``; ``subjects`` is not used.
        """
        self._check_params()
        js, t = check_fit_inputs(
            joints, targets, model=type(self).__name__, hint="; to fit from angles use fit_angles(angles)"
        )
        ids = None if target_ids is None else row_labels(target_ids, t.shape[0], "target ids")
        u = unit(up, "up vector")
        angles, front = ray_angles(js, [self.ray], t[:, None, :], u, arm=arm, frame=self.frame)
        a, f = angles[:, 0], front[:, 0]
        valid = f & np.all(np.isfinite(a), axis=1)
        why = left_out(a, f, None)
        if valid.sum() < 2:
            raise InputError(
                f"need at least 2 usable trials for ray {self.rays[0]!r}, got {int(valid.sum())}"
                + (f" ({why})" if why else "")
            )
        self.fit_angles(a[valid], None if ids is None else ids[valid])
        self.up_ = u
        self.source_ = f"fit on {int(valid.sum())} rows"
        if why:
            self.notes_.append(why)
        return self

    def fit_angles(self, angles: ArrayLike, target_ids: ArrayLike | None = None) -> Self:
        """Learn from angular errors ``(n_trials, 2)`` in radians (target angles in the hand frame).

        ``target_ids`` (n_trials,) names each trial's reference target; needed with ``per_target=True``.
        Rows with NaN are rejected (drop them first: they are tracking failures, not errors).
        """
        self._check_params()
        a = np.asarray(angles, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != 2:
            raise InputError(f"expected angles of shape (n_trials, 2), got {a.shape}")
        bad = ~np.all(np.isfinite(a), axis=1)
        if np.any(bad):
            raise InputError(f"angles row {int(np.flatnonzero(bad)[0])} has NaN or infinite values")
        full = self.covariance == "full"
        stats = _stats(a, full)
        per_target: dict[str, TargetStats] = {}
        if self.per_target:
            if target_ids is None:
                raise InputError("per_target=True needs the target ids of the trials")
            labels = row_labels(target_ids, a.shape[0], "target ids")
            for label in sorted(set(labels.tolist())):
                per_target[label] = _stats(a[labels == label], full)
        self.mean_, self.std_, self.covariance_, self.n_samples_ = (
            stats.mean,
            stats.std,
            stats.covariance,
            stats.n_samples,
        )
        self.per_target_ = per_target
        self.up_ = np.array([0.0, 0.0, 1.0])
        self.source_ = "fit"
        self.notes_: list[str] = []
        return self

    @classmethod
    def from_preset(cls, name: str, **params: Any) -> AngularErrorModel:
        """The paper's Tables 1-2 row ``name`` (``NI-Elbow-Hand``, ``MS-Head-Hand/T2``...)."""
        method, target, (mu_t, s_t, mu_p, s_p), notes = preset_row(name)
        ray = "elbow-hand" if "Elbow" in method else "head-hand"
        model = cls(ray, **params)
        model._check_params()
        model.mean_ = np.deg2rad([mu_t, mu_p])
        model.std_ = np.deg2rad([s_t, s_p])
        model.covariance_ = np.diag(model.std_**2)
        model.n_samples_ = 0
        model.per_target_ = {}
        model.up_ = np.array([0.0, 0.0, 1.0])
        model.source_ = f"preset {method}/{target} (paper Tables 1-2)"
        model.notes_ = notes
        return model

    def with_metric(self, metric: str) -> AngularErrorModel:
        """A copy using ``metric`` (``mahalanobis`` or ``paper``)."""
        check_metric(metric)
        return self.from_dict({**self.to_dict(), "metric": metric})

    def for_target(self, target: str) -> AngularErrorModel:
        """A model using the statistics learned for reference ``target`` (with ``per_target=True``)."""
        self._check_fitted()
        if target not in self.per_target_:
            raise InputError(
                f"no statistics for target {target!r}; have: {', '.join(self.per_target_) or 'none'}"
            )
        s = self.per_target_[target]
        data = self.to_dict()
        data.update(
            _stats_dict(s),
            per_target={},
            source=f"{self.source_}, target {target}",
        )
        return self.from_dict(data)

    # -- scoring ---------------------------------------------------------------------------------
    def distance_from_angles(self, angles: ArrayLike, *, correction: bool = True) -> NDArray[np.float64]:
        """``D`` for target angles ``(..., 2)`` in radians (paper Sec. 5), pooled statistics."""
        self._check_fitted()
        a = np.asarray(angles, dtype=np.float64)
        residual = a - self.mean_ if correction else a
        return mahalanobis(residual, self.covariance_, metric=self.metric)

    def target_angles(
        self, pose: Pose, points: ArrayLike, *, arm: str = "right"
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Angles ``(n, 2)`` of world ``points`` in this model's hand frame of ``pose``, and ``in_front``."""
        origin, rot = self._hand(pose, arm)
        return angles_from_points(as_points(points).reshape(-1, 3), origin, rot)

    def distances(
        self, pose: Pose, points: ArrayLike, *, arm: str = "right", correction: bool = True
    ) -> NDArray[np.float64]:
        """``D`` for every point ``(n_points, 3)``; ``inf`` behind the hand (pooled statistics).

        Clouds of :data:`~deixis.model.kernel.NUMPY_MAX_POINTS` points and more go through the fast kernel
        (:func:`deixis.model.kernel.angular_distances`, whose error bound its docstring states).
        """
        self._check_fitted()
        pts = as_cloud(points)
        if pts.shape[0] >= NUMPY_MAX_POINTS:
            origin, rot = self._hand(pose, arm)
            mean = self.mean_ if correction else np.zeros(2)
            return angular_distances(pts, origin, rot, mean, self.covariance_, self.metric)
        angles, front = self.target_angles(pose, pts, arm=arm)
        d = self.distance_from_angles(angles, correction=correction)
        return np.where(front, d, np.inf)

    def object_distances(
        self,
        pose: Pose,
        points: ArrayLike,
        offsets: ArrayLike,
        *,
        arm: str = "right",
        correction: bool = True,
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Each object's ``D`` (its nearest point's) and the index of that point, in one pass.

        Objects as in :class:`deixis.resolve.candidates.Candidates`: ``points`` ``(n_points, 3)`` grouped by
        object, ``offsets`` ``(n_objects + 1,)``. What :meth:`distances` followed by a per-object minimum
        gives (first point on ties; the first point of an object wholly behind the hand, whose ``D`` is
        inf), with the minimum folded into the kernel for large clouds
        (:func:`deixis.model.kernel.nearest_points`).
        """
        self._check_fitted()
        pts = as_cloud(points)
        off = np.asarray(offsets, dtype=np.int64)
        if pts.shape[0] < NUMPY_MAX_POINTS:
            return min_per_object(self.distances(pose, pts, arm=arm, correction=correction), off)
        origin, rot = self._hand(pose, arm)
        mean = self.mean_ if correction else np.zeros(2)
        return nearest_points(pts, off, origin, rot, mean, self.covariance_, self.metric)

    def _hand(self, pose: Pose, arm: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The origin and rotation of this model's hand frame of ``pose``."""
        ray = pose.ray(self.ray, arm)
        return ray.origin, hand_frames(ray.direction, pose.up, frame=self.frame, sensor_z=pose.sensor_z)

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
        """Distances ``(n, m)`` of ``points`` ``(n, m, 3)`` or ``(m, 3)``; ``inf`` behind the hand.

        With per-target statistics and the candidates' ``target_ids`` (m,), each known target is scored
        with its own statistics (module docstring).
        """
        self._check_fitted()
        u = self.up_ if up is None else up
        angles, front = ray_angles(joints, [self.ray], points, u, arm=arm, frame=self.frame)
        if target_ids is None or not self.per_target_:
            d = self.distance_from_angles(angles, correction=correction)
        else:
            d = self._per_target_distances(angles, target_ids, correction)
        return np.where(front, d, np.inf)

    def per_target_coverage(self, target_ids: Sequence[str]) -> tuple[str, ...]:
        """The candidates among ``target_ids`` that have statistics of their own."""
        self._check_fitted()
        return tuple(t for t in target_ids if t in self.per_target_)

    def _per_target_distances(
        self, angles: NDArray[np.float64], target_ids: Sequence[str], correction: bool
    ) -> NDArray[np.float64]:
        ids = [str(t) for t in target_ids]
        if len(ids) != angles.shape[-2]:
            raise InputError(f"expected {angles.shape[-2]} candidate target ids, got {len(ids)}")
        pooled = TargetStats(self.mean_, self.std_, self.covariance_, self.n_samples_)
        stats = [self.per_target_.get(t, pooled) for t in ids]
        mean = np.stack([s.mean for s in stats]) if correction else np.zeros((len(ids), 2))
        cov = np.stack([s.covariance for s in stats])
        r = angles - mean
        if self.metric == "paper":
            sigma_deg = np.rad2deg(np.sqrt(np.diagonal(cov, axis1=-2, axis2=-1)))
            out_p: NDArray[np.float64] = np.sqrt(np.sum(np.rad2deg(r) ** 2 / sigma_deg, axis=-1))
            return out_p
        d2 = np.einsum("...mi,mij,...mj->...m", r, np.linalg.inv(cov), r)
        logdet = np.linalg.slogdet(cov)[1]
        known = list(self.per_target_.values())
        weights = np.array([s.n_samples for s in known], dtype=np.float64)
        ref_logdet = np.linalg.slogdet(np.stack([s.covariance for s in known]))[1]
        ref = float(np.average(ref_logdet, weights=weights if weights.sum() > 0 else None))
        out: NDArray[np.float64] = np.sqrt(np.maximum(d2 + (logdet - ref), 0.0))
        return out

    # -- persistence -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form (module docstring): hyper-parameters, and the learned statistics in degrees."""
        self._check_fitted()
        return {
            **self._header(),
            "ray": RaySpec.parse(self.ray).name,
            "frame": self.frame,
            "metric": self.metric,
            "covariance": self.covariance,
            "units": "degrees",
            "mean_deg": np.rad2deg(self.mean_).tolist(),
            "std_deg": np.rad2deg(self.std_).tolist(),
            "covariance_deg2": np.rad2deg(np.rad2deg(self.covariance_)).tolist(),
            "n_samples": int(self.n_samples_),
            "per_target": {k: _stats_dict(s) for k, s in self.per_target_.items()},
            "up": self.up_.tolist(),
            "source": self.source_,
            "notes": list(self.notes_),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "model") -> Self:
        """Inverse of :meth:`to_dict`.

        A malformed ``data`` is a :class:`DataFormatError` naming the field (``source`` names the file).
        """
        f = ModelFields(data, source)
        f.check_units("degrees")
        per_target = f.child("per_target", {})
        model = cls(
            f.text("ray"),
            frame=f.text("frame", "gravity"),  # type: ignore[arg-type]
            metric=f.text("metric", "mahalanobis"),  # type: ignore[arg-type]
            covariance=f.text("covariance", "diagonal"),  # type: ignore[arg-type]
            per_target=bool(per_target.names()),
        )
        f.params(model._check_params)
        pooled = _stats_from(f, require_covariance=False)
        model.mean_, model.std_, model.covariance_ = pooled.mean, pooled.std, pooled.covariance
        model.n_samples_ = pooled.n_samples
        model.per_target_ = {
            k: _stats_from(per_target.child(k), require_covariance=True) for k in per_target.names()
        }
        model.up_ = f.direction("up", [0.0, 0.0, 1.0])
        model.source_ = f.text("source", "file")
        model.notes_ = f.strings("notes", [])
        return model
