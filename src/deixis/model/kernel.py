"""The fast scoring kernel of the angular model: ``D`` of every cloud point, fused in one pass.

:func:`angular_distances` (numba, compiled on first use and cached) and :func:`angular_distances_numpy`
(the plain reference) compute the same thing: for each point, transform to the hand frame, take
(theta, psi), subtract the mean, and return ``D`` (``inf`` behind the hand). It lives beside the model
that uses it (:class:`deixis.model.angular.AngularErrorModel`, for clouds of 4096 points and more).
Conventions: :mod:`deixis.geometry`; metrics: :mod:`deixis.model.metric`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.geometry.angles import angles_from_points
from deixis.model.metric import mahalanobis

__all__ = ["angular_distances", "angular_distances_numpy"]

_kernel: Any = None


def _compile() -> Any:
    import numba

    @numba.njit(cache=True, fastmath=False, nogil=True)  # type: ignore[untyped-decorator,unused-ignore]
    def kernel(points, origin, rot, mean, weights, paper, out):  # type: ignore[no-untyped-def]
        n = points.shape[0]
        w00, w01, w11 = weights[0], weights[1], weights[2]
        for i in range(n):
            dx = points[i, 0] - origin[0]
            dy = points[i, 1] - origin[1]
            dz = points[i, 2] - origin[2]
            x = rot[0, 0] * dx + rot[1, 0] * dy + rot[2, 0] * dz
            y = rot[0, 1] * dx + rot[1, 1] * dy + rot[2, 1] * dz
            z = rot[0, 2] * dx + rot[1, 2] * dy + rot[2, 2] * dz
            if not z > 0.0:
                out[i] = math.inf
                continue
            a = math.atan2(x, z) - mean[0]
            b = math.atan2(y, z) - mean[1]
            if paper:
                a = a * 57.29577951308232
                b = b * 57.29577951308232
                out[i] = math.sqrt(a * a * w00 + b * b * w11)
            else:
                q = a * a * w00 + 2.0 * a * b * w01 + b * b * w11
                out[i] = math.sqrt(q if q > 0.0 else 0.0)

    return kernel


def _weights(covariance: NDArray[np.float64], metric: str) -> tuple[NDArray[np.float64], bool]:
    if metric == "paper":
        sigma_deg = np.rad2deg(np.sqrt(np.diag(covariance)))
        return np.array([1.0 / sigma_deg[0], 0.0, 1.0 / sigma_deg[1]]), True
    inv = np.linalg.inv(covariance)
    return np.array([inv[0, 0], inv[0, 1], inv[1, 1]]), False


def angular_distances(
    points: NDArray[np.float64],
    origin: NDArray[np.float64],
    hand2world: NDArray[np.float64],
    mean: NDArray[np.float64],
    covariance: NDArray[np.float64],
    metric: str = "mahalanobis",
) -> NDArray[np.float64]:
    """``D`` of each point ``(n_points, 3)`` for the hand frame ``(origin, hand2world)`` (numba)."""
    global _kernel
    if _kernel is None:
        _kernel = _compile()
    w, paper = _weights(covariance, metric)
    pts = np.ascontiguousarray(points, dtype=np.float64)
    out = np.empty(pts.shape[0], dtype=np.float64)
    _kernel(
        pts,
        np.ascontiguousarray(origin, dtype=np.float64),
        np.ascontiguousarray(hand2world, dtype=np.float64),
        np.ascontiguousarray(mean, dtype=np.float64),
        w,
        paper,
        out,
    )
    return out


def angular_distances_numpy(
    points: NDArray[np.float64],
    origin: NDArray[np.float64],
    hand2world: NDArray[np.float64],
    mean: NDArray[np.float64],
    covariance: NDArray[np.float64],
    metric: str = "mahalanobis",
) -> NDArray[np.float64]:
    """The plain numpy reference of :func:`angular_distances`."""
    angles, front = angles_from_points(points, origin, hand2world)
    d = mahalanobis(angles - mean, covariance, metric=metric)
    return np.where(front, d, np.inf)
