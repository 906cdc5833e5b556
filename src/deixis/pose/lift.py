"""Lifting 2D landmarks to 3D joints with an aligned depth image.

Depth of a landmark
    Read in a square window of ``2 * window + 1`` pixels around its pixel: the ``percentile``-th
    (default 25th, numpy's linear interpolation) of the valid depths, which prefers the body in front
    over background bleeding in at silhouette edges. With the person's segmentation ``mask`` (MediaPipe
    gives one), only window pixels on the person (``mask >= mask_threshold``) are read: a window with
    no such pixel gives no depth of its own. The point is back-projected through the pinhole
    intrinsics and pushed ``surface_offset`` metres further along its pixel ray, since a joint centre
    lies behind the skin the camera sees.

Neighbours along the limb
    A thin part (a finger, the wrist seen edge-on) can still take its whole window from what is behind
    it: on the real RGB-D frames the pinky of frame 9 reads the sofa, 2153 mm against 1995 mm for the
    wrist, so the hand jumps 10 cm in depth. Landmarks are therefore checked against their neighbours
    along the skeleton (``limbs``: pairs of landmarks and the longest the 3D distance between them can
    be, anthropometric upper bounds with room for depth noise). A pair longer than that disagrees;
    the landmark with the most disagreeing pairs (ties: the farther one, since background lies
    behind) is rejected and the check repeats until every remaining pair agrees. A rejected landmark,
    and one without depth of its own, keeps its pixel (the 2D estimate is far more reliable than a
    depth window at a silhouette edge) and takes the median depth of its accepted neighbours on the
    shortest links (those within 1.5 times the shortest: the fingers for a wrist, not the elbow)
    (``repair=True``); without such neighbours, or with ``repair=False``, it gets confidence 0 and NaN.

Landmarks outside the image or with non-finite pixels get confidence 0 and NaN positions. The result
is in the camera's optical frame (x right, y down, z forward; see :mod:`deixis.geometry`). Everything
is vectorised over landmarks and window pixels.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError

__all__ = ["MEDIAPIPE_LIMBS", "Lifted", "lift", "lift_landmarks"]

Array = NDArray[np.float64]
Limbs = Sequence[tuple[int, int, float]]


def _mp(pairs: Sequence[tuple[str, str, float]]) -> tuple[tuple[int, int, float], ...]:
    from deixis.pose.mediapipe import LANDMARK_NAMES

    idx = {n: k for k, n in enumerate(LANDMARK_NAMES)}
    out: list[tuple[int, int, float]] = []
    for a, b, length in pairs:
        for side in ("left", "right"):
            na, nb = a.replace("*", side), b.replace("*", side)
            item = (idx[na], idx[nb], length)
            if item not in out:
                out.append(item)
    return tuple(out)


#: MediaPipe Pose's skeleton as ``(landmark, landmark, longest 3D distance in metres)``: generous
#: adult upper bounds (a 2 m tall person's segments plus about 5 cm of depth noise), so only a depth
#: that cannot belong to the same body part disagrees. ``*`` is each side.
MEDIAPIPE_LIMBS: tuple[tuple[int, int, float], ...] = _mp(
    [
        ("*_shoulder", "*_elbow", 0.45),
        ("*_elbow", "*_wrist", 0.40),
        ("*_wrist", "*_pinky", 0.14),
        ("*_wrist", "*_index", 0.14),
        ("*_wrist", "*_thumb", 0.12),
        ("*_pinky", "*_index", 0.12),
        ("left_shoulder", "right_shoulder", 0.60),
        ("*_shoulder", "*_hip", 0.80),
        ("left_hip", "right_hip", 0.50),
        ("*_hip", "*_knee", 0.65),
        ("*_knee", "*_ankle", 0.62),
        ("*_ankle", "*_heel", 0.15),
        ("*_ankle", "*_foot_index", 0.30),
        ("*_heel", "*_foot_index", 0.32),
        ("nose", "*_eye", 0.10),
        ("*_eye_inner", "*_eye", 0.06),
        ("*_eye_outer", "*_eye", 0.06),
        ("*_eye_outer", "*_ear", 0.14),
        ("nose", "*_ear", 0.18),
        ("nose", "mouth_*", 0.10),
        ("mouth_left", "mouth_right", 0.10),
        ("left_ear", "right_ear", 0.25),
    ]
)


@dataclass(frozen=True)
class Lifted:
    """Landmarks lifted to 3D.

    Attributes
    ----------
    positions : ndarray of shape (n, 3)
        Camera frame, metres; NaN where a landmark could not be lifted.
    confidence : ndarray of shape (n,)
        The input confidence, 0 where the landmark could not be lifted.
    window_depth : ndarray of shape (n,)
        The depth read in each landmark's own window (metres, before ``surface_offset``); NaN when
        the window had no valid pixel (on the mask).
    rejected : ndarray of shape (n,), bool
        The window's depth disagreed with the neighbours along the limb.
    repaired : ndarray of shape (n,), bool
        The landmark's depth is its accepted neighbours' median (rejected, or no depth of its own).
    """

    positions: Array
    confidence: Array
    window_depth: Array
    rejected: NDArray[np.bool_]
    repaired: NDArray[np.bool_]


def _percentile_rows(values: Array, valid: NDArray[np.bool_], q: float) -> Array:
    """Row-wise ``np.percentile(values[i][valid[i]], q)`` (linear method); NaN for rows without any."""
    v = np.where(valid, values, np.inf)
    v.sort(axis=1)
    count = valid.sum(axis=1)
    pos = (np.maximum(count, 1) - 1) * (q / 100.0)
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, np.maximum(count - 1, 0))
    frac = pos - lo
    rows = np.arange(v.shape[0])
    a, b = v[rows, lo], v[rows, hi]
    with np.errstate(invalid="ignore"):
        out: Array = np.where(frac >= 0.5, b - (b - a) * (1 - frac), a + (b - a) * frac)
    return np.where(count > 0, out, np.nan)


def _window_depths(
    px: Array,
    inside: NDArray[np.bool_],
    depth: Array,
    mask: NDArray[Any] | None,
    mask_threshold: float,
    window: int,
    percentile: float,
    max_depth: float,
) -> Array:
    h, w = depth.shape
    iu = np.where(inside, px[:, 0], 0).astype(np.int64)
    iv = np.where(inside, px[:, 1], 0).astype(np.int64)
    off = np.arange(-window, window + 1)
    rows = (iv[:, None, None] + off[None, :, None]) + np.zeros((1, 1, off.size), dtype=np.int64)
    cols = (iu[:, None, None] + off[None, None, :]) + np.zeros((1, off.size, 1), dtype=np.int64)
    rows, cols = rows.reshape(len(px), -1), cols.reshape(len(px), -1)
    ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    r, c = np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1)
    values = depth[r, c]
    with np.errstate(invalid="ignore"):
        ok &= np.isfinite(values) & (values > 0) & (values < max_depth)
    if mask is not None:
        with np.errstate(invalid="ignore"):
            ok &= mask[r, c] >= mask_threshold
    ok &= inside[:, None]
    return _percentile_rows(values, ok, percentile)


@functools.lru_cache(maxsize=16)
def _limb_arrays(
    limbs: tuple[tuple[int, int, float], ...], n: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], Array]:
    a = np.array([p[0] for p in limbs], dtype=np.int64).reshape(-1)
    b = np.array([p[1] for p in limbs], dtype=np.int64).reshape(-1)
    longest = np.array([p[2] for p in limbs], dtype=np.float64).reshape(-1)
    if np.any((a < 0) | (b < 0) | ~(longest > 0)):
        raise InputError("limbs must be (landmark, landmark, longest distance > 0) with indices >= 0")
    keep = (a < n) & (b < n)
    return a[keep], b[keep], longest[keep]


def _check_limbs(
    z: Array, rays: Array, limbs: Limbs
) -> tuple[NDArray[np.bool_], NDArray[np.int64], NDArray[np.int64], Array]:
    """Greedy rejection (module docstring): which landmarks with a depth disagree with their limb."""
    n = z.shape[0]
    try:
        key = tuple((int(p[0]), int(p[1]), float(p[2])) for p in limbs)
    except (TypeError, ValueError, IndexError):
        raise InputError("limbs must be a sequence of (landmark, landmark, longest distance)") from None
    a, b, longest = _limb_arrays(key, n)
    points = rays * z[:, None]
    with np.errstate(invalid="ignore"):
        bad_pair = np.linalg.norm(points[a] - points[b], axis=1) > longest
    has = np.isfinite(z)
    rejected: NDArray[np.bool_] = np.zeros(n, dtype=bool)
    while True:
        live = has[a] & has[b] & ~rejected[a] & ~rejected[b]
        bad = live & bad_pair
        if not bad.any():
            break
        votes = np.bincount(a[bad], minlength=n) + np.bincount(b[bad], minlength=n)
        worst = np.flatnonzero(votes == votes.max())
        rejected[worst[np.argmax(z[worst])]] = True
    return rejected, a, b, longest


def lift(
    pixels: ArrayLike,
    confidence: ArrayLike,
    depth_m: ArrayLike,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    *,
    mask: ArrayLike | None = None,
    mask_threshold: float = 0.5,
    limbs: Limbs | Literal["auto"] | None = "auto",
    repair: bool = True,
    window: int = 3,
    percentile: float = 25.0,
    surface_offset: float = 0.02,
    max_depth: float = 10.0,
) -> Lifted:
    """Lift ``n`` landmarks to 3D (module docstring), with what was rejected and repaired.

    Parameters
    ----------
    pixels : array-like of shape (n, 2)
        (u, v) pixel coordinates.
    confidence : array-like of shape (n,)
        The landmarks' confidences, passed through (0 where a landmark cannot be lifted).
    depth_m : array-like of shape (h, w)
        Float depth in metres, aligned with the pixels (0 or NaN = invalid).
    fx, fy, cx, cy : float
        Pinhole intrinsics of the depth image.
    mask : array-like of shape (h, w), optional
        The person's segmentation (probability or bool); only window pixels on it are read.
    mask_threshold : float
        Pixels with ``mask >= mask_threshold`` are on the person.
    limbs : sequence of (int, int, float), "auto" or None
        Neighbour pairs and their longest 3D distance (metres); ``"auto"`` is
        :data:`MEDIAPIPE_LIMBS` for MediaPipe's 33 landmarks and no check for other counts; ``None``
        switches the check off.
    repair : bool
        Give rejected landmarks (and those without depth of their own) their neighbours' depth.
    window : int
        Half-size of the square window read around each pixel.
    """
    px = np.asarray(pixels, dtype=np.float64)
    conf = np.asarray(confidence, dtype=np.float64).copy()
    depth = np.asarray(depth_m, dtype=np.float64)
    if px.ndim != 2 or px.shape[1] != 2:
        raise InputError(f"expected pixels of shape (n, 2), got {px.shape}")
    if conf.shape != (px.shape[0],):
        raise InputError(f"expected {px.shape[0]} confidences, got shape {conf.shape}")
    if depth.ndim != 2:
        raise InputError(f"expected a depth image of shape (h, w), got {depth.shape}")
    if isinstance(window, bool) or not isinstance(window, int | np.integer) or window < 0:
        raise InputError(f"window must be a non-negative integer, got {window!r}")
    if not 0 <= percentile <= 100:
        raise InputError(f"percentile must lie in [0, 100], got {percentile!r}")
    h, w = depth.shape
    m: NDArray[Any] | None = None
    if mask is not None:
        m = np.asarray(mask)
        if m.shape != depth.shape:
            raise InputError(f"expected a mask of the depth image's shape {depth.shape}, got {m.shape}")
    n = px.shape[0]
    with np.errstate(invalid="ignore"):
        inside = np.isfinite(px).all(axis=1) & (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0)
        inside &= px[:, 1] < h
    z_window = _window_depths(
        px, inside, depth, m, float(mask_threshold), int(window), float(percentile), max_depth
    )
    rays = np.stack([(px[:, 0] - cx) / fx, (px[:, 1] - cy) / fy, np.ones(n)], axis=1)
    rays[~inside] = np.nan

    if limbs == "auto":
        limbs = MEDIAPIPE_LIMBS if n == 33 else None
    rejected = np.zeros(n, dtype=bool)
    z = z_window.copy()
    repaired = np.zeros(n, dtype=bool)
    if limbs:
        rejected, a, b, longest = _check_limbs(z_window, rays, limbs)
        z[rejected] = np.nan
        if repair:
            accepted = np.isfinite(z)
            for i in np.flatnonzero(inside & ~accepted):
                pair = (a == i) | (b == i)
                nb, length = np.where(a[pair] == i, b[pair], a[pair]), longest[pair]
                nb, length = nb[accepted[nb]], length[accepted[nb]]
                if nb.size:
                    z[i] = float(np.median(z_window[nb[length <= 1.5 * length.min()]]))
                    repaired[i] = True
    lost = ~np.isfinite(z) | ~inside
    conf[lost] = 0.0
    norm = np.linalg.norm(rays, axis=1)
    with np.errstate(invalid="ignore"):
        out = rays * z[:, None] + surface_offset * rays / norm[:, None]
    out[lost] = np.nan
    return Lifted(out, conf, z_window, rejected, repaired)


def lift_landmarks(
    pixels: ArrayLike,
    confidence: ArrayLike,
    depth_m: ArrayLike,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    *,
    mask: ArrayLike | None = None,
    mask_threshold: float = 0.5,
    limbs: Limbs | Literal["auto"] | None = "auto",
    repair: bool = True,
    window: int = 3,
    percentile: float = 25.0,
    surface_offset: float = 0.02,
    max_depth: float = 10.0,
) -> tuple[Array, Array]:
    """3D positions ``(n, 3)`` (camera frame, metres) and confidences ``(n,)`` of ``n`` landmarks.

    :func:`lift` without the diagnostics; the same parameters. ``pixels`` is ``(n, 2)`` as (u, v);
    ``depth_m`` a float depth image in metres (0 or NaN = invalid); ``window`` the half-size of the
    square window read around each pixel; ``mask`` the person's segmentation (pass MediaPipe's).
    """
    out = lift(
        pixels,
        confidence,
        depth_m,
        fx,
        fy,
        cx,
        cy,
        mask=mask,
        mask_threshold=mask_threshold,
        limbs=limbs,
        repair=repair,
        window=window,
        percentile=percentile,
        surface_offset=surface_offset,
        max_depth=max_depth,
    )
    return out.positions, out.confidence
