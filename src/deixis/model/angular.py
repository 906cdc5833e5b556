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
looser for sigmas above one degree. ``covariance="full"`` fits the theta-psi correlation too.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError, NotFittedError
from deixis.geometry.angles import angles_from_points
from deixis.geometry.frames import FRAMES, Frame, hand_frames
from deixis.geometry.rays import RaySpec, as_points
from deixis.model.base import FORMAT, METRICS, register_kind, write_json_atomic
from deixis.model.presets import preset_row
from deixis.skeleton.pose import Pose

__all__ = ["AngularErrorModel", "TargetStats", "mahalanobis"]

Metric = Literal["mahalanobis", "paper"]
_MIN_SIGMA = np.deg2rad(0.05)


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


def mahalanobis(
    residuals: ArrayLike, covariance: ArrayLike, *, metric: str = "mahalanobis"
) -> NDArray[np.float64]:
    """Distances ``sqrt(r^T S^-1 r)`` of residual angles ``(..., 2)`` in radians.

    ``metric="paper"`` uses ``S = diag(sigma)`` in degrees, as printed in the paper (``covariance``'s
    diagonal gives sigma^2).
    """
    r = np.asarray(residuals, dtype=np.float64)
    cov = np.asarray(covariance, dtype=np.float64)
    if metric == "paper":
        sigma_deg = np.rad2deg(np.sqrt(np.diag(cov)))
        r_deg = np.rad2deg(r)
        out_p: NDArray[np.float64] = np.sqrt(np.sum(r_deg**2 / sigma_deg, axis=-1))
        return out_p
    if metric != "mahalanobis":
        raise InputError(f"unknown metric {metric!r}; expected one of {', '.join(METRICS)}")
    inv = np.linalg.inv(cov)
    out: NDArray[np.float64] = np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", r, inv, r), 0.0))
    return out


class AngularErrorModel:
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

    Attributes (after ``fit`` or ``from_preset``)
    -------------------------------------------
    mean_ : ndarray of shape (2,)
        Mean (theta, psi) error, radians.
    std_ : ndarray of shape (2,)
        Standard deviations, radians.
    covariance_ : ndarray of shape (2, 2)
        Covariance, radians squared.
    n_samples_ : int
    per_target_ : dict of str to TargetStats
        Only with ``per_target=True``.
    """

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
        RaySpec.parse(self.ray)
        if self.frame not in FRAMES:
            raise InputError(f"unknown hand frame {self.frame!r}; expected one of {', '.join(FRAMES)}")
        if self.metric not in METRICS:
            raise InputError(f"unknown metric {self.metric!r}; expected one of {', '.join(METRICS)}")
        if self.covariance not in ("diagonal", "full"):
            raise InputError(f"unknown covariance {self.covariance!r}; expected 'diagonal' or 'full'")

    def fit(self, angles: ArrayLike, targets: ArrayLike | None = None) -> AngularErrorModel:
        """Learn from angular errors ``(n_trials, 2)`` in radians (target angles in the hand frame).

        ``targets`` (n_trials,) names each trial's reference target; needed with ``per_target=True``.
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
        self.mean_, self.std_, self.covariance_, self.n_samples_ = (
            stats.mean,
            stats.std,
            stats.covariance,
            stats.n_samples,
        )
        self.per_target_: dict[str, TargetStats] = {}
        if self.per_target:
            if targets is None:
                raise InputError("per_target=True needs the targets of the trials")
            labels = np.asarray(targets).astype(str)
            if labels.shape != (a.shape[0],):
                raise InputError(f"expected {a.shape[0]} target labels, got shape {labels.shape}")
            for label in sorted(set(labels.tolist())):
                self.per_target_[label] = _stats(a[labels == label], full)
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
        model.source_ = f"preset {method}/{target} (paper Tables 1-2)"
        model.notes_ = notes
        return model

    def _check_fitted(self) -> None:
        if not hasattr(self, "mean_"):
            raise NotFittedError(
                "this AngularErrorModel is not fitted yet: call fit(...) or use from_preset(...)"
            )

    def with_metric(self, metric: str) -> AngularErrorModel:
        """A copy using ``metric`` (``mahalanobis`` or ``paper``)."""
        if metric not in METRICS:
            raise InputError(f"unknown metric {metric!r}; expected one of {', '.join(METRICS)}")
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
            mean_deg=np.rad2deg(s.mean).tolist(),
            std_deg=np.rad2deg(s.std).tolist(),
            covariance_deg2=np.rad2deg(np.rad2deg(s.covariance)).tolist(),
            n_samples=s.n_samples,
            per_target={},
            source=f"{self.source_}, target {target}",
        )
        return self.from_dict(data)

    # -- scoring ---------------------------------------------------------------------------------
    @property
    def rays(self) -> tuple[str, ...]:
        return (RaySpec.parse(self.ray).name,)

    def distance_from_angles(self, angles: ArrayLike, *, correction: bool = True) -> NDArray[np.float64]:
        """``D`` for target angles ``(..., 2)`` in radians (paper Sec. 5)."""
        self._check_fitted()
        a = np.asarray(angles, dtype=np.float64)
        residual = a - self.mean_ if correction else a
        return mahalanobis(residual, self.covariance_, metric=self.metric)

    def target_angles(
        self, pose: Pose, points: ArrayLike, *, arm: str = "right"
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Angles ``(n, 2)`` of world ``points`` in this model's hand frame of ``pose``, and ``in_front``."""
        ray = pose.ray(self.ray, arm)
        rot = hand_frames(ray.direction, pose.up, frame=self.frame, sensor_z=pose.sensor_z)
        return angles_from_points(as_points(points).reshape(-1, 3), ray.origin, rot)

    def distances(
        self, pose: Pose, points: ArrayLike, *, arm: str = "right", correction: bool = True
    ) -> NDArray[np.float64]:
        """``D`` for every point ``(n_points, 3)``; ``inf`` behind the hand."""
        self._check_fitted()
        pts = as_points(points).reshape(-1, 3)
        if pts.shape[0] >= 4096:
            from deixis.resolve.kernel import angular_distances

            ray = pose.ray(self.ray, arm)
            rot = hand_frames(ray.direction, pose.up, frame=self.frame, sensor_z=pose.sensor_z)
            return angular_distances(
                pts, ray.origin, rot, self.mean_ if correction else np.zeros(2), self.covariance_, self.metric
            )
        angles, front = self.target_angles(pose, pts, arm=arm)
        d = self.distance_from_angles(angles, correction=correction)
        return np.where(front, d, np.inf)

    # -- persistence -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        self._check_fitted()
        return {
            "format": FORMAT,
            "version": 1,
            "kind": "angular",
            "ray": RaySpec.parse(self.ray).name,
            "frame": self.frame,
            "metric": self.metric,
            "covariance": self.covariance,
            "units": "degrees",
            "mean_deg": np.rad2deg(self.mean_).tolist(),
            "std_deg": np.rad2deg(self.std_).tolist(),
            "covariance_deg2": np.rad2deg(np.rad2deg(self.covariance_)).tolist(),
            "n_samples": int(self.n_samples_),
            "per_target": {
                k: {
                    "mean_deg": np.rad2deg(s.mean).tolist(),
                    "std_deg": np.rad2deg(s.std).tolist(),
                    "covariance_deg2": np.rad2deg(np.rad2deg(s.covariance)).tolist(),
                    "n_samples": s.n_samples,
                }
                for k, s in self.per_target_.items()
            },
            "source": self.source_,
            "notes": list(self.notes_),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AngularErrorModel:
        """Inverse of :meth:`to_dict`."""
        model = cls(
            data["ray"],
            frame=data.get("frame", "gravity"),
            metric=data.get("metric", "mahalanobis"),
            covariance=data.get("covariance", "diagonal"),
            per_target=bool(data.get("per_target")),
        )
        model._check_params()

        def arr(value: Any, shape: tuple[int, ...], what: str) -> NDArray[np.float64]:
            out = np.deg2rad(np.asarray(value, dtype=np.float64))
            if out.shape != shape or not np.all(np.isfinite(out)):
                raise ValueError(f"{what} must be {shape} finite numbers, got {value!r}")
            return out

        model.mean_ = arr(data["mean_deg"], (2,), "mean_deg")
        model.std_ = arr(data["std_deg"], (2,), "std_deg")
        if np.any(model.std_ <= 0):
            raise ValueError(f"std_deg must be positive, got {data['std_deg']!r}")
        cov = data.get("covariance_deg2")
        model.covariance_ = (
            np.deg2rad(arr(cov, (2, 2), "covariance_deg2")) if cov is not None else np.diag(model.std_**2)
        )
        model.n_samples_ = int(data.get("n_samples", 0))
        model.per_target_ = {
            str(k): TargetStats(
                arr(v["mean_deg"], (2,), "mean_deg"),
                arr(v["std_deg"], (2,), "std_deg"),
                np.deg2rad(arr(v["covariance_deg2"], (2, 2), "covariance_deg2")),
                int(v["n_samples"]),
            )
            for k, v in (data.get("per_target") or {}).items()
        }
        model.source_ = str(data.get("source", "file"))
        model.notes_ = [str(n) for n in data.get("notes", [])]
        return model

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the model as JSON (atomically)."""
        write_json_atomic(path, self.to_dict())

    def __repr__(self) -> str:
        fitted = ""
        if hasattr(self, "mean_"):
            mu = np.rad2deg(self.mean_)
            sd = np.rad2deg(self.std_)
            fitted = f", mean_deg=({mu[0]:.1f}, {mu[1]:.1f}), std_deg=({sd[0]:.1f}, {sd[1]:.1f})"
        return f"AngularErrorModel(ray={self.ray!r}, frame={self.frame!r}, metric={self.metric!r}{fitted})"


register_kind("angular", AngularErrorModel.from_dict)
