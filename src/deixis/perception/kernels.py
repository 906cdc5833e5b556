"""Per-pixel kernels of the perception front end (numba, compiled on first use and cached on disk).

Everything here works on *flat* views: an organized cloud of shape ``(height, width, 3)`` is passed as
``(height * width, 3)`` (a free reshape of a C-contiguous array) with the width alongside. Invalid
points are NaN. Plane parameters are passed as ``(nx, ny, nz, d)`` with ``n·p + d = 0``. These are
implementation details of :mod:`deixis.perception.cloud`, :mod:`deixis.perception.planes` and
:mod:`deixis.perception.segment`; their plain-numpy counterparts (and tests against them) live there.

Label codes written by :func:`label_runs` (``labels`` array, one per pixel): ``>= 0`` the pixel's
run, ``-1`` invalid depth, ``-2`` plane inlier, ``-3`` excluded (below the plane, too low or too high
above it). :func:`select_objects` applies the object rules to the components' statistics.

Speed (see ``docs/PERCEPTION.md``): the sweeps go row by row, with branch-free loops that numba
vectorizes into row buffers, and the sequential parts (run scans, sums in pixel order) reading those.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Fast-math flags that keep NaN and infinity semantics (the kernels test ``z == z`` for invalid points):
#: contraction into fused multiply-adds, reassociation, no signed zeros, reciprocal approximations.
_FAST = {"contract", "reassoc", "nsz", "arcp"}

INVALID = -1
PLANE = -2
EXCLUDED = -3


#: Fast-math without reassociation, for the cloud kernels, whose results must not depend on how their
#: loops are vectorized: expressions are evaluated in the order written (multiply-adds may still be
#: fused, the same way in scalar and vector code) and sums accumulate in pixel order. The orders
#: written are the ones the earlier scalar kernels compiled to, so clouds and plane moments are bit for
#: bit theirs (on integer depth). :func:`label_runs` keeps ``_FAST``: compiled with it, its row loops
#: reproduce the earlier kernel's heights, in-plane positions and sums exactly (checked on the 76 real
#: frames), and its sums are sequential loops that the vectorizer leaves alone.
_ORDERED = {"contract", "nsz", "arcp"}


@numba.njit(cache=True, nogil=True, fastmath=_ORDERED)
def _cloud_row(drow, fi, scale, inv_fx, inv_fy, cx, min_depth, max_depth, xb, yb, zb, soa):  # type: ignore[no-untyped-def]
    """One image row: float64 camera coordinates into ``xb``, ``yb``, ``zb`` (NaN where invalid).

    Their float32 roundings go into the rows of ``soa`` (3, width); ``fi = i - cy``. Returns the valid count.
    Branch-free, so it vectorizes.
    """
    nan = np.nan
    n_valid = 0
    for j in range(drow.shape[0]):
        z = scale * drow[j]
        ok = z >= min_depth and z <= max_depth
        x = (z * (j - cx)) * inv_fx
        y = (fi * z) * inv_fy
        x = x if ok else nan
        y = y if ok else nan
        z = z if ok else nan
        xb[j] = x
        yb[j] = y
        zb[j] = z
        soa[0, j] = np.float32(x)
        soa[1, j] = np.float32(y)
        soa[2, j] = np.float32(z)
        n_valid += 1 if ok else 0
    return n_valid


@numba.njit(cache=True, nogil=True, fastmath=_ORDERED)
def _interleave_row(soa, orow):  # type: ignore[no-untyped-def]
    """``orow`` (3 * width,) = the columns of ``soa`` (3, width) one after another.

    A plain loop: the vectorizer turns a strided store of computed values into slow scatters, not this copy.
    """
    for j in range(soa.shape[1]):
        orow[3 * j] = soa[0, j]
        orow[3 * j + 1] = soa[1, j]
        orow[3 * j + 2] = soa[2, j]


@numba.njit(cache=True, nogil=True, fastmath=_ORDERED)
def depth_to_cloud(depth, scale, fx, fy, cx, cy, min_depth, max_depth, out):  # type: ignore[no-untyped-def]
    """Fill ``out`` (h*w, 3) float32 from ``depth`` (h, w) times ``scale``; returns the valid count."""
    h, w = depth.shape
    inv_fx = 1.0 / fx
    inv_fy = 1.0 / fy
    flat_depth = depth.reshape(-1)
    flat_out = out.reshape(-1)
    xb = np.empty(w)
    yb = np.empty(w)
    zb = np.empty(w)
    soa = np.empty((3, w), dtype=np.float32)
    n_valid = 0
    for i in range(h):
        drow = flat_depth[i * w : (i + 1) * w]
        n_valid += _cloud_row(drow, i - cy, scale, inv_fx, inv_fy, cx, min_depth, max_depth, xb, yb, zb, soa)
        _interleave_row(soa, flat_out[3 * i * w : 3 * (i + 1) * w])
    return n_valid


@numba.njit(cache=True, nogil=True, fastmath=_ORDERED)
def sample_pixels(depth, pixels, scale, fx, fy, cx, cy, min_depth, max_depth, out):  # type: ignore[no-untyped-def]
    """The cloud's points at the valid ``pixels`` (flat indices, in order) of ``depth``, until ``out`` fills.

    ``out`` ``(m, 3)`` float64 gets the float32 values :func:`depth_to_cloud` would write there (the same
    expressions), widened; returns how many were written (fewer than ``m`` when the pixels run out).
    """
    w = depth.shape[1]
    inv_fx = 1.0 / fx
    inv_fy = 1.0 / fy
    flat_depth = depth.reshape(-1)
    m = out.shape[0]
    c = 0
    for k in range(pixels.shape[0]):
        if c == m:
            break
        p = pixels[k]
        i = p // w
        j = p - i * w
        z = scale * flat_depth[p]
        if not (z >= min_depth and z <= max_depth):
            continue
        out[c, 0] = np.float64(np.float32((z * (j - cx)) * inv_fx))
        out[c, 1] = np.float64(np.float32(((i - cy) * z) * inv_fy))
        out[c, 2] = np.float64(np.float32(z))
        c += 1
    return c


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy")
def _moments_row(xb, yb, zb, plane, threshold, ref, acc):  # type: ignore[no-untyped-def]
    """Add the row's points within ``threshold`` of ``plane`` to the running moments ``acc`` (10,).

    The moments are about ``ref`` (see :func:`plane_moments`). Branch-free (points outside the band add
    zeros) and reassociated, so that the loop vectorizes: the row's sums are the vectorizer's partial sums,
    added to ``acc`` once per row.
    """
    n0, n1, n2, d = plane[0], plane[1], plane[2], plane[3]
    r0, r1, r2 = ref[0], ref[1], ref[2]
    c = sx = sy = sz = 0.0
    sxx = sxy = sxz = syy = syz = szz = 0.0
    for j in range(xb.shape[0]):
        x = xb[j]
        y = yb[j]
        z = zb[j]
        dist = ((z * n2 + d) + y * n1) + x * n0
        inlier = abs(dist) <= threshold  # False for NaN
        xr = x - r0 if inlier else 0.0
        yr = y - r1 if inlier else 0.0
        zr = z - r2 if inlier else 0.0
        c += 1.0 if inlier else 0.0
        sx += xr
        sy += yr
        sz += zr
        sxx += xr * xr
        sxy += xr * yr
        sxz += xr * zr
        syy += yr * yr
        syz += yr * zr
        szz += zr * zr
    acc[0] += c
    acc[1] += sx
    acc[2] += sy
    acc[3] += sz
    acc[4] += sxx
    acc[5] += sxy
    acc[6] += sxz
    acc[7] += syy
    acc[8] += syz
    acc[9] += szz


#: Pixels a block of :func:`depth_to_cloud_moments_band` and :func:`plane_moments_blocks`: a row is cut
#: into blocks of this many pixels (the last one shorter).
BLOCK = 64


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy")
def _band_row(xb, yb, zb, plane, offset, slope, near_row):  # type: ignore[no-untyped-def]
    """``near_row[b]``: whether block ``b`` of the row has a point within ``offset + slope * z`` of ``plane``.

    Branch-free counts per block (False for NaN points), so that the loop vectorizes.
    """
    n0, n1, n2, d = plane[0], plane[1], plane[2], plane[3]
    w = xb.shape[0]
    for b in range(near_row.shape[0]):
        c = 0
        for j in range(b * BLOCK, min(w, (b + 1) * BLOCK)):
            z = zb[j]
            dist = ((z * n2 + d) + yb[j] * n1) + xb[j] * n0
            c += 1 if abs(dist) <= offset + slope * z else 0
        near_row[b] = c > 0


@numba.njit(cache=True, nogil=True, fastmath=_ORDERED)
def depth_to_cloud_moments(  # type: ignore[no-untyped-def]
    depth, scale, fx, fy, cx, cy, min_depth, max_depth, plane, threshold, ref, out, moments
):
    """:func:`depth_to_cloud` and the plane moments of :func:`plane_moments` in one sweep.

    The tracked-plane fast path; the moments are those of the float64 points, before their rounding to
    float32.
    """
    return _cloud_moments_sweep(
        depth, scale, fx, fy, cx, cy, min_depth, max_depth, plane, threshold, ref, out, moments, None, None
    )


@numba.njit(cache=True, nogil=True, fastmath=_ORDERED)
def depth_to_cloud_moments_band(  # type: ignore[no-untyped-def]
    depth, scale, fx, fy, cx, cy, min_depth, max_depth, plane, threshold, ref, out, moments, band, near
):
    """:func:`depth_to_cloud_moments`, and which blocks of pixels hold a point near ``plane``.

    ``near`` ``(h, ceil(w / BLOCK))`` bool gets, per block of :data:`BLOCK` pixels of a row, whether one
    of its points (float64, before the rounding to float32) lies within ``band[0] + band[1] * z`` of
    ``plane``. The fresh-plane path: a later refit's inliers lie in those blocks when its plane is close
    enough to this one (:func:`plane_moments_blocks`). The cloud and the moments are those of
    :func:`depth_to_cloud_moments`, bit for bit (the same sweep; the band test is a loop of its own).
    """
    return _cloud_moments_sweep(
        depth, scale, fx, fy, cx, cy, min_depth, max_depth, plane, threshold, ref, out, moments, band, near
    )


@numba.njit(cache=True, nogil=True, fastmath=_ORDERED, inline="always")
def _cloud_moments_sweep(  # type: ignore[no-untyped-def]
    depth, scale, fx, fy, cx, cy, min_depth, max_depth, plane, threshold, ref, out, moments, band, near
):
    """The sweep of both: the band test runs only when ``near`` is given (None: decided at compile time)."""
    h, w = depth.shape
    inv_fx = 1.0 / fx
    inv_fy = 1.0 / fy
    flat_depth = depth.reshape(-1)
    flat_out = out.reshape(-1)
    xb = np.empty(w)
    yb = np.empty(w)
    zb = np.empty(w)
    soa = np.empty((3, w), dtype=np.float32)
    acc = np.zeros(10)
    n_valid = 0
    for i in range(h):
        drow = flat_depth[i * w : (i + 1) * w]
        n_valid += _cloud_row(drow, i - cy, scale, inv_fx, inv_fy, cx, min_depth, max_depth, xb, yb, zb, soa)
        _interleave_row(soa, flat_out[3 * i * w : 3 * (i + 1) * w])
        _moments_row(xb, yb, zb, plane, threshold, ref, acc)
        if near is not None:
            _band_row(xb, yb, zb, plane, band[0], band[1], near[i])
    moments[:10] = acc
    moments[10] = n_valid
    return int(acc[0])


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy")
def _moments_span(flat, k0, k1, plane, threshold, ref, acc):  # type: ignore[no-untyped-def]
    """Add to ``acc`` the moments of the points ``k0..k1 - 1`` of ``flat`` within ``threshold`` of ``plane``.

    ``flat`` is a cloud's ``(3 n,)`` view; returns how many of those points are valid (non-NaN). The loop
    of :func:`plane_moments` and :func:`plane_moments_blocks`: branch-free (points outside the band add
    zeros), so that it vectorizes, and reassociated (the sums' order is the vectorizer's).
    """
    n0, n1, n2, d = plane[0], plane[1], plane[2], plane[3]
    r0, r1, r2 = ref[0], ref[1], ref[2]
    c = n_valid = sx = sy = sz = 0.0
    sxx = sxy = sxz = syy = syz = szz = 0.0
    for k in range(k0, k1):
        u = np.uintp(3 * k)
        x = np.float64(flat[u])
        y = np.float64(flat[u + 1])
        z = np.float64(flat[u + 2])
        n_valid += 1.0 if z == z else 0.0
        dist = n0 * x + n1 * y + n2 * z + d
        inlier = abs(dist) <= threshold  # False for NaN
        xr = x - r0 if inlier else 0.0
        yr = y - r1 if inlier else 0.0
        zr = z - r2 if inlier else 0.0
        c += 1.0 if inlier else 0.0
        sx += xr
        sy += yr
        sz += zr
        sxx += xr * xr
        sxy += xr * yr
        sxz += xr * zr
        syy += yr * yr
        syz += yr * zr
        szz += zr * zr
    acc[0] += c
    acc[1] += sx
    acc[2] += sy
    acc[3] += sz
    acc[4] += sxx
    acc[5] += sxy
    acc[6] += sxz
    acc[7] += syy
    acc[8] += syz
    acc[9] += szz
    return n_valid


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy")
def plane_moments_blocks(points, width, plane, threshold, ref, moments, near):  # type: ignore[no-untyped-def]
    """:func:`plane_moments` of the points in the blocks marked in ``near`` only (the others count nothing).

    ``points`` ``(h * width, 3)`` C-contiguous, an organized cloud; ``near`` ``(h, ceil(width / BLOCK))``
    as :func:`depth_to_cloud_moments_band` writes it. Fills ``moments[:10]`` and leaves ``moments[10]``
    (the valid count, which the blocks cannot tell) as it is; returns the inlier count. Consecutive marked
    blocks are swept as one span; the sums' order is the vectorizer's within each span, so they can differ
    from :func:`plane_moments`'s in the last bits.
    """
    h, nb = near.shape
    flat = points.reshape(-1)
    acc = np.zeros(10)
    k0 = -1  # the open span's first point, -1 for none
    for i in range(h):
        row = i * width
        for b in range(nb):
            if near[i, b]:
                if k0 < 0:
                    k0 = row + b * BLOCK
            elif k0 >= 0:
                _moments_span(flat, k0, row + b * BLOCK, plane, threshold, ref, acc)
                k0 = -1
    if k0 >= 0:
        _moments_span(flat, k0, h * width, plane, threshold, ref, acc)
    moments[:10] = acc
    return int(acc[0])


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy")
def plane_moments(points, plane, threshold, ref, moments):  # type: ignore[no-untyped-def]
    """Accumulate the count and moments about ``ref`` of the points within ``threshold`` of ``plane``.

    ``moments = [n, sx, sy, sz, sxx, sxy, sxz, syy, syz, szz, n_valid]`` (float64): the count, the first and
    second moments, and last the count of every valid (non-NaN) point. Returns the inlier count.
    ``points`` ``(n, 3)`` C-contiguous float32 or float64. One :func:`_moments_span` over every point.
    """
    acc = np.zeros(10)
    n_valid = _moments_span(points.reshape(-1), 0, points.shape[0], plane, threshold, ref, acc)
    moments[:10] = acc
    moments[10] = n_valid
    return int(acc[0])


@numba.njit(cache=True, nogil=True)
def moments_plane(moments, ref, out):  # type: ignore[no-untyped-def]
    """The least-squares plane of ``moments`` accumulated about ``ref`` (see :func:`plane_moments`).

    ``out`` (5,) gets ``(nx, ny, nz, offset, rms)``: the smallest principal axis of the points' scatter,
    the offset through their centroid (not yet oriented) and the rms distance. Returns 0, or 1 when fewer
    than 3 points were summed and 2 when they are collinear or coincide (``out`` is then undefined).
    Plain IEEE arithmetic (no fast-math), in the order of
    :func:`deixis.perception.kernels_numpy.moments_plane`, and numba's ``eigh`` is LAPACK's ``dsyevd``
    as numpy's is: the two give the same bits. One compiled call instead of a dozen numpy ones, which
    cost some 0.1 ms right after a sweep has evicted the interpreter's caches.
    """
    n = moments[0]
    if n < 3:
        return 1
    mx, my, mz = moments[1] / n, moments[2] / n, moments[3] / n
    cov = np.empty((3, 3))
    cov[0, 0] = moments[4] / n - mx * mx
    cov[0, 1] = moments[5] / n - mx * my
    cov[0, 2] = moments[6] / n - mx * mz
    cov[1, 0] = moments[5] / n - my * mx
    cov[1, 1] = moments[7] / n - my * my
    cov[1, 2] = moments[8] / n - my * mz
    cov[2, 0] = moments[6] / n - mz * mx
    cov[2, 1] = moments[8] / n - mz * my
    cov[2, 2] = moments[9] / n - mz * mz
    evals, evecs = np.linalg.eigh(cov)
    n0, n1, n2 = evecs[0, 0], evecs[1, 0], evecs[2, 0]
    if not (np.isfinite(n0) and np.isfinite(n1) and np.isfinite(n2)) or evals[1] <= 1e-14:
        return 2
    c0, c1, c2 = ref[0] + mx, ref[1] + my, ref[2] + mz
    out[0] = n0
    out[1] = n1
    out[2] = n2
    out[3] = -((n0 * c0 + n1 * c1) + n2 * c2)
    out[4] = math.sqrt(max(evals[0], 0.0))
    return 0


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def count_inliers(points, plane, threshold):  # type: ignore[no-untyped-def]
    """Number of points within ``threshold`` of ``plane``."""
    n0, n1, n2, d = plane[0], plane[1], plane[2], plane[3]
    c = 0
    for k in range(points.shape[0]):
        dist = n0 * points[k, 0] + n1 * points[k, 1] + n2 * points[k, 2] + d
        if abs(dist) <= threshold:
            c += 1
    return c


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def ransac_score(sample, triples, up, cos_min, threshold, planes, counts):  # type: ignore[no-untyped-def]
    """Score plane hypotheses through ``sample[triples[k]]`` by their inlier count in ``sample``.

    ``planes[k]`` gets the hypothesis, normal oriented towards the origin (the camera: ``d >= 0``);
    degenerate triples, and (when ``up`` is non-zero) normals more than ``arccos(cos_min)`` away from
    ``up``, get ``counts[k] = -1``.
    """
    m = sample.shape[0]
    use_up = up[0] != 0.0 or up[1] != 0.0 or up[2] != 0.0
    for k in range(triples.shape[0]):
        a = triples[k, 0]
        b = triples[k, 1]
        c = triples[k, 2]
        ux = sample[b, 0] - sample[a, 0]
        uy = sample[b, 1] - sample[a, 1]
        uz = sample[b, 2] - sample[a, 2]
        vx = sample[c, 0] - sample[a, 0]
        vy = sample[c, 1] - sample[a, 1]
        vz = sample[c, 2] - sample[a, 2]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        counts[k] = -1
        if not norm > 1e-12:
            continue
        nx /= norm
        ny /= norm
        nz /= norm
        d = -(nx * sample[a, 0] + ny * sample[a, 1] + nz * sample[a, 2])
        if d < 0.0:
            nx, ny, nz, d = -nx, -ny, -nz, -d
        if use_up and nx * up[0] + ny * up[1] + nz * up[2] < cos_min:
            continue
        planes[k, 0] = nx
        planes[k, 1] = ny
        planes[k, 2] = nz
        planes[k, 3] = d
        cnt = 0
        for i in range(m):
            dist = nx * sample[i, 0] + ny * sample[i, 1] + nz * sample[i, 2] + d
            if abs(dist) <= threshold:
                cnt += 1
        counts[k] = cnt


@numba.njit(cache=True, nogil=True, inline="always")
def _find(parent, x):  # type: ignore[no-untyped-def]
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def label_runs(  # type: ignore[no-untyped-def]
    points,
    width,
    plane,
    frame,
    inlier_threshold,
    min_height,
    max_height,
    jump_abs,
    jump_quad,
    labels,
    parent,
    run_start,
    run_len,
    run_low,
    run_sum,
    run_lo,
    run_hi,
    stats_height=np.inf,
):
    """Connected components of the points standing on ``plane`` (the [29] approach), first pass.

    A pixel is an object pixel when its height ``h = n·p + d`` above the plane is in
    ``(max(inlier_threshold, min_height), max_height]``. Two 4-neighbouring object pixels are joined
    when their 3D distance is below ``jump_abs + jump_quad * z^2`` (a depth-discontinuity cut that
    grows like the sensor's depth noise).

    Run-based: joined pixels of one row form a *run* (``run_start`` flat index, ``run_len``); runs are
    numbered in scan order and their number written to ``labels`` (negative codes, module docstring,
    for the other pixels). A run is merged with each run of the row above that it touches through a
    joined vertical pair, in a union-find forest over runs in ``parent`` (always ``parent[r] <= r``:
    unions keep the smaller root). Per run it accumulates the coordinate sums and the bounds of
    ``(u, v, h)``, where ``u``, ``v`` are the first two rows of ``frame`` applied to ``p`` (the
    in-plane axes; see :func:`merge_runs`). Pixels higher than ``stats_height`` still join components
    and raise their top, but skip the sums and in-plane bounds (``run_low`` counts the pixels that
    do): their component is too tall to be an object anyway, and a person, a sofa and a wall are most
    of a living-room frame. Run arrays need room for every run (at most one per pixel). Returns
    ``(n_runs, n_object_pixels)``.

    Each row is done in steps: a branch-free (vectorized) loop computes every pixel's coordinates,
    height and label code into row buffers; rows without object pixels stop there; between the first
    and the last object pixel, a branch-free loop finds the joins to the left neighbour; a scan cuts
    the row into runs and sums each run's pixels in order (computing the in-plane position of those
    pixels only); and each run is joined to the runs above it that overlap it, testing the pixel pairs
    of each overlap only until the first joined one (the vertical joins are not computed for the whole
    row: a pair of runs needs one or two). Indices inside a row are unsigned, so numba drops its
    negative-index wraparound from the inner loops.
    """
    n = points.shape[0]
    height = n // width
    flat = points.reshape(-1)
    n0, n1, n2, d = plane[0], plane[1], plane[2], plane[3]
    f00, f01, f02 = frame[0, 0], frame[0, 1], frame[0, 2]
    f10, f11, f12 = frame[1, 0], frame[1, 1], frame[1, 2]
    low = max(inlier_threshold, min_height)
    inf = np.inf
    xyz = np.empty((2, 3, width))  # this row's and the previous row's coordinates, alternating
    hb = np.empty(width)  # heights
    left_all = np.zeros(width, dtype=np.bool_)  # joined to the left
    n_runs = 0
    n_pix = 0
    prev_first = 0  # the first run of the row above
    for i in range(height):
        row = i * width
        p = flat[3 * row : 3 * (row + width)]
        lab = labels[row : row + width]
        cur = xyz[i & 1]
        xb, yb, zb = cur[0], cur[1], cur[2]
        for j in range(width):
            x = np.float64(p[3 * j])
            y = np.float64(p[3 * j + 1])
            z = np.float64(p[3 * j + 2])
            xb[j] = x
            yb[j] = y
            zb[j] = z
            hgt = ((x * n0 + d) + y * n1) + z * n2
            hb[j] = hgt
            code = np.int32(-3)
            if abs(hgt) <= inlier_threshold:
                code = np.int32(-2)
            if z != z:
                code = np.int32(-1)
            if hgt > low and hgt <= max_height:
                code = np.int32(0)
            lab[j] = code
        start = width  # the row's object pixels lie in [start, end)
        for j in range(width):
            if lab[j] >= 0:
                start = j
                break
        end = 0
        for j in range(width - 1, start - 1, -1):
            if lab[j] >= 0:
                end = j + 1
                break
        if end == 0:  # no object pixel in this row (most rows of a tabletop frame)
            prev_first = n_runs
            continue
        # Joins to the left over [start, end): object pixels j - 1 and j continue one run. (Joins to the
        # pixel above are tested where the runs meet, below: a few pixels a pair of runs, not the row.)
        xs, ys, zs = xb[start:end], yb[start:end], zb[start:end]
        left = left_all[start:end]
        ls = lab[start:end]
        left[0] = False
        for j in range(1, end - start):
            z = zs[j]
            tol = (z * z) * jump_quad + jump_abs
            dx = xs[j] - xs[j - 1]
            dy = ys[j] - ys[j - 1]
            dz = z - zs[j - 1]
            both = (ls[j] >= 0) & (ls[j - 1] >= 0)
            left[j] = both & ((dy * dy + dx * dx) + dz * dz < tol * tol)
        left = left_all
        prev = xyz[(i + 1) & 1]
        xp, yp, zp = prev[0], prev[1], prev[2]
        first = n_runs
        up = prev_first
        row_up = row - width
        j = start
        while j < end:
            if lab[np.uintp(j)] < 0:
                j += 1
                continue
            a = j
            j += 1
            while j < end and left[np.uintp(j)]:
                j += 1
            r = n_runs
            n_runs += 1
            parent[r] = r
            run_start[r] = row + a
            run_len[r] = j - a
            n_pix += j - a
            cnt = 0
            s0 = s1 = s2 = 0.0
            l0 = l1 = l2 = inf
            h0 = h1 = h2 = -inf
            for t in range(a, j):
                ut = np.uintp(t)
                lab[ut] = r
                hgt = hb[ut]
                h2 = max(h2, hgt)
                if hgt <= stats_height:
                    cnt += 1
                    x = xb[ut]
                    y = yb[ut]
                    z = zb[ut]
                    s0 += x
                    s1 += y
                    s2 += z
                    q0 = (y * f01 + x * f00) + z * f02
                    q1 = (y * f11 + x * f10) + z * f12
                    l0 = min(l0, q0)
                    h0 = max(h0, q0)
                    l1 = min(l1, q1)
                    h1 = max(h1, q1)
                    l2 = min(l2, hgt)
            run_low[r] = cnt
            run_sum[r, 0] = s0
            run_sum[r, 1] = s1
            run_sum[r, 2] = s2
            run_lo[r, 0] = l0
            run_lo[r, 1] = l1
            run_lo[r, 2] = l2
            run_hi[r, 0] = h0
            run_hi[r, 1] = h1
            run_hi[r, 2] = h2
            # The runs above that overlap [a, j): skip those that end before a, then test each.
            while up < first and run_start[up] - row_up + run_len[up] <= a:
                up += 1
            u = up
            while u < first:
                u0 = run_start[u] - row_up
                if u0 >= j:
                    break
                for t in range(max(u0, a), min(u0 + run_len[u], j)):
                    ut = np.uintp(t)
                    z = zb[ut]
                    tol = (z * z) * jump_quad + jump_abs
                    dx = xb[ut] - xp[ut]
                    dy = yb[ut] - yp[ut]
                    dz = z - zp[ut]
                    if (dy * dy + dx * dx) + dz * dz < tol * tol:
                        ra = _find(parent, u)
                        rb = _find(parent, r)
                        if ra < rb:
                            parent[rb] = ra
                        elif rb < ra:
                            parent[ra] = rb
                        break
                u += 1
        prev_first = first
    return n_runs, n_pix


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def merge_runs(  # type: ignore[no-untyped-def]
    n_runs,
    width,
    parent,
    run_comp,
    run_start,
    run_len,
    run_low,
    run_sum,
    run_lo,
    run_hi,
    frame,
    origin,
    counts,
    counts_low,
    sums,
    lo,
    hi,
    bbox,
):
    """Second pass, over runs only: number the components and merge the runs' statistics into them.

    Components are numbered ``0..n-1`` (``run_comp[r]``); the statistics go into per-component ``counts`` (and
    ``counts_low``, the pixels that entered the sums and in-plane bounds; see :func:`label_runs`), ``sums``,
    bounds ``lo``/``hi`` of ``(u, v, h)`` and pixel ``bbox = (u_min, v_min, u_max, v_max)`` (inclusive).

    Runs are visited in increasing order; since ``parent[r] <= r``, ``parent[r]`` already points at
    its final root then, so one indirection finds the root, and roots are numbered before their
    members. The in-plane bounds of :func:`label_runs` are about the camera origin; they are shifted
    here to be about ``origin`` (a point of the plane): ``u - frame[0] @ origin``. Component arrays
    need a row per component (``n_runs`` rows are always enough). Returns the component count.
    """
    n_comp = 0
    for r in range(n_runs):
        p = parent[r]
        if p == r:
            run_comp[r] = n_comp
            n_comp += 1
        else:
            root = parent[np.uintp(p)]
            parent[r] = root
            run_comp[r] = run_comp[np.uintp(root)]
    for c in range(n_comp):
        counts[c] = 0
        counts_low[c] = 0
        lo[c, 0] = lo[c, 1] = lo[c, 2] = np.inf
        hi[c, 0] = hi[c, 1] = hi[c, 2] = -np.inf
        sums[c, 0] = sums[c, 1] = sums[c, 2] = 0.0
        bbox[c, 0] = bbox[c, 1] = 1 << 30
        bbox[c, 2] = bbox[c, 3] = -1
    shift0 = frame[0, 0] * origin[0] + frame[0, 1] * origin[1] + frame[0, 2] * origin[2]
    shift1 = frame[1, 0] * origin[0] + frame[1, 1] * origin[1] + frame[1, 2] * origin[2]
    i = 0
    row = 0
    for r in range(n_runs):
        comp = np.uintp(run_comp[r])
        counts[comp] += run_len[r]
        counts_low[comp] += run_low[r]
        for a in range(3):
            sums[comp, a] += run_sum[r, a]
        lo[comp, 0] = min(lo[comp, 0], run_lo[r, 0] - shift0)
        hi[comp, 0] = max(hi[comp, 0], run_hi[r, 0] - shift0)
        lo[comp, 1] = min(lo[comp, 1], run_lo[r, 1] - shift1)
        hi[comp, 1] = max(hi[comp, 1], run_hi[r, 1] - shift1)
        lo[comp, 2] = min(lo[comp, 2], run_lo[r, 2])
        hi[comp, 2] = max(hi[comp, 2], run_hi[r, 2])
        k = run_start[r]
        if k < row or k - row >= width:  # a new row (runs come in scan order): divide only then
            i = k // width
            row = i * width
        j = k - row
        bbox[comp, 0] = min(bbox[comp, 0], j)
        bbox[comp, 1] = min(bbox[comp, 1], i)
        bbox[comp, 2] = max(bbox[comp, 2], j + run_len[r] - 1)
        bbox[comp, 3] = max(bbox[comp, 3], i)
    return n_comp


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def gather_runs(points, n_runs, run_comp, run_start, run_len, remap, offsets, out_points, out_index):  # type: ignore[no-untyped-def]
    """Copy the points of kept components grouped by object.

    Component ``c`` goes to object ``remap[c]`` (``-1``: dropped), filling
    ``out_points[offsets[o]:offsets[o + 1]]`` in pixel order and ``out_index`` with the flat pixel indices.
    """
    fill = offsets[:-1].copy()
    for r in range(n_runs):
        o = remap[run_comp[r]]
        if o < 0:
            continue
        f = fill[o]
        k0 = run_start[r]
        for t in range(run_len[r]):
            out_points[f + t, 0] = points[k0 + t, 0]
            out_points[f + t, 1] = points[k0 + t, 1]
            out_points[f + t, 2] = points[k0 + t, 2]
            out_index[f + t] = k0 + t
        fill[o] = f + run_len[r]


#: Bits of the shape flags of :func:`select_objects`.
TOO_LARGE = 1
TOO_TALL = 2
FLOATING = 4


@numba.njit(cache=True, nogil=True)
def _shape_flags(lo, hi, max_extent, max_object_height, max_bottom):  # type: ignore[no-untyped-def]
    """Bits ``TOO_LARGE | TOO_TALL | FLOATING`` of one in-plane box ``lo``/``hi`` (3,)."""
    f = 0
    if max(hi[0] - lo[0], hi[1] - lo[1]) > max_extent:
        f |= TOO_LARGE
    if hi[2] > max_object_height:
        f |= TOO_TALL
    if lo[2] > max_bottom:
        f |= FLOATING
    return f


@numba.njit(cache=True, nogil=True)
def select_objects(  # type: ignore[no-untyped-def]
    counts,
    sums,
    lo,
    hi,
    bbox,
    min_points,
    min_fragment,
    max_extent,
    max_object_height,
    max_bottom,
    min_top,
    merge,
):
    """The object rules of :mod:`deixis.perception.segment` on per-component statistics, in one call.

    Components (``counts``, ``sums``, bounds ``lo``/``hi`` of ``(u, v, h)``, pixel ``bbox``; give a
    ``(0, 4)`` ``bbox`` for none) are grouped: with ``merge``, the components within the size limits
    with at least ``min_fragment`` points, joined where their in-plane boxes overlap (transitively);
    otherwise each component within the limits with at least ``min_points``. Groups are numbered by
    their first component and merged in component order (sums added in that order). A group is an
    object when it has ``min_points``, its merged box is within the limits and its top reaches
    ``min_top``; objects are ordered by centroid ``x`` (stable). Plain IEEE arithmetic throughout.

    Returns ``(flags, object_of, counts, sums, lo, hi, bbox, too_large, n_small)``: the shape bits
    of each component, each component's object (``-1`` for none), the objects' merged statistics,
    the first components of the groups with ``min_points`` whose merged box breaks the limits, and
    the count of the components and groups dropped silently (fewer than ``min_points`` points, or
    not prominent).
    """
    k = counts.shape[0]
    has_box = bbox.shape[0] == k and k > 0
    flags = np.zeros(k, dtype=np.int64)
    for c in range(k):
        flags[c] = _shape_flags(lo[c], hi[c], max_extent, max_object_height, max_bottom)
    # Candidates, then groups over them (a union-find with the smaller root; few candidates).
    cand = np.empty(k, dtype=np.int64)
    n_cand = 0
    for c in range(k):
        if flags[c] == 0 and counts[c] >= (min_fragment if merge else min_points):
            cand[n_cand] = c
            n_cand += 1
    root = np.arange(n_cand)
    if merge:
        for a in range(n_cand):
            ca = cand[a]
            for b in range(a + 1, n_cand):
                cb = cand[b]
                ou = min(hi[ca, 0], hi[cb, 0]) - max(lo[ca, 0], lo[cb, 0])
                ov = min(hi[ca, 1], hi[cb, 1]) - max(lo[ca, 1], lo[cb, 1])
                if ou > 0 and ov > 0:
                    ra = a
                    while root[ra] != ra:
                        ra = root[ra]
                    rb = b
                    while root[rb] != rb:
                        rb = root[rb]
                    if ra < rb:
                        root[rb] = ra
                    elif rb < ra:
                        root[ra] = rb
    group = np.empty(n_cand, dtype=np.int64)
    n_groups = 0
    for a in range(n_cand):  # roots come before their members: groups in order of first component
        r = a
        while root[r] != r:
            r = root[r]
        if r == a:
            group[a] = n_groups
            n_groups += 1
        else:
            group[a] = group[r]
    g_first = np.full(n_groups, -1, dtype=np.int64)
    g_counts = np.zeros(n_groups, dtype=np.int64)
    g_sums = np.zeros((n_groups, 3))
    g_lo = np.empty((n_groups, 3))
    g_hi = np.empty((n_groups, 3))
    g_box = np.empty((n_groups, 4), dtype=np.int64)
    for a in range(n_cand):
        g = group[a]
        c = cand[a]
        if g_first[g] < 0:
            g_first[g] = c
            g_counts[g] = counts[c]
            for t in range(3):
                g_sums[g, t] = sums[c, t]
                g_lo[g, t] = lo[c, t]
                g_hi[g, t] = hi[c, t]
            if has_box:
                for t in range(4):
                    g_box[g, t] = bbox[c, t]
        else:
            g_counts[g] += counts[c]
            for t in range(3):
                g_sums[g, t] += sums[c, t]
                g_lo[g, t] = min(g_lo[g, t], lo[c, t])
                g_hi[g, t] = max(g_hi[g, t], hi[c, t])
            if has_box:
                g_box[g, 0] = min(g_box[g, 0], bbox[c, 0])
                g_box[g, 1] = min(g_box[g, 1], bbox[c, 1])
                g_box[g, 2] = max(g_box[g, 2], bbox[c, 2])
                g_box[g, 3] = max(g_box[g, 3], bbox[c, 3])
    n_small = 0
    for c in range(k):
        if counts[c] < min_points:
            n_small += 1
    keep = np.empty(n_groups, dtype=np.int64)
    n_keep = 0
    too_large = np.empty(n_groups, dtype=np.int64)
    n_large = 0
    for g in range(n_groups):
        if g_counts[g] < min_points:
            continue
        if _shape_flags(g_lo[g], g_hi[g], max_extent, max_object_height, max_bottom) != 0:
            too_large[n_large] = g_first[g]
            n_large += 1
        elif g_hi[g, 2] >= min_top:
            keep[n_keep] = g
            n_keep += 1
        if not g_hi[g, 2] >= min_top:
            n_small += 1
    keep = keep[:n_keep]
    x = np.empty(n_keep)
    for o in range(n_keep):
        x[o] = g_sums[keep[o], 0] / g_counts[keep[o]]
    order = keep[np.argsort(x, kind="mergesort")]
    rank = np.full(n_groups, -1, dtype=np.int64)
    for o in range(n_keep):
        rank[order[o]] = o
    object_of = np.full(k, -1, dtype=np.int64)
    for a in range(n_cand):
        object_of[cand[a]] = rank[group[a]]
    o_box = g_box[order] if has_box else np.zeros((0, 4), dtype=np.int64)
    return (
        flags,
        object_of,
        g_counts[order],
        g_sums[order],
        g_lo[order],
        g_hi[order],
        o_box,
        too_large[:n_large],
        n_small,
    )
