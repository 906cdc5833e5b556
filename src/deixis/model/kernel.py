"""The angular model's scoring kernel: ``D`` of every cloud point, and each object's nearest point.

For each point: move it into the hand frame, take its angles (theta, psi) (:mod:`deixis.geometry`),
subtract the mean and return the distance ``D`` of :mod:`deixis.model.metric` (``inf`` behind the hand).
:func:`nearest_points` folds each object's minimum into the same pass (what the resolver needs: an
object's ``D`` is that of its nearest point); :func:`angular_distances` returns every point's ``D``;
:func:`angular_distances_numpy` is the plain float64 reference both are tested against.

Two backends (``backend=``)
    ``"numba"``: compiled loops that vectorize (8 float32 lanes on AVX2 and AVX-512), float32 angles
    from a polynomial ``atan2`` (below), optionally on several threads (``threads=``, or
    :func:`set_threads` for the process). ``"numpy"``: the same formula in float64 with numpy's
    ``arctan2``, as exact as the reference. ``"auto"`` (the default) takes numba when it pays: when numba
    is already loaded in this process (the perception front end loads it; so does :func:`load`), or for
    more than :data:`NUMBA_MIN_POINTS` points; otherwise numpy, so that a one-shot command does not wait
    0.4 s for numba to load for a few milliseconds of work. Fewer than :data:`NUMPY_MAX_POINTS` points
    always go to numpy (a call into numba costs more than they do).

The float32 ``atan2`` (decision)
    ``atan2(y, x)``: ``t = min(|x|, |y|) / max(|x|, |y|)`` in ``[0, 1]``, ``atan(t) ~ t P(t^2)`` with
    ``P`` the degree-8 minimax polynomial of ``atan(t)/t`` (a degree-17 odd polynomial; approximation
    error 5.8e-9 rad in exact arithmetic), then ``pi/2 - r`` where ``|y| > |x|``, ``pi - r`` where
    ``x < 0`` (or ``-0``) and the sign of ``y``: the values and branch cuts of IEEE ``atan2`` (``+-0``,
    ``+-pi``). No branch, so the loop vectorizes; no libm call (two of those per point were 27 ns).

The error bound (proved, not sampled; ``scripts/atan_bound.py`` runs the exhaustive part)
    Angles. The hand-frame coordinates are computed in float64 (as the reference does) and rounded to
    float32 once: that moves ``atan2(x, z)`` by at most ``u = 2^-24`` (``|dtheta| <= |xz| / (x^2 + z^2)
    (|dx/x| + |dz/z|)`` and ``|xz| <= (x^2 + z^2) / 2``). The quotient ``t`` is rounded once: at most
    ``u/2`` more (``|d atan(t)| <= t u / (1 + t^2)``). Then the polynomial and the final subtractions,
    given a float32 ``t``: every float32 ``t`` in ``[0, 1]`` was evaluated through both branches (``|y|
    <= |x|`` and ``|y| > |x|``, right half-plane) against float64 ``atan``: :data:`POLYNOMIAL_ERROR`
    at most (the compiled code on an x86-64 CPU with FMA, as numba builds it for the host; on a CPU
    without FMA each Horner step rounds twice: rerun the script there). Together, for points in front of
    the hand (``z > 0``, the only ones scored), ``|theta~ - theta| <= ANGLE_ERROR_BOUND =
    POLYNOMIAL_ERROR + 1.5 u`` (2.56e-7 rad, 1.5e-5 degrees), and the same for psi. (The left
    half-plane, ``pi - r``, which the kernel never needs, adds up to :data:`LEFT_EXTRA`.)
    Distances. ``D = |U r|`` with ``U`` the upper Cholesky factor of the inverse covariance (the
    paper's metric: ``U = diag(180/pi / sqrt(sigma_deg))``) and ``r`` the corrected angles; float32
    throughout. With ``s = |U|_2 = 1 / sigma_min`` and ``kappa`` the condition number of ``U^T U``:
    ``|D~ - D| <= sqrt(2) s (ANGLE_ERROR_BOUND + u |mu|_inf) + (3 sqrt(2 kappa) + 2) u D``
    (:func:`distance_error_bound`): the angle errors through ``U``, the rounded mean, the rounding of
    ``r``, of ``U r`` (two multiply-adds) and of the sum of squares. An object's ``D`` is the minimum
    over its points, which moves by no more than its points' ``D`` do. For the paper's Target-2
    elbow-hand row (sigma = 6.6 and 10.9 degrees) the bound is 4.4e-6 at ``D = 2`` (9.3e-6 with the
    paper's metric); for the smallest sigma a model may have (0.05 degrees), 4.3e-4.
    What it means for decisions: the ratio rule compares ``D`` with ``d_thresh`` and ``D1 / D2`` with
    ``ratio``; where every candidate's ``D`` is farther than the bound from ``d_thresh`` and ``D1 / D2``
    farther than ``(b1 + ratio b2) / D2`` from ``ratio`` (``b`` the bounds at ``D1``, ``D2``), the fast
    kernel decides exactly as the float64 reference (the threshold rule likewise; the probability rule's
    ``exp(-D^2/2)`` moves by at most ``D b`` relative). Closer than that, either answer can come out; a
    candidate 4e-6 from the threshold is one the model cannot tell either way (``D`` itself scatters by
    about 1 between gestures of one target). The point reported as an object's nearest may also be
    another point whose ``D`` is within twice the bound.

Conventions: :mod:`deixis.geometry`; metrics: :mod:`deixis.model.metric`.
"""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.angles import angles_from_points
from deixis.model.metric import check_metric, mahalanobis

if TYPE_CHECKING:
    from concurrent.futures import ThreadPoolExecutor

__all__ = [
    "ANGLE_ERROR_BOUND",
    "BACKENDS",
    "LEFT_EXTRA",
    "NUMBA_MIN_POINTS",
    "NUMPY_MAX_POINTS",
    "POLYNOMIAL_ERROR",
    "angular_distances",
    "angular_distances_numpy",
    "as_cloud",
    "atan2_f32",
    "backend_for",
    "distance_error_bound",
    "get_threads",
    "load",
    "min_per_object",
    "nearest_points",
    "set_threads",
    "whitening",
]

Backend = Literal["auto", "numba", "numpy"]
BACKENDS: tuple[Backend, ...] = ("auto", "numba", "numpy")

#: Unit roundoff of float32.
_U = 2.0**-24
#: The largest error of the polynomial and its final subtractions, for every float32 ``t`` in [0, 1] in
#: both branches of the right half-plane: ``max |atan2_f32(t, 1) - atan(t)|`` and ``max |atan2_f32(1, t)
#: - (pi/2 - atan(t))|`` (``scripts/atan_bound.py``, exhaustive).
POLYNOMIAL_ERROR = 1.663e-7
#: What ``pi - r`` (``x < 0``) adds at most (``scripts/atan_bound.py``, exhaustive as above).
LEFT_EXTRA = 1.300e-7
#: The bound on the angle error of points in front of the hand, radians (module docstring).
ANGLE_ERROR_BOUND = POLYNOMIAL_ERROR + 1.5 * _U

#: Fewer points than this are always scored with numpy; more than NUMBA_MIN_POINTS load numba if needed.
NUMPY_MAX_POINTS = 4096
NUMBA_MIN_POINTS = 20_000_000

#: Threads are given whole ranges of at least this many points.
_MIN_POINTS_PER_THREAD = 32_768

_jit: Any = None
_threads = 1
_pools: dict[int, ThreadPoolExecutor] = {}


def load() -> Any:
    """Load (or compile, the first time after an install) the numba kernels; returns their module.

    Long-running programs call it at start so that the first frame does not pay for it; ``deixis warmup``
    does it ahead of any command.
    """
    global _jit
    if _jit is None:
        from deixis.model import kernel_numba

        _jit = kernel_numba
    return _jit


def set_threads(n: int) -> None:
    """Score on ``n`` threads from now on (the numba backend; 1 = the calling thread only)."""
    global _threads
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 256:
        raise InputError(f"threads must be an integer from 1 to 256, got {n!r}")
    _threads = n


def get_threads() -> int:
    """The thread count set by :func:`set_threads` (default 1)."""
    return _threads


def backend_for(n_points: int, backend: Backend = "auto") -> Literal["numba", "numpy"]:
    """The backend ``backend`` means for ``n_points`` points (module docstring)."""
    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    if backend != "auto":
        return backend
    if n_points < NUMPY_MAX_POINTS:
        return "numpy"
    if _jit is not None or "numba" in sys.modules or n_points >= NUMBA_MIN_POINTS:
        return "numba"
    return "numpy"


def whitening(covariance: ArrayLike, metric: str = "mahalanobis") -> NDArray[np.float64]:
    """``(u00, u01, u11)``: the upper triangular ``U`` with ``D = |U r|`` for residual angles ``r`` (radians).

    ``mahalanobis``: the Cholesky factor of the inverse covariance; ``paper``:
    ``diag(180/pi / sqrt(sigma_deg))`` (see :mod:`deixis.model.metric`).
    """
    cov = np.asarray(covariance, dtype=np.float64)
    if cov.shape != (2, 2) or not np.all(np.isfinite(cov)):
        raise InputError(f"expected a finite 2x2 covariance, got shape {cov.shape}")
    if check_metric(metric) == "paper":
        sigma_deg = np.rad2deg(np.sqrt(np.diag(cov)))
        k = 180.0 / math.pi
        return np.array([k / math.sqrt(sigma_deg[0]), 0.0, k / math.sqrt(sigma_deg[1])])
    (a, b), (b2, c) = cov.tolist()
    det = a * c - b * b2
    if not (a > 0 and c > 0 and det > 0 and b == b2):
        raise InputError("the covariance is not symmetric positive definite")
    w00, w01, w11 = c / det, -b / det, a / det  # the inverse of a 2x2 matrix
    u00 = math.sqrt(w00)
    u01 = w01 / u00
    return np.array([u00, u01, math.sqrt(w11 - u01 * u01)])


def distance_error_bound(
    covariance: ArrayLike,
    mean: ArrayLike = (0.0, 0.0),
    metric: str = "mahalanobis",
    distance: ArrayLike = 2.0,
) -> NDArray[np.float64]:
    """The bound on ``|D~ - D|`` of the numba backend at distance ``D`` (module docstring)."""
    u = whitening(covariance, metric)
    ut = np.array([[u[0], u[1]], [0.0, u[2]]])
    sv = np.linalg.svd(ut, compute_uv=False)
    s, kappa = float(sv[0]), float((sv[0] / sv[1]) ** 2)
    mu = float(np.max(np.abs(np.asarray(mean, dtype=np.float64))))
    d = np.asarray(distance, dtype=np.float64)
    out: NDArray[np.float64] = (
        math.sqrt(2.0) * s * (ANGLE_ERROR_BOUND + _U * mu) + (3.0 * math.sqrt(2.0 * kappa) + 2.0) * _U * d
    )
    return out


def as_cloud(points: ArrayLike, name: str = "points") -> NDArray[np.floating[Any]]:
    """``points`` ``(..., 3)`` as a C-contiguous ``(n_points, 3)`` float32 or float64 array.

    float32 stays float32 (a cloud from perception is not copied into float64), anything else becomes
    float64.
    """
    arr = np.asarray(points)
    if arr.dtype not in (np.float32, np.float64):
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError) as err:
            raise InputError(f"expected {name} as numbers of shape (..., 3), got {arr.dtype}") from err
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise InputError(f"expected {name} of shape (..., 3), got {arr.shape}")
    out: NDArray[np.floating[Any]] = np.ascontiguousarray(arr.reshape(-1, 3))
    return out


def min_per_object(
    values: ArrayLike, offsets: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Per-object minimum of per-point ``values`` and the index of the first point that has it.

    Objects as in :func:`nearest_points`; an object whose values are all inf gets its first point.
    """
    v = np.asarray(values, dtype=np.float64)
    mins = np.minimum.reduceat(v, offsets[:-1])
    obj = np.repeat(np.arange(offsets.shape[0] - 1), np.diff(offsets))
    hit = np.flatnonzero(v == mins[obj])
    where = np.empty(offsets.shape[0] - 1, dtype=np.int64)
    where[obj[hit[::-1]]] = hit[::-1]
    return mins, where


def _consts(
    origin: ArrayLike, hand2world: ArrayLike, mean: ArrayLike, covariance: ArrayLike, metric: str
) -> NDArray[np.float64]:
    c = np.empty(17)
    c[0:3] = np.asarray(origin, dtype=np.float64).reshape(3)
    c[3:12] = np.asarray(hand2world, dtype=np.float64).reshape(9)
    c[12:14] = np.asarray(mean, dtype=np.float64).reshape(2)
    c[14:17] = whitening(covariance, metric)
    if not math.isfinite(float(c.sum())):
        raise InputError("the hand frame, the mean and the covariance must be finite")
    return c


def _q_numpy(points: NDArray[np.floating[Any]], c: NDArray[np.float64]) -> NDArray[np.float64]:
    """``D^2`` of every point in float64 (the numpy backend); inf behind the hand."""
    h = (points - c[0:3]) @ c[3:12].reshape(3, 3)
    z = h[:, 2]
    a = np.arctan2(h[:, 0], z) - c[12]
    b = np.arctan2(h[:, 1], z) - c[13]
    w1 = c[14] * a + c[15] * b
    w2 = c[16] * b
    q: NDArray[np.float64] = w1 * w1 + w2 * w2
    q[~(z > 0.0)] = np.inf
    return q


def _ranges(n: int, threads: int) -> list[tuple[int, int]]:
    t = max(1, min(threads, n // _MIN_POINTS_PER_THREAD))
    cuts = [n * i // t for i in range(t + 1)]
    return [(cuts[i], cuts[i + 1]) for i in range(t)]


def _pool(threads: int) -> ThreadPoolExecutor:
    from concurrent.futures import ThreadPoolExecutor

    if threads not in _pools:
        _pools[threads] = ThreadPoolExecutor(threads, thread_name_prefix="deixis-kernel")
    return _pools[threads]


def angular_distances(
    points: ArrayLike,
    origin: ArrayLike,
    hand2world: ArrayLike,
    mean: ArrayLike,
    covariance: ArrayLike,
    metric: str = "mahalanobis",
    *,
    backend: Backend = "auto",
    threads: int | None = None,
) -> NDArray[np.float64]:
    """``D`` ``(n_points,)`` of each point ``(n_points, 3)`` for the hand frame ``(origin, hand2world)``.

    ``mean`` ``(2,)`` and ``covariance`` ``(2, 2)`` in radians; ``inf`` behind the hand. ``backend`` and
    ``threads`` (default :func:`get_threads`): module docstring.
    """
    pts = as_cloud(points)
    c = _consts(origin, hand2world, mean, covariance, metric)
    n = pts.shape[0]
    if backend_for(n, backend) == "numpy":
        return np.sqrt(_q_numpy(pts, c))
    jit = load()
    out = np.empty(n, dtype=np.float64)
    ranges = _ranges(n, threads or _threads)
    if len(ranges) == 1:
        jit.point_distances(pts, 0, n, c, out)
    else:
        futures = [_pool(len(ranges)).submit(jit.point_distances, pts, a, b, c, out[a:b]) for a, b in ranges]
        for f in futures:
            f.result()
    return out


def nearest_points(
    points: ArrayLike,
    offsets: ArrayLike,
    origin: ArrayLike,
    hand2world: ArrayLike,
    mean: ArrayLike,
    covariance: ArrayLike,
    metric: str = "mahalanobis",
    *,
    backend: Backend = "auto",
    threads: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Each object's ``D`` (that of its nearest point) and the index of that point (its first, on ties).

    ``points`` ``(n_points, 3)`` grouped by object, object ``i`` owning ``points[offsets[i]:offsets[i +
    1]]`` (:class:`deixis.resolve.candidates.Candidates`; objects must not be empty). ``D`` is ``inf``
    for an object wholly behind the hand, and its index that of its first point. The rest as
    :func:`angular_distances`.
    """
    pts = as_cloud(points)
    off = np.ascontiguousarray(offsets, dtype=np.int64).reshape(-1)
    n, m = pts.shape[0], off.shape[0] - 1
    if m < 1 or off[0] != 0 or off[-1] != n or not bool((off[1:] > off[:-1]).all()):
        raise InputError(f"offsets must rise strictly from 0 to the {n} points, one step per object")
    c = _consts(origin, hand2world, mean, covariance, metric)
    if backend_for(n, backend) == "numpy":
        q_mins, at = min_per_object(_q_numpy(pts, c), off)
        return np.sqrt(q_mins), at
    jit = load()
    ranges = _ranges(n, threads or _threads)
    if len(ranges) == 1:
        q_min = np.full(m, np.inf, dtype=np.float32)
        where = np.full(m, -1, dtype=np.int64)
        jit.nearest_points(pts, off, 0, 0, n, c, q_min, where)
    else:
        out_q = np.full((len(ranges), m), np.inf, dtype=np.float32)
        out_i = np.full((len(ranges), m), -1, dtype=np.int64)
        firsts = np.searchsorted(off, [a for a, _ in ranges], side="right") - 1
        futures = [
            _pool(len(ranges)).submit(jit.nearest_points, pts, off, int(k), a, b, c, out_q[t], out_i[t])
            for t, ((a, b), k) in enumerate(zip(ranges, firsts, strict=True))
        ]
        for f in futures:
            f.result()
        take = np.argmin(out_q, axis=0)  # the first range with the minimum: the lowest index on ties
        cols = np.arange(m)
        q_min, where = out_q[take, cols], out_i[take, cols]
    where = np.where(where < 0, off[:-1], where)  # an object wholly behind the hand: its first point
    return np.sqrt(q_min.astype(np.float64)), where


def atan2_f32(y: ArrayLike, x: ArrayLike) -> NDArray[np.float32]:
    """The kernel's float32 ``atan2`` (module docstring) over arrays of one shape (numba)."""
    yy = np.ascontiguousarray(y, dtype=np.float32)
    xx = np.ascontiguousarray(x, dtype=np.float32)
    if yy.shape != xx.shape:
        raise InputError(f"y and x must have one shape, got {yy.shape} and {xx.shape}")
    out = np.empty(yy.size, dtype=np.float32)
    load().atan2_f32_array(yy.reshape(-1), xx.reshape(-1), out)
    return out.reshape(yy.shape)


def angular_distances_numpy(
    points: NDArray[np.float64],
    origin: NDArray[np.float64],
    hand2world: NDArray[np.float64],
    mean: NDArray[np.float64],
    covariance: NDArray[np.float64],
    metric: str = "mahalanobis",
) -> NDArray[np.float64]:
    """The plain numpy reference of :func:`angular_distances` (float64, the textbook formulas)."""
    angles, front = angles_from_points(points, origin, hand2world)
    d = mahalanobis(angles - mean, covariance, metric=metric)
    return np.where(front, d, np.inf)
