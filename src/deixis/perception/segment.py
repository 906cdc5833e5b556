"""Objects on a plane: organized connected components (the paper's [29]) and Euclidean clustering.

The front end (paper Sec. 8.1): depth image -> organized cloud -> dominant plane (RANSAC, or tracked
from the last frame) -> the points standing on the plane -> connected components on the pixel grid,
cut where neighbouring points are farther apart than ``jump_abs + jump_quad * z^2`` metres (a depth
discontinuity; the quadratic term follows the sensor's depth noise) -> segments -> objects.

Which segments are objects (decision)
    A segment is an *object* when it has at least ``min_points`` points, its bounding box in the
    plane is at most ``max_extent`` wide and deep, its top is at most ``max_object_height`` above the
    plane, and its lowest point is within ``max_gap`` of the plane (it stands on it). Larger segments
    are reported as :class:`deixis.perception.objects.RejectedSegment` with the reason: on the MIT
    RGB-D pointing frames the seated person merges with the sofa into one segment, which is "too
    large" and "too tall", and the wall is "too large". Reporting the person as a labelled object was
    considered and rejected: whether a segment is a person is not a geometric question, the pose
    tracker answers it, and the resolver must never offer the pointer as their own target.
    Components smaller than ``min_points``, and those whose top rises less than ``min_prominence``
    above the band of plane points, are sensor noise and dropped silently (counted in
    ``scene.meta["n_small"]``).
Fragments (decision)
    Where part of an object is lower than the plane band (a laptop's hinge, the middle of a bunch of
    bananas lying on a noisy floor), the object falls apart into segments that do not touch in the
    image. Object-sized segments (at least ``min_points // 2`` points, within the size limits) whose
    footprints on the plane (their ``u``-``v`` bounding boxes) overlap are merged into one object when
    ``merge_fragments`` is set. Overlap, not proximity: two cans 2 cm apart keep separate footprints
    even with the outliers of a noisy depth edge, so the separation experiment is not affected.

Objects are numbered ``obj0, obj1, ...`` from left to right in the image (by centroid x).

Unorganized clouds (:func:`segment_points`) use Euclidean clustering instead: points within
``cluster_tolerance`` of each other are joined (a k-d tree's fixed-radius neighbours and a sparse
graph's connected components, scipy).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, GeometryError, InputError
from deixis.geometry.planes import Plane
from deixis.perception.cloud import MAX_DEPTH, MIN_DEPTH, _check_depth, _scale_for
from deixis.perception.intrinsics import Intrinsics
from deixis.perception.objects import RejectedSegment, Scene, plane_frame
from deixis.perception.planes import (
    Backend,
    PlaneFit,
    PlaneTracker,
    RansacConfig,
    fit_plane_ransac,
    fit_plane_ransac_depth,
    kernels_for,
)

__all__ = [
    "KINECT_FOCAL",
    "NUMPY_MAX_PIXELS",
    "PRESETS",
    "REALSENSE_FOCAL",
    "SceneSegmenter",
    "SegmentConfig",
    "SegmentResult",
    "euclidean_clusters",
    "preset",
    "segment_cloud",
    "segment_depth",
    "segment_files",
    "segment_points",
]


#: The focal lengths (pixels) the presets' pixel counts were tuned at: the Kinect v1's (VGA) and the MIT
#: frames' RealSense (VGA, ``sqrt(617.25 * 617.55)``).
KINECT_FOCAL = 525.0
REALSENSE_FOCAL = 617.4


@dataclass(frozen=True)
class SegmentConfig:
    """Segmentation settings; metres. See the module docstring for what each limit decides.

    ``plane``: the plane search (its ``threshold`` also separates plane points from object points).
    ``min_height``: object points are higher than ``max(plane.threshold, min_height)``.
    ``max_height``: points higher than this are ignored (ceiling, far walls).
    ``jump_abs``, ``jump_quad``: the connectivity cut ``jump_abs + jump_quad * z^2``.
    ``min_prominence``: an object's top must rise this much above the object-point floor
    ``max(plane.threshold, min_height)`` (bumps of a noisy floor barely clear the band).
    ``merge_fragments``: merge object-sized segments whose footprints overlap (see the module docstring).
    ``cluster_tolerance``: joining distance for unorganized clouds.
    ``focal_px``: the focal length (pixels) at which the pixel counts hold: ``min_points`` (and the
    fragments' ``min_points // 2``) and the plane's ``min_points``. An object covers ``(f / focal_px)^2``
    times as many pixels through a camera of focal length ``f = sqrt(fx fy)`` (twice the resolution,
    four times the pixels), so :meth:`for_camera` scales them by that; ``None`` takes them as they are.
    """

    plane: RansacConfig = field(default_factory=RansacConfig)
    min_height: float = 0.0
    max_height: float = 3.0
    jump_abs: float = 0.01
    jump_quad: float = 0.005
    min_points: int = 100
    max_extent: float = 1.0
    max_object_height: float = 1.0
    max_gap: float = 0.05
    min_prominence: float = 0.01
    merge_fragments: bool = True
    cluster_tolerance: float = 0.02
    min_depth: float = MIN_DEPTH
    max_depth: float = MAX_DEPTH
    focal_px: float | None = KINECT_FOCAL

    def __post_init__(self) -> None:
        for name in (
            "max_height",
            "jump_abs",
            "max_extent",
            "max_object_height",
            "max_gap",
            "cluster_tolerance",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a positive number of metres, got {value}")
        for name in ("min_height", "jump_quad", "min_prominence"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be >= 0, got {value}")
        if self.min_points < 1:
            raise InputError(f"min_points must be at least 1, got {self.min_points}")
        if not 0 <= self.min_depth < self.max_depth:
            raise InputError(f"need 0 <= min_depth < max_depth, got {self.min_depth}, {self.max_depth}")
        if self.focal_px is not None and not (np.isfinite(self.focal_px) and self.focal_px > 0):
            raise InputError(f"focal_px must be a positive number of pixels, got {self.focal_px}")

    def for_camera(self, intrinsics: Intrinsics | None) -> SegmentConfig:
        """These settings for a camera with ``intrinsics``: the pixel counts scaled (see ``focal_px``).

        The result holds at the camera's own focal length, so scaling it again changes nothing. Without
        intrinsics, or with ``focal_px=None``, the settings are returned as they are.
        """
        if intrinsics is None or self.focal_px is None:
            return self
        focal = math.sqrt(intrinsics.fx * intrinsics.fy)
        s = (focal / self.focal_px) ** 2
        if s == 1.0:
            return self
        plane = replace(self.plane, min_points=max(3, round(self.plane.min_points * s)))
        return replace(self, plane=plane, min_points=max(1, round(self.min_points * s)), focal_px=focal)


#: Tuned settings per sensor. ``kinect`` (the default): the paper's Kinect v1 (depth noise about
#: 1.4e-3 z^2 m; pixel counts at its 525 px focal length, VGA). ``realsense``: the MIT RGB-D pointing
#: frames (an Intel RealSense whose floor shows smooth +-4 cm bumps at 1.5-2.5 m): a wider plane band, a
#: stricter depth-jump cut and a 2 cm prominence, pixel counts at its 617.4 px (VGA).
#: ``docs/PERCEPTION.md`` shows the sweep behind them.
PRESETS: dict[str, SegmentConfig] = {
    "kinect": SegmentConfig(),
    "realsense": SegmentConfig(
        plane=RansacConfig(threshold=0.025),
        jump_abs=0.0075,
        min_points=300,
        min_prominence=0.02,
        focal_px=REALSENSE_FOCAL,
    ),
}


def preset(name: str) -> SegmentConfig:
    """The :data:`PRESETS` entry ``name``."""
    try:
        return PRESETS[name.lower()]
    except KeyError:
        raise InputError(
            f"unknown segmentation preset {name!r}; expected one of {', '.join(PRESETS)}"
        ) from None


# -- organized clouds ---------------------------------------------------------------------------------


class _Buffers:
    """Per-frame scratch arrays (labels and run tables), reused while the image size stays the same."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.labels = np.empty(n, dtype=np.int32)
        self.parent = np.empty(n, dtype=np.int32)
        self.run_comp = np.empty(n, dtype=np.int32)
        self.run_start = np.empty(n, dtype=np.int64)
        self.run_len = np.empty(n, dtype=np.int64)
        self.run_low = np.empty(n, dtype=np.int64)
        self.run_sum = np.empty((n, 3))
        self.run_lo = np.empty((n, 3))
        self.run_hi = np.empty((n, 3))
        self.counts = np.empty(n, dtype=np.int64)
        self.counts_low = np.empty(n, dtype=np.int64)
        self.lo = np.empty((n, 3))
        self.hi = np.empty((n, 3))
        self.sums = np.empty((n, 3))
        self.bbox = np.empty((n, 4), dtype=np.int64)


@dataclass
class _Selection:
    """Objects chosen from component statistics.

    Each component's object (``-1``: none), the objects' merged statistics, the rejected components/groups
    with the reason, and the silently dropped.
    """

    object_of: NDArray[np.int64]
    counts: NDArray[np.int64]
    sums: NDArray[np.float64]
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    bbox: NDArray[np.int64] | None
    rejected: list[tuple[int, str]]
    n_small: int


def _select(
    counts: NDArray[np.int64],
    sums: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    bbox: NDArray[np.int64] | None,
    config: SegmentConfig,
    low: float,
    kernels: ModuleType,
) -> _Selection:
    """Apply the object rules of the module docstring to per-component statistics.

    One kernel call, :func:`deixis.perception.kernels.select_objects`: every frame pays for this.
    """
    flags, object_of, g_counts, g_sums, g_lo, g_hi, g_box, too_large, n_small = kernels.select_objects(
        counts, sums, lo, hi, np.zeros((0, 4), dtype=np.int64) if bbox is None else bbox,
        config.min_points, max(1, config.min_points // 2), config.max_extent, config.max_object_height,
        low + config.max_gap, low + config.min_prominence, config.merge_fragments,
    )  # fmt: skip
    reasons = (
        (kernels.TOO_LARGE, "too large"),
        (kernels.TOO_TALL, "too tall"),
        (kernels.FLOATING, "not on the plane"),
    )
    rejected = [
        (c, ", ".join(why for bit, why in reasons if flags[c] & bit))
        for c in np.flatnonzero((flags != 0) & (counts >= config.min_points)).tolist()
    ]
    rejected += [(c, "merged fragments too large") for c in too_large.tolist()]
    return _Selection(
        object_of, g_counts, g_sums, g_lo, g_hi, None if bbox is None else g_box, rejected, int(n_small)
    )


def _segment_flat(
    flat: NDArray[np.float32],
    shape: tuple[int, int],
    plane: Plane,
    config: SegmentConfig,
    buffers: _Buffers,
    *,
    color: NDArray[np.uint8] | None,
    intrinsics: Intrinsics | None,
    meta: dict[str, float | int | str],
    kernels: ModuleType,
) -> Scene:
    width = shape[1]
    p4 = np.array([*plane.normal, plane.offset])
    thr = config.plane.threshold
    rows, origin = plane_frame(plane)
    b = buffers
    n_runs, _ = kernels.label_runs(
        flat, width, p4, rows, thr, config.min_height, config.max_height, config.jump_abs, config.jump_quad,
        b.labels, b.parent, b.run_start, b.run_len, b.run_low, b.run_sum, b.run_lo, b.run_hi,
        config.max_object_height,
    )  # fmt: skip
    k = kernels.merge_runs(
        n_runs, width, b.parent, b.run_comp, b.run_start, b.run_len, b.run_low, b.run_sum, b.run_lo, b.run_hi,
        rows, origin, b.counts, b.counts_low, b.sums, b.lo, b.hi, b.bbox,
    )  # fmt: skip
    counts, lo, hi, sums, bbox = b.counts[:k], b.lo[:k], b.hi[:k], b.sums[:k], b.bbox[:k]
    low_counts = b.counts_low[:k]
    sel = _select(counts, sums, lo, hi, bbox, config, max(thr, config.min_height), kernels)
    remap = sel.object_of if k else np.full(1, -1, dtype=np.int64)
    offsets = np.zeros(sel.counts.shape[0] + 1, dtype=np.int64)
    np.cumsum(sel.counts, out=offsets[1:])
    total = int(offsets[-1])
    points = np.empty((total, 3), dtype=np.float32)
    pixels = np.empty(total, dtype=np.int64)
    kernels.gather_runs(flat, n_runs, b.run_comp, b.run_start, b.run_len, remap, offsets, points, pixels)
    rejected = _rejected(sel, counts, low_counts, sums, lo, hi, bbox)
    colors = None
    if color is not None:
        colors = color.reshape(-1, 3)[pixels]
    meta = {**meta, "n_segments": int(k), "n_small": sel.n_small}
    return Scene.from_groups(
        points,
        offsets,
        plane=plane,
        pixels=pixels,
        colors=colors,
        image_shape=shape,
        intrinsics=intrinsics,
        rejected=rejected,
        meta=meta,
        centroids=sel.sums / sel.counts[:, None],
        extents=sel.hi - sel.lo,
        heights=sel.hi[:, 2],
        bboxes=sel.bbox,
    )


def _rejected(
    sel: _Selection,
    counts: NDArray[np.int64],
    low_counts: NDArray[np.int64],
    sums: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    bbox: NDArray[np.int64] | None,
) -> tuple[RejectedSegment, ...]:
    """Summaries of the rejected segments.

    Their centroid and in-plane extent cover the part below ``max_object_height`` (NaN when nothing of it is
    that low); ``height`` is their true top.
    """

    def finite(values: NDArray[np.float64]) -> tuple[float, float, float]:
        a, b, c = (v if math.isfinite(v) else math.nan for v in values.tolist())
        return a, b, c

    return tuple(
        RejectedSegment(
            int(counts[c]),
            finite(sums[c] / low_counts[c]) if low_counts[c] else (float("nan"),) * 3,
            finite(hi[c] - lo[c]),
            float(hi[c, 2]),
            None if bbox is None else (int(bbox[c, 0]), int(bbox[c, 1]), int(bbox[c, 2]), int(bbox[c, 3])),
            why,
        )
        for c, why in sel.rejected
    )


def _check_color(color: ArrayLike | None, shape: tuple[int, int]) -> NDArray[np.uint8] | None:
    if color is None:
        return None
    c = np.asarray(color)
    if c.dtype != np.uint8 or c.ndim != 3 or c.shape[2] != 3:
        raise InputError(
            f"expected an RGB uint8 colour image of shape (height, width, 3), got {c.dtype} {c.shape}"
        )
    if c.shape[:2] != shape:
        raise InputError(f"colour image is {c.shape[1]}x{c.shape[0]} but depth is {shape[1]}x{shape[0]}")
    return np.ascontiguousarray(c)


def _check_cloud(cloud: ArrayLike) -> NDArray[np.float32]:
    c = np.asarray(cloud)
    if c.ndim != 3 or c.shape[2] != 3:
        raise InputError(f"expected an organized cloud of shape (height, width, 3), got {c.shape}")
    return np.ascontiguousarray(c, dtype=np.float32)


def _no_valid(what: str, config: SegmentConfig) -> InputError:
    limits = f"{config.min_depth}-{config.max_depth} m"
    return InputError(f"{what} has no valid depth readings (all zero, NaN or outside {limits})")


class SceneSegmenter:
    """The front end for a stream of frames from one camera: tracks the plane, reuses buffers.

    Parameters
    ----------
    intrinsics : Intrinsics
        The depth camera's.
    config : SegmentConfig
        The settings; :attr:`config` holds them for this camera (pixel counts scaled with its focal
        length, :meth:`SegmentConfig.for_camera`).
    track : bool
        Track the plane from frame to frame (:class:`deixis.perception.planes.PlaneTracker`), running
        RANSAC only on the first frame and when the plane is lost.
    rng : Generator, int or None
        Seeds RANSAC.
    backend : "numba" or "numpy"
        The kernels (:func:`deixis.perception.planes.kernels_for`): numba's for a stream, numpy's for a
        frame or two in a process that has not started numba (the same results up to rounding).
    """

    def __init__(
        self,
        intrinsics: Intrinsics,
        config: SegmentConfig = SegmentConfig(),
        *,
        track: bool = True,
        rng: np.random.Generator | int | None = None,
        backend: Backend = "numba",
    ) -> None:
        self.intrinsics = intrinsics
        self.config = config.for_camera(intrinsics)
        self.track = track
        self.backend = backend
        self._kernels = kernels_for(backend)
        self.tracker = PlaneTracker(self.config.plane, rng=rng, backend=backend)
        self._buffers = _Buffers(intrinsics.width * intrinsics.height)
        self._cloud = np.empty((intrinsics.height, intrinsics.width, 3), dtype=np.float32)
        self.last_fit: PlaneFit | None = None

    @property
    def cloud(self) -> NDArray[np.float32]:
        """The organized cloud of the last frame (a buffer overwritten by the next frame)."""
        return self._cloud

    def reset(self) -> None:
        """Forget the tracked plane."""
        self.tracker.reset()

    def segment(
        self,
        depth: ArrayLike,
        color: ArrayLike | None = None,
        *,
        depth_scale: float | None = None,
        plane: Plane | None = None,
    ) -> Scene:
        """Segment one depth frame (``uint16`` mm or float m, see :mod:`deixis.perception.cloud`).

        ``plane`` fixes the plane instead of estimating it. Raises :class:`InputError` when the frame
        has no valid depth and :class:`GeometryError` when no plane is found.
        """
        kernels = self._kernels
        k = self.intrinsics
        d = _check_depth(depth, k)
        col = _check_color(color, k.shape)
        scale = _scale_for(d, depth_scale)
        if not d.flags.c_contiguous or d.dtype == np.float16:
            d = np.ascontiguousarray(d, dtype=np.float32 if d.dtype == np.float16 else d.dtype)
        flat = self._cloud.reshape(-1, 3)
        cfg = self.config
        tracked = self.tracker.plane
        if plane is None and self.track and tracked is not None:
            ref = -tracked.offset * tracked.normal
            moments = np.zeros(11)
            kernels.depth_to_cloud_moments(
                d, scale, k.fx, k.fy, k.cx, k.cy, cfg.min_depth, cfg.max_depth,
                np.array([*tracked.normal, tracked.offset]), cfg.plane.threshold, ref, flat, moments,
            )  # fmt: skip
            if moments[10] == 0:
                raise _no_valid("the depth image", cfg)
            fit = self.tracker.update_from_moments(flat, moments, ref)
        elif plane is not None:
            n_valid = kernels.depth_to_cloud(
                d, scale, k.fx, k.fy, k.cx, k.cy, cfg.min_depth, cfg.max_depth, flat
            )
            if n_valid == 0:
                raise _no_valid("the depth image", cfg)
            fit = PlaneFit(plane, 0, int(n_valid), float("nan"), tracked=False)
        else:  # RANSAC, its first refit fused with the cloud sweep
            fit = fit_plane_ransac_depth(
                d, k, scale, flat, cfg.plane, min_depth=cfg.min_depth, max_depth=cfg.max_depth,
                rng=self.tracker.rng, backend=self.backend,
            )  # fmt: skip
            if self.track:
                self.tracker.adopt(fit)
        self.last_fit = fit
        meta: dict[str, float | int | str] = {
            "plane_inliers": fit.n_inliers,
            "n_valid": fit.n_valid,
            "plane_rms": fit.rms,
            "plane_tracked": int(fit.tracked),
        }
        return _segment_flat(
            flat, k.shape, fit.plane, cfg, self._buffers, color=col, intrinsics=k, meta=meta, kernels=kernels
        )


def segment_depth(
    depth: ArrayLike,
    intrinsics: Intrinsics,
    *,
    color: ArrayLike | None = None,
    config: SegmentConfig = SegmentConfig(),
    plane: Plane | None = None,
    depth_scale: float | None = None,
    rng: np.random.Generator | int | None = None,
    backend: Backend = "numba",
) -> Scene:
    """Segment one depth image (see :class:`SceneSegmenter`; this one estimates the plane afresh)."""
    seg = SceneSegmenter(intrinsics, config, track=False, rng=rng, backend=backend)
    return seg.segment(depth, color, depth_scale=depth_scale, plane=plane)


def segment_cloud(
    cloud: ArrayLike,
    *,
    color: ArrayLike | None = None,
    config: SegmentConfig = SegmentConfig(),
    plane: Plane | None = None,
    intrinsics: Intrinsics | None = None,
    rng: np.random.Generator | int | None = None,
    backend: Backend = "numba",
) -> Scene:
    """Segment an organized cloud ``(height, width, 3)`` (camera frame, NaN = invalid).

    With ``intrinsics`` the pixel counts are scaled for the camera (:meth:`SegmentConfig.for_camera`).
    """
    c = _check_cloud(cloud)
    config = config.for_camera(intrinsics)
    shape = (c.shape[0], c.shape[1])
    col = _check_color(color, shape)
    flat = c.reshape(-1, 3)
    if not np.any(np.isfinite(flat[:, 2])):
        raise _no_valid("the cloud", config)
    if plane is None:
        fit = fit_plane_ransac(flat, config.plane, rng=rng, backend=backend)
    else:
        fit = PlaneFit(plane, 0, int(np.count_nonzero(np.isfinite(flat[:, 2]))), float("nan"))
    meta: dict[str, float | int | str] = {
        "plane_inliers": fit.n_inliers,
        "n_valid": fit.n_valid,
        "plane_rms": fit.rms,
    }
    buffers = _Buffers(flat.shape[0])
    kernels = kernels_for(backend)
    return _segment_flat(
        flat, shape, fit.plane, config, buffers, color=col, intrinsics=intrinsics, meta=meta, kernels=kernels
    )


# -- unorganized clouds -------------------------------------------------------------------------------


def euclidean_clusters(
    points: ArrayLike, tolerance: float, *, min_points: int = 1, max_points: int | None = None
) -> NDArray[np.int64]:
    """Euclidean clustering: a label per point ``(n_points,)``, clusters numbered by decreasing size.

    ``-1`` for NaN points and for clusters outside ``[min_points, max_points]``.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"expected points of shape (n_points, 3), got {pts.shape}")
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise InputError(f"cluster tolerance must be a positive distance, got {tolerance}")
    labels = np.full(pts.shape[0], -1, dtype=np.int64)
    valid = np.flatnonzero(np.all(np.isfinite(pts), axis=1))
    if valid.size == 0:
        return labels
    tree = cKDTree(pts[valid])
    pairs = tree.query_pairs(tolerance, output_type="ndarray")
    n = valid.size
    graph = coo_matrix((np.ones(pairs.shape[0], dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    sizes = np.bincount(comp)
    ok = sizes >= min_points
    if max_points is not None:
        ok &= sizes <= max_points
    rank = np.full(sizes.size, -1, dtype=np.int64)
    good = np.flatnonzero(ok)
    rank[good[np.argsort(-sizes[good], kind="stable")]] = np.arange(good.size)
    labels[valid] = rank[comp]
    return labels


def segment_points(
    points: ArrayLike,
    *,
    config: SegmentConfig = SegmentConfig(),
    plane: Plane | None = None,
    colors: ArrayLike | None = None,
    rng: np.random.Generator | int | None = None,
    backend: Backend = "numba",
) -> Scene:
    """Segment an unorganized cloud ``(n_points, 3)``: plane, then Euclidean clusters standing on it.

    The same object rules as for organized clouds apply (module docstring); objects have no pixel box.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"expected points of shape (n_points, 3), got {pts.shape}")
    col = None
    if colors is not None:
        col = np.asarray(colors)
        if col.shape != pts.shape:
            raise InputError(f"expected colours of shape {pts.shape}, got {col.shape}")
    finite = np.all(np.isfinite(pts), axis=1)
    if not np.any(finite):
        raise InputError("the cloud is empty: no finite points")
    if plane is None:
        fit = fit_plane_ransac(pts, config.plane, rng=rng, backend=backend)
    else:
        with np.errstate(invalid="ignore"):
            n_in = int(np.count_nonzero(np.abs(plane.signed_distance(pts[finite])) <= config.plane.threshold))
        fit = PlaneFit(plane, n_in, int(np.count_nonzero(finite)), float("nan"))
    thr = config.plane.threshold
    low = max(thr, config.min_height)
    with np.errstate(invalid="ignore"):
        h = fit.plane.signed_distance(pts)
        cand = np.flatnonzero(finite & (h > low) & (h <= config.max_height))
    labels = euclidean_clusters(pts[cand], config.cluster_tolerance, min_points=config.min_points)
    rows, origin = plane_frame(fit.plane)
    n_clusters = int(labels.max()) + 1 if labels.size else 0
    counts = np.bincount(labels[labels >= 0], minlength=n_clusters).astype(np.int64)
    q = (pts[cand] - origin) @ rows.T
    lo = np.full((n_clusters, 3), np.inf)
    hi = np.full((n_clusters, 3), -np.inf)
    sel = labels >= 0
    for a in range(3):
        np.minimum.at(lo[:, a], labels[sel], q[sel, a])
        np.maximum.at(hi[:, a], labels[sel], q[sel, a])
    sums = np.zeros((n_clusters, 3))
    np.add.at(sums, labels[sel], pts[cand][sel])
    chosen = _select(counts, sums, lo, hi, None, config, low, kernels_for(backend))
    object_of = np.where(labels >= 0, chosen.object_of[np.maximum(labels, 0)], -1) if n_clusters else labels
    groups = [cand[object_of == o] for o in range(chosen.counts.shape[0])]
    idx = np.concatenate(groups) if groups else np.zeros(0, dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum([g.size for g in groups])]).astype(np.int64)
    rejected = _rejected(chosen, counts, counts, sums, lo, hi, None)
    meta: dict[str, float | int | str] = {
        "plane_inliers": fit.n_inliers,
        "n_valid": fit.n_valid,
        "n_segments": n_clusters,
        "n_small": chosen.n_small,
    }
    return Scene.from_groups(
        pts[idx],
        offsets,
        plane=fit.plane,
        colors=None if col is None else col[idx],
        rejected=rejected,
        meta=meta,
    )


# -- files ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SegmentResult:
    """What :func:`segment_files` did: the scene and the files written."""

    scene: Scene
    output: Path
    overlay: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)


#: The largest image ``segment_files`` gives numpy's kernels unasked (3840 x 2160).
NUMPY_MAX_PIXELS = 3840 * 2160


def segment_files(
    depth_path: str | os.PathLike[str],
    intrinsics_path: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    color_path: str | os.PathLike[str] | None = None,
    overlay_path: str | os.PathLike[str] | None = None,
    overlay_scale: float = 1.0,
    config: SegmentConfig = SegmentConfig(),
    rng: np.random.Generator | int | None = 0,
    backend: Backend | None = None,
) -> list[SegmentResult]:
    """``deixis segment``: read depth PNGs (and colour), segment, write ``scene.npz`` (and overlays).

    ``depth_path`` is one PNG, or a directory of them: a sequence from one camera, segmented in name
    order with the plane tracked from frame to frame; then ``output`` (and ``overlay_path``) are
    directories that receive ``<frame>.npz`` (``<frame>.png``), and ``color_path``, if given, is a
    directory holding colour PNGs of the same names. Errors about the input name the file.

    ``backend`` None: numpy's kernels for one PNG of up to :data:`NUMPY_MAX_PIXELS` (no numba start-up:
    the command answers at once), numba's for a sequence or a larger image (numpy's temporaries take some
    100 bytes a pixel).
    """
    from deixis.perception.intrinsics import load_intrinsics

    if not (np.isfinite(overlay_scale) and 0 < overlay_scale <= 4):
        raise InputError(f"overlay scale must be in (0, 4], got {overlay_scale}")
    intrinsics = load_intrinsics(intrinsics_path)
    src = Path(depth_path)
    if backend is None:
        small = intrinsics.width * intrinsics.height <= NUMPY_MAX_PIXELS
        backend = "numpy" if small and not src.is_dir() else "numba"
    segmenter = SceneSegmenter(intrinsics, config, track=True, rng=rng, backend=backend)
    if not src.is_dir():
        return [_segment_one(segmenter, src, Path(output), color_path, overlay_path, overlay_scale, config)]
    frames = sorted(src.glob("*.png"))
    if not frames:
        raise DataFormatError(f"{src}: no .png depth images in this directory")
    out_dir = Path(output)
    results = []
    for f in frames:
        col = Path(color_path) / f.name if color_path is not None else None
        ov = Path(overlay_path) / f.name if overlay_path is not None else None
        results.append(_segment_one(segmenter, f, out_dir / f"{f.stem}.npz", col, ov, overlay_scale, config))
    return results


def _segment_one(
    segmenter: SceneSegmenter,
    depth_path: Path,
    output: Path,
    color_path: str | os.PathLike[str] | None,
    overlay_path: str | os.PathLike[str] | None,
    overlay_scale: float,
    config: SegmentConfig,
) -> SegmentResult:
    from deixis.perception.cloud import read_color, read_depth

    shape = segmenter.intrinsics.shape
    depth = read_depth(depth_path, shape=shape)
    color = read_color(color_path, shape=shape) if color_path is not None else None
    try:
        scene = segmenter.segment(depth, color)
    except GeometryError as err:
        raise GeometryError(f"{depth_path}: {err}") from err
    except DataFormatError:
        raise
    except InputError as err:
        raise DataFormatError(f"{depth_path}: {err}") from err
    scene = replace(scene, meta={**scene.meta, "depth": str(depth_path)})
    scene.save(output)
    overlay = None
    if overlay_path is not None:
        import cv2

        from deixis.perception.cloud import write_color
        from deixis.perception.overlay import draw_overlay

        base = color if color is not None else _depth_to_grey(depth)
        image: Any = draw_overlay(base, scene, cloud=segmenter.cloud, threshold=config.plane.threshold)
        if overlay_scale != 1.0:
            size = (round(image.shape[1] * overlay_scale), round(image.shape[0] * overlay_scale))
            image = cv2.resize(
                image, size, interpolation=cv2.INTER_AREA if overlay_scale < 1 else cv2.INTER_LINEAR
            )
        write_color(overlay_path, image)
        overlay = Path(overlay_path)
    return SegmentResult(scene, output, overlay)


def _depth_to_grey(depth: NDArray[np.uint16]) -> NDArray[np.uint8]:
    valid = depth > 0
    if not np.any(valid):
        return np.zeros((*depth.shape, 3), dtype=np.uint8)
    lo, hi = np.percentile(depth[valid], [1, 99])
    g = np.clip((depth.astype(np.float64) - lo) / max(hi - lo, 1.0), 0, 1)
    g = np.where(valid, 255 - 200 * g, 0).astype(np.uint8)
    return np.repeat(g[:, :, None], 3, axis=2)
