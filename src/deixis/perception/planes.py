"""Dominant planes (floor, table, wall): RANSAC with a least-squares refit, and a frame-to-frame tracker.

Algorithm (:func:`fit_plane_ransac`): hypotheses through three points are scored on a random subsample
of the valid points (a few thousand are plenty to rank planes covering a good part of the image), the
best one's inliers in the *whole* cloud are refitted by least squares (the smallest principal axis of
their scatter), twice, each time re-selecting the inliers. The refit runs on running moments
accumulated in one pass (:func:`deixis.perception.kernels.plane_moments`), so it costs one sweep over
the cloud. :class:`PlaneTracker` skips the hypotheses when the last frame's plane still explains the
scene: it refits from the last plane's inliers and only re-runs RANSAC when that support collapses.

Orientation: returned normals point towards the camera (the origin of the camera frame has a positive
signed distance, ``offset > 0``). For a floor or table seen from above this normal is "up", so the
signed distance of a point is its height above the surface.

``up_hint``: restrict hypotheses to normals within ``max_tilt`` of a direction (in the cloud's frame),
to find the supporting surface rather than a wall. In the camera optical frame of a roughly level
camera, up is ``(0, -1, 0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import GeometryError, InputError
from deixis.geometry.planes import Plane
from deixis.perception.intrinsics import Intrinsics

__all__ = [
    "CAMERA_UP",
    "Backend",
    "PlaneFit",
    "PlaneTracker",
    "RansacConfig",
    "fit_plane_lstsq",
    "fit_plane_ransac",
    "fit_plane_ransac_depth",
    "kernels_for",
    "plane_from_moments",
    "refit_plane",
]

#: The front end's kernels: numba's (compiled, for sequences and the live loop) or plain numpy's (no
#: start-up cost, for one frame; :mod:`deixis.perception.kernels_numpy`).
Backend = Literal["numba", "numpy"]
BACKENDS: tuple[Backend, ...] = ("numba", "numpy")


def kernels_for(backend: Backend) -> ModuleType:
    """The kernel module of ``backend``: :mod:`deixis.perception.kernels` or its numpy twin."""
    if backend == "numba":
        from deixis.perception import kernels

        return kernels
    if backend == "numpy":
        from deixis.perception import kernels_numpy

        return kernels_numpy
    raise InputError(f"unknown front-end backend {backend!r}: use one of {', '.join(BACKENDS)}")


#: Up in the camera optical frame of a level camera (y points down).
CAMERA_UP = (0.0, -1.0, 0.0)


@dataclass(frozen=True)
class RansacConfig:
    """RANSAC settings. Distances in metres, ``max_tilt`` in radians.

    ``threshold``: inlier distance to the plane. ``n_hypotheses`` and ``n_sample``: hypotheses and the
    size of the subsample that scores them. ``min_inliers``: least inlier fraction of the valid points
    (and ``min_points`` absolute) for a plane to count as found. ``up_hint``/``max_tilt``: see the module
    docstring; ``None`` accepts any orientation. ``refits``: least-squares refits on the full cloud.
    ``support_height``: a higher plane parallel to the best one takes its place when more points lie on
    it or stand on it, up to this height (the crowded table against the floor, module docstring);
    ``None`` keeps the plane with the most inliers.
    """

    threshold: float = 0.015
    n_hypotheses: int = 128
    n_sample: int = 2048
    min_inliers: float = 0.05
    min_points: int = 500
    up_hint: tuple[float, float, float] | None = CAMERA_UP
    max_tilt: float = float(np.deg2rad(45.0))
    refits: int = 2
    support_height: float | None = 0.3

    def __post_init__(self) -> None:
        if not (np.isfinite(self.threshold) and self.threshold > 0):
            raise InputError(f"plane threshold must be a positive distance in metres, got {self.threshold}")
        if self.n_hypotheses < 1 or self.n_sample < 3:
            raise InputError(
                f"need n_hypotheses >= 1 and n_sample >= 3, got {self.n_hypotheses}, {self.n_sample}"
            )
        if not 0 <= self.min_inliers < 1:
            raise InputError(f"min_inliers is a fraction in [0, 1), got {self.min_inliers}")
        if self.min_points < 3:
            raise InputError(f"min_points must be at least 3, got {self.min_points}")
        if not 0 < self.max_tilt <= np.pi / 2:
            raise InputError(f"max_tilt must be in (0, pi/2] radians, got {self.max_tilt}")
        if self.refits < 0:
            raise InputError(f"refits must be >= 0, got {self.refits}")
        if self.support_height is not None and not (
            np.isfinite(self.support_height) and self.support_height > self.threshold
        ):
            raise InputError(
                f"support_height must be a height in metres above the threshold, got {self.support_height}"
            )
        if self.up_hint is not None:
            up = np.asarray(self.up_hint, dtype=np.float64)
            if up.shape != (3,) or not np.all(np.isfinite(up)) or np.linalg.norm(up) < 1e-12:
                raise InputError(f"up_hint must be a non-zero 3-vector, got {self.up_hint!r}")
            object.__setattr__(self, "up_hint", tuple(float(v) for v in up / np.linalg.norm(up)))


@dataclass(frozen=True)
class PlaneFit:
    """A fitted plane, with its support and how well it fits.

    ``plane`` (normal towards the camera), ``n_inliers`` within the threshold, ``n_valid`` valid points seen,
    ``rms`` of inlier distances (metres) and whether it was ``tracked``.
    """

    plane: Plane
    n_inliers: int
    n_valid: int
    rms: float
    tracked: bool = False

    @property
    def inlier_fraction(self) -> float:
        """``n_inliers / n_valid`` (0 when no point was valid)."""
        return self.n_inliers / self.n_valid if self.n_valid else 0.0


def _flat(points: ArrayLike) -> NDArray[np.float32] | NDArray[np.float64]:
    arr = np.asarray(points)
    if arr.ndim < 2 or arr.shape[-1] != 3:
        raise InputError(f"expected points of shape (n_points, 3) or (height, width, 3), got {arr.shape}")
    if arr.dtype not in (np.float32, np.float64):
        arr = arr.astype(np.float64)
    out: NDArray[np.float32] | NDArray[np.float64] = np.ascontiguousarray(arr).reshape(-1, 3)
    return out


def _oriented(normal: NDArray[np.float64], offset: float) -> Plane:
    if offset < 0:
        normal, offset = -normal, -offset
    return Plane(normal, offset)


def plane_from_moments(
    moments: NDArray[np.float64], ref: NDArray[np.float64], backend: Backend = "numba"
) -> tuple[Plane, float]:
    """Least-squares plane (and rms distance) from moments accumulated about ``ref``.

    The moments are ``[n, sx, sy, sz, sxx, sxy, sxz, syy, syz, szz]``; the covariance is
    ``S / n - outer(mean, mean)``, the normal its smallest principal axis, oriented towards the origin.
    Runs once or twice a frame, right after the kernels have swept the caches, so the arithmetic is one
    kernel call (:func:`deixis.perception.kernels.moments_plane`, the same bits in both backends).
    """
    out = np.empty(5)
    status = kernels_for(backend).moments_plane(moments, ref, out)
    if status == 1:
        raise GeometryError(f"need at least 3 points to fit a plane, got {int(moments[0])}")
    if status == 2:
        raise GeometryError("the points are collinear or coincide: no plane through them")
    return _oriented(out[:3], float(out[3])), float(out[4])


def fit_plane_lstsq(points: ArrayLike) -> Plane:
    """Least-squares plane through points ``(n_points, 3)`` (NaN rows ignored), normal towards the origin."""
    pts = np.asarray(_flat(points), dtype=np.float64)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.shape[0] < 3:
        raise GeometryError(f"need at least 3 valid points to fit a plane, got {pts.shape[0]}")
    centroid = pts.mean(axis=0)
    _, s, vt = np.linalg.svd(pts - centroid, full_matrices=False)
    if s.shape[0] < 2 or s[1] <= 1e-9 * max(s[0], 1e-300):
        raise GeometryError("the points are collinear or coincide: no plane through them")
    normal = vt[-1]
    return _oriented(normal, -float(normal @ centroid))


def refit_plane(
    points: ArrayLike, plane: Plane, threshold: float, *, iterations: int = 1, backend: Backend = "numba"
) -> tuple[Plane, int, float, int]:
    """Refit ``plane`` by least squares to the points within ``threshold`` of it, ``iterations`` times.

    Returns ``(plane, n_inliers, rms, n_valid)``: the inlier count is that of the last refit's input
    set, ``n_valid`` the number of non-NaN points.
    """
    kernels = kernels_for(backend)
    flat = _flat(points)
    moments = np.zeros(11)
    current = plane
    count = 0
    rms = float("nan")
    for _ in range(max(1, iterations)):
        ref = -current.offset * current.normal  # the plane's point nearest the origin
        p4 = np.concatenate([current.normal, [current.offset]])
        count = _enough(kernels.plane_moments(flat, p4, float(threshold), ref, moments), threshold)
        current, rms = plane_from_moments(moments, ref, backend)
    return current, int(count), rms, int(moments[10])


def _sample_valid(flat: NDArray[np.floating], m: int, rng: np.random.Generator) -> NDArray[np.float64]:
    n = flat.shape[0]
    idx = rng.integers(0, n, size=min(4 * m, max(n, 1)))
    sample = flat[idx]
    sample = sample[np.isfinite(sample[:, 2])]
    if sample.shape[0] < m:  # sparse cloud: draw from the valid points directly
        valid = np.flatnonzero(np.isfinite(flat[:, 2]))
        if valid.size == 0:
            return np.zeros((0, 3))
        sample = flat[rng.choice(valid, size=min(m, valid.size), replace=False)]
    return np.ascontiguousarray(sample[:m], dtype=np.float64)


#: A higher plane competes with the best one when it is this close to parallel (radians) and lies this
#: many plane thresholds above it.
_COS_PARALLEL = float(np.cos(np.deg2rad(10.0)))
_ABOVE = 2.0


def _score(
    sample: NDArray[np.float64],
    triples: NDArray[np.int64],
    up: NDArray[np.float64],
    cos_min: float,
    threshold: float,
    backend: Backend = "numba",
) -> Plane | None:
    """The hypothesis through ``sample[triples[k]]`` with the most sample inliers, None if none has any.

    Hypotheses whose normal is farther than ``arccos(cos_min)`` from ``up`` do not count (``up`` zero:
    every orientation counts).
    """
    planes = np.zeros((triples.shape[0], 4))
    counts = np.zeros(triples.shape[0], dtype=np.int64)
    kernels_for(backend).ransac_score(sample, triples, up, cos_min, threshold, planes, counts)
    best = int(np.argmax(counts))
    return Plane(planes[best, :3], planes[best, 3]) if counts[best] >= 3 else None


_unit_triples: dict[int, NDArray[np.float64]] = {}


def _fixed_triples(n_hypotheses: int, n_points: int) -> NDArray[np.int64]:
    """Triples of indices below ``n_points`` from a fixed table: the second search's own, reproducible draws.

    A table of uniform numbers made once (seed 0) and scaled, so the search neither consumes the caller's
    generator nor pays for a new one.
    """
    if n_hypotheses not in _unit_triples:
        _unit_triples[n_hypotheses] = np.random.default_rng(0).random((n_hypotheses, 3))
    out: NDArray[np.int64] = (_unit_triples[n_hypotheses] * n_points).astype(np.int64)
    return out


def _support(sample: NDArray[np.float64], plane: Plane, height: float, threshold: float) -> int:
    """Sample points on ``plane`` or standing on it: from ``threshold`` below to ``height`` above."""
    h = sample @ plane.normal + plane.offset
    return int(np.count_nonzero((h >= -threshold) & (h <= height)))


def _best_hypothesis(
    sample: NDArray[np.float64], config: RansacConfig, gen: np.random.Generator, backend: Backend = "numba"
) -> Plane:
    """The supporting plane's hypothesis: the most sample inliers, unless a higher plane supports more.

    Objects hide the surface they stand on: 48 cans on a table leave it fewer pixels than the floor
    around it. So after the plane with the most inliers, the sample points above it are searched for a
    plane nearly parallel to it (within 10 degrees) and higher (more than two thresholds); the higher one
    is taken when more sample points lie on it or stand on it, up to ``support_height`` (its objects), than
    on the first. The second search draws its triples from a fixed table (:func:`_fixed_triples`), so the
    main generator's stream, and every result without a competing plane, are as before.
    """
    if sample.shape[0] < 3:
        raise GeometryError(f"no plane: the cloud has {sample.shape[0]} valid points")
    up = np.zeros(3) if config.up_hint is None else np.asarray(config.up_hint)
    triples = gen.integers(0, sample.shape[0], size=(config.n_hypotheses, 3))
    plane = _score(sample, triples, up, float(np.cos(config.max_tilt)), config.threshold, backend)
    if plane is None:
        raise GeometryError(f"no plane found{_tilt_text(config)}: no hypothesis had any support")
    height = config.support_height
    if height is None:
        return plane
    h = sample @ plane.normal + plane.offset
    above = np.compress(h > _ABOVE * config.threshold, sample, axis=0)  # faster than a boolean index
    if above.shape[0] < 3:
        return plane
    triples_above = _fixed_triples(config.n_hypotheses, above.shape[0])
    upper = _score(above, triples_above, plane.normal, _COS_PARALLEL, config.threshold, backend)
    if upper is None or upper.offset >= plane.offset:
        return plane
    below = int(np.count_nonzero((h >= -config.threshold) & (h <= height)))
    if _support(sample, upper, height, config.threshold) > below:
        return upper
    return plane


def _tilt_text(config: RansacConfig) -> str:
    if config.up_hint is None:
        return ""
    return f" within {np.rad2deg(config.max_tilt):.0f} deg of up {config.up_hint}"


def _checked(plane: Plane, n_in: int, rms: float, n_valid: int, config: RansacConfig) -> PlaneFit:
    """The refitted plane as a :class:`PlaneFit`, once it passes the tilt and support limits."""
    what = _tilt_text(config)
    if config.up_hint is not None and float(plane.normal @ np.asarray(config.up_hint)) < np.cos(
        config.max_tilt
    ):
        raise GeometryError(f"no plane found{what}: the best plane's refit tilted out of range")
    need = max(config.min_points, int(np.ceil(config.min_inliers * n_valid)))
    if n_in < need:
        raise GeometryError(
            f"no plane found{what}: the best has {n_in} inliers within {config.threshold * 1000:.0f} mm, "
            f"need {need} ({config.min_inliers:.0%} of {n_valid} valid points)"
        )
    return PlaneFit(plane, n_in, n_valid, rms, tracked=False)


def fit_plane_ransac(
    points: ArrayLike,
    config: RansacConfig = RansacConfig(),
    *,
    rng: np.random.Generator | int | None = None,
    backend: Backend = "numba",
) -> PlaneFit:
    """The dominant plane of a cloud ``(n_points, 3)`` or ``(height, width, 3)`` (NaN = invalid).

    Raises :class:`GeometryError` when the cloud is empty or no plane has enough support (see
    :class:`RansacConfig`).
    """
    gen = np.random.default_rng(rng)
    flat = _flat(points)
    plane = _best_hypothesis(_sample_valid(flat, config.n_sample, gen), config, gen, backend)
    plane, n_in, rms, n_valid = refit_plane(
        flat, plane, config.threshold, iterations=max(1, config.refits), backend=backend
    )
    return _checked(plane, n_in, rms, n_valid, config)


def fit_plane_ransac_depth(
    depth: NDArray[np.generic],
    intrinsics: Intrinsics,
    scale: float,
    out: NDArray[np.float32],
    config: RansacConfig = RansacConfig(),
    *,
    min_depth: float,
    max_depth: float,
    rng: np.random.Generator,
    backend: Backend = "numba",
) -> PlaneFit:
    """:func:`fit_plane_ransac` of the cloud of ``depth``, written into ``out`` ``(h * w, 3)`` on the way.

    The front end's fresh-plane path: the sample is drawn from the depth pixels (the same draws, and the
    same points, as :func:`fit_plane_ransac` would take from the finished cloud), so the hypotheses are
    scored before the cloud exists, and the first least-squares refit is accumulated by the sweep that
    computes the cloud (:func:`deixis.perception.kernels.depth_to_cloud_moments_band`, float64 points).
    ``depth`` is a checked C-contiguous image, ``scale`` metres per unit. Raises :class:`InputError` when
    no pixel has a valid reading, and :class:`GeometryError` when no plane is found.

    Further refits sweep only the blocks of pixels (64 of a row) that the first sweep found to hold a
    point within the band ``threshold + _BAND_OFFSET + _BAND_SLOPE * z`` of the hypothesis ``P0``: on
    the real frames about half of them. They find every inlier of the refitted plane ``P`` (decision:
    exact, not a heuristic), whenever ``|d - d0| <= _BAND_OFFSET`` and ``reach * |n - n0| <=
    _BAND_SLOPE`` (``reach`` the longest ray, :func:`_reach`; margins of 1e-9 m and 1e-7 cover the
    float32 rounding of the points and the arithmetic's): a point ``p`` has ``|p| <= reach * z``, so
    ``|P(p) - P0(p)| <= |n - n0| |p| + |d - d0| <= _BAND_OFFSET + _BAND_SLOPE * z``, and a point
    outside the band is farther than ``threshold`` from ``P``. When the plane moved more than that, the
    refit sweeps the whole cloud (:func:`deixis.perception.kernels.plane_moments`). The inliers are the
    same either way; the sums are added block span by block span, so the plane can differ in its last
    bits (about 1e-11 on the real frames) from a sweep over every pixel.
    """
    from deixis.perception.cloud import depth_z, points_at_pixels

    kernels = kernels_for(backend)
    k = intrinsics
    n = depth.size
    m = config.n_sample
    idx = rng.integers(0, n, size=min(4 * m, max(n, 1)))
    sample = np.empty((m, 3))
    got = kernels.sample_pixels(depth, idx, scale, k.fx, k.fy, k.cx, k.cy, min_depth, max_depth, sample)
    sample = sample[:got]
    if got < m:  # sparse depth: draw from the valid pixels directly
        valid = np.flatnonzero(depth_z(depth.reshape(-1), scale, min_depth, max_depth)[1])
        sample = np.zeros((0, 3))
        if valid.size:
            pick = rng.choice(valid, size=min(m, valid.size), replace=False)
            sample = points_at_pixels(depth, pick, k, scale, min_depth, max_depth)[0]
    sample = np.ascontiguousarray(sample[:m])
    if sample.shape[0] < 3:
        n_valid = kernels.depth_to_cloud(depth, scale, k.fx, k.fy, k.cx, k.cy, min_depth, max_depth, out)
        if n_valid == 0:
            raise InputError(
                f"the depth image has no valid depth readings (all zero, NaN or outside "
                f"{min_depth}-{max_depth} m)"
            )
    hypothesis = _best_hypothesis(sample, config, rng, backend)
    ref = -hypothesis.offset * hypothesis.normal
    moments = np.zeros(11)
    p4 = np.array([*hypothesis.normal, hypothesis.offset])
    near = np.empty((depth.shape[0], -(-depth.shape[1] // kernels.BLOCK)), dtype=np.bool_)
    band = np.array([config.threshold + _BAND_OFFSET, _BAND_SLOPE])
    kernels.depth_to_cloud_moments_band(
        depth, scale, k.fx, k.fy, k.cx, k.cy, min_depth, max_depth, p4, config.threshold, ref, out, moments,
        band, near,
    )  # fmt: skip
    n_in = _enough(int(moments[0]), config.threshold)
    plane, rms = plane_from_moments(moments, ref, backend)
    n_valid = int(moments[10])
    reach = _reach(intrinsics, depth.shape)
    for _ in range(config.refits - 1):
        ref = -plane.offset * plane.normal
        p4 = np.array([*plane.normal, plane.offset])
        shift = abs(plane.offset - hypothesis.offset) + 1e-9
        turn = float(np.linalg.norm(plane.normal - hypothesis.normal)) + 1e-7
        if shift <= _BAND_OFFSET and reach * turn <= _BAND_SLOPE:
            n_in = kernels.plane_moments_blocks(out, depth.shape[1], p4, config.threshold, ref, moments, near)
        else:
            n_in = kernels.plane_moments(out, p4, config.threshold, ref, moments)
        _enough(n_in, config.threshold)
        plane, rms = plane_from_moments(moments, ref, backend)
    return _checked(plane, n_in, rms, n_valid, config)


def _enough(n_in: int, threshold: float) -> int:
    """``n_in``, once it is enough to fit a plane (3)."""
    if n_in < 3:
        raise GeometryError(f"only {n_in} points lie within {threshold * 1000:.0f} mm of the plane")
    return n_in


#: The band of the fresh path's first sweep (:func:`fit_plane_ransac_depth`): ``threshold + _BAND_OFFSET +
#: _BAND_SLOPE * z`` metres about the hypothesis. Wide enough for the refits of the 76 real frames (their
#: planes move up to 5 cm and 1.7 degrees from the hypothesis), narrow enough to leave out half the pixels.
_BAND_OFFSET = 0.05
_BAND_SLOPE = 0.04


def _reach(intrinsics: Intrinsics, shape: tuple[int, ...]) -> float:
    """The largest ``|p| / z`` of a pixel's point: the length of the ray through the farthest image corner."""
    k = intrinsics
    u = max(abs(0 - k.cx), abs(shape[1] - 1 - k.cx)) / k.fx
    v = max(abs(0 - k.cy), abs(shape[0] - 1 - k.cy)) / k.fy
    return math.sqrt(1.0 + u * u + v * v) * (1.0 + 1e-9)


class PlaneTracker:
    """Track the dominant plane from frame to frame, re-running RANSAC only when it is lost.

    :meth:`update` refits the last plane from its inliers in the new cloud (one least-squares pass). It
    keeps the tracked plane when its support stays above ``keep`` times the support it had when it was
    last estimated by RANSAC and it moved less than ``max_shift`` metres / ``max_turn`` radians;
    otherwise (and on the first frame, or after :meth:`reset`) it runs :func:`fit_plane_ransac`.
    """

    def __init__(
        self,
        config: RansacConfig = RansacConfig(),
        *,
        keep: float = 0.7,
        max_shift: float = 0.05,
        max_turn: float = float(np.deg2rad(5.0)),
        rng: np.random.Generator | int | None = None,
        backend: Backend = "numba",
    ) -> None:
        if not 0 < keep <= 1:
            raise InputError(f"keep must be in (0, 1], got {keep}")
        kernels_for(backend)  # an unknown backend fails here, not at the first frame
        self.backend = backend
        self.config = config
        self.keep = keep
        self.max_shift = max_shift
        self.max_turn = max_turn
        self._rng = np.random.default_rng(rng)
        self._last: PlaneFit | None = None
        self._reference_support = 0.0
        self.n_reestimates = 0

    @property
    def plane(self) -> Plane | None:
        """The current plane, or None before the first frame."""
        return None if self._last is None else self._last.plane

    def reset(self) -> None:
        """Forget the plane: the next :meth:`update` runs RANSAC."""
        self._last = None

    def update(self, points: ArrayLike) -> PlaneFit:
        """The plane of this frame's cloud ``(height, width, 3)`` or ``(n_points, 3)``."""
        flat = _flat(points)
        if self._last is not None:
            try:
                plane, n_in, rms, n_valid = refit_plane(
                    flat, self._last.plane, self.config.threshold, backend=self.backend
                )
            except GeometryError:
                pass
            else:
                fit = self._judge(plane, n_in, rms, n_valid)
                if fit is not None:
                    return fit
        return self._reestimate(flat)

    def update_from_moments(
        self, points: ArrayLike, moments: NDArray[np.float64], ref: NDArray[np.float64]
    ) -> PlaneFit:
        """Like :meth:`update`, from the current plane's inlier ``moments`` already computed for ``points``.

        The moments are accumulated about ``ref`` (see :func:`deixis.perception.kernels.plane_moments`) by the
        fused depth-to-cloud fast path; falls back to RANSAC on ``points``.
        """
        if self._last is not None and moments[0] >= 3:
            try:
                plane, rms = plane_from_moments(moments, ref, self.backend)
            except GeometryError:
                pass
            else:
                fit = self._judge(plane, int(moments[0]), rms, int(moments[10]))
                if fit is not None:
                    return fit
        return self._reestimate(_flat(points))

    def adopt(self, fit: PlaneFit) -> PlaneFit:
        """Track from ``fit``, a plane RANSAC found elsewhere (:func:`fit_plane_ransac_depth`); returns it.

        What :meth:`update` does after its own RANSAC: the plane's support becomes the reference.
        """
        self.n_reestimates += 1
        self._last = fit
        self._reference_support = fit.inlier_fraction
        return fit

    @property
    def rng(self) -> np.random.Generator:
        """The generator RANSAC draws from (for a caller running RANSAC on the tracker's behalf)."""
        return self._rng

    def _judge(self, plane: Plane, n_in: int, rms: float, n_valid: int) -> PlaneFit | None:
        last = self._last
        assert last is not None
        support = n_in / n_valid if n_valid else 0.0
        turn = math.acos(min(max(float(plane.normal @ last.plane.normal), -1.0), 1.0))
        shift = abs(plane.offset - last.plane.offset)
        if (
            support >= self.keep * self._reference_support
            and turn <= self.max_turn
            and shift <= self.max_shift
        ):
            self._last = PlaneFit(plane, n_in, n_valid, rms, tracked=True)
            return self._last
        return None

    def _reestimate(self, flat: NDArray[np.floating]) -> PlaneFit:
        return self.adopt(fit_plane_ransac(flat, self.config, rng=self._rng, backend=self.backend))
