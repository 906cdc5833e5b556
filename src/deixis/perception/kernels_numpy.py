"""The front end's kernels in plain numpy and OpenCV, without numba.

The same functions, arguments and outputs as :mod:`deixis.perception.kernels`. Why a second set: a
one-shot ``deixis segment`` of one frame spends about 10 ms segmenting and some 0.5 s starting numba
(its import, its type registries, which import SciPy's linear algebra, and loading the cached
kernels). This module answers a single frame in tens of milliseconds and imports nothing beyond numpy
and OpenCV, so the command answers at once; sequences and the live loop, where numba's start-up is
paid once, keep the numba kernels (``SceneSegmenter(backend=...)``).

The results are the numba kernels' up to rounding: the same expressions in the same order, but numba
may fuse multiply-adds and reassociate sums (its fast-math flags), so a coordinate, a height or a sum
can differ in its last bits, and a pixel lying exactly on a threshold could be classed differently.
The two are compared on the 76 real RealSense frames and rendered scenes in
``tests/perception/test_kernels_numpy.py``: the same objects, pixel for pixel.

Connected components: the object pixels and the joins between neighbours (left, above) are drawn into
an image of twice the size, a pixel at ``(2i, 2j)`` and a join between two pixels on the cell between
them, and OpenCV labels its 4-connected components; the components are then numbered by their first
run in scan order, as the union-find of :func:`deixis.perception.kernels.label_runs` numbers them.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from deixis.perception.cloud import camera_xy, depth_z, pixel_points

__all__ = [
    "BLOCK",
    "EXCLUDED",
    "FLOATING",
    "INVALID",
    "PLANE",
    "TOO_LARGE",
    "TOO_TALL",
    "count_inliers",
    "depth_to_cloud",
    "depth_to_cloud_moments",
    "depth_to_cloud_moments_band",
    "gather_runs",
    "label_runs",
    "merge_runs",
    "moments_plane",
    "plane_moments",
    "plane_moments_blocks",
    "ransac_score",
    "sample_pixels",
    "select_objects",
]

#: Label codes of :func:`label_runs` (module docstring of :mod:`deixis.perception.kernels`).
INVALID = -1
PLANE = -2
EXCLUDED = -3

#: Bits of the shape flags of :func:`select_objects`.
TOO_LARGE = 1
TOO_TALL = 2
FLOATING = 4

_Array = NDArray[Any]


def _cloud64(
    depth: _Array,
    scale: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    min_depth: float,
    max_depth: float,
) -> tuple[_Array, _Array, _Array, _Array]:
    """Float64 camera coordinates ``(h*w,)`` of every pixel (NaN where invalid), and the valid mask."""
    h, w = depth.shape
    z, ok = depth_z(depth.reshape(-1), scale, min_depth, max_depth)
    i = np.repeat(np.arange(h, dtype=np.float64), w)
    x, y = camera_xy(z, i, np.tile(np.arange(w, dtype=np.float64), h), fx, fy, cx, cy)
    nan = np.float64(np.nan)
    return np.where(ok, x, nan), np.where(ok, y, nan), np.where(ok, z, nan), ok


def _store(out: _Array, x: _Array, y: _Array, z: _Array) -> None:
    flat = out.reshape(-1, 3)
    flat[:, 0] = x
    flat[:, 1] = y
    flat[:, 2] = z


def depth_to_cloud(
    depth: _Array,
    scale: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    min_depth: float,
    max_depth: float,
    out: _Array,
) -> int:
    """Fill ``out`` (h*w, 3) float32 from ``depth`` (h, w) times ``scale``; returns the valid count."""
    x, y, z, ok = _cloud64(depth, scale, fx, fy, cx, cy, min_depth, max_depth)
    _store(out, x, y, z)
    return int(np.count_nonzero(ok))


def sample_pixels(
    depth: _Array,
    pixels: _Array,
    scale: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    min_depth: float,
    max_depth: float,
    out: _Array,
) -> int:
    """The cloud's points at the valid ``pixels`` (flat indices, in order), until ``out`` ``(m, 3)`` fills."""
    pts, ok = pixel_points(
        depth, np.asarray(pixels, dtype=np.int64), scale, fx, fy, cx, cy, min_depth, max_depth
    )
    keep = np.flatnonzero(ok)[: out.shape[0]]
    out[: keep.size] = pts[keep]
    return int(keep.size)


def _moments(
    x: _Array, y: _Array, z: _Array, inlier: _Array, ref: _Array, moments: _Array, n_valid: int
) -> int:
    xr, yr, zr = x[inlier] - ref[0], y[inlier] - ref[1], z[inlier] - ref[2]
    moments[0] = xr.size
    moments[1:4] = xr.sum(), yr.sum(), zr.sum()
    moments[4:7] = (xr * xr).sum(), (xr * yr).sum(), (xr * zr).sum()
    moments[7:10] = (yr * yr).sum(), (yr * zr).sum(), (zr * zr).sum()
    moments[10] = n_valid
    return int(xr.size)


def depth_to_cloud_moments(
    depth: _Array,
    scale: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    min_depth: float,
    max_depth: float,
    plane: _Array,
    threshold: float,
    ref: _Array,
    out: _Array,
    moments: _Array,
) -> int:
    """:func:`depth_to_cloud` and the plane moments of :func:`plane_moments` (of the float64 points)."""
    args = (depth, scale, fx, fy, cx, cy, min_depth, max_depth)
    return _cloud_moments(*args, plane, threshold, ref, out, moments)[0]


def _cloud_moments(
    depth: _Array,
    scale: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    min_depth: float,
    max_depth: float,
    plane: _Array,
    threshold: float,
    ref: _Array,
    out: _Array,
    moments: _Array,
) -> tuple[int, _Array, _Array]:
    """:func:`depth_to_cloud_moments`'s inlier count, and the float64 ``z`` and plane distances it used."""
    x, y, z, ok = _cloud64(depth, scale, fx, fy, cx, cy, min_depth, max_depth)
    _store(out, x, y, z)
    with np.errstate(invalid="ignore"):
        dist = ((z * plane[2] + plane[3]) + y * plane[1]) + x * plane[0]
        inlier = np.abs(dist) <= threshold
    return _moments(x, y, z, inlier, ref, moments, int(np.count_nonzero(ok))), z, dist


#: Pixels a block of :func:`depth_to_cloud_moments_band` and :func:`plane_moments_blocks` (as in kernels).
BLOCK = 64


def _blocks_any(mask: _Array, n_blocks: int) -> _Array:
    """Per row of ``mask`` ``(h, w)``: whether each block of :data:`BLOCK` pixels has a True."""
    h, w = mask.shape
    padded = np.zeros((h, n_blocks * BLOCK), dtype=bool)
    padded[:, :w] = mask
    return np.asarray(padded.reshape(h, n_blocks, BLOCK).any(axis=2))


def depth_to_cloud_moments_band(
    depth: _Array,
    scale: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    min_depth: float,
    max_depth: float,
    plane: _Array,
    threshold: float,
    ref: _Array,
    out: _Array,
    moments: _Array,
    band: _Array,
    near: _Array,
) -> int:
    """:func:`depth_to_cloud_moments`, and the blocks with a point within ``band[0] + band[1] * z``.

    See :func:`deixis.perception.kernels.depth_to_cloud_moments_band`.
    """
    args = (depth, scale, fx, fy, cx, cy, min_depth, max_depth)
    n_in, z, dist = _cloud_moments(*args, plane, threshold, ref, out, moments)
    with np.errstate(invalid="ignore"):
        close = np.abs(dist) <= band[0] + band[1] * z
    near[:] = _blocks_any(close.reshape(depth.shape), near.shape[1])
    return n_in


def plane_moments_blocks(
    points: _Array, width: int, plane: _Array, threshold: float, ref: _Array, moments: _Array, near: _Array
) -> int:
    """:func:`plane_moments` of the points in the blocks marked in ``near``; ``moments[10]`` stays."""
    x, y, z, dist = _distances(points, plane)
    keep = np.repeat(near, BLOCK, axis=1)[:, :width].reshape(-1)
    with np.errstate(invalid="ignore"):
        inlier = (np.abs(dist) <= threshold) & keep[: x.size]
    return _moments(x, y, z, inlier, ref, moments, int(moments[10]))


def plane_moments(points: _Array, plane: _Array, threshold: float, ref: _Array, moments: _Array) -> int:
    """The count and moments about ``ref`` of the points within ``threshold`` of ``plane`` (see kernels)."""
    x, y, z, dist = _distances(points, plane)
    with np.errstate(invalid="ignore"):
        inlier = np.abs(dist) <= threshold
    return _moments(x, y, z, inlier, ref, moments, int(np.count_nonzero(z == z)))


def _distances(points: _Array, plane: _Array) -> tuple[_Array, _Array, _Array, _Array]:
    """A cloud's float64 coordinates and their signed distances to ``plane``, in the kernels' order."""
    p = points.reshape(-1, 3)
    x, y, z = (p[:, a].astype(np.float64) for a in range(3))
    with np.errstate(invalid="ignore"):
        dist = plane[0] * x + plane[1] * y + plane[2] * z + plane[3]
    return x, y, z, dist


def moments_plane(moments: _Array, ref: _Array, out: _Array) -> int:
    """The least-squares plane ``(nx, ny, nz, offset, rms)`` of ``moments`` about ``ref``, into ``out``.

    Returns 0, 1 (fewer than 3 points) or 2 (collinear); see kernels.moments_plane, which gives the same bits.
    """
    n, sx, sy, sz, sxx, sxy, sxz, syy, syz, szz = moments[:10].tolist()
    if n < 3:
        return 1
    mx, my, mz = sx / n, sy / n, sz / n
    cov = np.array(
        [
            [sxx / n - mx * mx, sxy / n - mx * my, sxz / n - mx * mz],
            [sxy / n - my * mx, syy / n - my * my, syz / n - my * mz],
            [sxz / n - mz * mx, syz / n - mz * my, szz / n - mz * mz],
        ]
    )
    evals, evecs = np.linalg.eigh(cov)
    n0, n1, n2 = evecs[:, 0].tolist()
    if not all(np.isfinite((n0, n1, n2))) or evals[1] <= 1e-14:
        return 2
    r0, r1, r2 = ref.tolist()
    c0, c1, c2 = r0 + mx, r1 + my, r2 + mz
    out[:5] = n0, n1, n2, -((n0 * c0 + n1 * c1) + n2 * c2), np.sqrt(max(evals[0], 0.0))
    return 0


def count_inliers(points: _Array, plane: _Array, threshold: float) -> int:
    """Number of points within ``threshold`` of ``plane``."""
    p = points.reshape(-1, 3)
    with np.errstate(invalid="ignore"):
        dist = plane[0] * p[:, 0] + plane[1] * p[:, 1] + plane[2] * p[:, 2] + plane[3]
        return int(np.count_nonzero(np.abs(dist) <= threshold))


def ransac_score(
    sample: _Array,
    triples: _Array,
    up: _Array,
    cos_min: float,
    threshold: float,
    planes: _Array,
    counts: _Array,
) -> None:
    """Score the plane hypotheses through ``sample[triples[k]]`` by their inlier count in ``sample``."""
    s = np.asarray(sample, dtype=np.float64)
    a, b, c = (s[triples[:, t]] for t in range(3))
    u, v = b - a, c - a
    nx = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    ny = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    nz = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    counts[:] = -1
    good = norm > 1e-12
    with np.errstate(invalid="ignore", divide="ignore"):
        nx, ny, nz = nx / norm, ny / norm, nz / norm
    d = -(nx * a[:, 0] + ny * a[:, 1] + nz * a[:, 2])
    flip = np.where(d < 0.0, -1.0, 1.0)
    nx, ny, nz, d = nx * flip, ny * flip, nz * flip, d * flip
    if up[0] != 0.0 or up[1] != 0.0 or up[2] != 0.0:
        with np.errstate(invalid="ignore"):
            good &= ~(nx * up[0] + ny * up[1] + nz * up[2] < cos_min)
    k = np.flatnonzero(good)
    planes[k, 0], planes[k, 1], planes[k, 2], planes[k, 3] = nx[k], ny[k], nz[k], d[k]
    for start in range(0, k.size, 64):  # 64 hypotheses at a time: a (64, m) block of distances
        kk = k[start : start + 64]
        dist = np.outer(nx[kk], s[:, 0]) + np.outer(ny[kk], s[:, 1]) + np.outer(nz[kk], s[:, 2]) + d[kk, None]
        counts[kk] = np.count_nonzero(np.abs(dist) <= threshold, axis=1)


def label_runs(
    points: _Array,
    width: int,
    plane: _Array,
    frame: _Array,
    inlier_threshold: float,
    min_height: float,
    max_height: float,
    jump_abs: float,
    jump_quad: float,
    labels: _Array,
    parent: _Array,
    run_start: _Array,
    run_len: _Array,
    run_low: _Array,
    run_sum: _Array,
    run_lo: _Array,
    run_hi: _Array,
    stats_height: float = np.inf,
) -> tuple[int, int]:
    """The components of the points standing on ``plane``, as runs.

    See :func:`deixis.perception.kernels.label_runs` for the rules and the outputs. Here ``parent[r]``
    is the root run of run ``r`` directly (the first run of its component).
    """
    n = points.shape[0]
    height = n // width
    p = points.reshape(n, 3)
    x, y, z = (p[:, a].astype(np.float64) for a in range(3))
    n0, n1, n2, d = (float(v) for v in plane[:4])
    with np.errstate(invalid="ignore"):
        hgt = ((x * n0 + d) + y * n1) + z * n2
        code = np.full(n, EXCLUDED, dtype=np.int32)
        code[np.abs(hgt) <= inlier_threshold] = PLANE
        code[z != z] = INVALID
        low = max(inlier_threshold, min_height)
        obj = (hgt > low) & (hgt <= max_height)
    code[obj] = 0
    labels[:n] = code
    n_pix = int(np.count_nonzero(obj))
    if n_pix == 0:
        return 0, 0

    grid_x, grid_y, grid_z = (a.reshape(height, width) for a in (x, y, z))
    img = obj.reshape(height, width)
    tol = grid_z * grid_z * jump_quad + jump_abs
    tol2 = tol * tol
    with np.errstate(invalid="ignore"):
        dx, dy, dz = (np.diff(g, axis=1) for g in (grid_x, grid_y, grid_z))
        left = np.zeros((height, width), dtype=bool)
        left[:, 1:] = img[:, 1:] & img[:, :-1] & ((dy * dy + dx * dx) + dz * dz < tol2[:, 1:])
        dx, dy, dz = (np.diff(g, axis=0) for g in (grid_x, grid_y, grid_z))
        above = img[1:] & img[:-1] & ((dy * dy + dx * dx) + dz * dz < tol2[1:])

    # Runs: object pixels not joined to their left neighbour start one.
    flat_obj = np.flatnonzero(obj)
    starts = ~left.reshape(-1)[flat_obj]
    n_runs = int(np.count_nonzero(starts))
    run_of = np.cumsum(starts) - 1  # each object pixel's run, in scan order
    begin = flat_obj[starts]
    run_start[:n_runs] = begin
    run_len[:n_runs] = np.diff(np.append(np.flatnonzero(starts), flat_obj.size))
    labels[flat_obj] = run_of

    # Per-run statistics; the pixels above stats_height count only towards the size and the top.
    h_obj = hgt[flat_obj]
    is_low = h_obj <= stats_height
    low_run = run_of[is_low]
    xs, ys, zs = x[flat_obj][is_low], y[flat_obj][is_low], z[flat_obj][is_low]
    run_low[:n_runs] = np.bincount(low_run, minlength=n_runs)
    for a, v in enumerate((xs, ys, zs)):
        run_sum[:n_runs, a] = np.bincount(low_run, weights=v, minlength=n_runs)
    q0 = (ys * frame[0, 1] + xs * frame[0, 0]) + zs * frame[0, 2]
    q1 = (ys * frame[1, 1] + xs * frame[1, 0]) + zs * frame[1, 2]
    run_first = np.flatnonzero(starts)  # each run's first object pixel (in flat_obj order)
    for a, v in enumerate((q0, q1, h_obj[is_low])):
        lo = np.full(flat_obj.size, np.inf)
        hi = np.full(flat_obj.size, -np.inf)
        lo[is_low] = v
        hi[is_low] = v
        run_lo[:n_runs, a] = np.minimum.reduceat(lo, run_first)
        if a < 2:
            run_hi[:n_runs, a] = np.maximum.reduceat(hi, run_first)
    run_hi[:n_runs, 2] = np.maximum.reduceat(h_obj, run_first)

    # Components: pixels at (2i, 2j), joins on the cells between them; OpenCV labels the 4-connected parts.
    cells = np.zeros((2 * height - 1, 2 * width - 1), dtype=np.uint8)
    cells[0::2, 0::2] = img
    cells[0::2, 1::2] = left[:, 1:]
    cells[1::2, 0::2] = above
    _, comp_img = cv2.connectedComponents(cells, connectivity=4, ltype=cv2.CV_32S)
    comp = comp_img[0::2, 0::2].reshape(-1)[begin]  # each run's component (OpenCV's numbering)
    _, first_run = np.unique(comp, return_index=True)
    root = np.empty(int(comp.max()) + 1, dtype=np.int64)
    root[comp[first_run]] = first_run
    parent[:n_runs] = root[comp]
    return n_runs, n_pix


def merge_runs(
    n_runs: int,
    width: int,
    parent: _Array,
    run_comp: _Array,
    run_start: _Array,
    run_len: _Array,
    run_low: _Array,
    run_sum: _Array,
    run_lo: _Array,
    run_hi: _Array,
    frame: _Array,
    origin: _Array,
    counts: _Array,
    counts_low: _Array,
    sums: _Array,
    lo: _Array,
    hi: _Array,
    bbox: _Array,
) -> int:
    """Number the components and merge the runs' statistics into them (see kernels.merge_runs)."""
    if n_runs == 0:
        return 0
    r = np.arange(n_runs)
    par = _roots(np.asarray(parent[:n_runs], dtype=np.int64))  # any forest with parent[r] <= r
    is_root = par == r
    rank = np.cumsum(is_root) - 1
    comp = rank[par]
    k = int(np.count_nonzero(is_root))
    run_comp[:n_runs] = comp
    lengths = run_len[:n_runs]
    counts[:k] = np.bincount(comp, weights=lengths, minlength=k).astype(np.int64)
    counts_low[:k] = np.bincount(comp, weights=run_low[:n_runs], minlength=k).astype(np.int64)
    for a in range(3):
        sums[:k, a] = np.bincount(comp, weights=run_sum[:n_runs, a], minlength=k)
    shift = (
        frame[0, 0] * origin[0] + frame[0, 1] * origin[1] + frame[0, 2] * origin[2],
        frame[1, 0] * origin[0] + frame[1, 1] * origin[1] + frame[1, 2] * origin[2],
        0.0,
    )
    lo[:k] = np.inf
    hi[:k] = -np.inf
    for a in range(3):
        np.minimum.at(lo[:, a], comp, run_lo[:n_runs, a] - shift[a] if a < 2 else run_lo[:n_runs, a])
        np.maximum.at(hi[:, a], comp, run_hi[:n_runs, a] - shift[a] if a < 2 else run_hi[:n_runs, a])
    starts = run_start[:n_runs]
    i = starts // width
    j = starts - i * width
    bbox[:k, 0:2] = 1 << 30
    bbox[:k, 2:4] = -1
    np.minimum.at(bbox[:, 0], comp, j)
    np.minimum.at(bbox[:, 1], comp, i)
    np.maximum.at(bbox[:, 2], comp, j + lengths - 1)
    np.maximum.at(bbox[:, 3], comp, i)
    return k


def gather_runs(
    points: _Array,
    n_runs: int,
    run_comp: _Array,
    run_start: _Array,
    run_len: _Array,
    remap: _Array,
    offsets: _Array,
    out_points: _Array,
    out_index: _Array,
) -> None:
    """Copy the points of kept components grouped by object, in pixel order (see kernels.gather_runs)."""
    if n_runs == 0:
        return
    obj = remap[run_comp[:n_runs]]
    kept = np.flatnonzero(obj >= 0)
    if kept.size == 0:
        return
    lengths = run_len[kept]
    total = int(lengths.sum())
    # Every pixel of the kept runs, in scan order, with its object; a stable sort groups them, and each
    # object's pixels go to its slot from offsets[o] on.
    pixel = np.repeat(run_start[kept] - np.cumsum(lengths) + lengths, lengths) + np.arange(total)
    owner = np.repeat(obj[kept], lengths)
    order = np.argsort(owner, kind="stable")
    pixel, owner = pixel[order], owner[order]
    per_object = np.bincount(owner)
    first = np.cumsum(per_object) - per_object  # where each object starts in the sorted order
    dest = offsets[owner] + (np.arange(total) - first[owner])
    out_index[dest] = pixel
    out_points[dest] = points.reshape(-1, 3)[pixel]


def _roots(parent: _Array) -> _Array:
    """Every node's root in a forest given by ``parent`` (pointer jumping until nothing changes)."""
    while True:
        up = parent[parent]
        if np.array_equal(up, parent):
            return parent
        parent = up


def _union(root: _Array, a: _Array, b: _Array) -> _Array:
    """Join ``a[i]`` with ``b[i]`` in the forest ``root``; a larger root always hangs under a smaller."""
    while True:
        root = _roots(root)
        ra, rb = root[a], root[b]
        apart = ra != rb
        if not apart.any():
            return root
        np.minimum.at(root, np.maximum(ra, rb)[apart], np.minimum(ra, rb)[apart])


def _overlapping(lo: _Array, hi: _Array, block: int = 1 << 20) -> Iterator[tuple[_Array, _Array]]:
    """Pairs ``(a, b)`` of the boxes ``lo``/``hi`` that overlap in both in-plane axes, in blocks.

    The same test as the numba kernel (``min(hi) - max(lo) > 0`` on u and on v), but only for pairs
    whose u ranges can meet: sorted by ``lo[:, 0]``, a box meets the ones after it that start before it
    ends. At most ``block`` pairs are tested at a time, so memory stays flat however many boxes.
    """
    n = lo.shape[0]
    order = np.argsort(lo[:, 0], kind="stable")
    lo_u = lo[order, 0]
    ends = np.searchsorted(lo_u, hi[order, 0], side="left")  # boxes before `ends` start before i ends
    counts = np.maximum(ends - np.arange(1, n + 1), 0)
    i = 0
    while i < n:
        j = i + max(1, int(np.searchsorted(np.cumsum(counts[i:]), block, side="right")))
        c = counts[i:j]
        if c.sum():
            first = np.repeat(np.arange(i, j), c)
            second = first + 1 + np.arange(int(c.sum())) - np.repeat(np.cumsum(c) - c, c)
            a, b = order[first], order[second]
            ou = np.minimum(hi[a, 0], hi[b, 0]) - np.maximum(lo[a, 0], lo[b, 0])
            ov = np.minimum(hi[a, 1], hi[b, 1]) - np.maximum(lo[a, 1], lo[b, 1])
            meet = (ou > 0) & (ov > 0)
            if meet.any():
                yield a[meet], b[meet]
        i = j


def _shape_flags(
    lo: _Array, hi: _Array, max_extent: float, max_object_height: float, max_bottom: float
) -> _Array:
    """Bits ``TOO_LARGE | TOO_TALL | FLOATING`` of in-plane boxes ``lo``/``hi`` ``(k, 3)``."""
    flags = np.zeros(lo.shape[0], dtype=np.int64)
    flags[np.maximum(hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1]) > max_extent] |= TOO_LARGE
    flags[hi[:, 2] > max_object_height] |= TOO_TALL
    flags[lo[:, 2] > max_bottom] |= FLOATING
    return flags


def select_objects(
    counts: _Array,
    sums: _Array,
    lo: _Array,
    hi: _Array,
    bbox: _Array,
    min_points: int,
    min_fragment: int,
    max_extent: float,
    max_object_height: float,
    max_bottom: float,
    min_top: float,
    merge: bool,
) -> tuple[_Array, _Array, _Array, _Array, _Array, _Array, _Array, _Array, int]:
    """The object rules on per-component statistics (see kernels.select_objects: the same results)."""
    k = counts.shape[0]
    has_box = bbox.shape[0] == k and k > 0
    lo, hi = lo[:k], hi[:k]
    flags = _shape_flags(lo, hi, max_extent, max_object_height, max_bottom)
    cand = np.flatnonzero((flags == 0) & (counts >= (min_fragment if merge else min_points)))
    n_cand = cand.size
    root = np.arange(n_cand)
    if merge and n_cand > 1:
        for a, b in _overlapping(lo[cand], hi[cand]):
            root = _union(root, a, b)
    # Components of the overlap graph; each one's root is its first candidate (unions keep the smaller
    # root, as in the numba kernel), and groups are numbered in the order of their roots.
    is_root = root == np.arange(n_cand)
    group = (np.cumsum(is_root) - 1)[root]
    n_groups = int(np.count_nonzero(is_root))
    g_first = cand[is_root]
    g_counts = np.bincount(group, weights=counts[cand], minlength=n_groups).astype(np.int64)
    g_sums = np.zeros((n_groups, 3))
    np.add.at(g_sums, group, sums[cand])  # in candidate order, as the numba kernel adds them
    g_lo = np.full((n_groups, 3), np.inf)
    g_hi = np.full((n_groups, 3), -np.inf)
    np.minimum.at(g_lo, group, lo[cand])
    np.maximum.at(g_hi, group, hi[cand])
    g_box = np.empty((n_groups, 4), dtype=np.int64)
    if has_box:
        g_box[:, :2] = np.iinfo(np.int64).max
        g_box[:, 2:] = np.iinfo(np.int64).min
        np.minimum.at(g_box[:, :2], group, bbox[cand, :2])
        np.maximum.at(g_box[:, 2:], group, bbox[cand, 2:])
    n_small = int(np.count_nonzero(counts < min_points))
    big = g_counts >= min_points
    g_flags = _shape_flags(g_lo, g_hi, max_extent, max_object_height, max_bottom)
    tall_enough = g_hi[:, 2] >= min_top
    keep = np.flatnonzero(big & (g_flags == 0) & tall_enough)
    too_large = g_first[big & (g_flags != 0)]
    n_small += int(np.count_nonzero(big & ~tall_enough))
    order = keep[np.argsort(g_sums[keep, 0] / g_counts[keep], kind="mergesort")]
    rank = np.full(n_groups, -1, dtype=np.int64)
    rank[order] = np.arange(order.size)
    object_of = np.full(k, -1, dtype=np.int64)
    object_of[cand] = rank[group]
    o_box = g_box[order] if has_box else np.zeros((0, 4), dtype=np.int64)
    return (
        flags,
        object_of,
        g_counts[order],
        g_sums[order],
        g_lo[order],
        g_hi[order],
        o_box,
        too_large,
        n_small,
    )
