"""Candidate targets: point targets and point-cloud objects, stored grouped for fast scoring.

A point target is an object with one point, so both are one type: ``points`` of shape
``(n_points, 3)`` sorted by object, and ``offsets`` of shape ``(n_objects + 1,)`` such that object ``i``
owns ``points[offsets[i]:offsets[i + 1]]``. Per-object minima are then one ``np.minimum.reduceat``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.rays import as_points

__all__ = ["Candidates"]


@dataclass(frozen=True)
class Candidates:
    """Objects to choose from. Build with :meth:`from_points` or :meth:`from_labelled_cloud`."""

    ids: tuple[str, ...]
    points: NDArray[np.float64]
    offsets: NDArray[np.int64]
    labels: tuple[str | None, ...]

    def __post_init__(self) -> None:
        pts = as_points(self.points, "candidate points").reshape(-1, 3)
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
        if not np.all(np.isfinite(pts)):
            row = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
            obj = self.ids[int(np.searchsorted(off, row, side="right") - 1)]
            raise InputError(f"object {obj!r} has a NaN or infinite point (point {row})")
        if len(self.labels) != n:
            raise InputError(f"expected {n} labels, got {len(self.labels)}")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "offsets", off)

    @classmethod
    def from_points(
        cls, ids: Sequence[str], points: ArrayLike, labels: Sequence[str | None] | None = None
    ) -> Candidates:
        """Point targets: ``ids`` and their ``points`` of shape ``(n_targets, 3)``."""
        pts = as_points(points, "target points").reshape(-1, 3)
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
            pts = as_points(pts_like, f"points of object {obj_id!r}").reshape(-1, 3)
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
        pts = as_points(points, "cloud points").reshape(-1, 3)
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

    @property
    def centroids(self) -> NDArray[np.float64]:
        """Per-object centroids, shape ``(n_objects, 3)``."""
        sums = np.add.reduceat(self.points, self.offsets[:-1], axis=0)
        out: NDArray[np.float64] = sums / np.diff(self.offsets)[:, None]
        return out

    def object_points(self, index: int) -> NDArray[np.float64]:
        """The points of object ``index``."""
        return self.points[self.offsets[index] : self.offsets[index + 1]]

    def min_per_object(self, values: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Per-object minimum of per-point ``values`` and the index (into ``points``) of that point."""
        v = np.asarray(values, dtype=np.float64)
        mins = np.minimum.reduceat(v, self.offsets[:-1])
        # Position of each minimum: first point of the object equal to its minimum.
        obj_of_point = np.repeat(np.arange(len(self.ids)), np.diff(self.offsets))
        hit = v == mins[obj_of_point]
        first = np.full(len(self.ids), -1, dtype=np.int64)
        idx = np.flatnonzero(hit)
        first[obj_of_point[idx[::-1]]] = idx[::-1]
        return mins, first
