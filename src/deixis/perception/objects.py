"""What perception hands to the resolver: the supporting plane and the objects standing on it.

A :class:`Scene` stores all object points in one array grouped by object (``points[offsets[i]:
offsets[i + 1]]`` belong to object ``i``), the layout :class:`deixis.resolve.Candidates` uses, so
:meth:`Scene.to_candidates` copies nothing. Each :class:`SceneObject` is a view on it with its centroid,
3D extent and pixel bounding box.

Extent frame: ``extent = (width, depth, height)`` are the sizes of the object's bounding box in a frame
aligned with the plane: ``u`` is the camera's x axis projected onto the plane, ``v = n × u`` and ``n``
the plane's normal (up). ``height`` is the top of the object above the plane. Without a plane the
camera's axes are used and ``height`` is NaN.

Segments that are not objects (too large, too tall, floating above the plane: a person, a sofa, a wall)
are kept as :class:`RejectedSegment` summaries with the reason, not their points.

File format (``scene.npz``, :meth:`Scene.save`/:meth:`Scene.load`): numpy's npz, no pickles:
``format = "deixis.scene"``, ``version = 1``, the grouped ``points`` (float32, metres), ``offsets``,
``pixels`` (flat pixel indices, or an empty array for unorganized clouds), optional ``colors``,
per-object ``object_ids``/``object_labels``/``centroids``/``extents``/``heights``/``bboxes``, the
``plane`` ``(nx, ny, nz, d)`` (NaN without one), ``image_shape``, ``intrinsics``
``(fx, fy, cx, cy, w, h)`` and the rejected segments. It also holds a per-point object id ``ids`` and
``name_ids``/``names`` for the labels: the labelled-cloud layout ``deixis resolve --objects`` reads,
so a segmented scene can be passed to it as is. :meth:`Scene.write_cloud` writes PLY/PCD with a
per-point ``object`` field.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError
from deixis.geometry.planes import Plane
from deixis.geometry.rays import cross3
from deixis.perception.intrinsics import Intrinsics

__all__ = ["FORMAT", "RejectedSegment", "Scene", "SceneObject", "plane_frame"]

FORMAT = "deixis.scene"
BBox = tuple[int, int, int, int]


def plane_frame(plane: Plane | None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rows ``(u, v, n)`` of the plane-aligned frame (module docstring) and its origin on the plane."""
    if plane is None:
        return np.eye(3), np.zeros(3)
    n = plane.normal
    u = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(u) < 1e-6:  # the plane is perpendicular to the camera's x axis
        u = np.array([0.0, 0.0, 1.0]) - n[2] * n
    u /= np.linalg.norm(u)
    v = cross3(n.tolist(), u.tolist())  # n x u, as np.cross computes it
    return np.array([u, v, n]), -plane.offset * n


@dataclass(frozen=True)
class SceneObject:
    """One object: its points, centroid, extent, height and pixel box.

    ``points`` ``(n_points, 3)`` (camera frame, metres), centroid, extent ``(width, depth, height)`` (see the
    module docstring), ``height`` of its top above the plane, and pixel ``bbox``
    ``(u_min, v_min, u_max, v_max)`` inclusive (None for unorganized clouds).
    """

    id: str
    points: NDArray[np.float32]
    centroid: NDArray[np.float64]
    extent: NDArray[np.float64]
    height: float
    bbox: BBox | None = None
    label: str | None = None

    @property
    def n_points(self) -> int:
        """The number of points."""
        return int(self.points.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """The JSON form without the points: centroid, extent and height in metres (5 decimals), bbox."""
        return {
            "id": self.id,
            "label": self.label,
            "n_points": self.n_points,
            "centroid": [round(float(v), 5) for v in self.centroid],
            "extent": [round(float(v), 5) for v in self.extent],
            "height": None if not np.isfinite(self.height) else round(float(self.height), 5),
            "bbox": list(self.bbox) if self.bbox is not None else None,
        }


@dataclass(frozen=True)
class RejectedSegment:
    """A segment that is not an object, and why (``too large``, ``too tall``, ``not on the plane``...)."""

    n_points: int
    centroid: tuple[float, float, float]
    extent: tuple[float, float, float]
    height: float
    bbox: BBox | None
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: centroid, extent, height in metres (4 decimals; non-finite: null), bbox, reason."""

        def num(v: float) -> float | None:
            return round(v, 4) if np.isfinite(v) else None

        return {
            "n_points": self.n_points,
            "centroid": [num(v) for v in self.centroid],
            "extent": [num(v) for v in self.extent],
            "height": num(self.height),
            "bbox": list(self.bbox) if self.bbox is not None else None,
            "reason": self.reason,
        }


def _object_stats(
    pts: NDArray[np.float32],
    off: NDArray[np.int64],
    plane: Plane | None,
    pix: NDArray[np.int64] | None,
    image_shape: tuple[int, int] | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.int64] | None]:
    n = off.shape[0] - 1
    rows, origin = plane_frame(plane)
    centroids = np.zeros((n, 3))
    extents = np.zeros((n, 3))
    heights = np.full(n, np.nan)
    boxes = None if pix is None or image_shape is None else np.full((n, 4), -1, dtype=np.int64)
    for i in range(n):
        seg = pts[off[i] : off[i + 1]].astype(np.float64)
        q = (seg - origin) @ rows.T
        lo, hi = q.min(axis=0), q.max(axis=0)
        centroids[i] = seg.mean(axis=0)
        extents[i] = hi - lo
        if plane is not None:
            heights[i] = hi[2]
        if boxes is not None and pix is not None and image_shape is not None:
            p = pix[off[i] : off[i + 1]]
            r, c = p // image_shape[1], p % image_shape[1]
            boxes[i] = (c.min(), r.min(), c.max(), r.max())
    return centroids, extents, heights, boxes


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Scene:
    """The result of segmenting one frame (see the module docstring); build with :meth:`from_groups`."""

    objects: tuple[SceneObject, ...]
    points: NDArray[np.float32]
    offsets: NDArray[np.int64]
    plane: Plane | None = None
    pixels: NDArray[np.int64] | None = None
    colors: NDArray[np.uint8] | None = None
    image_shape: tuple[int, int] | None = None
    intrinsics: Intrinsics | None = None
    rejected: tuple[RejectedSegment, ...] = ()
    frame: str = "camera"
    meta: dict[str, float | int | str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.objects)
        if self.offsets.shape != (n + 1,) or self.offsets[0] != 0 or self.offsets[-1] != self.points.shape[0]:
            raise InputError(f"offsets must run from 0 to {self.points.shape[0]} over {n} objects")
        if self.pixels is not None and self.pixels.shape != (self.points.shape[0],):
            raise InputError("expected one pixel index per point")
        if self.colors is not None and self.colors.shape != self.points.shape:
            raise InputError("expected one colour per point")

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def from_groups(
        cls,
        points: ArrayLike,
        offsets: ArrayLike,
        *,
        plane: Plane | None = None,
        pixels: ArrayLike | None = None,
        colors: ArrayLike | None = None,
        image_shape: tuple[int, int] | None = None,
        intrinsics: Intrinsics | None = None,
        ids: list[str] | None = None,
        labels: list[str | None] | None = None,
        rejected: tuple[RejectedSegment, ...] = (),
        frame: str = "camera",
        meta: dict[str, float | int | str] | None = None,
        centroids: ArrayLike | None = None,
        extents: ArrayLike | None = None,
        heights: ArrayLike | None = None,
        bboxes: ArrayLike | None = None,
    ) -> Scene:
        """A scene from grouped ``points`` ``(n_points, 3)`` and ``offsets`` ``(n_objects + 1,)``.

        Per-object ``centroids`` ``(n, 3)``, ``extents`` ``(n, 3)``, ``heights`` ``(n,)`` and pixel
        ``bboxes`` ``(n, 4)`` (rows of ``-1`` for none) are computed here unless all are given (the
        segmenter has them already); boxes need ``pixels`` and ``image_shape``.
        """
        pts = _readonly(np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3))
        off = np.asarray(offsets, dtype=np.int64)
        n = off.shape[0] - 1
        if n < 0 or off[0] != 0 or off[-1] != pts.shape[0] or np.any(np.diff(off) <= 0):
            raise InputError(f"offsets must increase strictly from 0 to {pts.shape[0]}, got {off[:5]}...")
        if not np.all(np.isfinite(pts)):
            raise InputError("scene points must be finite")
        pix = None if pixels is None else _readonly(np.asarray(pixels, dtype=np.int64).reshape(-1))
        col = None if colors is None else _readonly(np.asarray(colors, dtype=np.uint8).reshape(-1, 3))
        ids = ids if ids is not None else [f"obj{i}" for i in range(n)]
        labels = labels if labels is not None else [None] * n
        if len(ids) != n or len(labels) != n:
            raise InputError(f"expected {n} ids and labels, got {len(ids)} and {len(labels)}")
        if centroids is None or extents is None or heights is None:
            cen, ext, hgt, boxes = _object_stats(pts, off, plane, pix, image_shape)
            if bboxes is not None:
                boxes = np.asarray(bboxes, dtype=np.int64).reshape(n, 4)
        else:
            cen = np.asarray(centroids, dtype=np.float64).reshape(n, 3)
            ext = np.asarray(extents, dtype=np.float64).reshape(n, 3)
            hgt = np.asarray(heights, dtype=np.float64).reshape(n)
            boxes = None if bboxes is None else np.asarray(bboxes, dtype=np.int64).reshape(n, 4)
        objects = []
        for i in range(n):
            box: BBox | None = None
            if boxes is not None and boxes[i, 0] >= 0:
                box = (int(boxes[i, 0]), int(boxes[i, 1]), int(boxes[i, 2]), int(boxes[i, 3]))
            objects.append(
                SceneObject(
                    id=str(ids[i]),
                    points=pts[off[i] : off[i + 1]],
                    centroid=_readonly(cen[i].copy()),
                    extent=_readonly(ext[i].copy()),
                    height=float(hgt[i]),
                    bbox=box,
                    label=labels[i],
                )
            )
        return cls(
            objects=tuple(objects),
            points=pts,
            offsets=_readonly(off),
            plane=plane,
            pixels=pix,
            colors=col,
            image_shape=image_shape,
            intrinsics=intrinsics,
            rejected=rejected,
            frame=frame,
            meta=dict(meta or {}),
        )

    # -- use ---------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.objects)

    @property
    def ids(self) -> tuple[str, ...]:
        """The objects' ids, in order."""
        return tuple(o.id for o in self.objects)

    @property
    def centroids(self) -> NDArray[np.float64]:
        """Object centroids ``(n_objects, 3)``."""
        if not self.objects:
            return np.zeros((0, 3))
        return np.stack([o.centroid for o in self.objects])

    def object(self, key: str | int) -> SceneObject:
        """The object with id ``key`` (or at index ``key``)."""
        if isinstance(key, int):
            return self.objects[key]
        for o in self.objects:
            if o.id == key:
                return o
        raise InputError(f"no object {key!r} in the scene (have: {', '.join(self.ids) or 'none'})")

    def to_candidates(self) -> Any:
        """The objects as :class:`deixis.resolve.Candidates`: ids, labels, centroids and the float32 points.

        The points are shared, not copied (a file's NaN points are dropped). Raises :class:`InputError`
        when the scene has no objects.
        """
        from deixis.resolve.candidates import Candidates

        if not self.objects:
            raise InputError("the scene has no objects to point at")
        ids, labels = [o.id for o in self.objects], [o.label for o in self.objects]
        if not np.isfinite(self.points.sum()):  # a file's NaN points: dropped
            return Candidates.from_objects([(o.id, o.points) for o in self.objects], labels=labels)
        return Candidates(
            tuple(ids), self.points, self.offsets, tuple(labels), known_centroids=self.centroids
        )

    def transformed(self, rotation: ArrayLike, translation: ArrayLike, frame: str = "world") -> Scene:
        """The scene under ``p -> rotation @ p + translation`` (e.g. ``camera2world``), named ``frame``.

        Extents and heights keep their plane-aligned meaning; pixel boxes are kept as they are.
        """
        rot = np.asarray(rotation, dtype=np.float64)
        t = np.asarray(translation, dtype=np.float64)
        if rot.shape != (3, 3) or t.shape != (3,):
            raise InputError(f"expected a 3x3 rotation and a 3-vector, got {rot.shape} and {t.shape}")
        points = _readonly((self.points.astype(np.float64) @ rot.T + t).astype(np.float32))
        plane = None
        if self.plane is not None:
            n = rot @ self.plane.normal
            plane = Plane(n, self.plane.offset - float(n @ t))
        objects = tuple(
            SceneObject(
                o.id,
                points[self.offsets[i] : self.offsets[i + 1]],
                _readonly(rot @ o.centroid + t),
                o.extent,
                o.height,
                o.bbox,
                o.label,
            )
            for i, o in enumerate(self.objects)
        )
        return Scene(
            objects, points, self.offsets, plane, self.pixels, self.colors, self.image_shape, self.intrinsics,
            self.rejected, frame, dict(self.meta),
        )  # fmt: skip

    def label_image(self) -> NDArray[np.int32]:
        """``(height, width)`` image of object indices (``-1`` elsewhere); needs an organized scene."""
        if self.pixels is None or self.image_shape is None:
            raise InputError("this scene comes from an unorganized cloud: it has no pixels")
        out = np.full(self.image_shape[0] * self.image_shape[1], -1, dtype=np.int32)
        out[self.pixels] = np.repeat(np.arange(len(self.objects), dtype=np.int32), np.diff(self.offsets))
        return out.reshape(self.image_shape)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-friendly summary (no points)."""
        return {
            "frame": self.frame,
            "plane": None
            if self.plane is None
            else {
                "normal": [round(float(v), 6) for v in self.plane.normal],
                "offset": round(self.plane.offset, 6),
            },
            "n_objects": len(self.objects),
            "objects": [o.to_dict() for o in self.objects],
            "rejected": [r.to_dict() for r in self.rejected],
            "meta": dict(self.meta),
        }

    # -- files -------------------------------------------------------------------------------------
    def write_cloud(self, path: str | os.PathLike[str], *, encoding: str = "binary") -> None:
        """Write the object points as ``.ply``/``.pcd`` with a per-point ``object`` index field."""
        from deixis.perception.io import write_cloud

        index = np.repeat(np.arange(len(self.objects), dtype=np.int32), np.diff(self.offsets))
        write_cloud(path, self.points, self.colors, encoding=encoding, fields={"object": index})  # type: ignore[arg-type]

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write ``scene.npz`` (atomically; see the module docstring)."""
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        k = self.intrinsics
        rej = self.rejected
        none4 = (-1, -1, -1, -1)
        intr = (
            np.full(6, np.nan) if k is None else np.array([k.fx, k.fy, k.cx, k.cy, k.width, k.height], float)
        )
        arrays: dict[str, NDArray[Any]] = {
            "format": np.array(FORMAT),
            "version": np.array(1),
            "frame": np.array(self.frame),
            "points": self.points,
            "offsets": self.offsets,
            "pixels": self.pixels if self.pixels is not None else np.zeros(0, dtype=np.int64),
            "colors": self.colors if self.colors is not None else np.zeros((0, 3), dtype=np.uint8),
            "ids": np.repeat(np.array(self.ids, dtype=str), np.diff(self.offsets)),
            "object_ids": np.array(self.ids, dtype=str),
            "object_labels": np.array([o.label or "" for o in self.objects], dtype=str),
            "name_ids": np.array([o.id for o in self.objects if o.label], dtype=str),
            "names": np.array([o.label for o in self.objects if o.label], dtype=str),
            "centroids": self.centroids,
            "extents": np.stack([o.extent for o in self.objects]) if self.objects else np.zeros((0, 3)),
            "heights": np.array([o.height for o in self.objects], dtype=np.float64),
            "bboxes": np.array([o.bbox or none4 for o in self.objects], dtype=np.int64).reshape(-1, 4),
            "plane": np.full(4, np.nan) if self.plane is None else np.r_[self.plane.normal, self.plane.offset],  # noqa: E501
            "image_shape": np.array(self.image_shape or (0, 0), dtype=np.int64),
            "intrinsics": intr,
            "rejected_stats": np.array(
                [[r.n_points, *r.centroid, *r.extent, r.height] for r in rej], dtype=np.float64
            ).reshape(-1, 8),
            "rejected_bboxes": np.array([r.bbox or none4 for r in rej], dtype=np.int64).reshape(-1, 4),
            "rejected_reasons": np.array([r.reason for r in rej], dtype=str),
            "meta_keys": np.array(list(self.meta), dtype=str),
            "meta_values": np.array([str(v) for v in self.meta.values()], dtype=str),
        }  # fmt: skip
        import io

        from deixis.outputs import write_bytes

        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
        write_bytes(target, buf.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Scene:
        """Read a ``scene.npz`` written by :meth:`save`."""
        p = Path(path)
        if not p.is_file():
            raise DataFormatError(f"{p}: scene file not found")
        try:
            with np.load(p, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError) as err:
            raise DataFormatError(f"{p}: not a readable npz file: {err}") from err
        if str(arrays.get("format", "")) != FORMAT:
            raise DataFormatError(f"{p}: not a deixis scene file (format {str(arrays.get('format'))!r})")
        try:
            plane_arr = arrays["plane"]
            plane = None if not np.all(np.isfinite(plane_arr)) else Plane(plane_arr[:3], float(plane_arr[3]))
            shape_arr = arrays["image_shape"]
            image_shape = None if int(shape_arr[0]) == 0 else (int(shape_arr[0]), int(shape_arr[1]))
            k = arrays["intrinsics"]
            intrinsics = (
                None
                if not np.all(np.isfinite(k))
                else Intrinsics(float(k[0]), float(k[1]), float(k[2]), float(k[3]), int(k[4]), int(k[5]))
            )
            pixels = arrays["pixels"] if arrays["pixels"].size or not arrays["points"].size else None
            if image_shape is None:
                pixels = None
            colors = arrays["colors"] if arrays["colors"].size else None
            rejected = tuple(
                RejectedSegment(
                    int(s[0]),
                    (float(s[1]), float(s[2]), float(s[3])),
                    (float(s[4]), float(s[5]), float(s[6])),
                    float(s[7]),
                    None if b[0] < 0 else (int(b[0]), int(b[1]), int(b[2]), int(b[3])),
                    str(r),
                )
                for s, b, r in zip(
                    arrays["rejected_stats"],
                    arrays["rejected_bboxes"],
                    arrays["rejected_reasons"],
                    strict=True,
                )
            )
            meta: dict[str, float | int | str] = dict(
                zip(
                    (str(x) for x in arrays["meta_keys"]),
                    (str(x) for x in arrays["meta_values"]),
                    strict=True,
                )
            )
            return cls.from_groups(
                arrays["points"],
                arrays["offsets"],
                plane=plane,
                pixels=pixels,
                colors=colors,
                image_shape=image_shape,
                intrinsics=intrinsics,
                ids=[str(i) for i in arrays["object_ids"]],
                labels=[str(lab) or None for lab in arrays["object_labels"]],
                rejected=rejected,
                frame=str(arrays["frame"]),
                meta=meta,
            )
        except (KeyError, IndexError, ValueError) as err:
            raise DataFormatError(f"{p}: malformed scene file: {err}") from err
