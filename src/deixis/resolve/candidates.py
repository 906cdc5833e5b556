"""Candidate targets: point targets and point-cloud objects, stored grouped for fast scoring.

A point target is an object with one point, so both are one type: ``points`` of shape
``(n_points, 3)`` sorted by object, and ``offsets`` of shape ``(n_objects + 1,)`` such that object ``i``
owns ``points[offsets[i]:offsets[i + 1]]``. Per-object minima are then one ``np.minimum.reduceat``, or,
for a model that offers it, part of the scoring pass (:meth:`Candidates.nearest`).

Points are float64, except that float32 points (a perception cloud's) stay float32: scoring reads them
as they are, and copying 300,000 points into float64 costs more than scoring them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.rays import as_points
from deixis.model.base import PointingModel
from deixis.model.kernel import min_per_object
from deixis.skeleton.pose import Pose

__all__ = ["Candidates"]


@dataclass(frozen=True)
class Candidates:
    """Objects to choose from. Build with :meth:`from_points` or :meth:`from_labelled_cloud`.

    ``known_centroids`` ``(n_objects, 3)``: the objects' centroids when the caller has them already (a
    segmented scene does); otherwise :attr:`centroids` computes them once, when first asked.
    """

    ids: tuple[str, ...]
    points: NDArray[np.floating[Any]]
    offsets: NDArray[np.int64]
    labels: tuple[str | None, ...]
    known_centroids: NDArray[np.float64] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = _points(self.points, "candidate points")
        off = np.asarray(self.offsets, dtype=np.int64)
        n = len(self.ids)
        if n == 0:
            raise InputError("no candidates: need at least one target or object")
        if len(set(self.ids)) != n:
            dup = next(i for i in self.ids if self.ids.count(i) > 1)
            raise InputError(f"candidate id {dup!r} appears more than once")
        if off.shape != (n + 1,) or off[0] != 0 or off[-1] != pts.shape[0]:
            raise InputError(f"offsets must have shape ({n + 1},) from 0 to {pts.shape[0]}, got {off.shape}")
        sizes = np.diff(off)
        if np.any(sizes <= 0):
            raise InputError(f"object {self.ids[int(np.flatnonzero(sizes <= 0)[0])]!r} has no points")
        if not np.isfinite(pts.sum()) and not np.all(np.isfinite(pts)):
            row = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
            obj = self.ids[int(np.searchsorted(off, row, side="right") - 1)]
            raise InputError(f"object {obj!r} has a NaN or infinite point (point {row})")
        if len(self.labels) != n:
            raise InputError(f"expected {n} labels, got {len(self.labels)}")
        if self.known_centroids is not None:
            cen = np.asarray(self.known_centroids, dtype=np.float64)
            if cen.shape != (n, 3) or not np.all(np.isfinite(cen)):
                raise InputError(f"expected {n} finite centroids of shape ({n}, 3), got {cen.shape}")
            object.__setattr__(self, "known_centroids", cen)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "offsets", off)

    @classmethod
    def from_points(
        cls, ids: Sequence[str], points: ArrayLike, labels: Sequence[str | None] | None = None
    ) -> Candidates:
        """Point targets: ``ids`` and their ``points`` of shape ``(n_targets, 3)``."""
        pts = _points(points, "target points")
        if pts.shape[0] != len(ids):
            raise InputError(f"expected {len(ids)} target points, got {pts.shape[0]}")
        bad = ~np.all(np.isfinite(pts), axis=1)
        if np.any(bad):
            raise InputError(f"target {ids[int(np.flatnonzero(bad)[0])]!r} has a NaN or infinite coordinate")
        return cls(
            tuple(str(i) for i in ids),
            pts,
            np.arange(len(ids) + 1, dtype=np.int64),
            tuple(labels) if labels is not None else (None,) * len(ids),
        )

    @classmethod
    def from_objects(
        cls,
        objects: Sequence[tuple[str, ArrayLike]],
        labels: Sequence[str | None] | None = None,
    ) -> Candidates:
        """Objects given as ``[(id, points of shape (n_i, 3)), ...]``; NaN points are dropped."""
        chunks = []
        sizes = []
        for obj_id, pts_like in objects:
            pts = _points(pts_like, f"points of object {obj_id!r}")
            if not np.isfinite(pts.sum()):
                pts = pts[np.all(np.isfinite(pts), axis=1)]
            if pts.shape[0] == 0:
                raise InputError(f"object {obj_id!r} has no valid points")
            chunks.append(pts)
            sizes.append(pts.shape[0])
        if not chunks:
            raise InputError("no candidates: need at least one target or object")
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        return cls(
            tuple(str(o[0]) for o in objects),
            np.concatenate(chunks),
            offsets,
            tuple(labels) if labels is not None else (None,) * len(objects),
        )

    @classmethod
    def from_labelled_cloud(
        cls,
        points: ArrayLike,
        point_ids: ArrayLike,
        labels: dict[str, str] | None = None,
        *,
        ignore: Sequence[str] = ("", "-1", "background"),
    ) -> Candidates:
        """A cloud ``(n_points, 3)`` with per-point object ids; ``ignore`` ids and NaN points are dropped."""
        pts = _points(points, "cloud points")
        ids = np.asarray(point_ids).astype(str).reshape(-1)
        if ids.shape[0] != pts.shape[0]:
            raise InputError(f"expected one object id per point ({pts.shape[0]}), got {ids.shape[0]}")
        keep = np.all(np.isfinite(pts), axis=1) & ~np.isin(ids, list(ignore))
        pts, ids = pts[keep], ids[keep]
        if pts.shape[0] == 0:
            raise InputError("the cloud has no labelled object points")
        order = np.argsort(ids, kind="stable")
        ids_sorted = ids[order]
        unique, starts = np.unique(ids_sorted, return_index=True)
        offsets = np.concatenate([starts, [ids_sorted.shape[0]]]).astype(np.int64)
        names = tuple(str(u) for u in unique)
        lab = tuple((labels or {}).get(n) for n in names)
        return cls(names, pts[order], offsets, lab)

    def __len__(self) -> int:
        return len(self.ids)

    @cached_property
    def centroids(self) -> NDArray[np.float64]:
        """Per-object centroids ``(n_objects, 3)``: ``known_centroids`` if given, else computed once."""
        if self.known_centroids is not None:
            return self.known_centroids
        out = np.empty((len(self.ids), 3))
        for i in range(len(self.ids)):
            pts = self.object_points(i).astype(np.float64, copy=False)
            out[i] = np.ones(pts.shape[0]) @ pts / pts.shape[0]  # BLAS, not a strided reduction
        return out

    def object_points(self, index: int) -> NDArray[np.floating[Any]]:
        """The points of object ``index``."""
        return self.points[self.offsets[index] : self.offsets[index + 1]]

    def min_per_object(self, values: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Per-object minimum of per-point ``values`` and the index (into ``points``) of that point.

        The first point of the object that has the minimum (of an object whose values are all inf, its
        first point).
        """
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (self.points.shape[0],):
            raise InputError(f"expected one value per point ({self.points.shape[0]}), got shape {v.shape}")
        return min_per_object(v, self.offsets)

    def nearest(
        self, model: PointingModel, pose: Pose, *, arm: str = "right", correction: bool = True
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Each object's distance ``D`` under ``model`` (its nearest point's) and the index of that point.

        :meth:`min_per_object` of the model's per-point distances; a model with an ``object_distances``
        method (the angular model, whose kernel folds the minimum into the scoring pass) is asked for
        the same directly.
        """
        fused = getattr(model, "object_distances", None)
        if fused is not None:
            dist, where = fused(pose, self.points, self.offsets, arm=arm, correction=correction)
            return np.asarray(dist, dtype=np.float64), np.asarray(where, dtype=np.int64)
        return self.min_per_object(model.distances(pose, self.points, arm=arm, correction=correction))


def _points(value: ArrayLike, name: str) -> NDArray[np.floating[Any]]:
    """``value`` as points ``(n, 3)``: a float32 array as it is, anything else as float64."""
    if isinstance(value, np.ndarray) and value.dtype == np.float32:
        if value.ndim == 0 or value.shape[-1] != 3:
            raise InputError(f"expected {name} of shape (..., 3), got {value.shape}")
        return value.reshape(-1, 3)
    return as_points(value, name).reshape(-1, 3)
