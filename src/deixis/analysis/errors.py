"""Error analysis of labelled pointing trials (paper Sec. 7): Euclidean and angular errors.

Euclidean error (Sec. 7.1, Figure 5)
    The paper intersects each ray with the planar surface its target lies on (tables, a wall). Targets
    that float in space (ATHCC's VR targets) lie on no surface, so we use the plane through the target
    perpendicular to the line of sight from the viewer (the ``head`` joint if recorded, else the ray's
    origin) to the target: the plane the person sees the target in. Intersections are expressed in that
    plane's 2-D frame with the target at the origin: ``u`` horizontal to the viewer's right, ``v``
    upwards (``u = normalize(n x up)``, ``v = u x n`` with ``n`` the line of sight). Rays parallel to the
    plane or hitting it behind their origin give NaN. :func:`sphere_hits` answers the ray-target-sphere
    question when the targets' radius is known.
Angular error (Sec. 7.2, Tables 1-2, Figure 6)
    The target's (theta, psi) in the ray's hand frame (:mod:`deixis.geometry`): zero for a perfect
    gesture; mean and standard deviation per target and over all targets (:func:`angular_statistics`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.data.trials import TrialsDataset
from deixis.errors import InputError
from deixis.geometry.angles import angles_from_points
from deixis.geometry.frames import Frame, hand_frames
from deixis.geometry.rays import RaySpec, as_points
from deixis.skeleton.joints import Joint

__all__ = [
    "AngularStats",
    "SightPlaneHits",
    "angular_errors",
    "angular_statistics",
    "perpendicular_distances",
    "sight_plane_intersections",
    "sphere_hits",
]


def angular_errors(
    dataset: TrialsDataset, ray: str, *, frame: Frame = "gravity"
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Angular errors ``(n_rows, 2)`` (theta, psi, radians) of every row's target, and ``valid (n_rows,)``.

    ``valid`` is False for a degenerate ray or a target behind the hand (angles then NaN).
    """
    origin, direction, ok = dataset.ray_arrays(ray)
    safe = np.where(ok[:, None], direction, np.array([1.0, 0.0, 0.0]))
    rot = hand_frames(safe, dataset.up, frame=frame)
    angles, front = angles_from_points(dataset.target_positions()[:, None, :], origin, rot)
    valid = ok & front[:, 0]
    return np.where(valid[:, None], angles[:, 0], np.nan), valid


def perpendicular_distances(
    origins: ArrayLike, directions: ArrayLike, points: ArrayLike
) -> NDArray[np.float64]:
    """Distances ``(n, m)`` of points ``(m, 3)`` or ``(n, m, 3)`` to rays ``(n, 3)``; ``inf`` behind."""
    o = as_points(origins, "ray origins").reshape(-1, 3)
    d = as_points(directions, "ray directions").reshape(-1, 3)
    p = as_points(points)
    v = (p if p.ndim == 3 else p[None]) - o[:, None, :]
    along = np.einsum("nmj,nj->nm", v, d)
    perp = np.linalg.norm(v - along[..., None] * d[:, None, :], axis=-1)
    return np.where(along > 0, perp, np.inf)


@dataclass(frozen=True)
class SightPlaneHits:
    """Ray intersections with the per-row sight planes (module docstring).

    ``points (n, 3)`` world intersections, ``uv (n, 2)`` metres in the plane frame (target at 0),
    ``valid (n,)``.
    """

    points: NDArray[np.float64]
    uv: NDArray[np.float64]
    valid: NDArray[np.bool_]

    @property
    def distance(self) -> NDArray[np.float64]:
        """Euclidean error in the plane, metres ``(n,)`` (NaN where invalid)."""
        out: NDArray[np.float64] = np.linalg.norm(self.uv, axis=1)
        return out


def sight_plane_intersections(
    dataset: TrialsDataset, ray: str, *, viewer: str | None = "head"
) -> SightPlaneHits:
    """Intersect every row's ray with the plane through its target facing the viewer (module docstring)."""
    origin, direction, ok = dataset.ray_arrays(ray)
    target = dataset.target_positions()
    eye = dataset.joints[Joint(viewer)] if viewer is not None and Joint(viewer) in dataset.joints else origin
    n = target - eye
    norm = np.linalg.norm(n, axis=1)
    if np.any(norm < 1e-9):
        raise InputError("a target coincides with the viewer: no line of sight")
    n = n / norm[:, None]
    up = dataset.up
    u = np.cross(n, up)
    unorm = np.linalg.norm(u, axis=1)
    ref = np.cross(n, np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0]))
    u = np.where(unorm[:, None] > 1e-9, u / np.where(unorm > 1e-9, unorm, 1.0)[:, None], ref)
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(u, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        denom = np.einsum("ij,ij->i", direction, n)
        t = np.einsum("ij,ij->i", target - origin, n) / denom
    valid = ok & np.isfinite(t) & (np.abs(denom) > 1e-9) & (t > 0)
    hit = origin + np.where(valid, t, np.nan)[:, None] * direction
    rel = hit - target
    uv = np.stack([np.einsum("ij,ij->i", rel, u), np.einsum("ij,ij->i", rel, v)], axis=1)
    return SightPlaneHits(hit, uv, valid)


def sphere_hits(dataset: TrialsDataset, ray: str, radius: float | None = None) -> NDArray[np.bool_]:
    """Whether each row's ray passes through its target's sphere (``radius`` or the dataset's radii)."""
    origin, direction, ok = dataset.ray_arrays(ray)
    if radius is None:
        if not dataset.radius:
            raise InputError("the dataset gives no target radius: pass radius=...")
        r = np.array([dataset.radius.get(str(t), np.nan) for t in dataset.target])
    else:
        r = np.full(dataset.n_rows, float(radius))
    safe = np.where(ok[:, None], direction, np.array([1.0, 0.0, 0.0]))
    d = perpendicular_distances(origin, safe, dataset.target_positions()[:, None, :])[:, 0]
    out: NDArray[np.bool_] = ok & (d <= r)
    return out


@dataclass(frozen=True)
class AngularStats:
    """Mean and standard deviation of (theta, psi) errors, degrees, for one method and target."""

    method: str
    target: str
    mean_deg: tuple[float, float]
    std_deg: tuple[float, float]
    n: int
    n_invalid: int


def angular_statistics(
    dataset: TrialsDataset, rays: Sequence[str], *, frame: Frame = "gravity"
) -> list[AngularStats]:
    """Tables 1-2: per ray, per target (in ``dataset.target_ids`` order) and ``ALL``, mean and sd.

    Rows whose target is behind the hand are left out and counted in ``n_invalid``.
    """
    out = []
    for ray in rays:
        name = RaySpec.parse(ray).name
        angles, valid = angular_errors(dataset, ray, frame=frame)
        deg = np.rad2deg(angles)
        groups = [(t, dataset.target == t) for t in dataset.target_ids]
        groups.append(("ALL", np.ones(dataset.n_rows, dtype=bool)))
        for label, rows in groups:
            use = rows & valid
            k = int(use.sum())
            if k == 0:
                mean = (float("nan"), float("nan"))
                std = (float("nan"), float("nan"))
            else:
                m = deg[use].mean(axis=0)
                s = deg[use].std(axis=0, ddof=1) if k > 1 else np.full(2, np.nan)
                mean = (float(m[0]), float(m[1]))
                std = (float(s[0]), float(s[1]))
            out.append(AngularStats(name, label, mean, std, k, int((rows & ~valid).sum())))
    return out
