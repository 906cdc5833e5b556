"""The numba half of :mod:`deixis.model.kernel`: imported (and numba with it) only when that is asked for.

Everything the arithmetic does, and the error bound it keeps, is written in :mod:`deixis.model.kernel`;
this module holds the compiled functions (cached on disk beside it, or under ``NUMBA_CACHE_DIR``):

``atan2_f32(y, x)``
    The float32 polynomial ``atan2`` (full circle, the branch cuts of IEEE ``atan2``), inlined where it is
    used so that the loops around it vectorize.
``atan2_f32_array(y, x, out)``
    It over arrays (the tests compare it with float64 ``atan2``).
``point_distances(points, p0, p1, consts, out)``
    ``D`` of every point of ``points[p0:p1]`` (float32 or float64, shape ``(n, 3)``) into ``out``.
``nearest_points(points, offsets, k0, p0, p1, consts, out_q, out_i)``
    For the objects ``k0, k0 + 1, ...`` that ``points[p0:p1]`` belongs to, the smallest squared distance
    ``D^2`` of their points in that range and the index of its first point (``out_q`` inf and ``out_i``
    -1 where the range has none of the object). A thread takes one range.

``consts`` (float64, 17) = origin (3), the hand frame's rotation (9, row-major), the mean (2), the
whitening ``U`` (``u00, u01, u11``) with ``D^2 = |U r|^2``. Points are processed in blocks of
:data:`BLOCK`: a loop that vectorizes turns a block into hand-frame coordinates (float64, then rounded
to float32 structure-of-arrays), a second one into ``D^2`` (float32), and the per-object minimum reads
that block with :data:`LANES` running minima (a minimum over one accumulator is a chain of dependent
comparisons; eight of them run side by side, in one vector register).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["BLOCK", "LANES", "atan2_f32", "atan2_f32_array", "nearest_points", "point_distances"]

#: Contraction into fused multiply-adds and no signed zeros only: no reassociation, so every expression
#: is evaluated in the order written (what the error bound assumes) and NaN/inf keep their meaning.
_FAST = {"contract", "nsz"}

#: Points per block, and running minima per object.
BLOCK = 512
LANES = 8

# The odd minimax polynomial atan(t) ~ t * P(t^2) on [0, 1], degree 17, float32 coefficients (see
# deixis.model.kernel for the fit and the bound). Module constants: numba freezes them into the code.
_C0 = np.float32(0.9999998863832158)
_C1 = np.float32(-0.3333259702892691)
_C2 = np.float32(0.19985906775530576)
_C3 = np.float32(-0.1416122924183376)
_C4 = np.float32(0.10498946204713078)
_C5 = np.float32(-0.07234857549358285)
_C6 = np.float32(0.03978122489424133)
_C7 = np.float32(-0.014401358326495065)
_C8 = np.float32(0.0024567246013471227)
_HALF_PI = np.float32(math.pi / 2)
_PI = np.float32(math.pi)
_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)
_INF32 = np.float32(np.inf)


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy", inline="always")
def _atan2_right(y, x):  # type: ignore[no-untyped-def]
    """``|atan2(y, x)|`` for ``x >= 0`` (the right half-plane: in ``[0, pi/2]``)."""
    ax = x
    ay = abs(y)
    swap = ay > ax
    big = ay if swap else ax
    small = ax if swap else ay
    t = small / big
    t = t if big > _ZERO else _ZERO  # atan2(+-0, +-0): 0 (pi, -pi... by the signs, in atan2_f32)
    s = t * t
    p = _C8
    p = p * s + _C7
    p = p * s + _C6
    p = p * s + _C5
    p = p * s + _C4
    p = p * s + _C3
    p = p * s + _C2
    p = p * s + _C1
    p = p * s + _C0
    r = p * t
    return _HALF_PI - r if swap else r


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy", inline="always")
def atan2_f32(y, x):  # type: ignore[no-untyped-def]
    """``atan2(y, x)`` of float32 ``y``, ``x`` in float32, branch-free (so that it vectorizes)."""
    r = _atan2_right(y, abs(x))
    r = _PI - r if math.copysign(_ONE, x) < _ZERO else r  # x < 0, or x = -0
    return math.copysign(r, y)


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy")
def atan2_f32_array(y, x, out):  # type: ignore[no-untyped-def]
    """``out[i] = atan2_f32(y[i], x[i])`` for float32 arrays of one length."""
    for i in range(out.shape[0]):
        out[i] = atan2_f32(y[i], x[i])


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy", inline="always")
def _hand_block(flat, s, nb, c, cols, xs, ys, zs):  # type: ignore[no-untyped-def]
    """Hand-frame coordinates of points ``s .. s + nb`` (float64 arithmetic), rounded into ``xs, ys, zs``.

    ``zs`` is -1 for points not in front of the hand (``z <= 0`` in float64, as the reference decides).
    Two loops: the first only copies the interleaved ``x, y, z`` into the columns of ``cols`` ``(3,
    BLOCK)``, of the points' dtype (a stride-3 read), so that the second, the arithmetic, reads contiguous
    columns and vectorizes without shuffles: the same bits, and the kernel 5.9x a memory pass instead of
    one loop's 6.5x (``deixis bench resolve.cloud_300k``, the two checkouts in turn, README).
    """
    blk = flat[3 * s : 3 * (s + nb)]
    px, py, pz = cols[0], cols[1], cols[2]
    for i in range(nb):
        u = np.uintp(3 * i)
        px[i] = blk[u]
        py[i] = blk[u + 1]
        pz[i] = blk[u + 2]
    o0, o1, o2 = c[0], c[1], c[2]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11]
    for i in range(nb):
        dx = np.float64(px[i]) - o0
        dy = np.float64(py[i]) - o1
        dz = np.float64(pz[i]) - o2
        x = (r00 * dx + r10 * dy) + r20 * dz
        y = (r01 * dx + r11 * dy) + r21 * dz
        z = (r02 * dx + r12 * dy) + r22 * dz
        xs[i] = np.float32(x)
        ys[i] = np.float32(y)
        zs[i] = np.float32(z) if z > 0.0 else np.float32(-1.0)


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy", inline="always")
def _q_block(nb, c, xs, ys, zs, qb):  # type: ignore[no-untyped-def]
    """``D^2`` (float32) of the block's hand-frame points; inf behind the hand."""
    m0 = np.float32(c[12])
    m1 = np.float32(c[13])
    u00 = np.float32(c[14])
    u01 = np.float32(c[15])
    u11 = np.float32(c[16])
    for i in range(nb):
        z = zs[i]
        a = math.copysign(_atan2_right(xs[i], z), xs[i]) - m0  # atan2_f32 for z >= 0
        b = math.copysign(_atan2_right(ys[i], z), ys[i]) - m1
        w1 = u00 * a + u01 * b
        w2 = u11 * b
        q = w1 * w1 + w2 * w2
        qb[i] = q if z >= _ZERO else _INF32


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy")
def point_distances(points, p0, p1, c, out):  # type: ignore[no-untyped-def]
    """``out[i - p0] = D`` (float64) of every point ``i`` in ``[p0, p1)``; inf behind the hand."""
    flat = points.reshape(-1)
    xs = np.empty(BLOCK, dtype=np.float32)
    ys = np.empty(BLOCK, dtype=np.float32)
    zs = np.empty(BLOCK, dtype=np.float32)
    qb = np.empty(BLOCK, dtype=np.float32)
    cols = np.empty((3, BLOCK), dtype=points.dtype)
    for s in range(p0, p1, BLOCK):
        nb = min(BLOCK, p1 - s)
        _hand_block(flat, s, nb, c, cols, xs, ys, zs)
        _q_block(nb, c, xs, ys, zs, qb)
        dst = out[s - p0 : s - p0 + nb]
        for i in range(nb):
            dst[i] = math.sqrt(np.float64(qb[i]))


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy", inline="always")
def _segment_min(qb, a, e):  # type: ignore[no-untyped-def]
    """The smallest of ``qb[a:e]`` (NaN never wins): :data:`LANES` running minima in local variables.

    A minimum over one accumulator is a chain of dependent comparisons; eight independent ones in
    locals become one vector register (an accumulator array in memory, as before, took twice as long:
    each step went through a store and a load).
    """
    m0 = m1 = m2 = m3 = m4 = m5 = m6 = m7 = _INF32
    n = e - a
    full = a + (n - n % LANES)
    for j in range(a, full, LANES):
        v = qb[j]
        m0 = v if v < m0 else m0
        v = qb[j + 1]
        m1 = v if v < m1 else m1
        v = qb[j + 2]
        m2 = v if v < m2 else m2
        v = qb[j + 3]
        m3 = v if v < m3 else m3
        v = qb[j + 4]
        m4 = v if v < m4 else m4
        v = qb[j + 5]
        m5 = v if v < m5 else m5
        v = qb[j + 6]
        m6 = v if v < m6 else m6
        v = qb[j + 7]
        m7 = v if v < m7 else m7
    m0 = m1 if m1 < m0 else m0
    m2 = m3 if m3 < m2 else m2
    m4 = m5 if m5 < m4 else m4
    m6 = m7 if m7 < m6 else m6
    m0 = m2 if m2 < m0 else m0
    m4 = m6 if m6 < m4 else m4
    best = m4 if m4 < m0 else m0
    for j in range(full, e):
        v = qb[j]
        best = v if v < best else best
    return best


@numba.njit(cache=True, nogil=True, fastmath=_FAST, error_model="numpy")
def nearest_points(points, offsets, k0, p0, p1, c, out_q, out_i):  # type: ignore[no-untyped-def]
    """Per object: the smallest ``D^2`` (float32) among its points in ``[p0, p1)`` and its first index.

    ``offsets`` (n_objects + 1,) as in :class:`deixis.resolve.candidates.Candidates`; ``k0`` is the
    object of point ``p0``. Objects with no point in the range keep ``out_q = inf``, ``out_i = -1``; so
    does an object whose every point in the range is behind the hand (``out_i`` then -1 too).
    """
    flat = points.reshape(-1)
    xs = np.empty(BLOCK, dtype=np.float32)
    ys = np.empty(BLOCK, dtype=np.float32)
    zs = np.empty(BLOCK, dtype=np.float32)
    qb = np.empty(BLOCK, dtype=np.float32)
    cols = np.empty((3, BLOCK), dtype=points.dtype)
    k = k0
    for s in range(p0, p1, BLOCK):
        nb = min(BLOCK, p1 - s)
        _hand_block(flat, s, nb, c, cols, xs, ys, zs)
        _q_block(nb, c, xs, ys, zs, qb)
        i = 0
        while i < nb:
            while offsets[k + 1] <= s + i:
                k += 1
            e = min(nb, offsets[k + 1] - s)
            best = _segment_min(qb, i, e)
            if best < out_q[k]:  # rare once an object's first blocks are in: find where (the first)
                j = i
                while qb[j] != best:
                    j += 1
                out_q[k] = best
                out_i[k] = s + j
            i = e
